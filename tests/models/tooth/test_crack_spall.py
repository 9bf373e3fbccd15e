"""Defects with physical sizes: where the stiffness drops and how it grows with size."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.errors import ConfigError
from epicycle.models.tooth.crack_spall import (
    PRESETS,
    RootCrack,
    Spall,
    ToothBreakage,
    damaged_role,
    drop_profile,
    parse_defect,
    stiffness_drop,
)
from epicycle.models.tooth.geometry import geometry_from_config
from epicycle.models.tooth.tooth_stiffness import ToothMeshStiffness

LOAD_N = 3000.0


@pytest.fixture(scope="module")
def meshes(bench_config):
    geo = geometry_from_config(bench_config)
    return ToothMeshStiffness(geo.sun_planet), ToothMeshStiffness(geo.ring_planet)


def _mean_drop(defect, stiffness, role):
    _, drop = drop_profile(defect, stiffness, LOAD_N, role=role, n=120)
    return float(drop.mean())


@pytest.mark.parametrize(
    ("defect", "mesh", "role"),
    [
        (PRESETS["study-crack"], 0, "driver"),
        (PRESETS["study-spall"], 0, "driven"),
        (PRESETS["study-spall"], 1, "driver"),
        (Spall(0.035, 0.002, 0.002, gear="ring"), 1, "driven"),
        (ToothBreakage(0.5), 0, "driver"),
    ],
)
def test_drop_only_while_the_damaged_tooth_is_in_contact(meshes, defect, mesh, role) -> None:
    stiffness = meshes[mesh]
    eps = stiffness.mesh.contact_ratio
    outside = np.concatenate([np.linspace(-3.0, -0.01, 30), np.linspace(eps + 0.01, 5.0, 30)])
    np.testing.assert_array_equal(stiffness_drop(defect, stiffness, outside, LOAD_N, role=role), 0)
    inside = np.linspace(0.02, eps - 0.02, 60)
    drop = stiffness_drop(defect, stiffness, inside, LOAD_N, role=role)
    assert drop.max() > 0.01
    assert np.all((drop >= 0) & (drop <= 1))


def test_crack_drop_grows_with_length(meshes) -> None:
    drops = [
        _mean_drop(RootCrack(q * 1e-3, 70.0), meshes[0], "driver")
        for q in (0.0, 0.5, 1.5, 3.0, 4.5, 5.7, 7.0)
    ]
    assert drops[0] == 0.0
    assert np.all(np.diff(drops) > 0)


def test_crack_drop_grows_with_depth_into_the_tooth(meshes) -> None:
    # a steeper crack (larger angle to the centreline) cuts deeper into the section
    drops = [_mean_drop(RootCrack(0.004, a), meshes[0], "driver") for a in (10, 30, 50, 70)]
    assert np.all(np.diff(drops) > 0)


@pytest.mark.parametrize("field", ["width_m", "length_m", "depth_m"])
def test_spall_drop_grows_with_each_size(meshes, field) -> None:
    base = {"width_m": 0.01, "length_m": 0.002, "depth_m": 0.0005}
    drops = []
    for factor in (0.0, 0.5, 1.0, 2.0):
        sizes = dict(base, **{field: base[field] * factor})
        drops.append(_mean_drop(Spall(**sizes, gear="planet"), meshes[0], "driven"))
    assert np.all(np.diff(drops) > 0), drops


def test_full_width_spall_unloads_the_tooth_in_single_contact(meshes) -> None:
    stiffness = meshes[0]
    u, drop = drop_profile(PRESETS["study-spall"], stiffness, LOAD_N, role="driven", n=400)
    single = stiffness.pairs_in_contact(u) == 1
    assert np.any(drop[single] == 1.0)  # contact lost: no other pair carries the load


def test_breakage_drop_grows_with_fraction_and_a_missing_tooth_carries_nothing(meshes) -> None:
    stiffness = meshes[0]
    drops = [_mean_drop(ToothBreakage(f), stiffness, "driver") for f in (0.0, 0.25, 0.5, 1.0)]
    assert drops[0] == 0.0
    assert np.all(np.diff(drops) > 0)
    u, drop = drop_profile(ToothBreakage(1.0), stiffness, LOAD_N, role="driver", n=200)
    single = stiffness.pairs_in_contact(u) == 1
    np.testing.assert_allclose(drop[single], 1.0)


def test_roles() -> None:
    assert damaged_role(PRESETS["study-crack"], "sun_planet") == "driver"
    assert damaged_role(PRESETS["study-crack"], "ring_planet") is None
    assert damaged_role(PRESETS["study-spall"], "sun_planet") == "driven"
    assert damaged_role(PRESETS["study-spall"], "ring_planet") == "driver"


def test_parse_defect() -> None:
    assert parse_defect("study-crack") == RootCrack(0.0057, 70.0, "sun")
    assert parse_defect("crack:length_mm=5.7,angle_deg=70") == RootCrack(0.0057, 70.0)
    spall = parse_defect("spall:width_mm=35,length_mm=2,depth_mm=2,gear=ring")
    assert spall == Spall(0.035, 0.002, 0.002, gear="ring")
    assert parse_defect(" breakage:fraction=0.5 ") == ToothBreakage(0.5)
    for bad in (
        "dent:size=1",
        "crack:length_mm=5",
        "crack:length_mm=a,angle_deg=1",
        "breakage:fraction=1.5",
        "spall:width_mm=1,length_mm=1,depth_mm=1,gear=hub",
        "crack:length_mm=5,angle_deg=70,colour=red",
        "crack:length_mm",
    ):
        with pytest.raises(ConfigError, match="--defect"):
            parse_defect(bad)
