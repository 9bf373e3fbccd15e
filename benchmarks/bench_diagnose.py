"""Batch diagnosis throughput: recordings per minute on one core and with N workers.

A fleet of simulated 10 s recordings of the study's bench (UFF58b files) is diagnosed with the
same job function as ``epicycle diagnose``, serially (one core) and on a process pool of
N = 2 workers; the scaling ratio (pool rate / serial rate) is printed, with the ideal N.
Each worker pays its own start-up (imports, JIT) once; the fleet is large enough that this
is amortised. Run: ``python -m benchmarks bench_diagnose``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from epicycle.apps.batch import run_batch
from epicycle.apps.diagnose_cmd import WORKER_PRELOAD, Job, diagnose_job
from epicycle.config import load_config
from epicycle.resources import config_path

N_RECORDINGS = 24
DURATION_S = 10.0
WORKERS = 2


def fleet(folder: Path, n: int = N_RECORDINGS) -> tuple[list[Path], Path]:
    """``n`` 10 s bench recordings (UFF58b) of four classes and an 8-run LPM baseline."""
    from epicycle.acquisition import write
    from epicycle.models import simulate
    from epicycle.rules.montecarlo import MonteCarloSettings, monte_carlo_baseline

    cfg = load_config(config_path("cantabria_b2b.toml"))
    paths = []
    for i in range(n):
        fault = ("none", "planet-spall", "sun-crack", "ring-spall")[i % 4]
        rec = simulate(
            cfg,
            fault=fault,
            speed_rpm=900.0 + 60 * i,
            duration_s=DURATION_S,
            fs_hz=20480.0,
            seed=i,
            noise_snr_db=30.0,
        )
        paths.append(folder / f"run{i}.uff")
        write(rec, paths[-1])
    base = folder / "base.json"
    monte_carlo_baseline(cfg, MonteCarloSettings(runs=8, faulty_runs=1)).save(base)
    return paths, base


def _rate(jobs: list[Job], workers: int) -> float:
    t0 = time.perf_counter()
    results = run_batch(diagnose_job, jobs, workers=workers, preload=WORKER_PRELOAD)
    elapsed = time.perf_counter() - t0
    failed = [e for _, e in results if e]
    if failed:
        raise RuntimeError(f"diagnosis failed: {failed[0]}")
    return 60.0 * len(jobs) / elapsed


def main() -> None:
    """Print recordings per minute serially and on the pool, and the scaling ratio."""
    with tempfile.TemporaryDirectory() as tmp:
        paths, base = fleet(Path(tmp))
        cfg = str(config_path("cantabria_b2b.toml"))
        jobs = [Job(str(p), cfg, str(base), None, None) for p in paths]
        _rate(jobs[:1], 1)  # warm caches and JIT in this process
        serial = _rate(jobs, 1)
        pool = _rate(jobs, WORKERS)
        start = 60.0 / _rate(jobs[:WORKERS], WORKERS) * WORKERS - 60.0 / serial
    audio = DURATION_S * serial / 60.0
    print(f"serial (1 core): {serial:7.1f} recordings/min ({audio:.0f}× real time)")
    print(f"pool ({WORKERS} workers): {pool:7.1f} recordings/min")
    print(
        f"scaling ratio: {pool / serial:.2f} (ideal {WORKERS}; "
        f"worker start-up ≈ {start:.1f} s each, amortised over the batch)"
    )


if __name__ == "__main__":
    main()
