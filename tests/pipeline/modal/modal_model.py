"""Analytic modal models for the identification tests: FRFs and exactly integrated responses."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import signal

FloatArray = NDArray[np.float64]

FN_HZ = np.array([120.0, 310.0, 480.0])
ZETA = np.array([0.02, 0.01, 0.03])


def shapes(n_out: int = 4, seed: int = 0) -> FloatArray:
    """Real mode shapes ``(n_out, 3)`` (proportional damping)."""
    return np.random.default_rng(seed).normal(size=(n_out, FN_HZ.size))


def eigenvalues() -> NDArray[np.complex128]:
    w = 2 * np.pi * FN_HZ
    return -ZETA * w + 1j * w * np.sqrt(1 - ZETA**2)


def frf(freqs_hz: FloatArray, phi: FloatArray, gamma: FloatArray) -> NDArray[np.complex128]:
    """Receptance ``H[f, out, in] = Σ φ γᵀ / (ω_n² − ω² + 2jζω_nω)`` (unit modal masses)."""
    w = 2 * np.pi * freqs_hz[:, None]
    wn = 2 * np.pi * FN_HZ[None, :]
    q = 1.0 / (wn**2 - w**2 + 2j * ZETA * wn * w)  # (n_f, n_modes)
    return np.einsum("fm,om,im->foi", q, phi, gamma)


def modal_response(
    force: FloatArray,
    fs_hz: float,
    phi: FloatArray,
    gamma: FloatArray,
    fn_hz: FloatArray = FN_HZ,
    zeta: FloatArray = ZETA,
) -> FloatArray:
    """Accelerations ``(n_out, n)`` for forces ``(n_in, n)`` held constant over each sample.

    Each mode ``q̈ + 2ζω q̇ + ω² q = γᵀ f`` is integrated exactly (zero-order-hold
    discretisation of its state space), so the data carry no integration error.
    """
    out = np.zeros((phi.shape[0], force.shape[1]))
    for i, (fn, z) in enumerate(zip(fn_hz, zeta, strict=True)):
        w = 2 * np.pi * fn
        a = np.array([[0.0, 1.0], [-(w**2), -2 * z * w]])
        b = np.array([[0.0], [1.0]])
        c = np.array([[-(w**2), -2 * z * w]])  # q̈ = −ω² q − 2ζω q̇ + u
        ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, np.ones((1, 1))), 1 / fs_hz, "zoh")
        num, den = signal.ss2tf(ad, bd, cd, dd)
        q = signal.lfilter(num[0], den, gamma[:, i] @ force)
        out += np.outer(phi[:, i], q)
    return out
