"""Newmark (average acceleration) time stepping with Newton–Raphson iterations, compiled.

The kernel of :mod:`epicycle.models.nonlinear.model`: M q̈ + C q̇ + K q + Σ g_m F_m(g_m·q) = T with
diagonal M, dense constant C and K, and mesh laws F_m(δ) that are each a tooth stiffness in series
with a Palmgren contact (front flank, backlash band, back flank). Average-acceleration Newmark
(Newmark 1959, β = 1/4, γ = 1/2) in the effective-stiffness form K̂ = 4M/h² + 2C/h + K, F̂ = T +
M(4q/h² + 4q̇/h + q̈) + C(2q/h + q̇); Newton–Raphson on R(q) = K̂q − F̂ + Σ g F(g·q) with the
consistent tangent K̂ + Σ g gᵀ dF/dδ (symmetric positive definite, solved by Cholesky), converged
when ‖R‖₂ ≤ rtol·(‖T‖₂ + Σ|F_m|·‖g_m‖₂), the external and mesh torque levels (Bathe, *Finite Element
Procedures*, 2014, §8.4, §9.5; not ‖F̂‖, which holds the large M·q/h² terms of the static deflection
and would loosen the test).

Speed (the bench model must run ≥ 20× real time at 20 kHz):

* The series law F/k_t + A·F^p = δ is, with F₀ = (k_t·A)^(1/(1−p)) and δ₀ = F₀/k_t, the single
  function u + u^p = x of u = F/F₀, x = δ/δ₀. Its root ψ(x) is tabulated once (cubic Hermite pieces,
  256 per binary octave of x, exact values and slopes at the nodes; error ≤ 1e-13 relative in force,
  ≤ 1e-10 in slope) and read by the float's exponent and mantissa, and F₀ is a vectorised power
  ahead of the loop: one evaluation costs ~7 ns against ~60 ns for the direct Halley solve (which
  stays for x outside the table and as an option). The tangent is the derivative of the same
  interpolant, so Newton keeps its quadratic convergence.
* Modified Newton (an option, off by default: less accurate where contact is lost, see
  :class:`~epicycle.models.nonlinear.model.NonlinearOptions`): the first correction of a step may
  reuse the last factorised tangent of the previous step when no tooth stiffness jumped (pairs
  entering or leaving contact), later corrections are full Newton; the convergence test is
  unchanged.
* ``fastmath`` reassociation and contraction only (no finite-math assumptions, so a NaN
  residual still fails the test).
* Small helpers are inlined and take scalars only (array arguments to compiled helpers cost
  reference counting larger than their work), nothing is allocated per step.

Tried and dropped: extrapolating predictors (constant or linearly extrapolated acceleration,
quadratic extrapolation of q) need more iterations than the Newmark predictor q + h·q̇ + h²q̈/4, as
the undamped high modes of average acceleration make q̈ alternate from step to step; a chord
method (tangent of the first correction kept for the step) converges too slowly after the first
correction; a mixed variant with the forces as global unknowns needs one more global iteration
where pairs enter or leave contact. Functions are written in the numba subset and compiled with
``numba.njit`` when numba is installed; they run as plain Python otherwise (slowly: the ``*_py``
originals are kept for tests and fallbacks).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from epicycle.jit import compiled
from epicycle.models.tooth.hertz import FORCE_EXPONENT

FloatArray = NDArray[np.float64]


def _jit(
    func: Callable[..., Any], *, inline: bool = False, fast: bool = False
) -> Callable[..., Any]:
    """``func`` compiled (:func:`epicycle.jit.compiled`), or ``func`` itself without numba.

    Inlining (at numba IR level) matters here: a call to a separately compiled function that
    takes arrays costs reference counting and call overhead larger than the helper itself.
    ``fast`` allows reassociation and FMA contraction (vectorised dot products, ~6 % on the
    step kernel; results change at round-off level only).
    """
    flags = frozenset({"reassoc", "contract"}) if fast else False
    kernel = compiled(func, inline=inline, fastmath=flags)
    return func if kernel is None else kernel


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


#: Table intervals per binary octave of x (relative spacing ≤ 1/256; interpolation error of ψ
#: ≤ 1e-13 relative, of ψ' ≤ 1e-10).
NODES_PER_OCTAVE = 256
#: Binary exponent of the table's first octave and the number of octaves: x ∈ [2^-64, 2^64).
TABLE_MIN_EXPONENT = -64
TABLE_OCTAVES = 128


def _normalised_roots(x: FloatArray) -> FloatArray:
    """Root u of u + u^p = x by Newton from a lower bound (monotone: concave in u)."""
    u = np.minimum(x / 2.0, (x / 2.0) ** (1.0 / FORCE_EXPONENT))
    for _ in range(100):
        step = (u + u**FORCE_EXPONENT - x) / (1.0 + FORCE_EXPONENT * u ** (FORCE_EXPONENT - 1.0))
        u = u - step
        if np.all(np.abs(step) <= 1e-16 * u):
            break
    return np.asarray(u)


@functools.cache
def normalised_law_table() -> FloatArray:
    """Cubic Hermite pieces of ψ, the root u of u + u^p = x (the normalised series law).

    With F₀ = (k_t·A)^(1/(1−p)) and δ₀ = F₀/k_t, the law F/k_t + A·F^p = δ becomes
    u + u^p = x for u = F/F₀, x = δ/δ₀: one function of one variable for every k_t and A
    (Palmgren 1959 contact in series with the tooth stiffness). Intervals are uniform inside
    each binary octave of x, so the lookup reads the interval and the position in it from the
    float's exponent and mantissa (``math.frexp``: no logarithm, no power). Row k holds c0…c3
    of ψ = Σ c_i s^i and s1…s3 of ψ' = s1 + s2·s + s3·s², s ∈ [0, 1) across the interval.
    Values and slopes at the nodes are exact to round-off, so the interpolant is C¹ (cubic
    Hermite; Fritsch & Carlson 1980).
    """
    e = np.arange(TABLE_MIN_EXPONENT, TABLE_MIN_EXPONENT + TABLE_OCTAVES, dtype=np.float64)
    m = 1.0 + np.arange(NODES_PER_OCTAVE + 1) / NODES_PER_OCTAVE
    x = m[None, :] * 2.0 ** e[:, None]  # (octaves, nodes incl. the next octave's first)
    u = _normalised_roots(x.ravel()).reshape(x.shape)
    du = 1.0 / (1.0 + FORCE_EXPONENT * u ** (FORCE_EXPONENT - 1.0))
    width = (2.0**e / NODES_PER_OCTAVE)[:, None]
    y0, y1 = u[:, :-1], u[:, 1:]
    d0, d1 = du[:, :-1] * width, du[:, 1:] * width
    c2 = 3.0 * (y1 - y0) - 2.0 * d0 - d1
    c3 = 2.0 * (y0 - y1) + d0 + d1
    rows = [y0, d0, c2, c3, d0 / width, 2.0 * c2 / width, 3.0 * c3 / width]
    table = np.stack([r.ravel() for r in rows], axis=1)
    table.flags.writeable = False  # shared by every run (cached)
    return table


def law_scales(kt: FloatArray, coeff: FloatArray, tabulated: bool) -> FloatArray:
    """F₀ = (k_t·A)^(1/(1−p)) (N), the force scale of the normalised law, at every step.

    Vectorised ahead of the step loop (SIMD power). All −1 (direct solve everywhere) when not
    ``tabulated``; 0 or inf where k_t·A = 0 or the power leaves the float range, which the
    kernel also solves directly (see :func:`_flank_row`).
    """
    if not tabulated:
        return np.full(kt.shape, -1.0)
    with np.errstate(over="ignore", under="ignore"):
        return np.asarray((kt * coeff) ** (1.0 / (1.0 - FORCE_EXPONENT)))


#: Largest step-to-step change of a tooth stiffness (relative) with which the first correction
#: of a step may use the previous step's factorised tangent (``reuse``).
REUSE_TOLERANCE = 0.03

#: Codes of :func:`_flank_row` for the flank laws that are not read from the table.
_ZERO, _LINEAR, _DIRECT = -1, -2, -3


def _flank_approach(delta: float, backlash: float, loss: bool) -> tuple[float, float]:
    """Approach u ≥ 0 of the flank in contact at transmission error δ, and the force sign.

    Front flank for δ ≥ 0; with contact loss, no contact (sign 0) inside the backlash band
    [−b, 0] and the back flank beyond −b; without it, the law acts symmetrically.
    """
    if delta >= 0.0:
        return delta, 1.0
    if not loss:
        return -delta, -1.0
    if delta >= -backlash:
        return 0.0, 0.0
    return -delta - backlash, -1.0


def _flank_row(approach: float, kt: float, coeff: float, f0: float) -> tuple[int, float]:
    """Row of :func:`normalised_law_table` and position s ∈ [0, 1) in it for approach u.

    Returns a negative code instead when the law is not read from the table: ``_ZERO`` (no
    contact), ``_LINEAR`` (no contact term: F = k_t·u), ``_DIRECT`` (F₀ ≤ 0 or x outside the
    table: solved by :func:`_hertz_law`). Scalars only, so that the compiled caller keeps the
    table access in its own loop (array arguments to small helpers cost reference counting).
    """
    if approach <= 0.0 or kt <= 0.0:
        return _ZERO, 0.0
    if coeff == 0.0:
        return _LINEAR, 0.0
    if f0 <= 0.0:
        return _DIRECT, 0.0
    m, e = math.frexp(approach * kt / f0)  # x = m·2^e, m ∈ [0.5, 1)
    octave = e - 1 - TABLE_MIN_EXPONENT
    if octave < 0 or octave >= TABLE_OCTAVES:
        return _DIRECT, 0.0
    t = (m - 0.5) * (2.0 * NODES_PER_OCTAVE)
    j = int(t)
    return octave * NODES_PER_OCTAVE + j, t - j


def _mesh_law_table_py(
    delta: float,
    kt: float,
    coeff: float,
    f0: float,
    backlash: float,
    guess: float,
    loss: bool,
    table: FloatArray,
) -> tuple[float, float]:
    """Mesh force and slope at δ with the flank law read from the table (reference form).

    The step kernel inlines this body (see :func:`_flank_row`); kept for tests.
    """
    approach, sign = _flank_approach(delta, backlash, loss)
    row, s = _flank_row(approach, kt, coeff, f0)
    if row >= 0:
        value = table[row, 0] + s * (table[row, 1] + s * (table[row, 2] + s * table[row, 3]))
        slope = table[row, 4] + s * (table[row, 5] + s * table[row, 6])
        return sign * f0 * value, kt * slope
    if row == _LINEAR:
        return sign * kt * approach, kt
    if row == _DIRECT:
        force, slope = _hertz_law(approach, kt, coeff, sign * guess)
        return sign * force, slope
    return 0.0, 0.0


def _healthy_mesh_tables_py(
    cycles: FloatArray,
    phases: FloatArray,
    kinds: NDArray[np.int64],
    tables: FloatArray,
    contact_ratios: FloatArray,
    per_count: FloatArray,
    kt: FloatArray,
    coeff: FloatArray,
) -> None:
    """Healthy k_t and A of every mesh (columns of ``kt``, ``coeff``) at every step.

    Mesh m is at cycle fraction u = frac(cycles + phases[m]); ``tables[kinds[m]]`` samples its
    tooth stiffness at j/N of a mesh cycle (linear interpolation, as ``np.interp(...,
    period=1)``); the pairs in contact are ⌊ε − u⌋ + 1 and ``per_count[m, c]`` is the Palmgren
    coefficient of c pairs.
    """
    size = tables.shape[1]
    for i in range(cycles.size):
        for m in range(phases.size):
            x = cycles[i] + phases[m]
            u = x - math.floor(x)
            t = u * size
            j = min(int(t), size - 1)
            w = t - j
            lo = tables[kinds[m], j]
            hi = tables[kinds[m], j + 1] if j + 1 < size else tables[kinds[m], 0]
            kt[i, m] = lo + w * (hi - lo)
            coeff[i, m] = per_count[m, int(math.floor(contact_ratios[m] - u) + 1.0)]


def _cholesky(a: FloatArray, inv_diag: FloatArray) -> None:
    """In-place Cholesky factor L (lower triangle of ``a``) and 1/L_jj, so solves multiply."""
    n = inv_diag.size
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        d = 1.0 / math.sqrt(s)
        inv_diag[j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s * d


def _cholesky_solve(a: FloatArray, inv_diag: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """Solve L Lᵀ x = b with the factor of :func:`_cholesky`."""
    n = b.size
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= a[i, k] * out[k]
        out[i] = s * inv_diag[i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= a[k, i] * out[k]
        out[i] = s * inv_diag[i]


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
    f0: FloatArray,
    table: FloatArray,
    backlash: FloatArray,
    loss: bool,
    state: FloatArray,
    rtol: float,
    max_iter: int,
    reuse: bool,
    out_x: FloatArray,
    out_acc: FloatArray,
    out_force: FloatArray,
    out_delta: FloatArray,
    out_iter: NDArray[np.int64],
    out_factor: NDArray[np.int64],
    trace_step: int,
    trace: FloatArray,
) -> int:
    """Integrate steps 1…; returns 0, or 1 + the index of the step that did not converge.

    Row i of the outputs is the state at time i·h (row 0: the initial state, with the loads of
    row i of ``rhs``, ``kt`` and ``coeff`` applied at step i). Where ``f0`` (the scales of
    :func:`law_scales`) is positive the flank laws are read from ``table``
    (:func:`normalised_law_table`), elsewhere solved directly. ``reuse`` False gives full
    Newton (the consistent tangent factorised at every correction); True makes the first
    correction of each step (after the first) use the last tangent factorised at the previous
    step, and full Newton afterwards. ``state`` (3, n) holds q, q̇, q̈ at the start and is
    updated in
    place; ``out_factor`` counts the factorisations per step; ``trace`` (max_iter+1, n+1)
    receives the iterates and relative residual norms of step ``trace_step``.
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
    inv_diag = np.zeros(n)
    gnorm = np.zeros(nm)
    outer = np.zeros((nm, 3, 3))  # g_m g_mᵀ on the mesh's three DOFs
    for m in range(nm):
        gnorm[m] = math.sqrt(coef[m, 0] ** 2 + coef[m, 1] ** 2 + coef[m, 2] ** 2)
        for j in range(3):
            for jj in range(3):
                outer[m, j, jj] = coef[m, j] * coef[m, jj]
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
        factorisations = 0
        stale = reuse and i > 1
        for m in range(nm):
            if abs(kt[i, m] - kt[i - 1, m]) > REUSE_TOLERANCE * kt[i, m]:
                stale = False
        for k in range(max_iter + 1):
            for m in range(nm):
                d = coef[m, 0] * xn[idx[m, 0]] + coef[m, 1] * xn[idx[m, 1]]
                d += coef[m, 2] * xn[idx[m, 2]]
                guess = f[m] + slope[m] * (d - delta[m])  # tangent prediction: 1 inner step
                delta[m] = d
                u, sign = _flank_approach(d, backlash[m], loss)
                ktm, f0m = kt[i, m], f0[i, m]
                row, t = _flank_row(u, ktm, coeff[i, m], f0m)
                if row >= 0:  # the table, read here (see _mesh_law_table_py)
                    value = table[row, 0] + t * (
                        table[row, 1] + t * (table[row, 2] + t * table[row, 3])
                    )
                    f[m] = sign * f0m * value
                    slope[m] = ktm * (table[row, 4] + t * (table[row, 5] + t * table[row, 6]))
                elif row == _LINEAR:
                    f[m], slope[m] = sign * ktm * u, ktm
                elif row == _DIRECT:
                    f[m], slope[m] = _hertz_law(u, ktm, coeff[i, m], sign * guess)
                    f[m] *= sign
                else:
                    f[m], slope[m] = 0.0, 0.0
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
            if not (k == 0 and stale):
                jac[:, :] = khat
                for m in range(nm):
                    for j in range(3):
                        for jj in range(3):
                            jac[idx[m, j], idx[m, jj]] += outer[m, j, jj] * slope[m]
                _cholesky(jac, inv_diag)
                factorisations += 1
            _cholesky_solve(jac, inv_diag, r, dx)
            for p in range(n):
                xn[p] -= dx[p]
        out_factor[i] = factorisations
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
healthy_mesh_tables = _jit(_healthy_mesh_tables_py)
mesh_law = _jit(_mesh_law_py)
_mesh_law = mesh_law
_flank_approach = _jit(_flank_approach, inline=True)
_flank_row = _jit(_flank_row, inline=True)
mesh_law_table = _jit(_mesh_law_table_py)
_cholesky = _jit(_cholesky, inline=True)
_cholesky_solve = _jit(_cholesky_solve, inline=True)
newmark_nr = _jit(_newmark_nr_py, fast=True)
