"""The torsional model's structure: inertias, shaft and ground springs, meshes (docs/spec.md §3).

Degrees of freedom: rotations (rad) of carrier, ring, sun and the N planets of each set — 3 + N
for one set, 12 for the bench (reaction set, then test set). The suns share the sun shaft and
the carriers the hollow carrier shaft (torsional springs); rings are restrained to ground (test
ring by the load arm, reaction ring bolted); the motor drives the reaction sun through an
elastic coupling. Carrier inertia includes the planets' orbital inertia N·m_p·r_c² (Lin &
Parker 1999, J. Vib. Acoust. 121, torsional model). Mesh deflections along the lines of action
δ_sp = r_bs(θ_s − θ_c) + r_bp(θ_p − θ_c), δ_rp = r_br(θ_r − θ_c) − r_bp(θ_p − θ_c); the linear
parts (mean stiffness, damping, natural frequencies) of :mod:`epicycle.models.nonlinear.model`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from epicycle.config import GearboxConfig, LpmBody, LpmSection
from epicycle.errors import ModelError
from epicycle.kinematics import GearTrain
from epicycle.models.tooth.geometry import PlanetaryGeometry, geometry_from_config
from epicycle.models.tooth.tooth_stiffness import Material, ToothMeshStiffness

FloatArray = NDArray[np.float64]

#: Backlash along the line of action (m) when none is given (≈ 0.025·m for m = 4.23 mm).
DEFAULT_BACKLASH_M = 1e-4
#: Ground spring standing in for a rigidly held member (N·m/rad).
RIGID_NM_PER_RAD = 1e10
#: Motor coupling stiffness when no bench sun shaft gives one (N·m/rad).
DEFAULT_COUPLING_NM_PER_RAD = 5e4


# --------------------------------------------------------------------------- model


@dataclass(frozen=True)
class MeshSpec:
    """One mesh of the torsional model: δ = Σ coef·θ[dofs] (m along the line of action)."""

    name: str
    kind: Literal["sun_planet", "ring_planet"]
    set_name: str
    planet: int
    planet_angle_rad: float
    dofs: tuple[int, int, int]
    coef: tuple[float, float, float]


@dataclass(frozen=True)
class TorsionalModel:
    """Inertias, constant springs, meshes and nominal kinematics of the torsional model."""

    dof_names: tuple[str, ...]
    inertia_kgm2: FloatArray
    stiffness: FloatArray
    meshes: tuple[MeshSpec, ...]
    rigid: FloatArray
    input_dof: int
    load_dof: int
    coupling_nm_per_rad: float
    shaft_dofs: tuple[int, int] | None
    geometry: PlanetaryGeometry
    sun_stiffness: ToothMeshStiffness
    ring_stiffness: ToothMeshStiffness
    train: GearTrain
    ring_mass_kg: float
    ring_radius_m: float
    notes: tuple[str, ...] = field(default=())

    def dof(self, name: str) -> int:
        """Index of DOF ``name`` (e.g. ``"test.ring"``)."""
        return self.dof_names.index(name)

    def mesh_matrix(self) -> FloatArray:
        """G (meshes × DOFs): mesh deflections δ = G·θ."""
        g = np.zeros((len(self.meshes), self.inertia_kgm2.size))
        for i, m in enumerate(self.meshes):
            for d, c in zip(m.dofs, m.coef, strict=True):
                g[i, d] += c
        return g


def _body(lpm: LpmSection, name: str, set_name: str) -> LpmBody:
    base: LpmBody = getattr(lpm, name)
    if lpm.bench is None:
        return base
    override = getattr(getattr(lpm.bench, set_name), name)
    if override is None:
        return base
    return base.model_copy(update=override.model_dump(exclude_none=True))


def _set_angles(cfg: GearboxConfig, set_name: str) -> list[float]:
    gb, lpm = cfg.gearbox, cfg.lpm
    if gb is None or lpm is None:
        raise ModelError("lpm: the torsional model needs [gearbox] and [lpm] sections")
    given = gb.planet_angles_deg
    if lpm.bench is not None and set_name == "reaction":
        given = lpm.bench.reaction.planet_angles_deg or given
    if given is None:
        return [2 * math.pi * k / gb.planets for k in range(gb.planets)]
    return [math.radians(a) for a in given]


def _mesh_specs(
    geo: PlanetaryGeometry, set_name: str, base: int, angles: list[float]
) -> list[MeshSpec]:
    rbs = geo.sun_planet.driver.base_radius_m
    rbp = geo.sun_planet.driven.base_radius_m
    rbr = geo.ring_planet.driven.base_radius_m
    carrier, ring, sun = base, base + 1, base + 2
    out = []
    for n, angle in enumerate(angles):
        p = base + 3 + n
        out.append(
            MeshSpec(
                f"{set_name}.sun_planet{n + 1}",
                "sun_planet",
                set_name,
                n,
                angle,
                (sun, carrier, p),
                (rbs, -(rbs + rbp), rbp),
            )
        )
        out.append(
            MeshSpec(
                f"{set_name}.ring_planet{n + 1}",
                "ring_planet",
                set_name,
                n,
                angle,
                (ring, carrier, p),
                (rbr, -(rbr - rbp), -rbp),
            )
        )
    return out


def _set_inertias(lpm: LpmSection, set_name: str, n_planets: int) -> list[float]:
    c, r, s, p = (_body(lpm, b, set_name) for b in ("carrier", "ring", "sun", "planet"))
    carrier = c.inertia_kgm2 + n_planets * p.mass_kg * c.radius_m**2
    return [carrier, r.inertia_kgm2, s.inertia_kgm2] + [p.inertia_kgm2] * n_planets


def _ground_stiffness(lpm: LpmSection, set_name: str, member: str) -> float:
    k = _body(lpm, member, set_name).torsional_stiffness_nm_per_rad
    if lpm.bench is not None and set_name == "test" and member == "ring":
        k = lpm.bench.test_ring_torsional_stiffness_nm_per_rad
    return k if k > 0 else RIGID_NM_PER_RAD


def _add_spring(k: FloatArray, i: int, j: int | None, value: float) -> None:
    k[i, i] += value
    if j is not None:
        k[j, j] += value
        k[i, j] -= value
        k[j, i] -= value


def _rigid_vector(
    model_g: FloatArray, grounded: list[int], ties: list[tuple[int, int]], input_dof: int, n: int
) -> FloatArray:
    rows = [*model_g]
    for i in grounded:
        rows.append(np.eye(n)[i])
    for i, j in ties:
        rows.append(np.eye(n)[i] - np.eye(n)[j])
    rows.append(np.eye(n)[input_dof])
    a = np.array(rows)
    b = np.zeros(len(rows))
    b[-1] = 1.0
    r, *_ = np.linalg.lstsq(a, b, rcond=None)
    if np.linalg.norm(a @ r - b) > 1e-8:
        raise ModelError("lpm: the torsional model has no consistent rigid-body motion")
    return np.asarray(r)


def torsional_model(
    cfg: GearboxConfig, *, coupling_nm_per_rad: float | None = None
) -> TorsionalModel:
    """Build the torsional model from ``[lpm]`` and ``[gearbox.geometry]`` (bench if present).

    Raises
    ------
    ModelError
        Without ``[lpm]``/``[gearbox.geometry]``, or for a fixed/input member layout other
        than ring fixed (bench: sun input).
    """
    if cfg.lpm is None or cfg.gearbox is None:
        raise ModelError("lpm: the non-linear model needs [gearbox] and [lpm] sections")
    lpm, gb = cfg.lpm, cfg.gearbox
    if gb.fixed != "ring":
        raise ModelError(
            f"gearbox.fixed: the torsional model supports a fixed ring, got {gb.fixed}"
        )
    geo = geometry_from_config(cfg)
    sets = ("reaction", "test") if lpm.bench is not None else ("test",)
    size = 3 + gb.planets
    names: list[str] = []
    inertia: list[float] = []
    meshes: list[MeshSpec] = []
    for k, set_name in enumerate(sets):
        names += [f"{set_name}.{b}" for b in ("carrier", "ring", "sun")]
        names += [f"{set_name}.planet{n + 1}" for n in range(gb.planets)]
        inertia += _set_inertias(lpm, set_name, gb.planets)
        meshes += _mesh_specs(geo, set_name, k * size, _set_angles(cfg, set_name))
    n = len(names)
    k_mat = np.zeros((n, n))
    for k, set_name in enumerate(sets):
        _add_spring(k_mat, k * size + 1, None, _ground_stiffness(lpm, set_name, "ring"))
    ties: list[tuple[int, int]] = []
    if lpm.bench is not None:
        _add_spring(k_mat, 2, size + 2, lpm.bench.sun_shaft.torsional_stiffness_nm_per_rad)
        _add_spring(k_mat, 0, size, lpm.bench.carrier_shaft.torsional_stiffness_nm_per_rad)
        ties = [(2, size + 2), (0, size)]
    coupling = coupling_nm_per_rad or (
        lpm.bench.sun_shaft.torsional_stiffness_nm_per_rad
        if lpm.bench is not None
        else DEFAULT_COUPLING_NM_PER_RAD
    )
    _add_spring(k_mat, 2, None, coupling)
    material = Material(geo.youngs_modulus_pa, geo.poisson_ratio)
    load_dof = size + 1 if lpm.bench is not None else 0  # test ring (arm) / output carrier
    spec = TorsionalModel(
        tuple(names),
        np.array(inertia),
        k_mat,
        tuple(meshes),
        np.zeros(n),
        2,
        load_dof,
        coupling,
        (2, size + 2) if lpm.bench is not None else None,
        geo,
        ToothMeshStiffness(geo.sun_planet, material),
        ToothMeshStiffness(geo.ring_planet, material),
        GearTrain.from_config(cfg),
        _body(lpm, "ring", sets[-1]).mass_kg,
        _body(lpm, "ring", sets[-1]).radius_m,
        geo.notes,
    )
    grounded = [k * size + 1 for k in range(len(sets))]
    rigid = _rigid_vector(spec.mesh_matrix(), grounded, ties, 2, n)
    return replace(spec, rigid=rigid)


# --------------------------------------------------------------------------- linear parts


def mean_mesh_stiffness(model: TorsionalModel, load_n: float = 3000.0) -> dict[str, float]:
    """Mean secant mesh stiffness (N/m) per mesh kind at mesh force ``load_n``."""
    return {
        "sun_planet": model.sun_stiffness.mean(load_n),
        "ring_planet": model.ring_stiffness.mean(load_n),
    }


def mean_stiffness_matrix(
    model: TorsionalModel, load_n: float = 3000.0, *, means: dict[str, float] | None = None
) -> FloatArray:
    """Constant springs + mean mesh stiffnesses (secant at mesh force ``load_n``), N·m/rad.

    ``means`` gives the per-kind mean stiffnesses when already computed.
    """
    g = model.mesh_matrix()
    means = means or mean_mesh_stiffness(model, load_n)
    k = np.array([means[m.kind] for m in model.meshes])
    return np.asarray(model.stiffness + g.T @ (k[:, None] * g))


def damping_matrix(model: TorsionalModel, lpm: LpmSection, stiffness: FloatArray) -> FloatArray:
    """Rayleigh (both frequencies configured) or graded modal damping, see the module doc."""
    from scipy.linalg import eigh

    mass = np.diag(model.inertia_kgm2)
    w2, phi = eigh(stiffness, mass)
    omega = np.sqrt(np.maximum(w2, 0.0))
    d = lpm.damping
    if d.frequency_low_hz is not None and d.frequency_high_hz is not None:
        w1, w2_ = 2 * math.pi * d.frequency_low_hz, 2 * math.pi * d.frequency_high_hz
        z1, z2 = d.ratio_low, d.ratio_high
        alpha = 2 * w1 * w2_ * (z1 * w2_ - z2 * w1) / (w2_**2 - w1**2)
        beta = 2 * (z2 * w2_ - z1 * w1) / (w2_**2 - w1**2)
        return np.asarray(alpha * mass + beta * stiffness)
    grade = np.log(omega / omega[0]) / np.log(omega[-1] / omega[0])
    zeta = d.ratio_low + (d.ratio_high - d.ratio_low) * grade
    modal = mass @ phi
    return np.asarray(modal @ np.diag(2.0 * zeta * omega) @ modal.T)


def natural_frequencies_hz(model: TorsionalModel, load_n: float = 3000.0) -> FloatArray:
    """Natural frequencies of the mean-stiffness torsional system (Hz), ascending."""
    from scipy.linalg import eigh

    w2 = eigh(mean_stiffness_matrix(model, load_n), np.diag(model.inertia_kgm2), eigvals_only=True)
    return np.asarray(np.sqrt(np.maximum(w2, 0.0)) / (2 * math.pi))
