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
from epicycle.errors import ConfigError
from epicycle.kinematics import GearTrain, PlanetaryStage
from epicycle.pipeline.tsa.averages import mesh_per_carrier_rev

#: Fewest carrier revolutions of a default window (enough averages when the planets hunt fast).
MIN_WINDOW_REVS = 16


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
