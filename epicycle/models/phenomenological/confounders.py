"""Confounders a real ring accelerometer records besides the gears, and the noise.

Shaft unbalance (once per revolution of the input shaft and of the carrier, growing with the
speed squared), carrier eccentricity (amplitude modulation of every mesh at the carrier
frequency: the planet-to-ring distance changes once per carrier turn; Inalpolat & Kahraman
2009), line-frequency pickup (50 or 60 Hz and harmonics 2, 3, 5) and measurement noise with a
pink (1/f) share (Lei et al. 2014 list all of these as what masks planetary faults).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from epicycle.models.phenomenological.draws import MachineDraw

FloatArray = NDArray[np.float64]
LINE_HARMONICS = (1, 2, 3, 5)


def eccentricity_factor(draw: MachineDraw, carrier_rev: FloatArray) -> FloatArray:
    """Mesh-level factor 1 + e·cos(2π c + ε) of carrier eccentricity."""
    return 1.0 + draw.eccentricity * np.cos(2 * np.pi * carrier_rev + draw.eccentricity_phase_rad)


def unbalance(
    draw: MachineDraw,
    input_rev: FloatArray,
    carrier_rev: FloatArray,
    speed_ratio: FloatArray,
) -> FloatArray:
    """Once-per-revolution lines of the input shaft and the carrier, m/s².

    ``speed_ratio`` is the input speed over the reference speed: unbalance forces grow with
    the square of the speed.

    Parameters
    ----------
    draw : MachineDraw
        The machine's unbalance amplitudes (m/s² at the reference speed) and phases (rad).
    input_rev : ndarray
        Input shaft angle (revolutions) per sample.
    carrier_rev : ndarray
        Carrier angle (revolutions) per sample.
    speed_ratio : ndarray
        Input speed over the reference speed, per sample.

    Returns
    -------
    ndarray
        The acceleration (m/s²) per sample.
    """
    s_phase, c_phase = draw.unbalance_phases_rad
    sq = speed_ratio**2
    return sq * (
        draw.unbalance_sun * np.cos(2 * np.pi * input_rev + s_phase)
        + draw.unbalance_carrier * np.cos(2 * np.pi * carrier_rev + c_phase)
    )


def line_pickup(draw: MachineDraw, times_s: FloatArray) -> FloatArray:
    """Line frequency and its harmonics 2, 3, 5 (electrical pickup), m/s²."""
    out = np.zeros_like(times_s)
    for h, a, p in zip(LINE_HARMONICS, draw.line_amplitudes, draw.line_phases_rad, strict=True):
        out += a * np.cos(2 * np.pi * h * draw.line_hz * times_s + p)
    return out


def pink(n: int, fs_hz: float, rng: np.random.Generator, f_min_hz: float = 1.0) -> FloatArray:
    """Unit-RMS pink noise (power ∝ 1/f above ``f_min_hz``), by shaping white noise's FFT.

    Parameters
    ----------
    n : int
        Number of samples.
    fs_hz : float
        Sampling rate (Hz).
    rng : numpy.random.Generator
        Random source.
    f_min_hz : float
        Frequency (Hz) below which the power density stays flat (no blow-up at 0 Hz); the
        mean (0 Hz) is removed.

    Returns
    -------
    ndarray
        ``n`` samples of unit RMS.
    """
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    spec /= np.sqrt(np.maximum(f, f_min_hz))
    spec[0] = 0.0
    x = np.fft.irfft(spec, n)
    return x / float(np.sqrt(np.mean(x**2)))


def measurement_noise(
    n: int, fs_hz: float, rms: float, pink_share: float, rng: np.random.Generator
) -> FloatArray:
    """Noise of RMS ``rms``: white plus a ``pink_share`` of its power pink.

    Parameters
    ----------
    n : int
        Number of samples.
    fs_hz : float
        Sampling rate (Hz).
    rms : float
        RMS of the result (the signal's unit, e.g. m/s²).
    pink_share : float
        Fraction of the noise power that is pink (0 … 1); the rest is white.
    rng : numpy.random.Generator
        Random source.

    Returns
    -------
    ndarray
        ``n`` samples of RMS exactly ``rms``.
    """
    white = rng.standard_normal(n)
    white /= float(np.sqrt(np.mean(white**2)))
    mix = np.sqrt(1.0 - pink_share) * white + np.sqrt(pink_share) * pink(n, fs_hz, rng)
    return rms * mix / float(np.sqrt(np.mean(mix**2)))
