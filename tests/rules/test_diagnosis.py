"""diagnose(): findings, verdict, gating, sensor findings and the exact Diagnosis JSON."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording
from epicycle.errors import ConfigError
from epicycle.kinematics import GearTrain
from epicycle.rules.baseline import Baseline, build_baseline
from epicycle.rules.diagnosis import diagnose
from epicycle.rules.ruleset import load_rules, ruleset_from_dict

JSON_KEYS = {"recording", "verdict", "operating", "findings", "indicators"}
FINDING_KEYS = {
    "component",
    "planet",
    "severity",
    "indicator",
    "value",
    "threshold",
    "fault_order",
    "shaft",
}


def _table(
    rng: np.random.Generator, n: int, planet2_shift: float = 0.0, quality: float = 1.0
) -> pd.DataFrame:
    rpm = rng.uniform(900, 1100, n)
    return pd.DataFrame(
        {
            "t_start_s": np.arange(n) * 1.0,
            "t_end_s": np.arange(n) * 1.0 + 1.0,
            "rpm_mean": rpm,
            "rpm_min": rpm - 5,
            "rpm_max": rpm + 5,
            "regime": "stationary",
            "speed_quality": quality,
            "sun_fault_db": rng.normal(-40, 2, n),
            "planet1_fault_db": rng.normal(-42, 2, n),
            "planet2_fault_db": rng.normal(-42, 2, n) + planet2_shift,
            "planet3_fault_db": rng.normal(-42, 2, n),
            "planet1_local_db": rng.normal(0, 2, n),
            "planet2_local_db": rng.normal(0, 2, n) + planet2_shift,
            "planet3_local_db": rng.normal(0, 2, n),
            "ring_fault_db": rng.normal(-45, 2, n),
            "tsa_fm4": rng.lognormal(1.1, 0.1, n),
        }
    )


@pytest.fixture(scope="module")
def base() -> Baseline:
    return build_baseline(_table(np.random.default_rng(0), 1500))


def _rec(flat: bool = False) -> Recording:
    x = np.zeros(4096) if flat else np.random.default_rng(1).normal(size=4096)
    return Recording([Channel("acc_ring", x, 4096.0, "acceleration", "m/s^2")], source="run.uff")


def test_faulty_planet_is_found_and_located(minimal_config: GearboxConfig, base: Baseline) -> None:
    table = _table(np.random.default_rng(2), 12, planet2_shift=15.0)
    d = diagnose(_rec(), minimal_config, base, table=table)
    assert d.verdict == "alarm"
    assert d.identified == ("planet", 2)
    top = d.findings[0]
    assert (top.component, top.planet, top.severity) == ("planet", 2, "alarm")
    assert top.indicator == "hi:planet2"
    assert top.value > top.threshold
    planet_order = GearTrain.from_config(minimal_config).orders("carrier")["planet"]
    assert top.fault_order == pytest.approx(planet_order)
    assert top.shaft == "carrier"
    doc = d.to_json_dict()
    assert set(doc) == JSON_KEYS
    assert all(set(f) == FINDING_KEYS for f in doc["findings"])
    assert doc["operating"]["shaft"] == "carrier"
    assert doc["operating"]["regime"] == "stationary"
    assert doc["operating"]["rpm_min"] == pytest.approx(table["rpm_min"].min())
    assert "hi:planet2" in doc["indicators"]
    json.dumps(doc, allow_nan=False)
    assert d.contributions["hi:planet2"][0][0] in {"planet2_fault_db", "planet2_local_db"}


def test_healthy_recording(minimal_config: GearboxConfig, base: Baseline) -> None:
    d = diagnose(_rec(), minimal_config, base, table=_table(np.random.default_rng(3), 12))
    assert d.verdict == "healthy"
    assert d.findings == ()
    assert d.identified == ("none", None)


def test_speed_quality_gate(minimal_config: GearboxConfig, base: Baseline) -> None:
    table = _table(np.random.default_rng(4), 12, planet2_shift=15.0, quality=0.1)
    assert diagnose(_rec(), minimal_config, base, table=table).verdict == "healthy"


def test_failed_sensor_blocks_gear_alarms(minimal_config: GearboxConfig, base: Baseline) -> None:
    table = _table(np.random.default_rng(5), 12, planet2_shift=15.0)
    d = diagnose(_rec(flat=True), minimal_config, base, table=table)
    assert d.verdict == "healthy"
    sensor = d.to_json_dict()["findings"]
    assert [f["component"] for f in sensor] == ["sensor"]
    assert sensor[0]["indicator"] == "sensor:flat_line:acc_ring"


def test_literal_rules_without_baseline(minimal_config: GearboxConfig) -> None:
    rules = ruleset_from_dict(
        {
            "rules": [
                {
                    "name": "sun",
                    "component": "sun",
                    "health_indicator": False,
                    "alert": -30.0,
                    "alert_off": -32.0,
                    "alarm": -20.0,
                    "alarm_off": -22.0,
                    "persistence": {"k": 2, "n": 3},
                }
            ]
        }
    )
    table = _table(np.random.default_rng(6), 8)
    table["sun_fault_db"] = [-40, -25, -25, -40, -40, -40, -40, -40]
    d = diagnose(_rec(), minimal_config, None, rules, table=table)
    assert [(f.component, f.severity, f.threshold) for f in d.findings] == [("sun", "alert", -30.0)]
    sun_order = GearTrain.from_config(minimal_config).orders("carrier")["sun"]
    assert d.findings[0].fault_order == pytest.approx(sun_order)
    with pytest.raises(ConfigError, match="baseline"):
        diagnose(_rec(), minimal_config, None, load_rules(), table=table)


def test_generic_mode_needs_a_baseline() -> None:
    from epicycle.config import config_from_dict

    cfg = config_from_dict({"sensors": [{"channel": "acc_ring"}], "recording": {"fs_hz": 4096}})
    with pytest.raises(ConfigError) as err:
        diagnose(_rec(), cfg)
    assert err.value.key == "baseline"


def test_component_named_by_its_own_fault_evidence(minimal_config: GearboxConfig) -> None:
    """A neighbour's shape metric fires harder (cross-talk), the faulty planet's own fault
    lines name it; its finding comes first."""
    rules = load_rules()

    def table(n: int, seed: int, kurtosis2: float = 0.0, fault1: float = 0.0) -> pd.DataFrame:
        t = _table(np.random.default_rng(seed), n)
        rng = np.random.default_rng(seed + 100)
        t["planet1_fault_db"] += fault1 * 2.0  # σ = 2 dB
        t["planet1_local_db"] += fault1 * 2.0
        for k in (1, 2, 3):
            t[f"planet{k}_kurtosis"] = rng.normal(3.0, 0.2, n) + (kurtosis2 if k == 2 else 0)
        return t

    # LPM-sized baseline (≈ 80 runs × 3 windows)
    base = build_baseline(table(250, 20), rules=rules)
    assert base.health["planet1"].fusion == "max"
    d = diagnose(_rec(), minimal_config, base, rules, table=table(12, 21, 0.2 * 8, 4.5))
    raised = {(f.component, f.planet) for f in d.findings}
    assert {("planet", 1), ("planet", 2)} <= raised
    scores = {e.key: e for e in d.evidence}
    assert scores["planet2"].score > scores["planet1"].score  # planet 2 fired harder …
    assert scores["planet1"].margin > 1.0 > scores["planet2"].margin  # … planet 1's lines
    assert d.identified == ("planet", 1)
    assert (d.findings[0].component, d.findings[0].planet) == ("planet", 1)
