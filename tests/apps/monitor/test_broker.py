"""Broker outage with a real mosquitto on 127.0.0.1: every event arrives, processing goes on."""

from __future__ import annotations

import contextlib
import json
import shutil
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

from epicycle.apps.monitor import MonitorOptions, run_monitor, store
from tests.apps.monitor import write_mcap
from tests.apps.monitor.conftest import CONFIG

mqtt = pytest.importorskip("paho.mqtt.client")
MOSQUITTO = shutil.which("mosquitto") or (
    "/usr/sbin/mosquitto" if Path("/usr/sbin/mosquitto").exists() else None
)
pytestmark = [
    pytest.mark.skipif(MOSQUITTO is None, reason="mosquitto is not installed (Debian package)"),
    pytest.mark.slow,
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Broker:
    """mosquitto on 127.0.0.1 with persistence (sessions survive its restart)."""

    def __init__(self, folder: Path, port: int) -> None:
        self.conf = folder / "mosquitto.conf"
        self.conf.write_text(
            f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence true\n"
            f"persistence_location {folder}/\nautosave_interval 1\n"
        )
        self.port = port
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [str(MOSQUITTO), "-c", str(self.conf)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2).close()
                return
            except OSError:
                time.sleep(0.05)
        raise RuntimeError("mosquitto did not start")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(timeout=10)
            self.proc = None


class Gate:
    """TCP forwarder 127.0.0.1:port → the broker, refusing the daemon while closed.

    mosquitto 2.0 does not deliver to a persistent session restored after its restart the
    messages published before that subscriber reconnects (measured: a QoS 1 message
    published 0.2 s after the restart never reaches a subscriber reconnecting 1 s later).
    The daemon therefore reaches the broker through this gate, opened once the test's
    subscriber is back: the test then sees everything the broker acknowledged.
    """

    def __init__(self, broker_port: int) -> None:
        self.broker_port = broker_port
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = int(self.server.getsockname()[1])
        self.open = threading.Event()
        self.open.set()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                client, _ = self.server.accept()
            except OSError:
                return
            if not self.open.is_set():
                client.close()
                continue
            try:
                upstream = socket.create_connection(("127.0.0.1", self.broker_port), timeout=1)
            except OSError:
                client.close()
                continue
            upstream.settimeout(None)  # blocking: an idle MQTT link must not time out here
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=_pipe, args=(a, b), daemon=True).start()

    def close(self) -> None:
        self.server.close()


def _pipe(src: socket.socket, dst: socket.socket) -> None:
    with contextlib.suppress(OSError):
        while data := src.recv(65536):
            dst.sendall(data)
    for end in (src, dst):  # one side gone: the other sees it (the daemon its disconnect)
        with contextlib.suppress(OSError):
            end.shutdown(socket.SHUT_RDWR)
    src.close()  # each socket is the source of one of the two pipes: closed once


def _subscriber(port: int, got: list, lock: threading.Lock, connects: list):
    from paho.mqtt.enums import CallbackAPIVersion
    from paho.mqtt.packettypes import PacketTypes
    from paho.mqtt.properties import Properties

    c = mqtt.Client(
        callback_api_version=CallbackAPIVersion.VERSION2, client_id="test-sub", protocol=mqtt.MQTTv5
    )
    c.reconnect_delay_set(min_delay=1, max_delay=2)

    def on_connect(client, userdata, flags, rc, props):
        client.subscribe("epicycle/bench/#", qos=1)
        connects.append(time.monotonic())

    def on_message(client, userdata, msg):
        props = dict(getattr(msg.properties, "UserProperty", []) or [])
        with lock:
            got.append((msg.topic, msg.payload.decode(), props.get("event_id"), msg.retain))

    c.on_connect, c.on_message = on_connect, on_message
    props = Properties(PacketTypes.CONNECT)
    props.SessionExpiryInterval = 600  # the broker keeps our queue across its restart
    c.connect("127.0.0.1", port, clean_start=False, properties=props)
    c.loop_start()
    return c


def test_broker_outage_loses_nothing(streams_dir, rules_file, tmp_path) -> None:
    path = streams_dir / "broker.mcap"
    if not path.exists():
        write_mcap(path, 45.0, fault_from_s=8.0, fault_until_s=22.0, seed=31)
    port = _free_port()
    broker = Broker(tmp_path, port)
    broker.start()
    got: list = []
    connects: list = []
    lock = threading.Lock()
    sub = _subscriber(port, got, lock, connects)
    gate = Gate(port)
    db = tmp_path / "ev.db"
    opts = MonitorOptions(
        source=f"replay://{path}?rate=2",
        config=CONFIG,
        events=db,
        rules=rules_file,
        mqtt=f"127.0.0.1:{gate.port}",
        machine="bench",
        install_signals=False,
    )
    result: dict = {}
    daemon = threading.Thread(target=lambda: result.setdefault("s", run_monitor(opts)), daemon=True)
    try:
        daemon.start()
        time.sleep(4.0)
        gate.open.clear()
        broker.stop()
        con = store.connect(db)
        seen_before = store.load_checkpoint(
            con, next(iter(r[0] for r in con.execute("SELECT source_id FROM checkpoint")))
        ).position
        deadline = time.monotonic() + 90  # the alarm is raised while the broker is down
        while time.monotonic() < deadline and not [
            r for r in store.events(con) if r["kind"] == "alarm_raised"
        ]:
            time.sleep(0.2)
        time.sleep(1.0)
        position = max(r[0] for r in con.execute("SELECT position FROM checkpoint"))
        mqtt_backlog, jsonl_backlog = store.backlog(con, "mqtt"), store.backlog(con, "jsonl")
        raised_down = [r for r in store.events(con) if r["kind"] == "alarm_raised"]
        con.close()
        before = len(connects)
        broker.start()
        deadline = time.monotonic() + 30  # the subscriber is back before the daemon may be
        while len(connects) == before and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)  # its subscription acknowledged
        gate.open.set()
        daemon.join(timeout=120)
        assert not daemon.is_alive()
        time.sleep(2.0)
    finally:
        sub.loop_stop()
        sub.disconnect()
        gate.close()
        broker.stop()
    # processing went on while the broker was down: windows and events were stored, the
    # JSONL sink kept up, only MQTT waited in the outbox
    assert position > seen_before
    assert raised_down
    assert mqtt_backlog > 0
    assert jsonl_backlog == 0
    con = store.connect(db)
    rows = store.events(con)
    left = store.backlog(con, "mqtt")
    con.close()
    events = [(eid, json.loads(p)) for t, p, eid, _ in got if t == "epicycle/bench/events"]
    ids = [e for e, _ in events]
    stored = [r["event_id"] for r in rows]
    delivered_before_stop = stored[: len(stored) - left]
    assert set(delivered_before_stop) <= set(ids)  # everything delivered arrived
    assert left <= 1  # at most the final daemon_stop can still wait for the next run
    by_id: dict = {}
    for eid, payload in events:  # duplicates only as identical copies of the same id
        assert payload["id"] == eid
        assert by_id.setdefault(eid, payload) == payload
    assert set(ids) <= set(stored)
    # received in sequence order (first copies)
    firsts = list(dict.fromkeys(ids))
    assert [p["seq"] for p in (by_id[i] for i in firsts)] == sorted(by_id[i]["seq"] for i in firsts)
    status = [p for t, p, _, _ in got if t == "epicycle/bench/status"]
    assert "online" in status
    assert status[-1] == "offline"
    states = [json.loads(p) for t, p, _, _ in got if t == "epicycle/bench/state"]
    assert states
    assert states[-1]["levels"].get("planet3") == "alarm"
    assert states[-1]["bypassed"] == {}
    assert states[-1]["inhibit"] is None
    lat = result["s"].latencies_s
    assert lat  # decision latencies were measured throughout
