"""Tests of planetary TSA, residual signals, condition indicators and their streaming form.

Shared synthetic signal generators live here (test-only): a ring-sensor signal built directly
in carrier angle from the kinematics of :mod:`epicycle.pipeline.tsa.averages`, with optional local
defects on one planet tooth or one sun tooth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from epicycle.core import AngleSignal, Channel, Recording
from epicycle.kinematics import PlanetaryStage

BENCH_STAGE = PlanetaryStage(16, 24, 65, tuple(math.radians(a) for a in (60, 180, 300)))


@dataclass(frozen=True)
class Defects:
    """Optional local defects: planet index (1-based) and tooth, sun tooth, amplitudes."""

    planet: int | None = None
    planet_tooth: float = 5.0
    sun_tooth: float | None = None
    ring_angle_deg: float | None = None
    amplitude: float = 3.0
    width_teeth: float = 0.12


def _wrap(x: np.ndarray, period: float) -> np.ndarray:
    return np.mod(x + period / 2, period) - period / 2


def transmission(theta: np.ndarray, centre: float, n_planets: int, floor: float) -> np.ndarray:
    """Physical path weight of one planet: floor + Hann lobe of width 2/N (wider than analysis)."""
    d = _wrap(theta - centre, 1.0)
    lobe = np.where(np.abs(d) < 1.0 / n_planets, np.cos(np.pi * d * n_planets / 2) ** 2, 0.0)
    return floor + lobe


def ring_sensor_model(
    theta: np.ndarray,
    stage: PlanetaryStage = BENCH_STAGE,
    *,
    sensor_angle_deg: float = 90.0,
    defects: Defects = Defects(),
    floor: float = 0.1,
) -> np.ndarray:
    """Noise-free housing-sensor signal at carrier angles ``theta`` (revs).

    With M mesh events per carrier revolution and σ the sign of the sun's rotation relative to
    the carrier, planet n's tooth coordinate is p_n = M·θ + M·α_n/2π (teeth) and the sun tooth
    facing it s_n = σ·M·θ − Z_s·α_n/2π; each planet contributes mesh harmonics cos(2π h p_n)
    plus its defect pulses, weighted by its transmission window. Ring defects assume a fixed
    ring.
    """
    w = stage.unit_speeds()
    m = round(stage.ring_teeth * abs(w["ring"] - w["carrier"]) / abs(w["carrier"]))
    sigma = 1 if (w["sun"] - w["carrier"]) / w["carrier"] > 0 else -1
    x = np.zeros(theta.size)
    for n, alpha in enumerate(stage.planet_angles_rad):
        a = alpha / (2 * math.pi)
        centre = (sensor_angle_deg / 360.0 - a) % 1.0
        p = m * theta + m * a
        s = sigma * m * theta - stage.sun_teeth * a
        part = np.cos(2 * np.pi * p) + 0.4 * np.cos(4 * np.pi * p + 0.3)
        if defects.planet == n + 1:
            d = _wrap(p - defects.planet_tooth, stage.planet_teeth)
            part += defects.amplitude * np.exp(-((d / defects.width_teeth) ** 2))
        if defects.sun_tooth is not None:
            d = _wrap(s - defects.sun_tooth, stage.sun_teeth)
            part += defects.amplitude * np.exp(-((d / defects.width_teeth) ** 2))
        if defects.ring_angle_deg is not None:
            # planet n rolls over the ring defect when θ + α_n/2π reaches its ring angle
            d = _wrap(m * (theta + a - defects.ring_angle_deg / 360.0), m)
            part += defects.amplitude * np.exp(-((d / defects.width_teeth) ** 2))
        x += transmission(theta, centre, stage.n_planets, floor) * part
    return x


def ring_sensor_signal(
    stage: PlanetaryStage = BENCH_STAGE,
    *,
    n_revs: int = 48,
    samples_per_rev: int = 780,
    sensor_angle_deg: float = 90.0,
    defects: Defects = Defects(),
    noise: float = 0.0,
    floor: float = 0.1,
    start_rev: int = 0,
    seed: int = 0,
) -> AngleSignal:
    """:func:`ring_sensor_model` sampled uniformly in carrier angle, plus white noise."""
    i = start_rev * samples_per_rev + np.arange(n_revs * samples_per_rev)
    theta = i / samples_per_rev
    x = ring_sensor_model(
        theta, stage, sensor_angle_deg=sensor_angle_deg, defects=defects, floor=floor
    )
    x += noise * np.random.default_rng(seed).standard_normal(x.size)
    return AngleSignal(
        samples=x,
        shaft="carrier",
        samples_per_rev=samples_per_rev,
        times_s=theta / 5.0,
        start_rev=float(start_rev),
        channel="acc_ring",
        unit="m/s^2",
    )


def synthetic_recording(
    *,
    duration_s: float = 8.0,
    fs_hz: float = 20480.0,
    carrier_hz: tuple[float, float] = (4.9333, 4.9333),
    defects: Defects = Defects(),
    noise: float = 0.3,
    sensor_angle_deg: float = 90.0,
    load_nm: float = 300.0,
    seed: int = 0,
) -> Recording:
    """Time-domain recording of the bench: ring accelerometer, 130-ppr carrier tacho, torque.

    The carrier speed ramps linearly between ``carrier_hz`` (equal values: stationary); carrier
    angle 0 is the first tacho pulse edge (the config's angle convention).
    """
    t = np.arange(round(duration_s * fs_hz)) / fs_hz
    f0, f1 = carrier_hz
    theta = f0 * t + 0.5 * (f1 - f0) / duration_s * t**2 + 0.2 / 130  # first edge at t > 0
    acc = ring_sensor_model(theta, sensor_angle_deg=sensor_angle_deg, defects=defects)
    acc += noise * np.random.default_rng(seed).standard_normal(t.size)
    # optical-probe pulses with finite edges (so edge times can be interpolated)
    tacho = 2.5 * (1.0 + np.tanh(3.0 * np.cos(2 * np.pi * 130 * theta)))
    channels = [
        Channel("acc_ring", acc, fs_hz, "acceleration", "m/s^2"),
        Channel("tacho", tacho, fs_hz, "tacho", "V"),
        Channel("torque", np.full(t.size, load_nm), fs_hz, "torque", "N*m"),
    ]
    return Recording(channels, source="synthetic")
