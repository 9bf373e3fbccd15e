"""Where the data's planet-pass phase comes from: exact synthetic records, LPM ring and planet
defects (issue #17 item 5).

A synthetic record with a known pass window (:mod:`tests.convention.synthetic`) tells the
estimator's truth through the whole pipeline (tacho → order tracking → carrier TSA → phase);
the LPM's own phase tests (:mod:`tests.convention.test_sensor_angle`) tell that it puts the
sensor where the config says. What remains are defects that move the data's phase: an LPM
ring spall draws it onto its own ring angle, a planet spall pulls it on a window shorter than a
planet hunting period; the check says so instead of blaming the configuration.
"""

from __future__ import annotations

import logging

import pytest

from epicycle.config import GearboxConfig, config_from_dict, load_config
from epicycle.models import simulate
from epicycle.models.lpm.defects import ToothDefect, defects_for
from epicycle.models.lpm.mesh import mesh_facts
from epicycle.models.lpm.simulate import build_model
from epicycle.pipeline.indicator_table import indicators
from tests.conftest import CONFIGS
from tests.convention import LOAD_NM, TEST_SET, bench_with, mismatch_deg
from tests.convention.synthetic import windowed_mesh_record

LOGGER = "epicycle.pipeline.indicator_table"
#: Accepted error of the LPM's pass phase, degrees (as in test_sensor_angle).
PHASE_TOLERANCE_DEG = 2.5


def _with(name: str, shaft: str, pulses: int, sensor_deg: float) -> GearboxConfig:
    data = load_config(CONFIGS / name).model_dump()
    data["tacho"].update(shaft=shaft, pulses_per_rev=pulses)
    data["sensors"][0]["angle_deg"] = sensor_deg
    return config_from_dict(data)


#: (config, seconds holding one planet hunting period at ≥ 1200 rpm): 24 and 31 carrier revs.
GEOMETRIES = [("cantabria_b2b.toml", 5.5), ("four_planet_sun_keyphasor.toml", 7.0)]
TACHOS = [("carrier", 1), ("carrier", 130), ("sun", 1), ("sun", 4)]


@pytest.mark.parametrize(("name", "duration_s"), GEOMETRIES)
@pytest.mark.parametrize(("shaft", "pulses"), TACHOS)
@pytest.mark.parametrize(("beta", "rpm"), [(90.0, (1500.0, 1500.0)), (23.0, (1200.0, 1500.0))])
def test_estimate_finds_a_known_pass_window(
    name: str,
    duration_s: float,
    shaft: str,
    pulses: int,
    beta: float,
    rpm: tuple[float, float],
    caplog: pytest.LogCaptureFixture,
) -> None:
    """3 and 4 planets, tacho on carrier or sun, 1 or N pulses, stationary and run-up, with
    an un-windowed rigid-ring line as strong as a planet's mesh tone: the estimate is the
    window's centre to 0.2° (measured ≤ 0.05°), and no disagreement is logged.
    """
    cfg = _with(name, shaft, pulses, beta)
    rec = windowed_mesh_record(cfg, beta, rpm=rpm, duration_s=duration_s, rigid_amplitude=1.0)
    with caplog.at_level(logging.INFO, logger=LOGGER):
        row = indicators(rec, cfg).iloc[0]
    n = cfg.gearbox.planets if cfg.gearbox is not None else 0
    assert mismatch_deg(float(row["sensor_angle_estimated_deg"]), beta, n) < 0.2
    assert row["planet_pass_modulation"] > 0.1
    assert "disagrees" not in caplog.text


@pytest.mark.parametrize(("name", "duration_s"), GEOMETRIES)
def test_weight_modulated_ring_lines_do_not_move_the_estimate(name: str, duration_s: float) -> None:
    """Rigid-ring lines at q = ±2 as well (the LPM's gravity, :data:`WEIGHT_RING_ORDERS`), three
    times a planet's mesh tone: left out for 4 planets (their other lines fix the pass), kept
    for 3 (beyond ±2 the lines repeat every 40°), where the estimate then moves.
    """
    cfg = _with(name, "sun", 1, 47.0)
    rec = windowed_mesh_record(
        cfg, 47.0, rpm=(1500.0, 1500.0), duration_s=duration_s,
        rigid_amplitude=3.0, rigid_offsets=(-2, -1, 0, 1, 2),
    )  # fmt: skip
    n = cfg.gearbox.planets if cfg.gearbox is not None else 0
    off = mismatch_deg(float(indicators(rec, cfg).iloc[0]["sensor_angle_estimated_deg"]), 47.0, n)
    if n >= 4:
        assert off < 0.2
    else:
        assert off > 1.0  # the documented limit of three planets


@pytest.mark.slow
def test_lpm_four_planets_with_gravity_give_the_configured_angle() -> None:
    """Four-planet LPM (19/31/81, sun keyphasor, sensor at 200°) at 1500 rpm, with the bodies'
    weight: 20.3° (mod 90°) for 20°; with the q = ±2 lines it read 54.6° (a false warning).
    """
    cfg = load_config(CONFIGS / "four_planet_sun_keyphasor.toml")
    rec = simulate(cfg, speed_rpm=1500.0, load_nm=LOAD_NM, duration_s=7.0, fs_hz=20480.0)
    row = indicators(rec, cfg).iloc[0]
    assert mismatch_deg(float(row["sensor_angle_estimated_deg"]), 200.0, 4) < PHASE_TOLERANCE_DEG


def test_a_sensor_placed_off_the_config_is_warned_about(caplog: pytest.LogCaptureFixture) -> None:
    """The same record with its sensor 25° from the configured angle: a warning naming 25°."""
    cfg = _with("cantabria_b2b.toml", "carrier", 130, 90.0)
    rec = windowed_mesh_record(cfg, 65.0, rpm=(1500.0, 1500.0), duration_s=5.5)
    with caplog.at_level(logging.INFO, logger=LOGGER):
        row = indicators(rec, cfg).iloc[0]
    assert mismatch_deg(float(row["sensor_angle_estimated_deg"]), 65.0, 3) < 0.2
    warned = [r for r in caplog.records if "disagrees" in r.getMessage()]
    assert [r.levelno for r in warned] == [logging.WARNING]
    assert "disagrees by 25.0°" in warned[0].getMessage()


def _ring_spall_angle_deg(cfg: GearboxConfig, origin_deg: float) -> float:
    """Ring angle (pipeline frame) where the LPM's spalled ring tooth 0 meets a planet.

    The ring mesh of a planet at ring angle θ + α is at x = Z_r·(θ + α)/2π − Z_p/2 + a cycles
    (:func:`epicycle.models.lpm.mesh.mesh_shifts`, a the approach); tooth 0's damaged middle
    is in contact at x ≡ ε_r/2 (mod Z_r), ε_r the contact ratio.
    """
    model = build_model(cfg)
    s = model.params.sets[model.params.sensor_set]
    f = mesh_facts(cfg, model.params)
    x = s.planet_teeth / 2 - f.approach_ring + 0.5 * f.contact_ratio_ring
    return 360.0 * x / s.ring_teeth - origin_deg


@pytest.mark.slow
@pytest.mark.parametrize("beta", [90.0, 30.0])
def test_lpm_ring_spall_draws_the_phase_onto_itself(
    beta: float, caplog: pytest.LogCaptureFixture
) -> None:
    """A strong LPM ring spall (severity 2) moves the data's phase to the spall's ring angle
    (64.3° mod 120° on the bench), wherever the sensor is; the check logs it as a ring event
    (info), not as a wrong configuration. Measured: 61.5° (sensor at 90°), 60.1° (at 30°).
    """
    cfg = bench_with(beta, TEST_SET)
    rec = simulate(
        cfg,
        defects=defects_for("ring-spall", 2.0),
        speed_rpm=1500.0,
        load_nm=LOAD_NM,
        duration_s=5.0,
        fs_hz=20480.0,
    )
    spall = _ring_spall_angle_deg(cfg, rec.metadata["angle_origin_carrier_deg"])
    assert mismatch_deg(spall, 64.3, 3) < 0.2
    with caplog.at_level(logging.INFO, logger=LOGGER):
        row = indicators(rec, cfg).iloc[0]
    est = float(row["sensor_angle_estimated_deg"])
    assert mismatch_deg(est, spall, 3) < 6.0
    assert mismatch_deg(est, beta, 3) > 20.0
    told = [r for r in caplog.records if "disagrees" in r.getMessage()]
    assert [r.levelno for r in told] == [logging.INFO]
    assert "ring defect" in told[0].getMessage()


@pytest.mark.slow
@pytest.mark.parametrize(("duration_s", "pulled"), [(4.0, True), (5.0, False)])
def test_planet_spall_pulls_the_phase_only_inside_a_hunting_period(
    duration_s: float, pulled: bool, caplog: pytest.LogCaptureFixture
) -> None:
    """LPM planet-1 spall, sensor at 90°, 1500 rpm: on 19 carrier revolutions (less than the
    24-revolution hunting period) the spalled tooth has met the ring at only 51 of its 65
    positions and the estimate is 57° off (logged as info, naming the window); on 24
    revolutions it is 0.6° off.
    """
    cfg = bench_with(90.0, TEST_SET)
    spall = (ToothDefect("planet-spall", 0.5, 0.3, planet=0),)
    rec = simulate(
        cfg, defects=spall, speed_rpm=1500.0, load_nm=LOAD_NM, duration_s=duration_s, fs_hz=20480.0
    )
    with caplog.at_level(logging.INFO, logger=LOGGER):
        row = indicators(rec, cfg).iloc[0]
    off = mismatch_deg(float(row["sensor_angle_estimated_deg"]), 90.0, 3)
    told = [r for r in caplog.records if "disagrees" in r.getMessage()]
    if pulled:
        assert row["n_carrier_revs"] < 24
        assert off > 30.0
        assert [r.levelno for r in told] == [logging.INFO]
        assert "hunting period (24)" in told[0].getMessage()
    else:
        assert row["n_carrier_revs"] == 24
        assert off < 2.5
        assert not told
