"""Operating descriptors of a window, for gating alarms: speed statistics, regime, quality, load.

Regime classification (stationary / run-up / run-down / variable) from the rpm curve of the
window: the net change comes from a robust straight-line fit (Theil–Sen: Theil 1950, Sen 1968,
insensitive to a few bad speed knots), monotonicity from the total variation of the curve
(a monotone ramp has total variation = its speed range). Condition monitoring under varying
operation compares indicators only within the same operating bin (ISO 13373-1; ISO 10816-21
for wind turbines), which these descriptors make possible.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epicycle.core import Channel, FloatArray, Recording, SpeedProfile
from epicycle.errors import SignalError
from epicycle.pipeline.speed.tacho import FLAG_INSERTED

REGIMES = ("stationary", "run-up", "run-down", "variable")
#: Relative speed range (of the mean) below which a window counts as stationary.
STATIONARY_TOLERANCE = 0.05
#: Largest total variation / speed range of a monotone ramp (rpm noise adds a little).
RAMP_TV_RATIO = 1.3
#: Points at which the rpm curve of a window is evaluated.
CURVE_POINTS = 64


@dataclass(frozen=True)
class Operating:
    """Operating state of one window (see module docstring); rpm of ``shaft``."""

    shaft: str
    rpm_mean: float
    rpm_min: float
    rpm_max: float
    regime: str
    speed_quality: float
    load_nm: float | None
    t_start_s: float
    t_end_s: float

    def columns(self) -> dict[str, float | str]:
        """Indicator-table columns (``load_nm`` only when a torque channel exists)."""
        out: dict[str, float | str] = {
            "rpm_mean": self.rpm_mean,
            "rpm_min": self.rpm_min,
            "rpm_max": self.rpm_max,
            "regime": self.regime,
            "speed_quality": self.speed_quality,
        }
        if self.load_nm is not None:
            out["load_nm"] = self.load_nm
        out["t_start_s"] = self.t_start_s
        out["t_end_s"] = self.t_end_s
        return out


def classify_regime(
    t_s: FloatArray, rpm: FloatArray, tolerance: float = STATIONARY_TOLERANCE
) -> str:
    """Regime of an rpm curve sampled at times ``t_s`` (module docstring for the rules).

    Parameters
    ----------
    t_s : ndarray
        Sample times, s (increasing).
    rpm : ndarray
        Speed at those times, rpm.
    tolerance : float
        Relative range (of the mean speed) still called stationary.
    """
    if t_s.size < 3:
        raise SignalError("classify_regime: at least 3 speed samples are needed")
    mean = float(np.mean(rpm))
    spread = float(np.max(rpm) - np.min(rpm))
    if spread <= tolerance * max(abs(mean), 1e-9):
        return "stationary"
    slope = theil_sen_slope(t_s, rpm)
    net = slope * float(t_s[-1] - t_s[0])
    total_variation = float(np.sum(np.abs(np.diff(rpm))))
    if abs(net) >= 0.5 * spread and total_variation <= RAMP_TV_RATIO * spread:
        return "run-up" if net > 0 else "run-down"
    return "variable"


def theil_sen_slope(t: FloatArray, y: FloatArray) -> float:
    """Median of the pairwise slopes (Theil 1950; Sen 1968), units of y per unit of t."""
    i, j = _pairs(t.size)
    dt = t[j] - t[i]
    ok = dt != 0
    return float(np.median((y[j] - y[i])[ok] / dt[ok]))


@functools.lru_cache(maxsize=8)
def _pairs(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs i < j of n points (the curve has a fixed length: built once)."""
    i, j = np.triu_indices(n, k=1)
    i.setflags(write=False)
    j.setflags(write=False)
    return i, j


def window_quality(speed: SpeedProfile, t_start_s: float, t_end_s: float) -> float:
    """Profile quality, lowered to the fraction of unflagged knots inside the window.

    Knots the smooth angle fit inserts between tacho pulses
    (:data:`~epicycle.pipeline.speed.tacho.FLAG_INSERTED`, 3 of every 4) are not defects and
    do not count against it.
    """
    # knots t_start_s <= t <= t_end_s: a slice of the sorted knot times
    a = int(np.searchsorted(speed.times_s, t_start_s, side="left"))
    b = int(np.searchsorted(speed.times_s, t_end_s, side="right"))
    if b <= a:
        return float(speed.quality)
    good = float(np.mean((speed.pulse_flags[a:b] & ~FLAG_INSERTED) == 0))
    return float(min(speed.quality, good))


def mean_load_nm(torque: Channel, t_start_s: float, t_end_s: float) -> float:
    """Mean torque of a channel over [t_start_s, t_end_s), N·m (NaN when no sample is valid)."""
    # sample times of a slice one sample wider than the window on each side, computed as
    # Channel.times_s does, so the window test is the same without forming every time
    n = torque.n_samples
    lo = (t_start_s - torque.t0_s) * torque.fs_hz
    hi = (t_end_s - torque.t0_s) * torque.fs_hz
    if math.isnan(lo) or math.isnan(hi):
        return float("nan")
    a = max(0, math.floor(min(max(lo, -1.0), n)) - 1)
    b = min(n, max(a, math.ceil(min(max(hi, -1.0), n)) + 1))
    t = torque.t0_s + np.arange(a, b) / torque.fs_hz
    x = torque.samples[a:b][(t >= t_start_s) & (t < t_end_s)]
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else float("nan")


def torque_channel(rec: Recording) -> Channel | None:
    """The first channel of quantity ``torque`` (unit N·m), if any."""
    found = rec.by_quantity("torque")
    return found[0] if found else None


def operating(
    speed: SpeedProfile, t_start_s: float, t_end_s: float, torque: Channel | None = None
) -> Operating:
    """Operating descriptors of the window [t_start_s, t_end_s) (module docstring).

    Parameters
    ----------
    speed : SpeedProfile
        Speed of the reference shaft (its rpm are reported).
    t_start_s, t_end_s : float
        Window, s from the recording start.
    torque : Channel, optional
        Torque channel (N·m); its mean becomes ``load_nm``.
    """
    if not t_end_s > t_start_s:
        raise SignalError(f"operating: empty window [{t_start_s}, {t_end_s}) s")
    t = np.linspace(t_start_s, t_end_s, CURVE_POINTS)
    rpm = np.abs(speed.rpm_at(t))
    return Operating(
        shaft=speed.shaft,
        rpm_mean=float(
            (speed.angle_at(t_end_s) - speed.angle_at(t_start_s)) * 60.0 / (t_end_s - t_start_s)
        ),
        rpm_min=float(rpm.min()),
        rpm_max=float(rpm.max()),
        regime=classify_regime(t, rpm),
        speed_quality=window_quality(speed, t_start_s, t_end_s),
        load_nm=None if torque is None else mean_load_nm(torque, t_start_s, t_end_s),
        t_start_s=float(t_start_s),
        t_end_s=float(t_end_s),
    )
