"""Operations glue: JSON log lines, systemd notify, resident memory.

systemd's notify protocol is one datagram to ``$NOTIFY_SOCKET`` (an abstract socket when it
starts with ``@``); ``READY=1``, ``WATCHDOG=1``, ``STATUS=…``, ``STOPPING=1`` (sd_notify(3)).
It is ten lines of stdlib, so no dependency.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import time
from typing import Any

_FIELDS = ("event_id", "rule", "window", "source", "kind")


class JsonFormatter(logging.Formatter):
    """One JSON object per log line: ts, level, logger, msg and known extra fields."""

    def format(self, record: logging.LogRecord) -> str:
        """The record as one JSON line."""
        out: dict[str, Any] = {
            "ts": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
            + f".{int(record.msecs):03d}Z",
            "level": record.levelname,
            "logger": record.name,
            "msg": record.getMessage(),
        }
        for key in _FIELDS:
            if hasattr(record, key):
                out[key] = getattr(record, key)
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def use_json_logs() -> None:
    """Switch every root handler (stderr) to :class:`JsonFormatter`."""
    root = logging.getLogger()
    if not root.handlers:
        logging.basicConfig()
    for h in root.handlers:
        h.setFormatter(JsonFormatter())


def sd_notify(message: str) -> bool:
    """Send ``message`` to systemd's notify socket; False when not run under systemd."""
    addr = os.environ.get("NOTIFY_SOCKET")
    if not addr:
        return False
    if addr.startswith("@"):
        addr = "\0" + addr[1:]
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
            s.connect(addr)
            s.sendall(message.encode())
    except OSError:
        return False
    return True


def watchdog_interval_s() -> float | None:
    """Half the systemd watchdog period (``WATCHDOG_USEC``), s; None without a watchdog."""
    usec = os.environ.get("WATCHDOG_USEC")
    try:
        return int(usec) / 2e6 if usec else None
    except ValueError:
        return None


def rss_bytes() -> int:
    """Resident set size of this process, bytes (Linux ``/proc/self/statm``; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0
