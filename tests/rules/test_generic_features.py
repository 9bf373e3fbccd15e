"""Generic (kinematics-free) descriptors: analytic values and the spectral distance."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.config import config_from_dict
from epicycle.core import Channel, Recording
from epicycle.rules.generic_features import (
    GenericSettings,
    commissioning_table,
    generic_indicators,
    log_spectral_distance,
    window_spectra,
)

CFG = config_from_dict(
    {"sensors": [{"channel": "a"}, {"channel": "b"}], "recording": {"fs_hz": 1000.0}}
)
ST = GenericSettings(window_samples=2048, nperseg=256, n_bands=4)


def _sine_rec(freq_cps: float, n: int = 8192, amp: float = 2.0, noise: float = 0.0) -> Recording:
    k = np.arange(n)
    # the same noise block in every window: windows differ only by what the test changes
    block = np.random.default_rng(0).normal(size=2048)
    x = amp * (np.sin(2 * np.pi * freq_cps * k) + noise * np.resize(block, n))
    return Recording(
        [Channel("a", x, 1000.0, "acceleration"), Channel("b", 0.5 * x, 1000.0, "acceleration")],
        source="sine",
    )


def test_statistics_of_a_sine() -> None:
    table = generic_indicators(_sine_rec(0.125), CFG, settings=ST)
    assert len(table) == 4
    np.testing.assert_allclose(table["rms__a"], 2 / np.sqrt(2), rtol=1e-3)
    np.testing.assert_allclose(table["crest__a"], np.sqrt(2), rtol=1e-3)
    np.testing.assert_allclose(table["kurtosis__a"], 1.5, rtol=1e-3)
    np.testing.assert_allclose(table["rms__b"], 0.5 * 2 / np.sqrt(2), rtol=1e-3)
    # centroid of a line at 0.125 cycles/sample = 0.25 of Nyquist
    np.testing.assert_allclose(table["centroid__a"], 0.25, atol=0.01)
    assert table["t_end_s"].iloc[0] == pytest.approx(2048 / 1000.0)


def test_white_noise_is_flat() -> None:
    x = np.random.default_rng(0).normal(size=16384)
    rec = Recording(
        [Channel("a", x, 1000.0, "acceleration"), Channel("b", x, 1000.0, "acceleration")]
    )
    t = generic_indicators(rec, CFG, settings=ST)
    assert t["flatness__a"].mean() > 0.8
    assert t["entropy__a"].mean() > 0.97
    np.testing.assert_allclose(t["centroid__a"].mean(), 0.5, atol=0.02)
    for i in range(4):  # equal bands share the energy equally
        assert t[f"band{i}_db__a"].mean() == pytest.approx(10 * np.log10(0.25), abs=0.3)


def test_log_spectral_distance_matches_loop() -> None:
    rng = np.random.default_rng(1)
    spectra = rng.normal(size=(7, 33))
    ref = rng.normal(size=33)
    expected = [np.sqrt(sum((s[i] - ref[i]) ** 2 for i in range(33)) / 33) for s in spectra]
    np.testing.assert_allclose(log_spectral_distance(spectra, ref), expected, rtol=1e-12)
    with pytest.raises(ValueError, match="nperseg"):
        log_spectral_distance(spectra, ref[:10])


def test_spectral_distance_sees_a_changed_spectrum() -> None:
    healthy = [_sine_rec(0.125, noise=0.01), _sine_rec(0.125, amp=2.2, noise=0.01)]
    table, ref = commissioning_table(healthy, CFG, ST)
    assert set(ref) == {"a", "b"}
    assert table["recording"].tolist() == [0] * 4 + [1] * 4
    # leave-one-recording-out: 2.2 vs 2.0 amplitude is 0.83 dB everywhere
    assert table["spec_dist__a"].iloc[0] == pytest.approx(20 * np.log10(1.1), rel=0.05)
    same = generic_indicators(
        _sine_rec(0.125, amp=2.1, noise=0.01), CFG, settings=ST, reference=ref
    )
    moved = generic_indicators(_sine_rec(0.2, noise=0.01), CFG, settings=ST, reference=ref)
    assert moved["spec_dist__a"].min() > 10 * same["spec_dist__a"].max()


def test_single_recording_uses_window_jackknife() -> None:
    x = np.random.default_rng(2).normal(size=8192)
    rec = Recording(
        [Channel("a", x, 1000.0, "acceleration"), Channel("b", x, 1000.0, "acceleration")]
    )
    table, ref = commissioning_table([rec], CFG, ST)
    spectra = window_spectra(rec, CFG, ST)["a"]
    others = (spectra.sum(axis=0) - spectra[0]) / (len(spectra) - 1)
    assert table["spec_dist__a"].iloc[0] == pytest.approx(
        log_spectral_distance(spectra[:1], others)[0], rel=1e-12
    )
    np.testing.assert_allclose(ref["a"], spectra.mean(axis=0))


def test_windows_skip_gaps() -> None:
    x = np.random.default_rng(3).normal(size=8192)
    x[3000:3100] = np.nan
    ch = Channel("a", x, 1000.0, "acceleration", gaps=((3000, 3100),))
    rec = Recording([ch, Channel("b", np.nan_to_num(x), 1000.0, "acceleration")])
    table = generic_indicators(rec, CFG, settings=ST)
    assert np.isfinite(table.filter(like="__a").to_numpy()).all()
    # windows gap-free in every channel: [0, 2048), [3100, 5148), [5148, 7196)
    np.testing.assert_allclose(table["t_start_s"], [0.0, 3.1, 5.148])
    expected = np.sqrt(np.mean(x[3100:5148] ** 2))
    assert table["rms__a"].iloc[1] == pytest.approx(expected, rel=1e-12)
    assert table["rms__b"].iloc[1] == pytest.approx(expected, rel=1e-12)


def test_settings_validation() -> None:
    with pytest.raises(ValueError, match="nperseg"):
        GenericSettings(window_samples=100, nperseg=256)
    with pytest.raises(ValueError, match="no"):
        generic_indicators(Recording([Channel("z", np.zeros(10), 1.0)]), CFG)


def test_moments_match_scipy() -> None:
    from scipy import stats

    from epicycle.rules.generic_features import _statistics

    x = np.random.default_rng(4).gamma(2.0, 1.0, 3000)
    out = _statistics(x)
    assert out["kurtosis"] == pytest.approx(stats.kurtosis(x, fisher=False), rel=1e-12)
    assert out["skewness"] == pytest.approx(stats.skew(x), rel=1e-12)
