"""The batch decision about a record: Šidák over its windows, any record length."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording
from epicycle.errors import ConfigError
from epicycle.pipeline.tsa.windows import MIN_RECORD_REVS
from epicycle.rules.baseline import Baseline, WindowDoc, baseline_from_dict, build_baseline
from epicycle.rules.diagnosis import diagnose, judge_group, per_window_pfa
from epicycle.rules.record_decision import count_rank, count_test_pfa, max_test_pfa
from epicycle.rules.ruleset import load_rules
from epicycle.rules.thresholds import proportion
from epicycle.rules.window_classes import class_for_record, fit_window_docs, short_window_revs


def _table(
    rng: np.random.Generator, n: int, sun_shift: float = 0.0, revs: int = 24
) -> pd.DataFrame:
    rpm = rng.uniform(900, 1100, n)
    return pd.DataFrame(
        {
            "rpm_mean": rpm,
            "rpm_min": rpm - 5,
            "rpm_max": rpm + 5,
            "regime": "stationary",
            "speed_quality": 1.0,
            "n_carrier_revs": float(revs),
            "sun_fault_db": rng.normal(-40, 2, n) + sun_shift,
            "planet1_fault_db": rng.normal(-42, 2, n),
            "planet2_fault_db": rng.normal(-42, 2, n),
            "planet1_local_db": rng.normal(0, 2, n),
            "planet2_local_db": rng.normal(0, 2, n),
            "ring_fault_db": rng.normal(-45, 2, n),
        }
    )


@pytest.fixture(scope="module")
def base() -> Baseline:
    b = build_baseline(
        _table(np.random.default_rng(0), 3000), rules=load_rules(), tail_kind="normal"
    )
    return b.model_copy(update={"extractor": {"kind": "pipeline", "window_revs": 24}})


def _rec() -> Recording:
    x = np.random.default_rng(1).normal(size=4096)
    return Recording([Channel("acc_ring", x, 4096.0, "acceleration", "m/s^2")], source="r.uff")


def test_short_window_ladder() -> None:
    assert short_window_revs(24) == (17, 12, 8, 6, 4)
    assert short_window_revs(31) == (22, 15, 11, 8, 5, 4)
    for w in (5, 16, 24, 31, 48, 93):
        ladder = short_window_revs(w)
        assert ladder[-1] == MIN_RECORD_REVS
        assert all(a > b for a, b in itertools.pairwise(ladder))
        # successive classes leave out at most 1 − 1/√2 of a record (+ rounding)
        for longer, shorter in zip((w, *ladder), ladder, strict=False):
            assert shorter / longer > 0.6
    assert short_window_revs(MIN_RECORD_REVS) == ()


@pytest.mark.parametrize("n", [1, 2, 7])
def test_per_window_pfa_gives_the_record_pfa(n: int) -> None:
    p = per_window_pfa(1e-2, n)
    assert 1.0 - (1.0 - p) ** n == pytest.approx(1e-2, rel=1e-12)
    assert (p == 1e-2) if n == 1 else (p < 1e-2 / n * 1.01)


@pytest.mark.slow
@pytest.mark.parametrize("windows", [1, 3])
def test_record_false_alarm_rate_is_the_designed_rate(base: Baseline, windows: int) -> None:
    # 1000 healthy records of 1 or 3 windows: the sun group's record-level alert rate must be
    # the designed 1 % (Clopper–Pearson 99 % interval), whatever the record length
    rng = np.random.default_rng(10 + windows)
    rules = load_rules()
    n_rec, flagged = 1000, 0
    for _ in range(n_rec):
        table = _table(rng, windows)
        group = rules.groups(table.columns)["sun"]
        res = judge_group(table, base, group)
        assert res is not None
        flagged += res.level >= 1
    rate = proportion(flagged, n_rec, level=0.99)
    assert rate.low <= base.pfa_alert <= rate.high, rate


def test_one_window_record_is_judged_where_persistence_never_fires(base: Baseline) -> None:
    table = _table(np.random.default_rng(3), 1, sun_shift=20.0)
    group = load_rules().groups(table.columns)["sun"]
    record = judge_group(table, base, group, decision="record")
    persistence = judge_group(table, base, group, decision="persistence")
    assert record is not None
    assert persistence is not None
    assert record.level == 2  # 10 σ over the alarm limit
    assert persistence.level == 0  # 2 of 3 can never be met by one window
    with pytest.raises(ValueError, match="decision"):
        judge_group(table, base, group, decision="2-of-3")


def test_record_limit_rises_with_the_number_of_windows(base: Baseline) -> None:
    group = load_rules().groups(_table(np.random.default_rng(0), 1).columns)["sun"]
    thresholds = []
    for n in (1, 4, 16):
        res = judge_group(_table(np.random.default_rng(4), n), base, group)
        assert res is not None
        thresholds.append(res.threshold)
    assert thresholds[0] == pytest.approx(base.health["sun"].limit(1e-2))
    assert thresholds[0] < thresholds[1] < thresholds[2]
    # with the count test beside it, the max test has half the record's PFA
    expected = base.health["sun"].limit(max_test_pfa(1e-2, 16, count_test=True))
    assert thresholds[2] == pytest.approx(expected)


@pytest.mark.parametrize(("windows", "r"), [(2, 2), (5, 2), (12, 3)])
def test_count_test_pfa_is_the_binomial_tail(windows: int, r: int) -> None:
    q = count_test_pfa(1e-2, windows, r)
    assert stats.binom.sf(r - 1, windows, q) == pytest.approx(0.5e-2, rel=1e-9)
    assert q > max_test_pfa(1e-2, windows, count_test=True)
    assert count_rank(2, 1) == 0
    assert count_rank(2, 2) == 0  # two windows: the max test only (correlated windows)
    assert count_rank(2, 5) == 2
    assert count_rank(3, 12) == 3


def test_a_fault_in_every_window_is_raised_by_the_count_test(base: Baseline) -> None:
    # each of 6 windows 3.2 σ above healthy: below the max test's alarm limit (Šidák at
    # 0.05 %/6, 3.7 σ), above the count test's (2 of 6 at 0.05 %, 2.8 σ)
    rng = np.random.default_rng(8)
    table = _table(rng, 6)
    tail = base.tail("sun_fault_db")
    z = 3.2
    table["sun_fault_db"] = tail.threshold(float(stats.norm.sf(z)))
    group = load_rules().groups(table.columns)["sun"]
    res = judge_group(table, base, group)
    assert res is not None
    assert res.level == 2
    assert res.threshold < res.value < base.health["sun"].limit(max_test_pfa(1e-3, 6, True))


def test_window_classes_round_trip_and_selection(base: Baseline) -> None:
    rng = np.random.default_rng(5)
    # shorter windows: wider healthy spread (fewer averages)
    tables = {}
    for revs in (12, 6):
        t = _table(rng, 600, revs=revs)
        t["sun_fault_db"] = rng.normal(-40, 2 * math.sqrt(24 / revs), 600)
        tables[revs] = t
    windows = fit_window_docs(tables, base, rules=load_rules())
    assert set(windows) == {"12", "6"}
    full = base.model_copy(update={"windows": windows})
    again = baseline_from_dict(full.to_json_dict())
    assert again.window_classes() == (6, 12, 24)
    assert class_for_record(again, 19) == 12
    assert class_for_record(again, 24) == 24
    assert class_for_record(again, 5) is None
    short = again.for_window(6)
    assert short.window_revs == 6
    assert short.windows == {}
    # the 6-revolution limit of sun_fault_db is wider than the 24-revolution one
    assert (
        short.tail("sun_fault_db").threshold(1e-2) > base.tail("sun_fault_db").threshold(1e-2) + 3
    )
    with pytest.raises(ConfigError, match="windows of 9"):
        again.for_window(9)
    doc = full.to_json_dict()
    doc["windows"]["x"] = doc["windows"].pop("6")
    with pytest.raises(ConfigError, match=r"windows\.x"):
        baseline_from_dict(doc)


def test_missing_local_evidence_falls_back_to_the_fault_lines(
    minimal_config: GearboxConfig, base: Baseline
) -> None:
    # a short window has no planet<k>_local_db: the planet is named by its fault lines
    rng = np.random.default_rng(6)
    healthy = _table(rng, 3000).drop(columns=["planet1_local_db", "planet2_local_db"])
    short = build_baseline(healthy, rules=load_rules(), tail_kind="normal")
    doc = WindowDoc(indicators=short.indicators, health=short.health, n_windows=3000)
    full = base.model_copy(update={"windows": {"12": doc}})
    table = _table(rng, 1, revs=12).drop(columns=["planet1_local_db", "planet2_local_db"])
    table["planet2_fault_db"] += 25.0
    d = diagnose(_rec(), minimal_config, full.for_window(12), table=table)
    assert d.verdict == "alarm"
    assert d.identified == ("planet", 2)
