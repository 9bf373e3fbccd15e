"""``simulate``: LPM of the configured gearbox → a :class:`~epicycle.core.Recording`.

Kinematic driving (e.g. Inalpolat & Kahraman 2009, J. Sound Vib. 323): the nominal rigid-body
rotation of the train follows the regime's input speed; the LPM integrates the elastic
deflections about it in the carrier frame, with every mesh's stiffness evaluated at its actual
mesh position x_j = c(t) + s_j (c: mesh cycles of the nominal rotation, s_j: Parker & Lin
phasing) and its load. Loads enter as external torques (static load path through the meshes,
see :func:`static_load_shape`), the weight of every body as a force rotating at −Ω_c in the
carrier frame, the carrier weight also as the study's mesh-stiffness modulation at f_c
(:func:`carrier_gravity_factor`, the carrier-order sidebands of SPEC §6), and speed changes
as the input torque that accelerates the rigid-body motion.
Damping is Rayleigh from the two target ratios of ``[lpm.damping]``; the optional gyroscopic
and centripetal terms use the mean carrier speed. The integration starts from the static
deflection ≈ 5 time constants of the lowest mode before t = 0 (:func:`preroll_samples`), so
the recording holds no start transient.

The recording holds one acceleration channel per configured ``[[sensors]]`` entry (ring
tangential acceleration, :mod:`epicycle.models.sensor`; the sensor sits at ``angle_deg`` in the
carrier frame at the recording's first tacho pulse, :func:`angle_origin_rad`, as the pipeline
reads it), the tacho pulse channel exactly as
``[tacho]`` configures it, and a ``torque`` channel (sun-shaft torque from the sun meshes of the
instrumented set).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording, SensorInfo
from epicycle.errors import ConfigError
from epicycle.kinematics import GearTrain
from epicycle.models.assembly import (
    GRAVITY_M_PER_S2,
    Assembly,
    MeshInfo,
    assemble,
    mesh_force_per_nm,
)
from epicycle.models.defects import ToothDefect, apply_defects, defect_table, defects_for
from epicycle.models.integrate import NewmarkSystem, Response, newmark, rayleigh, small_blas
from epicycle.models.mesh import (
    MeshFacts,
    MeshStiffness,
    build_laws,
    mesh_facts,
    mesh_shifts,
    square_wave_grid,
)
from epicycle.models.modal import modes_of
from epicycle.models.params import ModelParams, SetParams, Variant, model_params
from epicycle.models.scenarios import Scenario, build_scenario
from epicycle.models.sensor import (
    add_noise,
    first_edge_index,
    ring_sensor_channel,
    tacho_pulses,
)

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]

#: Load levels used to interpolate a stiffness law under a varying load.
LOAD_LEVELS = 9
#: Sub-samples per step to average a law without an exact ``step_average``.
SUBSAMPLES = 4
#: Highest Rayleigh target frequency as a fraction of the sample rate.
DAMPING_HIGH_FRACTION = 0.25
DEFAULT_RPM = 1000.0
DEFAULT_REFERENCE_LOAD_NM = 300.0
#: Pre-roll before t = 0: time constants of the lowest mode, and its cap (s).
PREROLL_TIME_CONSTANTS = 5.0
#: Samples per mesh cycle to average a law's mean stiffness.
MEAN_SAMPLES = 720
MAX_PREROLL_S = 0.5
#: Cap of the carrier-gravity stiffness modulation (near-zero load).
MAX_GRAVITY_MODULATION = 0.2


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
        """cos of the carrier angle (gravity load and stiffness modulation)."""
        return np.asarray(np.cos(self.carrier_rad), dtype=np.float64)

    @cached_property
    def carrier_sin(self) -> FloatArray:
        """sin of the carrier angle."""
        return np.asarray(np.sin(self.carrier_rad), dtype=np.float64)


def nominal_motion(model: Model, scenario: Scenario) -> Motion:
    """Angles, mesh cycles and input acceleration of the scenario's rigid-body motion.

    Angles are zero at t = 0 (the sample nearest to it; the grid may start earlier).
    """
    st = model.train.stage
    w = st.unit_speeds()
    theta = scenario.input_angle_rev()
    theta = theta - theta[int(np.argmin(np.abs(scenario.times_s)))]
    rel = w["sun"] - w["carrier"]
    cycles = st.sun_teeth * abs(rel) * theta
    carrier = 2 * np.pi * abs(w["carrier"] - w["ring"]) * theta
    omega = 2 * np.pi * scenario.rpm / 60.0
    steady = omega.size < 2 or float(np.ptp(omega)) == 0.0  # exactly zero: skip the gradient
    accel = np.zeros(omega.size) if steady else np.gradient(omega, scenario.times_s)
    return Motion(scenario.times_s, theta, carrier, cycles, accel, scenario.load_nm)


def _evaluate(law: MeshStiffness, x: FloatArray, dx: FloatArray, load_n: float) -> FloatArray:
    """Law averaged over each step (exact for the built-in laws, 4 sub-samples otherwise)."""
    average = getattr(law, "step_average", None)
    if average is not None:
        return np.asarray(average(x - 0.5 * dx, x + 0.5 * dx, load_n), dtype=float)
    offsets = (np.arange(SUBSAMPLES) + 0.5) / SUBSAMPLES - 0.5
    return np.mean([np.asarray(law(x + o * dx, load_n), dtype=float) for o in offsets], axis=0)


def load_interpolation(load_n: FloatArray) -> tuple[FloatArray, NDArray[np.int_], FloatArray]:
    """Load levels (N), level index and fraction of each sample (empty for a constant load).

    A law is evaluated at :data:`LOAD_LEVELS` loads spanning the range and interpolated
    linearly in between.
    """
    lo, hi = float(load_n.min()), float(load_n.max())
    if hi - lo <= 1e-9 * max(hi, 1.0):
        return np.array([lo]), np.zeros(0, dtype=np.int64), np.zeros(0)
    levels = np.linspace(lo, hi, LOAD_LEVELS)
    pos = (load_n - lo) / (hi - lo) * (LOAD_LEVELS - 1)
    i = np.clip(np.floor(pos).astype(np.int64), 0, LOAD_LEVELS - 2)
    return levels, i, pos - i


def _law_at_loads(
    law: MeshStiffness, x: FloatArray, dx: FloatArray, load_n: FloatArray
) -> FloatArray:
    """k(x, F(t)) for any law: one call for a constant load, else linear in load levels."""
    levels, i, frac = load_interpolation(load_n)
    if i.size == 0:
        return _evaluate(law, x, dx, float(levels[0]))
    out = np.zeros_like(x)
    for level in range(LOAD_LEVELS - 1):
        sel = i == level
        if np.any(sel):
            k0 = _evaluate(law, x[sel], dx[sel], float(levels[level]))
            k1 = _evaluate(law, x[sel], dx[sel], float(levels[level + 1]))
            out[sel] = (1 - frac[sel]) * k0 + frac[sel] * k1
    return out


def carrier_gravity_factor(model: Model, motion: Motion) -> FloatArray:
    """1 + ε_g·cos θ_c with ε_g = m_c·g/(N·F_m): the carrier weight modulates every mesh.

    The study's form (SPEC §3, "carrier gravity modulates mesh stiffness at f_c"): a function
    of the carrier angle common to all planets, hence lines at every carrier order; relative to
    the mesh load, so it is strongest at light load (the study's 100 N·m case).
    """
    s = model.params.sets[model.params.sensor_set]
    force = np.maximum(motion.load_nm * mesh_force_per_nm(model.params), 1e-9)
    eps = s.carrier.mass_kg * GRAVITY_M_PER_S2 / (s.n_planets * force)
    return np.asarray(
        1.0 + np.minimum(eps, MAX_GRAVITY_MODULATION) * motion.carrier_cos, dtype=float
    )


def _contact_ratio(model: Model, law: MeshStiffness, mesh: MeshInfo, force_n: float) -> float:
    """The law's loaded contact ratio when it has one, else the geometric one."""
    method = getattr(law, "contact_ratio", None)
    if method is not None:
        return float(method(force_n))
    facts = model.facts
    return facts.contact_ratio_sun if mesh.kind == "sun" else facts.contact_ratio_ring


def mesh_stiffness(
    model: Model,
    motion: Motion,
    laws: dict[tuple[int, str], MeshStiffness],
    defects: tuple[ToothDefect, ...],
    *,
    gravity: bool = True,
    use_compiled: bool = True,
) -> FloatArray:
    """Spring stiffness of every V column on the motion's grid (samples × m), N/m.

    One compiled pass over all meshes for the built-in square wave
    (:func:`~epicycle.models.mesh.square_wave_grid`), else (other laws, no numba,
    ``use_compiled=False``) each law evaluated with numpy; both give the same values.
    """
    force = motion.load_nm * mesh_force_per_nm(model.params)
    mean_force = float(np.mean(force))
    asm = model.assembly
    mesh_laws = [laws[(m.set_index, m.kind)] for m in asm.meshes]
    factor = carrier_gravity_factor(model, motion) if gravity else None
    tables, contact = [], np.zeros(len(asm.meshes))
    for j, mesh in enumerate(asm.meshes):
        contact[j] = _contact_ratio(model, mesh_laws[j], mesh, mean_force)
        tables.append(
            defect_table(_defects_of(model, mesh, defects), mesh, _set(model, mesh), contact[j])
        )
    if use_compiled:
        fast = square_wave_grid(
            mesh_laws, motion.mesh_cycles, model.shifts, load_interpolation(force), tables,
            contact, np.ones(force.size) if factor is None else factor,
            (asm.column_mesh, asm.column_scale),
        )  # fmt: skip
        if fast is not None:
            return fast
    dx = np.gradient(motion.mesh_cycles)
    out = np.empty((motion.mesh_cycles.size, asm.V.shape[1]))
    for j, mesh in enumerate(asm.meshes):
        x = motion.mesh_cycles + model.shifts[j]
        k = _law_at_loads(mesh_laws[j], x, dx, force)
        mine = _defects_of(model, mesh, defects)
        k = apply_defects(k, x, mesh, _set(model, mesh), mine, float(contact[j]))
        if factor is not None:
            k = k * factor
        for col in np.flatnonzero(asm.column_mesh == j):
            out[:, col] = k * asm.column_scale[col]
    return out


def _set(model: Model, mesh: MeshInfo) -> SetParams:
    """Parameters of the mesh's planetary set."""
    return model.params.sets[mesh.set_index]


def _defects_of(
    model: Model, mesh: MeshInfo, defects: tuple[ToothDefect, ...]
) -> tuple[ToothDefect, ...]:
    """The defects of the mesh's set (set index −1: the last set)."""
    n_sets = len(model.params.sets)
    return tuple(d for d in defects if d.set_index % n_sets == mesh.set_index)


def static_load_shape(asm: Assembly, K: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Static deflection q_s and equivalent force K·q_s of 1 N·m of load.

    q_s solves (K − K_excluded)·q = F_load in the least-squares sense (the rigid-body rotation
    has no stiffness); the excluded springs (the test ring's load arm) carry no static load,
    so the full model is loaded by F = K·q_s, which is balanced (no rigid-body acceleration).
    """
    q_s = np.linalg.lstsq(K - asm.K_static_excluded, asm.load_force, rcond=None)[0]
    return np.asarray(q_s, dtype=np.float64), np.asarray(K @ q_s, dtype=np.float64)


def drive_shape(model: Model, K: FloatArray) -> FloatArray:
    """Force per unit input angular acceleration (rad/s²) on the elastic coordinates.

    With the rigid-body motion φ·θ_in prescribed, the input member receives the torque that
    accelerates it, T = φᵀMφ·θ̈/(φᵀe_in), and every body the inertial force −Mφ·θ̈; the sum
    is orthogonal to the rigid-body mode. Zero unless there is exactly one rigid-body mode.
    """
    asm = model.assembly
    lam, phi = scipy.linalg.eigh(0.5 * (K + K.T), asm.M)
    rigid = lam < 1e-9 * lam.max()
    if rigid.sum() != 1:
        return np.zeros(asm.n_dof)
    mode = phi[:, rigid][:, 0]
    s = model.params.sets[-1]
    member = model.params.input
    e_in = asm.row(f"{s.name}.{member}.u") / getattr(s, member).radius_m
    scale = getattr(s, member).radius_m / float(asm.row(f"{s.name}.{member}.u") @ mode)
    mode = mode * scale  # per radian of input rotation
    torque = float(mode @ asm.M @ mode) / float(mode @ e_in)
    return np.asarray(e_in * torque - asm.M @ mode, dtype=float)


def _damping_targets(model: Model, K: FloatArray, fs_hz: float) -> tuple[float, float]:
    low, high = model.params.damping_frequencies_hz
    if low is not None and high is not None:
        return low, high
    freqs = modes_of(model.assembly, K).frequencies_hz()
    below = [f for f in freqs if f <= DAMPING_HIGH_FRACTION * fs_hz] or freqs[:1]
    return (low or freqs[0], high or below[-1])


def system_matrices(
    model: Model, scenario: Scenario, fs_hz: float
) -> tuple[NewmarkSystem, FloatArray]:
    """Newmark system (M, C, K0, V, k̄) and the effective mean stiffness K0."""
    asm = model.assembly
    K = asm.K_mean
    C_extra = np.zeros_like(K)
    if model.params.gyroscopic:
        w = model.train.stage.unit_speeds()
        omega_c = 2 * np.pi * abs(w["carrier"] - w["ring"]) * float(np.mean(scenario.rpm)) / 60
        K = K - omega_c**2 * asm.K_omega
        C_extra = omega_c * asm.G
    targets = _damping_targets(model, K, fs_hz)
    C = rayleigh(asm.M, K, model.params.damping_ratios, targets) + C_extra
    return NewmarkSystem(asm.M, C, K, asm.V, asm.k_mean), K


def _output_rows(model: Model) -> tuple[list[MeshInfo], FloatArray, FloatArray]:
    """Sensor-set meshes, their deflection rows, and the ring x, y, u acceleration rows."""
    asm = model.assembly
    idx = model.params.sensor_set
    meshes = [m for m in asm.meshes if m.set_index == idx]
    disp = np.vstack([asm.V[:, m.column] for m in meshes])
    name = model.params.sets[idx].name
    acc = np.vstack([asm.row(f"{name}.ring.{slot}") for slot in ("x", "y", "u")])
    return meshes, disp, acc


def run_model(
    model: Model,
    motion: Motion,
    k_grid: FloatArray,
    system: NewmarkSystem,
    K: FloatArray,
    *,
    gravity: bool = True,
) -> tuple[Response, list[MeshInfo]]:
    """Integrate the elastic response on the motion grid (outputs at τ = 0, dt, …)."""
    asm = model.assembly
    dt = float(motion.times_s[2] - motion.times_s[1])
    q_unit, f_load = static_load_shape(asm, K)
    g_on = 1.0 if gravity else 0.0
    shapes = np.column_stack(
        [f_load, g_on * asm.gravity_sin, g_on * asm.gravity_cos, drive_shape(model, K)]
    )
    gains = np.column_stack(
        [
            motion.load_nm,
            motion.carrier_sin,
            motion.carrier_cos,
            motion.input_accel_rad_s2,
        ]
    )

    g0 = gains[0]
    q0 = q_unit * g0[0]
    if gravity:
        q0 = q0 + np.linalg.lstsq(K, shapes[:, 1:3] @ g0[1:3], rcond=None)[0]
    meshes, disp_rows, acc_rows = _output_rows(model)
    resp = newmark(
        system,
        dt_s=dt,
        n_steps=motion.times_s.size - 1,
        q0=q0,
        v0=np.zeros(asm.n_dof),
        stiffness=k_grid[1:],
        force_shapes=shapes,
        force_gains=gains,
        disp_outputs=disp_rows,
        acc_outputs=acc_rows,
    )
    return resp, meshes


def with_law_means(
    model: Model, laws: dict[tuple[int, str], MeshStiffness], force_n: float
) -> Model:
    """``model`` whose mean mesh stiffness k̄ (in K0) is each law's mean over a cycle at ``force_n``.

    K0 is the matrix factorised once by the integrator and the one damping, static load and
    pre-roll use; the time variation around it is exact whatever k̄ is, but a k̄ close to the
    law's mean keeps the Rayleigh damping and the static start consistent with the law.
    """
    asm = model.assembly
    cycle = (np.arange(MEAN_SAMPLES) + 0.5) / MEAN_SAMPLES
    k_mean = asm.k_mean.copy()
    for j, mesh in enumerate(asm.meshes):
        law = laws[(mesh.set_index, mesh.kind)]
        mean = float(np.mean(law(cycle, force_n)))
        for col in np.flatnonzero(asm.column_mesh == j):
            k_mean[col] = mean * asm.column_scale[col]
    return replace(model, assembly=replace(asm, k_mean=k_mean))


def preroll_samples(model: Model, K: FloatArray, fs_hz: float) -> int:
    """Samples integrated before t = 0 so that the start transient has decayed (5 time constants).

    τ = 1/(ζ·ω₁) of the lowest elastic mode with the lower target damping ratio; at most
    :data:`MAX_PREROLL_S`.
    """
    lam = scipy.linalg.eigvalsh(0.5 * (K + K.T), model.assembly.M)
    elastic = lam[lam > 1e-9 * lam.max()]
    zeta = model.params.damping_ratios[0]
    if elastic.size == 0 or zeta <= 0:
        return round(MAX_PREROLL_S * fs_hz)
    tau = 1.0 / (zeta * math.sqrt(float(elastic[0])))
    return round(min(PREROLL_TIME_CONSTANTS * tau, MAX_PREROLL_S) * fs_hz)


def with_preroll(scenario: Scenario, n_pre: int) -> Scenario:
    """The scenario preceded by ``n_pre`` samples at its initial speed and load."""
    if n_pre == 0:
        return scenario
    dt = float(scenario.times_s[1] - scenario.times_s[0])
    before = scenario.times_s[0] - dt * np.arange(n_pre, 0, -1)
    return Scenario(
        scenario.regime,
        np.concatenate((before, scenario.times_s)),
        np.concatenate((np.full(n_pre, scenario.rpm[0]), scenario.rpm)),
        np.concatenate((np.full(n_pre, scenario.load_nm[0]), scenario.load_nm)),
    )


def _drop_preroll(
    motion: Motion, k_grid: FloatArray, resp: Response, n_pre: int
) -> tuple[Motion, FloatArray, Response]:
    """Motion, stiffness and response without the first ``n_pre`` samples."""
    if n_pre == 0:
        return motion, k_grid, resp
    cut = Motion(
        motion.times_s[n_pre:],
        motion.input_rev[n_pre:],
        motion.carrier_rad[n_pre:],
        motion.mesh_cycles[n_pre:],
        motion.input_accel_rad_s2[n_pre:],
        motion.load_nm[n_pre:],
    )
    kept = Response(
        resp.times_s[n_pre:] - n_pre * float(resp.times_s[0]),
        resp.displacement[n_pre:],
        resp.acceleration[n_pre:],
        resp.stiffness[n_pre:],
    )
    return cut, k_grid[n_pre:], kept


def _check_inputs(duration_s: float, fs_hz: float, severity: float) -> int:
    for key, value in (("duration_s", duration_s), ("fs_hz", fs_hz)):
        if not math.isfinite(value) or value <= 0:
            raise ConfigError(key, f"must be a positive number, got {value}")
    if not math.isfinite(severity) or severity < 0:
        raise ConfigError("severity", f"must be a non-negative number, got {severity}")
    n = round(duration_s * fs_hz)
    if n < 16:
        raise ConfigError("duration_s", f"{duration_s} s at {fs_hz} Hz gives fewer than 16 samples")
    return int(n)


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


def _sensor_channels(
    cfg: GearboxConfig,
    model: Model,
    K: FloatArray,
    motion: Motion,
    resp: Response,
    meshes: list[MeshInfo],
    k_grid: FloatArray,
    rng: np.random.Generator,
    noise_snr_db: float | None,
    origin_rad: float = 0.0,
) -> list[Channel]:
    """Ring accelerometer channels (m/s²) of every configured sensor.

    ``angle_deg`` is the sensor's angle in the carrier frame at the angle origin (ARCHITECTURE:
    the first tacho pulse of the recording), where the nominal carrier angle is
    ``origin_rad`` (:func:`angle_origin_rad`); the sensor is fixed on the ring.
    """
    s = model.params.sets[model.params.sensor_set]
    asm = model.assembly
    fs = 1.0 / float(motion.times_s[2] - motion.times_s[1])
    ring = [(j, m) for j, m in enumerate(meshes) if m.kind == "ring"]
    stiffness, deflection = _mesh_columns(k_grid, resp, ring)
    # the quasi-static mesh force of the load (its sign follows the loaded flank)
    q_unit = static_load_shape(asm, K)[0]
    per_nm = np.array([asm.k_mean[m.column] * float(asm.V[:, m.column] @ q_unit) for _, m in ring])
    planets = np.array([m.planet_angle_rad for _, m in ring])
    carrier = motion.carrier_rad[1:] - origin_rad  # carrier angle from the angle origin
    out = []
    for sensor in cfg.sensors:
        angle = math.radians(sensor.angle_deg or 0.0)
        acc = ring_sensor_channel(
            stiffness, deflection, motion.load_nm[1:], per_nm, planets, carrier, angle,
            s.ring.mass_kg, s.ring_pressure_angle_rad, resp.acceleration,
        )  # fmt: skip
        sens = None
        if sensor.sensitivity_mv_per_g is not None:
            sens = sensor.sensitivity_mv_per_g * 1e-3 / 9.80665
        info = SensorInfo(sensor.location, sensor.direction, sensor.angle_deg, sens)
        samples = add_noise(acc, noise_snr_db, rng)
        out.append(Channel(sensor.channel, samples, fs, "acceleration", "m/s^2", sensor=info))
    return out


def _tacho_revs_per_input_rev(model: Model, shaft: str) -> float:
    """Revolutions of the tacho ``shaft`` per input revolution (planet: relative to the carrier)."""
    if shaft == "planet":
        return abs(model.train.ratio("planet") - model.train.ratio("carrier"))
    return abs(model.train.ratio(shaft))


def angle_origin_rad(cfg: GearboxConfig, model: Model, motion: Motion, tacho: Channel) -> float:
    """Nominal carrier angle (rad) at the recording's angle origin: its first tacho pulse.

    The pipeline sets carrier angle 0 at the first detected tacho edge (at the first whole
    revolution of the wheel after it for a missing-tooth wheel whose gap lies in the record;
    :func:`epicycle.pipeline.speed.profile_from_edges`), and ARCHITECTURE measures
    ``[[sensors]] angle_deg`` from there. A record starting inside a pulse has its first edge
    one band later, so the origin is taken from the pulses actually recorded
    (:func:`~epicycle.models.sensor.first_edge_index`). 0 when the record holds no edge.
    """
    tc = cfg.tacho
    if tc is None:
        return 0.0
    idx = first_edge_index(tacho.samples, tc.edge)
    if idx is None:
        log.warning("simulated tacho %r holds no pulse edge: angle origin at t = 0", tc.channel)
        return 0.0
    input_rev = np.interp(idx, np.arange(motion.input_rev.size - 1), motion.input_rev[1:])
    per_input = _tacho_revs_per_input_rev(model, tc.shaft)
    shaft_rev = per_input * float(input_rev)
    if tc.missing_pulses and math.ceil(shaft_rev - 1e-9) <= per_input * motion.input_rev[-1]:
        shaft_rev = float(math.ceil(shaft_rev - 1e-9))  # index mark: band 0 of the wheel
    w = model.train.stage.unit_speeds()
    return 2 * math.pi * abs(w["carrier"] - w["ring"]) * shaft_rev / per_input


def _tacho_channel(
    cfg: GearboxConfig, model: Model, motion: Motion, joint_error_rev: float
) -> list[Channel]:
    """The ``[tacho]`` pulse channel (V) on its configured shaft, or nothing."""
    if cfg.tacho is None:
        return []
    tc = cfg.tacho
    fs = 1.0 / float(motion.times_s[2] - motion.times_s[1])
    ratio = _tacho_revs_per_input_rev(model, tc.shaft)
    try:
        pulses = tacho_pulses(
            ratio * motion.input_rev[1:],
            tc.pulses_per_rev,
            joint_error_rev=joint_error_rev,
            missing_pulses=tc.missing_pulses,
            edge=tc.edge,
        )
    except ValueError as err:
        raise ConfigError("tacho_joint_error_rev", str(err)) from err
    return [Channel(tc.channel, pulses, fs, "tacho", "V")]


def _torque_channel(
    model: Model, motion: Motion, resp: Response, meshes: list[MeshInfo], k_grid: FloatArray
) -> Channel:
    """Sun-shaft torque (N·m) from the sun-mesh forces of the instrumented set."""
    s = model.params.sets[model.params.sensor_set]
    fs = 1.0 / float(motion.times_s[2] - motion.times_s[1])
    sun = [(j, m) for j, m in enumerate(meshes) if m.kind == "sun"]
    stiffness, deflection = _mesh_columns(k_grid, resp, sun)
    force = np.einsum("ij,ij->i", stiffness, deflection)
    return Channel("torque", force * s.sun.radius_m, fs, "torque", "N*m")


def _mesh_columns(
    k_grid: FloatArray, resp: Response, meshes: list[tuple[int, MeshInfo]]
) -> tuple[FloatArray, FloatArray]:
    """Stiffness and deflection (samples × meshes) of (output row, mesh) pairs, N/m and m.

    Views, not copies, when the columns and rows are evenly spaced (the assembly's order).
    """
    cols = [m.column for _, m in meshes]
    rows = [j for j, _ in meshes]
    return _take(k_grid[1:], cols), _take(resp.displacement, rows)


def _take(a: FloatArray, idx: list[int]) -> FloatArray:
    """``a[:, idx]``, as a strided view for an arithmetic progression of ``idx``."""
    if not idx:
        return a[:, idx]
    step = idx[1] - idx[0] if len(idx) > 1 else 1
    if step > 0 and idx == list(range(idx[0], idx[-1] + 1, step)):
        return a[:, idx[0] : idx[-1] + 1 : step]
    return a[:, idx]


def simulate(
    cfg: GearboxConfig,
    *,
    regime: str = "stationary",
    fault: str = "none",
    severity: float = 1.0,
    speed_rpm: float | None = None,
    rpm_from: float | None = None,
    rpm_to: float | None = None,
    load_nm: float = 300.0,
    duration_s: float = 10.0,
    fs_hz: float = 20480.0,
    seed: int | None = None,
    noise_snr_db: float | None = None,
    tacho_joint_error_rev: float = 0.0,
    variant: Variant | None = None,
    bench: bool | None = None,
    smooth_harmonics: int | None = None,
    gravity: bool = True,
    laws: dict[tuple[int, str], MeshStiffness] | None = None,
    defects: tuple[ToothDefect, ...] | None = None,
) -> Recording:
    """Simulate a recording of the configured gearbox with the LPM (module docstring).

    Parameters
    ----------
    cfg : GearboxConfig
        Config with ``[gearbox]``; ``[lpm]`` optional (documented default model).
    regime : str
        ``stationary``, ``run-up``, ``run-down``, ``variable-load``, ``variable-speed``.
    fault : str
        ``none``, ``planet-spall``, ``sun-crack``, ``ring-spall``, ``planet-spall+sun-crack``.
    severity : float
        Defect size relative to the study's defects (scales the stiffness drop).
    speed_rpm, rpm_from, rpm_to : float, optional
        Input-member speed (stationary/variable load) or ramp/saw-tooth limits, rpm.
    load_nm : float
        Torque on the fixed member (the study's load arm), N·m.
    duration_s, fs_hz : float
        Length (s) and sample rate = integration rate (Hz).
    seed : int, optional
        Seed of the measurement noise.
    noise_snr_db : float, optional
        Measurement noise on the accelerometers (none by default).
    tacho_joint_error_rev : float
        Shift of the tape-joint band, revolutions of the tacho shaft.
    variant, bench : optional
        Override ``[lpm] dof`` and the use of ``[lpm.bench]``.
    smooth_harmonics : int, optional
        Use the Fourier-series stiffness with this many harmonics instead of the square wave.
    gravity : bool
        Include the bodies' weight (carrier-order sidebands).
    laws : dict, optional
        Mesh stiffness laws per (set index, ``"sun"``/``"ring"``), e.g. tooth-level models.
    defects : tuple of ToothDefect, optional
        Explicit defects (replace ``fault``/``severity``).

    Returns
    -------
    Recording
        Accelerometer channels, tacho, ``torque``; ``metadata`` holds the parameters.
    """
    n = _check_inputs(duration_s, fs_hz, severity)
    with small_blas():
        return _simulate(
            cfg, n, regime=regime, fault=fault, severity=severity, speed_rpm=speed_rpm,
            rpm_from=rpm_from, rpm_to=rpm_to, load_nm=load_nm, fs_hz=fs_hz, seed=seed,
            noise_snr_db=noise_snr_db, tacho_joint_error_rev=tacho_joint_error_rev,
            variant=variant, bench=bench, smooth_harmonics=smooth_harmonics, gravity=gravity,
            laws=laws, defects=defects,
        )  # fmt: skip


def _simulate(
    cfg: GearboxConfig,
    n: int,
    *,
    regime: str,
    fault: str,
    severity: float,
    speed_rpm: float | None,
    rpm_from: float | None,
    rpm_to: float | None,
    load_nm: float,
    fs_hz: float,
    seed: int | None,
    noise_snr_db: float | None,
    tacho_joint_error_rev: float,
    variant: Variant | None,
    bench: bool | None,
    smooth_harmonics: int | None,
    gravity: bool,
    laws: dict[tuple[int, str], MeshStiffness] | None,
    defects: tuple[ToothDefect, ...] | None,
) -> Recording:
    """:func:`simulate` after argument checks (``n`` samples)."""
    duration_s = n / fs_hz
    model = build_model(cfg, variant=variant, bench=bench)
    dt = 1.0 / fs_hz
    grid = np.asarray(dt * (np.arange(n + 1) - 1.0), dtype=np.float64)
    scenario = build_scenario(
        regime,
        grid,
        speed_rpm=speed_rpm,
        rpm_from=rpm_from,
        rpm_to=rpm_to,
        load_nm=load_nm,
        default_rpm=default_input_rpm(cfg, model.train),
    )
    ref_force = reference_load_nm(cfg) * mesh_force_per_nm(model.params)
    built: dict[tuple[int, str], MeshStiffness] = dict(
        build_laws(model.params, model.facts, ref_force, harmonics=smooth_harmonics)
    )
    laws = {**built, **(laws or {})}
    mean_force = float(np.mean(scenario.load_nm)) * mesh_force_per_nm(model.params)
    model = with_law_means(model, laws, mean_force)
    system, K = system_matrices(model, scenario, fs_hz)
    n_pre = preroll_samples(model, K, fs_hz)
    motion = nominal_motion(model, with_preroll(scenario, n_pre))
    _warn_aliasing(motion, fs_hz)
    chosen = defects_for(fault, severity) if defects is None else defects
    k_grid = mesh_stiffness(model, motion, laws, chosen, gravity=gravity)
    resp, meshes = run_model(model, motion, k_grid, system, K, gravity=gravity)
    motion, k_grid, resp = _drop_preroll(motion, k_grid, resp, n_pre)
    rng = np.random.default_rng(seed)
    tacho = _tacho_channel(cfg, model, motion, tacho_joint_error_rev)
    origin = angle_origin_rad(cfg, model, motion, tacho[0]) if tacho else 0.0
    channels = _sensor_channels(
        cfg, model, K, motion, resp, meshes, k_grid, rng, noise_snr_db, origin
    )
    channels += tacho
    channels.append(_torque_channel(model, motion, resp, meshes, k_grid))
    meta = _metadata(
        cfg,
        model,
        locals_=dict(
            regime=regime,
            fault=fault,
            severity=severity,
            speed_rpm=speed_rpm,
            rpm_from=rpm_from,
            rpm_to=rpm_to,
            load_nm=load_nm,
            duration_s=duration_s,
            fs_hz=fs_hz,
            seed=seed,
            noise_snr_db=noise_snr_db,
            tacho_joint_error_rev=tacho_joint_error_rev,
            smooth_harmonics=smooth_harmonics,
            gravity=gravity,
        ),
    )
    meta["preroll_s"] = n_pre / fs_hz
    meta["angle_origin_carrier_deg"] = math.degrees(origin)
    meta["rpm_min"] = float(scenario.rpm.min())
    meta["rpm_max"] = float(scenario.rpm.max())
    return Recording(channels, source="epicycle.models.simulate", metadata=meta)


def _warn_aliasing(motion: Motion, fs_hz: float) -> None:
    """Log when the mesh frequency exceeds fs/8: its square-wave harmonics alias strongly."""
    fm = float(np.max(np.diff(motion.mesh_cycles), initial=0.0)) * fs_hz
    if fm > fs_hz / 8:
        log.warning(
            "fs_hz = %g Hz gives only %.1f samples per mesh cycle (GMF up to %.1f Hz): "
            "raise fs_hz or use smooth_harmonics", fs_hz, fs_hz / fm, fm,
        )  # fmt: skip


def _metadata(cfg: GearboxConfig, model: Model, locals_: dict[str, Any]) -> dict[str, Any]:
    p = model.params
    return {
        "simulation": "epicycle LPM",
        **locals_,
        "variant": p.variant,
        "bench": p.bench,
        "dof": model.assembly.n_dof,
        "contact_ratio_sun": model.facts.contact_ratio_sun,
        "contact_ratio_ring": model.facts.contact_ratio_ring,
        "contact_ratio_source": model.facts.source,
        "default_lpm": p.defaults_used,
        "config_hash": cfg.config_hash(),
    }
