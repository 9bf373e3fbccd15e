"""Captures: a capture replays to the same decisions; the FIFO budget; event-triggered files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from epicycle.apps.monitor import store
from epicycle.apps.monitor.recorder import RecordSettings
from tests.apps.monitor import run_events as _run

mcap = pytest.importorskip("mcap")


def _decisions(rows: list[dict]) -> list[tuple]:
    return [
        (r["kind"], r["window_index"], r["rule"], r["indicator"], r["value"])
        for r in rows
        if r["stream"] == "machine"
    ]


def _json_topic(path: Path, topic: str) -> list[dict]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        return [json.loads(m.data) for _, ch, m in reader.iter_messages(topics=[topic])]


def test_a_capture_replays_to_the_same_decisions(faulty_mcap, rules_file, tmp_path) -> None:
    folder = tmp_path / "captures"
    rows = _run(
        f"replay://{faulty_mcap}?rate=0",
        tmp_path / "a.db",
        rules_file,
        record=RecordSettings(folder, mode="always", capture_s=1e6),
    )
    saved = [json.loads(r["payload_json"]) for r in rows if r["kind"] == "capture_saved"]
    assert len(saved) == 1
    path = Path(saved[0]["path"])
    # the capture holds every window's indicators and every decision, with the run's hashes
    windows = _json_topic(path, "/indicators")
    assert len(windows) == json.loads(rows[-1]["payload_json"])["windows"]
    logged = [
        e for d in _json_topic(path, "/decisions") for e in d["events"] if e["stream"] == "machine"
    ]
    assert [(e["kind"], e["window"], e["value"]) for e in logged] == [
        (k, w, v) for k, w, _, _, v in _decisions(rows)
    ]
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["epicycle_monitor"]["config_hash"] == rows[0]["config_hash"]
    # replaying the capture through the monitor decides exactly as the original run did
    again = _run(f"mcap://{path}", tmp_path / "b.db", rules_file)
    assert _decisions(again) == _decisions(rows)
    assert any(k == "alarm_raised" for k, *_ in _decisions(again))


def test_capture_budget_is_a_fifo(healthy_mcap, rules_file, tmp_path) -> None:
    folder = tmp_path / "captures"
    budget_mb = 2.5
    db = tmp_path / "ev.db"
    rows = _run(
        f"replay://{healthy_mcap}?rate=0",
        db,
        rules_file,
        record=RecordSettings(folder, mode="always", capture_s=4.0, budget_mb=budget_mb),
    )
    saved = [json.loads(r["payload_json"]) for r in rows if r["kind"] == "capture_saved"]
    deleted = [json.loads(r["payload_json"]) for r in rows if r["kind"] == "capture_deleted"]
    assert len(saved) >= 8
    assert deleted
    files = sorted(folder.glob("*.mcap"))
    assert sum(f.stat().st_size for f in files) <= budget_mb * 1e6
    assert {Path(d["path"]).name for d in deleted}.isdisjoint({f.name for f in files})
    assert len(files) + len(deleted) == len(saved)
    # oldest first: every deleted capture is older than every kept one
    kept_t0 = min(s["t0_s"] for s in saved if Path(s["path"]).exists())
    assert all(s["t0_s"] < kept_t0 for s in saved if not Path(s["path"]).exists())
    con = store.connect(db)
    flags = dict(con.execute("SELECT path, deleted FROM captures").fetchall())
    con.close()
    assert sum(flags.values()) == len(deleted)
    assert len(flags) == len(saved)


def test_on_event_capture_brackets_the_alarm(faulty_mcap, rules_file, tmp_path) -> None:
    folder = tmp_path / "captures"
    rows = _run(
        f"replay://{faulty_mcap}?rate=0",
        tmp_path / "ev.db",
        rules_file,
        record=RecordSettings(folder, mode="on-event", pre_s=3.0, post_s=2.0),
    )
    alarm = next(r for r in rows if r["kind"] == "alarm_raised")
    saved = [json.loads(r["payload_json"]) for r in rows if r["kind"] == "capture_saved"]
    assert len(saved) == 1
    assert saved[0]["reason"] == "event"
    cap = saved[0]
    # from pre_s before the alarm's window to post_s after the decision (one tracking
    # segment, ≤ 5 s, after the window's end)
    window_s = 24 / 4.9333
    start = alarm["t_stream_s"] - window_s
    assert start - 3.0 - 0.3 <= cap["t0_s"] <= start - 3.0 + 0.3
    assert alarm["t_stream_s"] + 2.0 <= cap["t1_s"] <= alarm["t_stream_s"] + 2.0 + 5.5
