"""Measured modes to calibrate the LPM against, and their pairing with the model's modes.

Targets come from a CSV of measured modes (columns ``frequency_hz``, optional
``damping_ratio`` as a fraction and ``type`` R/T/P) or from the JSON of ``epicycle identify``
(docs/architecture.md; a mode may carry ``"type"``, and its ``shape`` maps names to ``[re, im]``).

Pairing (:func:`pair_modes`) is a linear assignment (``scipy.optimize.linear_sum_assignment``,
Kuhn–Munkres) that never pairs modes of different declared types. When the targets carry
shapes on model coordinates (``"<set>.<body>.<slot>"``, e.g. ``"test.ring.u"``; at least two
per mode) the cost is 1 − MAC (Allemang & Brown 1982, "A correlation coefficient for modal
vector analysis", Proc. 1st IMAC), with MAC of a degenerate model mode taken over its whole
eigenspace; otherwise the cost is the squared log frequency ratio (order-preserving).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from epicycle.errors import ConfigError
from epicycle.pipeline.modal.mac import subspace_mac

FloatArray = NDArray[np.float64]
MODE_TYPES = ("R", "T", "P")
#: Cost that forbids a pairing (declared types differ).
_FORBIDDEN = 1e6


@dataclass(frozen=True)
class TargetMode:
    """One measured mode: frequency (Hz), damping ratio (fraction), type, shape."""

    frequency_hz: float
    damping_ratio: float | None = None
    type: str | None = None
    shape: dict[str, complex] | None = None


def _check(path: str, where: str, t: TargetMode) -> TargetMode:
    f = t.frequency_hz
    if not (math.isfinite(f) and f > 0):
        raise ConfigError(path, f"{where}: frequency_hz must be finite and > 0, got {f}")
    z = t.damping_ratio
    if z is not None and not (math.isfinite(z) and 0 <= z < 1):
        raise ConfigError(path, f"{where}: damping_ratio must be a fraction in [0, 1), got {z}")
    if t.type is not None and t.type not in MODE_TYPES:
        raise ConfigError(path, f"{where}: type must be one of R, T, P, got {t.type!r}")
    return t


def _number(path: str, where: str, key: str, text: object) -> float:
    try:
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(path, f"{where}: {key} is not a number ({text!r})") from None


def _from_csv(path: str, text: str) -> list[TargetMode]:
    reader = csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))
    if reader.fieldnames is None or "frequency_hz" not in reader.fieldnames:
        raise ConfigError(path, "a targets CSV needs a header with a frequency_hz column")
    out = []
    for n, row in enumerate(reader, start=2):
        where = f"row {n}"
        f = _number(path, where, "frequency_hz", row.get("frequency_hz"))
        z_text = (row.get("damping_ratio") or "").strip()
        z = _number(path, where, "damping_ratio", z_text) if z_text else None
        kind = (row.get("type") or "").strip().upper() or None
        out.append(_check(path, where, TargetMode(f, z, kind)))
    return out


def _from_json(path: str, text: str) -> list[TargetMode]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise ConfigError(path, f"not valid JSON ({err})") from err
    modes = doc.get("modes") if isinstance(doc, dict) else None
    if not isinstance(modes, list):
        raise ConfigError(path, "an identify JSON needs a 'modes' list")
    out = []
    for n, m in enumerate(modes):
        where = f"modes[{n}]"
        if not isinstance(m, dict):
            raise ConfigError(path, f"{where}: not an object")
        f = _number(path, where, "frequency_hz", m.get("frequency_hz"))
        z = m.get("damping_ratio")
        z = None if z is None else _number(path, where, "damping_ratio", z)
        kind = m.get("type")
        shape = None
        if isinstance(m.get("shape"), dict):
            shape = {}
            for key, value in m["shape"].items():
                if not (isinstance(value, list) and len(value) == 2):
                    raise ConfigError(path, f"{where}.shape.{key}: expected [re, im]")
                re_, im_ = (_number(path, where, f"shape.{key}", v) for v in value)
                shape[str(key)] = complex(re_, im_)
        out.append(_check(path, where, TargetMode(f, z, kind, shape)))
    return out


def read_targets(path: str | Path) -> tuple[TargetMode, ...]:
    """Measured modes of a CSV or identify-JSON file (module docstring).

    Raises
    ------
    ConfigError
        The file is missing, malformed, empty, or holds a non-finite or negative value
        (the message names the file and the row).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(str(p), f"cannot read targets ({err.strerror})") from err
    is_json = p.suffix.lower() == ".json" or text.lstrip().startswith("{")
    targets = _from_json(str(p), text) if is_json else _from_csv(str(p), text)
    if not targets:
        raise ConfigError(str(p), "no target modes")
    return tuple(targets)


def mac_matrix(
    target_shapes: list[FloatArray | None], model_shapes: list[FloatArray]
) -> FloatArray:
    """MAC of each target shape (rows) against each model eigenspace (columns).

    ``model_shapes[j]`` is (n_obs, multiplicity): the model mode read at the targets'
    coordinates; MAC = ‖Qᴴψ‖²/‖ψ‖² with Q an orthonormal basis of the eigenspace, which is
    the largest MAC of ψ with any vector of that space
    (:func:`~epicycle.pipeline.modal.mac.subspace_mac`). Rows without a shape are NaN.
    """
    out = np.full((len(target_shapes), len(model_shapes)), np.nan)
    for j, phi in enumerate(model_shapes):
        space = np.asarray(phi, dtype=float).reshape(len(phi), -1)
        for i, psi in enumerate(target_shapes):
            if psi is not None:
                out[i, j] = subspace_mac(space, psi)
    return out


def pair_modes(
    target_hz: FloatArray,
    target_types: list[str | None],
    model_hz: FloatArray,
    model_types: list[str],
    mac: FloatArray | None = None,
) -> NDArray[np.int_]:
    """Index of the model mode paired with each target (module docstring).

    Parameters
    ----------
    target_hz, model_hz : ndarray
        Frequencies, Hz.
    target_types, model_types : list of str
        Declared target types (None: any) and model types.
    mac : ndarray (n_target, n_model), optional
        MAC values; rows that are all NaN fall back to the frequency cost.

    Raises
    ------
    ConfigError
        Fewer model modes of a type than targets of that type.
    """
    t = np.asarray(target_hz, dtype=float)
    m = np.asarray(model_hz, dtype=float)
    # squared log ratio: strictly convex, so a frequency-only pairing keeps the order
    cost = np.log(t[:, None] / m[None, :]) ** 2
    if mac is not None:
        has = ~np.all(np.isnan(mac), axis=1)
        # 1 − MAC decides; the frequency term only breaks ties between equal MACs
        cost[has] = (1.0 - np.nan_to_num(mac[has])) + 1e-3 * cost[has]
    kinds_t = np.asarray([k or "" for k in target_types])
    kinds_m = np.asarray(model_types)
    clash = (kinds_t[:, None] != "") & (kinds_t[:, None] != kinds_m[None, :])
    cost[clash] = _FORBIDDEN
    rows, cols = linear_sum_assignment(cost)
    if len(rows) < len(t) or np.any(cost[rows, cols] >= _FORBIDDEN):
        counts = {k: int(np.sum(kinds_t == k)) for k in MODE_TYPES if np.any(kinds_t == k)}
        have = {k: int(np.sum(kinds_m == k)) for k in counts}
        raise ConfigError(
            "targets", f"cannot pair the targets by type: targets {counts}, model modes {have}"
        )
    out = np.empty(len(t), dtype=int)
    out[rows] = cols
    return out
