"""The compiled fast paths of the LPM against their obviously-correct numpy references."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from epicycle.config import load_config
from epicycle.models.lpm.assembly import mesh_force_per_nm
from epicycle.models.lpm.defects import defects_for
from epicycle.models.lpm.mesh import build_laws
from epicycle.models.lpm.simulate import (
    build_model,
    mesh_stiffness,
    nominal_motion,
    reference_load_nm,
    static_load_shape,
    system_matrices,
)
from epicycle.models.scenarios import build_scenario
from epicycle.models.sensor import ring_sensor_channel
from epicycle.models.solver.integrate import NewmarkSystem, compiled, kernel, newmark
from epicycle.resources import config_path

FS = 20480.0
needs_numba = pytest.mark.skipif(kernel("modal") is None, reason="numba is not installed")


def _lpm(variant: str, bench: bool, regime: str, n: int, harmonics: int | None = None) -> Any:
    cfg = load_config(config_path("cantabria_b2b.toml"))
    model = build_model(cfg, variant=variant, bench=bench)  # type: ignore[arg-type]
    grid = np.asarray((np.arange(n + 1) - 1.0) / FS, dtype=np.float64)
    scen = build_scenario(
        regime, grid, speed_rpm=1500.0, rpm_from=300.0, rpm_to=1500.0, load_nm=300.0,
        default_rpm=1500.0, load_period_s=0.2,
    )  # fmt: skip
    ref = reference_load_nm(cfg) * mesh_force_per_nm(model.params)
    laws = dict(build_laws(model.params, model.facts, ref, harmonics=harmonics))
    return model, scen, nominal_motion(model, scen), laws


@needs_numba
@pytest.mark.parametrize(
    ("variant", "bench", "regime", "fault", "gravity"),
    [
        ("planar", False, "stationary", "sun-crack", True),
        ("3d", True, "variable-load", "planet-spall+sun-crack", True),
        ("3d", True, "run-up", "ring-spall", False),
    ],
)
def test_compiled_stiffness_grid_equals_numpy_laws(
    variant: str, bench: bool, regime: str, fault: str, gravity: bool
) -> None:
    """One compiled pass over all meshes = each law's step average, defects, gravity (numpy)."""
    model, _, motion, laws = _lpm(variant, bench, regime, 6000)
    defects = defects_for(fault, 1.5)
    fast = mesh_stiffness(model, motion, laws, defects, gravity=gravity)
    slow = mesh_stiffness(model, motion, laws, defects, gravity=gravity, use_compiled=False)
    np.testing.assert_allclose(fast, slow, rtol=1e-14, atol=0)
    # the defects and the load steps really are in the grid (the comparison is not vacuous)
    clean = mesh_stiffness(model, motion, laws, (), gravity=gravity)
    assert np.abs(clean - fast).max() > 0.1 * np.abs(clean).mean()
    if regime == "variable-load":
        assert np.ptp(motion.load_nm) > 0.9 * 300.0


def test_smooth_laws_take_the_numpy_path() -> None:
    model, _, motion, laws = _lpm("planar", False, "stationary", 500, harmonics=6)
    fast = mesh_stiffness(model, motion, laws, defects_for("sun-crack"))
    slow = mesh_stiffness(model, motion, laws, defects_for("sun-crack"), use_compiled=False)
    np.testing.assert_array_equal(fast, slow)


@pytest.mark.parametrize(
    ("use_compiled", "offset"), [(True, None), (False, None), (True, 0.0), (True, 0.7)]
)
def test_ring_sensor_channel_equals_a_sample_loop(use_compiled: bool, offset: float | None) -> None:
    """Window-weighted dynamic planet forces plus the rigid ring motion, against a plain loop.

    ``offset`` given: the compiled pass reads cos/sin of θ = carrier + offset (no sin/cos calls).
    """
    rng = np.random.default_rng(4)
    n, planets = 400, np.radians([60.0, 180.0, 300.0])
    k = rng.uniform(3e8, 5e8, size=(n, 3))
    delta = rng.normal(2e-6, 1e-7, size=(n, 3))
    load, per_nm = rng.uniform(200.0, 400.0, n), np.array([2.9, 3.1, 3.0])
    carrier = np.linspace(-1.0, 9.0, n)
    ring = rng.normal(size=(n, 3))
    angle, mass, alpha = 1.3, 28.1, 0.43
    theta = carrier + (offset or 0.0)
    trig = None if offset is None else (np.cos(theta), np.sin(theta), offset)
    got = ring_sensor_channel(
        k[:, ::1], delta, load, per_nm, planets, carrier, angle, mass, alpha, ring,
        carrier_trig=trig, use_compiled=use_compiled,
    )  # fmt: skip
    want = np.zeros(n)
    for t in range(n):
        for j, p in enumerate(planets):
            phi = (carrier[t] + p - angle + np.pi) % (2 * np.pi) - np.pi
            if abs(phi) < np.pi / 3:
                force = k[t, j] * delta[t, j] - load[t] * per_nm[j]
                want[t] += 0.5 * (1 + np.cos(3 * phi)) * force * np.cos(alpha) / mass
        local = angle - carrier[t]
        want[t] += -ring[t, 0] * np.sin(local) + ring[t, 1] * np.cos(local) + ring[t, 2]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    assert np.std(got - ring[:, 2]) > 1.0  # the mesh forces contribute


def _python(fn: Any) -> Any:
    """The interpreted function behind a numba dispatcher (or the function itself)."""
    return getattr(fn, "py_func", fn)


@pytest.mark.parametrize("interpreted", [True, False])
def test_batched_ldl_equals_numpy_solve_and_flags_indefinite_matrices(interpreted: bool) -> None:
    """Factors of H_t = S⁻¹ + diag(d_t) for a batch of steps, then one solve per step."""
    import epicycle.models.solver.kernels as kernels

    if not interpreted and kernel("modal") is None:
        pytest.skip("numba is not installed")
    factor, apply = kernels._ldl_factor_steps, kernels._ldl_apply
    if interpreted:
        factor, apply = _python(factor), _python(apply)
    rng = np.random.default_rng(3)
    for m in (1, 6, 12):
        L = rng.normal(size=(m, m))
        Sinv = L @ L.T + 0.1 * np.eye(m)
        d = rng.uniform(-0.05, 2.0, size=(m, 5))
        F, inv_d = np.empty((m, m, 8)), np.empty((m, 8))
        factor(Sinv, d, F, inv_d, np.empty(8))
        for t in range(d.shape[1]):
            w = rng.normal(size=m)
            x = w.copy()
            apply(F, inv_d, t, x)
            np.testing.assert_allclose(x, np.linalg.solve(Sinv + np.diag(d[:, t]), w), rtol=1e-9)
    F, inv_d = np.empty((2, 2, 1)), np.empty((2, 1))
    factor(np.array([[1.0, 2.0], [2.0, 1.0]]), np.zeros((2, 1)), F, inv_d, np.empty(1))
    x = np.ones(2)
    apply(F, inv_d, 0, x)  # eigenvalues 3 and −1: not positive definite
    assert np.isnan(x).all()


def _lpm_problem(variant: str, bench: bool) -> tuple[NewmarkSystem, dict[str, Any], np.ndarray]:
    """A short LPM run-up with a sun crack: system, newmark keywords, gain array."""
    model, scen, motion, laws = _lpm(variant, bench, "run-up", 400)
    k_grid = mesh_stiffness(model, motion, laws, defects_for("sun-crack", 2.0))
    system, K = system_matrices(model, scen, FS)
    q0, shape = static_load_shape(model.assembly, K)
    asm = model.assembly
    shapes = np.column_stack([shape, asm.gravity_sin, asm.gravity_cos])
    gains = np.column_stack([motion.load_nm, np.sin(motion.carrier_rad), motion.carrier_cos])
    # outputs: two spring deflections (read from Vᵀq in the kernel), one general row, ring rows
    rows = np.vstack([asm.V[:, 0], asm.V[:, 3], asm.M[0] + asm.V[:, 1]])
    kw = dict(
        dt_s=1 / FS, n_steps=400, q0=300.0 * q0, v0=np.zeros(q0.size), stiffness=k_grid[1:],
        force_shapes=shapes, disp_outputs=rows, acc_outputs=np.eye(q0.size)[:5],
    )  # fmt: skip
    return system, kw, gains


@pytest.mark.parametrize(("variant", "bench"), [("planar", False), ("3d", True)])
def test_modal_kernel_equals_the_numpy_loop_on_the_lpm(variant: str, bench: bool) -> None:
    """Compiled modal LDLᵀ kernel (array gains) = numpy step loop (callable gains)."""
    system, kw, gains = _lpm_problem(variant, bench)
    dt = kw["dt_s"]
    fast = newmark(system, force_gains=gains, **kw)
    slow = newmark(
        system, force_gains=lambda t: gains[np.rint(t / dt).astype(int)], use_compiled=False, **kw
    )
    for a, b in ((fast.displacement, slow.displacement), (fast.acceleration, slow.acceleration)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())
        assert np.abs(b).max() > 0


def test_gain_array_shape_is_checked() -> None:
    system, kw, gains = _lpm_problem("planar", False)
    from epicycle.errors import ModelError

    with pytest.raises(ModelError, match="force gain array"):
        newmark(system, force_gains=gains[1:], **kw)


def test_compiled_helper_returns_none_or_a_working_kernel() -> None:
    fn = compiled(_fill_ones)
    out = np.zeros(3)
    if fn is None:
        pytest.skip("numba is not installed")
    fn(out)
    np.testing.assert_array_equal(out, 1.0)


def _fill_ones(out: np.ndarray) -> None:
    for i in range(out.shape[0]):
        out[i] = 1.0


@pytest.mark.parametrize(
    ("ppr", "joint_error_rev", "missing", "edge"),
    [(130, 0.0, 0, "rising"), (60, 0.002, 2, "falling"), (36, -0.004, 1, "rising")],
)
def test_compiled_tacho_equals_numpy_pulses(
    ppr: int, joint_error_rev: float, missing: int, edge: str
) -> None:
    from epicycle.models.sensor import tacho_pulses

    rng = np.random.default_rng(1)
    angle = np.cumsum(rng.uniform(0.0, 0.003, 50_000)) - 3.0  # negative angles too
    kw = dict(joint_error_rev=joint_error_rev, missing_pulses=missing, edge=edge)
    fast = tacho_pulses(angle, ppr, **kw)  # type: ignore[arg-type]
    slow = tacho_pulses(angle, ppr, use_compiled=False, **kw)  # type: ignore[arg-type]
    np.testing.assert_array_equal(fast, slow)
    assert 0.3 < fast.mean() / 5.0 < 0.7  # pulses, not a constant


@pytest.mark.parametrize("use_compiled", [True, False])
def test_mesh_torque_equals_a_sample_loop(use_compiled: bool) -> None:
    """Σ_j k_j·δ_j·r on strided views (the sun columns of the stiffness grid)."""
    from epicycle.models.sensor import mesh_torque

    rng = np.random.default_rng(8)
    k, delta = rng.uniform(3e8, 5e8, size=(300, 6)), rng.normal(2e-6, 1e-7, size=(300, 6))
    got = mesh_torque(k[:, ::2], delta[:, 1::2], 0.0307, use_compiled=use_compiled)
    want = [sum(k[t, 2 * j] * delta[t, 2 * j + 1] for j in range(3)) * 0.0307 for t in range(300)]
    np.testing.assert_allclose(got, want, rtol=1e-13)


@pytest.mark.parametrize("block_steps", [100, 8192])
def test_modal_kernel_across_blocks_equals_direct_newmark(block_steps: int) -> None:
    """The modal kernel called in blocks (state carried, LDLᵀ batches cut mid-block) and read
    through spring-deflection rows = the per-step full solve."""
    from epicycle.models.solver.integrate import newmark_direct

    system, kw, gains = _lpm_problem("planar", False)
    dt = kw["dt_s"]
    fast = newmark(system, force_gains=gains, block_steps=block_steps, **kw)
    q, acc = newmark_direct(
        system, dt_s=dt, n_steps=kw["n_steps"], q0=kw["q0"], v0=kw["v0"],
        stiffness=lambda t: kw["stiffness"][np.rint(t / dt).astype(int) - 1],
        force_shapes=kw["force_shapes"], force_gains=lambda t: gains[np.rint(t / dt).astype(int)],
    )  # fmt: skip
    want_d, want_a = q @ kw["disp_outputs"].T, acc @ kw["acc_outputs"].T
    np.testing.assert_allclose(fast.displacement, want_d, rtol=0, atol=1e-9 * np.abs(want_d).max())
    np.testing.assert_allclose(fast.acceleration, want_a, rtol=0, atol=1e-9 * np.abs(want_a).max())
    assert np.ptp(fast.displacement[:, 0]) > 1e-3 * np.abs(fast.displacement[:, 0]).max()


def test_motion_after_keeps_the_computed_carrier_trig() -> None:
    _, _, motion, _ = _lpm("planar", False, "run-up", 300)
    cos = motion.carrier_cos
    cut = motion.after(10)
    assert np.shares_memory(cut.__dict__["carrier_cos"], cos)  # kept, not recomputed
    assert "carrier_sin" not in cut.__dict__
    np.testing.assert_array_equal(cut.carrier_cos, cos[10:])
    np.testing.assert_array_equal(cut.carrier_sin, np.sin(motion.carrier_rad[10:]))
    np.testing.assert_array_equal(cut.mesh_cycles, motion.mesh_cycles[10:])
