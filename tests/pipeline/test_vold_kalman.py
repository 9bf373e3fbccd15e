"""Vold–Kalman filter: close orders with AM, against a dense least-squares reference."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.core import SpeedProfile
from epicycle.errors import SignalError
from epicycle.pipeline.vold_kalman import difference_matrix, vold_kalman, weight_for_bandwidth


def _profile(t: np.ndarray) -> tuple[SpeedProfile, np.ndarray]:
    theta = 3 * t + 0.25 * t**2  # 3 → 6 rev/s run-up
    return SpeedProfile("sun", t[::50], theta[::50]), theta


def test_close_orders_separated_with_am() -> None:
    fs, duration = 1000.0, 6.0
    t = np.arange(int(duration * fs)) / fs
    prof, theta = _profile(t)
    a1 = 1 + 0.3 * t / duration
    x = a1 * np.cos(2 * np.pi * 10 * theta + 0.3) + 0.5 * np.cos(2 * np.pi * 10.6 * theta - 0.5)
    x += np.random.default_rng(0).normal(0, 0.3, t.size)
    res = vold_kalman(x, fs, prof, [10.0, 10.6], bandwidth_hz=0.8)
    inner = slice(1000, -1000)
    np.testing.assert_allclose(res.amplitude[0][inner], a1[inner], atol=0.04)
    np.testing.assert_allclose(res.amplitude[1][inner], 0.5, atol=0.04)
    assert np.median(res.phase_rad[0][inner]) == pytest.approx(0.3, abs=0.03)
    assert np.median(res.phase_rad[1][inner]) == pytest.approx(-0.5, abs=0.03)
    # the two order waveforms add up to the noise-free signal
    clean = x - np.random.default_rng(0).normal(0, 0.3, t.size)
    resid = clean[inner] - res.waveform.sum(axis=0)[inner]
    assert np.sqrt(np.mean(resid**2)) < 0.05


def test_matches_dense_least_squares() -> None:
    """Sparse joint solution = the dense normal equations written out (tiny problem)."""
    fs = 200.0
    t = np.arange(120) / fs
    prof, theta = _profile(t)
    x = np.cos(2 * np.pi * 4 * theta) + 0.2 * np.sin(2 * np.pi * 5 * theta)
    res = vold_kalman(x, fs, prof, [4.0, 5.0], bandwidth_hz=5.0, poles=2)
    r = weight_for_bandwidth(5.0, fs, 2)
    e = np.exp(2j * np.pi * np.outer([4.0, 5.0], prof.angle_at(t)))
    d = difference_matrix(t.size, 2).toarray()
    n = t.size
    a = np.hstack([np.diag(e[0]), np.diag(e[1])])  # data equation x ≈ A c
    big_d = np.block([[d, np.zeros_like(d)], [np.zeros_like(d), d]])
    lhs = a.conj().T @ a + r**2 * big_d.T @ big_d
    c = np.linalg.solve(lhs, a.conj().T @ x)
    np.testing.assert_allclose(res.envelope[0], c[:n], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res.envelope[1], c[n:], rtol=1e-7, atol=1e-9)


def test_bandwidth_weight_and_bad_input() -> None:
    # −3 dB point of 1/(1 + r²(2 sin(ω/2))^{2p}) sits at half the full bandwidth
    r = weight_for_bandwidth(4.0, 1000.0, 2)
    w = 2 * np.pi * 2.0 / 1000.0
    assert r**2 * (2 * np.sin(w / 2)) ** 4 == pytest.approx(1.0)
    prof, _ = _profile(np.arange(100) / 100.0)
    with pytest.raises(SignalError):
        vold_kalman(np.full(100, np.nan), 100.0, prof, [1.0])
    with pytest.raises(SignalError):
        weight_for_bandwidth(60.0, 100.0)
