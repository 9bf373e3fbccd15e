"""UFF 58/58b: real files, pyuff 2.5.8 behaviour pinned, writer layout, tacho/rpm channels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import read, write
from epicycle.acquisition.units import STANDARD_GRAVITY_M_PER_S2
from epicycle.core import Channel, Recording
from epicycle.errors import AcquisitionError, CorruptFileError

from .conftest import make_recording

pyuff = pytest.importorskip("pyuff")
UFF = "formats/uff58"


def test_pyuff_is_the_pinned_version() -> None:
    assert pyuff.__version__.startswith("2.5."), "pitfalls below were verified on pyuff 2.5.8"


def test_mpstd_four_acceleration_records(data_dir: Path) -> None:
    rec = read(data_dir / UFF / "MPSTD#Set001_2024_10_08_10_27_07.uff")
    assert rec.channel_names == [f"MPS set1 Dof{k}" for k in range(1, 5)]
    for ch in rec.channels.values():
        assert (ch.n_samples, ch.fs_hz, ch.unit, ch.quantity) == (
            222400, 3200.0, "m/s^2", "acceleration"
        )  # fmt: skip
        assert ch.duration_s == pytest.approx(69.5)
    raw = pyuff.UFF(str(data_dir / UFF / "MPSTD#Set001_2024_10_08_10_27_07.uff")).read_sets(2)
    np.testing.assert_array_equal(rec["MPS set1 Dof3"].samples, raw["data"])


def test_ascii_and_binary_encodings_agree(data_dir: Path) -> None:
    a = read(data_dir / UFF / "Sample_UFF58_ascii.uff")["Mic 01.0Scalar"]
    b = read(data_dir / UFF / "Sample_UFF58b_bin.uff")["Mic 01.0Scalar"]
    assert a.fs_hz == b.fs_hz == 65536.0  # 1.52588e-05 s snapped
    assert a.unit == "Pa"
    scale = np.max(np.abs(b.samples))
    # ASCII keeps 6 significant digits (%13.5e), binary is float32
    np.testing.assert_allclose(a.samples, b.samples, atol=1e-5 * scale)


def test_g_record_is_converted_to_si(data_dir: Path) -> None:
    path = data_dir / UFF / "binary8byte.uff"
    ch = read(path)["sine 5 Hz"]
    raw = np.asarray(pyuff.UFF(str(path)).read_sets(0)["data"])
    np.testing.assert_allclose(ch.samples, raw * STANDARD_GRAVITY_M_PER_S2, rtol=1e-15)
    assert (ch.fs_hz, ch.unit) == (100.0, "m/s^2")


def test_partial_last_line_is_read(data_dir: Path) -> None:
    ch = read(data_dir / UFF / "time-history-not-all-columns-filled.uff")["1x : m/s²"]
    assert (ch.n_samples, ch.fs_hz, ch.unit) == (13, 20000.0, "m/s^2")


def test_truncated_real_file_is_corrupt(data_dir: Path) -> None:
    path = data_dir / UFF / "dataset_milestone_in_header.uff"
    with pytest.raises(CorruptFileError, match="2508876 points, the data hold 42") as info:
        read(path)
    assert info.value.path == str(path)
    assert info.value.offset == "dataset 0 at byte 0"


@pytest.mark.parametrize(
    "name", ["sample_dataset58_psd.uff", "non_ascii_header.uff", "TestLab 161 164 18 15 82.uff"]
)
def test_files_without_time_history_are_refused(data_dir: Path, name: str) -> None:
    with pytest.raises(AcquisitionError, match="no time-response dataset 58"):
        read(data_dir / UFF / name)


def test_writer_layout_follows_pyuff_pitfalls(tmp_path: Path) -> None:
    rec = make_recording(multi_rate=True)
    rec = rec.with_channels([rec["acc_ring"].with_samples(rec["acc_ring"].samples, fs_hz=51200.0)])
    path = tmp_path / "r.uff"
    path.write_text("stale content that must be deleted first\n")
    write(rec, path)
    uf = pyuff.UFF(str(path))
    assert list(uf.get_set_types()) == [151, 164, 58, 58, 58]
    sets = uf.read_sets()
    assert sets[1]["units_code"] == 1
    for ds, ch in zip(sets[2:], rec.channels.values(), strict=True):
        assert ds["binary"] == 1
        assert ds["abscissa_spacing"] == 1
        assert ds["ord_data_type"] == 4
        assert ds["func_type"] == 1
        assert len(ds["rsp_ent_name"]) <= 10
        assert ds["id1"] == ch.name
    assert sets[4]["ordinate_spec_data_type"] == 19  # rpm axis
    # 1/51200 s is stored with 6 digits ...
    assert 1.0 / sets[2]["abscissa_inc"] != 51200.0
    # ... and read back snapped to the DAQ rate
    assert read(path)["acc_ring"].fs_hz == 51200.0


def test_pyuff_overwrite_of_several_58b_sets_is_still_broken(tmp_path: Path) -> None:
    """Why write() appends one set per call: pin pyuff 2.5.8's overwrite bug."""
    rec = make_recording()
    sets = []
    for i, ch in enumerate(rec.channels.values()):
        sets.append(
            pyuff.prepare_58(
                binary=1,
                func_type=1,
                rsp_node=i + 1,
                rsp_dir=0,
                ref_node=0,
                ref_dir=0,
                ord_data_type=4,
                num_pts=ch.n_samples,
                abscissa_spacing=1,
                abscissa_min=0.0,
                abscissa_inc=1 / ch.fs_hz,
                abscissa_spec_data_type=17,
                ordinate_spec_data_type=12,
                orddenom_spec_data_type=0,
                z_axis_spec_data_type=0,
                z_axis_value=0.0,
                data=ch.samples.copy(),
                x=np.arange(ch.n_samples) / ch.fs_hz,
                id1=ch.name,
            )
        )
    path = tmp_path / "overwrite.uff"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
        import gc

        gc.collect()
    assert list(pyuff.UFF(str(path)).get_set_types()) != [58, 58, 58]
    with pytest.raises((CorruptFileError, AcquisitionError)):
        read(path)


def test_rpm_axis_without_unit_label_is_a_speed_channel(tmp_path: Path) -> None:
    rec = Recording([Channel("carrier_n", np.linspace(0, 600, 50), 100.0, "speed", "rpm")])
    path = tmp_path / "rpm.uff"
    write(rec, path)
    text = path.read_bytes().replace(b"rpm                 ", b"NONE                ")
    text = text.replace(b"speed               ", b"NONE                ")
    path.write_bytes(text)
    ch = read(path)["carrier_n"]
    assert (ch.quantity, ch.unit) == ("speed", "rpm")
    np.testing.assert_array_equal(ch.samples, rec["carrier_n"].samples)


def test_writer_refuses_what_uff_cannot_hold(tmp_path: Path) -> None:
    with pytest.raises(AcquisitionError, match="gaps"):
        write(make_recording(gaps=True), tmp_path / "g.uff")
    short = Recording([Channel("a", [1.0], 10.0)])
    with pytest.raises(AcquisitionError, match="< 2 samples"):
        write(short, tmp_path / "s.uff")
    assert not (tmp_path / "s.uff").exists()


def test_unclosed_final_dataset_is_corrupt(tmp_path: Path) -> None:
    path = tmp_path / "r.uff"
    write(make_recording(), path)
    data = path.read_bytes()
    cut = data.rfind(b"    -1") - 1000  # inside the last binary block
    path.write_bytes(data[:cut])
    with pytest.raises(CorruptFileError, match="not closed") as info:
        read(path)
    assert isinstance(info.value.offset, int)
    assert 0 < info.value.offset < cut


def test_missing_label_in_non_si_file_is_not_assumed_si(tmp_path: Path) -> None:
    rec = Recording([Channel("acc_x", np.linspace(-1, 1, 50), 100.0, "acceleration", "m/s^2")])
    path = tmp_path / "bg.uff"
    write(rec, path)
    data = path.read_bytes().replace(b"m/s^2               ", b"NONE                ")
    si = data.replace(b"         1                  SI", b"         2                  BG")
    assert si != data, "dataset 164 units code located"
    path.write_bytes(data)
    assert read(path)["acc_x"].unit == "m/s^2"  # SI file: the axis type's SI unit
    path.write_bytes(si)
    ch = read(path)["acc_x"]
    assert (ch.unit, ch.quantity) == ("", "other")
