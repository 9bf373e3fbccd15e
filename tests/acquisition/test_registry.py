"""Registry: suffix and magic-byte dispatch, lazy adapters, missing extras, config, streams."""

from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import (
    ReadOptions,
    detect_format,
    formats,
    open_stream,
    read,
    registry,
    write,
)
from epicycle.acquisition.base import FileFormat
from epicycle.acquisition.units import STANDARD_GRAVITY_M_PER_S2
from epicycle.config import config_from_dict
from epicycle.core import Channel, Recording
from epicycle.errors import (
    AcquisitionError,
    ConfigError,
    CorruptFileError,
    MissingDependencyError,
    UnknownFormatError,
)

from .conftest import make_recording


def _config(**sections: object) -> object:
    base: dict[str, object] = {
        "gearbox": {
            "sun_teeth": 16, "planet_teeth": 24, "ring_teeth": 65, "planets": 3,
            "fixed": "ring", "input": "sun",
        },
        "tacho": {"channel": "tacho", "shaft": "carrier", "pulses_per_rev": 130},
        "sensors": [{"channel": "acc_ring", "angle_deg": 90.0}],
    }  # fmt: skip
    base.update(sections)
    return config_from_dict(base)


def test_suffixes_longest_first_and_case_insensitive(tmp_path: Path) -> None:
    assert detect_format(tmp_path / "a.csv.gz").name == "csv"
    assert detect_format(tmp_path / "A.CSV").name == "csv"
    assert detect_format(tmp_path / "x.MF4").name == "mdf4"
    assert detect_format(tmp_path / "log.asc.gz").name == "can-log"
    assert detect_format(tmp_path / "r.UNV").name == "uff58"


def test_unknown_suffix_lists_known_ones(tmp_path: Path) -> None:
    path = tmp_path / "x.xyz"
    path.write_bytes(b"hello")
    with pytest.raises(UnknownFormatError, match=r"\.uff") as info:
        read(path)
    assert isinstance(info.value, ValueError)
    with pytest.raises(UnknownFormatError, match="written"):
        write(make_recording(), tmp_path / "x.tdms")


def test_missing_file_is_an_acquisition_error(tmp_path: Path) -> None:
    with pytest.raises(AcquisitionError, match="no such file"):
        read(tmp_path / "absent.uff")


def test_colleague_formats_are_registered_as_specified() -> None:
    table = {f.name: f for f in formats()}
    assert table["can-log"] == FileFormat(
        "can-log",
        (".blf", ".asc", ".asc.gz", ".trc", ".log"),
        "epicycle.acquisition.can_log",
        extra="can",
        requires=("can", "cantools"),
        writable=True,
    )
    assert table["mcap"] == FileFormat(
        "mcap",
        (".mcap",),
        "epicycle.acquisition.mcap_io",
        requires=("mcap", "google.protobuf"),
        writable=True,
    )
    names = [f.name for f in formats()]
    assert names.index("mat-v7.3") < names.index("mat-v5"), "fixed sniffing order"


def test_mat_is_resolved_by_magic_bytes(tmp_path: Path) -> None:
    v5 = tmp_path / "v5.mat"
    write(make_recording(), v5)
    assert detect_format(v5).name == "mat-v5"
    h5 = tmp_path / "v73.mat"
    import h5py

    with h5py.File(h5, "w", userblock_size=512) as f:
        f.create_group("Signal")
    assert detect_format(h5).name == "mat-v7.3"
    junk = tmp_path / "junk.mat"
    junk.write_bytes(b"\x00" * 300)
    with pytest.raises(CorruptFileError, match=r"mat-v7\.3, mat-v5") as info:
        read(junk)
    assert info.value.offset == 0
    assert info.value.path == str(junk)


def test_missing_dependency_names_the_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = FileFormat(
        "fake",
        (".fake",),
        "epicycle.acquisition.csv_io",
        extra="fancy",
        requires=("no_such_pkg_x",),
    )
    monkeypatch.setattr(registry, "FORMATS", (fake, *registry.FORMATS))
    path = tmp_path / "a.fake"
    path.write_text("time_s,a\n0,1\n1,2\n")
    with pytest.raises(MissingDependencyError, match=r"epicycle\[fancy\]") as info:
        read(path)
    assert isinstance(info.value, ImportError)
    assert info.value.package == "no_such_pkg_x"
    assert info.value.extra == "fancy"


def test_absent_adapter_module_is_unknown_format(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = FileFormat("ghost", (".ghost",), "epicycle.acquisition.no_such_adapter")
    monkeypatch.setattr(registry, "FORMATS", (fake,))
    path = tmp_path / "a.ghost"
    path.write_bytes(b"x")
    with pytest.raises(UnknownFormatError, match="no_such_adapter"):
        read(path)


def test_library_exceptions_are_wrapped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mod = types.ModuleType("epicycle_fake_adapter")

    def bad_read(path: Path, options: ReadOptions) -> Recording:
        raise KeyError("boom")

    mod.read = bad_read  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "epicycle_fake_adapter", mod)
    monkeypatch.setattr(
        registry, "FORMATS", (FileFormat("bad", (".bad",), "epicycle_fake_adapter"),)
    )
    path = tmp_path / "a.bad"
    path.write_bytes(b"x")
    with pytest.raises(CorruptFileError, match="KeyError") as info:
        read(path)
    assert isinstance(info.value.__cause__, KeyError)


def test_open_stream_dispatches_schemes(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[str, object]] = []
    mod = types.ModuleType("epicycle_fake_streams")
    for fn in ("open_can", "open_replay", "open_mcap"):
        setattr(mod, fn, lambda uri, config, fn=fn: calls.append((fn, uri)) or fn)
    monkeypatch.setitem(sys.modules, "epicycle_fake_streams", mod)
    schemes = tuple(
        registry.StreamScheme(s.scheme, "epicycle_fake_streams", s.function)
        for s in registry.STREAMS
    )
    monkeypatch.setattr(registry, "STREAMS", schemes)
    assert open_stream("can://virtual/0?dbc=x.dbc") == "open_can"
    assert open_stream("REPLAY://f.uff?rate=1.0&block=7") == "open_replay"
    assert open_stream("mcap://f.mcap?follow=1") == "open_mcap"
    assert [c[1] for c in calls] == ["can://virtual/0?dbc=x.dbc", "REPLAY://f.uff?rate=1.0&block=7",
                                     "mcap://f.mcap?follow=1"]  # fmt: skip
    with pytest.raises(UnknownFormatError, match="known"):
        open_stream("http://example.org/x")


def test_stream_table_names_the_colleague_functions() -> None:
    table = {s.scheme: (s.module, s.function) for s in registry.STREAMS}
    assert table == {
        "can": ("epicycle.acquisition.streams", "open_can"),
        "replay": ("epicycle.acquisition.streams", "open_replay"),
        "mcap": ("epicycle.acquisition.streams", "open_mcap"),
    }


def test_options_select_channels_and_time(tmp_path: Path) -> None:
    path = tmp_path / "r.h5"
    write(make_recording(), path)
    rec = read(path, options=ReadOptions(channels=("tacho",), start_s=0.01, end_s=0.02))
    assert rec.channel_names == ["tacho"]
    assert rec["tacho"].n_samples == 256
    assert rec["tacho"].t0_s == pytest.approx(0.01)
    with pytest.raises(ConfigError, match=r"no channel 'nope'.*acc_ring"):
        read(path, options=ReadOptions(channels=("nope",)))


def test_config_tags_tacho_and_sensor(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    write(make_recording(), path)
    rec = read(path, config=_config())
    assert rec["tacho"].quantity == "tacho"
    assert rec["tacho"].unit == "V"
    sensor = rec["acc_ring"].sensor
    assert sensor is not None
    assert sensor.angle_deg == 90.0
    assert sensor.location == "ring"
    assert rec["motor speed"].quantity == "speed"


def test_missing_configured_channel_lists_file_channels(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    write(make_recording(), path)
    cfg = _config(sensors=[{"channel": "acc_housing"}])
    with pytest.raises(
        ConfigError, match=r"acc_housing.*\['acc_ring', 'tacho', 'motor speed'\]"
    ) as info:
        read(path, config=cfg)
    assert info.value.key == "sensors.0.channel"
    cfg = _config(tacho={"channel": "keyphasor", "shaft": "carrier", "pulses_per_rev": 1})
    with pytest.raises(ConfigError, match="keyphasor") as info:
        read(path, config=cfg)
    assert info.value.key == "tacho.channel"


def _volts_file(tmp_path: Path) -> Path:
    volts = np.array([0.0, 0.1, -0.25, 1.0])
    rec = Recording([Channel("acc_ring", volts, 100.0, "voltage", "V"),
                     Channel("tacho", volts, 100.0, "voltage", "V")])  # fmt: skip
    path = tmp_path / "v.csv"
    write(rec, path)
    return path


def test_sensitivity_converts_volts_to_acceleration(tmp_path: Path) -> None:
    path = _volts_file(tmp_path)
    cfg = _config(sensors=[{"channel": "acc_ring", "sensitivity_mv_per_g": 100.0}])
    ch = read(path, config=cfg)["acc_ring"]
    # 100 mV/g: 1 V is 10 g
    expected = np.array([0.0, 0.1, -0.25, 1.0]) * 10.0 * STANDARD_GRAVITY_M_PER_S2
    np.testing.assert_allclose(ch.samples, expected, rtol=1e-15)
    assert (ch.quantity, ch.unit) == ("acceleration", "m/s^2")
    assert ch.sensor is not None
    assert ch.sensor.sensitivity_v_per_unit == pytest.approx(0.1 / STANDARD_GRAVITY_M_PER_S2)
    with pytest.raises(ConfigError, match="volts") as info:
        read(path, config=_config())
    assert info.value.key == "sensors.0.sensitivity_mv_per_g"


def test_sensor_with_wrong_quantity_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    write(make_recording(), path)
    with pytest.raises(ConfigError, match="speed"):
        read(path, config=_config(sensors=[{"channel": "motor speed"}]))


def test_config_fs_hz_and_option_precedence(tmp_path: Path) -> None:
    path = tmp_path / "plain.csv"
    path.write_text("acc_ring,tacho\n1,0\n2,5\n3,0\n")
    with pytest.raises(AcquisitionError, match="fs_hz"):
        read(path)
    cfg = config_from_dict({"sensors": [{"channel": "acc_ring"}], "recording": {"fs_hz": 500.0}})
    assert read(path, config=cfg)["acc_ring"].fs_hz == 500.0
    rec = read(path, config=cfg, options=ReadOptions(fs_hz=250.0))
    assert rec["acc_ring"].fs_hz == 250.0
    assert rec["acc_ring"].quantity == "acceleration"  # unitless configured sensor


def test_gearbox_csv_gz_needs_fs(data_dir: Path) -> None:
    path = data_dir / "gearbox_spectraquest" / "b30hz0.csv.gz"
    with pytest.raises(AcquisitionError, match="fs_hz"):
        read(path)
    rec = read(path, options=ReadOptions(fs_hz=10_000.0))
    assert rec.channel_names == ["a1", "a2", "a3", "a4"]
    assert rec["a1"].n_samples == 88320  # 88321 lines minus the header
    np.testing.assert_allclose(
        [rec[c].samples[0] for c in rec.channel_names], [2.35039, 1.45487, -1.66708, -2.05561]
    )


def test_importing_acquisition_loads_no_format_library() -> None:
    import subprocess

    code = (
        "import sys, epicycle.acquisition; "
        "print([m for m in ('pyuff', 'h5py', 'asammdf', 'nptdms', 'pyarrow', 'pandas', "
        "'scipy.io', 'can', 'mcap') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
