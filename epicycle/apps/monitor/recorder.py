"""Raw captures: MCAP files of the raw blocks, the window indicators and every decision.

Modes (as industrial monitors do: Bently TDI, SKF IMx event capture; research §4.1):
``always`` (consecutive files of ``capture_s`` seconds), ``on-event`` (from ``pre_s`` seconds before
the window of a machine event or a run-up/run-down transient until ``post_s`` after the
decision) and
``on-event+background`` (plus one short capture every ``background_s``). The captures live in a
FIFO byte budget: when the files exceed it the oldest are deleted, each deletion reported as
a ``capture_deleted`` system event. Each file carries the config and baseline hashes; the
blocks are epicycle's MCAP vibration schema, so ``mcap://capture`` replays it.

The recorder is a consumer thread behind a :class:`~epicycle.apps.monitor.hooks.DropQueue`:
a slow disk drops (and counts) capture data, never processing.
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from epicycle.apps.monitor.hooks import DropQueue
from epicycle.core import Recording

log = logging.getLogger(__name__)

MODES = ("always", "on-event", "on-event+background")


@dataclass(frozen=True)
class RecordSettings:
    """Capture folder, mode, pre/post seconds, FIFO budget and file length."""

    folder: Path
    mode: str = "on-event"
    pre_s: float = 10.0
    post_s: float = 10.0
    budget_mb: float = 1024.0
    capture_s: float = 600.0
    background_s: float = 600.0
    transient_rpm_per_s: float = 50.0
    #: raw data kept beyond ``pre_s``: a window's decision comes up to a window length plus
    #: a tracking segment after its first sample, and the capture starts before the window
    lookback_s: float = 20.0


def _span(block: Recording) -> tuple[float, float]:
    chans = list(block.channels.values())
    return min(c.t0_s for c in chans), max(c.t0_s + c.duration_s for c in chans)


class Recorder(threading.Thread):
    """Capture writer thread (module docstring).

    Parameters
    ----------
    settings : RecordSettings
        What and how much to keep.
    tag : str
        Prefix of the capture ids (the source identity's hash).
    metadata : dict
        Stored in every capture (config/baseline hashes, source, code version).
    emit : callable
        ``emit(kind, capture_id, payload)`` reports ``capture_saved``/``capture_deleted``.
    """

    def __init__(
        self,
        settings: RecordSettings,
        tag: str,
        metadata: dict[str, str],
        emit: Callable[[str, str, dict[str, Any]], None],
    ) -> None:
        super().__init__(name="recorder", daemon=True)
        if settings.mode not in MODES:
            from epicycle.errors import EpicycleError

            raise EpicycleError(f"--record-mode {settings.mode!r}: expected one of {list(MODES)}")
        self.s = settings
        self.tag = tag
        self.meta = metadata
        self.emit = emit
        self.queue = DropQueue("recorder", 512)
        self.s.folder.mkdir(parents=True, exist_ok=True)
        self._pre: collections.deque[Recording] = collections.deque()
        self._writer: Any = None
        self._path: Path | None = None
        self._t0 = 0.0
        self._t_last = 0.0
        self._close_at: float | None = None
        self._seq = 0
        self._reason = ""
        self._next_background: float | None = None
        self.closed: list[tuple[str, Path]] = sorted(
            ((p.stem, p) for p in self.s.folder.glob("capture-*.mcap")),
            key=lambda x: x[1].stat().st_mtime,
        )

    # ------------------------------------------------------------------ thread

    def run(self) -> None:
        """Thread body: write queued items to the current capture until stopped."""
        while True:
            item = self.queue.get(0.5)
            if item is None:
                if self.queue.closed:
                    break
                continue
            try:
                self._handle(item)
            except Exception:
                log.exception("recorder: capture failed; capture data dropped")
                self._abort()
        self._close()

    def stop(self) -> None:
        """Finish the open capture after what is queued."""
        self.queue.close()

    def _handle(self, item: tuple[Any, ...]) -> None:
        kind = item[0]
        if kind == "block":
            self._block(item[1])
        elif kind == "window":
            self._window(item[1], item[2])

    # ------------------------------------------------------------------ logic

    def _block(self, block: Recording) -> None:
        t0, t1 = _span(block)
        self._t_last = t1
        if self.s.mode == "always":
            if self._writer is not None and t1 - self._t0 > self.s.capture_s:
                self._close()
            if self._writer is None:
                self._open(block, "always")
        else:
            if self._next_background is None:
                self._next_background = t0 + self.s.background_s
            if self.s.mode == "on-event+background" and t1 >= self._next_background:
                self._next_background += self.s.background_s
                self.trigger("background", t1, post_s=0.0, from_s=t1 - self.s.pre_s)
        if self._writer is not None:
            self._write(block)
            if self._close_at is not None and t1 >= self._close_at:
                self._close()
        else:
            self._pre.append(block)
            keep = self.s.pre_s + self.s.lookback_s
            while self._pre and t1 - _span(self._pre[0])[1] > keep:
                self._pre.popleft()

    def _window(self, row: dict[str, Any], events: list[dict[str, Any]]) -> None:
        machine = [
            e for e in events if e.get("stream") == "machine" and e.get("kind") != "not_judged"
        ]
        lo, hi = float(row.get("rpm_min", 0) or 0), float(row.get("rpm_max", 0) or 0)
        dur = float(row.get("t_end_s", 0) or 0) - float(row.get("t_start_s", 0) or 0)
        transient = dur > 0 and abs(hi - lo) / dur > self.s.transient_rpm_per_s
        if self.s.mode != "always" and (machine or transient):
            start = float(row.get("t_start_s", self._t_last) or self._t_last)
            self.trigger(
                "event" if machine else "transient", self._t_last, from_s=start - self.s.pre_s
            )
        if self._writer is not None:
            ns = round(float(row.get("t_end_s", 0.0) or 0.0) * 1e9)
            self._writer.write_json("/indicators", ns, row)
            self._writer.write_json(
                "/decisions", ns, {"window": row.get("window"), "events": events}
            )

    def trigger(
        self, reason: str, t_s: float, post_s: float | None = None, *, from_s: float
    ) -> None:
        """Capture from ``from_s`` (buffered blocks) until ``post_s`` after ``t_s``.

        Parameters
        ----------
        reason : str
            Why the capture is taken (``"event"``, ``"transient"``, ``"background"``), kept
            with the capture.
        t_s : float
            Recording time (s) of the trigger.
        post_s : float, optional
            How long (s) to keep recording after ``t_s``; default the settings' ``post_s``.
        from_s : float
            Recording time (s) from which buffered blocks are written when a capture opens;
            blocks ending at or before it are dropped.

        Notes
        -----
        While a capture is open a new trigger only extends its end.
        """
        until = t_s + (self.s.post_s if post_s is None else post_s)
        if self._writer is None:
            while self._pre and _span(self._pre[0])[1] <= from_s:
                self._pre.popleft()
            if not self._pre:
                return
            self._open(self._pre[0], reason)
            while self._pre:
                self._write(self._pre.popleft())
        self._close_at = max(self._close_at or until, until)

    # ------------------------------------------------------------------ files

    def _open(self, block: Recording, reason: str) -> None:
        from epicycle.acquisition.mcap_io import BlockWriter

        t0, t1 = _span(block)
        cid = f"capture-{self.tag}-{round(t0 * 1000):012d}"
        self._path = self.s.folder / f"{cid}.mcap"
        self._writer = BlockWriter(self._path, block, block_s=t1 - t0, chunk_bytes=1 << 18)
        self._writer.add_metadata("epicycle_monitor", {**self.meta, "reason": reason})
        self._t0, self._seq, self._reason, self._close_at = t0, 0, reason, None

    def _write(self, block: Recording) -> None:
        self._writer.write_block(block, self._seq)
        self._seq += 1
        if self._seq % 64 == 0:
            self._enforce_budget(current=self._path.stat().st_size if self._path else 0)

    def _close(self) -> None:
        if self._writer is None or self._path is None:
            return
        self._writer.close()
        self._writer = None
        path, self._path = self._path, None
        size = path.stat().st_size
        self.closed.append((path.stem, path))
        self.emit(
            "capture_saved",
            path.stem,
            {
                "path": str(path),
                "bytes": size,
                "t0_s": self._t0,
                "t1_s": self._t_last,
                "reason": self._reason,
            },
        )
        self._enforce_budget(current=0)

    def _abort(self) -> None:
        try:
            self._close()
        except Exception:
            self._writer = None

    def _enforce_budget(self, current: int) -> None:
        budget = self.s.budget_mb * 1e6
        sizes = [p.stat().st_size if p.exists() else 0 for _, p in self.closed]
        while self.closed and sum(sizes) + current > budget:
            cid, path = self.closed.pop(0)
            size = sizes.pop(0)
            path.unlink(missing_ok=True)
            self.emit(
                "capture_deleted",
                cid,
                {"path": str(path), "bytes": size, "budget_mb": self.s.budget_mb},
            )
        if current > budget and self._writer is not None:
            self._close()  # one capture alone may not exceed the budget
