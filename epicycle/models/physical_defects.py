"""Physical defect sizes → the LPM's stiffness-drop defects.

The linear LPM represents a damaged tooth by a stiffness drop over part of the damaged pair's
path of contact (:class:`~epicycle.models.defects.ToothDefect`). This module derives that drop
from a defect with physical sizes (root crack, flank spall, tooth breakage) through the
potential-energy tooth model (:func:`~epicycle.models.crack_spall.drop_profile`; Chaari et al.
2009, "Analytical modelling of spur gear tooth crack and influence on gear mesh stiffness",
Eur. J. Mech. A 28), so that simulated baselines and detection probabilities refer to defect
sizes an engineer can measure rather than to hand-picked constants:

* ``extent_fraction``: the share of the damaged tooth's contact (u ∈ [0, ε] mesh cycles)
  over which the drop is non-zero;
* ``drop_fraction``: the mean drop over that share (the LPM applies a constant drop over the
  extent, so the mean preserves the lost stiffness integrated over the tooth's contact).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from epicycle.config import GearboxConfig
from epicycle.errors import ModelError
from epicycle.models.crack_spall import Defect, damaged_role, drop_profile
from epicycle.models.defects import MAX_DROP, ToothDefect
from epicycle.models.tooth_stiffness import mesh_stiffnesses

#: LPM defect kind of a damaged member.
KIND_OF_GEAR = {"sun": "sun-crack", "planet": "planet-spall", "ring": "ring-spall"}
#: Drop below which the tooth counts as undamaged at that mesh position.
ACTIVE_DROP = 1e-6


@dataclass(frozen=True)
class EquivalentDrop:
    """The LPM defect equivalent to a physical one, with the profile it was derived from."""

    defect: ToothDefect
    mesh_cycles: np.ndarray
    drop: np.ndarray
    peak_drop: float


def equivalent_drop(
    defect: Defect, cfg: GearboxConfig, *, load_n: float, planet: int = 0
) -> EquivalentDrop:
    """The :class:`ToothDefect` whose stiffness loss equals ``defect``'s at mesh force ``load_n``.

    Parameters
    ----------
    defect : RootCrack, Spall or ToothBreakage
        Physical defect; its ``gear`` names the damaged member.
    cfg : GearboxConfig
        Config with ``[gearbox.geometry]`` (the tooth model needs it).
    load_n : float
        Mean mesh force, N, at which load sharing is evaluated.
    planet : int
        0-based planet index for a planet defect.

    Raises
    ------
    ModelError
        Without ``[gearbox.geometry]``, or when the defect removes no stiffness.
    """
    sun_planet, ring_planet = mesh_stiffnesses(cfg)
    mesh_name: Literal["sun_planet", "ring_planet"] = (
        "ring_planet" if defect.gear == "ring" else "sun_planet"
    )
    stiffness = ring_planet if mesh_name == "ring_planet" else sun_planet
    role = damaged_role(defect, mesh_name)
    if role is None:
        raise ModelError(f"defect on {defect.gear!r} does not act on the {mesh_name} mesh")
    u, drop = drop_profile(defect, stiffness, load_n, role=role)
    active = drop > ACTIVE_DROP
    if not active.any():
        raise ModelError(f"{defect} removes no mesh stiffness: nothing to simulate")
    extent = float(active.mean())
    mean_drop = float(min(MAX_DROP, drop[active].mean()))
    lpm = ToothDefect(KIND_OF_GEAR[defect.gear], mean_drop, extent, planet=planet)
    return EquivalentDrop(lpm, u, drop, float(drop.max()))
