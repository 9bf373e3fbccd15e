"""CSV, WAV, HDF5 and Parquet specifics: time columns, headers, scales, layouts."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import ReadOptions, read, write
from epicycle.acquisition.units import STANDARD_GRAVITY_M_PER_S2
from epicycle.core import Channel, Recording
from epicycle.errors import AcquisitionError, CorruptFileError

from .conftest import make_recording


def test_csv_time_column_and_units_in_headers(tmp_path: Path) -> None:
    path = tmp_path / "a.csv"
    t = 0.5 + np.arange(6) / 1000.0
    rows = "\n".join(f"{ti:.6f},{k},{2 * k}" for k, ti in enumerate(t))
    path.write_text("Time,acc (g),shaft [rpm]\n" + rows + "\n")
    rec = read(path)
    acc = rec["acc"]
    assert (acc.fs_hz, acc.t0_s, acc.unit) == (1000.0, 0.5, "m/s^2")
    np.testing.assert_allclose(acc.samples, np.arange(6) * STANDARD_GRAVITY_M_PER_S2)
    assert rec["shaft"].quantity == "speed"
    with pytest.raises(AcquisitionError, match=r"1000\.000000 Hz but fs_hz = 500"):
        read(path, options=ReadOptions(fs_hz=500.0))


def test_csv_header_units() -> None:
    from epicycle.acquisition.csv_io import split_header

    assert split_header("acc [m/s^2]") == ("acc", "m/s^2")
    assert split_header("x [hours]") == ("x", "hours")
    assert split_header("acc (g)") == ("acc", "g")
    assert split_header("Point1 (ring)") == ("Point1 (ring)", "")
    assert split_header(" a1 ") == ("a1", "")


def test_csv_named_time_column_and_nonuniform_time(tmp_path: Path) -> None:
    path = tmp_path / "b.csv"
    path.write_text("stamp,x\n0.0,1\n0.1,2\n0.2,3\n0.35,4\n0.4,5\n")
    with pytest.raises(AcquisitionError, match="not uniformly sampled"):
        read(path, options=ReadOptions(time_column="stamp"))
    with pytest.raises(AcquisitionError, match="no time column 'tt'"):
        read(path, options=ReadOptions(time_column="tt"))
    rec = read(path, options=ReadOptions(fs_hz=10.0))  # "stamp" is then an ordinary column
    assert rec.channel_names == ["stamp", "x"]


def test_csv_non_numeric_cell_names_the_row(tmp_path: Path) -> None:
    path = tmp_path / "c.csv"
    path.write_text("time_s,x\n0,1\n0.5,2\n1.0,oops\n1.5,4\n")
    with pytest.raises(CorruptFileError, match="'oops' is not a number") as info:
        read(path)
    assert info.value.offset == "row 4"


def test_csv_gz_round_trip_is_compressed(tmp_path: Path) -> None:
    path = tmp_path / "r.csv.gz"
    write(make_recording(), path)
    with gzip.open(path, "rt") as fh:
        assert fh.readline().strip() == "time_s,acc_ring [m/s^2],tacho [V],motor speed [rpm]"


def test_tables_refuse_unequal_rates(tmp_path: Path) -> None:
    rec = make_recording(multi_rate=True)
    for suffix in (".csv", ".wav", ".parquet"):
        with pytest.raises(AcquisitionError, match="equal"):
            write(rec, tmp_path / f"m{suffix}")


def test_wav_pcm_is_full_scale(tmp_path: Path) -> None:
    from scipy.io import wavfile

    pcm = np.array([[0, -32768], [16384, 32767], [-16384, 1]], dtype=np.int16)
    path = tmp_path / "pcm.wav"
    wavfile.write(path, 8000, pcm)
    rec = read(path)
    assert rec.channel_names == ["ch0", "ch1"]
    np.testing.assert_array_equal(rec["ch0"].samples, [0.0, 0.5, -0.5])
    np.testing.assert_array_equal(rec["ch1"].samples, [-1.0, 32767 / 32768, 1 / 32768])
    assert (rec["ch0"].fs_hz, rec["ch0"].unit, rec["ch0"].quantity) == (8000.0, "", "other")
    u8 = tmp_path / "u8.wav"
    wavfile.write(u8, 100, np.array([0, 128, 255], dtype=np.uint8))
    np.testing.assert_array_equal(read(u8)["ch0"].samples, [-1.0, 0.0, 127 / 128])


def test_wav_keeps_a_non_integer_rate(tmp_path: Path) -> None:
    rec = Recording([Channel("a", np.sin(np.arange(64.0)), 2560.5, "acceleration", "m/s^2")])
    path = tmp_path / "odd.wav"
    write(rec, path)
    assert read(path)["a"].fs_hz == 2560.5


def test_hdf5_layout_keeps_everything(tmp_path: Path) -> None:
    import datetime as dt

    rec = make_recording(multi_rate=True, gaps=True)
    start = dt.datetime(2026, 3, 1, 12, 0, tzinfo=dt.UTC)
    rec = Recording(rec.channels, start_time=start, source="x", metadata={"run": 7},
                    history=("simulate",))  # fmt: skip
    rec = rec.with_channels([Channel("odd/name", [1.0, 2.0], 3.0, "torque", "N*m", t0_s=0.125)])
    path = tmp_path / "r.h5"
    write(rec, path)
    back = read(path)
    assert back.start_time == start
    assert back.metadata["run"] == 7
    assert back.history[0] == "simulate"
    odd = back["odd/name"]
    assert (odd.quantity, odd.unit, odd.t0_s, odd.fs_hz) == ("torque", "N*m", 0.125, 3.0)


def test_parquet_foreign_table_reads_like_csv(tmp_path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({"t": [0.0, 0.01, 0.02, 0.03], "acc [g]": [0.0, 1.0, -1.0, 0.5]})
    path = tmp_path / "foreign.parquet"
    pq.write_table(table, path)
    ch = read(path)["acc"]
    assert (ch.fs_hz, ch.unit) == (100.0, "m/s^2")
    np.testing.assert_allclose(ch.samples[1], STANDARD_GRAVITY_M_PER_S2)
