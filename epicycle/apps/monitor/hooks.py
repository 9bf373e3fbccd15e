"""Bounded, drop-counting queues between the processing thread and its consumers.

Publishers, the recorder and a viewer consume what processing produces but may never block it
(rerun-sdk 0.41's ``log()`` blocks when its viewer lags; research/daemon-viewer.md §0.3). A
:class:`DropQueue` has a fixed capacity; :meth:`DropQueue.offer` never waits: when full it
drops the *oldest* item and counts it, so a slow consumer sees the latest data and the daemon
reports exactly how much it missed.
"""

from __future__ import annotations

import collections
import threading
from typing import Any


class DropQueue:
    """Fixed-capacity queue whose producer never blocks (drops and counts the oldest).

    Parameters
    ----------
    name : str
        Consumer name (metrics label).
    maxsize : int
        Capacity in items.
    """

    def __init__(self, name: str, maxsize: int = 256) -> None:
        if maxsize < 1:
            raise ValueError(f"DropQueue {name}: maxsize must be >= 1")
        self.name = name
        self.maxsize = maxsize
        self.dropped = 0
        self._items: collections.deque[Any] = collections.deque()
        self._cond = threading.Condition()
        self.closed = False

    def offer(self, item: Any) -> bool:
        """Add ``item`` without waiting; False when an older item had to be dropped."""
        with self._cond:
            full = len(self._items) >= self.maxsize
            if full:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
            self._cond.notify()
            return not full

    def get(self, timeout_s: float | None = None) -> Any | None:
        """Next item, or None after ``timeout_s`` or once closed and empty."""
        with self._cond:
            if not self._items and not self.closed:
                self._cond.wait(timeout_s)
            return self._items.popleft() if self._items else None

    def close(self) -> None:
        """No more items will come (consumers drain what is left, then get None)."""
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def __len__(self) -> int:
        return len(self._items)
