"""Default indicator windows: whole planet hunting periods, at least 16 carrier revolutions."""

from __future__ import annotations

import math

import pytest

from epicycle.config import load_config
from epicycle.errors import ConfigError
from epicycle.kinematics import PlanetaryStage
from epicycle.pipeline.tsa.windows import default_window_revs, planet_hunting_revs
from epicycle.resources import config_path

EQUAL3 = tuple(math.radians(a) for a in (0.0, 120.0, 240.0))


@pytest.mark.parametrize(
    ("stage", "hunt"),
    [
        (PlanetaryStage(16, 24, 65, EQUAL3), 24),  # M = 65 coprime to 24
        (PlanetaryStage(20, 30, 80, (0.0, math.pi)), 3),  # M = 80, gcd 10
        (PlanetaryStage(16, 24, 65, EQUAL3, "sun", "ring"), 3),  # sun held: M = 16, gcd 8
    ],
)
def test_planet_hunting_revs(stage: PlanetaryStage, hunt: int) -> None:
    assert planet_hunting_revs(stage) == hunt


def test_default_window_is_whole_hunting_periods() -> None:
    assert default_window_revs(load_config(config_path("cantabria_b2b.toml"))) == 24
    assert default_window_revs(load_config(config_path("cantabria_b2b.toml")), 30) == 48
    with pytest.raises(ConfigError, match="gearbox"):
        default_window_revs(load_config(config_path("generic_example.toml")))


def test_local_evidence_needs_a_hunting_period(bench_config) -> None:  # type: ignore[no-untyped-def]
    from epicycle.pipeline import indicators
    from tests.pipeline.tsa import Defects, synthetic_recording

    rec = synthetic_recording(duration_s=5.5, defects=Defects(planet=2))
    short = indicators(rec, bench_config, window_revs=8)
    assert short["planet2_local_db"].isna().all()
    full = indicators(rec, bench_config, window_revs=24)
    db = full[[f"planet{k}_local_db" for k in (1, 2, 3)]].iloc[0]
    # this model's transmission lobes are twice the fit's 1/N pass window: weaker, still first
    assert db.idxmax() == "planet2_local_db"
    assert db["planet2_local_db"] > db.drop("planet2_local_db").max() + 1.0
