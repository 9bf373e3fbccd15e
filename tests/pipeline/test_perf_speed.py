"""Fast paths of the speed stage: the cached inverse of SpeedProfile, a NaN-aware median."""

from __future__ import annotations

import pickle
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from epicycle.core import SpeedProfile
from epicycle.pipeline.speed.tacho import _column_median


def _profile() -> SpeedProfile:
    t = np.linspace(0.0, 4.0, 801)
    angle = 2.0 * t + 0.75 * t**2  # a run-up, rev
    angle[300:305] = angle[300]  # a short standstill: repeated angles
    return SpeedProfile("carrier", t, np.maximum.accumulate(angle))


def _fresh_inverse(sp: SpeedProfile, angle_rev: np.ndarray) -> np.ndarray:
    keep = np.concatenate(([True], np.diff(sp.angle_rev) > 0))
    inverse = PchipInterpolator(sp.angle_rev[keep], sp.times_s[keep], extrapolate=True)
    return np.asarray(inverse(angle_rev))


def test_time_at_is_cached_and_equals_a_fresh_inverse() -> None:
    sp = _profile()
    angles = np.linspace(-0.5, 21.0, 1001)
    first = sp.time_at(angles)
    cached = sp._inverse_interp
    np.testing.assert_array_equal(first, _fresh_inverse(sp, angles))
    np.testing.assert_array_equal(sp.time_at(angles), first)
    assert sp._inverse_interp is cached
    # knots map back exactly; angle_at ∘ time_at is the identity on the profile's range
    # (away from the standstill, where the inverse holds one of the times)
    assert sp.time_at(sp.angle_rev[10]) == pytest.approx(sp.times_s[10], abs=1e-12)
    inner = np.linspace(1.0, 19.0, 50)
    inner = inner[np.abs(inner - sp.angle_rev[300]) > 0.1]
    np.testing.assert_allclose(sp.angle_at(sp.time_at(inner)), inner, atol=1e-6)


def test_time_at_cache_is_built_once_under_threads() -> None:
    sp = _profile()
    angles = np.linspace(0.0, 20.0, 20001)
    with ThreadPoolExecutor(max_workers=8) as pool:
        results = list(pool.map(lambda _: sp.time_at(angles), range(32)))
    for r in results:
        np.testing.assert_array_equal(r, results[0])
    np.testing.assert_array_equal(results[0], _fresh_inverse(sp, angles))


def test_profile_with_cache_pickles_and_new_profiles_do_not_share_it() -> None:
    sp = _profile()
    sp.time_at(3.0)
    again = pickle.loads(pickle.dumps(sp))
    assert again.time_at(3.0) == sp.time_at(3.0)
    other = SpeedProfile("carrier", sp.times_s, sp.angle_rev * 2.0)
    assert other._inverse_interp is None
    assert other.time_at(6.0) == pytest.approx(sp.time_at(3.0), abs=1e-12)


def test_column_median_equals_nanmedian() -> None:
    rng = np.random.default_rng(11)
    for _ in range(300):
        rows, cols = int(rng.integers(1, 40)), int(rng.integers(1, 12))
        table = rng.standard_normal((rows, cols))
        table[rng.random((rows, cols)) < 0.35] = np.nan
        table[0] = np.nan if rows > 1 else table[0]  # NaN ends like band_errors' table
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
            ref = np.nanmedian(table, axis=0)
        np.testing.assert_array_equal(_column_median(table), ref)
    assert np.isnan(_column_median(np.full((3, 2), np.nan))).all()
    with_inf = np.array([[1.0, -np.inf], [np.inf, 2.0], [np.nan, 3.0], [0.5, np.nan]])
    np.testing.assert_array_equal(_column_median(with_inf), np.nanmedian(with_inf, axis=0))
    assert _column_median(np.zeros((0, 2))).shape == (2,)
