"""Testlab MATLAB exports: v5 (scipy) read/write and v7.3 (HDF5, MATLAB conventions) read."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

from epicycle.acquisition import detect_format, read, write
from epicycle.acquisition.units import STANDARD_GRAVITY_M_PER_S2
from epicycle.errors import AcquisitionError, CorruptFileError

from .conftest import make_recording

FS_HZ = 2048.0


def _testlab_signal(values: np.ndarray, names: list[str], unit: str) -> dict[str, object]:
    return {
        "x_values": {
            "start_value": 0.25,
            "increment": 1.0 / FS_HZ,
            "number_of_values": float(values.shape[0]),
            "quantity": {"label": "s"},
        },
        "y_values": {"values": values, "quantity": {"label": unit}},
        "function_record": {"name": np.array(names, dtype=object)},
    }


def test_testlab_v5_export(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    acc = rng.normal(size=(300, 2))
    tacho = np.tile([0.0, 5.0], 150)[:, None]
    path = tmp_path / "export.mat"
    savemat(
        path,
        {
            "Signal_0": _testlab_signal(acc, ["3:Point1", "3:Point2"], "g"),
            "Signal_1": _testlab_signal(tacho, ["Tacho1"], "V"),
            "Other": np.zeros(3),
        },
    )
    assert detect_format(path).name == "mat-v5"
    rec = read(path)
    assert rec.channel_names == ["3:Point1", "3:Point2", "Tacho1"]
    ch = rec["3:Point2"]
    assert (ch.fs_hz, ch.t0_s, ch.unit, ch.quantity) == (FS_HZ, 0.25, "m/s^2", "acceleration")
    np.testing.assert_allclose(ch.samples, acc[:, 1] * STANDARD_GRAVITY_M_PER_S2, rtol=1e-15)
    np.testing.assert_array_equal(rec["Tacho1"].samples, tacho[:, 0])


def test_values_stored_channel_major_are_transposed(tmp_path: Path) -> None:
    values = np.arange(20.0).reshape(2, 10)  # C x N
    path = tmp_path / "t.mat"
    savemat(path, {"Signal": _testlab_signal(values.T, ["a", "b"], "m/s^2") | {
        "y_values": {"values": values, "quantity": {"label": "m/s^2"}}}})  # fmt: skip
    rec = read(path)
    np.testing.assert_array_equal(rec["b"].samples, values[1])


def test_v5_round_trip_groups_by_rate(tmp_path: Path) -> None:
    rec = make_recording(multi_rate=True, gaps=True)
    path = tmp_path / "r.mat"
    write(rec, path)
    from scipy.io import whosmat

    assert sorted(v[0] for v in whosmat(path)) == ["Signal_0", "Signal_1", "Signal_2"]
    back = read(path)
    assert back.channel_names == rec.channel_names
    assert back["motor speed"].fs_hz == rec["motor speed"].fs_hz
    assert back["acc_ring"].gaps == rec["acc_ring"].gaps


def test_missing_signal_and_bad_counts(tmp_path: Path) -> None:
    path = tmp_path / "none.mat"
    savemat(path, {"data": np.zeros(4)})
    with pytest.raises(AcquisitionError, match="no Testlab 'Signal'"):
        read(path)
    bad = _testlab_signal(np.zeros((10, 1)), ["a"], "V")
    bad["x_values"]["number_of_values"] = 11.0  # type: ignore[index]
    path = tmp_path / "bad.mat"
    savemat(path, {"Signal": bad})
    with pytest.raises(CorruptFileError, match="number_of_values says 11"):
        read(path)
    missing = _testlab_signal(np.zeros((10, 1)), ["a"], "V")
    del missing["x_values"]["increment"]  # type: ignore[attr-defined]
    savemat(path, {"Signal": missing})
    with pytest.raises(AcquisitionError, match="increment"):
        read(path)


# --- v7.3: HDF5 written with MATLAB's conventions (what MATLAB's save -v7.3 produces) -------
def _h5_char(group: object, name: str, text: str) -> None:
    data = np.array([[ord(c)] for c in text], dtype=np.uint16)  # MATLAB char: 1 x n, transposed
    ds = group.create_dataset(name, data=data)  # type: ignore[attr-defined]
    ds.attrs["MATLAB_class"] = np.bytes_("char")


def _h5_double(group: object, name: str, value: np.ndarray | float) -> None:
    ds = group.create_dataset(name, data=np.atleast_2d(np.asarray(value, dtype=float)).T)  # type: ignore[attr-defined]
    ds.attrs["MATLAB_class"] = np.bytes_("double")


def _h5_struct(parent: object, name: str) -> object:
    g = parent.create_group(name)  # type: ignore[attr-defined]
    g.attrs["MATLAB_class"] = np.bytes_("struct")
    return g


def _write_v73(path: Path, values: np.ndarray, names: list[str], unit: str) -> None:
    import h5py

    with h5py.File(path, "w", userblock_size=512) as f:
        refs = f.create_group("#refs#")
        sig = _h5_struct(f, "Signal")
        x = _h5_struct(sig, "x_values")
        _h5_double(x, "start_value", 0.0)
        _h5_double(x, "increment", 1.0 / FS_HZ)
        _h5_double(x, "number_of_values", float(values.shape[0]))
        _h5_char(_h5_struct(x, "quantity"), "label", "s")
        y = _h5_struct(sig, "y_values")
        _h5_double(y, "values", values)  # stored C x N, as MATLAB does for an N x C matrix
        _h5_char(_h5_struct(y, "quantity"), "label", unit)
        rec = _h5_struct(sig, "function_record")
        cell_refs = []
        for k, text in enumerate(names):
            _h5_char(refs, f"n{k}", text)
            cell_refs.append(refs[f"n{k}"].ref)
        ds = rec.create_dataset(  # type: ignore[attr-defined]
            "name", data=np.array([cell_refs], dtype=h5py.ref_dtype).T
        )
        ds.attrs["MATLAB_class"] = np.bytes_("cell")
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: test HDF5 schema 1.00 ."
    with path.open("r+b") as fh:
        fh.write(header.ljust(116) + b"\x00" * 8 + b"\x00\x02IM")


def test_testlab_v73_export(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    values = rng.normal(size=(256, 3))
    path = tmp_path / "export73.mat"
    _write_v73(path, values, ["3:Point1", "Tacho", "Mic 2"], "mV")
    assert detect_format(path).name == "mat-v7.3"
    rec = read(path)
    assert rec.channel_names == ["3:Point1", "Tacho", "Mic 2"]
    assert rec.metadata["format"] == "mat-v7.3"
    for k, name in enumerate(rec.channel_names):
        ch = rec[name]
        assert (ch.fs_hz, ch.unit, ch.n_samples) == (FS_HZ, "V", 256)
        np.testing.assert_allclose(ch.samples, values[:, k] * 1e-3, rtol=1e-15)
    # the same file under .h5 is dispatched by the HDF5 reader to the MATLAB one
    h5 = tmp_path / "export73.h5"
    h5.write_bytes(path.read_bytes())
    assert read(h5).channel_names == rec.channel_names


def test_foreign_hdf5_is_refused(tmp_path: Path) -> None:
    import h5py

    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("x", data=np.zeros(3))
    with pytest.raises(AcquisitionError, match="neither the epicycle layout"):
        read(path)
