"""The one adapter contract: every format we write and every real time-history file.

Invariants of the returned Recording (1-D float samples, positive rates, SI units, unique
names), write → read round trips within each format's precision, and — once the replay
stream exists — ``read(path)`` equals the concatenation of the ``replay://`` blocks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import open_stream, read, write
from epicycle.config import GearboxConfig
from epicycle.core import Recording, concatenate

from .conftest import REAL_FILES, WRITABLE, RealFile, WritableFormat, check_invariants
from .conftest import recording_for as _recording_for


def _written(fmt: WritableFormat, tmp_path: Path) -> tuple[Recording, Path]:
    original = _recording_for(fmt)
    path = tmp_path / f"rec{fmt.suffix}"
    write(original, path)
    return original, path


@pytest.mark.parametrize("fmt", WRITABLE, ids=lambda f: f.suffix)
def test_written_file_meets_contract(fmt: WritableFormat, tmp_path: Path) -> None:
    _, path = _written(fmt, tmp_path)
    rec = read(path)
    check_invariants(rec)
    assert rec.source == str(path)
    assert rec.history[-1].startswith("read ")


@pytest.mark.parametrize("real", REAL_FILES, ids=lambda r: Path(r.relpath).name[:40])
def test_real_file_meets_contract(real: RealFile, data_dir: Path) -> None:
    rec = read(data_dir / real.relpath, options=real.options(data_dir))
    check_invariants(rec)
    assert len(rec.channels) == real.n_channels


@pytest.mark.parametrize("fmt", WRITABLE, ids=lambda f: f.suffix)
def test_round_trip(fmt: WritableFormat, tmp_path: Path) -> None:
    original, path = _written(fmt, tmp_path)
    back = read(path)
    assert back.channel_names == original.channel_names
    for name, ch in original.channels.items():
        got = back[name]
        assert got.fs_hz == pytest.approx(ch.fs_hz, rel=1e-12)
        assert got.t0_s == pytest.approx(ch.t0_s, abs=1e-12)
        assert got.unit == ch.unit
        assert got.n_samples == ch.n_samples
        assert got.gaps == ch.gaps
        if fmt.keeps_quantity:
            assert got.quantity == ch.quantity
        mask = ch.valid_mask()
        scale = float(np.max(np.abs(ch.samples[mask])))
        np.testing.assert_allclose(got.samples[mask], ch.samples[mask], atol=fmt.rtol * scale)


@pytest.mark.parametrize("fmt", WRITABLE, ids=lambda f: f.suffix)
def test_read_equals_replayed_blocks(fmt: WritableFormat, tmp_path: Path) -> None:
    _, path = _written(fmt, tmp_path)
    whole = read(path)
    with open_stream(f"replay://{path}?rate=0&block=97") as source:
        blocks = list(source)
    assert len(blocks) > 5  # 1000 samples in blocks of 97
    joined = concatenate(blocks)
    assert joined.channel_names == whole.channel_names
    for name, ch in whole.channels.items():
        np.testing.assert_array_equal(joined[name].samples, ch.samples)
        assert joined[name].fs_hz == ch.fs_hz


@pytest.fixture(scope="module")
def simulated(bench_config: GearboxConfig) -> Recording:
    """A short LPM simulation of the study's bench."""
    from epicycle.models import simulate

    rec: Recording = simulate(bench_config, duration_s=0.1, fs_hz=20480.0, seed=3)
    return rec


@pytest.mark.parametrize("fmt", WRITABLE, ids=lambda f: f.suffix)
def test_simulated_bench_recording_through_every_format(
    fmt: WritableFormat, simulated: Recording, bench_config: GearboxConfig, tmp_path: Path
) -> None:
    path = tmp_path / f"sim{fmt.suffix}"
    write(simulated, path)
    back = read(path, config=bench_config)
    check_invariants(back)
    assert back["tacho"].quantity == "tacho"
    assert back["acc_ring"].quantity == "acceleration"
    sensor = back["acc_ring"].sensor
    assert sensor is not None
    assert sensor.angle_deg == 90.0
    for name, ch in simulated.channels.items():
        scale = float(np.max(np.abs(ch.samples))) or 1.0
        np.testing.assert_allclose(back[name].samples, ch.samples, atol=fmt.rtol * scale)
        assert back[name].fs_hz == ch.fs_hz
