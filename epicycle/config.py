"""Gearbox configuration: TOML → validated, frozen objects.

One typed schema (pydantic v2, ``extra="forbid"``) validated at load; every error names the
dotted key path (``gearbox.planets: ...``). The minimal config of docs/architecture.md is accepted
as written; a config with only ``[[sensors]]`` (plus ``[recording] fs_hz``) is the *generic
mode* for machines whose geometry and tacho are unknown.

Gear-set feasibility checks (module-free, so they need tooth counts only):

* teeth ≥ 5 on every member;
* equal spacing needs (Zs + Zr)/N integer (assembly condition, e.g. Müller 1982);
  given angles need (Zs + Zr)·(αn − α1)/360° integer within 5 % of a tooth;
* neighbouring planets must not overlap: centre distance (Zs + Zp)·m/2, tip radius
  ≈ (Zp + 2)·m/2, so (Zs + Zp)·sin(Δα/2) > Zp + 2 for the smallest gap Δα;
* Zr ≈ Zs + 2·Zp (coaxiality; profile shift allows ±3 teeth — the study's set is 16/24/65).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from epicycle.errors import ConfigError

Member = Literal["sun", "carrier", "ring"]

#: Tolerance on the assembly condition, as a fraction of a tooth.
ASSEMBLY_TOLERANCE = 0.05
#: Allowed deviation of Zr from Zs + 2 Zp (profile-shifted sets).
COAXIAL_TOLERANCE_TEETH = 3


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class ParallelStage(_Section):
    """A fixed-axis gear pair that adds a shaft to the train (before or after the planetary).

    ``name`` is the new shaft; it turns at speed(``from_shaft``) × ``driver_teeth`` /
    ``driven_teeth`` (sign ignored: speeds are reported as magnitudes).
    """

    name: str = Field(min_length=1)
    from_shaft: str = Field(min_length=1)
    driver_teeth: int = Field(ge=5)
    driven_teeth: int = Field(ge=5)


class GearGeometry(_Section):
    """Optional tooth geometry (SI), used by the tooth-level stiffness and contact-ratio models."""

    module_m: float = Field(gt=0)
    pressure_angle_deg: float = Field(default=20.0, gt=0, lt=45)
    face_width_m: float = Field(gt=0)
    sun_base_diameter_m: float | None = Field(default=None, gt=0)
    planet_base_diameter_m: float | None = Field(default=None, gt=0)
    ring_base_diameter_m: float | None = Field(default=None, gt=0)
    sun_tip_diameter_m: float | None = Field(default=None, gt=0)
    planet_tip_diameter_m: float | None = Field(default=None, gt=0)
    ring_tip_diameter_m: float | None = Field(default=None, gt=0)
    carrier_diameter_m: float | None = Field(default=None, gt=0)
    sun_profile_shift: float = 0.0
    planet_profile_shift: float = 0.0
    ring_profile_shift: float = 0.0
    youngs_modulus_pa: float = Field(default=2.1e11, gt=0)
    poisson_ratio: float = Field(default=0.3, gt=0, lt=0.5)


class GearboxSection(_Section):
    """``[gearbox]``: one planetary stage, optional parallel stages."""

    sun_teeth: int
    planet_teeth: int
    ring_teeth: int
    planets: int = Field(ge=1, le=12)
    planet_angles_deg: tuple[float, ...] | None = None
    fixed: Member
    input: Member
    geometry: GearGeometry | None = None
    parallel_stages: tuple[ParallelStage, ...] = ()

    @model_validator(mode="after")
    def _feasible(self) -> GearboxSection:
        check_gear_set(self)
        return self


class TachoSection(_Section):
    """``[tacho]``: where the keyphasor or zebra tape is and what it looks like."""

    channel: str = Field(min_length=1)
    shaft: str = Field(min_length=1)
    pulses_per_rev: int = Field(ge=1, le=100_000)
    edge: Literal["rising", "falling"] = "rising"
    missing_pulses: int = Field(default=0, ge=0, le=10)


class SensorSection(_Section):
    """``[[sensors]]``: one accelerometer."""

    channel: str = Field(min_length=1)
    angle_deg: float | None = None
    location: str = "ring"
    direction: str = "tangential"
    sensitivity_mv_per_g: float | None = Field(default=None, gt=0)


class RecordingSection(_Section):
    """``[recording]``: facts the file itself may not carry."""

    fs_hz: float | None = Field(default=None, gt=0)
    time_column: str | None = None


class OperatingSection(_Section):
    """``[operating]``: the operating envelope (for baselines and gating).

    ``shaft`` names the shaft whose speed the rpm limits refer to (default: input member).
    """

    shaft: str | None = None
    rpm_min: float = Field(default=0.0, ge=0)
    rpm_max: float = Field(gt=0)
    load_nm_min: float = Field(default=0.0, ge=0)
    load_nm_max: float = Field(default=0.0, ge=0)

    @model_validator(mode="after")
    def _ordered(self) -> OperatingSection:
        if self.rpm_max <= self.rpm_min:
            raise ValueError("rpm_max must exceed rpm_min")
        if self.load_nm_max < self.load_nm_min:
            raise ValueError("load_nm_max must not be below load_nm_min")
        return self


class LpmMesh(_Section):
    """``[lpm.mesh]``: mean mesh stiffnesses along the lines of action and operating angles."""

    sun_planet_stiffness_n_per_m: float = Field(gt=0)
    ring_planet_stiffness_n_per_m: float = Field(gt=0)
    sun_pressure_angle_deg: float = Field(gt=0, lt=45)
    ring_pressure_angle_deg: float = Field(gt=0, lt=45)
    contact_ratio_sun: float | None = Field(default=None, ge=1.0, lt=3.0)
    contact_ratio_ring: float | None = Field(default=None, ge=1.0, lt=3.0)
    stiffness_variation: float = Field(default=0.3, ge=0.0, lt=1.0)


class LpmBody(_Section):
    """``[lpm.sun]``, ``[lpm.ring]``, ``[lpm.carrier]``, ``[lpm.planet]``: one rigid body (SI).

    ``radius_m`` is the base radius (for the carrier, the planet-centre radius). The 3d variant
    uses the axial and tilting keys.
    """

    mass_kg: float = Field(gt=0)
    inertia_kgm2: float = Field(gt=0)
    radius_m: float = Field(gt=0)
    bearing_stiffness_n_per_m: float = Field(ge=0)
    torsional_stiffness_nm_per_rad: float = Field(default=0.0, ge=0)
    axial_stiffness_n_per_m: float | None = Field(default=None, ge=0)
    tilting_stiffness_nm_per_rad: float | None = Field(default=None, ge=0)
    tilting_inertia_kgm2: float | None = Field(default=None, gt=0)


class LpmBodyOverride(_Section):
    """Per-set overrides of :class:`LpmBody` fields in the back-to-back bench."""

    mass_kg: float | None = Field(default=None, gt=0)
    inertia_kgm2: float | None = Field(default=None, gt=0)
    radius_m: float | None = Field(default=None, gt=0)
    bearing_stiffness_n_per_m: float | None = Field(default=None, ge=0)
    torsional_stiffness_nm_per_rad: float | None = Field(default=None, ge=0)
    axial_stiffness_n_per_m: float | None = Field(default=None, ge=0)
    tilting_stiffness_nm_per_rad: float | None = Field(default=None, ge=0)
    tilting_inertia_kgm2: float | None = Field(default=None, gt=0)


class LpmSetOverride(_Section):
    """``[lpm.bench.reaction]`` / ``[lpm.bench.test]``: one set's differences."""

    planet_angles_deg: tuple[float, ...] | None = None
    sun: LpmBodyOverride | None = None
    ring: LpmBodyOverride | None = None
    carrier: LpmBodyOverride | None = None
    planet: LpmBodyOverride | None = None


class LpmShaft(_Section):
    """``[lpm.bench.sun_shaft]`` / ``[lpm.bench.carrier_shaft]``: a shaft joining the two sets."""

    flexural_stiffness_n_per_m: float = Field(ge=0)
    torsional_stiffness_nm_per_rad: float = Field(ge=0)
    axial_stiffness_n_per_m: float = Field(ge=0)
    tilting_stiffness_nm_per_rad: float = Field(default=0.0, ge=0)


class LpmBench(_Section):
    """``[lpm.bench]``: the back-to-back bench (reaction set + test set, docs/spec.md §1)."""

    test_ring_torsional_stiffness_nm_per_rad: float = Field(gt=0)
    sun_shaft: LpmShaft
    carrier_shaft: LpmShaft
    reaction: LpmSetOverride = LpmSetOverride()
    test: LpmSetOverride = LpmSetOverride()


class LpmDamping(_Section):
    """``[lpm.damping]``: Rayleigh damping set from two target modal damping ratios."""

    ratio_low: float = Field(default=0.02, ge=0, lt=1)
    ratio_high: float = Field(default=0.03, ge=0, lt=1)
    frequency_low_hz: float | None = Field(default=None, gt=0)
    frequency_high_hz: float | None = Field(default=None, gt=0)


class LpmMotor(_Section):
    """``[lpm.motor]``: asynchronous motor for electro-mechanical run-ups (docs/spec.md §3).

    ``law = "study"`` is the study's torque–slip law
    Tm = Tb / ((1 + (sb − s)²)·(a/s − b·s²)); ``"kloss"`` the standard Kloss curve
    Tm = 2·Tb/(s/sb + sb/s). Tb = ``breakdown_torque_ratio`` × rated torque.
    """

    rated_power_w: float = Field(gt=0)
    synchronous_rpm: float = Field(gt=0)
    rated_slip: float = Field(default=0.04, gt=0, lt=1)
    starting_torque_ratio: float = Field(default=2.7, gt=0)
    breakdown_torque_ratio: float = Field(default=5.0, gt=0)
    breakdown_slip: float = Field(default=0.8, gt=0, le=1)
    constant_a: float = 50.0
    constant_b: float = 3.0
    rotor_inertia_kgm2: float = Field(default=5e-3, gt=0)
    law: Literal["study", "kloss"] = "kloss"


class LpmSection(_Section):
    """``[lpm]``: lumped-parameter model parameters (docs/spec.md §3), SI units."""

    dof: Literal["planar", "3d", "torsional"] = "planar"
    #: How the rotational entries are read: "physical" (tilting/torsional stiffness in N·m/rad
    #: on angles, inertia polar) or "study" (the source study's matrices: those entries act on
    #: ρ = r·angle, i.e. are N/m, and the tabulated inertia is diametral, polar = 2·I;
    #: docs/spec.md §3).
    convention: Literal["physical", "study"] = "physical"
    mesh: LpmMesh
    sun: LpmBody
    ring: LpmBody
    carrier: LpmBody
    planet: LpmBody
    damping: LpmDamping = LpmDamping()
    bench: LpmBench | None = None
    motor: LpmMotor | None = None
    gyroscopic: bool = False


class GearboxConfig(_Section):
    """The whole validated configuration (frozen).

    ``gearbox`` and ``tacho`` are ``None`` in generic mode.
    """

    gearbox: GearboxSection | None = None
    tacho: TachoSection | None = None
    sensors: tuple[SensorSection, ...] = Field(min_length=1)
    recording: RecordingSection = RecordingSection()
    operating: OperatingSection | None = None
    lpm: LpmSection | None = None

    @model_validator(mode="after")
    def _consistent(self) -> GearboxConfig:
        names = [s.channel for s in self.sensors]
        if len(set(names)) != len(names):
            raise ValueError("sensors: channel names must be unique")
        if self.tacho is not None and self.gearbox is None:
            raise ValueError("tacho: a tacho needs a [gearbox] section to know its shaft")
        if self.tacho is not None and self.gearbox is not None:
            shafts = shaft_names(self.gearbox)
            if self.tacho.shaft not in shafts:
                raise ValueError(f"tacho.shaft: {self.tacho.shaft!r} is not one of {shafts}")
        if self.lpm is not None and self.gearbox is None:
            raise ValueError("lpm: an [lpm] section needs a [gearbox] section")
        return self

    @property
    def generic(self) -> bool:
        """True when geometry or tacho is unknown (generic mode)."""
        return self.gearbox is None

    def sensor(self, channel: str) -> SensorSection:
        """The sensor section of ``channel``."""
        for s in self.sensors:
            if s.channel == channel:
                return s
        raise KeyError(f"no sensor {channel!r}; sensors are {[s.channel for s in self.sensors]}")

    def config_hash(self) -> str:
        """SHA-256 of the canonical JSON of the resolved config (provenance, cache keys)."""
        text = json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def shaft_names(gearbox: GearboxSection) -> list[str]:
    """Every shaft name of the train: sun, carrier, ring, planet, then parallel stages."""
    names = ["sun", "carrier", "ring", "planet"]
    for stage in gearbox.parallel_stages:
        names.append(stage.name)
    return names


def _planet_angles(gb: GearboxSection) -> list[float]:
    if gb.planet_angles_deg is None:
        return [360.0 * n / gb.planets for n in range(gb.planets)]
    return list(gb.planet_angles_deg)


def check_gear_set(gb: GearboxSection) -> None:
    """Raise ``ValueError`` (naming the key) when the planetary stage cannot exist.

    See the module docstring for the conditions.
    """
    for key in ("sun_teeth", "planet_teeth", "ring_teeth"):
        if getattr(gb, key) < 5:
            raise ValueError(f"{key}: at least 5 teeth are needed, got {getattr(gb, key)}")
    if gb.fixed == gb.input:
        raise ValueError(f"input: the input member cannot be the fixed member ({gb.fixed!r})")
    zs, zp, zr, n = gb.sun_teeth, gb.planet_teeth, gb.ring_teeth, gb.planets
    if abs(zr - zs - 2 * zp) > COAXIAL_TOLERANCE_TEETH:
        raise ValueError(
            f"ring_teeth: {zr} is not close to sun_teeth + 2*planet_teeth = {zs + 2 * zp}; "
            "sun, planets and ring cannot be coaxial"
        )
    if gb.planet_angles_deg is None:
        if (zs + zr) % n:
            raise ValueError(
                f"planets: {n} planets cannot be equally spaced, (sun_teeth + ring_teeth)/planets"
                f" = {(zs + zr) / n:.3f} is not an integer; give planet_angles_deg"
            )
    else:
        _check_angles(gb)
    _check_overlap(gb)
    stage_names = {"sun", "carrier", "ring", "planet"}
    for i, stage in enumerate(gb.parallel_stages):
        if stage.from_shaft not in stage_names:
            raise ValueError(
                f"parallel_stages.{i}.from_shaft: {stage.from_shaft!r} is not a known shaft "
                f"({sorted(stage_names)})"
            )
        if stage.name in stage_names:
            raise ValueError(f"parallel_stages.{i}.name: shaft {stage.name!r} already exists")
        stage_names.add(stage.name)


def _check_angles(gb: GearboxSection) -> None:
    angles = gb.planet_angles_deg or ()
    if len(angles) != gb.planets:
        raise ValueError(f"planet_angles_deg: {len(angles)} angles given for {gb.planets} planets")
    teeth = gb.sun_teeth + gb.ring_teeth
    for i, angle in enumerate(angles):
        position = teeth * (angle - angles[0]) / 360.0
        if abs(position - round(position)) > ASSEMBLY_TOLERANCE:
            raise ValueError(
                f"planet_angles_deg.{i}: {angle}° cannot be assembled, (sun_teeth + ring_teeth)"
                f"·(α − α1)/360° = {position:.3f} is not an integer"
            )


def _check_overlap(gb: GearboxSection) -> None:
    angles = sorted(a % 360.0 for a in _planet_angles(gb))
    if len(angles) < 2:
        return
    gaps = [b - a for a, b in itertools.pairwise(angles)]
    gaps.append(360.0 - angles[-1] + angles[0])
    smallest = min(gaps)
    centre_distance = (gb.sun_teeth + gb.planet_teeth) * math.sin(math.radians(smallest) / 2)
    if centre_distance <= gb.planet_teeth + 2:
        key = "planet_angles_deg" if gb.planet_angles_deg is not None else "planets"
        raise ValueError(
            f"{key}: neighbouring planets {smallest:.1f}° apart would overlap (their tip "
            f"circles intersect: {centre_distance:.2f} ≤ planet_teeth + 2 = {gb.planet_teeth + 2}"
            " in modules)"
        )


def format_validation_error(err: ValidationError) -> tuple[str, str]:
    """The dotted key and a one-line message of a pydantic validation error's first problem."""
    first = err.errors()[0]
    loc = [str(p) for p in first["loc"]]
    msg = first["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    prefix = ".".join(loc)
    # validators name their key in the message ("planets: ..."): join it to the section path
    head, sep, rest = msg.partition(": ")
    if sep and " " not in head and head:
        return ".".join([*loc, head]) if loc else head, rest
    if first["type"] == "extra_forbidden":
        return prefix, "unknown key"
    if first["type"] == "missing":
        return prefix, "missing required key"
    return prefix, msg


def config_from_dict(data: Mapping[str, Any], source: str = "") -> GearboxConfig:
    """Validate a parsed TOML document.

    Raises
    ------
    ConfigError
        With the dotted key path of the first problem.
    """
    try:
        return GearboxConfig.model_validate(dict(data))
    except ValidationError as err:
        key, msg = format_validation_error(err)
        where = f"{source}: " if source else ""
        raise ConfigError(key, f"{where}{msg}") from err


def load_config(path: str | Path) -> GearboxConfig:
    """Read and validate a TOML config file.

    Raises
    ------
    ConfigError
        If the file is missing, is not TOML, or fails validation (message names the key).
    """
    return config_from_dict(read_toml(path, "config"), source=str(path))


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """The table of a TOML file; ``what`` names the file's role in error messages.

    Raises
    ------
    ConfigError
        If the file is missing or unreadable, or is not TOML.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError("", f"{p}: cannot read {what} ({err.strerror})") from err
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError("", f"{p}: not valid TOML ({err})") from err
