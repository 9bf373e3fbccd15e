"""Operating-point normalisation of indicators (regime normalisation, HUMS practice).

Indicators move with speed and load on a healthy machine; limits set on the pooled healthy
scatter are then wide and detection is poor, while speed × load bins need many samples per bin.
A low-order regression of each indicator on the operating covariates, fitted on healthy
windows, removes the expected healthy trend (Bechhoefer & Bernhard 2007 normalise HUMS
condition indicators by regime; the same least-squares form as "operational
normalisation" in structural health monitoring, Worden et al. 2007, MSSP 21):

    y = g(x),  y' = y − Σ_k β_k f_k(z),   x' = g⁻¹(y')

with g = log for positive indicators (amplitudes scale multiplicatively with speed) and the
identity otherwise, z the standardised covariates (``rpm_mean``, ``load_nm``), features
f = [z₁, z₂, z₁², z₂², z₁z₂, transient], ``transient`` = 1 for windows whose regime is not
stationary. The constant term is kept, so x' reads as "the indicator brought to the mean
healthy operating point"; limits, z-scores and findings are in these units.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

COVARIATES = ("rpm_mean", "load_nm")
#: Windows needed per regression feature before a normaliser is fitted.
SAMPLES_PER_FEATURE = 10
_RIDGE = 1e-6


class Normaliser(BaseModel):
    """Fitted normalisation (JSON-able): covariate scaling and per-indicator coefficients."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    covariates: tuple[str, ...]
    mean: tuple[float, ...]
    scale: tuple[float, ...]
    coef: dict[str, tuple[float, ...]]
    log: dict[str, bool]

    def features(self, table: pd.DataFrame) -> NDArray[np.float64]:
        """Regression features of every row (missing covariates sit at the mean point)."""
        return _features(table, self.covariates, np.array(self.mean), np.array(self.scale))

    def apply(self, table: pd.DataFrame) -> pd.DataFrame:
        """A copy of ``table`` with every fitted indicator normalised."""
        out = table.copy()
        f = self.features(table)
        for name, beta in self.coef.items():
            if name not in table:
                continue
            x = pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=np.float64)
            out[name] = _inverse(_forward(x, self.log[name]) - f @ np.array(beta), self.log[name])
        return out


def _features(
    table: pd.DataFrame,
    covariates: Sequence[str],
    mean: NDArray[np.float64],
    scale: NDArray[np.float64],
) -> NDArray[np.float64]:
    cols = [
        pd.to_numeric(table[c], errors="coerce").to_numpy(dtype=np.float64)
        if c in table
        else np.full(len(table), np.nan)
        for c in covariates
    ]
    z = np.nan_to_num((np.column_stack(cols) - mean) / scale)
    transient = np.zeros(len(table))
    if "regime" in table:
        transient = np.asarray(table["regime"].astype(str) != "stationary", dtype=np.float64)
    quad = [z[:, i] * z[:, j] for i in range(z.shape[1]) for j in range(i, z.shape[1])]
    return np.column_stack([z, *quad, transient])


def _forward(x: NDArray[np.float64], log: bool) -> NDArray[np.float64]:
    if not log:
        return x
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(x)


def _inverse(y: NDArray[np.float64], log: bool) -> NDArray[np.float64]:
    return np.exp(y) if log else y


def fit_normaliser(table: pd.DataFrame, indicators: Sequence[str]) -> Normaliser | None:
    """Least-squares normaliser on healthy windows; ``None`` without usable covariates."""
    present = [c for c in COVARIATES if c in table]
    if not present:
        return None
    raw = np.column_stack(
        [pd.to_numeric(table[c], errors="coerce").to_numpy(dtype=float) for c in present]
    )
    mean, scale = np.nanmean(raw, axis=0), np.nanstd(raw, axis=0)
    keep = np.isfinite(scale) & (scale > 0)
    if not keep.any():
        return None
    present = [c for c, k in zip(present, keep, strict=True) if k]
    mean, scale = mean[keep], scale[keep]
    f = _features(table, present, mean, scale)
    if len(table) < SAMPLES_PER_FEATURE * f.shape[1]:
        return None
    design = np.column_stack([np.ones(len(table)), f])
    coef, log = {}, {}
    for name in indicators:
        x = pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=np.float64)
        ok = np.isfinite(x)
        log[name] = bool(ok.any() and np.all(x[ok] > 0))
        y = _forward(x, log[name])
        a = design[ok]
        beta = np.linalg.solve(a.T @ a + _RIDGE * ok.sum() * np.eye(a.shape[1]), a.T @ y[ok])
        coef[name] = tuple(float(b) for b in beta[1:])
    return Normaliser(
        covariates=tuple(present),
        mean=tuple(mean.tolist()),
        scale=tuple(scale.tolist()),
        coef=coef,
        log=log,
    )
