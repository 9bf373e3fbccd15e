"""Independent check of the bench LPM's matrices (issue #13): numpy only, not our assembly.

Builds the study's 72-DOF back-to-back bench (or one planetary set) directly from the
conventions of docs/spec.md §1 and §3, with every mesh derived from the gear geometry instead of
Lin & Parker's closed-form line-of-action vectors:

* per body the coordinates (x, y, z, ρx, ρy, ρu) with ρ = r_b·angle (carrier: planet-centre
  radius), mass block diag(m, m, m, J_t/r², J_t/r², J_p/r²);
* a mesh is the tangent line of the two base circles (internal tangent sun–planet, common
  tangent ring–planet) on the flank that carries a separating force (outward on the planet from
  the sun, inward from the ring); its deflection is the relative rigid-body displacement of the
  two gears projected on the line, for points spread over the face width (3-point Gauss, so the
  tilts enter through the axial lever arm with no closed form written down);
* planet bearings: the carrier point at the planet centre (translation + carrier rotation ×
  position) against the planet; central bodies on diagonal supports; shafts as diagonal springs
  between the two suns and between the two carriers.

``--reading study``: the study's literal reading (tabulated rotational entries act on ρ, the
tabulated inertia is diametral: J_t = I, J_p = 2I; a bolted ring is rigid, 1e10 N·m/rad on the
angle). ``--reading physical``: N·m/rad on angles, J_p = I, J_t = I/2 (the published config).

Run: ``PYTHONPATH=. python docs/lpm_independent_check.py [--single] [--reading study]``; it
prints the first frequencies of this script and of ``epicycle.models.lpm`` for the same reading
and their largest relative difference.
"""

from __future__ import annotations

import argparse
import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import scipy.linalg

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "cantabria_b2b.toml"
BODIES = ("sun", "ring", "carrier", "p1", "p2", "p3")
RIGID = 1e10


def _table(raw: dict, set_name: str, body: str) -> dict:
    """Tabulated values of ``body`` in ``set_name`` (base table + bench overrides)."""
    lpm = raw["lpm"]
    t = dict(lpm[body])
    over = lpm.get("bench", {}).get(set_name, {}).get(body, {})
    t.update(over)
    return t


def _line(centre: np.ndarray, phi: float, rb: float) -> tuple[np.ndarray, np.ndarray]:
    """Tangent point on a base circle of radius ``rb`` at polar angle ``phi`` and its normal."""
    e = np.array([math.cos(phi), math.sin(phi)])
    d = np.array([-math.sin(phi), math.cos(phi)])
    return centre + rb * e, d


def build(raw: dict, reading: str, single: bool) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices (study coordinates ρ) of the bench or of its test set.

    The operating pressure angles follow from the base circles and the centre distance.
    """
    lpm = raw["lpm"]
    sets = ["test"] if single else ["reaction", "test"]
    angles = {
        "test": raw["gearbox"]["planet_angles_deg"],
        "reaction": lpm["bench"]["reaction"]["planet_angles_deg"],
    }
    nb = 6 * len(BODIES)
    n = nb * len(sets)
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    a = lpm["carrier"]["radius_m"]
    rb = {b: lpm[b]["radius_m"] for b in ("sun", "ring", "carrier")}
    rb_p = lpm["planet"]["radius_m"]
    b_face = raw["gearbox"]["geometry"]["face_width_m"]

    def base(i: int, body: str) -> int:
        return i * nb + 6 * BODIES.index(body)

    def radius(body: str) -> float:
        return rb_p if body.startswith("p") else rb[body]

    def spring(v: dict[int, float], k: float) -> None:
        vec = np.zeros(n)
        for j, c in v.items():
            vec[j] += c
        K[:, :] += k * np.outer(vec, vec)

    def rigid_disp(i: int, body: str, point: np.ndarray) -> dict[int, np.ndarray]:
        """Coefficients of the 3-D displacement of ``point`` (x, y, z) of a body on its DOF."""
        j = base(i, body)
        r = radius(body)
        out: dict[int, np.ndarray] = {}
        for slot in range(3):
            e = np.zeros(3)
            e[slot] = 1.0
            out[j + slot] = e
        for slot, axis in ((3, 0), (4, 1), (5, 2)):
            w = np.zeros(3)
            w[axis] = 1.0 / r  # angle = ρ / r
            out[j + slot] = np.cross(w, point)
        return out

    for i, s in enumerate(sets):
        # masses and supports of the central bodies
        for body in ("sun", "ring", "carrier"):
            t = _table(raw, s, body)
            r = rb[body]
            m, inertia = t["mass_kg"], t["inertia_kgm2"]
            jp, jt = (2 * inertia, inertia) if reading == "study" else (inertia, inertia / 2)
            j = base(i, body)
            M[j : j + 6, j : j + 6] += np.diag([m, m, m, jt / r**2, jt / r**2, jp / r**2])
            k_tilt = t["tilting_stiffness_nm_per_rad"]
            k_rot = t.get("torsional_stiffness_nm_per_rad", 0.0)
            if body == "ring":
                restraint = lpm["bench"]["test_ring_torsional_stiffness_nm_per_rad"]
                k_rot = restraint if s == "test" else RIGID
            on_rho = reading == "study"
            k_tilt_rho = k_tilt if on_rho else k_tilt / r**2
            k_rot_rho = k_rot if (on_rho and k_rot < RIGID) else k_rot / r**2
            kx = t["bearing_stiffness_n_per_m"]
            diag = [kx, kx, t["axial_stiffness_n_per_m"], k_tilt_rho, k_tilt_rho, k_rot_rho]
            K[j : j + 6, j : j + 6] += np.diag(diag)
        tp = _table(raw, s, "planet")
        m, inertia = tp["mass_kg"], tp["inertia_kgm2"]
        jp, jt = (2 * inertia, inertia) if reading == "study" else (inertia, inertia / 2)
        a_s = math.acos((rb["sun"] + rb_p) / a)
        a_r = math.acos((rb["ring"] - rb_p) / a)
        for k_pl, psi_deg in enumerate(angles[s]):
            pl = f"p{k_pl + 1}"
            psi = math.radians(psi_deg)
            jpl = base(i, pl)
            M[jpl : jpl + 6, jpl : jpl + 6] += np.diag(
                [m, m, m, jt / rb_p**2, jt / rb_p**2, jp / rb_p**2]
            )
            centre = a * np.array([math.cos(psi), math.sin(psi)])
            # planet bearing: carrier point at the planet centre against the planet centre
            cdisp = rigid_disp(i, "carrier", np.array([*centre, 0.0]))
            pdisp = rigid_disp(i, pl, np.array([*centre, 0.0]))
            kb = {0: tp["bearing_stiffness_n_per_m"], 1: tp["bearing_stiffness_n_per_m"]}
            kb[2] = tp["axial_stiffness_n_per_m"]
            for comp, kc in kb.items():
                v = {j: c[comp] for j, c in cdisp.items() if c[comp] != 0.0}
                for j, c in pdisp.items():
                    if j < jpl + 3 and c[comp] != 0.0:  # planet: its translation only at centre
                        v[j] = v.get(j, 0.0) - c[comp]
                spring(v, kc)
            k_pt = tp["tilting_stiffness_nm_per_rad"]
            k_pt_angle = k_pt * rb_p**2 if reading == "study" else k_pt
            jc = base(i, "carrier")
            for slot in (3, 4):  # relative tilt angle planet − carrier
                spring({jpl + slot: 1.0 / rb_p, jc + slot: -1.0 / rb["carrier"]}, k_pt_angle)
            # meshes from the geometry (module docstring)
            zeta, w = np.polynomial.legendre.leggauss(3)
            zeta, w = 0.5 * b_face * zeta, 0.5 * w  # ∫ over [−b/2, b/2] / b
            meshes = (
                ("sun", psi - a_s, lpm["mesh"]["sun_planet_stiffness_n_per_m"]),
                ("ring", psi + a_r, lpm["mesh"]["ring_planet_stiffness_n_per_m"]),
            )
            for kind, phi, k_mesh in meshes:
                point, d = _line(np.zeros(2), phi, rb[kind])
                # check: the line is tangent to the planet base circle
                dist = abs((centre - point)[0] * d[1] - (centre - point)[1] * d[0])
                assert abs(dist - rb_p) < 1e-12, (kind, dist)
                # separating force on the planet along +d: radial sign outward (sun)/inward (ring)
                radial = float(d @ centre) / a
                assert (radial > 0) == (kind == "sun"), (kind, radial)
                d3 = np.array([*d, 0.0])
                for zq, wq in zip(zeta, w, strict=True):
                    p = np.array([*point, zq])
                    v: dict[int, float] = {}
                    for j, c in rigid_disp(i, kind, p).items():
                        v[j] = v.get(j, 0.0) + float(c @ d3)
                    for j, c in rigid_disp(i, pl, p - np.array([*centre, 0.0])).items():
                        v[j] = v.get(j, 0.0) - float(c @ d3)
                    spring(v, k_mesh * wq)
    if not single:
        for body, key in (("sun", "sun_shaft"), ("carrier", "carrier_shaft")):
            sh = lpm["bench"][key]
            j0, j1 = base(0, body), base(1, body)
            k_tor = sh["torsional_stiffness_nm_per_rad"]
            k_tor_rho = k_tor if reading == "study" else k_tor / rb[body] ** 2
            for slot, k in (
                (0, sh["flexural_stiffness_n_per_m"]),
                (1, sh["flexural_stiffness_n_per_m"]),
                (2, sh["axial_stiffness_n_per_m"]),
                (5, k_tor_rho),
            ):
                spring({j0 + slot: 1.0, j1 + slot: -1.0}, k)
    return M, K


def frequencies(M: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Elastic natural frequencies, Hz (rigid-body roots dropped)."""
    lam = scipy.linalg.eigh(K, M, eigvals_only=True)
    w = np.sqrt(np.clip(lam, 0, None))
    return w[w > 1e-6 * w.max()] / (2 * math.pi)


def ours(raw: dict, reading: str, single: bool) -> np.ndarray:
    """The same model through ``epicycle.models.lpm``."""
    from epicycle.config import config_from_dict
    from epicycle.models.lpm.assembly import assemble
    from epicycle.models.lpm.params import model_params

    data = copy.deepcopy(raw)
    data["lpm"]["convention"] = reading
    lpm = data["lpm"]
    a, rp = lpm["carrier"]["radius_m"], lpm["planet"]["radius_m"]
    # the config rounds the operating pressure angles to 1e-3°: give ours the exact ones
    lpm["mesh"]["sun_pressure_angle_deg"] = math.degrees(
        math.acos((lpm["sun"]["radius_m"] + rp) / a)
    )
    lpm["mesh"]["ring_pressure_angle_deg"] = math.degrees(
        math.acos((lpm["ring"]["radius_m"] - rp) / a)
    )
    if single:
        data["lpm"]["ring"]["torsional_stiffness_nm_per_rad"] = data["lpm"]["bench"][
            "test_ring_torsional_stiffness_nm_per_rad"
        ]
        del data["lpm"]["bench"]
    asm = assemble(model_params(config_from_dict(data)))
    return frequencies(asm.M, asm.K_mean)


def main() -> None:
    """Print both models' frequencies for the chosen reading."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default=str(CONFIG))
    ap.add_argument("--reading", choices=("study", "physical"), default="study")
    ap.add_argument("--single", action="store_true", help="the test set alone (36 DOF)")
    ap.add_argument("--show", type=int, default=12)

    args = ap.parse_args()
    raw = tomllib.loads(Path(args.config).read_text(encoding="utf-8"))
    M, K = build(raw, args.reading, args.single)
    f_here = frequencies(M, K)
    f_ours = ours(raw, args.reading, args.single)
    print(f"{len(f_here)} / {len(f_ours)} elastic modes (independent / epicycle)")
    for x, y in list(zip(f_here, f_ours, strict=False))[: args.show]:
        print(f"{x:12.3f} {y:12.3f}  {100 * (y / x - 1):+.2e} %")
    if len(f_here) == len(f_ours):
        print(f"largest relative difference {np.max(np.abs(f_ours / f_here - 1)):.2e}")


if __name__ == "__main__":
    main()
