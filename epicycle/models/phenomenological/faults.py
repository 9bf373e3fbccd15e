"""Local tooth faults of the sun, a planet or the ring: mesh modulation plus impacts.

A damaged tooth changes the mesh only while it is in contact: the affected mesh's amplitude
drops and its phase shifts for about one mesh cycle around the engagement (amplitude and
phase modulation, McFadden & Smith 1985; Feng & Zuo 2012), and the engagement excites the
structure (:mod:`.impacts`). Which mesh, when, and along which path (Lei et al. 2014):

* **sun**: the damaged sun tooth meets each planet in turn, N·|f_s − f_c|; it modulates the
  sun mesh of the planet it meets and reaches the sensor along that planet's (sun-side) path;
* **planet** k: the damaged planet tooth meets the ring (one flank) and, half a planet turn
  later, the sun (the other flank), each once per planet turn relative to the carrier; a
  fault may load the ring-side flank only, the sun-side flank only, or both;
* **ring**: the defect is fixed in space; each planet rolls over it (N·f_c events) and its
  path to the sensor is fixed — it does not move with the planets.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from epicycle.errors import ConfigError
from epicycle.models.phenomenological.angles import StageAngles, wrap_rev
from epicycle.models.phenomenological.draws import MachineDraw
from epicycle.models.phenomenological.impacts import event_times
from epicycle.models.phenomenological.paths import PassWindow

FloatArray = NDArray[np.float64]
COMPONENTS = ("none", "sun", "planet", "ring")
#: Floor of the fixed ring-defect path: the ring carries the impact round to the sensor.
RING_PATH_FLOOR = 0.3


@dataclass(frozen=True)
class FaultEffects:
    """What a fault does to one record: modulations of the ring and sun meshes (samples × N;
    ``None`` where untouched) and the impact events (times s, amplitudes m/s²).
    """

    ring_am: FloatArray | None = None
    ring_pm: FloatArray | None = None
    sun_am: FloatArray | None = None
    sun_pm: FloatArray | None = None
    impact_times_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    impact_amplitudes: FloatArray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class Geometry:
    """Teeth, planet angles (revolutions, carrier frame) and the sensor's ring angle (rev)."""

    sun_teeth: int
    planet_teeth: int
    ring_teeth: int
    planet_angles_rev: FloatArray
    sensor_rev: float


def sun_path(draw: MachineDraw, ring_weight: FloatArray) -> FloatArray:
    """Gain of sun-side sources of a planet (its sun mesh, sun-flank impacts): partly through
    the planet's pass window, partly through the carrier and housing (position-independent).
    """
    share = draw.sun_path_share
    return draw.sun_path_gain * (share * ring_weight + (1.0 - share))


def fault_effects(
    component: str,
    severity: float,
    planet: int,
    geo: Geometry,
    angles: StageAngles,
    times_s: FloatArray,
    draw: MachineDraw,
    weights: FloatArray,
    level: FloatArray,
    rng: np.random.Generator,
) -> FaultEffects:
    """Modulations and impacts of a local fault (module docstring).

    Parameters
    ----------
    component : {"none", "sun", "planet", "ring"}
        Faulty member.
    severity : float
        Fault size (1: the reference defect; modulation depth and impact amplitude scale with
        it, the depth capped at 0.9).
    planet : int
        Damaged planet, 0-based (planet faults).
    geo : Geometry
        Teeth, planet angles and sensor angle.
    angles : StageAngles
        Member angles at the samples.
    times_s : ndarray
        Sample instants, s.
    draw : MachineDraw
        The record's random properties.
    weights : ndarray
        Pass-window gains of every planet at the samples (samples × N).
    level : ndarray
        Speed-dependent level at the samples (1 at the reference speed).
    rng : numpy.random.Generator
        Impact-to-impact amplitude jitter.

    Returns
    -------
    FaultEffects
    """
    if component not in COMPONENTS:
        raise ConfigError("fault", f"{component!r} is not one of {COMPONENTS}")
    if component == "none" or severity == 0:
        return FaultEffects()
    n = geo.planet_angles_rev.size
    if component == "planet" and not 0 <= planet < n:
        raise ConfigError("planet", f"must be between 1 and {n}, got {planet + 1}")
    ev = _Events(times_s, level, draw.impact_amplitude * severity, draw.impact_jitter, rng)
    mod = _Modulation(
        times_s.size, n, min(0.9, draw.modulation_depth * severity),
        draw.modulation_phase_rad * severity, draw.modulation_width_cycles,
    )  # fmt: skip
    if component == "planet":
        p0 = draw.fault_tooth_rev
        w_k = weights[:, planet]
        if draw.flank in ("ring", "both"):
            mod.add("ring", planet, geo.planet_teeth * wrap_rev(angles.planet_rel - p0))
            ev.add(angles.planet_rel, p0, w_k)
        if draw.flank in ("sun", "both"):
            mod.add("sun", planet, geo.planet_teeth * wrap_rev(angles.planet_rel - p0 - 0.5))
            ev.add(angles.planet_rel, p0 + 0.5, sun_path(draw, w_k))
    elif component == "sun":
        for k, alpha in enumerate(geo.planet_angles_rev):
            off = draw.fault_tooth_rev + alpha
            mod.add("sun", k, geo.sun_teeth * wrap_rev(angles.sun_rel - off))
            ev.add(angles.sun_rel, off, sun_path(draw, weights[:, k]))
    else:
        fixed = PassWindow(draw.ring_path_width_rev, RING_PATH_FLOOR).weight(
            np.array([draw.ring_defect_rev - geo.sensor_rev])
        )
        for k, alpha in enumerate(geo.planet_angles_rev):
            off = draw.ring_defect_rev - alpha
            mod.add("ring", k, geo.ring_teeth * wrap_rev(angles.carrier - off))
            ev.add(angles.carrier, off, np.full(times_s.size, float(fixed[0])))
    return mod.effects(ev)


class _Modulation:
    """Amplitude/phase modulation of the ring and sun meshes of each planet."""

    def __init__(self, n: int, planets: int, depth: float, phase: float, width: float) -> None:
        self.arrays: dict[str, tuple[FloatArray, FloatArray]] = {}
        self.shape = (n, planets)
        self.depth, self.phase, self.width = depth, phase, width

    def add(self, mesh: str, planet: int, distance_cycles: FloatArray) -> None:
        """Modulate ``mesh`` of ``planet`` around the engagement (distance in mesh cycles)."""
        am, pm = self.arrays.setdefault(mesh, (np.zeros(self.shape), np.zeros(self.shape)))
        g = np.exp(-0.5 * (distance_cycles / self.width) ** 2)
        am[:, planet] = self.depth * g
        pm[:, planet] = self.phase * g

    def effects(self, ev: _Events) -> FaultEffects:
        """The modulations with the impacts of ``ev``."""
        ring = self.arrays.get("ring", (None, None))
        sun = self.arrays.get("sun", (None, None))
        t = np.concatenate(ev.times) if ev.times else np.zeros(0)
        a = np.concatenate(ev.amps) if ev.amps else np.zeros(0)
        order = np.argsort(t)
        return FaultEffects(ring[0], ring[1], sun[0], sun[1], t[order], a[order])


class _Events:
    """Impact instants and amplitudes (path gain × speed level × jitter)."""

    def __init__(
        self,
        times_s: FloatArray,
        level: FloatArray,
        amplitude: float,
        jitter: float,
        rng: np.random.Generator,
    ) -> None:
        self.t, self.level, self.amplitude, self.jitter, self.rng = (
            times_s, level, amplitude, jitter, rng,
        )  # fmt: skip
        self.times: list[FloatArray] = []
        self.amps: list[FloatArray] = []

    def add(self, phase_rev: FloatArray, offset: float, gain: FloatArray) -> None:
        """Events where ``phase_rev`` crosses ``offset`` (mod 1), weighted by ``gain``."""
        te = event_times(phase_rev, self.t, offset % 1.0)
        g = np.interp(te, self.t, gain * self.level)
        self.times.append(te)
        jit = 1.0 + self.jitter * self.rng.standard_normal(te.size)
        self.amps.append(self.amplitude * g * jit)
