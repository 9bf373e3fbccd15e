"""The sensor-angle disagreement the demo warned about on its own run-ups (issue #17 item 5).

The demo's LPM run-ups (sun 600 → 1500 rpm, sensor at 90°) warned that the data's planet-pass
phase from the sidebands read 64.9°, 25° off the configured angle. Analytic check: a ring
signal whose planet-pass windows sit exactly at the configured angle, in a run-up with a
130-band carrier tape, through the whole chain (speed, order tracking, carrier TSA, phase
estimate) reads that angle — so the estimator, not the simulator, was at fault: it read
sideband lines above the order tracker's kept band (content folded from the kHz band) and the
branch-blind third mesh harmonic (h·M ≡ 0 mod N). On the LPM run-up every window whose sideband
estimate is trusted now reads the simulator's angle, and no disagreement is warned.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from epicycle.core import Channel, Recording
from epicycle.kinematics import GearTrain, PlanetaryStage
from epicycle.models import simulate
from epicycle.pipeline import tsa
from epicycle.pipeline.indicator_table import carrier_windows, indicators, track_carrier
from tests.convention import FS_HZ, LOAD_NM, TEST_SET, bench_with, mismatch_deg
from tests.pipeline.speed import analog_tacho, run_up

#: Largest accepted error of the estimated planet-pass phase, degrees (mod 360°/N): analytic
#: signal, and an LPM run-up (noise, speed-dependent mesh dynamics; the demo was 25° off and
#: the pipeline warns beyond 15°).
PHASE_TOLERANCE_DEG = 2.5
LPM_RUN_UP_TOLERANCE_DEG = 5.0


def _windowed_run_up(
    stage: PlanetaryStage, beta_deg: float, f0_hz: float, f1_hz: float
) -> Recording:
    """Planets heard through Hann lobes centred on their pass of ``beta_deg``, in a run-up."""
    duration = 20.0
    t = np.arange(int(duration * FS_HZ)) / FS_HZ
    theta = run_up(f0_hz, f1_hz, duration)(t)
    th = theta - np.ceil(theta[0] * 130 + 1e-9) / 130  # carrier angle from the first pulse
    m = stage.ring_teeth
    x = 0.05 * np.random.default_rng(1).standard_normal(t.size)
    for a in stage.planet_angles_rad:
        d = np.mod(th - (beta_deg / 360 - a / (2 * math.pi)) + 0.5, 1.0) - 0.5
        lobe = np.where(np.abs(d) < 1 / 6, np.cos(3 * np.pi * d) ** 2, 0.0)
        p = m * th + m * a / (2 * math.pi)
        x += lobe * (np.cos(2 * np.pi * p) + 0.4 * np.cos(4 * np.pi * p + 0.3))
    return Recording(
        [
            Channel("tacho", analog_tacho(theta, 130), FS_HZ, quantity="tacho", unit="V"),
            Channel("acc_ring", x, FS_HZ, quantity="acceleration", unit="m/s^2"),
        ]
    )


@pytest.mark.parametrize("beta", [90.0, 200.0])
def test_estimator_reads_the_analytic_pass_phase_in_a_run_up(beta: float) -> None:
    cfg = bench_with(beta, TEST_SET)
    stage = GearTrain.from_config(cfg).stage
    # carrier 1.98 → 4.94 rev/s: the demo's sun 600 → 1500 rpm
    ang, _, ctx = track_carrier(_windowed_run_up(stage, beta, 1.98, 4.94), cfg, None, "acc_ring")
    wins = carrier_windows(ang, 12)
    assert len(wins) >= 4
    for win in wins:
        phase = tsa.planet_pass_phase(tsa.carrier_tsa(win, stage), stage, ctx.max_order)
        assert phase.method == "sidebands"
        assert mismatch_deg(phase.sensor_angle_deg, beta, 3) < PHASE_TOLERANCE_DEG


def test_lpm_run_up_agrees_with_the_configured_angle(caplog: pytest.LogCaptureFixture) -> None:
    cfg = bench_with(90.0, TEST_SET)
    rec = simulate(
        cfg, regime="run-up", rpm_from=900.0, rpm_to=1500.0, load_nm=LOAD_NM, duration_s=10.0
    )
    ang, _, ctx = track_carrier(rec, cfg, None, "acc_ring")
    used = 0
    for win in carrier_windows(ang, 12):
        phase = tsa.planet_pass_phase(tsa.carrier_tsa(win, ctx.stage), ctx.stage, ctx.max_order)
        if phase.method == "sidebands":
            used += 1
            assert mismatch_deg(phase.sensor_angle_deg, 90.0, 3) < LPM_RUN_UP_TOLERANCE_DEG
    assert used >= 2
    with caplog.at_level(logging.WARNING, logger="epicycle.pipeline.indicator_table"):
        indicators(rec, cfg)
    assert not [r for r in caplog.records if "disagrees" in r.getMessage()]
