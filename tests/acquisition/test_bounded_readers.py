"""Every third-party reader is bounded: damaged real files give a clear error, in seconds.

One regression per format family, built from the real samples of ``EPICYCLE_DATA`` (or a
file epicycle writes) with the damage the fuzzer found: python-can's BLF loop on an object
of size 0, endless lines and inflation of text CAN logs, libhdf5 looping on a corrupted
object header, asammdf aborting on a damaged VLSD block, npTDMS logging kilobytes of
binary, and the isolation and log routing they rely on.
"""

from __future__ import annotations

import gzip
import logging
import os
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import (
    ReadOptions,
    blf_check,
    can_log,
    isolate,
    library_log,
    log_bounds,
    read,
    write,
)
from epicycle.core import Channel, Recording
from epicycle.errors import AcquisitionError, CorruptFileError

from .conftest import make_recording

ROOT = Path(__file__).resolve().parents[2]
CAN = "formats/can/python-can_testdata/"
CSS = "formats/mdf4/css_electronics_canedge/"
CSS_LOG = CSS + "data-processing__LOG__FCBF0606__00003482__00000001-60B621D9.MF4"
CSS_DBC = CSS + "data-processing__dbc_files__CSS-Electronics-SAE-J1939-DEMO.dbc"


def _zeroed(data: bytes, at: int, size: int) -> bytes:
    buf = bytearray(data)
    buf[at : at + size] = bytes(len(buf[at : at + size]))
    return bytes(buf)


# --------------------------------------------------------------------------- BLF


def test_zeroed_blf_of_the_issue_is_corrupt_not_a_hang(data_dir: Path, tmp_path: Path) -> None:
    path = tmp_path / "test_CanFdMessage64.blf"
    path.write_bytes(_zeroed((data_dir / CAN / "test_CanFdMessage64.blf").read_bytes(), 184, 256))
    t0 = time.perf_counter()
    with pytest.raises(CorruptFileError, match="BLF object of 0 bytes") as info:
        read(path)
    assert time.perf_counter() - t0 < 30.0  # it used to never return
    assert info.value.path == str(path)
    assert "byte 144" in str(info.value.offset)


def test_zeroed_blf_gives_exit_2_from_orders(data_dir: Path, tmp_path: Path) -> None:
    path = tmp_path / "zeroed.blf"
    path.write_bytes(_zeroed((data_dir / CAN / "test_CanFdMessage64.blf").read_bytes(), 184, 256))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "epicycle.apps.cli", "orders", str(path)]
    cmd += ["--config", str(ROOT / "configs" / "cantabria_b2b.toml")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 2
    assert "BLF object of 0 bytes" in done.stderr
    assert len(done.stderr) < 1000


@pytest.mark.parametrize(
    ("name", "frames"),
    [
        ("issue_1905.blf", 22),
        ("test_CanFdMessage64.blf", 2),
        ("test_CanErrorFrameExt.blf", 2),
        ("test_CanMessage.blf", 2),
        ("test_CanMessage2.blf", 2),
        ("test_CanFdMessage.blf", 2),
    ],
)
def test_real_blf_pass_the_walk_and_read_every_frame(
    data_dir: Path, name: str, frames: int
) -> None:
    path = data_dir / CAN / name
    objects = blf_check.check_blf(path)
    read_frames = sum(1 for _ in can_log.iter_frames(path))
    assert read_frames == frames  # the counts python-can 4.6.1 gives (data README)
    assert objects >= read_frames


def _blf(inner: bytes, *, compress: bool, declared: int | None = None) -> bytes:
    """A minimal BLF: file header and one log container holding ``inner``."""
    payload = zlib.compress(inner) if compress else inner
    size = len(inner) if declared is None else declared
    container = struct.pack("<H6xL4x", 2 if compress else 0, size) + payload
    outer = struct.pack("<4sHHLL", b"LOBJ", 16, 1, 16 + len(container), 10) + container
    outer += bytes(len(outer) % 4)
    fields = (b"LOGG", 144, 5, 0, 0, 0, 0, 0, 0, 0, 144 + len(outer), 0, 1, 0, *[0] * 16)
    header = struct.pack("<4sLBBBBBBBBQQLL8H8H", *fields)
    return header + bytes(144 - len(header)) + outer


def _object(size_field: int) -> bytes:
    """A CAN-message object (type 86) whose size field says ``size_field``."""
    return struct.pack("<4sHHLL", b"LOBJ", 32, 1, size_field, 86) + bytes(40)


@pytest.mark.parametrize("compress", [False, True])
def test_blf_object_of_size_zero_is_refused_compressed_or_not(
    tmp_path: Path, compress: bool
) -> None:
    path = tmp_path / "zero.blf"
    path.write_bytes(_blf(_object(0), compress=compress))
    with pytest.raises(CorruptFileError, match="0 bytes"):
        blf_check.check_blf(path)
    good = tmp_path / "good.blf"
    good.write_bytes(_blf(_object(56), compress=compress))
    assert blf_check.check_blf(good) == 1


def test_blf_container_that_inflates_past_its_size_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bomb.blf"
    path.write_bytes(_blf(b"LOBJ" + bytes(10_000_000), compress=True, declared=1000))
    with pytest.raises(CorruptFileError, match="inflates past 1000 bytes"):
        blf_check.check_blf(path)


def test_capped_frames_stops_a_reader_that_yields_forever(tmp_path: Path) -> None:
    def forever() -> object:
        while True:
            yield object()

    frames = log_bounds.capped_frames(forever(), tmp_path / "x.blf", 5, "objects")
    with pytest.raises(CorruptFileError, match="frame 6: more frames than objects"):
        for _ in frames:
            pass


# --------------------------------------------------------------------------- text CAN logs


@pytest.mark.parametrize(
    "relpath",
    [
        CAN + "logfile.asc",
        CAN + "test_CanMessage_V2_1.trc",
        "formats/can/eldominio_vehicle_logs/camaro_candump-2021-04-18_191854.log",
    ],
)
def test_text_log_with_an_endless_line_is_corrupt(
    data_dir: Path, tmp_path: Path, relpath: str
) -> None:
    source = data_dir / relpath
    path = tmp_path / source.name
    text = source.read_bytes()
    lines = text.count(b"\n")
    path.write_bytes(text + b"7" * (log_bounds.MAX_LINE_CHARS + 10))
    with pytest.raises(CorruptFileError, match="longer than") as info:
        list(can_log.iter_frames(path))
    assert info.value.offset in (f"line {lines + 1}", f"frame {lines + 1}") or "line" in str(
        info.value
    )
    # the undamaged file still reads every frame through the same bounded lines
    assert sum(1 for _ in can_log.iter_frames(source)) > 0


def test_gzipped_log_that_inflates_past_its_bound_is_corrupt(
    data_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    source = data_dir / CAN / "test_CanMessage.asc.gz"
    assert sum(1 for _ in can_log.iter_frames(source)) == 2
    text = gzip.decompress(source.read_bytes()) + b"// padding\n" * 200_000
    path = tmp_path / "padded.asc.gz"
    path.write_bytes(gzip.compress(text))
    monkeypatch.setattr(log_bounds, "GZIP_SLACK_CHARS", 1000)
    with pytest.raises(CorruptFileError, match="inflates past"):
        list(can_log.iter_frames(path))


# --------------------------------------------------------------------------- C readers


def test_hdf5_that_loops_libhdf5_is_stopped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(isolate.TIMEOUT_ENV, "5")
    path = tmp_path / "r.h5"
    write(make_recording(), path)
    good = read(path)
    assert good["acc_ring"].n_samples == 1000
    path.write_bytes(_zeroed(path.read_bytes(), 2430, 16))  # found by the fuzzer: hangs libhdf5
    t0 = time.perf_counter()
    with pytest.raises(CorruptFileError) as info:
        read(path)
    assert time.perf_counter() - t0 < 60.0
    assert info.value.path == str(path)


def test_mdf4_that_aborts_asammdf_is_an_error(data_dir: Path, tmp_path: Path) -> None:
    options = ReadOptions(dbc=str(data_dir / CSS_DBC))
    path = tmp_path / "bus.MF4"
    path.write_bytes(_zeroed((data_dir / CSS_LOG).read_bytes(), 54368, 16))
    with pytest.raises(CorruptFileError, match="asammdf crashed on this file") as info:
        read(path, options=options)
    assert info.value.path == str(path)
    assert read(data_dir / CSS_LOG, options=options).channels  # the pristine file reads


def test_isolated_read_round_trips_a_recording(tmp_path: Path) -> None:
    rec = make_recording(gaps=True)
    path = tmp_path / "x.h5"
    path.write_bytes(b"x")
    out = isolate.read_isolated(lambda: rec, path, "test")
    assert out.channel_names == rec.channel_names
    for name in rec.channel_names:
        a, b = rec[name], out[name]
        np.testing.assert_array_equal(a.samples, b.samples)
        assert (a.fs_hz, a.unit, a.quantity, a.gaps) == (b.fs_hz, b.unit, b.quantity, b.gaps)


def test_isolated_read_stops_an_endless_loop_and_reports_a_crash(tmp_path: Path) -> None:
    path = tmp_path / "x.mf4"
    path.write_bytes(b"x")

    def spin() -> Recording:
        while True:
            pass

    t0 = time.perf_counter()
    with pytest.raises(CorruptFileError, match="did not finish reading within 1 s"):
        isolate.read_isolated(spin, path, "lib", timeout_s=1.0)
    assert time.perf_counter() - t0 < 20.0
    with pytest.raises(CorruptFileError, match="lib crashed on this file \\(signal SIGABRT\\)"):
        isolate.read_isolated(os.abort, path, "lib", timeout_s=30.0)  # type: ignore[arg-type]


def test_isolated_read_passes_our_errors_back_with_their_fields(tmp_path: Path) -> None:
    path = tmp_path / "x.h5"

    def corrupt() -> Recording:
        raise CorruptFileError(str(path), "block 3", "bad length")

    def other() -> Recording:
        raise AcquisitionError("no numeric channel")

    with pytest.raises(CorruptFileError) as info:
        isolate.read_isolated(corrupt, path, "lib", timeout_s=30.0)
    assert (info.value.path, info.value.offset, info.value.reason) == (
        str(path),
        "block 3",
        "bad length",
    )
    with pytest.raises(AcquisitionError, match="no numeric channel"):
        isolate.read_isolated(other, path, "lib", timeout_s=30.0)


# --------------------------------------------------------------------------- logging


def test_library_records_are_shortened_and_demoted_on_failure(
    caplog: pytest.LogCaptureFixture,
) -> None:
    target = logging.getLogger("epicycle.acquisition.test")
    lib = logging.getLogger("nptdms.reader")
    with caplog.at_level(logging.DEBUG), library_log.routed_library_logs(target):
        lib.warning("bytes %r", b"\x00\xff" * 20_000)
        for k in range(10):
            lib.warning("w%d", k)
    shown = [r for r in caplog.records if r.name == "epicycle.acquisition.test"]
    assert len(shown) == library_log.MAX_RECORDS + 1  # five records and one count line
    assert all(len(r.getMessage()) < 400 for r in shown)
    assert shown[0].levelno == logging.WARNING
    assert "6 more messages" in shown[-1].getMessage()
    caplog.clear()
    before = (lib.handlers[:], lib.propagate)

    def failing_read() -> None:
        with library_log.routed_library_logs(target):
            lib.warning("damaged segment")
            raise CorruptFileError("f.tdms", None, "bad")

    with caplog.at_level(logging.DEBUG), pytest.raises(CorruptFileError):
        failing_read()
    assert [r.levelno for r in caplog.records if r.name == target.name] == [logging.DEBUG]
    assert (lib.handlers, lib.propagate) == before  # restored after the read


def test_damaged_tdms_no_longer_floods_the_terminal(data_dir: Path, tmp_path: Path) -> None:
    # a damaged property name: npTDMS logs the undecodable bytes of the rest of the segment
    source = (data_dir / "formats/tdms/raw1.tdms").read_bytes()
    at = source.index(b"wf_increment")
    path = tmp_path / "damaged.tdms"
    path.write_bytes(source[: at - 4] + struct.pack("<I", 0x00FFFFFF) + source[at:])
    code = (
        "import logging, sys; logging.basicConfig(level=logging.WARNING);"
        "from epicycle.acquisition import read\n"
        "try:\n    read(sys.argv[1])\nexcept Exception as e:\n    print(type(e).__name__)"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert len(done.stderr) < 2000, done.stderr[:300]


def test_recording_channels_survive_the_isolation_json(tmp_path: Path) -> None:
    rec = Recording(
        [Channel("a/b [x]", np.array([1.0, np.nan, 3.0]), 10.0, gaps=((1, 2),))],
        source="s",
        metadata={"k": np.float64(1.5)},
    )
    out = isolate.read_isolated(lambda: rec, tmp_path, "t", timeout_s=30.0)
    assert out["a/b [x]"].gaps == ((1, 2),)
    assert out.metadata["k"] == 1.5


def test_parquet_footer_announcing_too_many_columns_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from epicycle.acquisition import parquet_io

    path = tmp_path / "r.parquet"
    write(make_recording(), path)
    assert read(path).channel_names == ["acc_ring", "tacho", "motor speed"]
    monkeypatch.setattr(parquet_io, "MAX_CHANNELS", 2)  # the file has 4 columns (with time)
    with pytest.raises(CorruptFileError, match="4 columns announced") as info:
        read(path)
    assert info.value.offset == "footer"
