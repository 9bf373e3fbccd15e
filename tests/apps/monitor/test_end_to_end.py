"""End to end on replayed simulated streams: alarms, their component, Event JSON, the CLI."""

from __future__ import annotations

import json

import pytest

from epicycle.apps.cli import main
from epicycle.apps.monitor import store
from epicycle.apps.monitor.events import to_json
from tests.apps.monitor import run_events as _run
from tests.apps.monitor.conftest import CONFIG, FAULT_FROM_S

WINDOW_S = 24 / 4.9333  # 24 carrier revolutions (the bench's default window)


def test_faulty_run_raises_the_alarm_on_planet_3(faulty_mcap, rules_file, tmp_path) -> None:
    rows = _run(f"replay://{faulty_mcap}?rate=0", tmp_path / "ev.db", rules_file)
    machine = [r for r in rows if r["stream"] == "machine"]
    raised = [r for r in machine if r["kind"] == "alarm_raised"]
    assert len(raised) == 1, machine
    alarm = raised[0]
    assert (alarm["component"], alarm["planet"], alarm["indicator"]) == (
        "planet",
        3,
        "planet3_fault_db",
    )
    assert alarm["value"] >= 10.0
    assert alarm["threshold"] == 10.0  # the literal alarm level of conftest.rules_file
    # persistence k=2 of n=3: the second window wholly after the fault onset at the latest
    first_faulty = int(FAULT_FROM_S // WINDOW_S) + 1
    assert alarm["window_index"] <= first_faulty + 1
    assert alarm["t_stream_s"] > FAULT_FROM_S
    # no other planet and no sensor finding: the fault is located, not smeared
    assert not [r for r in machine if r["kind"].endswith("_raised") and r["planet"] != 3]
    assert not [r for r in rows if r["kind"] == "sensor_fault"]
    kinds = [r["kind"] for r in rows]
    assert kinds[0] == "daemon_start"
    assert kinds[-1] == "daemon_stop"
    # every event was published to the JSONL file, in sequence order, after it was stored
    lines = [json.loads(x) for x in (tmp_path / "ev.jsonl").read_text().splitlines()]
    assert [x["id"] for x in lines] == [r["event_id"] for r in rows]


def test_healthy_run_raises_nothing(healthy_mcap, rules_file, tmp_path) -> None:
    rows = _run(f"replay://{healthy_mcap}?rate=0", tmp_path / "ev.db", rules_file)
    assert [r for r in rows if r["stream"] == "machine"] == []
    stop = json.loads(rows[-1]["payload_json"])
    assert stop["reason"] == "source ended"
    assert stop["windows"] == 8


def test_event_json_contract_and_cli(faulty_mcap, rules_file, tmp_path, capsys) -> None:
    db = tmp_path / "ev.db"
    code = main(
        [
            "monitor",
            "--source",
            f"mcap://{faulty_mcap}",
            "--config",
            str(CONFIG),
            "--events",
            str(db),
            "--rules",
            str(rules_file),
            "--plain-logs",
        ]
    )
    assert code == 0
    capsys.readouterr()
    assert main(["events", str(db), "--json"]) == 0
    events = json.loads(capsys.readouterr().out)
    keys = {
        "id",
        "stream",
        "kind",
        "level",
        "component",
        "planet",
        "indicator",
        "value",
        "threshold",
        "stream_time_s",
        "wall_time",
        "window",
        "config_hash",
        "baseline_hash",
    }
    assert all(keys <= set(e) for e in events)
    alarm = next(e for e in events if e["kind"] == "alarm_raised")
    assert alarm["level"] == "alarm"
    assert len(alarm["id"]) == 32
    assert alarm["config_hash"]
    assert [e["seq"] for e in events] == sorted(e["seq"] for e in events)
    # --since a sequence number: only later events
    assert main(["events", str(db), "--json", "--since", str(alarm["seq"])]) == 0
    later = json.loads(capsys.readouterr().out)
    assert [e["seq"] for e in later] == [e["seq"] for e in events if e["seq"] > alarm["seq"]]
    # an mcap:// run and a replay:// run of one file decide alike (same windows, values)
    rows = _run(f"replay://{faulty_mcap}?rate=0", tmp_path / "r.db", rules_file)
    again = [to_json(r) for r in rows if r["stream"] == "machine"]
    assert [(e["kind"], e["window"], e["value"]) for e in again] == [
        (e["kind"], e["window"], e["value"]) for e in events if e["stream"] == "machine"
    ]


def test_bad_input_exits_2_naming_the_problem(tmp_path, rules_file, capsys) -> None:
    code = main(
        [
            "monitor",
            "--source",
            f"replay://{tmp_path / 'missing.mcap'}",
            "--config",
            str(CONFIG),
            "--events",
            str(tmp_path / "e.db"),
            "--rules",
            str(rules_file),
            "--plain-logs",
        ]
    )
    assert code == 2
    assert "missing.mcap" in capsys.readouterr().err
    # the shipped rules refer to a baseline: without one the run is refused up front
    code = main(
        [
            "monitor",
            "--source",
            "replay://x.mcap",
            "--config",
            str(CONFIG),
            "--events",
            str(tmp_path / "e.db"),
            "--plain-logs",
        ]
    )
    assert code == 2
    assert "--baseline" in capsys.readouterr().err
    assert main(["events", str(tmp_path / "nope.db")]) == 2
    assert "no such events database" in capsys.readouterr().err


def test_schema_version_is_checked(tmp_path) -> None:
    db = tmp_path / "e.db"
    con = store.connect(db)
    con.execute("PRAGMA user_version=7")
    con.close()
    with pytest.raises(store.StoreError, match="schema version 7"):
        store.connect(db)
