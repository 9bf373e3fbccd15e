"""Config loading: the minimal config, the bench, generic mode, and errors that name the key."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pytest

from epicycle.config import config_from_dict, load_config
from epicycle.errors import ConfigError
from tests.conftest import CONFIGS


def _minimal() -> dict[str, Any]:
    return tomllib.loads((CONFIGS / "minimal.toml").read_text())


def test_minimal_config_loads(minimal_config: Any) -> None:
    gb = minimal_config.gearbox
    assert (gb.sun_teeth, gb.planet_teeth, gb.ring_teeth, gb.planets) == (16, 24, 65, 3)
    assert minimal_config.tacho.pulses_per_rev == 130
    assert minimal_config.sensors[0].angle_deg == 90
    assert not minimal_config.generic


def test_bench_config_loads(bench_config: Any) -> None:
    assert bench_config.lpm.dof == "3d"
    assert bench_config.lpm.bench.reaction.planet_angles_deg == (0, 120, 240)
    assert bench_config.gearbox.planet_angles_deg == (60, 180, 300)
    assert bench_config.lpm.ring.torsional_stiffness_nm_per_rad == 7.9e6


def test_generic_mode() -> None:
    cfg = config_from_dict({"sensors": [{"channel": "vib"}], "recording": {"fs_hz": 5000}})
    assert cfg.generic
    assert cfg.recording.fs_hz == 5000


def _set(doc: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    node = doc
    *parents, last = dotted.split(".")
    for p in parents:
        node = node[p]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value
    return doc


_DELETE = object()


@pytest.mark.parametrize(
    ("dotted", "value", "key"),
    [
        ("gearbox.colour", "red", "gearbox.colour"),
        ("tacho.pulses", 3, "tacho.pulses"),
        ("gearbox.sun_teeth", _DELETE, "gearbox.sun_teeth"),
        ("gearbox.planets", 4, "gearbox.planets"),  # 81/4 not an integer
        ("gearbox.sun_teeth", 4, "gearbox.sun_teeth"),
        ("gearbox.planet_teeth", 3, "gearbox.planet_teeth"),
        ("gearbox.fixed", "moon", "gearbox.fixed"),
        ("gearbox.input", "ring", "gearbox.input"),  # input == fixed
        ("gearbox.ring_teeth", 80, "gearbox.ring_teeth"),  # not coaxial
        ("gearbox.planet_angles_deg", [0, 120], "gearbox.planet_angles_deg"),
        ("gearbox.planet_angles_deg", [0, 100, 240], "gearbox.planet_angles_deg.1"),
        ("tacho.shaft", "moon", "tacho.shaft"),
        ("tacho.pulses_per_rev", 0, "tacho.pulses_per_rev"),
        ("sensors", [], "sensors"),
    ],
)
def test_bad_config_names_the_key(dotted: str, value: Any, key: str) -> None:
    doc = _set(_minimal(), dotted, value)
    with pytest.raises(ConfigError) as info:
        config_from_dict(doc)
    assert info.value.key == key, str(info.value)
    assert str(info.value).startswith(key)


def test_overlapping_planets_rejected() -> None:
    # 9 planets of 24 teeth around a 16-tooth sun cannot fit: (16+24)·sin(20°) = 13.7 < 26
    doc = _minimal()
    doc["gearbox"].update(sun_teeth=15, planet_teeth=24, ring_teeth=63, planets=6)
    with pytest.raises(ConfigError) as info:
        config_from_dict(doc)
    assert info.value.key == "gearbox.planets"
    assert "overlap" in str(info.value)


def test_unequal_assemblable_angles_accepted() -> None:
    doc = _minimal()
    # (16 + 65)·Δα/360 integer: Δα = 360·k/81; 0°, 133.33° (k = 30), 226.67° (k = 51)
    doc["gearbox"]["planet_angles_deg"] = [0.0, 360 * 30 / 81, 360 * 51 / 81]
    cfg = config_from_dict(doc)
    assert cfg.gearbox.planet_angles_deg[1] == pytest.approx(133.333, abs=1e-3)


def test_load_config_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[gearbox\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)


def test_lpm_schema_of_the_models_issue_is_accepted() -> None:
    lpm_text = """
[lpm]
dof = "planar"
[lpm.mesh]
sun_planet_stiffness_n_per_m = 5e8
ring_planet_stiffness_n_per_m = 5e8
sun_pressure_angle_deg = 24.6
ring_pressure_angle_deg = 24.6
"""
    body = """
mass_kg = 0.4
inertia_kgm2 = 5.84e-4
radius_m = 0.0387
bearing_stiffness_n_per_m = 1e8
torsional_stiffness_nm_per_rad = 0.0
"""
    text = lpm_text + "".join(f"[lpm.{b}]{body}" for b in ("sun", "ring", "carrier", "planet"))
    doc = _minimal() | tomllib.loads(text)
    cfg = config_from_dict(doc)
    assert cfg.lpm.sun.radius_m == 0.0387
    doc["lpm"]["sun"]["colour"] = 1
    with pytest.raises(ConfigError) as info:
        config_from_dict(doc)
    assert info.value.key == "lpm.sun.colour"


def test_config_hash_is_stable(bench_config: Any) -> None:
    again = load_config(CONFIGS / "cantabria_b2b.toml")
    assert again.config_hash() == bench_config.config_hash()
    assert len(bench_config.config_hash()) == 64
