"""Baselines: per-bin limits, fused HI, JSON round trip and validation, commissioning."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from epicycle.errors import ConfigError
from epicycle.rules.baseline import (
    SCHEMA_VERSION,
    Baseline,
    Bins,
    baseline_from_dict,
    build_baseline,
    commission,
    hotelling_limit,
    load_baseline,
    mahalanobis,
    recording_predictive,
)


def _table(rng: np.random.Generator, n: int, shift: float = 0.0) -> pd.DataFrame:
    rpm = rng.uniform(0, 1500, n)
    a = rng.normal(0, 1, n)
    b = 0.8 * a + 0.6 * rng.normal(0, 1, n)
    return pd.DataFrame(
        {
            # the level of sun_fault_db depends on speed: bins matter
            "sun_fault_db": a + np.where(rpm > 750, 3.0, 0.0) + shift,
            "sun_kurtosis": np.exp(0.3 * b + 0.3 * shift),
            "raw_rms": rng.lognormal(0, 0.2, n),
            "rpm_mean": rpm,
            "load_nm": rng.uniform(100, 1100, n),
        }
    )


BINS = Bins(rpm_edges=(0.0, 750.0, 1500.0), load_edges=(100.0, 1100.0))


@pytest.fixture(scope="module")
def base() -> Baseline:
    rng = np.random.default_rng(0)
    faulty = _table(rng, 400, shift=3.0).assign(fault="sun-crack")
    # bins, not the regression normaliser, are under test here
    return build_baseline(_table(rng, 3000), faulty=faulty, bins=BINS, normalise=False)


def test_bin_limits_follow_operating_point(base: Baseline) -> None:
    slow = base.level("sun_fault_db", "alert", "s0_l0")
    fast = base.level("sun_fault_db", "alert", "s1_l0")
    assert fast - slow == pytest.approx(3.0, abs=0.3)
    assert slow == pytest.approx(stats.norm.isf(1e-2), abs=0.2)


def test_designed_pfa_per_bin_on_fresh_data(base: Baseline) -> None:
    fresh = _table(np.random.default_rng(1), 100_000)
    keys = base.bins.keys_of(fresh)
    x = fresh["sun_fault_db"].to_numpy()
    table = {k: base.level("sun_fault_db", "alert", k) for k in set(keys)}
    limits = np.array([table[k] for k in keys])
    assert np.mean(x > limits) == pytest.approx(1e-2, rel=0.35)


def test_fused_hi_false_alarm_within_factor_two(base: Baseline) -> None:
    fresh = _table(np.random.default_rng(2), 100_000)
    hi = base.health_indicator(fresh, "sun")
    doc = base.health["sun"]
    assert np.mean(hi > doc.alert) == pytest.approx(1e-2, rel=0.5)
    assert np.mean(hi > doc.alarm) == pytest.approx(1e-3, rel=1.0)


def test_detection_rates_per_indicator_and_hi(base: Baseline) -> None:
    det = base.detection
    # z-shift (3, 3) through correlation 0.8: HI² is noncentral χ²(2, δ² = 18/1.8)
    expected = stats.ncx2.sf(base.health["sun"].alert ** 2, 2, 18 / 1.8)
    assert det["hi:sun"]["sun-crack"]["alert"] == pytest.approx(expected, abs=0.08)
    # a 3σ shift against each bin's 1e-3 limit (the fast bin's level is 3 higher)
    for key, offset in (("s0_l0", 0.0), ("s1_l0", 3.0)):
        limit = base.level("sun_fault_db", "alarm", key) - offset
        assert stats.norm.isf(5e-3) < limit < stats.norm.isf(2e-4)
    limits = [base.level("sun_fault_db", "alarm", k) - o for k, o in (("s0_l0", 0), ("s1_l0", 3))]
    expected = float(np.mean(stats.norm.sf(np.array(limits) - 3.0)))
    assert det["sun_fault_db"]["sun-crack"]["alarm"] == pytest.approx(expected, abs=0.07)
    assert det["raw_rms"]["sun-crack"]["alert"] < 0.05
    assert det["sun_fault_db"]["sun-crack"]["n"] == 400


def test_mahalanobis_matches_loop() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 4))
    corr = a @ a.T + 4 * np.eye(4)
    z = rng.normal(size=(50, 4))
    inv = np.linalg.inv(corr)
    expected = [math.sqrt(float(row @ inv @ row)) for row in z]
    np.testing.assert_allclose(mahalanobis(z, corr), expected, rtol=1e-10)


def test_hotelling_limit_tends_to_chi() -> None:
    assert hotelling_limit(3, 1e7, 1e-3) == pytest.approx(
        math.sqrt(stats.chi2.isf(1e-3, 3)), rel=1e-3
    )
    assert hotelling_limit(3, 10, 1e-3) > 2 * hotelling_limit(3, 1e4, 1e-3)


def test_json_round_trip(base: Baseline, tmp_path: Path) -> None:
    path = tmp_path / "b.json"
    base.save(path)
    text = path.read_text(encoding="utf-8")
    assert "Infinity" not in text
    assert "NaN" not in text
    again = load_baseline(path)
    assert again.to_json_dict() == base.to_json_dict()
    fresh = _table(np.random.default_rng(4), 50)
    np.testing.assert_array_equal(
        again.health_indicator(fresh, "sun"), base.health_indicator(fresh, "sun")
    )


def _doc(base: Baseline) -> dict:
    return json.loads(json.dumps(base.to_json_dict()))


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda d: d.pop("pfa_alert"), "pfa_alert"),
        (lambda d: d.update(schema_version=99), "schema_version"),
        (
            lambda d: d["indicators"]["raw_rms"]["bins"]["all"]["tail"]["nig"].update(alpha=-1),
            "indicators.raw_rms.bins.all.tail.nig.alpha",
        ),
        (lambda d: d["indicators"]["raw_rms"]["bins"].pop("all"), "indicators.raw_rms.bins"),
        (lambda d: d["health"]["sun"].update(correlation=[[1.0]]), "health.sun.correlation"),
        (
            lambda d: d["health"]["sun"].update(correlation=[[1.0, 2.0], [2.0, 1.0]]),
            "health.sun.correlation",
        ),
        (lambda d: d.update(extra=1), "extra"),
    ],
)
def test_validation_names_the_key(base: Baseline, mutate: object, key: str) -> None:
    doc = _doc(base)
    mutate(doc)  # type: ignore[operator]
    with pytest.raises(ConfigError) as err:
        baseline_from_dict(doc, source="b.json")
    assert err.value.key == key
    assert "b.json" in str(err.value)


def test_load_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_baseline(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_baseline(tmp_path / "missing.json")


def test_few_runs_still_load_and_report_uncertainty(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    few = build_baseline(_table(rng, 8))
    many = build_baseline(_table(rng, 2000))
    few.save(tmp_path / "few.json")
    again = load_baseline(tmp_path / "few.json")
    s_few, s_many = again.summary()["raw_rms"], many.summary()["raw_rms"]
    width = lambda s: s["alarm"]["high"] - s["alarm"]["low"]  # noqa: E731
    assert s_few["n"] == 8
    assert math.isfinite(width(s_few))
    assert width(s_few) > 3 * width(s_many)
    assert again.summary()["hi:sun"]["alarm"] > 2 * many.summary()["hi:sun"]["alarm"]


def test_commissioning_moves_from_prior_to_data() -> None:
    rng = np.random.default_rng(6)
    prior = build_baseline(_table(rng, 2000), tail_kind="normal", normalise=False)
    machine = _table(rng, 2000)
    machine["raw_rms"] *= 2.0  # the real machine is twice as loud as the model
    prior_alert = prior.level("raw_rms", "alert")
    few = commission(machine.iloc[:5], prior=prior, prior_strength=50)
    lots = commission(machine, prior=prior, prior_strength=50)
    data_only = build_baseline(machine, tail_kind="normal", normalise=False).level(
        "raw_rms", "alert"
    )
    assert abs(few.level("raw_rms", "alert") - prior_alert) < 0.2 * prior_alert
    assert lots.level("raw_rms", "alert") == pytest.approx(data_only, rel=0.05)
    assert lots.provenance.kind == "lpm+commissioned"
    assert lots.provenance.prior_strength == 50
    # posterior mean (transformed units) is the ν0-weighted mix of prior and data
    tm_p = prior.tail("raw_rms")
    y = tm_p.transform.forward(machine["raw_rms"].to_numpy())
    mu = lots.tail("raw_rms").nig.mu
    assert mu == pytest.approx((50 * tm_p.nig.mu + y.size * y.mean()) / (50 + y.size), rel=1e-9)
    assert lots.health["sun"].n == pytest.approx(50 + 2000)


def test_generic_commissioning_without_prior() -> None:
    rng = np.random.default_rng(7)
    table = pd.DataFrame(
        {"rms__a1": rng.lognormal(0, 0.1, 60), "kurtosis__a1": rng.normal(3, 0.2, 60)}
    )
    base = commission(table, recordings=("a.csv",))
    assert base.provenance.kind == "commissioned"
    assert base.provenance.recordings == ("a.csv",)
    assert set(base.health) == {"unknown"}


def test_recording_predictive_carries_between_recording_spread() -> None:
    rng = np.random.default_rng(8)
    means = [0.0, 1.0, 2.0]
    table = pd.DataFrame(
        {
            "x": np.concatenate([m + 0.05 * rng.normal(size=40) for m in means]),
            "recording": np.repeat([0, 1, 2], 40),
        }
    )
    out = recording_predictive(table)
    # a new recording deviates from the mean of the others by R/(R−1) times its own deviation
    assert out["x"].std() > 1.4 * table["x"].std()
    # recording 0 is judged against the mean of recordings 1 and 2 (1.5): residual −1.5
    first = out["x"][table["recording"] == 0].mean()
    assert first == pytest.approx(-1.5 + 1.0, abs=0.05)
    assert recording_predictive(table.iloc[:40]).equals(table.iloc[:40])


def test_operating_normalisation_sharpens_limits() -> None:
    rng = np.random.default_rng(9)

    def table(n: int, shift: float = 0.0) -> pd.DataFrame:
        rpm, load = rng.uniform(300, 1500, n), rng.uniform(100, 1100, n)
        trend = 4.0 * (rpm / 1500) ** 2 + 2.0 * load / 1100  # healthy trend over the envelope
        return pd.DataFrame(
            {
                "sun_fault_db": trend + rng.normal(0, 0.5, n) + shift,
                "ring_rms": np.exp(0.5 * rpm / 1500 + rng.normal(0, 0.1, n)),
                "rpm_mean": rpm,
                "load_nm": load,
            }
        )

    healthy = table(2000)
    norm = build_baseline(healthy, normalise=True)
    pooled = build_baseline(healthy)
    assert norm.normaliser is not None
    assert norm.normaliser.log["ring_rms"]  # positive amplitudes: multiplicative trend
    fresh = table(50_000)
    faulty = table(2000, shift=2.0)
    for base in (norm, pooled):
        x = _column_of(base.prepare(fresh), "sun_fault_db")
        assert np.mean(x > base.level("sun_fault_db", "alert")) == pytest.approx(1e-2, rel=0.35)
    pd_norm = np.mean(
        _column_of(norm.prepare(faulty), "sun_fault_db") > norm.level("sun_fault_db", "alert")
    )
    pd_pooled = np.mean(faulty["sun_fault_db"] > pooled.level("sun_fault_db", "alert"))
    assert pd_norm > 0.9
    assert pd_pooled < 0.5
    # the normaliser survives the JSON round trip
    again = baseline_from_dict(json.loads(json.dumps(norm.to_json_dict())))
    np.testing.assert_allclose(
        again.health_indicator(fresh.iloc[:20], "sun"),
        norm.health_indicator(fresh.iloc[:20], "sun"),
    )


def _column_of(table: pd.DataFrame, name: str) -> np.ndarray:
    return table[name].to_numpy(dtype=float)


def _runs(rng: np.random.Generator, n_runs: int, per_run: int, between: float) -> pd.DataFrame:
    offsets = rng.normal(0, between, n_runs)
    x = np.concatenate([o + rng.normal(0, 1.0, per_run) for o in offsets])
    return pd.DataFrame({"ring_fault_db": x, "case": np.repeat(np.arange(n_runs), per_run)})


def test_held_out_pfa_matches_design_with_enough_independent_runs() -> None:
    base = build_baseline(_runs(np.random.default_rng(10), 300, 4, 0.0))
    cv = base.calibration["ring_fault_db"]
    assert cv["n"] == 1200
    assert cv["alert"] == pytest.approx(1e-2, abs=0.007)
    assert base.summary()["ring_fault_db"]["held_out_pfa"] == cv


def test_held_out_pfa_exposes_too_few_runs() -> None:
    # five runs whose offsets dominate: held-out runs exceed the limits far more often
    rates = [
        build_baseline(_runs(np.random.default_rng(s), 5, 60, 3.0)).calibration["ring_fault_db"][
            "alert"
        ]
        for s in range(6)
    ]
    assert np.mean(rates) > 5e-2


def test_limit_intervals_count_runs_not_windows(tmp_path: Path) -> None:
    # the same 400 windows, once as 8 runs of 50, once as 400 single-window runs: the limits
    # agree, the 8-run baseline says they are ~√50 times less certain
    x = np.random.default_rng(11).normal(0.0, 1.0, 400)
    few = build_baseline(pd.DataFrame({"ring_fault_db": x, "case": np.repeat(np.arange(8), 50)}))
    many = build_baseline(pd.DataFrame({"ring_fault_db": x, "case": np.arange(400)}))
    few.save(tmp_path / "few.json")
    s_few = load_baseline(tmp_path / "few.json").summary()["ring_fault_db"]
    s_many = many.summary()["ring_fault_db"]
    assert (s_few["n"], s_few["n_eff"]) == (400, 8)
    assert (s_many["n"], s_many["n_eff"]) == (400, 400)
    for level in ("alert", "alarm"):
        f, m = s_few[level], s_many[level]
        assert f["value"] == pytest.approx(m["value"], rel=1e-12)
        assert f["high"] - f["low"] > 4 * (m["high"] - m["low"])
        assert f["low"] <= f["value"] <= f["high"]


def test_few_correlated_runs_widen_intervals_in_every_bin() -> None:
    rng = np.random.default_rng(12)
    bins = Bins(rpm_edges=(0.0, 750.0, 1500.0))

    def runs(n_runs: int, per_run: int) -> pd.DataFrame:
        t = _runs(rng, n_runs, per_run, between=2.0)
        return t.assign(rpm_mean=np.repeat(rng.uniform(0, 1500, n_runs), per_run))

    few, many = build_baseline(runs(80, 10), bins=bins), build_baseline(runs(800, 1), bins=bins)
    for key in ("all", "s0_l0"):
        tf, tm = few.tail("ring_fault_db", key), many.tail("ring_fault_db", key)
        assert tf.n_eff is not None
        assert tm.n_eff is not None
        assert tf.n_eff < 0.15 * tf.n  # one tenth of the windows are independent
        assert tm.n_eff == tm.n
        w_few = np.diff(tf.threshold_interval(1e-2))[0]
        w_many = np.diff(tm.threshold_interval(1e-2))[0]
        assert w_few > 2 * w_many


def test_version_1_documents_still_load(base: Baseline) -> None:
    doc = _doc(base)
    doc["schema_version"] = 1
    doc["provenance"].pop("defect_model", None)
    for ind in doc["indicators"].values():
        for b in ind["bins"].values():
            b["tail"].pop("n_eff", None)
    old = baseline_from_dict(doc)
    assert old.schema_version == SCHEMA_VERSION  # held as the current version, a superset of 1
    fresh = _table(np.random.default_rng(13), 20)
    np.testing.assert_array_equal(
        old.health_indicator(fresh, "sun"), base.health_indicator(fresh, "sun")
    )
    doc["schema_version"] = True  # JSON true is not version 1
    with pytest.raises(ConfigError, match="schema_version"):
        baseline_from_dict(doc)
