"""The pipeline's planet-pass phase estimate reads the independent phenomenological model's
sensor angle: a check of the estimator on data the LPM did not make (issue #17, item 5)."""

from __future__ import annotations

import pytest

from epicycle.config import load_config
from epicycle.models.phenomenological import simulate_phenomenological
from epicycle.pipeline import indicators
from tests.conftest import CONFIGS

PHASE_TOLERANCE_DEG = 2.5


@pytest.mark.parametrize("name", ["cantabria_b2b.toml", "four_planet_sun_keyphasor.toml"])
def test_estimated_sensor_angle_matches_the_model(name: str) -> None:
    cfg = load_config(CONFIGS / name)
    assert cfg.gearbox is not None
    rec = simulate_phenomenological(cfg, seed=1, snr_db=30.0, duration_s=12.0)
    row = indicators(rec, cfg).iloc[0]
    spacing = 360.0 / cfg.gearbox.planets
    configured = cfg.sensors[0].angle_deg
    assert configured is not None
    off = (row["sensor_angle_estimated_deg"] - configured + spacing / 2) % spacing - spacing / 2
    assert abs(off) < PHASE_TOLERANCE_DEG
