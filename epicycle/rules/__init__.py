"""Rules: baselines, designed-PFA thresholds, decisions, sensor checks and fault identification.

Public entry points (docs/architecture.md)::

    from epicycle.rules import Baseline, build_baseline, load_baseline, diagnose, evaluate
    base = load_baseline("B.json")
    report = diagnose(rec, cfg, baseline=base)      # -> Diagnosis; .to_json_dict()

Heavy parts (Monte-Carlo, evaluation) import the LPM and the pipeline lazily.
"""

from __future__ import annotations

from typing import Any

from epicycle.rules.baseline import (
    Baseline,
    build_baseline,
    commission,
    load_baseline,
)
from epicycle.rules.commissioning import commission_recordings
from epicycle.rules.diagnosis import Diagnosis, Finding, diagnose
from epicycle.rules.ruleset import RuleSet, load_rules

__all__ = [
    "Baseline",
    "Diagnosis",
    "Finding",
    "RuleSet",
    "build_baseline",
    "commission",
    "commission_recordings",
    "diagnose",
    "evaluate",
    "load_baseline",
    "load_rules",
    "monte_carlo_baseline",
]


def evaluate(*args: Any, **kwargs: Any) -> Any:
    """:func:`epicycle.rules.evaluate.evaluate` (imported on first use)."""
    from epicycle.rules.evaluate import evaluate as _evaluate

    return _evaluate(*args, **kwargs)


def monte_carlo_baseline(*args: Any, **kwargs: Any) -> Any:
    """:func:`epicycle.rules.montecarlo.monte_carlo_baseline` (imported on first use)."""
    from epicycle.rules.montecarlo import monte_carlo_baseline as _mc

    return _mc(*args, **kwargs)
