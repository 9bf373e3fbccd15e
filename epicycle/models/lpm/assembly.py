"""Mass, stiffness, mesh and load matrices of planetary sets: one code path for every variant.

Every body (sun, ring, carrier, N planets, per set) gets six coordinates (x, y, z, rx, ry, u)
in the frame rotating with the carrier (Lin & Parker 1999, J. Vib. Acoust. 121): central
members translate in x, y; planets translate radially (x) and tangentially (y) in their own
frame at angle ψ_n; z is axial, rx/ry tilts (rad) and u = r_b·θ the rotation written as a
displacement along the line of action (carrier: × planet-centre radius). The full 3d model is
assembled once; the variants are projections q_full = T·q (reduced M = TᵀMT, K = TᵀKT):

* ``3d``: T = I (6 DOF per body, 36 per set, 72 for the bench; spur meshes couple the
  tilts through the face-width twist stiffness k·b²/12, Eritenel & Parker 2009, J. Sound
  Vib. 325);
* ``planar``: x, y, u of every body (the 3(N+3) DOF of Lin & Parker);
* ``torsional``: u of every body with the planets pinned on the carrier (radial = 0,
  tangential = u_c), the purely rotational model (Kahraman 1994, J. Mech. Des. 116).

Mesh deflections along the lines of action (Lin & Parker 1999, eq. 1), ψ_sn = ψ_n − α_s,
ψ_rn = ψ_n + α_r::

    δ_sn = −x_s sin ψ_sn + y_s cos ψ_sn − ζ_n sin α_s − η_n cos α_s + u_s + u_n
    δ_rn = −x_r sin ψ_rn + y_r cos ψ_rn + ζ_n sin α_r − η_n cos α_r + u_r − u_n

so each mesh is a rank-one spring k_j(t)·v_j·v_jᵀ; the columns v_j form ``V``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epicycle.core import STANDARD_GRAVITY_M_PER_S2
from epicycle.models.lpm.params import BodyParams, ModelParams, SetParams, ShaftParams

FloatArray = NDArray[np.float64]
SLOTS = ("x", "y", "z", "rx", "ry", "u")
_X, _Y, _Z, _RX, _RY, _U = range(6)
CENTRAL = ("sun", "ring", "carrier")


@dataclass(frozen=True)
class MeshInfo:
    """One mesh: set index, planet index (0-based), ``kind`` ``"sun"`` or ``"ring"``.

    ``column`` is its line-of-action column in ``V``; ``tilt_column`` its face-twist column
    (3d only, else ``None``).
    """

    set_index: int
    planet: int
    kind: str
    planet_angle_rad: float
    column: int
    tilt_column: int | None


@dataclass(frozen=True)
class Assembly:
    """Reduced model matrices (see the module docstring).

    Attributes
    ----------
    dof_names : tuple of str
        Full-coordinate names ``"<set>.<body>.<slot>"`` (rows of ``T``).
    T : ndarray (n_full, n)
        Projection from the reduced to the full coordinates.
    M, K_b : ndarray (n, n)
        Mass and support/bearing/shaft stiffness (no meshes).
    V : ndarray (n, m)
        Mesh columns; ``k_mean`` (m,) their mean stiffness (tilt columns: × b²/12).
    K_static_excluded : ndarray (n, n)
        Stiffness that carries no static load (the test ring's load arm).
    G, K_omega : ndarray (n, n)
        Gyroscopic and centripetal matrices per unit carrier speed (rad/s and (rad/s)²).
    load_force : ndarray (n,)
        Generalised forces of 1 N·m of load (torque on the fixed member).
    gravity_sin, gravity_cos : ndarray (n,)
        Gravity forces: F_g(t) = sin θ_c·gravity_sin + cos θ_c·gravity_cos.
    meshes : tuple of MeshInfo
        One entry per mesh.
    column_scale : ndarray (m,)
        k_column = column_scale × k_mesh(t) (1, or b²/12 for tilt columns).
    column_mesh : ndarray (m,) of int
        Mesh index of each column.
    mass_full : ndarray (n_full,)
        Diagonal of the full mass matrix (kinetic energy per full coordinate).
    """

    variant: str
    dof_names: tuple[str, ...]
    T: FloatArray
    M: FloatArray
    K_b: FloatArray
    V: FloatArray
    k_mean: FloatArray
    K_static_excluded: FloatArray
    G: FloatArray
    K_omega: FloatArray
    load_force: FloatArray
    gravity_sin: FloatArray
    gravity_cos: FloatArray
    meshes: tuple[MeshInfo, ...]
    column_scale: FloatArray
    column_mesh: NDArray[np.int_]
    mass_full: FloatArray

    @property
    def n_dof(self) -> int:
        """Number of reduced DOF."""
        return int(self.M.shape[0])

    @property
    def K_mean(self) -> FloatArray:
        """Mean stiffness K_b + V·diag(k̄)·Vᵀ."""
        return self.K_b + (self.V * self.k_mean) @ self.V.T

    def row(self, name: str) -> FloatArray:
        """Reduced row vector that reads full coordinate ``name`` from q (q_full = T q)."""
        return np.asarray(self.T[self.dof_names.index(name)], dtype=np.float64)


def _body_names(s: SetParams) -> list[str]:
    return [*CENTRAL, *(f"planet{k + 1}" for k in range(s.n_planets))]


class _Builder:
    """Accumulates springs and masses in the full 6-DOF-per-body coordinates."""

    def __init__(self, params: ModelParams) -> None:
        self.params = params
        self.names: list[str] = []
        self.base: dict[tuple[int, str], int] = {}
        for i, s in enumerate(params.sets):
            for body in _body_names(s):
                self.base[(i, body)] = len(self.names)
                self.names += [f"{s.name}.{body}.{slot}" for slot in SLOTS]
        n = len(self.names)
        self.mass = np.zeros(n)
        self.K = np.zeros((n, n))
        self.K_excl = np.zeros((n, n))
        self.columns: list[FloatArray] = []
        self.col_k: list[float] = []
        self.col_scale: list[float] = []
        self.col_mesh: list[int] = []
        self.meshes: list[MeshInfo] = []

    def idx(self, set_index: int, body: str, slot: int) -> int:
        return self.base[(set_index, body)] + slot

    def vec(self, entries: dict[int, float]) -> FloatArray:
        v = np.zeros(len(self.names))
        for i, c in entries.items():
            v[i] += c
        return v

    def spring(self, entries: dict[int, float], k: float, excluded: bool = False) -> None:
        if k == 0.0:
            return
        v = self.vec(entries)
        self.K += k * np.outer(v, v)
        if excluded:
            self.K_excl += k * np.outer(v, v)


def _add_body(b: _Builder, i: int, name: str, p: BodyParams, grounded: bool) -> None:
    """Mass of one body and, for central members, its supports to the housing."""
    j = b.base[(i, name)]
    inertia_u = p.inertia_kgm2 / p.radius_m**2
    b.mass[j : j + 6] = [p.mass_kg] * 3 + [p.tilting_inertia_kgm2] * 2 + [inertia_u]
    if not grounded:
        return
    for slot, k in (
        (_X, p.bearing_n_per_m),
        (_Y, p.bearing_n_per_m),
        (_Z, p.axial_n_per_m),
        (_RX, p.tilting_nm_per_rad),
        (_RY, p.tilting_nm_per_rad),
    ):
        b.spring({j + slot: 1.0}, k)
    s = b.params.sets[i]
    excluded = name == "ring" and s.static_free_ring
    b.spring({j + _U: 1.0}, p.torsional_nm_per_rad / p.radius_m**2, excluded)


def _planet_bearing(b: _Builder, i: int, n: int, s: SetParams) -> None:
    """Carrier–planet bearing: radial, tangential, axial and tilting springs."""
    psi = s.planet_angles_rad[n]
    c, sn = math.cos(psi), math.sin(psi)
    car = b.base[(i, "carrier")]
    pl = b.base[(i, f"planet{n + 1}")]
    rc = s.carrier.radius_m
    kp, kz, kt = s.planet.bearing_n_per_m, s.planet.axial_n_per_m, s.planet.tilting_nm_per_rad
    b.spring({car + _X: c, car + _Y: sn, pl + _X: -1.0}, kp)
    b.spring({car + _X: -sn, car + _Y: c, car + _U: 1.0, pl + _Y: -1.0}, kp)
    b.spring({car + _Z: 1.0, car + _RX: rc * sn, car + _RY: -rc * c, pl + _Z: -1.0}, kz)
    b.spring({car + _RX: c, car + _RY: sn, pl + _RX: -1.0}, kt)
    b.spring({car + _RX: -sn, car + _RY: c, pl + _RY: -1.0}, kt)


def _mesh_columns(b: _Builder, i: int, n: int, kind: str) -> None:
    """Line-of-action and face-twist columns of one mesh (module docstring)."""
    s = b.params.sets[i]
    psi = s.planet_angles_rad[n]
    alpha = s.sun_pressure_angle_rad if kind == "sun" else s.ring_pressure_angle_rad
    psi_m = psi - alpha if kind == "sun" else psi + alpha
    dx, dy = -math.sin(psi_m), math.cos(psi_m)
    er = (math.cos(psi), math.sin(psi))
    et = (-math.sin(psi), math.cos(psi))
    cen = b.base[(i, kind)]
    pl = b.base[(i, f"planet{n + 1}")]
    u_planet = 1.0 if kind == "sun" else -1.0
    loa = {
        cen + _X: dx,
        cen + _Y: dy,
        cen + _U: 1.0,
        pl + _X: -(dx * er[0] + dy * er[1]),
        pl + _Y: -(dx * et[0] + dy * et[1]),
        pl + _U: u_planet,
    }
    # relative tilt about the in-plane normal of the line of action, (θy, −θx)·d per gear
    tilt = {
        cen + _RX: -dy,
        cen + _RY: dx,
        pl + _RX: -(-dy * er[0] + dx * er[1]),
        pl + _RY: -(-dy * et[0] + dx * et[1]),
    }
    k = s.sun_mesh_n_per_m if kind == "sun" else s.ring_mesh_n_per_m
    mesh_index = len(b.meshes)
    col = len(b.columns)
    for entries, scale in ((loa, 1.0), (tilt, s.face_width_m**2 / 12.0)):
        b.columns.append(b.vec(entries))
        b.col_k.append(k * scale)
        b.col_scale.append(scale)
        b.col_mesh.append(mesh_index)
    b.meshes.append(MeshInfo(i, n, kind, psi, col, col + 1))


def _shaft(b: _Builder, body: str, radius: tuple[float, float], sh: ShaftParams) -> None:
    """A shaft between the reaction (0) and test (1) sets' ``body``."""
    j0, j1 = b.base[(0, body)], b.base[(1, body)]
    for slot, k in (
        (_X, sh.flexural_n_per_m),
        (_Y, sh.flexural_n_per_m),
        (_Z, sh.axial_n_per_m),
        (_RX, sh.tilting_nm_per_rad),
        (_RY, sh.tilting_nm_per_rad),
    ):
        b.spring({j0 + slot: 1.0, j1 + slot: -1.0}, k)
    b.spring({j0 + _U: 1.0 / radius[0], j1 + _U: -1.0 / radius[1]}, sh.torsional_nm_per_rad)


def _gyroscopic(b: _Builder) -> tuple[FloatArray, FloatArray]:
    """Coriolis G and centripetal K_Ω of every body's in-plane translation (Lin & Parker 1999)."""
    n = len(b.names)
    G = np.zeros((n, n))
    K_omega = np.zeros((n, n))
    for j in sorted(set(b.base.values())):
        m = b.mass[j + _X]
        G[j + _X, j + _Y] = -2.0 * m
        G[j + _Y, j + _X] = 2.0 * m
        K_omega[j + _X, j + _X] = m
        K_omega[j + _Y, j + _Y] = m
    return G, K_omega


def _gravity(b: _Builder) -> tuple[FloatArray, FloatArray]:
    """Weight of every body in the rotating frame: ∝ (−sin θ_c, −cos θ_c) for central bodies."""
    n = len(b.names)
    g_sin, g_cos = np.zeros(n), np.zeros(n)
    for (i, body), j in b.base.items():
        w = b.mass[j + _X] * STANDARD_GRAVITY_M_PER_S2
        psi = 0.0
        if body.startswith("planet"):
            psi = b.params.sets[i].planet_angles_rad[int(body[6:]) - 1]
        # sin(θc + ψ) = sinθc cosψ + cosθc sinψ;  cos(θc + ψ) = cosθc cosψ − sinθc sinψ
        g_sin[j + _X] += -w * math.cos(psi)
        g_cos[j + _X] += -w * math.sin(psi)
        g_sin[j + _Y] += w * math.sin(psi)
        g_cos[j + _Y] += -w * math.cos(psi)
    return g_sin, g_cos


def _load_force(b: _Builder) -> FloatArray:
    """Generalised forces of 1 N·m on the fixed member (see :func:`mesh_force_per_nm`)."""
    p = b.params
    f = np.zeros(len(b.names))
    if p.bench:
        s = p.sets[1]
        f[b.idx(1, "ring", _U)] = 1.0 / s.ring.radius_m
        return f
    s = p.sets[0]
    fm = mesh_force_per_nm(p)
    n = s.n_planets
    gen = {
        "sun": n * fm,
        "ring": n * fm,
        "carrier": -n
        * fm
        * (math.cos(s.sun_pressure_angle_rad) + math.cos(s.ring_pressure_angle_rad)),
    }
    for member, value in gen.items():
        if member != p.fixed:
            f[b.idx(0, member, _U)] = value
    return f


def mesh_force_per_nm(params: ModelParams) -> float:
    """Nominal mesh force per N·m of load, N (load = torque on the fixed member / test ring).

    Static equilibrium of N equal planets: T_ring = N·F·r_br, T_sun = N·F·r_bs and
    T_carrier = −N·F·(r_bs + r_br) (Lin & Parker 1999).
    """
    s = params.sets[-1]
    if params.bench or params.fixed == "ring":
        radius = s.ring.radius_m
    elif params.fixed == "sun":
        radius = s.sun.radius_m
    else:
        radius = s.sun.radius_m + s.ring.radius_m
    return 1.0 / (s.n_planets * radius)


def _reduction(b: _Builder, variant: str) -> FloatArray:
    """Projection T of the variant (module docstring)."""
    n = len(b.names)
    if variant == "3d":
        return np.eye(n)
    if variant == "planar":
        keep = [j + s for j in sorted(set(b.base.values())) for s in (_X, _Y, _U)]
        return np.eye(n)[:, keep]
    cols: list[FloatArray] = []
    for (i, body), j in sorted(b.base.items(), key=lambda kv: kv[1]):
        col = np.zeros(n)
        col[j + _U] = 1.0
        if body == "carrier":
            for k in range(b.params.sets[i].n_planets):
                col[b.idx(i, f"planet{k + 1}", _Y)] = 1.0  # pinned planet: η_n = u_c
        cols.append(col)
    return np.column_stack(cols)


def assemble(params: ModelParams) -> Assembly:
    """Build the reduced matrices of ``params`` (one path for planar, 3d, torsional, bench)."""
    b = _Builder(params)
    for i, s in enumerate(params.sets):
        for body in CENTRAL:
            _add_body(b, i, body, getattr(s, body), grounded=True)
        for n in range(s.n_planets):
            _add_body(b, i, f"planet{n + 1}", s.planet, grounded=False)
            _planet_bearing(b, i, n, s)
            for kind in ("sun", "ring"):
                _mesh_columns(b, i, n, kind)
    if params.bench:
        assert params.sun_shaft is not None
        assert params.carrier_shaft is not None
        sets = params.sets
        _shaft(b, "sun", (sets[0].sun.radius_m, sets[1].sun.radius_m), params.sun_shaft)
        radii = (sets[0].carrier.radius_m, sets[1].carrier.radius_m)
        _shaft(b, "carrier", radii, params.carrier_shaft)
    return _reduce(b, params.variant)


def _reduce(b: _Builder, variant: str) -> Assembly:
    T = _reduction(b, variant)
    G, K_omega = _gyroscopic(b)
    g_sin, g_cos = _gravity(b)
    V_full = np.column_stack(b.columns)
    V = T.T @ V_full
    keep = np.flatnonzero(np.linalg.norm(V, axis=0) > 1e-12 * np.linalg.norm(V_full, axis=0))
    remap = {int(old): new for new, old in enumerate(keep)}
    meshes = tuple(
        MeshInfo(
            m.set_index,
            m.planet,
            m.kind,
            m.planet_angle_rad,
            remap[m.column],
            remap.get(m.tilt_column) if m.tilt_column is not None else None,
        )
        for m in b.meshes
    )

    def proj(A: FloatArray) -> FloatArray:
        return np.asarray(T.T @ A @ T, dtype=np.float64)

    return Assembly(
        variant=variant,
        dof_names=tuple(b.names),
        T=T,
        M=proj(np.diag(b.mass)),
        K_b=proj(b.K),
        V=V[:, keep],
        k_mean=np.asarray(b.col_k)[keep],
        K_static_excluded=proj(b.K_excl),
        G=proj(G),
        K_omega=proj(K_omega),
        load_force=T.T @ _load_force(b),
        gravity_sin=T.T @ g_sin,
        gravity_cos=T.T @ g_cos,
        meshes=meshes,
        column_scale=np.asarray(b.col_scale)[keep],
        column_mesh=np.asarray(b.col_mesh, dtype=int)[keep],
        mass_full=b.mass.copy(),
    )
