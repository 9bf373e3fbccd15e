"""Run one function over many inputs: serially, on a process pool, or on a Dask cluster.

The three engines return results in input order and, for a deterministic function, identical
results: the batch never depends on where an item ran. A failing item never stops the batch:
the function itself must catch the errors it can explain and return them as data; anything
else is caught here and reported as an internal error of that item.
"""

from __future__ import annotations

import argparse
import glob
import logging
import os
import sys
import weakref
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

from epicycle.errors import ConfigError, EpicycleError

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class InputItem:
    """One input of a batch: a path, or the reason it could not be resolved."""

    path: str
    error: str | None = None


def expand_inputs(specs: Sequence[str], suffixes: Iterable[str]) -> list[InputItem]:
    """Resolve FILE, DIR and GLOB arguments into a de-duplicated list of files.

    Directories are searched recursively for files whose name ends with one of
    ``suffixes`` (case-insensitive); folder and glob matches are sorted. An argument that
    matches nothing is kept as an :class:`InputItem` with an ``error``, so that the batch
    reports it instead of silently dropping it.
    """
    ends = tuple(s.lower() for s in suffixes)
    out: list[InputItem] = []
    seen: set[str] = set()
    for spec in specs:
        paths, error = _resolve(spec, ends)
        if error is not None:
            out.append(InputItem(spec, error))
        for path in paths:
            if path not in seen:
                seen.add(path)
                out.append(InputItem(path))
    return out


def _resolve(spec: str, ends: tuple[str, ...]) -> tuple[list[str], str | None]:
    p = Path(spec)
    if p.is_file():
        return [str(p)], None
    if p.is_dir():
        files = sorted(
            str(f) for f in p.rglob("*") if f.is_file() and f.name.lower().endswith(ends)
        )
        return files, None if files else f"no supported recordings in folder {spec}"
    if glob.has_magic(spec):
        matches = sorted(m for m in glob.glob(spec, recursive=True) if Path(m).is_file())
        return matches, None if matches else f"no file matches {spec!r}"
    return [], f"no such file or folder: {spec}"


def _guarded(func: Callable[[T], R], item: T) -> tuple[R | None, str | None]:
    try:
        return func(item), None
    except EpicycleError as err:
        return None, str(err)
    except Exception as err:  # the batch survives any single item
        log.exception("internal error on %r", item)
        return None, f"internal error: {type(err).__name__}: {err}"


def run_batch(
    func: Callable[[T], R],
    items: Sequence[T],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = False,
    label: str = "items",
    preload: Sequence[str] = (),
) -> list[tuple[R | None, str | None]]:
    """Apply ``func`` to each item; return ``(result, error)`` pairs in input order.

    Parameters
    ----------
    func : callable
        A module-level (picklable) function of one item.
    items : sequence
        Inputs, picklable.
    workers : int
        Worker processes (1 = serial in this process).
    scheduler : str, optional
        Dask scheduler address (``tcp://host:port``), or ``"local"`` for a local Dask cluster
        of ``workers`` processes bound to 127.0.0.1.
    progress : bool
        Show a progress bar on stderr (rich).
    label : str
        What the items are, for the progress bar.
    preload : sequence of str
        Modules the pool's fork server imports once, besides ``func``'s own (the heavy ones
        ``func`` imports lazily), so that workers start warm.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if scheduler is not None:
        return _run_dask(func, items, scheduler, workers)
    if workers == 1 or len(items) <= 1:
        return [_guarded(func, it) for it in _progress(items, progress, label)]
    with ProcessPoolExecutor(max_workers=workers, mp_context=_context(func, preload)) as pool:
        return _on_pool(pool, func, items, progress, label)


def _on_pool(
    pool: ProcessPoolExecutor,
    func: Callable[[T], R],
    items: Sequence[T],
    progress: bool,
    label: str,
) -> list[tuple[R | None, str | None]]:
    futures = [pool.submit(_guarded, func, it) for it in items]
    return [f.result() for f in _progress(futures, progress, label)]


def _context(func: Callable[..., Any], preload: Sequence[str]) -> Any:
    """A forkserver that has imported ``func``'s module once: workers fork from it, so each
    starts with numpy/scipy/pandas already loaded (a spawned worker re-imports them, seconds
    per worker). Forking the parent itself is unsafe once BLAS or Dask threads run in it.
    """
    ctx = get_context("forkserver")
    ctx.set_forkserver_preload([func.__module__, *preload])
    return ctx


def _progress(seq: Sequence[Any], enabled: bool, label: str) -> Iterable[Any]:
    if not enabled or not sys.stderr.isatty() or len(seq) < 2:
        return seq
    from rich.progress import track

    return track(seq, description=f"diagnosing {len(seq)} {label}", console=None, transient=True)


def _run_dask(
    func: Callable[[T], R], items: Sequence[T], scheduler: str, workers: int
) -> list[tuple[R | None, str | None]]:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as err:
        from epicycle.errors import MissingDependencyError

        raise MissingDependencyError("dask.distributed", "dask", "--scheduler") from err
    if scheduler == "local":
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        client = Client(cluster)
    else:
        cluster = None
        client = Client(scheduler)
    try:
        futures = client.map(_guarded, [func] * len(items), list(items), pure=False)
        return list(client.gather(futures))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def default_workers() -> int:
    """Cores available to this process."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def add_batch_options(p: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--scheduler`` of the commands that run many independent items."""
    p.add_argument("--workers", type=int, default=1, help="worker processes")
    p.add_argument("--scheduler", help="Dask scheduler address tcp://host:port, or 'local'")


#: Modules a Monte-Carlo worker needs warm (imported once by the fork server; a module that
#: is not installed, e.g. the optional numba, is skipped by the fork server). Besides the
#: packages, the ones a first case would otherwise import in every worker (measured: numba and
#: llvmlite ≈ 0.3 s, the default LPM and tooth geometry, threadpoolctl, pyarrow via pandas).
MONTE_CARLO_PRELOAD = (
    "epicycle.rules.montecarlo",
    "epicycle.models",
    "epicycle.models.lpm.default_lpm",
    "epicycle.models.tooth",
    "epicycle.pipeline",
    "numba",
    "threadpoolctl",
    "pyarrow",
)


def batch_mapper(
    args: argparse.Namespace, label: str = "cases"
) -> Callable[[Callable[[T], R], Sequence[T]], list[R]] | None:
    """A mapper running on the engine ``--workers``/``--scheduler`` ask for (None: serial).

    The mapper keeps input order, so a seeded Monte-Carlo gives the same table on any
    engine. An item that fails stops the run with the item's error, as it would serially.
    A process-pool mapper keeps one pool for all its calls (a baseline maps its healthy and
    then its faulty cases): the workers keep what they built for the first cases (the LPM's
    mesh-stiffness grid, numba's loaded kernels, ≈ 1 s a worker) instead of a second pool
    building it again; the pool shuts down when the mapper is collected or at exit.
    """
    workers, scheduler = int(args.workers), args.scheduler
    if workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {workers}")
    if workers == 1 and scheduler is None:
        return None
    pools: list[ProcessPoolExecutor] = []

    def mapper(func: Callable[[T], R], items: Sequence[T]) -> list[R]:
        if scheduler is not None or len(items) <= 1:
            pairs = run_batch(
                func,
                items,
                workers=workers,
                scheduler=scheduler,
                label=label,
                preload=MONTE_CARLO_PRELOAD,
            )
        else:
            if not pools:
                ctx = _context(func, MONTE_CARLO_PRELOAD)
                pools.append(ProcessPoolExecutor(max_workers=workers, mp_context=ctx))
                weakref.finalize(mapper, pools[0].shutdown)
            pairs = _on_pool(pools[0], func, items, False, label)
        for index, (_, error) in enumerate(pairs):
            if error is None:
                continue
            if error.startswith("internal error"):  # already logged with its traceback
                raise RuntimeError(f"{label} item {index}: {error}")
            raise EpicycleError(f"{label} item {index}: {error}")
        return [result for result, _ in pairs]  # type: ignore[misc]

    return mapper
