"""Speed from vibration: ridge tracking of the mesh line, order choice, fallback."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording
from epicycle.errors import SignalError
from epicycle.kinematics import GearTrain
from epicycle.pipeline.speed import speed_profile
from epicycle.pipeline.tacholess import _fused_angle_error, _viterbi, comb_orders, track_speed
from tests.pipeline_speed import analog_tacho, run_up

FS = 8192.0


def _ring_signal(angle, duration_s: float, seed: int = 0) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Ring-sensor lines of the 16/24/65, N = 3 set: strongest at carrier order 66."""
    t = np.arange(int(duration_s * FS)) / FS
    th = angle(t)
    rng = np.random.default_rng(seed)
    x = np.cos(2 * np.pi * 66 * th) + 0.5 * np.cos(2 * np.pi * 63 * th + 1.0)
    x += 0.5 * np.cos(2 * np.pi * 69 * th) + 0.3 * np.cos(2 * np.pi * 132 * th)
    x += 0.2 * np.cos(2 * np.pi * 3 * th)
    return x + 0.5 * rng.normal(size=t.size)


def test_comb_orders_of_the_bench(bench_config: GearboxConfig) -> None:
    train = GearTrain.from_config(bench_config)
    orders, weights = comb_orders(train, "carrier")
    # ring sensor, 3 sequentially phased planets: lines at multiples of 3 near 65, 130, 195
    assert {63.0, 66.0, 129.0, 195.0} <= set(orders.tolist())
    assert not {65.0, 130.0} & set(orders.tolist())  # cancelled by the phasing
    assert weights[list(orders).index(66.0)] == pytest.approx(1.0)
    housing, _ = comb_orders(train, "carrier", ring_sensor=False)
    np.testing.assert_allclose(housing, [65.0, 130.0, 195.0])
    sun, _ = comb_orders(train, "sun", ring_sensor=False)
    np.testing.assert_allclose(sun, np.array([65.0, 130.0, 195.0]) * 16 / 81, rtol=1e-6)


def test_runup_speed_from_vibration(bench_config: GearboxConfig) -> None:
    duration = 10.0
    angle = run_up(2.0, 4.0, duration)  # carrier 120 → 240 rpm (sun 608 → 1215 rpm)
    rec = Recording([Channel("acc_ring", _ring_signal(angle, duration), FS)])
    prof = speed_profile(rec, bench_config)
    assert prof.source == "vibration"
    assert prof.shaft == "carrier"
    tq = np.linspace(0.5, duration - 0.5, 60)
    rel = prof.rpm_at(tq) / (60 * (2.0 + 0.2 * tq)) - 1
    # tracking the 66 line as GMF (65) would be 1.5 % off: the kinematic check picks 66
    assert np.max(np.abs(rel)) < 0.002
    assert prof.quality > 0.8


def test_failed_tacho_falls_back_to_vibration(bench_config: GearboxConfig) -> None:
    duration = 6.0
    angle = run_up(3.0, 4.0, duration)
    t = np.arange(int(duration * FS)) / FS
    rng = np.random.default_rng(9)
    tacho = analog_tacho(angle(t), 130) + rng.normal(0, 2.0, t.size)  # drowned in noise
    rec = Recording(
        [
            Channel("tacho", tacho, FS, quantity="tacho", unit="V"),
            Channel("acc_ring", _ring_signal(angle, duration, seed=2), FS),
        ]
    )
    prof = speed_profile(rec, bench_config)
    assert prof.source == "vibration"
    np.testing.assert_allclose(prof.rpm_at([3.0]), 60 * 3.5, rtol=0.003)


@pytest.mark.parametrize(("f0_hz", "f1_hz", "seed"), [(2.0, 4.0, 0), (3.0, 3.5, 1)])
def test_line_crossing_a_resonance_does_not_bias_the_angle(
    bench_config: GearboxConfig, f0_hz: float, f1_hz: float, seed: int
) -> None:
    """The strongest comb line (195) turns its phase by π mid-record, as a line crossing a
    structural resonance does; the angle must follow the shaft, not that line's path.

    Demodulating that line alone puts a 1/(2·195) rev = 2.6 mrev step into the angle
    (≈ 1 mrev RMS); the fused estimate trusts it less because it disagrees with the others.
    """
    duration = 8.0
    angle = run_up(f0_hz, f1_hz, duration)
    t = np.arange(int(duration * FS)) / FS
    th = angle(t)
    path = np.pi / (1 + np.exp(-(t - duration / 2) / (0.08 * duration)))
    x = _ring_signal(angle, duration, seed) + 3.0 * np.cos(2 * np.pi * 195 * th + path)
    x += 0.6 * np.cos(2 * np.pi * 129 * th + 2.0)
    prof = speed_profile(Recording([Channel("acc_ring", x, FS)]), bench_config)
    tq = np.linspace(0.1 * duration, 0.9 * duration, 500)
    err = prof.angle_at(tq) - angle(tq)
    err -= err.mean()
    assert np.sqrt(np.mean(err**2)) < 0.4e-3  # rev
    assert np.max(np.abs(err)) < 0.8e-3


def test_single_order_ridge_follows_a_chirp() -> None:
    fs = 2000.0
    t = np.arange(int(8 * fs)) / fs
    x = np.cos(2 * np.pi * (100 * t + 5 * t**2)) + np.cos(2 * np.pi * 300 * t)  # 100 → 180 Hz
    track = track_speed(x, fs, [1.0], (90.0, 190.0), window_s=0.5)
    truth = 100 + 10 * track.time_s
    np.testing.assert_allclose(track.speed_hz[1:-1], truth[1:-1], atol=0.02)
    np.testing.assert_allclose(track.speed_hz, truth, atol=0.3)  # end frames
    assert track.confidence > 0.8


def test_fused_angle_error_recovers_a_common_angle_error() -> None:
    """Lines sharing one angle error δ(θ) give back δ, whatever their weights."""
    spr, revs = 512, 40
    theta = np.arange(revs * spr) / spr
    delta = 1e-3 * np.sin(2 * np.pi * theta / 8.0)
    orders = np.array([30.0, 66.0, 129.0])
    x = sum(
        a * np.cos(2 * np.pi * o * (theta + delta))
        for a, o in zip((1, 0.5, 0.3), orders, strict=True)
    )
    got = _fused_angle_error(x, spr, theta, orders, np.full(3, 1.2), np.array([5.0, 50.0, 9.0]))
    inner = slice(4 * spr, -4 * spr)  # the band-pass rings near the record ends
    diff = (got - delta)[inner]  # up to a constant: the angle origin is free
    assert np.max(np.abs(diff - diff.mean())) < 2e-5  # rev, vs a 1e-3 rev error


def test_viterbi_matches_brute_force() -> None:
    """Dynamic programming equals exhaustive search on a tiny problem."""
    rng = np.random.default_rng(1)
    score = rng.normal(size=(5, 6))
    best, best_path = -np.inf, None
    for code in range(6**5):
        path = [(code // 6**k) % 6 for k in range(5)]
        jumps = np.diff(path)
        if np.any(np.abs(jumps) > 2):
            continue
        value = score[np.arange(5), path].sum() - 0.5 * np.sum((jumps / 4.0) ** 2)
        if value > best:
            best, best_path = value, path
    assert _viterbi(score, 0.5, 2, 4.0).tolist() == best_path


@pytest.mark.slow
def test_simulated_runup_vibration_angle_matches_tacho(bench_config: GearboxConfig) -> None:
    """On the LPM's ring signal, the vibration-derived angle resolves the lines like the tacho."""
    models = pytest.importorskip("epicycle.models")
    from epicycle.pipeline.resample import order_track
    from epicycle.pipeline.spectra import order_spectrum

    try:
        rec = models.simulate(
            bench_config,
            regime="run-up",
            rpm_from=600,
            rpm_to=1200,
            duration_s=4.0,
            fs_hz=20480.0,
            seed=1,
        )
    except Exception as err:  # the simulator is another team's work in progress
        pytest.skip(f"models.simulate unavailable: {err!r}"[:200])
    tacho = speed_profile(rec, bench_config)
    vib = speed_profile(Recording([rec["acc_ring"]]), bench_config)
    assert tacho.source == "tacho"
    assert vib.source == "vibration"
    levels = []
    for prof in (tacho, vib):
        sig = order_track(rec, prof, channel="acc_ring", samples_per_rev=1024, max_order=220)
        spec = order_spectrum(sig, max_order=220)
        levels.append([spec.amplitude[np.argmin(np.abs(spec.orders - o))] for o in (3, 66, 129)])
    np.testing.assert_allclose(levels[1], levels[0], rtol=0.1)
    # mean speed over the record agrees to 0.2 %
    span = tacho.angle_at(3.5) - tacho.angle_at(0.5)
    assert (vib.angle_at(3.5) - vib.angle_at(0.5)) / span == pytest.approx(1.0, abs=2e-3)


def test_vibration_estimate_needs_operating_range(minimal_config: GearboxConfig) -> None:
    rec = Recording([Channel("acc_ring", np.zeros(8192), FS)])
    with pytest.raises(SignalError, match="operating"):
        speed_profile(rec, minimal_config)


def test_real_gearbox_mesh_line_tracked(data_dir) -> None:  # type: ignore[no-untyped-def]
    """Real SpectraQuest vibration (no tacho, fs unknown → cycles/sample): the tracked mesh
    line equals the peak of a zero-padded whole-record FFT (an independent estimate)."""
    import pandas as pd

    path = data_dir / "gearbox_spectraquest" / "h30hz30.csv.gz"
    if not path.exists():
        pytest.skip(f"{path} not present")
    x = pd.read_csv(path)["a1"].to_numpy(dtype=float)
    track = track_speed(x, 1.0, [1.0], (0.070, 0.078), window_s=8192)
    n = 1 << 20
    spectrum = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(x.size), n))
    f = np.fft.rfftfreq(n)
    band = (f > 0.070) & (f < 0.078)
    reference = f[band][np.argmax(spectrum[band])]
    assert np.median(track.speed_hz) == pytest.approx(reference, abs=5e-6)
    assert np.std(track.speed_hz) < 3e-5  # a steady 30 Hz run
    assert track.confidence > 0.5
