"""Units of the monitor: streaming judge = batch decisions, exact checkpoints, drop queues."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from epicycle.apps.monitor.checkpoint import (
    pack_arrays,
    stream_state_from,
    stream_state_parts,
    unpack_arrays,
)
from epicycle.apps.monitor.events import event_id
from epicycle.apps.monitor.hooks import DropQueue
from epicycle.apps.monitor.sensors import SensorWatch
from epicycle.config import load_config
from epicycle.pipeline.streaming import IndicatorStream, StreamSettings, split_blocks
from epicycle.rules import decide
from epicycle.rules.diagnosis import group_series, rule_levels
from epicycle.rules.ruleset import ruleset_from_dict
from epicycle.rules.stream_judge import StreamJudge
from tests.apps.monitor import bench_signal
from tests.apps.monitor.conftest import CONFIG

SETTINGS = StreamSettings(8, segment_s=3.0, margin_s=0.75)


@pytest.fixture(scope="module")
def cfg():
    return load_config(CONFIG)


@pytest.fixture(scope="module")
def rec():
    return bench_signal(0.0, 24.0, 20480.0, fault_from_s=9.0, seed=41)


def test_checkpoint_codec_resumes_bit_exactly(cfg, rec) -> None:
    blocks = split_blocks(rec, 4099)
    ref = IndicatorStream(cfg, SETTINGS).run(blocks)
    first = IndicatorStream(cfg, SETTINGS)
    rows = []
    for b in blocks[:37]:
        rows += first.push(b)
    doc, arrays = stream_state_parts(first.state)
    blob = pack_arrays(arrays)
    resumed = IndicatorStream(cfg, SETTINGS, state=stream_state_from(doc, unpack_arrays(blob)))
    for b in blocks[37:]:
        rows += resumed.push(b)
    rows += resumed.flush()
    table = pd.DataFrame(rows)
    num = [c for c in ref.columns if c != "regime"]
    np.testing.assert_array_equal(table[num].to_numpy(float), ref[num].to_numpy(float))
    assert len(blob) < 8 * sum(a.size for a in arrays.values()) + 4096  # binary, not JSON text


def test_stream_judge_steps_like_the_batch_decisions(cfg, rec) -> None:
    table = IndicatorStream(cfg, SETTINGS).run(split_blocks(rec, 8192))
    rules = ruleset_from_dict(
        {
            "rules": [
                {
                    "name": "p",
                    "component": "planet",
                    "indicators": ["planet*_fault_db"],
                    "health_indicator": False,
                    "alert": 3.0,
                    "alert_off": 1.5,
                    "alarm": 7.0,
                    "alarm_off": 4.0,
                    "persistence": {"k": 2, "n": 3},
                    "gates": {"rpm_min": 100.0},
                }
            ]
        }
    )
    judge = StreamJudge(rules)
    reported: dict[str, list[int]] = {}
    for i, row in enumerate(table.to_dict("records")):
        judge.step(row, window=i)
        for key, level in judge.reported().items():
            reported.setdefault(key, []).append(level)
    groups = rules.groups(table.columns)
    assert {"planet1", "planet2", "planet3"} <= set(groups)
    for key, group in groups.items():
        ((name, values, _bins),) = group_series(table, None, group)
        gates = decide.gate_mask(table, group.rule.gates)
        batch, _ = decide.run(
            values, rule_levels(None, group.rule, name, "all"), k=2, n=3, gates=gates
        )
        assert reported[key] == batch.tolist(), key
    assert max(reported["planet3"]) == decide.ALARM  # the spall from 9 s on
    assert judge.states["planet3"]["planet3_fault_db"].events == ()  # drained, not growing


def test_stream_judge_reports_gate_reasons_once(cfg) -> None:
    rules = ruleset_from_dict(
        {
            "rules": [
                {
                    "name": "p",
                    "component": "planet",
                    "indicators": ["planet*_fault_db"],
                    "health_indicator": False,
                    "alert": 3.0,
                    "alert_off": 1.5,
                    "alarm": 7.0,
                    "alarm_off": 4.0,
                    "gates": {"rpm_min": 500.0},
                }
            ]
        }
    )
    judge = StreamJudge(rules)
    row = {"planet1_fault_db": 9.0, "rpm_mean": 100.0}
    first = judge.step(row, window=0)
    assert [(t.kind, t.reason) for t in first] == [
        ("not_judged", "rpm:100.0 outside [500.0, None]")
    ]
    assert judge.step(row, window=1) == []  # same reason: no repeat
    bad = judge.step({**row, "rpm_mean": 900.0}, ["acc_ring"], window=2)
    assert [t.reason for t in bad] == ["sensor:acc_ring"]
    restored = StreamJudge(rules, state=judge.state_dict())
    assert restored.state_dict() == judge.state_dict()


def test_event_ids_are_deterministic_and_distinct() -> None:
    a = event_id("m", "replay:///x", "alarm_raised:planet3", 7, 0, 2)
    assert a == event_id("m", "replay:///x", "alarm_raised:planet3", 7, 0, 2)
    assert len(a) == 32
    assert int(a, 16) >= 0
    others = {
        event_id("m", "replay:///x", "alarm_raised:planet3", 8, 0, 2),
        event_id("m", "replay:///y", "alarm_raised:planet3", 7, 0, 2),
        event_id("n", "replay:///x", "alarm_raised:planet3", 7, 0, 2),
    }
    assert a not in others
    assert len(others) == 3


def test_drop_queue_never_blocks_and_counts_drops() -> None:
    q = DropQueue("viewer", maxsize=3)
    assert all(q.offer(i) for i in range(3))
    assert not q.offer(3)
    assert not q.offer(4)
    assert q.dropped == 2
    assert len(q) == 3
    assert [q.get(0), q.get(0), q.get(0)] == [2, 3, 4]  # the oldest were dropped
    assert q.get(0.01) is None
    q.close()
    assert q.get(None) is None


def test_sensor_watch_chunks_do_not_depend_on_block_sizes(cfg) -> None:
    rec = bench_signal(0.0, 6.0, 20480.0, seed=2)
    x = rec["acc_ring"].samples.copy()
    x[30000:52000] = 0.1  # flat from 1.46 s to 2.54 s
    from epicycle.core import Channel, Recording

    rec = Recording([Channel("acc_ring", x, 20480.0, "acceleration", "m/s^2"), rec["tacho"]])
    out = []
    for size in (997, 4096, 20480):
        watch = SensorWatch(cfg)
        changes = [c for b in split_blocks(rec, size) for c in watch.push(b)]
        out.append([(c.kind, c.check, c.chunk) for c in changes])
    assert out[0] == out[1] == out[2]
    # chunk 2 ([1.75, 3) s with its overlap) is flat for more than half its samples
    assert out[0][0] == ("sensor_fault", "flat_line", 2)


def test_two_connections_opening_a_new_database_at_once_both_succeed(tmp_path: Path) -> None:
    # the daemon creates the file while an operator's `epicycle events` (or a test) opens it:
    # switching to WAL needs the write lock, and SQLite says "locked" without waiting
    import threading

    from epicycle.apps.monitor import store

    errors: list[BaseException] = []
    for i in range(30):
        db = tmp_path / f"race{i}.db"
        barrier = threading.Barrier(3)

        def open_it(path: Path = db, gate: threading.Barrier = barrier) -> None:
            gate.wait()
            try:
                store.connect(path).close()
            except BaseException as err:
                errors.append(err)

        threads = [threading.Thread(target=open_it) for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert errors == []
