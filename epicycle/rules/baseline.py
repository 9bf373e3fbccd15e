"""Baselines: healthy indicator distributions per operating bin, limits, fused health indicators.

A baseline is a JSON document (never pickle), versioned by ``schema_version`` and validated on
load (errors name the dotted key). It holds, for each indicator and operating bin
(speed × load, plus the pooled bin ``all``), a tail model (:mod:`epicycle.rules.thresholds`)
whose limits at the designed ``pfa_alert`` / ``pfa_alarm`` are reported with their intervals;
for each component a fused health indicator (HI); detection rates when faulty data was given;
and provenance.

Limit intervals count *runs*, not windows: when the healthy table says which run (``case``) or
recording each window came from, every tail is fitted with ``n_eff`` = the number of distinct
runs in its bin, since windows of one run share its operating point and scatter
(:mod:`epicycle.rules.thresholds`, effective sample size). Schema version 2 adds that ``n_eff``
and the defect model of the faulty runs (``provenance.defect_model``); version-1 documents,
which lack both, still load (their intervals count windows).

Fused health indicator (Bechhoefer & Bernhard 2007, "A generalized process for optimal
threshold setting in HUMS", IEEE Aerospace Conf.): each indicator of the component is mapped
to a z-score through its transform and healthy mean/spread in the window's operating bin, the
z-vector is whitened through the healthy correlation (Ledoit–Wolf shrinkage, Ledoit & Wolf
2004, so few samples still give a positive definite matrix), and HI = √(zᵀ R⁻¹ z). Under H0
with Gaussian z, HI² of a *new* window is Hotelling T² with estimated mean and covariance:
HI² · n(n−p)/(p(n+1)(n−1)) ~ F(p, n−p) (Tracy, Young & Mason 1992, phase-II limit), which
gives the HI limits and widens them when n is small. Rules with ``fusion = "max"`` use the
one-sided max-z HI of :mod:`epicycle.rules.fusion` instead (the shipped component rules).

Operating-point normalisation (:mod:`epicycle.rules.normalise`): when the healthy table has
speed/load columns and enough windows, each indicator's expected healthy trend over the
operating envelope is regressed out before any tail is fitted; limits, z-scores and PD then
refer to normalised values (``Baseline.prepare``).

Commissioning update (:func:`commission`): the prior (LPM) NIG belief of each transformed
indicator is rescaled to ``prior_strength`` ν0 pseudo-observations and updated conjugately with
the machine's healthy windows, so the data dominate once n ≫ ν0 (Murphy 2007); the HI
correlation is the ν0-weighted mix of prior and data correlations (the posterior mean under an
inverse-Wishart prior of ν0 degrees of freedom, Gelman et al. 2013 §3.6). Without a prior
(generic mode) the flat-prior posterior of the data alone is used.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from scipy import stats

from epicycle.errors import ConfigError
from epicycle.rules.calibration import cross_validated_pfa
from epicycle.rules.fusion import hi_limit, max_score, probit_score, sidak_pfa
from epicycle.rules.fusion import hotelling_limit as hotelling_limit  # re-exported
from epicycle.rules.fusion import mahalanobis as mahalanobis  # re-exported
from epicycle.rules.fusion import shrunk_correlation as shrunk_correlation  # re-exported
from epicycle.rules.normalise import Normaliser, fit_normaliser
from epicycle.rules.ruleset import (
    OPERATING_COLUMNS,
    Fusion,
    RuleSet,
    component_of,
    config_error,
)
from epicycle.rules.thresholds import (
    NormalInverseGamma,
    TailModel,
    Transform,
    exceedance_rate,
    fit_tail,
)

log = logging.getLogger(__name__)

SCHEMA_VERSION = 3
#: Versions this module reads: version 1 lacks ``n_eff`` and ``provenance.defect_model``,
#: version 2 the limits of shorter windows (``windows``); all optional, so they load unchanged.
READABLE_VERSIONS = (1, 2, 3)
#: Windows a bin needs before it gets its own model (else the pooled bin ``all`` is used).
MIN_BIN_SAMPLES = 30
#: Distinct runs/recordings a bin needs (when the table says which window came from which).
#: Windows of one run share its speed, load and scatter, so a bin's tail is only as good as its
#: run count: on the LPM bench, bins of 35–45 runs (a 160-run baseline) set alarm limits 1 dB
#: above alert and let 3–5 % of fresh healthy windows through at a 0.1 % design, while the
#: pooled tail of 80 runs held 0–2 %. A bin gets its own model at the pooled minimum.
MIN_BIN_GROUPS = 80
ALL = "all"


class _Doc(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TransformDoc(_Doc):
    """JSON form of :class:`~epicycle.rules.thresholds.Transform`."""

    kind: Literal["box-cox", "yeo-johnson", "none"]
    loc: float
    scale: float = Field(gt=0)
    lmbda: float


class NigDoc(_Doc):
    """JSON form of :class:`~epicycle.rules.thresholds.NormalInverseGamma`."""

    mu: float
    kappa: float = Field(gt=0)
    alpha: float = Field(gt=0)
    beta: float = Field(gt=0)


class TailDoc(_Doc):
    """JSON form of :class:`~epicycle.rules.thresholds.TailModel`."""

    kind: Literal["normal", "gpd", "empirical"]
    n: int = Field(ge=1)
    transform: TransformDoc
    nig: NigDoc
    gpd_u: float | None = None
    gpd_shape: float | None = None
    gpd_scale: float | None = None
    gpd_zeta: float | None = None
    sorted_tail: tuple[float, ...] = ()
    n_eff: float | None = Field(default=None, gt=0)

    @classmethod
    def of(cls, tm: TailModel) -> TailDoc:
        """Document of a tail model."""
        return cls.model_validate(tm.to_dict())

    def model(self) -> TailModel:
        """The tail model."""
        return TailModel.from_dict(self.model_dump())


class Limit(_Doc):
    """A limit and its interval (90 %), in the indicator's unit."""

    value: float
    low: float
    high: float


class BinDoc(_Doc):
    """One indicator in one operating bin."""

    tail: TailDoc
    alert: Limit
    alarm: Limit


class IndicatorDoc(_Doc):
    """One indicator: component by the naming rule, models per bin."""

    component: str
    planet: int | None = None
    bins: dict[str, BinDoc]


class HealthDoc(_Doc):
    """Fused health indicator of one component key (``fusion``: T² or one-sided max-z)."""

    indicators: tuple[str, ...] = Field(min_length=1)
    correlation: tuple[tuple[float, ...], ...]
    n: float = Field(gt=0)
    alert: float
    alarm: float
    fusion: Fusion = "t2"

    def limit(self, pfa: float) -> float:
        """Limit of this HI at false-alarm probability ``pfa``."""
        return hi_limit(self.fusion, len(self.indicators), self.n, pfa)

    def pfa_at(self, value: float) -> float:
        """Modelled healthy exceedance probability of an HI value."""
        p, n = len(self.indicators), self.n
        if self.fusion == "max":
            return sidak_pfa(p, value)
        dof2 = max(n - p, 1.0)
        t2 = value**2 * n * dof2 / (p * (n + 1) * (n - 1))
        return float(stats.f.sf(t2, p, dof2))


class Bins(_Doc):
    """Operating bins: speed edges (rpm, of ``[operating] shaft``) × load edges (N·m)."""

    rpm_edges: tuple[float, ...] = ()
    load_edges: tuple[float, ...] = ()

    def key(self, rpm: float, load_nm: float) -> str:
        """Bin key of an operating point (``all`` when it falls outside or is unknown)."""
        i = _edge_index(self.rpm_edges, rpm)
        j = _edge_index(self.load_edges, load_nm)
        if i is None or j is None:
            return ALL
        return f"s{i}_l{j}"

    def keys_of(self, table: pd.DataFrame) -> NDArray[np.str_]:
        """Bin key of every row (``rpm_mean``, ``load_nm`` columns; missing → ``all``)."""
        i = _edge_indices(self.rpm_edges, _column(table, "rpm_mean"))
        j = _edge_indices(self.load_edges, _column(table, "load_nm"))
        keys = np.char.add(np.char.add("s", i.astype(str)), np.char.add("_l", j.astype(str)))
        return np.where((i < 0) | (j < 0), ALL, keys)


def _edge_index(edges: Sequence[float], value: float) -> int | None:
    if len(edges) < 2:
        return 0
    if not math.isfinite(value) or value < edges[0] or value > edges[-1]:
        return None
    return min(int(np.searchsorted(edges, value, side="right")) - 1, len(edges) - 2)


def _edge_indices(edges: Sequence[float], values: NDArray[np.float64]) -> NDArray[np.int_]:
    """Vectorised :func:`_edge_index` (−1 for outside or unknown)."""
    if len(edges) < 2:
        return np.zeros(values.size, dtype=int)
    e = np.asarray(edges, dtype=float)
    idx = np.minimum(np.searchsorted(e, values, side="right") - 1, e.size - 2)
    bad = ~np.isfinite(values) | (values < e[0]) | (values > e[-1])
    return np.where(bad, -1, idx)


def _column(table: pd.DataFrame, name: str) -> NDArray[np.float64]:
    if name not in table:
        return np.full(len(table), np.nan)
    return pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=np.float64)


class DefectDoc(_Doc):
    """One simulated defect: its physical sizes (when known) and the LPM stiffness drop used.

    ``drop_fraction``/``extent_fraction`` are the :class:`~epicycle.models.defects.ToothDefect`
    at ``load_nm``; ``drop_range`` spans the drops over the simulated load range (a physical
    defect's drop depends on the load sharing).
    """

    fault: str
    severity: float = Field(ge=0)
    kind: str
    drop_fraction: float = Field(ge=0, lt=1)
    extent_fraction: float = Field(gt=0, le=1)
    load_nm: float | None = None
    drop_range: tuple[float, float] | None = None
    peak_drop: float | None = None
    physical: dict[str, float | str] = Field(default_factory=dict)


class DefectModelDoc(_Doc):
    """How the faulty Monte-Carlo runs got their tooth defects (provenance of PD)."""

    model: Literal["physical", "default"]
    reason: str
    severity_scaling: str
    defects: tuple[DefectDoc, ...] = ()


class Provenance(_Doc):
    """Where a baseline came from."""

    created_utc: str
    package_version: str
    config_hash: str | None = None
    kind: Literal["lpm", "commissioned", "lpm+commissioned"]
    seeds: tuple[int, ...] = ()
    runs: int = 0
    recordings: tuple[str, ...] = ()
    prior_strength: float | None = None
    defect_model: DefectModelDoc | None = None
    notes: dict[str, Any] = Field(default_factory=dict)


class WindowDoc(_Doc):
    """Limits for windows of another length (carrier revolutions) than the baseline's own.

    A record shorter than one window is judged as one window of fewer revolutions; its
    indicators scatter differently (fewer averages), so it needs limits fitted on healthy
    windows of that length (:mod:`epicycle.rules.window_classes`).
    """

    indicators: dict[str, IndicatorDoc]
    health: dict[str, HealthDoc] = Field(default_factory=dict)
    n_windows: int = Field(default=0, ge=0)


class Baseline(_Doc):
    """A healthy baseline (JSON document, see the module docstring)."""

    schema_version: int = SCHEMA_VERSION
    pfa_alert: float = Field(gt=0, lt=1)
    pfa_alarm: float = Field(gt=0, lt=1)
    bins: Bins = Bins()
    indicators: dict[str, IndicatorDoc]
    health: dict[str, HealthDoc] = Field(default_factory=dict)
    detection: dict[str, dict[str, dict[str, float]]] = Field(default_factory=dict)
    extractor: dict[str, Any] = Field(default_factory=dict)
    classifier: dict[str, Any] | None = None
    normaliser: Normaliser | None = None
    calibration: dict[str, dict[str, float]] = Field(default_factory=dict)
    windows: dict[str, WindowDoc] = Field(default_factory=dict)
    provenance: Provenance

    @property
    def window_revs(self) -> int | None:
        """Window length of the main limits, carrier revolutions (None: time windows or the
        whole record)."""
        w = self.extractor.get("window_revs")
        return int(w) if w is not None else None

    def window_classes(self) -> tuple[int, ...]:
        """Window lengths (carrier revolutions) this baseline has limits for, ascending."""
        main = () if self.window_revs is None else (self.window_revs,)
        return tuple(sorted({*(int(k) for k in self.windows), *main}))

    def for_window(self, revs: int) -> Baseline:
        """The baseline whose limits refer to windows of ``revs`` carrier revolutions.

        Raises
        ------
        ConfigError
            When the baseline holds no limits for that length.
        """
        if revs == self.window_revs:
            return self
        doc = self.windows.get(str(revs))
        if doc is None:
            raise ConfigError(
                "windows",
                f"the baseline has no limits for windows of {revs} carrier revolutions "
                f"(it has {list(self.window_classes())})",
            )
        return self.model_copy(
            update={
                "indicators": doc.indicators,
                "health": doc.health,
                "windows": {},
                "extractor": {**self.extractor, "window_revs": revs},
                "detection": {},
                "calibration": {},
                "normaliser": None,
            }
        )

    def prepare(self, table: pd.DataFrame) -> pd.DataFrame:
        """The table in the units the limits refer to (operating-point normalised, if fitted).

        Every public method takes raw indicator tables and calls this itself.
        """
        return self.normaliser.apply(table) if self.normaliser is not None else table

    # ------------------------------------------------------------------ lookup

    def tail(self, indicator: str, bin_key: str = ALL) -> TailModel:
        """Tail model of ``indicator`` in ``bin_key`` (falls back to the pooled bin)."""
        doc = self._indicator(indicator)
        return (doc.bins.get(bin_key) or doc.bins[ALL]).tail.model()

    def _indicator(self, name: str) -> IndicatorDoc:
        try:
            return self.indicators[name]
        except KeyError:
            raise KeyError(
                f"baseline has no indicator {name!r}; it has {sorted(self.indicators)}"
            ) from None

    def level(self, indicator: str, ref: float | str, bin_key: str = ALL) -> float:
        """A rules level: a number, or ``alert``/``alarm``/``pfa:<p>`` of the baseline."""
        if not isinstance(ref, str):
            return float(ref)
        pfa = self.pfa_of(ref)
        if indicator.startswith("hi:"):
            return self.health_limit(indicator[3:], pfa)
        return self.tail(indicator, bin_key).threshold(pfa)

    def pfa_of(self, ref: str) -> float:
        """Designed false-alarm probability of a level reference (``alert``, ``pfa:<p>``)."""
        if ref == "alert":
            return self.pfa_alert
        if ref == "alarm":
            return self.pfa_alarm
        return float(ref.removeprefix("pfa:"))

    def health_limit(self, key: str, pfa: float) -> float:
        """Limit of the fused HI of component ``key`` at false-alarm probability ``pfa``."""
        return self.health[key].limit(pfa)

    def zscores(self, table: pd.DataFrame, names: Sequence[str]) -> NDArray[np.float64]:
        """Per-window z-scores (rows × names) through each indicator's bin model."""
        keys = self.bins.keys_of(table)
        prepared = self.prepare(table)
        out = np.full((len(table), len(names)), np.nan)
        for j, name in enumerate(names):
            doc = self._indicator(name)
            x = _column(prepared, name)
            for key in np.unique(keys):
                rows = keys == key
                out[rows, j] = _zscore((doc.bins.get(key) or doc.bins[ALL]).tail, x[rows])
        return out

    def exceedance_z(self, table: pd.DataFrame, names: Sequence[str]) -> NDArray[np.float64]:
        """One-sided probit scores Φ⁻¹(1 − q) of each window's modelled healthy exceedance
        probability q (rows × names), through each indicator's bin model
        (:func:`~epicycle.rules.fusion.probit_score`)."""
        keys = self.bins.keys_of(table)
        prepared = self.prepare(table)
        out = np.full((len(table), len(names)), np.nan)
        for j, name in enumerate(names):
            x = _column(prepared, name)
            for key in np.unique(keys):
                rows = (keys == key) & np.isfinite(x)
                if rows.any():
                    out[rows, j] = probit_score(self.tail(name, str(key)).pfa_at(x[rows]))
        return out

    def health_indicator(self, table: pd.DataFrame, key: str) -> NDArray[np.float64]:
        """Fused HI of component ``key`` for every window (NaN where an input is missing)."""
        doc = self.health[key]
        if doc.fusion == "max":
            return max_score(self.exceedance_z(table, doc.indicators))
        z = self.zscores(table, doc.indicators)
        return mahalanobis(z, np.array(doc.correlation))

    # ------------------------------------------------------------------ JSON

    def to_json_dict(self) -> dict[str, Any]:
        """The JSON document."""
        return self.model_dump(mode="json")

    def save(self, path: str | Path) -> None:
        """Write the baseline as JSON (atomic: temp file then rename)."""
        p = Path(path)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(json.dumps(self.to_json_dict(), indent=1, allow_nan=True), "utf-8")
        tmp.replace(p)

    def summary(self) -> dict[str, Any]:
        """Limits with their intervals per indicator (pooled bin) and HI limits, for reports."""
        out: dict[str, Any] = {}
        for name, doc in self.indicators.items():
            b = doc.bins[ALL]
            out[name] = {
                "component": doc.component,
                "n": b.tail.n,
                "n_eff": b.tail.n_eff if b.tail.n_eff is not None else b.tail.n,
                "tail": b.tail.kind,
                "alert": b.alert.model_dump(),
                "alarm": b.alarm.model_dump(),
                "held_out_pfa": self.calibration.get(name),
            }
        for key, h in self.health.items():
            out[f"hi:{key}"] = {
                "n": h.n,
                "p": len(h.indicators),
                "fusion": h.fusion,
                "alert": h.alert,
                "alarm": h.alarm,
            }
        return out


def _zscore(tail: TailDoc, x: NDArray[np.float64]) -> NDArray[np.float64]:
    tr = Transform(**tail.transform.model_dump())
    nig = tail.nig
    return (tr.forward(x) - nig.mu) / math.sqrt(nig.beta / nig.alpha)


# --------------------------------------------------------------------------- building


def indicator_columns(table: pd.DataFrame) -> list[str]:
    """Numeric, non-operating columns with finite values (the indicators of a table)."""
    out = []
    for col in table.columns:
        if col in OPERATING_COLUMNS or not pd.api.types.is_numeric_dtype(table[col]):
            continue
        x = table[col].to_numpy(dtype=np.float64)
        if np.count_nonzero(np.isfinite(x)) >= 3 and np.nanstd(x) > 0:
            out.append(str(col))
    return out


def _limits(tm: TailModel, pfa: float) -> Limit:
    lo, hi = tm.threshold_interval(pfa)
    return Limit(value=tm.threshold(pfa), low=lo, high=hi)


def _bin_doc(tm: TailModel, pfa_alert: float, pfa_alarm: float) -> BinDoc:
    return BinDoc(tail=TailDoc.of(tm), alert=_limits(tm, pfa_alert), alarm=_limits(tm, pfa_alarm))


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
        if groups is not None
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
        sub = faulty.loc[rows]
        for name in base.indicators:
            x = _column(prepared.loc[rows], name)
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


# --------------------------------------------------------------------------- commissioning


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
        if y.size < 2:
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


# --------------------------------------------------------------------------- loading


def baseline_from_dict(data: Mapping[str, Any], source: str = "") -> Baseline:
    """Validate a baseline document; errors name the dotted key."""
    where = f"{source}: " if source else ""
    version = data.get("schema_version") if isinstance(data, Mapping) else None
    if isinstance(version, bool) or version not in READABLE_VERSIONS:
        raise ConfigError(
            "schema_version",
            f"{where}baseline schema_version {version!r} is not supported (this epicycle reads "
            f"{', '.join(map(str, READABLE_VERSIONS))})",
        )
    try:
        base = Baseline.model_validate(dict(data))
    except ValidationError as err:
        raise config_error(err, source) from err
    _check_consistency(base, where)
    # older versions are subsets of the current one: held (and saved again) as current
    return base.model_copy(update={"schema_version": SCHEMA_VERSION})


def _check_consistency(base: Baseline, where: str) -> None:
    _check_limits(base.indicators, base.health, where, "")
    for revs, doc in base.windows.items():
        if not revs.isdigit() or int(revs) < 1:
            raise ConfigError(f"windows.{revs}", f"{where}a window length is a positive integer")
        _check_limits(doc.indicators, doc.health, where, f"windows.{revs}.")


def _check_limits(
    indicators: Mapping[str, IndicatorDoc],
    health: Mapping[str, HealthDoc],
    where: str,
    prefix: str,
) -> None:
    for name, doc in indicators.items():
        if ALL not in doc.bins:
            raise ConfigError(
                f"{prefix}indicators.{name}.bins", f"{where}the pooled bin 'all' is missing"
            )
    for key, h in health.items():
        p = len(h.indicators)
        corr = np.array(h.correlation, dtype=float)
        if corr.shape != (p, p):
            raise ConfigError(
                f"{prefix}health.{key}.correlation",
                f"{where}expected a {p}×{p} matrix, got shape {corr.shape}",
            )
        missing = [n for n in h.indicators if n not in indicators]
        if missing:
            raise ConfigError(
                f"{prefix}health.{key}.indicators", f"{where}unknown indicators {missing}"
            )
        if np.any(np.linalg.eigvalsh(0.5 * (corr + corr.T)) <= 0):
            raise ConfigError(f"{prefix}health.{key}.correlation", f"{where}not positive definite")


def load_baseline(path: str | Path) -> Baseline:
    """Read and validate a baseline JSON file."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError("", f"{p}: cannot read baseline ({err.strerror})") from err
    except json.JSONDecodeError as err:
        raise ConfigError("", f"{p}: not valid JSON ({err})") from err
    if not isinstance(data, dict):
        raise ConfigError("", f"{p}: a baseline is a JSON object")
    return baseline_from_dict(data, source=str(p))
