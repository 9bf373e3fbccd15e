"""simulate(): channels, kinematic spectrum structure, defects, load, regimes, tacho, noise."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from epicycle.config import config_from_dict
from epicycle.errors import ConfigError
from epicycle.kinematics import GearTrain
from epicycle.models import simulate

RPM = 1498.5
FS = 20480.0
FIN = RPM / 60
FC = FIN * 16 / 81
FM = 65 * FC
SINGLE = {"variant": "planar", "bench": False, "speed_rpm": RPM}


def _spectrum(x: np.ndarray, fs: float, skip: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    x = x[skip:]
    w = np.hanning(x.size)
    return np.fft.rfftfreq(x.size, 1 / fs), np.abs(np.fft.rfft(x * w)) * 2 / w.sum()


def _at(f: np.ndarray, amp: np.ndarray, freq: float) -> float:
    return float(amp[np.argmin(np.abs(f - freq))])


@pytest.fixture(scope="module")
def healthy(bench_config: Any) -> Any:
    return simulate(bench_config, duration_s=2.0, gravity=False, **SINGLE)


def test_channels_follow_the_contracts(healthy: Any, bench_config: Any) -> None:
    assert healthy.channel_names == ["acc_ring", "tacho", "torque"]
    acc, tacho, torque = healthy["acc_ring"], healthy["tacho"], healthy["torque"]
    assert (acc.quantity, acc.unit, acc.fs_hz, acc.n_samples) == (
        "acceleration",
        "m/s^2",
        FS,
        40960,
    )
    assert (tacho.quantity, tacho.unit) == ("tacho", "V")
    assert (torque.quantity, torque.unit) == ("torque", "N*m")
    assert acc.sensor.angle_deg == 90
    # realistic ring accelerations at 300 N·m: a few m/s² RMS
    assert 0.3 < float(np.std(acc.samples)) < 50.0
    meta = healthy.metadata
    assert meta["regime"] == "stationary"
    assert meta["load_nm"] == 300.0
    assert meta["dof"] == 18
    assert meta["config_hash"] == bench_config.config_hash()


def test_torque_channel_is_the_sun_torque_of_the_load(healthy: Any) -> None:
    # ring fixed: sun torque = load·Zs/Zr
    assert np.mean(healthy["torque"].samples) == pytest.approx(300.0 * 16 / 65, rel=2e-3)


def test_tacho_has_130_pulses_per_carrier_revolution(healthy: Any) -> None:
    x = healthy["tacho"].samples
    rising = np.flatnonzero((x[1:] > 2.5) & (x[:-1] <= 2.5))
    assert set(np.unique(x)) == {0.0, 5.0}
    carrier_revs = 2.0 * FC
    assert abs(len(rising) - 130 * carrier_revs) <= 1.5


def test_ring_sensor_line_at_nearest_multiple_of_n_not_at_gmf(
    healthy: Any, bench_config: Any
) -> None:
    from epicycle.kinematics import dominant_lines, ring_sensor_lines

    stage = GearTrain.from_config(bench_config).stage
    predicted = dominant_lines(ring_sensor_lines(stage, harmonics=1))[0].carrier_order
    assert predicted == 66
    f, amp = _spectrum(healthy["acc_ring"].samples, FS)
    orders = range(60, 71)
    lines = {o: _at(f, amp, o * FC) for o in orders}
    assert max(lines, key=lambda o: lines[o]) == predicted
    assert lines[66] > 100 * lines[65]  # the GMF itself cancels (sequential phasing)
    assert all(lines[o] < 1e-3 * lines[66] for o in orders if o % 3)
    # higher harmonics: 2·65 → 129, 3·65 = 195 (a multiple of 3: the harmonic itself survives)
    for line in dominant_lines(ring_sensor_lines(stage, harmonics=3))[1:]:
        centre = line.harmonic * 65
        near = {o: _at(f, amp, o * FC) for o in range(centre - 6, centre + 7)}
        assert max(near, key=lambda o: near[o]) == line.carrier_order


@pytest.mark.parametrize(
    ("fault", "fault_hz"),
    [
        ("sun-crack", 3 * (FIN - FC)),
        ("planet-spall", FM / 24),
        ("planet-spall+sun-crack", 3 * (FIN - FC)),
    ],
)
def test_defect_adds_sidebands_at_its_fault_frequency(
    fault: str, fault_hz: float, healthy: Any, bench_config: Any
) -> None:
    rec = simulate(bench_config, fault=fault, duration_s=2.0, gravity=False, **SINGLE)
    f, amp = _spectrum(rec["acc_ring"].samples, FS)
    fh, amp_h = _spectrum(healthy["acc_ring"].samples, FS)
    side = max(_at(f, amp, 66 * FC + s * fault_hz) for s in (-1, 1))
    side_h = max(_at(fh, amp_h, 66 * FC + s * fault_hz) for s in (-1, 1))
    assert side > 10 * side_h
    assert side > 1e-3 * _at(f, amp, 66 * FC)


def test_severity_zero_is_healthy(healthy: Any, bench_config: Any) -> None:
    rec = simulate(
        bench_config, fault="sun-crack", severity=0.0, duration_s=2.0, gravity=False, **SINGLE
    )
    np.testing.assert_array_equal(rec["acc_ring"].samples, healthy["acc_ring"].samples)


def test_vibration_grows_with_load(bench_config: Any) -> None:
    rms = []
    for load in (100.0, 300.0, 900.0):
        rec = simulate(bench_config, load_nm=load, duration_s=0.5, gravity=False, **SINGLE)
        rms.append(float(np.std(rec["acc_ring"].samples[2048:])))
    assert rms[0] < rms[1] < rms[2]
    assert rms[2] / rms[0] > 5.0


def test_gravity_adds_carrier_order_sidebands(bench_config: Any, healthy: Any) -> None:
    rec = simulate(bench_config, duration_s=2.0, load_nm=300.0, **SINGLE)
    f, amp = _spectrum(rec["acc_ring"].samples, FS)
    fh, amp_h = _spectrum(healthy["acc_ring"].samples, FS)
    # the weight, static in space, rotates at −f_c in the carrier frame: mixed with the mesh
    # stiffness and the planet-pass window it fills carrier orders that are not multiples of N
    for order in (64, 67):
        assert _at(f, amp, order * FC) > 10 * _at(fh, amp_h, order * FC)


def test_noise_snr_and_seed(bench_config: Any) -> None:
    clean = simulate(bench_config, duration_s=0.5, **SINGLE)
    noisy = simulate(bench_config, duration_s=0.5, noise_snr_db=10.0, seed=7, **SINGLE)
    again = simulate(bench_config, duration_s=0.5, noise_snr_db=10.0, seed=7, **SINGLE)
    x, y = clean["acc_ring"].samples, noisy["acc_ring"].samples
    snr = 20 * np.log10(np.std(x) / np.std(y - x))
    assert snr == pytest.approx(10.0, abs=0.3)
    np.testing.assert_array_equal(y, again["acc_ring"].samples)


def test_run_up_speed_ramp(bench_config: Any) -> None:
    rec = simulate(
        bench_config,
        regime="run-up",
        rpm_from=0.0,
        rpm_to=1000.0,
        duration_s=2.0,
        **{k: v for k, v in SINGLE.items() if k != "speed_rpm"},
    )
    x = rec["tacho"].samples
    rising = np.flatnonzero((x[1:] > 2.5) & (x[:-1] <= 2.5))
    # carrier angle of a linear ramp: ½·f_max·T revolutions
    expected = 130 * 0.5 * (1000 / 60) * (16 / 81) * 2.0
    assert abs(len(rising) - expected) <= 1.5
    gaps = np.diff(rising)
    assert gaps[:10].mean() > 2 * gaps[-10:].mean()
    assert rec.metadata["rpm_max"] == pytest.approx(1000.0)


def test_run_down_and_variable_speed(bench_config: Any) -> None:
    down = simulate(
        bench_config,
        regime="run-down",
        rpm_from=200.0,
        rpm_to=1200.0,
        duration_s=0.5,
        bench=False,
        variant="planar",
    )
    assert down.metadata["rpm_min"] == pytest.approx(200.0)
    saw = simulate(
        bench_config, regime="variable-speed", duration_s=0.5, bench=False, variant="planar"
    )
    assert saw.metadata["rpm_min"] == pytest.approx(500.0)
    assert saw.metadata["rpm_max"] == pytest.approx(500.0 + 700.0 * 0.5 / 4.5, rel=1e-3)


def test_variable_load_steps_show_in_torque(bench_config: Any) -> None:
    rec = simulate(
        bench_config,
        regime="variable-load",
        duration_s=1.0,
        speed_rpm=600.0,
        bench=False,
        variant="planar",
    )
    torque = rec["torque"].samples
    n = torque.size
    first, second = torque[n // 8 : 3 * n // 8].mean(), torque[5 * n // 8 : 7 * n // 8].mean()
    sun = 300.0 * 16 / 65
    assert first == pytest.approx(1.5 * sun, rel=0.05)
    assert second == pytest.approx(0.5 * sun, rel=0.1)
    # amplitude modulation of the vibration at the load period (docs/spec.md §6)
    acc = rec["acc_ring"].samples
    assert np.std(acc[n // 8 : 3 * n // 8]) > 2.0 * np.std(acc[5 * n // 8 : 7 * n // 8])


def test_tacho_joint_error_shifts_one_band(bench_config: Any) -> None:
    kw = dict(duration_s=1.0, gravity=False, **SINGLE)
    ok = simulate(bench_config, **kw)
    bad = simulate(bench_config, tacho_joint_error_rev=0.5 / 130 * 0.6, **kw)
    e_ok = np.flatnonzero(np.diff(ok["tacho"].samples) > 0)
    e_bad = np.flatnonzero(np.diff(bad["tacho"].samples) > 0)
    assert e_ok.size == e_bad.size
    moved = np.flatnonzero(e_ok != e_bad)
    # one joint band per carrier revolution (4.93 revolutions in 1 s)
    assert moved.size in (4, 5)
    assert np.all(np.diff(moved) == 130)
    with pytest.raises(ConfigError, match="tacho_joint_error_rev"):
        simulate(bench_config, tacho_joint_error_rev=0.01, **kw)


def test_bench_3d_matches_its_planar_in_plane_response(bench_config: Any) -> None:
    spatial = simulate(bench_config, duration_s=0.3, speed_rpm=RPM)
    planar = simulate(bench_config, duration_s=0.3, speed_rpm=RPM, variant="planar")
    assert spatial.metadata["dof"] == 72
    assert planar.metadata["dof"] == 36
    # spur meshes: axial and tilting DOF stay uncoupled from the in-plane vibration
    np.testing.assert_allclose(
        spatial["acc_ring"].samples, planar["acc_ring"].samples, rtol=0, atol=1e-9
    )


def test_torsional_variant_runs(bench_config: Any) -> None:
    rec = simulate(bench_config, duration_s=0.3, variant="torsional", bench=False, speed_rpm=RPM)
    assert rec.metadata["dof"] == 6
    assert np.std(rec["acc_ring"].samples) > 0


def test_minimal_config_uses_the_default_model(minimal_config: Any) -> None:
    rec = simulate(minimal_config, duration_s=0.2, speed_rpm=1000.0)
    assert rec.metadata["default_lpm"] is True
    assert rec.metadata["contact_ratio_source"] == "standard"


def test_bad_inputs_name_the_key(bench_config: Any) -> None:
    with pytest.raises(ConfigError, match="regime"):
        simulate(bench_config, regime="sprint", duration_s=0.1)
    with pytest.raises(ConfigError, match="duration_s"):
        simulate(bench_config, duration_s=-1.0)
    with pytest.raises(ConfigError, match="fault"):
        simulate(bench_config, fault="wobble", duration_s=0.1)
    generic = config_from_dict({"sensors": [{"channel": "a"}], "recording": {"fs_hz": 1000.0}})
    with pytest.raises(ConfigError, match="gearbox"):
        simulate(generic, duration_s=0.1)


def test_speeds_refer_to_the_input_member(bench_config: Any) -> None:
    train = GearTrain.from_config(bench_config)
    rec = simulate(bench_config, duration_s=1.0, gravity=False, **SINGLE)
    f, amp = _spectrum(rec["acc_ring"].samples, FS)
    carrier_hz = RPM / 60 * abs(train.ratio("carrier"))
    assert _at(f, amp, 66 * carrier_hz) == pytest.approx(
        float(amp[(f > 300) & (f < 350)].max()), rel=1e-9
    )


def test_sawtooth_speed_profile_has_no_jump() -> None:
    from epicycle.models.scenarios import build_scenario

    t = np.linspace(0, 10, 100_001)
    sc = build_scenario(
        "variable-speed", t, speed_rpm=None, rpm_from=None, rpm_to=None, load_nm=300.0,
        default_rpm=1000.0,
    )  # fmt: skip
    assert sc.rpm.min() == pytest.approx(500.0)
    assert sc.rpm.max() == pytest.approx(1200.0, rel=1e-3)
    assert np.abs(np.diff(sc.rpm)).max() < 700.0 / (0.5 * 1e4) * 1.01  # fall over 0.5 s
    # the input angle is the integral of the speed
    assert sc.input_angle_rev()[-1] == pytest.approx(np.trapezoid(sc.rpm / 60, t), rel=1e-9)


def test_gyroscopic_option_is_small_at_bench_speed() -> None:
    from tests.models.helpers import lpm_config

    plain = simulate(lpm_config(), duration_s=0.3, speed_rpm=RPM)
    gyro = simulate(lpm_config(extra_lpm={"gyroscopic": True}), duration_s=0.3, speed_rpm=RPM)
    x, y = plain["acc_ring"].samples, gyro["acc_ring"].samples
    rel = np.std(y - x) / np.std(x)
    assert 0.0 < rel < 0.05  # "negligible at bench speeds" (docs/spec.md §3), but present


def test_a_plugged_in_stiffness_law_is_used(bench_config: Any) -> None:
    """Any MeshStiffness (e.g. a tooth-level model) replaces the built-in law of one mesh."""
    from epicycle.models.lpm.mesh import MeshStiffness

    class Constant:
        def __call__(self, mesh_cycles: np.ndarray, load_n: float) -> np.ndarray:
            return np.full(np.shape(mesh_cycles), 4.0e8)

    law = Constant()
    assert isinstance(law, MeshStiffness)
    laws = {(0, "sun"): law, (0, "ring"): law}
    const = simulate(bench_config, duration_s=0.5, gravity=False, laws=laws, **SINGLE)  # type: ignore[arg-type]
    built_in = simulate(bench_config, duration_s=0.5, gravity=False, **SINGLE)
    # a constant stiffness has no parametric excitation: once the start transient has decayed
    # (2–3 % damping) the ring is still, unlike with the built-in square wave
    x, y = const["acc_ring"].samples[6000:], built_in["acc_ring"].samples[6000:]
    assert np.std(x) < 1e-3 * np.std(y)


@pytest.mark.parametrize(
    ("regime", "rpm_from", "rpm_to", "first", "last"),
    [
        ("run-up", None, 800.0, 0.0, 800.0),
        ("run-down", 1200.0, 200.0, 1200.0, 200.0),
        ("run-down", 200.0, 1200.0, 1200.0, 200.0),
        ("run-down", None, None, 1500.0, 0.0),
    ],
)
def test_ramp_directions(
    regime: str, rpm_from: Any, rpm_to: Any, first: float, last: float
) -> None:
    from epicycle.models.scenarios import build_scenario

    t = np.linspace(0, 2, 1001)
    sc = build_scenario(
        regime, t, speed_rpm=None, rpm_from=rpm_from, rpm_to=rpm_to, load_nm=1.0, default_rpm=1500.0
    )
    assert (sc.rpm[0], sc.rpm[-1]) == pytest.approx((first, last))
    assert np.all(np.diff(sc.rpm) >= 0) if regime == "run-up" else np.all(np.diff(sc.rpm) <= 0)
