"""Physical defect sizes → LPM stiffness drops, and `epicycle simulate --defect`."""

from __future__ import annotations

import argparse
import itertools
from typing import Any

import numpy as np
import pytest

from epicycle.apps.simulate_cmd import _simulate_lpm
from epicycle.errors import ConfigError
from epicycle.models.lpm.physical_defects import equivalent_drop
from epicycle.models.tooth.crack_spall import parse_defect


def test_drop_grows_with_crack_length(bench_config: Any) -> None:
    drops = [
        equivalent_drop(
            parse_defect(f"crack:length_mm={mm},angle_deg=70"), bench_config, load_n=800.0
        ).defect.drop_fraction
        for mm in (1.0, 2.0, 4.0, 5.7)
    ]
    assert all(b > a for a, b in itertools.pairwise(drops))
    assert 0.0 < drops[0] < drops[-1] < 0.95


def test_kinds_follow_the_damaged_member(bench_config: Any) -> None:
    crack = equivalent_drop(parse_defect("study-crack"), bench_config, load_n=800.0)
    spall = equivalent_drop(parse_defect("study-spall"), bench_config, load_n=800.0, planet=2)
    assert crack.defect.kind == "sun-crack"
    assert spall.defect.kind == "planet-spall"
    assert spall.defect.planet == 2
    # the LPM's rectangle (pair-stiffness drop over a share of the contact): a spall nearly
    # unloads the damaged pair over part of its contact, not a shallow drop over all of it
    d = spall.defect
    assert d.drop_fraction > 0.8
    assert 0.0 < d.extent_fraction < 0.5
    # its lost pair stiffness ≤ the mesh-stiffness loss × the (at most 2) pairs in contact
    assert 0.0 < d.drop_fraction * d.extent_fraction <= 2.0 * spall.drop.mean() + 1e-12


def _args(**kw: Any) -> argparse.Namespace:
    base = dict(
        regime="stationary",
        fault="none",
        severity=1.0,
        speed_rpm=1498.5,
        rpm_from=None,
        rpm_to=None,
        load_nm=300.0,
        duration=1.0,
        fs=20480.0,
        seed=1,
        snr_db=None,
        tacho_joint_error_rev=0.0,
        dof="planar",
        single_set=True,
        defect=None,
        planet=1,
    )
    base.update(kw)
    return argparse.Namespace(**base)


def test_simulate_with_physical_defect_differs_from_healthy(bench_config: Any) -> None:
    healthy = _simulate_lpm(bench_config, _args())["acc_ring"].samples
    cracked = _simulate_lpm(bench_config, _args(defect="study-crack"))["acc_ring"].samples
    assert healthy.shape == cracked.shape
    diff = np.sqrt(np.mean((cracked - healthy) ** 2)) / np.sqrt(np.mean(healthy**2))
    assert diff > 1e-3


def test_planet_out_of_range(bench_config: Any) -> None:
    with pytest.raises(ConfigError, match="--planet"):
        _simulate_lpm(bench_config, _args(defect="study-spall", planet=4))
