"""``epicycle orders``: speed profile, order spectrum and order map of one recording.

JSON output follows docs/architecture.md "Orders JSON"; ``--png`` draws speed, order spectrum and
order map. The analysis lives in :mod:`epicycle.apps.orders`, imported only when the command
runs, so that the CLI starts without loading scipy.signal.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from epicycle.config import load_config
from epicycle.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``orders`` subcommand."""
    p = sub.add_parser("orders", help="speed profile, order spectrum and order map of a file")
    p.add_argument("file", help="recording (any supported format)")
    p.add_argument("--config", required=True, help="gearbox config (TOML)")
    p.add_argument("--shaft", default=None, help="reference shaft (default: the tacho's)")
    p.add_argument("--max-order", type=float, default=None, help="highest order (default 3×GMF)")
    p.add_argument("--channel", default=None, help="vibration channel (default: first sensor)")
    p.add_argument("--json", action="store_true", help="print the Orders JSON object")
    p.add_argument("--png", default=None, help="write a figure to this PNG file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Read the file, compute the orders report, print JSON or a summary, draw the PNG."""
    from epicycle.acquisition import read
    from epicycle.apps.orders import analyse_orders, draw_png, format_summary

    cfg = load_config(args.config)
    if args.max_order is not None and not (math.isfinite(args.max_order) and args.max_order > 0):
        raise ConfigError("--max-order", f"must be a positive number, got {args.max_order}")
    rec = read(args.file, config=cfg)
    result = analyse_orders(
        rec, cfg, shaft=args.shaft, max_order=args.max_order, channel=args.channel
    )
    report = result.to_json_dict(str(args.file))
    if args.json:
        print(json.dumps(report))
    else:
        print(format_summary(report))
    if args.png:
        draw_png(result, Path(args.png))
    return 0
