"""Motor torque–slip laws and the run-up scenario."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from epicycle.errors import ModelError
from epicycle.models.nonlinear.model import torsional_model
from epicycle.models.nonlinear.motor import (
    Motor,
    kloss_torque_nm,
    law_shape,
    run_up,
    scenario_drive,
    steady_speed_rad_s,
    study_torque_nm,
)


@pytest.fixture(scope="module")
def motor(bench_config):
    return Motor.from_config(bench_config.lpm.motor)


def test_kloss_curve_peaks_at_the_breakdown_slip(motor) -> None:
    shape = law_shape(motor)
    assert shape.peak_slip == pytest.approx(motor.breakdown_slip, abs=1e-3)
    assert shape.peak_torque_nm == pytest.approx(motor.breakdown_torque_nm, rel=1e-6)
    assert not shape.monotonic
    assert float(kloss_torque_nm(-0.1, 10.0, 0.2)) == -float(kloss_torque_nm(0.1, 10.0, 0.2))


def test_study_law_is_monotonic_and_never_reaches_breakdown(motor) -> None:
    study = dataclasses.replace(motor, law="study")
    shape = law_shape(study)
    tb, sb, a, b = study.breakdown_torque_nm, study.breakdown_slip, 50.0, 3.0
    assert shape.monotonic
    assert shape.peak_slip == pytest.approx(1.0)
    assert shape.peak_torque_nm == pytest.approx(tb / ((1 + (sb - 1) ** 2) * (a - b)), rel=1e-9)
    assert shape.peak_torque_nm < 0.03 * tb
    assert shape.starting_torque_ratio == pytest.approx(0.1023, abs=1e-3)  # not 2.7
    # the finite form equals the study's written form away from s = 0
    s = np.array([0.1, 0.5, 0.9])
    written = tb / ((1 + (sb - s) ** 2) * (a / s - b * s**2))
    np.testing.assert_allclose(study_torque_nm(s, tb, sb, a, b), written, rtol=1e-12)


@pytest.mark.parametrize("law", ["kloss", "study"])
def test_run_up_settles_at_the_slip_speed(motor, law) -> None:
    m = dataclasses.replace(motor, law=law)
    # the study's law gives ~1 % of the Kloss torque: a lighter drive line settles in time
    h, inertia = (2e-6, 0.01) if law == "kloss" else (2e-7, 1e-4)
    target = steady_speed_rad_s(m, h)
    assert float(m.torque_nm(target)) == pytest.approx(h * target**2, rel=1e-9)
    run = run_up(m, inertia_kgm2=inertia, load_coefficient=h, duration_s=3.0, fs_hz=1000.0)
    assert run.speed_rad_s[0] == 0.0
    assert np.all(np.diff(run.speed_rad_s) >= -1e-6 * target)  # from rest, no overshoot
    assert run.speed_rad_s[-1] == pytest.approx(target, rel=1e-5)
    assert run.speed_rad_s[-1] < m.synchronous_rad_s
    np.testing.assert_allclose(
        np.gradient(run.angle_rad, 1e-3)[5:-5], run.speed_rad_s[5:-5], rtol=1e-3, atol=1e-3
    )


def test_run_up_rejects_bad_input(motor) -> None:
    with pytest.raises(ModelError):
        run_up(motor, inertia_kgm2=0.0, load_coefficient=1e-6, duration_s=1.0, fs_hz=100.0)
    with pytest.raises(ModelError, match="no load"):
        steady_speed_rad_s(motor, 0.0)


def test_motor_run_up_drive_of_the_bench(bench_config, motor) -> None:
    model = torsional_model(bench_config)
    drive = scenario_drive(
        "motor-run-up",
        speed_rpm=0.0,
        load_nm=300.0,
        duration_s=2.0,
        fs_hz=2000.0,
        inertia_kgm2=float(model.rigid @ (model.inertia_kgm2 * model.rigid)),
        motor=motor,
    )
    target = steady_speed_rad_s(motor, motor.rated_load_coefficient())
    assert drive.speed_rad_s[-1] == pytest.approx(target, rel=1e-4)
    assert drive.speed_rad_s[-1] * 30 / math.pi < motor.synchronous_rpm


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"fs_hz": 0.0}, "fs_hz"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"speed_rpm": float("nan")}, "speed_rpm"),
        ({"duration_s": 1e-4}, "duration_s"),
    ],
)
def test_scenario_drive_rejects_bad_parameters(kwargs, key) -> None:
    from epicycle.errors import ConfigError

    args = {"speed_rpm": 1000.0, "load_nm": 300.0, "duration_s": 1.0, "fs_hz": 1000.0, **kwargs}
    with pytest.raises(ConfigError, match=key):
        scenario_drive("stationary", **args)


def test_scenario_drives_follow_their_speed_laws() -> None:
    fs = 1000.0
    up = scenario_drive("run-up", speed_rpm=600.0, load_nm=1.0, duration_s=2.0, fs_hz=fs)
    w = 600.0 * math.pi / 30
    assert up.speed_rad_s[-1] == pytest.approx(w)
    # θ = ½·α·t² for a linear ramp
    alpha = w / up.time_s[-1]
    np.testing.assert_allclose(up.angle_rad, 0.5 * alpha * up.time_s**2, rtol=1e-9, atol=1e-12)
    load = scenario_drive("variable-load", speed_rpm=600.0, load_nm=100.0, duration_s=2.0, fs_hz=fs)
    assert load.load_nm.max() == pytest.approx(150.0, rel=1e-4)
    assert load.load_nm.min() == pytest.approx(50.0, rel=1e-4)
    saw = scenario_drive("variable-speed", speed_rpm=1200.0, load_nm=1.0, duration_s=2.0, fs_hz=fs)
    rpm = saw.speed_rad_s * 30 / math.pi
    assert rpm.min() == pytest.approx(500.0, rel=1e-3)
    assert rpm.max() == pytest.approx(1200.0, rel=1e-2)
