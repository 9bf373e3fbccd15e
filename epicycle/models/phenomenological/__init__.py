"""Phenomenological planetary vibration model: an independent simulator for validation.

``simulate_phenomenological(cfg, PhenoScenario(...), seed=...)`` → :class:`~epicycle.core.Recording`
(:mod:`.synth`). Independent of the LPM: it shares only kinematics, config and core.
"""

from __future__ import annotations

from epicycle.models.phenomenological.draws import MachineDraw, draw_machine
from epicycle.models.phenomenological.lpm_signature import simulate_lpm_signature
from epicycle.models.phenomenological.scenario import FAULT_ALIASES, PhenoScenario
from epicycle.models.phenomenological.synth import simulate_phenomenological

__all__ = [
    "FAULT_ALIASES",
    "MachineDraw",
    "PhenoScenario",
    "draw_machine",
    "simulate_lpm_signature",
    "simulate_phenomenological",
]
