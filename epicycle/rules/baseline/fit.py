"""Fitting a baseline to healthy (and optionally faulty) indicator tables.

See :mod:`epicycle.rules.baseline` for the method: per-bin tail models with run-counted limit
intervals, fused health indicators, detection rates.
"""

from __future__ import annotations

import datetime as _dt
import logging
import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from epicycle.rules.baseline.schema import (
    ALL,
    MIN_BIN_GROUPS,
    MIN_BIN_SAMPLES,
    Baseline,
    BinDoc,
    Bins,
    HealthDoc,
    IndicatorDoc,
    Provenance,
    _bin_doc,
    _column,
    indicator_columns,
)
from epicycle.rules.calibration import cross_validated_pfa
from epicycle.rules.fusion import hi_limit, shrunk_correlation
from epicycle.rules.normalise import fit_normaliser
from epicycle.rules.ruleset import (
    Fusion,
    RuleSet,
    component_of,
)
from epicycle.rules.thresholds import (
    exceedance_rate,
    fit_tail,
)

log = logging.getLogger(__name__)


def _fit_indicator(
    x: NDArray[np.float64],
    keys: NDArray[np.str_],
    pfas: tuple[float, float],
    kind: str,
    groups: NDArray[np.int_] | None = None,
) -> dict[str, BinDoc]:
    finite = np.isfinite(x)
    tail = fit_tail(x, kind=kind, n_eff=_runs_in(groups, finite))  # type: ignore[arg-type]
    bins = {ALL: _bin_doc(tail, *pfas)}
    for key in np.unique(keys):
        rows = (keys == key) & finite
        xs = x[rows]
        # windows of one run are correlated: a bin needs enough *runs*, not just windows
        runs = _runs_in(groups, rows)
        enough_runs = runs is None or runs >= MIN_BIN_GROUPS
        if key != ALL and xs.size >= MIN_BIN_SAMPLES and enough_runs and np.std(xs) > 0:
            tail = fit_tail(xs, kind=kind, n_eff=runs)  # type: ignore[arg-type]
            bins[str(key)] = _bin_doc(tail, *pfas)
    return bins


def _runs_in(groups: NDArray[np.int_] | None, rows: NDArray[np.bool_]) -> int | None:
    """Distinct runs among ``rows`` (the effective sample size of their tail), if known."""
    return None if groups is None else int(np.unique(groups[rows]).size)


def health_groups(columns: Iterable[str], rules: RuleSet | None) -> dict[str, tuple[str, ...]]:
    """Component key → indicators fused into its HI (rules file, else the naming rule)."""
    cols = list(columns)
    if rules is not None:
        return {key: g.columns for key, g in rules.groups(cols).items() if g.rule.health_indicator}
    out: dict[str, list[str]] = {}
    for col in cols:
        comp, planet = component_of(col)
        out.setdefault(f"{comp}{planet}" if planet else comp, []).append(col)
    return {k: tuple(v) for k, v in out.items()}


def health_fusions(columns: Iterable[str], rules: RuleSet | None) -> dict[str, Fusion]:
    """Component key → fusion of its HI (``t2`` without a rules file)."""
    if rules is None:
        return {}
    return {key: g.rule.fusion for key, g in rules.groups(list(columns)).items()}


def _health_docs(
    base: Baseline,
    table: pd.DataFrame,
    groups: Mapping[str, tuple[str, ...]],
    fusions: Mapping[str, Fusion],
) -> dict[str, HealthDoc]:
    out = {}
    for key, names in groups.items():
        z = base.zscores(table, names)
        n = float(np.count_nonzero(np.all(np.isfinite(z), axis=1)))
        corr = shrunk_correlation(z)
        fusion = fusions.get(key, "t2")
        p = len(names)
        out[key] = HealthDoc(
            indicators=tuple(names),
            correlation=tuple(tuple(r) for r in corr.tolist()),
            n=n,
            alert=hi_limit(fusion, p, n, base.pfa_alert),
            alarm=hi_limit(fusion, p, n, base.pfa_alarm),
            fusion=fusion,
        )
    return out


def build_baseline(
    healthy: pd.DataFrame,
    *,
    faulty: pd.DataFrame | None = None,
    pfa_alert: float = 1e-2,
    pfa_alarm: float = 1e-3,
    bins: Bins | None = None,
    rules: RuleSet | None = None,
    tail_kind: str = "auto",
    provenance: Provenance | None = None,
    extractor: Mapping[str, Any] | None = None,
    normalise: bool = False,
    held_out_check: bool = True,
) -> Baseline:
    """Fit a baseline on a table of healthy windows (LPM runs or a machine's recordings).

    Parameters
    ----------
    healthy : DataFrame
        Indicator table(s) of healthy operation (``indicators()`` rows, concatenated).
    faulty : DataFrame, optional
        Faulty windows with a ``fault`` column; gives the detection rates (PD) per indicator
        and per component HI at both limits, per fault.
    pfa_alert, pfa_alarm : float
        Designed false-alarm probabilities per evaluated window.
    bins : Bins, optional
        Operating bins (default: one pooled bin).
    rules : RuleSet, optional
        Which indicators feed which HI (default: the naming rule).
    tail_kind : str
        ``auto``, ``normal``, ``gpd`` or ``empirical`` (:func:`~thresholds.fit_tail`).
    normalise : bool
        Fit an operating-point normaliser (:mod:`epicycle.rules.normalise`) when the table
        has operating covariates and enough windows. Off by default: on the LPM Monte-Carlo
        it raised detection but also the observed false-alarm rate of fresh cases above the
        design (heteroscedastic residuals), see the rules issue report.
    provenance : Provenance, optional
        Where the healthy table came from (default: ``kind="lpm"`` with this version).
    extractor : Mapping, optional
        How the indicators were computed (stored for diagnosis, :mod:`epicycle.rules.extract`).
    held_out_check : bool
        Estimate each limit's held-out PFA by cross-validation over runs
        (:func:`~epicycle.rules.calibration.cross_validated_pfa`, the ``calibration`` field);
        off where the field is not kept (window classes).

    Returns
    -------
    Baseline
        The fitted baseline (JSON document, :mod:`epicycle.rules.baseline.schema`).
    """
    bins = bins or Bins()
    names = indicator_columns(healthy)
    if not names:
        raise ValueError("build_baseline: the healthy table has no indicator columns")
    keys = bins.keys_of(healthy)
    pfas = (pfa_alert, pfa_alarm)
    groups = _groups(healthy)
    norm = fit_normaliser(healthy, names) if normalise else None
    prepared = norm.apply(healthy) if norm is not None else healthy
    docs = {}
    for name in names:
        comp, planet = component_of(name)
        bin_docs = _fit_indicator(_column(prepared, name), keys, pfas, tail_kind, groups)
        docs[name] = IndicatorDoc(component=comp, planet=planet, bins=bin_docs)
    base = Baseline(
        pfa_alert=pfa_alert,
        pfa_alarm=pfa_alarm,
        bins=bins,
        indicators=docs,
        extractor=dict(extractor or {}),
        normaliser=norm,
        calibration=cross_validated_pfa(prepared, names, groups, pfas, tail_kind)
        if groups is not None and held_out_check
        else {},
        provenance=provenance or _provenance("lpm"),
    )
    base = base.model_copy(
        update={
            "health": _health_docs(
                base, healthy, health_groups(names, rules), health_fusions(names, rules)
            )
        }
    )
    if faulty is not None and len(faulty):
        base = base.model_copy(update={"detection": detection_rates(base, faulty)})
    return base


def _groups(table: pd.DataFrame) -> NDArray[np.int_] | None:
    for col in ("case", "recording"):
        if col in table:
            return pd.factorize(table[col])[0]
    return None


def _provenance(kind: str, **fields: Any) -> Provenance:
    from epicycle import __version__

    now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return Provenance(created_utc=now, package_version=__version__, kind=kind, **fields)


def detection_rates(base: Baseline, faulty: pd.DataFrame) -> dict[str, dict[str, dict[str, float]]]:
    """PD at the alert and alarm limits per indicator / HI and per fault label.

    The label is ``<fault>@<severity>`` when the table has a ``severity`` column (Monte-Carlo
    tables), else the ``fault`` column, else ``"fault"``.
    """
    labels = faulty["fault"].astype(str) if "fault" in faulty else pd.Series("fault", faulty.index)
    if "severity" in faulty:
        labels = labels + "@" + faulty["severity"].map(lambda v: f"{float(v):g}")
    keys = base.bins.keys_of(faulty)
    prepared = base.prepare(faulty)
    out: dict[str, dict[str, dict[str, float]]] = {}
    for fault in sorted(set(labels)):
        rows = (labels == fault).to_numpy()
        sub, prepared_sub = faulty.loc[rows], prepared.loc[rows]
        for name in base.indicators:
            x = _column(prepared_sub, name)
            if np.isfinite(x).any():  # PD is undefined without a judged window
                out.setdefault(name, {})[fault] = _pd_indicator(base, name, x, keys[rows])
        for key in base.health:
            hi = base.health_indicator(sub, key)
            doc = base.health[key]
            if not np.isfinite(hi).any():
                continue
            out.setdefault(f"hi:{key}", {})[fault] = {
                "alert": exceedance_rate(hi, doc.alert).value,
                "alarm": exceedance_rate(hi, doc.alarm).value,
                "n": float(np.count_nonzero(np.isfinite(hi))),
            }
    return out


def _pd_indicator(
    base: Baseline, name: str, x: NDArray[np.float64], keys: NDArray[np.str_]
) -> dict[str, float]:
    hit = {"alert": 0, "alarm": 0}
    n = 0
    for key in np.unique(keys):
        rows = (keys == key) & np.isfinite(x)
        n += int(rows.sum())
        for level in hit:
            hit[level] += int(np.count_nonzero(x[rows] > base.level(name, level, str(key))))
    return {
        "alert": hit["alert"] / n if n else math.nan,
        "alarm": hit["alarm"] / n if n else math.nan,
        "n": float(n),
    }
