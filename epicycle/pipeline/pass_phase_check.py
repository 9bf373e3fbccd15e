"""Which sensor angle the planet separation uses, and whether the data contradict a configured one.

The configured ``[[sensors]] angle_deg`` (carrier frame at the first tacho pulse,
docs/architecture.md) fixes which planet is planet 1; the pass phase estimated from the data
(:func:`epicycle.pipeline.tsa.planet_pass_phase`) is checked against it. Two conditions make
the data's phase disagree with a correctly configured angle, and the check reports them as
such (info) instead of blaming the configuration (warning):

* a localised ring defect: it excites the mesh of every planet when that planet reaches it,
  an N-periodic event in the carrier frame centred on the defect's ring angle, which the
  sideband estimate reads like a pass window there (on the LPM bench the ring spall at ring
  tooth 0, 64.3° mod 120° in the pipeline's frame, draws the estimate onto itself: 64.9° for a
  sensor at 90°, the three warnings of ``epicycle demo``'s baseline stage); its short pulses
  also keep strong lines far from the mesh harmonics, where a pass window has almost none
  (:func:`ring_event_db`);
* a window shorter than one planet hunting period (:func:`.tsa.windows.planet_hunting_revs`):
  a planet defect then meets the ring at only part of the carrier angles of its tooth
  positions, so its lines fall next to the mesh harmonics with a phase of its own (LPM planet-1
  spall, sensor at 90°: 57° off on 19 carrier revolutions, 0.6° on 24; McFadden 1991 for
  whole hunting periods in planet separation).
"""

from __future__ import annotations

import logging
import math

import numpy as np

from epicycle.kinematics import PlanetaryStage
from epicycle.pipeline.evidence import ring_fault_orders
from epicycle.pipeline.tsa import averages as tsa
from epicycle.pipeline.tsa.sideband_lines import sideband_lines

log = logging.getLogger("epicycle.pipeline.indicator_table")  # the logger users already configure

#: Planet-pass modulation |c_N|/c_0 above which the estimated pass phase is trusted.
MIN_PASS_MODULATION = 0.05
#: Disagreement between configured and estimated pass phase that is logged, degrees.
PASS_PHASE_TOLERANCE_DEG = 15.0
#: Mean line power at the ring fault orders over the planet-pass sidebands (:func:`ring_event_db`)
#: from which a disagreement is put down to a ring-fixed event, dB. Measured on the LPM bench
#: (5-12 s, 600 and 1500 rpm, sensor at 30° and 90°): healthy −27 to −33 dB, planet spall
#: −10 to −11, sun crack −10, an exact pass window −46; ring spalls −9 to +18, the demo's three
#: warned ring spalls (physical defect model, 441 rpm and run-ups) −0.6 to −0.5. A wrong sensor
#: angle does not change it (both sets of lines move together). Not caught: the four-planet
#: LPM (19/31/81) ring spall at 1500 rpm, −24 dB with its phase 40° off (still a warning).
RING_EVENT_DB = -6.0


def separation_angle_deg(phase: tsa.PlanetPassPhase, config_angle_deg: float | None) -> float:
    """The sensor angle the planet separation uses, degrees.

    The configured angle when there is one; else where the mesh-band envelope of the carrier
    TSA peaks (``phase.envelope_angle_deg``), i.e. where the sensor hears each planet best
    through its local and its global (rigid ring) paths together (McFadden & Smith 1985), else
    the sideband estimate of the pass phase.

    Parameters
    ----------
    phase : PlanetPassPhase
        The planet-pass phase of a carrier TSA (:func:`epicycle.pipeline.tsa.planet_pass_phase`).
    config_angle_deg : float, optional
        ``[[sensors]] angle_deg`` of the channel, ``None`` when not configured.

    Returns
    -------
    float
        Sensor angle, degrees (carrier frame at the first tacho pulse).
    """
    if config_angle_deg is not None:
        return float(config_angle_deg)
    env = phase.envelope_angle_deg
    return phase.sensor_angle_deg if env is None else env


def check_config_angle(
    phase: tsa.PlanetPassPhase,
    config_deg: float,
    n_planets: int,
    *,
    ring_event_db: float = float("nan"),
    window_revs: float = float("inf"),
    hunting_revs: int = 1,
) -> int | None:
    """Log when the data's pass phase contradicts the configured sensor angle.

    A warning when the sideband estimate disagrees by more than
    :data:`PASS_PHASE_TOLERANCE_DEG` at a modulation of at least :data:`MIN_PASS_MODULATION`;
    info instead when the envelope fallback disagrees (biased by the rigid-body ring motion by
    tens of degrees, :func:`.tsa.planet_pass_phase`; 37-57° on correctly configured LPM bench
    run-ups), when the window is shorter than a planet hunting period, or, on whole hunting
    periods, when the ring-order lines reach :data:`RING_EVENT_DB` (:func:`ring_event_db`; on
    part of a hunting period a planet spall reaches it too: −0.8 dB on 19 of 24 revolutions,
    −10 dB on 24); module docstring.

    Parameters
    ----------
    phase : PlanetPassPhase
        The data's planet-pass phase of the window.
    config_deg : float
        Configured sensor angle, degrees.
    n_planets : int
        Planets N (the phase is known modulo 360°/N).
    ring_event_db : float
        :func:`ring_event_db` of the same window, dB (NaN: not known).
    window_revs : float
        Carrier revolutions of the window.
    hunting_revs : int
        Planet hunting period, carrier revolutions.

    Returns
    -------
    int or None
        The logging level used (``logging.WARNING`` or ``logging.INFO``), ``None`` when the
        phases agree or the modulation is too weak to tell.
    """
    off = tsa.phase_mismatch_deg(phase.sensor_angle_deg, config_deg, n_planets)
    if phase.modulation < MIN_PASS_MODULATION or off <= PASS_PHASE_TOLERANCE_DEG:
        return None
    if window_revs < hunting_revs:
        # checked first: on part of a hunting period a planet defect also fills the ring orders
        why = (
            f"; the window holds {window_revs:g} carrier revolutions, less than the planet "
            f"hunting period ({hunting_revs}): a planet defect can pull this phase"
        )
    elif ring_event_db >= RING_EVENT_DB:
        why = (
            f"; ring-order lines {ring_event_db:.1f} dB re the planet-pass sidebands: a "
            "localised ring defect draws this phase towards its own ring angle"
        )
    elif phase.method != "sidebands":
        why = "; the envelope estimate is biased by rigid ring motion"
    else:
        why = ""
    level = logging.INFO if why else logging.WARNING
    log.log(
        level,
        "configured sensor angle %.1f° disagrees by %.1f° (mod %.0f°) with the planet-pass "
        "phase of the data (%.1f° from the %s, modulation %.2f%s)%s",
        config_deg,
        off,
        360.0 / n_planets,
        phase.sensor_angle_deg,
        phase.method,
        phase.modulation,
        why,
        ": check [[sensors]] angle_deg (carrier frame at the first tacho pulse) and the tacho "
        "reference, planet separation depends on it (a localised ring defect also pulls this "
        "phase towards its own ring angle)"
        if level == logging.WARNING
        else "; the configured angle is used",
    )
    return level


def ring_event_db(carrier: tsa.SyncAverage, stage: PlanetaryStage, max_order: float) -> float:
    """Mean line power of the carrier TSA at the ring fault orders over that of its planet-pass
    sideband lines, dB.

    A pass window (smooth, a planet spacing wide) puts its power on the sidebands next to the
    mesh harmonics and little farther out, whatever the sensor angle and the noise; a ring-fixed
    event (a ring defect met by every planet) is a short pulse train whose lines stay strong
    far from the mesh harmonics, at the ring fault orders (:func:`.evidence.ring_fault_orders`).

    Parameters
    ----------
    carrier : SyncAverage
        Carrier TSA of the window.
    stage : PlanetaryStage
        The planetary stage.
    max_order : float
        Highest carrier order read (the tracker's kept band).
    """
    spec = np.abs(np.fft.rfft(carrier.samples)) ** 2
    ring = ring_fault_orders(carrier.samples.size, stage)
    ring = ring[ring < max_order].astype(int)
    lines = sideband_lines(carrier.teeth, stage.n_planets, max_order)
    side = np.concatenate([k for _, k in lines]) if lines else np.zeros(0, dtype=int)
    if ring.size == 0 or side.size == 0:
        return float("nan")
    p_side = float(np.mean(spec[side]))
    return 10.0 * math.log10(float(np.mean(spec[ring])) / p_side) if p_side > 0 else float("nan")
