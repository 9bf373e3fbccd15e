"""The ``[tacho]`` channel of the phenomenological model, with exactly the config's meaning.

``pulses_per_rev`` bands per revolution of ``shaft`` (``planet``: relative to the carrier);
band i starts at angle i/ppr (the band start is the edge the pipeline times: rising, or
falling when ``edge = "falling"``, the signal then inverted); the last band is the tape joint,
shifted by ``joint_error_rev``; the last ``missing_pulses`` bands are absent. Edges are drawn
as linear ramps two samples long centred on the exact crossing instant, so a mid-level
crossing with linear interpolation (the pipeline's edge detector) finds the exact time; the
recording's angle origin is the first band-start edge in the record (docs/conventions.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from epicycle.errors import ConfigError
from epicycle.models.phenomenological.impacts import event_times

FloatArray = NDArray[np.float64]
HIGH_V = 5.0
DUTY = 0.5


def band_edges(
    shaft_rev: FloatArray,
    times_s: FloatArray,
    pulses_per_rev: int,
    joint_error_rev: float = 0.0,
    missing_pulses: int = 0,
) -> tuple[FloatArray, FloatArray]:
    """Start and end instants (s) of every recorded band, in time order.

    Parameters
    ----------
    shaft_rev : ndarray
        Increasing revolutions of the tacho shaft at ``times_s``.
    times_s : ndarray
        Sample instants, s.
    pulses_per_rev : int
        Bands per revolution.
    joint_error_rev : float
        Shift of the last band (the tape joint), revolutions, below half a band.
    missing_pulses : int
        Bands left out at the end of each revolution (missing-tooth wheel).

    Returns
    -------
    starts, ends : ndarray
        Band start and end times, s (a band cut by the record's ends is kept whole).
    """
    ppr = int(pulses_per_rev)
    if abs(joint_error_rev) >= 0.5 / ppr:
        raise ConfigError(
            "tacho_joint_error_rev",
            f"{joint_error_rev} must be below half a band ({0.5 / ppr:.3g} rev)",
        )
    if not 0 <= missing_pulses < ppr:
        raise ConfigError("tacho.missing_pulses", f"must be below {ppr}, got {missing_pulses}")
    starts, ends = [], []
    for band in range(ppr - missing_pulses):
        start = band / ppr + (joint_error_rev if band == ppr - 1 else 0.0)
        starts.append(event_times(shaft_rev, times_s, start % 1.0))
        ends.append(event_times(shaft_rev, times_s, (start + DUTY / ppr) % 1.0))
    s, e = np.sort(np.concatenate(starts)), np.sort(np.concatenate(ends))
    if e.size and s.size and e[0] < s[0]:
        s = np.concatenate(([times_s[0] - 1.0], s))  # the record starts inside a band
    if s.size > e.size:
        e = np.concatenate((e, [times_s[-1] + 1.0]))
    return s, e


def pulse_signal(
    starts_s: FloatArray, ends_s: FloatArray, times_s: FloatArray, fs_hz: float, edge: str
) -> FloatArray:
    """Pulse train (V) high between each start and end, edges as two-sample linear ramps.

    The step function of the bands, corrected at the two samples that straddle each edge to
    the ramp clip((t − t_e)·fs/2 + ½, 0, 1) (the only samples where ramp and step differ).

    Parameters
    ----------
    starts_s, ends_s : ndarray
        Times (s) each band starts and ends, ascending.
    times_s : ndarray
        Sample times (s), evenly spaced at ``fs_hz``.
    fs_hz : float
        Sampling rate (Hz).
    edge : str
        ``"rising"``: high (``HIGH_V``) within the bands, 0 V between; ``"falling"``: the
        signal inverted.

    Returns
    -------
    ndarray
        The tacho voltage (V) per sample.
    """
    t = np.asarray(times_s, dtype=float)
    level = (
        np.searchsorted(starts_s, t, side="right") - np.searchsorted(ends_s, t, side="right")
    ).astype(float)
    for edges, sign in ((starts_s, 1.0), (ends_s, -1.0)):
        j = np.floor((edges - t[0]) * fs_hz).astype(np.int64)
        for idx in (j, j + 1):
            ok = (idx >= 0) & (idx < t.size)
            tj = t[idx[ok]]
            ramp = np.clip((tj - edges[ok]) * fs_hz / 2 + 0.5, 0.0, 1.0)
            step = (tj >= edges[ok]).astype(float)
            np.add.at(level, idx[ok], sign * (ramp - step))
    high = HIGH_V * np.clip(level, 0.0, 1.0)
    return HIGH_V - high if edge == "falling" else high


def first_edge_s(starts_s: FloatArray, times_s: FloatArray) -> float | None:
    """The first band start strictly inside the record (an edge the pipeline sees), or
    ``None``: a record that starts inside a band has its first edge one band later.
    """
    inside = starts_s[(starts_s > times_s[0]) & (starts_s < times_s[-1])]
    return float(inside[0]) if inside.size else None
