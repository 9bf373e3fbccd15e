"""One plotting convention for the report's figures and a live viewer (issue #16).

Pure functions on numpy arrays — no matplotlib, no rerun — so that the report
(:mod:`epicycle.apps.report`) and a viewer draw the same numbers the same way:

* amplitudes in dB re the map's maximum, clipped :data:`DYNAMIC_RANGE_DB` below it, on a
  perceptually uniform colour map (:data:`COLOUR_MAP`; Smith & van der Walt 2015, "A better
  default colormap for matplotlib", SciPy);
* order axes reduced to the display's columns by peak hold (the largest bin in each column),
  so that a line one bin wide stays a line at any zoom instead of being skipped or averaged
  away by the renderer;
* kinematic orders labelled by name (mesh harmonics, dominant ring-sensor lines, fault
  sidebands around them: McFadden & Smith 1985), sidebands labelled relative to their line;
* averages plotted against teeth of their gear, planet passes marked at (β − α_n)/2π.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from epicycle.core import FloatArray
from epicycle.kinematics import GearTrain, dominant_lines, ring_sensor_lines

#: Dynamic range of every dB image below its maximum, dB.
DYNAMIC_RANGE_DB = 60.0
#: Perceptually uniform, colour-blind safe, monotonic in lightness.
COLOUR_MAP = "viridis"
#: Largest number of order columns drawn (about the pixel width of an order-map figure).
MAX_COLUMNS = 1200
#: Fault-order sidebands labelled on each side of a line in the zoomed spectra.
ZOOM_SIDEBANDS = 2


@dataclass(frozen=True)
class OrderMark:
    """A labelled order: ``kind`` groups marks of one colour (``"mesh"``, ``"sun"``, …)."""

    order: float
    label: str
    kind: str


def db_re_max(
    amplitude: FloatArray, dynamic_range_db: float = DYNAMIC_RANGE_DB
) -> tuple[FloatArray, float, float]:
    """Amplitude in dB re its maximum, clipped ``dynamic_range_db`` below it.

    Returns
    -------
    tuple
        (dB array in [−``dynamic_range_db``, 0], ``vmin`` = −``dynamic_range_db``, ``vmax`` = 0);
        NaN stays NaN (drawn as a gap). The maximum itself is ``np.nanmax(amplitude)``.
    """
    amp = np.asarray(amplitude, dtype=np.float64)
    top = float(np.nanmax(amp)) if np.any(np.isfinite(amp)) else 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        db = 20.0 * np.log10(np.maximum(amp, 1e-300) / max(top, 1e-300))
    clipped = np.clip(db, -dynamic_range_db, 0.0)
    return np.where(np.isnan(amp), np.nan, clipped), -dynamic_range_db, 0.0


def peak_hold_columns(
    orders: FloatArray, amplitude: FloatArray, max_columns: int = MAX_COLUMNS
) -> tuple[FloatArray, FloatArray]:
    """Reduce the order axis (last axis of ``amplitude``) to ≤ ``max_columns`` by peak hold.

    Each output column holds the largest amplitude of the ``k`` consecutive bins it covers
    (``k`` = ⌈bins / max_columns⌉); its order is the centre of those bins.
    """
    o = np.asarray(orders, dtype=np.float64)
    a = np.asarray(amplitude, dtype=np.float64)
    k = max(1, math.ceil(o.size / max_columns))
    if k == 1:
        return o, a
    n = (o.size // k) * k
    shape = (*a.shape[:-1], n // k, k)
    return o[:n].reshape(-1, k).mean(axis=1), a[..., :n].reshape(shape).max(axis=-1)


def kinematic_marks(train: GearTrain, shaft: str, max_order: float) -> list[OrderMark]:
    """Mesh harmonics h·M and the dominant ring-sensor line of each, in orders of ``shaft``.

    Labels name the carrier-frame line: ``"2M"``, ``"2M−1"`` (M mesh events per carrier
    revolution; a ring sensor's dominant line is shifted by the planet summation).
    """
    gmf = train.orders(shaft).get("gmf")
    if not gmf:
        return []
    harmonics = max(1, int(max_order // gmf))
    carrier = abs(train.ratio("carrier", shaft) - train.ratio("ring", shaft))
    marks = [OrderMark(h * gmf, _mesh_label(h, 0), "mesh") for h in range(1, harmonics + 1)]
    for line in dominant_lines(ring_sensor_lines(train.stage, harmonics)):
        order = line.carrier_order * carrier
        if order <= max_order and line.sideband:
            marks.append(OrderMark(order, _mesh_label(line.harmonic, line.sideband), "mesh"))
    return sorted(marks, key=lambda m: m.order)


def _mesh_label(harmonic: int, sideband: int) -> str:
    head = "M" if harmonic == 1 else f"{harmonic}M"
    return head if not sideband else f"{head}{sideband:+d}".replace("-", "−")


def merge_close(marks: list[OrderMark], min_gap: float) -> list[OrderMark]:
    """Marks closer than ``min_gap`` (orders) joined into one, labels separated by commas."""
    out: list[OrderMark] = []
    for m in sorted(marks, key=lambda m: m.order):
        if out and m.order - out[-1].order < min_gap:
            last = out[-1]
            out[-1] = OrderMark(last.order, f"{last.label}, {m.label}", last.kind)
        else:
            out.append(m)
    return out


def sideband_marks(
    train: GearTrain, shaft: str, centre: float, half_width: float, count: int = ZOOM_SIDEBANDS
) -> list[OrderMark]:
    """Fault sidebands (sun, planet, ring fault orders of ``shaft``) within ±half_width.

    Parameters
    ----------
    train : GearTrain
        The gear train giving the fault orders.
    shaft : str
        Reference shaft of the orders.
    centre : float
        Order the sidebands sit around (a mesh harmonic), in orders of ``shaft``.
    half_width : float
        Largest distance (orders) from ``centre`` of a mark.
    count : int
        Most sidebands on each side per fault.

    Returns
    -------
    list of OrderMark
        Marks ``centre + k·f`` (k = ±1 … ±count, f a fault order) labelled ``"+k fault"``,
        of kind ``sun``/``planet``/``ring``, sorted by order; none for a fault whose order
        is undefined (``shaft`` held still).
    """
    orders = train.orders(shaft)
    out = []
    for fault in ("sun", "planet", "ring"):
        step = orders.get(fault)
        if not step:
            continue
        for k in range(-count, count + 1):
            if k and abs(k * step) <= half_width:
                out.append(OrderMark(centre + k * step, f"{k:+d} {fault}", fault))
    return sorted(out, key=lambda m: m.order)


def zoom_span(train: GearTrain, shaft: str, count: int = ZOOM_SIDEBANDS) -> float:
    """Half width of a zoom: ``count`` + ½ steps of the larger of the planet and ring fault
    orders, at least 1.2 sun fault orders (several times wider on a carrier: its first pair).
    """
    orders = train.orders(shaft)
    steps = [v for k in ("planet", "ring") if (v := orders.get(k))]
    half = (count + 0.5) * max(steps) if steps else 5.0
    return max(half, 1.2 * (orders.get("sun") or 0.0))


def tooth_ticks(teeth: int) -> tuple[FloatArray, FloatArray]:
    """(minor, major) tick positions in teeth over one revolution of a gear with ``teeth``.

    Minor: every tooth; major: every 5th or 10th (whichever gives at most 14 labels).
    """
    step = 5 if teeth <= 70 else 10
    return np.arange(teeth + 1, dtype=np.float64), np.arange(0, teeth + 1, step, dtype=float)
