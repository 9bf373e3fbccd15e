"""MCAP recordings: round trips, time-range reads, lost blocks, corruption, real ROS 2 bags."""

from __future__ import annotations

import datetime as dt
import threading
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epicycle.acquisition import mcap_io, streams
from epicycle.acquisition.base import ReadOptions
from epicycle.core import Channel, Recording, SensorInfo, concatenate
from epicycle.errors import AcquisitionError, CorruptFileError
from tests.acquisition.can import assert_same_channels


def _f32(x: np.ndarray) -> np.ndarray:
    """Values exactly representable in the file's float32 samples."""
    return x.astype(np.float32).astype(float)


def multirate(n_fast: int = 25600 + 77, seed: int = 0) -> Recording:
    """Two 25.6 kHz accelerometers (one with a gap), a 10 Hz rpm and a 1 kHz torque channel."""
    rng = np.random.default_rng(seed)
    fast = rng.normal(0, 5, size=(2, n_fast)).astype(np.float32).astype(float)
    fast[1, 1000:1100] = np.nan
    duration = n_fast / 25600.0
    sensor = SensorInfo("ring", "tangential", 90.0, 0.00102)
    return Recording(
        [
            Channel("acc_ring", fast[0], 25600.0, "acceleration", "m/s^2", sensor=sensor),
            Channel("acc_2", fast[1], 25600.0, "acceleration", "m/s^2", gaps=[(1000, 1100)]),
            Channel("rpm", _f32(np.linspace(100, 200, int(duration * 10))), 10.0, "speed", "rpm"),
            Channel(
                "torque", np.full(int(duration * 1000), 300.0), 1000.0, "torque", "N*m", t0_s=0.0
            ),
        ],
        start_time=dt.datetime(2026, 5, 4, 3, 2, 1, tzinfo=dt.UTC),
        source="bench",
        metadata={"operator": "test", "tacho_edges_s": [0.1, 0.2]},
        history=("simulated",),
    )


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Recording]:
    rec = multirate()
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    mcap_io.write(rec, path, gearbox={"gearbox": {"sun_teeth": 16}})
    return path, rec


def test_round_trip(written: tuple[Path, Recording]) -> None:
    path, rec = written
    out = mcap_io.read(path, ReadOptions())
    assert_same_channels(rec, out)
    assert out["acc_ring"].sensor == rec["acc_ring"].sensor
    assert out["torque"].unit == "N*m"
    assert out.start_time == rec.start_time
    assert out.metadata["operator"] == "test"
    assert out.metadata["tacho_edges_s"] == [0.1, 0.2]
    assert out.metadata["mcap_lost_blocks"] == 0
    assert out.history == ("simulated",)


def test_file_layout_follows_the_spec(written: tuple[Path, Recording]) -> None:
    from mcap.reader import make_reader

    path, rec = written
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = sorted(c.topic for c in summary.channels.values())
        assert topics == [
            "/epicycle/block/1000Hz",
            "/epicycle/block/10Hz",
            "/epicycle/block/25600Hz",
        ]
        assert {s.name for s in summary.schemas.values()} == {"epicycle.VibrationBlock"}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert "sun_teeth" in meta["gearbox"]["config"]
        cls, _ = mcap_io._proto()
        start_ns = round(rec.start_time.timestamp() * 1e9)
        seen = 0
        for _, _channel, message in reader.iter_messages(topics=["/epicycle/block/25600Hz"]):
            block = cls.FromString(message.data)
            assert message.log_time == block.t0_ns == start_ns + round(block.seq * 0.08 * 1e9)
            assert message.sequence == block.seq == seen
            assert block.n_channels == 2
            assert block.layout == "channel-major float32le"
            data = np.frombuffer(block.data, "<f4").reshape(2, block.n_samples)
            first = block.seq * 2048
            np.testing.assert_array_equal(data[0], rec["acc_ring"].samples[first : first + 2048])
            seen += 1
        assert seen == 13


@pytest.mark.parametrize(
    ("start_s", "end_s"), [(0.0, 0.05), (0.3, 0.71), (0.5, None), (None, 0.161), (0.9, 1.0)]
)
def test_time_range_read(
    written: tuple[Path, Recording], start_s: float | None, end_s: float | None
) -> None:
    path, rec = written
    out = mcap_io.read(path, ReadOptions(start_s=start_s, end_s=end_s))
    expected = rec.slice_time(start_s or 0.0, end_s if end_s is not None else rec.duration_s)
    for name in rec.channel_names:
        if expected[name].n_samples == 0:
            continue
        np.testing.assert_array_equal(out[name].samples, expected[name].samples)
        assert abs(out[name].t0_s - expected[name].t0_s) < 1e-9


def test_lost_blocks_become_declared_gaps(tmp_path: Path) -> None:
    rec = multirate(n_fast=2048 * 6)
    block_s = 2048 / 25600.0
    path = tmp_path / "lost.mcap"
    with mcap_io.BlockWriter(path, rec, block_s=block_s, whole=True) as writer:
        for seq, block in mcap_io.split_blocks(rec, block_s):
            if seq != 3:
                writer.write_block(block, seq)
    out = mcap_io.read(path, ReadOptions())
    assert out["acc_ring"].gaps == ((3 * 2048, 4 * 2048),)
    assert np.all(np.isnan(out["acc_ring"].samples[3 * 2048 : 4 * 2048]))
    assert out["rpm"].gaps == ((3, 4),)  # samples of the slow group in that block
    assert out.metadata["mcap_lost_blocks"] == 1
    source = streams.open_mcap(f"mcap://{path}")
    with source:
        assert_same_channels(out, concatenate(list(source)))
    assert source.health.lost_frames == 1
    assert source.health.gaps_s[0] == pytest.approx((3 * block_s, 4 * block_s))


def test_source_blocks_concatenate_to_the_file_read(written: tuple[Path, Recording]) -> None:
    path, _ = written
    with streams.open_mcap(f"mcap://{path}") as source:
        blocks = list(source)
    assert len(blocks) == 13
    assert_same_channels(mcap_io.read(path, ReadOptions()), concatenate(blocks))


def test_follow_a_file_being_written(tmp_path: Path) -> None:
    rec = multirate(n_fast=2048 * 8)
    block_s = 2048 / 25600.0
    path = tmp_path / "live.mcap"
    blocks = list(mcap_io.split_blocks(rec, block_s))
    first = threading.Event()

    def produce() -> None:
        with mcap_io.BlockWriter(path, blocks[0][1], block_s=block_s, chunk_bytes=4096) as w:
            for seq, block in blocks:
                w.write_block(block, seq, publish_time_ns=time.time_ns())
                first.set()
                time.sleep(0.02)

    thread = threading.Thread(target=produce)
    thread.start()
    first.wait(5)
    with streams.open_mcap(f"mcap://{path}?follow=1&idle=2&poll=0.01") as source:
        got = list(source)
    thread.join()
    assert len(got) == len(blocks)
    assert_same_channels(rec, concatenate(got))


def test_follow_stops_when_idle(tmp_path: Path) -> None:
    rec = multirate(n_fast=2048 * 2)
    path = tmp_path / "stalled.mcap"
    writer = mcap_io.BlockWriter(path, rec, block_s=0.08, chunk_bytes=1024)
    for seq, block in mcap_io.split_blocks(rec, 0.08):
        writer.write_block(block, seq)
    started = time.monotonic()
    with streams.open_mcap(f"mcap://{path}?follow=1&idle=0.3&poll=0.02") as source:
        got = list(source)
    assert time.monotonic() - started < 5.0
    assert len(got) == 2
    writer.close()
    writer.close()


def test_large_file_is_read_in_bounded_memory(tmp_path: Path) -> None:
    n = 1_200_000
    rec = Recording(
        [Channel(f"a{k}", np.zeros(n), 25600.0, "acceleration", "m/s^2") for k in range(4)]
    )
    path = tmp_path / "big.mcap"
    mcap_io.write(rec, path)
    assert path.stat().st_size > 4 * 4 * n
    tracemalloc.start()
    count = sum(1 for _ in mcap_io.iter_blocks(path))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert count == -(-n // 2048)
    assert peak < path.stat().st_size / 4  # one ~1 MB chunk at a time, not the 19 MB file


def test_real_ros2_mcap_is_refused_with_its_schemas(data_dir: Path) -> None:
    files = sorted((data_dir / "formats" / "mcap").glob("*.mcap"))
    assert files
    for path in files:
        with pytest.raises(AcquisitionError, match="schemas found") as info:
            mcap_io.read(path, ReadOptions())
        assert not isinstance(info.value, CorruptFileError)
    with pytest.raises(AcquisitionError, match="std_msgs/msg/String"):
        mcap_io.read(data_dir / "formats" / "mcap" / "talker.mcap", ReadOptions())


@pytest.fixture(scope="module")
def small_mcap(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, Recording]:
    rec = multirate(n_fast=2048 * 3)
    path = tmp_path_factory.mktemp("small") / "s.mcap"
    mcap_io.write(rec, path)
    return path.read_bytes(), mcap_io.read(path, ReadOptions())


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cut=st.floats(0.0, 0.999))
def test_truncated_mcap_raises_corrupt_file_error(
    tmp_path: Path, small_mcap: tuple[bytes, Recording], cut: float
) -> None:
    data, _ = small_mcap
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[: int(cut * len(data))])
    with pytest.raises(CorruptFileError):
        mcap_io.read(path, ReadOptions())


@settings(
    max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(where=st.floats(0.0, 0.999), bits=st.integers(1, 255), ranged=st.booleans())
def test_flipped_mcap_raises_or_reads_identical_samples(
    tmp_path: Path, small_mcap: tuple[bytes, Recording], where: float, bits: int, ranged: bool
) -> None:
    data, good = small_mcap
    flipped = bytearray(data)
    flipped[int(where * len(data))] ^= bits
    path = tmp_path / "flip.mcap"
    path.write_bytes(bytes(flipped))
    options = ReadOptions(start_s=0.0, end_s=good.duration_s) if ranged else ReadOptions()
    try:
        out = mcap_io.read(path, options)
    except CorruptFileError:
        return
    except AcquisitionError as err:  # a flip in the schema name: no longer our file
        assert "schemas found" in str(err)  # noqa: PT017
        return
    assert_same_channels(good, out)
