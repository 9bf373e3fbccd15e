"""Speed profiles of the phenomenological model and their exact integration to shaft angle.

The input-member speed is piecewise linear in time (knots ``(t_s, rpm)``), so the angle is
piecewise quadratic and is evaluated in closed form at every sample instant: the synthesis
is exact in the angle domain (no accumulated integration error), which order tracking and
synchronous averaging of the pipeline then have to recover (Fyfe & Munck 1997, "Analysis of
computed order tracking", MSSP 11(2)).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from epicycle.errors import ConfigError

FloatArray = NDArray[np.float64]

REGIMES = ("stationary", "run-up", "run-down", "variable-speed")
#: Slow speed wander of a "stationary" regime, fraction of the speed (a real drive is never
#: perfectly constant; 0.2 % is a typical induction-motor slip fluctuation under load).
STATIONARY_WANDER = 0.002


def regime_knots(
    regime: str,
    duration_s: float,
    *,
    speed_rpm: float,
    rpm_from: float,
    rpm_to: float,
    rng: np.random.Generator,
) -> tuple[tuple[float, float], ...]:
    """Knots ``(t_s, rpm)`` of the input-member speed for ``regime``.

    Parameters
    ----------
    regime : str
        ``stationary`` (``speed_rpm`` with a slow random wander of ±0.2 %), ``run-up`` /
        ``run-down`` (linear ``rpm_from`` → ``rpm_to``), ``variable-speed`` (random knots
        every 0.5–2 s between ``rpm_from`` and ``rpm_to``).
    duration_s : float
        Record length, s.
    speed_rpm, rpm_from, rpm_to : float
        Speeds of the input member, rpm.
    rng : numpy.random.Generator
        Source of the wander / random knots.

    Returns
    -------
    tuple of (float, float)
        Knots, times strictly increasing from 0 to ``duration_s``.
    """
    if regime not in REGIMES:
        raise ConfigError("regime", f"{regime!r} is not one of {REGIMES}")
    if regime == "stationary":
        times = np.linspace(0.0, duration_s, max(2, math.ceil(duration_s / 1.5) + 1))
        rpm = speed_rpm * (1.0 + STATIONARY_WANDER * rng.uniform(-1.0, 1.0, times.size))
        return tuple(zip(times.tolist(), rpm.tolist(), strict=True))
    if regime in ("run-up", "run-down"):
        lo, hi = sorted((rpm_from, rpm_to))
        start, end = (lo, hi) if regime == "run-up" else (hi, lo)
        return ((0.0, float(start)), (float(duration_s), float(end)))
    knots = [(0.0, float(rng.uniform(rpm_from, rpm_to)))]
    while knots[-1][0] < duration_s:
        t = min(duration_s, knots[-1][0] + float(rng.uniform(0.5, 2.0)))
        knots.append((t, float(rng.uniform(min(rpm_from, rpm_to), max(rpm_from, rpm_to)))))
    return tuple(knots)


def integrated_revs(times_s: FloatArray, knots: Sequence[tuple[float, float]]) -> FloatArray:
    """Revolutions of the input member at ``times_s`` for a piecewise-linear speed (exact).

    Parameters
    ----------
    times_s : ndarray
        Instants, s (any order, within or beyond the knots: the end speeds are held).
    knots : sequence of (t_s, rpm)
        Piecewise-linear speed, times strictly increasing.

    Returns
    -------
    ndarray
        Revolutions since t = 0 (negative before 0).
    """
    kt = np.array([k[0] for k in knots], dtype=float)
    kv = np.array([k[1] for k in knots], dtype=float) / 60.0
    if kt.size < 1 or np.any(np.diff(kt) <= 0):
        raise ConfigError("speed knots", "need at least one knot with increasing times")
    if np.any(kv <= 0) or not np.all(np.isfinite(kv)):
        raise ConfigError("speed_rpm", "the phenomenological model needs a positive speed")
    t = np.asarray(times_s, dtype=float)
    return _revs_since_first_knot(t, kt, kv) - _revs_since_first_knot(np.zeros(1), kt, kv)[0]


def _revs_since_first_knot(t: FloatArray, kt: FloatArray, kv: FloatArray) -> FloatArray:
    """Revolutions since the first knot (speeds ``kv`` in rev/s), end speeds held outside."""
    if kt.size == 1:
        return kv[0] * (t - kt[0])
    # revolutions at each knot: the trapezoid of a linear speed is exact
    at_knot = np.concatenate(([0.0], np.cumsum(0.5 * (kv[1:] + kv[:-1]) * np.diff(kt))))
    seg = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, kt.size - 2)
    slope = (kv[seg + 1] - kv[seg]) / (kt[seg + 1] - kt[seg])
    dt = t - kt[seg]
    out = at_knot[seg] + kv[seg] * dt + 0.5 * slope * dt * dt
    out = np.where(t < kt[0], kv[0] * (t - kt[0]), out)
    return np.where(t > kt[-1], at_knot[-1] + kv[-1] * (t - kt[-1]), out)


def speed_rpm_at(times_s: FloatArray, knots: Sequence[tuple[float, float]]) -> FloatArray:
    """Input-member speed at ``times_s``, rpm (the derivative of :func:`integrated_revs`)."""
    kt = np.array([k[0] for k in knots], dtype=float)
    kv = np.array([k[1] for k in knots], dtype=float)
    return np.interp(np.asarray(times_s, dtype=float), kt, kv)
