"""``epicycle monitor``: the streaming monitoring daemon's command line."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

log = logging.getLogger("epicycle.monitor")


def register(sub: Any) -> None:
    """Add the ``monitor`` subcommand."""
    p = sub.add_parser(
        "monitor",
        help="streaming monitoring daemon (events in SQLite, JSONL/MQTT, /health, /metrics)",
        description="Watch a stream (can://, replay://FILE?rate=R, mcap://FILE[?follow=1]); "
        "a replay or finished mcap:// source ends the run (exit 0). Restarted on the same "
        "--events database and source, it resumes from its checkpoint.",
    )
    p.add_argument("--source", required=True, help="stream URI")
    p.add_argument("--config", required=True, type=Path, help="gearbox config TOML")
    p.add_argument("--events", required=True, type=Path, help="SQLite events database")
    p.add_argument("--baseline", type=Path, help="baseline JSON")
    p.add_argument("--rules", type=Path, help="rules TOML (default: shipped rules)")
    p.add_argument("--record", type=Path, metavar="DIR", help="capture folder (MCAP)")
    p.add_argument(
        "--record-mode", default="on-event", choices=("always", "on-event", "on-event+background")
    )
    p.add_argument("--pre-s", type=float, default=10.0, help="seconds kept before an event")
    p.add_argument("--post-s", type=float, default=10.0, help="seconds kept after an event")
    p.add_argument("--record-budget-mb", type=float, default=1024.0, help="FIFO budget of captures")
    p.add_argument("--capture-s", type=float, default=600.0, help="file length in always mode")
    p.add_argument("--http", metavar="127.0.0.1:PORT", help="serve /health and /metrics")
    p.add_argument("--mqtt", metavar="HOST:PORT", help="publish to an MQTT 5 broker")
    p.add_argument("--machine", default="gearbox", help="machine name (ids, MQTT topics)")
    p.add_argument("--jsonl", type=Path, help="JSONL event file (default: EVENTS with .jsonl)")
    p.add_argument("--window-revs", type=int, help="carrier revolutions per window")
    p.add_argument("--hop-revs", type=int, help="revolutions between windows")
    p.add_argument("--stall-s", type=float, default=10.0, help="/health 503 after this silence")
    p.add_argument(
        "--view",
        nargs="?",
        const="9876",
        metavar="PORT|URL",
        help="live rerun view (extra `viewer`): served on 127.0.0.1:PORT (default 9876), or "
        "sent to a running viewer's gRPC URL; it drops and counts, never blocks processing",
    )
    p.add_argument("--plain-logs", action="store_true", help="human log lines instead of JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the daemon from parsed arguments."""
    from epicycle.apps.monitor.daemon import MonitorOptions, run_monitor
    from epicycle.apps.monitor.ops import use_json_logs
    from epicycle.apps.monitor.recorder import RecordSettings

    if not args.plain_logs:
        use_json_logs()
    logging.getLogger("epicycle").setLevel(min(logging.getLogger().level, logging.INFO))
    record = None
    if args.record is not None:
        record = RecordSettings(
            args.record,
            args.record_mode,
            args.pre_s,
            args.post_s,
            args.record_budget_mb,
            args.capture_s,
        )
    viewer = _viewer(args) if args.view else None
    opts = MonitorOptions(
        source=args.source,
        config=args.config,
        events=args.events,
        baseline=args.baseline,
        rules=args.rules,
        record=record,
        http=args.http,
        mqtt=args.mqtt,
        machine=args.machine,
        jsonl=args.jsonl,
        window_revs=args.window_revs,
        hop_revs=args.hop_revs,
        stall_s=args.stall_s,
        consumers=[viewer.queue] if viewer is not None else [],
    )
    try:
        summary = run_monitor(opts)
    finally:
        if viewer is not None:
            reached = viewer.close()
            log.info("viewer: %s%s", viewer.summary(), "" if reached else " (viewer not reached)")
    log.info(
        "monitor done: %d blocks, %d windows, %.1f s of stream in %.1f s",
        summary.blocks,
        summary.windows,
        summary.stream_s,
        summary.elapsed_s,
    )
    return 0


def _viewer(args: argparse.Namespace) -> Any:
    """The live view fed through the daemon's consumer queue (``--view PORT|URL``); the
    daemon hands it the baseline and rules it judges with (its first consumer item).
    """
    from epicycle.apps.viewer.stream import start_live_view
    from epicycle.config import load_config

    cfg = load_config(args.config)
    target = str(args.view)
    if target.isdigit():
        return start_live_view(cfg, serve=int(target))
    return start_live_view(cfg, connect=target)
