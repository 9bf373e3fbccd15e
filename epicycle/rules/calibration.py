"""Cross-validated check of designed false-alarm probabilities (held-out runs).

A limit fitted on the windows of some runs is applied to the windows of runs it never saw:
K-fold cross-validation by run (Stone 1974), folds never splitting a run because windows of one
run share its operating point and parameter scatter. The pooled held-out exceedance rate is
the honest estimate of the PFA a new machine run will see; far above the designed value means
the runs are too few for the tail (between-run variance dominates) — add runs, not windows.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from epicycle.rules.thresholds import fit_tail

#: Folds of the cross-validation (fewer when there are fewer runs).
FOLDS = 5


def _held_out_rates(
    x: NDArray[np.float64], groups: NDArray[np.int_], pfas: tuple[float, float], kind: str
) -> dict[str, float] | None:
    folds = np.unique(groups) % FOLDS
    fold_of = folds[np.searchsorted(np.unique(groups), groups)]
    hits, n = [0, 0], 0
    for k in np.unique(fold_of):
        train, test = x[(fold_of != k) & np.isfinite(x)], x[(fold_of == k) & np.isfinite(x)]
        if train.size < 3 or test.size == 0 or np.std(train) == 0:
            continue
        tm = fit_tail(train, kind=kind)  # type: ignore[arg-type]
        for i, pfa in enumerate(pfas):
            hits[i] += int(np.count_nonzero(test > tm.threshold(pfa)))
        n += test.size
    if n == 0:
        return None
    return {"alert": hits[0] / n, "alarm": hits[1] / n, "n": float(n)}


def cross_validated_pfa(
    table: pd.DataFrame,
    names: list[str],
    groups: NDArray[np.int_],
    pfas: tuple[float, float],
    kind: str = "auto",
) -> dict[str, dict[str, float]]:
    """Held-out exceedance rates at the alert/alarm limits per indicator (pooled bin).

    Parameters
    ----------
    table : DataFrame
        Healthy windows (already in the units the limits refer to).
    names : list of str
        Indicators to check.
    groups : ndarray of int
        Run (case/recording) index of every row; at least two distinct runs.
    pfas : (float, float)
        Designed alert and alarm PFA.
    kind : str
        Tail kind, as for :func:`~epicycle.rules.thresholds.fit_tail`.
    """
    if np.unique(groups).size < 2:
        return {}
    out = {}
    for name in names:
        x = pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=np.float64)
        rates = _held_out_rates(x, groups, pfas, kind)
        if rates is not None:  # no fold could be fitted (e.g. constant within folds)
            out[name] = rates
    return out
