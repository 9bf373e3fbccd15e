"""Tests of speed, order tracking and spectra; synthetic signals with analytic answers.

Helpers below build tacho and vibration signals from a known shaft angle θ(t).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from epicycle.core import Channel, Recording

Angle = Callable[[np.ndarray], np.ndarray]


def run_up(f0_hz: float, f1_hz: float, duration_s: float) -> Angle:
    """θ(t), revolutions, of a linear speed ramp from ``f0_hz`` to ``f1_hz`` rev/s."""
    slope = (f1_hz - f0_hz) / duration_s

    def angle(t: np.ndarray) -> np.ndarray:
        return f0_hz * t + 0.5 * slope * t**2

    return angle


def wobble(mean_hz: float, depth: float, wobble_hz: float) -> Angle:
    """θ(t) of a speed ``mean_hz·(1 + depth·sin(2π·wobble_hz·t))``."""

    def angle(t: np.ndarray) -> np.ndarray:
        return mean_hz * (
            t - depth * (np.cos(2 * np.pi * wobble_hz * t) - 1) / (2 * np.pi * wobble_hz)
        )

    return angle


def band_coordinate(theta: np.ndarray, ppr: int, band_error_steps: np.ndarray | None) -> np.ndarray:
    """Continuous pulse coordinate u(θ): integer at every band edge (with band errors)."""
    if band_error_steps is None:
        return theta * ppr
    edges = (np.arange(ppr) + band_error_steps) / ppr
    xs = np.concatenate((edges - 1.0, edges, edges[:1] + 1.0))
    ys = np.concatenate((np.arange(ppr) - ppr, np.arange(ppr), [ppr]))
    whole = np.floor(theta)
    return np.interp(theta - whole, xs, ys) + whole * ppr


def analog_tacho(
    theta: np.ndarray,
    ppr: int,
    *,
    band_error_steps: np.ndarray | None = None,
    missing: Sequence[int] = (),
    extra: Sequence[int] = (),
    sharpness: float = 8.0,
) -> np.ndarray:
    """A 0–5 V zebra-tape signal: rising edge where the pulse coordinate crosses an integer.

    ``missing`` lists pulse numbers whose pulse is suppressed; ``extra`` pulse numbers after
    which a short spurious pulse appears (at u = k + 0.5).
    """
    u = band_coordinate(theta, ppr, band_error_steps)
    x = 2.5 + 2.5 * np.tanh(sharpness * np.sin(2 * np.pi * u))
    np.floor(u).astype(np.int64)
    for m in missing:
        x[(u >= m) & (u < m + 0.75)] = 0.0
    for m in extra:
        frac = u - m
        x[(frac > 0.55) & (frac < 0.6)] = 5.0
    return x


def true_edges(angle: Angle, ppr: int, t_end_s: float, n: int = 200_000) -> np.ndarray:
    """Times at which θ(t)·ppr crosses integers (dense inverse interpolation)."""
    t = np.linspace(0.0, t_end_s, n)
    u = angle(t) * ppr
    ks = np.arange(np.ceil(u[0] + 1e-9), np.ceil(u[-1] - 1e-6))
    fine = np.interp(ks, u, t)
    # one Newton step on the analytic angle makes it exact to ~1e-12 s
    h = 1e-6
    speed = (angle(fine + h) - angle(fine - h)) / (2 * h) * ppr
    return fine - (angle(fine) * ppr - ks) / speed


def recording(fs_hz: float, **channels: tuple[np.ndarray, str]) -> Recording:
    """A recording from ``name=(samples, quantity)`` pairs."""
    units = {"tacho": "V", "acceleration": "m/s^2", "speed": "rpm"}
    return Recording(
        [
            Channel(name, x, fs_hz, quantity=q, unit=units.get(q, ""))
            for name, (x, q) in channels.items()
        ]
    )
