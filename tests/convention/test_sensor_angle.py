"""Sensor angle, angle origin and planet numbering agree between simulator and pipeline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.kinematics import GearTrain
from epicycle.models import simulate
from epicycle.models.lpm.defects import defects_for
from epicycle.models.lpm.simulate import build_model
from epicycle.models.sensor import TACHO_HIGH_V, first_edge_index, tacho_pulses
from epicycle.pipeline.indicator_table import indicators
from epicycle.pipeline.speed.tacho import speed_profile
from epicycle.pipeline.tsa import averages as tsa
from tests.convention import (
    DURATION_S,
    FS_HZ,
    LOAD_NM,
    REACTION_SET,
    SPEED_RPM,
    TEST_SET,
    bench_with,
    mismatch_deg,
    simulated,
    windowed_ring_signal,
)

#: Largest accepted error of the estimated planet-pass phase, degrees (mod 360°/N).
PHASE_TOLERANCE_DEG = 2.5

# --------------------------------------------------------------------------- angle origin


def test_first_edge_skips_a_pulse_already_high_at_the_start() -> None:
    angle = np.arange(200) / 400  # half a revolution of a 10-band tape, 40 samples a band
    x = tacho_pulses(angle, 10)
    assert x[0] == TACHO_HIGH_V  # band 0 starts exactly at sample 0: no edge there
    assert first_edge_index(x) == pytest.approx(39.5)  # band 1 starts at sample 40
    falling = tacho_pulses(angle, 10, edge="falling")
    assert first_edge_index(falling, "falling") == pytest.approx(39.5)
    assert first_edge_index(np.zeros(50)) is None


def test_simulated_origin_is_the_first_detected_tacho_pulse() -> None:
    rec = simulated(90.0, TEST_SET, None)
    cfg = bench_with(90.0, TEST_SET)
    origin_deg = rec.metadata["angle_origin_carrier_deg"]
    # the pipeline's carrier angle 0 is its first detected edge; the simulated carrier turns
    # at the nominal speed from angle 0 at t = 0, so the origin is that edge's carrier angle
    first_edge_s = float(speed_profile(rec, cfg).times_s[0])
    carrier_hz = 1500.0 / 60.0 * abs(GearTrain.from_config(cfg).ratio("carrier"))
    assert origin_deg == pytest.approx(360.0 * carrier_hz * first_edge_s, abs=1e-6)
    # one band after t = 0 (the record starts on band 0), to half a sample
    half_sample_deg = 0.5 * 360.0 * carrier_hz / FS_HZ
    assert abs(origin_deg - 360.0 / 130) <= half_sample_deg + 1e-9


def test_planet_one_is_the_first_configured_angle() -> None:
    cfg = bench_with(90.0, TEST_SET)
    model = build_model(cfg)
    s = model.params.sets[model.params.sensor_set]
    np.testing.assert_allclose(np.degrees(s.planet_angles_rad), TEST_SET)
    stage = GearTrain.from_config(cfg).stage
    np.testing.assert_allclose(np.degrees(stage.planet_angles_rad), TEST_SET)
    assert defects_for("planet-spall")[0].planet == 0  # 0-based: planet 1


# --------------------------------------------------------------------------- pass phase


def test_sideband_phase_ignores_rigid_ring_lines() -> None:
    """A strong un-windowed rigid-ring line biases the envelope, not the sideband estimate."""
    stage = GearTrain.from_config(bench_with(90.0, TEST_SET)).stage
    worst_envelope = 0.0
    for beta in (90.0, 211.0):
        for phase_rad in (0.0, 2.0, 4.0):
            sig = windowed_ring_signal(
                stage, beta, window_rev=1 / 3, rigid_amplitude=3.0, rigid_phase_rad=phase_rad
            )
            est = tsa.estimate_planet_pass_phase(sig, stage)
            assert est.method == "sidebands"
            assert mismatch_deg(est.sensor_angle_deg, beta, 3) < 0.5
            assert est.envelope_angle_deg is not None
            worst_envelope = max(worst_envelope, mismatch_deg(est.envelope_angle_deg, beta, 3))
    assert worst_envelope > 10.0  # the case the sideband estimator exists for


def test_wide_window_falls_back_to_the_envelope() -> None:
    """A window of two planet spacings leaves too little contrast off the rigid-ring lines."""
    stage = GearTrain.from_config(bench_with(90.0, TEST_SET)).stage
    sig = windowed_ring_signal(
        stage, 40.0, window_rev=2 / 3, rigid_amplitude=0.0, rigid_phase_rad=0.0
    )
    est = tsa.estimate_planet_pass_phase(sig, stage)
    assert est.method == "envelope"
    assert mismatch_deg(est.sensor_angle_deg, 40.0, 3) < 0.5


def test_sideband_score_against_slow_loop() -> None:
    stage = GearTrain.from_config(bench_with(90.0, TEST_SET)).stage
    sig = windowed_ring_signal(
        stage, 73.0, window_rev=1 / 3, rigid_amplitude=2.0, rigid_phase_rad=1.0, n_revs=2
    )
    avg = tsa.carrier_tsa(sig, stage)
    x, size, m = avg.samples, avg.samples.size, avg.teeth
    lines: dict[int, list[tuple[int, complex]]] = {}  # harmonic → (q, X(k)·e^{−ikα_1})
    for h in range(1, size // (2 * m) + 1):
        for k in range(h * m - 5, h * m + 6):
            if k % 3 or abs(k - h * m) <= 1 or k >= size // 2:
                continue
            xk = sum(x[i] * np.exp(-2j * np.pi * k * i / size) for i in range(size)) / size
            rotated = complex(xk * np.exp(-1j * k * stage.planet_angles_rad[0]))
            lines.setdefault(h, []).append((k - h * m, rotated))
    best, best_score = 0.0, -1.0
    for step in range(1200):  # 0.1° grid over 120°
        b = math.radians(step / 10)
        score = sum(abs(sum(y * np.exp(1j * q * b) for q, y in ln)) ** 2 for ln in lines.values())
        if score > best_score:
            best, best_score = step / 10, score
    fast = tsa.sideband_pass_phase(avg, stage)
    assert fast is not None
    assert mismatch_deg(fast.sensor_angle_deg, best, 3) < 0.1


#: On 19 carrier revolutions (4 s), less than the 24-revolution planet hunting period, an LPM
#: planet-1 spall at 90° has met the ring at only part of its tooth positions: the sideband
#: contrast fails, the envelope fallback reads 32.9° (57° off). On a whole hunting period the
#: estimate is 0.6° off (test_pass_phase_truth); the check logs it as info naming the window.
_SPALL_PULLS_PHASE = pytest.mark.xfail(
    strict=True, reason="planet-1 spall on less than a planet hunting period (#17)"
)
CASES = [
    pytest.param(beta, TEST_SET, planet, marks=_SPALL_PULLS_PHASE)
    if (beta, planet) == (90.0, 1)
    else (beta, TEST_SET, planet)
    for beta in (0.0, 90.0, 200.0)
    for planet in (None, 1)
] + [
    (0.0, REACTION_SET, None),
    (300.0, REACTION_SET, None),
    (300.0, REACTION_SET, 2),
]


@pytest.mark.parametrize(("beta", "angles", "planet"), CASES)
def test_estimated_pass_phase_matches_configured_angle(
    beta: float, angles: tuple[float, ...], planet: int | None
) -> None:
    rec = simulated(beta, angles, planet)
    table = indicators(rec, bench_with(beta, angles))
    row = table.iloc[0]
    assert table.attrs["sensor_angle_source"] == "config"
    assert row["sensor_angle_deg"] == beta
    assert mismatch_deg(float(row["sensor_angle_estimated_deg"]), beta, 3) < PHASE_TOLERANCE_DEG
    assert row["planet_pass_modulation"] > 0.05


@pytest.mark.parametrize("tacho", [{"missing_pulses": 2}, {"edge": "falling"}])
def test_tacho_variants_keep_the_convention(tacho: dict[str, object]) -> None:
    """Missing-tooth wheel (origin at the index gap) and falling-edge probe, sensor at 200°."""
    cfg = bench_with(200.0, TEST_SET, tacho)
    rec = simulate(cfg, speed_rpm=SPEED_RPM, load_nm=LOAD_NM, duration_s=DURATION_S, fs_hz=FS_HZ)
    table = indicators(rec, cfg)
    assert table.attrs["speed_source"] == "tacho"
    est = float(table["sensor_angle_estimated_deg"].iloc[0])
    assert mismatch_deg(est, 200.0, 3) < PHASE_TOLERANCE_DEG


# --------------------------------------------------------------------------- attribution


#: Cases where the windowed ``planet<k>_fault_db`` of the anti-aliased chain (issue #17) no
#: longer names the spalled LPM planet: without the kHz band folded into the kept orders, the
#: rigid-body ring motion spreads the spall over the neighbours' windows (the rules name
#: planets by the local-path ``planet<k>_local_db``, test_local_attribution). Not a floor
#: effect: the windowed averages' power at the fault orders itself is highest on the previous
#: planet (spall on 1/2/3 at 90°: planet 3/1/2, by 1.3-2.1 dB), so the planets' common floor
#: (:func:`epicycle.pipeline.evidence.planet_fault_dbs`) does not help here. The rigid-body path
#: is the cause: with the LPM sensor's rigid ring term zeroed (5 s records, 24 revolutions) the
#: windowed evidence names 5 of these 6 cases, with it 2 of 6 (the local-path evidence 6 of 6).
_SPREAD = pytest.mark.xfail(strict=True, reason="rigid-ring spread in the kept band (#17)")
ATTRIBUTION_CASES = [
    pytest.param(beta, angles, planet, marks=_SPREAD)
    if (beta, planet) in {(90.0, 1), (300.0, 1), (90.0, 2), (90.0, 3)}
    else (beta, angles, planet)
    for beta, angles in ((90.0, TEST_SET), (300.0, REACTION_SET))
    for planet in (1, 2, 3)
]


@pytest.mark.parametrize(("beta", "angles", "planet"), ATTRIBUTION_CASES)
def test_planet_spall_is_attributed_to_its_planet(
    beta: float, angles: tuple[float, ...], planet: int
) -> None:
    row = indicators(simulated(beta, angles, planet), bench_with(beta, angles)).iloc[0]
    db = {k: float(row[f"planet{k}_fault_db"]) for k in (1, 2, 3)}
    assert max(db, key=db.__getitem__) == planet, db
    assert db[planet] > max(v for k, v in db.items() if k != planet) + 1.0, db
