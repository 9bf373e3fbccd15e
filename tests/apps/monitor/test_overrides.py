"""Operator overrides: per-rule bypass and the global inhibit (events, no alarms, checkpoint)."""

from __future__ import annotations

import json

import pytest

from epicycle.apps.cli import main
from epicycle.apps.monitor import store
from epicycle.apps.monitor.http import health_doc
from epicycle.apps.monitor.operator import Change
from epicycle.apps.monitor.processing import Processor, ProcessorSettings, Step
from epicycle.config import load_config
from epicycle.errors import ConfigError
from epicycle.pipeline.streaming import StreamSettings
from epicycle.rules.ruleset import load_rules, ruleset_from_dict
from epicycle.rules.stream_judge import StreamJudge
from tests.apps.monitor import RULES_TOML
from tests.apps.monitor import run_events as _run
from tests.apps.monitor.conftest import CONFIG

RULE = {
    "name": "planet-fault",
    "component": "planet",
    "indicators": ["planet*_fault_db"],
    "health_indicator": False,
    "alert": 4.0,
    "alert_off": 2.0,
    "alarm": 8.0,
    "alarm_off": 5.0,
    "persistence": {"k": 2, "n": 3},
    "latch": True,
}


@pytest.fixture
def proc() -> Processor:
    cfg = load_config(CONFIG)
    judge = StreamJudge(ruleset_from_dict({"rules": [RULE]}))
    return Processor(cfg, judge, ProcessorSettings(StreamSettings(24)), "m", "src")


def _rows(proc: Processor, values3: list[float]) -> list:
    """Judge one window per value of planet 3's evidence (planets 1, 2 healthy)."""
    events = []
    for v in values3:
        step = Step()
        w = proc.window
        row = {
            "t_start_s": 5.0 * w,
            "t_end_s": 5.0 * w + 5.0,
            "speed_quality": 1.0,
            "planet1_fault_db": 0.0,
            "planet2_fault_db": 0.0,
            "planet3_fault_db": v,
        }
        proc._judge_rows([row], step)
        events += step.events
    return events


def _kinds(events: list) -> list[tuple[str, str | None]]:
    return [(e.kind, e.rule) for e in events]


def test_a_bypassed_rule_is_computed_but_raises_nothing_until_released(proc) -> None:
    _rows(proc, [0.0, 0.0])  # the groups exist (planet1..3)
    on = proc.operator_change(Change("bypass", "planet3", True, "ana", "cable repair WO-17", 7))
    assert _kinds(on) == [("bypass", "planet3")]
    ev = on[0]
    assert ev.stream == "machine"
    assert (ev.component, ev.planet, ev.level) == ("planet", 3, "healthy")
    assert (
        ev.payload.items() >= {"active": True, "by": "ana", "reason": "cable repair WO-17"}.items()
    )
    # a fault during the bypass: no alarm event, but the level is computed and shown
    assert _rows(proc, [12.0, 12.0, 12.0]) == []
    assert proc.state_doc()["levels"]["planet3"] == "alarm"
    assert set(proc.state_doc()["bypassed"]) == {"planet3"}
    # another planet is not bypassed: it still alarms
    assert [e.kind for e in _rows_other(proc)] == ["alarm_raised"]
    # released while still faulty: the alarm is raised at once, saying why
    off = proc.operator_change(Change("bypass", "planet3", False, "ana", "", 8))
    assert _kinds(off) == [("bypass", "planet3"), ("alarm_raised", "planet3")]
    assert off[1].payload["reason"] == "bypass released"
    assert _rows(proc, [12.0]) == []  # and not twice


def _rows_other(proc: Processor) -> list:
    events = []
    for _ in range(2):
        step = Step()
        row = {"planet1_fault_db": 12.0, "planet2_fault_db": 0.0, "planet3_fault_db": 12.0}
        proc._judge_rows([{"t_start_s": 0.0, "t_end_s": 1.0, "speed_quality": 1.0, **row}], step)
        events += step.events
    return events


def test_inhibit_during_a_transient_leaves_nothing_latched(proc) -> None:
    on = proc.operator_change(Change("inhibit", "", True, "ops", "commissioning", 1))
    assert _kinds(on) == [("inhibit", None)]
    # a start-up transient above the alarm level, then healthy: nothing raised, nothing latched
    assert _rows(proc, [12.0, 12.0, 12.0, 0.0, 0.0, 0.0]) == []
    assert proc.state_doc()["inhibit"]["reason"] == "commissioning"
    off = proc.operator_change(Change("inhibit", "", False, "ops", "done", 2))
    assert _kinds(off) == [("inhibit", None)]  # nothing to announce: the level is healthy
    assert [e.kind for e in _rows(proc, [12.0, 12.0])] == ["alarm_raised"]  # alarms again


def test_released_after_recovery_clears_an_announced_alarm(proc) -> None:
    assert [e.kind for e in _rows(proc, [12.0, 12.0])] == ["alarm_raised"]
    proc.operator_change(Change("bypass", "planet-fault", True, "ana", "sensor swap", 3))
    _rows(proc, [0.0, 0.0, 0.0])  # bypassed: no latch, the level falls while computed
    off = proc.operator_change(Change("bypass", "planet-fault", False, "ana", "", 4))
    assert _kinds(off)[1:] == [("level_cleared", "planet3")]


def test_bad_requests_are_rejected_as_events(proc) -> None:
    _rows(proc, [0.0])
    bad = proc.operator_change(Change("bypass", "gearbox", True, "x", "why", 5))
    assert [e.kind for e in bad] == ["bypass_rejected"]
    assert "neither a rule name" in bad[0].payload["reason"]
    assert proc.operator_change(Change("bypass", "planet3", False, "x", "", 6))[0].kind == (
        "bypass_rejected"
    )
    no_reason = proc.operator_change(Change("inhibit", "", True, "x", " ", 7))
    assert no_reason[0].payload["reason"] == "a reason is required"
    assert proc.operator.inhibit is None


def test_overrides_survive_the_checkpoint(proc) -> None:
    _rows(proc, [0.0])
    proc.operator_change(Change("bypass", "planet", True, "ana", "all planets", 1))
    _rows(proc, [12.0, 12.0])
    cp = proc.checkpoint()
    cp = store.Checkpoint(cp.source_id, cp.position, json.loads(json.dumps(cp.state)), cp.arrays)
    other = Processor(proc.cfg, StreamJudge(proc.judge.rules), proc.settings, "m", "src")
    other.restore(cp)
    assert set(other.operator.bypass) == {"planet"}
    assert _rows(other, [12.0]) == []
    off = other.operator_change(Change("bypass", "planet", False, "ana", "", 2))
    assert [e.kind for e in off] == ["bypass", "alarm_raised"]
    assert "planet3" in cp.state["operator"]["targets"]


def test_rules_file_bypass_and_inhibit_are_validated() -> None:
    rules = ruleset_from_dict(
        {"rules": [RULE], "bypass": {"planet2": "loose cable"}, "inhibit": {"reason": "overhaul"}}
    )
    assert rules.bypass == {"planet2": "loose cable"}
    with pytest.raises(ConfigError, match=r"bypass\.sun"):
        ruleset_from_dict({"rules": [RULE], "bypass": {"sun": "x"}})  # no sun rule
    with pytest.raises(ConfigError, match="reason"):
        ruleset_from_dict({"rules": [RULE], "bypass": {"planet": " "}})
    with pytest.raises(ConfigError, match=r"inhibit\.reason"):
        ruleset_from_dict({"rules": [RULE], "inhibit": {}})


def test_health_shows_the_overrides(proc) -> None:
    proc.operator_change(Change("inhibit", "", True, "ops", "maintenance", 1))
    doc = health_doc(
        last_block_wall=None,
        stall_s=10.0,
        lag_s=0.0,
        backlog=0,
        db_ok=True,
        source="x",
        finished=True,
        overrides=proc.operator.doc(),
    )
    assert doc["status"] == "ok"
    assert doc["inhibit"]["by"] == "ops"
    assert doc["bypassed"] == {}


def test_bypass_end_to_end_from_the_rules_file_and_the_cli(
    faulty_mcap, rules_file, tmp_path, capsys
) -> None:
    """The rules file bypasses planet 3 at start; a faulty run raises nothing. The CLI then
    releases it; the next start on the same source resumes (the bypass was kept in the
    checkpoint) and raises the alarm the rule computed while bypassed."""
    rules = tmp_path / "rules.toml"
    rules.write_text(
        RULES_TOML.format(alert=7.0, alert_off=5.0, alarm=10.0, alarm_off=8.0)
        + '\n[bypass]\nplanet3 = "accelerometer cable repair"\n'
    )
    assert load_rules(rules).bypass
    db = tmp_path / "ev.db"
    source = f"replay://{faulty_mcap}?rate=0"
    rows = _run(source, db, rules)
    machine = [(r["kind"], r["rule"]) for r in rows if r["stream"] == "machine"]
    assert machine == [("bypass", "planet3")]
    start = json.loads(rows[1]["payload_json"])
    assert start["origin"] == "rules"
    assert start["reason"] == "accelerometer cable repair"
    capsys.readouterr()
    assert main(["bypass", str(db), "planet9", "--off"]) == 2  # not a rule the monitor knows
    assert "known" in capsys.readouterr().err
    assert main(["inhibit", str(db)]) == 2  # setting needs a reason
    assert main(["bypass", str(db), "planet3", "--off", "--by", "ana"]) == 0
    rows = _run(source, db, rules)  # the same file: its bypass is no edit, the release wins
    machine = [(r["kind"], r["rule"]) for r in rows if r["stream"] == "machine"]
    assert machine == [("bypass", "planet3"), ("bypass", "planet3"), ("alarm_raised", "planet3")]
    release = json.loads([r for r in rows if r["kind"] == "bypass"][-1]["payload_json"])
    assert release["by"] == "ana"
    assert release["active"] is False
    alarm = [json.loads(r["payload_json"]) for r in rows if r["kind"] == "alarm_raised"]
    assert alarm[-1]["reason"] == "bypass released"
    # a third start with the same file does not bypass planet 3 again
    rows = _run(source, db, rules)
    assert [r["kind"] for r in rows if r["stream"] == "machine"].count("bypass") == 2
