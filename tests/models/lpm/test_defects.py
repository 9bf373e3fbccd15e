"""Defect windows: when and how often the damaged tooth meshes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.errors import ConfigError
from epicycle.models.lpm.assembly import MeshInfo
from epicycle.models.lpm.defects import (
    ToothDefect,
    apply_defects,
    defect_window,
    defects_for,
    pairs_in_contact,
)
from epicycle.models.lpm.params import model_params
from tests.models.helpers import lpm_config

EPS = 1.6


def _entries(window: np.ndarray) -> int:
    return int(np.sum(np.diff(window) > 0))


def _setup() -> tuple[object, list[MeshInfo]]:
    params = model_params(lpm_config())
    s = params.sets[0]
    meshes = [
        MeshInfo(0, n, kind, s.planet_angles_rad[n], 0, None)
        for n in range(3)
        for kind in ("sun", "ring")
    ]
    return s, meshes


def test_sun_crack_meets_every_planet_once_per_sun_turn() -> None:
    s, meshes = _setup()
    x = np.arange(-0.5, 16 * 10 - 0.5, 0.01)  # ten sun revolutions relative to the carrier
    d = defects_for("sun-crack")[0]
    for m in meshes:
        w = defect_window(d, m, s, x, EPS)  # type: ignore[arg-type]
        assert _entries(w) == (10 if m.kind == "sun" else 0)
        assert w.mean() == pytest.approx(EPS / 16 if m.kind == "sun" else 0.0, rel=1e-2)


def test_ring_spall_is_seen_by_every_ring_mesh() -> None:
    s, meshes = _setup()
    x = np.arange(-0.5, 65 * 4 - 0.5, 0.01)
    d = defects_for("ring-spall")[0]
    for m in meshes:
        assert _entries(defect_window(d, m, s, x, EPS)) == (4 if m.kind == "ring" else 0)  # type: ignore[arg-type]


def test_planet_spall_only_on_its_planet_half_a_turn_apart() -> None:
    s, meshes = _setup()
    x = np.arange(-0.5, 24 * 5 - 0.5, 0.001)
    d = ToothDefect("planet-spall", 0.5, 0.3, planet=1)
    starts = {}
    for m in meshes:
        w = defect_window(d, m, s, x, EPS)  # type: ignore[arg-type]
        if m.planet != 1:
            assert not w.any()
            continue
        assert _entries(w) == 5
        starts[m.kind] = x[np.flatnonzero(np.diff(w) > 0)[0] + 1]
    # both windows sit at the same tooth position: offset (Zs + Zr)·α/2π teeth in the ring mesh
    offset = round(81 * s.planet_angles_rad[1] / (2 * math.pi)) % 24  # type: ignore[attr-defined]
    assert np.mod(starts["ring"] - starts["sun"] - offset, 24) == pytest.approx(0.0, abs=2e-3)


def test_stiffness_drop_is_the_damaged_pairs_share() -> None:
    s, meshes = _setup()
    x = np.arange(0, 16, 0.001)
    k = np.full(x.size, 4.5e8)
    d = ToothDefect("sun-crack", 0.4, 1.0)
    out = apply_defects(k, x, meshes[0], s, (d,), EPS)  # type: ignore[arg-type]
    pairs = pairs_in_contact(x, EPS)
    damaged = defect_window(d, meshes[0], s, x, EPS) > 0  # type: ignore[arg-type]
    np.testing.assert_allclose(out[damaged], 4.5e8 * (1 - 0.4 / pairs[damaged]))
    np.testing.assert_array_equal(out[~damaged], 4.5e8)


def test_fault_names_and_severity() -> None:
    assert defects_for("none") == ()
    assert defects_for("sun-crack", 0.0) == ()
    both = defects_for("planet-spall+sun-crack", 0.5)
    assert [d.kind for d in both] == ["planet-spall", "sun-crack"]
    assert both[0].drop_fraction == pytest.approx(0.25)
    assert defects_for("sun-crack", 2.0)[0].drop_fraction == pytest.approx(0.6)
    with pytest.raises(ConfigError, match="fault"):
        defects_for("tooth-ache")
    with pytest.raises(ConfigError, match="severity"):
        defects_for("sun-crack", -1.0)
