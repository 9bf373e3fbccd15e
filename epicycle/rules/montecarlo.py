"""LPM Monte-Carlo: simulate the gearbox over its operating envelope with parameter scatter.

Each case draws an operating point from ``[operating]`` (speed, load; stationary or run-up)
and scattered parameters — mesh stiffness and damping (through ``model_copy(update=…)`` of
the config), sensor mounting angle (config), sensor gain (applied to the simulated channel, a
calibration error), noise level and tacho-tape joint error (``simulate()`` arguments) — runs
``epicycle.models.simulate`` and passes the recording through the *same* indicator pipeline as
real data (``epicycle.pipeline.indicator_table.indicators``). Healthy cases give the H0
distributions of :func:`epicycle.rules.baseline.build_baseline`; faulty cases at the study's
defect sizes and a range of severities give the detection rates and train the identification
classifier. Scatter over nuisance parameters is domain randomisation (Tobin et al. 2017): the
limits and the classifier must hold for machines that are not exactly the model.

Defect sizes (:class:`DefectModel`). When the config has ``[gearbox.geometry]``, faulty cases
carry the study's defects in physical sizes (docs/spec.md §3: planet spall 35 mm wide, 2 mm long
along the profile, 2 mm deep on planet 1; sun root crack 5.7 mm at 70°; the ring spall, not in the
study, takes the planet spall's sizes on a ring tooth), mapped to the LPM's stiffness drop by
the potential-energy tooth model (:func:`epicycle.models.lpm.physical_defects.equivalent_drop`;
Chaari, Fakhfakh & Haddar 2009) at each case's mesh force. ``severity`` scales every linear
size of the defect (geometric similarity: crack length 5.7·s mm at the same inclination; spall
width 35·s mm, capped at the face width, length and depth 2·s mm), so severity 1 is the
study's defect and the drop follows the physics, not the severity. Without geometry the LPM's
default drops are used (``epicycle.models.lpm.defects.DEFAULTS``, severity scaling the drop), and
the baseline says so: ``provenance.defect_model`` records the model, the sizes and the drops.

The simulator and the extractor are arguments (defaults imported lazily), so the runner is
tested without the LPM and can drive any other model.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pandas as pd

from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.errors import ConfigError, SignalError
from epicycle.rules.baseline import (
    Baseline,
    Bins,
    DefectDoc,
    DefectModelDoc,
    Provenance,
    build_baseline,
)
from epicycle.rules.identify import label_of, train_classifier
from epicycle.rules.ruleset import RuleSet, load_rules
from epicycle.rules.study_defects import (
    SCALED_SIZES as SCALED_SIZES,
)
from epicycle.rules.study_defects import (
    SEVERITY_SCALING,
    defect_sizes,
    scaled_defect,
    study_defects,
)
from epicycle.rules.thresholds import runs_for_pfa
from epicycle.rules.window_classes import fit_window_docs, short_window_revs
from epicycle.threads import with_single_thread_blas

if TYPE_CHECKING:
    from epicycle.models.scenario_file import ScenarioSpec

log = logging.getLogger(__name__)

#: ``simulate(cfg, scenario, defects=...)`` → Recording (:func:`epicycle.models.simulate`).
Simulator = Callable[..., Recording]
Extractor = Callable[[Recording, GearboxConfig], pd.DataFrame]
#: Runs a one-case function over cases, results in case order (serial, pool, cluster).
Mapper = Callable[[Callable[["Case"], Any], Sequence["Case"]], list[Any]]

#: Component (and planet) that carries each simulated fault (docs/spec.md §3: planet 1, test set).
FAULT_COMPONENT: dict[str, tuple[str, int | None]] = {
    "none": ("none", None),
    "planet-spall": ("planet", 1),
    "sun-crack": ("sun", None),
    "ring-spall": ("ring", None),
    "planet-spall+sun-crack": ("planet", 1),
}
DEFAULT_FAULTS = ("planet-spall", "sun-crack", "ring-spall")


@dataclass(frozen=True)
class Scatter:
    """Spread of the nuisance parameters (relative CVs, degrees, dB, revolutions)."""

    stiffness_cv: float = 0.05
    damping_cv: float = 0.2
    gain_cv: float = 0.05
    angle_sd_deg: float = 2.0
    snr_db: tuple[float, float] = (20.0, 40.0)
    tacho_joint_error_rev: tuple[float, float] = (0.0, 2e-3)


@dataclass(frozen=True)
class Case:
    """One simulated run."""

    index: int
    seed: int
    regime: str
    fault: str
    severity: float
    load_nm: float
    speed_rpm: float | None = None
    rpm_from: float | None = None
    rpm_to: float | None = None
    stiffness_factor: float = 1.0
    damping_factor: float = 1.0
    gain: float = 1.0
    angle_offset_deg: float = 0.0
    snr_db: float | None = None
    tacho_joint_error_rev: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return asdict(self)


def _envelope(cfg: GearboxConfig) -> tuple[float, float, float, float]:
    op = cfg.operating
    if op is None:
        return 100.0, 1500.0, 300.0, 300.0
    lo = max(op.rpm_min, 0.2 * op.rpm_max)
    load_hi = op.load_nm_max if op.load_nm_max > 0 else 300.0
    return lo, op.rpm_max, op.load_nm_min or load_hi, load_hi


def plan_cases(
    cfg: GearboxConfig,
    runs: int,
    *,
    seed: int = 0,
    faults: Sequence[str] = ("none",),
    severities: Sequence[float] = (1.0,),
    regimes: Sequence[str] = ("stationary", "run-up"),
    scatter: Scatter | None = None,
) -> list[Case]:
    """``runs`` cases per (fault, severity), operating points and scatter drawn from ``seed``.

    Parameters
    ----------
    cfg : GearboxConfig
        The gearbox config (``[operating]`` envelope).
    runs : int
        Cases per (fault, severity).
    seed : int
        Seed of the plan.
    faults : sequence of str
        Faults to simulate (``"none"`` for healthy).
    severities : sequence of float
        Severities of the faulty cases.
    regimes : sequence of str
        Regimes drawn from.
    scatter : Scatter, optional
        Spread of the nuisance parameters (default :class:`Scatter`).
    """
    sc = scatter or Scatter()
    rng = np.random.default_rng(seed)
    rpm_lo, rpm_hi, load_lo, load_hi = _envelope(cfg)
    out: list[Case] = []
    for fault in faults:
        for sev in severities if fault != "none" else (0.0,):
            for _ in range(runs):
                regime = str(regimes[len(out) % len(regimes)])
                load = float(rng.uniform(load_lo, load_hi))
                base = Case(len(out), int(rng.integers(2**31)), regime, fault, float(sev), load)
                out.append(_operating_point(base, rng, rpm_lo, rpm_hi, sc))
    return out


def _operating_point(
    case: Case, rng: np.random.Generator, rpm_lo: float, rpm_hi: float, sc: Scatter
) -> Case:
    speed_rpm = rpm_from = rpm_to = None
    if case.regime == "stationary":
        speed_rpm = float(rng.uniform(rpm_lo, rpm_hi))
    else:
        rpm_to = float(rng.uniform(0.5 * (rpm_lo + rpm_hi), rpm_hi))
        rpm_from = rpm_lo * float(rng.uniform(0.3, 1.0))
    return replace(
        case,
        speed_rpm=speed_rpm,
        rpm_from=rpm_from,
        rpm_to=rpm_to,
        stiffness_factor=float(rng.lognormal(0.0, sc.stiffness_cv)),
        damping_factor=float(rng.lognormal(0.0, sc.damping_cv)),
        gain=float(rng.lognormal(0.0, sc.gain_cv)),
        angle_offset_deg=float(rng.normal(0.0, sc.angle_sd_deg)),
        snr_db=float(rng.uniform(*sc.snr_db)),
        tacho_joint_error_rev=float(rng.uniform(*sc.tacho_joint_error_rev)),
    )


def scattered_config(cfg: GearboxConfig, case: Case) -> GearboxConfig:
    """The config with the case's stiffness, damping and sensor-angle scatter applied."""
    update: dict[str, Any] = {}
    if cfg.lpm is not None:
        mesh = cfg.lpm.mesh.model_copy(
            update={
                "sun_planet_stiffness_n_per_m": cfg.lpm.mesh.sun_planet_stiffness_n_per_m
                * case.stiffness_factor,
                "ring_planet_stiffness_n_per_m": cfg.lpm.mesh.ring_planet_stiffness_n_per_m
                * case.stiffness_factor,
            }
        )
        d = cfg.lpm.damping
        damping = d.model_copy(
            update={
                "ratio_low": min(d.ratio_low * case.damping_factor, 0.5),
                "ratio_high": min(d.ratio_high * case.damping_factor, 0.5),
            }
        )
        update["lpm"] = cfg.lpm.model_copy(update={"mesh": mesh, "damping": damping})
    sensors = tuple(
        s.model_copy(update={"angle_deg": s.angle_deg + case.angle_offset_deg})
        if s.angle_deg is not None
        else s
        for s in cfg.sensors
    )
    update["sensors"] = sensors
    return cfg.model_copy(update=update)


DefectModelKind = Literal["auto", "physical", "default"]


@dataclass(frozen=True)
class DefectModel:
    """Where the faulty cases' tooth defects come from (module docstring).

    ``physical``: the study's sizes through the tooth-stiffness model, at a mesh force of
    ``force_per_nm`` N per N·m of load; ``default``: ``simulate()``'s own default drops.
    """

    kind: Literal["physical", "default"]
    reason: str
    face_width_m: float = 0.0
    force_per_nm: float = 0.0

    @classmethod
    def for_config(cls, cfg: GearboxConfig, requested: DefectModelKind = "auto") -> DefectModel:
        """``physical`` when the config has ``[gearbox.geometry]`` (``auto``), else default.

        Raises
        ------
        ConfigError
            ``physical`` requested without ``[gearbox.geometry]``.
        """
        geo = cfg.gearbox.geometry if cfg.gearbox is not None else None
        if requested == "default" or (geo is None and requested == "auto"):
            why = "requested" if requested == "default" else "no [gearbox.geometry] in the config"
            return cls("default", f"LPM default stiffness drops ({why})")
        if geo is None:
            raise ConfigError("gearbox.geometry", "physical defect sizes need the tooth geometry")
        from epicycle.models.lpm.assembly import mesh_force_per_nm
        from epicycle.models.lpm.params import model_params

        force = mesh_force_per_nm(model_params(cfg))
        reason = "study defect sizes through the tooth-stiffness model ([gearbox.geometry])"
        return cls("physical", reason, geo.face_width_m, float(force))

    def equivalent(self, cfg: GearboxConfig, defect: Any, load_nm: float, planet: int = 1) -> Any:
        """``EquivalentDrop`` of a physical defect at ``load_nm`` (``planet``: 1-based).

        Parameters
        ----------
        cfg : GearboxConfig
            The gearbox config.
        defect : Defect
            The physical defect.
        load_nm : float
            Load torque, N·m.
        planet : int
            Planet carrying the defect, 1-based.
        """
        from epicycle.models.lpm.physical_defects import equivalent_drop as eq

        load_n = max(abs(load_nm) * self.force_per_nm, 1.0)
        return eq(defect, cfg, load_n=load_n, planet=planet - 1)

    def scaled(self, fault: str, severity: float) -> tuple[Any, ...]:
        """The study's defects of ``fault`` at ``severity`` (physical sizes)."""
        return tuple(scaled_defect(d, severity, self.face_width_m) for d in study_defects(fault))

    def defects(self, cfg: GearboxConfig, case: Case) -> tuple[Any, ...] | None:
        """Explicit ``ToothDefect`` s of ``case`` (``None``: let ``simulate()`` choose)."""
        if self.kind == "default":
            return None
        if case.fault == "none" or case.severity == 0:
            return ()
        planet = FAULT_COMPONENT.get(case.fault, ("", None))[1] or 1
        return tuple(
            self.equivalent(cfg, d, case.load_nm, planet).defect
            for d in self.scaled(case.fault, case.severity)
        )

    def describe(
        self,
        cfg: GearboxConfig,
        faults: Sequence[str],
        severities: Sequence[float],
        loads_nm: tuple[float, float],
    ) -> DefectModelDoc:
        """Provenance: sizes and drops of every (fault, severity), at the mid load.

        Parameters
        ----------
        cfg : GearboxConfig
            The gearbox config (geometry for physical defects).
        faults : sequence of str
            Fault names.
        severities : sequence of float
            Severities (1: the study's defects).
        loads_nm : tuple of float
            (low, high) load of the envelope, N·m (the mid load is described).
        """
        docs = [
            doc
            for fault in faults
            if fault != "none"
            for sev in severities
            for doc in self._docs(cfg, fault, float(sev), loads_nm)
        ]
        return DefectModelDoc(
            model=self.kind,
            reason=self.reason,
            severity_scaling=SEVERITY_SCALING[self.kind],
            defects=tuple(docs),
        )

    def _docs(
        self, cfg: GearboxConfig, fault: str, sev: float, loads: tuple[float, float]
    ) -> list[DefectDoc]:
        if self.kind == "default":
            from epicycle.models.lpm.defects import defects_for

            return [
                DefectDoc(
                    fault=fault,
                    severity=sev,
                    kind=d.kind,
                    drop_fraction=d.drop_fraction,
                    extent_fraction=d.extent_fraction,
                )
                for d in defects_for(fault, sev)
            ]
        mid = 0.5 * (loads[0] + loads[1])
        return [
            self._physical_doc(cfg, fault, sev, d, (loads[0], mid, loads[1]))
            for d in self.scaled(fault, sev)
        ]

    def _physical_doc(
        self, cfg: GearboxConfig, fault: str, sev: float, defect: Any, loads: tuple[float, ...]
    ) -> DefectDoc:
        eqs = [self.equivalent(cfg, defect, load) for load in loads]
        drops = [e.defect.drop_fraction for e in eqs]
        ref = eqs[1]
        return DefectDoc(
            fault=fault,
            severity=sev,
            kind=ref.defect.kind,
            drop_fraction=ref.defect.drop_fraction,
            extent_fraction=ref.defect.extent_fraction,
            load_nm=loads[1],
            drop_range=(min(drops), max(drops)),
            peak_drop=ref.peak_drop,
            physical=defect_sizes(defect),
        )


def _default_simulator() -> Simulator:
    # imported at run time: the LPM is not needed by the rest of this module
    from epicycle.models import simulate

    fn: Simulator = simulate
    return fn


def _default_extractor(window_revs: int | None) -> Extractor:
    from epicycle.pipeline.indicator_table import indicators

    fn: Extractor = functools.partial(indicators, window_revs=window_revs)
    return fn


def simulate_case(
    cfg: GearboxConfig,
    case: Case,
    *,
    duration_s: float,
    fs_hz: float,
    simulate: Simulator | None = None,
    defect_model: DefectModel | None = None,
) -> Recording:
    """Simulate one case and apply the sensor-gain error.

    The simulator is called as ``simulate(cfg, scenario)`` (:func:`epicycle.models.simulate`'s
    form), ``scenario`` the case's :class:`~epicycle.models.scenario_file.ScenarioSpec`
    (:func:`case_scenario`).

    With a ``physical`` ``defect_model`` the case's tooth defects are passed to the simulator
    as ``defects=`` (``epicycle.models.simulate``'s explicit-defect argument).

    Parameters
    ----------
    cfg : GearboxConfig
        The gearbox config.
    case : Case
        The case.
    duration_s : float
        Record length, s.
    fs_hz : float
        Sample rate, Hz.
    simulate : callable, optional
        Simulator (default the LPM's ``simulate``).
    defect_model : DefectModel, optional
        How the case's defects are made.
    """
    sim = simulate or _default_simulator()
    explicit = defect_model.defects(cfg, case) if defect_model is not None else None
    extra: dict[str, Any] = {} if explicit is None else {"defects": explicit}
    rec = sim(scattered_config(cfg, case), case_scenario(case, duration_s, fs_hz), **extra)
    scaled = [ch.with_samples(ch.samples * case.gain) for ch in rec.by_quantity("acceleration")]
    return rec.with_channels(scaled)


def case_scenario(case: Case, duration_s: float, fs_hz: float) -> ScenarioSpec:
    """The scenario of one case: its regime, fault, operating point, noise and tape joint."""
    from epicycle.models.scenario_file import ScenarioSpec

    return ScenarioSpec(
        regime=case.regime, fault=case.fault, severity=case.severity, speed_rpm=case.speed_rpm,
        rpm_from=case.rpm_from, rpm_to=case.rpm_to, load_nm=case.load_nm, duration_s=duration_s,
        fs_hz=fs_hz, seed=case.seed, noise_snr_db=case.snr_db,
        tacho_joint_error_rev=case.tacho_joint_error_rev,
    )  # fmt: skip


def case_duration_s(
    cfg: GearboxConfig,
    case: Case,
    duration_s: float,
    window_revs: int | None,
    min_windows: int = 3,
    max_factor: float = 8.0,
) -> float:
    """Simulated length giving at least ``min_windows`` windows of ``window_revs`` carrier
    revolutions at the case's (mean) speed, within ``max_factor`` × ``duration_s``.

    Three windows let k-of-n persistence (2 of 3 by default) act at all; with a cap of 4× the
    8 s default, cases below ~450 rpm held a single 24-revolution window and were missed
    whatever their evidence (LPM bench, 25 fresh cases per fault).

    Parameters
    ----------
    cfg : GearboxConfig
        The gearbox config (carrier speed from the input speed).
    case : Case
        The case (its speed, rpm).
    duration_s : float
        Default duration, s.
    window_revs : int, optional
        Window length, carrier revolutions (``None``: ``duration_s``).
    min_windows : int
        Windows the record must hold.
    max_factor : float
        Largest multiple of ``duration_s``.
    """
    if cfg.gearbox is None or window_revs is None:
        return duration_s
    from epicycle.kinematics import GearTrain

    rpm = (
        case.speed_rpm
        if case.speed_rpm is not None
        else 0.5 * ((case.rpm_from or 0.0) + (case.rpm_to or 0.0))
    )
    carrier_rps = abs(GearTrain.from_config(cfg).ratio("carrier")) * rpm / 60.0
    if carrier_rps <= 0:
        return duration_s
    needed = (min_windows * window_revs + 1) / carrier_rps
    return float(min(max(duration_s, needed), max_factor * duration_s))


@with_single_thread_blas
def _case_table(
    case: Case,
    *,
    cfg: GearboxConfig,
    duration_s: float,
    fs_hz: float,
    simulate: Simulator | None,
    extract: Extractor | None,
    window_revs: int | None,
    defect_model: DefectModel | None,
    short_windows: Sequence[int] = (),
) -> tuple[pd.DataFrame, dict[int, pd.DataFrame]] | None:
    """Indicator rows of one case with its truth columns, and its tables in the shorter
    window lengths ``short_windows`` (carrier revolutions); None when it gives no window.

    A pure function of its arguments (the case carries its own seed), so cases can run in
    any order and on any worker with the same result.
    """
    ext = extract or _default_extractor(window_revs)
    length = case_duration_s(cfg, case, duration_s, window_revs)
    rec = simulate_case(
        cfg, case, duration_s=length, fs_hz=fs_hz, simulate=simulate, defect_model=defect_model
    )
    comp, planet = FAULT_COMPONENT.get(case.fault, ("unknown", None))
    try:
        raw = ext(rec, cfg)
    except SignalError as err:
        # e.g. a slow case with fewer carrier revolutions than one window: the same
        # recording would be refused in service, so it carries no H0 information
        log.warning("case %d (%s, %s) skipped: %s", case.index, case.regime, case.fault, err)
        return None
    log.debug("case %d (%s, %s) → %d windows", case.index, case.regime, case.fault, len(raw))
    labels: dict[str, Any] = {
        "case": case.index,
        "seed": case.seed,
        "fault": case.fault,
        "severity": case.severity,
        "component_true": comp,
        "planet_true": planet if planet is not None else -1,
    }
    shorts: dict[int, pd.DataFrame] = {}
    for revs in short_windows:
        try:
            shorts[int(revs)] = _default_extractor(int(revs))(rec, cfg).assign(**labels)
        except SignalError as err:
            log.warning("case %d: no %d-revolution window: %s", case.index, revs, err)
    return raw.assign(**labels), shorts


def serial_map(func: Callable[[Case], Any], cases: Sequence[Case]) -> list[Any]:
    """The default :data:`Mapper`: ``func`` over ``cases`` in this process, in order."""
    return [func(case) for case in cases]


def run_cases(
    cfg: GearboxConfig,
    cases: Sequence[Case],
    *,
    duration_s: float = 4.0,
    fs_hz: float = 20480.0,
    simulate: Simulator | None = None,
    extract: Extractor | None = None,
    window_revs: int | None = 4,
    defect_model: DefectModel | None = None,
    mapper: Mapper | None = None,
    short_windows: Sequence[int] = (),
) -> pd.DataFrame:
    """Indicator rows of every case, with ``case``, ``seed``, ``fault``, ``severity`` and the
    true ``component_true`` / ``planet_true`` columns.

    ``extract`` defaults to the pipeline's ``indicators(rec, cfg, window_revs=window_revs)``;
    ``defect_model`` (default: ``simulate()``'s own drops) gives the faulty cases' defects.
    ``mapper`` runs the per-case function over the cases (default :func:`serial_map`; the
    CLI passes its process-pool / Dask engine); it must return results in case order, and
    then the table does not depend on where a case ran. With ``short_windows`` the same
    recordings are also cut into windows of those lengths (carrier revolutions, the
    pipeline's extractor); their tables are in ``attrs["short_tables"]`` (length →
    DataFrame), see :mod:`epicycle.rules.window_classes`.

    Parameters
    ----------
    cfg : GearboxConfig
        The gearbox config.
    cases : sequence of Case
        The cases to simulate.
    duration_s : float
        Default record length, s.
    fs_hz : float
        Sample rate, Hz.
    simulate : callable, optional
        Simulator (default the LPM's ``simulate``).
    extract : callable, optional
        Indicator extractor.
    window_revs : int, optional
        Window length, carrier revolutions.
    defect_model : DefectModel, optional
        How the faulty cases' defects are made.
    mapper : callable, optional
        Runs the per-case function (default serial).
    short_windows : sequence of int
        Further window lengths, carrier revolutions.
    """
    func = functools.partial(
        _case_table,
        cfg=cfg,
        duration_s=duration_s,
        fs_hz=fs_hz,
        simulate=simulate,
        extract=extract,
        window_revs=window_revs,
        defect_model=defect_model,
        short_windows=tuple(int(w) for w in short_windows),
    )
    results = (mapper or serial_map)(func, cases)
    done = [r for r in results if r is not None]
    tables = [table for table, _ in done]
    if not tables:
        raise SignalError(f"no case of {len(cases)} gave indicator windows")
    out = pd.concat(tables, ignore_index=True)
    out.attrs["skipped_cases"] = len(results) - len(tables)
    shorts: dict[int, list[pd.DataFrame]] = {}
    for _, parts in done:
        for revs, part in parts.items():
            shorts.setdefault(revs, []).append(part)
    if shorts:
        out.attrs["short_tables"] = {
            revs: pd.concat(parts, ignore_index=True) for revs, parts in sorted(shorts.items())
        }
    return out


def operating_bins(
    cfg: GearboxConfig, table: pd.DataFrame | None = None, n_speed: int = 3, n_load: int = 2
) -> Bins:
    """Speed × load bins: equal-width speed bins over ``[operating]``, load bins at the
    quantiles of the simulated ``load_nm`` column (whatever torque the pipeline reports).

    Parameters
    ----------
    cfg : GearboxConfig
        The gearbox config (``[operating]`` speed range).
    table : DataFrame, optional
        Simulated indicator table (its ``load_nm`` column sets the load bins).
    n_speed : int
        Speed bins.
    n_load : int
        Load bins.
    """
    rpm: tuple[float, ...] = ()
    if cfg.operating is not None:
        op = cfg.operating
        rpm = tuple(np.linspace(op.rpm_min, op.rpm_max, n_speed + 1).tolist())
    load: tuple[float, ...] = ()
    if table is not None and "load_nm" in table:
        x = pd.to_numeric(table["load_nm"], errors="coerce").to_numpy(dtype=float)
        x = x[np.isfinite(x)]
        if x.size >= 2 * n_load and np.ptp(x) > 0:
            q = np.quantile(x, np.linspace(0, 1, n_load + 1))
            span = float(np.ptp(x))
            q[0], q[-1] = q[0] - span, q[-1] + span  # finite, generous outer edges
            load = tuple(q.tolist())
    return Bins(rpm_edges=rpm, load_edges=load)


def truth_labels(table: pd.DataFrame) -> list[str]:
    """Class label (``none``, ``sun``, ``planet1`` …) of every row of a Monte-Carlo table."""
    return [
        label_of(str(c), None if int(p) < 0 else int(p))
        for c, p in zip(table["component_true"], table["planet_true"], strict=True)
    ]


@dataclass(frozen=True)
class MonteCarloSettings:
    """Sizes of a Monte-Carlo baseline.

    ``window_revs`` is the indicator window in carrier revolutions; ``None`` takes whole planet
    hunting periods (:func:`epicycle.pipeline.tsa.windows.default_window_revs`). ``duration_s`` is
    lengthened per case, up to 8×, to hold three windows (:func:`case_duration_s`).
    ``short_windows`` adds limits for records shorter than one window (the window classes of
    :mod:`epicycle.rules.window_classes`, fitted on the same healthy runs).
    """

    runs: int = 80
    faulty_runs: int = 10
    seed: int = 0
    severities: tuple[float, ...] = (0.5, 1.0)
    faults: tuple[str, ...] = DEFAULT_FAULTS
    duration_s: float = 8.0
    fs_hz: float = 20480.0
    window_revs: int | None = None
    short_windows: bool = True
    normalise: bool = False
    pfa_alert: float = 1e-2
    pfa_alarm: float = 1e-3
    defect_model: DefectModelKind = "auto"

    def window_for(self, cfg: GearboxConfig) -> int:
        """The indicator window of ``cfg``, carrier revolutions."""
        from epicycle.pipeline.tsa.windows import default_window_revs

        return self.window_revs or default_window_revs(cfg)


def monte_carlo_baseline(
    cfg: GearboxConfig,
    settings: MonteCarloSettings | None = None,
    *,
    rules: RuleSet | None = None,
    simulate: Simulator | None = None,
    extract: Extractor | None = None,
    mapper: Mapper | None = None,
) -> Baseline:
    """LPM baseline: healthy Monte-Carlo → limits; faulty runs → PD and the classifier.

    ``mapper`` runs the cases (see :func:`run_cases`); the baseline is the same for any
    mapper that keeps case order.

    Parameters
    ----------
    cfg : GearboxConfig
        The gearbox config (``[operating]`` envelope, LPM).
    settings : MonteCarloSettings, optional
        Runs, seed, durations, sample rate, windows, severities, defect model.
    rules : RuleSet, optional
        The rules (fused HIs, designed PFAs).
    simulate : callable, optional
        Simulator (default the LPM's ``simulate``).
    extract : callable, optional
        Indicator extractor (default the pipeline's ``indicators``).
    mapper : callable, optional
        Runs the cases (serial, process pool, Dask).
    """
    st = settings or MonteCarloSettings()
    st = replace(st, window_revs=st.window_for(cfg))
    rules = rules or load_rules()
    defects = DefectModel.for_config(cfg, st.defect_model)
    run = functools.partial(
        run_cases,
        cfg,
        duration_s=st.duration_s,
        fs_hz=st.fs_hz,
        simulate=simulate,
        extract=extract,
        window_revs=st.window_revs,
        defect_model=defects,
        mapper=mapper,
    )
    classes = short_window_revs(st.window_for(cfg)) if st.short_windows and extract is None else ()
    healthy = run(plan_cases(cfg, st.runs, seed=st.seed), short_windows=classes)
    short_tables = healthy.attrs.pop("short_tables", {})
    faulty = run(
        plan_cases(
            cfg, st.faulty_runs, seed=st.seed + 1, faults=st.faults, severities=st.severities
        )
    )
    prov = Provenance(
        created_utc=pd.Timestamp.now(tz="UTC").isoformat(timespec="seconds"),
        package_version=_version(),
        config_hash=cfg.config_hash(),
        kind="lpm",
        seeds=(st.seed, st.seed + 1),
        runs=st.runs,
        defect_model=defects.describe(cfg, st.faults, st.severities, load_range(cfg)),
        notes={
            "windows": len(healthy),
            "faulty_windows": len(faulty),
            "skipped_cases": healthy.attrs.get("skipped_cases", 0)
            + faulty.attrs.get("skipped_cases", 0),
            "windows_to_check_pfa_alarm": runs_for_pfa(st.pfa_alarm),
            "settings": asdict(st),
        },
    )
    extractor = (
        {"kind": "pipeline", "window_revs": st.window_revs}
        if extract is None
        else {"kind": getattr(extract, "__name__", "custom")}
    )
    base = build_baseline(
        healthy,
        faulty=faulty,
        pfa_alert=st.pfa_alert,
        pfa_alarm=st.pfa_alarm,
        bins=operating_bins(cfg, healthy),
        rules=rules,
        provenance=prov,
        extractor=extractor,
    )
    windows = fit_window_docs(short_tables, base, rules=rules)
    both = pd.concat([healthy, faulty], ignore_index=True)
    clf = train_classifier(both, truth_labels(both), list(base.indicators))
    return base.model_copy(update={"classifier": clf.to_dict(), "windows": windows})


def load_range(cfg: GearboxConfig) -> tuple[float, float]:
    """Load range (N·m) the cases draw from (:func:`plan_cases`)."""
    _, _, lo, hi = _envelope(cfg)
    return lo, hi


def _version() -> str:
    from epicycle import __version__

    return __version__
