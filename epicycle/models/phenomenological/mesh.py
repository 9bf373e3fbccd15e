"""Mesh vibration of every planet's ring and sun meshes with random harmonics and phasing.

The mesh force of a planet is a periodic function of the mesh cycles: a Fourier series of a
few harmonics with random amplitudes and phases (each real tooth pair differs); each planet's
mesh is shifted by its mesh phase (Parker & Lin 2004, ``epicycle.kinematics.mesh_phases``,
which gives in-phase or sequential phasing from the tooth counts and the planet angles) and
reaches the sensor through its pass window (:mod:`.paths`). Summed over planets this gives
the sideband structure of Inalpolat & Kahraman (2009) and McFadden & Smith (1985); with equal
spacing only carrier orders that are multiples of N survive. A local fault modulates the
amplitude and phase of one planet's mesh (Feng & Zuo 2012, J. Sound Vib. 331, 4919–4939).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def mesh_sum(
    mesh_cycles: FloatArray,
    phases_cycles: FloatArray,
    amplitudes: FloatArray,
    harmonic_phases_rad: FloatArray,
    level: FloatArray,
    weights: FloatArray,
    am_depth: FloatArray | None = None,
    pm_rad: FloatArray | None = None,
    planets: Sequence[int] | None = None,
) -> FloatArray:
    """Σ_k w_k(t)·L(t)·(1 − a_k(t))·Σ_h A_h·cos(h (2π (m(t) + φ_k) + b_k(t)) + χ_h).

    Parameters
    ----------
    mesh_cycles : ndarray
        Mesh cycles m at the samples.
    phases_cycles : ndarray
        Mesh phase of each planet φ_k, mesh cycles (N).
    amplitudes, harmonic_phases_rad : ndarray
        A_h (m/s² at the reference speed) and χ_h (rad) of harmonics h = 1..H.
    level : ndarray
        Speed-dependent level L(t) at the samples (1 at the reference speed).
    weights : ndarray
        Path gains w_k(t), samples × N.
    am_depth, pm_rad : ndarray, optional
        Fault amplitude modulation a_k(t) (0–1) and phase modulation b_k(t) (rad, a shift of
        the mesh: h·b on harmonic h), samples × N.
    planets : sequence of int, optional
        Only these planets' terms (default: all).

    Returns
    -------
    ndarray
        Acceleration at the sensor, m/s².
    """
    out = np.zeros_like(mesh_cycles)
    coef = np.asarray(amplitudes) * np.exp(1j * np.asarray(harmonic_phases_rad))
    phases = np.asarray(phases_cycles, dtype=float)
    for k in range(phases.size) if planets is None else planets:
        # one complex exponential per planet, harmonics by recurrence z^h
        arg = 2 * np.pi * (mesh_cycles + phases[k])
        if pm_rad is not None:
            arg = arg + pm_rad[:, k]
        z = np.exp(1j * arg)
        zh = z.copy()
        planet = np.zeros(mesh_cycles.shape, dtype=complex)
        for c in coef:
            planet += c * zh
            zh *= z
        gain = weights[:, k] * level
        if am_depth is not None:
            gain = gain * (1.0 - am_depth[:, k])
        out += gain * planet.real
    return out


def harmonic_count(max_mesh_hz: float, fs_hz: float, wanted: int) -> int:
    """Harmonics kept below 0.45·fs at the highest mesh frequency (no aliasing), ≥ 1."""
    return int(max(1, min(wanted, np.floor(0.45 * fs_hz / max(max_mesh_hz, 1e-9)))))
