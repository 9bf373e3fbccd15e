"""The indicator table end to end: synthetic bench recordings through speed → resample → TSA."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.config import GearboxConfig, config_from_dict
from epicycle.core import Recording
from epicycle.errors import SignalError
from epicycle.pipeline.indicator_table import indicators
from tests.pipeline.tsa import Defects, synthetic_recording

OPERATING = ["rpm_mean", "rpm_min", "rpm_max", "regime", "speed_quality", "t_start_s", "t_end_s"]


def _fault_columns(row) -> dict[str, float]:
    return {k: float(row[k]) for k in row.index if k.endswith("_fault_db")}


@pytest.fixture(scope="module")
def healthy(bench_config: GearboxConfig):
    return indicators(synthetic_recording(), bench_config, window_revs=12)


def test_table_shape_and_columns(healthy) -> None:
    assert len(healthy) == 3  # 8 s at 4.93 carrier rev/s: 39 revs -> 3 windows of 12
    for col in [*OPERATING, "load_nm", "tsa_fm4", "residual_kurtosis", "planet1_fault_db"]:
        assert col in healthy.columns
    for col in ["sun_fault_db", "ring_fault_db", "tsa_na4", "tsa_na4_star", "tsa_nb4", "raw_rms"]:
        assert col in healthy.columns
    assert healthy.attrs["shaft"] == "sun"  # [operating] shaft of the bench config
    assert healthy.attrs["speed_source"] == "tacho"
    assert healthy.attrs["sensor_angle_source"] == "config"
    np.testing.assert_allclose(healthy["n_carrier_revs"], 12)
    assert (healthy["t_end_s"] > healthy["t_start_s"]).all()
    np.testing.assert_allclose(
        healthy["t_start_s"].iloc[1:], healthy["t_end_s"].iloc[:-1], atol=1e-3
    )


def test_operating_columns(healthy) -> None:
    # sun shaft speed: carrier 4.9333 Hz × 81/16
    np.testing.assert_allclose(healthy["rpm_mean"], 4.9333 * 60 * 81 / 16, rtol=1e-4)
    assert (healthy["regime"] == "stationary").all()
    np.testing.assert_allclose(healthy["load_nm"], 300.0)


def test_healthy_evidence_is_low(healthy) -> None:
    for _, row in healthy.iterrows():
        for name, value in _fault_columns(row).items():
            assert value < 6.0, (name, value)


def test_first_window_na4_equals_residual_kurtosis(healthy) -> None:
    first = healthy.iloc[0]
    assert first["tsa_na4"] == pytest.approx(first["residual_kurtosis"], rel=1e-9)
    assert first["planet2_na4"] == pytest.approx(first["planet2_residual_kurtosis"], rel=1e-9)
    # the mesh-dominated healthy TSA: FM0 of order 2, FM4 of a near-Gaussian difference
    assert 1.0 < first["tsa_fm0"] < 4.0


def test_state_carries_the_na4_baseline_across_recordings(bench_config: GearboxConfig) -> None:
    from epicycle.pipeline.indicator_table import IndicatorState

    state = IndicatorState()
    first = indicators(synthetic_recording(seed=1), bench_config, state=state)
    second = indicators(synthetic_recording(seed=2), bench_config, state=state)
    assert state.baselines["tsa_residual"].count == 2
    v1 = first["residual_rms"].iloc[0] ** 2  # residual mean is 0: variance = rms²
    v2 = second["residual_rms"].iloc[0] ** 2
    m4 = second["tsa_na4"].iloc[0] * ((v1 + v2) / 2) ** 2
    assert second["residual_kurtosis"].iloc[0] * v2**2 == pytest.approx(m4, rel=1e-9)


def test_planet2_defect_located_end_to_end(bench_config: GearboxConfig) -> None:
    table = indicators(synthetic_recording(defects=Defects(planet=2)), bench_config, window_revs=19)
    assert len(table) == 2
    for _, row in table.iterrows():
        f = _fault_columns(row)
        assert f["planet2_fault_db"] > 8.0
        assert f["planet2_fault_db"] > max(f["planet1_fault_db"], f["planet3_fault_db"]) + 5.0
        # 2.9× with the anti-aliased chain: the impulsive content above the kept orders is
        # removed, no longer folded into the average (issue #17)
        assert row["planet2_fm4"] > 2.5 * row["planet1_fm4"]


def test_sun_defect_located_end_to_end(bench_config: GearboxConfig) -> None:
    table = indicators(synthetic_recording(defects=Defects(sun_tooth=4.0)), bench_config)
    assert len(table) == 1
    row = table.iloc[0]
    assert row["sun_fault_db"] > 10.0
    assert max(row["planet1_fault_db"], row["planet2_fault_db"], row["planet3_fault_db"]) < 6.0
    assert row["sun_env_db"] > 15.0


def test_run_up_regime(bench_config: GearboxConfig) -> None:
    rec = synthetic_recording(duration_s=10.0, carrier_hz=(2.0, 5.0))
    table = indicators(rec, bench_config, window_revs=10)
    assert (table["regime"] == "run-up").all()
    assert (table["rpm_max"] > table["rpm_min"]).all()
    assert table["rpm_mean"].is_monotonic_increasing


def test_estimated_sensor_angle(bench_config: GearboxConfig) -> None:
    data = bench_config.model_dump()
    data["sensors"][0]["angle_deg"] = None
    cfg = config_from_dict(data)
    table = indicators(synthetic_recording(defects=Defects(planet=2)), cfg)
    assert table.attrs["sensor_angle_source"] == "estimated"
    beta = float(table["sensor_angle_deg"].iloc[0])
    assert abs((beta - 90.0 + 60.0) % 120.0 - 60.0) < 3.0
    # identical planets are told apart only modulo a cyclic relabelling: one planet stands out
    f = sorted(_fault_columns(table.iloc[0]).items(), key=lambda kv: -kv[1])
    assert f[0][0].startswith("planet")
    assert f[0][1] > f[1][1] + 6.0


def test_gaps_split_the_recording(bench_config: GearboxConfig) -> None:
    rec = synthetic_recording(duration_s=10.0)
    fs = rec["acc_ring"].fs_hz
    lost = (round(4.0 * fs), round(4.5 * fs))
    chans = []
    for c in rec.channels.values():
        x = c.samples.copy()
        x[lost[0] : lost[1]] = np.nan
        chans.append(c.with_samples(x, gaps=(lost,)))
    table = indicators(Recording(chans), bench_config, window_revs=8)
    assert len(table) >= 3
    straddles = (table["t_start_s"] < 4.5) & (table["t_end_s"] > 4.0)
    assert not straddles.any()
    assert (table["t_start_s"] > 4.5).any()


def test_record_shorter_than_the_window_is_one_window(bench_config: GearboxConfig) -> None:
    rec = synthetic_recording(duration_s=2.0)
    whole = indicators(rec, bench_config, window_revs=None)
    short = indicators(rec, bench_config, window_revs=50)
    assert len(short) == 1
    assert short["n_carrier_revs"].iloc[0] == whole["n_carrier_revs"].iloc[0] < 50
    assert short["sun_fault_db"].iloc[0] == pytest.approx(whole["sun_fault_db"].iloc[0])


def test_record_of_too_few_revolutions_raises(bench_config: GearboxConfig) -> None:
    rec = synthetic_recording(duration_s=0.7)  # about 3 carrier revolutions
    with pytest.raises(SignalError, match="fewer than the 4"):
        indicators(rec, bench_config, window_revs=24)


def test_held_carrier_falls_back_to_generic(bench_config: GearboxConfig, caplog) -> None:
    data = bench_config.model_dump()
    data["gearbox"].update(fixed="carrier", input="sun")
    data["tacho"]["shaft"] = "sun"
    data["operating"]["shaft"] = None
    cfg = config_from_dict(data)
    with caplog.at_level("WARNING", logger="epicycle.pipeline.indicator_table"):
        table = indicators(synthetic_recording(duration_s=2.0), cfg)
    assert "carrier is held" in caplog.text
    assert "sk_max__acc_ring" in table.columns  # the generic descriptors of the ring sensor
    assert "tsa_fm4" not in table.columns


def test_tacholess_estimates_the_pass_phase(bench_config: GearboxConfig) -> None:
    data = bench_config.model_dump()
    data["tacho"] = None
    rec = synthetic_recording(defects=Defects(planet=2)).select(["acc_ring", "torque"])
    table = indicators(rec, config_from_dict(data))
    assert table.attrs["speed_source"] == "vibration"
    # without a tacho the angle origin is arbitrary: the configured 90° cannot be used
    assert table.attrs["sensor_angle_source"] == "estimated"
    f = sorted(_fault_columns(table.iloc[0]).items(), key=lambda kv: -kv[1])
    assert f[0][0].startswith("planet")
    assert f[0][1] > f[1][1] + 6.0
    np.testing.assert_allclose(table["rpm_mean"], 4.9333 * 60 * 81 / 16, rtol=1e-3)


def test_misconfigured_sensor_angle_is_reported(bench_config: GearboxConfig, caplog) -> None:
    data = bench_config.model_dump()
    data["sensors"][0]["angle_deg"] = 30.0  # the synthetic sensor sits at 90°
    cfg = config_from_dict(data)
    with caplog.at_level("INFO", logger="epicycle.pipeline.indicator_table"):
        table = indicators(synthetic_recording(duration_s=4.0), cfg)
    assert "disagrees" in caplog.text
    est = float(table["sensor_angle_estimated_deg"].iloc[0])
    assert abs((est - 90.0 + 60.0) % 120.0 - 60.0) < 3.0
    assert table["planet_pass_modulation"].iloc[0] > 0.1


@pytest.mark.slow
@pytest.mark.parametrize(
    ("fault", "component"),
    [("none", None), ("sun-crack", "sun"), ("ring-spall", "ring"), ("planet-spall", "planet")],
)
def test_lpm_simulations(bench_config: GearboxConfig, fault: str, component: str | None) -> None:
    """The colleagues' LPM bench model as an independent source of faulty recordings."""
    from epicycle.models import simulate

    rec = simulate(bench_config, fault=fault, duration_s=5.0, seed=3, speed_rpm=1500)
    data = bench_config.model_dump()
    data["sensors"][0]["angle_deg"] = None  # pass phase from the data (see the report)
    row = indicators(rec, config_from_dict(data)).iloc[0]
    f = _fault_columns(row)
    ranked = sorted(f, key=lambda k: -f[k])
    if component is None:
        assert max(f.values()) < 6.0, f
        return
    assert ranked[0].startswith(component), f
    assert f[ranked[0]] > 10.0
    assert f[ranked[0]] > f[ranked[1]] + 6.0, f
