"""The blind evaluation harness (epicycle.rules.blind): plan, machines, summary arithmetic."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.config import load_config
from epicycle.errors import ConfigError
from epicycle.models.phenomenological import simulate_phenomenological
from epicycle.rules.blind import BlindCase, BlindOutcome, BlindSettings, plan_blind, summarise
from epicycle.rules.thresholds import proportion
from tests.conftest import CONFIGS


def test_plan_machines_cases_and_seeds() -> None:
    cfg = load_config(CONFIGS / "four_planet_sun_keyphasor.toml")
    st = BlindSettings(machines=3)
    plan = plan_blind(cfg, st)
    assert plan == plan_blind(cfg, st)  # reproducible
    assert len(plan) == 3
    seeds = []
    for m, (comm, tests) in enumerate(plan):
        assert len(comm) == 3
        assert all(c.fault == "none" and c.commissioning for c in comm)
        # 2 regimes × 2 healthy + 3 faults × 2 severities × 2 regimes
        assert len(tests) == 4 + 12
        assert {c.machine for c in comm + tests} == {m}
        assert len({c.machine_seed for c in comm + tests}) == 1
        faulty = [c for c in tests if c.fault != "none"]
        assert {(c.fault, c.severity, c.regime) for c in faulty} == {
            (f, s, r) for f in ("sun", "planet", "ring") for s in (0.5, 1.0)
            for r in ("stationary", "run-up")
        }  # fmt: skip
        assert all(1 <= c.planet <= 4 for c in tests)
        seeds += [c.seed for c in comm + tests]
    assert len(set(seeds)) == len(seeds)
    assert len({p[0][0].machine_seed for p in plan}) == 3
    with pytest.raises(ConfigError, match="faults"):
        BlindSettings(faults=("gear",))


def test_one_machine_many_records() -> None:
    """machine_seed fixes the machine; seed draws the record (noise, start angle, the fault)."""
    cfg = load_config(CONFIGS / "cantabria_b2b.toml")
    kw = {"duration_s": 0.5, "snr_db": 10.0, "fault": "planet"}
    a = simulate_phenomenological(cfg, seed=1, machine_seed=9, **kw)  # type: ignore[arg-type]
    b = simulate_phenomenological(cfg, seed=2, machine_seed=9, **kw)  # type: ignore[arg-type]
    c = simulate_phenomenological(cfg, seed=1, machine_seed=10, **kw)  # type: ignore[arg-type]
    fault_keys = {
        "impact_amplitude", "impact_jitter", "modulation_depth", "modulation_phase_rad",
        "modulation_width_cycles", "fault_tooth_rev", "ring_defect_rev", "flank",
    }  # fmt: skip
    da, db, dc = (r.metadata["draws"] for r in (a, b, c))
    same = {k for k in da if da[k] == db[k]}
    assert same >= set(da) - fault_keys
    assert da["fault_tooth_rev"] != db["fault_tooth_rev"]
    assert da["ring_amplitudes"] != dc["ring_amplitudes"]
    assert not np.allclose(a.channels["acc_ring"].samples, b.channels["acc_ring"].samples)


def _outcome(fault: str, regime: str, sev: float, verdict: str, named: str) -> BlindOutcome:
    case = BlindCase(0, 1, 2, regime, fault, sev, 2)
    return BlindOutcome(case, {"zero-shot": verdict}, {"zero-shot": named})


def test_summary_rates_and_intervals() -> None:
    outs = [_outcome("none", "stationary", 0.0, "healthy", "none") for _ in range(19)]
    outs.append(_outcome("none", "run-up", 0.0, "alert", "ring"))
    outs += [_outcome("sun", "stationary", 1.0, "alarm", "sun") for _ in range(8)]
    outs.append(_outcome("sun", "run-up", 0.5, "alert", "ring"))
    outs.append(_outcome("sun", "run-up", 0.5, "healthy", "none"))
    outs += [_outcome("planet", "stationary", 1.0, "alert", "planet1") for _ in range(2)]
    outs += [_outcome("planet", "stationary", 1.0, "alert", "planet2") for _ in range(2)]
    s = summarise(outs, "zero-shot")
    fa = s["case_false_alarm"]
    ref = proportion(1, 20)
    assert (fa["value"], fa["low"], fa["high"], fa["n"]) == (0.05, ref.low, ref.high, 20)
    assert s["false_alarm_by_regime"]["run-up"]["value"] == 1.0
    sun = s["detection"]["sun"]
    assert sun["pd"]["value"] == pytest.approx(0.9)
    assert sun["pd"]["low"] == pytest.approx(proportion(9, 10).low)
    assert sun["named_component"]["value"] == pytest.approx(8 / 9)
    assert sun["by_regime"]["run-up"]["value"] == 0.5
    assert sun["by_severity"]["0.5"]["value"] == 0.5
    assert sun["by_severity"]["1"]["value"] == 1.0
    planet = s["detection"]["planet"]
    assert planet["named_component"]["value"] == 1.0  # any planet names the component
    assert planet["named_exact"]["value"] == 0.5  # the true planet is planet 2
    assert s["identification"]["value"] == pytest.approx(12 / 13)
    lab = s["labels"]
    conf = np.array(s["confusion"])
    assert conf[lab.index("sun"), lab.index("none")] == 1  # the missed one
    assert conf[lab.index("none"), lab.index("ring")] == 1  # the false alarm
    assert conf.sum() == len(outs)


def test_evidence_apart_from_the_decision() -> None:
    from epicycle.rules.blind import evidence_summary

    def out(fault: str, margin: dict[str, float]) -> BlindOutcome:
        case = BlindCase(0, 1, 2, "stationary", fault, 1.0, 1)
        return BlindOutcome(case, {"m": "healthy"}, {"m": "none"}, margin={"m": margin}, windows=1)

    outs = [out("none", {"sun": -1.0, "ring": 0.5}), out("none", {"sun": -0.5, "ring": -2.0})]
    outs += [out("sun", {"sun": 0.2, "ring": -1.0}), out("sun", {"sun": -0.7, "ring": 0.0})]
    ev = evidence_summary(outs, "m")
    assert ev["sun"]["above_alert"]["value"] == 0.5
    assert ev["sun"]["healthy_above_alert"]["value"] == 0.0
    # faulty margins 0.2, −0.7 against healthy −1.0, −0.5: 3 of 4 pairs ordered right
    assert ev["sun"]["roc_auc"] == pytest.approx(0.75)
