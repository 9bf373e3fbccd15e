"""Baselines and evaluations on the batch engine give exactly the serial result.

The Monte-Carlo cases run through :func:`epicycle.apps.batch.batch_mapper` on a process
pool and on a local Dask cluster; with the stand-in simulator of the Monte-Carlo tests the
indicator tables, the baseline limits and the evaluation report must equal the serial ones
bit for bit (cases carry their own seeds). The CLI run with the real LPM is slow.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from epicycle.apps.batch import batch_mapper
from epicycle.config import GearboxConfig
from epicycle.errors import ConfigError, EpicycleError
from epicycle.rules.evaluate import evaluate
from epicycle.rules.montecarlo import Case, monte_carlo_baseline, plan_cases, run_cases
from tests.rules.test_montecarlo import SETTINGS, fake_extract, fake_simulate
from tests.rules.test_montecarlo import cfg as cfg  # the stand-in config fixture

ROOT = Path(__file__).resolve().parents[2]


def _mapper(workers: int, scheduler: str | None = None):  # type: ignore[no-untyped-def]
    return batch_mapper(argparse.Namespace(workers=workers, scheduler=scheduler))


def _table(cfg: GearboxConfig, cases: list[Case], mapper) -> pd.DataFrame:  # type: ignore[no-untyped-def]
    return run_cases(
        cfg,
        cases,
        duration_s=8.0,
        fs_hz=SETTINGS.fs_hz,
        simulate=fake_simulate,
        extract=fake_extract,
        mapper=mapper,
    )


def test_serial_mapper_is_none_and_bad_workers_are_refused() -> None:
    assert _mapper(1) is None
    with pytest.raises(ConfigError, match="--workers"):
        _mapper(0)


def test_pool_gives_the_serial_table(cfg: GearboxConfig) -> None:
    cases = plan_cases(cfg, 6, seed=5, faults=("none", "sun-crack"))
    serial = _table(cfg, cases, None)
    pooled = _table(cfg, cases, _mapper(2))
    pd.testing.assert_frame_equal(serial, pooled, check_exact=True)
    assert list(pooled["case"].unique()) == [c.index for c in cases]


def test_pool_gives_the_serial_baseline_and_evaluation(cfg: GearboxConfig) -> None:
    kw = {"simulate": fake_simulate, "extract": fake_extract}
    serial = monte_carlo_baseline(cfg, SETTINGS, **kw)
    pooled = monte_carlo_baseline(cfg, SETTINGS, mapper=_mapper(2), **kw)
    assert serial.summary() == pooled.summary()
    assert serial.classifier == pooled.classifier
    rep_serial = evaluate(cfg, serial, cases=6, seed=77, settings=SETTINGS, **kw)
    rep_pooled = evaluate(cfg, serial, cases=6, seed=77, settings=SETTINGS, mapper=_mapper(2), **kw)
    assert rep_serial.to_json_dict() == rep_pooled.to_json_dict()


def _boom(case: Case) -> None:
    raise EpicycleError(f"case {case.index} cannot be simulated")


def test_a_failing_case_stops_the_pooled_run_with_its_error(cfg: GearboxConfig) -> None:
    cases = plan_cases(cfg, 2, seed=1)
    mapper = _mapper(2)
    assert mapper is not None
    with pytest.raises(EpicycleError, match="item 0: case 0 cannot be simulated"):
        mapper(_boom, cases)


@pytest.mark.slow
def test_local_dask_cluster_gives_the_serial_table(cfg: GearboxConfig) -> None:
    pytest.importorskip("dask.distributed")
    cases = plan_cases(cfg, 4, seed=9, faults=("none", "planet-spall"))
    serial = _table(cfg, cases, None)
    pd.testing.assert_frame_equal(serial, _table(cfg, cases, _mapper(2, "local")), check_exact=True)


@pytest.mark.slow
def test_cli_baseline_with_workers_equals_serial(tmp_path: Path) -> None:
    config = ROOT / "configs" / "cantabria_b2b.toml"
    docs = []
    for workers in ("1", "2"):
        out = tmp_path / f"b{workers}.json"
        cmd = [sys.executable, "-m", "epicycle.apps.cli", "-q", "baseline", "--config"]
        cmd += [str(config), "--out", str(out), "--runs", "4", "--faulty-runs", "1"]
        cmd += ["--workers", workers]
        subprocess.run(cmd, check=True, timeout=1800, env={"PYTHONPATH": str(ROOT)} | _env())
        doc = json.loads(out.read_text())
        doc["provenance"].pop("created_utc")
        docs.append(doc)
    assert docs[0] == docs[1]


def _env() -> dict[str, str]:
    import os

    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def _worker_pid(_: int) -> int:
    import os

    return os.getpid()


def test_a_pool_mapper_keeps_its_workers_across_calls() -> None:
    """A baseline maps healthy then faulty cases: the second call runs on the same worker
    processes (what they built for the first cases is kept), none of them this process."""
    import os

    mapper = _mapper(2)
    first = set(mapper(_worker_pid, list(range(8))))
    second = set(mapper(_worker_pid, list(range(8))))
    assert os.getpid() not in first
    assert 1 <= len(first) <= 2
    assert second <= first
