"""Thread policy for numerical work: single-threaded BLAS/LAPACK inside one unit of work.

epicycle's linear algebra runs on small dense arrays (a 72 × 72 LPM eigenproblem, the
planet-pass sideband score's complex matrix–vector product of a few hundred elements, small
least-squares fits). Threaded OpenBLAS spends far more on waking and synchronising its
threads than such a product costs: measured on the 2-core test machine (December 2026), the
Monte-Carlo baseline's cases ran 1.5–2× faster with one BLAS thread (the sideband score alone
went from ≈9 ms to well under 1 ms a call), and the serial baseline's process used 1.22 cores
for nothing. Parallelism belongs to the batch engine (``--workers``: one process per core),
where it scales; BLAS threads inside each worker would oversubscribe the cores.

threadpoolctl (a scikit-learn dependency, so always present with epicycle's requirements)
changes the thread count of every BLAS/OpenMP library loaded in the process; the limit is
process-wide and restored on exit, and nested limits restore in order (threadpoolctl
documentation, "Limiting the number of threads"). The library scan (≈ 5 ms) runs once per
process, after numpy's and scipy's OpenBLAS are both loaded (a controller only knows the
libraries loaded when it scanned); entering and leaving a limit costs ≈ 25 µs.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from typing import Any, ParamSpec, TypeVar

__all__ = ["single_thread_blas", "with_single_thread_blas"]

P = ParamSpec("P")
R = TypeVar("R")

_CONTROLLER: list[Any] = []


@contextlib.contextmanager
def single_thread_blas() -> Iterator[None]:
    """One BLAS/LAPACK/OpenMP thread inside the block; does nothing without threadpoolctl."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:
        yield
        return
    if not _CONTROLLER:
        # the controller only sees libraries loaded when it scans: load scipy's own
        # OpenBLAS (numpy's comes with numpy) before the one scan of this process
        import scipy.linalg  # noqa: F401

        _CONTROLLER.append(ThreadpoolController())
    with _CONTROLLER[0].limit(limits=1):
        yield


def with_single_thread_blas(fn: Callable[P, R]) -> Callable[P, R]:
    """``fn`` run under :func:`single_thread_blas` (a decorator for units of work)."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with single_thread_blas():
            return fn(*args, **kwargs)

    return wrapper
