"""Mesh stiffness laws, contact ratios, phasing."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from epicycle.kinematics import PlanetaryStage, mesh_phases
from epicycle.models.lpm.assembly import assemble
from epicycle.models.lpm.mesh import (
    FourierStiffness,
    MeshStiffness,
    SquareWaveStiffness,
    _LoadModel,
    _standard_facts,
    build_laws,
    mesh_facts,
    mesh_shifts,
)
from epicycle.models.lpm.params import model_params
from tests.models.helpers import lpm_config


def _law(eps: float = 1.6, variation: float = 0.3) -> SquareWaveStiffness:
    return SquareWaveStiffness(_LoadModel(4.5e8, eps, 800.0, 0.035, 0.01, 0.012), variation)


def test_square_wave_mean_levels_and_duty() -> None:
    law = _law()
    x = np.linspace(0, 50, 500_001)[:-1]
    k = law(x, 800.0)
    assert k.mean() == pytest.approx(4.5e8, rel=1e-4)
    eps = law.contact_ratio(800.0)
    assert np.mean(k > 4.5e8) == pytest.approx(eps - 1, abs=1e-4)
    assert k.max() - k.min() == pytest.approx(0.3 * 4.5e8, rel=1e-9)
    assert isinstance(law, MeshStiffness)


def test_load_raises_mean_and_contact_ratio() -> None:
    law = _law()
    lm = law.load
    assert float(lm.mean(800.0)) == pytest.approx(4.5e8, rel=1e-12)
    assert float(lm.mean(2400.0)) > float(lm.mean(800.0)) > float(lm.mean(200.0))
    assert float(lm.contact_ratio(2400.0)) > float(lm.contact_ratio(800.0)) > 1.6
    assert float(lm.contact_ratio(0.0)) == pytest.approx(1.6)
    # ~5 % over the study's load range: Hertz is a minor share of the compliance
    assert 1.0 < float(lm.mean(2400.0) / lm.mean(800.0)) < 1.1


def test_fourier_form_has_the_same_mean_and_no_overshoot() -> None:
    sq = _law()
    fo = FourierStiffness(sq.load, sq.variation, harmonics=25)
    x = np.linspace(0, 10, 100_001)[:-1]
    k_sq, k_fo = sq(x, 800.0), fo(x, 800.0)
    assert k_fo.mean() == pytest.approx(4.5e8, rel=1e-6)
    # Lanczos σ-factors keep the Gibbs overshoot to ~1 % of the step (9 % without)
    assert k_fo.max() <= k_sq.max() + 0.02 * (k_sq.max() - k_sq.min())
    assert isinstance(fo, MeshStiffness)


@pytest.mark.parametrize("cls", ["square", "fourier"])
def test_step_average_equals_brute_force_mean(cls: str) -> None:
    law: Any = _law() if cls == "square" else FourierStiffness(_law().load, 0.3, harmonics=8)
    rng = np.random.default_rng(0)
    lo = rng.uniform(0, 20, 50)
    hi = lo + rng.uniform(0.01, 0.7, 50)
    fast = law.step_average(lo, hi, 800.0)
    slow = [np.mean(law(np.linspace(a, b, 200_001), 800.0)) for a, b in zip(lo, hi, strict=True)]
    np.testing.assert_allclose(fast, slow, rtol=2e-5)


def test_standard_contact_ratio_textbook_value() -> None:
    # two 20-tooth standard gears, α = 20°, addendum 1 m: ε = 1.557 (e.g. Niemann/Winter)
    facts = _standard_facts(20, 20, 60)
    assert facts.contact_ratio_sun == pytest.approx(1.557, abs=2e-3)
    assert 0 < facts.approach_sun < facts.contact_ratio_sun


def test_contact_ratio_from_bench_geometry(bench_config: Any) -> None:
    params = model_params(bench_config)
    facts = mesh_facts(bench_config, params)
    assert facts.source == "geometry"
    assert 1.0 < facts.contact_ratio_sun < 2.0
    assert 1.0 < facts.contact_ratio_ring < 2.5


def test_config_contact_ratio_overrides() -> None:
    cfg = lpm_config(
        extra_lpm={
            "mesh": {
                **lpm_config().lpm.mesh.model_dump(),
                "contact_ratio_sun": 1.45,
                "contact_ratio_ring": 1.8,
            }
        }
    )  # type: ignore[union-attr]
    facts = mesh_facts(cfg, model_params(cfg))
    assert (facts.contact_ratio_sun, facts.contact_ratio_ring, facts.source) == (
        1.45,
        1.8,
        "config",
    )


def test_mesh_shifts_follow_parker_lin_phasing() -> None:
    cfg = lpm_config(angles_deg=[0.0, 120.0 + 360.0 / 81, 240.0])
    params = model_params(cfg)
    asm = assemble(params)
    facts = mesh_facts(cfg, params)
    shifts = mesh_shifts(params, asm.meshes, facts)
    stage = PlanetaryStage(
        16, 24, 65, tuple(math.radians(a) for a in cfg.gearbox.planet_angles_deg)
    )  # type: ignore[union-attr, arg-type]
    ph = mesh_phases(stage)
    for kind in ("sun", "ring"):
        rel = np.array([shifts[j] for j, m in enumerate(asm.meshes) if m.kind == kind])
        got = np.mod(rel - rel[0], 1.0)
        want = np.mod(ph[kind] - ph[kind][0], 1.0)
        np.testing.assert_allclose(np.minimum(got, 1 - got), np.minimum(want, 1 - want), atol=1e-9)


def test_build_laws_one_per_set_and_mesh(bench_config: Any) -> None:
    params = model_params(bench_config)
    laws = build_laws(params, mesh_facts(bench_config, params), 1000.0)
    assert set(laws) == {(0, "sun"), (0, "ring"), (1, "sun"), (1, "ring")}
    x = np.linspace(0, 1, 1001)[:-1]
    assert laws[(1, "ring")](x, 1000.0).mean() == pytest.approx(4.5e8, rel=1e-3)
