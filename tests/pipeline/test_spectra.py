"""Order spectra, maps, order functions and STFT: exact amplitudes and phases."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.core import AngleSignal
from epicycle.errors import SignalError
from epicycle.pipeline.spectra import (
    order_dft,
    order_function,
    order_map,
    order_spectrum,
    stft_map,
)

SPR = 256


def _signal(n_revs: int = 20, start_rev: int = 3, rev_s: float = 0.5) -> AngleSignal:
    theta = start_rev + np.arange(SPR * n_revs) / SPR
    x = 0.7 * np.cos(2 * np.pi * 12.5 * theta + 0.4) + 0.2 * np.cos(2 * np.pi * 3 * theta - 1.0)
    return AngleSignal(x + 0.1, "carrier", SPR, theta * rev_s, start_rev=start_rev)


def test_order_spectrum_peak_amplitude_and_phase() -> None:
    spec = order_spectrum(_signal())
    i = int(np.argmin(np.abs(spec.orders - 12.5)))
    assert spec.amplitude[i] == pytest.approx(0.7, rel=1e-9)
    assert spec.phase_rad[i] == pytest.approx(0.4, abs=1e-9)
    j = int(np.argmin(np.abs(spec.orders - 3.0)))
    assert spec.amplitude[j] == pytest.approx(0.2, rel=1e-9)
    assert spec.phase_rad[j] == pytest.approx(-1.0, abs=1e-9)
    assert spec.amplitude[0] == pytest.approx(0.1, rel=1e-9)
    peaks = spec.peaks(2)
    assert [round(o, 6) for o, _ in peaks] == [12.5, 3.0]


def test_order_dft_arbitrary_orders_match_direct_sum() -> None:
    sig = _signal()
    got = order_dft(sig, [3.0, 12.5, 0.0, 7.37])
    np.testing.assert_allclose(got.amplitude[:3], [0.2, 0.7, 0.1], rtol=1e-9)
    np.testing.assert_allclose(got.phase_rad[:2], [-1.0, 0.4], atol=1e-9)
    # the chirp-z path (evenly spaced orders) equals the docs/spec.md §5 sum written out
    grid = order_dft(sig, np.arange(0.0, 20.0, 0.37))
    w = np.hanning(sig.samples.size + 1)[:-1]
    for k in (5, 17, 33):
        o = grid.orders[k]
        a = np.sum(w * sig.samples * np.cos(2 * np.pi * o * sig.angle_rev)) / w.sum()
        b = np.sum(w * sig.samples * np.sin(2 * np.pi * o * sig.angle_rev)) / w.sum()
        assert grid.amplitude[k] == pytest.approx(2 * np.hypot(a, b), rel=1e-8, abs=1e-12)


def test_order_map_and_rpm_binning() -> None:
    sig = _signal()
    omap = order_map(sig, revs_per_frame=4, overlap=0.5, max_order=40)
    assert omap.amplitude.shape == (9, 161)
    np.testing.assert_allclose(omap.rpm, 120.0)
    col = int(np.argmin(np.abs(omap.orders - 12.5)))
    np.testing.assert_allclose(omap.amplitude[:, col], 0.7, rtol=1e-9)
    binned = omap.binned(50.0)
    assert binned.rpm.tolist() == [125.0]
    np.testing.assert_allclose(binned.amplitude[0, col], 0.7, rtol=1e-9)
    with pytest.raises(SignalError):
        order_map(sig, revs_per_frame=40)


def test_order_function_both_bandwidths_in_a_runup() -> None:
    """AM order: amplitude follows 1 + 0.5·t; constant-bandwidth frames see the same."""
    spr, revs = 128, 60
    theta = np.arange(spr * revs) / spr
    t = (-1 + np.sqrt(1 + 2 * 0.5 * theta)) / 0.5  # θ = t + t²/4: speed 1 → 1 + t/2 rev/s
    amp = 1.0 + 0.5 * t
    sig = AngleSignal(amp * np.cos(2 * np.pi * 7 * theta + 0.2), "sun", spr, t)
    prop = order_function(sig, 7.0, revs_per_frame=4)
    np.testing.assert_allclose(prop.amplitude, 1.0 + 0.5 * prop.time_s, rtol=0.01)
    np.testing.assert_allclose(prop.phase_rad, 0.2, atol=0.01)
    const = order_function(sig, 7.0, bandwidth_hz=1.0)
    assert const.bandwidth == "constant"
    np.testing.assert_allclose(const.amplitude, 1.0 + 0.5 * const.time_s, rtol=0.01)
    np.testing.assert_allclose(const.rpm, 60 * (1 + 0.5 * const.time_s), rtol=0.02)


def test_stft_map_peak_scaling() -> None:
    fs = 1000.0
    x = 0.3 * np.cos(2 * np.pi * 100 * np.arange(10_000) / fs)
    m = stft_map(x, fs, window_samples=1000)
    assert m.amplitude.shape[0] == 19
    assert m.amplitude.max() == pytest.approx(0.3, rel=1e-6)
    assert m.frequencies_hz[int(np.argmax(m.amplitude[3]))] == pytest.approx(100.0)


@pytest.mark.parametrize(
    ("size", "window_samples", "overlap"),
    [(1000, 1000, 0.5), (1001, 1000, 0.5), (4097, 1024, 0.5), (30_000, 333, 0.25),
     (320_000, 512, 0.5)],  # the last: more frames than one FFT call takes
)  # fmt: skip
def test_stft_map_equals_scipys_short_time_fft(
    size: int, window_samples: int, overlap: float
) -> None:
    from scipy import signal as sps

    from epicycle.pipeline.spectra import window_values

    x = np.random.default_rng(size).standard_normal(size)
    fs = 25600.0
    m = stft_map(x, fs, window_samples=window_samples, overlap=overlap, t0_s=1.5)
    w = window_values("hamming", window_samples)
    hop = max(1, round(window_samples * (1.0 - overlap)))
    ref = sps.ShortTimeFFT(w / w.sum(), hop, fs, scale_to=None)
    p0, p1 = ref.lower_border_end[1], ref.upper_border_begin(size)[1]
    amp = 2.0 * np.abs(ref.stft(x, p0=p0, p1=p1)).T
    amp[:, 0] /= 2.0
    assert m.amplitude.shape == amp.shape
    np.testing.assert_allclose(m.amplitude, amp, rtol=0, atol=1e-14 * amp.max())
    np.testing.assert_allclose(m.time_s, 1.5 + ref.t(size, p0=p0, p1=p1), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(m.frequencies_hz, ref.f)
