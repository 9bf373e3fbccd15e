"""Transfer paths to a sensor fixed on the ring: planet-pass windows and fixed paths.

Each planet's mesh forces reach a ring-mounted accelerometer through the ring, strongly when
the planet is near the sensor and weakly (through the structure) when far from it: a
planet-pass window of the planet's angular distance to the sensor (McFadden & Smith 1985;
Inalpolat & Kahraman 2009, "A theoretical and experimental investigation of modulation
sidebands of planetary gear sets", J. Sound Vib. 323). Here the window is a Gaussian of the
wrapped distance over a floor — deliberately not the Hann window the pipeline assumes, so a
detector that relies on the exact window shape shows it. A defect fixed on the ring has a
fixed path, constant in time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epicycle.models.phenomenological.angles import wrap_rev

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PassWindow:
    """Planet-pass window: ``floor + (1 − floor)·exp(−½ (d/width_rev)²)`` of the wrapped
    distance d (revolutions) between a source and the sensor.
    """

    width_rev: float
    floor: float

    def weight(self, distance_rev: FloatArray) -> FloatArray:
        """Path gain (0–1) at angular distance ``distance_rev`` (revolutions, any range).

        Parameters
        ----------
        distance_rev : ndarray
            Source angle minus sensor angle, revolutions.

        Returns
        -------
        ndarray
            Gain, ``floor`` far from the sensor, 1 at it.
        """
        d = wrap_rev(distance_rev)
        return self.floor + (1.0 - self.floor) * np.exp(-0.5 * (d / self.width_rev) ** 2)


def planet_weights(
    window: PassWindow,
    carrier_rev: FloatArray,
    planet_angles_rev: FloatArray,
    sensor_rev: float,
) -> FloatArray:
    """Pass-window gain of every planet at every sample (samples × planets).

    Planet k sits at ring angle ``carrier_rev + planet_angles_rev[k]``; the sensor, fixed on
    the ring, at ``sensor_rev``.

    Parameters
    ----------
    window : PassWindow
        The planet-pass window (width in revolutions, floor gain).
    carrier_rev : ndarray
        Carrier angle (revolutions) per sample.
    planet_angles_rev : ndarray
        Angular position of each planet on the carrier (revolutions).
    sensor_rev : float
        Angular position of the sensor on the ring (revolutions).

    Returns
    -------
    ndarray
        Gains (``floor`` … 1), shape samples × planets.
    """
    pos = carrier_rev[:, None] + np.asarray(planet_angles_rev)[None, :]
    return window.weight(pos - sensor_rev)
