"""The thread policy: one BLAS thread inside a unit of work, the caller's count restored."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg  # noqa: F401  (its OpenBLAS is loaded before the limits are read)

from epicycle.threads import single_thread_blas, with_single_thread_blas

threadpoolctl = pytest.importorskip("threadpoolctl")


def _blas_threads() -> list[int]:
    return [
        int(i["num_threads"]) for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"
    ]


def test_single_thread_blas_limits_and_restores() -> None:
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        outer = _blas_threads()
        assert outer
        assert all(n == 2 for n in outer)
        with single_thread_blas():
            assert all(n == 1 for n in _blas_threads())
        assert _blas_threads() == outer


def test_decorated_unit_of_work_runs_single_threaded_with_the_same_result() -> None:
    seen: list[list[int]] = []
    a = np.random.default_rng(0).standard_normal((60, 60))

    @with_single_thread_blas
    def work(x: np.ndarray) -> np.ndarray:
        seen.append(_blas_threads())
        return x @ x.T

    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        out = work(a)
        assert all(n == 2 for n in _blas_threads())
    assert all(n == 1 for n in seen[0])
    np.testing.assert_allclose(out, a @ a.T, rtol=1e-12)
    assert work.__name__ == "work"


def test_monte_carlo_case_extracts_single_threaded() -> None:
    """The Monte-Carlo unit of work (simulate + extract one case) runs with one BLAS thread,
    whatever the caller's setting: serial and pooled baselines then use one core per case."""
    import pandas as pd

    from epicycle.config import load_config
    from epicycle.resources import config_path
    from epicycle.rules.montecarlo import _case_table, plan_cases

    cfg = load_config(config_path("cantabria_b2b.toml"))
    case = plan_cases(cfg, 1, seed=3)[0]
    seen: list[list[int]] = []

    def extract(rec: object, cfg: object) -> pd.DataFrame:
        seen.append(_blas_threads())
        return pd.DataFrame({"x": [1.0]})

    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        out = _case_table(
            case,
            cfg=cfg,
            duration_s=1.0,
            fs_hz=4096.0,
            simulate=None,
            extract=extract,
            window_revs=None,
            defect_model=None,
        )
    assert out is not None
    assert seen
    assert all(n == 1 for n in seen[0])
