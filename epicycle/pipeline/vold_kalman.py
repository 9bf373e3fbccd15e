"""Vold–Kalman order extraction (second generation), for close and crossing orders.

Model (Vold & Leuridan 1993, "High resolution order tracking at extreme slew rates using
Kalman tracking filters", SAE 931288; Tůma 2005, "Setting the passband width in the
Vold–Kalman order tracking filter", ICSV12): the signal is a sum of orders with slowly varying
complex envelopes plus noise,

    x(n) = Σ_k c_k(n)·exp(i·Θ_k(n)) + η(n),    Θ_k(n) = 2π·o_k·θ(t_n),

and the envelopes are smooth: the p-th difference ∇^p c_k(n) is small (structural equation).
The estimate minimises Σ_n |x − Σ_k c_k e^{iΘ_k}|² + r²·Σ_k Σ_n |∇^p c_k|², i.e. the sparse
normal equations

    (r²·DᵀD + I)·c_k + Σ_{l≠k} E_k^H·E_l·c_l = E_k^H·x,    E_k = diag(e^{iΘ_k}),

solved jointly for all orders (which is what separates crossing orders) with
``scipy.sparse.linalg.spsolve``; unknowns are interleaved (sample-major), so the matrix is
banded with half-bandwidth K·p. For a real signal the complex model picks the positive-
frequency half: the peak amplitude of order k is 2·|c_k|.

Bandwidth: one order's filter has |H(ω)|² form 1/(1 + r²·(2 sin(ω/2))^{2p}), so a −3 dB full
bandwidth B (Hz) gives r = (2 sin(π·B/(2·fs)))^{−p} (Tůma 2005).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from math import comb

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse.linalg import spsolve

from epicycle.core import FloatArray, SpeedProfile
from epicycle.errors import SignalError

ComplexArray = NDArray[np.complex128]

#: Largest number of samples solved at once (memory of the sparse factorisation).
MAX_SAMPLES = 2_000_000


@dataclass(frozen=True)
class VoldKalmanResult:
    """Extracted orders.

    Attributes
    ----------
    orders : ndarray
        Orders extracted (of the profile's shaft).
    envelope : ndarray
        Complex envelopes c_k(n), ``orders.size × n``.
    waveform : ndarray
        Real order waveforms 2·Re(c_k·e^{iΘ_k}), same shape.
    time_s : ndarray
        Sample times, s.
    """

    orders: FloatArray
    envelope: ComplexArray
    waveform: FloatArray
    time_s: FloatArray

    @property
    def amplitude(self) -> FloatArray:
        """Peak amplitude of each order vs time, signal unit."""
        return np.asarray(2.0 * np.abs(self.envelope), dtype=np.float64)

    @property
    def phase_rad(self) -> FloatArray:
        """Phase of each order (cosine at Θ_k = 0), rad."""
        return np.asarray(np.angle(self.envelope), dtype=np.float64)


def weight_for_bandwidth(bandwidth_hz: float, fs_hz: float, poles: int = 2) -> float:
    """Structural weight r giving a −3 dB full bandwidth ``bandwidth_hz`` (Tůma 2005)."""
    if not 0 < bandwidth_hz < fs_hz / 2:
        raise SignalError(f"bandwidth_hz must lie in (0, fs/2), got {bandwidth_hz}")
    return float((2.0 * np.sin(np.pi * bandwidth_hz / (2.0 * fs_hz))) ** (-poles))


def difference_matrix(n: int, poles: int) -> sparse.csr_matrix:
    """(n − p) × n matrix of the p-th forward difference (binomial coefficients)."""
    if n <= poles:
        raise SignalError(f"need more than {poles} samples, got {n}")
    coeffs = [float((-1) ** (poles - j) * comb(poles, j)) for j in range(poles + 1)]
    return sparse.diags(
        coeffs, list(range(poles + 1)), shape=(n - poles, n), format="csr", dtype=np.float64
    )


def vold_kalman(
    samples: FloatArray,
    fs_hz: float,
    profile: SpeedProfile,
    orders: Sequence[float],
    *,
    bandwidth_hz: float = 2.0,
    poles: int = 2,
    t0_s: float = 0.0,
) -> VoldKalmanResult:
    """Extract ``orders`` of ``profile.shaft`` from a time signal (module docstring).

    Parameters
    ----------
    samples : ndarray
        Uniform time samples (no gaps).
    fs_hz : float
        Sample rate, Hz.
    profile : SpeedProfile
        Shaft angle vs time.
    orders : sequence of float
        Orders to extract jointly.
    bandwidth_hz : float
        −3 dB full bandwidth of each order's filter, Hz (constant bandwidth).
    poles : int
        Order p of the structural difference equation (1, 2 or 3).
    t0_s : float
        Time of the first sample, s.
    """
    x = np.asarray(samples, dtype=np.float64)
    o = np.asarray(orders, dtype=np.float64)
    if o.ndim != 1 or o.size == 0:
        raise SignalError("vold_kalman: give at least one order")
    if x.size * o.size > MAX_SAMPLES:
        raise SignalError(
            f"vold_kalman: {x.size} samples × {o.size} orders exceeds {MAX_SAMPLES}; "
            "decimate the signal or process it in segments"
        )
    if not np.all(np.isfinite(x)):
        raise SignalError("vold_kalman: samples contain NaN (data gaps)")
    t = t0_s + np.arange(x.size) / fs_hz
    theta = 2.0 * np.pi * np.outer(o, profile.angle_at(t))
    carriers = np.exp(1j * theta)
    r = weight_for_bandwidth(bandwidth_hz, fs_hz, poles)
    c = _solve(x, carriers, r, poles)
    waveform = 2.0 * np.real(c * carriers)
    return VoldKalmanResult(o, c, waveform, t)


def _solve(x: FloatArray, carriers: ComplexArray, r: float, poles: int) -> ComplexArray:
    """Joint normal equations, unknowns interleaved as (sample n, order k) → n·K + k."""
    k, n = carriers.shape
    diff = difference_matrix(n, poles)
    structural = (r * r) * (diff.T @ diff) + sparse.identity(n, format="csr")
    eye_k = sparse.identity(k, format="csr")
    blocks = sparse.kron(structural, eye_k, format="csr")
    # data coupling E_k^H E_l between orders at each sample (k ≠ l): block-diagonal K × K
    rows, cols, vals = [], [], []
    for a in range(k):
        for b in range(k):
            if a != b:
                rows.append(np.arange(n) * k + a)
                cols.append(np.arange(n) * k + b)
                vals.append(np.conj(carriers[a]) * carriers[b])
    matrix = blocks.astype(np.complex128)
    if rows:
        coupling = sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(n * k, n * k),
        )
        matrix = matrix + coupling
    rhs = (np.conj(carriers) * x).T.reshape(-1)
    solution = spsolve(matrix.tocsc(), rhs, permc_spec="NATURAL")
    return np.asarray(solution, dtype=np.complex128).reshape(n, k).T
