"""Search the readings of the study's bench parameters against its Table 2.7 (SPEC §3).

Run: ``PYTHONPATH=. python docs/lpm_reading_search.py [--top N]``; see docs/lpm_reading.md.
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import replace

import numpy as np

from epicycle.config import load_config
from epicycle.models.lpm.assembly import assemble
from epicycle.models.lpm.modal import modes_of
from epicycle.models.lpm.params import model_params
from epicycle.models.lpm.study_modes import STUDY_MODEL_MODES, type_matched_errors


def type_matched_error(modes: list[tuple[float, str]]) -> tuple[float, float, int]:
    """Mean type-matched error vs Table 2.7, order-pairing error, order type agreements."""
    tm = float(np.mean(type_matched_errors(modes, STUDY_MODEL_MODES)))
    first = modes[: len(STUDY_MODEL_MODES)]
    if len(first) < len(STUDY_MODEL_MODES):
        return tm, float("inf"), 0
    pairs = list(zip(first, STUDY_MODEL_MODES, strict=True))
    order = [abs(m[0] - f) / f for m, (f, _) in pairs if f is not None]
    agree = sum(m[1] == t for m, (_, t) in pairs)
    return tm, float(np.mean(order)), agree


def reading_params(base, rot, tilt, inertia, shaft_rot, ground, reaction_ring, twist):
    """The bench parameters under one reading (module docstring of docs/lpm_reading.md)."""
    sets = []
    for s in base.sets:
        bodies = {}
        for name in ("sun", "ring", "carrier", "planet"):
            b = getattr(s, name)
            r2 = b.radius_m**2
            k_rot = b.torsional_nm_per_rad
            if name == "ring" and s.name == "reaction":
                k_rot = {"rigid": 1e10, "restraint": 7.9e6}[reaction_ring]
            rigid = name == "ring" and s.name == "reaction" and reaction_ring == "rigid"
            k_rot_eff = k_rot * r2 if rot == "rho" and not rigid else k_rot
            k_tilt_eff = b.tilting_nm_per_rad * (r2 if tilt == "rho" else 1.0)
            i_polar, i_tilt = {
                "polar": (b.inertia_kgm2, b.inertia_kgm2 / 2),
                "diametral": (2 * b.inertia_kgm2, b.inertia_kgm2),
                "polar_tiltI": (b.inertia_kgm2, b.inertia_kgm2),
            }[inertia]
            b = replace(
                b,
                torsional_nm_per_rad=k_rot_eff,
                tilting_nm_per_rad=k_tilt_eff,
                inertia_kgm2=i_polar,
                tilting_inertia_kgm2=i_tilt,
            )
            if name != "planet" and not ground(s.name, name):
                b = replace(b, bearing_n_per_m=0.0, axial_n_per_m=0.0, tilting_nm_per_rad=0.0)
                if name != "ring":
                    b = replace(b, torsional_nm_per_rad=0.0)
            bodies[name] = b
        sets.append(replace(s, face_width_m=s.face_width_m if twist else 1e-9, **bodies))
    shafts = []
    for sh, body in ((base.sun_shaft, "sun"), (base.carrier_shaft, "carrier")):
        r = getattr(base.sets[0], body).radius_m
        k = sh.torsional_nm_per_rad * (r * r if shaft_rot == "rho" else 1.0)
        shafts.append(replace(sh, torsional_nm_per_rad=k))
    return replace(base, sets=tuple(sets), sun_shaft=shafts[0], carrier_shaft=shafts[1])


GROUNDS = {
    "all": lambda s, b: True,
    "no_test_sun": lambda s, b: not (s == "test" and b == "sun"),
    "no_suns": lambda s, b: b != "sun",
    "no_test_sun_carrier": lambda s, b: not (s == "test" and b in ("sun", "carrier")),
    "no_suns_carriers": lambda s, b: b not in ("sun", "carrier"),
    "rings_only": lambda s, b: b == "ring",
}


def _scaled(p, mesh=1.0, bearing=1.0, planet=1.0, mass=1.0, inertia=1.0):  # type: ignore[no-untyped-def]
    """``p`` with mesh/central-bearing/planet-bearing stiffness and mass/inertia scaled."""
    sets = []
    for s in p.sets:
        bodies = {}
        for n in ("sun", "ring", "carrier", "planet"):
            b = getattr(s, n)
            k = planet if n == "planet" else bearing
            bodies[n] = replace(
                b,
                mass_kg=b.mass_kg * mass,
                inertia_kgm2=b.inertia_kgm2 * inertia,
                tilting_inertia_kgm2=b.tilting_inertia_kgm2 * inertia,
                bearing_n_per_m=b.bearing_n_per_m * k,
                axial_n_per_m=b.axial_n_per_m * k,
            )
        sets.append(
            replace(
                s,
                sun_mesh_n_per_m=s.sun_mesh_n_per_m * mesh,
                ring_mesh_n_per_m=s.ring_mesh_n_per_m * mesh,
                **bodies,
            )
        )
    return replace(p, sets=tuple(sets))


def _grid(base, extra):  # type: ignore[no-untyped-def]
    """Readings (reaction ring rigid, face twist on) × the ``extra`` scale hypotheses."""
    rows = []
    axes = (("angle", "rho"), ("angle", "rho"), ("polar", "diametral"), ("angle", "rho"))
    for rot, tilt, inertia, shaft_rot in itertools.product(*axes):
        for ground in GROUNDS:
            p0 = reading_params(base, rot, tilt, inertia, shaft_rot, GROUNDS[ground], "rigid", True)
            for kw in extra:
                modes = modes_of(assemble(_scaled(p0, **kw))).typed_frequencies()
                tm, om, agree = type_matched_error(modes)
                below = sum(f < 815 * 1.001 for f, _ in modes)
                rows.append(
                    (
                        tm,
                        om,
                        agree,
                        below,
                        modes[0][0],
                        0,
                        (rot, tilt, inertia, shaft_rot, ground, kw),
                    )
                )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="configs/cantabria_b2b.toml")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--units", action="store_true", help="add unit-slip hypotheses (×1e3 mass...)")
    ap.add_argument("--scales", action="store_true", help="free mesh/bearing scales 1..0.01")
    args = ap.parse_args()
    base = model_params(load_config(args.config))
    if args.units or args.scales:
        if args.units:
            extra = [
                {"mass": a, "inertia": b, "mesh": c, "bearing": c, "planet": c}
                for a, b, c in itertools.product((1, 1e3), (1, 1e3, 1e-3), (1, 1e-3))
            ]
        else:
            levels = (1, 0.3, 0.1, 0.03, 0.01)
            extra = [
                {"mesh": a, "bearing": b, "planet": c}
                for a, b, c in itertools.product(levels, levels, levels)
            ]
        rows = _grid(base, extra)
        rows.sort(key=lambda r: r[0])
        print(f"{len(rows)} readings × hypotheses")
        for tm, om, agree, below, low, _, rd in rows[: args.top]:
            print(f"{100 * tm:10.2f}% {100 * om:6.1f}% {agree:5d} {below:6d} {low:7.1f}  {rd}")
        return
    rows = []
    axes = (
        ("angle", "rho"),
        ("angle", "rho"),
        ("polar", "diametral", "polar_tiltI"),
        ("angle", "rho"),
        tuple(GROUNDS),
        ("rigid", "restraint"),
        (True, False),
    )
    for rot, tilt, inertia, shaft_rot, ground, rring, twist in itertools.product(*axes):
        p = reading_params(base, rot, tilt, inertia, shaft_rot, GROUNDS[ground], rring, twist)
        modes = modes_of(assemble(p))
        ml = modes.typed_frequencies()  # the two sets' coincident twins count twice
        tm, om, agree = type_matched_error(ml)
        below = sum(f < 815 * 1.001 for f, _ in ml)
        rows.append(
            (
                tm,
                om,
                agree,
                below,
                ml[0][0],
                modes.rigid_body_modes,
                (rot, tilt, inertia, shaft_rot, ground, rring, twist),
            )
        )
    rows.sort(key=lambda r: r[0])
    print(f"{len(rows)} readings")
    print("type-matched  order  agree  n<815  lowest  rigid  reading")
    for tm, om, agree, below, low, rig, rd in rows[: args.top]:
        print(f"{100 * tm:10.2f}% {100 * om:6.1f}% {agree:5d} {below:6d} {low:7.1f} {rig:5d}  {rd}")


if __name__ == "__main__":
    main()
