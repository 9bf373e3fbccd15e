"""``epicycle events DB [--since S] [--json]``: the monitor's events, oldest first."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    """Add the ``events`` subcommand."""
    p = sub.add_parser("events", help="list the monitor's events (Event JSON)")
    p.add_argument("db", type=Path, help="SQLite events database of `epicycle monitor`")
    p.add_argument("--since", help="after sequence number N, or from an ISO 8601 time")
    p.add_argument("--json", action="store_true", help="Event JSON list")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the events."""
    from epicycle.apps.monitor import store
    from epicycle.apps.monitor.events import to_json

    con = store.connect(args.db, create=False)
    try:
        rows = [to_json(r) for r in store.events(con, args.since)]
    finally:
        con.close()
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for e in rows:
        what = " ".join(
            str(x) for x in (e["component"], e["planet"], e["indicator"]) if x not in (None, "")
        )
        t = "" if e["stream_time_s"] is None else f"t={e['stream_time_s']:.2f}s"
        print(
            f"{e['seq']:6d} {e['wall_time'][:19]} {e['stream']:7s} {e['kind']:18s} "
            f"{e['level'] or '':7s} {what} {t} id={e['id']}"
        )
    return 0
