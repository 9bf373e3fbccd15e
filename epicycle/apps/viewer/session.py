"""One recording into rerun: orders, indicators, diagnosis, then the updates through the queue.

Analysis runs first; the updates then pass through the bounded queue of
:mod:`epicycle.apps.viewer.updates` to the rerun thread of
:mod:`epicycle.apps.viewer.rerun_sink`. A recorded file is sent lossless (nobody waits on
the producer); the queue still counts drops.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from epicycle.apps.viewer import content
from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.rules.ruleset import RuleSet

#: Carrier revolutions per indicator window without a baseline (one trend point each).
WINDOW_REVS = 2


@dataclass(frozen=True)
class ViewSummary:
    """What was sent: the plan's row counts and the queue's drops."""

    plan: content.ViewPlan
    dropped: int

    def __str__(self) -> str:
        p = self.plan
        return (
            f"{p.map_updates} order-map updates ({p.map_rows}×{p.map_columns}), "
            f"{len(p.indicators)} indicators × {p.windows} windows, {p.events} events; "
            f"dropped {self.dropped}"
        )


def events_of(diag: Any | None, sensor: Any) -> list[tuple[str, str]]:
    """Event-log rows: the verdict (or why there is none), each finding, each sensor finding."""
    if diag is None:
        rows = [("INFO", "no baseline: rules not evaluated (give --baseline B.json)")]
    else:
        rows = [("INFO", f"verdict: {diag.verdict}")]
    for f in diag.findings if diag is not None else ():
        level = "ERROR" if f.severity == "alarm" else "WARN"
        planet = f" planet {f.planet}" if f.planet is not None else ""
        rows.append(
            (
                level,
                f"{f.severity}: {f.component}{planet} {f.indicator}={f.value:.4g} "
                f"(limit {f.threshold:.4g})",
            )
        )
    for s in sensor:
        rows.append(
            ("WARN", f"sensor {s.channel}: {s.check} = {s.value:.4g} (limit {s.limit:.4g})")
        )
    return rows


def view_recording(
    rec: Recording,
    cfg: GearboxConfig,
    *,
    baseline: Any | None,
    rules: RuleSet,
    save: Path | None = None,
    connect: str | None = None,
    budget_bytes: int = content.SAVE_BUDGET_BYTES,
) -> ViewSummary:
    """Analyse ``rec`` and send its view to an .rrd file (``save``) or a viewer (``connect``).

    Parameters
    ----------
    rec : Recording
        The recording.
    cfg : GearboxConfig
        Its configuration.
    baseline : Baseline, optional
        Healthy baseline: trends are then the series the rules judge, with their levels, and
        the events the diagnosis' findings; without one, the pipeline's indicators in
        :data:`WINDOW_REVS`-revolution windows and the sensor findings.
    rules : RuleSet
        Decision rules.
    save, connect : Path or str, optional
        Exactly one: an .rrd file to write, or a viewer's gRPC URL.
    budget_bytes : int
        Size budget of the order-map images, bytes.
    """
    from epicycle.apps.orders import analyse_orders
    from epicycle.apps.viewer.rerun_sink import RerunSink
    from epicycle.apps.viewer.updates import UpdateQueue
    from epicycle.kinematics import GearTrain
    from epicycle.pipeline.indicator_table import indicators
    from epicycle.rules import diagnose
    from epicycle.rules.diagnosis import judged_series
    from epicycle.rules.extract import extract_indicators
    from epicycle.rules.sensor_health import blocked_sensors, check_recording

    result = analyse_orders(rec, cfg)
    train = GearTrain.from_config(cfg) if cfg.gearbox is not None else None
    if baseline is not None:
        # the baseline's own windows and settings, so trends and events match its levels
        table = extract_indicators(rec, cfg, baseline)
        diag = diagnose(rec, cfg, baseline=baseline, rules=rules, table=table)
        events = events_of(diag, diag.sensor_findings)
        bad = blocked_sensors(list(diag.sensor_findings))
        trends = [
            content.Trend(j.name, j.values, j.alert, j.alarm)
            for j in judged_series(table, baseline, rules, bad)
        ]
    else:
        table = (
            extract_indicators(rec, cfg)
            if train is None
            else indicators(rec, cfg, speed=result.profile, window_revs=WINDOW_REVS)
        )
        events = events_of(None, check_recording(rec, cfg))
        trends = content.table_trends(table)
    plan = content.plan(result, table, trends, len(events), budget_bytes)
    queue = UpdateQueue(lossless=True)
    sink = RerunSink(queue, save=save, connect=connect)
    try:
        for u in content.updates(result, train, table, trends, events, budget_bytes=budget_bytes):
            queue.put(u)
    finally:
        sink.close()
    return ViewSummary(plan, queue.drops.heavy + queue.drops.light)
