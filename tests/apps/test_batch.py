"""Batch engine: input expansion, and serial = process pool = Dask results, failures kept."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from epicycle.apps.batch import expand_inputs, run_batch


def _files(tmp_path: Path) -> list[str]:
    paths = []
    for i, size in enumerate([3, 1, 4, 1, 5]):
        p = tmp_path / "runs" / f"r{i}.uff"
        p.parent.mkdir(exist_ok=True)
        p.write_bytes(b"x" * size)
        paths.append(str(p))
    (tmp_path / "runs" / "notes.txt").write_text("not a recording")
    return paths


def test_expand_inputs_dir_glob_file_and_missing(tmp_path: Path) -> None:
    paths = _files(tmp_path)
    items = expand_inputs(
        [
            str(tmp_path / "runs"),
            str(tmp_path / "runs" / "r1.uff"),
            str(tmp_path / "runs" / "r*.uff"),
            str(tmp_path / "nope.uff"),
            str(tmp_path / "zz*.mat"),
        ],
        suffixes=[".uff"],
    )
    good = [i.path for i in items if i.error is None]
    bad = [i for i in items if i.error is not None]
    assert good == sorted(paths)  # de-duplicated, .txt excluded
    assert len(bad) == 2
    assert "no such file" in bad[0].error  # type: ignore[operator]
    assert "no file matches" in bad[1].error  # type: ignore[operator]


def test_serial_pool_agree_and_failures_are_kept(tmp_path: Path) -> None:
    paths = [*_files(tmp_path), str(tmp_path / "missing.uff")]
    serial = run_batch(os.path.getsize, paths)
    pool = run_batch(os.path.getsize, paths, workers=2)
    assert serial == pool
    assert [r for r, _ in serial[:5]] == [3, 1, 4, 1, 5]
    result, error = serial[5]
    assert result is None
    assert error is not None
    assert "FileNotFoundError" in error


@pytest.mark.slow
def test_dask_local_cluster_agrees_with_serial(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    paths = [*_files(tmp_path), str(tmp_path / "missing.uff")]
    serial = run_batch(os.path.getsize, paths)
    dask = run_batch(os.path.getsize, paths, workers=2, scheduler="local")
    assert dask == serial


def test_workers_must_be_positive() -> None:
    with pytest.raises(ValueError, match="workers"):
        run_batch(len, ["a"], workers=0)
