"""Statistics and gear metrics against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.errors import SignalError
from epicycle.pipeline import metrics as mt


def test_moments_of_a_known_vector() -> None:
    x = np.array([0.0, 0.0, 0.0, 4.0])
    # mean 1, deviations (-1,-1,-1,3): m2 = 3, m3 = 6, m4 = 21
    assert mt.kurtosis(x) == pytest.approx(21 / 9)
    assert mt.skewness(x) == pytest.approx(6 / 3**1.5)
    assert mt.rms(x) == pytest.approx(2.0)
    assert mt.peak(x) == 4.0
    assert mt.crest_factor(x) == pytest.approx(2.0)
    assert mt.peak_to_peak(x) == 4.0


def test_sine_statistics() -> None:
    t = np.arange(1000) / 1000
    x = 2.0 * np.sin(2 * np.pi * 5 * t)
    assert mt.rms(x) == pytest.approx(np.sqrt(2.0))
    assert mt.crest_factor(x) == pytest.approx(np.sqrt(2.0), rel=1e-4)
    assert mt.kurtosis(x) == pytest.approx(1.5)
    assert mt.skewness(x) == pytest.approx(0.0, abs=1e-12)


def test_gaussian_moments() -> None:
    d = np.random.default_rng(1).standard_normal(200_000)
    assert mt.fm4(d) == pytest.approx(3.0, abs=0.05)
    assert mt.m6a(d) == pytest.approx(15.0, rel=0.05)
    assert mt.m8a(d) == pytest.approx(105.0, rel=0.12)


def test_fm0_pure_mesh_tone_and_two_harmonics() -> None:
    n, m = 1024, 16
    theta = np.arange(n) / n
    assert mt.fm0(3.0 * np.cos(2 * np.pi * m * theta), m) == pytest.approx(2.0)
    x = np.cos(2 * np.pi * m * theta) + 0.5 * np.cos(2 * np.pi * 2 * m * theta)
    assert mt.fm0(x, m) == pytest.approx((x.max() - x.min()) / 1.5)


def test_fm0_planetary_lines() -> None:
    n, m = 1560, 65
    theta = np.arange(n) / n
    # sequentially phased set: no line at 65, the energy at 66 and 63 (multiples of N = 3)
    x = np.cos(2 * np.pi * 66 * theta) + 0.5 * np.cos(2 * np.pi * 63 * theta)
    pp = x.max() - x.min()
    assert mt.fm0(x, m, sideband_step=3, n_sidebands=3) == pytest.approx(pp / 1.5)
    assert mt.fm0(x, m) > 1e6 or np.isnan(mt.fm0(x, m))


def test_fm0_grows_with_an_impulse() -> None:
    n, m = 1024, 16
    x = np.cos(2 * np.pi * m * np.arange(n) / n)
    y = x.copy()
    y[100] += 5.0
    assert mt.fm0(y, m) > 1.5 * mt.fm0(x, m)


def test_harmonic_amplitudes_are_peak_amplitudes() -> None:
    n = 256
    theta = np.arange(n) / n
    x = 0.5 + 2.0 * np.cos(2 * np.pi * 3 * theta) + 0.7 * np.sin(2 * np.pi * 10 * theta)
    np.testing.assert_allclose(
        mt.harmonic_amplitudes(x, [0, 3, 10, 11]), [0.5, 2.0, 0.7, 0.0], atol=1e-12
    )
    with pytest.raises(SignalError):
        mt.harmonic_amplitudes(x, [200])


def test_na4_of_a_known_residual_and_running_baseline() -> None:
    r = np.array([1.0, -1.0, 1.0, -1.0, 3.0, -3.0])
    # mean 0, m2 = (4*1 + 2*9)/6 = 22/6, m4 = (4 + 2*81)/6 = 166/6
    m2, m4 = 22 / 6, 166 / 6
    base = mt.NA4Baseline()
    v = base.update(mt.residual_variance(r))
    assert v == pytest.approx(m2)
    assert mt.na4(r, v) == pytest.approx(m4 / m2**2)
    assert mt.na4(r, v) == pytest.approx(mt.kurtosis(r))
    # a second record with twice the variance: running mean 1.5·m2
    v2 = base.update(2 * m2)
    assert v2 == pytest.approx(1.5 * m2)
    assert mt.na4(r, v2) == pytest.approx(m4 / (1.5 * m2) ** 2)


def test_na4_star_freezes_when_variance_departs() -> None:
    base = mt.NA4Baseline(freeze_sigma=3.0, min_records=5)
    rng = np.random.default_rng(2)
    healthy = 1.0 + 0.01 * rng.standard_normal(10)
    for v in healthy:
        base.update(float(v))
    assert base.frozen_variance is None
    base.update(5.0)  # damage: variance jumps far outside the healthy band
    assert base.frozen_variance == pytest.approx(float(np.mean(healthy)))
    base.update(6.0)
    assert base.star_variance == pytest.approx(float(np.mean(healthy)))
    assert base.mean_variance > base.star_variance
    again = mt.NA4Baseline.from_dict(base.to_dict())
    assert again.to_dict() == base.to_dict()


def test_nb4_envelope_of_am_signal() -> None:
    n, m = 2048, 32
    theta = np.arange(n) / n
    x = (1.0 + 0.5 * np.cos(2 * np.pi * 2 * theta)) * np.cos(2 * np.pi * m * theta)
    env = mt.nb4_envelope(x, m)
    np.testing.assert_allclose(env, 1.0 + 0.5 * np.cos(2 * np.pi * 2 * theta), atol=1e-10)
    assert mt.nb4(env, mt.residual_variance(env)) == pytest.approx(1.5)


def test_energy_ratio_and_sidebands() -> None:
    n, m = 1024, 20
    theta = np.arange(n) / n
    regular = 2.0 * np.cos(2 * np.pi * m * theta)
    diff = 0.5 * np.cos(2 * np.pi * 7 * theta)
    assert mt.energy_ratio(diff, regular) == pytest.approx(0.25)
    tsa = (
        regular
        + 0.3 * np.cos(2 * np.pi * (m - 1) * theta)
        + 0.1 * np.cos(2 * np.pi * (m + 1) * theta)
    )
    assert mt.sideband_index(tsa, m) == pytest.approx(0.2)
    assert mt.sideband_level_factor(tsa, m) == pytest.approx(0.4 / mt.rms(tsa))
    # planetary carrier TSA, mesh 65 with N = 3: dominant line 66, sidebands 63 and 69
    n3 = 1560
    th = np.arange(n3) / n3
    tsa3 = np.cos(2 * np.pi * 66 * th) + 0.3 * np.cos(2 * np.pi * 69 * th)
    assert mt.sideband_index(tsa3, 65, sideband_step=3) == pytest.approx(0.15)


def test_degenerate_inputs() -> None:
    with pytest.raises(SignalError):
        mt.fm0(np.ones(64), 0)
    assert np.isnan(mt.kurtosis(np.ones(8)))
    assert np.isnan(mt.crest_factor(np.zeros(8)))
    with pytest.raises(SignalError):
        mt.rms([1.0])
    with pytest.raises(SignalError):
        mt.kurtosis([1.0, np.nan, 2.0])


def test_statistics_columns() -> None:
    cols = mt.statistics(np.array([0.0, 0.0, 0.0, 4.0]), "raw")
    assert set(cols) == {"raw_rms", "raw_peak", "raw_crest_factor", "raw_skewness", "raw_kurtosis"}
    assert cols["raw_kurtosis"] == pytest.approx(21 / 9)


def test_one_pass_statistics_match_the_single_functions() -> None:
    x = np.random.default_rng(9).gamma(2.0, size=5000) - 1.0
    cols = mt.statistics(x, "s")
    assert cols["s_rms"] == pytest.approx(mt.rms(x))
    assert cols["s_peak"] == pytest.approx(mt.peak(x))
    assert cols["s_crest_factor"] == pytest.approx(mt.crest_factor(x))
    assert cols["s_skewness"] == pytest.approx(mt.skewness(x))
    assert cols["s_kurtosis"] == pytest.approx(mt.kurtosis(x))
