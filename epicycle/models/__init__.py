"""Lumped-parameter models (LPM) of planetary sets and the back-to-back bench.

Entry points: ``simulate(cfg, ...) -> Recording`` (:mod:`epicycle.models.simulate`) and
``modal(cfg) -> Modes`` (:mod:`epicycle.models.modal`). The pieces: ``params`` (config → SI),
``assembly`` (M, K, mesh columns; planar / 3d / torsional / bench in one code path), ``mesh``
(time-varying stiffness and the ``MeshStiffness`` plug-in protocol), ``defects``,
``integrate`` (Newmark + Woodbury, gear-agnostic), ``scenarios``, ``sensor``.
"""

from __future__ import annotations

from epicycle.models.modal import Mode, Modes, modal
from epicycle.models.simulate import simulate

__all__ = ["Mode", "Modes", "modal", "simulate"]
