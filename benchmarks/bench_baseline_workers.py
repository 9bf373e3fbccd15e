"""LPM baseline of 80 runs: serial vs the batch engine with 2 workers (target ≥ 1.6×).

Builds the default Monte-Carlo baseline of the study's bench (80 healthy runs, 10 faulty
runs per fault and severity, seed 0) the way ``epicycle baseline`` does, once serially and
once on a process pool of 2 workers (``--workers 2``), and prints both wall times, the
ratio serial / pool and the load average before and after (the ratio means little on a
machine whose cores are busy with other work). The two baselines must be identical: the
limits of every indicator are compared. Each pool worker pays its start-up (imports,
numba's cached kernels) once. Run: ``python -m benchmarks bench_baseline_workers``;
``EPICYCLE_BENCH_RUNS`` sets fewer runs for a quick look.
"""

from __future__ import annotations

import argparse
import os
import time

from epicycle.apps.batch import batch_mapper
from epicycle.config import load_config
from epicycle.resources import config_path

WORKERS = 2
RUNS = int(os.environ.get("EPICYCLE_BENCH_RUNS", "80"))


def _build(workers: int) -> tuple[float, dict[str, object]]:
    from epicycle.rules.montecarlo import MonteCarloSettings, monte_carlo_baseline

    cfg = load_config(config_path("cantabria_b2b.toml"))
    mapper = batch_mapper(argparse.Namespace(workers=workers, scheduler=None))
    t0 = time.perf_counter()
    base = monte_carlo_baseline(cfg, MonteCarloSettings(runs=RUNS, seed=0), mapper=mapper)
    elapsed = time.perf_counter() - t0
    return elapsed, base.summary()


def main() -> None:
    """Print the serial and pool times and their ratio."""
    load0 = os.getloadavg()
    serial_s, serial = _build(1)
    pool_s, pooled = _build(WORKERS)
    load1 = os.getloadavg()
    if serial != pooled:
        raise RuntimeError("the pooled baseline differs from the serial one")
    print(f"baseline of {RUNS} runs (+ faulty runs), identical limits serial and pooled")
    print(f"  serial          {serial_s:8.1f} s")
    print(f"  {WORKERS} workers       {pool_s:8.1f} s")
    print(f"  ratio serial / pool = {serial_s / pool_s:.2f} (target >= 1.6 on 2 idle cores)")
    print(f"  load average before {load0[0]:.1f}, after {load1[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
