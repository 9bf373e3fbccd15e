"""Batch diagnosis of one recording: sensor checks → indicators → rules → findings → verdict.

``diagnose(rec, cfg, baseline=None, rules=None)`` returns a :class:`Diagnosis` whose
``to_json_dict()`` is ARCHITECTURE's Diagnosis JSON. Each rule group (component instance) is
judged on its characteristic function — the fused health indicator, or each indicator — by the
hysteresis / k-of-n machine of :mod:`epicycle.rules.decide` (the ObsPy trigger model),
windows outside the rule's gates or needing a failed sensor are not judged, and the level a
recording reached is its finding's severity. Sensor problems are findings of component
``"sensor"`` (indicator ``"sensor:<check>:<channel>"``): they block machine alarms and never
count as gear faults or raise the verdict.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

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
from epicycle.rules.ruleset import Group, Rule, RuleSet, load_rules
from epicycle.rules.sensor_health import SensorFinding, blocked_sensors, check_recording

log = logging.getLogger(__name__)

_FAULT_EVENT = {"sun": "sun", "planet": "planet", "ring": "ring"}
_SEVERITY = {"alert": decide.ALERT, "alarm": decide.ALARM}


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
        """The finding object of ARCHITECTURE's Diagnosis JSON."""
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
    """Diagnosis of one recording (fields of ARCHITECTURE's Diagnosis JSON, plus evidence)."""

    recording: str
    verdict: str
    operating: dict[str, Any]
    findings: tuple[Finding, ...]
    indicators: dict[str, float]
    sensor_findings: tuple[SensorFinding, ...] = ()
    evidence: tuple[Evidence, ...] = ()
    identified: tuple[str, int | None] = ("none", None)
    contributions: dict[str, list[tuple[str, float]]] = field(default_factory=dict)

    def to_json_dict(self) -> dict[str, Any]:
        """ARCHITECTURE's Diagnosis JSON (sensor findings as component ``"sensor"``)."""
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
    """
    names = [
        c for c in group.columns if group.rule.is_evidence(c) and base and c in base.indicators
    ]
    if base is None or not names or not judged.any():
        return math.nan
    z = max_score(base.exceedance_z(table.loc[judged], names))
    if not np.isfinite(z).any():
        return math.nan
    return float(np.nanmedian(z)) - sidak_limit(len(names), base.pfa_alert)


def _levels(base: Baseline | None, rule: Rule, name: str, bin_key: str) -> decide.Levels:
    refs = (rule.alert, rule.alert_off, rule.alarm, rule.alarm_off)
    if base is None:
        if any(isinstance(r, str) for r in refs):
            raise ConfigError(f"rules.{rule.name}", "levels refer to a baseline but none is given")
        vals = [float(r) for r in refs]
    else:
        vals = [base.level(name, r, bin_key) for r in refs]
    a_on, a_off, m_on, m_off = vals
    return decide.Levels(a_on, min(a_off, a_on), max(m_on, a_on), min(m_off, max(m_on, a_on)))


def _series(
    table: pd.DataFrame, base: Baseline | None, group: Group
) -> list[tuple[str, NDArray[np.float64], NDArray[np.str_]]]:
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


def judge_group(
    table: pd.DataFrame, base: Baseline | None, group: Group, bad_sensors: Sequence[str] = ()
) -> GroupResult | None:
    """Run the decision machine of one group; the strongest series' outcome (None: unjudged)."""
    rule = group.rule
    gates = decide.gate_mask(table, rule.gates, bad_sensors)
    best: GroupResult | None = None
    for name, values, bins in _series(table, base, group):
        per_bin = {str(b): _levels(base, rule, name, str(b)) for b in np.unique(bins)}
        levels = [per_bin[str(b)] for b in bins]
        reported, state = decide.run(
            values,
            levels,
            k=rule.persistence.k,
            n=rule.persistence.n,
            gates=gates,
            latch=rule.latch,
        )
        judged = gates & np.isfinite(values)
        if not judged.any():
            continue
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
) -> list[GroupResult]:
    """Judge every rule group present in an indicator table."""
    out = []
    for group in rules.groups(table.columns).values():
        res = judge_group(table, base, group, bad_sensors)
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
        for name, values, bins in _series(table, base, group):
            per_bin = {str(b): _levels(base, rule, name, str(b)) for b in np.unique(bins)}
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

    out = {c: float(np.nanmedian(_column(table, c))) for c in indicator_columns(table)}
    if base is not None:
        for key, doc in base.health.items():
            if all(n in table for n in doc.indicators):
                out[f"hi:{key}"] = float(np.nanmedian(base.health_indicator(table, key)))
    return out


def contributions(
    table: pd.DataFrame, base: Baseline, key: str, top: int = 5
) -> list[tuple[str, float]]:
    """Indicators that carry a fused HI: median |z| per indicator, largest first."""
    doc = base.health[key]
    z = np.nanmedian(np.abs(base.zscores(table, doc.indicators)), axis=0)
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
    table = extract_indicators(rec, cfg, baseline) if table is None else table
    results = judge_table(table, baseline, rules, bad)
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
    )


def diagnosis_list_json(items: Sequence[Diagnosis]) -> list[Mapping[str, Any]]:
    """The list ``epicycle diagnose`` prints."""
    return [d.to_json_dict() for d in items]
