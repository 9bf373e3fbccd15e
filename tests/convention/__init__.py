"""End-to-end tests of the sensor-angle convention shared by the LPM simulator and the pipeline.

docs/architecture.md: ``[[sensors]] angle_deg`` is the sensor's position on the ring, measured like
the planet angles, in the carrier frame at the first tacho pulse of the recording; planet 1 is the
first of ``planet_angles_deg``. Helpers here build configs and short simulations (cached, so the
phase and attribution tests share them) and a carrier-angle ring-sensor signal with a known
planet-pass phase plus an un-windowed rigid-ring line.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from epicycle.config import GearboxConfig, config_from_dict, load_config
from epicycle.core import AngleSignal, Recording
from epicycle.kinematics import PlanetaryStage
from epicycle.models import simulate
from epicycle.models.lpm.defects import ToothDefect
from tests.conftest import CONFIGS

#: Short stationary runs: 1500 rpm sun, 300 N·m, 4 s at 20480 Hz (≈ 19.7 carrier revs).
SPEED_RPM, LOAD_NM, DURATION_S, FS_HZ = 1500.0, 300.0, 4.0, 20480.0
TEST_SET = (60.0, 180.0, 300.0)
REACTION_SET = (0.0, 120.0, 240.0)


def bench_with(
    sensor_angle_deg: float,
    planet_angles_deg: tuple[float, ...],
    tacho: dict[str, object] | None = None,
) -> GearboxConfig:
    """The bench config with another sensor angle, planet angles and ``[tacho]`` keys."""
    data = load_config(CONFIGS / "cantabria_b2b.toml").model_dump()
    data["sensors"][0]["angle_deg"] = sensor_angle_deg
    data["gearbox"]["planet_angles_deg"] = list(planet_angles_deg)
    data["tacho"].update(tacho or {})
    return config_from_dict(data)


@cache
def simulated(
    sensor_angle_deg: float, planet_angles_deg: tuple[float, ...], spalled_planet: int | None
) -> Recording:
    """Simulated bench recording; ``spalled_planet`` is 1-based (None: healthy)."""
    cfg = bench_with(sensor_angle_deg, planet_angles_deg)
    defects: tuple[ToothDefect, ...] = ()
    if spalled_planet is not None:
        defects = (ToothDefect("planet-spall", 0.5, 0.3, planet=spalled_planet - 1),)
    return simulate(
        cfg,
        defects=defects,
        speed_rpm=SPEED_RPM,
        load_nm=LOAD_NM,
        duration_s=DURATION_S,
        fs_hz=FS_HZ,
    )


def mismatch_deg(a_deg: float, b_deg: float, n_planets: int) -> float:
    """|a − b| modulo 360°/N, degrees."""
    period = 360.0 / n_planets
    return abs((a_deg - b_deg + period / 2) % period - period / 2)


def windowed_ring_signal(
    stage: PlanetaryStage,
    sensor_angle_deg: float,
    *,
    window_rev: float,
    rigid_amplitude: float,
    rigid_phase_rad: float,
    n_revs: int = 24,
    samples_per_rev: int = 780,
) -> AngleSignal:
    """Planets seen through Hann lobes of ``window_rev`` plus a rigid-ring line per harmonic.

    Planet n (at α_n) meshes at tooth coordinate p_n = M·θ + M·α_n/2π and is seen through a
    Hann lobe centred on θ_n = (β − α_n)/2π (McFadden & Smith 1985); the rigid-ring line is an
    un-windowed tone at the multiple of N within ±1 of each mesh harmonic (ring translation or
    rotation, Parker & Lin 2004), with an arbitrary dynamic phase.
    """
    m = stage.ring_teeth
    n = stage.n_planets
    theta = np.arange(n_revs * samples_per_rev) / samples_per_rev
    x = np.zeros(theta.size)
    for alpha in stage.planet_angles_rad:
        d = np.mod(theta - (sensor_angle_deg / 360.0 - alpha / (2 * math.pi)) + 0.5, 1.0) - 0.5
        lobe = np.where(np.abs(d) < window_rev / 2, np.cos(np.pi * d / window_rev) ** 2, 0.0)
        p = m * theta + m * alpha / (2 * math.pi)
        x += lobe * (np.cos(2 * np.pi * p) + 0.4 * np.cos(4 * np.pi * p + 0.3))
    for h, amp in ((1, 1.0), (2, 0.4)):
        k = next(k for k in (h * m - 1, h * m, h * m + 1) if k % n == 0)
        x += rigid_amplitude * amp * np.cos(2 * np.pi * k * theta + h * rigid_phase_rad)
    return AngleSignal(x, "carrier", samples_per_rev, theta / 5.0, 0.0, "acc_ring", "m/s^2")
