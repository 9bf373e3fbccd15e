"""Viewer updates (no rerun here) and the bounded queue between producer and rerun thread.

The producer must never wait on the viewer when it is a live pipeline: rerun 0.41's
``log()`` blocks when the viewer lags (research/daemon-viewer.md §2). The queue therefore
keeps at most ``maxsize`` light updates, keeps only the latest pending *heavy* update per
entity (an order-map image supersedes the one before it), and counts what it drops.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from epicycle.core import FloatArray


@dataclass(frozen=True)
class Stamp:
    """Where an update sits on the three timelines.

    ``time_s`` is the recording's clock (s), ``carrier_mrev`` the carrier angle in integer
    milli-revolutions, ``window`` the indicator window index (``None`` off that timeline).
    """

    time_s: float
    carrier_mrev: int
    window: int | None = None


@dataclass(frozen=True)
class MapImage:
    """A dB image (order map, spectrogram): uint16 depth = (dB + range) · ``meter`` (0 = no
    data yet), with labelled row ticks (pixel row, label) drawn at ``path/rows`` beside it.
    """

    path: str
    stamp: Stamp
    depth: np.ndarray
    meter: float
    row_ticks: tuple[FloatArray, tuple[str, ...]] | None = None
    heavy: bool = True


@dataclass(frozen=True)
class Curve:
    """A 2-D polyline (spectrum) drawn in a 2-D view: x and y in view units."""

    path: str
    stamp: Stamp
    x: FloatArray
    y: FloatArray
    heavy: bool = True


@dataclass(frozen=True)
class Marks:
    """Labelled vertical lines at ``x`` from ``y0`` to ``y1`` (order marks); static unless
    ``stamp`` (they follow an image whose height changes).
    """

    path: str
    x: FloatArray
    labels: tuple[str, ...]
    y0: float
    y1: float
    stamp: Stamp | None = None
    heavy: bool = False


@dataclass(frozen=True)
class Ticks:
    """Static labelled points (axis ticks of an image): pixel ``x``, ``y`` and their labels."""

    path: str
    x: FloatArray
    y: FloatArray
    labels: tuple[str, ...]
    heavy: bool = False


@dataclass(frozen=True)
class Bars:
    """A bar chart with a real x axis (an average over one revolution against teeth)."""

    path: str
    stamp: Stamp
    values: FloatArray
    abscissa: FloatArray
    heavy: bool = True


@dataclass(frozen=True)
class State:
    """A component's state from ``stamp`` on (``healthy``, ``alert``, ``alarm``, …)."""

    path: str
    stamp: Stamp
    state: str
    heavy: bool = False


@dataclass(frozen=True)
class Stamps:
    """Many rows' places on the timelines, as arrays (``window`` ``None``: off that timeline)."""

    time_s: FloatArray
    carrier_mrev: np.ndarray
    window: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.time_s.size)

    def __getitem__(self, key: slice) -> Stamps:
        w = None if self.window is None else self.window[key]
        return Stamps(self.time_s[key], self.carrier_mrev[key], w)

    @classmethod
    def join(cls, stamps: list[Stamp]) -> Stamps:
        """Stamps as rows (on the ``window`` timeline when every one of them is)."""
        windows = [s.window for s in stamps]
        w = None if None in windows else np.array(windows, dtype=np.int64)
        t = np.array([s.time_s for s in stamps], dtype=np.float64)
        return cls(t, np.array([s.carrier_mrev for s in stamps], dtype=np.int64), w)


@dataclass(frozen=True)
class Series:
    """Scalar rows of one entity, sent as columns (one row per stamp)."""

    path: str
    stamps: Stamps
    values: FloatArray
    heavy: bool = False


@dataclass(frozen=True)
class Event:
    """One event-log row (level: ``"INFO"``, ``"WARN"`` (alert), ``"ERROR"`` (alarm))."""

    path: str
    stamp: Stamp
    text: str
    level: str
    heavy: bool = False


Update = MapImage | Curve | Marks | Ticks | Bars | State | Series | Event


@dataclass
class DropCounts:
    """Updates dropped by the queue: heavy ones superseded, light ones refused when full."""

    heavy: int = 0
    light: int = 0


@dataclass
class UpdateQueue:
    """Bounded queue: ``maxsize`` light updates plus the latest heavy update per entity.

    ``put`` never blocks unless ``lossless`` (a recorded file written to ``--save`` must be
    complete, and there nobody waits on the producer).
    """

    maxsize: int = 1024
    lossless: bool = False
    drops: DropCounts = field(default_factory=DropCounts)
    _items: deque[Update] = field(default_factory=deque)
    _cond: threading.Condition = field(default_factory=threading.Condition)
    _closed: bool = False

    def put(self, update: Update) -> None:
        """Queue ``update``; replaces a pending heavy update of the same entity."""
        with self._cond:
            if self._closed:
                raise RuntimeError("update queue is closed")
            if self.lossless:
                while len(self._items) >= self.maxsize:
                    self._cond.wait()
            elif update.heavy:
                for i, old in enumerate(self._items):
                    if old.heavy and old.path == update.path:
                        del self._items[i]
                        self.drops.heavy += 1
                        break
            elif sum(not u.heavy for u in self._items) >= self.maxsize:
                self.drops.light += 1
                return
            self._items.append(update)
            self._cond.notify_all()

    def get(self) -> Update | None:
        """Next update, waiting for one; ``None`` once closed and drained."""
        with self._cond:
            while not self._items and not self._closed:
                self._cond.wait()
            if not self._items:
                return None
            item = self._items.popleft()
            self._cond.notify_all()
            return item

    def close(self) -> None:
        """No more puts; ``get`` drains what is left, then returns ``None``."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
