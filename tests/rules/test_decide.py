"""Persistence / hysteresis / latching state machine on scripted sequences; gating."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from epicycle.rules import decide
from epicycle.rules.decide import ALARM, ALERT, HEALTHY, DecisionState, Levels
from epicycle.rules.ruleset import Gates

LV = Levels(alert_on=1.0, alert_off=0.5, alarm_on=2.0, alarm_off=1.5)


def test_k_of_n_entry() -> None:
    # k=3 of n=5: the third exceedance within five windows raises the alert
    levels, _ = decide.run([0, 1.2, 0, 1.2, 0, 1.2, 0.7, 0, 0], LV, k=3, n=5, latch=False)
    # 0.7 is above alert_off: only two of the last five sit below it, the alert holds; two
    # more zeros make three of the last five below alert_off and the alert clears
    assert levels.tolist() == [0, 0, 0, 0, 0, 1, 1, 1, 0]


def test_isolated_exceedances_never_raise() -> None:
    levels, _ = decide.run([1.2, 0, 0, 1.2, 0, 0, 1.2, 0, 0], LV, k=2, n=3, latch=False)
    assert levels.max() == HEALTHY


def test_hysteresis_holds_between_off_and_on() -> None:
    seq = [2.5, 2.5, 1.7, 1.7, 1.7, 1.2, 1.2, 0.7, 0.7, 0.4, 0.4]
    levels, st = decide.run(seq, LV, k=2, n=2, latch=False)
    # alarm after two windows ≥ 2; 1.7 sits above alarm_off (1.5): stays alarm;
    # two windows below 1.5 → alert; 0.7 is above alert_off: alert holds; two below 0.5 → healthy
    assert levels.tolist() == [0, 2, 2, 2, 2, 2, 1, 1, 1, 1, 0]
    assert [e[1:] for e in st.events] == [(0, 2), (2, 1), (1, 0)]


def test_without_hysteresis_the_same_sequence_chatters() -> None:
    flat = Levels(1.0, 1.0, 2.0, 2.0)
    seq = [2.5, 2.5, 1.9, 2.1, 1.9, 2.1, 1.9]
    with_h, _ = decide.run(seq, LV, k=1, n=1, latch=False)
    without, _ = decide.run(seq, flat, k=1, n=1, latch=False)
    assert np.count_nonzero(np.diff(with_h)) == 0
    assert np.count_nonzero(np.diff(without)) > 3


def test_latch_until_acknowledged() -> None:
    levels, st = decide.run([3, 3, 0, 0, 0, 0], LV, k=2, n=2, latch=True)
    assert levels.tolist() == [0, 2, 2, 2, 2, 2]
    assert st.level == HEALTHY
    assert st.reported == ALARM
    acked = decide.acknowledge(st)
    assert acked.reported == HEALTHY
    # acknowledging an active alarm keeps it shown (the latch drops to the current level)
    _, live = decide.run([3, 3], LV, k=2, n=2)
    assert decide.acknowledge(live).reported == ALARM


def test_gated_windows_do_not_vote() -> None:
    seq = [1.2, 1.2, 5.0, 5.0, 1.2]
    gates = [True, True, False, False, True]
    levels, st = decide.run(seq, LV, k=3, n=3, gates=gates, latch=False)
    # the two gated 5.0 windows are skipped: the third judged exceedance comes at window 4
    assert levels.tolist() == [0, 0, 0, 0, 1]
    assert st.gated == 2
    assert st.judged == 3


def test_nan_is_not_judged() -> None:
    levels, st = decide.run([1.2, np.nan, 1.2], LV, k=2, n=2)
    assert levels.tolist() == [0, 0, 1]
    assert st.gated == 1


@pytest.mark.parametrize("split", [1, 2, 3, 5, 7, 11])
def test_streaming_equals_batch(split: int) -> None:
    rng = np.random.default_rng(split)
    seq = rng.gamma(2.0, 0.6, 60)
    batch, final = decide.run(seq, LV, k=3, n=5)
    state = DecisionState()
    parts = []
    for start in range(0, seq.size, split):
        out, state = decide.run(seq[start : start + split], LV, k=3, n=5, state=state)
        state = DecisionState.from_dict(state.to_dict())  # persisted between blocks
        parts.append(out)
    assert np.concatenate(parts).tolist() == batch.tolist()
    assert state.level == final.level
    assert state.latched == final.latched


def test_step_by_step_reference_loop() -> None:
    # obviously-correct reference: count the last-n window exceedances directly (no hysteresis)
    flat = Levels(1.0, 1.0, 2.0, 2.0)
    rng = np.random.default_rng(1)
    seq = rng.uniform(0, 2.5, 200)
    out, _ = decide.run(seq, flat, k=1, n=1, latch=False)
    expected = np.where(seq >= 2.0, ALARM, np.where(seq >= 1.0, ALERT, HEALTHY))
    assert out.tolist() == expected.tolist()


def test_per_window_levels() -> None:
    low = Levels(1.0, 0.5, 2.0, 1.5)
    high = Levels(10.0, 5.0, 20.0, 15.0)
    out, _ = decide.run([3, 3, 3, 3], [low, low, high, high], k=1, n=1, latch=False)
    assert out.tolist() == [2, 2, 0, 0]
    with pytest.raises(ValueError, match="levels"):
        decide.run([1, 2], [low], k=1, n=1)


def test_levels_validation() -> None:
    with pytest.raises(ValueError, match="off level"):
        Levels(1.0, 1.5, 2.0, 1.5)
    with pytest.raises(ValueError, match="alarm_on"):
        Levels(2.0, 1.0, 1.0, 0.5)


def test_gate_mask() -> None:
    table = pd.DataFrame(
        {
            "rpm_mean": [100.0, 600.0, 900.0, np.nan],
            "regime": ["stationary", "run-up", "stationary", "stationary"],
            "speed_quality": [1.0, 1.0, 0.2, 1.0],
        }
    )
    gates = Gates(
        rpm_min=200, rpm_max=1000, regimes=("stationary", "run-up"), min_speed_quality=0.5
    )
    assert decide.gate_mask(table, gates).tolist() == [False, True, False, False]
    assert decide.gate_mask(table, Gates(regimes=("stationary",))).tolist() == [
        True,
        False,
        True,
        True,
    ]
    # a failed sensor closes every window of rules that need it (all sensors by default)
    assert not decide.gate_mask(table, Gates(), ["acc"]).any()
    assert decide.gate_mask(table, Gates(sensors=("other",)), ["acc"]).all()
    # generic mode: no operating columns, nothing is gated
    assert decide.gate_mask(pd.DataFrame({"x": [1, 2]}), gates).all()
