"""Local-path planet averages: a planet fault is credited to its planet despite rigid ring motion.

The synthetic ring sensor hears a spalled planet through two paths (carrier angle θ, revs):

* local: the planet-pass Hann lobe of width 1/N about the planet's pass θ_k;
* rigid body: R + T·cos(2π(θ − θ_k) + φ), the ring's rotation (R) and the tangential
  projection of its translation (T), which peaks wherever φ puts it — here on a neighbour's pass.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.core import AngleSignal
from epicycle.errors import SignalError
from epicycle.pipeline import evidence as ev
from epicycle.pipeline.tsa import averages as tsa
from epicycle.pipeline.tsa.local_separation import local_planet_averages
from tests.pipeline.tsa import BENCH_STAGE

Q = 12
M = 65
SPR = M * Q
SENSOR_DEG = 90.0
SETTINGS = tsa.SeparationSettings(samples_per_tooth=Q)
BUMP = 2.0  # local-path amplitude of the fault bump at the pass centre


def _signal(
    *,
    planet: int | None,
    n_revs: int = 48,
    local: float = 1.0,
    rotation: float = 1.0,
    translation: float = 3.0,
    phi_rad: float = -2 * math.pi / 3,
    noise: float = 0.3,
    seed: int = 0,
) -> AngleSignal:
    """Mesh tone + (optionally) a tooth bump on ``planet`` (1-based) through both paths."""
    theta = np.arange(n_revs * SPR) / SPR
    x = np.cos(2 * np.pi * M * theta) + noise * np.random.default_rng(seed).standard_normal(
        theta.size
    )
    if planet is not None:
        a = BENCH_STAGE.planet_angles_rad[planet - 1] / (2 * math.pi)
        centre = (SENSOR_DEG / 360.0 - a) % 1.0
        tooth = np.mod(M * theta + M * a - 5.0 + 12.0, 24.0) - 12.0  # planet tooth coordinate
        bump = BUMP * np.exp(-((tooth / 0.3) ** 2))
        d = np.mod(theta - centre + 0.5, 1.0) - 0.5
        lobe = np.where(np.abs(d) < 1 / 6, np.cos(3 * np.pi * d) ** 2, 0.0)
        rigid = rotation + translation * np.cos(2 * np.pi * (theta - centre) + phi_rad)
        x += bump * (local * lobe + rigid)
    return AngleSignal(x, "carrier", SPR, theta / 3.0, 0.0)


def _evidence(avgs: list[tsa.SyncAverage]) -> np.ndarray:
    return np.array([ev.planet_fault_db(a, BENCH_STAGE) for a in avgs])


@pytest.mark.parametrize("planet", [1, 2, 3])
def test_rigid_translation_fools_the_windowed_average_not_the_local_fit(planet: int) -> None:
    sig = _signal(planet=planet)
    windowed = _evidence(tsa.planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS))
    local = _evidence(local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS))
    others = [k for k in range(3) if k != planet - 1]
    # the translation peaks on a neighbour's pass: McFadden's windows credit the neighbour
    assert int(np.argmax(windowed)) != planet - 1
    # the local fit absorbs rotation and translation: only the faulty planet stands out
    assert int(np.argmax(local)) == planet - 1
    assert local[planet - 1] > 6.0
    assert max(local[others]) < 2.0  # the noise floor: 0 dB


def test_local_amplitude_is_recovered() -> None:
    """Without noise the fitted amplitude at the bump is the local-path amplitude BUMP."""
    sig = _signal(planet=2, noise=0.0)
    avg = local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS)[1]
    no_bump = local_planet_averages(
        _signal(planet=None, noise=0.0), BENCH_STAGE, SENSOR_DEG, SETTINGS
    )
    bump_only = avg.samples - no_bump[1].samples
    assert float(bump_only.max()) == pytest.approx(BUMP, rel=1e-6)
    assert avg.coverage == 1.0
    # neighbours see none of it: the joint fit removes rigid paths and window leakage exactly
    for k in (0, 2):
        other = local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS)[k].samples
        np.testing.assert_allclose(other, no_bump[k].samples, atol=1e-9)


def test_pure_rigid_path_leaves_no_planet_evidence() -> None:
    sig = _signal(planet=1, local=0.0, translation=3.0)
    windowed = _evidence(tsa.planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS))
    local = _evidence(local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS))
    assert windowed.max() > 20.0
    assert np.all(np.abs(local) < 3.0)


def test_healthy_noise_reads_zero_db_and_noise_estimate_matches_scatter() -> None:
    vals, errs, noise_rms = [], [], []
    for seed in range(4):
        sig = _signal(planet=None, seed=seed)
        clean = _signal(planet=None, noise=0.0)
        avgs = local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS)
        ref = local_planet_averages(clean, BENCH_STAGE, SENSOR_DEG, SETTINGS)
        vals += list(_evidence(avgs))
        errs += [
            float(np.sqrt(np.mean((a.samples - r.samples) ** 2)))
            for a, r in zip(avgs, ref, strict=True)
        ]
        noise_rms += [a.noise_rms for a in avgs]
    assert abs(float(np.median(vals))) < 2.0
    assert float(np.median(noise_rms)) == pytest.approx(float(np.median(errs)), rel=0.2)


def test_short_windows_report_partial_coverage_and_convergence() -> None:
    sig = _signal(planet=1, n_revs=2)
    avgs = local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS)
    assert all(a.convergence.size == 1 for a in avgs)
    long = local_planet_averages(_signal(planet=1), BENCH_STAGE, SENSOR_DEG, SETTINGS)
    assert all(a.n_averages > b.n_averages for a, b in zip(long, avgs, strict=True))
    assert all(a.samples.size == 24 * Q for a in avgs)


def test_against_slow_per_bin_regression() -> None:
    """Each planet's amplitude equals an explicit joint least-squares fit of one bin's samples."""
    sig = _signal(planet=3, n_revs=30, seed=5)
    fast = local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS)
    theta = np.arange(sig.samples.size) / SPR
    offsets = [round(Q * M * a / (2 * math.pi)) for a in BENCH_STAGE.planet_angles_rad]
    bins = np.mod(np.arange(theta.size) + offsets[0], 24 * Q)
    lobes = []
    for c in tsa.pass_angles_rev(BENCH_STAGE, SENSOR_DEG):
        d = np.mod(theta - c + 0.5, 1.0) - 0.5
        lobes.append(np.where(np.abs(d) < 1 / 6, np.cos(3 * np.pi * d) ** 2, 0.0))
    rigid = [np.ones_like(theta), np.cos(2 * np.pi * theta), np.sin(2 * np.pi * theta)]
    design = np.column_stack(lobes + rigid)
    for b in (0, 37, 61, 200, 287):
        sel = bins == b
        coef = np.linalg.lstsq(design[sel], sig.samples[sel], rcond=None)[0]
        for n in range(3):
            own_bin = (b + offsets[n] - offsets[0]) % (24 * Q)
            assert fast[n].samples[own_bin] == pytest.approx(coef[n], abs=1e-9)


def test_bad_inputs() -> None:
    sig = _signal(planet=None, n_revs=4)
    with pytest.raises(SignalError, match="rigid_orders"):
        local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS, rigid_orders=-1)
    sun = AngleSignal(sig.samples, "sun", SPR, sig.times_s, 0.0)
    with pytest.raises(SignalError, match="carrier"):
        local_planet_averages(sun, BENCH_STAGE, SENSOR_DEG, SETTINGS)


def test_start_rev_keeps_tooth_alignment() -> None:
    """Noise-free, tooth-locked signal: revs 7–26 (start_rev=7) average like revs 0–19.

    The model is exact for such a signal, so any well-covered span gives the same bins; a
    start revolution ignored would shift them by 7·65 mod 24 = 23 teeth.
    """
    sig = _signal(planet=2, noise=0.0)
    n = 20 * SPR
    first = AngleSignal(sig.samples[:n], "carrier", SPR, sig.times_s[:n], 0.0)
    span = slice(7 * SPR, 7 * SPR + n)
    later = AngleSignal(sig.samples[span], "carrier", SPR, sig.times_s[span], 7.0)
    a = local_planet_averages(first, BENCH_STAGE, SENSOR_DEG, SETTINGS)
    b = local_planet_averages(later, BENCH_STAGE, SENSOR_DEG, SETTINGS)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x.samples, y.samples, atol=1e-9)


def test_without_convergence_the_averages_are_unchanged() -> None:
    sig = _signal(planet=1, n_revs=12)
    full = local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS)
    quick = local_planet_averages(sig, BENCH_STAGE, SENSOR_DEG, SETTINGS, convergence=False)
    for a, b in zip(full, quick, strict=True):
        np.testing.assert_array_equal(a.samples, b.samples)
        np.testing.assert_array_equal(a.noise_samples, b.noise_samples)
        assert a.convergence.size == 11
        assert b.convergence.size == 0
