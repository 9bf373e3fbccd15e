"""Rigid-body angles of a fixed-ring planetary stage, in revolutions, from the input angle.

Willis' relations (``epicycle.kinematics``) turn the input member's revolutions into the
carrier angle c (relative to the fixed ring, which carries the sensor), the sun angle
relative to the carrier, the planet spin relative to the carrier, and the mesh cycles
m = Z_r·c = Z_s·(s − c) (McFadden & Smith 1985, "An explanation for the asymmetry of the
modulation sidebands about the tooth meshing frequency in epicyclic gear vibration", Proc.
IMechE 199(C1)). All are magnitudes in the carrier's direction of rotation, so they increase
with time whichever member drives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epicycle.config import GearboxConfig
from epicycle.errors import ConfigError
from epicycle.kinematics import GearTrain, PlanetaryStage

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StageAngles:
    """Angles (revolutions) of the stage's members at the sample instants.

    ``carrier``: carrier relative to the ring; ``sun_rel``: sun relative to the carrier;
    ``planet_rel``: planet spin relative to the carrier; ``mesh``: mesh cycles; ``input``:
    input member; ``speed_rpm``: input-member speed.
    """

    input: FloatArray
    carrier: FloatArray
    sun_rel: FloatArray
    planet_rel: FloatArray
    mesh: FloatArray
    speed_rpm: FloatArray


def fixed_ring_train(cfg: GearboxConfig) -> GearTrain:
    """The config's gear train; the model needs the ring (the sensor's member) held."""
    if cfg.gearbox is None:
        raise ConfigError("gearbox", "the phenomenological model needs a [gearbox] section")
    train = GearTrain.from_config(cfg)
    if train.stage.fixed != "ring":
        raise ConfigError(
            "gearbox.fixed",
            f"the phenomenological model puts the sensor on a fixed ring, got fixed = "
            f"{train.stage.fixed!r}",
        )
    return train


def stage_angles(
    stage: PlanetaryStage, train: GearTrain, input_revs: FloatArray, speed_rpm: FloatArray
) -> StageAngles:
    """All member angles from the input member's revolutions (module docstring).

    Parameters
    ----------
    stage : PlanetaryStage
        Tooth counts and planet angles.
    train : GearTrain
        The train (speed ratios).
    input_revs : ndarray
        Input-member revolutions at the samples.
    speed_rpm : ndarray
        Input-member speed at the samples, rpm.

    Returns
    -------
    StageAngles
    """
    w = stage.unit_speeds()
    carrier = abs(w["carrier"] - w["ring"]) * input_revs
    sun_rel = abs(w["sun"] - w["carrier"]) * input_revs
    planet_rel = abs(w["planet"] - w["carrier"]) * input_revs
    mesh = stage.ring_teeth * carrier
    return StageAngles(input_revs, carrier, sun_rel, planet_rel, mesh, np.asarray(speed_rpm))


def shaft_revs_per_input(train: GearTrain, shaft: str) -> float:
    """Revolutions of a tacho ``shaft`` per input revolution (planet: relative to the carrier,
    as the tacho semantics of ``[tacho]`` and the LPM read it).
    """
    try:
        if shaft == "planet":
            return abs(train.ratio("planet") - train.ratio("carrier"))
        return abs(train.ratio(shaft))
    except KeyError as err:
        raise ConfigError("tacho.shaft", str(err)) from err


def wrap_rev(x: FloatArray) -> FloatArray:
    """Angle difference wrapped to [−0.5, 0.5) revolutions."""
    return np.mod(np.asarray(x, dtype=float) + 0.5, 1.0) - 0.5
