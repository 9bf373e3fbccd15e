"""Config → SI parameter objects of the lumped-parameter model (LPM).

The ``[lpm]`` section (``epicycle.config.LpmSection``) holds the study's table (docs/spec.md §1);
this module resolves it into frozen, fully populated parameter objects, one :class:`SetParams` per
planetary set (one for a single set, two — ``reaction`` and ``test`` — for the back-to-back
bench of ``[lpm.bench]``). A config without ``[lpm]`` gets the documented default model of
:mod:`epicycle.models.lpm.default_lpm` (the study's bench scaled to the tooth counts).

Defaults for keys the 3d variant needs but the config may omit (documented assumptions):

* axial bearing stiffness = the radial bearing stiffness;
* tilting stiffness = radial stiffness × radius² (two bearings about one diameter apart);
* tilting inertia = polar inertia / 2 (thin disc or thin ring, perpendicular-axis theorem);
* face width: ``[gearbox.geometry] face_width_m``, else k̄/cγ with the ISO 6336-1 mesh
  stiffness per face width cγ ≈ 20 N/(mm·µm);
* the fixed member of a single set with no torsional stiffness is held by
  :data:`RIGID_TORSION_NM_PER_RAD` (bolted to the housing, numerically rigid).

References: Lin & Parker (1999), "Analytical characterization of the unique properties of
planetary gear free vibration", J. Vib. Acoust. 121; ISO 6336-1:2019 §9.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Literal

from epicycle.config import GearboxConfig, LpmBody, LpmBodyOverride, LpmSection
from epicycle.errors import ConfigError

log = logging.getLogger(__name__)

Variant = Literal["planar", "3d", "torsional"]
BODIES = ("sun", "ring", "carrier", "planet")

#: Torsional stiffness of a member bolted to the housing, N·m/rad (numerically rigid).
RIGID_TORSION_NM_PER_RAD = 1e10
#: ISO 6336-1 mesh stiffness per face width cγ, N/m per m (20 N/(mm·µm)).
ISO_MESH_STIFFNESS_N_PER_M2 = 2.0e10


@dataclass(frozen=True)
class BodyParams:
    """One rigid body, SI, every 3d key resolved (see the module docstring for defaults)."""

    mass_kg: float
    inertia_kgm2: float
    radius_m: float
    bearing_n_per_m: float
    torsional_nm_per_rad: float
    axial_n_per_m: float
    tilting_nm_per_rad: float
    tilting_inertia_kgm2: float


@dataclass(frozen=True)
class SetParams:
    """One planetary set.

    ``name`` is ``"single"``, ``"reaction"`` or ``"test"``; ``planet_angles_rad`` in the
    carrier frame; ``static_free_ring`` marks a ring restraint that carries no static load
    (the test ring's load arm: the masses load the gear loop, the arm only adds stiffness).
    """

    name: str
    sun: BodyParams
    ring: BodyParams
    carrier: BodyParams
    planet: BodyParams
    planet_angles_rad: tuple[float, ...]
    sun_teeth: int
    planet_teeth: int
    ring_teeth: int
    sun_pressure_angle_rad: float
    ring_pressure_angle_rad: float
    sun_mesh_n_per_m: float
    ring_mesh_n_per_m: float
    face_width_m: float
    static_free_ring: bool = False

    @property
    def n_planets(self) -> int:
        """Number of planets N."""
        return len(self.planet_angles_rad)


@dataclass(frozen=True)
class ShaftParams:
    """A shaft joining the two sets of the bench (flexural, torsional, axial, tilting)."""

    flexural_n_per_m: float
    torsional_nm_per_rad: float
    axial_n_per_m: float
    tilting_nm_per_rad: float


@dataclass(frozen=True)
class ModelParams:
    """Everything the assembly needs.

    ``fixed``/``input`` are the kinematic members of ``[gearbox]``; ``sensor_set`` is the
    index of the set whose ring carries the accelerometers (the test set on the bench).
    """

    variant: Variant
    sets: tuple[SetParams, ...]
    sun_shaft: ShaftParams | None
    carrier_shaft: ShaftParams | None
    fixed: str
    input: str
    damping_ratios: tuple[float, float]
    damping_frequencies_hz: tuple[float | None, float | None]
    gyroscopic: bool
    stiffness_variation: float
    contact_ratio_sun: float | None
    contact_ratio_ring: float | None
    defaults_used: bool = False

    @property
    def sensor_set(self) -> int:
        """Index of the set whose ring holds the sensors (the last one: test set)."""
        return len(self.sets) - 1

    @property
    def bench(self) -> bool:
        """True for the back-to-back bench (two sets)."""
        return len(self.sets) == 2


def body_params(body: LpmBody, override: LpmBodyOverride | None = None) -> BodyParams:
    """Resolve one ``[lpm.<body>]`` table (with an optional per-set override) to SI values."""
    if override is not None:
        changes = {k: v for k, v in override.model_dump().items() if v is not None}
        body = body.model_copy(update=changes)
    radial = body.bearing_stiffness_n_per_m
    axial = radial if body.axial_stiffness_n_per_m is None else body.axial_stiffness_n_per_m
    tilting = body.tilting_stiffness_nm_per_rad
    tilt_inertia = body.tilting_inertia_kgm2
    return BodyParams(
        mass_kg=body.mass_kg,
        inertia_kgm2=body.inertia_kgm2,
        radius_m=body.radius_m,
        bearing_n_per_m=radial,
        torsional_nm_per_rad=body.torsional_stiffness_nm_per_rad,
        axial_n_per_m=axial,
        tilting_nm_per_rad=radial * body.radius_m**2 if tilting is None else tilting,
        tilting_inertia_kgm2=body.inertia_kgm2 / 2 if tilt_inertia is None else tilt_inertia,
    )


def _face_width(cfg: GearboxConfig, lpm: LpmSection) -> float:
    gb = cfg.gearbox
    if gb is not None and gb.geometry is not None:
        return gb.geometry.face_width_m
    k_mean = 0.5 * (lpm.mesh.sun_planet_stiffness_n_per_m + lpm.mesh.ring_planet_stiffness_n_per_m)
    return k_mean / ISO_MESH_STIFFNESS_N_PER_M2


def _angles(degrees: tuple[float, ...] | None, n: int) -> tuple[float, ...]:
    if degrees is None:
        return tuple(2 * math.pi * k / n for k in range(n))
    return tuple(math.radians(a) for a in degrees)


def _single_set(cfg: GearboxConfig, lpm: LpmSection, name: str) -> SetParams:
    gb = cfg.gearbox
    assert gb is not None  # config validation: [lpm] needs [gearbox]
    return SetParams(
        name=name,
        sun=body_params(lpm.sun),
        ring=body_params(lpm.ring),
        carrier=body_params(lpm.carrier),
        planet=body_params(lpm.planet),
        planet_angles_rad=_angles(gb.planet_angles_deg, gb.planets),
        sun_teeth=gb.sun_teeth,
        planet_teeth=gb.planet_teeth,
        ring_teeth=gb.ring_teeth,
        sun_pressure_angle_rad=math.radians(lpm.mesh.sun_pressure_angle_deg),
        ring_pressure_angle_rad=math.radians(lpm.mesh.ring_pressure_angle_deg),
        sun_mesh_n_per_m=lpm.mesh.sun_planet_stiffness_n_per_m,
        ring_mesh_n_per_m=lpm.mesh.ring_planet_stiffness_n_per_m,
        face_width_m=_face_width(cfg, lpm),
    )


def _hold_fixed_member(s: SetParams, fixed: str) -> SetParams:
    """A fixed member with no torsional stiffness is bolted down: make it numerically rigid."""
    body: BodyParams = getattr(s, fixed)
    if body.torsional_nm_per_rad > 0:
        return s
    log.info("lpm.%s: fixed member without torsional stiffness held rigidly", fixed)
    held = replace(body, torsional_nm_per_rad=RIGID_TORSION_NM_PER_RAD)
    return _with_bodies(s, {fixed: held})


def _with_bodies(s: SetParams, bodies: dict[str, BodyParams]) -> SetParams:
    """``s`` with some of its bodies replaced."""
    return replace(
        s,
        sun=bodies.get("sun", s.sun),
        ring=bodies.get("ring", s.ring),
        carrier=bodies.get("carrier", s.carrier),
        planet=bodies.get("planet", s.planet),
    )


def _bench_sets(cfg: GearboxConfig, lpm: LpmSection) -> tuple[SetParams, SetParams]:
    bench = lpm.bench
    assert bench is not None
    base = _single_set(cfg, lpm, "single")
    out = []
    for name, over in (("reaction", bench.reaction), ("test", bench.test)):
        bodies = {b: body_params(getattr(lpm, b), getattr(over, b)) for b in BODIES}
        s = replace(_with_bodies(base, bodies), name=name)
        if over.planet_angles_deg is not None:
            if len(over.planet_angles_deg) != base.n_planets:
                raise ConfigError(
                    f"lpm.bench.{name}.planet_angles_deg",
                    f"{len(over.planet_angles_deg)} angles for {base.n_planets} planets",
                )
            s = replace(s, planet_angles_rad=_angles(over.planet_angles_deg, base.n_planets))
        out.append(s)
    reaction = _hold_fixed_member(out[0], "ring")
    ring = replace(out[1].ring, torsional_nm_per_rad=bench.test_ring_torsional_stiffness_nm_per_rad)
    test = replace(out[1], ring=ring, static_free_ring=True)
    return reaction, test


def _shaft(shaft: object) -> ShaftParams:
    return ShaftParams(
        flexural_n_per_m=shaft.flexural_stiffness_n_per_m,  # type: ignore[attr-defined]
        torsional_nm_per_rad=shaft.torsional_stiffness_nm_per_rad,  # type: ignore[attr-defined]
        axial_n_per_m=shaft.axial_stiffness_n_per_m,  # type: ignore[attr-defined]
        tilting_nm_per_rad=shaft.tilting_stiffness_nm_per_rad,  # type: ignore[attr-defined]
    )


def study_reading(body: BodyParams) -> BodyParams:
    """``body`` read as the study writes its matrices (``[lpm] convention = "study"``).

    Its rotational entries act on ρ = r·angle, so a tabulated k [N/m on ρ] is k·r² N·m/rad
    on the angle; its mass block diag(m, m, m, I/r², I/r², 2I/r²) makes the tabulated I the
    diametral inertia (the tilts' inertia) and 2·I the polar one (docs/spec.md §3).
    """
    r2 = body.radius_m**2
    return replace(
        body,
        inertia_kgm2=2 * body.inertia_kgm2,
        tilting_inertia_kgm2=body.inertia_kgm2,
        torsional_nm_per_rad=body.torsional_nm_per_rad * r2,
        tilting_nm_per_rad=body.tilting_nm_per_rad * r2,
    )


def _study_set(s: SetParams, rigid_ring: bool) -> SetParams:
    bodies = {b: study_reading(getattr(s, b)) for b in BODIES}
    if rigid_ring:  # bolted to the housing: numerically rigid in either reading
        bodies["ring"] = replace(bodies["ring"], torsional_nm_per_rad=RIGID_TORSION_NM_PER_RAD)
    return _with_bodies(s, bodies)


def _study_shaft(shaft: ShaftParams | None, radius_m: float) -> ShaftParams | None:
    if shaft is None:
        return None
    return replace(shaft, torsional_nm_per_rad=shaft.torsional_nm_per_rad * radius_m**2)


def model_params(
    cfg: GearboxConfig, *, variant: Variant | None = None, bench: bool | None = None
) -> ModelParams:
    """Resolve ``cfg`` into :class:`ModelParams`.

    Parameters
    ----------
    cfg : GearboxConfig
        Validated config with a ``[gearbox]`` section (``[lpm]`` optional: defaults).
    variant : {"planar", "3d", "torsional"}, optional
        Overrides ``[lpm] dof``.
    bench : bool, optional
        Build the back-to-back bench (default: when ``[lpm.bench]`` exists). The bench needs
        the ring fixed and the sun as input, as on the study's rig.

    Raises
    ------
    ConfigError
        In generic mode (no ``[gearbox]``) or for a bench with other fixed/input members.
    """
    from epicycle.models.lpm.default_lpm import with_default_lpm

    if cfg.gearbox is None:
        raise ConfigError("gearbox", "the LPM needs a [gearbox] section (generic mode has none)")
    cfg, defaults_used = with_default_lpm(cfg)
    lpm = cfg.lpm
    assert lpm is not None
    gb = cfg.gearbox
    assert gb is not None
    use_bench = lpm.bench is not None if bench is None else bench
    if use_bench and lpm.bench is None:
        raise ConfigError("lpm.bench", "a back-to-back model needs an [lpm.bench] section")
    if use_bench and (gb.fixed, gb.input) != ("ring", "sun"):
        raise ConfigError("lpm.bench", "the back-to-back bench needs fixed = ring, input = sun")
    if use_bench:
        assert lpm.bench is not None
        sets: tuple[SetParams, ...] = _bench_sets(cfg, lpm)
        shafts: tuple[ShaftParams | None, ShaftParams | None] = (
            _shaft(lpm.bench.sun_shaft),
            _shaft(lpm.bench.carrier_shaft),
        )
    else:
        sets = (_hold_fixed_member(_single_set(cfg, lpm, "single"), gb.fixed),)
        shafts = (None, None)
    if lpm.convention == "study":
        rigid = [s.ring.torsional_nm_per_rad >= RIGID_TORSION_NM_PER_RAD for s in sets]
        sets = tuple(_study_set(s, r) for s, r in zip(sets, rigid, strict=True))
        s0 = sets[0]
        shafts = (
            _study_shaft(shafts[0], s0.sun.radius_m),
            _study_shaft(shafts[1], s0.carrier.radius_m),
        )
    d = lpm.damping
    return ModelParams(
        variant=variant or lpm.dof,
        sets=sets,
        sun_shaft=shafts[0],
        carrier_shaft=shafts[1],
        fixed=gb.fixed,
        input=gb.input,
        damping_ratios=(d.ratio_low, d.ratio_high),
        damping_frequencies_hz=(d.frequency_low_hz, d.frequency_high_hz),
        gyroscopic=lpm.gyroscopic,
        stiffness_variation=lpm.mesh.stiffness_variation,
        contact_ratio_sun=lpm.mesh.contact_ratio_sun,
        contact_ratio_ring=lpm.mesh.contact_ratio_ring,
        defaults_used=defaults_used,
    )
