"""The non-linear torsional model: structure (:mod:`.torsional`), the model and its simulation
(:mod:`.model`), the compiled Newton-Raphson Newmark kernel (:mod:`.nr_newmark`) and the
asynchronous motor (:mod:`.motor`).

The public names of :mod:`epicycle.models.nonlinear.model` are re-exported here, so
``from epicycle.models.nonlinear import simulate_nonlinear`` keeps working.
"""

from __future__ import annotations

from epicycle.models.nonlinear.model import (
    DEFAULT_BACKLASH_M,
    DEFAULT_COUPLING_NM_PER_RAD,
    FAULTS,
    PRESETS,
    REGIMES,
    RIGID_NM_PER_RAD,
    Drive,
    MeshSpec,
    NonlinearOptions,
    NonlinearResult,
    TorsionalModel,
    damaged_role,
    damping_matrix,
    integrate_nonlinear,
    mean_stiffness_matrix,
    natural_frequencies_hz,
    newmark_nr,
    palmgren_coefficient,
    parse_defect,
    scenario_drive,
    simulate_nonlinear,
    torsional_model,
)

__all__ = [
    "DEFAULT_BACKLASH_M",
    "DEFAULT_COUPLING_NM_PER_RAD",
    "FAULTS",
    "PRESETS",
    "REGIMES",
    "RIGID_NM_PER_RAD",
    "Drive",
    "MeshSpec",
    "NonlinearOptions",
    "NonlinearResult",
    "TorsionalModel",
    "damaged_role",
    "damping_matrix",
    "integrate_nonlinear",
    "mean_stiffness_matrix",
    "natural_frequencies_hz",
    "newmark_nr",
    "palmgren_coefficient",
    "parse_defect",
    "scenario_drive",
    "simulate_nonlinear",
    "torsional_model",
]
