"""The one optional-numba helper: a kernel compiled when numba is installed, cached on disk.

numba is an optional accelerator (the ``fast`` extra). Every compiled kernel of epicycle is a
plain Python/numpy function that runs as is without numba and that tests compare with its
compiled form; :func:`compiled` is the only place that calls ``numba.njit``. Each kernel is
compiled with ``cache=True``: numba writes the machine code next to the module
(``__pycache__/*.nbi, *.nbc``) or, where the package folder is read-only, under its user-wide
cache (``NUMBA_CACHE_DIR``), so a new process loads it instead of compiling again (numba
documentation, "Notes on caching"). Within a process each kernel is compiled once (memoised
here).

What a new process still pays, measured on the first ``epicycle.pipeline.indicators`` call of a
30 s bench record (cProfile, December 2026): with the disk cache in place no kernel compiles;
the call is dominated by imports done on first use (pandas about a third, numba about a
quarter) and by numba building its typing context once (about a quarter). Without a cache (a
fresh checkout or a changed kernel) the same call took about three times as long.

Helpers a kernel calls must be compiled too: pass them as ``helpers``; their compiled forms
replace the plain functions in the kernel's module namespace before the kernel is first
called (numba resolves globals when it compiles the caller), and ``inline_helpers`` merges them
into the caller at numba IR level, which matters for small helpers taking arrays (call overhead
and reference counting larger than the helper's work).
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Hashable
from typing import Any

#: Compiled kernels by (function, helper names, options); None without numba.
_COMPILED: dict[Hashable, Callable[..., Any] | None] = {}


def numba_available() -> bool:
    """Whether numba can be imported (without importing it)."""
    return importlib.util.find_spec("numba") is not None


def _numba() -> Any | None:
    try:
        return importlib.import_module("numba")
    except ImportError:
        return None


def _options(fastmath: bool | frozenset[str], inline: bool) -> dict[str, Any]:
    options: dict[str, Any] = {"cache": True}
    if fastmath:
        options["fastmath"] = set(fastmath) if isinstance(fastmath, frozenset) else True
    if inline:
        options["inline"] = "always"
    return options


def compiled(
    fn: Callable[..., Any],
    *,
    helpers: tuple[Callable[..., Any], ...] = (),
    fastmath: bool | frozenset[str] = False,
    inline: bool = False,
    inline_helpers: bool = False,
) -> Callable[..., Any] | None:
    """``fn`` compiled by ``numba.njit(cache=True)``, or ``None`` when numba is not installed.

    Parameters
    ----------
    fn : callable
        The plain kernel (numba "nopython" subset), kept as the reference implementation.
    helpers : tuple of callable
        Functions ``fn`` calls by their global name; they are compiled (same ``fastmath``) and
        rebound in ``fn``'s module before ``fn`` is compiled.
    fastmath : bool or frozenset of str
        ``False``: strict IEEE arithmetic (results equal the numpy reference to round-off);
        ``True`` or a set of LLVM flags (e.g. ``frozenset({"reassoc", "contract"})``): let LLVM
        reassociate and contract, which vectorises reductions.
    inline : bool
        Inline ``fn`` itself into compiled callers (for a helper compiled on its own).
    inline_helpers : bool
        Inline the ``helpers`` into ``fn`` at numba IR level.

    Returns
    -------
    callable or None
        The compiled dispatcher (memoised per function and options), ``None`` without numba.
    """
    # helpers by name: once compiled, the module holds their dispatchers under the same names
    key = (fn, tuple(h.__name__ for h in helpers), fastmath, inline, inline_helpers)
    if key not in _COMPILED:
        _COMPILED[key] = _compile(fn, helpers, fastmath, inline, inline_helpers)
    return _COMPILED[key]


def _compile(
    fn: Callable[..., Any],
    helpers: tuple[Callable[..., Any], ...],
    fastmath: bool | frozenset[str],
    inline: bool,
    inline_helpers: bool,
) -> Callable[..., Any] | None:
    numba = _numba()
    if numba is None:
        return None
    namespace = fn.__globals__
    for helper in helpers:
        if not isinstance(namespace.get(helper.__name__), numba.core.dispatcher.Dispatcher):
            jit = numba.njit(**_options(fastmath, inline_helpers))
            namespace[helper.__name__] = jit(helper)
    kernel: Callable[..., Any] = numba.njit(**_options(fastmath, inline))(fn)
    return kernel
