"""``epicycle view FILE --config C (--save out.rrd | --connect URL)``: a recording in rerun.

The work is :func:`epicycle.apps.viewer.session.view_recording`. Needs the ``viewer`` extra
(rerun-sdk 0.41).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from epicycle.config import load_config
from epicycle.errors import ConfigError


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


def run(args: argparse.Namespace) -> int:
    """Read the file, stream its view into rerun, print what was sent."""
    from epicycle.acquisition import read
    from epicycle.apps.viewer.session import view_recording
    from epicycle.rules import load_baseline, load_rules

    if not args.save_budget_mb > 0:
        raise ConfigError("--save-budget-mb", f"must be positive, got {args.save_budget_mb}")
    cfg = load_config(args.config)
    rec = read(args.file, config=cfg)
    base = load_baseline(args.baseline) if args.baseline else None
    rules = load_rules(args.rules) if args.rules else load_rules()
    summary = view_recording(
        rec,
        cfg,
        baseline=base,
        rules=rules,
        save=Path(args.save) if args.save else None,
        connect=args.connect,
        budget_bytes=int(args.save_budget_mb * 1024 * 1024),
    )
    print(f"view: {summary} → {args.save or args.connect}")
    if args.save:
        print(f"open with: rerun {args.save}")
    return 0
