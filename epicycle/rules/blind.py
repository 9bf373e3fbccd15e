"""Blind evaluation on the independent phenomenological simulator (does detection transfer?).

The LPM sets the thresholds (the baseline's Monte-Carlo); ``epicycle evaluate`` on the LPM
then measures the detectors on the model that designed them. This module measures them on a
signal model that is not the LPM (:mod:`epicycle.models.phenomenological`), as a new user
would meet a machine: each simulated *machine* (its own mesh harmonics, paths, resonances,
confounders and sensor gain, from one machine seed) gives healthy and faulty records (sun,
planet, ring tooth faults at each severity, each regime), judged by :func:`diagnose`

* **zero-shot**: with the LPM baseline as it is;
* **commissioned**: with the LPM baseline commissioned on ``commissioning_records`` healthy
  records of the same machine (:func:`~epicycle.rules.commissioning.commission_recordings`, the
  ``epicycle baseline --from-recordings --prior`` path).

No threshold is ever fitted to these cases: they only measure. Rates carry Clopper–Pearson
intervals (Clopper & Pearson 1934): with 8–16 cases per cell a PD of 0.9 is compatible with
anything from ~0.5 to ~1.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.errors import ConfigError, SignalError
from epicycle.rules.baseline import Baseline
from epicycle.rules.commissioning import commission_recordings
from epicycle.rules.diagnosis import diagnose, extract_indicators
from epicycle.rules.identify import label_of
from epicycle.rules.ruleset import RuleSet, load_rules
from epicycle.rules.thresholds import proportion

log = logging.getLogger(__name__)

MODES = ("zero-shot", "commissioned")
BlindSimulator = Callable[..., Recording]


@dataclass(frozen=True)
class BlindSettings:
    """The blind cases (defaults: issue #17's acceptance set).

    Parameters
    ----------
    machines : int
        Simulated machines; each gets every fault × severity × regime once and
        ``healthy_per_regime`` healthy records per regime.
    duration_s, fs_hz, snr_db : float
        Record length (s), sample rate (Hz), SNR over the healthy vibration (dB).
    speed_rpm : float
        Input speed of the stationary records, rpm.
    rpm_from, rpm_to : float
        Run-up limits, rpm.
    severities : tuple of float
        Fault sizes (1: the model's reference defect).
    faults : tuple of str
        Faulty components (``sun``, ``planet``, ``ring``).
    regimes : tuple of str
        ``stationary``, ``run-up`` (or ``run-down``, ``variable-speed``).
    healthy_per_regime : int
        Healthy test records per machine and regime.
    commissioning_records : int
        Healthy records per machine for the commissioned mode (regimes in turn).
    seed : int
        Master seed of the machines and records.
    """

    machines: int = 4
    duration_s: float = 12.0
    fs_hz: float = 20480.0
    snr_db: float = 6.0
    speed_rpm: float = 1500.0
    rpm_from: float = 600.0
    rpm_to: float = 1500.0
    severities: tuple[float, ...] = (0.5, 1.0)
    faults: tuple[str, ...] = ("sun", "planet", "ring")
    regimes: tuple[str, ...] = ("stationary", "run-up")
    healthy_per_regime: int = 2
    commissioning_records: int = 3
    seed: int = 2000

    def __post_init__(self) -> None:
        if self.machines < 1:
            raise ConfigError("machines", f"must be positive, got {self.machines}")
        if self.commissioning_records < 1:
            raise ConfigError("commissioning_records", "must be positive")
        bad = set(self.faults) - {"sun", "planet", "ring"}
        if bad:
            raise ConfigError("faults", f"{sorted(bad)} are not sun, planet or ring")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able copy."""
        return asdict(self)


@dataclass(frozen=True)
class BlindCase:
    """One record of one machine: ``fault`` ``none`` for healthy and commissioning records."""

    machine: int
    machine_seed: int
    seed: int
    regime: str
    fault: str
    severity: float
    planet: int
    commissioning: bool = False

    @property
    def truth(self) -> str:
        """Class label (``none``, ``sun``, ``planet2``, ``ring``)."""
        return label_of(self.fault, self.planet if self.fault == "planet" else None)


@dataclass(frozen=True)
class BlindOutcome:
    """Verdicts of one test case in every mode, with the evidence under the decision.

    ``margin[mode][component]``: the largest ``HI − alert limit`` over the record's windows
    and the component's health indicators (all planets for ``planet``), so the evidence can be
    judged apart from the record-level decision (persistence needs several windows);
    ``windows``: indicator windows of the record.
    """

    case: BlindCase
    verdict: dict[str, str]
    identified: dict[str, str]
    error: str = ""
    margin: dict[str, dict[str, float]] = field(default_factory=dict)
    windows: int = 0


def plan_blind(
    cfg: GearboxConfig, st: BlindSettings
) -> list[tuple[list[BlindCase], list[BlindCase]]]:
    """Commissioning and test cases of every machine (seeds from ``st.seed``)."""
    if cfg.gearbox is None:
        raise ConfigError("gearbox", "the blind evaluation needs a [gearbox] section")
    rng = np.random.default_rng(st.seed)
    n_planets = cfg.gearbox.planets
    plan = []
    for m in range(st.machines):
        mseed = int(rng.integers(2**31))

        def case(regime: str, fault: str, sev: float, comm: bool = False) -> BlindCase:
            planet = int(rng.integers(1, n_planets + 1))
            seed = int(rng.integers(2**31))
            return BlindCase(m, mseed, seed, regime, fault, sev, planet, comm)  # noqa: B023

        comm = [
            case(st.regimes[i % len(st.regimes)], "none", 0.0, True)
            for i in range(st.commissioning_records)
        ]
        tests = [case(r, "none", 0.0) for r in st.regimes for _ in range(st.healthy_per_regime)]
        tests += [case(r, f, s) for f in st.faults for s in st.severities for r in st.regimes]
        plan.append((comm, tests))
    return plan


def _default_simulator() -> BlindSimulator:
    module = importlib.import_module("epicycle.models.phenomenological")
    fn: BlindSimulator = module.simulate_phenomenological
    return fn


def simulate_blind(
    cfg: GearboxConfig, case: BlindCase, st: BlindSettings, simulate: BlindSimulator | None = None
) -> Recording:
    """The record of ``case`` (phenomenological model unless ``simulate`` is given).

    Parameters
    ----------
    cfg : GearboxConfig
        The gearbox configuration.
    case : BlindCase
        Machine and record seeds, regime, fault, severity and planet of the record.
    st : BlindSettings
        Speed (rpm) or run-up range (rpm), duration (s), sampling rate (Hz) and SNR (dB).
    simulate : callable, optional
        Simulator with the keywords of ``simulate_phenomenological``; default that one.

    Returns
    -------
    Recording
        The simulated record (severity 1 for a healthy case).
    """
    sim = simulate or _default_simulator()
    return sim(
        cfg,
        seed=case.seed,
        machine_seed=case.machine_seed,
        regime=case.regime,
        speed_rpm=st.speed_rpm,
        rpm_from=st.rpm_from,
        rpm_to=st.rpm_to,
        fault=case.fault,
        severity=case.severity if case.fault != "none" else 1.0,
        planet=case.planet,
        snr_db=st.snr_db,
        duration_s=st.duration_s,
        fs_hz=st.fs_hz,
    )


def _margins(base: Baseline, table: Any) -> dict[str, float]:
    """Largest HI − alert over windows per component (planet: over all planets)."""
    out: dict[str, float] = {}
    for key, doc in base.health.items():
        hi = np.asarray(base.health_indicator(table, key), dtype=float) - doc.alert
        hi = hi[np.isfinite(hi)]
        if hi.size:
            comp = _component(key)
            out[comp] = max(out.get(comp, -np.inf), float(hi.max()))
    return out


def _judge(
    rec: Recording, case: BlindCase, cfg: GearboxConfig, bases: dict[str, Baseline], rules: RuleSet
) -> BlindOutcome:
    verdict, named, margin = {}, {}, {}
    tables: dict[str, Any] = {}
    for mode, base in bases.items():
        key = repr(sorted(base.extractor.items())) if base.extractor else ""
        if key not in tables:
            tables[key] = extract_indicators(rec, cfg, base)
        d = diagnose(rec, cfg, base, rules, table=tables[key])
        verdict[mode] = d.verdict
        comp, planet = d.identified
        named[mode] = label_of(comp, planet)
        margin[mode] = _margins(base, tables[key])
    windows = max((len(t) for t in tables.values()), default=0)
    return BlindOutcome(case, verdict, named, margin=margin, windows=windows)


def run_machine(
    cfg: GearboxConfig,
    prior: Baseline,
    comm: Sequence[BlindCase],
    tests: Sequence[BlindCase],
    st: BlindSettings,
    rules: RuleSet | None = None,
    modes: Sequence[str] = MODES,
    simulate: BlindSimulator | None = None,
) -> list[BlindOutcome]:
    """Commission (when asked) and judge every test case of one machine.

    Parameters
    ----------
    cfg : GearboxConfig
        The machine's gearbox configuration.
    prior : Baseline
        The prior (LPM) baseline: used as is in ``zero-shot`` mode and as the prior of the
        commissioning.
    comm : sequence of BlindCase
        Healthy commissioning records (simulated only in ``commissioned`` mode).
    tests : sequence of BlindCase
        Test cases to judge.
    st : BlindSettings
        Speed, duration, sampling rate and SNR of the records.
    rules : RuleSet, optional
        Decision rules; default :func:`load_rules`.
    modes : sequence of str
        Which of ``"zero-shot"`` and ``"commissioned"`` to run.
    simulate : callable, optional
        Record simulator; default the phenomenological model.

    Returns
    -------
    list of BlindOutcome
        One outcome per test case, in order; a record the pipeline refuses counts as
        ``healthy`` in every mode, with the reason kept.
    """
    rules = rules or load_rules()
    bases = {"zero-shot": prior} if "zero-shot" in modes else {}
    if "commissioned" in modes:
        recs = [simulate_blind(cfg, c, st, simulate) for c in comm]
        bases["commissioned"] = commission_recordings(recs, cfg, prior=prior, rules=rules)
    out = []
    for case in tests:
        rec = simulate_blind(cfg, case, st, simulate)
        try:
            out.append(_judge(rec, case, cfg, bases, rules))
        except SignalError as err:
            # a record the pipeline refuses is not a detection (nor a false alarm): counted
            # as "healthy" with the reason kept, as a user would see no alarm
            log.warning("machine %d case %s refused: %s", case.machine, case.truth, err)
            out.append(BlindOutcome(case, dict.fromkeys(bases, "healthy"), {}, str(err)))
    return out


def _machine_job(args: tuple[Any, ...]) -> list[BlindOutcome]:
    out = run_machine(*args)
    log.info("machine %d: %d cases judged", args[2][0].machine if args[2] else -1, len(out))
    return out


def run_blind(
    cfg: GearboxConfig,
    prior: Baseline,
    st: BlindSettings | None = None,
    *,
    rules: RuleSet | None = None,
    modes: Sequence[str] = MODES,
    workers: int = 1,
    simulate: BlindSimulator | None = None,
) -> BlindReport:
    """Plan, simulate, commission, judge and summarise (module docstring).

    Parameters
    ----------
    cfg : GearboxConfig
        The geometry (its ``[tacho]`` and ``[[sensors]]`` are simulated as configured).
    prior : Baseline
        The LPM baseline (zero-shot; the prior of the commissioned mode).
    st : BlindSettings, optional
        The cases (default: issue #17's acceptance set).
    rules : RuleSet, optional
        Default: the shipped rules.
    modes : sequence of str
        ``zero-shot`` and/or ``commissioned``.
    workers : int
        Processes, one machine each.
    simulate : callable, optional
        Replaces the phenomenological simulator (same keyword arguments).

    Returns
    -------
    BlindReport
    """
    st = st or BlindSettings()
    bad = set(modes) - set(MODES)
    if bad or not modes:
        raise ConfigError("modes", f"{sorted(bad) or modes} not among {MODES}")
    rules = rules or load_rules()
    plan = plan_blind(cfg, st)
    jobs = [(cfg, prior, c, t, st, rules, tuple(modes), simulate) for c, t in plan]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(_machine_job, jobs))
    else:
        results = [_machine_job(j) for j in jobs]
    outcomes = tuple(o for r in results for o in r)
    return BlindReport(
        settings=st.to_dict(),
        config_hash=cfg.config_hash(),
        modes={m: summarise(outcomes, m) for m in modes},
        outcomes=outcomes,
    )


def _rate(hits: int, n: int) -> dict[str, float]:
    return {**proportion(hits, n).to_dict(), "hits": float(hits)}


def _component(label: str) -> str:
    return label.rstrip("0123456789")


def summarise(outcomes: Iterable[BlindOutcome], mode: str) -> dict[str, Any]:
    """PD, PFA and naming of one mode, per component, regime and severity (CP intervals).

    ``named_component`` counts a detection as named when its component (sun / planet / ring)
    is the true one; ``named_exact`` also needs the right planet.
    """
    judged = [o for o in outcomes if mode in o.verdict]
    healthy = [o for o in judged if o.case.fault == "none"]
    faulty = [o for o in judged if o.case.fault != "none"]

    def alarm(o: BlindOutcome) -> bool:
        return o.verdict[mode] != "healthy"

    out: dict[str, Any] = {
        "case_false_alarm": _rate(sum(map(alarm, healthy)), len(healthy)),
        "false_alarm_by_regime": {
            r: _rate(sum(alarm(o) for o in healthy if o.case.regime == r), n)
            for r in sorted({o.case.regime for o in healthy})
            if (n := sum(o.case.regime == r for o in healthy))
        },
    }
    detection: dict[str, Any] = {}
    for comp in sorted({o.case.fault for o in faulty}):
        cases = [o for o in faulty if o.case.fault == comp]
        hit = [o for o in cases if alarm(o)]
        named = [o for o in hit if _component(o.identified.get(mode, "")) == comp]
        exact = [o for o in hit if o.identified.get(mode, "") == o.case.truth]
        detection[comp] = {
            "pd": _rate(len(hit), len(cases)),
            "named_component": _rate(len(named), len(hit)),
            "named_exact": _rate(len(exact), len(hit)),
            "by_regime": _cells(cases, alarm, lambda o: o.case.regime),
            "by_severity": _cells(cases, alarm, lambda o: f"{o.case.severity:g}"),
        }
    out["detection"] = detection
    hits = [o for o in faulty if alarm(o)]
    right = sum(_component(o.identified.get(mode, "")) == o.case.fault for o in hits)
    out["identification"] = _rate(right, len(hits))
    labels = sorted(
        {o.case.truth for o in judged} | {o.identified.get(mode, "none") for o in judged}
    )
    idx = {lab: i for i, lab in enumerate(labels)}
    conf = np.zeros((len(labels), len(labels)), dtype=int)
    for o in judged:
        got = o.identified.get(mode, "none") if alarm(o) else "none"
        conf[idx[o.case.truth], idx[got]] += 1
    out["labels"] = labels
    out["confusion"] = conf.tolist()
    out["refused"] = sum(bool(o.error) for o in judged)
    out["windows_per_record"] = float(np.mean([o.windows for o in judged])) if judged else 0.0
    out["evidence"] = evidence_summary(judged, mode)
    return out


def _auc(pos: Sequence[float], neg: Sequence[float]) -> float:
    """P(score of a faulty record > score of a healthy one), ties ½ (Mann–Whitney)."""
    if not pos or not neg:
        return float("nan")
    p, n = np.asarray(pos)[:, None], np.asarray(neg)[None, :]
    return float(np.mean((p > n) + 0.5 * (p == n)))


def evidence_summary(outcomes: Sequence[BlindOutcome], mode: str) -> dict[str, Any]:
    """The evidence apart from the record-level decision, per component: the fraction of
    faulty records whose own component's HI passes its alert limit in some window (and of
    healthy records that do), and the ROC-AUC of that largest margin, faulty against
    healthy records (Hanley & McNeil 1982).
    """
    healthy = [o.margin[mode] for o in outcomes if o.case.fault == "none" and mode in o.margin]
    out: dict[str, Any] = {}
    for comp in sorted({o.case.fault for o in outcomes} - {"none"}):
        faulty = [
            o.margin[mode][comp]
            for o in outcomes
            if o.case.fault == comp and comp in o.margin.get(mode, {})
        ]
        neg = [h[comp] for h in healthy if comp in h]
        out[comp] = {
            "above_alert": _rate(sum(m > 0 for m in faulty), len(faulty)),
            "healthy_above_alert": _rate(sum(m > 0 for m in neg), len(neg)),
            "roc_auc": _auc(faulty, neg),
        }
    return out


def _cells(
    cases: Sequence[BlindOutcome],
    alarm: Callable[[BlindOutcome], bool],
    key: Callable[[BlindOutcome], str],
) -> dict[str, dict[str, float]]:
    groups: dict[str, list[BlindOutcome]] = {}
    for o in cases:
        groups.setdefault(key(o), []).append(o)
    return {k: _rate(sum(map(alarm, g)), len(g)) for k, g in sorted(groups.items())}


@dataclass(frozen=True)
class BlindReport:
    """Numbers of a blind evaluation (JSON via :meth:`to_json_dict`)."""

    settings: dict[str, Any]
    config_hash: str
    modes: dict[str, dict[str, Any]]
    outcomes: tuple[BlindOutcome, ...] = field(default=(), repr=False)

    def to_json_dict(self) -> dict[str, Any]:
        """JSON-able summary, with one row per case."""
        return {
            "simulator": "phenomenological",
            "settings": self.settings,
            "config_hash": self.config_hash,
            "modes": self.modes,
            "cases": [
                {**asdict(o.case), "truth": o.case.truth, "verdict": o.verdict,
                 "identified": o.identified, "error": o.error, "margin": o.margin,
                 "windows": o.windows}
                for o in self.outcomes
            ],
        }  # fmt: skip

    def format(self) -> str:
        """Human-readable report, one block per mode."""
        rows = [
            f"blind evaluation on the phenomenological simulator: {self.settings['machines']} "
            f"machines, {self.settings['duration_s']:g} s at {self.settings['snr_db']:g} dB SNR"
        ]
        for mode, s in self.modes.items():
            rows.append(f"[{mode}]")
            rows.append(f"  case false alarms: {_fmt(s['case_false_alarm'])}")
            rows += [f"    {r}: {_fmt(v)}" for r, v in s["false_alarm_by_regime"].items()]
            for comp, d in s["detection"].items():
                rows.append(
                    f"  PD {comp}: {_fmt(d['pd'])}; named {_fmt(d['named_component'])} "
                    f"(exact {_fmt(d['named_exact'])})"
                )
                rows += [f"    {r}: {_fmt(v)}" for r, v in d["by_regime"].items()]
                rows += [f"    severity {k}: {_fmt(v)}" for k, v in d["by_severity"].items()]
            rows.append(f"  component named correctly: {_fmt(s['identification'])}")
            rows.append(
                f"  evidence ({s['windows_per_record']:.1f} windows per record; any window "
                "over the alert limit, faulty / healthy records; ROC-AUC):"
            )
            rows += [
                f"    {c}: {_fmt(e['above_alert'])} / {_fmt(e['healthy_above_alert'])}; "
                f"AUC {e['roc_auc']:.2f}"
                for c, e in s["evidence"].items()
            ]
            width = max(len(x) for x in s["labels"]) + 2
            rows.append("  confusion (rows: true, columns: identified; undetected → none)")
            rows.append("  " + " " * width + "".join(f"{x:>{width}}" for x in s["labels"]))
            rows += [
                "  " + f"{t:<{width}}" + "".join(f"{v:>{width}}" for v in r)
                for t, r in zip(s["labels"], s["confusion"], strict=True)
            ]
        return "\n".join(rows)


def _fmt(r: dict[str, float]) -> str:
    if not r.get("n"):
        return "n/a (0 cases)"
    return f"{r['value']:.3f} [{r['low']:.3f}, {r['high']:.3f}] ({int(r['hits'])}/{int(r['n'])})"
