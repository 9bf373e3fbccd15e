"""Lumped-parameter models (LPM) of planetary sets and the back-to-back bench.

Entry points: ``simulate(cfg, ...) -> Recording`` (:mod:`epicycle.models.simulate`),
``modal(cfg) -> Modes`` (:mod:`epicycle.models.modal`) and ``load_scenario(path)``
(:mod:`epicycle.models.scenario_file`, a TOML ``[scenario]`` table of simulate() arguments).
The pieces: ``params`` (config → SI), ``assembly`` (M, K, mesh columns; planar / 3d /
torsional / bench in one code path), ``mesh`` (time-varying stiffness and the
``MeshStiffness`` plug-in protocol), ``defects``, ``scenarios`` (speed and load profiles),
``lpm_model`` (built model, nominal motion), ``stiffness_grid`` (mesh stiffness on the time
grid), ``response`` (system matrices, pre-roll, integration), ``integrate`` and ``kernels``
(Newmark + Woodbury, gear-agnostic), ``sensor`` and ``channels`` (transducers); the
non-linear torsional model in ``torsional`` and ``nonlinear``.
"""

from __future__ import annotations

from epicycle.models.modal import Mode, Modes, modal
from epicycle.models.scenario_file import ScenarioSpec, load_scenario
from epicycle.models.simulate import simulate

__all__ = ["Mode", "Modes", "ScenarioSpec", "load_scenario", "modal", "simulate"]
