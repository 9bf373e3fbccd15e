"""Local-path planet averages: planet separation immune to rigid-body ring motion.

McFadden's windowed separation (:mod:`epicycle.pipeline.tsa.averages`) assumes the sensor hears a
planet only while it passes. :func:`local_planet_averages` fits, per planet-tooth bin, the
pass window together with the carrier orders of the rigid-body ring motion, so a fault on one
planet is credited to that planet only (see the function's docstring for the model).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epicycle.core import AngleSignal, FloatArray
from epicycle.errors import SignalError
from epicycle.jit import compiled
from epicycle.kinematics import PlanetaryStage
from epicycle.pipeline.tsa.averages import (
    SeparationSettings,
    SyncAverage,
    _bin_offset,
    _check_carrier,
    _fill_empty,
    default_samples_per_tooth,
    default_width_rev,
    mesh_per_carrier_rev,
    pass_angles_rev,
    pass_window,
    tooth_grid,
)
from epicycle.pipeline.tsa.sideband_lines import RIGID_RING_ORDERS

#: Smallest acceptable reciprocal condition number of a bin's normal matrix (below: no data).
MIN_BIN_RCOND = 1e-8


@dataclass(frozen=True, eq=False)
class _NormalEquations:
    """Per carrier revolution and planet-1 bin: Gram matrices, right-hand sides, Σx²."""

    gram: FloatArray  # (revs, bins, p, p)
    rhs: FloatArray  # (revs, bins, p)
    xx: FloatArray  # (revs, bins)


def _regressors(
    grid: FloatArray, centres: FloatArray, width: float, window: str, orders: int
) -> FloatArray:
    """Rows: each planet's pass window, then 1, cos 2πmθ, sin 2πmθ for m = 1 … ``orders``."""
    rows = [pass_window(np.mod(grid - c + 0.5, 1.0) - 0.5, width, window) for c in centres]
    rows.append(np.ones_like(grid))
    for m in range(1, orders + 1):
        rows += [np.cos(2 * np.pi * m * grid), np.sin(2 * np.pi * m * grid)]
    return np.asarray(rows, dtype=np.float64)


def _normal_equations(
    x2d: FloatArray, first_bins: NDArray[np.int_], regs: FloatArray, n_bins: int
) -> _NormalEquations:
    """Accumulate the least-squares normal equations of every (revolution, bin) cell.

    ``first_bins`` are the bins of the first revolution's samples; revolution r's are shifted
    by r·(samples per rev) mod ``n_bins`` while the regressors repeat, so the Gram matrices
    of one revolution, rolled, serve them all.
    """
    n_revs, per_rev = x2d.shape
    p = regs.shape[0]
    shift = per_rev % n_bins
    gram0 = np.empty((n_bins, p, p))
    for i in range(p):
        for j in range(i, p):
            gram0[:, i, j] = gram0[:, j, i] = np.bincount(first_bins, regs[i] * regs[j], n_bins)
    rows = (np.arange(n_revs) * shift) % n_bins
    take = (np.arange(n_bins)[None, :] - rows[:, None]) % n_bins  # roll of each revolution
    flat = np.arange(n_revs)[:, None] * n_bins + (first_bins[None, :] + rows[:, None]) % n_bins
    flat = flat.ravel()
    size = n_revs * n_bins
    x = x2d.ravel()
    tiled = np.tile(regs, (1, n_revs))
    rhs = np.stack([np.bincount(flat, tiled[i] * x, size) for i in range(p)], axis=1)
    xx = np.asarray(np.bincount(flat, x * x, size), dtype=np.float64)
    return _NormalEquations(
        gram0[take],
        np.asarray(rhs, dtype=np.float64).reshape(n_revs, n_bins, p),
        xx.reshape(n_revs, n_bins),
    )


def _cholesky_solve(gram: FloatArray, rhs: FloatArray) -> FloatArray:
    """Coefficients of many small normal equations at once (NaN where G is near singular).

    The compiled per-cell kernel (:func:`_cells_solve_py`) when numba is installed, else
    :func:`_cholesky_solve_numpy` (same factorisation and singularity test).
    """
    kernel = _cells_kernel()
    if kernel is None:
        return _cholesky_solve_numpy(gram, rhs)
    p = rhs.shape[-1]
    out = np.empty(rhs.shape)
    kernel(
        np.ascontiguousarray(gram.reshape(-1, p, p), dtype=np.float64),
        np.ascontiguousarray(rhs.reshape(-1, p), dtype=np.float64),
        MIN_BIN_RCOND,
        out.reshape(-1, p),
    )
    return out


def _cells_solve_py(gram: FloatArray, rhs: FloatArray, rcond: float, out: FloatArray) -> None:
    """Cholesky solve of each cell's p×p system into ``out`` (NaN rows where singular)."""
    cells, p = rhs.shape
    low = np.empty((p, p))
    y = np.empty(p)
    for c in range(cells):
        if _cell_cholesky(gram[c], rcond, low):
            _cell_substitute(low, rhs[c], y, out[c])
        else:
            out[c, :] = np.nan


def _cell_cholesky(g: FloatArray, rcond: float, low: FloatArray) -> bool:
    """Lower Cholesky factor of ``g`` into ``low``; False when a pivot ≤ rcond·max diag."""
    p = g.shape[0]
    top = 0.0
    for j in range(p):
        top = max(top, g[j, j])
    if top <= 0.0:
        return False
    for j in range(p):
        d = g[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if d <= rcond * top:
            return False
        low[j, j] = np.sqrt(d)
        for i in range(j + 1, p):
            v = g[i, j]
            for k in range(j):
                v -= low[i, k] * low[j, k]
            low[i, j] = v / low[j, j]
    return True


def _cell_substitute(low: FloatArray, b: FloatArray, y: FloatArray, x: FloatArray) -> None:
    """X = (L Lᵀ)⁻¹ b by forward and back substitution (``y`` is scratch)."""
    p = b.shape[0]
    for i in range(p):
        v = b[i]
        for k in range(i):
            v -= low[i, k] * y[k]
        y[i] = v / low[i, i]
    for i in range(p - 1, -1, -1):
        v = y[i]
        for k in range(i + 1, p):
            v -= low[k, i] * x[k]
        x[i] = v / low[i, i]


def _cells_kernel() -> Callable[..., None] | None:
    """The compiled :func:`_cells_solve_py`, or ``None`` without numba (compiled once)."""
    return compiled(_cells_solve_py, helpers=(_cell_cholesky, _cell_substitute))


def _cholesky_solve_numpy(gram: FloatArray, rhs: FloatArray) -> FloatArray:
    """:func:`_cholesky_solve` in numpy.

    A column-by-column Cholesky factorisation vectorised over the cells, cells on the last
    (contiguous) axis (p ≤ ~8 unknowns, thousands of cells: far faster than batched LAPACK
    calls); a cell is singular when a pivot falls below :data:`MIN_BIN_RCOND` times its
    largest diagonal entry.
    """
    shape, p = rhs.shape, rhs.shape[-1]
    g = np.ascontiguousarray(np.moveaxis(gram.reshape(-1, p, p), 0, -1))  # (p, p, cells)
    b = np.ascontiguousarray(rhs.reshape(-1, p).T)  # (p, cells)
    diag = np.array([g[j, j] for j in range(p)])
    tol = MIN_BIN_RCOND * diag.max(axis=0)
    ok = tol > 0
    low = np.zeros_like(g)
    for j in range(p):
        d = g[j, j] - sum((low[j, k] ** 2 for k in range(j)), np.zeros_like(tol))
        ok &= d > tol
        low[j, j] = np.sqrt(np.where(ok, d, 1.0))
        for i in range(j + 1, p):
            dot = sum((low[i, k] * low[j, k] for k in range(j)), np.zeros_like(tol))
            low[i, j] = (g[i, j] - dot) / low[j, j]
    y = np.zeros_like(b)
    for i in range(p):
        y[i] = (b[i] - sum((low[i, k] * y[k] for k in range(i)), np.zeros_like(tol))) / low[i, i]
    x = np.zeros_like(b)
    for i in reversed(range(p)):
        dot = sum((low[k, i] * x[k] for k in range(i + 1, p)), np.zeros_like(tol))
        x[i] = (y[i] - dot) / low[i, i]
    return np.where(ok[None, :], x, np.nan).T.reshape(shape)


def _solve(gram: FloatArray, rhs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Least-squares coefficients of each cell and the diagonal of G⁻¹ (NaN where singular)."""
    coef = _cholesky_solve(gram, rhs)
    diag = np.full(rhs.shape, np.nan)
    ok = np.isfinite(coef[..., 0])
    if ok.any():
        diag[ok] = np.diagonal(np.linalg.inv(gram[ok]), axis1=-2, axis2=-1)
    return coef, diag


@dataclass(frozen=True, eq=False)
class _Fit:
    """Joint fit of all planets per planet-1 bin: amplitudes, halves, convergence, noise."""

    coef: FloatArray  # (bins, p)
    diag: FloatArray  # (bins, p)
    half_difference: FloatArray  # (bins, p)
    steps: FloatArray  # (revs − 1, bins, p): change of the fit as each revolution is added
    residual_var: FloatArray  # (bins,)


def _fit(ne: _NormalEquations, n_planets: int, convergence: bool) -> _Fit:
    gram, rhs = ne.gram.sum(0), ne.rhs.sum(0)
    coef, diag = _solve(gram, rhs)
    covered = np.isfinite(coef[:, 0])
    # residual variance (Σx² − cᵀr)/(n − p), n = hits (Gram entry of the constant regressor)
    dof = gram[:, n_planets, n_planets] - gram.shape[-1]
    resid = ne.xx.sum(0) - np.einsum("bj,bj->b", np.nan_to_num(coef), rhs)
    var = np.where(covered & (dof > 0), np.maximum(resid, 0.0) / np.maximum(dof, 1.0), 0.0)
    halves = [_cholesky_solve(ne.gram[p::2].sum(0), ne.rhs[p::2].sum(0)) for p in (0, 1)]
    both = np.isfinite(halves[0]) & np.isfinite(halves[1])
    half = np.where(both, 0.5 * (np.nan_to_num(halves[0]) - np.nan_to_num(halves[1])), 0.0)
    steps = np.zeros((0, *coef.shape))
    if convergence and ne.gram.shape[0] >= 2:
        run = _cholesky_solve(np.cumsum(ne.gram, 0), np.cumsum(ne.rhs, 0))
        ok = np.isfinite(run[1:]) & np.isfinite(run[:-1])
        steps = np.where(ok, np.nan_to_num(run[1:]) - np.nan_to_num(run[:-1]), 0.0)
    return _Fit(coef=coef, diag=diag, half_difference=half, steps=steps, residual_var=var)


def _planet_summary(fit: _Fit, n: int, shift: int, teeth: int, unit: str) -> SyncAverage:
    """Planet ``n`` (0-based) of the joint fit, rolled from planet-1 bins to its own bins."""
    a = np.roll(fit.coef[:, n], shift)
    covered = np.isfinite(a)
    g = np.roll(fit.diag[:, n], shift)
    var = np.roll(fit.residual_var, shift)
    samples = _fill_empty(np.where(covered, a, 0.0), covered)
    samples.setflags(write=False)
    neff = np.where(covered, 1.0 / np.where(covered, g, 1.0), 0.0)
    scale = float(np.sqrt(np.mean(samples**2)))
    steps = np.roll(fit.steps[:, :, n], shift, axis=1) if fit.steps.size else fit.steps[:, :, 0]
    conv = np.sqrt(np.mean(steps**2, axis=1)) / scale if scale > 0 else np.zeros(len(steps))
    return SyncAverage(
        name=f"planet{n + 1}",
        samples=samples,
        teeth=teeth,
        n_averages=float(np.median(neff[covered])) if covered.any() else 0.0,
        noise_rms=float(np.sqrt(np.mean(np.where(covered, var * np.nan_to_num(g), 0.0)))),
        coverage=float(np.mean(covered)),
        convergence=np.asarray(conv, dtype=np.float64),
        noise_samples=np.roll(fit.half_difference[:, n], shift),
        unit=unit,
    )


def local_planet_averages(
    sig: AngleSignal,
    stage: PlanetaryStage,
    sensor_angle_deg: float,
    settings: SeparationSettings | None = None,
    *,
    rigid_orders: int = RIGID_RING_ORDERS,
    convergence: bool = True,
) -> list[SyncAverage]:
    """Per-planet averages of the local transmission path, immune to rigid-body ring motion.

    McFadden's separation (:func:`epicycle.pipeline.tsa.averages.planet_averages`) credits planet n
    with everything the sensor records while n passes it. A real ring also moves as a rigid
    body (rotation, and a translation that a tangential sensor sees as cos(ψ − β) of the
    excitation's direction ψ), so a tooth fault on one planet reaches the sensor at every
    carrier angle and lands, aligned to the tooth count, in the averages of the planets that
    pass while its rigid response is strongest: on the LPM bench a planet spall read within
    0.2–0.8 dB in the faulty planet's and a neighbour's windows. The planets' teeth turn
    together, so planet n's tooth bin is planet 1's shifted by a constant; every sample of a
    planet-1 bin b, taken at carrier angle θ, is fitted by least squares over whole carrier
    revolutions as

        x ≈ Σ_n a_n,b·w(θ − θ_n) + c_b0 + Σ_{m=1}^{R} (c_bm cos 2πmθ + s_bm sin 2πmθ),

    w the pass window of ``settings`` centred on each planet's pass θ_n. The rigid-body paths
    modulate a tooth-locked signal only at carrier orders |m| ≤ R = ``rigid_orders``
    (rotation m = 0, translation m = ±1: Parker & Lin 2004, J. Mech. Des. 126; the orders the
    sideband pass-phase estimator of :mod:`.tsa` leaves out), so the nuisance terms absorb
    them, and fitting all planets jointly removes the leakage of one planet's window into
    another's (McFadden 1994, J. Vib. Acoust. 116, on window leakage). a_n,b is planet n's
    local-path amplitude at its pass centre, at planet-n tooth bin b + (offset of n). The
    price is the local energy at |m| ≤ R (about half for a Hann lobe of width 1/N) and N + 2R
    unknowns per bin: each bin needs hits spread over the revolution, so use windows of a
    planet hunting period, Z_p/gcd(M, Z_p) carrier revolutions, or more.

    Parameters
    ----------
    sig : AngleSignal
        The ring sensor in carrier angle (whole revolutions).
    stage : PlanetaryStage
        The planetary stage.
    sensor_angle_deg : float
        Sensor angle in the carrier frame at angle 0, degrees.
    settings : SeparationSettings, optional
        Pass window and samples per tooth.
    rigid_orders : int
        Carrier orders R of the rigid-body nuisance terms.
    convergence : bool
        Also compute the convergence of the fit revolution by revolution (costly).

    Returns
    -------
    list of SyncAverage
        ``planet1`` … ``planetN``: ``samples`` = a_n (Z_p·Q bins, bin 0 as in
        :func:`~epicycle.pipeline.tsa.averages.planet_averages`); ``n_averages`` = median of
        1/(G⁻¹)_nn (the fit's effective count); ``noise_rms`` from the fit residual;
        ``noise_samples`` = half the difference of the fits of even and odd revolutions;
        ``convergence`` as each revolution is added (one fit per revolution: the costly
        part; ``convergence=False`` leaves it empty); ill-conditioned bins interpolated.
    """
    st = settings or SeparationSettings()
    _check_carrier(sig, "local planet separation")
    if rigid_orders < 0:
        raise SignalError(f"local planet separation: rigid_orders must be ≥ 0, got {rigid_orders}")
    m = mesh_per_carrier_rev(stage)
    width = st.width_rev if st.width_rev is not None else default_width_rev(stage)
    q = st.samples_per_tooth or default_samples_per_tooth(sig, m, stage.n_planets)
    per_rev = m * q
    x2d = tooth_grid(sig, m, q).reshape(sig.n_revs, per_rev)
    grid = np.arange(per_rev) / per_rev
    index = ((round(sig.start_rev) + np.arange(sig.n_revs)) * per_rev)[:, None] + np.arange(per_rev)
    n_bins = stage.planet_teeth * q
    offsets = [_bin_offset(stage, q * m, alpha) for alpha in stage.planet_angles_rad]
    centres = pass_angles_rev(stage, sensor_angle_deg)
    regs = _regressors(grid, centres, width, st.window, rigid_orders)
    ne = _normal_equations(x2d, np.mod(index[0] + offsets[0], n_bins), regs, n_bins)
    fit = _fit(ne, stage.n_planets, convergence)
    return [
        _planet_summary(fit, n, off - offsets[0], stage.planet_teeth, sig.unit)
        for n, off in enumerate(offsets)
    ]
