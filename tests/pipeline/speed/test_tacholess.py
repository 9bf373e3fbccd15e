"""Speed from vibration: multi-order ridge, ratio traps, confidence, order check, fallback."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording
from epicycle.errors import SignalError
from epicycle.kinematics import GearTrain
from epicycle.pipeline.speed.tacho import speed_profile
from epicycle.pipeline.speed.tacholess import _fused_angle_error, comb_orders, track_speed
from epicycle.pipeline.speed.tacholess_ridge import viterbi
from tests.pipeline.speed import analog_tacho, run_up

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
    # harmonic weights decay 0.84 per harmonic (subharmonic summation, Hermes 1988)
    _, housing_w = comb_orders(train, "carrier", ring_sensor=False)
    np.testing.assert_allclose(housing_w, [1.0, 0.84, 0.84**2])


def test_comb_harmonics_fill_the_band() -> None:
    from epicycle.pipeline.speed.tacholess import comb_harmonics

    top = 1500 / 60 * 16 / 81  # carrier at full sun speed, rev/s
    assert comb_harmonics(65.0, top, 20480.0) == 12  # 5 kHz / (65·4.94·1.15) = 13.5 → cap 12
    assert comb_harmonics(65.0, top, 2048.0) == 2  # 0.4·fs = 819 Hz → 2 harmonics
    assert comb_harmonics(65.0, top, 500.0) == 1  # never fewer than one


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
    assert np.max(np.abs(rel)) < 0.003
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
    assert viterbi(score, 0.5, 2, 4.0).tolist() == best_path


@pytest.mark.slow
def test_simulated_runup_vibration_angle_matches_tacho(bench_config: GearboxConfig) -> None:
    """On the LPM's ring signal, the vibration-derived angle resolves the lines like the tacho."""
    from epicycle.models import simulate
    from epicycle.pipeline.resample import order_track
    from epicycle.pipeline.spectra import order_spectrum

    rec = simulate(
        bench_config,
        regime="run-up",
        rpm_from=600,
        rpm_to=1200,
        duration_s=4.0,
        fs_hz=20480.0,
        seed=1,
    )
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
    # one order alone has no order identity to confirm: the line is seen, and the best other
    # ratio (a neighbouring sideband) explains the data clearly worse
    assert track.detection > 0.9
    assert track.margin > 0.2


# --------------------------------------------------------------------------- robustness

BENCH_LINES = (63, 66, 129, 132, 192, 195, 198, 258, 261, 324, 327, 387, 390, 393)


def _bench_lines(angle, duration_s: float, amps: dict[int, float], snr_db: float, seed: int):  # type: ignore[no-untyped-def]
    """Ring-sensor lines (carrier orders → amplitude) plus white noise at ``snr_db``."""
    rng = np.random.default_rng(seed)
    th = angle(np.arange(int(duration_s * FS)) / FS)
    x = sum(a * np.cos(2 * np.pi * k * th + rng.uniform(0, 2 * np.pi)) for k, a in amps.items())
    x = np.asarray(x)
    return x + rng.normal(size=x.size) * np.std(x) * 10 ** (-snr_db / 20)


def _speed_error(prof, angle, t0_s: float, t1_s: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """|speed/true − 1| over 0.2 s windows (angle differences)."""
    t = np.linspace(t0_s, t1_s, 200)
    est = prof.angle_at(t + 0.1) - prof.angle_at(t - 0.1)
    return np.asarray(np.abs(est / (angle(t + 0.1) - angle(t - 0.1)) - 1))


def test_comb_score_matches_slow_loop() -> None:
    """Vectorised comb score = the definition, evaluated tooth by tooth."""
    from epicycle.pipeline.speed.tacholess_ridge import SUBHARMONIC_WEIGHT, comb_score

    rng = np.random.default_rng(3)
    ev = rng.normal(size=(4, 300)).astype(np.float32)
    ev[:, -1] = 0.0
    grid = np.linspace(2.0, 9.0, 17)
    o, w = np.array([3.0, 6.0, 10.0]), np.array([1.0, 0.5, 0.8])
    fast = comb_score(ev, 0.5, grid, o, w)
    for f in range(4):
        for g, speed in enumerate(grid):
            want = 0.0
            for ok, wk in zip(o, w, strict=True):
                want += wk * ev[f, min(round(ok * speed / 0.5), 299)]
                if ok / 2 not in o:  # 3/2 and 5 are no comb orders, 6/2 = 3 is
                    half = ev[f, min(round(ok / 2 * speed / 0.5), 299)]
                    want -= SUBHARMONIC_WEIGHT * wk * max(half, 0.0)
            assert fast[f, g] == pytest.approx(want, rel=1e-5, abs=1e-5)


def test_four_thirds_trap_avoided(bench_config: GearboxConfig) -> None:
    """Lines at 4/3 of the three dominant kinematic orders (88, 172, 260 = 4/3 × 66, 129,
    195; e.g. a neighbouring machine) are 20 dB above the true ring lines: a comb of those
    three orders prefers 4/3 of the speed (the former estimator did, with confidence 1).
    The many-line comb with capped evidence keeps the true speed and stays confident."""
    duration = 8.0
    angle = run_up(2.0, 3.5, duration)
    amps = {k: 0.3 for k in BENCH_LINES} | {88: 3.0, 172: 3.0, 260: 3.0}
    x = _bench_lines(angle, duration, amps, 20.0, seed=4)
    prof = speed_profile(Recording([Channel("acc_ring", x, FS)]), bench_config)
    assert prof.source == "vibration"
    err = _speed_error(prof, angle, 0.5, duration - 0.5)
    assert np.percentile(err, 95) < 0.002  # 4/3 would be 0.33
    assert prof.quality > 0.6


def test_confidence_low_on_pure_noise(bench_config: GearboxConfig) -> None:
    rng = np.random.default_rng(5)
    white = rng.normal(size=int(6 * FS))
    for x in (white, np.cumsum(white) * 0.02 + white):  # white and red noise
        prof = speed_profile(Recording([Channel("acc_ring", x, FS)]), bench_config)
        assert prof.quality < 0.05


def test_confidence_low_when_the_order_identity_is_ambiguous(bench_config: GearboxConfig) -> None:
    """A single line fits 258, 261, 195, ... of as many speeds: found, but not identified."""
    duration = 6.0
    angle = run_up(3.0, 3.6, duration)
    x = _bench_lines(angle, duration, {261: 1.0}, 20.0, seed=6)
    clear = _bench_lines(angle, duration, {k: 1.0 for k in BENCH_LINES}, 20.0, seed=6)
    quality = [
        speed_profile(Recording([Channel("acc_ring", s, FS)]), bench_config).quality
        for s in (x, clear)
    ]
    assert quality[0] < 0.3
    assert quality[1] > 0.8


def test_order_check_finds_a_wrong_ratio(bench_config: GearboxConfig) -> None:
    """A profile at 4/3 of the true speed: the order check points back by 3/4, and the
    confidence of the wrong profile is low."""
    from epicycle.core import SpeedProfile
    from epicycle.pipeline.speed.tacholess import order_check

    duration = 6.0
    angle = run_up(3.0, 3.6, duration)
    x = _bench_lines(angle, duration, {k: 1.0 for k in BENCH_LINES}, 20.0, seed=7)
    train = GearTrain.from_config(bench_config)
    o, w = comb_orders(train, "carrier", harmonics=6)
    t = np.linspace(0.0, duration, 200)
    ch = Channel("acc_ring", x, FS)
    right = order_check(ch, SpeedProfile("carrier", t, angle(t), source="vibration"), o, w)
    wrong = order_check(ch, SpeedProfile("carrier", t, angle(t) * 4 / 3, source="vibration"), o, w)
    assert right.best_ratio == 1.0
    assert right.confidence > 0.8
    assert wrong.best_ratio == pytest.approx(0.75, rel=2e-3)
    assert wrong.confidence < 0.2


def _fixed_axis_gear(angle, duration_s: float, snr_db: float, seed: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Housing sensor of a 23/37 spur pair (not a planetary set, not the LPM): 4 mesh
    harmonics shaped by a resonance at 1.5 kHz, AM at both shaft orders, shaft lines."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * FS)) / FS
    th1 = angle(t)
    mesh_hz = np.gradient(th1, t) * 23
    am = 1 + 0.3 * np.cos(2 * np.pi * th1) + 0.2 * np.cos(2 * np.pi * th1 * 23 / 37 + 1)
    x = 0.3 * np.cos(2 * np.pi * th1)
    for h in range(1, 5):
        r = h * mesh_hz / 1500.0
        gain = 1 / np.sqrt((1 - r**2) ** 2 + (0.1 * r) ** 2) / h
        x = x + gain * am * np.cos(2 * np.pi * h * 23 * th1 + rng.uniform(0, 6.3))
    return np.asarray(x + rng.normal(size=t.size) * np.std(x) * 10 ** (-snr_db / 20))


@pytest.mark.parametrize("snr_db", [20.0, 10.0])
def test_fixed_axis_gear_run_up(snr_db: float) -> None:
    """Run-up 600 → 2400 rpm of a generic gear, comb = GMF harmonics of the pinion."""
    from epicycle.pipeline.speed.tacholess import tacholess_profile

    duration = 6.0
    angle = run_up(10.0, 40.0, duration)
    ch = Channel("acc", _fixed_axis_gear(angle, duration, snr_db, seed=8), FS)
    prof = tacholess_profile(ch, 23.0 * np.arange(1, 4), (300.0, 3000.0), shaft="pinion")
    err = _speed_error(prof, angle, 0.5, duration - 0.5)
    assert np.percentile(err, 95) < 0.001
    assert prof.quality > 0.7


@pytest.mark.parametrize(("snr_db", "seed"), [(20.0, 1), (10.0, 2)])
def test_lpm_run_up_without_tacho(bench_config: GearboxConfig, snr_db: float, seed: int) -> None:
    """LPM run-up 300 → 1500 rpm (10 s), tacho dropped: speed within 1 % (95 % of 0.2 s
    windows after the first second, where the 300 rpm vibration is weakest)."""
    from epicycle.models import simulate

    rec = simulate(
        bench_config,
        regime="run-up",
        rpm_from=300,
        rpm_to=1500,
        duration_s=10.0,
        noise_snr_db=snr_db,
        seed=seed,
    )
    truth = speed_profile(rec, bench_config)
    prof = speed_profile(Recording([rec["acc_ring"]]), bench_config)
    assert truth.source == "tacho"
    assert prof.source == "vibration"
    err = _speed_error(prof, truth.angle_at, 1.0, 9.5)
    assert np.percentile(err, 95) < 0.01
    assert np.median(err) < 0.001
    assert prof.quality > 0.5


def test_wrong_ratio_profile_is_moved_back(bench_config: GearboxConfig) -> None:
    """Given a profile at 4/3 of the speed, the order-domain check rescales and re-refines it
    to the true speed, with a high confidence."""
    from epicycle.core import SpeedProfile
    from epicycle.pipeline.speed.tacholess import _checked

    duration = 6.0
    angle = run_up(3.0, 3.6, duration)
    x = _bench_lines(angle, duration, {k: 1.0 for k in BENCH_LINES}, 20.0, seed=9)
    o, w = comb_orders(GearTrain.from_config(bench_config), "carrier", harmonics=6)
    t = np.linspace(0.0, duration, 200)
    wrong = SpeedProfile("carrier", t, angle(t) * 4 / 3, source="vibration")
    fixed = _checked(Channel("acc_ring", x, FS), wrong, o, w, (1.0, 5.0))
    assert np.percentile(_speed_error(fixed, angle, 0.5, duration - 0.5), 95) < 0.001
    assert fixed.quality > 0.8
    # the configured speed range is the seed: a move out of it (3.3 rev/s < 4.0) is refused
    kept = _checked(Channel("acc_ring", x, FS), wrong, o, w, (4.0, 6.0))
    np.testing.assert_allclose(kept.angle_rev, wrong.angle_rev)
    assert kept.quality < 0.2


def test_lost_lines_are_flagged_and_lower_the_quality(bench_config: GearboxConfig) -> None:
    """The lines vanish between 3 s and 5 s (e.g. a sensor cable fault): the knots there are
    flagged and the quality drops below that of the intact record."""
    duration = 8.0
    angle = run_up(3.0, 3.6, duration)
    t = np.arange(int(duration * FS)) / FS
    rng = np.random.default_rng(10)
    lines = sum(np.cos(2 * np.pi * k * angle(t) + rng.uniform(0, 6.3)) for k in BENCH_LINES)
    noise = rng.normal(size=t.size) * 0.5
    gap = (t > 3.0) & (t < 5.0)
    profiles = [
        speed_profile(Recording([Channel("acc_ring", lines * ~gap + noise, FS)]), bench_config),
        speed_profile(Recording([Channel("acc_ring", lines + noise, FS)]), bench_config),
    ]
    lost, intact = profiles
    inside = (lost.times_s > 3.5) & (lost.times_s < 4.5)
    outside = (lost.times_s > 1.0) & (lost.times_s < 2.5)
    assert np.all(lost.pulse_flags[inside] == 1)
    assert np.all(lost.pulse_flags[outside] == 0)
    assert not np.any(intact.pulse_flags[(intact.times_s > 0.5) & (intact.times_s < 7.5)])
    assert lost.quality < 0.8 * intact.quality


def test_dead_first_sensor_does_not_decide(bench_config: GearboxConfig) -> None:
    """Two ring sensors, the first one dead (noise only): the estimate comes from the second."""
    from epicycle.config import SensorSection

    cfg = bench_config.model_copy(
        update={
            "sensors": (
                SensorSection(channel="acc_dead", location="ring"),
                *bench_config.sensors,
            )
        }
    )
    duration = 6.0
    angle = run_up(3.0, 3.6, duration)
    good = _bench_lines(angle, duration, {k: 1.0 for k in BENCH_LINES}, 20.0, seed=11)
    dead = np.random.default_rng(12).normal(size=good.size)
    rec = Recording([Channel("acc_dead", dead, FS), Channel("acc_ring", good, FS)])
    prof = speed_profile(rec, cfg)
    assert prof.quality > 0.8
    assert np.percentile(_speed_error(prof, angle, 0.5, duration - 0.5), 95) < 0.001


def _planet_pass_signal(angle, stage, duration_s: float, snr_db: float, seed: int):  # type: ignore[no-untyped-def]
    """Ring sensor of any planetary set, built independently of the LPM (McFadden & Smith
    1985): each planet's mesh signal (3 harmonics) seen through a Hann lobe of width 1/N
    carrier revolutions around its passage, summed over the planets."""
    rng = np.random.default_rng(seed)
    th = angle(np.arange(int(duration_s * FS)) / FS)  # carrier revolutions
    n = stage.n_planets
    phases = rng.uniform(0, 2 * np.pi, 3)
    x = np.zeros(th.size)
    for alpha in stage.planet_angles_rad:
        u = (th + alpha / (2 * np.pi) + 0.5) % 1.0 - 0.5  # planet's distance to the sensor
        lobe = np.where(np.abs(u) < 0.5 / n, np.cos(np.pi * u * n) ** 2, 0.0)
        mesh = stage.ring_teeth * (th + alpha / (2 * np.pi))
        x += lobe * sum(
            np.cos(2 * np.pi * h * mesh + p) / h for h, p in zip((1, 2, 3), phases, strict=True)
        )
    return x + rng.normal(size=x.size) * np.std(x) * 10 ** (-snr_db / 20)


def test_another_planetary_set_four_planets() -> None:
    """A 19/31/81 set with 4 planets (not the study's set, not the LPM): the comb of its
    planet-pass-surviving lines tracks a run-up of the carrier 2 → 3.5 rev/s at 15 dB."""
    from epicycle.kinematics import PlanetaryStage
    from epicycle.pipeline.speed.tacholess import tacholess_profile

    stage = PlanetaryStage.equally_spaced(19, 31, 81, 4)
    train = GearTrain(stage)
    o, w = comb_orders(train, "carrier", harmonics=3)
    assert set(o.tolist()) >= {80.0, 84.0, 160.0, 164.0, 244.0}  # multiples of N = 4
    duration = 6.0
    angle = run_up(2.0, 3.5, duration)
    ch = Channel("acc_ring", _planet_pass_signal(angle, stage, duration, 15.0, seed=13), FS)
    prof = tacholess_profile(ch, o, (30.0, 300.0), shaft="carrier", weights=w)
    assert np.percentile(_speed_error(prof, angle, 0.5, duration - 0.5), 95) < 0.002
    assert prof.quality > 0.7
