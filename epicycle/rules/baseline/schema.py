"""The baseline JSON document: schema, validation and loading (never pickle).

The document classes (one per JSON object, each validated with its dotted key) and
:class:`Baseline`, the object the rules consult: tail models and limits per indicator and
operating bin, fused health indicators, provenance. The method is described in
:mod:`epicycle.rules.baseline`.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping, Sequence
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from scipy import stats

from epicycle.errors import ConfigError
from epicycle.rules.fusion import hi_limit, max_score, probit_score, sidak_pfa
from epicycle.rules.fusion import hotelling_limit as hotelling_limit  # re-exported
from epicycle.rules.fusion import mahalanobis as mahalanobis  # re-exported
from epicycle.rules.fusion import shrunk_correlation as shrunk_correlation  # re-exported
from epicycle.rules.normalise import Normaliser
from epicycle.rules.ruleset import (
    OPERATING_COLUMNS,
    Fusion,
    config_error,
)
from epicycle.rules.thresholds import (
    TailModel,
    Transform,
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
        """The tail model (built once per document: judging asks for it per window batch)."""
        return self._model

    @cached_property
    def _model(self) -> TailModel:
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
        rpm, load = _columns(table, ("rpm_mean", "load_nm")).T
        i = _edge_indices(self.rpm_edges, rpm)
        j = _edge_indices(self.load_edges, load)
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
    col = table[name]
    if pd.api.types.is_numeric_dtype(col.dtype):  # to_numeric would cost twice the access
        return col.to_numpy(dtype=np.float64, na_value=np.nan)
    return pd.to_numeric(col, errors="coerce").to_numpy(dtype=np.float64)


def _columns(table: pd.DataFrame, names: Sequence[str]) -> NDArray[np.float64]:
    """:func:`_column` of every name, rows × names."""
    out = np.full((len(table), len(names)), np.nan)
    for j, name in enumerate(names):
        out[:, j] = _column(table, name)
    return out


class DefectDoc(_Doc):
    """One simulated defect: its physical sizes (when known) and the LPM stiffness drop used.

    ``drop_fraction``/``extent_fraction`` are the :class:`~epicycle.models.lpm.defects.ToothDefect`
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
        whole record).
        """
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
        (:func:`~epicycle.rules.fusion.probit_score`).
        """
        keys = self.bins.keys_of(table)
        values = _columns(self.prepare(table), names)  # one pass over the columns
        finite = np.isfinite(values)
        out = np.full(values.shape, np.nan)
        for key in np.unique(keys):
            in_bin = keys == key
            for j in np.flatnonzero(finite[in_bin].any(axis=0)).tolist():
                rows = in_bin & finite[:, j]
                tail = self.tail(names[j], str(key))
                out[rows, j] = probit_score(tail.pfa_at(values[rows, j]))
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


def indicator_columns(table: pd.DataFrame) -> list[str]:
    """Numeric, non-operating columns with finite values (the indicators of a table)."""
    names = [
        c
        for c, dtype in zip(table.columns, table.dtypes, strict=True)
        if c not in OPERATING_COLUMNS and pd.api.types.is_numeric_dtype(dtype)
    ]
    if not names:
        return []
    # one block read: a Series per column costs ~0.2 ms (pandas copies attrs into each)
    x = table[names].to_numpy(dtype=np.float64)
    enough = np.count_nonzero(np.isfinite(x), axis=0) >= 3
    spread = np.zeros(len(names))
    spread[enough] = np.nanstd(x[:, enough], axis=0)
    return [str(c) for c, s in zip(names, spread, strict=True) if s > 0]


def _limits(tm: TailModel, pfa: float) -> Limit:
    lo, hi = tm.threshold_interval(pfa)
    return Limit(value=tm.threshold(pfa), low=lo, high=hi)


def _bin_doc(tm: TailModel, pfa_alert: float, pfa_alarm: float) -> BinDoc:
    return BinDoc(tail=TailDoc.of(tm), alert=_limits(tm, pfa_alert), alarm=_limits(tm, pfa_alarm))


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
