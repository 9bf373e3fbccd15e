"""Monitor events: the record, its deterministic id and the Event JSON of docs/architecture.md.

An event id is ``sha256(machine, source identity, key, window, from, to)[:32]`` — never wall
time — so replaying the same source into the same database yields the same ids and
``INSERT OR IGNORE`` drops the duplicates of a resumed run (the outbox pattern of
at-least-once delivery; consumers de-duplicate by id).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import math
from dataclasses import dataclass, field
from typing import Any

LEVELS = ("healthy", "alert", "alarm")


def event_id(machine: str, source_id: str, key: str, window: int, a: object, b: object) -> str:
    """Deterministic id of one transition (32 hex digits).

    Parameters
    ----------
    machine : str
        Machine name.
    source_id : str
        Identity of the data source (:func:`~epicycle.apps.monitor.daemon.source_identity`).
    key : str
        What the event is about (e.g. ``"kind:group"`` of a level transition, or a system
        event kind).
    window : int
        Window index, or the position/counter that orders events of that key.
    a, b : object
        From and to of the transition (levels, names, …; ``""`` when unused), taken as text.

    Returns
    -------
    str
        The first 32 hex digits of the SHA-256 of the six fields joined by U+001F; no wall
        time enters it, so a replay gives the same id.
    """
    text = "\x1f".join(str(x) for x in (machine, source_id, key, window, a, b))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def file_hash(path: str | None) -> str:
    """sha256 (16 hex digits) of a file's bytes; '' without a file."""
    if not path:
        return ""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class Event:
    """One machine or system event (columns of the ``events`` table)."""

    id: str
    stream: str  # machine | system
    kind: str
    window: int | None = None
    stream_time_s: float | None = None
    level: str | None = None
    component: str | None = None
    planet: int | None = None
    rule: str | None = None
    indicator: str | None = None
    value: float | None = None
    threshold: float | None = None
    payload: dict[str, Any] = field(default_factory=dict)


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def wall_iso(t_wall_ns: int) -> str:
    """ISO 8601 UTC of a wall time in ns."""
    return dt.datetime.fromtimestamp(t_wall_ns / 1e9, tz=dt.UTC).isoformat()


def to_json(row: dict[str, Any]) -> dict[str, Any]:
    """Event JSON (docs/architecture.md) of an ``events`` row, plus ``seq``, ``rule``, details."""
    import json

    out = {
        "id": row["event_id"],
        "stream": row["stream"],
        "kind": row["kind"],
        "level": row["level"],
        "component": row["component"],
        "planet": row["planet"],
        "indicator": row["indicator"],
        "value": _finite(row["value"]),
        "threshold": _finite(row["threshold"]),
        "stream_time_s": _finite(row["t_stream_s"]),
        "wall_time": wall_iso(int(row["t_wall_ns"])),
        "window": row["window_index"],
        "config_hash": row["config_hash"],
        "baseline_hash": row["baseline_hash"],
        "seq": row["seq"],
        "rule": row["rule"],
        "capture_id": row["capture_id"],
    }
    out["details"] = json.loads(row["payload_json"] or "{}")
    return out
