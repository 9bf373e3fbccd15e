"""Diagnosis throughput of the #17 planetary chain against the chain it replaced, same run.

Issue #17 asks that the anti-aliased chain (carrier tracking low-passed at the kept orders,
line-pickup removal, the resonance-band envelope evidence) keeps batch diagnosis within 20 % of
the throughput before it. The reference is measured in the same process: the same job function
as ``epicycle diagnose`` on the same fleet of 10 s bench recordings (UFF58b) with those three
steps switched off (``PLANETARY_ANTI_ALIAS`` and ``REMOVE_DISCRETE_LINES`` false, no band
envelope), rounds alternated so that machine load hits both alike; the median CPU time of a
round is compared. Run: ``python -m benchmarks bench_diagnose_chain``.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from benchmarks.bench_diagnose import DURATION_S, fleet
from epicycle.apps.diagnose_cmd import Job, diagnose_job
from epicycle.pipeline import indicator_table
from epicycle.resources import config_path

N_RECORDINGS = 8
ROUNDS = 3
#: The acceptance ratio: new chain rate / former chain rate.
TARGET = 0.8


def _no_band(*_: Any, **__: Any) -> tuple[None, None]:
    return None, None


@contextmanager
def former_chain() -> Iterator[None]:
    """The planetary chain before #17: folding resampler, no line removal, no band envelope."""
    saved = (
        indicator_table.PLANETARY_ANTI_ALIAS,
        indicator_table.REMOVE_DISCRETE_LINES,
        indicator_table.track_band,
    )
    indicator_table.PLANETARY_ANTI_ALIAS = False
    indicator_table.REMOVE_DISCRETE_LINES = False
    indicator_table.track_band = _no_band
    try:
        yield
    finally:
        (
            indicator_table.PLANETARY_ANTI_ALIAS,
            indicator_table.REMOVE_DISCRETE_LINES,
            indicator_table.track_band,
        ) = saved


def _cpu_s(jobs: list[Job]) -> float:
    t0 = time.process_time()
    for job in jobs:
        diagnose_job(job)
    return time.process_time() - t0


def main() -> None:
    """Print the CPU time of a fleet round with each chain and their throughput ratio."""
    with tempfile.TemporaryDirectory() as tmp:
        paths, base = fleet(Path(tmp), N_RECORDINGS)
        cfg = str(config_path("cantabria_b2b.toml"))
        jobs = [Job(str(p), cfg, str(base), None, None) for p in paths]
        _cpu_s(jobs[:2])  # caches and JIT of both chains
        with former_chain():
            _cpu_s(jobs[:2])
        new, old = [], []
        for _ in range(ROUNDS):
            new.append(_cpu_s(jobs))
            with former_chain():
                old.append(_cpu_s(jobs))
    n, o = statistics.median(new), statistics.median(old)
    print(f"#17 chain:    {n:6.2f} s CPU for {N_RECORDINGS} recordings of {DURATION_S:.0f} s")
    print(f"former chain: {o:6.2f} s CPU")
    print(f"throughput ratio (new / former): {o / n:.3f} (target >= {TARGET})")


if __name__ == "__main__":
    main()
