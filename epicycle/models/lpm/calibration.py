"""Calibrate the LPM's uncertain stiffnesses and its damping to measured modes.

Model updating by sensitivity (Friswell & Mottershead 1995, *Finite Element Model Updating in
Structural Dynamics*, ch. 7): each uncertain parameter group g (:data:`GROUPS`, a set of config
keys) is multiplied by a scale s_g, and the stiffness is exactly linear in the scales,
K(s) = K_rest + Σ s_g·K_g, so the matrices are assembled once. The fit is a bounded
``scipy.optimize.least_squares`` (trust-region reflective) on x = log s over the residuals
r_j = ln(f_model,j / f_target,j), with the analytic eigenvalue sensitivities of M-normalised
modes (Fox & Kapoor 1968, AIAA J. 6): ∂λ/∂x_g = s_g·φᵀK_gφ (averaged over a degenerate
eigenspace), ∂ln f/∂x_g = (∂λ/∂x_g)/(2λ). Modes are re-paired at every evaluation
(:func:`~epicycle.models.lpm.modal_targets.pair_modes`: type, then MAC or frequency).

Without ``params`` the groups are chosen by sensitivity: columns of the normalised sensitivity
matrix are taken in the order of a column-pivoted QR (Golub & Van Loan 2013, §5.4.2) while the
chosen set stays well conditioned (condition number ≤ :data:`MAX_CONDITION`) and smaller than
the number of targets.

Damping: Rayleigh ζ(ω) = α/(2ω) + βω/2 fitted to the measured ratios by non-negative least
squares (Chopra 2012, *Dynamics of Structures*, §11.4), written as ``[lpm.damping]`` ratios at
the lowest and highest target frequencies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.optimize import least_squares, nnls

from epicycle.config import config_from_dict
from epicycle.errors import ConfigError
from epicycle.models.lpm.assembly import Assembly, assemble
from epicycle.models.lpm.calibration_groups import (
    GROUPS,
    expand,
    group_bounds,
    overlapping,
    present,
    scaled_values,
    set_value,
)
from epicycle.models.lpm.modal import Modes, modes_of
from epicycle.models.lpm.modal_targets import TargetMode, mac_matrix, pair_modes
from epicycle.models.lpm.params import model_params
from epicycle.threads import single_thread_blas

FloatArray = NDArray[np.float64]
MAX_CONDITION = 1e3
DEFAULT_BOUNDS = (0.1, 10.0)


def _copy(raw: dict[str, Any]) -> dict[str, Any]:
    return {k: _copy(v) if isinstance(v, dict) else v for k, v in raw.items()}


def _assembly(raw: dict[str, Any], scales: dict[str, float]) -> Assembly:
    data = _copy(raw)
    for path, v in scaled_values(raw, scales).items():
        set_value(data, path, v)
    return assemble(model_params(config_from_dict(data)))


@dataclass(frozen=True)
class LinearStiffness:
    """K(s) = K_rest + Σ s_g·K_g (module docstring); ``M`` the mass matrix."""

    assembly: Assembly
    groups: tuple[str, ...]
    K_parts: tuple[FloatArray, ...]
    K_rest: FloatArray

    def K(self, scales: FloatArray) -> FloatArray:
        """Mean stiffness at ``scales`` (one per group)."""
        out = self.K_rest.copy()
        for s, Kg in zip(scales, self.K_parts, strict=True):
            out += s * Kg
        return out


def linear_stiffness(
    raw: dict[str, Any], groups: tuple[str, ...], *, drop_empty: bool = False
) -> LinearStiffness:
    """Split the mean stiffness into per-group parts; checks the linearity it relies on.

    Raises
    ------
    ConfigError
        A group overlaps another, is absent from the config, or enters non-linearly.
    """
    for n, g in enumerate(groups):
        if g not in GROUPS:
            raise ConfigError("params", f"unknown parameter {g!r}; known: {', '.join(GROUPS)}")
        for h in groups[:n]:
            if overlapping(g, h):
                raise ConfigError("params", f"{g!r} overlaps {h!r}, another chosen parameter")
    asm = _assembly(raw, {})
    K1 = asm.K_mean
    parts = []
    kept = []
    for g in groups:
        Kg = _assembly(raw, {g: 2.0}).K_mean - K1
        if not np.any(Kg):
            if drop_empty:
                continue
            raise ConfigError("params", f"{g!r}: no key of this group is set in the config")
        parts.append(Kg)
        kept.append(g)
    groups = tuple(kept)
    rest = K1 - sum(parts, np.zeros_like(K1))
    lin = LinearStiffness(asm, groups, tuple(parts), rest)
    probe = np.linspace(0.5, 1.5, len(groups))
    direct = _assembly(raw, dict(zip(groups, probe, strict=True))).K_mean
    if not np.allclose(lin.K(probe), direct, rtol=1e-9, atol=1e-9 * np.abs(K1).max()):
        raise ConfigError("params", f"{groups}: the stiffness is not linear in these scales")
    return lin


def _observe(asm: Assembly, targets: tuple[TargetMode, ...]) -> tuple[list[str], FloatArray]:
    """Shape keys shared by all shaped targets that are model coordinates, and their rows."""
    shaped = [t.shape for t in targets if t.shape]
    if not shaped:
        return [], np.zeros((0, asm.n_dof))
    keys = [k for k in shaped[0] if k in asm.dof_names and all(k in s for s in shaped)]
    return keys, np.vstack([asm.row(k) for k in keys]) if keys else np.zeros((0, asm.n_dof))


@dataclass
class _Problem:
    lin: LinearStiffness
    targets: tuple[TargetMode, ...]
    keys: list[str]
    rows: FloatArray
    f_target: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        self.f_target = np.asarray([t.frequency_hz for t in self.targets])

    def modes(self, scales: FloatArray) -> Modes:
        return modes_of(self.lin.assembly, self.lin.K(scales))

    def pair(self, modes: Modes) -> NDArray[np.int_]:
        """Index (into ``modes.modes``) of the mode paired with each target."""
        expanded = modes.expanded()  # coincident twins count as separate modes
        listed = [modes.modes[i] for i in expanded]
        hz = np.asarray([m.frequency_hz for m in listed])
        mac = None
        if len(self.keys) >= 2:
            psi = [
                np.asarray([t.shape[k] for k in self.keys]) if t.shape else None
                for t in self.targets
            ]
            mac = mac_matrix(psi, [self.rows @ m.shapes for m in listed])
        types = [t.type for t in self.targets]
        idx = pair_modes(self.f_target, types, hz, [m.type for m in listed], mac)
        return np.asarray([expanded[i] for i in idx], dtype=int)

    def residual_and_jac(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        s = np.exp(x)
        modes = self.modes(s)
        idx = self.pair(modes)
        r = np.empty(len(idx))
        J = np.empty((len(idx), len(s)))
        for j, i in enumerate(idx):
            m = modes.modes[i]
            lam = (2 * np.pi * m.frequency_hz) ** 2
            phi = m.shapes
            for g, Kg in enumerate(self.lin.K_parts):
                dlam = s[g] * float(np.trace(phi.T @ Kg @ phi)) / phi.shape[1]
                J[j, g] = dlam / (2 * lam)
            r[j] = math.log(m.frequency_hz / self.f_target[j])
        return r, J


def _choose(problem: _Problem, max_params: int) -> tuple[list[int], FloatArray]:
    """Columns chosen by pivoted QR under the condition limit, and all singular values."""
    _, J = problem.residual_and_jac(np.zeros(len(problem.lin.groups)))
    norms = np.linalg.norm(J, axis=0)
    live = np.flatnonzero(norms > 1e-6 * norms.max())
    Jn = J[:, live] / norms[live]
    _, _, piv = scipy.linalg.qr(Jn, pivoting=True, mode="economic")
    chosen: list[int] = []
    for p in piv:
        trial = [*chosen, int(live[p])]
        sv = np.linalg.svd(J[:, trial] / norms[trial], compute_uv=False)
        if len(trial) > max_params or sv[0] / sv[-1] > MAX_CONDITION:
            continue
        chosen = trial
    return chosen, np.linalg.svd(Jn, compute_uv=False)


@dataclass(frozen=True)
class ModeResidual:
    """One paired mode before and after calibration."""

    target_hz: float
    type: str | None
    model_hz_before: float
    model_hz_after: float
    model_type: str
    target_damping: float | None
    model_damping_after: float

    @property
    def error_after(self) -> float:
        """Relative frequency error after calibration (fraction)."""
        return self.model_hz_after / self.target_hz - 1.0


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate` (scales, new config values, residuals, conditioning)."""

    scales: dict[str, float]
    bounds: tuple[float, float]
    values: dict[str, float]
    modes: tuple[ModeResidual, ...]
    singular_values: tuple[float, ...]
    candidate_singular_values: tuple[float, ...]
    rayleigh: tuple[float, float] | None
    damping_values: dict[str, float]
    pairing: str
    status: str
    unidentified: tuple[str, ...] = ()
    starts: int = 1
    group_bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    prior_weight: float = 0.0
    regularised_singular_values: tuple[float, ...] = ()

    @property
    def mean_error_before(self) -> float:
        """Mean |relative frequency error| before calibration."""
        return float(np.mean([abs(m.model_hz_before / m.target_hz - 1) for m in self.modes]))

    @property
    def mean_error_after(self) -> float:
        """Mean |relative frequency error| after calibration."""
        return float(np.mean([abs(m.error_after) for m in self.modes]))

    @property
    def condition(self) -> float:
        """Condition number of the chosen parameters' normalised sensitivity matrix."""
        sv = self.singular_values
        if len(sv) < len(self.scales):  # fewer targets than parameters: rank deficient
            return math.inf
        return float(sv[0] / sv[-1]) if sv and sv[-1] > 0 else math.inf

    @property
    def regularised_condition(self) -> float | None:
        """Condition number of [J; w·I] (log-scale sensitivities with the prior), or None."""
        sv = self.regularised_singular_values
        return float(sv[0] / sv[-1]) if sv and sv[-1] > 0 else None

    def bounds_of(self, group: str) -> tuple[float, float]:
        """Bounds of one fitted group."""
        return self.group_bounds.get(group, self.bounds)

    def to_json_dict(self) -> dict[str, Any]:
        """The fit report."""
        return {
            "status": self.status,
            "pairing": self.pairing,
            "unidentified": list(self.unidentified),
            "starts": self.starts,
            "mean_frequency_error_before": self.mean_error_before,
            "mean_frequency_error_after": self.mean_error_after,
            "parameters": {
                g: {
                    "scale": s,
                    "bounds": list(self.bounds_of(g)),
                    "at_bound": bool(
                        s <= self.bounds_of(g)[0] * 1.001 or s >= self.bounds_of(g)[1] / 1.001
                    ),
                }
                for g, s in self.scales.items()
            },
            "prior_weight": self.prior_weight,
            "regularised_condition_number": self.regularised_condition,
            "values": self.values,
            "damping": {"rayleigh_alpha_beta": self.rayleigh, "values": self.damping_values},
            "singular_values": list(self.singular_values),
            "condition_number": self.condition,
            "candidate_singular_values": list(self.candidate_singular_values),
            "modes": [
                {
                    "target_hz": m.target_hz,
                    "type": m.type,
                    "model_type": m.model_type,
                    "model_hz_before": m.model_hz_before,
                    "model_hz_after": m.model_hz_after,
                    "error_after": m.error_after,
                    "target_damping": m.target_damping,
                    "model_damping_after": m.model_damping_after,
                }
                for m in self.modes
            ],
        }


def fit_rayleigh(freqs_hz: FloatArray, ratios: FloatArray) -> tuple[float, float]:
    """Non-negative α, β of ζ(ω) = α/(2ω) + βω/2 closest to ``ratios`` (least squares).

    Parameters
    ----------
    freqs_hz : ndarray
        Natural frequencies, Hz.
    ratios : ndarray
        Measured damping ratios (fractions).

    Returns
    -------
    (float, float)
        α (1/s) and β (s) of C = αM + βK (Chopra 2012, §11.4), by NNLS on scaled columns.
    """
    w = 2 * np.pi * np.asarray(freqs_hz, dtype=float)
    A = np.column_stack([1 / (2 * w), w / 2])
    scale = np.linalg.norm(A, axis=0)
    coef, _ = nnls(A / scale, np.asarray(ratios, dtype=float))
    alpha, beta = coef / scale
    return float(alpha), float(beta)


def _rayleigh_ratio(ab: tuple[float, float] | None, f_hz: float) -> float:
    if ab is None:
        return math.nan
    w = 2 * np.pi * f_hz
    return ab[0] / (2 * w) + ab[1] * w / 2


def _damping(
    targets: tuple[TargetMode, ...],
) -> tuple[tuple[float, float] | None, dict[str, float]]:
    damped = [t for t in targets if t.damping_ratio is not None]
    if len(damped) < 2:
        return None, {}
    f = np.asarray([t.frequency_hz for t in damped])
    ab = fit_rayleigh(f, np.asarray([t.damping_ratio for t in damped], dtype=float))
    lo, hi = float(f.min()), float(f.max())
    if math.isclose(lo, hi):
        return ab, {}
    return ab, {
        "lpm.damping.ratio_low": _rayleigh_ratio(ab, lo),
        "lpm.damping.ratio_high": _rayleigh_ratio(ab, hi),
        "lpm.damping.frequency_low_hz": lo,
        "lpm.damping.frequency_high_hz": hi,
    }


def _multistart(
    problem: _Problem,
    log_bounds: tuple[FloatArray, FloatArray],
    starts: int,
    seed: int,
    prior_weight: float = 0.0,
) -> Any:
    """Best ``least_squares`` solution from the nominal point and ``starts − 1`` random ones.

    Re-pairing makes the cost piecewise smooth with many local minima when the model is far
    from the targets; log-uniform random starts inside the bounds (seeded) explore them.
    ``prior_weight`` w > 0 appends the Tikhonov residuals w·ln s_g (a pull toward the
    tabulated values, Friswell & Mottershead 1995, §7.4), which makes a fit with more
    parameters than targets well posed.
    """
    lo, hi = log_bounds
    n = lo.size
    eye = prior_weight * np.eye(n)
    cache: dict[bytes, tuple[FloatArray, FloatArray]] = {}

    def both(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        key = x.tobytes()
        if key not in cache:  # least_squares asks for fun and jac at the same x
            cache.clear()
            r, J = problem.residual_and_jac(x)
            if prior_weight > 0:
                r, J = np.concatenate([r, prior_weight * x]), np.vstack([J, eye])
            cache[key] = (r, J)
        return cache[key]

    rng = np.random.default_rng(seed)
    x0s = [np.zeros(n)] + [rng.uniform(lo, hi) for _ in range(max(starts, 1) - 1)]
    best = None
    for x0 in x0s:
        sol = least_squares(
            lambda x: both(x)[0],
            x0,
            jac=lambda x: both(x)[1],
            bounds=(lo, hi),
            method="trf",
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
        )
        if best is None or sol.cost < best.cost:
            best = sol
    return best


def calibrate(
    raw: dict[str, Any],
    targets: tuple[TargetMode, ...],
    params: tuple[str, ...] | None = None,
    *,
    bounds: tuple[float, float] = DEFAULT_BOUNDS,
    bound_patterns: tuple[tuple[str, tuple[float, float]], ...] = (),
    prior_weight: float = 0.0,
    max_params: int = 4,
    starts: int = 1,
    seed: int = 0,
) -> Calibration:
    """Fit stiffness scales and Rayleigh damping of the config ``raw`` to ``targets``.

    Parameters
    ----------
    raw : dict
        The config as parsed TOML (not modified; the result's ``values`` are its scaled keys).
    targets : tuple of TargetMode
        Measured modes (Hz, damping fraction, type, shape).
    params : tuple of str, optional
        Groups of :data:`GROUPS` (or names of :data:`PARAMETER_SETS`) to fit; default:
        chosen by sensitivity among :data:`CANDIDATES` (module docstring).
    bounds : (float, float)
        Lower and upper bound of every scale without a matching pattern.
    bound_patterns : tuple of (str, (float, float))
        Per-group bounds: the first ``fnmatch`` pattern matching a group's name wins
        (e.g. :data:`DEFENSIBLE_BOUNDS`).
    prior_weight : float
        Weight of the Tikhonov residuals w·ln s_g pulling every scale toward 1 (0: none;
        > 0 allows more parameters than targets).
    max_params : int
        Most groups the automatic choice takes.
    starts : int
        Local fits: from the nominal scales, plus ``starts − 1`` seeded log-uniform random
        points inside the bounds; the lowest cost wins.
    seed : int
        Seed of the random starts.

    Returns
    -------
    Calibration

    Raises
    ------
    ConfigError
        No targets, non-finite targets, fewer targets than parameters, unknown or absent
        parameters, or targets that cannot be paired by type.
    """
    if not targets:
        raise ConfigError("targets", "no target modes")
    for n, t in enumerate(targets):
        if not (math.isfinite(t.frequency_hz) and t.frequency_hz > 0):
            raise ConfigError("targets", f"mode {n}: frequency {t.frequency_hz} is not finite > 0")
    lo, hi = bounds
    if not (0 < lo < 1 < hi):
        raise ConfigError("bounds", f"need 0 < low < 1 < high, got {bounds}")
    if not (math.isfinite(prior_weight) and prior_weight >= 0):
        raise ConfigError("prior_weight", f"must be finite and ≥ 0, got {prior_weight}")
    params = expand(params) if params is not None else None
    with single_thread_blas():
        if params is not None and len(targets) <= len(params) and prior_weight == 0:
            raise ConfigError(
                "targets",
                f"{len(targets)} target modes for {len(params)} parameters: need more"
                " (or a prior weight)",
            )
        groups = tuple(params) if params is not None else present(raw)
        lin = linear_stiffness(raw, groups, drop_empty=params is None)
        keys, rows = _observe(lin.assembly, targets)
        problem = _Problem(lin, targets, keys, rows)
        cand_sv: FloatArray = np.zeros(0)
        if params is None:
            if len(targets) < 2:
                raise ConfigError("targets", "1 target mode: need at least 2 to fit a parameter")
            chosen, cand_sv = _choose(problem, min(max_params, len(targets) - 1))
            groups = tuple(lin.groups[c] for c in chosen)
            lin = LinearStiffness(
                lin.assembly,
                groups,
                tuple(lin.K_parts[c] for c in chosen),
                lin.K(np.asarray([0.0 if i in chosen else 1.0 for i in range(len(lin.groups))])),
            )
            problem = _Problem(lin, targets, keys, rows)
        before = problem.modes(np.ones(len(groups)))
        idx_before = problem.pair(before)
        per_group = group_bounds(groups, bounds, bound_patterns)
        log_bounds = (
            np.log([per_group[g][0] for g in groups]),
            np.log([per_group[g][1] for g in groups]),
        )
        sol = _multistart(problem, log_bounds, starts, seed, prior_weight)
        scales = np.exp(sol.x)
        after = problem.modes(scales)
        idx_after = problem.pair(after)
        _, J = problem.residual_and_jac(sol.x)
    norms = np.linalg.norm(J, axis=0)
    # a group the targets do not see keeps whatever value the solver left: say so
    blind = tuple(
        g for g, n in zip(groups, norms, strict=True) if n < 1e-6 * max(norms.max(), 1e-300)
    )
    sv = np.linalg.svd(J / np.where(norms > 0, norms, 1.0), compute_uv=False)
    reg_sv: tuple[float, ...] = ()
    if prior_weight > 0:
        aug = np.vstack([J, prior_weight * np.eye(len(groups))])
        reg_sv = tuple(float(v) for v in np.linalg.svd(aug, compute_uv=False))
    ab, damping_values = _damping(targets)
    residuals = tuple(
        ModeResidual(
            t.frequency_hz,
            t.type,
            before.modes[ib].frequency_hz,
            after.modes[ia].frequency_hz,
            after.modes[ia].type,
            t.damping_ratio,
            _rayleigh_ratio(ab, after.modes[ia].frequency_hz),
        )
        for t, ib, ia in zip(targets, idx_before, idx_after, strict=True)
    )
    scale_map = {g: float(s) for g, s in zip(groups, scales, strict=True)}
    return Calibration(
        scales=scale_map,
        bounds=bounds,
        values=scaled_values(raw, scale_map),
        modes=residuals,
        singular_values=tuple(float(v) for v in sv),
        candidate_singular_values=tuple(float(v) for v in cand_sv),
        rayleigh=ab,
        damping_values=damping_values,
        pairing="type + MAC" if len(keys) >= 2 else "type + frequency",
        status=str(sol.message),
        unidentified=blind,
        starts=max(starts, 1),
        group_bounds=per_group,
        prior_weight=prior_weight,
        regularised_singular_values=reg_sv,
    )
