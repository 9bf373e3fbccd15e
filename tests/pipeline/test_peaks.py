"""Order-spectrum peaks at half and quarter orders in a run-up read within 1 % (issue #17).

Before the interpolated DFT, a tone halfway between two bins read 3.7–4 % high (a parabola
through the Hann bins' dB values), while integer orders were exact. Each peak is checked
against the analytic amplitude and against a plain DFT of the same tracked signal evaluated
at the true order (a direct sum, no FFT).
"""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.core import AngleSignal, Channel, Recording
from epicycle.pipeline.resample import order_track
from epicycle.pipeline.spectra import order_spectrum
from epicycle.pipeline.speed import detect_edges, profile_from_edges
from tests.pipeline.speed import analog_tacho, run_up

FS_HZ = 25_600.0
PPR = 130
#: (order, peak amplitude): half, quarter, three-quarter and integer orders of the tracked shaft
TONES = ((7.5, 0.7), (130.5, 1.0), (64.25, 0.3), (33.75, 0.15), (66.0, 2.0))


def _run_up_signal(n_revs_odd: bool) -> AngleSignal:
    # a 2 → 3.4 rev/s run-up: 18 whole revolutions in 7 s, 19 in 7.3 s
    duration = 7.0 if not n_revs_odd else 7.3
    t = np.arange(int(duration * FS_HZ)) / FS_HZ
    theta = run_up(2.0, 2.0 + 0.2 * duration, duration)(t)
    prof = profile_from_edges(detect_edges(analog_tacho(theta, PPR), FS_HZ), PPR, shaft="carrier")
    th = theta - np.ceil(theta[0] * PPR + 1e-9) / PPR
    x = sum(a * np.cos(2 * np.pi * o * th + 0.3 * k) for k, (o, a) in enumerate(TONES))
    x = x + 0.01 * np.random.default_rng(0).standard_normal(t.size)
    rec = Recording([Channel("acc", x, FS_HZ, quantity="acceleration")])
    return order_track(rec, prof, channel="acc", samples_per_rev=512, max_order=200.0)


def _plain_dft(sig: AngleSignal, order: float) -> float:
    """Hann-windowed peak amplitude at ``order`` by a direct sum over the whole revolutions."""
    n = sig.n_revs * sig.samples_per_rev
    theta = np.arange(n) / sig.samples_per_rev
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)
    return float(
        2 * abs(np.sum(sig.samples[:n] * w * np.exp(-2j * np.pi * order * theta))) / w.sum()
    )


@pytest.mark.parametrize("odd", [False, True])
def test_non_integer_order_peaks_within_one_percent(odd: bool) -> None:
    sig = _run_up_signal(odd)
    assert (sig.n_revs % 2 == 1) == odd  # odd: half orders fall between bins, too
    spec = order_spectrum(sig, max_order=200.0)
    peaks = spec.peaks(len(TONES), min_order=1.0)
    found = {round(o * 4) / 4: (o, a) for o, a in peaks}
    assert set(found) == {o for o, _ in TONES}
    for order, amp in TONES:
        o, a = found[order]
        assert o == pytest.approx(order, abs=0.01)
        assert a == pytest.approx(amp, rel=0.01)
        assert a == pytest.approx(_plain_dft(sig, order), rel=0.01)
        if float(order).is_integer():
            assert a == pytest.approx(amp, rel=1e-3)
            assert o == pytest.approx(order, abs=1e-6)


def test_parabola_was_four_percent_high() -> None:
    """The former estimate (parabola in dB, still used off the DFT bin grid) on the same bins."""
    sig = _run_up_signal(True)
    spec = order_spectrum(sig, max_order=200.0)
    k = int(np.argmin(np.abs(spec.orders - 130.5)))
    k = k if spec.amplitude[k] >= spec.amplitude[k + 1] else k + 1
    from epicycle.pipeline.spectra import _parabolic_peak

    _, parabola = _parabolic_peak(spec.orders, spec.amplitude, k)
    assert parabola / 1.0 - 1.0 > 0.02  # what issue #17 saw
