"""Involute tooth geometry of the sun–planet (external) and ring–planet (internal) meshes.

Standard involute relations (ISO 21771:2007; Litvin & Fuentes, *Gear Geometry and Applied
Theory*, 2004, ch. 10–11):

* generating (cutting) pressure angle α₀ from the base and reference circles,
  cos α₀ = d_b/(m·z); when base diameters are configured they are authoritative (they fix the
  involute and the base pitch p_b = π·d_b/z), otherwise d_b = m·z·cos α;
* operating pressure angle from the centre distance a: cos α_w = (r_b1 + r_b2)/a (external),
  (r_b2 − r_b1)/a (internal);
* profile shift from the centre distance (no-backlash condition):
  inv α_w = inv α₀ + 2·tan α₀·(x₁ ± x₂)/(z₂ ± z₁) (+ external, − internal);
* tooth half-angle at radius r: β(r) = s/(2r₀) + inv α₀ − inv α_r, s = m(π/2 + 2x·tan α₀);
  the ring's space is shaped like an external tooth, e = m(π/2 + 2x_r·tan α₀), so a positive
  ring shift widens the space (ISO 21771 sign with the internal-gear formula above);
* length of the path of contact and transverse contact ratio ε = L/p_b from tip and base
  radii and the centre distance.

Documented approximations:

* the profile below the base circle (root circle inside the base circle) is a radial line
  from the base circle to the root circle (Tian 2004; Wu, Zuo & Parey 2008) instead of the
  trochoidal fillet; the ring tooth is involute from tip to root;
* root diameters use the ISO 53 basic-rack dedendum 1.25·m: d_f = m(z − 2.5 + 2x) external,
  m(z + 2.5 + 2x) internal;
* when the configured tip diameters cannot mesh at the centre distance (contact ratio < 1 or an
  internal tip inside its base circle) all tips are recomputed from the module and the profile
  shifts, d_a = m(z + 2 + 2x − 2k) external (k: tip shortening) and m(z − 2 + 2x) internal, and
  the reason is kept in ``notes``. The study's table (tip = base + 8.5 mm on every member) is
  such a case: at a = 86.4 mm its sun/planet tips give a negative path of contact;
* when every configured profile shift is zero but the centre distance differs from the
  reference one, the shift sum of the sun–planet pair is split equally between sun and planet
  and the ring shift follows from the ring–planet centre distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from epicycle.config import GearboxConfig, GearGeometry
from epicycle.errors import ModelError

FloatArray = NDArray[np.float64]

#: ISO 53 basic-rack dedendum, in modules.
DEDENDUM_MODULES = 1.25
#: Bore radius of an external gear as a fraction of its root radius, when not known (the
#: Sainsot et al. 2004 fillet-foundation fit holds for r_f/r_int between about 1.4 and 7).
DEFAULT_BORE_FRACTION = 0.5
#: Rim outer radius of the ring as a multiple of its root radius (rim thickness ≈ 3.5 modules on
#: the study's ring), used only by the ring's fillet-foundation approximation.
DEFAULT_RING_RIM_FACTOR = 1.1


def involute(alpha_rad: ArrayLike) -> FloatArray:
    """Involute function inv α = tan α − α (Litvin & Fuentes 2004, eq. 10.2.6)."""
    a = np.asarray(alpha_rad, dtype=np.float64)
    return np.tan(a) - a


def inverse_involute(value: float) -> float:
    """Angle α (rad) with inv α = ``value`` (bracketed root, 0 < α < 1.5 rad)."""
    if value <= 0:
        raise ModelError(f"inverse involute: value must be positive, got {value}")
    return float(brentq(lambda a: math.tan(a) - a - value, 1e-9, 1.5, xtol=1e-14))


@dataclass(frozen=True)
class Gear:
    """One gear's tooth geometry (SI).

    Parameters
    ----------
    teeth : int
        Tooth count z.
    module_m : float
        Module m.
    base_radius_m, tip_radius_m, root_radius_m : float
        Base, tip and root radii (for the ring the tip circle is the inner one).
    profile_shift : float
        Profile-shift coefficient x (ISO 21771 sign, see the module docstring).
    face_width_m : float
        Face width W.
    internal : bool
        True for the ring (internal teeth).
    bore_radius_m : float
        Sainsot's r_int: bore radius of an external gear; for the ring the rim outer radius.
    """

    teeth: int
    module_m: float
    base_radius_m: float
    tip_radius_m: float
    root_radius_m: float
    profile_shift: float
    face_width_m: float
    internal: bool = False
    bore_radius_m: float = 0.0

    @property
    def reference_radius_m(self) -> float:
        """Reference (cutting pitch) radius m·z/2."""
        return self.module_m * self.teeth / 2.0

    @property
    def generating_pressure_angle_rad(self) -> float:
        """α₀ with cos α₀ = r_b/r₀."""
        return math.acos(min(1.0, self.base_radius_m / self.reference_radius_m))

    @property
    def base_pitch_m(self) -> float:
        """Base pitch p_b = 2π·r_b/z."""
        return 2.0 * math.pi * self.base_radius_m / self.teeth

    def half_angle_rad(self, radius_m: ArrayLike) -> FloatArray:
        """Tooth half-angle β(r) at radius r (angle between centreline and flank point).

        Below the base circle (external gears) β is held at its base-circle value: the radial
        line approximation of the fillet (Tian 2004).
        """
        r = np.maximum(np.asarray(radius_m, dtype=np.float64), self.base_radius_m)
        a0 = self.generating_pressure_angle_rad
        shift = 2.0 * self.profile_shift * self.module_m * math.tan(a0)
        width = self.module_m * math.pi / 2.0 + shift
        inv_r = involute(np.arccos(self.base_radius_m / r))
        half = width / (2.0 * self.reference_radius_m) + float(involute(a0)) - inv_r
        return np.pi / self.teeth - half if self.internal else half

    def load_angle_rad(self, radius_m: ArrayLike) -> FloatArray:
        """α₁: angle between the contact force and the normal to the tooth centreline.

        α_r − β for an external tooth (Yang & Lin 1987; Tian 2004), α_r + β for an internal one
        (the ring tooth mirrors an external tooth about its root side; derived in the module
        docs of :mod:`epicycle.models.tooth.tooth_stiffness`).
        """
        r = np.asarray(radius_m, dtype=np.float64)
        alpha_r = np.arccos(np.clip(self.base_radius_m / r, -1.0, 1.0))
        beta = self.half_angle_rad(r)
        return alpha_r + beta if self.internal else alpha_r - beta


@dataclass(frozen=True)
class MeshGeometry:
    """A gear pair along its line of action.

    ``driver`` is gear 1 (the sun in the sun–planet mesh, the planet in the ring–planet mesh);
    the path position s ∈ [0, L] runs from the start of contact (driver root, driven tip) to its
    end; one mesh cycle is one base pitch of travel along the path.
    """

    driver: Gear
    driven: Gear
    centre_distance_m: float
    operating_pressure_angle_rad: float
    start_roll_m: float
    contact_length_m: float

    @property
    def internal(self) -> bool:
        """True for the ring–planet mesh."""
        return self.driven.internal

    @property
    def base_pitch_m(self) -> float:
        """Base pitch p_b (equal on both gears)."""
        return self.driver.base_pitch_m

    @property
    def contact_ratio(self) -> float:
        """Transverse contact ratio ε = L/p_b."""
        return self.contact_length_m / self.base_pitch_m

    def roll_lengths_m(self, path_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Roll lengths ℓ = √(r² − r_b²) of the contact point on driver and driven gears."""
        s = np.asarray(path_m, dtype=np.float64)
        l1 = self.start_roll_m + s
        tangent = self.centre_distance_m * math.sin(self.operating_pressure_angle_rad)
        l2 = l1 + tangent if self.internal else tangent - l1
        return l1, l2

    def contact_radii_m(self, path_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Radii of the contact point on driver and driven gears."""
        l1, l2 = self.roll_lengths_m(path_m)
        return (
            np.hypot(self.driver.base_radius_m, l1),
            np.hypot(self.driven.base_radius_m, l2),
        )


def _roll(radius_m: float, base_m: float) -> float:
    return math.sqrt(max(radius_m**2 - base_m**2, 0.0))


def build_mesh(driver: Gear, driven: Gear, centre_distance_m: float) -> MeshGeometry:
    """Line-of-action geometry of a pair at centre distance a (Litvin & Fuentes 2004, §10.6).

    Raises
    ------
    ModelError
        When the base circles cannot mesh at this centre distance.
    """
    sign = -1.0 if driven.internal else 1.0
    cos_w = (driven.base_radius_m + sign * driver.base_radius_m) / centre_distance_m
    if not 0.0 < cos_w < 1.0:
        raise ModelError(
            f"gearbox.geometry: base radii {driver.base_radius_m:.5g}/{driven.base_radius_m:.5g}"
            f" m cannot mesh at centre distance {centre_distance_m:.5g} m (cos α_w = {cos_w:.4f})"
        )
    alpha_w = math.acos(cos_w)
    tangent = centre_distance_m * math.sin(alpha_w)
    driver_tip = _roll(driver.tip_radius_m, driver.base_radius_m)
    driven_tip = _roll(driven.tip_radius_m, driven.base_radius_m)
    if driven.internal:
        start = max(driven_tip - tangent, 0.0)
        end = driver_tip
    else:
        start = max(tangent - driven_tip, 0.0)
        end = min(driver_tip, tangent)
    return MeshGeometry(driver, driven, centre_distance_m, alpha_w, start, end - start)


@dataclass(frozen=True)
class PlanetaryGeometry:
    """Both meshes of a planetary set and how they were derived."""

    sun_planet: MeshGeometry
    ring_planet: MeshGeometry
    youngs_modulus_pa: float
    poisson_ratio: float
    notes: tuple[str, ...]


def _shift_sum(z1: int, z2: int, alpha0: float, alpha_w: float, internal: bool) -> float:
    """x₂ ± x₁ from the no-backlash centre-distance condition (ISO 21771, eq. 62)."""
    teeth = z2 - z1 if internal else z1 + z2
    return float((involute(alpha_w) - involute(alpha0)) * teeth / (2.0 * math.tan(alpha0)))


def _base_diameters(geo: GearGeometry, teeth: tuple[int, int, int]) -> tuple[float, ...]:
    given = (geo.sun_base_diameter_m, geo.planet_base_diameter_m, geo.ring_base_diameter_m)
    cos_a = math.cos(math.radians(geo.pressure_angle_deg))
    return tuple(
        d if d is not None else geo.module_m * z * cos_a for d, z in zip(given, teeth, strict=True)
    )


def _centre_distance(geo: GearGeometry, zs: int, zp: int) -> float:
    if geo.carrier_diameter_m is not None:
        return geo.carrier_diameter_m / 2.0
    return geo.module_m * (zs + zp) / 2.0


def _profile_shifts(
    geo: GearGeometry, teeth: tuple[int, int, int], db: tuple[float, ...], a: float
) -> tuple[tuple[float, float, float], list[str]]:
    zs, zp, zr = teeth
    given = (geo.sun_profile_shift, geo.planet_profile_shift, geo.ring_profile_shift)
    alpha0 = math.acos(db[0] / (geo.module_m * zs))
    sum_sp = _shift_sum(zs, zp, alpha0, math.acos((db[0] + db[1]) / (2 * a)), False)
    diff_rp = _shift_sum(zp, zr, alpha0, math.acos((db[2] - db[1]) / (2 * a)), True)
    if any(given) or (abs(sum_sp) < 1e-3 and abs(diff_rp) < 1e-3):
        return (given[0], given[1], given[2]), []
    xp = sum_sp / 2.0
    note = (
        f"profile shifts derived from centre distance {a:.5g} m: x_s + x_p = {sum_sp:.4f} "
        f"(split equally), x_r − x_p = {diff_rp:.4f}"
    )
    return (sum_sp - xp, xp, xp + diff_rp), [note]


def _standard_tips(
    m: float, teeth: tuple[int, int, int], x: tuple[float, float, float], a: float
) -> tuple[float, float, float]:
    zs, zp, zr = teeth
    shortening = max(x[0] + x[1] - (a - m * (zs + zp) / 2.0) / m, 0.0)
    return (
        m * (zs + 2.0 + 2.0 * x[0] - 2.0 * shortening) / 2.0,
        m * (zp + 2.0 + 2.0 * x[1] - 2.0 * shortening) / 2.0,
        m * (zr - 2.0 + 2.0 * x[2]) / 2.0,
    )


def _gears(
    geo: GearGeometry,
    teeth: tuple[int, int, int],
    rb: tuple[float, ...],
    tips: tuple[float, ...],
    x: tuple[float, float, float],
) -> tuple[Gear, Gear, Gear]:
    m, w = geo.module_m, geo.face_width_m
    out = []
    for i, (z, internal) in enumerate(zip(teeth, (False, False, True), strict=True)):
        sign = 1.0 if internal else -1.0
        root = m * (z + sign * 2.0 * DEDENDUM_MODULES + 2.0 * x[i]) / 2.0
        bore = root * (DEFAULT_RING_RIM_FACTOR if internal else DEFAULT_BORE_FRACTION)
        out.append(Gear(z, m, rb[i], tips[i], root, x[i], w, internal, bore))
    return out[0], out[1], out[2]


def _feasible(sp: MeshGeometry, rp: MeshGeometry) -> str:
    for name, mesh in (("sun–planet", sp), ("ring–planet", rp)):
        if mesh.contact_ratio < 1.0:
            return f"{name} contact ratio {mesh.contact_ratio:.3f} < 1"
    if rp.driven.tip_radius_m <= rp.driven.base_radius_m:
        return "ring tip circle inside its base circle"
    return ""


def planetary_geometry(geo: GearGeometry, teeth: tuple[int, int, int]) -> PlanetaryGeometry:
    """Sun–planet and ring–planet mesh geometry from ``[gearbox.geometry]``.

    Parameters
    ----------
    geo : GearGeometry
        The configured geometry (module, base/tip diameters, carrier diameter, shifts).
    teeth : (int, int, int)
        Sun, planet, ring tooth counts.

    Returns
    -------
    PlanetaryGeometry
        Both meshes (driver = sun, resp. planet) and notes on derived quantities.
    """
    db = _base_diameters(geo, teeth)
    rb = tuple(d / 2.0 for d in db)
    a = _centre_distance(geo, teeth[0], teeth[1])
    x, notes = _profile_shifts(geo, teeth, db, a)
    alpha0 = math.degrees(math.acos(db[0] / (geo.module_m * teeth[0])))
    if abs(alpha0 - geo.pressure_angle_deg) > 0.1:
        notes.append(
            f"generating pressure angle {alpha0:.3f}° from base diameters (configured "
            f"pressure_angle_deg = {geo.pressure_angle_deg:g}°)"
        )
    given = (geo.sun_tip_diameter_m, geo.planet_tip_diameter_m, geo.ring_tip_diameter_m)
    tips = _standard_tips(geo.module_m, teeth, x, a)
    if all(d is not None for d in given):
        configured = tuple(float(d) / 2.0 for d in given if d is not None)
        sun, planet, ring = _gears(geo, teeth, rb, configured, x)
        reason = _feasible(build_mesh(sun, planet, a), build_mesh(planet, ring, a))
        if not reason:
            tips = (configured[0], configured[1], configured[2])
        else:
            notes.append(f"configured tip diameters rejected ({reason}); tips from module/shift")
    sun, planet, ring = _gears(geo, teeth, rb, tips, x)
    sp, rp = build_mesh(sun, planet, a), build_mesh(planet, ring, a)
    reason = _feasible(sp, rp)
    if reason:
        raise ModelError(f"gearbox.geometry: the gear set cannot mesh ({reason})")
    return PlanetaryGeometry(sp, rp, geo.youngs_modulus_pa, geo.poisson_ratio, tuple(notes))


def geometry_from_config(cfg: GearboxConfig) -> PlanetaryGeometry:
    """:func:`planetary_geometry` of a validated config.

    Raises
    ------
    ModelError
        When the config has no ``[gearbox.geometry]`` section.
    """
    gb = cfg.gearbox
    if gb is None or gb.geometry is None:
        raise ModelError("gearbox.geometry: tooth-level models need a [gearbox.geometry] section")
    return planetary_geometry(gb.geometry, (gb.sun_teeth, gb.planet_teeth, gb.ring_teeth))
