"""Resonance-band envelope evidence (issue #17): analytic envelopes and a planet's impacts.

* The squared envelope of an amplitude-modulated carrier in the band is the squared
  modulation, on the decimated grid, exactly (away from the tapered ends).
* The band of largest spectral kurtosis is the one where impacts ring, not a stronger
  stationary tone.
* Impacts of one planet's tooth, ringing a 4 kHz resonance and heard through that planet's
  pass window, raise that planet's ``planet<k>_band_db`` only; a healthy record reads about
  0 dB; the kept-band chain does not see the resonance at all.
* A sun tooth's impacts (it meets every planet once per sun revolution relative to the
  carrier) raise ``sun_band_db`` and leave the planets' band evidence at its null.
* Noise-only envelopes read the noise null: mean ≈ 0 dB, spread of the F ratio of the
  estimator (sun: 2K against 2K(N−1) degrees of freedom, planets 2K against 2K(N−2)).
* A sun-synchronous envelope pattern, plus a pass-modulated healthy mesh, reads the pattern's
  power over the noise floor, and the floor is the noise-only floor (neither the sun's
  content nor the pass modulation enters it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.config import load_config
from epicycle.core import AngleSignal, Channel, Recording
from epicycle.kinematics import GearTrain, PlanetaryStage
from epicycle.pipeline import band_envelope as be
from epicycle.pipeline import tsa
from epicycle.pipeline.indicator_table import indicators
from epicycle.pipeline.tsa import mesh_per_carrier_rev, separate
from epicycle.pipeline.tsa.by_planet import separate_by_planet
from tests.conftest import CONFIGS
from tests.pipeline.speed import analog_tacho

FS_HZ = 20480.0


def test_squared_envelope_of_an_am_tone_is_the_squared_modulation() -> None:
    t = np.arange(int(4 * FS_HZ)) / FS_HZ
    mod = 1.0 + 0.5 * np.cos(2 * np.pi * 7.0 * t)
    x = mod * np.cos(2 * np.pi * 4000.0 * t) + 0.3 * np.cos(2 * np.pi * 300.0 * t)
    env, rate = be.squared_envelope(x, FS_HZ, (3000.0, 5560.0))
    assert rate == FS_HZ / 4
    k = np.arange(env.size)
    inside = (k > 0.05 * rate) & (k < env.size - 1 - 0.05 * rate)
    expected = (1.0 + 0.5 * np.cos(2 * np.pi * 7.0 * k / rate)) ** 2
    np.testing.assert_allclose(env[inside], expected[inside], atol=2e-3)


def test_select_band_finds_the_ringing_not_the_tone() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(int(3 * FS_HZ)) / FS_HZ
    x = 0.2 * rng.standard_normal(t.size) + 2.0 * np.cos(2 * np.pi * 7000.0 * t)
    for t0 in np.arange(0.01, 3.0, 0.05):  # impacts ringing 4.5 kHz, 2 % damping
        dt = t - t0
        decay = np.exp(-0.02 * 2 * np.pi * 4500.0 * np.maximum(dt, 0.0))
        x += np.where(dt >= 0, decay, 0.0) * np.sin(2 * np.pi * 4500.0 * dt)
    lo, hi = be.select_band(x, FS_HZ, 1500.0)
    assert lo < 4500.0 < hi
    assert not lo < 7000.0 < hi
    assert hi - lo == pytest.approx(FS_HZ / 8, rel=1e-3)


def _pulse_train(hits: np.ndarray, size: int) -> np.ndarray:
    """Impacts at sample indices ``hits`` ringing a 4 kHz resonance (2 % damping)."""
    ring = np.zeros(size)
    tail = np.arange(int(0.01 * FS_HZ)) / FS_HZ
    pulse = np.exp(-0.02 * 2 * np.pi * 4000.0 * tail) * np.sin(2 * np.pi * 4000.0 * tail)
    for i in hits[hits + pulse.size < size]:
        ring[i : i + pulse.size] += 2.0 * pulse
    return ring


def _sun_direction(stage: PlanetaryStage) -> int:
    w = stage.unit_speeds()
    return 1 if (w["sun"] - w["carrier"]) / w["carrier"] > 0 else -1


def _planet_impacts(spalled: int | None, sun_tooth: int | None = None) -> tuple[Recording, object]:
    """Bench ring signal: windowed mesh of 3 planets, impacts of ``spalled``'s tooth 5 or of
    the sun's tooth ``sun_tooth`` (met by planet n at carrier angle θ when
    Z_s·α_n/2π − σ·M·θ ≡ sun_tooth mod Z_s, the separation's convention)."""
    cfg = load_config(CONFIGS / "cantabria_b2b.toml")
    stage = GearTrain.from_config(cfg).stage
    f_c = 4.9  # carrier rev/s (sun 1500 rpm)
    t = np.arange(int(10.0 * FS_HZ)) / FS_HZ
    theta = f_c * t
    th = theta - np.ceil(theta[0] * 130 + 1e-9) / 130
    beta = 90.0
    m, n, zp = stage.ring_teeth, stage.n_planets, stage.planet_teeth
    rng = np.random.default_rng(4)
    x = 0.3 * rng.standard_normal(t.size)
    for k, a in enumerate(stage.planet_angles_rad):
        d = np.mod(th - (beta / 360 - a / (2 * math.pi)) + 0.5, 1.0) - 0.5
        lobe = np.where(np.abs(d) < 0.5 / n, np.cos(n * np.pi * d) ** 2, 0.0)
        p = m * th + m * a / (2 * math.pi)  # mesh cycles of planet k (its tooth count)
        x += lobe * np.cos(2 * np.pi * p)
        if spalled == k + 1:
            # the planet's tooth 5 meets the ring once per planet revolution (Z_p mesh cycles)
            hits = np.flatnonzero(np.diff(np.floor((p - 5.0) / zp)) > 0)
            x += lobe * _pulse_train(hits, t.size)
        if sun_tooth is not None:
            zs = stage.sun_teeth
            u = zs * a / (2 * math.pi) - _sun_direction(stage) * m * th
            hits = np.flatnonzero(np.diff(np.floor((u - sun_tooth) / zs)) != 0)
            x += lobe * _pulse_train(hits, t.size)
    tacho = analog_tacho(theta, 130)
    rec = Recording(
        [
            Channel("tacho", tacho, FS_HZ, quantity="tacho", unit="V"),
            Channel("acc_ring", x, FS_HZ, quantity="acceleration", unit="m/s^2"),
        ],
        source="memory",
    )
    return rec, cfg


@pytest.mark.parametrize("spalled", [1, 3])
def test_planet_impacts_raise_that_planets_band_evidence(spalled: int) -> None:
    rec, cfg = _planet_impacts(spalled)
    row = indicators(rec, cfg, window_revs=24).iloc[0]  # type: ignore[arg-type]
    band = np.array([row[f"planet{k}_band_db"] for k in (1, 2, 3)])
    others = np.delete(band, spalled - 1)
    assert band[spalled - 1] > 10.0, band
    assert band[spalled - 1] > others.max() + 6.0, band
    # the kept orders never see the 4 kHz ringing: the vibration's averages stay healthy
    healthy = indicators(_planet_impacts(None)[0], cfg, window_revs=24).iloc[0]  # type: ignore[arg-type]
    kept = [f"planet{k}_fault_db" for k in (1, 2, 3)]
    np.testing.assert_allclose(row[kept].to_numpy(float), healthy[kept].to_numpy(float), atol=1.5)
    assert np.all(np.abs([healthy[f"planet{k}_band_db"] for k in (1, 2, 3)]) < 3.0)


def test_envelope_grid_keeps_whole_bin_offsets() -> None:
    for mesh, n in ((65, 3), (81, 4), (70, 5)):
        q, top = be.envelope_grid(mesh, n)
        assert q % n == 0
        assert top <= 0.45 * mesh * q
        assert top >= 2.0 * mesh  # mesh harmonics 1-2 of the envelope are kept


def test_sun_impacts_raise_the_sun_band_evidence_only() -> None:
    rec, cfg = _planet_impacts(None, sun_tooth=3)
    row = indicators(rec, cfg, window_revs=24).iloc[0]  # type: ignore[arg-type]
    planets = np.array([row[f"planet{k}_band_db"] for k in (1, 2, 3)])
    assert row["sun_band_db"] > 10.0, row["sun_band_db"]
    assert np.all(np.abs(planets) < 3.0), planets
    healthy = indicators(_planet_impacts(None)[0], cfg, window_revs=24).iloc[0]  # type: ignore[arg-type]
    assert abs(healthy["sun_band_db"]) < 3.0


def _bench_stage() -> PlanetaryStage:
    return GearTrain.from_config(load_config(CONFIGS / "cantabria_b2b.toml")).stage


def _envelope(x: np.ndarray, per_rev: int) -> AngleSignal:
    return AngleSignal(x, "carrier", per_rev, np.arange(x.size) / (per_rev * 5.0), 0)


def test_noise_only_envelope_reads_the_noise_null() -> None:
    stage = _bench_stage()
    m = mesh_per_carrier_rev(stage)
    per_rev, revs, n = m * 6, 24, stage.n_planets
    rng = np.random.default_rng(11)
    sun, planets = [], []
    for _ in range(40):
        env = _envelope(4.0 + rng.standard_normal(per_rev * revs), per_rev)
        out = be.band_evidence_db(env, stage, 90.0)
        sun.append(out["sun_band_db"])
        planets += [out[f"planet{k}_band_db"] for k in range(1, n + 1)]
    s_avg = separate(_envelope(np.zeros(per_rev * revs), per_rev), stage, 90.0)[1]
    p_avg = separate(_envelope(np.zeros(per_rev * revs), per_rev), stage, 90.0)[0][0]
    k_sun = be.band_fault_orders(s_avg, stage, 2).size
    k_pl = be.band_fault_orders(p_avg, stage, 3).size
    # 10·log10 of an F(2K, 2L) ratio: standard deviation ≈ 4.34·√(1/K + 1/L)
    sd_sun = 4.34 * math.sqrt(1 / k_sun + 1 / (k_sun * (n - 1)))
    sd_pl = 4.34 * math.sqrt(1 / k_pl + 1 / (k_pl * (n - 2)))
    assert abs(np.mean(sun)) < 3 * sd_sun / math.sqrt(len(sun)) + 0.2
    assert abs(np.mean(planets)) < 3 * sd_pl / math.sqrt(len(planets)) + 0.2
    assert 0.6 * sd_sun < np.std(sun) < 1.5 * sd_sun
    assert 0.6 * sd_pl < np.std(planets) < 1.5 * sd_pl


def test_sun_pattern_reads_its_power_over_the_noise_floor() -> None:
    stage = _bench_stage()
    m, zs, q = mesh_per_carrier_rev(stage), stage.sun_teeth, 6
    per_rev, revs = m * q, 24
    theta = np.arange(per_rev * revs) / per_rev
    sigma = _sun_direction(stage)
    beta = 90.0
    centres = tsa.pass_angles_rev(stage, beta)
    # one impact shape at sun tooth 3 (width 0.4 tooth), through whichever planet is nearest
    # the sensor; and the healthy mesh modulated by every planet's pass window
    d = np.mod(theta[:, None] - centres[None, :] + 0.5, 1.0) - 0.5
    nearest = np.argmin(np.abs(d), axis=1)
    alpha = np.asarray(stage.planet_angles_rad)[nearest] / (2 * math.pi)
    u = np.mod(zs * alpha - sigma * m * theta - 3.0 + zs / 2, zs) - zs / 2
    pattern = 0.6 * np.exp(-0.5 * (u / 0.4) ** 2)
    lobes = np.where(np.abs(d) < 0.5 / 3, np.cos(3 * np.pi * d) ** 2, 0.0).sum(axis=1)
    mesh = 3.0 * lobes * (1.0 + 0.5 * np.cos(2 * np.pi * m * theta))
    noise = 0.5 * np.random.default_rng(5).standard_normal(theta.size)
    # the pattern's power at the fault orders, from its own sun-revolution grid
    grid = np.arange(zs * q) / q
    p_grid = 0.6 * np.exp(-0.5 * ((np.mod(grid + zs / 2, zs) - zs / 2) / 0.4) ** 2)
    s_avg = separate(_envelope(noise, per_rev), stage, beta)[1]
    k = be.band_fault_orders(s_avg, stage, 2).astype(int)
    power = float(np.sum(np.abs(np.fft.rfft(p_grid)[k] / p_grid.size) ** 2))

    def floor_and_db(x: np.ndarray) -> tuple[float, float]:
        settings = tsa.SeparationSettings(samples_per_tooth=q)
        suns = separate_by_planet(_envelope(x, per_rev), stage, beta, settings)[1]
        a = np.asarray([np.fft.rfft(v)[k] / v.size for v in suns])
        floor = float(np.sum(np.abs(a - a.mean(0)) ** 2)) / (len(suns) * (len(suns) - 1))
        return floor, be.sun_band_db(suns, stage)

    floor0, db0 = floor_and_db(noise)
    floor1, db1 = floor_and_db(noise + mesh + pattern)
    assert floor1 == pytest.approx(floor0, rel=0.15)  # neither pattern nor mesh in the floor
    assert db1 == pytest.approx(10 * math.log10(1 + power / floor0), abs=1.0)
    assert db1 > db0 + 5.0
    assert abs(floor_and_db(noise + mesh)[1] - db0) < 1.0  # pass-modulated mesh: the null


def test_ring_defect_reads_over_a_pass_modulated_mesh() -> None:
    """A ring defect is fixed in space: every planet strikes it once per carrier revolution,
    through the same path, so its sharp impacts repeat at multiples of N in the carrier TSA
    up to high orders; the pass modulation of a healthy mesh is smooth (orders ≤ 3N) and
    the mesh lines keep to h·M ± 3N: neither reaches the ring's fault orders."""
    stage = _bench_stage()
    m, q, revs = mesh_per_carrier_rev(stage), 6, 24
    per_rev = m * q
    theta = np.arange(per_rev * revs) / per_rev
    d = np.mod(theta[:, None] - tsa.pass_angles_rev(stage, 90.0)[None, :] + 0.5, 1.0) - 0.5
    lobes = np.where(np.abs(d) < 0.5 / 3, np.cos(3 * np.pi * d) ** 2, 0.0).sum(axis=1)
    mesh = 3.0 * lobes * (1.0 + 0.5 * np.cos(2 * np.pi * m * theta))
    noise = 0.5 * np.random.default_rng(2).standard_normal(theta.size)
    hits = np.mod(0.3 - np.asarray(stage.planet_angles_rad) / (2 * math.pi), 1.0)
    gap = np.mod(theta[:, None] - hits[None, :] + 0.5, 1.0) - 0.5
    impacts = 1.5 * np.exp(-0.5 * (gap / (0.3 / per_rev * q)) ** 2).sum(axis=1)
    healthy = be.band_evidence_db(_envelope(noise + mesh, per_rev), stage, 90.0)
    faulty = be.band_evidence_db(_envelope(noise + mesh + impacts, per_rev), stage, 90.0)
    assert abs(healthy["ring_band_db"]) < 3.0
    assert faulty["ring_band_db"] > healthy["ring_band_db"] + 10.0
    # carrier-synchronous: none of it is a sun or planet fault
    assert abs(faulty["sun_band_db"]) < 3.0
    assert max(abs(faulty[f"planet{k}_band_db"]) for k in (1, 2, 3)) < 3.0
