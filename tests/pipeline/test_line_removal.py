"""Discrete lines fixed in Hz leave the carrier-angle signal; order lines stay (issue #17).

A ring signal of two mesh harmonics (carrier orders 65 and 130 of the 16/24/65 bench) plus
noise, tracked with its 130-band carrier tape, with and without line-frequency pickup:
in a run-up the 50 Hz + 150 Hz pickup is cancelled by more than 30 dB while the mesh orders
keep their amplitude within 1 %; at a steady speed with a 0.2 % wander, a mesh harmonic that
sits exactly at 50 Hz is not touched, while a 60 Hz pickup in the same record goes.
"""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.config import load_config
from epicycle.core import AngleSignal, Channel, Recording
from epicycle.kinematics import GearTrain
from epicycle.pipeline import indicator_table as it
from epicycle.pipeline.line_removal import (
    cancel_lines,
    classify,
    remove_discrete_lines,
    steady_speed,
)
from tests.conftest import CONFIGS
from tests.pipeline.speed import analog_tacho, run_up, wobble

FS_HZ = 20480.0
DURATION_S = 12.0
MESH = 65


def _record(angle, lines: list[tuple[float, float]], seed: int = 0) -> Recording:
    """Mesh orders 65 and 130 of the carrier angle ``angle(t)``, noise, ``lines`` (Hz, amp)."""
    cfg = load_config(CONFIGS / "cantabria_b2b.toml")
    assert cfg.tacho is not None
    train = GearTrain.from_config(cfg)
    ratio = abs(train.ratio(cfg.tacho.shaft) / train.ratio("carrier"))
    ppr = cfg.tacho.pulses_per_rev
    t = np.arange(int(DURATION_S * FS_HZ)) / FS_HZ
    carrier = angle(t)
    th = carrier - np.ceil(carrier[0] * ratio * ppr + 1e-9) / ppr / ratio
    x = np.cos(2 * np.pi * MESH * th) + 0.3 * np.cos(2 * np.pi * 2 * MESH * th + 0.4)
    x = x + 0.05 * np.random.default_rng(seed).standard_normal(t.size)
    for f, a in lines:
        x = x + a * np.cos(2 * np.pi * f * t + 1.0)
    chans = [
        Channel("acc_ring", x, FS_HZ, "acceleration", "m/s^2"),
        Channel("tacho", analog_tacho(carrier * ratio, ppr), FS_HZ, "tacho", "V"),
    ]
    return Recording(chans, source="synthetic")


def _track(rec: Recording) -> AngleSignal:
    cfg = load_config(CONFIGS / "cantabria_b2b.toml")
    return it.track_carrier(rec, cfg, None, "acc_ring")[0]


def _amplitude(ang: AngleSignal, order: float) -> float:
    th = np.arange(ang.samples.size) / ang.samples_per_rev
    return 2 * abs(np.mean(ang.samples * np.exp(-2j * np.pi * order * th)))


def _residual_db(clean: AngleSignal, reference: AngleSignal, dirty: AngleSignal) -> float:
    """Power of what the lines left, dB re the lines' own power in the angle domain."""
    left = np.mean((clean.samples - reference.samples) ** 2)
    return float(10 * np.log10(left / np.mean((dirty.samples - reference.samples) ** 2)))


def test_pickup_leaves_a_run_up_and_the_mesh_orders_stay(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    angle = run_up(2.5, 4.9, DURATION_S)
    pickup = [(50.0, 0.3), (150.0, 0.2)]
    reference = _track(_record(angle, []))
    clean = _track(_record(angle, pickup))
    monkeypatch.setattr(it, "REMOVE_DISCRETE_LINES", False)
    dirty = _track(_record(angle, pickup))
    assert _residual_db(clean, reference, dirty) < -30.0
    for order in (MESH, 2 * MESH):
        assert _amplitude(clean, order) == pytest.approx(_amplitude(reference, order), rel=1e-2)
    # the control: without the removal the pickup is in the tracked signal at full power
    assert _residual_db(dirty, reference, dirty) == 0.0
    lines, _ = classify(_record(angle, pickup)["acc_ring"], dirty)
    found = sorted(round(ln.frequency_hz, 1) for ln in lines if ln.fixed_in_hz)
    assert found == [50.0, 150.0]


def test_a_mesh_harmonic_at_50_hz_is_not_notched_but_60_hz_pickup_is(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # carrier at 50/65 rev/s with a ±0.2 % wander: the mesh sits exactly at 50 Hz
    angle = wobble(50.0 / MESH, 0.002, 1.0 / 6.0)
    reference = _track(_record(angle, []))
    clean = _track(_record(angle, [(60.0, 0.3)]))
    assert _amplitude(clean, MESH) == pytest.approx(_amplitude(reference, MESH), rel=1e-2)
    assert _amplitude(clean, 2 * MESH) == pytest.approx(_amplitude(reference, 2 * MESH), rel=1e-2)
    monkeypatch.setattr(it, "REMOVE_DISCRETE_LINES", False)
    rec = _record(angle, [(60.0, 0.3)])
    dirty = _track(rec)
    assert _residual_db(clean, reference, dirty) < -30.0
    lines, _ = classify(rec["acc_ring"], dirty)
    verdict = {round(ln.frequency_hz): ln.fixed_in_hz for ln in lines}
    assert verdict[50] is False  # the mesh harmonics: orders
    assert verdict[100] is False
    assert verdict[60] is True


def test_a_steady_speed_keeps_every_line() -> None:
    """With no speed change to tell an order from a fixed line, nothing is cancelled (the
    orders of a planetary gearbox are too dense to call any line non-kinematic)."""
    angle = run_up(4.9, 4.9, DURATION_S)
    rec = _record(angle, [(50.0, 0.3)])
    cfg = load_config(CONFIGS / "cantabria_b2b.toml")
    ang = it.track_carrier(rec, cfg, None, "acc_ring")[0]
    lines, _ = classify(rec["acc_ring"], ang)
    assert lines
    assert not any(ln.fixed_in_hz for ln in lines)
    # so the removal does not even look: the same signal, no candidates
    assert steady_speed(ang)
    out, candidates = remove_discrete_lines(rec["acc_ring"], ang)
    assert out is ang
    assert candidates == []


def test_cancel_lines_fits_a_drifting_amplitude_exactly() -> None:
    """A line whose amplitude drifts quadratically (within the fitted degree) and whose
    frequency is 0.02 Hz off the one given is removed to rounding (Legendre amplitude)."""
    t = np.linspace(0.0, 10.0, 40_001)
    tau = t / 10.0
    f = 50.0
    x = (1.0 + 0.3 * tau - 0.2 * tau**2) * np.cos(2 * np.pi * (f + 0.02) * t + 0.5)
    ang = AngleSignal(samples=x + 3.0, shaft="carrier", samples_per_rev=400, times_s=t)
    out = cancel_lines(ang, [f])
    assert np.mean(out.samples) == pytest.approx(3.0, abs=1e-3)
    # a 0.02 Hz error over 10 s is a phase ramp of 1.3 rad: not a polynomial, nearly absorbed
    assert np.std(out.samples) < 0.05 * np.std(x)
    exact = cancel_lines(
        AngleSignal(
            samples=(1.0 + 0.3 * tau - 0.2 * tau**2) * np.cos(2 * np.pi * f * t + 0.5),
            shaft="carrier",
            samples_per_rev=400,
            times_s=t,
        ),
        [f],
    )
    assert np.max(np.abs(exact.samples)) < 1e-9


def test_spectrum_is_the_hann_windowed_power_spectrum() -> None:
    """The window applied in the frequency domain equals the periodic Hann window in time."""
    from scipy.signal import get_window

    from epicycle.pipeline.line_removal import _spectrum

    rng = np.random.default_rng(1)
    x = rng.standard_normal(1000) + 3.0 * np.cos(2 * np.pi * 0.1234 * np.arange(1000)) + 2.0
    y = (x - x.mean()) * get_window("hann", x.size, fftbins=True)
    want = np.abs(np.fft.rfft(y)) ** 2
    got = _spectrum(x)
    np.testing.assert_allclose(got, want[: got.size], rtol=0, atol=1e-6 * want.max())


def test_batch_and_stream_read_a_run_up_as_without_pickup(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The pickup raised the ring evidence of one 8-revolution window by 6 dB and lowered the
    sun evidence by up to 7.6 dB; removed, batch and stream (3 s segments, each cleaned on
    its own) read both within 0.5 dB of the record without pickup."""
    from epicycle.pipeline import streaming as sm

    cfg = load_config(CONFIGS / "cantabria_b2b.toml")
    angle = run_up(2.5, 4.9, DURATION_S)
    quiet = _record(angle, [])
    pickup = _record(angle, [(50.0, 0.3), (150.0, 0.2)])
    settings = sm.StreamSettings(window_revs=8, segment_s=3.0, margin_s=0.75)
    cols = ["ring_fault_db", "sun_fault_db"]
    want = it.indicators(quiet, cfg, window_revs=8)[cols].to_numpy()
    batch = it.indicators(pickup, cfg, window_revs=8)[cols].to_numpy()
    stream = sm.IndicatorStream(cfg, settings).run([pickup])[cols].to_numpy()
    assert want.shape == batch.shape == stream.shape == (5, 2)
    np.testing.assert_allclose(batch, want, atol=0.5)
    np.testing.assert_allclose(stream, want, atol=0.5)
    monkeypatch.setattr(it, "REMOVE_DISCRETE_LINES", False)
    monkeypatch.setattr(sm, "REMOVE_DISCRETE_LINES", False)
    assert np.max(np.abs(it.indicators(pickup, cfg, window_revs=8)[cols].to_numpy() - want)) > 5
