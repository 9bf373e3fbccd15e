"""CAN logs: BLF/ASC round trips through the DAQ layout, lost frames, bad frames, real logs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epicycle.acquisition import can_log, dbc
from epicycle.acquisition.base import ReadOptions
from epicycle.core import Recording
from epicycle.errors import AcquisitionError, CorruptFileError
from tests.acquisition.can import FS_HZ, Q_SI, assert_same_channels, daq_recording


def write_log(path: Path, frames: list[can.Message]) -> Path:
    writer = can.BLFWriter(str(path)) if path.suffix == ".blf" else can.ASCWriter(str(path))
    for msg in frames:
        writer.on_message_received(msg)
    writer.stop()
    return path


def decode(frames: list[can.Message], **kwargs: object) -> tuple[Recording, can_log.FrameDecoder]:
    decoder = can_log.FrameDecoder(dbc.load_layout(), **kwargs)  # type: ignore[arg-type]
    blocks = [b for m in frames for b in decoder.feed(m)]
    blocks += decoder.flush()
    return can_log.finish_recording(blocks, decoder, ReadOptions()), decoder


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_write_read_round_trip(tmp_path: Path, suffix: str) -> None:
    rec = daq_recording(n_samples=4000, n_channels=3)
    path = tmp_path / f"run{suffix}"
    can_log.write(rec, path)
    out = can_log.read(path, ReadOptions())
    assert_same_channels(rec, out)
    assert out["acc0"].unit == "m/s^2"
    assert out["tacho"].quantity == "tacho"
    assert out.metadata["tacho_edges_s"] == rec.metadata["tacho_edges_s"]
    assert out.metadata["tacho_falling_edges_s"] == rec.metadata["tacho_falling_edges_s"]
    assert out.metadata["can"]["lost_frames"] == 0
    if suffix == ".blf":  # BLF keeps absolute times; ASC only relative ones
        assert out.start_time == rec.start_time
    else:
        assert out.start_time is None


def test_waveform_comes_back_to_24_bit_quantisation(tmp_path: Path) -> None:
    rng = np.random.default_rng(11)
    rec = daq_recording(n_samples=2000, n_channels=1, tacho=False)
    raw = rng.normal(0, 40.0, 2000)
    rec = rec.with_channels([rec["acc0"].with_samples(raw)])
    can_log.write(rec, tmp_path / "q.blf")
    out = can_log.read(tmp_path / "q.blf", ReadOptions())["acc0"].samples
    assert np.max(np.abs(out - raw)) <= Q_SI / 2 + 1e-12
    np.testing.assert_array_equal(out, np.round(raw / Q_SI) * Q_SI)


def test_tacho_from_pulse_train_without_metadata_edges(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=3000, n_channels=1)
    bare = Recording(rec.channels, rec.start_time, rec.source, {})
    can_log.write(bare, tmp_path / "p.blf")
    out = can_log.read(tmp_path / "p.blf", ReadOptions())
    np.testing.assert_array_equal(out["tacho"].samples, rec["tacho"].samples)
    n_rising = len(rec.metadata["tacho_edges_s"])
    assert len(out.metadata["tacho_edges_s"]) == n_rising


def _drop(frames: list[can.Message], frame_id: int, first: int, count: int) -> list[can.Message]:
    """Remove ``count`` frames of ``frame_id`` starting with its ``first``-th frame."""
    out, k = [], 0
    for msg in frames:
        if msg.arbitration_id == frame_id:
            k += 1
            if first < k <= first + count:
                continue
        out.append(msg)
    return out


def test_lost_frames_become_gaps_with_their_time_span(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=4000, n_channels=2)
    frames = _drop(dbc.encode_recording(rec), 0x200, first=10, count=3)
    tacho = [m for m in frames if m.arbitration_id == 0x180][1]
    lost = dbc.decode_tacho(dbc.load_layout(), bytes(tacho.data))
    t_gap = (lost.base_index, lost.base_index + lost.window)
    frames = _drop(frames, 0x180, first=1, count=1)  # the second tacho frame
    out = can_log.read(write_log(tmp_path / "lost.blf", frames), ReadOptions())
    acc0 = out["acc0"]
    assert acc0.gaps == ((200, 260),)
    assert np.all(np.isnan(acc0.samples[200:260]))
    np.testing.assert_array_equal(acc0.samples[:200], rec["acc0"].samples[:200])
    np.testing.assert_array_equal(acc0.samples[260:], rec["acc0"].samples[260:])
    assert out["acc1"].gaps == ()
    assert out["tacho"].gaps == (t_gap,)
    assert np.all(np.isnan(out["tacho"].samples[t_gap[0] : t_gap[1]]))
    health = out.metadata["can"]
    assert health["lost_frames"] == 3 + 1
    spans = [tuple(g) for g in health["gaps_s"]]
    assert (200 / FS_HZ, 260 / FS_HZ) in spans
    assert (t_gap[0] / FS_HZ, t_gap[1] / FS_HZ) in spans
    gap = next(g for g in out.gaps if g.channel == "acc0")
    assert (gap.start_s, gap.end_s) == (200 / FS_HZ, 260 / FS_HZ)


def test_lost_frames_at_the_end_pad_the_channel(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=2000, n_channels=2, tacho=False)
    frames = _drop(dbc.encode_recording(rec), 0x201, first=95, count=5)
    out = can_log.read(write_log(tmp_path / "end.blf", frames), ReadOptions())
    assert out["acc1"].n_samples == 2000
    assert out["acc1"].gaps == ((1900, 2000),)


def test_unknown_and_bad_frames_are_counted_and_skipped() -> None:
    rec = daq_recording(n_samples=2000, n_channels=2)
    frames = dbc.encode_recording(rec)
    noisy = []
    for i, msg in enumerate(frames):
        noisy.append(msg)
        if i % 10 == 0:
            noisy.append(can.Message(timestamp=msg.timestamp, arbitration_id=0x123, data=b"\1\2"))
        if i % 25 == 0:  # a DAQ id with a classic 8-byte payload: malformed
            noisy.append(
                can.Message(
                    timestamp=msg.timestamp,
                    arbitration_id=0x200,
                    is_extended_id=False,
                    data=bytes(8),
                )
            )
    out, decoder = decode(noisy, fs_hz=None)
    assert_same_channels(rec, out)
    assert decoder.unknown_ids[0x123] == len(range(0, len(frames), 10))
    assert decoder.health.decode_errors == len(range(0, len(frames), 25))


def test_out_of_order_frames_within_the_lag_are_placed() -> None:
    rec = daq_recording(n_samples=2000, n_channels=1, tacho=False)
    frames = dbc.encode_recording(rec)
    frames[20], frames[24] = frames[24], frames[20]
    out, decoder = decode(frames, block_samples=256)
    assert_same_channels(rec, out)
    assert decoder.health.out_of_order_frames >= 1


def test_late_frames_beyond_the_lag_are_dropped_and_counted() -> None:
    rec = daq_recording(n_samples=4000, n_channels=1, tacho=False)
    frames = dbc.encode_recording(rec)
    late = frames.pop(5)  # samples 80..100
    frames.insert(150, late)
    out, decoder = decode(frames, block_samples=200, max_lag_samples=400, batch_frames=1)
    assert out["acc0"].gaps == ((80, 100),)
    assert decoder.health.late_frames == 1


def test_sequence_counter_disagreement_is_reported() -> None:
    rec = daq_recording(n_samples=1000, n_channels=1, tacho=False)
    frames = dbc.encode_recording(rec)
    target = [m for m in frames if m.arbitration_id == 0x200][7]
    data = bytearray(target.data)
    data[0] = (data[0] + 9) % 256
    target.data = data
    out, decoder = decode(frames)
    assert_same_channels(rec, out)  # placement follows the sample index
    assert decoder.sequence_errors == 2  # the jump into and out of the bad counter


def test_sample_index_wraps_at_2_to_the_24() -> None:
    layout = dbc.load_layout()
    rng = np.random.default_rng(2)
    counts = rng.integers(-1000, 1000, size=(60, 20))
    payloads = dbc.encode_accel_payloads(counts, first_index=(1 << 24) - 500, first_seq=200)
    frames = [
        can.Message(
            timestamp=1.0 + i * 1e-3,
            arbitration_id=0x200,
            is_extended_id=False,
            is_fd=True,
            data=p.tobytes(),
        )
        for i, p in enumerate(payloads)
    ]
    decoder = can_log.FrameDecoder(layout, fs_hz=FS_HZ, block_samples=333)
    blocks = [b for m in frames for b in decoder.feed(m)] + decoder.flush()
    out = can_log.finish_recording(blocks, decoder, ReadOptions())["acc0"]
    assert out.gaps == ()
    np.testing.assert_array_equal(out.samples, counts.ravel() * Q_SI)
    assert decoder.sequence_errors == 0


def test_cantools_fallback_path_gives_the_same_recording() -> None:
    rec = daq_recording(n_samples=1000, n_channels=2)
    frames = dbc.encode_recording(rec)
    layout = dbc.load_layout()
    slow = dataclasses.replace(
        layout, accel={f: dataclasses.replace(s, fast=False) for f, s in layout.accel.items()}
    )
    decoder = can_log.FrameDecoder(slow)
    blocks = [b for m in frames for b in decoder.feed(m)] + decoder.flush()
    assert_same_channels(rec, can_log.finish_recording(blocks, decoder, ReadOptions()))


def test_fs_option_used_without_config_frame() -> None:
    rec = daq_recording(n_samples=1000, n_channels=1, tacho=False)
    frames = [m for m in dbc.encode_recording(rec) if m.arbitration_id != 0x100]
    with pytest.raises(AcquisitionError, match="no sample rate"):
        decode(frames)
    out, _ = decode(frames, fs_hz=FS_HZ)
    assert_same_channels(rec, out)


def test_options_select_channels_and_time(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=4000, n_channels=2)
    can_log.write(rec, tmp_path / "s.blf")
    out = can_log.read(tmp_path / "s.blf", ReadOptions(channels=("acc1",), start_s=0.05, end_s=0.1))
    assert out.channel_names == ["acc1"]
    np.testing.assert_array_equal(out["acc1"].samples, rec.slice_time(0.05, 0.1)["acc1"].samples)
    assert all(0.05 <= t < 0.1 for t in out.metadata["tacho_edges_s"])


def test_write_rejects_what_the_daq_cannot_carry(tmp_path: Path) -> None:
    rec = daq_recording(n_samples=400, n_channels=1, tacho=False)
    loud = rec.with_channels([rec["acc0"].with_samples(np.full(400, 1000.0))])
    with pytest.raises(AcquisitionError, match="full scale"):
        can_log.write(loud, tmp_path / "loud.blf")
    with pytest.raises(AcquisitionError, match=r"\.blf or \.asc"):
        can_log.write(rec, tmp_path / "x.trc")


# ----------------------------------------------------------------------------- corruption


@pytest.fixture(scope="module")
def blf_bytes(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, Recording]:
    path = tmp_path_factory.mktemp("blf") / "good.blf"
    rec = daq_recording(n_samples=2000, n_channels=2)
    can_log.write(rec, path)
    return path.read_bytes(), can_log.read(path, ReadOptions())


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cut=st.floats(0.0, 0.999))
def test_truncated_blf_raises_corrupt_file_error(
    tmp_path: Path, blf_bytes: tuple[bytes, Recording], cut: float
) -> None:
    data, _ = blf_bytes
    path = tmp_path / "cut.blf"
    path.write_bytes(data[: int(cut * len(data))])
    with pytest.raises(CorruptFileError):
        can_log.read(path, ReadOptions())


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(where=st.floats(0.0, 0.999), bits=st.integers(1, 255))
def test_flipped_blf_raises_or_reads_identical_samples(
    tmp_path: Path, blf_bytes: tuple[bytes, Recording], where: float, bits: int
) -> None:
    data, good = blf_bytes
    flipped = bytearray(data)
    flipped[int(where * len(data))] ^= bits
    path = tmp_path / "flip.blf"
    path.write_bytes(bytes(flipped))
    try:
        out = can_log.read(path, ReadOptions())
    except CorruptFileError:
        return
    except AcquisitionError as err:  # e.g. the flip hit an id: then nothing decodes
        message = str(err)
        assert "no DAQ frames" in message or "sample rate" in message
        return
    if out.metadata["can"]["decode_errors"] == 0:
        assert_same_channels(good, out)
        return
    for name in good.channel_names:  # a garbled frame: skipped, declared, never mixed in
        valid = out[name].valid_mask()
        assert out[name].n_samples == good[name].n_samples
        assert not np.any(valid & ~good[name].valid_mask())
        np.testing.assert_array_equal(out[name].samples[valid], good[name].samples[valid])


# ----------------------------------------------------------------------------- real logs

REAL_LOG_FRAMES = {
    "eldominio_vehicle_logs/camaro_candump-2021-04-18_191854.log": 1215,
    "eldominio_vehicle_logs/civic8th_revlog.log": 13762,
    "eldominio_vehicle_logs/Yaris_09_revstockecu.trc": 1437,
    "eldominio_vehicle_logs/civic8th_40mph.trc": 21862,
    "eldominio_vehicle_logs/evox_5000_REV_ASC_ON_OFF.trc": 11458,
    "python-can_testdata/logfile.asc": 20,
    "python-can_testdata/issue_1256.asc": 1457,
    "python-can_testdata/issue_1905.blf": 22,
}


def _real_logs(data_dir: Path) -> list[Path]:
    root = data_dir / "formats" / "can"
    logs = sorted(
        p
        for p in root.rglob("*")
        if p.name.lower().endswith((".blf", ".asc", ".asc.gz", ".trc", ".log"))
    )
    assert logs, f"no CAN logs under {root}"
    return logs


def test_every_real_log_parses_as_raw_frames(data_dir: Path) -> None:
    root = data_dir / "formats" / "can"
    for path in _real_logs(data_dir):
        frames = list(can_log.iter_frames(path))
        assert frames, path
        assert all(isinstance(m, can.Message) for m in frames)
        expected = REAL_LOG_FRAMES.get(str(path.relative_to(root)))
        if expected is not None:
            assert len(frames) == expected, path


def test_real_logs_are_not_daq_data(data_dir: Path) -> None:
    for path in _real_logs(data_dir):
        with pytest.raises(AcquisitionError, match="no DAQ frames found; frame ids seen") as info:
            can_log.read(path, ReadOptions())
        assert not isinstance(info.value, CorruptFileError)
    camaro = data_dir / "formats/can/eldominio_vehicle_logs/camaro_candump-2021-04-18_191854.log"
    with pytest.raises(AcquisitionError, match=r"0x1C8 \(40×\)"):
        can_log.read(camaro, ReadOptions())
