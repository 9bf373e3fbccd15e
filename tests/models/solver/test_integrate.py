"""Newmark/Woodbury integrator against analytic answers and the per-step direct solve."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.errors import ModelError
from epicycle.models.solver.integrate import (
    NewmarkSystem,
    blocks,
    modal_form,
    newmark,
    newmark_direct,
    rayleigh,
)


def _sdof(dt: float, t_end: float, use_compiled: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Undamped SDOF m=1, ω_n = 2π·10 under F0·sin(ωt) from rest; numeric and analytic x(t)."""
    wn, w, f0 = 2 * np.pi * 10.0, 2 * np.pi * 3.0, 5.0
    sys_ = NewmarkSystem(
        np.eye(1), np.zeros((1, 1)), np.array([[wn**2]]), np.zeros((1, 0)), np.zeros(0)
    )
    n = round(t_end / dt)
    resp = newmark(
        sys_, dt_s=dt, n_steps=n, q0=np.zeros(1), v0=np.zeros(1),
        stiffness=lambda t: np.zeros((t.size, 0)),
        force_shapes=np.ones((1, 1)), force_gains=lambda t: f0 * np.sin(w * t)[:, None],
        disp_outputs=np.eye(1), acc_outputs=np.eye(1), use_compiled=use_compiled,
    )  # fmt: skip
    t = resp.times_s
    exact = f0 / (wn**2 - w**2) * (np.sin(w * t) - (w / wn) * np.sin(wn * t))
    return resp.displacement[:, 0], exact


def test_sdof_matches_analytic_forced_response() -> None:
    x, exact = _sdof(1e-4, 1.0)
    assert np.max(np.abs(x - exact)) < 1e-3 * np.max(np.abs(exact))


def test_time_step_convergence_is_second_order() -> None:
    errors = []
    for dt in (2e-3, 1e-3, 5e-4):
        x, exact = _sdof(dt, 1.0)
        errors.append(np.max(np.abs(x - exact)))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.6 < r < 4.4 for r in ratios), ratios


def test_numpy_loop_equals_compiled_kernel() -> None:
    x1, _ = _sdof(1e-3, 0.2, use_compiled=True)
    x2, _ = _sdof(1e-3, 0.2, use_compiled=False)
    np.testing.assert_allclose(x1, x2, rtol=0, atol=1e-12 * np.abs(x2).max())


def _random_system(seed: int, gyro: bool = False) -> tuple[NewmarkSystem, np.ndarray]:
    rng = np.random.default_rng(seed)
    n, m = 6, 3
    M = np.diag(rng.uniform(0.5, 2.0, n))
    L = rng.normal(size=(n, n))
    Kb = L @ L.T + n * np.eye(n)
    V = rng.normal(size=(n, m))
    k0 = rng.uniform(1.0, 3.0, m)
    K0 = Kb + (V * k0) @ V.T
    C = rayleigh(M, K0, (0.02, 0.03), (0.1, 1.0))
    if gyro:
        G = rng.normal(size=(n, n))
        C = C + 0.05 * (G - G.T)
    return NewmarkSystem(M, C, K0, V, k0), k0


@pytest.mark.parametrize("gyro", [False, True])
def test_woodbury_step_equals_direct_solve(gyro: bool) -> None:
    sys_, k0 = _random_system(1, gyro)
    n = sys_.M.shape[0]
    rng = np.random.default_rng(2)
    phases = rng.uniform(0, 2 * np.pi, k0.size)

    def stiffness(t: np.ndarray) -> np.ndarray:
        square = np.sign(np.sin(2 * np.pi * 0.7 * t[:, None] + phases))
        return k0 * (1.0 + 0.4 * square + 0.1 * np.cos(3.1 * t[:, None]))

    shapes = rng.normal(size=(n, 2))

    def gains(t: np.ndarray) -> np.ndarray:
        return np.column_stack([np.sin(1.3 * t), np.ones_like(t)])

    q0, v0 = rng.normal(size=n), rng.normal(size=n)
    kw = dict(
        dt_s=0.05,
        n_steps=400,
        q0=q0,
        v0=v0,
        stiffness=stiffness,
        force_shapes=shapes,
        force_gains=gains,
    )
    fast = newmark(sys_, disp_outputs=np.eye(n), acc_outputs=np.eye(n), **kw)  # type: ignore[arg-type]
    q_ref, a_ref = newmark_direct(sys_, **kw)  # type: ignore[arg-type]
    assert (modal_form(sys_.M, sys_.C, sys_.K0) is None) == gyro
    np.testing.assert_allclose(fast.displacement, q_ref, rtol=0, atol=1e-10 * np.abs(q_ref).max())
    np.testing.assert_allclose(fast.acceleration, a_ref, rtol=0, atol=1e-10 * np.abs(a_ref).max())


def test_energy_is_conserved_without_damping() -> None:
    rng = np.random.default_rng(3)
    n = 4
    M = np.diag(rng.uniform(0.5, 2.0, n))
    L = rng.normal(size=(n, n))
    K = L @ L.T + np.eye(n)
    sys_ = NewmarkSystem(M, np.zeros((n, n)), K, np.zeros((n, 0)), np.zeros(0))
    q0, v0 = rng.normal(size=n), rng.normal(size=n)
    dt, steps = 0.01, 5000
    resp = newmark(
        sys_, dt_s=dt, n_steps=steps, q0=q0, v0=v0, stiffness=lambda t: np.zeros((t.size, 0)),
        force_shapes=np.zeros((n, 1)), force_gains=lambda t: np.zeros((t.size, 1)),
        disp_outputs=np.eye(n), acc_outputs=np.eye(n),
    )  # fmt: skip
    a = np.vstack([np.linalg.solve(M, -K @ q0), resp.acceleration])
    v = v0 + np.cumsum(0.5 * dt * (a[1:] + a[:-1]), axis=0)
    q = resp.displacement
    energy = 0.5 * np.einsum("ij,jk,ik->i", v, M, v) + 0.5 * np.einsum("ij,jk,ik->i", q, K, q)
    e0 = 0.5 * v0 @ M @ v0 + 0.5 * q0 @ K @ q0
    assert np.max(np.abs(energy - e0)) < 1e-10 * e0


def test_rayleigh_hits_both_target_ratios() -> None:
    M = np.diag([1.0, 2.0, 0.5])
    K = np.array([[4.0, -1.0, 0.0], [-1.0, 3.0, -1.0], [0.0, -1.0, 2.0]]) * 1e6
    lam = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    f = np.sqrt(lam) / (2 * np.pi)
    C = rayleigh(M, K, (0.02, 0.03), (f[0], f[2]))
    form = modal_form(M, C, K)
    assert form is not None
    _, lam_m, c = form
    zeta = c / (2 * np.sqrt(lam_m))
    assert zeta[0] == pytest.approx(0.02, rel=1e-9)
    assert zeta[2] == pytest.approx(0.03, rel=1e-9)
    with pytest.raises(ModelError):
        rayleigh(M, K, (0.02, 0.03), (0.0, 1.0))


def test_uncoupled_blocks_are_found_and_resting_block_stays_still() -> None:
    M = np.eye(4)
    K = np.diag([1.0, 2.0, 3.0, 4.0])
    K[0, 1] = K[1, 0] = -0.5
    V = np.zeros((4, 1))
    V[2, 0] = 1.0
    V[3, 0] = -1.0
    found = sorted(tuple(b) for b in blocks(M, K, V))
    assert found == [(0, 1), (2, 3)]
    sys_ = NewmarkSystem(M, 0.01 * K, K + np.outer(V, V), V, np.ones(1))
    resp = newmark(
        sys_, dt_s=0.01, n_steps=50, q0=np.array([1.0, 0.0, 0.0, 0.0]), v0=np.zeros(4),
        stiffness=lambda t: 1.0 + 0.5 * np.sin(t)[:, None], force_shapes=np.zeros((4, 1)),
        force_gains=lambda t: np.zeros((t.size, 1)), disp_outputs=np.eye(4), acc_outputs=np.eye(4),
    )  # fmt: skip
    assert np.all(resp.displacement[:, 2:] == 0.0)
    assert np.abs(resp.displacement[:, 1]).max() > 1e-3


def test_bad_stiffness_array_shape_is_rejected() -> None:
    sys_, _ = _random_system(4)
    with pytest.raises(ModelError, match="shape"):
        newmark(
            sys_, dt_s=0.1, n_steps=3, q0=np.zeros(6), v0=np.zeros(6), stiffness=np.zeros((2, 3)),
            force_shapes=np.zeros((6, 1)), force_gains=lambda t: np.zeros((t.size, 1)),
            disp_outputs=np.eye(6), acc_outputs=np.eye(6),
        )  # fmt: skip


@pytest.mark.parametrize(("variant", "bench"), [("planar", False), ("3d", True)])
def test_lpm_fast_path_equals_direct_newmark(variant: str, bench: bool) -> None:
    """The real assembly (time-varying meshes, sun crack, gravity) through both integrators."""
    from epicycle.config import load_config
    from epicycle.models.lpm.assembly import mesh_force_per_nm
    from epicycle.models.lpm.defects import defects_for
    from epicycle.models.lpm.mesh import build_laws
    from epicycle.models.lpm.simulate import (
        build_model,
        mesh_stiffness,
        nominal_motion,
        static_load_shape,
        system_matrices,
    )  # fmt: skip
    from epicycle.models.scenarios import build_scenario
    from epicycle.resources import config_path

    cfg = load_config(config_path("cantabria_b2b.toml"))
    model = build_model(cfg, variant=variant, bench=bench)  # type: ignore[arg-type]
    fs, n = 20480.0, 300
    grid = (np.arange(n + 1) - 1.0) / fs
    scen = build_scenario(
        "run-up", grid, speed_rpm=None, rpm_from=600.0, rpm_to=1500.0, load_nm=300.0,
        default_rpm=1500.0,
    )  # fmt: skip
    motion = nominal_motion(model, scen)
    laws = dict(build_laws(model.params, model.facts, 600.0 * mesh_force_per_nm(model.params)))
    k_grid = mesh_stiffness(model, motion, laws, defects_for("sun-crack", 2.0))  # type: ignore[arg-type]
    system, K = system_matrices(model, scen, fs)
    q0, shape = static_load_shape(model.assembly, K)
    shapes = np.column_stack([shape, model.assembly.gravity_sin])
    dt = 1 / fs

    def gains(t: np.ndarray) -> np.ndarray:
        i = np.rint(t / dt).astype(int)
        return np.column_stack([motion.load_nm[i], np.sin(motion.carrier_rad[i])])

    kw = dict(
        dt_s=dt,
        n_steps=n,
        q0=300.0 * q0,
        v0=np.zeros(q0.size),
        force_shapes=shapes,
        force_gains=gains,
    )
    eye = np.eye(q0.size)
    fast = newmark(system, stiffness=k_grid[1:], disp_outputs=eye, acc_outputs=eye, **kw)  # type: ignore[arg-type]
    ref_q, ref_a = newmark_direct(
        system, stiffness=lambda t: k_grid[np.rint(t / dt).astype(int)], **kw
    )  # type: ignore[arg-type]
    np.testing.assert_allclose(fast.displacement, ref_q, rtol=0, atol=1e-10 * np.abs(ref_q).max())
    np.testing.assert_allclose(fast.acceleration, ref_a, rtol=0, atol=1e-9 * np.abs(ref_a).max())


@pytest.mark.parametrize("gyro", [False, True])
def test_numpy_woodbury_loop_equals_compiled_kernels(gyro: bool) -> None:
    sys_, k0 = _random_system(5, gyro)
    n = sys_.M.shape[0]
    rng = np.random.default_rng(6)
    lag = np.arange(k0.size)
    kw = dict(
        dt_s=0.05, n_steps=200, q0=rng.normal(size=n), v0=np.zeros(n),
        stiffness=lambda t: k0 * (1.0 + 0.3 * np.sign(np.sin(2.0 * t[:, None] + lag))),
        force_shapes=rng.normal(size=(n, 1)), force_gains=lambda t: np.cos(t)[:, None],
        disp_outputs=np.eye(n), acc_outputs=np.eye(n),
    )  # fmt: skip
    fast = newmark(sys_, **kw)  # type: ignore[arg-type]
    slow = newmark(sys_, use_compiled=False, **kw)  # type: ignore[arg-type]
    scale = np.abs(slow.displacement).max()
    np.testing.assert_allclose(fast.displacement, slow.displacement, rtol=0, atol=1e-10 * scale)
