"""The streaming monitoring daemon (``epicycle monitor``): see :mod:`.daemon`.

Names are imported on first use, so building the CLI parser (``.cmd``) stays light.
"""

from __future__ import annotations

from typing import Any

__all__ = ["DropQueue", "MonitorOptions", "RunSummary", "run_monitor"]


def __getattr__(name: str) -> Any:
    if name == "DropQueue":
        from epicycle.apps.monitor.hooks import DropQueue

        return DropQueue
    if name in ("MonitorOptions", "RunSummary", "run_monitor"):
        from epicycle.apps.monitor import daemon

        return getattr(daemon, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
