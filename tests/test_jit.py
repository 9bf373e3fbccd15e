"""The one optional-numba helper: compiled kernels equal their Python form, once per process."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle import jit


def _twice(x: float) -> float:
    return 2.0 * x


def _sum_twice(a: np.ndarray) -> float:
    total = 0.0
    for v in a:
        total += _twice(v)
    return total


def test_without_numba_there_is_no_kernel(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(jit, "_numba", lambda: None)
    monkeypatch.setattr(jit, "_COMPILED", {})
    assert jit.compiled(_sum_twice, helpers=(_twice,)) is None


@pytest.mark.skipif(not jit.numba_available(), reason="numba is not installed")
def test_compiled_kernel_equals_python_and_is_memoised(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(jit, "_COMPILED", {})
    monkeypatch.setitem(globals(), "_twice", _twice)  # restored after the helper is rebound
    a = np.arange(10.0)
    expected = _sum_twice(a)
    kernel = jit.compiled(_sum_twice, helpers=(_twice,))
    assert kernel is not None
    assert kernel(a) == expected == 90.0
    assert jit.compiled(_sum_twice, helpers=(_twice,)) is kernel
    assert jit.compiled(_sum_twice, helpers=(_twice,), fastmath=True) is not kernel
