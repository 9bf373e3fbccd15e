"""The built LPM of a config and the nominal rigid-body motion it is driven along.

:func:`build_model` gathers the parameters, matrices (:mod:`~epicycle.models.lpm.assembly`), contact
ratios and Parker & Lin mesh phasing (Parker & Lin 2004, J. Mech. Des. 126) of a config;
:func:`nominal_motion` turns a :class:`~epicycle.models.scenarios.Scenario` into the angles and
mesh cycles of the rigid-body rotation (kinematic driving, Inalpolat & Kahraman 2009,
J. Sound Vib. 323) on the simulation's time grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from epicycle.config import GearboxConfig
from epicycle.kinematics import GearTrain
from epicycle.models.lpm.assembly import (
    Assembly,
    assemble,
)
from epicycle.models.lpm.mesh import (
    MeshFacts,
    mesh_facts,
    mesh_shifts,
)
from epicycle.models.lpm.params import ModelParams, Variant, model_params
from epicycle.models.scenarios import Scenario

FloatArray = NDArray[np.float64]
DEFAULT_RPM = 1000.0
DEFAULT_REFERENCE_LOAD_NM = 300.0


@dataclass(frozen=True)
class Model:
    """A built model: parameters, matrices, mesh facts and phasing (reusable across runs)."""

    params: ModelParams
    assembly: Assembly
    facts: MeshFacts
    shifts: FloatArray
    train: GearTrain


def build_model(
    cfg: GearboxConfig, *, variant: Variant | None = None, bench: bool | None = None
) -> Model:
    """Parameters, assembly, contact ratios and mesh shifts of ``cfg``."""
    params = model_params(cfg, variant=variant, bench=bench)
    asm = assemble(params)
    facts = mesh_facts(cfg, params)
    return Model(
        params, asm, facts, mesh_shifts(params, asm.meshes, facts), GearTrain.from_config(cfg)
    )


@dataclass(frozen=True)
class Motion:
    """Nominal rigid-body motion on the time grid τ = −dt, 0, dt, … (one sample before t = 0)."""

    times_s: FloatArray
    input_rev: FloatArray
    carrier_rad: FloatArray
    mesh_cycles: FloatArray
    input_accel_rad_s2: FloatArray
    load_nm: FloatArray

    @cached_property
    def carrier_cos(self) -> FloatArray:
        """Cos of the carrier angle (gravity load and stiffness modulation)."""
        return np.asarray(np.cos(self.carrier_rad), dtype=np.float64)

    @cached_property
    def carrier_sin(self) -> FloatArray:
        """Sin of the carrier angle."""
        return np.asarray(np.sin(self.carrier_rad), dtype=np.float64)

    def after(self, n: int) -> Motion:
        """The motion without its first ``n`` samples (views; computed cos/sin are kept)."""
        cut = Motion(
            self.times_s[n:],
            self.input_rev[n:],
            self.carrier_rad[n:],
            self.mesh_cycles[n:],
            self.input_accel_rad_s2[n:],
            self.load_nm[n:],
        )
        for name in ("carrier_cos", "carrier_sin"):
            if name in self.__dict__:  # cached_property stores its value in the instance dict
                cut.__dict__[name] = self.__dict__[name][n:]
        return cut


def nominal_motion(model: Model, scenario: Scenario) -> Motion:
    """Angles, mesh cycles and input acceleration of the scenario's rigid-body motion.

    Angles are zero at t = 0 (the sample nearest to it; the grid may start earlier).
    """
    st = model.train.stage
    w = st.unit_speeds()
    theta = scenario.input_angle_rev()
    theta -= theta[int(np.argmin(np.abs(scenario.times_s)))]
    rel = w["sun"] - w["carrier"]
    cycles = st.sun_teeth * abs(rel) * theta
    carrier = 2 * np.pi * abs(w["carrier"] - w["ring"]) * theta
    # a constant speed has exactly zero gradient: skip it (and ω) for stationary regimes
    steady = scenario.rpm.size < 2 or float(np.ptp(scenario.rpm)) == 0.0
    if steady:
        accel = np.zeros(scenario.rpm.size)
    else:
        accel = np.gradient(2 * np.pi * scenario.rpm / 60.0, scenario.times_s)
    return Motion(scenario.times_s, theta, carrier, cycles, accel, scenario.load_nm)


def default_input_rpm(cfg: GearboxConfig, train: GearTrain) -> float:
    """[operating] rpm_max converted to the input member, else 1000 rpm."""
    op = cfg.operating
    if op is None:
        return DEFAULT_RPM
    shaft = op.shaft or train.stage.input
    return float(op.rpm_max / abs(train.ratio(shaft)))


def reference_load_nm(cfg: GearboxConfig) -> float:
    """Load at which the configured mean mesh stiffness holds: mid [operating] load range."""
    op = cfg.operating
    if op is None or op.load_nm_max <= 0:
        return DEFAULT_REFERENCE_LOAD_NM
    return 0.5 * (op.load_nm_min + op.load_nm_max)
