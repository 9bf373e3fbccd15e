"""The source study's modal tables (docs/spec.md §3) and a model's type-matched score on them.

Table 2.7 is the study's own 72-DOF model from its parameter table; Table 3.1 the hammer test
on the assembled bench (frequencies; its damping ratios are in
``configs/cantabria_b2b_hammer_modes.csv``), typed as the study paired it with its model (by
order). ``None``: the study lists the mode without a value.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

#: Table 2.7: (Hz or None, type) of the study's model.
STUDY_MODEL_MODES: tuple[tuple[float | None, str], ...] = (
    (77, "R"), (154, "R"), (172, "R"), (197, "R"), (241, "R"), (291, "T"), (320, "T"),
    (342, "R"), (384, "R"), (413, "R"), (436, "R"), (None, "R"), (531, "T"), (552, "R"),
    (592, "R"), (618, "R"), (697, "T"), (720, "R"), (None, "R"), (815, "R"),
)  # fmt: skip
#: Table 3.1 frequencies (Hz), typed by order as Table 2.7.
BENCH_MEASURED_MODES: tuple[tuple[float, str], ...] = tuple(
    (f, t)
    for f, (_, t) in zip(
        (76, 136, 169, 195, 251, 301, 325, 352, 378, 406, 436, 466, 526, 558, 578, 604, 687,
         755, 783, 803),
        STUDY_MODEL_MODES,
        strict=True,
    )
)  # fmt: skip


def type_matched_errors(
    model: list[tuple[float, str]], table: tuple[tuple[float | None, str], ...]
) -> list[float]:
    """Relative frequency errors of the valued table modes, paired within each type.

    Pairing is the linear assignment (Kuhn–Munkres, ``linear_sum_assignment``) on the squared
    log frequency ratio between the table's modes and the model's distinct modes of the same
    type, which keeps each type's order. A type with fewer model modes than table modes
    scores ``inf`` for its unmatched modes.

    Parameters
    ----------
    model : list of (float, str)
        The model's distinct modes (Hz, type).
    table : tuple of (float or None, str)
        Reference modes (Hz or None, type).

    Returns
    -------
    list of float
        |f_model/f_table − 1| per valued table mode, grouped by type (R, T, P).
    """
    errors: list[float] = []
    for kind in ("R", "T", "P"):
        ref = np.asarray([f for f, t in table if t == kind and f is not None], dtype=float)
        mod = np.asarray([f for f, t in model if t == kind], dtype=float)
        if ref.size == 0:
            continue
        if mod.size == 0:
            errors += [float("inf")] * ref.size
            continue
        cost = np.log(ref[:, None] / mod[None, :]) ** 2
        rows, cols = linear_sum_assignment(cost)
        errors += list(np.abs(mod[cols] / ref[rows] - 1.0))
        errors += [float("inf")] * (ref.size - rows.size)
    return errors
