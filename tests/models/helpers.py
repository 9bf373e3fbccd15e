"""Small configs for the LPM tests (the study's body table, variable planets and teeth)."""

from __future__ import annotations

from typing import Any

from epicycle.config import GearboxConfig, config_from_dict

_K = "bearing_stiffness_n_per_m"
BODY = {
    "sun": {"mass_kg": 0.485, "inertia_kgm2": 356e-6, "radius_m": 0.0307, _K: 1.5e8},
    "planet": {"mass_kg": 1.225, "inertia_kgm2": 2045e-6, "radius_m": 0.04605, _K: 1.1e8},
    "ring": {
        "mass_kg": 28.1, "inertia_kgm2": 0.697767, "radius_m": 0.1247,
        "bearing_stiffness_n_per_m": 8e8, "torsional_stiffness_nm_per_rad": 7.9e6,
    },
    "carrier": {"mass_kg": 3.643, "inertia_kgm2": 21502e-6, "radius_m": 0.0864, _K: 1e8},
}  # fmt: skip
MESH = {
    "sun_planet_stiffness_n_per_m": 3.5e8,
    "ring_planet_stiffness_n_per_m": 4.5e8,
    "sun_pressure_angle_deg": 27.338,
    "ring_pressure_angle_deg": 24.453,
}


def lpm_config(
    *,
    planets: int = 3,
    teeth: tuple[int, int, int] = (16, 24, 65),
    angles_deg: list[float] | None = None,
    dof: str = "planar",
    ring_torsion: float = 7.9e6,
    extra_lpm: dict[str, Any] | None = None,
) -> GearboxConfig:
    """A single-set config with the study's bodies (ring fixed, sun input)."""
    gearbox: dict[str, Any] = {
        "sun_teeth": teeth[0], "planet_teeth": teeth[1], "ring_teeth": teeth[2],
        "planets": planets, "fixed": "ring", "input": "sun",
    }  # fmt: skip
    if angles_deg is not None:
        gearbox["planet_angles_deg"] = angles_deg
    bodies = {k: dict(v) for k, v in BODY.items()}
    bodies["ring"]["torsional_stiffness_nm_per_rad"] = ring_torsion
    lpm: dict[str, Any] = {"dof": dof, "mesh": dict(MESH), **bodies}
    lpm.update(extra_lpm or {})
    return config_from_dict(
        {
            "gearbox": gearbox,
            "tacho": {"channel": "tacho", "shaft": "carrier", "pulses_per_rev": 130},
            "sensors": [{"channel": "acc_ring", "angle_deg": 90}],
            "lpm": lpm,
        }
    )
