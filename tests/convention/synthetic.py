"""A time-domain ring-sensor record with an exactly known planet-pass window.

Every planet meshes with the ring at ring-mesh position x_n = Z_r·(θ_c + α_n/2π) (the LPM's
ring–planet phase Z_r·α_n/2π, Parker & Lin 2004; θ_c the carrier angle relative to the ring,
revolutions) and is heard through a Hann lobe of width 1/N rev centred where it passes the
sensor (McFadden & Smith 1985). Nothing of the LPM is used: the record tells whether the
pipeline's pass-phase estimate finds a sensor placed at a known angle, independently of where
the LPM puts its sensor.

The tacho shaft (carrier or sun) starts a quarter band before a band edge, at an arbitrary
carrier angle ``origin_rev`` relative to the ring, so the pipeline's carrier angle 0 (its first
tacho edge, docs/architecture.md) is the ring-frame carrier angle ``origin_rev``, and a sensor
at ``sensor_angle_deg`` in the pipeline's frame sits at ring angle β + 360°·origin_rev.
"""

from __future__ import annotations

import math

import numpy as np

from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording, SensorInfo
from epicycle.kinematics import GearTrain
from epicycle.models.sensor import planet_pass_window, tacho_pulses


def windowed_mesh_record(
    cfg: GearboxConfig,
    sensor_angle_deg: float,
    *,
    rpm: tuple[float, float],
    duration_s: float,
    fs_hz: float = 20480.0,
    origin_rev: float = 0.137,
    rigid_amplitude: float = 0.0,
    rigid_offsets: tuple[int, ...] = (-1, 0, 1),
) -> Recording:
    """Record of ``cfg``'s first sensor and tacho with the planets' pass windows at a known angle.

    Parameters
    ----------
    cfg : GearboxConfig
        Gearbox with ``[tacho]`` (shaft, pulses per rev) and one ``[[sensors]]`` channel.
    sensor_angle_deg : float
        True sensor angle in the pipeline's frame (carrier frame at the first tacho edge).
    rpm : (float, float)
        Input-shaft speed at the start and end (linear ramp), rpm.
    duration_s : float
        Record length, s.
    fs_hz : float
        Sample rate, Hz.
    origin_rev : float
        Ring-frame carrier angle at the first tacho edge, revolutions.
    rigid_amplitude : float
        Amplitude of un-windowed ring lines at the multiples of N at ``rigid_offsets`` from the
        first two mesh harmonics (rigid-body ring motion every sensor position sees), relative
        to a planet's mesh tone.
    rigid_offsets : tuple of int
        Carrier orders q = k − h·M the rigid lines may sit at: 0, ±1 for the ring's rotation and
        translation, ±2 with a once-per-revolution (weight) modulation of the mesh forces.
    """
    train = GearTrain.from_config(cfg)
    stage = train.stage
    tc = cfg.tacho
    assert tc is not None
    t = np.arange(int(duration_s * fs_hz)) / fs_hz
    w0, w1 = rpm[0] / 60.0, rpm[1] / 60.0
    input_rev = w0 * t + 0.5 * (w1 - w0) * t**2 / duration_s
    carrier_per_input = abs(train.ratio("carrier"))
    shaft_per_input = abs(train.ratio(tc.shaft))
    # the tacho shaft is a quarter band before an edge at t = 0; that edge is the origin
    lead_rev = -0.25 / tc.pulses_per_rev
    shaft_rev = lead_rev + shaft_per_input * input_rev
    carrier_rev = origin_rev + (shaft_rev / shaft_per_input) * carrier_per_input
    m, n = stage.ring_teeth, stage.n_planets
    beta_ring = math.radians(sensor_angle_deg) + 2 * math.pi * origin_rev
    x = np.zeros(t.size)
    for alpha in stage.planet_angles_rad:
        lobe = planet_pass_window(2 * math.pi * carrier_rev + alpha - beta_ring, n)
        p = m * (carrier_rev + alpha / (2 * math.pi))
        x += lobe * (np.cos(2 * np.pi * p) + 0.4 * np.cos(4 * np.pi * p + 0.3))
    for h, amp in ((1, 1.0), (2, 0.4)):
        for k in (k for k in (h * m + q for q in rigid_offsets) if k % n == 0):
            x += rigid_amplitude * amp * np.cos(2 * np.pi * k * carrier_rev + 1.3 * h)
    sensor = cfg.sensors[0]
    acc = Channel(
        sensor.channel,
        x,
        fs_hz,
        "acceleration",
        "m/s^2",
        sensor=SensorInfo("ring", "tangential", sensor.angle_deg),
    )
    pulses = tacho_pulses(shaft_rev, tc.pulses_per_rev)
    tacho = Channel(tc.channel, pulses, fs_hz, "tacho", "V")
    meta = {
        "angle_origin_carrier_deg": 360.0 * origin_rev,
        "sensor_angle_true_deg": sensor_angle_deg,
    }
    return Recording([acc, tacho], source="tests.convention.synthetic", metadata=meta)
