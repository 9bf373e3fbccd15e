"""Fused health indicators: Šidák max-z and shrinkage T² against their designed PFA."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from epicycle.rules.baseline import Baseline, build_baseline
from epicycle.rules.fusion import max_score, probit_score, sidak_limit, sidak_pfa
from epicycle.rules.identify import Evidence, identify
from epicycle.rules.ruleset import RuleSet, ruleset_from_dict

NAMES = ("sun_fault_db", "sun_env_db", "sun_energy_ratio")


def _rules(fusion: str, pfa_alert: float = 1e-2) -> RuleSet:
    return ruleset_from_dict(
        {
            "pfa_alert": pfa_alert,
            "pfa_alarm": pfa_alert / 10,
            "rules": [
                {
                    "name": "sun",
                    "component": "sun",
                    "fusion": fusion,
                    "evidence": ["sun_fault_db"],
                }
            ],
        }
    )


def _correlated(rng: np.random.Generator, n: int, p: int, rho: float) -> pd.DataFrame:
    """n windows of p equicorrelated Gaussian indicators named sun_0 … sun_{p−1}."""
    common = rng.normal(size=(n, 1))
    x = math.sqrt(rho) * common + math.sqrt(1 - rho) * rng.normal(size=(n, p))
    return pd.DataFrame(x, columns=[f"sun_{i}" for i in range(p)])


def test_sidak_limit_analytic() -> None:
    assert sidak_limit(1, 1e-2) == pytest.approx(stats.norm.isf(1e-2))
    for p in (2, 5, 12):
        t = sidak_limit(p, 1e-3)
        assert stats.norm.cdf(t) ** p == pytest.approx(1 - 1e-3, rel=1e-12)
        assert sidak_pfa(p, t) == pytest.approx(1e-3, rel=1e-9)
    with pytest.raises(ValueError, match="pfa"):
        sidak_limit(0, 1e-3)


def test_probit_and_max_score() -> None:
    z = probit_score([0.5, stats.norm.sf(2.0), 0.0, np.nan])
    assert z[:2] == pytest.approx([0.0, 2.0])
    assert np.isfinite(z[2])
    assert np.isnan(z[3])
    m = max_score(np.array([[1.0, 3.0], [np.nan, 2.0], [-1.0, -2.0]]))
    assert m[0] == 3.0
    assert np.isnan(m[1])
    assert m[2] == -1.0


def _fresh_rate(base: Baseline, fresh: pd.DataFrame) -> float:
    hi = base.health_indicator(fresh, "sun")
    return float(np.mean(hi > base.health["sun"].alert))


@pytest.mark.parametrize("rho", [0.0, 0.7])
def test_max_z_false_alarms_within_factor_two(rho: float) -> None:
    rng = np.random.default_rng(3)
    base = build_baseline(_correlated(rng, 3000, 4, rho), rules=_rules("max"))
    assert base.health["sun"].fusion == "max"
    rate = _fresh_rate(base, _correlated(rng, 40_000, 4, rho))
    # Šidák: exact for independent indicators, conservative (never above) when correlated
    assert 0.5e-2 < rate < 2e-2
    if rho == 0.0:
        assert rate == pytest.approx(1e-2, rel=0.35)  # tail fitted on 3000 windows


def test_shrinkage_t2_false_alarms_within_factor_two() -> None:
    """Eight strongly correlated indicators from 300 windows: the Ledoit–Wolf correlation
    and the phase-II F limit keep the fresh-data rate within a factor 2 of the design."""
    rng = np.random.default_rng(4)
    base = build_baseline(_correlated(rng, 300, 8, 0.8), rules=_rules("t2"))
    rates = [_fresh_rate(base, _correlated(rng, 20_000, 8, 0.8)) for _ in range(2)]
    assert all(0.5e-2 < r < 2e-2 for r in rates)


def test_max_z_is_one_sided() -> None:
    rng = np.random.default_rng(5)
    healthy = _correlated(rng, 2000, 3, 0.3)
    low = pd.DataFrame(np.full((1, 3), -6.0), columns=healthy.columns)
    high = low.abs()
    for fusion, fires_low in (("max", False), ("t2", True)):
        base = build_baseline(healthy, rules=_rules(fusion))
        limit = base.health["sun"].alert
        assert bool(base.health_indicator(low, "sun")[0] > limit) is fires_low
        assert base.health_indicator(high, "sun")[0] > limit
        assert base.health["sun"].pfa_at(float(limit)) == pytest.approx(1e-2, rel=1e-6)


def test_exceedance_z_matches_slow_loop() -> None:
    rng = np.random.default_rng(6)
    base = build_baseline(_correlated(rng, 500, 2, 0.5), rules=_rules("max"))
    fresh = _correlated(rng, 7, 2, 0.5)
    fast = base.exceedance_z(fresh, ["sun_0", "sun_1"])
    for i in range(len(fresh)):
        for j, name in enumerate(["sun_0", "sun_1"]):
            q = float(base.tail(name).pfa_at(fresh[name].iloc[i])[0])
            assert fast[i, j] == pytest.approx(stats.norm.isf(q), rel=1e-9)


def test_identify_by_own_evidence_margin() -> None:
    ev = [
        # a neighbour's shape metrics fired harder, but its own fault lines are quiet
        Evidence("planet2", "planet", 2, 12.0, 2, margin=-0.5),
        Evidence("planet1", "planet", 1, 3.0, 0, margin=2.5),
        Evidence("sun", "sun", None, 2.0, 0, margin=0.1),
        Evidence("unknown", "unknown", None, 40.0, 1),
    ]
    assert identify(ev) == ("planet", 1)
    assert identify([ev[0], ev[3]]) == ("planet", 2)  # without rivals: the raised group
    assert identify([ev[1], ev[2]]) == ("none", None)  # nothing raised, nothing named


def test_exceedance_z_missing_nan_and_text_columns() -> None:
    """One pass over the columns keeps the per-column meaning: a column the table lacks and
    a NaN cell give NaN, a text column is read as numbers where it parses."""
    rng = np.random.default_rng(7)
    base = build_baseline(_correlated(rng, 500, 2, 0.5), rules=_rules("max"))
    fresh = _correlated(rng, 3, 2, 0.5)
    ref = base.exceedance_z(fresh, ["sun_0", "sun_1"])
    text = fresh.assign(sun_1=[str(v) for v in fresh["sun_1"]])
    text.loc[1, "sun_1"] = "n/a"
    z = base.exceedance_z(text, ["sun_1", "sun_0"])
    assert z[:, 1] == pytest.approx(ref[:, 0], rel=1e-12)
    assert z[[0, 2], 0] == pytest.approx(ref[[0, 2], 1], rel=1e-12)
    assert np.isnan(z[1, 0])
    assert np.isnan(base.exceedance_z(fresh.drop(columns="sun_0"), ["sun_0"])).all()


def test_predictive_sf_is_student_t_sf() -> None:
    rng = np.random.default_rng(8)
    base = build_baseline(_correlated(rng, 200, 1, 0.0), rules=_rules("max"))
    nig = base.tail("sun_0").nig
    y = np.array([-3.0, 0.0, 0.7, 4.0, 40.0, np.nan])
    want = stats.t.sf((y - nig.mu) / nig.predictive_scale, nig.dof)
    assert_allclose(nig.predictive_sf(y), want, rtol=1e-12, equal_nan=True)
