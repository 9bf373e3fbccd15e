"""Tail models of healthy indicator distributions, designed-PFA thresholds and detection rates.

An alarm limit is a quantile of the indicator's healthy (H0) distribution far in its tail: for a
probability of false alarm per evaluation ``pfa`` the limit is ``t`` with ``P(X > t | H0) = pfa``.
With a few hundred healthy samples the empirical quantile at 1e-3 is useless, so the tail is
modelled (Coles 2001, *An Introduction to Statistical Modeling of Extreme Values*; HUMS practice:
Bechhoefer & Bernhard 2007, Dempsey et al. 2008):

``normal``
    The indicator is mapped to near-normality by a power transform (Box–Cox for positive data,
    Yeo–Johnson otherwise; Box & Cox 1964, Yeo & Johnson 2000) after robust standardisation;
    the transformed values get a normal–inverse-gamma (NIG) posterior and the limit is the
    quantile of its posterior *predictive* Student-t (Murphy 2007, "Conjugate Bayesian analysis
    of the Gaussian distribution"). With a flat prior this is the classical normal prediction
    bound x̄ + t_{n−1}(1−p)·s·√(1+1/n) (Hahn & Meeker 1991), so a limit built from few samples
    is automatically wider, and commissioning updates (``baseline.py``) are conjugate.
``gpd``
    Peaks over threshold: exceedances of the ``1 − tail_fraction`` sample quantile ``u`` follow a
    generalized Pareto law; ``t = u + σ/ξ·((pfa/ζ)^(−ξ) − 1)`` (Coles 2001, eq. 4.13).
``empirical``
    The sample quantile; only for ``pfa`` well inside the sample.

Effective sample size of the limit intervals. Windows cut from one simulated run (or one
recording) share its operating point and parameter scatter, so they are not independent draws:
the information behind a tail is closer to the number of runs than to the number of windows
(Kish 1965, *Survey Sampling*, design effect deff = n/n_eff). A tail model fitted with
``n_eff`` (the run count, :func:`fit_tail`) reports its limit intervals for ``n_eff``
independent samples: the ``normal`` model's NIG belief is rescaled to ``n_eff``
pseudo-observations (same mean and spread, less information), the bootstrap (``gpd``) and
order-statistic (``empirical``) half-widths are inflated by √deff, the usual variance inflation
of clustered samples (Kish 1965 §8.2), in the transformed units so that an interval keeps to
the indicator's support. The limits themselves are unchanged; only how uncertain they are is
stated honestly. On 20 runs × 20 windows with 90 % of the variance between runs, the 90 %
interval of the 1e-2 limit covers the true quantile in 94 % of trials with ``n_eff`` = runs
and in 28 % when the windows are counted (``tests/rules/test_thresholds.py``).

Indicators are one-sided (large = bad). Two-sided deviations are covered by the fused health
indicator (``baseline.py``), whose large values mean "far from healthy" in any direction.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize, special, stats

TransformKind = Literal["box-cox", "yeo-johnson", "none"]
TailKind = Literal["normal", "gpd", "empirical"]

#: Samples needed before ``kind="auto"`` uses a peaks-over-threshold tail.
GPD_MIN_SAMPLES = 200
#: Smallest number of exceedances a GPD fit is allowed on.
GPD_MIN_EXCEEDANCES = 20
#: Below this many exceedances a negative GPD shape is replaced by ξ = 0 (:func:`gpd_fit`).
GPD_FREE_SHAPE_EXCEEDANCES = 50
#: λ ranges that keep the transformed support unbounded on both sides, so every PFA has a
#: finite limit (Box–Cox with λ < 0 maps (0, ∞) onto a half-line bounded above; Yeo–Johnson
#: likewise outside [0, 2]). Tails heavier than lognormal are left to the GPD model.
_LAMBDA_BOUNDS = {"box-cox": (0.0, 3.0), "yeo-johnson": (0.0, 2.0)}


def _finite(samples: ArrayLike, what: str = "samples") -> NDArray[np.float64]:
    x = np.asarray(samples, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    if x.size < 3:
        raise ValueError(f"{what}: at least 3 finite values are needed, got {x.size}")
    return x


# --------------------------------------------------------------------------- power transforms


@dataclass(frozen=True)
class Transform:
    """Robust standardisation then a one-parameter power transform.

    ``forward(x) = T_λ((x − loc)/scale)`` (Box–Cox needs ``x/scale > 0`` and uses ``loc = 0``).
    """

    kind: TransformKind
    loc: float
    scale: float
    lmbda: float

    def forward(self, x: ArrayLike) -> NDArray[np.float64]:
        """Transformed values (NaN where the transform is undefined)."""
        u = (np.asarray(x, dtype=np.float64) - self.loc) / self.scale
        if self.kind == "none":
            return u
        if self.kind == "box-cox":
            with np.errstate(invalid="ignore", divide="ignore"):
                out = special.boxcox(np.where(u > 0, u, np.nan), self.lmbda)
            return np.asarray(out, dtype=np.float64)
        return _yeo_johnson(u, self.lmbda)

    def inverse(self, y: ArrayLike) -> NDArray[np.float64]:
        """Original units of transformed values."""
        v = np.asarray(y, dtype=np.float64)
        if self.kind == "box-cox":
            u = np.asarray(special.inv_boxcox(v, self.lmbda), dtype=np.float64)
        elif self.kind == "yeo-johnson":
            u = _inv_yeo_johnson(v, self.lmbda)
        else:
            u = v
        return self.loc + self.scale * u


def _yeo_johnson(u: NDArray[np.float64], lm: float) -> NDArray[np.float64]:
    out = np.empty_like(u)
    pos = u >= 0
    out[pos] = np.log1p(u[pos]) if abs(lm) < 1e-12 else (np.power(1 + u[pos], lm) - 1) / lm
    l2 = 2.0 - lm
    neg = ~pos
    out[neg] = -np.log1p(-u[neg]) if abs(l2) < 1e-12 else -(np.power(1 - u[neg], l2) - 1) / l2
    return out


def _inv_yeo_johnson(y: NDArray[np.float64], lm: float) -> NDArray[np.float64]:
    out = np.empty_like(y)
    pos = y >= 0
    with np.errstate(invalid="ignore", over="ignore"):
        if abs(lm) < 1e-12:
            out[pos] = np.expm1(y[pos])
        else:
            out[pos] = np.power(1 + lm * y[pos], 1 / lm) - 1
        l2 = 2.0 - lm
        neg = ~pos
        if abs(l2) < 1e-12:
            out[neg] = -np.expm1(-y[neg])
        else:
            out[neg] = 1 - np.power(1 - l2 * y[neg], 1 / l2)
    return out


def fit_transform(samples: ArrayLike, kind: TransformKind | Literal["auto"] = "auto") -> Transform:
    """Fit the normalising transform by maximum likelihood (Box & Cox 1964; Yeo & Johnson 2000).

    ``auto`` picks Box–Cox when every sample is positive, else Yeo–Johnson. λ is bounded
    (:data:`_LAMBDA_BOUNDS`) so that every limit is finite and a near-constant sample cannot
    produce an absurd transform.
    """
    x = _finite(samples)
    if kind == "auto":
        kind = "box-cox" if np.all(x > 0) else "yeo-johnson"
    if kind == "box-cox":
        if np.any(x <= 0):
            raise ValueError("box-cox transform needs positive samples")
        scale = float(np.median(x))
        u = x / scale
        lm = _bounded_lambda(_neg_llf(u, "box-cox"), "box-cox")
        return Transform("box-cox", 0.0, scale, lm)
    loc = float(np.median(x))
    iqr = float(np.subtract(*np.percentile(x, [75, 25])))
    scale = iqr if iqr > 0 else float(np.std(x)) or 1.0
    if kind == "none":
        return Transform("none", loc, scale, 1.0)
    u = (x - loc) / scale
    lm = _bounded_lambda(_neg_llf(u, "yeo-johnson"), "yeo-johnson")
    return Transform("yeo-johnson", loc, scale, lm)


def _power_llf(u: NDArray[np.float64], lm: float, kind: str, log_sum: float | None = None) -> float:
    """Profile log-likelihood of λ (Box & Cox 1964 eq. 8; Yeo & Johnson 2000 eq. 3.1).

    Same values as ``scipy.stats.boxcox_llf`` / ``yeojohnson_llf`` without their per-call
    overhead (the λ search calls it ~20 times per indicator and bin). ``log_sum`` is the
    Jacobian's sum of logs, which does not depend on λ (:func:`_log_sum`).
    """
    if log_sum is None:
        log_sum = _log_sum(u, kind)
    if kind == "box-cox":
        y = np.log(u) if abs(lm) < 1e-12 else (np.power(u, lm) - 1.0) / lm
    else:
        y = _yeo_johnson(u, lm)
    d = y - y.mean()
    var = float(d @ d) / u.size  # np.var's own overhead was most of the λ search
    return -0.5 * u.size * math.log(var) + (lm - 1.0) * log_sum if var > 0 else -math.inf


def _log_sum(u: NDArray[np.float64], kind: str) -> float:
    if kind == "box-cox":
        return float(np.sum(np.log(u)))
    return float(np.sum(np.sign(u) * np.log1p(np.abs(u))))


def _neg_llf(u: NDArray[np.float64], kind: str) -> Any:
    """−llf(λ) of ``u`` for the λ search, with the λ-free Jacobian term computed once."""
    log_sum = _log_sum(u, kind)
    return lambda lam: -_power_llf(u, lam, kind, log_sum)


def _bounded_lambda(neg_llf: Any, kind: str) -> float:
    lo, hi = _LAMBDA_BOUNDS[kind]
    res = optimize.minimize_scalar(neg_llf, bounds=(lo, hi), method="bounded")
    # the bounded search never returns the end points exactly: test them too
    best = min((float(res.x), lo, hi), key=neg_llf)
    return float(best)


# --------------------------------------------------------------------------- NIG posterior


@dataclass(frozen=True)
class NormalInverseGamma:
    """NIG(μ, κ, α, β) belief on the mean and variance of transformed healthy values.

    Predictive: Student-t with ``2α`` degrees of freedom, location μ, scale
    √(β(κ+1)/(ακ)) (Murphy 2007, eq. 110).
    """

    mu: float
    kappa: float
    alpha: float
    beta: float

    @classmethod
    def from_samples(cls, y: ArrayLike) -> NormalInverseGamma:
        """Posterior under the flat reference prior (κ0 → 0, α0 = −½, β0 = 0)."""
        v = _finite(y, "transformed samples")
        n = v.size
        ss = float(np.sum((v - v.mean()) ** 2))
        return cls(float(v.mean()), float(n), (n - 1) / 2.0, max(ss, 1e-300) / 2.0)

    @classmethod
    def prior(cls, mean: float, std: float, strength: float) -> NormalInverseGamma:
        """A prior worth ``strength`` pseudo-observations with the given mean and spread."""
        if strength <= 0:
            raise ValueError(f"prior strength must be positive, got {strength}")
        alpha = strength / 2.0
        return cls(float(mean), float(strength), alpha, alpha * float(std) ** 2)

    def with_information(self, fraction: float) -> NormalInverseGamma:
        """The same mean and spread backed by ``fraction`` of the information.

        κ, α and β scale together (β/α, the variance estimate, is kept): a belief from n
        windows of which only n_eff are independent is the belief of ``fraction = n_eff/n``.
        """
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"information fraction must lie in (0, 1], got {fraction}")
        return NormalInverseGamma(
            self.mu, self.kappa * fraction, self.alpha * fraction, self.beta * fraction
        )

    def update(self, y: ArrayLike) -> NormalInverseGamma:
        """Conjugate update with new transformed observations (Murphy 2007, eqs. 85-89)."""
        v = _finite(y, "transformed samples")
        n, mean = v.size, float(v.mean())
        ss = float(np.sum((v - mean) ** 2))
        kappa = self.kappa + n
        mu = (self.kappa * self.mu + n * mean) / kappa
        beta = self.beta + 0.5 * ss + self.kappa * n * (mean - self.mu) ** 2 / (2.0 * kappa)
        return NormalInverseGamma(mu, kappa, self.alpha + n / 2.0, beta)

    @property
    def dof(self) -> float:
        """Degrees of freedom of the predictive Student-t."""
        return 2.0 * self.alpha

    @property
    def predictive_scale(self) -> float:
        """Scale of the predictive Student-t."""
        return math.sqrt(self.beta * (self.kappa + 1.0) / (self.alpha * self.kappa))

    @property
    def std(self) -> float:
        """Posterior mean estimate of the standard deviation (√(β/α))."""
        return math.sqrt(self.beta / self.alpha)

    def predictive_isf(self, p: float) -> float:
        """Upper ``p`` quantile of the predictive (transformed units)."""
        return float(self.mu + self.predictive_scale * stats.t.isf(p, self.dof))

    def predictive_sf(self, y: ArrayLike) -> NDArray[np.float64]:
        """Predictive exceedance probability of transformed values."""
        z = (np.asarray(y, dtype=np.float64) - self.mu) / self.predictive_scale
        # stats.t.sf's own kernel, without its argument checks (a tenth of its time; the
        # judging evaluates it for every column, bin and health indicator of a table)
        return np.asarray(special.stdtr(self.dof, -z), dtype=np.float64)

    def quantile_interval(
        self, p: float, level: float = 0.9, n_draws: int = 4000, seed: int = 0
    ) -> tuple[float, float]:
        """Credible interval of the *true* upper-``p`` quantile μ + σ·z_{1−p} (transformed).

        Parameters
        ----------
        p : float
            Upper tail probability of the quantile.
        level : float
            Credibility of the interval (e.g. 0.9).
        n_draws : int
            Posterior draws.
        seed : int
            Seed of the draws.
        """
        rng = np.random.default_rng(seed)
        var = self.beta / rng.gamma(self.alpha, 1.0, n_draws)  # σ² ~ InvGamma(α, β)
        mu = rng.normal(self.mu, np.sqrt(var / self.kappa))
        q = mu + np.sqrt(var) * stats.norm.isf(p)
        lo, hi = np.quantile(q, [(1 - level) / 2, (1 + level) / 2])
        return float(lo), float(hi)


# --------------------------------------------------------------------------- tail model


@dataclass(frozen=True)
class TailModel:
    """Fitted model of the upper tail of one indicator under H0 (JSON-able via ``to_dict``)."""

    kind: TailKind
    n: int
    transform: Transform
    nig: NormalInverseGamma
    gpd_u: float | None = None
    gpd_shape: float | None = None
    gpd_scale: float | None = None
    gpd_zeta: float | None = None
    sorted_tail: tuple[float, ...] = ()
    n_eff: float | None = None

    @property
    def effective_n(self) -> float:
        """Independent samples behind the fit (``n_eff``, else ``n``), at most ``n``."""
        return float(self.n) if self.n_eff is None else float(min(max(self.n_eff, 2.0), self.n))

    def threshold(self, pfa: float) -> float:
        """Limit with designed exceedance probability ``pfa`` under H0 (original units)."""
        _check_pfa(pfa)
        if self.kind == "gpd" and self.gpd_zeta is not None and pfa < self.gpd_zeta:
            return _gpd_quantile(self, pfa)
        if self.kind == "empirical" or (self.kind == "gpd" and self.sorted_tail):
            return _empirical_quantile(self, pfa)
        y = self.nig.predictive_isf(pfa)
        return float(self.transform.inverse(np.array([y]))[0])

    def pfa_at(self, value: ArrayLike) -> NDArray[np.float64]:
        """Modelled exceedance probability of ``value`` under H0."""
        v = np.atleast_1d(np.asarray(value, dtype=np.float64))
        if self.kind == "gpd" and self.gpd_u is not None:
            return _gpd_sf(self, v)
        y = self.transform.forward(v)
        out = self.nig.predictive_sf(y)
        # outside the transform's domain (Box–Cox, x ≤ 0) the value is below every sample
        return np.where(np.isnan(y) & ~np.isnan(v), 1.0, out)

    def threshold_interval(self, pfa: float, level: float = 0.9) -> tuple[float, float]:
        """Confidence/credible interval of the limit at ``pfa`` (original units), for
        :attr:`effective_n` independent samples (module docstring).
        """
        fraction = self.effective_n / self.n
        if self.kind == "normal":
            lo, hi = self.nig.with_information(fraction).quantile_interval(pfa, level)
            vals = self.transform.inverse(np.array([lo, hi]))
            return float(vals[0]), float(vals[1])
        if self.kind == "gpd" and self.gpd_zeta is not None and pfa < self.gpd_zeta:
            lo, hi = _gpd_bootstrap_interval(self, pfa, level)
        else:
            lo, hi = _order_statistic_interval(self, pfa, level)
        return _inflate(self.transform, self.threshold(pfa), (lo, hi), fraction)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able parameters."""
        # field by field: dataclasses.asdict deep-copies every float of sorted_tail (it was
        # a third of a baseline's fitting time)
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["transform"] = asdict(self.transform)
        out["nig"] = asdict(self.nig)
        out["sorted_tail"] = list(self.sorted_tail)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TailModel:
        """Inverse of :meth:`to_dict`."""
        d = dict(data)
        d["transform"] = Transform(**d["transform"])
        d["nig"] = NormalInverseGamma(**d["nig"])
        d["sorted_tail"] = tuple(float(v) for v in d.get("sorted_tail", ()))
        return cls(**d)


def _inflate(
    tr: Transform, value: float, interval: tuple[float, float], fraction: float
) -> tuple[float, float]:
    """``interval`` about ``value`` with its half-widths widened by √deff = 1/√``fraction``.

    Widened in the transformed units, where the indicator is near-normal, so that the interval
    keeps to the indicator's support (a Box–Cox indicator stays ≥ 0).
    """
    if fraction >= 1.0:
        return interval
    k = 1.0 / math.sqrt(fraction)
    raw = np.array([interval[0], value, interval[1]])
    y = tr.forward(raw)
    inside = bool(np.all(np.isfinite(y)))
    if not inside:  # outside the transform's domain: widen in original units
        y = raw
    wide = np.array([y[1] - k * max(y[1] - y[0], 0.0), y[1] + k * max(y[2] - y[1], 0.0)])
    if not inside:
        return float(wide[0]), float(wide[1])
    if tr.kind == "box-cox" and tr.lmbda > 0:
        wide[0] = max(wide[0], -1.0 / tr.lmbda)  # y = −1/λ is x = 0, the end of the support
    x = tr.inverse(wide)
    return float(x[0]), float(x[1])


def _check_pfa(pfa: float) -> None:
    if not 0.0 < pfa < 1.0:
        raise ValueError(f"pfa must lie in (0, 1), got {pfa}")


def _gpd_params(tm: TailModel) -> tuple[float, float, float, float]:
    u, xi, sigma, zeta = tm.gpd_u, tm.gpd_shape, tm.gpd_scale, tm.gpd_zeta
    if u is None or xi is None or sigma is None or zeta is None:
        raise ValueError("gpd tail model without its GPD parameters")
    return u, xi, sigma, zeta


def _gpd_quantile(tm: TailModel, pfa: float) -> float:
    u, xi, sigma, zeta = _gpd_params(tm)
    return float(_gpd_isf(u, np.asarray(xi), np.asarray(sigma), pfa / zeta))


def _gpd_isf(
    u: float, xi: NDArray[np.float64], sigma: NDArray[np.float64], r: float
) -> NDArray[np.float64]:
    """Value exceeded with probability ``r`` within the tail above ``u`` of GPD(ξ, σ), for
    arrays of (ξ, σ) pairs (Coles 2001 eq. 4.13); the exponential limit where ξ ≈ 0.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(
            np.abs(xi) < 1e-9, u - sigma * math.log(r), u + sigma / xi * (r ** (-xi) - 1.0)
        )


def _gpd_sf(tm: TailModel, v: NDArray[np.float64]) -> NDArray[np.float64]:
    u, xi, sigma, zeta = _gpd_params(tm)
    tail = zeta * stats.genpareto.sf(v - u, xi, scale=sigma)
    body = np.interp(v, np.array(tm.sorted_tail), 1.0 - np.linspace(0, 1, len(tm.sorted_tail)))
    return np.where(v > u, tail, np.maximum(body, zeta))


def _empirical_quantile(tm: TailModel, pfa: float) -> float:
    if not tm.sorted_tail:
        raise ValueError("empirical tail model holds no samples")
    return float(np.quantile(np.array(tm.sorted_tail), 1.0 - pfa))


def _order_statistic_interval(tm: TailModel, pfa: float, level: float) -> tuple[float, float]:
    # distribution-free interval of a quantile from order statistics (David & Nagaraja 2003)
    x = np.array(tm.sorted_tail)
    n = x.size
    a = (1 - level) / 2
    lo_rank = int(stats.binom.ppf(a, n, 1 - pfa))
    hi_rank = int(stats.binom.ppf(1 - a, n, 1 - pfa)) + 1
    # beyond the sample the upper bound is unknown: report the largest sample as "at least"
    hi = x[min(hi_rank, n) - 1]
    lo = x[max(lo_rank - 1, 0)]
    return float(lo), float(hi)


def gpd_pwm(exceedances: ArrayLike) -> tuple[float, float]:
    """Shape ξ and scale σ of a GPD by probability-weighted moments (Hosking & Wallis 1987).

    Closed form, robust for the small exceedance samples of alarm limits (ξ < 0.5); Hosking's
    k is −ξ in Coles' convention used here.
    """
    xi, sigma = _gpd_pwm_rows(np.asarray(exceedances, dtype=np.float64)[None, :])
    return float(xi[0]), float(sigma[0])


def _gpd_pwm_rows(
    samples: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`gpd_pwm` of every row of ``samples`` (rows × exceedances)."""
    y = np.sort(samples, axis=1)
    n = y.shape[1]
    a0 = y.mean(axis=1)
    a1 = np.mean((1.0 - (np.arange(1, n + 1) - 0.35) / n) * y, axis=1)
    k = a0 / (a0 - 2.0 * a1) - 2.0
    return -k, 2.0 * a0 * a1 / (a0 - 2.0 * a1)


def gpd_fit(exceedances: ArrayLike) -> tuple[float, float]:
    """GPD shape and scale for extrapolated limits: PWM, shape bounded at ξ ≥ 0 on few
    exceedances.

    A short-tailed estimate (ξ < 0) puts a finite end point just above the largest samples:
    the 1e-3 limit collapses onto the sample maximum and every larger value gets exceedance
    probability 0 (all faults look alike, identification margins saturate). With a few dozen
    exceedances the standard error of ξ̂ is ≈ (1 + ξ)/√n_u ≈ 0.2 (Coles 2001, §4.3), so
    negative estimates are mostly noise; measured on LPM fault-evidence indicators
    (24 exceedances, ξ̂ ≈ −0.6) the held-out exceedance rate was 0.35–0.6 % at a designed
    0.1 %. Below :data:`GPD_FREE_SHAPE_EXCEEDANCES` exceedances a negative ξ̂ is replaced by
    the exponential tail (the ξ → 0 limit of the GPD, the tail of the normal, lognormal and
    gamma laws; Coles 2001 §4.2) with σ = mean excess, its maximum-likelihood estimate;
    limits then err on the quiet side (a Gaussian sample of 240 gets a 1e-3 limit with true
    PFA 1e-4 … 1.5e-3). With more exceedances the estimate stands (Gaussian samples of 3000:
    the designed PFA within ±35 % at 1e-2).
    """
    xi, sigma = _gpd_fit_rows(np.asarray(exceedances, dtype=np.float64)[None, :])
    return float(xi[0]), float(sigma[0])


def _gpd_fit_rows(
    samples: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`gpd_fit` of every row of ``samples`` (rows × exceedances), vectorised."""
    xi, sigma = _gpd_pwm_rows(samples)
    short = (xi < 0) & (samples.shape[1] < GPD_FREE_SHAPE_EXCEEDANCES)
    return np.where(short, 0.0, xi), np.where(short, samples.mean(axis=1), sigma)


def _gpd_bootstrap_interval(
    tm: TailModel, pfa: float, level: float, n_boot: int = 40, seed: int = 0
) -> tuple[float, float]:
    # nonparametric bootstrap of the exceedances (Coles 2001 §4.3.4 uses profile likelihood;
    # the bootstrap with closed-form PWM fits is cheap and robust)
    u, _, _, zeta = _gpd_params(tm)
    x = np.array(tm.sorted_tail)
    exc = x[x > u] - u
    # all resamples in one draw: the same integers, row by row, as n_boot draws of exc.size
    resamples = np.random.default_rng(seed).choice(exc, (n_boot, exc.size))
    xi, sigma = _gpd_fit_rows(resamples)
    qs = _gpd_isf(u, xi, sigma, pfa / zeta)
    lo, hi = np.quantile(qs, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def fit_tail(
    samples: ArrayLike,
    *,
    kind: TailKind | Literal["auto"] = "auto",
    transform: TransformKind | Literal["auto"] = "auto",
    tail_fraction: float = 0.1,
    n_eff: float | None = None,
) -> TailModel:
    """Fit a tail model to healthy samples of one indicator.

    Parameters
    ----------
    samples : array_like
        Healthy values (NaN ignored), at least 3.
    kind : {"auto", "normal", "gpd", "empirical"}
        ``auto``: peaks-over-threshold when ≥ ``GPD_MIN_SAMPLES`` samples give at least
        ``GPD_MIN_EXCEEDANCES`` exceedances, else the transformed-normal model.
    transform : {"auto", "box-cox", "yeo-johnson", "none"}
        Normalising transform of the ``normal`` model.
    tail_fraction : float
        Fraction of samples above the GPD threshold ``u``.
    n_eff : float, optional
        Independent samples behind ``samples`` (e.g. the number of runs the windows came
        from); sets how wide the limit intervals are (module docstring). Default: all.
    """
    x = np.sort(_finite(samples))
    if n_eff is not None:
        if not n_eff > 0:
            raise ValueError(f"n_eff must be positive, got {n_eff}")
        n_eff = float(min(n_eff, x.size))
    tr = fit_transform(x, transform)
    nig = NormalInverseGamma.from_samples(tr.forward(x))
    n_exc = int(x.size * tail_fraction)
    if kind == "auto":
        kind = "gpd" if x.size >= GPD_MIN_SAMPLES and n_exc >= GPD_MIN_EXCEEDANCES else "normal"
        if kind == "gpd":
            try:
                return fit_tail(
                    x, kind="gpd", transform=transform, tail_fraction=tail_fraction, n_eff=n_eff
                )
            except ValueError:
                kind = "normal"
    if kind == "normal":
        return TailModel("normal", int(x.size), tr, nig, n_eff=n_eff)
    if kind == "empirical":
        return TailModel(
            "empirical", int(x.size), tr, nig, sorted_tail=tuple(x.tolist()), n_eff=n_eff
        )
    u = float(np.quantile(x, 1.0 - tail_fraction))
    exc = x[x > u] - u
    # ties at the top (quantised or saturated indicators) can leave few strict exceedances
    if exc.size < GPD_MIN_EXCEEDANCES // 2 or np.ptp(exc) == 0:
        raise ValueError(
            f"gpd tail: only {exc.size} distinct exceedances, need {GPD_MIN_EXCEEDANCES // 2}"
        )
    xi, sigma = gpd_fit(exc)
    return TailModel(
        "gpd", int(x.size), tr, nig, u, float(xi), float(sigma), exc.size / x.size, tuple(x), n_eff
    )


# --------------------------------------------------------------------------- detection


@dataclass(frozen=True)
class Rate:
    """An observed proportion with its Clopper–Pearson interval (Clopper & Pearson 1934)."""

    value: float
    low: float
    high: float
    n: int

    def to_dict(self) -> dict[str, float | int]:
        """JSON-able form."""
        return asdict(self)


def proportion(successes: int, n: int, level: float = 0.95) -> Rate:
    """Exact binomial interval of ``successes / n``; NaN when ``n == 0``."""
    if n == 0:
        return Rate(math.nan, math.nan, math.nan, 0)
    a = (1 - level) / 2
    lo = 0.0 if successes == 0 else float(stats.beta.ppf(a, successes, n - successes + 1))
    hi = 1.0 if successes == n else float(stats.beta.ppf(1 - a, successes + 1, n - successes))
    return Rate(successes / n, lo, hi, n)


def exceedance_rate(values: ArrayLike, threshold: float, level: float = 0.95) -> Rate:
    """Fraction of finite ``values`` above ``threshold`` (PFA on healthy, PD on faulty data)."""
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[np.isfinite(v)]
    return proportion(int(np.count_nonzero(v > threshold)), int(v.size), level)


def runs_for_pfa(pfa: float, relative_error: float = 0.3) -> int:
    """Healthy samples needed to *check* a designed ``pfa`` empirically to ±``relative_error``.

    Binomial: n ≈ (1 − p)/(p·e²) for a 1-σ relative error ``e`` (used to report whether a
    baseline's runs support its limits).
    """
    _check_pfa(pfa)
    return math.ceil((1 - pfa) / (pfa * relative_error**2))
