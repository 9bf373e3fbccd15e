"""``simulate``: LPM of the configured gearbox → a :class:`~epicycle.core.Recording`.

Kinematic driving (e.g. Inalpolat & Kahraman 2009, J. Sound Vib. 323): the nominal rigid-body
rotation of the train follows the regime's input speed; the LPM integrates the elastic
deflections about it in the carrier frame, with every mesh's stiffness evaluated at its actual
mesh position x_j = c(t) + s_j (c: mesh cycles of the nominal rotation, s_j: Parker & Lin
phasing) and its load. Loads enter as external torques (static load path through the meshes,
see :func:`static_load_shape`), the weight of every body as a force rotating at −Ω_c in the
carrier frame, the carrier weight also as the study's mesh-stiffness modulation at f_c
(:func:`carrier_gravity_factor`, the carrier-order sidebands of docs/spec.md §6), and speed changes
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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.errors import ConfigError
from epicycle.models.lpm.assembly import (
    mesh_force_per_nm,
)
from epicycle.models.lpm.channels import (
    angle_origin_rad,
    sensor_channels,
    tacho_channel,
    torque_channel,
)
from epicycle.models.lpm.defects import ToothDefect, defects_for
from epicycle.models.lpm.lpm_model import (
    DEFAULT_REFERENCE_LOAD_NM,
    DEFAULT_RPM,
    Model,
    Motion,
    build_model,
    default_input_rpm,
    nominal_motion,
    reference_load_nm,
)
from epicycle.models.lpm.mesh import (
    MeshStiffness,
    build_laws,
)
from epicycle.models.lpm.params import Variant
from epicycle.models.lpm.response import (
    DAMPING_HIGH_FRACTION,
    MAX_PREROLL_S,
    PREROLL_TIME_CONSTANTS,
    drive_shape,
    drop_preroll,
    preroll_samples,
    run_model,
    static_load_shape,
    system_matrices,
    with_preroll,
)
from epicycle.models.lpm.stiffness_grid import (
    LOAD_LEVELS,
    MAX_GRAVITY_MODULATION,
    MEAN_SAMPLES,
    SUBSAMPLES,
    carrier_gravity_factor,
    load_interpolation,
    mesh_stiffness,
    with_law_means,
)
from epicycle.models.scenario_file import ScenarioSpec
from epicycle.models.scenarios import Points, Scenario, build_scenario
from epicycle.threads import single_thread_blas

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]

__all__ = [
    "DAMPING_HIGH_FRACTION",
    "DEFAULT_REFERENCE_LOAD_NM",
    "DEFAULT_RPM",
    "LOAD_LEVELS",
    "MAX_GRAVITY_MODULATION",
    "MAX_PREROLL_S",
    "MEAN_SAMPLES",
    "PREROLL_TIME_CONSTANTS",
    "SUBSAMPLES",
    "FloatArray",
    "Model",
    "Motion",
    "angle_origin_rad",
    "build_model",
    "carrier_gravity_factor",
    "default_input_rpm",
    "drive_shape",
    "load_interpolation",
    "mesh_stiffness",
    "nominal_motion",
    "preroll_samples",
    "reference_load_nm",
    "run_model",
    "simulate",
    "static_load_shape",
    "system_matrices",
    "with_law_means",
    "with_preroll",
]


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


def simulate(
    cfg: GearboxConfig,
    scenario: ScenarioSpec | None = None,
    *,
    regime: str | None = None,
    fault: str | None = None,
    severity: float | None = None,
    speed_rpm: float | None = None,
    rpm_from: float | None = None,
    rpm_to: float | None = None,
    load_nm: float | None = None,
    duration_s: float | None = None,
    fs_hz: float | None = None,
    seed: int | None = None,
    noise_snr_db: float | None = None,
    tacho_joint_error_rev: float | None = None,
    variant: Variant | None = None,
    bench: bool | None = None,
    smooth_harmonics: int | None = None,
    gravity: bool = True,
    laws: dict[tuple[int, str], MeshStiffness] | None = None,
    defects: tuple[ToothDefect, ...] | None = None,
    load_period_s: float | None = None,
    speed_period_s: float | None = None,
    load_points: Points | None = None,
    speed_points: Points | None = None,
) -> Recording:
    """Simulate a recording of the configured gearbox with the LPM (module docstring).

    The run is one :class:`~epicycle.models.scenario_file.ScenarioSpec` (the scenario file's
    schema): ``scenario``, with every scenario keyword given here replacing its key; a key
    set nowhere takes its default (:data:`~epicycle.models.scenario_file.DEFAULTS`: stationary,
    no fault, severity 1, 300 N·m, 10 s at 20480 Hz, no tape-joint error, 1 s load steps, 5 s
    saw-tooth).

    Parameters
    ----------
    cfg : GearboxConfig
        Config with ``[gearbox]``; ``[lpm]`` optional (documented default model).
    scenario : ScenarioSpec, optional
        The run (regime, fault, speeds, load, acquisition); default: every key's default.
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
    load_period_s, speed_period_s : float
        Period of the ``variable-load`` steps and of the ``variable-speed`` saw-tooth, s.
    load_points, speed_points : tuple of (t_s, value), optional
        Piecewise-linear load (N·m) / input speed (rpm) replacing the regime's
        (:func:`~epicycle.models.scenarios.profile`).

    Returns
    -------
    Recording
        Accelerometer channels, tacho, ``torque``; ``metadata`` holds the parameters.
    """
    options = dict(
        regime=regime, fault=fault, severity=severity, speed_rpm=speed_rpm, rpm_from=rpm_from,
        rpm_to=rpm_to, load_nm=load_nm, duration_s=duration_s, fs_hz=fs_hz, seed=seed,
        noise_snr_db=noise_snr_db, tacho_joint_error_rev=tacho_joint_error_rev, variant=variant,
        bench=bench, load_period_s=load_period_s, speed_period_s=speed_period_s,
        load_points=load_points, speed_points=speed_points,
    )  # fmt: skip
    spec = scenario if scenario is not None else ScenarioSpec()
    if any(v is not None for v in options.values()):
        spec = spec.with_options(source="simulate() arguments", **options)
    sc = spec.resolved()
    n = _check_inputs(sc.duration_s, sc.fs_hz, sc.severity)  # type: ignore[arg-type]
    with single_thread_blas():
        return _simulate(
            cfg, n, sc, smooth_harmonics=smooth_harmonics, gravity=gravity, laws=laws,
            defects=defects,
        )  # fmt: skip


def _points(points: Points | None) -> list[list[float]] | None:
    """Profile points as JSON-friendly [t_s, value] lists (metadata), ``None`` kept."""
    return None if points is None else [[float(t), float(v)] for t, v in points]


def _run_metadata(
    sc: ScenarioSpec, n: int, smooth_harmonics: int | None, gravity: bool
) -> dict[str, Any]:
    """The run's parameters as the recording's metadata records them (JSON-friendly)."""
    return dict(
        regime=sc.regime, fault=sc.fault, severity=sc.severity, speed_rpm=sc.speed_rpm,
        rpm_from=sc.rpm_from, rpm_to=sc.rpm_to, load_nm=sc.load_nm,
        duration_s=n / float(sc.fs_hz or 1.0), fs_hz=sc.fs_hz, seed=sc.seed,
        noise_snr_db=sc.noise_snr_db, tacho_joint_error_rev=sc.tacho_joint_error_rev,
        smooth_harmonics=smooth_harmonics, gravity=gravity, load_period_s=sc.load_period_s,
        speed_period_s=sc.speed_period_s, load_points=_points(sc.load_profile()),
        speed_points=_points(sc.speed_profile()),
    )  # fmt: skip


def _scenario(cfg: GearboxConfig, model: Model, n: int, sc: ScenarioSpec) -> Scenario:
    """The run's speed and load on the grid τ = −dt, 0, dt, … (n + 1 samples)."""
    grid = np.asarray((1.0 / float(sc.fs_hz or 1.0)) * (np.arange(n + 1) - 1.0), dtype=np.float64)
    return build_scenario(
        str(sc.regime), grid, speed_rpm=sc.speed_rpm, rpm_from=sc.rpm_from, rpm_to=sc.rpm_to,
        load_nm=float(sc.load_nm or 0.0), default_rpm=default_input_rpm(cfg, model.train),
        load_period_s=float(sc.load_period_s or 0.0),
        speed_period_s=float(sc.speed_period_s or 0.0), load_points=sc.load_profile(),
        speed_points=sc.speed_profile(),
    )  # fmt: skip


def _all_laws(
    cfg: GearboxConfig,
    model: Model,
    harmonics: int | None,
    laws: dict[tuple[int, str], MeshStiffness] | None,
) -> dict[tuple[int, str], MeshStiffness]:
    """The built-in law of every mesh (square wave or Fourier series), replaced by ``laws``."""
    ref_force = reference_load_nm(cfg) * mesh_force_per_nm(model.params)
    built = build_laws(model.params, model.facts, ref_force, harmonics=harmonics)
    return {**built, **(laws or {})}


def _simulate(
    cfg: GearboxConfig,
    n: int,
    sc: ScenarioSpec,
    *,
    smooth_harmonics: int | None,
    gravity: bool,
    laws: dict[tuple[int, str], MeshStiffness] | None,
    defects: tuple[ToothDefect, ...] | None,
) -> Recording:
    """:func:`simulate` after argument checks (``n`` samples, ``sc``: the resolved scenario)."""
    fs_hz = float(sc.fs_hz or 0.0)
    model = build_model(cfg, variant=sc.dof, bench=sc.bench)
    scenario = _scenario(cfg, model, n, sc)
    every = _all_laws(cfg, model, smooth_harmonics, laws)
    mean_force = float(np.mean(scenario.load_nm)) * mesh_force_per_nm(model.params)
    model = with_law_means(model, every, mean_force)
    system, K = system_matrices(model, scenario, fs_hz)
    n_pre = preroll_samples(model, K, fs_hz)
    motion = nominal_motion(model, with_preroll(scenario, n_pre))
    _warn_aliasing(motion, fs_hz)
    chosen = defects_for(str(sc.fault), float(sc.severity or 0.0)) if defects is None else defects
    k_grid = mesh_stiffness(model, motion, every, chosen, gravity=gravity)
    resp, meshes = run_model(model, motion, k_grid, system, K, gravity=gravity)
    motion, k_grid, resp = drop_preroll(motion, k_grid, resp, n_pre)
    tacho = tacho_channel(cfg, model, motion, float(sc.tacho_joint_error_rev or 0.0))
    origin = angle_origin_rad(cfg, model, motion, tacho[0]) if tacho else 0.0
    rng = np.random.default_rng(sc.seed)
    channels = sensor_channels(
        cfg, model, K, motion, resp, meshes, k_grid, rng, sc.noise_snr_db, origin
    )
    channels += [*tacho, torque_channel(model, motion, resp, meshes, k_grid)]
    meta = _metadata(cfg, model, _run_metadata(sc, n, smooth_harmonics, gravity))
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
