"""``epicycle ack DB EVENT_ID [--by NAME]``: acknowledge a latched alert or alarm.

The request goes into the database; the running (or next) monitor applies it to the rule's
decision state and records an ``acknowledged`` event (the latch clears once the level is
healthy, as a plant's alarm reset does).
"""

from __future__ import annotations

import argparse
import getpass
import json
from pathlib import Path
from typing import Any

from epicycle.errors import EpicycleError


def register(sub: Any) -> None:
    """Add the ``ack`` subcommand."""
    p = sub.add_parser("ack", help="acknowledge a latched alarm of the monitor")
    p.add_argument("db", type=Path, help="SQLite events database")
    p.add_argument("event_id", help="id of an alert_raised / alarm_raised event")
    p.add_argument("--by", default=None, help="who acknowledges (default: the user)")
    p.add_argument("--comment", default="", help="free text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Queue the acknowledgement."""
    from epicycle.apps.monitor import store

    con = store.connect(args.db, create=False)
    try:
        ev = store.event_by_id(con, args.event_id)
        if ev is None:
            raise EpicycleError(f"{args.db}: no event with id {args.event_id!r}")
        if ev["kind"] not in ("alert_raised", "alarm_raised"):
            raise EpicycleError(
                f"{args.db}: event {args.event_id} is a {ev['kind']!r}, not a raised alert/alarm"
            )
        by = args.by or getpass.getuser()
        req = store.request_ack(con, args.event_id, by, args.comment)
    finally:
        con.close()
    print(
        json.dumps(
            {
                "ack_request": req,
                "event_id": args.event_id,
                "by": by,
                "rule": ev["rule"],
                "status": "queued for the monitor",
            }
        )
    )
    return 0
