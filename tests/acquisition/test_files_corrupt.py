"""Corrupt and truncated files raise CorruptFileError; fuzzed bytes never escape otherwise.

The fuzz tests flip random bytes and truncate (hypothesis, bounded examples): a reader may
return a recording that still meets the contract (a flipped sample value cannot be seen) or
raise an :class:`~epicycle.errors.AcquisitionError`; nothing else may escape.
"""

from __future__ import annotations

import functools
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epicycle.acquisition import read, write
from epicycle.errors import AcquisitionError, CorruptFileError

from .conftest import WRITABLE, check_invariants, make_recording

FUZZ = settings(
    max_examples=20,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
SMALL_REAL = (
    "formats/uff58/binary8byte.uff",
    "formats/uff58/time-history-not-all-columns-filled.uff",
    "formats/tdms/raw_timestamps.tdms",
    "formats/tdms/big_endian.tdms",
)
MDF4_REAL = "formats/mdf4/asammdf_testdata/test_metadata.mf4"


@functools.cache
def _pristine(suffix: str) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"r{suffix}"
        fmt = next(f for f in WRITABLE if f.suffix == suffix)
        write(make_recording(multi_rate=fmt.multi_rate, gaps=fmt.keeps_gaps), path)
        return path.read_bytes()


def _read_mutated(data: bytes, name: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(data)
        try:
            rec = read(path)
        except AcquisitionError:
            return
        check_invariants(rec)


mutations = st.tuples(
    st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(0, 255)), max_size=8),
    st.one_of(st.none(), st.floats(0.0, 1.0, exclude_max=True)),
)


def _mutate(data: bytes, flips: list[tuple[float, int]], cut: float | None) -> bytes:
    buf = bytearray(data)
    for where, value in flips:
        buf[int(where * len(buf))] = value
    return bytes(buf[: int(cut * len(buf))] if cut is not None else buf)


@pytest.mark.parametrize("suffix", [f.suffix for f in WRITABLE])
def test_truncated_written_files_are_corrupt(suffix: str, tmp_path: Path) -> None:
    data = _pristine(suffix)
    for fraction in (0.1, 0.5, 0.97):
        path = tmp_path / f"cut{suffix}"
        path.write_bytes(data[: int(fraction * len(data))])
        with pytest.raises(CorruptFileError) as info:
            read(path)
        assert info.value.path == str(path)
        assert info.value.reason


@pytest.mark.parametrize(
    "relpath",
    [
        "formats/uff58/MPSTD#Set001_2024_10_08_10_27_07.uff",
        "formats/uff58/Sample_UFF58_ascii.uff",
        "formats/tdms/raw1.tdms",
        "formats/mdf4/asammdf_testdata/ASAP2_Demo_V171.mf4",
    ],
)
def test_truncated_real_copies_are_corrupt(relpath: str, data_dir: Path, tmp_path: Path) -> None:
    source = data_dir / relpath
    data = source.read_bytes()
    for fraction in (0.3, 0.9):
        path = tmp_path / source.name
        path.write_bytes(data[: int(fraction * len(data))])
        with pytest.raises(CorruptFileError) as info:
            read(path)
        assert info.value.path == str(path)


def test_corrupted_uff_header_field(tmp_path: Path) -> None:
    path = tmp_path / "r.uff"
    write(make_recording(), path)
    data = path.read_bytes()
    # record 7 of the first 58: "         4      1000" → announce 1001 points
    i = data.index(b"      1000         1")
    path.write_bytes(data[:i] + b"      1001" + data[i + 10 :])
    with pytest.raises(CorruptFileError, match="1001 points, the data hold 1000") as info:
        read(path)
    assert "dataset 2 at byte" in str(info.value.offset)


def test_binary_block_shorter_than_its_header(tmp_path: Path) -> None:
    path = tmp_path / "r.uff"
    write(make_recording(), path)
    data = path.read_bytes()
    # the "58b" line announces n_bytes = 8000 per channel: claim 8800
    i = data.index(b"        8000")
    path.write_bytes(data[:i] + b"        8800" + data[i + 12 :])
    with pytest.raises(CorruptFileError, match="header announces 8800"):
        read(path)


def test_header_sizes_are_bounded_before_allocation(tmp_path: Path) -> None:
    from scipy.io import savemat

    signal = {
        "x_values": {"start_value": 0.0, "increment": 1e-3, "number_of_values": 1e15},
        "y_values": {"values": [1.0, 2.0], "quantity": {"label": "V"}},
    }
    path = tmp_path / "huge.mat"
    savemat(path, {"Signal": signal})
    with pytest.raises(CorruptFileError, match="number_of_values"):
        read(path)
    wav = tmp_path / "huge.wav"
    write(make_recording(), wav)
    data = bytearray(wav.read_bytes())
    at = data.index(b"data")
    data[at + 4 : at + 8] = (0xFFFFFFF0).to_bytes(4, "little")
    wav.write_bytes(bytes(data))
    with pytest.raises(CorruptFileError, match="runs past EOF"):
        read(wav)


def test_bad_number_in_ascii_dataset(data_dir: Path, tmp_path: Path) -> None:
    data = (data_dir / "formats/uff58/time-history-not-all-columns-filled.uff").read_bytes()
    lines = data.splitlines(keepends=True)
    lines[-3] = b"  1.0x000e+00" + lines[-3][13:]  # first value of a data line
    path = tmp_path / "bad.uff"
    path.write_bytes(b"".join(lines))
    with pytest.raises(CorruptFileError, match="unreadable dataset") as info:
        read(path)
    assert info.value.offset == "dataset 0 at byte 0"


@pytest.mark.parametrize("suffix", [f.suffix for f in WRITABLE])
@FUZZ
@given(mutation=mutations)
def test_fuzzed_written_files(
    suffix: str, mutation: tuple[list[tuple[float, int]], float | None]
) -> None:
    _read_mutated(_mutate(_pristine(suffix), *mutation), f"fuzz{suffix}")


@pytest.mark.parametrize("relpath", SMALL_REAL)
@FUZZ
@given(mutation=mutations)
def test_fuzzed_real_files(
    relpath: str, data_dir: Path, mutation: tuple[list[tuple[float, int]], float | None]
) -> None:
    data = (data_dir / relpath).read_bytes()
    _read_mutated(_mutate(data, *mutation), Path(relpath).name)


@settings(FUZZ, max_examples=10)
@given(mutation=mutations)
def test_fuzzed_mdf4(
    data_dir: Path, mutation: tuple[list[tuple[float, int]], float | None]
) -> None:
    data = (data_dir / MDF4_REAL).read_bytes()
    _read_mutated(_mutate(data, *mutation), "fuzz.mf4")


def test_real_files_copied_intact_still_read(data_dir: Path, tmp_path: Path) -> None:
    # the fuzz baseline: an unmutated copy reads (so the fuzz tests exercise real parsing)
    for relpath in SMALL_REAL:
        path = tmp_path / Path(relpath).name
        shutil.copy(data_dir / relpath, path)
        check_invariants(read(path))


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [f.suffix for f in WRITABLE])
@settings(FUZZ, max_examples=150)
@given(mutation=mutations)
def test_fuzzed_written_files_long(
    suffix: str, mutation: tuple[list[tuple[float, int]], float | None]
) -> None:
    _read_mutated(_mutate(_pristine(suffix), *mutation), f"fuzz{suffix}")


def _v5_bytes(tmp_path: Path) -> bytes:
    path = tmp_path / "ok.mat"
    write(make_recording(), path)
    return path.read_bytes()


DOUBLE_TAG = b"\x09\x00\x00\x00\x08\x00\x00\x00"  # miDOUBLE, 8 bytes (a scalar)
DOUBLE_FLAGS = b"\x06\x00\x00\x00\x08\x00\x00\x00\x06\x00\x00\x00"  # array flags, mxDOUBLE
CHAR_FLAGS = b"\x06\x00\x00\x00\x08\x00\x00\x00\x04\x00\x00\x00"  # array flags, mxCHAR


@pytest.mark.parametrize(
    ("pattern", "offset", "value", "reason"),
    [
        (DOUBLE_TAG, 0, 195, "invalid data type 195"),  # scipy: SIGSEGV
        (DOUBLE_FLAGS, 9, 0x08, "content does not match"),  # complex flag, no imaginary part
        (CHAR_FLAGS, 36, 1, "content does not match"),  # name swallows the char data
    ],
)
def test_mat_tags_that_crash_scipy_are_refused(
    tmp_path: Path, pattern: bytes, offset: int, value: int, reason: str
) -> None:
    """Regression cases found by fuzzing: scipy.io.loadmat crashed the interpreter."""
    data = bytearray(_v5_bytes(tmp_path))
    at = data.index(pattern) + offset
    data[at] = value
    path = tmp_path / "bad.mat"
    path.write_bytes(bytes(data))
    with pytest.raises(CorruptFileError, match=reason):
        read(path)


def test_mdf4_channel_outside_its_record(data_dir: Path, tmp_path: Path) -> None:
    """Regression case found by fuzzing: asammdf's C reader crashed on it."""
    data = bytearray((data_dir / MDF4_REAL).read_bytes())
    data[2926] = 127  # byte 2 of cn_byte_offset of the first channel block (at 0xb10)
    path = tmp_path / "bad.mf4"
    path.write_bytes(bytes(data))
    with pytest.raises(CorruptFileError, match="lies outside its 9-byte record"):
        read(path)
