"""Commissioning: adapting a baseline to a machine's own healthy windows.

See :mod:`epicycle.rules.baseline` for the conjugate NIG update and the correlation mix.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from epicycle.rules.baseline.fit import _provenance, build_baseline
from epicycle.rules.baseline.schema import (
    ALL,
    Baseline,
    HealthDoc,
    IndicatorDoc,
    _bin_doc,
    _column,
    indicator_columns,
)
from epicycle.rules.fusion import hi_limit, shrunk_correlation
from epicycle.rules.ruleset import (
    RuleSet,
)
from epicycle.rules.thresholds import (
    NormalInverseGamma,
    TailModel,
)


def commission(
    healthy: pd.DataFrame,
    *,
    prior: Baseline | None = None,
    prior_strength: float = 30.0,
    rules: RuleSet | None = None,
    recordings: Sequence[str] = (),
    config_hash: str | None = None,
    pfa_alert: float = 1e-2,
    pfa_alarm: float = 1e-3,
    extractor: Mapping[str, Any] | None = None,
) -> Baseline:
    """Adapt a baseline to a machine's own healthy windows (see module docstring).

    Parameters
    ----------
    healthy : DataFrame
        Indicator rows of the machine's healthy recordings.
    prior : Baseline, optional
        The LPM baseline; ``None`` (generic mode) learns from the data alone.
    prior_strength : float
        ν0, the number of machine windows the prior is worth.
    rules : RuleSet, optional
        Which indicators feed which HI (generic mode; with a prior its HIs are kept).
    recordings : sequence of str
        The commissioning recordings, kept in the provenance.
    config_hash : str, optional
        Hash of the gearbox config the recordings belong to (generic mode provenance).
    pfa_alert, pfa_alarm : float
        Designed false-alarm probabilities per window (generic mode; else the prior's).
    extractor : Mapping, optional
        How the indicators were computed (generic mode: settings and reference spectra).

    Returns
    -------
    Baseline
        The commissioned baseline.
    """
    if prior is None:
        prov = _provenance("commissioned", recordings=tuple(recordings), config_hash=config_hash)
        return build_baseline(
            recording_predictive(healthy),
            pfa_alert=pfa_alert,
            pfa_alarm=pfa_alarm,
            rules=rules,
            tail_kind="normal",
            provenance=prov,
            extractor=extractor,
        )
    keys = prior.bins.keys_of(healthy)
    prepared = prior.prepare(healthy)
    docs = {}
    for name, doc in prior.indicators.items():
        x = _column(prepared, name) if name in healthy else np.full(len(healthy), np.nan)
        docs[name] = _commission_indicator(doc, x, keys, prior_strength, prior)
    prov = prior.provenance.model_copy(
        update={
            "kind": "lpm+commissioned",
            "recordings": tuple(recordings),
            "prior_strength": prior_strength,
        }
    )
    base = prior.model_copy(
        update={"indicators": docs, "provenance": prov, "detection": {}, "calibration": {}}
    )
    health = _commission_health(base, prior, healthy, prior_strength)
    return base.model_copy(update={"health": health})


def recording_predictive(table: pd.DataFrame, group: str = "recording") -> pd.DataFrame:
    """Windows re-centred as a *new* recording would see the baseline (leave-one-out).

    Windows of one recording are correlated (same load, same mounting), so their spread
    under-states how far the next healthy recording can fall. Each indicator value x of
    recording r becomes x − mean₋ᵣ + mean, mean₋ᵣ the mean of the other recordings: the
    cross-validated predictive residual (Stone 1974), which carries the between-recording
    variance into the limits. Tables with fewer than two recordings are returned unchanged.
    """
    if group not in table or table[group].nunique() < 2:
        return table
    out = table.copy()
    labels = table[group].to_numpy()
    for col in indicator_columns(table):
        x = table[col].to_numpy(dtype=np.float64)
        means = pd.Series(x).groupby(labels).mean()
        grand = float(means.mean())
        loo = (means.sum() - means) / (means.size - 1)
        out[col] = x - loo.reindex(labels).to_numpy() + grand
    return out


def _commission_indicator(
    doc: IndicatorDoc,
    x: NDArray[np.float64],
    keys: NDArray[np.str_],
    nu0: float,
    prior: Baseline,
) -> IndicatorDoc:
    bins = {}
    for key, bdoc in doc.bins.items():
        rows = np.isfinite(x) if key == ALL else (keys == key) & np.isfinite(x)
        tm = bdoc.tail.model()
        y = tm.transform.forward(x[rows])
        y = y[np.isfinite(y)]
        if y.size < 3:  # the NIG update needs three values
            bins[key] = bdoc
            continue
        nig = NormalInverseGamma.prior(tm.nig.mu, tm.nig.std, nu0).update(y)
        new = TailModel("normal", tm.n + int(y.size), tm.transform, nig)
        bins[key] = _bin_doc(new, prior.pfa_alert, prior.pfa_alarm)
    return doc.model_copy(update={"bins": bins})


def _commission_health(
    base: Baseline, prior: Baseline, healthy: pd.DataFrame, nu0: float
) -> dict[str, HealthDoc]:
    out = {}
    for key, doc in prior.health.items():
        if not all(name in healthy for name in doc.indicators):
            out[key] = doc
            continue
        z = base.zscores(healthy, doc.indicators)
        n = float(np.count_nonzero(np.all(np.isfinite(z), axis=1)))
        corr = (nu0 * np.array(doc.correlation) + n * shrunk_correlation(z)) / (nu0 + n)
        p, n_eff = len(doc.indicators), nu0 + n
        out[key] = doc.model_copy(
            update={
                "correlation": tuple(tuple(r) for r in corr.tolist()),
                "n": n_eff,
                "alert": hi_limit(doc.fusion, p, n_eff, base.pfa_alert),
                "alarm": hi_limit(doc.fusion, p, n_eff, base.pfa_alarm),
            }
        )
    return out
