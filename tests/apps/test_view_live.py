"""Live views: ``view URI`` through the daemon's processing, ``--serve`` on loopback,
``monitor --view`` never blocking the daemon, and the web viewer in Debian's Chromium."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.apps.test_view import (
    _free_port,
    _rerun_cli,
    _view,
    depth_of,
    read_rrd,
    rerun_receiver,
    wait_port,
)

pytest.importorskip("rerun")

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"


@pytest.fixture(scope="module")
def bench_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from epicycle.acquisition import write
    from tests.apps.test_orders_cmd import _bench_recording

    path = tmp_path_factory.mktemp("live") / "runup.csv"
    write(_bench_recording(6.0), path)
    return path


def _summary_numbers(stdout: str) -> dict[str, int]:
    """``N blocks, W windows, E events, M map updates`` of the stream view's summary."""
    line = stdout.split("view: ")[1]
    words = line.replace(",", " ").replace("(", " ").split()
    return {words[i + 1]: int(words[i]) for i in range(len(words) - 1) if words[i].isdigit()}


def _listening(port: int) -> set[str]:
    """Local addresses (hex, /proc/net/tcp{,6}) with a socket in LISTEN on ``port``."""
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, hex_port = local.rsplit(":", 1)
            if state == "0A" and int(hex_port, 16) == port:
                out.add(addr)
    return out


def test_stream_view_saved_reads_back(bench_csv: Path, tmp_path: Path) -> None:
    out = tmp_path / "live.rrd"
    uri = f"replay://{bench_csv}?rate=0"
    res = _view(uri, "--config", "configs/minimal.toml", "--window-revs", "2", "--save", str(out))
    assert res.returncode == 0, res.stderr
    verify = subprocess.run(
        [_rerun_cli(), "rrd", "verify", str(out)], capture_output=True, timeout=120
    )
    assert verify.returncode == 0, verify.stderr
    n = _summary_numbers(res.stdout)
    rows, static, timelines, last = read_rrd(out)
    # the daemon's windows: 15 carrier revolutions in 2-revolution windows, as the file view
    assert n["windows"] == 7
    assert rows["/indicators/tsa_fm4"] == rows["/indicators/planet2_na4"] == 7
    assert {"time", "carrier_mrev", "window"} <= timelines["/indicators/tsa_fm4"]
    # a saved stream ticks on the stream's clock, once a second: each tick draws all maps
    assert 3 <= n["map"] <= 6
    for path in ("/orders/map", "/orders/rpm_map", "/spectrogram", "/orders/spectrum"):
        assert rows[path] == n["map"], path
    assert rows["/orders/rpm_map/marks"] == n["map"]  # they follow the map's height
    # the daemon's own averages of the latest window, once per map update that followed new
    # windows (tests/apps/test_view_averages.py: sample for sample), on the window timeline
    assert 1 <= n["averages"] <= min(n["windows"], n["map"])
    assert {rows[f"/tsa/{a}"] for a in ("carrier", "planet1", "planet3", "sun")} == {n["averages"]}
    assert {"time", "carrier_mrev", "window"} <= timelines["/tsa/carrier"]
    # min/max of every block: 12 blocks of 4096 samples in runs of 82 → 50 rows each
    assert rows["/waveform/acc_ring/min"] == rows["/waveform/tacho/max"] == 12 * 50
    assert n["blocks"] == 12
    # one log row per event, the first the view's own start
    assert rows["/events"] == n["events"] >= 1
    texts = [v[0] for v in last["/events"].column("TextLog:text").to_pylist()]
    assert any("view_start" in t for t in texts)
    assert "/orders/map/marks" in static
    assert "/orders/rpm_map/marks" not in static
    # the live analysis sees the same lines: 4-revolution frames (quarter-order columns),
    # the 2.0 m/s² order-66 line brightest in every rpm bin, order 63 8 dB below it
    by_rpm = depth_of(last["/orders/rpm_map"])
    filled = by_rpm.max(axis=1) > 0
    assert filled.sum() >= 2
    assert set(np.argmax(by_rpm[filled], axis=1)) == {66 * 4}
    meter = (65535 - 1) / 60.0
    drop_db = (by_rpm[filled, 264].astype(float) - by_rpm[filled, 252]) / meter
    np.testing.assert_allclose(drop_db, 20 * np.log10(2.0 / 0.8), atol=1.5)
    # the rolling order × time map: 200 rows, the filled ones on top, newest first
    by_time = depth_of(last["/orders/map"])
    # up to order 205 in quarter orders: 821 columns; rows repeated twice (drawn 400 × 821)
    assert by_time.shape == (400, 821)
    used = by_time[::2].max(axis=1) > 0
    assert used[0]
    assert not used[-1]
    assert "dropped 0 consumer items, 0 superseded images, 0 light updates" in res.stdout
    # a size budget for the images of a saved stream: fewer map updates, never above it
    small = tmp_path / "small.rrd"
    budget_mb = 2.0
    res = _view(
        uri, "--config", "configs/minimal.toml", "--window-revs", "2", "--save", str(small),
        "--save-budget-mb", str(budget_mb),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    m = _summary_numbers(res.stdout)["map"]
    assert 1 <= m < n["map"]
    rows, _, _, last = read_rrd(small)
    assert rows["/orders/rpm_map"] == rows["/orders/map"] == m
    per_update = sum(depth_of(last[p]).nbytes for p in ("/orders/map", "/spectrogram"))
    assert m * per_update <= budget_mb * 1024 * 1024


def test_stream_view_connects_to_a_test_receiver(bench_csv: Path) -> None:
    with rerun_receiver() as url:
        uri = f"replay://{bench_csv}?rate=20"
        res = _view(uri, "--config", "configs/minimal.toml", "--window-revs", "2", "--connect", url)
        assert res.returncode == 0, res.stderr
        assert _summary_numbers(res.stdout)["windows"] == 7


def test_serve_binds_loopback_and_serves_the_view(bench_csv: Path, tmp_path: Path) -> None:
    cli = _rerun_cli()
    port, web = _free_port(), _free_port()
    served = subprocess.Popen(
        [
            *(sys.executable, "-m", "epicycle.apps.cli", "view", str(bench_csv)),
            *("--config", "configs/minimal.toml", "--serve", "--port", str(port)),
            *("--web-port", str(web), "--serve-s", "20"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    pulled = tmp_path / "pulled.rrd"
    try:
        assert served.stdout is not None
        line = served.stdout.readline()
        assert line.startswith(f"serving on rerun+http://127.0.0.1:{port}/proxy"), line
        wait_port(web)
        # both servers listen on 127.0.0.1 only (0100007F), never on all interfaces
        assert _listening(port) == {"0100007F"}
        assert _listening(web) == {"0100007F"}
        page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10).read()
        assert b"Rerun" in page
        # a client pulls the served view (the CLI's own server also on loopback)
        client = subprocess.Popen(
            [
                cli,
                f"rerun+http://127.0.0.1:{port}/proxy",
                "--save",
                str(pulled),
                "--bind",
                "127.0.0.1",
                "--port",
                str(_free_port()),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        time.sleep(6.0)
        os.killpg(client.pid, signal.SIGINT)
        client.wait(timeout=30)
        with warnings.catch_warnings():  # a pulled stream has no footer (a full scan)
            warnings.simplefilter("ignore")
            rows = read_rrd(pulled)[0]
        assert rows["/orders/map"] == rows["/orders/rpm_map"] == 14
        assert rows["/speed/rpm"] == 60
        _, err = served.communicate(timeout=60)
        assert served.returncode == 0, err
        assert _listening(port) == set()
        assert _listening(web) == set()
    finally:
        if served.poll() is None:
            served.kill()
            served.wait()


def _monitor_stream(tmp_path: Path) -> tuple[Path, Path]:
    pytest.importorskip("mcap")
    from tests.apps.monitor import RULES_TOML, write_mcap

    rules = tmp_path / "rules.toml"
    rules.write_text(RULES_TOML.format(alert=4.0, alert_off=2.0, alarm=8.0, alarm_off=5.0))
    return write_mcap(tmp_path / "stream.mcap", 12.0, seed=3), rules


def test_monitor_view_with_an_absent_viewer_drops_and_never_blocks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from epicycle.apps.monitor import MonitorOptions, run_monitor
    from epicycle.apps.viewer.live import LiveView
    from epicycle.apps.viewer.stream import start_live_view
    from epicycle.config import load_config
    from tests.apps.monitor import CONFIG, stored_events

    stream, rules = _monitor_stream(tmp_path)

    def run(name: str, consumers: list[Any]) -> Any:
        return run_monitor(
            MonitorOptions(
                source=f"mcap://{stream}", config=CONFIG, events=tmp_path / f"{name}.db",
                rules=rules, install_signals=False, consumers=consumers,
            )
        )  # fmt: skip

    bare = run("bare", [])
    # a viewer that lags (20 ms per block) and a gRPC address where nobody listens
    slow = LiveView.block

    def lagging(self: LiveView, block: Any) -> None:
        time.sleep(0.02)
        slow(self, block)

    monkeypatch.setattr(LiveView, "block", lagging)
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    session = start_live_view(load_config(CONFIG), connect=url, maxsize=4)
    fed = run("viewed", [session.queue])
    session.close()
    # processing did all of it, the same windows and decisions, without waiting
    assert fed.blocks == bare.blocks
    assert fed.windows == bare.windows
    machine = [
        [(e["kind"], e["window_index"]) for e in stored_events(tmp_path / f"{n}.db")
         if e["stream"] == "machine"]
        for n in ("bare", "viewed")
    ]  # fmt: skip
    assert machine[0] == machine[1]
    # the viewer's queue dropped the oldest items and counted them; the daemon reported it
    assert session.queue.dropped > 0
    assert session.view.counts.blocks + session.queue.dropped >= fed.blocks
    reported = [e for e in stored_events(tmp_path / "viewed.db") if e["kind"] == "viewer_dropped"]
    assert reported
    assert sum(json.loads(e["payload_json"])["dropped"] for e in reported) <= session.queue.dropped


def test_monitor_view_cli_feeds_a_test_receiver(tmp_path: Path) -> None:
    from tests.apps.monitor import CONFIG

    stream, rules = _monitor_stream(tmp_path)
    with rerun_receiver() as url:
        res = subprocess.run(
            [
                *(sys.executable, "-m", "epicycle.apps.cli", "monitor"),
                *("--source", f"mcap://{stream}", "--config", str(CONFIG)),
                *("--events", str(tmp_path / "ev.db"), "--rules", str(rules)),
                *("--view", url, "--plain-logs"),
            ],
            capture_output=True,
            text=True,
            timeout=600,
            check=False,
        )
        assert res.returncode == 0, res.stderr
        assert "viewer: " in res.stderr
        assert "map updates" in res.stderr
        assert "(viewer not reached)" not in res.stderr


@pytest.mark.viewer
def test_web_viewer_in_chromium_shows_the_order_map(bench_csv: Path, tmp_path: Path) -> None:
    if not CHROMIUM.exists():
        pytest.skip("Debian chromium not installed (.ci/run installs it with apt)")
    sync_api = pytest.importorskip("playwright.sync_api")
    saved = tmp_path / "view.rrd"
    res = _view(str(bench_csv), "--config", "configs/minimal.toml", "--save", str(saved))
    assert res.returncode == 0, res.stderr
    port, web = _free_port(), _free_port()
    server = subprocess.Popen(
        [
            _rerun_cli(),
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--port",
            str(port),
            "--web-viewer-port",
            str(web),
            str(saved),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    shot = ARTIFACTS / "web_viewer_order_map.png"
    try:
        wait_port(web)
        wait_port(port)
        assert _listening(web) == {"0100007F"}
        assert _listening(port) == {"0100007F"}
        grpc = f"rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{port}%2Fproxy"
        url = f"http://127.0.0.1:{web}/?url={grpc}&renderer=webgl&hide_welcome_screen&persist=0"
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=str(CHROMIUM),
                args=[
                    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                    "--ignore-gpu-blocklist", "--no-sandbox",
                ],
            )  # fmt: skip
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url)
            page.wait_for_function("window._handle !== undefined", timeout=120_000)
            assert not page.evaluate("window._handle.has_panicked()")
            pixels = _wait_for_map(page, shot)
            assert not page.evaluate("window._handle.has_panicked()")
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)
    # the order × rpm map (top left of the blueprint) is drawn in viridis over the fixed
    # 60 dB: mostly the dark purple floor, the order lines bright and narrow
    assert pixels["std"] > 20.0
    assert pixels["floor"] > 0.5
    assert 0.003 < pixels["bright"] < 0.2


def _wait_for_map(page: Any, shot: Path) -> dict[str, float]:
    """Screenshots until the order-map region is drawn (≤ 90 s); the last one is kept."""
    from io import BytesIO

    image_mod = pytest.importorskip("PIL.Image")
    shot.parent.mkdir(parents=True, exist_ok=True)
    stats = {"std": 0.0, "floor": 0.0, "bright": 0.0}
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline:
        png = page.screenshot(timeout=120_000)
        shot.write_bytes(png)
        rgb = np.asarray(image_mod.open(BytesIO(png)).convert("RGB"), dtype=float)
        h, w, _ = rgb.shape
        region = rgb[int(0.12 * h) : int(0.32 * h), int(0.07 * w) : int(0.34 * w)]
        r, g, b = region[..., 0], region[..., 1], region[..., 2]
        # viridis: the floor dark purple (68, 1, 84), the top yellow-green (> 180 green)
        floor = (b > g + 30) & (r < 110) & (g < 60)
        bright = (g > 150) & (g > b)
        stats = {"std": float(region.std()), "floor": floor.mean(), "bright": bright.mean()}
        if stats["std"] > 20.0 and stats["floor"] > 0.5:
            break
        time.sleep(2.0)
    return stats


def test_can_stream_view_on_a_virtual_bus(tmp_path: Path) -> None:
    can = pytest.importorskip("can")
    import threading

    from epicycle.acquisition import dbc
    from epicycle.apps.viewer.stream import view_stream
    from epicycle.config import load_config
    from epicycle.rules import load_rules
    from tests.apps.monitor import CONFIG, bench_signal
    from tests.apps.monitor.test_sensors_and_bus import _daq

    frames = dbc.encode_recording(_daq(bench_signal(0.0, 10.0, 25600.0, seed=5)))
    channel = "epicycle-view-test"
    out = tmp_path / "can.rrd"
    result: dict[str, Any] = {}

    def run() -> None:
        try:
            result["session"] = view_stream(
                f"can://virtual/{channel}?idle=10", load_config(CONFIG), baseline=None,
                rules=load_rules(), save=out,
            )  # fmt: skip
        except BaseException as err:  # reported below
            result["error"] = err

    viewer = threading.Thread(target=run, daemon=True)
    viewer.start()
    time.sleep(4.0)  # the view opens its bus (imports, rerun sink) before frames are sent
    with can.Bus(interface="virtual", channel=channel, preserve_timestamps=True) as tx:
        for i, m in enumerate(frames):
            tx.send(m)
            if i % 400 == 0:
                time.sleep(0.02)
    viewer.join(timeout=180)
    assert not viewer.is_alive()
    assert "error" not in result, result
    rows, _, timelines, _ = read_rrd(out)
    session = result["session"]
    # the bus decoded through the config (acc0 → acc_ring): waveforms, windows judged
    assert rows["/waveform/acc_ring/min"] > 0
    assert session.view.counts.windows >= 1
    assert rows["/indicators/tsa_fm4"] == session.view.counts.windows
    assert {"time", "carrier_mrev", "window"} <= timelines["/indicators/tsa_fm4"]
