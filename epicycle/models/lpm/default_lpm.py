"""A documented default LPM for gearboxes whose users know only tooth counts.

Most users can give Z_s, Z_p, Z_r and N but no masses, inertias or stiffnesses. epicycle then
builds the model from the source study's bench (docs/spec.md §1: Z = 16/24/65, N = 3, module 4.23
mm) scaled to the configured tooth counts at the study's module and face width, so that every
parameter keeps the physical relation to geometry that produced it:

* radii: base radius r_b ∝ Z (r_b = m·Z·cos α/2 at fixed module and pressure angle) and
  carrier radius r_c ∝ Z_s + Z_p, scaled from the study's tabulated (profile-shifted) radii;
* sun, planet (solid discs, same face width): mass ∝ r², inertia ∝ r⁴;
* carrier (plate of radius ≈ r_c): mass ∝ r_c², inertia ∝ r_c⁴;
* ring (thin annulus of fixed section): mass ∝ r, inertia ∝ r³;
* mesh stiffness per unit face width is a material/geometry constant (ISO 6336-1 c′, cγ), so
  the mean mesh stiffnesses are kept; bearing and support stiffnesses are kept;
* operating pressure angles are the study's (profile-shifted set) values.

The result is a planar model with the study's damping; a report that uses it says so.
"""

from __future__ import annotations

from epicycle.config import GearboxConfig, LpmBody, LpmDamping, LpmMesh, LpmSection

#: The study's bench (docs/spec.md §1), test set; SI units.
STUDY_TEETH = {"sun": 16, "planet": 24, "ring": 65}
#: Base radii (carrier: planet-centre radius) from the study's tabulated diameters, m.
STUDY_RADII_M = {"sun": 0.0307, "planet": 0.04605, "ring": 0.1247, "carrier": 0.0864}
STUDY_BODIES = {
    "sun": {"mass_kg": 0.485, "inertia_kgm2": 356e-6, "bearing": 1.5e8, "torsional": 0.0},
    "planet": {"mass_kg": 1.225, "inertia_kgm2": 2045e-6, "bearing": 1.1e8, "torsional": 0.0},
    "ring": {"mass_kg": 28.1, "inertia_kgm2": 697767e-6, "bearing": 8e8, "torsional": 7.9e6},
    "carrier": {"mass_kg": 3.643, "inertia_kgm2": 21502e-6, "bearing": 1e8, "torsional": 0.0},
}
STUDY_MESH = {"sun_planet": 3.5e8, "ring_planet": 4.5e8, "sun_angle": 27.338, "ring_angle": 24.453}

#: Mass and inertia exponents of the radius scale factor, per body (see module docstring).
_EXPONENTS = {"sun": (2, 4), "planet": (2, 4), "carrier": (2, 4), "ring": (1, 3)}


def _scale(body: str, zs: int, zp: int, zr: int) -> float:
    if body == "carrier":
        return (zs + zp) / (STUDY_TEETH["sun"] + STUDY_TEETH["planet"])
    teeth = {"sun": zs, "planet": zp, "ring": zr}[body]
    return teeth / STUDY_TEETH[body]


def _radius(body: str, zs: int, zp: int, zr: int) -> float:
    return STUDY_RADII_M[body] * _scale(body, zs, zp, zr)


def default_lpm(cfg: GearboxConfig) -> LpmSection:
    """The default planar LPM for ``cfg``'s tooth counts (see the module docstring).

    Raises
    ------
    ValueError
        In generic mode (no ``[gearbox]``): there is nothing to scale.
    """
    gb = cfg.gearbox
    if gb is None:
        raise ValueError("gearbox: a default LPM needs tooth counts ([gearbox] section)")
    zs, zp, zr = gb.sun_teeth, gb.planet_teeth, gb.ring_teeth
    bodies = {}
    for name, ref in STUDY_BODIES.items():
        s = _scale(name, zs, zp, zr)
        mass_exp, inertia_exp = _EXPONENTS[name]
        bodies[name] = LpmBody(
            mass_kg=ref["mass_kg"] * s**mass_exp,
            inertia_kgm2=ref["inertia_kgm2"] * s**inertia_exp,
            radius_m=_radius(name, zs, zp, zr),
            bearing_stiffness_n_per_m=ref["bearing"],
            torsional_stiffness_nm_per_rad=ref["torsional"],
        )
    mesh = LpmMesh(
        sun_planet_stiffness_n_per_m=STUDY_MESH["sun_planet"],
        ring_planet_stiffness_n_per_m=STUDY_MESH["ring_planet"],
        sun_pressure_angle_deg=STUDY_MESH["sun_angle"],
        ring_pressure_angle_deg=STUDY_MESH["ring_angle"],
    )
    return LpmSection(
        dof="planar",
        mesh=mesh,
        damping=LpmDamping(),
        **bodies,
    )


def with_default_lpm(cfg: GearboxConfig) -> tuple[GearboxConfig, bool]:
    """``cfg`` itself when it has an ``[lpm]`` section, else a copy with :func:`default_lpm`.

    Returns the config and whether defaults were used (reports must say so).
    """
    if cfg.lpm is not None:
        return cfg, False
    return cfg.model_copy(update={"lpm": default_lpm(cfg)}), True
