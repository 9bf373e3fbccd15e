"""Lumped-parameter models (LPM) of planetary sets and the back-to-back bench.

Entry points: ``simulate(cfg, ...) -> Recording`` (:mod:`epicycle.models.lpm.simulate`),
``modal(cfg) -> Modes`` (:mod:`epicycle.models.lpm.modal`) and ``load_scenario(path)``
(:mod:`epicycle.models.scenario_file`, a TOML ``[scenario]`` table of simulate() arguments).
The families, one sub-package each:

* :mod:`~epicycle.models.tooth`: tooth contact physics (involute geometry, Hertzian contact,
  potential-energy mesh stiffness, cracks and spalls with physical sizes);
* :mod:`~epicycle.models.lpm`: the linear LPM (parameters, matrices for planar / 3d /
  torsional / bench in one code path, mesh stiffness and its ``MeshStiffness`` plug-in protocol,
  stiffness-drop defects, response, modes, the simulated recording and its channels);
* :mod:`~epicycle.models.nonlinear`: the non-linear torsional model;
* :mod:`~epicycle.models.solver`: the gear-agnostic Newmark + Woodbury integrator.

Shared by the families, at this level: ``scenarios`` (speed and load profiles),
``scenario_file`` (the TOML ``[scenario]`` table) and ``sensor`` (transducer models).
"""

from __future__ import annotations

from epicycle.models.lpm.modal import Mode, Modes, modal
from epicycle.models.lpm.simulate import simulate
from epicycle.models.scenario_file import ScenarioSpec, load_scenario

__all__ = ["Mode", "Modes", "ScenarioSpec", "load_scenario", "modal", "simulate"]
