"""Compiled step kernels of the Newmark/Woodbury integrator (:mod:`.integrate`).

The algebra of one average-acceleration Newmark step (Newmark 1959, J. Eng. Mech. Div. 85)
with the Woodbury update of the time-varying springs (Woodbury 1950; Hager 1989, SIAM Rev. 31),
written as explicit loops for numba: the numpy fallback loop, the dense kernel (physical
coordinates, pivoted elimination) and the modal LDLᵀ kernel (classical damping; factors of a
batch of steps formed together, Golub & Van Loan 2013, §4.1). ``compiled`` is the numba helper
of the other element-wise LPM loops (stiffness grid, sensor window, tacho). numba is optional:
without it :func:`kernel` and :func:`compiled` return ``None`` and the numpy paths run.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from epicycle.jit import compiled

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]

GAMMA, BETA = 0.5, 0.25
#: Steps whose capacitance matrices the modal kernel factorises together (SIMD over steps).
LDL_BATCH = 128


def _woodbury_python(
    Ainv: FloatArray,
    M: FloatArray,
    C: FloatArray,
    V: FloatArray,
    Z: FloatArray,
    S: FloatArray,
    dk: FloatArray,
    F: FloatArray,
    state: FloatArray,
    dt: float,
    Wd: FloatArray,
    Wa: FloatArray,
    out_d: FloatArray,
    out_a: FloatArray,
) -> None:
    """Numpy step loop (the fallback without numba; same algebra as the compiled kernels)."""
    a0 = 1.0 / (BETA * dt * dt)
    a1 = GAMMA / (BETA * dt)
    a2 = 1.0 / (BETA * dt)
    a3 = 1.0 / (2.0 * BETA) - 1.0
    a4 = GAMMA / BETA - 1.0
    a5 = dt * (GAMMA / (2.0 * BETA) - 1.0)
    n = M.shape[0]
    m = V.shape[1]
    q = state[0].copy()
    v = state[1].copy()
    a = state[2].copy()
    eye = np.eye(m)
    for k in range(F.shape[0]):
        b = F[k] + M @ (a0 * q + a2 * v + a3 * a) + C @ (a1 * q + a4 * v + a5 * a)
        y = Ainv @ b
        if m > 0:
            d = dk[k]
            c = np.linalg.solve(eye + S * d, V.T @ y)
            q_new = y - Z @ (d * c)
        else:
            q_new = y
        a_new = a0 * (q_new - q) - a2 * v - a3 * a
        v = v + dt * ((1.0 - GAMMA) * a + GAMMA * a_new)
        q = q_new
        a = a_new
        out_d[k] = Wd @ q
        out_a[k] = Wa @ a
    state[0, :n] = q
    state[1, :n] = v
    state[2, :n] = a


def _matvec(A: FloatArray, x: FloatArray, out: FloatArray) -> None:
    """Out = A·x (explicit loops, for the compiled kernels)."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc


def _woodbury_correct(
    y: FloatArray,
    Vt: FloatArray,
    Z: FloatArray,
    S: FloatArray,
    d: FloatArray,
    r: FloatArray,
    B: FloatArray,
) -> None:
    """Y ← y − Z·D·c with (I + S·D)·c = Vᵀy, D = diag(d) (the Woodbury step, in place)."""
    m = Vt.shape[0]
    _matvec(Vt, y, r)
    for i in range(m):
        for j in range(m):
            B[i, j] = S[i, j] * d[j]
        B[i, i] += 1.0
    _solve_inplace(B, r, m)
    for i in range(m):
        r[i] *= d[i]
    for i in range(y.shape[0]):
        acc = 0.0
        for j in range(m):
            acc += Z[i, j] * r[j]
        y[i] -= acc


def _newmark_update(
    q: FloatArray, v: FloatArray, a: FloatArray, q_new: FloatArray, dt: float
) -> None:
    """Average-acceleration update of (q, v, a) to the new displacement, in place."""
    a0 = 1.0 / (BETA * dt * dt)
    a2 = 1.0 / (BETA * dt)
    a3 = 1.0 / (2.0 * BETA) - 1.0
    for i in range(q.shape[0]):
        a_new = a0 * (q_new[i] - q[i]) - a2 * v[i] - a3 * a[i]
        v[i] += dt * ((1.0 - GAMMA) * a[i] + GAMMA * a_new)
        q[i] = q_new[i]
        a[i] = a_new


def _woodbury_loops(
    Q: FloatArray,
    R: FloatArray,
    P: FloatArray,
    AF: FloatArray,
    Vt: FloatArray,
    Z: FloatArray,
    S: FloatArray,
    dk: FloatArray,
    G: FloatArray,
    state: FloatArray,
    dt: float,
    Wd: FloatArray,
    Wa: FloatArray,
    out_d: FloatArray,
    out_a: FloatArray,
) -> None:
    """Dense step kernel for numba (same algebra as :func:`_woodbury_python`).

    y = A⁻¹b is formed as Q·q + R·v + P·a + (A⁻¹F_shapes)·g with the precomputed products
    Q = A⁻¹(a0·M + a1·C), R = A⁻¹(a2·M + a4·C), P = A⁻¹(a3·M + a5·C).
    """
    n, m = Q.shape[0], Vt.shape[0]
    q, v, a = state[0], state[1], state[2]
    y, t1, t2, t3, t4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    r, B = np.empty(m), np.empty((m, m))
    for k in range(dk.shape[0]):
        _matvec(Q, q, t1)
        _matvec(R, v, t2)
        _matvec(P, a, t3)
        _matvec(AF, G[k], t4)
        for i in range(n):
            y[i] = t1[i] + t2[i] + t3[i] + t4[i]
        _woodbury_correct(y, Vt, Z, S, dk[k], r, B)
        _newmark_update(q, v, a, y, dt)
        _matvec(Wd, q, out_d[k])
        _matvec(Wa, a, out_a[k])


def _ldl_factor_steps(
    Sinv: FloatArray,
    d: FloatArray,
    F: FloatArray,
    inv_d: FloatArray,
    f: FloatArray,
) -> None:
    """LDLᵀ factors of H_t = S⁻¹ + diag(d[:, t]) for a batch of steps t (Golub & Van Loan 2013,
    *Matrix Computations*, §4.1).

    H_t does not depend on the state, so the factorisations of a batch are independent and
    run with the step index innermost (``F`` is m × m × batch, the factor in the upper
    triangle, ``inv_d`` m × batch holds 1/D_jj): SIMD across steps instead of a chain of
    dependent divisions in every step. A non-positive pivot (an effective matrix that is not
    positive definite) gives NaN, which :func:`newmark` reports as a
    :class:`~epicycle.errors.ModelError`.
    """
    m, nb = Sinv.shape[0], d.shape[1]
    for i in range(m):
        for k in range(i, m):
            for t in range(nb):
                F[i, k, t] = Sinv[i, k] + (d[i, t] if k == i else 0.0)
    for j in range(m):
        for t in range(nb):
            piv = F[j, j, t]
            inv_d[j, t] = 1.0 / piv if piv > 0.0 else np.nan
        for i in range(j + 1, m):
            for t in range(nb):
                f[t] = F[j, i, t] * inv_d[j, t]
            for k in range(i, m):
                for t in range(nb):
                    F[i, k, t] -= f[t] * F[j, k, t]


def _ldl_apply(F: FloatArray, inv_d: FloatArray, t: int, w: FloatArray) -> None:
    """Solve H_t·x = w in place with the factors of :func:`_ldl_factor_steps` (batch slot t)."""
    m = w.shape[0]
    for j in range(m):  # L·z = w with L[i, j] = F[j, i]/D_jj
        f = w[j] * inv_d[j, t]
        for i in range(j + 1, m):
            w[i] -= F[j, i, t] * f
    for j in range(m - 1, -1, -1):  # D·Lᵀ·x = z
        acc = w[j]
        for i in range(j + 1, m):
            acc -= F[j, i, t] * w[i]
        w[j] = acc * inv_d[j, t]


def _modal_coefficients(
    inv_a: FloatArray, damp: FloatArray, AF: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per-mode predictor factors A⁻¹(a0 + a1·c), A⁻¹(a2 + a4·c), A⁻¹(a3 + a5·c) and the load
    shapes A⁻¹ΦᵀF transposed (s × n), in fresh arrays (LLVM then knows they alias nothing).
    """
    a0, a1, a2 = 1.0 / (BETA * dt * dt), GAMMA / (BETA * dt), 1.0 / (BETA * dt)
    a3, a4, a5 = 1.0 / (2.0 * BETA) - 1.0, GAMMA / BETA - 1.0, dt * (GAMMA / (2.0 * BETA) - 1.0)
    n, ns = AF.shape[0], AF.shape[1]
    cq, cv, ca, AFt = np.empty(n), np.empty(n), np.empty(n), np.empty((ns, n))
    for i in range(n):
        cq[i] = (a0 + damp[i] * a1) * inv_a[i]
        cv[i] = (a2 + damp[i] * a4) * inv_a[i]
        ca[i] = (a3 + damp[i] * a5) * inv_a[i]
        for s in range(ns):
            AFt[s, i] = AF[i, s] * inv_a[i]
    return cq, cv, ca, AFt


def _modal_predictor(
    y: FloatArray,
    q: FloatArray,
    v: FloatArray,
    a: FloatArray,
    cq: FloatArray,
    cv: FloatArray,
    ca: FloatArray,
    AFt: FloatArray,
    G: FloatArray,
    k: int,
) -> None:
    """Y = A⁻¹b of modal step k (A, M = I and C diagonal): c_q·q + c_v·v + c_a·a + Σ_s g_s·f_s.

    The loops run along the modes, so they vectorise (see :func:`_modal_coefficients`).
    """
    n = y.shape[0]
    for i in range(n):
        y[i] = cq[i] * q[i] + cv[i] * v[i] + ca[i] * a[i]
    for s in range(AFt.shape[0]):
        gs = G[k, s]
        for i in range(n):
            y[i] += AFt[s, i] * gs


def _modal_correct(
    y: FloatArray, w: FloatArray, d: FloatArray, t: int, Zt: FloatArray, e: FloatArray
) -> None:
    """Y ← y − Z·e with e = D·c (c = ``w``, solved by :func:`_ldl_apply`; batch slot t)."""
    for j in range(w.shape[0]):
        ej = w[j] * d[j, t]
        e[j] = ej
        for i in range(y.shape[0]):
            y[i] -= Zt[j, i] * ej


def _spring_outputs(
    out_d: FloatArray,
    k: int,
    d_cols: NDArray[np.int_],
    r: FloatArray,
    S: FloatArray,
    e: FloatArray,
) -> None:
    """Add the spring-deflection outputs of step k: Vᵀq = r − S·e (rows with ``d_cols`` ≥ 0)."""
    for i in range(d_cols.shape[0]):
        c = d_cols[i]
        if c >= 0:
            acc = r[c]
            for j in range(S.shape[1]):
                acc -= S[c, j] * e[j]
            out_d[k, i] += acc


def _state_outputs(
    out_d: FloatArray,
    out_a: FloatArray,
    k: int,
    d_cols: NDArray[np.int_],
    Wd: FloatArray,
    Wa: FloatArray,
    q: FloatArray,
    a: FloatArray,
) -> None:
    """Add Wa·q̈ and the displacement rows that are not spring columns (Wd·q) of step k."""
    for i in range(Wa.shape[0]):
        acc = 0.0
        for j in range(Wa.shape[1]):
            acc += Wa[i, j] * a[j]
        out_a[k, i] += acc
    for i in range(d_cols.shape[0]):
        if d_cols[i] < 0:
            acc = 0.0
            for j in range(Wd.shape[1]):
                acc += Wd[i, j] * q[j]
            out_d[k, i] += acc


def _batch_drops(
    k_rows: FloatArray,
    cols: NDArray[np.int_],
    k0: FloatArray,
    start: int,
    stop: int,
    d: FloatArray,
) -> None:
    """d[j, t] = k(start + t)[cols[j]] − k0[j]: the stiffness changes of a batch of steps."""
    for j in range(cols.shape[0]):
        for t in range(stop - start):
            d[j, t] = k_rows[start + t, cols[j]] - k0[j]


def _woodbury_modal(
    inv_a: FloatArray,
    damp: FloatArray,
    AF: FloatArray,
    Vt: FloatArray,
    Zt: FloatArray,
    S: FloatArray,
    Sinv: FloatArray,
    k_rows: FloatArray,
    cols: NDArray[np.int_],
    k0: FloatArray,
    G: FloatArray,
    state: FloatArray,
    dt: float,
    d_cols: NDArray[np.int_],
    Wd: FloatArray,
    Wa: FloatArray,
    out_d: FloatArray,
    out_a: FloatArray,
) -> None:
    """Step kernel in modal coordinates, where M = I and C, K0 are diagonal (``damp``, …).

    A is diagonal (``inv_a`` = 1/A), so y = A⁻¹b costs O(n). With S = VᵀA⁻¹V invertible,
    (I + S·D)·c = Vᵀy is S·(S⁻¹ + D)·c = Vᵀy, and S⁻¹ + D is positive definite exactly when
    the effective matrix A + V·D·Vᵀ is (congruence with the Cholesky factor of S): an LDLᵀ
    solve without pivoting; H_t does not depend on the state, so the factors of a batch of
    steps are formed ahead of the step loop (:func:`_ldl_factor_steps`). Displacement output
    rows that are spring columns (``d_cols[i]`` ≥ 0) are read from the spring deflections
    Vᵀq = Vᵀy − S·D·c (O(m)), the others (``d_cols[i]`` < 0) from ``Wd``·q. The spring
    stiffness of step k is ``k_rows[k, cols]`` (D = that − ``k0``); the outputs are added to
    ``out_d``, ``out_a``. The helpers (inlined) loop along the modes on arrays allocated here
    or 1-D views made once: per-step views and 2-D coefficient tables cost ≈ 1.5× here.
    """
    n, m = inv_a.shape[0], Vt.shape[0]
    q, v, a = state[0], state[1], state[2]
    cq, cv, ca, AFt = _modal_coefficients(inv_a, damp, AF, dt)
    y, r, w, e = np.empty(n), np.empty(m), np.empty(m), np.empty(m)
    nb = LDL_BATCH
    d, F, inv_d, f = np.empty((m, nb)), np.empty((m, m, nb)), np.empty((m, nb)), np.empty(nb)
    for start in range(0, k_rows.shape[0], nb):
        stop = min(start + nb, k_rows.shape[0])
        _batch_drops(k_rows, cols, k0, start, stop, d)
        _ldl_factor_steps(Sinv, d[:, : stop - start], F, inv_d, f)
        for k in range(start, stop):
            _modal_predictor(y, q, v, a, cq, cv, ca, AFt, G, k)
            _matvec(Vt, y, r)
            _matvec(Sinv, r, w)
            _ldl_apply(F, inv_d, k - start, w)
            _modal_correct(y, w, d, k - start, Zt, e)
            _spring_outputs(out_d, k, d_cols, r, S, e)
            _newmark_update(q, v, a, y, dt)
            _state_outputs(out_d, out_a, k, d_cols, Wd, Wa, q, a)


def _solve_inplace(B: FloatArray, r: FloatArray, m: int) -> None:
    """Solve B·x = r in place (x in r) by Gaussian elimination with partial pivoting."""
    for c in range(m):
        p = c
        for i in range(c + 1, m):
            if abs(B[i, c]) > abs(B[p, c]):
                p = i
        if p != c:
            for j in range(m):
                B[c, j], B[p, j] = B[p, j], B[c, j]
            r[c], r[p] = r[p], r[c]
        _eliminate(B, r, c, m)
    for c in range(m - 1, -1, -1):
        acc = r[c]
        for j in range(c + 1, m):
            acc -= B[c, j] * r[j]
        r[c] = acc / B[c, c]


def _eliminate(B: FloatArray, r: FloatArray, c: int, m: int) -> None:
    """Eliminate column ``c`` below the pivot row."""
    for i in range(c + 1, m):
        f = B[i, c] / B[c, c]
        for j in range(c, m):
            B[i, j] -= f * B[c, j]
        r[i] -= f * r[c]


#: LLVM fast-math flags of the step kernels: reassociation only (no NaN/inf shortcuts).
FAST = frozenset({"reassoc", "contract", "arcp"})
_KERNEL_HELPERS = (
    "_matvec",
    "_newmark_update",
    "_solve_inplace",
    "_eliminate",
    "_woodbury_correct",
    "_modal_coefficients",
    "_modal_predictor",
    "_ldl_factor_steps",
    "_ldl_apply",
    "_modal_correct",
    "_spring_outputs",
    "_state_outputs",
    "_batch_drops",
)


def _compiled_kernels() -> dict[str, Callable[..., None]]:
    # the helpers are inlined in numba's IR: a call per step with array arguments costs the
    # modal kernel ≈ 25 %; fastmath lets LLVM vectorise the reductions (reassociation only)
    module = globals()
    helpers = tuple(module[name] for name in _KERNEL_HELPERS)
    out = {}
    for kind, fn in (("dense", _woodbury_loops), ("modal", _woodbury_modal)):
        kern = compiled(fn, helpers=helpers, fastmath=FAST, inline_helpers=True)
        if kern is None:
            log.info("numba is not installed: Newmark runs the numpy step loop (slower)")
            return {}
        out[kind] = kern
    return out


_KERNELS: list[dict[str, Callable[..., None]]] = []


def kernel(kind: str) -> Callable[..., None] | None:
    """Compiled step kernel ``"dense"`` or ``"modal"``, ``None`` without numba."""
    if not _KERNELS:
        _KERNELS.append(_compiled_kernels())
    return _KERNELS[0].get(kind)
