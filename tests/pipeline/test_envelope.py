"""Envelope spectra and the fast kurtogram on signals with known modulation."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.core import AngleSignal
from epicycle.pipeline.envelope import envelope_spectrum, fast_kurtogram, spectral_kurtosis

SPR = 1024


def _am(revs: int = 40) -> AngleSignal:
    theta = np.arange(SPR * revs) / SPR
    x = 0.8 * (1 + 0.5 * np.cos(2 * np.pi * 2.707 * theta)) * np.cos(2 * np.pi * 65 * theta)
    x += 2.0 * np.cos(2 * np.pi * 3 * theta)  # strong line outside the band
    return AngleSignal(x, "carrier", SPR, theta / 5.0)


def test_envelope_spectrum_amplitude_at_fault_order() -> None:
    spec = envelope_spectrum(_am(), (50.0, 80.0), max_order=20)
    k = int(np.argmax(spec.amplitude))
    assert spec.orders[k] == pytest.approx(2.7, abs=0.03)
    peak_order, peak_amp = spec.peaks(1)[0]
    assert peak_order == pytest.approx(2.707, abs=0.005)
    assert peak_amp == pytest.approx(0.8 * 0.5, rel=0.02)
    sq = envelope_spectrum(_am(), (50.0, 80.0), squared=True, max_order=20)
    assert sq.peaks(1)[0][1] == pytest.approx(2 * 0.8**2 * 0.5, rel=0.02)


def test_spectral_kurtosis_of_noise_and_impulses() -> None:
    rng = np.random.default_rng(4)
    noise = rng.normal(size=200_000) + 1j * rng.normal(size=200_000)
    assert abs(spectral_kurtosis(noise)) < 0.05
    # a constant-modulus (pure tone) envelope has SK = −1
    assert spectral_kurtosis(np.exp(1j * np.linspace(0, 50, 1000))) == pytest.approx(-1.0)


def test_kurtogram_finds_the_resonance_band() -> None:
    fs = 20_000.0
    rng = np.random.default_rng(7)
    n = 2**16
    t = np.arange(n) / fs
    x = rng.normal(0, 1.0, n) + 3.0 * np.sin(2 * np.pi * 150 * t)
    # impacts every 10 ms ringing a 6 kHz resonance (2 % damping)
    ring = np.exp(-2 * np.pi * 6000 * 0.02 * t[:400]) * np.sin(2 * np.pi * 6000 * t[:400])
    impulses = np.zeros(n)
    impulses[::200] = 4.0
    x += np.convolve(impulses, ring)[:n]
    kg = fast_kurtogram(x, fs, max_level=5)
    lo, hi, sk = kg.best_band()
    assert lo <= 6000 <= hi
    assert sk > 2.0
    assert np.any(np.isclose(kg.levels % 1, 0.6))  # the 1/3-binary levels are there
    pure = fast_kurtogram(rng.normal(size=n), fs, max_level=5)
    assert pure.best_band()[2] < 1.0  # noise: SK stays near 0 in every band
