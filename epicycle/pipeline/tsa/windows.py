"""Default length of the indicator windows: whole planet hunting periods.

A planet's separated average needs every planet tooth seen at the pass centre, and the
local-path fit (:mod:`.local_separation`) needs each tooth seen at carrier angles spread over
the revolution. At the pass centre the planet tooth in mesh advances by M mod Z_p teeth per
carrier revolution (M mesh events per carrier revolution), so all of them come round after
Z_p/gcd(M, Z_p) carrier revolutions (McFadden 1991, J. Sound Vib. 144: the number of
revolutions "before the same teeth mesh again" sets the averaging length). Measured on the
LPM bench (Z_p = 24, M = 65: 24 revolutions): windows of 4 carrier revolutions left a
planet spall 1–2 dB above healthy, windows of 24 revolutions 15–22 dB.
"""

from __future__ import annotations

import math

from epicycle.config import GearboxConfig
from epicycle.core import AngleSignal
from epicycle.errors import ConfigError, SignalError
from epicycle.kinematics import GearTrain, PlanetaryStage
from epicycle.pipeline.tsa.averages import mesh_per_carrier_rev

#: Fewest carrier revolutions of a default window (enough averages when the planets hunt fast).
MIN_WINDOW_REVS = 16
#: Fewest whole carrier revolutions a record (one window) may have: below four averages the
#: carrier TSA suppresses non-synchronous noise by less than 6 dB and the planet-pass windows
#: of a separated average hold fewer than four passes per planet.
MIN_RECORD_REVS = 4


def planet_hunting_revs(stage: PlanetaryStage) -> int:
    """Carrier revolutions until every planet tooth has met the fixed member at the pass
    centre: Z_p/gcd(M, Z_p).
    """
    return stage.planet_teeth // math.gcd(mesh_per_carrier_rev(stage), stage.planet_teeth)


def default_window_revs(cfg: GearboxConfig, min_revs: int = MIN_WINDOW_REVS) -> int:
    """Whole planet hunting periods, at least ``min_revs`` carrier revolutions.

    Raises
    ------
    ConfigError
        When the config has no ``[gearbox]`` (generic mode windows in time, not revolutions).
    SignalError
        When the carrier is held (no planet pass).
    """
    if cfg.gearbox is None:
        raise ConfigError("gearbox", "carrier-revolution windows need a [gearbox] section")
    hunt = planet_hunting_revs(GearTrain.from_config(cfg).stage)
    return hunt * math.ceil(min_revs / hunt)


def slice_revs(sig: AngleSignal, first_rev: int, n_revs: int) -> AngleSignal:
    """Revolutions [first_rev, first_rev + n_revs) (absolute shaft revolutions) of ``sig``."""
    spr = sig.samples_per_rev
    a = (first_rev - round(sig.start_rev)) * spr
    b = a + n_revs * spr
    if a < 0 or b > sig.samples.size:
        raise SignalError(f"slice_revs: revolutions {first_rev}+{n_revs} lie outside the signal")
    return AngleSignal(
        sig.samples[a:b], sig.shaft, spr, sig.times_s[a:b], float(first_rev), sig.channel, sig.unit
    )


def window_span_s(win: AngleSignal) -> tuple[float, float]:
    """[time of the first sample, time one carrier sample after the last) of a window, s."""
    return float(win.times_s[0]), float(2 * win.times_s[-1] - win.times_s[-2])


def carrier_windows(ang: AngleSignal, window_revs: int | None) -> list[AngleSignal]:
    """Consecutive windows of ``window_revs`` whole carrier revolutions (all when ``None``).

    A signal shorter than one window gives one window of all its whole revolutions; fewer
    than :data:`~epicycle.pipeline.tsa.windows.MIN_RECORD_REVS` raise :class:`SignalError`.
    """
    if window_revs is None:
        return [slice_revs(ang, round(ang.start_rev), ang.n_revs)]
    if window_revs < 1:
        raise SignalError(f"window_revs must be a positive integer, got {window_revs}")
    count = ang.n_revs // window_revs
    start = round(ang.start_rev)
    if count == 0:
        # a record shorter than the window is one window of its whole revolutions (the
        # baseline judges it with limits of that length, epicycle.rules.window_classes)
        if ang.n_revs < MIN_RECORD_REVS:
            raise SignalError(
                f"{ang.channel or 'signal'}: {ang.n_revs} whole carrier revolutions, fewer than "
                f"the {MIN_RECORD_REVS} a diagnosis needs"
            )
        return [slice_revs(ang, start, ang.n_revs)]
    return [slice_revs(ang, start + k * window_revs, window_revs) for k in range(count)]
