"""What ``epicycle view`` shows of one recorded file, as viewer-neutral updates.

Order map and order spectrum follow the report's plotting convention
(:mod:`epicycle.apps.plot_convention`: dB re the map's maximum over a fixed 60 dB range,
viridis, peak-held order columns, kinematic orders labelled). The map grows frame by frame;
rerun cannot append to an image, so each map update re-logs the whole image, and the number
of updates is set by the ``--save`` size budget.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pandas as pd

from epicycle.apps import plot_convention as pc
from epicycle.apps.orders import OrdersResult
from epicycle.apps.viewer.updates import Curve, Event, MapImage, Marks, Series, Stamp, Update
from epicycle.core import SpeedProfile
from epicycle.kinematics import GearTrain

#: Default size budget of a saved .rrd, bytes (issue #16: about 200 MB).
SAVE_BUDGET_BYTES = 200 * 1024 * 1024
#: Speed rows per second of recording.
SPEED_RATE_HZ = 10.0
#: Indicators shown per average when present (RMS, FM4, NA4 and the fault-order level).
INDICATOR_SUFFIXES = ("rms", "fm4", "na4", "fault_db")
#: Averages whose indicators are shown (carrier TSA, each planet, sun).
INDICATOR_PREFIXES = ("tsa", *(f"planet{n}" for n in range(1, 10)), "sun")
#: Depth code of the map floor (0 means "no data yet" and is drawn transparent).
_DEPTH_TOP = 65535


@dataclass(frozen=True)
class Trend:
    """One indicator trend, a value per window, with its alert and alarm levels if judged."""

    name: str
    values: np.ndarray
    alert: np.ndarray | None = None
    alarm: np.ndarray | None = None

    @property
    def path(self) -> str:
        """Entity path (``hi:sun`` → ``/indicators/hi_sun``)."""
        return "/indicators/" + self.name.replace(":", "_").replace("/", "_")


@dataclass(frozen=True)
class ViewPlan:
    """Row counts the updates will produce (also what the tests read back)."""

    map_updates: int
    map_rows: int
    map_columns: int
    indicators: tuple[str, ...]
    windows: int
    events: int


def carrier_mrev(profile: SpeedProfile, train: GearTrain | None, t_s: np.ndarray) -> np.ndarray:
    """Carrier angle since the profile's start, integer milli-revolutions."""
    ratio = abs(train.ratio("carrier", profile.shaft)) if train is not None else 1.0
    rev = (profile.angle_at(t_s) - profile.angle_at(profile.t_start_s)) * ratio
    return np.rint(np.abs(rev) * 1000.0).astype(np.int64)


def map_update_count(rows: int, columns: int, budget_bytes: int) -> int:
    """Map updates that fit the budget (each re-logs a rows × columns uint16 image)."""
    per_image = max(1, rows * columns * 2)
    return int(max(1, min(rows, budget_bytes // (2 * per_image))))


def indicator_names(table: pd.DataFrame) -> tuple[str, ...]:
    """Indicator columns of ``table`` the view plots."""
    return tuple(
        c
        for c in table.columns
        if c.partition("_")[0] in INDICATOR_PREFIXES
        and c.partition("_")[2] in INDICATOR_SUFFIXES
        and pd.api.types.is_numeric_dtype(table[c])
    )


def table_trends(table: pd.DataFrame) -> list[Trend]:
    """Trends of the :func:`indicator_names` columns of ``table``, without levels."""
    return [Trend(n, table[n].to_numpy(dtype=np.float64)) for n in indicator_names(table)]


def plan(
    result: OrdersResult,
    table: pd.DataFrame,
    trends: list[Trend],
    n_events: int,
    budget_bytes: int,
) -> ViewPlan:
    """Row counts of :func:`updates` for these inputs.

    Parameters
    ----------
    result : OrdersResult
        Orders of the recording.
    table : DataFrame
        Indicator table.
    trends : list of Trend
        Indicator trends.
    n_events : int
        Event-log rows.
    budget_bytes : int
        Size budget of the order-map images, bytes.
    """
    omap = result.order_map
    rows = 0 if omap is None else omap.rpm.size
    cols = 0 if omap is None else pc.peak_hold_columns(omap.orders, omap.amplitude)[0].size
    n_up = 0 if omap is None else map_update_count(rows, cols, budget_bytes)
    return ViewPlan(n_up, rows, cols, tuple(t.path for t in trends), len(table), n_events)


def updates(
    result: OrdersResult,
    train: GearTrain | None,
    table: pd.DataFrame,
    trends: list[Trend],
    events: list[tuple[str, str]],
    *,
    budget_bytes: int = SAVE_BUDGET_BYTES,
) -> Iterator[Update]:
    """Every update of the view of one recording, in recording-time order per entity.

    Parameters
    ----------
    result : OrdersResult
        Speed profile, order spectrum and order map of the recording.
    train : GearTrain, optional
        Gear train (order marks; ``None`` in generic mode).
    table : DataFrame
        Indicator table (one row per window, ``t_end_s`` column).
    trends : list of Trend
        Indicator trends, one value per row of ``table``.
    events : list of (level, text)
        Event-log rows, logged at the end of the recording.
    budget_bytes : int
        Size budget of the order-map images, bytes.
    """
    prof = result.profile
    yield from _speed(prof, train)
    omap = result.order_map
    if omap is not None:
        orders, amp = pc.peak_hold_columns(omap.orders, omap.amplitude)
        db, lo, _ = pc.db_re_max(amp)
        top = float(orders[-1]) if orders.size else 0.0
        marks = pc.kinematic_marks(train, prof.shaft, top) if train is not None else []
        marks = pc.merge_close(marks, 0.01 * top) if marks else []
        cols = np.interp([m.order for m in marks], orders, np.arange(orders.size))
        labels = tuple(m.label for m in marks)
        rows = omap.rpm.size
        yield Marks("/orders/map/marks", cols, labels, 0.0, float(rows))
        yield Marks("/orders/spectrum/marks", np.array([m.order for m in marks]), labels, 0.0, -lo)
        meter = (_DEPTH_TOP - 1) / -lo
        code = np.where(np.isnan(db), 0, 1 + np.rint((db - lo) * meter)).astype(np.uint16)
        image = np.zeros((rows, orders.size), dtype=np.uint16)
        n_up = map_update_count(rows, orders.size, budget_bytes)
        ends = np.unique(np.rint(np.linspace(1, rows, n_up)).astype(int))
        done = 0
        mrev = carrier_mrev(prof, train, omap.time_s)
        for end in ends:
            # rpm (time) upwards: frame i fills row rows-1-i
            image[rows - end : rows - done] = code[done:end][::-1]
            done = end
            stamp = Stamp(float(omap.time_s[end - 1]), int(mrev[end - 1]))
            yield MapImage("/orders/map", stamp, image.copy(), meter)
            yield Curve("/orders/spectrum", stamp, orders, -np.nan_to_num(db[end - 1], nan=lo))
    yield from _indicators(prof, train, table, trends)
    t_end = prof.t_end_s
    stamp = Stamp(t_end, int(carrier_mrev(prof, train, np.array([t_end]))[0]))
    for level, text in events:
        yield Event("/events", stamp, text, level)


def _speed(prof: SpeedProfile, train: GearTrain | None) -> Iterator[Update]:
    n = max(2, math.ceil((prof.t_end_s - prof.t_start_s) * SPEED_RATE_HZ))
    t = np.linspace(prof.t_start_s, prof.t_end_s, n)
    mrev = carrier_mrev(prof, train, t)
    stamps = tuple(Stamp(float(a), int(b)) for a, b in zip(t, mrev, strict=True))
    yield Series("/speed/rpm", stamps, np.abs(prof.rpm_at(t)))
    yield Series("/speed/quality", stamps[:1], np.array([float(prof.quality)]))


def _indicators(
    prof: SpeedProfile, train: GearTrain | None, table: pd.DataFrame, trends: list[Trend]
) -> Iterator[Update]:
    if table.empty or "t_end_s" not in table:
        return
    t = table["t_end_s"].to_numpy(dtype=np.float64)
    mrev = carrier_mrev(prof, train, t)
    stamps = tuple(Stamp(float(a), int(b), i) for i, (a, b) in enumerate(zip(t, mrev, strict=True)))
    for tr in trends:
        # NaN (gated window) stays NaN: the trend draws a gap
        yield Series(tr.path, stamps, tr.values)
        if tr.alert is not None:
            yield Series(tr.path + "/alert", stamps, tr.alert)
        if tr.alarm is not None:
            yield Series(tr.path + "/alarm", stamps, tr.alarm)
