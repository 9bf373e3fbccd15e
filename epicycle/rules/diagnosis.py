"""Batch diagnosis of one recording: sensor checks → indicators → rules → findings → verdict.

``diagnose(rec, cfg, baseline=None, rules=None)`` returns a :class:`Diagnosis` whose
``to_json_dict()`` is the Diagnosis JSON of docs/architecture.md. Each rule group (component
instance) is judged on its characteristic function — the fused health indicator, or each indicator —
windows outside the rule's gates or needing a failed sensor are not judged, and the level a
recording reached is its finding's severity. The batch decision is about the record
(``decision="record"``): a level is raised when the largest of the n judged windows exceeds
the level's limit at the Šidák per-window PFA, or when k of them exceed the limit whose
binomial tail is the designed PFA (:mod:`epicycle.rules.record_decision`), so that a record
of one window or of many has the designed false-alarm probability per record; k-of-n
persistence on per-window limits, which a record of one window can never meet, is the
streaming form
(``decision="persistence"``: the hysteresis / k-of-n machine of :mod:`epicycle.rules.decide`,
the ObsPy trigger model). A record shorter than the baseline's window is one window, judged
with the baseline's limits of that window length (:mod:`epicycle.rules.window_classes`).
Sensor problems are findings of component ``"sensor"`` (indicator
``"sensor:<check>:<channel>"``): they block machine alarms and never count as gear faults or
raise the verdict.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.errors import ConfigError
from epicycle.rules import decide
from epicycle.rules.baseline import ALL, Baseline, _column
from epicycle.rules.extract import extract_indicators as extract_indicators
from epicycle.rules.fusion import max_score, sidak_limit
from epicycle.rules.identify import Evidence, identify
from epicycle.rules.record_decision import count_rank, count_test_pfa, max_test_pfa
from epicycle.rules.ruleset import Group, Rule, RuleSet, load_rules
from epicycle.rules.sensor_health import SensorFinding, blocked_sensors, check_recording
from epicycle.rules.window_classes import record_table

if TYPE_CHECKING:
    from epicycle.pipeline.trace import IndicatorTrace

log = logging.getLogger(__name__)

_FAULT_EVENT = {"sun": "sun", "planet": "planet", "ring": "ring"}
_SEVERITY = {"alert": decide.ALERT, "alarm": decide.ALARM}
#: Designed PFA → the per-window PFA a limit is set at.
PfaScale = Callable[[float], float]


@dataclass(frozen=True)
class Finding:
    """One finding of the Diagnosis JSON."""

    component: str
    planet: int | None
    severity: str
    indicator: str
    value: float
    threshold: float
    fault_order: float | None
    shaft: str | None

    def to_json_dict(self) -> dict[str, Any]:
        """The finding object of the Diagnosis JSON of docs/architecture.md."""
        return {
            "component": self.component,
            "planet": self.planet,
            "severity": self.severity,
            "indicator": self.indicator,
            "value": _json_float(self.value),
            "threshold": _json_float(self.threshold),
            "fault_order": _json_float(self.fault_order),
            "shaft": self.shaft,
        }


def _json_float(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass(frozen=True)
class Diagnosis:
    """Diagnosis of one recording (the Diagnosis JSON fields of docs/architecture.md + evidence)."""

    recording: str
    verdict: str
    operating: dict[str, Any]
    findings: tuple[Finding, ...]
    indicators: dict[str, float]
    sensor_findings: tuple[SensorFinding, ...] = ()
    evidence: tuple[Evidence, ...] = ()
    identified: tuple[str, int | None] = ("none", None)
    contributions: dict[str, list[tuple[str, float]]] = field(default_factory=dict)
    #: What the judged table was computed from (speed, order track, averages) for the report;
    #: not part of the JSON. ``None`` when the table was given to :func:`diagnose`.
    trace: IndicatorTrace | None = field(default=None, compare=False, repr=False)

    def to_json_dict(self) -> dict[str, Any]:
        """The Diagnosis JSON of docs/architecture.md (sensor findings: component ``"sensor"``)."""
        sensor = [
            {
                "component": "sensor",
                "planet": None,
                "severity": "alert",
                "indicator": f"sensor:{f.check}:{f.channel}",
                "value": _json_float(f.value),
                "threshold": _json_float(f.limit),
                "fault_order": None,
                "shaft": None,
            }
            for f in self.sensor_findings
        ]
        return {
            "recording": self.recording,
            "verdict": self.verdict,
            "operating": self.operating,
            "findings": [f.to_json_dict() for f in self.findings] + sensor,
            "indicators": {k: _json_float(v) for k, v in self.indicators.items()},
        }


# --------------------------------------------------------------------------- judging


@dataclass(frozen=True)
class GroupResult:
    """Outcome of one rule group on one table."""

    group: Group
    indicator: str
    level: int
    value: float
    threshold: float
    score: float
    evidence_margin: float = math.nan


def evidence_margin(
    table: pd.DataFrame, base: Baseline | None, group: Group, judged: NDArray[np.bool_]
) -> float:
    """How far the group's fault-specific evidence exceeds its own alert limit, in z-units.

    The median over the judged windows of max-z over the rule's ``evidence`` columns, minus
    the Šidák alert limit of that many columns (:mod:`epicycle.rules.fusion`); NaN when the
    rule names no evidence. The median, not the max: a fault is present in every window.

    Parameters
    ----------
    table : DataFrame
        The judged indicator table.
    base : Baseline, optional
        The baseline (limits of the evidence columns).
    group : Group
        The rule group (its ``evidence`` columns).
    judged : ndarray of bool
        Windows that were judged (not gated out).
    """
    if base is None or not judged.any():
        return math.nan
    names = [c for c in group.columns if group.rule.is_evidence(c) and c in base.indicators]
    if not names:
        names = [
            c
            for c in group.columns
            if group.rule.is_evidence(c, fallback=True) and c in base.indicators
        ]
    if not names:
        return math.nan
    z = max_score(base.exceedance_z(table.loc[judged], names))
    if not np.isfinite(z).any():
        return math.nan
    return float(np.nanmedian(z)) - sidak_limit(len(names), base.pfa_alert)


def per_window_pfa(pfa: float, windows: int) -> float:
    """Šidák per-window PFA giving ``pfa`` for the largest of ``windows`` windows."""
    return max_test_pfa(pfa, windows, count_test=False)


def _level_value(
    base: Baseline, name: str, ref: float | str, bin_key: str, scale: PfaScale
) -> float:
    if not isinstance(ref, str):
        return float(ref)
    pfa = scale(base.pfa_of(ref))
    if name.startswith("hi:"):
        return base.health_limit(name[3:], pfa)
    return base.tail(name, bin_key).threshold(pfa)


def _per_window(pfa: float) -> float:
    return pfa


def rule_levels(
    base: Baseline | None, rule: Rule, name: str, bin_key: str, scale: PfaScale = _per_window
) -> decide.Levels:
    """On/off levels of one series; baseline references at the per-window PFA ``scale``
    gives for the designed one (default: the per-window design itself).

    Parameters
    ----------
    base : Baseline or None
        The baseline the rule's ``alert``/``alarm``/``pfa:<p>`` references resolve in (None:
        the rule's levels must be numbers).
    rule : Rule
        The rule (on and off levels of alert and alarm).
    name : str
        The series (indicator or ``hi:<key>``).
    bin_key : str
        Operating bin of the window(s).
    scale : callable
        Designed PFA → per-window PFA (Šidák over a record's windows for the record decision).

    Returns
    -------
    decide.Levels
        Alert on/off and alarm on/off levels, ordered so that off ≤ on and alarm ≥ alert.
    """
    refs = (rule.alert, rule.alert_off, rule.alarm, rule.alarm_off)
    if base is None:
        if any(isinstance(r, str) for r in refs):
            raise ConfigError(f"rules.{rule.name}", "levels refer to a baseline but none is given")
        vals = [float(r) for r in refs]
    else:
        vals = [_level_value(base, name, r, bin_key, scale) for r in refs]
    a_on, a_off, m_on, m_off = vals
    return decide.Levels(a_on, min(a_off, a_on), max(m_on, a_on), min(m_off, max(m_on, a_on)))


def group_series(
    table: pd.DataFrame, base: Baseline | None, group: Group
) -> list[tuple[str, NDArray[np.float64], NDArray[np.str_]]]:
    """The series a rule group judges: its fused HI when the rule asks for one and the
    baseline has it, else each of its indicators (operating-point normalised); each with the
    operating bin of every window.
    """
    bins = base.bins.keys_of(table) if base is not None else np.full(len(table), ALL)
    if group.rule.health_indicator and base is not None and group.key in base.health:
        return [
            (f"hi:{group.key}", base.health_indicator(table, group.key), np.full(len(table), ALL))
        ]
    prepared = base.prepare(table) if base is not None else table
    return [
        (name, _column(prepared, name), bins)
        for name in group.columns
        if base is None or name in base.indicators
    ]


def _score(base: Baseline | None, name: str, value: float, bin_key: str) -> float:
    if base is None or not math.isfinite(value):
        return 0.0
    if name.startswith("hi:"):
        pfa = base.health[name[3:]].pfa_at(value)
    else:
        pfa = float(base.tail(name, bin_key).pfa_at(value)[0])
    return float(min(-math.log10(max(pfa, 1e-300)), 300.0))


def _record_level(
    values: NDArray[np.float64],
    max_levels: Sequence[decide.Levels],
    count_levels: Sequence[decide.Levels] | None,
    r: int,
    judged: NDArray[np.bool_],
) -> tuple[int, Sequence[decide.Levels]]:
    """Highest level that the max test or the count test raises
    (:mod:`epicycle.rules.record_decision`), and the levels of the test that raised it.
    """
    idx = [int(i) for i in np.flatnonzero(judged)]
    for target in (decide.ALARM, decide.ALERT):
        if any(values[i] >= max_levels[i].on(target) for i in idx):
            return target, max_levels
        hits = sum(values[i] >= count_levels[i].on(target) for i in idx) if count_levels else 0
        if count_levels is not None and hits >= r:
            return target, count_levels
    return decide.HEALTHY, max_levels


def judge_group(
    table: pd.DataFrame,
    base: Baseline | None,
    group: Group,
    bad_sensors: Sequence[str] = (),
    decision: str = "record",
) -> GroupResult | None:
    """Judge one group; the strongest series' outcome (None: unjudged).

    ``decision``: ``"record"`` (the batch: Šidák over the judged windows, module docstring)
    or ``"persistence"`` (the streaming machine of :mod:`epicycle.rules.decide`).

    Parameters
    ----------
    table : DataFrame
        The indicator table.
    base : Baseline, optional
        The baseline the limits come from.
    group : Group
        The rule group (rule, component, indicators).
    bad_sensors : sequence of str
        Channels whose sensor checks failed (their alarms are blocked).
    decision : str
        ``"record"`` or ``"persistence"``.
    """
    if decision not in ("record", "persistence"):
        raise ValueError(f"decision must be 'record' or 'persistence', got {decision!r}")
    rule = group.rule
    gates = decide.gate_mask(table, rule.gates, bad_sensors)
    best: GroupResult | None = None
    for name, values, bins in group_series(table, base, group):
        judged = gates & np.isfinite(values)
        if not judged.any():
            continue
        n = int(judged.sum())
        r = count_rank(rule.persistence.k, n)
        keys = [str(b) for b in np.unique(bins)]
        if decision == "record":
            by_max = functools.partial(max_test_pfa, windows=n, count_test=r > 0)
            per_bin = {b: rule_levels(base, rule, name, b, by_max) for b in keys}
            count_levels = None
            if r:
                by_count = functools.partial(count_test_pfa, windows=n, r=r)
                per_count = {b: rule_levels(base, rule, name, b, by_count) for b in keys}
                count_levels = [per_count[str(b)] for b in bins]
            level, levels = _record_level(
                values, [per_bin[str(b)] for b in bins], count_levels, r, judged
            )
        else:
            per_bin = {b: rule_levels(base, rule, name, b) for b in keys}
            levels = [per_bin[str(b)] for b in bins]
            reported, state = decide.run(
                values,
                levels,
                k=rule.persistence.k,
                n=rule.persistence.n,
                gates=gates,
                latch=rule.latch,
            )
            level = int(reported.max()) if rule.latch else state.reported
        level = min(level, _SEVERITY[rule.severity])
        i = int(np.flatnonzero(judged)[np.argmax(values[judged])])
        lv = levels[i]
        thr = lv.alarm_on if level == decide.ALARM else lv.alert_on
        res = GroupResult(
            group,
            name,
            level,
            float(values[i]),
            thr,
            _score(base, name, float(values[i]), str(bins[i])),
            evidence_margin(table, base, group, judged),
        )
        if best is None or (res.level, res.score) > (best.level, best.score):
            best = res
    return best


def judge_table(
    table: pd.DataFrame,
    base: Baseline | None,
    rules: RuleSet,
    bad_sensors: Sequence[str] = (),
    decision: str = "record",
) -> list[GroupResult]:
    """Judge every rule group present in an indicator table (``decision``: :func:`judge_group`).

    Parameters
    ----------
    table : DataFrame
        The indicator table.
    base : Baseline, optional
        The baseline the limits come from.
    rules : RuleSet
        The rules.
    bad_sensors : sequence of str
        Channels whose sensor checks failed.
    decision : str
        ``"record"`` or ``"persistence"``.
    """
    out = []
    for group in rules.groups(table.columns).values():
        res = judge_group(table, base, group, bad_sensors, decision)
        if res is not None:
            out.append(res)
    return out


@dataclass(frozen=True)
class JudgedSeries:
    """One series a rule judges, per window, with its on levels (for trends with limits).

    ``values`` is NaN where the rule's gates close (drawn as gaps); ``alert`` and ``alarm``
    are the on levels of each window's operating bin, in the series' unit.
    """

    group: str
    name: str
    values: NDArray[np.float64]
    alert: NDArray[np.float64]
    alarm: NDArray[np.float64]


def judged_series(
    table: pd.DataFrame,
    base: Baseline | None,
    rules: RuleSet,
    bad_sensors: Sequence[str] = (),
) -> list[JudgedSeries]:
    """Every series :func:`judge_table` judges, with the levels it judges them against.

    Parameters
    ----------
    table : DataFrame
        Indicator table, one row per window.
    base : Baseline, optional
        Healthy baseline (levels that refer to it need it).
    rules : RuleSet
        Decision rules.
    bad_sensors : sequence of str
        Channels whose sensor check failed (their windows are gated).

    Returns
    -------
    list of JudgedSeries
        One per (group, series), in the rules' group order.
    """
    out = []
    for group in rules.groups(table.columns).values():
        rule = group.rule
        if not rule.enabled:
            continue
        gates = decide.gate_mask(table, rule.gates, bad_sensors)
        for name, values, bins in group_series(table, base, group):
            per_bin = {str(b): rule_levels(base, rule, name, str(b)) for b in np.unique(bins)}
            levels = [per_bin[str(b)] for b in bins]
            out.append(
                JudgedSeries(
                    group.key,
                    name,
                    np.where(gates, np.asarray(values, dtype=np.float64), np.nan),
                    np.array([lv.alert_on for lv in levels], dtype=np.float64),
                    np.array([lv.alarm_on for lv in levels], dtype=np.float64),
                )
            )
    return out


# --------------------------------------------------------------------------- diagnosis


def _shaft(cfg: GearboxConfig) -> str | None:
    if cfg.tacho is not None:
        return cfg.tacho.shaft
    if cfg.operating is not None and cfg.operating.shaft:
        return cfg.operating.shaft
    return cfg.gearbox.input if cfg.gearbox is not None else None


def _fault_order(cfg: GearboxConfig, component: str, shaft: str | None) -> float | None:
    event = _FAULT_EVENT.get(component)
    if event is None or cfg.gearbox is None or shaft is None:
        return None
    from epicycle.kinematics import GearTrain

    return GearTrain.from_config(cfg).orders(shaft).get(event)


def operating_summary(table: pd.DataFrame, cfg: GearboxConfig) -> dict[str, Any]:
    """The ``operating`` object: shaft, rpm range, regime of the judged windows."""
    lo, hi = _column(table, "rpm_min"), _column(table, "rpm_max")
    regimes = sorted(set(table["regime"].astype(str))) if "regime" in table else []
    regime = None if not regimes else regimes[0] if len(regimes) == 1 else "variable"
    if regime in ("variable-load", "variable-speed"):
        regime = "variable"
    return {
        "shaft": _shaft(cfg),
        "rpm_min": _json_float(float(np.nanmin(lo))) if np.isfinite(lo).any() else None,
        "rpm_max": _json_float(float(np.nanmax(hi))) if np.isfinite(hi).any() else None,
        "regime": regime,
    }


def _summary(table: pd.DataFrame, base: Baseline | None) -> dict[str, float]:
    from epicycle.rules.baseline import indicator_columns

    names = indicator_columns(table)
    medians = np.nanmedian(table[names].to_numpy(dtype=np.float64), axis=0) if names else []
    out = {c: float(m) for c, m in zip(names, medians, strict=True)}
    if base is not None:
        for key, doc in base.health.items():
            if all(n in table for n in doc.indicators):
                hi = base.health_indicator(table, key)
                # an HI none of whose windows could be judged has no median (not a warning)
                out[f"hi:{key}"] = float(np.nanmedian(hi)) if np.isfinite(hi).any() else math.nan
    return out


def contributions(
    table: pd.DataFrame, base: Baseline, key: str, top: int = 5
) -> list[tuple[str, float]]:
    """Indicators that carry a fused HI: median |z| per indicator, largest first.

    Parameters
    ----------
    table : DataFrame
        The judged indicator table.
    base : Baseline
        The baseline (whitening of the HI).
    key : str
        The health indicator's key (component).
    top : int
        Indicators to list.
    """
    doc = base.health[key]
    absz = np.abs(base.zscores(table, doc.indicators))
    seen = np.isfinite(absz).any(axis=0)  # an indicator NaN in every window has no median
    z = np.full(absz.shape[1], np.nan)
    if seen.any():
        z[seen] = np.nanmedian(absz[:, seen], axis=0)
    order = np.argsort(-np.nan_to_num(z))[:top]
    return [(doc.indicators[i], float(z[i])) for i in order]


def findings_of(
    results: Sequence[GroupResult], cfg: GearboxConfig
) -> tuple[list[Finding], list[Evidence]]:
    """Findings (level ≥ alert) and identification evidence from group results."""
    shaft = _shaft(cfg)
    findings, evidence = [], []
    for r in results:
        comp = r.group.rule.component
        evidence.append(
            Evidence(r.group.key, comp, r.group.planet, r.score, r.level, r.evidence_margin)
        )
        if r.level >= decide.ALERT:
            findings.append(
                Finding(
                    comp,
                    r.group.planet,
                    decide.LEVEL_NAMES[r.level],
                    r.indicator,
                    r.value,
                    r.threshold,
                    _fault_order(cfg, comp, shaft),
                    shaft,
                )
            )
    findings.sort(key=lambda f: (-_SEVERITY[f.severity], f.component))
    return findings, evidence


def diagnose(
    rec: Recording,
    cfg: GearboxConfig,
    baseline: Baseline | None = None,
    rules: RuleSet | None = None,
    *,
    table: pd.DataFrame | None = None,
    decision: str = "record",
) -> Diagnosis:
    """Diagnose one recording (see the module docstring).

    Parameters
    ----------
    rec : Recording
        The recording.
    cfg : GearboxConfig
        Its gearbox config; in generic mode a commissioned baseline is required.
    baseline : Baseline, optional
        Healthy baseline; without one only rules with literal levels can fire.
    rules : RuleSet, optional
        Default: the shipped ``configs/rules_default.toml``.
    table : DataFrame, optional
        Precomputed indicator table (skips extraction).
    decision : str
        ``"record"`` (default: one decision about the record at the designed PFA per record)
        or ``"persistence"`` (k-of-n over windows, the daemon's rule).
    """
    if cfg.generic and baseline is None:
        raise ConfigError(
            "baseline",
            "generic mode (no [gearbox]) needs a commissioned baseline: run "
            "`epicycle baseline --config C --from-recordings FILES... --out B.json`",
        )
    rules = rules or load_rules()
    sensor = check_recording(rec, cfg)
    bad = blocked_sensors(sensor)
    trace = None
    if table is None:
        # the pipeline (scipy, numba kernels) loads only when a table is computed
        from epicycle.pipeline.trace import IndicatorTrace

        trace = IndicatorTrace()
        table, baseline = record_table(rec, cfg, baseline, trace)
    results = judge_table(table, baseline, rules, bad, decision)
    findings, evidence = findings_of(results, cfg)
    identified = identify(evidence)
    # the identified component's finding first: readers (and the demo table) take the head
    findings.sort(key=lambda f: (f.component, f.planet) != identified)
    verdict = max((_SEVERITY[f.severity] for f in findings), default=decide.HEALTHY)
    contrib = {}
    if baseline is not None:
        contrib = {
            f.indicator: contributions(table, baseline, f.indicator[3:])
            for f in findings
            if f.indicator.startswith("hi:")
        }
    return Diagnosis(
        recording=rec.source,
        verdict=decide.LEVEL_NAMES[verdict],
        operating=operating_summary(table, cfg),
        findings=tuple(findings),
        indicators=_summary(table, baseline),
        sensor_findings=tuple(sensor),
        evidence=tuple(evidence),
        identified=identified,
        contributions=contrib,
        trace=trace,
    )


def diagnosis_list_json(items: Sequence[Diagnosis]) -> list[Mapping[str, Any]]:
    """The list ``epicycle diagnose`` prints."""
    return [d.to_json_dict() for d in items]
