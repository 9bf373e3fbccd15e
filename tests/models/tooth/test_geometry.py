"""Involute geometry of the sun–planet and ring–planet meshes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.config import GearGeometry
from epicycle.errors import ModelError
from epicycle.models.tooth.geometry import (
    Gear,
    build_mesh,
    geometry_from_config,
    inverse_involute,
    involute,
    planetary_geometry,
)


def test_inverse_involute_round_trip() -> None:
    for alpha in (0.1, 0.35, 0.5, 0.9):
        assert inverse_involute(float(involute(alpha))) == pytest.approx(alpha, abs=1e-12)
    with pytest.raises(ModelError):
        inverse_involute(0.0)


def test_textbook_contact_ratio_of_a_standard_pair() -> None:
    # z = 20/20, m = 2 mm, α = 20°, standard tips: ε = 1.557 (e.g. Niemann–Winter tables)
    m, alpha = 0.002, math.radians(20.0)
    rb = 0.02 * math.cos(alpha)
    gear = Gear(20, m, rb, 0.022, 0.0175, 0.0, 0.01, False, 0.008)
    mesh = build_mesh(gear, gear, 0.04)
    assert mesh.operating_pressure_angle_rad == pytest.approx(alpha, abs=1e-12)
    assert mesh.contact_ratio == pytest.approx(1.557, abs=1e-3)


def test_tooth_and_space_thickness_at_the_reference_circle() -> None:
    m, alpha, x = 0.003, math.radians(20.0), 0.3
    external = Gear(30, m, 0.045 * math.cos(alpha), 0.0495, 0.0405, x, 0.02, False, 0.02)
    s = 2 * 0.045 * float(external.half_angle_rad(0.045))
    assert s == pytest.approx(m * (math.pi / 2 + 2 * x * math.tan(alpha)), rel=1e-12)
    ring = Gear(80, m, 0.12 * math.cos(alpha), 0.117, 0.1238, x, 0.02, True, 0.14)
    space = 2 * 0.12 * (math.pi / 80 - float(ring.half_angle_rad(0.12)))
    assert space == pytest.approx(m * (math.pi / 2 + 2 * x * math.tan(alpha)), rel=1e-12)


def test_study_geometry(bench_config) -> None:
    geo = geometry_from_config(bench_config)
    sp, rp = geo.sun_planet, geo.ring_planet
    # the configured operating pressure angles follow from base circles and a = 86.4 mm
    assert math.degrees(sp.operating_pressure_angle_rad) == pytest.approx(27.338, abs=2e-3)
    assert math.degrees(rp.operating_pressure_angle_rad) == pytest.approx(24.453, abs=2e-3)
    assert sp.base_pitch_m == pytest.approx(rp.driven.base_pitch_m, rel=1e-3)
    assert 1.0 < sp.contact_ratio < 2.0
    assert 1.0 < rp.contact_ratio < 2.0
    assert rp.contact_ratio > sp.contact_ratio  # internal meshes have longer paths
    assert any("tip diameters rejected" in n for n in geo.notes)


def test_derived_profile_shifts_reproduce_the_centre_distance(bench_config) -> None:
    geo = geometry_from_config(bench_config)
    sun, planet = geo.sun_planet.driver, geo.sun_planet.driven
    ring = geo.ring_planet.driven
    a0 = sun.generating_pressure_angle_rad
    for z1, z2, shift, internal in (
        (16, 24, sun.profile_shift + planet.profile_shift, False),
        (24, 65, ring.profile_shift - planet.profile_shift, True),
    ):
        teeth = z2 - z1 if internal else z1 + z2
        aw = inverse_involute(float(involute(a0)) + 2 * math.tan(a0) * shift / teeth)
        rb = (
            (ring.base_radius_m - planet.base_radius_m)
            if internal
            else (sun.base_radius_m + planet.base_radius_m)
        )
        assert rb / math.cos(aw) == pytest.approx(0.0864, rel=1e-9)


def test_configured_tips_are_kept_when_they_mesh() -> None:
    geo = GearGeometry(
        module_m=0.002,
        pressure_angle_deg=20.0,
        face_width_m=0.02,
        sun_tip_diameter_m=0.044,
        planet_tip_diameter_m=0.064,
        ring_tip_diameter_m=0.156,
    )
    out = planetary_geometry(geo, (20, 30, 80))
    assert out.sun_planet.driver.tip_radius_m == pytest.approx(0.022)
    assert out.ring_planet.driven.tip_radius_m == pytest.approx(0.078)
    assert out.notes == ()
    with pytest.raises(ModelError):
        build_mesh(out.sun_planet.driver, out.sun_planet.driven, 0.01)


def test_path_positions_map_to_radii_between_root_and_tip(bench_config) -> None:
    geo = geometry_from_config(bench_config)
    for mesh in (geo.sun_planet, geo.ring_planet):
        s = np.linspace(0.0, mesh.contact_length_m, 50)
        r1, r2 = mesh.contact_radii_m(s)
        assert np.all(np.diff(r1) > 0)  # the driver's contact climbs from root to tip
        assert r1.max() <= mesh.driver.tip_radius_m * (1 + 1e-12)
        assert r2.min() >= min(mesh.driven.tip_radius_m, mesh.driven.root_radius_m) - 1e-12
