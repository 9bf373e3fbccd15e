"""Impacts of a local defect ringing the structure's resonances.

Each time the damaged tooth (or the ring defect) enters the mesh it gives the structure a
short impulse, whose response at the sensor is a sum of decaying sinusoids at the structural
resonances (McFadden & Smith 1984, "Model for the vibration produced by a single point defect
in a rolling element bearing", J. Sound Vib. 96; Randall & Antoni 2011). The response starts
at the exact (fractional) event time: it is evaluated analytically at the samples, not by
shifting an impulse to the nearest sample.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from epicycle.models.phenomenological.draws import Resonance

FloatArray = NDArray[np.float64]

#: The response is cut where its envelope has decayed to this fraction of its start.
DECAY_FLOOR = 1e-3
_CHUNK = 256


def event_times(phase: FloatArray, times_s: FloatArray, offset: float) -> FloatArray:
    """Instants where the increasing ``phase`` (revolutions) crosses ``offset`` + an integer.

    Parameters
    ----------
    phase : ndarray
        Monotonically increasing phase at ``times_s``, revolutions.
    times_s : ndarray
        Sample instants, s.
    offset : float
        Fractional part of the crossing phase, revolutions.

    Returns
    -------
    ndarray
        Event times inside the record, s (linear interpolation of time against phase: the
        phase is smooth at the sample rate, so the error is far below a sample).
    """
    first = np.ceil(phase[0] - offset)
    last = np.floor(phase[-1] - offset)
    if last < first:
        return np.zeros(0)
    targets = np.arange(first, last + 1) + offset
    return np.interp(targets, phase, times_s)


def ringing(
    times_s: Sequence[float] | FloatArray,
    amplitudes: Sequence[float] | FloatArray,
    resonances: Sequence[Resonance],
    fs_hz: float,
    n_samples: int,
) -> FloatArray:
    """Sum of the resonance responses to impulses at ``times_s`` with peak ``amplitudes``.

    Parameters
    ----------
    times_s, amplitudes : array_like
        Event instants (s) and amplitudes (m/s², the response's initial envelope).
    resonances : sequence of Resonance
        Natural frequencies, damping ratios, gains (summing to 1).
    fs_hz : float
        Sample rate, Hz.
    n_samples : int
        Record length, samples.

    Returns
    -------
    ndarray
        Acceleration, m/s².
    """
    out = np.zeros(n_samples)
    t_ev = np.asarray(times_s, dtype=float)
    amp = np.asarray(amplitudes, dtype=float)
    if t_ev.size == 0:
        return out
    for res in resonances:
        sigma = res.damping * 2 * np.pi * res.freq_hz
        wd = 2 * np.pi * res.freq_hz * np.sqrt(1.0 - res.damping**2)
        length = int(np.ceil(-np.log(DECAY_FLOOR) / sigma * fs_hz)) + 1
        lags = np.arange(length)
        for lo in range(0, t_ev.size, _CHUNK):
            te, a = t_ev[lo : lo + _CHUNK], amp[lo : lo + _CHUNK]
            start = np.ceil(te * fs_hz).astype(int)
            idx = start[:, None] + lags[None, :]
            tau = idx / fs_hz - te[:, None]
            val = res.gain * a[:, None] * np.exp(-sigma * tau) * np.sin(wd * tau)
            keep = (idx >= 0) & (idx < n_samples)
            out += np.bincount(idx[keep], val[keep], n_samples)
    return out
