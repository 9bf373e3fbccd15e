"""Shared fixtures of the acquisition tests: tiny generated recordings and real-file lists."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import ReadOptions
from epicycle.acquisition.units import SI_UNIT_OF, unit_info
from epicycle.core import Channel, Recording

FS_HZ = 25600.0
N_SAMPLES = 1000


def tacho_pulses(n: int, fs_hz: float, rate_hz: float = 130.0) -> np.ndarray:
    """A 0/5 V square pulse train (one pulse per 1/rate_hz s)."""
    phase = (np.arange(n) / fs_hz * rate_hz) % 1.0
    return np.where(phase < 0.5, 5.0, 0.0)


def make_recording(*, multi_rate: bool = False, gaps: bool = False, seed: int = 0) -> Recording:
    """Accelerometer (m/s^2), tacho pulses (V) and a speed channel (rpm), all 1-D floats."""
    rng = np.random.default_rng(seed)
    acc = rng.normal(0.0, 3.0, N_SAMPLES)
    acc_gaps: tuple[tuple[int, int], ...] = ()
    if gaps:
        acc[100:140] = np.nan
        acc_gaps = ((100, 140),)
    n_slow, fs_slow = (N_SAMPLES // 10, FS_HZ / 10) if multi_rate else (N_SAMPLES, FS_HZ)
    return Recording(
        [
            Channel("acc_ring", acc, FS_HZ, "acceleration", "m/s^2", gaps=acc_gaps),
            Channel("tacho", tacho_pulses(N_SAMPLES, FS_HZ), FS_HZ, "tacho", "V"),
            Channel("motor speed", 1500.0 + rng.normal(0, 1, n_slow), fs_slow, "speed", "rpm"),
        ],
        source="generated",
    )


@dataclass(frozen=True)
class WritableFormat:
    """What a writable format keeps, for the round-trip checks."""

    suffix: str
    rtol: float
    keeps_quantity: bool = True
    multi_rate: bool = False
    keeps_gaps: bool = True


WRITABLE = (
    WritableFormat(".uff", 0.0, multi_rate=True, keeps_gaps=False),
    WritableFormat(".mat", 0.0, multi_rate=True),
    WritableFormat(".csv", 0.0, keeps_quantity=False),
    WritableFormat(".csv.gz", 0.0, keeps_quantity=False),
    WritableFormat(".wav", 2e-7),
    WritableFormat(".h5", 0.0, multi_rate=True),
    WritableFormat(".parquet", 0.0),
)


def recording_for(fmt: WritableFormat) -> Recording:
    """The richest recording ``fmt`` can hold."""
    return make_recording(multi_rate=fmt.multi_rate, gaps=fmt.keeps_gaps)


@dataclass(frozen=True)
class RealFile:
    """A real file of the shared data folder that is a time history."""

    relpath: str
    n_channels: int
    dbc: str | None = None
    fs_hz: float | None = None

    def options(self, data_dir: Path) -> ReadOptions:
        dbc = str(data_dir / self.dbc) if self.dbc else None
        return ReadOptions(dbc=dbc, fs_hz=self.fs_hz)


_CSS = "formats/mdf4/css_electronics_canedge/"
REAL_FILES = (
    RealFile("formats/uff58/MPSTD#Set001_2024_10_08_10_27_07.uff", 4),
    RealFile("formats/uff58/Sample_UFF58_ascii.uff", 1),
    RealFile("formats/uff58/Sample_UFF58b_bin.uff", 1),
    RealFile("formats/uff58/binary8byte.uff", 1),
    RealFile("formats/uff58/time-history-not-all-columns-filled.uff", 1),
    RealFile("formats/tdms/Digital_Input.tdms", 3),
    RealFile("formats/tdms/big_endian.tdms", 2),
    RealFile("formats/tdms/raw1.tdms", 7),
    RealFile("formats/tdms/raw_timestamps.tdms", 1),
    RealFile("formats/mdf4/asammdf_testdata/ASAP2_Demo_V171.mf4", 33),
    RealFile("formats/mdf4/asammdf_testdata/test_metadata.mf4", 20),
    RealFile(
        _CSS + "data-processing__LOG__FCBF0606__00003482__00000001-60B621D9.MF4",
        2,
        dbc=_CSS + "data-processing__dbc_files__CSS-Electronics-SAE-J1939-DEMO.dbc",
    ),
    RealFile(
        _CSS + "data-processing__LOG__2F6913DB__00000004__00000001.MF4",
        24,
        dbc=_CSS + "other__concatenate-mf4-by-period__dbc_files__gnss.dbc",
    ),
    RealFile(
        _CSS + "other__concatenate-mf4-by-period__LOG__2F6913DB__00001089__00000001-63BEF5CD.MF4",
        24,
        dbc=_CSS + "other__concatenate-mf4-by-period__dbc_files__gnss.dbc",
    ),
    *(
        RealFile(f"gearbox_spectraquest/{c}30hz{load}.csv.gz", 4, fs_hz=10000.0)
        for c in "hb"
        for load in (0, 30, 60, 90)
    ),
)


def check_invariants(rec: Recording) -> None:
    """The adapter contract every returned recording satisfies."""
    assert rec.channels, "a recording has channels"
    assert len(set(rec.channel_names)) == len(rec.channel_names)
    for name, ch in rec.channels.items():
        assert name == ch.name
        assert name
        assert ch.samples.ndim == 1
        assert ch.samples.dtype == np.float64
        assert np.isfinite(ch.fs_hz)
        assert ch.fs_hz > 0
        assert np.all(np.isfinite(ch.samples[ch.valid_mask()]))
        if ch.quantity in SI_UNIT_OF:
            assert ch.unit == SI_UNIT_OF[ch.quantity], (name, ch.quantity, ch.unit)
        info = unit_info(ch.unit)
        if info is not None:  # a known label must already be the SI one
            assert info.factor == 1.0, (name, ch.unit)
            assert info.si_unit == ch.unit, (name, ch.unit)


@pytest.fixture
def recording() -> Recording:
    """Three equal-rate channels (acceleration, tacho, speed)."""
    return make_recording()
