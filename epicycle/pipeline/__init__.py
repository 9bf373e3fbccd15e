"""Signal processing: speed, order tracking, spectra, planetary TSA, condition indicators.

Stable entry points (docs/architecture.md "Python API")::

    speed = epicycle.pipeline.speed_profile(rec, cfg)
    ang = epicycle.pipeline.order_track(rec, speed, channel="acc_ring", shaft="carrier",
                                        samples_per_rev=1024)
    table = epicycle.pipeline.indicators(rec, cfg)
"""

from __future__ import annotations

from epicycle.kinematics import shaft_profile
from epicycle.pipeline.envelope import envelope_spectrum, fast_kurtogram
from epicycle.pipeline.indicator_table import indicators
from epicycle.pipeline.resample import order_track
from epicycle.pipeline.spectra import (
    order_dft,
    order_function,
    order_map,
    order_spectrum,
    stft_map,
)
from epicycle.pipeline.speed.tacho import speed_profile
from epicycle.pipeline.streaming import IndicatorStream, StreamSettings
from epicycle.pipeline.tsa.averages import carrier_tsa, planet_averages, separate, sun_average
from epicycle.pipeline.vold_kalman import vold_kalman

__all__ = [
    "IndicatorStream",
    "StreamSettings",
    "carrier_tsa",
    "envelope_spectrum",
    "fast_kurtogram",
    "indicators",
    "order_dft",
    "order_function",
    "order_map",
    "order_spectrum",
    "order_track",
    "planet_averages",
    "separate",
    "shaft_profile",
    "speed_profile",
    "stft_map",
    "sun_average",
    "vold_kalman",
]
