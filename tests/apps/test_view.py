"""``epicycle view``: the bounded queue, a saved .rrd read back, the live gRPC path."""

from __future__ import annotations

import contextlib
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from epicycle.apps.viewer.content import map_update_count
from epicycle.apps.viewer.updates import Event, MapImage, Stamp, UpdateQueue

S0 = Stamp(0.0, 0)


def _image(path: str = "/orders/map") -> MapImage:
    return MapImage(path, S0, np.zeros((2, 2), dtype=np.uint16), 1.0)


def _event(i: int) -> Event:
    return Event("/events", Stamp(float(i), i), f"e{i}", "INFO")


def test_queue_keeps_latest_heavy_and_counts_drops() -> None:
    q = UpdateQueue(maxsize=3)
    first, second = _image(), _image()
    q.put(first)
    q.put(_event(0))
    q.put(second)  # supersedes the pending image
    q.put(_image("/other"))  # another entity: kept
    for i in range(1, 5):
        q.put(_event(i))  # light updates beyond 3 are refused
    assert q.drops.heavy == 1
    assert q.drops.light == 2
    q.close()
    got = []
    while (u := q.get()) is not None:
        got.append(u)
    assert [u.path for u in got].count("/orders/map") == 1
    assert any(u is second for u in got)
    assert not any(u is first for u in got)
    assert [u.text for u in got if isinstance(u, Event)] == ["e0", "e1", "e2"]


def test_queue_makes_room_for_light_updates_as_they_are_taken() -> None:
    q = UpdateQueue(maxsize=2)
    q.put(_image())
    for i in range(3):
        q.put(_event(i))  # the third is refused: two light ones are queued (the image aside)
    assert q.drops.light == 1
    assert isinstance(q.get(), MapImage)  # taking a heavy one makes no light room
    q.put(_event(3))
    assert q.drops.light == 2
    first = q.get()
    assert isinstance(first, Event)
    assert first.text == "e0"
    q.put(_event(4))  # a light one taken: room for one more
    assert q.drops.light == 2
    q.close()
    assert [u.text for u in iter(q.get, None) if isinstance(u, Event)] == ["e1", "e4"]


def test_lossless_queue_waits_for_the_consumer() -> None:
    q = UpdateQueue(maxsize=2, lossless=True)
    n = 50
    out: list[str] = []

    def consume() -> None:
        while (u := q.get()) is not None:
            assert isinstance(u, Event)
            out.append(u.text)
            time.sleep(0.001)

    t = threading.Thread(target=consume)
    t.start()
    for i in range(n):
        q.put(_event(i))
    q.close()
    t.join(timeout=10)
    assert out == [f"e{i}" for i in range(n)]
    assert q.drops.heavy == q.drops.light == 0


def test_map_update_count_follows_the_budget() -> None:
    # a 100 × 500 uint16 image is 100 kB; the budget keeps half of it for the map images
    assert map_update_count(100, 500, 10_000_000) == 50
    assert map_update_count(100, 500, 10**12) == 100  # at most one update per frame
    assert map_update_count(100, 500, 1) == 1


def _rerun_cli() -> str:
    exe = Path(sys.executable).with_name("rerun")
    found = str(exe) if exe.exists() else shutil.which("rerun")
    if not found:
        pytest.skip("rerun CLI not installed (extra `viewer`)")
    return found


@pytest.fixture(scope="module")
def bench_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from epicycle.acquisition import write
    from tests.apps.test_orders_cmd import _bench_recording

    path = tmp_path_factory.mktemp("view") / "runup.csv"
    write(_bench_recording(6.0), path)
    return path


def _view(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "epicycle.apps.cli", "view", *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def read_rrd(path: Path) -> tuple[Counter[str], Counter[str], dict[str, set[str]], dict[str, Any]]:
    """Temporal rows, static rows, timelines and the last record batch of each entity."""
    rr = pytest.importorskip("rerun")
    rows: Counter[str] = Counter()
    static: Counter[str] = Counter()
    timelines: dict[str, set[str]] = {}
    last: dict[str, Any] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        p = str(chunk.entity_path)
        (static if chunk.is_static else rows)[p] += chunk.num_rows
        timelines.setdefault(p, set()).update(chunk.timeline_names)
        if not chunk.is_static:
            last[p] = chunk.to_record_batch()
    return rows, static, timelines, last


def depth_of(batch: Any) -> np.ndarray:
    """The last DepthImage of a record batch as a uint16 array."""
    fmt = batch.column("DepthImage:format").to_pylist()[-1][0]
    buf = batch.column("DepthImage:buffer").to_pylist()[-1][0]
    return np.frombuffer(bytes(buf), dtype=np.uint16).reshape(fmt["height"], -1)


def test_saved_rrd_verifies_and_reads_back(bench_csv: Path, tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    from epicycle.acquisition import read

    cli = _rerun_cli()
    out = tmp_path / "view.rrd"
    res = _view(str(bench_csv), "--config", "configs/minimal.toml", "--save", str(out))
    assert res.returncode == 0, res.stderr
    verify = subprocess.run([cli, "rrd", "verify", str(out)], capture_output=True, timeout=120)
    assert verify.returncode == 0, verify.stderr

    rows, static, timelines, last = read_rrd(out)
    # 6 s run-up, 2→3 carrier rev/s = 15 revolutions; map frames of 1 rev (15 // 8 = 1)
    map_rows = 14
    # budget large: one update per frame of each growing image, with its row ticks
    for path in ("/orders/map", "/orders/rpm_map", "/spectrogram", "/orders/spectrum"):
        assert rows[path] == map_rows, path
    for path in ("/orders/map/rows", "/orders/rpm_map/rows", "/spectrogram/rows"):
        assert rows[path] == map_rows, path
    assert rows["/speed/rpm"] == 60  # 10 rows per second over the profile's 6 s
    assert rows["/speed/quality"] == 1
    # min/max per channel: 8192 Hz in runs of round(8192 / 100) = 82 samples
    rec = read(bench_csv)
    for name in ("tacho", "acc_ring"):
        n = -(-rec[name].n_samples // 82)
        assert rows[f"/waveform/{name}/min"] == rows[f"/waveform/{name}/max"] == n == 600
    # the latest averages: carrier TSA (its planet passes beside it), 3 planets, sun
    tsa = {p for p in rows if p.startswith("/tsa/")}
    assert tsa == {
        "/tsa/carrier", "/tsa/carrier/passes", "/tsa/planet1", "/tsa/planet2",
        "/tsa/planet3", "/tsa/sun",
    }  # fmt: skip
    assert {rows[p] for p in tsa} == {1}
    passes = last["/tsa/carrier/passes"].column("BarChart:abscissa").to_pylist()[-1]
    assert passes is not None
    indicators = sorted(p for p in rows if p.startswith("/indicators/"))
    assert "/indicators/tsa_fm4" in indicators
    assert "/indicators/planet3_na4" in indicators
    # one row per 2-revolution window: 15 whole revolutions → 7 windows
    assert {rows[p] for p in indicators} == {7}
    # a system event (what was read) and the decision's (no baseline: not evaluated)
    texts = last["/events"].column("TextLog:text").to_pylist()
    assert rows["/events"] == 2
    assert texts[0][0].startswith("runup.csv: 2 channels, 6.0 s; speed from tacho")
    assert texts[1][0].startswith("no baseline")
    # only small overlays are static: marks, axis ticks (a few kB in all)
    assert set(static) == {
        "/__properties", "/orders/map/marks", "/orders/rpm_map/marks",
        "/orders/spectrum/marks", "/orders/map/ticks", "/orders/rpm_map/ticks",
        "/spectrogram/ticks",
    }  # fmt: skip
    assert {"time", "carrier_mrev"} <= timelines["/orders/map"]
    assert {"time", "carrier_mrev"} <= timelines["/orders/rpm_map"]
    assert {"time", "carrier_mrev", "window"} <= timelines["/indicators/tsa_fm4"]
    # the last map image is complete (no empty rows); in every frame the brightest column is
    # order 66, the 2.0 m/s² line (1-revolution frames: 1-order columns from order 0), and
    # order 63 (0.8 m/s², -8 dB) is 8 dB · meter below it
    # 2-D views draw square pixels: rows are repeated to about half the width (206 / 2 / 14)
    depth = depth_of(last["/orders/map"])
    assert depth.shape == (map_rows * 7, 206)
    depth = depth[::7]
    assert np.all(depth.max(axis=1) > 0)
    assert set(np.argmax(depth, axis=1)) == {66}
    meter = (65535 - 1) / 60.0
    drop_db = (depth[:, 66].astype(float) - depth[:, 63]) / meter
    np.testing.assert_allclose(drop_db, 20 * np.log10(2.0 / 0.8), atol=1.0)
    # order × rpm: the same lines in rpm bins (rows with a frame), rpm upwards
    by_rpm = depth_of(last["/orders/rpm_map"])
    assert by_rpm.shape == (11 * 9, 206)  # 11 rpm bins of 5 rpm, rows repeated 206 / 2 / 11
    by_rpm = by_rpm[::9]
    filled = by_rpm.max(axis=1) > 0
    assert 2 <= filled.sum() <= map_rows
    assert set(np.argmax(by_rpm[filled], axis=1)) == {66}
    # spectrogram: 1024-sample frames, hop 512 (95 frames), 8 Hz columns up to 4096 Hz; its
    # brightest column follows the 66th order (66 × 2…3 rev/s ≈ 133…197 Hz) up in time
    sg = depth_of(last["/spectrogram"])
    assert sg.shape == (95 * 3, 513)
    sg = sg[::3]
    peak_hz = 8.0 * np.argmax(sg, axis=1)
    assert abs(peak_hz[0] - 197.0) <= 12.0  # top row: the latest frame, the fastest
    assert abs(peak_hz[-1] - 133.0) <= 12.0
    assert np.all(np.diff(peak_hz) <= 8.0)
    assert "order-map updates" in res.stdout
    assert "dropped 0" in res.stdout


def test_save_budget_sets_the_map_updates(bench_csv: Path, tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    out = tmp_path / "small.rrd"
    budget_mb = 0.05
    res = _view(
        str(bench_csv), "--config", "configs/minimal.toml", "--save", str(out),
        "--save-budget-mb", str(budget_mb),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    n_up = int(res.stdout.split("view: ")[1].split(" order-map updates")[0])
    rows, _, _, last = read_rrd(out)
    # one update of the three images is ~100 kB; half of 52 kB holds none: one update, the
    # complete maps at the end
    assert n_up == 1
    assert rows["/orders/map"] == rows["/orders/rpm_map"] == rows["/spectrogram"] == n_up
    assert np.all(depth_of(last["/orders/map"]).max(axis=1) > 0)
    pixels = sum(depth_of(last[p]).size for p in ("/orders/map", "/orders/rpm_map", "/spectrogram"))
    res = _view(
        str(bench_csv), "--config", "configs/minimal.toml", "--save", str(out),
        "--save-budget-mb", "2",
    )  # fmt: skip
    n_up = int(res.stdout.split("view: ")[1].split(" order-map updates")[0])
    # half the budget in updates of 2 bytes per pixel of the three images
    assert n_up == (2 * 1024 * 1024) // (2 * 2 * pixels)
    assert 1 < n_up < 14
    assert read_rrd(out)[0]["/orders/map"] == n_up
    assert out.stat().st_size < 2 * 1024 * 1024


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(port: int, timeout_s: float = 30.0) -> None:
    """Wait until something listens on 127.0.0.1:``port``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"nothing listens on 127.0.0.1:{port}")


@contextlib.contextmanager
def rerun_receiver() -> Iterator[str]:
    """``rerun --test-receive`` on a free loopback port: yields its URL; on leaving, it must
    have received the stream and exited 0."""
    port = _free_port()
    recv = subprocess.Popen(
        [_rerun_cli(), "--test-receive", "--bind", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_port(port)
        yield f"rerun+http://127.0.0.1:{port}/proxy"
        _, err = recv.communicate(timeout=60)
        assert recv.returncode == 0, err
    finally:
        if recv.poll() is None:
            recv.kill()
            recv.communicate()


def test_connect_to_a_test_receiver(bench_csv: Path) -> None:
    pytest.importorskip("rerun")
    with rerun_receiver() as url:
        res = _view(str(bench_csv), "--config", "configs/minimal.toml", "--connect", url)
        assert res.returncode == 0, res.stderr
        assert "dropped 0" in res.stdout


def _noisy_csv(path: Path, noise: float, seed: int) -> Path:
    from epicycle.acquisition import write
    from epicycle.core import Recording
    from tests.apps.test_orders_cmd import _bench_recording

    rec = _bench_recording(6.0)
    acc = rec["acc_ring"]
    rng = np.random.default_rng(seed)
    noisy = acc.with_samples(acc.samples + rng.normal(0.0, noise, acc.n_samples))
    write(Recording([rec["tacho"], noisy], source=path.name), path)
    return path


def _ring_spall_csv(path: Path, seed: int) -> Path:
    """The bench run with a ring spall: a localised defect fixed on the ring, struck by each
    of the 3 planets once per carrier revolution (a short pulse every third of a revolution,
    so lines at every multiple of 3 carrier orders), plus the commissioning runs' noise."""
    from epicycle.acquisition import write
    from epicycle.core import Recording
    from tests.apps.test_orders_cmd import _bench_recording
    from tests.pipeline.speed import run_up

    rec = _bench_recording(6.0)
    acc = rec["acc_ring"]
    theta = run_up(2.0, 3.0, 6.0)(np.arange(acc.n_samples) / acc.fs_hz)
    phase = np.mod(3.0 * theta, 1.0) - 0.5  # a planet passes the defect at phase 0
    spall = 1.5 * np.exp(-0.5 * (phase / 0.01) ** 2)
    rng = np.random.default_rng(seed)
    faulty = acc.with_samples(acc.samples + spall + rng.normal(0.0, 0.3, acc.n_samples))
    write(Recording([rec["tacho"], faulty], source=path.name), path)
    return path


def commissioned(folder: Path) -> tuple[Path, Path]:
    """A baseline (2-revolution windows) of three quiet bench runs, and the same machine with
    a ring spall (:func:`_ring_spall_csv`)."""
    healthy = [str(_noisy_csv(folder / f"h{s}.csv", 0.3, s)) for s in range(3)]
    base_path = folder / "base.json"
    built = subprocess.run(
        [
            *(sys.executable, "-m", "epicycle.apps.cli", "baseline"),
            *("--config", "configs/minimal.toml", "--from-recordings", *healthy),
            *("--window-revs", "2", "--out", str(base_path)),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert built.returncode == 0, built.stderr
    return base_path, _ring_spall_csv(folder / "faulty.csv", 9)


def test_baseline_limits_and_events_read_back(tmp_path: Path) -> None:
    rr = pytest.importorskip("rerun")
    from epicycle.rules import load_baseline

    base_path, faulty = commissioned(tmp_path)
    base = load_baseline(base_path)
    out = tmp_path / "faulty.rrd"
    res = _view(str(faulty), "--config", "configs/minimal.toml", "--baseline", str(base_path))
    assert res.returncode == 2  # --save or --connect is required
    res = _view(
        str(faulty), "--config", "configs/minimal.toml", "--baseline", str(base_path), "--save",
        str(out),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    rows: Counter[str] = Counter()
    values: dict[str, list[float]] = {}
    texts: list[tuple[str, str]] = []
    states: dict[str, list[str]] = {}
    for chunk in rr.chunk.RrdReader(out).stream():
        path = str(chunk.entity_path)
        if chunk.is_static:
            continue
        rows[path] += chunk.num_rows
        batch = chunk.to_record_batch()
        if path.startswith("/state/"):
            states[path] = [v[0] for v in batch.column("StateChange:state").to_pylist()]
        if "Scalars:scalars" in batch.schema.names:
            values.setdefault(path, []).extend(
                v[0] for v in batch.column("Scalars:scalars").to_pylist()
            )
        if path == "/events":
            texts += zip(
                (v[0] for v in batch.column("TextLog:level").to_pylist()),
                (v[0] for v in batch.column("TextLog:text").to_pylist()),
                strict=True,
            )
    # every fused health indicator the rules judge, one row per window, with the baseline's
    # own alert and alarm levels beside it
    his = sorted(p for p in rows if p.startswith("/indicators/hi_") and p.count("/") == 2)
    assert his
    for path in his:
        n_win = rows[path]
        assert n_win >= 5
        assert rows[path + "/alert"] == rows[path + "/alarm"] == n_win
        name = "hi:" + path.removeprefix("/indicators/hi_")
        np.testing.assert_allclose(values[path + "/alert"], base.level(name, "alert"))
        np.testing.assert_allclose(values[path + "/alarm"], base.level(name, "alarm"))
    # the spalled ring is above the alarm level of at least one of them
    assert any(
        np.nanmax(values[p]) > base.level("hi:" + p.removeprefix("/indicators/hi_"), "alarm")
        for p in his
    )
    # one log row per event: what was read, the verdict, then one per finding
    assert texts[0][0] == "INFO"
    assert texts[0][1].startswith("faulty.csv: 2 channels")
    assert texts[1] == ("INFO", "verdict: alarm")
    assert len(texts) == rows["/events"] >= 3
    assert all(level == "ERROR" and text.startswith("alarm: ") for level, text in texts[2:])
    # one state row per judged rule group: alarm where a finding is, healthy elsewhere
    groups = {p.removeprefix("/indicators/hi_") for p in his}
    assert {p.removeprefix("/state/") for p in states} == groups
    assert all(len(v) == 1 for v in states.values())
    assert "alarm" in {v[0] for v in states.values()}
    assert {v[0] for v in states.values()} <= {"alarm", "healthy"}
    # the live view of the same file as a stream draws the judged trends with the same levels
    live = tmp_path / "live.rrd"
    res = _view(
        f"replay://{faulty}?rate=0", "--config", "configs/minimal.toml", "--baseline",
        str(base_path), "--window-revs", "2", "--save", str(live),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    live_rows: Counter[str] = Counter()
    live_values: dict[str, list[float]] = {}
    for chunk in rr.chunk.RrdReader(live).stream():
        path = str(chunk.entity_path)
        if chunk.is_static or not path.startswith("/indicators/hi_"):
            continue
        live_rows[path] += chunk.num_rows
        batch = chunk.to_record_batch()
        live_values.setdefault(path, []).extend(
            v[0] for v in batch.column("Scalars:scalars").to_pylist()
        )
    live_his = sorted(p for p in live_rows if p.count("/") == 2)
    assert live_his == his
    for path in live_his:
        assert live_rows[path + "/alert"] == live_rows[path + "/alarm"] == live_rows[path] >= 5
        name = "hi:" + path.removeprefix("/indicators/hi_")
        np.testing.assert_allclose(live_values[path + "/alert"], base.level(name, "alert"))
        np.testing.assert_allclose(live_values[path + "/alarm"], base.level(name, "alarm"))
