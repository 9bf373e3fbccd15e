"""The streaming monitoring daemon (``epicycle monitor``): see :mod:`.daemon`."""

from epicycle.apps.monitor.daemon import MonitorOptions, RunSummary, run_monitor
from epicycle.apps.monitor.hooks import DropQueue

__all__ = ["DropQueue", "MonitorOptions", "RunSummary", "run_monitor"]
