"""Stream sources: virtual CAN bus → BLF → replay, block-size invariance, pacing, close()."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import can
import numpy as np
import pytest

from epicycle.acquisition import can_log, dbc, mcap_io, streams
from epicycle.acquisition.base import ReadOptions, Source
from epicycle.core import Recording, concatenate
from epicycle.errors import AcquisitionError
from tests.acquisition.can import FS_HZ, assert_same_channels, daq_recording


def _send_and_log(frames: list[can.Message], channel: str, blf: Path) -> None:
    """Send frames on a virtual bus while a Notifier logs them to BLF (as a DAQ logger would)."""
    with (
        can.Bus(interface="virtual", channel=channel, preserve_timestamps=True) as tx,
        can.Bus(interface="virtual", channel=channel) as rx,
    ):
        writer = can.BLFWriter(str(blf))
        notifier = can.Notifier(rx, [writer], timeout=0.01)
        for msg in frames:
            tx.send(msg)
        deadline = time.monotonic() + 10.0
        while rx.queue.qsize() and time.monotonic() < deadline:  # let the notifier drain
            time.sleep(0.01)
        time.sleep(0.05)
        notifier.stop()  # also stops (flushes, closes) the writer


def _blocks(source: Source) -> list[Recording]:
    with source:
        return list(source)


def test_virtual_bus_to_blf_to_replay_round_trip(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=6000, n_channels=2, seed=4)
    frames = dbc.encode_recording(rec)
    blf = tmp_path / "bus.blf"
    live = streams.open_can("can://virtual/epicycle-test-1?idle=0.3&block=1000")
    _send_and_log(frames, "epicycle-test-1", blf)
    live_blocks = _blocks(live)
    assert live.health.frames == len(frames)
    replayed = _blocks(streams.open_replay(f"replay://{blf}?rate=0&block=1000"))
    for blocks in (live_blocks, replayed):
        assert {b["acc0"].n_samples for b in blocks[:-1]} == {1000}
        out = concatenate(blocks)
        assert_same_channels(rec, out)  # waveform to 24-bit quantisation (quantised input)
        rising = [t for b in blocks for t in b.metadata["tacho_edges_s"]]
        assert rising == rec.metadata["tacho_edges_s"]  # exact: 1/256-sample grid
        assert out.start_time == rec.start_time


def test_replay_with_dropped_frames_reports_gaps(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=4000, n_channels=1, tacho=False)
    frames = dbc.encode_recording(rec)
    drop = {id(m) for m in [m for m in frames if m.arbitration_id == 0x200][50:52]}
    kept = [m for m in frames if id(m) not in drop]
    blf = tmp_path / "drop.blf"
    writer = can.BLFWriter(str(blf))
    for msg in kept:
        writer.on_message_received(msg)
    writer.stop()
    source = streams.open_replay(f"replay://{blf}?rate=0&block=512")
    out = concatenate(_blocks(source))
    assert out["acc0"].gaps == ((1000, 1040),)
    assert source.health.lost_frames == 2
    assert source.health.gaps_s == [(1000 / FS_HZ, 1040 / FS_HZ)]


@pytest.fixture(scope="module")
def gappy_blf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rec = daq_recording(n_samples=5000, n_channels=3, seed=9)
    frames = dbc.encode_recording(rec)
    frames = [m for i, m in enumerate(frames) if i not in (40, 41, 300, 301, 302)]
    path = tmp_path_factory.mktemp("gappy") / "gappy.blf"
    writer = can.BLFWriter(str(path))
    for msg in frames:
        writer.on_message_received(msg)
    writer.stop()
    return path


@pytest.mark.parametrize("block", [7, 97, 1000, 2048, 4099])
def test_stream_blocks_concatenate_to_the_file_read(gappy_blf: Path, block: int) -> None:
    whole = can_log.read(gappy_blf, ReadOptions())
    assert whole.gaps  # the invariance is checked across real gaps
    blocks = _blocks(streams.open_replay(f"replay://{gappy_blf}?rate=0&block={block}"))
    assert all(b["acc0"].n_samples == block for b in blocks[:-1])
    assert_same_channels(whole, concatenate(blocks))
    rising = [t for b in blocks for t in b.metadata["tacho_edges_s"]]
    assert rising == whole.metadata["tacho_edges_s"]


def test_replay_keeps_the_recorded_pace(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=5120, n_channels=1, tacho=False)  # 0.2 s
    path = tmp_path / "pace.blf"
    can_log.write(rec, path)
    for rate, expected_s in ((1.0, 0.2), (4.0, 0.05)):
        started = time.monotonic()
        _blocks(streams.open_replay(f"replay://{path}?rate={rate}"))
        assert time.monotonic() - started >= 0.9 * expected_s * (5100 / 5120)


def test_replay_of_non_can_file_goes_through_the_registry(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=3000, n_channels=2)
    path = tmp_path / "r.mcap"
    mcap_io.write(rec, path)
    blocks = _blocks(streams.open_replay(f"replay://{path}?rate=0&block=101"))
    assert all(b["acc0"].n_samples == 101 for b in blocks[:-1])
    assert_same_channels(mcap_io.read(path, ReadOptions()), concatenate(blocks))
    edges = [t for b in blocks for t in b.metadata["tacho_edges_s"]]
    assert edges == rec.metadata["tacho_edges_s"]


def test_sources_close_idempotently(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=2000, n_channels=1)
    blf, mc = tmp_path / "c.blf", tmp_path / "c.mcap"
    can_log.write(rec, blf)
    mcap_io.write(rec, mc)
    sources = [
        streams.open_replay(f"replay://{blf}?rate=0&block=100"),
        streams.open_mcap(f"mcap://{mc}"),
        streams.open_can("can://virtual/epicycle-test-close?idle=0.1"),
    ]
    for source in sources:
        assert isinstance(source, Source)
        with source as s:
            it = iter(s)
            if not isinstance(s, streams.CanBusSource):
                next(it)
        source.close()
        source.close()
        assert list(source) == []


def test_uri_errors_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(AcquisitionError, match="unknown parameter"):
        streams.open_replay(f"replay://{tmp_path}/x.blf?rat=1")
    with pytest.raises(AcquisitionError, match="no such file"):
        streams.open_replay(f"replay://{tmp_path}/missing.blf")
    (tmp_path / "x.blf").write_bytes(b"")
    with pytest.raises(AcquisitionError, match="rate must be"):
        streams.open_replay(f"replay://{tmp_path}/x.blf?rate=-1")
    with pytest.raises(AcquisitionError, match="interface"):
        streams.open_can("can://virtual")
    with pytest.raises(AcquisitionError, match="cannot open CAN bus"):
        streams.open_can("can://no-such-interface/can0")


def test_can_source_names_channels_from_the_config(bench_config: object) -> None:
    rec = daq_recording(n_samples=2000, n_channels=1)
    source = streams.open_can("can://virtual/epicycle-test-cfg?idle=0.2", bench_config)
    with can.Bus(interface="virtual", channel="epicycle-test-cfg", preserve_timestamps=True) as tx:
        for msg in dbc.encode_recording(rec):
            tx.send(msg)
    out = concatenate(_blocks(source))
    assert out.channel_names == ["acc_ring", "tacho"]
    assert out["acc_ring"].sensor is not None
    assert out["acc_ring"].sensor.angle_deg == 90
    np.testing.assert_array_equal(out["acc_ring"].samples, rec["acc0"].samples)


def test_rename_for_config_maps_daq_channels(tmp_path: Path, bench_config: object) -> None:
    rec = daq_recording(n_samples=1000, n_channels=1)
    can_log.write(rec, tmp_path / "n.blf")
    out = streams.rename_for_config(can_log.read(tmp_path / "n.blf", ReadOptions()), bench_config)
    assert out.channel_names == ["acc_ring", "tacho"]
    np.testing.assert_array_equal(out["acc_ring"].samples, rec["acc0"].samples)
    assert streams.rename_for_config(out, bench_config).channel_names == out.channel_names


@pytest.mark.hardware
def test_socketcan_round_trip() -> None:
    """Needs a (v)can0 SocketCAN interface with CAN FD (not available in the CI sandbox)."""
    try:
        source = streams.open_can("can://socketcan/vcan0?idle=0.5")
    except AcquisitionError as err:
        pytest.skip(f"no SocketCAN interface: {err}")
    rec = daq_recording(n_samples=1000, n_channels=1)
    with source, can.Bus(interface="socketcan", channel="vcan0", fd=True) as tx:
        for msg in dbc.encode_recording(rec):
            tx.send(msg)
        out = concatenate(list(source))
    np.testing.assert_array_equal(out["acc0"].samples, rec["acc0"].samples)


def test_live_bus_yields_blocks_while_frames_still_arrive() -> None:
    rec = daq_recording(n_samples=8000, n_channels=1, tacho=False)
    frames = dbc.encode_recording(rec)
    done = threading.Event()

    def send() -> None:
        with can.Bus(interface="virtual", channel="epicycle-live", preserve_timestamps=True) as tx:
            for i, msg in enumerate(frames):
                tx.send(msg)
                if i % 50 == 0:
                    time.sleep(0.02)
        done.set()

    source = streams.open_can("can://virtual/epicycle-live?idle=0.5&block=512")
    thread = threading.Thread(target=send)
    thread.start()
    blocks, early = [], 0
    with source:
        for block in source:
            blocks.append(block)
            early += not done.is_set()
    thread.join()
    assert early >= 2  # blocks were handed over before the DAQ stopped sending
    assert_same_channels(rec, concatenate(blocks))
