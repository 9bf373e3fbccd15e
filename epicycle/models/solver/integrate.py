"""Implicit Newmark integration of M q̈ + C q̇ + (K0 + V·diag(k(t) − k0)·Vᵀ) q = F(t).

Average-acceleration Newmark (γ = 1/2, β = 1/4; Newmark 1959, "A method of computation for
structural dynamics", J. Eng. Mech. Div. 85), unconditionally stable and energy-conserving for
linear undamped systems. The time-varying stiffness is a sum of rank-one springs along the
columns of V (any stiffness law, nothing here knows about gears): the effective matrix
A = K0 + a0·M + a1·C is inverted once and each step solves (A + V·D·Vᵀ) q = b exactly with
the Woodbury identity (Woodbury 1950; Hager 1989, SIAM Rev. 31)::

    q = y − Z·D·c,  y = A⁻¹b,  Z = A⁻¹V,  (I + VᵀZ·D)·c = Vᵀy,   D = diag(k(t) − k0)

an m × m solve per step (m = number of springs). When C is classical (Rayleigh, no
gyroscopic terms) the step runs in the modal coordinates of (K0, M), where A is diagonal and
y costs O(n), and the m × m system is the positive definite S⁻¹ + D (S = VᵀZ), whose LDLᵀ
factors do not depend on the state and are formed for a batch of steps ahead of the step
loop; otherwise in the physical coordinates with precomputed A⁻¹ products (pivoted LU). Uncoupled
blocks of the system (for spur gears the axial/tilting DOF are uncoupled from the in-plane
ones) are detected from the matrices' sparsity and a block with neither load nor initial
motion is skipped: it stays at rest exactly. The step loops are compiled with numba when it
is installed (an optional dependency); without it a numpy loop runs the same algebra.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from epicycle.errors import ModelError
from epicycle.models.solver.kernels import (
    BETA,
    GAMMA,
    LDL_BATCH,
    _woodbury_python,
    compiled,
    kernel,
)

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]

__all__ = [
    "BETA",
    "BLOCK_STEPS",
    "GAMMA",
    "LDL_BATCH",
    "MAX_CONDITION",
    "GainFn",
    "NewmarkSystem",
    "Response",
    "StiffnessFn",
    "blocks",
    "compiled",
    "kernel",
    "modal_form",
    "newmark",
    "newmark_direct",
    "rayleigh",
]

#: Steps handed to the compiled kernel per call (callbacks are evaluated per block).
BLOCK_STEPS = 8192
#: Largest condition number of S = VᵀA⁻¹V for the modal LDLᵀ kernel (else the dense one).
MAX_CONDITION = 1e10

StiffnessFn = Callable[[FloatArray], FloatArray]
"""times (s,) → column stiffness k(t) (len, m), N/m (or the array itself, n_steps × m)."""
GainFn = Callable[[FloatArray], FloatArray]
"""times (s,) → force gains g(t) (len, s); F(t) = F_shapes @ g(t)."""


@dataclass(frozen=True)
class Response:
    """Integrated outputs: ``displacement`` = q @ Wdᵀ, ``acceleration`` = q̈ @ Waᵀ per step."""

    times_s: FloatArray
    displacement: FloatArray
    acceleration: FloatArray
    stiffness: FloatArray


def modal_form(
    M: FloatArray, C: FloatArray, K0: FloatArray, tol: float = 1e-9
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """(Φ, λ, c) with ΦᵀMΦ = I, ΦᵀK0Φ = diag λ, ΦᵀCΦ = diag c, or ``None`` if C does not
    diagonalise (non-classical damping, gyroscopic terms) or K0 is not symmetric.

    Parameters
    ----------
    M : ndarray
        Mass matrix.
    C : ndarray
        Damping matrix.
    K0 : ndarray
        Mean stiffness matrix.
    tol : float
        Relative tolerance of the diagonality and symmetry checks.
    """
    if not np.allclose(K0, K0.T, rtol=0, atol=tol * np.abs(K0).max()):
        return None
    lam, phi = scipy.linalg.eigh(K0, M)
    Cm = phi.T @ C @ phi
    c = np.diag(Cm).copy()
    off = Cm - np.diag(c)
    if np.abs(off).max(initial=0.0) > tol * max(np.abs(c).max(initial=0.0), 1e-300):
        return None
    return phi, lam, c


def blocks(*matrices: FloatArray) -> list[NDArray[np.int_]]:
    """Index sets of the uncoupled blocks of a system given its (n×n or n×m) matrices."""
    n = matrices[0].shape[0]
    adj = np.zeros((n, n), dtype=bool)
    for A in matrices:
        nz = np.abs(A) > 0
        if A.shape[1] == n:
            adj |= nz | nz.T
        else:  # n × m coupling columns: DOF sharing a column are coupled
            adj |= (nz.astype(int) @ nz.T.astype(int)) > 0
    count, labels = connected_components(csr_matrix(adj), directed=False)
    return [np.flatnonzero(labels == c) for c in range(count)]


@dataclass(frozen=True)
class NewmarkSystem:
    """The constant part of a problem: M, C, K0 (holding V·diag(k0)·Vᵀ), V and k0."""

    M: FloatArray
    C: FloatArray
    K0: FloatArray
    V: FloatArray
    k0: FloatArray

    def initial_acceleration(
        self, q0: FloatArray, v0: FloatArray, f0: FloatArray, k: FloatArray
    ) -> FloatArray:
        """q̈(0) from the equation of motion at t = 0 with spring stiffness ``k``.

        Parameters
        ----------
        q0 : ndarray
            Initial displacements.
        v0 : ndarray
            Initial velocities.
        f0 : ndarray
            Force at t = 0.
        k : ndarray
            Spring stiffnesses at t = 0 (one per spring column).
        """
        K = self.K0 + (self.V * (k - self.k0)) @ self.V.T
        return np.asarray(np.linalg.solve(self.M, f0 - self.C @ v0 - K @ q0), dtype=np.float64)


def newmark(
    system: NewmarkSystem,
    *,
    dt_s: float,
    n_steps: int,
    q0: FloatArray,
    v0: FloatArray,
    stiffness: StiffnessFn | FloatArray,
    force_shapes: FloatArray,
    force_gains: GainFn | FloatArray,
    disp_outputs: FloatArray,
    acc_outputs: FloatArray,
    block_steps: int = BLOCK_STEPS,
    use_compiled: bool = True,
) -> Response:
    """Integrate from t = 0 (state q0, v0) for ``n_steps`` steps of ``dt_s``.

    Parameters
    ----------
    system : NewmarkSystem
        M, C, K0, V (n × m), k0 (m,).
    dt_s : float
        Time step, s.
    n_steps : int
        Number of steps; outputs are at t = dt, 2·dt, …, n_steps·dt.
    q0, v0 : ndarray (n,)
        Initial displacement and velocity.
    stiffness : callable or ndarray (n_steps, m)
        times (s,) → spring stiffness k(t) (len, m), N/m; or those values at every step.
    force_shapes : ndarray (n, s)
        Load shapes; F(t) = force_shapes @ force_gains(t).
    force_gains : callable or ndarray (n_steps + 1, s)
        times (s,) → gains (len, s); or the gains at t = 0, dt, …, n_steps·dt.
    disp_outputs, acc_outputs : ndarray (p, n), (r, n)
        Output rows applied to q and q̈.
    block_steps : int
        Steps per call of the compiled kernel (callbacks are evaluated per block).
    use_compiled : bool
        Use the numba kernel when available (False: the numpy step loop, the reference).

    Returns
    -------
    Response
        The outputs at every step.

    Raises
    ------
    ModelError
        When the response is not finite (an unstable or singular system).
    """
    times = np.asarray(dt_s * np.arange(1, n_steps + 1), dtype=np.float64)
    out_d = np.zeros((n_steps, disp_outputs.shape[0]))
    out_a = np.zeros((n_steps, acc_outputs.shape[0]))
    if callable(stiffness):
        k_all = np.zeros((n_steps, system.V.shape[1]))
        for start in range(0, n_steps, block_steps):
            t = times[start : start + block_steps]
            k_all[start : start + t.size] = stiffness(t)
    else:
        k_all = np.ascontiguousarray(stiffness, dtype=np.float64)
        if k_all.shape != (n_steps, system.V.shape[1]):
            raise ModelError(
                f"stiffness array has shape {k_all.shape}, expected {(n_steps, system.V.shape[1])}"
            )
    if not callable(force_gains) and np.shape(force_gains) != (n_steps + 1, force_shapes.shape[1]):
        raise ModelError(
            f"force gain array has shape {np.shape(force_gains)}, "
            f"expected {(n_steps + 1, force_shapes.shape[1])}"
        )
    active = _active_blocks(system, q0, v0, force_shapes)
    for idx, cols in active:
        _integrate_block(
            system,
            idx,
            cols,
            dt_s,
            q0,
            v0,
            k_all,
            times,
            force_shapes,
            force_gains,
            disp_outputs,
            acc_outputs,
            out_d,
            out_a,
            block_steps,
            use_compiled,
        )
    # one pass without temporaries: a NaN or ±inf anywhere makes the sum non-finite
    if not (np.isfinite(np.sum(out_d)) and np.isfinite(np.sum(out_a))):
        raise ModelError("Newmark integration produced non-finite values (singular system?)")
    return Response(times, out_d, out_a, k_all)


def _active_blocks(
    system: NewmarkSystem, q0: FloatArray, v0: FloatArray, force_shapes: FloatArray
) -> list[tuple[NDArray[np.int_], NDArray[np.int_]]]:
    """Uncoupled blocks that move (load or initial motion), with their spring columns."""
    out = []
    tol = 1e-13

    def nonzero(x: FloatArray, idx: NDArray[np.int_]) -> bool:
        return bool(np.any(np.abs(x[idx]) > tol * (np.abs(x).max() or 1.0)))

    for idx in blocks(system.M, system.C, system.K0, system.V):
        moving = nonzero(force_shapes, idx) or nonzero(q0, idx) or nonzero(v0, idx)
        if not moving:
            continue
        cols = np.flatnonzero(np.any(system.V[idx] != 0, axis=0))
        out.append((idx, cols))
    return out


def _integrate_block(
    system: NewmarkSystem,
    idx: NDArray[np.int_],
    cols: NDArray[np.int_],
    dt: float,
    q0: FloatArray,
    v0: FloatArray,
    k_all: FloatArray,
    times: FloatArray,
    force_shapes: FloatArray,
    force_gains: GainFn | FloatArray,
    Wd_full: FloatArray,
    Wa_full: FloatArray,
    out_d: FloatArray,
    out_a: FloatArray,
    block_steps: int,
    use_compiled: bool,
) -> None:
    ix = np.ix_(idx, idx)
    sub = NewmarkSystem(
        system.M[ix], system.C[ix], system.K0[ix], system.V[np.ix_(idx, cols)], system.k0[cols]
    )
    shapes = force_shapes[idx]
    k_start = k_all[0, cols] if len(cols) else sub.k0
    g0 = _initial_gains(force_gains)
    a_init = sub.initial_acceleration(q0[idx], v0[idx], shapes @ g0, k_start)
    state = np.vstack([q0[idx], v0[idx], a_init])
    Wd, Wa = Wd_full[:, idx], Wa_full[:, idx]
    step = _stepper(sub, cols, dt, shapes, state, Wd, Wa, use_compiled)
    for start in range(0, times.size, block_steps):
        stop = min(start + block_steps, times.size)
        gains = np.ascontiguousarray(_gains(force_gains, times, start, stop))
        step(k_all[start:stop], gains, out_d[start:stop], out_a[start:stop])


def _gains(
    force_gains: GainFn | FloatArray, times: FloatArray, start: int, stop: int
) -> FloatArray:
    """Force gains at steps start + 1 … stop (times[start:stop]) from a callable or an array."""
    if callable(force_gains):
        return np.asarray(force_gains(times[start:stop]), dtype=np.float64)
    return np.asarray(force_gains[start + 1 : stop + 1], dtype=np.float64)


def _initial_gains(force_gains: GainFn | FloatArray) -> FloatArray:
    """Force gains at t = 0."""
    if callable(force_gains):
        return np.asarray(force_gains(np.zeros(1))[0], dtype=np.float64)
    return np.asarray(force_gains[0], dtype=np.float64)


Stepper = Callable[[FloatArray, FloatArray, FloatArray, FloatArray], None]
"""(stiffness rows, gain rows, displacement outputs, acceleration outputs): advance the state
and add the block's outputs."""


def _stepper(
    sys_: NewmarkSystem,
    cols: NDArray[np.int_],
    dt: float,
    shapes: FloatArray,
    state: FloatArray,
    Wd: FloatArray,
    Wa: FloatArray,
    use_compiled: bool,
) -> Stepper:
    """A :data:`Stepper` that advances ``state`` in place (springs ``cols`` of the rows).

    Modal kernel when C and K0 diagonalise with M (O(n·m) per step), else the dense kernel,
    else (no numba, or ``use_compiled=False``) the numpy loop.
    """
    M, C, K0, V = sys_.M, sys_.C, sys_.K0, np.ascontiguousarray(sys_.V)
    form = modal_form(M, C, K0) if use_compiled else None
    modal_kernel = kernel("modal") if form is not None else None
    if form is not None and modal_kernel is not None:
        run = _modal_stepper(form, modal_kernel, sys_, cols, dt, shapes, state, Wd, Wa)
        if run is not None:
            return run
    A = K0 + M / (BETA * dt * dt) + C * (GAMMA / (BETA * dt))
    Ainv = np.asarray(np.linalg.inv(A), dtype=np.float64)
    Z = np.ascontiguousarray(Ainv @ V)
    S = V.T @ Z
    Vt = np.ascontiguousarray(V.T)
    Wd, Wa = np.ascontiguousarray(Wd), np.ascontiguousarray(Wa)
    dense = kernel("dense") if use_compiled else None
    a0, a1, a2 = 1 / (BETA * dt * dt), GAMMA / (BETA * dt), 1 / (BETA * dt)
    a3, a4, a5 = 1 / (2 * BETA) - 1, GAMMA / BETA - 1, dt * (GAMMA / (2 * BETA) - 1)
    Q, R, P = (Ainv @ (x * M + y * C) for x, y in ((a0, a1), (a2, a4), (a3, a5)))
    AF = np.ascontiguousarray(Ainv @ shapes)

    def run_dense(k_rows: FloatArray, gains: FloatArray, od: FloatArray, oa: FloatArray) -> None:
        dk = np.ascontiguousarray(k_rows[:, cols] - sys_.k0)
        dd, da = np.zeros((dk.shape[0], Wd.shape[0])), np.zeros((dk.shape[0], Wa.shape[0]))
        if dense is not None:
            dense(Q, R, P, AF, Vt, Z, S, dk, gains, state, dt, Wd, Wa, dd, da)
        else:
            F = np.ascontiguousarray(gains @ shapes.T)
            _woodbury_python(Ainv, M, C, V, Z, S, dk, F, state, dt, Wd, Wa, dd, da)
        od += dd
        oa += da

    return run_dense


def _deflection_rows(Wd: FloatArray, V: FloatArray) -> NDArray[np.int_]:
    """Index of the spring column equal to each output row (its deflection), else −1."""
    out = np.full(Wd.shape[0], -1, dtype=np.int64)
    for i, row in enumerate(Wd):
        hits = [j for j in range(V.shape[1]) if np.array_equal(row, V[:, j])]
        if hits:
            out[i] = hits[0]
    return out


def _modal_stepper(
    form: tuple[FloatArray, FloatArray, FloatArray],
    modal_kernel: Callable[..., None],
    sys_: NewmarkSystem,
    cols: NDArray[np.int_],
    dt: float,
    shapes: FloatArray,
    state: FloatArray,
    Wd: FloatArray,
    Wa: FloatArray,
) -> Stepper | None:
    """The modal kernel's stepper, or ``None`` when S = VᵀA⁻¹V is singular (dependent springs)."""
    phi, lam, c = form
    V = sys_.V
    inv_a = 1.0 / (lam + c * (GAMMA / (BETA * dt)) + 1.0 / (BETA * dt * dt))
    Vm = phi.T @ V
    Z = Vm * inv_a[:, None]
    S = np.ascontiguousarray(Vm.T @ Z)
    if V.shape[1] and np.linalg.cond(S) > MAX_CONDITION:
        return None
    Sinv = np.linalg.inv(S) if V.shape[1] else S.copy()
    Sinv = np.ascontiguousarray(0.5 * (Sinv + Sinv.T))
    Vmt, Zt = np.ascontiguousarray(Vm.T), np.ascontiguousarray(Z.T)
    AF = np.ascontiguousarray(phi.T @ shapes)
    d_cols = _deflection_rows(Wd, V)
    Wdm, Wam = np.ascontiguousarray(Wd @ phi), np.ascontiguousarray(Wa @ phi)
    mstate = np.ascontiguousarray(state @ (phi.T @ sys_.M).T)  # η = ΦᵀM q
    cols_c, k0 = np.ascontiguousarray(cols, dtype=np.int64), np.ascontiguousarray(sys_.k0)

    def run_modal(k_rows: FloatArray, gains: FloatArray, od: FloatArray, oa: FloatArray) -> None:
        rows = np.ascontiguousarray(k_rows)
        modal_kernel(
            inv_a, c, AF, Vmt, Zt, S, Sinv, rows, cols_c, k0, gains, mstate, dt, d_cols, Wdm,
            Wam, od, oa,
        )  # fmt: skip

    return run_modal


def newmark_direct(
    system: NewmarkSystem,
    *,
    dt_s: float,
    n_steps: int,
    q0: FloatArray,
    v0: FloatArray,
    stiffness: StiffnessFn,
    force_shapes: FloatArray,
    force_gains: GainFn,
) -> tuple[FloatArray, FloatArray]:
    """Obviously-correct reference: assemble and solve the full effective matrix every step.

    Returns q and q̈ at every step (n_steps × n). Used by the tests and the benchmark.

    Parameters
    ----------
    system : NewmarkSystem
        Mass, damping, mean stiffness and spring layout.
    dt_s : float
        Time step, s.
    n_steps : int
        Number of steps.
    q0, v0 : ndarray
        Initial displacements and velocities.
    stiffness : callable
        Spring stiffnesses at a step.
    force_shapes : ndarray
        Spatial shapes of the external forces (DOFs × forces).
    force_gains : callable
        Gain of each force shape at a step.
    """
    M, C, K0, V, k0 = system.M, system.C, system.K0, system.V, system.k0
    a0, a1 = 1.0 / (BETA * dt_s**2), GAMMA / (BETA * dt_s)
    times = np.asarray(dt_s * np.arange(1, n_steps + 1), dtype=np.float64)
    k_all = stiffness(times)
    F_all = force_gains(times) @ force_shapes.T
    q, v = q0.copy(), v0.copy()
    g0 = force_gains(np.zeros(1))[0]
    k_first = k_all[0] if n_steps else k0
    a = system.initial_acceleration(q, v, force_shapes @ g0, k_first)
    qs, accs = np.zeros((n_steps, q.size)), np.zeros((n_steps, q.size))
    for k in range(n_steps):
        K = K0 + (V * (k_all[k] - k0)) @ V.T
        b = F_all[k] + M @ (a0 * q + (1 / (BETA * dt_s)) * v + (1 / (2 * BETA) - 1) * a)
        b = b + C @ (a1 * q + (GAMMA / BETA - 1) * v + dt_s * (GAMMA / (2 * BETA) - 1) * a)
        q_new = np.linalg.solve(K + a0 * M + a1 * C, b)
        a_new = a0 * (q_new - q) - (1 / (BETA * dt_s)) * v - (1 / (2 * BETA) - 1) * a
        v = v + dt_s * ((1 - GAMMA) * a + GAMMA * a_new)
        q, a = q_new, a_new
        qs[k], accs[k] = q, a
    return qs, accs


def rayleigh(
    M: FloatArray, K: FloatArray, ratios: tuple[float, float], freqs_hz: tuple[float, float]
) -> FloatArray:
    """Rayleigh damping C = αM + βK with modal damping ``ratios`` at ``freqs_hz``.

    Solves ζ_i = α/(2ω_i) + β·ω_i/2 for the two targets (Chopra, *Dynamics of Structures*,
    2012, §11.4).

    Parameters
    ----------
    M : ndarray
        Mass matrix.
    K : ndarray
        Stiffness matrix.
    ratios : tuple of float
        Damping ratios ζ at the two target frequencies, 1.
    freqs_hz : tuple of float
        The two target frequencies, Hz.
    """
    w = 2 * np.pi * np.asarray(freqs_hz, dtype=float)
    if w[0] <= 0 or w[1] <= 0:
        raise ModelError(f"lpm.damping: target frequencies must be positive, got {freqs_hz}")
    if np.isclose(w[0], w[1]):
        alpha, beta = 0.0, 2 * ratios[0] / w[0]
    else:
        A = np.array([[1 / (2 * w[0]), w[0] / 2], [1 / (2 * w[1]), w[1] / 2]])
        alpha, beta = np.linalg.solve(A, np.asarray(ratios, dtype=float))
    return np.asarray(alpha * M + beta * K, dtype=np.float64)
