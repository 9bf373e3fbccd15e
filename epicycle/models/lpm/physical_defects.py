"""Physical defect sizes → the LPM's stiffness-drop defects.

The linear LPM represents a damaged tooth by a stiffness drop over part of the damaged pair's
path of contact (:class:`~epicycle.models.lpm.defects.ToothDefect`). This module derives that drop
from a defect with physical sizes (root crack, flank spall, tooth breakage) through the
potential-energy tooth model (:func:`~epicycle.models.tooth.crack_spall.drop_profile`; Chaari et al.
2009, "Analytical modelling of spur gear tooth crack and influence on gear mesh stiffness",
Eur. J. Mech. A 28), so that simulated baselines and detection probabilities refer to defect
sizes an engineer can measure rather than to hand-picked constants:

* the tooth model's drop is a fraction of the *mesh* stiffness, the LPM's ``drop_fraction`` a
  fraction of the damaged *pair's* stiffness (:func:`~epicycle.models.lpm.defects.apply_defects`
  divides it by the pairs in contact), so the profile is first multiplied by the number of
  pairs in contact at each mesh position;
* the pair-drop profile d(u) over the damaged tooth's contact (u ∈ [0, ε] mesh cycles) is
  replaced by its equivalent rectangle, the one with the same integral and the same energy:
  height ``drop_fraction`` = ⟨d²⟩/⟨d⟩ and width ``extent_fraction`` = ⟨d⟩²/⟨d²⟩ (means over
  the contact). The lost stiffness integrated over the contact is kept exactly, and a
  spall's near-total unloading over part of the contact is not diluted by the slight
  section thinning elsewhere (an average over every non-zero position gave 0.34 over 0.79
  of the contact for the study's spall; this rectangle gives about 0.95 over 0.27).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from epicycle.config import GearboxConfig
from epicycle.errors import ModelError
from epicycle.models.lpm.defects import MAX_DROP, ToothDefect, pairs_in_contact
from epicycle.models.tooth.crack_spall import Defect, damaged_role, drop_profile
from epicycle.models.tooth.tooth_stiffness import mesh_stiffnesses

#: LPM defect kind of a damaged member.
KIND_OF_GEAR = {"sun": "sun-crack", "planet": "planet-spall", "ring": "ring-spall"}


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
    pair = np.minimum(drop * pairs_in_contact(u, stiffness.mesh.contact_ratio), 1.0)
    m1, m2 = float(np.mean(pair)), float(np.mean(pair**2))
    if not m1 > 0.0:
        raise ModelError(f"{defect} removes no mesh stiffness: nothing to simulate")
    extent = min(1.0, m1 * m1 / m2)
    lpm = ToothDefect(KIND_OF_GEAR[defect.gear], min(MAX_DROP, m2 / m1), extent, planet=planet)
    return EquivalentDrop(lpm, u, drop, float(drop.max()))
