"""Rules files: schema, naming rule, grouping, errors that name the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from epicycle.errors import ConfigError
from epicycle.rules.ruleset import component_of, load_rules, ruleset_from_dict

ROOT = Path(__file__).resolve().parents[2]


def test_naming_rule() -> None:
    assert component_of("sun_fault_db") == ("sun", None)
    assert component_of("planet3_fault_db") == ("planet", 3)
    assert component_of("planet_tsa_fm4") == ("planet", None)
    assert component_of("ring_fault_db") == ("ring", None)
    assert component_of("tsa_fm4") == ("unknown", None)
    assert component_of("sunshine_db") == ("unknown", None)
    assert component_of("rms__sun_acc") == ("unknown", None)


def test_default_rules_group_todays_and_tomorrows_names() -> None:
    rules = load_rules(ROOT / "configs" / "rules_default.toml")
    cols = [
        "sun_fault_db",
        "sun_rms",
        "planet1_fault_db",
        "planet1_local_db",
        "planet2_fault_db",
        "planet3_kurtosis",
        "planet3_residual_kurtosis",
        "ring_fault_db",
        "tsa_kurtosis",
        "raw_kurtosis",
        "residual_kurtosis",
        "raw_rms",
        "rpm_mean",
        "load_nm",
        "planet4_fault_db",
        "brand_new_indicator",
        "planet1_n_averages",
        "centroid__a1",
        "spec_dist__a1",
        "rms__a1",
    ]
    groups = rules.groups(cols)
    assert groups["sun"].columns == ("sun_fault_db",)
    assert groups["planet4"].columns == ("planet4_fault_db",)  # a fourth planet joins by name
    # curated: the planet's own kurtosis is judged, its residual kurtosis only reported
    assert groups["planet3"].planet == 3
    assert groups["planet3"].columns == ("planet3_kurtosis",)
    assert groups["planet3"].rule.fusion == "max"
    # the local-path average names the planet; the windowed one detects but never names
    assert groups["planet1"].columns == ("planet1_fault_db", "planet1_local_db")
    assert groups["planet1"].rule.is_evidence("planet1_local_db")
    assert not groups["planet1"].rule.is_evidence("planet1_fault_db")
    assert groups["sun"].rule.is_evidence("sun_fault_db")
    assert groups["unknown"].columns == ("centroid__a1",)
    assert groups["unknown.spectral_distance"].columns == ("spec_dist__a1",)
    # unlocated evidence and new indicators are reported, not judged
    assert "unknown.machine" not in groups
    assert "unknown.other" not in groups
    taken = {c for g in groups.values() for c in g.columns}
    # claimed by disabled rules (reported, not judged) or operating columns
    assert taken.isdisjoint(
        {
            "sun_rms",
            "planet1_n_averages",
            "rms__a1",
            "rpm_mean",
            "brand_new_indicator",
            "tsa_kurtosis",
        }
    )


def test_patterns_override_naming_rule() -> None:
    rules = ruleset_from_dict(
        {
            "rules": [
                {"name": "sun", "component": "sun", "indicators": ["tsa_*"]},
            ]
        }
    )
    assert rules.groups(["tsa_fm4", "sun_fault_db"])["sun"].columns == ("tsa_fm4",)


@pytest.mark.parametrize(
    ("doc", "key"),
    [
        ({"rules": [{"name": "a", "component": "sun", "bogus": 1}]}, "rules.0.bogus"),
        ({"rules": [{"name": "a", "component": "gear"}]}, "rules.0.component"),
        (
            {"rules": [{"name": "a", "component": "sun", "persistence": {"k": 4, "n": 3}}]},
            "rules.0.persistence",
        ),
        ({"rules": [{"name": "a", "component": "sun", "alert": "pfa:x"}]}, "rules.0.alert"),
        (
            {"rules": [{"name": "a", "component": "sun", "gates": {"regimes": ["fast"]}}]},
            "rules.0.gates.regimes",
        ),
        ({"schema_version": 9, "rules": [{"name": "a", "component": "sun"}]}, ""),
        ({"rules": []}, "rules"),
    ],
)
def test_errors_name_the_key(doc: dict, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        ruleset_from_dict(doc)
    assert err.value.key == key or key in str(err.value)


def test_literal_and_reference_levels() -> None:
    rules = ruleset_from_dict(
        {
            "rules": [
                {
                    "name": "a",
                    "component": "sun",
                    "alert": 3.5,
                    "alarm": "pfa:1e-4",
                    "alarm_off": 4.0,
                },
            ]
        }
    )
    rule = rules.rules[0]
    assert rule.alert == 3.5
    assert rule.alarm == "pfa:1e-4"


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_rules(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("rules = [", encoding="utf-8")
    with pytest.raises(ConfigError, match="TOML"):
        load_rules(bad)
