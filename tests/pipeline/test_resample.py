"""Computed order tracking: accuracy against analytic tones in run-ups and wobbling speed."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.core import Channel, Recording, SpeedProfile
from epicycle.errors import SignalError
from epicycle.kinematics import GearTrain, PlanetaryStage
from epicycle.pipeline.resample import fft_lowpass, order_track, plan_resampling
from epicycle.pipeline.spectra import order_spectrum
from epicycle.pipeline.speed.tacho import detect_edges, profile_from_edges
from tests.pipeline.speed import analog_tacho, run_up, wobble

FS = 25_600.0
PPR = 130


def _tracked(angle, duration_s, tone, *, spr=1024, max_order=None, fs=FS):  # type: ignore[no-untyped-def]
    t = np.arange(int(duration_s * fs)) / fs
    theta = angle(t)
    tacho = analog_tacho(theta, PPR)
    prof = profile_from_edges(detect_edges(tacho, fs), PPR, shaft="carrier")
    # the profile's angle 0 is the first edge; refer the tone to the same zero
    theta0 = np.ceil(theta[0] * PPR + 1e-9) / PPR
    rec = Recording([Channel("acc", tone(theta - theta0), fs, quantity="acceleration")])
    return order_track(rec, prof, channel="acc", samples_per_rev=spr, max_order=max_order)


def test_order65_runup_5x_accuracy() -> None:
    """A pure order-65 tone through a 5× run-up: one line, |error| < 0.5 %, floor < −80 dB."""
    angle = run_up(1.0, 5.0, 20.0)
    sig = _tracked(angle, 20.0, lambda th: 1.3 * np.cos(2 * np.pi * 65 * th + 0.7))
    spec = order_spectrum(sig)
    k = int(np.argmax(spec.amplitude))
    assert spec.orders[k] == pytest.approx(65.0)
    assert abs(spec.amplitude[k] / 1.3 - 1.0) < 0.005
    assert spec.phase_rad[k] == pytest.approx(0.7, abs=0.01)
    floor = spec.amplitude[np.abs(spec.orders - 65.0) > 1.0].max() / 1.3
    assert 20 * np.log10(floor) < -80.0
    # times map back: the shaft really is at each sample's angle at its time
    np.testing.assert_allclose(np.diff(angle(sig.times_s)).mean() * 1024, 1.0, rtol=1e-6)


def test_speed_wobble_keeps_lines_sharp() -> None:
    """FM of a fixed-frequency view (±10 % speed wobble) disappears in the angle domain."""
    angle = wobble(3.0, 0.1, 0.7)
    tone = lambda th: np.cos(2 * np.pi * 30 * th) + 0.5 * np.cos(2 * np.pi * 97.5 * th + 1.0)  # noqa: E731
    sig = _tracked(angle, 8.0, tone, spr=512, max_order=150.0)
    spec = order_spectrum(sig)
    a30 = spec.amplitude[np.argmin(np.abs(spec.orders - 30))]
    a97 = spec.amplitude[np.argmin(np.abs(spec.orders - 97.5))]
    assert a30 == pytest.approx(1.0, rel=0.005)
    assert a97 == pytest.approx(0.5, rel=0.01)  # non-integer order: Hann scalloping-free bin
    rest = spec.amplitude[(np.abs(spec.orders - 30) > 1) & (np.abs(spec.orders - 97.5) > 1)]
    assert 20 * np.log10(rest.max()) < -75.0


def test_internal_oversampling_for_high_orders() -> None:
    """A wide run-up with a high max_order needs D > 1; a high order stays accurate."""
    angle = run_up(2.0, 8.0, 6.0)
    prof_rate = SpeedProfile("carrier", np.linspace(0, 6, 50), angle(np.linspace(0, 6, 50)))
    plan = plan_resampling(prof_rate, (0.0, 6.0), FS, 512, 200.0)
    assert plan.oversample > 1
    sig = _tracked(
        angle, 6.0, lambda th: 0.4 * np.cos(2 * np.pi * 190 * th), spr=512, max_order=200.0
    )
    spec = order_spectrum(sig)
    k = int(np.argmax(spec.amplitude))
    assert spec.orders[k] == pytest.approx(190.0)
    assert spec.amplitude[k] == pytest.approx(0.4, rel=0.005)


def test_alias_rejected_from_above_max_order() -> None:
    """A strong tone above the kept band must not fold into the kept orders."""
    angle = run_up(4.0, 5.0, 4.0)
    tone = lambda th: np.cos(2 * np.pi * 20 * th) + np.cos(2 * np.pi * 900 * th)  # noqa: E731
    sig = _tracked(angle, 4.0, tone, spr=256, max_order=60.0)
    spec = order_spectrum(sig, max_order=60.0)
    assert spec.amplitude[np.argmin(np.abs(spec.orders - 20))] == pytest.approx(1.0, rel=0.005)
    others = spec.amplitude[np.abs(spec.orders - 20) > 1]
    assert 20 * np.log10(others.max()) < -60.0


def test_other_shaft_through_kinematics() -> None:
    stage = PlanetaryStage.equally_spaced(16, 24, 65, 3)
    train = GearTrain(stage)
    angle = run_up(3.0, 4.0, 4.0)
    t = np.arange(int(4.0 * FS)) / FS
    theta = angle(t)
    prof = profile_from_edges(detect_edges(analog_tacho(theta, PPR), FS), PPR, shaft="carrier")
    theta0 = np.ceil(theta[0] * PPR + 1e-9) / PPR
    rec = Recording([Channel("acc", np.cos(2 * np.pi * 65 * (theta - theta0)), FS)])
    with pytest.raises(SignalError):
        order_track(rec, prof, channel="acc", shaft="sun")
    sig = order_track(rec, prof, channel="acc", shaft="sun", train=train, samples_per_rev=256)
    assert sig.shaft == "sun"
    spec = order_spectrum(sig)
    k = int(np.argmax(spec.amplitude))
    # carrier order 65 = sun order 65·16/81 = 12.84
    assert spec.orders[k] == pytest.approx(65 * 16 / 81, abs=0.6 / sig.n_revs)


def test_gap_in_span_raises() -> None:
    prof = SpeedProfile("carrier", [0.0, 1.0], [0.0, 5.0])
    x = np.ones(1000)
    x[400:410] = np.nan
    rec = Recording([Channel("acc", x, 1000.0, gaps=((400, 410),))])
    with pytest.raises(SignalError, match="gap"):
        order_track(rec, prof, channel="acc", samples_per_rev=64)


def test_fft_lowpass_against_direct_dft() -> None:
    """The FFT-domain kernel equals an obviously-correct direct DFT evaluation."""
    rng = np.random.default_rng(5)
    n, n_out = 240, 120
    x = rng.normal(size=n)
    got = fft_lowpass(x, n, n_out, 20.0, 30.0)
    line = x[0] + (x[-1] - x[0]) * np.arange(n) / (n - 1)
    r = x - line
    expected = []
    for j in range(n_out):
        pos = j * n / n_out
        acc = 0.0
        for k in range(n // 2 + 1):
            g = float(np.clip((30.0 - k) / 10.0, 0, 1))
            g = 0.5 - 0.5 * np.cos(np.pi * g)
            c = np.sum(r * np.exp(-2j * np.pi * k * np.arange(n) / n))
            weight = 1.0 if k == 0 else 2.0
            acc += weight * g * (c * np.exp(2j * np.pi * k * pos / n)).real / n
        expected.append(acc + x[0] + (x[-1] - x[0]) * pos / (n - 1))
    np.testing.assert_allclose(got, expected, atol=1e-10)


def test_spline_kernels_match_scipy_ndimage(monkeypatch: pytest.MonkeyPatch) -> None:
    from epicycle.pipeline import resample

    rng = np.random.default_rng(11)
    y = rng.normal(size=3000)
    pos = np.sort(rng.uniform(0, y.size - 1, 5000))
    pos[[0, -1]] = [0.0, y.size - 1.0]
    fast = resample.spline_interpolate(y, pos)
    monkeypatch.setattr(resample, "_kernels", lambda: None)
    np.testing.assert_allclose(resample.spline_interpolate(y, pos), fast, atol=1e-12)
    # interpolating spline: exact at the samples
    np.testing.assert_allclose(fast[[0, -1]], y[[0, -1]], atol=1e-12)


def test_fir_lowpass_against_direct_convolution() -> None:
    """The block FIR equals a per-sample direct convolution with odd-reflected ends."""
    from epicycle.pipeline.resample import _kaiser_lowpass, fir_lowpass

    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=700))  # a drifting record: the end handling matters
    taps = _kaiser_lowpass(0.1, 0.15)
    half = taps.size // 2
    got = fir_lowpass(x, 0.1, 0.15, step=3)

    def sample(k: int) -> float:  # odd reflection about the end samples
        if k < 0:
            return 2 * x[0] - x[-k]
        if k >= x.size:
            return 2 * x[-1] - x[2 * (x.size - 1) - k]
        return float(x[k])

    expected = [
        sum(taps[j] * sample(i + half - j) for j in range(taps.size)) for i in range(0, x.size, 3)
    ]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(x).max())


def test_fir_lowpass_band_edges() -> None:
    """Pass band flat to 1e-4 up to the pass edge; stop band below −95 dB."""
    from epicycle.pipeline.resample import fir_lowpass

    n = 40_000
    k = np.arange(n)
    for cycles, gain in ((0.02, 1.0), (0.1, 1.0), (0.125, 0.0), (0.3, 0.0)):
        x = np.cos(2 * np.pi * cycles * k + 0.3)
        y = fir_lowpass(x, 0.1, 0.12)[2000:-2000]
        amp = np.sqrt(2 * np.mean(y**2))
        if gain:
            assert amp == pytest.approx(1.0, abs=1e-4)
        else:
            assert 20 * np.log10(amp) < -95.0


@pytest.mark.parametrize("duration_s", [3.0, 0.25])  # block FIR, and FFT filter on a short record
def test_alias_rejected_when_the_band_is_too_wide_to_decimate(duration_s: float) -> None:
    """Band edge above fs/16 (no decimation possible): the anti-alias filter still runs."""
    angle = run_up(8.0, 8.0 + 2.0 * duration_s / 3.0, duration_s)
    tone = lambda th: np.cos(2 * np.pi * 20 * th) + np.cos(2 * np.pi * 1100 * th)  # noqa: E731
    sig = _tracked(angle, duration_s, tone, spr=512, max_order=200.0)
    spec = order_spectrum(sig, max_order=200.0)
    assert spec.amplitude[np.argmin(np.abs(spec.orders - 20))] == pytest.approx(1.0, rel=0.005)
    others = spec.amplitude[np.abs(spec.orders - 20) > 1]
    assert 20 * np.log10(others.max()) < -60.0
