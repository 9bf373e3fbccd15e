"""``epicycle view FILE --config C (--save out.rrd | --connect URL)``: a recording in rerun.

Analysis (orders, indicators, diagnosis) runs first; the updates then pass through the
bounded queue of :mod:`epicycle.apps.viewer.updates` to the rerun thread of
:mod:`epicycle.apps.viewer.rerun_sink`. Needs the ``viewer`` extra (rerun-sdk 0.41).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from epicycle.config import load_config
from epicycle.errors import ConfigError

#: Carrier revolutions per indicator window without a baseline (one trend point each).
WINDOW_REVS = 2


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``view`` subcommand."""
    p = sub.add_parser("view", help="show a recording's order map, speed, indicators in rerun")
    p.add_argument("file", help="recording (any supported format)")
    p.add_argument("--config", required=True, help="gearbox config (TOML)")
    p.add_argument(
        "--baseline", default=None, help="healthy baseline JSON (rules, limits and events)"
    )
    p.add_argument("--rules", default=None, help="rules TOML (default: shipped rules)")
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--save", default=None, help="write an .rrd file")
    out.add_argument("--connect", default=None, help="gRPC URL of a running rerun viewer")
    p.add_argument(
        "--save-budget-mb", type=float, default=200.0, help="size budget of the order map, MB"
    )
    p.set_defaults(func=run)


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


def run(args: argparse.Namespace) -> int:
    """Analyse the file, stream its view into rerun, print what was sent."""
    from epicycle.acquisition import read
    from epicycle.apps.orders import analyse_orders
    from epicycle.apps.viewer import content
    from epicycle.apps.viewer.rerun_sink import RerunSink
    from epicycle.apps.viewer.updates import UpdateQueue
    from epicycle.kinematics import GearTrain
    from epicycle.pipeline.indicator_table import indicators
    from epicycle.rules import diagnose, load_baseline, load_rules
    from epicycle.rules.diagnosis import judged_series
    from epicycle.rules.extract import extract_indicators
    from epicycle.rules.sensor_health import blocked_sensors, check_recording

    if not args.save_budget_mb > 0:
        raise ConfigError("--save-budget-mb", f"must be positive, got {args.save_budget_mb}")
    cfg = load_config(args.config)
    rec = read(args.file, config=cfg)
    result = analyse_orders(rec, cfg)
    train = GearTrain.from_config(cfg) if cfg.gearbox is not None else None
    if args.baseline:
        # the baseline's own windows and settings, so trends and events match its levels
        base = load_baseline(args.baseline)
        table = extract_indicators(rec, cfg, base)
        rules = load_rules(args.rules) if args.rules else load_rules()
        diag = diagnose(rec, cfg, baseline=base, rules=rules, table=table)
        events = events_of(diag, diag.sensor_findings)
        bad = blocked_sensors(list(diag.sensor_findings))
        trends = [
            content.Trend(j.name, j.values, j.alert, j.alarm)
            for j in judged_series(table, base, rules, bad)
        ]
    else:
        table = (
            extract_indicators(rec, cfg)
            if train is None
            else indicators(rec, cfg, speed=result.profile, window_revs=WINDOW_REVS)
        )
        events = events_of(None, check_recording(rec, cfg))
        trends = content.table_trends(table)
    budget = int(args.save_budget_mb * 1024 * 1024)
    plan = content.plan(result, table, trends, len(events), budget)
    queue = UpdateQueue(lossless=True)
    sink = RerunSink(
        queue,
        save=Path(args.save) if args.save else None,
        connect=args.connect,
        indicator_paths=list(plan.indicators),
    )
    try:
        for u in content.updates(result, train, table, trends, events, budget_bytes=budget):
            queue.put(u)
    finally:
        sink.close()
    where = args.save or args.connect
    print(
        f"view: {plan.map_updates} order-map updates ({plan.map_rows}×{plan.map_columns}), "
        f"{len(plan.indicators)} indicators × {plan.windows} windows, {plan.events} events "
        f"→ {where}; dropped {queue.drops.heavy + queue.drops.light}"
    )
    if args.save:
        print(f"open with: rerun {args.save}")
    return 0
