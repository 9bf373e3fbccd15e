"""``simulate_phenomenological``: a planetary vibration model independent of the LPM.

A signal model, not a dynamic model: the ring accelerometer sees every planet's ring and sun
mesh vibration through that planet's pass window (McFadden & Smith 1985; Inalpolat &
Kahraman 2009), with sequential or in-phase mesh phasing from the tooth counts and planet
angles (Parker & Lin 2004), local faults as amplitude/phase modulation of the affected mesh
plus impacts ringing structural resonances (Feng & Zuo 2012; Lei et al. 2014), and the
confounders of :mod:`.confounders`. Everything is synthesised from the exact angles of a
piecewise-linear speed profile (:mod:`.speed`). It shares nothing with the LPM
(``epicycle.models.simulate``) but the kinematics, the config and the core objects: its job
is to show when a detector works only on the model that set its thresholds.

The sensor sits at ``[[sensors]] angle_deg`` in the carrier frame at the recording's first
tacho pulse (README "Sensor angle and planet-pass phase"); ``metadata`` holds the carrier
angle of that pulse (``angle_origin_carrier_deg``), the scenario, every random draw and the
truth (``component_true``, ``planet_true``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from epicycle.acquisition.units import STANDARD_GRAVITY_M_PER_S2
from epicycle.config import GearboxConfig, SensorSection
from epicycle.core import Channel, Recording, SensorInfo
from epicycle.kinematics import mesh_phases
from epicycle.models.phenomenological.angles import (
    StageAngles,
    fixed_ring_train,
    shaft_revs_per_input,
    stage_angles,
)
from epicycle.models.phenomenological.confounders import (
    eccentricity_factor,
    line_pickup,
    measurement_noise,
    unbalance,
)
from epicycle.models.phenomenological.draws import MAX_HARMONICS, MachineDraw, draw_machine
from epicycle.models.phenomenological.faults import Geometry, fault_effects, sun_path
from epicycle.models.phenomenological.impacts import ringing
from epicycle.models.phenomenological.mesh import harmonic_count, mesh_sum
from epicycle.models.phenomenological.paths import planet_weights
from epicycle.models.phenomenological.scenario import PhenoScenario
from epicycle.models.phenomenological.speed import integrated_revs, regime_knots, speed_rpm_at
from epicycle.models.phenomenological.tacho import band_edges, first_edge_s, pulse_signal

FloatArray = NDArray[np.float64]


def simulate_phenomenological(
    cfg: GearboxConfig,
    scenario: PhenoScenario | None = None,
    *,
    seed: int | None = None,
    machine_seed: int | None = None,
    **fields: Any,
) -> Recording:
    """Simulate one record of the configured (fixed-ring) gearbox (module docstring).

    Parameters
    ----------
    cfg : GearboxConfig
        Config with ``[gearbox]`` (ring fixed), optional ``[tacho]``, ``[[sensors]]``.
    scenario : PhenoScenario, optional
        What to simulate (default: healthy, stationary 1500 rpm, 12 s at 20480 Hz, 20 dB).
    seed : int, optional
        Seed of every random draw: the same seed gives the same machine, speed wander and
        noise, so a faulty and a healthy record of one seed differ by the fault only.
    machine_seed : int, optional
        Seed of the machine (mesh, paths, resonances, confounders, sensor gain and, when not
        configured, sensor angle); ``seed`` then draws only the record (start angle, speed
        wander, noise, the fault's tooth/flank/strength): several records of one machine.
    **fields
        Scenario fields replacing ``scenario``'s (e.g. ``fault="ring", snr_db=6``).

    Returns
    -------
    Recording
        One acceleration channel per ``[[sensors]]`` entry (m/s²), the ``[tacho]`` channel
        (V), a ``torque`` channel when ``load_nm`` is given; ``metadata`` as above.
    """
    sc = (scenario or PhenoScenario()).with_(**fields)
    train = fixed_ring_train(cfg)
    stage = train.stage
    n_planets = stage.n_planets
    s_draw, s_speed, s_fault, s_noise = np.random.SeedSequence(seed).spawn(4)
    own = machine_seed is not None
    draw = draw_machine(
        np.random.default_rng(np.random.SeedSequence(machine_seed) if own else s_draw),
        n_planets, sc.fs_hz, flank=sc.flank, gain=sc.gain, planet_scatter=sc.planet_scatter,
        confounders=sc.confounders,
        fault_rng=np.random.default_rng(s_draw.spawn(1)[0]) if own else None,
    )  # fmt: skip
    rng_speed = np.random.default_rng(s_speed)
    n = round(sc.duration_s * sc.fs_hz)
    times = np.arange(n) / sc.fs_hz
    knots = regime_knots(
        sc.regime, n / sc.fs_hz, speed_rpm=sc.speed_rpm, rpm_from=sc.rpm_from, rpm_to=sc.rpm_to,
        rng=rng_speed,
    )  # fmt: skip
    start_rev = float(rng_speed.uniform(0.0, 1000.0))  # the train's angles at t = 0
    speed = speed_rpm_at(times, knots)
    angles = stage_angles(stage, train, start_rev + integrated_revs(times, knots), speed)
    tacho, origin_s = _tacho(cfg, train, angles, times, sc)
    origin_rev = float(np.interp(origin_s, times, angles.carrier))
    ref_rpm = _reference_rpm(cfg, speed)
    ratio = speed / ref_rpm
    level = ratio**draw.level_exponent * eccentricity_factor(draw, angles.carrier)
    gmf_max = float(np.max(speed)) / 60.0 * train.event_rates()["gmf"]
    harmonics = harmonic_count(gmf_max, sc.fs_hz, MAX_HARMONICS)
    channels: list[Channel] = []
    truth_angles: list[float] = []
    for i, sensor in enumerate(cfg.sensors):
        angle_deg = _sensor_angle_deg(sensor, seed if machine_seed is None else machine_seed, i)
        truth_angles.append(angle_deg)
        acc = _sensor_signal(
            stage, angles, times, draw, sc, angle_deg / 360.0 + origin_rev, level, ratio,
            harmonics, np.random.default_rng(s_fault), np.random.default_rng(s_noise),
        )  # fmt: skip
        channels.append(_acc_channel(sensor, draw.gain * acc, sc.fs_hz))
    channels += tacho
    if sc.load_nm is not None:
        sun_nm = abs(sc.load_nm) * stage.sun_teeth / stage.ring_teeth
        channels.append(Channel("torque", np.full(n, sun_nm), sc.fs_hz, "torque", "N*m"))
    meta = _metadata(cfg, sc, draw, seed, origin_rev, speed, harmonics, truth_angles)
    meta["start_input_rev"] = start_rev
    meta["machine_seed"] = machine_seed
    return Recording(channels, source="epicycle.models.phenomenological", metadata=meta)


def _reference_rpm(cfg: GearboxConfig, speed: FloatArray) -> float:
    """Speed at which the drawn amplitudes hold: the envelope's top, else the record's."""
    if cfg.operating is not None and cfg.operating.rpm_max > 0:
        return float(cfg.operating.rpm_max)
    return float(np.max(speed))


def _sensor_angle_deg(sensor: SensorSection, seed: int | None, index: int) -> float:
    """The configured angle, or (not configured) a position drawn from the seed."""
    if sensor.angle_deg is not None:
        return float(sensor.angle_deg)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(99, index)))
    return float(rng.uniform(0.0, 360.0))


def _sensor_signal(
    stage: Any,
    angles: StageAngles,
    times: FloatArray,
    draw: MachineDraw,
    sc: PhenoScenario,
    sensor_rev: float,
    level: FloatArray,
    ratio: FloatArray,
    harmonics: int,
    rng_fault: np.random.Generator,
    rng_noise: np.random.Generator,
) -> FloatArray:
    """Vibration at one sensor (m/s², before the gain error): meshes, confounders, fault
    impacts and noise at the scenario's SNR over the healthy vibration.
    """
    alphas = np.asarray(stage.planet_angles_rad) / (2 * math.pi)
    weights = planet_weights(draw.window, angles.carrier, alphas, sensor_rev)
    weights = weights * np.asarray(draw.planet_scatter)[None, :]
    geo = Geometry(stage.sun_teeth, stage.planet_teeth, stage.ring_teeth, alphas, sensor_rev)
    fx = fault_effects(
        sc.component, sc.severity, sc.planet - 1, geo, angles, times, draw, weights,
        ratio**draw.level_exponent, rng_fault,
    )  # fmt: skip
    phases = mesh_phases(stage)
    h = slice(0, harmonics)
    meshes = (
        (phases["ring"], draw.ring_amplitudes[h], draw.ring_phases_rad[h], weights,
         fx.ring_am, fx.ring_pm),
        (phases["sun"] + draw.sun_ring_offset_cycles, draw.sun_amplitudes[h],
         draw.sun_phases_rad[h], sun_path(draw, weights), fx.sun_am, fx.sun_pm),
    )  # fmt: skip
    extra = unbalance(draw, angles.input, angles.carrier, ratio) + line_pickup(draw, times)
    # the noise is set against the healthy vibration: a fault does not change it
    reference = extra.copy()
    signal = extra.copy()
    for phase, amps, chis, w, am, pm in meshes:
        a, c = np.asarray(amps), np.asarray(chis)
        healthy = mesh_sum(angles.mesh, phase, a, c, level, w)
        reference += healthy
        signal += healthy
        if am is not None and pm is not None:
            hit = [k for k in range(am.shape[1]) if np.any(am[:, k] > 0)]
            signal += mesh_sum(angles.mesh, phase, a, c, level, w, am, pm, planets=hit)
            signal -= mesh_sum(angles.mesh, phase, a, c, level, w, planets=hit)
    signal = signal + ringing(
        fx.impact_times_s, fx.impact_amplitudes, draw.resonances, sc.fs_hz, times.size
    )
    if sc.snr_db is None:
        return signal
    rms = float(np.sqrt(np.mean(reference**2))) / 10 ** (sc.snr_db / 20)
    return signal + measurement_noise(times.size, sc.fs_hz, rms, draw.pink_share, rng_noise)


def _acc_channel(sensor: SensorSection, samples: FloatArray, fs_hz: float) -> Channel:
    sens = None
    if sensor.sensitivity_mv_per_g is not None:
        sens = sensor.sensitivity_mv_per_g * 1e-3 / STANDARD_GRAVITY_M_PER_S2
    info = SensorInfo(sensor.location, sensor.direction, sensor.angle_deg, sens)
    return Channel(sensor.channel, samples, fs_hz, "acceleration", "m/s^2", sensor=info)


def _tacho(
    cfg: GearboxConfig, train: Any, angles: StageAngles, times: FloatArray, sc: PhenoScenario
) -> tuple[list[Channel], float]:
    """The ``[tacho]`` channel and the time of the angle origin (0 without a tacho/edge)."""
    tc = cfg.tacho
    if tc is None:
        return [], float(times[0])
    per_input = shaft_revs_per_input(train, tc.shaft)
    shaft = per_input * angles.input
    starts, ends = band_edges(
        shaft, times, tc.pulses_per_rev, sc.tacho_joint_error_rev, tc.missing_pulses
    )
    pulses = pulse_signal(starts, ends, times, sc.fs_hz, tc.edge)
    origin = first_edge_s(starts, times)
    if origin is None:
        return [Channel(tc.channel, pulses, sc.fs_hz, "tacho", "V")], float(times[0])
    if tc.missing_pulses:
        # an index wheel: the pipeline's origin is band 0 (the first whole revolution)
        at = float(np.interp(origin, times, shaft))
        whole = math.ceil(at - 1e-9)
        if whole <= shaft[-1]:
            origin = float(np.interp(whole, shaft, times))
    return [Channel(tc.channel, pulses, sc.fs_hz, "tacho", "V")], origin


def _metadata(
    cfg: GearboxConfig,
    sc: PhenoScenario,
    draw: MachineDraw,
    seed: int | None,
    origin_rev: float,
    speed: FloatArray,
    harmonics: int,
    sensor_angles_deg: list[float],
) -> dict[str, Any]:
    comp = sc.component
    return {
        "simulation": "epicycle phenomenological",
        **sc.to_dict(),
        "seed": seed,
        "component_true": comp,
        "planet_true": sc.planet if comp == "planet" else None,
        "draws": draw.to_dict(),
        "mesh_harmonics": harmonics,
        "sensor_angles_deg": sensor_angles_deg,
        "angle_origin_carrier_deg": 360.0 * origin_rev,
        "rpm_min": float(np.min(speed)),
        "rpm_max": float(np.max(speed)),
        "config_hash": cfg.config_hash(),
    }
