"""Newmark (average acceleration) time stepping with Newton–Raphson iterations, compiled.

The kernel of :mod:`epicycle.models.nonlinear`: M q̈ + C q̇ + K q + Σ g_m F_m(g_m·q) = T with
diagonal M, dense constant C and K, and mesh laws F_m(δ) that are each a tooth stiffness in series
with a Palmgren contact (front flank, backlash band, back flank). Average-acceleration Newmark
(Newmark 1959, β = 1/4, γ = 1/2) in the effective-stiffness form K̂ = 4M/h² + 2C/h + K, F̂ = T +
M(4q/h² + 4q̇/h + q̈) + C(2q/h + q̇); full Newton–Raphson on R(q) = K̂q − F̂ + Σ g F(g·q) with the
consistent tangent K̂ + Σ g gᵀ dF/dδ (symmetric positive definite, solved by Cholesky), converged
when ‖R‖₂ ≤ rtol·(‖T‖₂ + Σ|F_m|·‖g_m‖₂), the external and mesh torque levels (Bathe, *Finite Element
Procedures*, 2014, §8.4, §9.5; not ‖F̂‖, which holds the large M·q/h² terms of the static deflection
and would loosen the test). Each mesh law F(δ) is solved to round-off by its own scalar Newton
iteration started from the tangent prediction (monotone by concavity of the series law), so the
global tangent is exact. A mixed variant with the forces as global unknowns (one power per mesh and
iteration, no inner loop) was measured: it needs one more global iteration at the steps where a
tooth pair enters or leaves contact and ran ~20 % slower. Functions are written in the numba subset
and compiled with ``numba.njit`` when numba is installed; they run as plain Python otherwise
(slowly: the ``*_py`` originals are kept for tests and fallbacks).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from epicycle.models.hertz import FORCE_EXPONENT

FloatArray = NDArray[np.float64]


def _jit(func: Callable[..., Any]) -> Callable[..., Any]:
    try:
        numba = importlib.import_module("numba")
    except ImportError:  # pragma: no cover - numba is an optional accelerator
        return func
    compiled: Callable[..., Any] = numba.njit(cache=True)(func)
    return compiled


# --------------------------------------------------------------------------- kernel


def _hertz_law(delta: float, kt: float, coeff: float, guess: float) -> tuple[float, float]:
    """Solve F/k_t + A·F^p = δ by Halley's method from ``guess``; returns F and dF/dδ.

    Cubic convergence: from the tangent-predicted guess one step usually leaves an error of
    order (step/F)³·F, so a step below 1e-5·F is accepted without re-evaluating the power (the
    returned slope then uses a first-order update of F^p; it only enters the tangent).
    """
    if delta <= 0.0 or kt <= 0.0:
        return 0.0, 0.0
    if coeff == 0.0:
        return kt * delta, kt
    c = 1.0 / kt
    f = guess if 0.0 < guess < kt * delta else kt * delta
    fp = f**FORCE_EXPONENT
    for _ in range(80):
        g = c * f + coeff * fp - delta
        d1 = c + FORCE_EXPONENT * coeff * fp / f
        if abs(g) <= 1e-15 * delta:
            return f, 1.0 / d1
        d2 = FORCE_EXPONENT * (FORCE_EXPONENT - 1.0) * coeff * fp / (f * f)
        den = 2.0 * d1 * d1 - g * d2
        step = 2.0 * g * d1 / den if den > d1 * d1 else g / d1
        f_new = max(f - step, 1e-12 * kt * delta)
        if abs(step) <= 1e-5 * f:
            fp_new = fp * (1.0 + FORCE_EXPONENT * (f_new - f) / f)
            return f_new, 1.0 / (c + FORCE_EXPONENT * coeff * fp_new / f_new)
        f = f_new
        fp = f**FORCE_EXPONENT
    return f, 1.0 / (c + FORCE_EXPONENT * coeff * fp / f)


def _mesh_law_py(
    delta: float, kt: float, coeff: float, backlash: float, guess: float, loss: bool
) -> tuple[float, float]:
    """Mesh force and slope at transmission error δ (front flank, backlash, back flank)."""
    if delta >= 0.0:
        return _hertz_law(delta, kt, coeff, guess)
    if not loss:
        f, s = _hertz_law(-delta, kt, coeff, -guess)
        return -f, s
    if delta >= -backlash:
        return 0.0, 0.0
    f, s = _hertz_law(-delta - backlash, kt, coeff, -guess)
    return -f, s


def _cholesky_solve(a: FloatArray, b: FloatArray, out: FloatArray) -> None:
    n = b.size
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        a[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / a[j, j]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= a[i, k] * out[k]
        out[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= a[k, i] * out[k]
        out[i] = s / a[i, i]


def _newmark_nr_py(  # noqa: C901 - one tight numeric loop, kept together for the compiler
    khat: FloatArray,
    cmat: FloatArray,
    mdiag: FloatArray,
    h: float,
    rhs: FloatArray,
    idx: NDArray[np.int64],
    coef: FloatArray,
    kt: FloatArray,
    coeff: FloatArray,
    backlash: FloatArray,
    loss: bool,
    state: FloatArray,
    rtol: float,
    max_iter: int,
    out_x: FloatArray,
    out_acc: FloatArray,
    out_force: FloatArray,
    out_delta: FloatArray,
    out_iter: NDArray[np.int64],
    trace_step: int,
    trace: FloatArray,
) -> int:
    """Integrate steps 1…; returns 0, or 1 + the index of the step that did not converge.

    Row i of the outputs is the state at time i·h (row 0: the initial state, with the loads of
    row i of ``rhs``, ``kt`` and ``coeff`` applied at step i). ``state`` (3, n) holds q, q̇, q̈
    at the start and is updated in place; ``trace`` (max_iter+1, n+1) receives the iterates
    and relative residual norms of step ``trace_step``.
    """
    n = mdiag.size
    nm = idx.shape[0]
    c4, c2 = 4.0 / (h * h), 2.0 / h
    x, v, a = state[0].copy(), state[1].copy(), state[2].copy()
    f = np.zeros(nm)
    slope = np.zeros(nm)
    delta = np.zeros(nm)
    fhat, tmp, r, dx, xn = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    jac = np.zeros((n, n))
    gnorm = np.zeros(nm)
    for m in range(nm):
        gnorm[m] = math.sqrt(coef[m, 0] ** 2 + coef[m, 1] ** 2 + coef[m, 2] ** 2)
    for m in range(nm):  # row 0 is the initial state
        d = coef[m, 0] * x[idx[m, 0]] + coef[m, 1] * x[idx[m, 1]] + coef[m, 2] * x[idx[m, 2]]
        f[m], slope[m] = _mesh_law(d, kt[0, m], coeff[0, m], backlash[m], 0.0, loss)
        out_force[0, m] = f[m]
        out_delta[0, m] = d
    for p in range(n):
        out_x[0, p] = x[p]
        out_acc[0, p] = a[p]
    for i in range(1, rhs.shape[0]):
        for p in range(n):
            tmp[p] = c2 * x[p] + v[p]
        for p in range(n):
            s = rhs[i, p] + mdiag[p] * (c4 * x[p] + 2.0 * c2 * v[p] + a[p])
            for q in range(n):
                s += cmat[p, q] * tmp[q]
            fhat[p] = s
            xn[p] = x[p] + h * v[p] + 0.25 * h * h * a[p]
        load = 1e-300
        for p in range(n):
            load += rhs[i, p] * rhs[i, p]
        load = math.sqrt(load)
        done = False
        for k in range(max_iter + 1):
            for m in range(nm):
                d = coef[m, 0] * xn[idx[m, 0]] + coef[m, 1] * xn[idx[m, 1]]
                d += coef[m, 2] * xn[idx[m, 2]]
                guess = f[m] + slope[m] * (d - delta[m])  # tangent prediction: 1 inner step
                delta[m] = d
                f[m], slope[m] = _mesh_law(d, kt[i, m], coeff[i, m], backlash[m], guess, loss)
            for p in range(n):
                s = -fhat[p]
                for q in range(n):
                    s += khat[p, q] * xn[q]
                r[p] = s
            for m in range(nm):
                for j in range(3):
                    r[idx[m, j]] += coef[m, j] * f[m]
            res = 0.0
            for p in range(n):
                res += r[p] * r[p]
            scale = load
            for m in range(nm):
                scale += abs(f[m]) * gnorm[m]
            res = math.sqrt(res) / scale
            if i == trace_step:
                trace[k, :n] = xn
                trace[k, n] = res
            if res <= rtol:
                out_iter[i] = k
                done = True
                break
            if k == max_iter:
                break
            jac[:, :] = khat
            for m in range(nm):
                for j in range(3):
                    for jj in range(3):
                        jac[idx[m, j], idx[m, jj]] += coef[m, j] * coef[m, jj] * slope[m]
            _cholesky_solve(jac, r, dx)
            for p in range(n):
                xn[p] -= dx[p]
        if not done:
            state[0], state[1], state[2] = x, v, a
            return i + 1
        for p in range(n):
            anew = c4 * (xn[p] - x[p]) - 2.0 * c2 * v[p] - a[p]
            v[p] = c2 * (xn[p] - x[p]) - v[p]
            a[p] = anew
            x[p] = xn[p]
            out_x[i, p] = xn[p]
            out_acc[i, p] = anew
        for m in range(nm):
            out_force[i, m] = f[m]
            out_delta[i, m] = delta[m]
    state[0], state[1], state[2] = x, v, a
    return 0


_hertz_law = _jit(_hertz_law)
mesh_law = _jit(_mesh_law_py)
_mesh_law = mesh_law
_cholesky_solve = _jit(_cholesky_solve)
newmark_nr = _jit(_newmark_nr_py)
