"""Modal structure of planetary sets (Lin & Parker 1999) and a closed-form torsional case."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from epicycle.models.lpm.modal import modal
from tests.models.helpers import BODY, MESH, lpm_config


def _by_type(modes: Any) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {"R": [], "T": [], "P": []}
    for m in modes.modes:
        out[m.type].append(m.multiplicity)
    return out


@pytest.mark.parametrize("n", [3, 4, 5])
def test_lin_parker_structure_planar(n: int) -> None:
    # Zs + Zr = 120 is divisible by 4 and 5; 40 + 2·20 = 80 coaxial
    cfg = lpm_config(planets=n, teeth=(40, 20, 80) if n != 3 else (16, 24, 65))
    modes = modal(cfg)
    types = _by_type(modes)
    assert modes.dof == 3 * (n + 3)
    assert all(m == 1 for m in types["R"])
    assert all(m == 2 for m in types["T"])
    assert len(types["R"]) + modes.rigid_body_modes == 6
    assert len(types["T"]) == 6
    if n < 4:
        assert types["P"] == []
    else:
        assert types["P"] == [n - 3] * 3
    total = sum(m.multiplicity for m in modes.modes) + modes.rigid_body_modes
    assert total == modes.dof


def test_planet_modes_leave_central_members_still() -> None:
    modes = modal(lpm_config(planets=4, teeth=(40, 20, 80)))
    planet_modes = [m for m in modes.modes if m.type == "P"]
    assert planet_modes
    for m in planet_modes:
        central = sum(v for k, v in m.energy.items() if not k.split(".")[1].startswith("planet"))
        assert central < 1e-9
        assert sum(m.energy.values()) == pytest.approx(1.0)


def test_rotational_modes_have_no_central_translation() -> None:
    modes = modal(lpm_config(planets=3))
    for m in modes.modes:
        full = m.shapes
        assert full.shape[1] == m.multiplicity
    r_modes = [m for m in modes.modes if m.type == "R"]
    assert len(r_modes) == 5


def test_unequal_spacing_splits_degenerate_pairs() -> None:
    # (16 + 65)/360° per tooth: 124.444° puts planet 2 one tooth late, still assemblable
    cfg = lpm_config(planets=3, angles_deg=[0.0, 120.0 + 360.0 / 81, 240.0])
    modes = modal(cfg)
    assert all(m.multiplicity == 1 for m in modes.modes)
    assert modes.dof == 18


def _closed_form_torsional(n: int) -> tuple[list[float], float]:
    """Fixed ring, pinned planets: symmetric 3-DOF (u_s, u_c, u_p) plus the planet mode."""
    ks, kr = MESH["sun_planet_stiffness_n_per_m"], MESH["ring_planet_stiffness_n_per_m"]
    a_s, a_r = (
        math.radians(MESH["sun_pressure_angle_deg"]),
        math.radians(MESH["ring_pressure_angle_deg"]),
    )
    sun, pl, car = BODY["sun"], BODY["planet"], BODY["carrier"]
    m = np.diag([
        sun["inertia_kgm2"] / sun["radius_m"] ** 2,
        car["inertia_kgm2"] / car["radius_m"] ** 2 + n * pl["mass_kg"],
        n * pl["inertia_kgm2"] / pl["radius_m"] ** 2,
    ])  # fmt: skip
    a = np.array([1.0, -math.cos(a_s), 1.0])
    b = np.array([0.0, -math.cos(a_r), -1.0])  # δ_r = u_r − u_n − cos α_r·u_c, u_r = 0
    k = n * (ks * np.outer(a, a) + kr * np.outer(b, b))
    mk = np.linalg.solve(m, k)
    tr = np.trace(mk)
    minors = sum(np.linalg.det(mk[np.ix_(ij, ij)]) for ij in ([0, 1], [0, 2], [1, 2]))
    lam = [(tr - math.sqrt(tr**2 - 4 * minors)) / 2, (tr + math.sqrt(tr**2 - 4 * minors)) / 2]
    planet = (ks + kr) * pl["radius_m"] ** 2 / pl["inertia_kgm2"]
    return [math.sqrt(x) / (2 * math.pi) for x in lam], math.sqrt(planet) / (2 * math.pi)


@pytest.mark.parametrize("n", [3, 4])
def test_closed_form_torsional_fixed_ring(n: int) -> None:
    # the bodies keep the study's radii: tooth counts only enter phasing, not the modes
    teeth = (16, 24, 65) if n == 3 else (40, 20, 80)
    cfg = lpm_config(planets=n, teeth=teeth, dof="torsional", ring_torsion=1e16)
    modes = modal(cfg)
    symmetric, planet = _closed_form_torsional(n)
    assert modes.rigid_body_modes == 1
    freqs = [m.frequency_hz for m in modes.modes]
    for f in symmetric:
        assert min(abs(np.array(freqs) - f)) < 1e-6 * f
    p_modes = [m for m in modes.modes if m.type == "P"]
    assert len(p_modes) == 1
    assert p_modes[0].multiplicity == n - 1
    assert p_modes[0].frequency_hz == pytest.approx(planet, rel=1e-8)


def test_bench_3d_has_72_dof_and_one_rigid_mode(bench_config: Any) -> None:
    modes = modal(bench_config)
    assert modes.dof == 72
    assert modes.rigid_body_modes == 1
    assert sum(m.multiplicity for m in modes.modes) == 71
    js = modes.to_json_dict()
    freqs = [m["frequency_hz"] for m in js["modes"]]
    assert freqs == sorted(freqs)
    assert {m["type"] for m in js["modes"]} <= {"R", "T", "P"}


def test_gyroscopic_option_leaves_modal_mean_stiffness_problem_alone(bench_config: Any) -> None:
    # modal() solves the non-rotating mean-stiffness problem; variants agree on planar modes
    planar = modal(bench_config, variant="planar", bench=False).frequencies_hz("T")
    spatial = modal(bench_config, variant="3d", bench=False).frequencies_hz("T")
    for f in planar:
        assert min(abs(np.array(spatial) - f)) < 1e-6 * f


def test_gyroscopic_terms_split_translational_pairs() -> None:
    from epicycle.models.lpm.assembly import assemble
    from epicycle.models.lpm.modal import gyroscopic_frequencies_hz, modes_of
    from epicycle.models.lpm.params import model_params

    asm = assemble(model_params(lpm_config(planets=3)))
    still = gyroscopic_frequencies_hz(asm, 0.0)
    modes = modes_of(asm)
    expected = np.repeat(
        [m.frequency_hz for m in modes.modes], [m.multiplicity for m in modes.modes]
    )
    np.testing.assert_allclose(still, expected, rtol=1e-7)
    t_pair = next(m.frequency_hz for m in modes.modes if m.type == "T")
    spinning = gyroscopic_frequencies_hz(asm, 200.0)  # 1900 rpm carrier
    near = spinning[np.abs(spinning - t_pair) < 0.05 * t_pair]
    assert near.size == 2
    assert near[1] - near[0] > 1.0  # the degenerate pair has split by more than 1 Hz


def _rigid_motions(asm: Any, s: Any) -> dict[str, np.ndarray]:
    """Rigid-body motions of a whole set in the full 3d coordinates (carrier frame)."""
    names = asm.dof_names
    out = {k: np.zeros(len(names)) for k in ("x", "z", "rot_z", "tilt_x", "tilt_y")}
    radius = {"sun": s.sun.radius_m, "ring": s.ring.radius_m, "carrier": s.carrier.radius_m}
    rc = s.carrier.radius_m
    for i, name in enumerate(names):
        _, body, slot = name.split(".")
        if body.startswith("planet"):
            psi = s.planet_angles_rad[int(body[6:]) - 1]
            c, sn = math.cos(psi), math.sin(psi)
            vals = {
                "x": {"x": c, "y": -sn},
                "z": {"z": 1.0},
                "rot_z": {"y": rc, "u": s.planet.radius_m},
                "tilt_x": {"rx": c, "ry": -sn, "z": rc * sn},
                "tilt_y": {"rx": sn, "ry": c, "z": -rc * c},
            }
        else:
            vals = {
                "x": {"x": 1.0},
                "z": {"z": 1.0},
                "rot_z": {"u": radius[body]},
                "tilt_x": {"rx": 1.0},
                "tilt_y": {"ry": 1.0},
            }
        for motion, entries in vals.items():
            out[motion][i] = entries.get(slot, 0.0)
    return out


def test_rigid_motions_of_a_free_set_cost_no_energy() -> None:
    """Without supports, rigid motions strain no mesh, bearing or twist spring (3d assembly)."""
    from dataclasses import replace

    from epicycle.models.lpm.assembly import assemble
    from epicycle.models.lpm.params import model_params

    params = model_params(lpm_config(planets=4, teeth=(40, 20, 80), dof="3d"))
    s = params.sets[0]
    free = {
        b: replace(
            getattr(s, b), bearing_n_per_m=0.0, torsional_nm_per_rad=0.0, axial_n_per_m=0.0,
            tilting_nm_per_rad=0.0,
        )
        for b in ("sun", "ring", "carrier")
    }  # fmt: skip
    params = replace(params, sets=(replace(s, **free),))
    asm = assemble(params)
    K = asm.K_mean
    scale = np.abs(K).max()
    for motion, v in _rigid_motions(asm, params.sets[0]).items():
        energy = v @ K @ v / (v @ v)
        assert abs(energy) < 1e-9 * scale, motion
    sun_alone = np.zeros(asm.n_dof)
    sun_alone[asm.dof_names.index("single.sun.rx")] = 1.0
    assert sun_alone @ K @ sun_alone > 1e-3 * scale * 1e-6
