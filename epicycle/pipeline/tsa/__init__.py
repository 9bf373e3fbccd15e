"""Planetary time-synchronous averaging: carrier, planet and sun averages (:mod:`.averages`),
local-path planet separation (:mod:`.local_separation`), regular/residual/difference signals
(:mod:`.residual`) and the default indicator window length (:mod:`.windows`).

The public names of :mod:`epicycle.pipeline.tsa.averages` are re-exported here, so
``from epicycle.pipeline.tsa import separate`` keeps working.
"""

from __future__ import annotations

from epicycle.pipeline.tsa.averages import (
    MIN_SIDEBAND_CONTRAST,
    NOISE_CONTRAST_FACTOR,
    PHASE_GRID_POINTS,
    WINDOWS,
    PlanetPassPhase,
    SeparationSettings,
    SidebandPhase,
    SyncAverage,
    carrier_tsa,
    default_samples_per_tooth,
    default_width_rev,
    envelope_pass_phase,
    estimate_planet_pass_phase,
    mesh_per_carrier_rev,
    pass_angles_rev,
    pass_window,
    phase_mismatch_deg,
    planet_averages,
    planet_pass_phase,
    separate,
    sideband_pass_phase,
    sun_average,
    synchronous_average,
    tooth_grid,
)
from epicycle.pipeline.tsa.sideband_lines import RIGID_RING_ORDERS, WEIGHT_RING_ORDERS

__all__ = [
    "MIN_SIDEBAND_CONTRAST",
    "NOISE_CONTRAST_FACTOR",
    "PHASE_GRID_POINTS",
    "RIGID_RING_ORDERS",
    "WEIGHT_RING_ORDERS",
    "WINDOWS",
    "PlanetPassPhase",
    "SeparationSettings",
    "SidebandPhase",
    "SyncAverage",
    "carrier_tsa",
    "default_samples_per_tooth",
    "default_width_rev",
    "envelope_pass_phase",
    "estimate_planet_pass_phase",
    "mesh_per_carrier_rev",
    "pass_angles_rev",
    "pass_window",
    "phase_mismatch_deg",
    "planet_averages",
    "planet_pass_phase",
    "separate",
    "sideband_pass_phase",
    "sun_average",
    "synchronous_average",
    "tooth_grid",
]
