"""Carrier TSA, planet separation and sun average on synthetic ring-sensor signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.core import AngleSignal
from epicycle.errors import SignalError
from epicycle.kinematics import PlanetaryStage
from epicycle.pipeline import metrics as mt
from epicycle.pipeline.tsa import averages as tsa
from epicycle.pipeline.tsa.residual import OrderModel, residual_signal
from tests.pipeline.tsa import BENCH_STAGE, Defects, ring_sensor_signal

Q = 12  # samples per tooth of the synthetic signals (780 = 65·12 per carrier rev)


def _angle(x: np.ndarray, spr: int, shaft: str = "carrier", start_rev: int = 0) -> AngleSignal:
    return AngleSignal(x, shaft, spr, np.arange(x.size) / spr, float(start_rev))


# --------------------------------------------------------------------------- carrier TSA


def test_carrier_tsa_recovers_periodic_part_and_noise_estimate() -> None:
    spr, n_revs, sigma = 256, 400, 0.5
    theta = np.arange(spr) / spr
    periodic = np.cos(2 * np.pi * 5 * theta) + 0.3 * np.sin(2 * np.pi * 17 * theta)
    rng = np.random.default_rng(3)
    x = np.tile(periodic, n_revs) + sigma * rng.standard_normal(spr * n_revs)
    avg = tsa.synchronous_average(_angle(x, spr), teeth=5)
    assert avg.n_averages == n_revs
    assert avg.coverage == 1.0
    err = float(np.sqrt(np.mean((avg.samples - periodic) ** 2)))
    assert err == pytest.approx(sigma / np.sqrt(n_revs), rel=0.1)
    assert avg.noise_rms == pytest.approx(sigma / np.sqrt(n_revs), rel=0.05)
    assert avg.convergence.size == n_revs - 1
    # the change of the average after adding the k-th revolution decays like 1/k
    early, late = avg.convergence[8:16].mean(), avg.convergence[-50:].mean()
    assert late < early / 10


def test_carrier_tsa_against_slow_loop() -> None:
    sig = ring_sensor_signal(n_revs=6, noise=0.2, samples_per_rev=130)
    fast = tsa.carrier_tsa(sig, BENCH_STAGE)
    slow = np.zeros(130)
    for r in range(6):
        slow += sig.samples[r * 130 : (r + 1) * 130] / 6
    np.testing.assert_allclose(fast.samples, slow, atol=1e-12)
    assert fast.teeth == 65


def test_tsa_rejects_bad_inputs() -> None:
    with pytest.raises(SignalError):
        tsa.carrier_tsa(_angle(np.zeros(512), 256, shaft="sun"), BENCH_STAGE)
    with pytest.raises(SignalError):
        tsa.synchronous_average(_angle(np.zeros(100), 256))
    held = PlanetaryStage(16, 24, 65, BENCH_STAGE.planet_angles_rad, fixed="carrier")
    with pytest.raises(SignalError):
        tsa.mesh_per_carrier_rev(held)


def test_mesh_per_carrier_rev_ring_and_sun_fixed() -> None:
    assert tsa.mesh_per_carrier_rev(BENCH_STAGE) == 65
    sun_fixed = PlanetaryStage(16, 24, 65, BENCH_STAGE.planet_angles_rad, "sun", "ring")
    assert tsa.mesh_per_carrier_rev(sun_fixed) == 16


# --------------------------------------------------------------------------- planet pass


def test_pass_angles() -> None:
    np.testing.assert_allclose(
        tsa.pass_angles_rev(BENCH_STAGE, 90.0), [30 / 360, 270 / 360, 150 / 360]
    )


@pytest.mark.parametrize("beta", [90.0, 20.0, 211.0])
def test_planet_pass_phase_estimate(beta: float) -> None:
    sig = ring_sensor_signal(n_revs=24, sensor_angle_deg=beta, noise=0.5)
    est = tsa.estimate_planet_pass_phase(sig, BENCH_STAGE)
    period = 360.0 / 3
    err = (est.sensor_angle_deg - beta + period / 2) % period - period / 2
    assert abs(err) < 2.0
    assert est.modulation > 0.1
    assert est.source == "estimated"


def test_planet_pass_modulation_is_zero_without_planet_pass() -> None:
    spr = 780
    theta = np.arange(24 * spr) / spr
    x = np.cos(2 * np.pi * 66 * theta) + 0.1 * np.random.default_rng(0).standard_normal(theta.size)
    est = tsa.estimate_planet_pass_phase(_angle(x, spr), BENCH_STAGE)
    assert est.modulation < 0.02


def test_pass_window_shapes() -> None:
    d = np.array([-0.2, -0.1, 0.0, 0.1, 0.2])
    np.testing.assert_allclose(tsa.pass_window(d, 0.4, "hann"), [0, 0.5, 1, 0.5, 0], atol=1e-12)
    np.testing.assert_allclose(tsa.pass_window(d, 0.4, "rect"), [0, 1, 1, 1, 0])
    tk = tsa.pass_window(d, 0.4, "tukey", taper=0.5)
    assert tk[2] == 1.0
    assert tk[0] == 0.0
    assert 0 < tk[1] <= 1
    with pytest.raises(SignalError):
        tsa.pass_window(d, 0.4, "kaiser")


# --------------------------------------------------------------------------- separation


def test_only_planet2_average_shows_planet2_defect() -> None:
    defects = Defects(planet=2, planet_tooth=7.0)
    sig = ring_sensor_signal(n_revs=48, defects=defects, noise=0.3)
    avgs = tsa.planet_averages(sig, BENCH_STAGE, 90.0)
    assert [a.name for a in avgs] == ["planet1", "planet2", "planet3"]
    assert all(a.samples.size == 24 * Q and a.teeth == 24 for a in avgs)
    assert all(a.coverage == 1.0 for a in avgs)
    res = [residual_signal(a.samples, OrderModel(24)) for a in avgs]
    peaks = [float(np.max(r)) for r in res]
    # the impulse sits at the defective tooth of planet 2 (bin 7·Q) ...
    assert abs(int(np.argmax(res[1])) - 7 * Q) <= 1
    # ... and is several times stronger there than the leakage into planets 1 and 3
    assert peaks[1] > 4 * max(peaks[0], peaks[2])
    assert mt.kurtosis(res[1]) > 3 * max(mt.kurtosis(res[0]), mt.kurtosis(res[2]))


def test_healthy_planet_averages_hold_only_mesh_harmonics() -> None:
    sig = ring_sensor_signal(n_revs=24, noise=0.0)
    for a in tsa.planet_averages(sig, BENCH_STAGE, 90.0):
        # mesh harmonics 24 and 48 of the planet revolution, nothing else
        assert np.max(np.abs(residual_signal(a.samples, OrderModel(24, shaft_orders=0)))) < 1e-9
        amp = mt.harmonic_amplitudes(a.samples, [24, 48])
        assert amp[0] > 0.5
        assert amp[1] == pytest.approx(0.4 * amp[0], rel=0.05)


def test_sun_average_shows_sun_defect_and_planets_do_not() -> None:
    defects = Defects(sun_tooth=11.0)
    sig = ring_sensor_signal(n_revs=48, defects=defects, noise=0.3)
    sun = tsa.sun_average(sig, BENCH_STAGE, 90.0)
    assert sun.samples.size == 16 * Q
    assert sun.teeth == 16
    assert sun.coverage == 1.0
    res = residual_signal(sun.samples, OrderModel(16))
    peak = int(np.argmax(res))
    assert abs(peak - 11 * Q) <= 1
    # one impulse per sun revolution: nothing comparable more than a tooth away
    far = np.abs((np.arange(res.size) - peak + res.size // 2) % res.size - res.size // 2) > Q
    assert np.max(res[far]) < 0.3 * res[peak]
    # the sun tooth meets the same planet teeth every gcd(16, 24) = 8 teeth, so in a planet
    # average the sun defect is periodic over 8 teeth: orders of the planet revolution that
    # are multiples of 24/8 = 3 only (what the planet fault evidence excludes)
    clean = ring_sensor_signal(n_revs=48, defects=defects, noise=0.0)
    for a in tsa.planet_averages(clean, BENCH_STAGE, 90.0):
        r = residual_signal(a.samples, OrderModel(24))
        spec = np.abs(np.fft.rfft(r))
        k = np.arange(spec.size)
        assert np.sum(spec[k % 3 != 0] ** 2) < 1e-12 * np.sum(spec[k % 3 == 0] ** 2)


def test_separation_with_resampling_from_1024_per_rev() -> None:
    # 1024 samples per carrier rev are resampled to 65·12: the defect must still be found
    defects = Defects(planet=3, planet_tooth=15.0, width_teeth=0.25)
    sig = ring_sensor_signal(n_revs=48, samples_per_rev=1024, defects=defects, noise=0.2)
    avgs = tsa.planet_averages(sig, BENCH_STAGE, 90.0)
    q = tsa.default_samples_per_tooth(sig, 65, 3)
    assert q == 18
    assert avgs[2].samples.size == 24 * q
    res = residual_signal(avgs[2].samples, OrderModel(24))
    assert abs(int(np.argmax(res)) - 15 * q) <= 2


def test_start_rev_keeps_tooth_alignment() -> None:
    # a window that starts at carrier rev 13 yields the same planet average (same bins)
    a = ring_sensor_signal(n_revs=24, start_rev=0, defects=Defects(planet=1))
    b = ring_sensor_signal(n_revs=24, start_rev=13, defects=Defects(planet=1))
    pa = tsa.planet_averages(a, BENCH_STAGE, 90.0)[0].samples
    pb = tsa.planet_averages(b, BENCH_STAGE, 90.0)[0].samples
    np.testing.assert_allclose(pa, pb, atol=1e-9)


def test_planet_average_against_slow_loop() -> None:
    sig = ring_sensor_signal(n_revs=5, samples_per_rev=65 * 6, noise=0.1)
    q, zp, m = 6, 24, 65
    fast = tsa.planet_averages(sig, BENCH_STAGE, 90.0, tsa.SeparationSettings(samples_per_tooth=q))
    for n, alpha in enumerate(BENCH_STAGE.planet_angles_rad):
        acc = np.zeros(zp * q)
        wsum = np.zeros(zp * q)
        centre = (90.0 / 360 - alpha / (2 * math.pi)) % 1.0
        for i, x in enumerate(sig.samples):
            theta = i / (m * q)
            d = (theta - centre + 0.5) % 1.0 - 0.5
            w = math.cos(math.pi * d * 3) ** 2 if abs(d) < 1 / 6 else 0.0
            tooth = (m * theta + m * alpha / (2 * math.pi)) % zp
            b = round(tooth * q) % (zp * q)
            acc[b] += w * x
            wsum[b] += w
        covered = wsum > 0
        np.testing.assert_allclose(
            fast[n].samples[covered], acc[covered] / wsum[covered], atol=1e-12
        )


def test_sun_average_against_slow_loop() -> None:
    sig = ring_sensor_signal(n_revs=4, samples_per_rev=65 * 6, noise=0.1)
    q, zs, m = 6, 16, 65
    fast = tsa.sun_average(sig, BENCH_STAGE, 90.0, tsa.SeparationSettings(samples_per_tooth=q))
    acc = np.zeros(zs * q)
    wsum = np.zeros(zs * q)
    for alpha in BENCH_STAGE.planet_angles_rad:
        centre = (90.0 / 360 - alpha / (2 * math.pi)) % 1.0
        for i, x in enumerate(sig.samples):
            theta = i / (m * q)
            d = (theta - centre + 0.5) % 1.0 - 0.5
            w = math.cos(math.pi * d * 3) ** 2 if abs(d) < 1 / 6 else 0.0
            tooth = (m * theta - zs * alpha / (2 * math.pi)) % zs
            b = round(tooth * q) % (zs * q)
            acc[b] += w * x
            wsum[b] += w
    np.testing.assert_allclose(fast.samples, acc / wsum, atol=1e-12)


def test_noise_estimate_of_planet_average() -> None:
    sigma = 1.0
    sig = ring_sensor_signal(n_revs=96, noise=sigma, seed=7)
    clean = ring_sensor_signal(n_revs=96, noise=0.0)
    noisy_avg = tsa.planet_averages(sig, BENCH_STAGE, 90.0)[0]
    clean_avg = tsa.planet_averages(clean, BENCH_STAGE, 90.0)[0]
    err = float(np.sqrt(np.mean((noisy_avg.samples - clean_avg.samples) ** 2)))
    # the estimate also holds the (deterministic) leakage scatter, so it may only overestimate
    assert err == pytest.approx(noisy_avg.noise_rms, rel=0.35)
    assert noisy_avg.n_averages > 1
    assert noisy_avg.convergence[-1] < noisy_avg.convergence[5]


def test_partial_coverage_is_reported() -> None:
    # one carrier revolution covers only part of each planet's teeth at the pass centre
    sig = ring_sensor_signal(n_revs=1)
    avg = tsa.planet_averages(sig, BENCH_STAGE, 90.0, tsa.SeparationSettings(width_rev=0.05))[0]
    assert 0 < avg.coverage < 1
    assert np.all(np.isfinite(avg.samples))


def test_unequally_spaced_planets() -> None:
    # offsets Q·M·α/2π are fractional here (nearest-bin rounding, < 1/(2Q) tooth)
    stage = PlanetaryStage(16, 24, 65, tuple(math.radians(a) for a in (0.0, 100.0, 230.0)))
    sig = ring_sensor_signal(stage, n_revs=48, defects=Defects(planet=2, planet_tooth=9.0))
    avgs = tsa.planet_averages(sig, stage, 90.0)
    res = [residual_signal(a.samples, OrderModel(24)) for a in avgs]
    assert abs(int(np.argmax(res[1])) - 9 * Q) <= 1
    assert float(np.max(res[1])) > 3 * max(float(np.max(res[0])), float(np.max(res[2])))


def test_separate_equals_the_two_functions() -> None:
    sig = ring_sensor_signal(n_revs=12, noise=0.2, defects=Defects(sun_tooth=2.0))
    planets, sun = tsa.separate(sig, BENCH_STAGE, 90.0)
    for a, b in zip(planets, tsa.planet_averages(sig, BENCH_STAGE, 90.0), strict=True):
        np.testing.assert_array_equal(a.samples, b.samples)
    np.testing.assert_array_equal(sun.samples, tsa.sun_average(sig, BENCH_STAGE, 90.0).samples)


def test_noise_samples_estimate_the_average_error() -> None:
    spr, n_revs, sigma = 128, 200, 1.0
    periodic = np.cos(2 * np.pi * 3 * np.arange(spr) / spr)
    x = np.tile(periodic, n_revs) + sigma * np.random.default_rng(11).standard_normal(spr * n_revs)
    avg = tsa.synchronous_average(_angle(x, spr))
    err = float(np.sqrt(np.mean((avg.samples - periodic) ** 2)))
    half = float(np.sqrt(np.mean(avg.noise_samples**2)))
    assert half == pytest.approx(err, rel=0.2)


def test_convergence_and_noise_against_slow_loop() -> None:
    spr, n_revs = 32, 7
    x = np.random.default_rng(12).standard_normal(spr * n_revs)
    avg = tsa.synchronous_average(_angle(x, spr))
    revs = x.reshape(n_revs, spr)
    final = revs.mean(axis=0)
    expected = []
    for k in range(2, n_revs + 1):
        step = revs[:k].mean(axis=0) - revs[: k - 1].mean(axis=0)
        expected.append(math.sqrt(float(np.mean(step**2))) / math.sqrt(float(np.mean(final**2))))
    np.testing.assert_allclose(avg.convergence, expected, rtol=1e-12)
    noise = math.sqrt(float(np.mean(revs.var(axis=0, ddof=1) / n_revs)))
    assert avg.noise_rms == pytest.approx(noise, rel=1e-12)
    half = 0.5 * (revs[0::2].mean(axis=0) - revs[1::2].mean(axis=0))
    np.testing.assert_allclose(avg.noise_samples, half, atol=1e-12)


def test_sun_fixed_stage() -> None:
    # sun held, ring driven: M = Z_s = 16 mesh events per carrier rev, the sun turns backwards
    # relative to the carrier (σ = −1) by exactly one revolution per carrier revolution
    angles = BENCH_STAGE.planet_angles_rad
    stage = PlanetaryStage(16, 24, 65, angles, fixed="sun", input="ring")
    assert tsa.mesh_per_carrier_rev(stage) == 16
    sig = ring_sensor_signal(
        stage, n_revs=48, samples_per_rev=16 * Q, defects=Defects(planet=3, planet_tooth=4.0)
    )
    planets = tsa.planet_averages(sig, stage, 90.0)
    assert all(a.coverage == 1.0 for a in planets)
    res = [residual_signal(a.samples, OrderModel(24)) for a in planets]
    assert abs(int(np.argmax(res[2])) - 4 * Q) <= 1
    assert float(np.max(res[2])) > 3 * max(float(np.max(res[0])), float(np.max(res[1])))
    # gcd(16, 24) = 8: the default window is widened from 1/3 to 9/16 of a carrier rev
    assert tsa.default_width_rev(stage) == pytest.approx(9 / 16)
    assert tsa.default_width_rev(BENCH_STAGE) == pytest.approx(1 / 3)
    narrow = tsa.planet_averages(sig, stage, 90.0, tsa.SeparationSettings(width_rev=1 / 3))
    assert narrow[0].coverage < 0.8
    # a held sun shows the sensor the same teeth at every pass: the coverage says so
    sun = tsa.sun_average(sig, stage, 90.0)
    assert sun.coverage < 0.7
