"""Tail models and designed-PFA thresholds on distributions with known quantiles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from epicycle.rules.thresholds import (
    NormalInverseGamma,
    TailModel,
    exceedance_rate,
    fit_tail,
    fit_transform,
    gpd_pwm,
    proportion,
    runs_for_pfa,
)


def _observed(tm: TailModel, fresh: np.ndarray, pfa: float) -> float:
    return exceedance_rate(fresh, tm.threshold(pfa)).value


@pytest.mark.parametrize("kind", ["normal", "gpd"])
@pytest.mark.parametrize(
    "draw",
    [
        lambda rng, n: rng.normal(5.0, 2.0, n),
        lambda rng, n: rng.lognormal(1.0, 0.5, n),
    ],
    ids=["normal", "lognormal"],
)
def test_designed_pfa_is_reproduced(kind: str, draw: object) -> None:
    rng = np.random.default_rng(3)
    tm = fit_tail(draw(rng, 3000), kind=kind)  # type: ignore[operator]
    fresh = draw(rng, 400_000)  # type: ignore[operator]
    # threshold estimation from 3000 samples: ~11 % (1e-2) and ~25 % (1e-3) relative spread
    assert _observed(tm, fresh, 1e-2) == pytest.approx(1e-2, rel=0.35)
    assert _observed(tm, fresh, 1e-3) == pytest.approx(1e-3, rel=0.6)


def test_untransformed_normal_misses_lognormal_tail() -> None:
    # the check above can fail: a plain normal fit on lognormal data is far off at 1e-3
    rng = np.random.default_rng(4)
    tm = fit_tail(rng.lognormal(1.0, 0.5, 3000), kind="normal", transform="none")
    fresh = rng.lognormal(1.0, 0.5, 400_000)
    assert _observed(tm, fresh, 1e-3) > 3e-3


def test_normal_limit_matches_analytic_quantile() -> None:
    rng = np.random.default_rng(5)
    tm = fit_tail(rng.normal(0.0, 1.0, 20_000), kind="normal", transform="none")
    assert tm.threshold(1e-3) == pytest.approx(stats.norm.isf(1e-3), abs=0.06)
    assert tm.pfa_at(tm.threshold(1e-2))[0] == pytest.approx(1e-2, rel=1e-6)


def test_gpd_tail_of_exponential_matches_analytic() -> None:
    # exponential = GPD with ξ = 0: quantile −ln(p)
    rng = np.random.default_rng(6)
    tm = fit_tail(rng.exponential(1.0, 5000), kind="gpd")
    assert tm.threshold(1e-3) == pytest.approx(-math.log(1e-3), rel=0.1)
    assert tm.pfa_at(tm.threshold(1e-3))[0] == pytest.approx(1e-3, rel=1e-6)
    lo, hi = tm.threshold_interval(1e-3)
    assert lo < tm.threshold(1e-3) < hi


def test_gpd_pwm_recovers_parameters() -> None:
    x = stats.genpareto.rvs(0.2, scale=2.0, size=50_000, random_state=np.random.default_rng(7))
    xi, sigma = gpd_pwm(x)
    assert xi == pytest.approx(0.2, abs=0.03)
    assert sigma == pytest.approx(2.0, rel=0.03)


@pytest.mark.parametrize("kind", ["box-cox", "yeo-johnson"])
def test_transform_round_trip(kind: str) -> None:
    rng = np.random.default_rng(8)
    x = rng.lognormal(0.0, 0.7, 500) if kind == "box-cox" else rng.standard_t(4, 500)
    tr = fit_transform(x, kind)  # type: ignore[arg-type]
    assert tr.kind == kind
    np.testing.assert_allclose(tr.inverse(tr.forward(x)), x, rtol=1e-9, atol=1e-9)


def test_box_cox_finds_log_for_lognormal() -> None:
    tr = fit_transform(np.random.default_rng(9).lognormal(0.0, 0.5, 5000))
    assert tr.kind == "box-cox"
    assert abs(tr.lmbda) < 0.1


def test_nig_sequential_update_equals_batch() -> None:
    rng = np.random.default_rng(10)
    a, b = rng.normal(1.0, 2.0, 40), rng.normal(1.0, 2.0, 60)
    seq = NormalInverseGamma.from_samples(a).update(b)
    batch = NormalInverseGamma.from_samples(np.concatenate([a, b]))
    for field in ("mu", "kappa", "alpha", "beta"):
        assert getattr(seq, field) == pytest.approx(getattr(batch, field), rel=1e-12)


def test_flat_prior_predictive_is_classical_prediction_bound() -> None:
    y = np.random.default_rng(11).normal(3.0, 1.5, 12)
    nig = NormalInverseGamma.from_samples(y)
    n, s = y.size, y.std(ddof=1)
    expected = y.mean() + stats.t.isf(1e-2, n - 1) * s * math.sqrt(1 + 1 / n)
    assert nig.predictive_isf(1e-2) == pytest.approx(expected, rel=1e-10)


def test_prior_weight_in_posterior_mean() -> None:
    prior = NormalInverseGamma.prior(10.0, 1.0, strength=30.0)
    y = np.full(10, 0.0) + np.linspace(-0.1, 0.1, 10)
    post = prior.update(y)
    assert post.mu == pytest.approx(30 * 10.0 / 40, rel=1e-12)
    assert post.kappa == 40


def test_few_samples_give_wide_but_finite_limits() -> None:
    rng = np.random.default_rng(12)
    few = fit_tail(rng.normal(0, 1, 6), transform="none")
    many = fit_tail(rng.normal(0, 1, 600), transform="none", kind="normal")
    w_few = np.diff(few.threshold_interval(1e-3))[0]
    w_many = np.diff(many.threshold_interval(1e-3))[0]
    assert np.isfinite(w_few)
    assert w_few > 4 * w_many
    assert few.threshold(1e-3) > many.threshold(1e-3)


def test_clopper_pearson_known_values() -> None:
    r = proportion(0, 10)
    assert r.high == pytest.approx(1 - 0.025 ** (1 / 10), rel=1e-9)
    r = proportion(5, 10)
    assert r.low == pytest.approx(stats.beta.ppf(0.025, 5, 6))
    assert math.isnan(proportion(0, 0).value)


def test_runs_for_pfa() -> None:
    assert runs_for_pfa(1e-2, 0.3) == math.ceil(0.99 / (1e-2 * 0.09))
    with pytest.raises(ValueError, match="pfa"):
        runs_for_pfa(0.0)


def test_tail_model_dict_round_trip() -> None:
    tm = fit_tail(np.random.default_rng(13).gumbel(0, 1, 800), kind="gpd")
    again = TailModel.from_dict(tm.to_dict())
    assert again.threshold(1e-3) == tm.threshold(1e-3)
    assert again.pfa_at(2.0)[0] == tm.pfa_at(2.0)[0]


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="at least 3"):
        fit_tail([1.0, np.nan])
    with pytest.raises(ValueError, match="positive"):
        fit_transform([-1.0, 1.0, 2.0], "box-cox")


def test_limits_are_finite_for_heavy_tails() -> None:
    # Box–Cox would pick λ < 0 here, whose support ends below the far quantiles
    x = stats.pareto.rvs(1.5, size=200, random_state=np.random.default_rng(14))
    tm = fit_tail(x, kind="normal")
    assert tm.transform.lmbda >= 0.0
    for pfa in (1e-2, 1e-4, 1e-6):
        assert np.isfinite(tm.threshold(pfa))
        assert np.all(np.isfinite(tm.threshold_interval(pfa)))


def test_tied_top_values_fall_back_to_normal() -> None:
    # a saturated indicator: 20 % of the samples share the maximum
    x = np.concatenate([np.random.default_rng(15).normal(0, 1, 800), np.full(200, 3.0)])
    tm = fit_tail(x)
    assert tm.kind == "normal"
    with pytest.raises(ValueError, match="exceedances"):
        fit_tail(x, kind="gpd")


def test_power_llf_matches_scipy() -> None:
    from epicycle.rules.thresholds import _power_llf

    rng = np.random.default_rng(16)
    u, v = rng.lognormal(0, 0.5, 200), rng.normal(0, 1, 200)
    for lm in (0.0, 0.3, 1.0, 1.7):
        assert _power_llf(u, lm, "box-cox") == pytest.approx(stats.boxcox_llf(lm, u), rel=1e-10)
        assert _power_llf(v, lm, "yeo-johnson") == pytest.approx(
            stats.yeojohnson_llf(lm, v), rel=1e-10
        )


def test_gpd_fit_bounds_short_tails_on_small_samples() -> None:
    from epicycle.rules.thresholds import GPD_FREE_SHAPE_EXCEEDANCES, gpd_fit, gpd_pwm

    rng = np.random.default_rng(11)
    # uniform excesses: a bounded tail, PWM shape −1 in expectation
    small = rng.uniform(0.0, 2.0, 24)
    assert gpd_pwm(small)[0] < -0.3
    assert gpd_fit(small) == (0.0, pytest.approx(float(np.mean(small))))
    large = rng.uniform(0.0, 2.0, 4 * GPD_FREE_SHAPE_EXCEEDANCES)
    assert gpd_fit(large) == gpd_pwm(large)  # enough exceedances: the estimate stands
    heavy = rng.pareto(3.0, 24)  # ξ = 1/3 > 0 is never altered
    assert gpd_fit(heavy) == gpd_pwm(heavy)


def test_small_sample_alarm_limit_is_not_the_sample_maximum() -> None:
    """A bounded-looking tail from 240 samples must still extrapolate past its maximum."""
    rng = np.random.default_rng(12)
    x = rng.normal(size=240)
    tm = fit_tail(x)
    assert tm.kind == "gpd"
    limit = tm.threshold(1e-3)
    assert limit > x.max()
    # errs on the quiet side, within a factor 20 of the design (true N(0,1) tail)
    assert 5e-5 < stats.norm.sf(limit) < 1.5e-3


def _clustered(rng: np.random.Generator, runs: int, per_run: int, icc: float) -> np.ndarray:
    """N(0, 1) marginal whose share ``icc`` of the variance is shared within a run."""
    offsets = rng.normal(0.0, math.sqrt(icc), runs)
    within = rng.normal(0.0, math.sqrt(1.0 - icc), (runs, per_run))
    return np.asarray((offsets[:, None] + within).ravel())


def test_run_count_as_effective_n_restores_interval_coverage() -> None:
    # 20 runs × 20 windows, 90 % of the variance between runs: Kish's n_eff = 400/18.1 ≈ 22,
    # so intervals counting 400 windows are far too narrow to cover the true 1e-2 quantile
    rng = np.random.default_rng(20)
    true = stats.norm.isf(1e-2)
    covered = {"runs": 0, "windows": 0}
    trials = 150
    for _ in range(trials):
        x = _clustered(rng, 20, 20, 0.9)
        for key, n_eff in (("runs", 20.0), ("windows", None)):
            lo, hi = fit_tail(x, kind="normal", transform="none", n_eff=n_eff).threshold_interval(
                1e-2
            )
            covered[key] += int(lo <= true <= hi)
    assert covered["runs"] / trials > 0.8  # 90 % interval
    assert covered["windows"] / trials < 0.5


@pytest.mark.parametrize("kind", ["normal", "gpd", "empirical"])
def test_effective_n_widens_intervals_not_limits(kind: str) -> None:
    x = np.random.default_rng(21).normal(0.0, 1.0, 2000)
    all_n = fit_tail(x, kind=kind)  # type: ignore[arg-type]
    runs = fit_tail(x, kind=kind, n_eff=20)  # type: ignore[arg-type]
    assert runs.n_eff == 20
    assert runs.effective_n == 20
    assert all_n.effective_n == 2000
    pfa = 1e-2
    assert runs.threshold(pfa) == all_n.threshold(pfa)
    w_all, w_runs = (np.diff(t.threshold_interval(pfa))[0] for t in (all_n, runs))
    # interval widths scale as 1/√n: √(2000/20) = 10 (NIG rescaling: approximately)
    assert w_runs / w_all == pytest.approx(10.0, rel=0.25)
    lo, hi = runs.threshold_interval(pfa)
    assert lo < runs.threshold(pfa) < hi
    again = TailModel.from_dict(runs.to_dict())
    assert again.threshold_interval(pfa) == runs.threshold_interval(pfa)


def test_nig_information_fraction_keeps_mean_and_spread() -> None:
    nig = NormalInverseGamma.from_samples(np.random.default_rng(22).normal(2.0, 3.0, 500))
    part = nig.with_information(0.1)
    assert part.mu == nig.mu
    assert part.std == pytest.approx(nig.std, rel=1e-12)
    assert part.kappa == pytest.approx(50.0)
    assert part.dof == pytest.approx(0.1 * nig.dof)
    with pytest.raises(ValueError, match="fraction"):
        nig.with_information(0.0)
    with pytest.raises(ValueError, match="n_eff"):
        fit_tail([1.0, 2.0, 3.0], n_eff=0.0)


@pytest.mark.parametrize("kind", ["gpd", "empirical"])
def test_widened_intervals_keep_to_the_support(kind: str) -> None:
    # a kurtosis-like positive indicator: a symmetric widening would cross zero
    x = np.random.default_rng(23).lognormal(0.0, 1.0, 600)
    tm = fit_tail(x, kind=kind, n_eff=4)  # type: ignore[arg-type]
    assert tm.transform.kind == "box-cox"
    lo, hi = tm.threshold_interval(1e-2)
    assert 0.0 <= lo < tm.threshold(1e-2) < hi
    wide = fit_tail(x, kind=kind)  # type: ignore[arg-type]
    w_lo, w_hi = wide.threshold_interval(1e-2)
    assert lo <= w_lo
    assert hi > w_hi
