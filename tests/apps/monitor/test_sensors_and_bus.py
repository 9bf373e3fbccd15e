"""Injected sensor faults give sensor events (never gear alarms); a damaged CAN bus is survived."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from epicycle.acquisition.units import gaps_from_nan
from epicycle.apps.monitor import MonitorOptions, run_monitor, store
from epicycle.core import Channel, Recording
from tests.apps.monitor import bench_signal, run_events, write_mcap
from tests.apps.monitor.conftest import CONFIG

FAULT_S = (12.0, 20.0)


def _edit(name: str, fn):
    def modify(rec: Recording) -> Recording:
        chans = []
        for c in rec.channels.values():
            if c.name == name:
                t = c.times_s
                on = (t >= FAULT_S[0]) & (t < FAULT_S[1])
                if on.any():
                    x = c.samples.copy()
                    x[on] = fn(x[on], t[on])
                    c = Channel(
                        c.name, x, c.fs_hz, c.quantity, c.unit, c.t0_s, None, gaps_from_nan(x)
                    )
            chans.append(c)
        return Recording(chans, rec.start_time, rec.source)

    return modify


def _nan_runs(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    y = x.copy()
    y[(np.floor(t * 10) % 3) == 0] = np.nan  # a third of every 0.3 s lost
    return y


def _tacho_dropout(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    y = x.copy()
    y[(t >= 15.0) & (t < 15.5)] = 0.0  # half a second without pulses
    return y


CASES = {  # check: (channel, injection, span of the fault, s)
    "flat_line": ("acc_ring", lambda x, t: np.full_like(x, 0.25), FAULT_S),
    "clipping": ("acc_ring", lambda x, t: np.clip(x, -0.8, 0.8), FAULT_S),
    "gaps": ("acc_ring", _nan_runs, FAULT_S),
    "tacho_dropout": ("tacho", _tacho_dropout, (15.0, 15.5)),
}


@pytest.mark.parametrize("check", sorted(CASES))
def test_sensor_faults_are_sensor_events_not_gear_alarms(
    check, rules_file, streams_dir, tmp_path
) -> None:
    channel, fn, span = CASES[check]
    path = streams_dir / f"sensor_{check}.mcap"
    if not path.exists():
        write_mcap(path, 30.0, seed=21, modify=_edit(channel, fn))
    db = tmp_path / "ev.db"
    rows = run_events(f"replay://{path}?rate=0", db, rules_file)
    faults = [r for r in rows if r["kind"] == "sensor_fault"]
    assert faults, [r["kind"] for r in rows]
    assert {json.loads(r["payload_json"])["check"] for r in faults} == {check}
    assert {r["component"] for r in faults} == {"sensor"}
    assert all(r["indicator"] == f"sensor:{check}:{channel}" for r in faults)
    first = min(r["t_stream_s"] for r in faults)
    assert span[0] <= first <= span[1] + 1.0  # found in the chunk (1 s) holding it
    restored = [r for r in rows if r["kind"] == "sensor_restored"]
    assert restored
    assert span[1] <= min(r["t_stream_s"] for r in restored) <= span[1] + 2.0
    assert not [r for r in rows if r["kind"].endswith("_raised")]
    gated = [json.loads(r["payload_json"])["reason"] for r in rows if r["kind"] == "not_judged"]
    # lost samples and lost pulses make the order tracker restart its windows (none spans
    # the fault); a flat or clipped signal still gives windows, and those are not judged
    if check in ("flat_line", "clipping"):
        assert any(g.startswith("sensor:") for g in gated), (gated, [r["kind"] for r in rows])


def test_sensor_gating_suppresses_alarms_of_a_faulty_gearbox(
    rules_file, streams_dir, tmp_path
) -> None:
    """The same flat line on a gearbox with a spall: the overlapping windows are not judged."""
    path = streams_dir / "sensor_flat_faulty.mcap"
    write_mcap(
        path,
        30.0,
        seed=22,
        fault_from_s=0.0,
        modify=_edit("acc_ring", lambda x, t: np.full_like(x, 0.25)),
    )
    db = tmp_path / "ev.db"
    rows = run_events(f"replay://{path}?rate=0", db, rules_file)
    alarms = [r for r in rows if r["kind"] == "alarm_raised"]
    assert alarms
    assert all(r["planet"] == 3 for r in alarms)
    spans = [r["t_stream_s"] for r in rows if r["kind"] == "sensor_fault"]
    assert spans
    # no alarm is raised by a window that ends inside the flat line
    assert not [r for r in alarms if FAULT_S[0] < r["t_stream_s"] < FAULT_S[1]]


def _daq(rec: Recording) -> Recording:
    names = {"acc_ring": "acc0"}
    chans = [
        Channel(names.get(c.name, c.name), c.samples, c.fs_hz, c.quantity, c.unit, c.t0_s)
        for c in rec.channels.values()
        if c.quantity != "torque"
    ]
    return Recording(chans, source="daq")


def test_dropped_duplicated_reordered_can_frames_are_counted_and_survived(
    rules_file, tmp_path
) -> None:
    can = pytest.importorskip("can")
    from epicycle.acquisition import dbc

    fs = 25600.0
    rec = _daq(bench_signal(0.0, 14.0, fs, seed=5, extra_channels=3))
    q = 2.0**-17 * dbc.STANDARD_GRAVITY_M_PER_S2
    rec = Recording(
        [
            Channel(c.name, np.round(c.samples / q) * q, c.fs_hz, c.quantity, c.unit, c.t0_s)
            if c.quantity == "acceleration"
            else c
            for c in rec.channels.values()
        ],
        source="daq",
    )
    frames = dbc.encode_recording(rec)
    rng = np.random.default_rng(3)
    drop = set(rng.choice(np.arange(2000, len(frames) - 2000), size=6, replace=False).tolist())
    dup = (
        set(rng.choice(np.arange(2000, len(frames) - 2000), size=4, replace=False).tolist()) - drop
    )
    out = []
    for i, m in enumerate(frames):
        if i in drop:
            continue
        out.append(m)
        if i in dup:
            out.append(m)
    for k in range(3000, len(out) - 3000, 2500):  # swap neighbours: reordered delivery
        out[k], out[k + 1] = out[k + 1], out[k]
    channel = "epicycle-monitor-test"
    db = tmp_path / "ev.db"
    opts = MonitorOptions(
        source=f"can://virtual/{channel}?idle=2",
        config=CONFIG,
        events=db,
        rules=rules_file,
        install_signals=False,
    )
    result: dict = {}

    def run() -> None:
        try:
            result["summary"] = run_monitor(opts)
        except BaseException as err:
            result["error"] = err

    daemon = threading.Thread(target=run, daemon=True)
    daemon.start()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if db.exists():
            con = store.connect(db)
            kinds = [r["kind"] for r in store.events(con)]
            con.close()
            if "source_connected" in kinds:
                break
        time.sleep(0.1)
    with can.Bus(interface="virtual", channel=channel, preserve_timestamps=True) as tx:
        for i, m in enumerate(out):
            tx.send(m)
            if i % 400 == 0:
                time.sleep(0.02)  # paced a few times faster than real time
    daemon.join(timeout=180)
    assert not daemon.is_alive()
    assert "error" not in result, result
    con = store.connect(db)
    rows = store.events(con)
    con.close()
    stop = json.loads(rows[-1]["payload_json"])
    health = stop["source_health"]
    lost = sum(json.loads(r["payload_json"])["lost"] for r in rows if r["kind"] == "frames_lost")
    assert lost == health["lost_frames"] >= len(drop)
    assert health["out_of_order_frames"] + health["late_frames"] >= len(dup)
    assert result["summary"].windows >= 1  # windows still computed after the damage
    assert not [r for r in rows if r["kind"].endswith("_raised")]  # healthy gearbox
