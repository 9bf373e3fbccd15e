"""The processing step of the monitor: blocks → windows → decisions → events + checkpoint.

One :class:`Processor` owns the stream's state: the :class:`IndicatorStream` (windows of whole
carrier revolutions, pipeline state carried across blocks), the :class:`SensorWatch`, the
rules' :class:`StreamJudge` and the window counter. :meth:`Processor.push` turns one block into
a :class:`Step` — the events it caused and, when anything happened, the checkpoint to store
*in the same transaction* — so the daemon, a test and the benchmark drive the same code.
Event ids come from :func:`~epicycle.apps.monitor.events.event_id` over the source identity,
the window and the transition, so a resumed run re-creates the same ids.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from epicycle.apps.monitor.checkpoint import (
    pack_arrays,
    stream_state_from,
    stream_state_parts,
    unpack_arrays,
)
from epicycle.apps.monitor.events import LEVELS, Event, event_id
from epicycle.apps.monitor.operator import BYPASS, Change, OperatorState
from epicycle.apps.monitor.sensors import SensorChange, SensorWatch
from epicycle.apps.monitor.store import Checkpoint
from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.errors import EpicycleError
from epicycle.pipeline.indicator_table import primary_channel
from epicycle.pipeline.streaming import IndicatorStream, StreamSettings
from epicycle.pipeline.trace import JudgedAverages
from epicycle.rules.stream_judge import StreamJudge, Transition

log = logging.getLogger(__name__)


@dataclass
class Step:
    """What one block produced."""

    events: list[Event] = field(default_factory=list)
    rows: list[dict[str, Any]] = field(default_factory=list)
    #: The averages each row was computed from (same order; none after a rejected block).
    averages: list[JudgedAverages] = field(default_factory=list)
    checkpoint: Checkpoint | None = None
    acks_applied: list[int] = field(default_factory=list)
    requests_applied: list[int] = field(default_factory=list)
    windows_judged: int = 0
    windows_gated: int = 0


@dataclass(frozen=True)
class ProcessorSettings:
    """Processing settings (windows, sensor chunks, gaps, speed-quality floor)."""

    window: StreamSettings
    sensor_chunk_s: float = 1.0
    max_gap_s: float = 10.0
    speed_quality_min: float = 0.5


class Processor:
    """Stream state, decisions and event creation (module docstring).

    Parameters
    ----------
    cfg : GearboxConfig
        Gearbox configuration.
    judge : StreamJudge
        Rules (with their baseline).
    settings : ProcessorSettings
        Window and check settings.
    machine, source_id : str
        Parts of every event id.
    """

    def __init__(
        self,
        cfg: GearboxConfig,
        judge: StreamJudge,
        settings: ProcessorSettings,
        machine: str,
        source_id: str,
    ) -> None:
        self.cfg = cfg
        self.judge = judge
        self.settings = settings
        self.machine = machine
        self.source_id = source_id
        self.stream = IndicatorStream(cfg, settings.window)
        self.sensors = SensorWatch(cfg, settings.sensor_chunk_s)
        self.window = 0
        self.position = 0
        self.runs = 0
        self.last_end_s: float | None = None
        self.speed_low = False
        self.frames_lost = 0
        self.t0_s: float | None = None
        self.operator = OperatorState()
        self.last_end_abs_s: float | None = None
        self._resume_gap: dict[str, Any] | None = None
        self._stream_names: list[str] | None = None

    # ------------------------------------------------------------------ ids and events

    def _id(self, key: str, index: int, a: object = "", b: object = "") -> str:
        return event_id(self.machine, self.source_id, key, index, a, b)

    def _stream_time(self, t_s: float | None) -> float | None:
        if t_s is None or self.t0_s is None:
            return None
        return float(t_s) - self.t0_s

    def system(
        self,
        kind: str,
        key_index: int,
        payload: dict[str, Any] | None = None,
        *,
        a: object = "",
        b: object = "",
        t_s: float | None = None,
        component: str | None = None,
        indicator: str | None = None,
        value: float | None = None,
        threshold: float | None = None,
    ) -> Event:
        """A system-stream event with a deterministic id.

        Parameters
        ----------
        kind : str
            Event kind (``"daemon_start"``, ``"db_error"``, …); also the id's key.
        key_index : int
            Position that tells apart events of one kind (run count, source position, …),
            the id's window field.
        payload : dict, optional
            Details of the event (copied).
        a, b : object
            Further id fields (e.g. a capture id, a sink and its new state), so distinct
            events of one kind at one index get distinct ids.
        t_s : float, optional
            Recording time (s) of the event; stored relative to the stream's first sample.
        component, indicator : str, optional
            What the event concerns, when it concerns one.
        value, threshold : float, optional
            A value and the limit it was compared with, when there is one.

        Returns
        -------
        Event
            The ``system`` event, stamped with the current window.
        """
        return Event(
            self._id(kind, key_index, a, b),
            "system",
            kind,
            window=self.window,
            stream_time_s=self._stream_time(t_s),
            component=component,
            indicator=indicator,
            value=value,
            threshold=threshold,
            payload=dict(payload or {}),
        )

    def _machine_event(self, tr: Transition, row: dict[str, Any]) -> Event:
        level = LEVELS[tr.to_level]
        payload: dict[str, Any] = {"from": LEVELS[tr.from_level], "rule_name": self._rule_name(tr)}
        if tr.reason:
            payload["reason"] = tr.reason
        return Event(
            self._id(f"{tr.kind}:{tr.group}", self.window, tr.from_level, tr.to_level),
            "machine",
            tr.kind,
            window=self.window,
            stream_time_s=self._stream_time(float(row.get("t_end_s", math.nan))),
            level=None if tr.kind == "not_judged" else level,
            component=tr.component,
            planet=tr.planet,
            rule=tr.group,
            indicator=tr.indicator,
            value=tr.value if math.isfinite(tr.value) else None,
            threshold=tr.threshold if math.isfinite(tr.threshold) else None,
            payload=payload,
        )

    def _rule_name(self, tr: Transition) -> str:
        groups = self.judge.known_groups()
        return groups[tr.group].rule.name if tr.group in groups else ""

    def _sensor_event(self, ch: SensorChange) -> Event:
        return Event(
            self._id(f"{ch.kind}:{ch.channel}:{ch.check}", ch.chunk),
            "system",
            ch.kind,
            window=self.window,
            stream_time_s=self._stream_time(ch.t_end_s),
            component="sensor",
            indicator=f"sensor:{ch.check}:{ch.channel}",
            value=ch.value if math.isfinite(ch.value) else None,
            threshold=ch.limit if math.isfinite(ch.limit) else None,
            payload={"channel": ch.channel, "check": ch.check, "message": ch.message},
        )

    # ------------------------------------------------------------------ stepping

    def push(self, block: Recording, position: int, extra: list[Event] | None = None) -> Step:
        """Process block number ``position`` of the source (see the module docstring)."""
        step = Step(events=list(extra or []))
        self.position = position + 1
        chans = list(block.channels.values())
        if not chans:
            return step
        start = min(c.t0_s for c in chans)
        end = max(c.t0_s + c.duration_s for c in chans)
        if self._resume_gap is not None:
            step.events.append(self._restart_gap(block, start, position))
        if self.t0_s is None:
            self.t0_s = start
        fs = max(c.fs_hz for c in chans)
        if self.last_end_s is not None and start > self.last_end_s + 0.5 / fs:
            gap = start - self.last_end_s
            step.events.append(
                self.system(
                    "stream_gap",
                    position,
                    {"gap_s": gap, "from_s": self.last_end_s},
                    t_s=start,
                    value=gap,
                )
            )
            if gap > self.settings.max_gap_s:
                # a long outage: start the windows afresh instead of buffering the hole
                self.stream = IndicatorStream(self.cfg, self.settings.window)
                self.sensors.reset_time()
        self.last_end_s = end
        self.last_end_abs_s = _abs_time(block, end)
        for change in self.sensors.push(block):
            step.events.append(self._sensor_event(change))
        try:
            rows = self.stream.push(self._stream_view(block))
        except EpicycleError as err:
            log.warning("block %d rejected by the indicator stream: %s", position, err)
            step.events.append(
                self.system("block_rejected", position, {"error": str(err)}, t_s=start)
            )
            self.stream = IndicatorStream(self.cfg, self.settings.window)
            rows = []
        self._judge_rows(rows, step, self.stream.window_averages)
        if step.events or step.rows:
            step.checkpoint = self.checkpoint()
        return step

    def _stream_view(self, block: Recording) -> Recording:
        """The channels the indicator stream reads: the primary accelerometer, the tacho and
        the operating channels (torque, speed). The others are only sensor-checked, so they
        are not buffered or checkpointed twice.
        """
        if self._stream_names is None:
            primary = primary_channel(block, self.cfg)
            tacho = self.cfg.tacho.channel if self.cfg.tacho is not None else None
            self._stream_names = [
                c.name
                for c in block.channels.values()
                if c.name in (primary, tacho)
                or c.quantity not in ("acceleration", "velocity", "displacement")
            ]
        names = [n for n in self._stream_names if n in block]
        return block if len(names) == len(block.channels) else block.select(names)

    def finish(self) -> Step:
        """End of a finite source: the last windows and sensor chunk."""
        step = Step()
        for change in self.sensors.flush():
            step.events.append(self._sensor_event(change))
        try:
            rows = self.stream.flush()
        except EpicycleError as err:
            log.warning("final windows rejected: %s", err)
            rows = []
        self._judge_rows(rows, step, self.stream.window_averages)
        step.checkpoint = self.checkpoint()
        return step

    def _judge_rows(
        self, rows: list[dict[str, Any]], step: Step, averages: Sequence[JudgedAverages] = ()
    ) -> None:
        if len(averages) == len(rows):  # handed on with the rows (a viewer draws them)
            step.averages.extend(averages)
        for row in rows:
            t0, t1 = float(row.get("t_start_s", math.nan)), float(row.get("t_end_s", math.nan))
            bad = self.sensors.bad_between(t0, t1)
            self._speed_quality(row, step)
            groups = self.judge.groups(list(row))
            quiet = {k for k, g in groups.items() if self.operator.suppression(g)}
            transitions = self.judge.step(row, bad, window=self.window, unlatched=quiet)
            gated = any(t.kind == "not_judged" for t in transitions) or bool(self.judge.gated)
            step.windows_gated += int(gated)
            step.windows_judged += int(not gated)
            for t in transitions:
                if t.kind != "not_judged":
                    if t.group in quiet:
                        continue  # computed and kept in the state, not raised
                    self.operator.announced[t.group] = t.to_level
                step.events.append(self._machine_event(t, row))
            step.rows.append({"window": self.window, **row})
            self.sensors.trim(t0 - self.settings.window.segment_s)
            self.window += 1

    def _speed_quality(self, row: dict[str, Any], step: Step) -> None:
        q = float(row.get("speed_quality", math.nan))
        low = not (np.isfinite(q) and q >= self.settings.speed_quality_min)
        if low != self.speed_low:
            self.speed_low = low
            kind = "speed_quality_low" if low else "speed_quality_restored"
            step.events.append(
                self.system(
                    kind,
                    self.window,
                    {"speed_quality": q},
                    t_s=float(row.get("t_end_s", 0.0)),
                    indicator="speed_quality",
                    value=q if np.isfinite(q) else None,
                    threshold=self.settings.speed_quality_min,
                )
            )

    def frames_lost_event(self, lost_total: int, position: int) -> Event | None:
        """A ``frames_lost`` event when the source's lost-frame counter rose."""
        if lost_total <= self.frames_lost:
            return None
        new = lost_total - self.frames_lost
        self.frames_lost = lost_total
        return self.system(
            "frames_lost", position, {"lost": new, "lost_total": lost_total}, value=float(new)
        )

    def acknowledge(self, ack_id: int, event: dict[str, Any], by: str) -> list[Event]:
        """Apply an operator acknowledgement of a raised event (``events`` row)."""
        group = str(event["rule"] or "")
        before, after = self.judge.acknowledge(group)
        self.operator.announced[group] = after
        out = [
            Event(
                self._id("acknowledged", ack_id, event["event_id"]),
                "machine",
                "acknowledged",
                window=self.window,
                level=LEVELS[after],
                component=event["component"],
                planet=event["planet"],
                rule=group,
                indicator=event["indicator"],
                payload={
                    "acknowledges": event["event_id"],
                    "by": by,
                    "ack_request": ack_id,
                    "from": LEVELS[before],
                },
            )
        ]
        if after < before and after == 0:
            out.append(
                Event(
                    self._id(
                        f"level_cleared:{group}",
                        self.window,
                        before,
                        after,
                    ),
                    "machine",
                    "level_cleared",
                    window=self.window,
                    level="healthy",
                    component=event["component"],
                    planet=event["planet"],
                    rule=group,
                    indicator=event["indicator"],
                    payload={"after_ack": ack_id},
                )
            )
        return out

    def state_levels(self) -> dict[str, str]:
        """Reported level of every rule group (computed, whether bypassed or not)."""
        return {k: LEVELS[v] for k, v in sorted(self.judge.reported().items())}

    def state_doc(self) -> dict[str, Any]:
        """The retained MQTT ``state``: ``levels`` per rule group, ``bypassed``, ``inhibit``."""
        return {"levels": self.state_levels(), **self.operator.doc()}

    # ------------------------------------------------------------------ operator overrides

    def operator_change(self, change: Change) -> list[Event]:
        """Apply a bypass/inhibit change: its event, and the levels a release announces.

        A change that cannot apply gives a ``bypass_rejected`` system event instead.
        """
        why = self.operator.refuse(change, self.judge.rules)
        if why:
            payload: dict[str, Any] = {"action": change.action, "target": change.target}
            payload |= {"reason": why, "active": change.active, "by": change.by}
            payload["request"] = change.request
            return [
                self.system(
                    "bypass_rejected", change.request, payload, a=change.target, b=change.active
                )
            ]
        known = self.judge.known_groups()
        quiet_before = {k for k, g in known.items() if self.operator.suppression(g)}
        self.operator.apply(change, self.window)
        covered = [
            g for g in known.values() if change.action != BYPASS or g.bypassed_by(change.target)
        ]
        reported = self.judge.reported()
        levels = {g.key: LEVELS[reported.get(g.key, 0)] for g in covered}
        comps = {g.rule.component for g in covered}
        planets = {g.planet for g in covered}
        index = change.request if change.origin == "operator" else self.runs
        out = [
            Event(
                self._id(f"{change.action}:{change.origin}", index, change.target, change.active),
                "machine",
                change.action,
                window=self.window,
                level=max(levels.values(), key=LEVELS.index) if levels else None,
                component=comps.pop() if len(comps) == 1 else None,
                planet=planets.pop() if len(planets) == 1 else None,
                rule=change.target or None,
                payload={
                    "active": change.active,
                    "by": change.by,
                    "reason": change.reason,
                    "origin": change.origin,
                    "request": change.request,
                    "levels": levels,
                },
            )
        ]
        for key in sorted(quiet_before):
            if not self.operator.suppression(known[key]):
                out.extend(self._announce(known[key], reported.get(key, 0), change))
        return out

    def _announce(self, group: Any, level: int, change: Change) -> list[Event]:
        """The level a released group computes now, when it differs from the last announced."""
        before = self.operator.announced.get(group.key, 0)
        self.operator.announced[group.key] = level
        if level == before:
            return []
        kind = (
            "level_cleared"
            if level < before
            else ("alarm_raised" if level == LEVELS.index("alarm") else "alert_raised")
        )
        released = f"{change.action} released"
        return [
            Event(
                self._id(f"{kind}:{group.key}:released", self.window, before, level),
                "machine",
                kind,
                window=self.window,
                level=LEVELS[level],
                component=group.rule.component,
                planet=group.planet,
                rule=group.key,
                payload={"from": LEVELS[before], "rule_name": group.rule.name, "reason": released},
            )
        ]

    # ------------------------------------------------------------------ checkpoint

    def checkpoint(self) -> Checkpoint:
        """The full state after the last pushed block."""
        sdoc, sarr = stream_state_parts(self.stream.state)
        wdoc, warr = self.sensors.state_parts()
        doc = {
            "stream": sdoc,
            "sensors": wdoc,
            "judge": self.judge.state_dict(),
            "window": self.window,
            "runs": self.runs,
            "last_end_s": self.last_end_s,
            "last_end_abs_s": self.last_end_abs_s,
            "speed_low": self.speed_low,
            "frames_lost": self.frames_lost,
            "t0_s": self.t0_s,
            "operator": {**self.operator.to_dict(), "targets": self._targets()},
        }
        return Checkpoint(self.source_id, self.position, doc, pack_arrays({**sarr, **warr}))

    def _targets(self) -> list[str]:
        """What ``epicycle bypass`` may name (empty until the rule groups are known)."""
        groups = self.judge.known_groups()
        if not groups:
            return []
        names = {g.rule.name for g in groups.values()} | {g.rule.component for g in groups.values()}
        return sorted(names | set(groups))

    def restore(self, cp: Checkpoint, *, live: bool = False) -> None:
        """Resume from a checkpoint.

        A finite source resumes exactly: stream state, sensor chunks and position. A live
        source cannot replay what it sent while the daemon was down: the windows and sensor
        chunks start afresh on its new clock, the decisions, overrides, window and block
        numbering go on, and the first block reports the downtime as a ``stream_gap``.
        """
        arrays = unpack_arrays(cp.arrays)
        doc = cp.state
        self.position = cp.position
        self.sensors.restore(doc["sensors"], arrays)
        if live:
            self.sensors.reset_time()
            end, t0 = doc["last_end_s"], doc["t0_s"]
            self._resume_gap = {
                "stream_end_s": None if end is None or t0 is None else end - t0,
                "end_abs_s": doc.get("last_end_abs_s"),
                "checkpoint_wall_s": cp.t_wall_ns / 1e9 if cp.t_wall_ns else None,
            }
        else:
            self.stream = IndicatorStream(
                self.cfg, self.settings.window, state=stream_state_from(doc["stream"], arrays)
            )
            self.last_end_s = doc["last_end_s"]
            self.last_end_abs_s = doc.get("last_end_abs_s")
            self.t0_s = doc["t0_s"]
            self.frames_lost = int(doc.get("frames_lost", 0))
        self.judge = StreamJudge(self.judge.rules, self.judge.baseline, doc["judge"])
        self.operator = OperatorState.from_dict(doc.get("operator"))
        if "operator" not in doc:  # a checkpoint from before the overrides: all announced
            self.operator.announced = dict(self.judge.reported())
        self.window = int(doc["window"])
        self.runs = int(doc.get("runs", 0))
        self.speed_low = bool(doc["speed_low"])

    def _restart_gap(self, block: Recording, start: float, position: int) -> Event:
        """The downtime of a restarted live source, as a ``stream_gap`` at its first block.

        Measured on the source's absolute clock (block start times) when both sides have
        one, else on the wall clock from the last checkpoint (``clock`` says which). Stream
        time goes on across the gap, so event times stay monotonic.
        """
        info, self._resume_gap = self._resume_gap or {}, None
        abs_start = _abs_time(block, start)
        end_abs, wall = info.get("end_abs_s"), info.get("checkpoint_wall_s")
        if abs_start is not None and end_abs is not None:
            gap, clock = abs_start - float(end_abs), "source"
        else:
            duration = max(c.duration_s for c in block.channels.values())
            gap, clock = time.time() - duration - float(wall or time.time()), "wall"
        gap = max(gap, 0.0)
        prev = info.get("stream_end_s")
        self.t0_s = start - ((prev or 0.0) + gap)
        return self.system(
            "stream_gap",
            position,
            {
                "gap_s": gap,
                "from_s": prev,
                "clock": clock,
                "reason": "live source restarted: the data sent while the daemon was down are lost",
                "stream_state": "restarted: windows and sensor chunks start afresh here; "
                "decisions, overrides and numbering go on",
            },
            t_s=start,
            value=gap,
        )


def _abs_time(block: Recording, t_s: float) -> float | None:
    """Seconds since the epoch of recording time ``t_s`` (None without a start time)."""
    return None if block.start_time is None else block.start_time.timestamp() + t_s
