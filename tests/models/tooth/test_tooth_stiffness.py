"""Potential-energy mesh stiffness: slice integration, periodicity, ISO 6336-1 range, Hertz."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.models.tooth.geometry import geometry_from_config
from epicycle.models.tooth.hertz import (
    hertz_deflection_m,
    hertz_force_n,
    hertz_stiffness_n_per_m,
    mesh_force_n,
    palmgren_coefficient,
    share_load,
)
from epicycle.models.tooth.tooth_stiffness import (
    Material,
    ToothMeshStiffness,
    beam_compliances,
    pair_terms,
    tooth_profile,
)


@pytest.fixture(scope="module")
def geo(bench_config):
    return geometry_from_config(bench_config)


@pytest.fixture(scope="module")
def sun_mesh(geo):
    return ToothMeshStiffness(geo.sun_planet)


def _reference_beam(gear, radius, material, n=20001):
    """Direct trapezoid integration of the Yang–Lin/Tian energy integrals along the tooth."""
    lo, hi = sorted((gear.root_radius_m, gear.tip_radius_m))
    r = np.linspace(lo, hi, n)
    x = r * np.cos(gear.half_angle_rad(r))
    x_root = gear.root_radius_m * math.cos(float(gear.half_angle_rad(gear.root_radius_m)))
    xi = np.abs(x - x_root)
    h = r * np.sin(gear.half_angle_rad(r))
    alpha = float(gear.load_angle_rad(radius))
    xp = abs(radius * math.cos(float(gear.half_angle_rad(radius))) - x_root)
    hp = radius * math.sin(float(gear.half_angle_rad(radius)))
    grid = np.linspace(0.0, xp, n)
    t = 2 * np.interp(grid, *zip(*sorted(zip(xi, h, strict=True)), strict=True))
    w = gear.face_width_m
    inertia, area = w * t**3 / 12, w * t
    d = xp - grid
    bend = (d * math.cos(alpha) - hp * math.sin(alpha)) ** 2 / (
        material.youngs_modulus_pa * inertia
    )
    shear = 1.2 * math.cos(alpha) ** 2 / (material.shear_modulus_pa * area)
    comp = math.sin(alpha) ** 2 / (material.plane_strain_modulus_pa * area)
    return {
        k: float(np.trapezoid(v, grid))
        for k, v in (("bending", bend), ("shear", shear), ("compression", comp))
    }


@pytest.mark.parametrize("which", ["sun", "planet", "ring"])
def test_slice_integration_matches_direct_integration(geo, which) -> None:
    gear = {
        "sun": geo.sun_planet.driver,
        "planet": geo.sun_planet.driven,
        "ring": geo.ring_planet.driven,
    }[which]
    material = Material()
    profile = tooth_profile(gear, 400)
    lo, hi = sorted((gear.root_radius_m, gear.tip_radius_m))
    for radius in np.linspace(lo + 0.3 * (hi - lo), hi - 0.05 * (hi - lo), 3):
        fast = beam_compliances(
            profile, np.array([radius]), material, np.array([gear.face_width_m])
        )
        ref = _reference_beam(gear, radius, material)
        for name, value in ref.items():
            assert float(fast[name][0]) == pytest.approx(value, rel=0.02), name


def test_mesh_stiffness_is_periodic_in_the_base_pitch(sun_mesh) -> None:
    """A slow loop over individual teeth (no modulo) against the vectorised curve."""
    mesh = sun_mesh.mesh
    u = np.linspace(-2.0, 2.0, 41)
    slow = np.zeros_like(u)
    for i, ui in enumerate(u):
        for tooth in range(-10, 10):
            s = (ui - tooth) * mesh.base_pitch_m
            if 0.0 <= s <= mesh.contact_length_m:
                terms = pair_terms(mesh, np.array([s]), sun_mesh.material, sun_mesh.profiles)
                slow[i] += 1.0 / float(terms.tooth_compliance[0])
    fast = sun_mesh.tooth_stiffness(u)
    np.testing.assert_allclose(fast, slow, rtol=2e-3)
    np.testing.assert_allclose(slow[:10], slow[10:20], rtol=1e-9)  # period 1 cycle
    assert np.all(sun_mesh.pairs_in_contact(u) >= 1)


def _iso_single_stiffness(z1, z2, x1, x2, alpha_deg):
    """ISO 6336-1:2019 method B, c′ = c′_th·C_M·C_R·C_B in N/(mm·µm) (solid spur gears)."""
    q = (
        0.04723
        + 0.15551 / z1
        + 0.25791 / z2
        - 0.00635 * x1
        - 0.11654 * x1 / z1
        - 0.00193 * x2
        - 0.24188 * x2 / z2
        + 0.00529 * x1**2
        + 0.00182 * x2**2
    )
    cb = (1 + 0.5 * (1.2 - 1.25)) * (1 - 0.02 * (20.0 - alpha_deg))
    return 0.8 * cb / q


def test_stiffness_lies_in_the_iso_6336_range(sun_mesh) -> None:
    """Accepted: 0.6–1.4 × ISO. PE models with a Palmgren contact and the Sainsot foundation
    scatter by ±30–40 % around ISO 6336-1's empirical values (C_M = 0.8 calibration)."""
    mesh = sun_mesh.mesh
    load = 100.0 * mesh.driver.face_width_m * 1e3  # ISO's reference 100 N/mm
    iso_c = _iso_single_stiffness(
        16,
        24,
        mesh.driver.profile_shift,
        mesh.driven.profile_shift,
        math.degrees(mesh.driver.generating_pressure_angle_rad),
    )
    iso_gamma = iso_c * (0.75 * mesh.contact_ratio + 0.25)
    per_width = 1.0 / (mesh.driver.face_width_m * 1e3 * 1e6)  # N/m → N/(mm·µm)
    c = sun_mesh.terms.tooth_compliance
    coeff = palmgren_coefficient(np.full((c.size, 1), mesh.driver.face_width_m))
    delta, _ = share_load(np.full(c.size, load), c[:, None], coeff)
    single = float(np.max(load / delta)) * per_width
    mean = sun_mesh.mean(load) * per_width
    assert 0.6 < single / iso_c < 1.4
    assert 0.6 < mean / iso_gamma < 1.4
    # the study's mean sun–planet stiffness (3.5e8 N/m) is of the same order
    assert 0.5 < sun_mesh.mean(3000.0) / 3.5e8 < 2.0


def test_terms_combine_in_series(sun_mesh) -> None:
    u = np.array([0.5])  # single-pair contact
    assert int(sun_mesh.pairs_in_contact(u)[0]) == 1
    terms = sun_mesh.term_stiffness(u)
    series = 1.0 / sum(1.0 / v for v in terms.values())
    assert float(sun_mesh.tooth_stiffness(u)[0]) == pytest.approx(float(series[0]), rel=1e-12)
    assert float(sun_mesh(u, 3000.0)[0]) < float(series[0])  # the contact adds compliance


def test_palmgren_contact() -> None:
    # δ = 4.05e-5·1000^0.925/10^0.85 mm for F = 1000 N on l = 10 mm
    expected = 4.05e-5 * 1000**0.925 / 10**0.85 * 1e-3
    assert float(hertz_deflection_m(1000.0, 0.01)) == pytest.approx(expected, rel=1e-12)
    assert float(hertz_force_n(expected, 0.01)) == pytest.approx(1000.0, rel=1e-10)
    loads = np.array([100.0, 500.0, 2000.0, 8000.0])
    for tangent in (True, False):
        k = hertz_stiffness_n_per_m(loads, 0.035, tangent=tangent)
        assert np.all(np.diff(k) > 0)
    # doubling the contact length stiffens the contact by 2^0.85
    ratio = hertz_deflection_m(1000.0, 0.01) / hertz_deflection_m(1000.0, 0.02)
    assert float(ratio) == pytest.approx(2**0.85, rel=1e-12)


def test_mesh_stiffness_rises_with_load(sun_mesh) -> None:
    means = [sun_mesh.mean(f, n=90) for f in (200.0, 1000.0, 5000.0)]
    assert means[0] < means[1] < means[2]
    flat = ToothMeshStiffness(sun_mesh.mesh, hertz=False)
    assert flat.mean(200.0, n=90) == pytest.approx(flat.mean(5000.0, n=90), rel=1e-12)


def test_load_sharing_is_compatible() -> None:
    rng = np.random.default_rng(3)
    c = rng.uniform(1e-9, 3e-9, size=(5, 2))
    coeff = palmgren_coefficient(np.full((5, 2), 0.035))
    delta, forces = share_load(np.full(5, 3000.0), c, coeff)
    np.testing.assert_allclose(forces.sum(axis=1), 3000.0, rtol=1e-10)
    back = c * forces + coeff * forces**0.925
    np.testing.assert_allclose(back, delta[:, None] * np.ones((1, 2)), rtol=1e-10)
    _, f_lin = share_load(np.full(5, 3000.0), c, np.zeros_like(c))
    np.testing.assert_allclose(f_lin[:, 0] / f_lin[:, 1], c[:, 1] / c[:, 0], rtol=1e-10)


def test_mesh_force_law_with_backlash() -> None:
    k, length, b = 5e8, 0.035, 1e-4
    f, slope = mesh_force_n(5e-6, k, length, b)
    assert f / k + float(hertz_deflection_m(f, length)) == pytest.approx(5e-6, rel=1e-10)
    assert 0 < slope < k
    assert mesh_force_n(-5e-5, k, length, b) == (0.0, 0.0)  # inside the backlash
    back, _ = mesh_force_n(-b - 5e-6, k, length, b)
    assert back == pytest.approx(-f, rel=1e-10)


def test_step_average_is_the_mean_over_the_step(sun_mesh) -> None:
    lo = np.array([0.1, 0.7, 2.95, -0.3])
    hi = lo + np.array([0.05, 0.4, 1.3, 0.0])
    avg = sun_mesh.step_average(lo, hi, 3000.0)
    for a, b, value in zip(lo, hi, avg, strict=True):
        if b == a:
            assert value == pytest.approx(float(sun_mesh(np.array([a]), 3000.0)[0]), rel=1e-12)
            continue
        grid = np.linspace(a, b, 20001)
        assert value == pytest.approx(float(np.mean(sun_mesh(grid, 3000.0))), rel=2e-4)
    assert sun_mesh.contact_ratio(3000.0) == sun_mesh.mesh.contact_ratio


def test_mesh_stiffnesses_from_config(bench_config, minimal_config) -> None:
    from epicycle.errors import ModelError
    from epicycle.models.tooth.tooth_stiffness import mesh_stiffnesses

    sun, ring = mesh_stiffnesses(bench_config)
    u = np.linspace(0.0, 2.0, 9).reshape(3, 3)
    assert sun(u, 3000.0).shape == (3, 3)  # the MeshStiffness protocol keeps the shape
    assert ring.mesh.internal
    assert not sun.mesh.internal
    with pytest.raises(ModelError, match=r"gearbox\.geometry"):
        mesh_stiffnesses(minimal_config)
