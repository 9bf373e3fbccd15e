"""Planetary fault evidence: the right component stands out, healthy noise reads ≈ 0 dB."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.kinematics import PlanetaryStage
from epicycle.pipeline import evidence as ev
from epicycle.pipeline import spectra
from epicycle.pipeline.tsa import averages as tsa
from tests.pipeline.tsa import BENCH_STAGE, Defects, ring_sensor_signal


def _separated(defects: Defects, noise: float = 0.3, n_revs: int = 48, seed: int = 0):
    sig = ring_sensor_signal(n_revs=n_revs, defects=defects, noise=noise, seed=seed)
    return (
        sig,
        tsa.carrier_tsa(sig, BENCH_STAGE),
        tsa.planet_averages(sig, BENCH_STAGE, 90.0),
        tsa.sun_average(sig, BENCH_STAGE, 90.0),
    )


def _scores(defects: Defects, **kw: float) -> dict[str, float]:
    _, carrier, planets, sun = _separated(defects, **kw)
    out = {f"planet{i + 1}": ev.planet_fault_db(a, BENCH_STAGE) for i, a in enumerate(planets)}
    out["sun"] = ev.sun_fault_db(sun, BENCH_STAGE)
    out["ring"] = ev.ring_fault_db(carrier, BENCH_STAGE)
    return out


def test_healthy_noise_reads_about_zero_db() -> None:
    s = _scores(Defects(), noise=0.5, seed=4)
    for name, value in s.items():
        assert abs(value) < 3.0, (name, value)


def test_planet2_defect_is_located() -> None:
    s = _scores(Defects(planet=2), noise=0.3)
    assert s["planet2"] > 10.0
    assert s["planet2"] > max(s["planet1"], s["planet3"]) + 6.0
    assert s["ring"] < 3.0  # a non-synchronous fault only raises the floor of the carrier TSA


def test_sun_defect_is_located() -> None:
    s = _scores(Defects(sun_tooth=3.0), noise=0.3)
    assert s["sun"] > 10.0
    # the coherent sun leakage into planet averages is excluded by the gcd rule
    assert max(s["planet1"], s["planet2"], s["planet3"]) < 3.0
    assert s["ring"] < 3.0  # a non-synchronous fault only raises the floor of the carrier TSA


def test_ring_defect_is_located() -> None:
    s = _scores(Defects(ring_angle_deg=100.0), noise=0.3)
    assert s["ring"] > 10.0
    assert s["sun"] < 3.0


def test_fault_orders_exclusions() -> None:
    _, _, planets, sun = _separated(Defects(), noise=0.1, n_revs=4)
    k = ev.fault_orders(planets[0], leak_period=3)
    assert k.min() == 2
    assert not np.any(k % 24 == 0)
    assert not np.any(k % 3 == 0)
    ks = ev.fault_orders(sun, leak_period=2)
    assert np.all(ks % 2 == 1)
    ring = ev.ring_fault_orders(780, BENCH_STAGE)
    assert np.all(ring % 3 == 0)
    assert not np.any(np.abs(ring - 65) <= 9)
    assert not np.any(np.abs(ring - 130) <= 9)
    assert 12 in ring
    assert 30 in ring
    assert 3 not in ring


def test_sun_fault_lines_survive_planet_summation() -> None:
    lines = ev.sun_fault_lines(BENCH_STAGE)
    orders = {round(line.order, 4) for line in lines}
    rate = 65 / 16
    # classical N·|f_s − f_c| (q = 3, m = 0) and q = 2 lines; q = 1 (sun rotation) left out
    assert round(3 * rate, 4) in orders
    assert round(2 * rate - 1, 4) in orders
    assert round(rate + 1, 4) not in orders
    # lines with m ≢ q (mod 3) cancel for equally spaced planets
    assert round(2 * rate, 4) not in orders
    for q in (2, 3):
        for m in range(-3, 4):
            o = round(abs(q * rate + m), 4)
            if o in orders:
                assert (m - q) % 3 == 0


def test_planet_fault_lines_include_non_multiples_of_n() -> None:
    orders = sorted(line.order for line in ev.planet_fault_lines(BENCH_STAGE))
    rate = 65 / 24
    assert any(abs(o - rate) < 1e-9 for o in orders)
    assert any(abs(o - (rate + 1)) < 1e-9 for o in orders)


def test_unequal_spacing_breaks_the_cancellation() -> None:
    angles = tuple(math.radians(a) for a in (0.0, 100.0, 240.0))
    stage = PlanetaryStage(16, 24, 65, angles)
    assert ev._planet_sum(BENCH_STAGE, 1, 0, 0, [0, 1, 2]) < 1e-12
    assert ev._planet_sum(stage, 1, 0, 0, [0, 1, 2]) > 0.1


def test_sideband_lines_follow_the_summation_rule() -> None:
    # around mesh harmonic h, sun lines h·M + q·M/Z_s + m survive iff m ≡ q + h·Z_s (mod N)
    rate = 65 / 16
    lines = {round(line.order, 6) for line in ev.sun_sideband_lines(BENCH_STAGE)}
    for h in (1, 2, 3):
        for q in (-3, -2, 2, 3):
            for m in range(-3, 4):
                o = round(h * 65 + q * rate + m, 6)
                if o in lines:
                    assert (m - q - h * 16) % 3 == 0, (h, q, m)
    # h = 1, q = 3: m ≡ 3 + 16 ≡ 1 (mod 3), so 65 + 3·65/16 + 1 is a surviving line
    assert round(65 + 3 * rate + 1, 6) in lines
    assert round(65 + 3 * rate, 6) not in lines
    planet = {round(line.order, 6) for line in ev.planet_sideband_lines(BENCH_STAGE)}
    assert round(65 + 65 / 24, 6) in planet
    assert round(65 - 65 / 24 + 1, 6) in planet


@pytest.mark.parametrize(
    ("defects", "keys"),
    [
        (Defects(sun_tooth=3.0), ("sun_env_db", "sun_sideband_db")),
        (Defects(planet=1), ("planet_env_db", "planet_sideband_db")),
    ],
)
def test_spectral_evidence(defects: Defects, keys: tuple[str, str]) -> None:
    sig, carrier, _, _ = _separated(defects, noise=0.3, n_revs=48)
    faulty = ev.spectral_evidence_db(sig, carrier, BENCH_STAGE)
    sig0, carrier0, _, _ = _separated(Defects(), noise=0.3, n_revs=48)
    healthy = ev.spectral_evidence_db(sig0, carrier0, BENCH_STAGE)
    for key in keys:
        assert faulty[key] > healthy[key] + 8.0, (key, faulty[key], healthy[key])
        assert healthy[key] < 13.0


def test_line_levels_against_slow_loop() -> None:
    rng = np.random.default_rng(13)
    orders = np.arange(4000) / 40.0
    amp = np.abs(rng.standard_normal(orders.size)) + 0.1
    amp[[400, 1203, 2999]] += 5.0
    lines = [ev.FaultLine(o, 1.0) for o in (10.0, 30.07, 74.98, 0.1, 99.9)]
    fast = ev.line_levels_db(orders, amp, lines)
    for line, got in zip(lines, fast, strict=True):
        c = round(line.order * 40)
        if c < 12 or c + 12 >= orders.size:
            assert np.isnan(got)
            continue
        peak = max(amp[c - 1], amp[c], amp[c + 1])
        ring = list(amp[c - 12 : c - 2]) + list(amp[c + 3 : c + 13])
        assert got == pytest.approx(20 * np.log10(peak / np.median(ring)))
    assert fast[0] > 20.0


def test_order_amplitudes_match_the_spectra_module() -> None:
    sig = ring_sensor_signal(n_revs=8, noise=0.3)
    o, a = ev._order_amplitudes(sig.samples, sig.n_revs, 200.0)
    ref = spectra.order_spectrum(sig, window="hann", max_order=200.0)
    np.testing.assert_allclose(o, ref.orders)
    np.testing.assert_allclose(a, ref.amplitude, rtol=1e-9, atol=1e-12)


def test_envelope_of_am_tone() -> None:
    spr, n_revs = 256, 8
    theta = np.arange(spr * n_revs) / spr
    x = (1.0 + 0.5 * np.cos(2 * np.pi * 3 * theta)) * np.cos(2 * np.pi * 60 * theta)
    env = ev._envelope(x, spr, 30.0)
    np.testing.assert_allclose(env, 1.0 + 0.5 * np.cos(2 * np.pi * 3 * theta), atol=1e-9)


def _planet_average(signal: np.ndarray, noise: np.ndarray) -> tsa.SyncAverage:
    return tsa.SyncAverage(
        "planet", signal, BENCH_STAGE.planet_teeth, 24.0, 0.0, 1.0, np.zeros(1), noise
    )


def test_common_planet_floor_keeps_a_noisy_fault_on_its_planet() -> None:
    """A fault whose own half-difference is inflated still reads highest on its planet.

    Planet 2 holds a fault line 10× the others' power but a noise realisation 30× theirs (the
    fault's revolution-to-revolution variation, as the LPM spall's): divided by its own floor
    it reads below its neighbours; over the median floor the analytic 10 dB margin is kept.
    """
    size = BENCH_STAGE.planet_teeth * 12
    i = np.arange(size)
    leak = BENCH_STAGE.planet_teeth // math.gcd(BENCH_STAGE.sun_teeth, BENCH_STAGE.planet_teeth)
    orders = ev.fault_orders(_planet_average(np.zeros(size), np.zeros(size)), leak_period=leak)
    k = next(int(o) for o in orders if o + 1 in orders)  # two adjacent fault orders
    line = np.cos(2 * np.pi * k * i / size)
    floor = 0.1 * np.cos(2 * np.pi * (k + 1) * i / size)  # noise at another fault order
    avgs = [
        _planet_average(line, floor),
        _planet_average(math.sqrt(10.0) * line, math.sqrt(30.0) * floor),
        _planet_average(line, 1.2 * floor),
    ]
    own = [ev.planet_fault_db(a, BENCH_STAGE) for a in avgs]
    assert int(np.argmax(own)) != 1  # the per-planet floor misnames it
    common = ev.planet_fault_dbs(avgs, BENCH_STAGE)
    base = 10 * math.log10(1.0 / (1.2**2 * 0.01))  # planets 1 and 3 over the median floor
    assert common == pytest.approx([base, base + 10.0, base], abs=1e-9)


def test_common_planet_floor_of_noise_reads_about_zero_db() -> None:
    _, _, planets, _ = _separated(Defects(), noise=0.5, seed=4)
    common = ev.planet_fault_dbs(planets, BENCH_STAGE)
    own = [ev.planet_fault_db(a, BENCH_STAGE) for a in planets]
    assert max(abs(v) for v in common) < 3.0, common
    # equal true floors: the median differs from each own floor only by its scatter
    assert np.allclose(common, own, atol=2.0), (common, own)
