"""Pure helpers of the viewer's images: depth coding, rpm binning, rolling rows, ticks, min/max.

Shared by the view of a recorded file (:mod:`.content`) and the live view (:mod:`.live`), so
both draw the same numbers the same way (:mod:`epicycle.apps.plot_convention`: dB re the
image's maximum over a fixed 60 dB range, rpm and time upwards).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from epicycle.apps import plot_convention as pc
from epicycle.core import FloatArray

#: Largest depth code; 0 means "no data" (drawn transparent).
DEPTH_TOP = 65535
#: Largest rpm rows of an order × rpm image (bins are merged pairwise beyond it).
MAX_RPM_ROWS = 400
#: Drawn height of an image relative to its width: rerun's 2-D views draw square pixels, so
#: a map of few rows (a short run-up) has each row repeated up to about this shape.
ASPECT = 0.5


def stretch_factor(rows: int, columns: int) -> int:
    """Times each row of a rows × columns image is repeated to draw it about :data:`ASPECT`
    as high as wide (1 when it already is).
    """
    return max(1, round(ASPECT * columns / max(rows, 1)))


def stretched(depth: np.ndarray, factor: int) -> np.ndarray:
    """``depth`` with each row repeated ``factor`` times."""
    return np.repeat(depth, factor, axis=0) if factor > 1 else depth


def depth_meter(dynamic_range_db: float = pc.DYNAMIC_RANGE_DB) -> float:
    """Depth codes per dB: the range maps to codes 1 … :data:`DEPTH_TOP`."""
    return (DEPTH_TOP - 1) / dynamic_range_db


def db_re(amplitude: FloatArray, ref: float | None = None) -> FloatArray:
    """DB re ``ref`` (default: the maximum), clipped to the fixed range below 0 dB; NaN kept.

    With ``ref=None`` this is :func:`~epicycle.apps.plot_convention.db_re_max`; a fixed
    ``ref`` (the recording's maximum) keeps the colours of a growing image steady.
    """
    if ref is None:
        return pc.db_re_max(amplitude)[0]
    amp = np.asarray(amplitude, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        db = 20.0 * np.log10(np.maximum(amp, 1e-300) / max(ref, 1e-300))
    return np.where(np.isnan(amp), np.nan, np.clip(db, -pc.DYNAMIC_RANGE_DB, 0.0))


def encode_db(amplitude: FloatArray, ref: float | None = None) -> np.ndarray:
    """Amplitudes (rows × columns) as uint16 depth codes of :func:`db_re`.

    Code 0 is "no data" (NaN); 1 … :data:`DEPTH_TOP` is −60 … 0 dB, :func:`depth_meter` codes
    per dB.
    """
    db = db_re(amplitude, ref)
    lo = -pc.DYNAMIC_RANGE_DB
    codes = 1 + np.rint((np.nan_to_num(db, nan=lo) - lo) * depth_meter())
    return np.where(np.isnan(db), 0, codes).astype(np.uint16)


def nice_step(span: float, count: int) -> float:
    """A 1-2-5 step that divides ``span`` into about ``count`` parts (ticks, bin widths)."""
    if not span > 0 or count < 1:
        return 1.0
    raw = span / count
    mag = 10.0 ** math.floor(math.log10(raw))
    return float(next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw))


def axis_ticks(lo: float, hi: float, count: int = 8) -> FloatArray:
    """Tick values at a :func:`nice_step` within [lo, hi]."""
    step = nice_step(hi - lo, count)
    return np.arange(math.ceil(lo / step) * step, hi + 1e-9 * step, step)


def minmax(samples: FloatArray, per_row: int) -> tuple[FloatArray, FloatArray]:
    """Minimum and maximum of consecutive runs of ``per_row`` samples (the last one shorter).

    The min/max envelope keeps every peak of a waveform a plot at that resolution would
    show (Bertin's envelope decimation; M4 aggregation, Jugel et al. 2014, VLDB 7(10)).
    NaN samples are ignored (a run of NaN only gives NaN). Whole runs are reduced in place
    on a reshaped view (``fmin``/``fmax`` skip NaN without the copies of ``nanmin``): the live
    view does this for every channel of every block.
    """
    x = np.asarray(samples, dtype=np.float64)
    k = max(1, int(per_row))
    whole = x.size // k
    rows = x[: whole * k].reshape(whole, k)
    lo, hi = np.fmin.reduce(rows, axis=1), np.fmax.reduce(rows, axis=1)
    if whole * k < x.size:
        tail = x[whole * k :]
        lo = np.append(lo, np.fmin.reduce(tail))
        hi = np.append(hi, np.fmax.reduce(tail))
    return lo, hi


@dataclass
class RpmBins:
    """Order spectra averaged (power mean) in rpm bins of width ``step_rpm``, grown on demand.

    Averaging the frames of one speed bin steadies the noise floor so that a line one order
    bin wide stands out (Brandt 2011, *Noise and Vibration Analysis*, §12); it is the
    binning of :meth:`epicycle.pipeline.spectra.OrderMap.binned`, kept incremental.
    """

    step_rpm: float
    columns: int
    _power: dict[int, np.ndarray] = field(default_factory=dict)
    _count: dict[int, int] = field(default_factory=dict)

    def add(self, rpm: FloatArray, amplitude: FloatArray) -> None:
        """Add frames (``amplitude`` rows) of mean speeds ``rpm``."""
        for r, a in zip(np.abs(np.asarray(rpm)), np.asarray(amplitude), strict=True):
            if not np.isfinite(r):
                continue
            k = int(r // self.step_rpm)
            self._power[k] = self._power.get(k, np.zeros(self.columns)) + a**2
            self._count[k] = self._count.get(k, 0) + 1
        while self._power and max(self._power) - min(self._power) + 1 > MAX_RPM_ROWS:
            self._merge()

    def _merge(self) -> None:
        power, count = self._power, self._count
        self._power, self._count = {}, {}
        self.step_rpm *= 2.0
        for k, p in power.items():
            j = k // 2
            self._power[j] = self._power.get(j, np.zeros(self.columns)) + p
            self._count[j] = self._count.get(j, 0) + count[k]

    @property
    def empty(self) -> bool:
        """No frame added yet."""
        return not self._power

    @property
    def keys(self) -> tuple[int, int]:
        """First and last bin index (bin k covers [k, k + 1) · ``step_rpm``)."""
        return min(self._power), max(self._power)

    def image(self, keys: tuple[int, int] | None = None) -> tuple[FloatArray, FloatArray]:
        """(rpm of each row's bin centre, ascending; RMS amplitude rows, NaN in empty bins).

        ``keys``: the bin range of the rows (default: from the first to the last filled bin).
        """
        lo, hi = keys if keys is not None else self.keys
        amp = np.full((hi - lo + 1, self.columns), np.nan)
        for k, p in self._power.items():
            if lo <= k <= hi:
                amp[k - lo] = np.sqrt(p / self._count[k])
        centres = (np.arange(lo, hi + 1, dtype=np.float64) + 0.5) * self.step_rpm
        return centres, amp


def upward(rows: np.ndarray) -> np.ndarray:
    """Rows in display order: the first (lowest rpm, earliest time) at the bottom."""
    return np.ascontiguousarray(rows[::-1])


def row_of(values: FloatArray, targets: FloatArray) -> FloatArray:
    """Pixel row (centre, top = 0) of each target on an :func:`upward` image of ``values``.

    ``values`` ascend; targets in between are interpolated.
    """
    n = len(values)
    return n - 0.5 - np.interp(targets, values, np.arange(n, dtype=np.float64))
