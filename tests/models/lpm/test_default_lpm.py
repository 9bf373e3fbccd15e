"""Default LPM from tooth counts: reproduces the study at its own teeth, scales by geometry."""

from __future__ import annotations

from typing import Any

import pytest

from epicycle.config import config_from_dict
from epicycle.models.lpm.default_lpm import STUDY_BODIES, default_lpm, with_default_lpm


def _cfg(zs: int, zp: int, zr: int, n: int = 3) -> Any:
    return config_from_dict(
        {
            "gearbox": {
                "sun_teeth": zs,
                "planet_teeth": zp,
                "ring_teeth": zr,
                "planets": n,
                "fixed": "ring",
                "input": "sun",
            },
            "sensors": [{"channel": "acc"}],
        }
    )


def test_study_teeth_reproduce_the_study_table() -> None:
    lpm = default_lpm(_cfg(16, 24, 65))
    for body in ("sun", "planet", "ring", "carrier"):
        got = getattr(lpm, body)
        assert got.mass_kg == pytest.approx(STUDY_BODIES[body]["mass_kg"], rel=0.02)
        assert got.inertia_kgm2 == pytest.approx(STUDY_BODIES[body]["inertia_kgm2"], rel=0.03)
    # base radii within 2 % of the study's tabulated base diameters / 2
    assert lpm.sun.radius_m == pytest.approx(0.0307, rel=0.02)
    assert lpm.planet.radius_m == pytest.approx(0.04605, rel=0.02)
    assert lpm.carrier.radius_m == pytest.approx(0.0864, rel=0.02)


def test_scaling_follows_geometry() -> None:
    small = default_lpm(_cfg(16, 24, 65))
    big = default_lpm(_cfg(32, 48, 128, n=4))  # 160/4 = 40: equally spaced
    assert big.sun.mass_kg / small.sun.mass_kg == pytest.approx(4.0)
    assert big.sun.inertia_kgm2 / small.sun.inertia_kgm2 == pytest.approx(16.0)
    assert big.planet.radius_m / small.planet.radius_m == pytest.approx(2.0)
    ring_ratio = 128 / 65
    assert big.ring.mass_kg / small.ring.mass_kg == pytest.approx(ring_ratio)
    assert big.ring.inertia_kgm2 / small.ring.inertia_kgm2 == pytest.approx(ring_ratio**3)
    assert big.mesh.sun_planet_stiffness_n_per_m == small.mesh.sun_planet_stiffness_n_per_m


def test_with_default_lpm_flags_defaults(bench_config: Any) -> None:
    cfg, used = with_default_lpm(bench_config)
    assert cfg is bench_config
    assert not used
    cfg2, used2 = with_default_lpm(_cfg(16, 24, 65))
    assert used2
    assert cfg2.lpm is not None
    assert cfg2.lpm.dof == "planar"


def test_generic_mode_has_no_default() -> None:
    cfg = config_from_dict({"sensors": [{"channel": "acc"}]})
    with pytest.raises(ValueError, match="gearbox"):
        default_lpm(cfg)
