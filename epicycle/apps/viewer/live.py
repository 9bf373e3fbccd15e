"""The live view of a stream: blocks and judged windows in, viewer updates out.

:class:`LiveView` is the viewer side of ``epicycle view URI`` and ``epicycle monitor --view``.
It is fed through the daemon's drop-counting consumer interface
(:class:`~epicycle.apps.monitor.hooks.DropQueue` items ``("block", Recording)``,
``("window", row, events)``, ``("events", events)`` and, first, ``("levels", baseline,
rules)``) by :class:`LiveConsumer`, its own thread, so processing never waits on it. Its
thread competes with processing for the GIL, so its Python work per block is a few appends:
it keeps references to the last :data:`SNAPSHOT_S` seconds of the channels the snapshot
needs and to the blocks whose min/max waveform rows are reduced together
(:data:`WAVEFORM_BATCH` at a time, one reshape per channel), and gathers judged windows; both
are sent as one multi-row column per entity at most once per :data:`LIGHT_PERIOD_S`. The
heavy work — speed, order tracking and order-map frames of the latest snapshot, spectrogram
rows, synchronous averages — runs at most once per map period (≤ 1 Hz live) and at most
:data:`DUTY` of the time (the period stretches when a snapshot takes longer), so the view
costs processing a bounded share of one core. A saved stream ticks on the stream's clock
instead, and its size budget doubles the period each time half of what is left is spent.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from epicycle.apps import plot_convention as pc
from epicycle.apps.orders import default_max_order, samples_per_rev_for, vibration_channel
from epicycle.apps.report_figures import judged_averages
from epicycle.apps.viewer import content
from epicycle.apps.viewer import images as im
from epicycle.apps.viewer.updates import (
    Curve,
    Event,
    MapImage,
    Marks,
    Series,
    Stamp,
    Stamps,
    State,
    Ticks,
    UpdateQueue,
)
from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording, SpeedProfile
from epicycle.errors import EpicycleError, SignalError
from epicycle.kinematics import GearTrain
from epicycle.pipeline.indicator_table import indicators
from epicycle.pipeline.resample import order_track
from epicycle.pipeline.spectra import order_map, stft_map
from epicycle.pipeline.speed.tacho import speed_profile
from epicycle.pipeline.trace import IndicatorTrace

log = logging.getLogger(__name__)

#: Seconds of stream the heavy analysis looks at (the latest snapshot).
SNAPSHOT_S = 4.0
#: Shortest map period, s (issue #16: map updates at most 1 Hz live).
MAP_PERIOD_S = 1.0
#: Largest share of wall time the snapshot analysis may take.
DUTY = 0.05
#: Revolutions (of the speed profile's shaft) per order-map frame: order resolution 0.25.
REVS_PER_FRAME = 4
#: Rows kept by the rolling order × time map and spectrogram.
ROLLING_ROWS = 200
#: Most min/max rows per channel and tick (a real-time second holds 100).
WAVEFORM_ROWS_PER_TICK = 400
#: Blocks whose min/max rows are reduced together (bounds the references held between).
WAVEFORM_BATCH = 32
#: Longest time between two sends of the light updates (waveforms, trends), s.
LIGHT_PERIOD_S = 1.0
#: Polling period of the consumer queue when it is empty, s.
POLL_S = 0.05
#: Spectrogram window, samples (50 % overlap).
STFT_WINDOW = 1024
#: Event kinds shown as warnings.
_WARN_KINDS = ("dropped", "gap", "skipped", "lost", "rejected", "sensor", "low", "error", "retry")


@dataclass
class LiveCounts:
    """What the live view did (printed by ``view``, asserted by tests)."""

    blocks: int = 0
    windows: int = 0
    events: int = 0
    ticks: int = 0
    map_updates: int = 0
    failed_ticks: int = 0
    busy_s: float = 0.0
    image_bytes: int = 0
    over_budget: int = 0


@dataclass
class _Revs:
    """Carrier milli-revolutions on the stream's clock, carried across snapshots."""

    ratio: float
    t_s: float | None = None
    rev: float = 0.0
    rate: float = 0.0  # carrier rev/s at t_s

    def update(self, prof: SpeedProfile) -> None:
        if self.t_s is None:
            self.t_s = prof.t_start_s
        end = prof.t_end_s
        if end <= self.t_s:
            return
        lo = max(self.t_s, prof.t_start_s)
        gap = (lo - self.t_s) * self.rate  # a hole between snapshots: at the last speed
        turned = float(prof.angle_at(np.array([end]))[0] - prof.angle_at(np.array([lo]))[0])
        self.rev += gap + abs(turned) * self.ratio
        self.rate = abs(float(prof.rpm_at(np.array([end]))[0])) / 60.0 * self.ratio
        self.t_s = end

    def at(self, t_s: float) -> int:
        return int(self.at_many(np.array([t_s]))[0])

    def at_many(self, t_s: np.ndarray) -> np.ndarray:
        if self.t_s is None:
            return np.zeros(t_s.size, dtype=np.int64)
        rev = self.rev + (t_s - self.t_s) * self.rate
        return np.maximum(0, np.rint(1000.0 * rev)).astype(np.int64)


def _follows(last: Channel, ch: Channel) -> bool:
    """Whether ``ch`` continues ``last`` without a hole (same rate, next sample)."""
    step = 1.0 / ch.fs_hz
    return ch.fs_hz == last.fs_hz and (
        abs(ch.t0_s - (last.t0_s + last.samples.size * step)) < 0.5 * step
    )


def _runs(parts: list[Channel]) -> list[list[Channel]]:
    """``parts`` split into runs without holes."""
    runs: list[list[Channel]] = []
    for ch in parts:
        if runs and _follows(runs[-1][-1], ch):
            runs[-1].append(ch)
        else:
            runs.append([ch])
    return runs


@dataclass
class _Recent:
    """The latest blocks of one channel (whole blocks, trimmed to the snapshot length)."""

    parts: collections.deque[Channel] = field(default_factory=collections.deque)

    def add(self, ch: Channel, keep_s: float) -> None:
        if self.parts and not _follows(self.parts[-1], ch):
            self.parts.clear()  # a hole: the snapshot restarts after it
        self.parts.append(ch)
        end = ch.t0_s + ch.samples.size / ch.fs_hz
        while len(self.parts) > 1 and self.parts[1].t0_s <= end - keep_s:
            self.parts.popleft()

    def channel(self) -> Channel | None:
        if not self.parts:
            return None
        samples = np.concatenate([p.samples for p in self.parts])
        return self.parts[0].with_samples(samples, gaps=())


class LiveView:
    """Turns a stream's blocks and judged windows into viewer updates (module docstring).

    Parameters
    ----------
    cfg : GearboxConfig
        Configuration of the monitored machine.
    out : UpdateQueue
        Where updates go (a non-lossless queue for a live viewer).
    period_s : float
        Shortest time between two map updates, s.
    stream_clock : bool
        Tick on the stream's clock (a saved file: reproducible) instead of the wall clock.
    budget_bytes : int, optional
        Size budget of the images (``--save``); each time half of what is left is spent the
        period doubles.
    """

    def __init__(
        self,
        cfg: GearboxConfig,
        out: UpdateQueue,
        *,
        period_s: float = MAP_PERIOD_S,
        stream_clock: bool = False,
        budget_bytes: int | None = None,
    ) -> None:
        self.cfg = cfg
        self.out = out
        self.period_s = max(period_s, 1e-3)
        self.stream_clock = stream_clock
        self.budget_bytes = budget_bytes
        self.counts = LiveCounts()
        self.train = GearTrain.from_config(cfg) if cfg.gearbox is not None else None
        self._recent: dict[str, _Recent] = {}
        self._vib: str | None = None
        self._keep: set[str] = set()
        self._revs: _Revs | None = None
        self._t_end = -math.inf
        self._next = -math.inf
        self._next_light = -math.inf
        self._halvings = 0
        self._orders: np.ndarray | None = None
        self._rpm: im.RpmBins | None = None
        self._rows: collections.deque[tuple[float, np.ndarray]] = collections.deque(
            maxlen=ROLLING_ROWS
        )
        self._sg: collections.deque[tuple[float, np.ndarray]] = collections.deque(
            maxlen=ROLLING_ROWS
        )
        self._sg_freq: np.ndarray | None = None
        self._ref = 0.0
        self._sg_ref = 0.0
        self._last_frame_t = -math.inf
        self._last_speed_t = -math.inf
        self._raw: dict[str, list[Channel]] = {}
        self._raw_blocks = 0
        self._pending: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
        self._windows: list[tuple[dict[str, Any], Stamp]] = []
        self._seen: set[str] = set()
        self._states: dict[str, str] = {}
        self._marks: tuple[np.ndarray, tuple[str, ...]] = (np.zeros(0), ())
        self._judge: tuple[Any, Any] | None = None

    def use_levels(self, baseline: Any | None, rules: Any) -> None:
        """Draw every judged series with its alert and alarm levels (as the file view does).

        Parameters
        ----------
        baseline : Baseline, optional
            The baseline the daemon judges against (``None``: indicators without levels).
        rules : RuleSet
            The daemon's rules.
        """
        self._judge = (baseline, rules) if baseline is not None else None

    # ------------------------------------------------------------------ inputs

    def block(self, block: Recording) -> None:
        """Keep the block for the next snapshot and for its min/max waveform rows."""
        self.counts.blocks += 1
        if self._vib is None:
            self._vib = _vibration_channel(block, self.cfg)
            tacho = self.cfg.tacho.channel if self.cfg.tacho is not None else None
            # the snapshot needs the speed and the tracked vibration only
            self._keep = {n for n in (self._vib, tacho) if n is not None}
        for ch in block.channels.values():
            if ch.samples.size == 0:
                continue
            if ch.name in self._keep:
                self._recent.setdefault(ch.name, _Recent()).add(ch, SNAPSHOT_S)
            self._raw.setdefault(ch.name, []).append(ch)
            self._t_end = max(self._t_end, ch.t0_s + ch.samples.size / ch.fs_hz)
        self._raw_blocks += 1
        if self._raw_blocks >= WAVEFORM_BATCH:
            self._reduce_waveforms()

    def window(self, row: dict[str, Any], events: list[dict[str, Any]]) -> None:
        """One judged window: its new events and the states they change now, its indicators
        with the next light updates (one row per window and trend).
        """
        self.counts.windows += 1
        t = float(row.get("t_end_s", self._t_end))
        stamp = self._stamp(t, int(row.get("window", self.counts.windows - 1)))
        self._windows.append((row, stamp))
        for ev in events:
            self.event(ev, stamp)

    def _flush_trends(self) -> None:
        """The gathered windows' indicators (and levels), one multi-row column per trend."""
        if not self._windows:
            return
        windows, self._windows = self._windows, []
        rows: dict[str, tuple[list[Stamp], list[float]]] = {}
        shown: list[set[str]] = []
        for row, stamp in windows:
            paths = set()
            for name in sorted(row):
                if _is_indicator(name, row[name]):
                    path = "/indicators/" + name.replace(":", "_")
                    _add_row(rows, path, stamp, float(row[name]))
                    paths.add(path)
            shown.append(paths)
        if self._judge is not None:
            # windows with the same columns judged together (one table, as the file view)
            same: dict[tuple[str, ...], list[int]] = {}
            for i, (row, _) in enumerate(windows):
                same.setdefault(tuple(sorted(row)), []).append(i)
            for idx in same.values():
                self._levels([windows[i] for i in idx], [shown[i] for i in idx], rows)
        for path, (stamps, values) in rows.items():
            self.out.put(Series(path, Stamps.join(stamps), np.asarray(values, dtype=np.float64)))

    def _levels(
        self,
        windows: list[tuple[dict[str, Any], Stamp]],
        shown: list[set[str]],
        rows: dict[str, tuple[list[Stamp], list[float]]],
    ) -> None:
        """The judged series of windows with their levels: the rules' own
        :func:`~epicycle.rules.diagnosis.judged_series` on their table, so the live trend and
        its limits are what the daemon judged (gated windows are NaN).
        """
        import pandas as pd

        from epicycle.rules.diagnosis import judged_series

        assert self._judge is not None
        baseline, rules = self._judge
        try:
            judged = judged_series(pd.DataFrame([w[0] for w in windows]), baseline, rules)
        except (KeyError, ValueError) as err:  # a row the baseline cannot judge: no levels
            if len(windows) > 1:  # the others keep theirs
                for i, w in enumerate(windows):
                    self._levels([w], [shown[i]], rows)
                return
            log.debug("live levels: %s", err)
            return
        for j in judged:
            path = content.Trend(j.name, j.values, j.alert, j.alarm).path
            for i, (_, stamp) in enumerate(windows):
                if path not in shown[i]:
                    _add_row(rows, path, stamp, float(j.values[i]))
                    shown[i].add(path)
                _add_row(rows, path + "/alert", stamp, float(j.alert[i]))
                _add_row(rows, path + "/alarm", stamp, float(j.alarm[i]))

    def event(self, ev: dict[str, Any], stamp: Stamp | None = None) -> None:
        """An event of the daemon (machine or system), once per id."""
        key = str(ev.get("id") or repr(sorted(ev.items())))
        if key in self._seen:
            return
        self._seen.add(key)
        self.counts.events += 1
        stamp = stamp or self._stamp(self._t_end)
        self.out.put(Event("/events", stamp, event_text(ev), event_level(ev)))
        group = ev.get("rule") or ev.get("component")
        level = ev.get("level")
        if ev.get("stream") == "machine" and group and level and self._states.get(group) != level:
            self._states[group] = str(level)
            self.out.put(State(f"/state/{group}", stamp, str(level)))

    # ------------------------------------------------------------------ ticks

    def _now(self) -> float:
        return self._t_end if self.stream_clock else time.monotonic()

    def due(self) -> bool:
        """Whether a snapshot analysis is due now."""
        return self._vib is not None and self._now() >= self._next

    def tick(self, force: bool = False) -> None:
        """Analyse the latest snapshot when due (or ``force``): maps, spectrum, averages; send
        the light updates with it, or alone once :data:`LIGHT_PERIOD_S` has passed.
        """
        if self._vib is not None and (force or self.due()):
            wall0 = time.perf_counter()
            self.counts.ticks += 1
            try:
                self._analyse()
            except EpicycleError as err:  # too little data, a speed dropout: try next tick
                self.counts.failed_ticks += 1
                log.debug("live view: snapshot not analysed: %s", err)
            self._flush_light()
            busy = time.perf_counter() - wall0
            self.counts.busy_s += busy
            if self.stream_clock:
                self._next = self._t_end + self.period_s * 2.0**self._halvings
            else:
                self._next = time.monotonic() + max(self.period_s, busy / DUTY)
        elif force or self._now() >= self._next_light:
            self._flush_light()

    def finish(self) -> None:
        """Last snapshot and whatever waveform rows and windows are pending."""
        self.tick(force=True)

    def _flush_light(self) -> None:
        self._reduce_waveforms()
        self._flush_waveforms()
        self._flush_trends()
        self._next_light = self._now() + LIGHT_PERIOD_S

    # ------------------------------------------------------------------ the work

    def _stamp(self, t_s: float, window: int | None = None) -> Stamp:
        t = t_s if math.isfinite(t_s) else 0.0
        return Stamp(t, self._revs.at(t) if self._revs else 0, window)

    def _stamps(self, t_s: np.ndarray) -> Stamps:
        mrev = self._revs.at_many(t_s) if self._revs else np.zeros(t_s.size, dtype=np.int64)
        return Stamps(t_s, mrev)

    def _snapshot(self) -> Recording:
        chans = [c for r in self._recent.values() if (c := r.channel()) is not None]
        return Recording(chans, source="live snapshot")

    def _analyse(self) -> None:
        assert self._vib is not None
        snap = self._snapshot()
        prof = speed_profile(snap, self.cfg)
        if self._revs is None:
            ratio = 1.0
            if self.train is not None:
                ratio = abs(self.train.ratio("carrier", prof.shaft))
            self._revs = _Revs(ratio)
        self._revs.update(prof)
        self._speed(prof)
        top = default_max_order(self.train, prof.shaft)
        sig = order_track(
            snap, prof, channel=self._vib, samples_per_rev=samples_per_rev_for(prof, top),
            max_order=top,
        )  # fmt: skip
        omap = order_map(sig, revs_per_frame=REVS_PER_FRAME, max_order=top)
        if self._orders is None:
            self._start_axes(omap.orders, prof.shaft, top, float(np.mean(np.abs(omap.rpm))))
        assert self._orders is not None
        assert self._rpm is not None
        n = self._orders.size
        new = omap.time_s > self._last_frame_t
        amp = omap.amplitude[new, :n]
        if amp.shape[0]:
            self._last_frame_t = float(omap.time_s[new][-1])
            self._ref = max(self._ref, float(np.nanmax(amp)))
            self._rpm.add(omap.rpm[new], amp)
            self._rows.extend(zip(omap.time_s[new].tolist(), amp, strict=True))
        self._spectrogram(snap[self._vib])
        stamp = self._stamp(prof.t_end_s)
        self._put_maps(stamp, omap.amplitude[-1, :n])
        self._averages(snap, prof, stamp)

    def _start_axes(self, orders: np.ndarray, shaft: str, top: float, rpm: float) -> None:
        """Fixed order columns, rpm bins of 1 % of the first speed, static marks and ticks."""
        self._orders = orders
        self._rpm = im.RpmBins(im.nice_step(0.01 * max(rpm, 1e-3), 1), orders.size)
        marks = pc.kinematic_marks(self.train, shaft, top) if self.train is not None else []
        marks = pc.merge_close(marks, 0.01 * top) if marks else []
        cols = np.arange(orders.size, dtype=np.float64)
        x = np.interp([m.order for m in marks], orders, cols) + 0.5
        labels = tuple(m.label for m in marks)
        self._marks = (x, labels)
        # the order × time map keeps ROLLING_ROWS rows: its marks are static
        drawn = ROLLING_ROWS * im.stretch_factor(ROLLING_ROWS, orders.size)
        self.out.put(Marks("/orders/map/marks", x, labels, 0.0, float(drawn)))
        ticks = im.axis_ticks(0.0, top, 10)
        for path in ("/orders/map", "/orders/rpm_map"):
            self.out.put(
                Ticks(
                    path + "/ticks", np.interp(ticks, orders, cols) + 0.5,
                    np.full(ticks.size, content.above(orders.size)),
                    tuple(f"{t:g}" for t in ticks),
                )
            )  # fmt: skip
        self.out.put(
            Marks(
                "/orders/spectrum/marks", np.array([m.order for m in marks]), labels, 0.0,
                pc.DYNAMIC_RANGE_DB,
            )
        )  # fmt: skip

    def _speed(self, prof: SpeedProfile) -> None:
        lo = max(prof.t_start_s, self._last_speed_t)
        n = math.floor((prof.t_end_s - lo) * content.SPEED_RATE_HZ)
        if n < 1:
            return
        t = lo + np.arange(1, n + 1) / content.SPEED_RATE_HZ
        self._last_speed_t = float(t[-1])
        stamps = self._stamps(t)
        self.out.put(Series("/speed/rpm", stamps, np.abs(prof.rpm_at(t))))
        self.out.put(Series("/speed/quality", stamps[-1:], np.array([float(prof.quality)])))

    def _spectrogram(self, ch: Channel) -> None:
        # frames after the last one shown (their centres half a window after their start)
        first = 0
        if self._sg:
            done = self._sg[-1][0] + 0.5 * STFT_WINDOW / ch.fs_hz
            first = max(0, math.ceil((done - ch.t0_s) * ch.fs_hz))
        if ch.samples.size - first < STFT_WINDOW:
            return
        t0 = ch.t0_s + first / ch.fs_hz
        sg = stft_map(ch.samples[first:], ch.fs_hz, window_samples=STFT_WINDOW, t0_s=t0)
        freq, amp = pc.peak_hold_columns(sg.frequencies_hz, sg.amplitude, 600)
        if self._sg_freq is None:
            self._sg_freq = freq
            hz = im.axis_ticks(0.0, float(freq[-1]), 4)
            x = np.interp(hz, freq, np.arange(freq.size, dtype=np.float64)) + 0.5
            labels = tuple(f"{h:g} Hz" for h in hz)
            y = np.full(hz.size, content.above(freq.size))
            self.out.put(Ticks("/spectrogram/ticks", x, y, labels))
        if amp.shape[1] != self._sg_freq.size:
            return  # another sample rate: keep the axis of the first
        self._sg_ref = max(self._sg_ref, float(np.nanmax(amp)))
        self._sg.extend(zip(sg.time_s.tolist(), amp, strict=True))

    def _put_maps(self, stamp: Stamp, latest: np.ndarray) -> None:
        assert self._rpm is not None
        assert self._orders is not None
        images: list[MapImage] = []
        marks: list[Marks] = []
        if self._rows:
            # a fixed ROLLING_ROWS-row image, newest row on top, the rows not yet filled below
            t = np.array([r[0] for r in self._rows])
            shown = im.axis_ticks(float(t[0]), float(t[-1]), 6)
            depth = np.zeros((ROLLING_ROWS, self._orders.size), dtype=np.uint16)
            depth[: t.size] = im.upward(
                im.encode_db(np.array([r[1] for r in self._rows]), self._ref)
            )
            ticks = (im.row_of(t, shown), tuple(f"{x:g} s" for x in shown))
            images.append(content.map_image("/orders/map", stamp, depth, ticks))
        if not self._rpm.empty:
            rpm, amp = self._rpm.image()
            half = 0.5 * self._rpm.step_rpm
            shown = im.axis_ticks(float(rpm[0] - half), float(rpm[-1] + half), 6)
            depth = im.upward(im.encode_db(amp, self._ref))
            ticks = (im.row_of(rpm, shown), tuple(f"{x:g} rpm" for x in shown))
            images.append(content.map_image("/orders/rpm_map", stamp, depth, ticks))
            x, labels = self._marks
            # its height grows with the speed range: the marks follow it (small, temporal)
            drawn = float(images[-1].depth.shape[0])
            marks.append(Marks("/orders/rpm_map/marks", x, labels, 0.0, drawn, stamp))
        if self._sg:
            t = np.array([r[0] for r in self._sg])
            shown = im.axis_ticks(float(t[0]), float(t[-1]), 6)
            depth = im.upward(im.encode_db(np.array([r[1] for r in self._sg]), self._sg_ref))
            ticks = (im.row_of(t, shown), tuple(f"{x:g} s" for x in shown))
            images.append(content.map_image("/spectrogram", stamp, depth, ticks))
        db = im.db_re(latest, self._ref or None)
        y = -np.nan_to_num(db, nan=-pc.DYNAMIC_RANGE_DB)
        self.out.put(Curve("/orders/spectrum", stamp, self._orders, y))
        size = sum(image.depth.nbytes for image in images)
        budget = self.budget_bytes
        if budget and self.counts.image_bytes + size > budget:
            self.counts.over_budget += 1  # a saved view never exceeds its image budget
            return
        for mark in marks:
            self.out.put(mark)
        for image in images:
            self.out.put(image)
        self.counts.image_bytes += size
        self.counts.map_updates += 1
        # each time half of what is left of the budget is spent, the period doubles
        while budget and self.counts.image_bytes > budget * (1.0 - 0.5 ** (self._halvings + 1)):
            self._halvings += 1

    def _averages(self, snap: Recording, prof: SpeedProfile, stamp: Stamp) -> None:
        if self.train is None or self._vib is None:
            return
        trace = IndicatorTrace()
        try:
            # one window of the snapshot's whole carrier revolutions, through the pipeline:
            # the averages are those an indicator row of it is computed from
            indicators(snap, self.cfg, speed=prof, channel=self._vib, trace=trace)
            traces = judged_averages(trace, self.train)
        except EpicycleError as err:
            log.debug("live view: no averages of this snapshot: %s", err)
            return
        for avg in traces:
            for u in content.average_updates(avg, stamp):
                self.out.put(u)

    def _reduce_waveforms(self) -> None:
        """Min/max rows of the blocks kept since the last reduction: one concatenation and
        one reshape per channel and run without holes (rows of a run continue across blocks).
        """
        for name, parts in self._raw.items():
            if not parts:
                continue
            for run in _runs(parts):
                first = run[0]
                x = first.samples if len(run) == 1 else np.concatenate([c.samples for c in run])
                k = max(1, round(first.fs_hz / content.WAVEFORM_RATE_HZ))
                lo, hi = im.minmax(x, k)
                t = first.t0_s + np.arange(lo.size) * (k / first.fs_hz)
                self._pending.setdefault(name, []).append((t, lo, hi))
            parts.clear()
        self._raw_blocks = 0

    def _flush_waveforms(self) -> None:
        """The min/max rows since the last tick; a replay faster than real time is merged
        down to :data:`WAVEFORM_ROWS_PER_TICK` rows (min of the minima, max of the maxima),
        so the view's work per tick does not grow with the replay's speed.
        """
        for name, parts in self._pending.items():
            if not parts:
                continue
            t = np.concatenate([p[0] for p in parts])
            lo = np.concatenate([p[1] for p in parts])
            hi = np.concatenate([p[2] for p in parts])
            parts.clear()
            k = math.ceil(t.size / WAVEFORM_ROWS_PER_TICK)
            if k > 1:
                t, lo, hi = t[::k], im.minmax(lo, k)[0], im.minmax(hi, k)[1]
            stamps = self._stamps(t)
            self.out.put(Series(f"/waveform/{name}/min", stamps, lo))
            self.out.put(Series(f"/waveform/{name}/max", stamps, hi))


def _add_row(
    rows: dict[str, tuple[list[Stamp], list[float]]], path: str, stamp: Stamp, value: float
) -> None:
    stamps, values = rows.setdefault(path, ([], []))
    stamps.append(stamp)
    values.append(value)


def _vibration_channel(block: Recording, cfg: GearboxConfig) -> str | None:
    try:
        return vibration_channel(block, cfg)
    except SignalError:  # no vibration channel in this stream: waveforms only
        return None


def _is_indicator(name: str, value: Any) -> bool:
    head, _, tail = name.partition("_")
    numeric = isinstance(value, int | float) and not isinstance(value, bool)
    return numeric and (
        name == "speed_quality"
        or (head in content.INDICATOR_PREFIXES and tail in content.INDICATOR_SUFFIXES)
    )


def event_level(ev: dict[str, Any]) -> str:
    """TextLog level of a daemon event: alarm ERROR, alert WARN, troubles WARN, else INFO."""
    level = ev.get("level")
    if level == "alarm":
        return "ERROR"
    if level == "alert" or any(k in str(ev.get("kind", "")) for k in _WARN_KINDS):
        return "WARN"
    return "INFO"


def event_text(ev: dict[str, Any]) -> str:
    """One line of a daemon event: kind, what it concerns, value and limit."""
    parts = [f"{ev.get('stream', 'system')} {ev.get('kind', '?')}"]
    what = ev.get("component") or ""
    if ev.get("planet") is not None:
        what += f" planet {ev['planet']}"
    if what:
        parts.append(what)
    if ev.get("indicator"):
        value = ev.get("value")
        parts.append(str(ev["indicator"]) + (f"={value:.4g}" if value is not None else ""))
    if ev.get("threshold") is not None:
        parts.append(f"(limit {ev['threshold']:.4g})")
    if ev.get("level"):
        parts.append(f"→ {ev['level']}")
    return " ".join(parts)


class LiveConsumer(threading.Thread):
    """Drains a drop-counting queue of the daemon into a :class:`LiveView` (its own thread).

    Parameters
    ----------
    source : DropQueue
        The consumer queue (``offer`` never waits; drops counted there).
    view : LiveView
        The live view.
    """

    def __init__(self, source: Any, view: LiveView) -> None:
        super().__init__(name="live-view", daemon=True)
        self.source = source
        self.view = view
        self.error: BaseException | None = None

    def run(self) -> None:
        """Dispatch items; analyse a snapshot whenever one is due; finish when closed.

        The queue is polled every :data:`POLL_S` when empty instead of waiting on it: a
        waiting thread would wake at every block the daemon offers and ask processing for the
        GIL each time; polled, it takes what came in one go.
        """
        view = self.view
        try:
            while True:
                item = self.source.get(timeout_s=0.0)
                if item is None:
                    if self.source.closed and not len(self.source):
                        break
                    view.tick()
                    time.sleep(POLL_S)
                    continue
                if item[0] == "block":
                    view.block(item[1])
                elif item[0] == "window":
                    view.window(item[1], list(item[2]) if len(item) > 2 else [])
                elif item[0] == "events":
                    for ev in item[1]:
                        view.event(ev)
                elif item[0] == "levels":  # the daemon's baseline and rules, loaded once
                    view.use_levels(item[1], item[2])
                view.tick()
            view.finish()
        except BaseException as exc:  # reported by the owner; processing never waits on it
            self.error = exc
            log.exception("live view stopped")
