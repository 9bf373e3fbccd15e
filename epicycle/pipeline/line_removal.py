"""Discrete lines that are not order-synchronous: found in Hz, cancelled in the angle domain.

Electrical line pickup (50/60 Hz and harmonics), a nearby machine or an unrelated shaft put
narrow, stationary lines into a vibration record. Order tracking maps a line fixed in Hz onto
a smear of orders, and the synchronous averages do not remove it fully over a short record:
on the 19/31/81 geometry a 50 Hz pickup leaked into the low sun orders and the mesh sidebands
that the fault evidence reads. This module removes such lines before the averages, leaving
the machine's own (order-synchronous) lines untouched. It is the deterministic part of the
discrete/random separation of Antoni & Randall (2004, "Unsupervised noise cancellation for
vibration signals", MSSP 18(1)) and of spectral-line editing (Randall 2011, *Vibration-based
Condition Monitoring*, §3.6.2 and ch. 5), restricted to lines whose frequency, not whose
order, is fixed:

1. **Candidates** (:func:`line_candidates`): local maxima of the Hann-windowed spectrum of the
   tracked stretch more than :data:`PROMINENCE_DB` above its running median (the floor, from
   block medians), up to the highest frequency the tracked orders hold.
2. **Fixed in Hz, or an order?** (:func:`classify`): when the shaft speed varies over the
   record by enough for an order line at that frequency to spread over
   :data:`MIN_SPREAD_BINS` bins (and by at least :data:`MIN_SPEED_SPREAD`), a line is one
   whose energy stays concentrated in its Hz peak (±1 bin) but clearly less in its order
   peak (the same test in the order spectrum of the tracked signal): an order line is sharp
   in orders and smeared in Hz, a fixed line the reverse. When the speed is too steady to
   tell, the candidate is kept: a planetary gearbox's orders form a dense lattice
   (combinations of the carrier, sun and planet orders: steps of 1/48 carrier order for
   16/24/65, finer than a 12 s record resolves; a planet spall's mesh sidebands span a dozen
   planet orders), so "at no kinematic order" cannot be decided and an order line must
   never be notched.
3. **Cancellation** (:func:`cancel_lines`): each line is a sinusoid at its fixed frequency
   with a slowly varying complex amplitude (Legendre polynomials of degree
   :data:`AMPLITUDE_DEGREE` in time, which also absorbs a frequency error of a fraction of a
   bin); its least-squares fit at the tracked samples' instants is subtracted from the
   angle-domain signal. An order line never projects onto that narrow a band for long.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import fft as sp_fft
from scipy import linalg
from scipy.fft import prev_fast_len

from epicycle.core import AngleSignal, Channel, FloatArray

#: A candidate stands this far above the spectrum's running median, dB (a Hann-windowed bin of
#: Gaussian noise exceeds it with probability ≈ 3e-10).
PROMINENCE_DB = 15.0
#: Bins of the running median's blocks.
FLOOR_BLOCK_BINS = 64
#: Half-width of a line's core in the spectrum, bins (the Hann main lobe is ±2 bins).
CORE_BINS = 2
#: An order line must spread over at least this many bins for the Hz/order test to apply …
MIN_SPREAD_BINS = 1
#: … and the shaft speed must change by at least this fraction over the record: a tracked
#: speed wobbles by ~1e-4 from tacho timing alone, which smears orders without any real speed
#: change, and at a truly constant speed a line fixed in Hz is an order line (undecidable).
MIN_SPEED_SPREAD = 1e-3
#: Widest neighbourhood the concentrations are read over, bins.
MAX_SPREAD_BINS = 40
#: A fixed line holds at least this share of its neighbourhood's energy in its Hz peak …
MIN_HZ_CONCENTRATION = 0.85
#: … and at least this share more than its order peak holds.
MIN_CONCENTRATION_GAIN = 0.15
#: Most lines cancelled per record (the most prominent first).
MAX_LINES = 24
#: Degree of the polynomial amplitude of each cancelled line.
AMPLITUDE_DEGREE = 2
#: Lowest frequency searched, Hz (below it a record of seconds resolves no line from the drift).
MIN_LINE_HZ = 5.0


@dataclass(frozen=True)
class DiscreteLine:
    """A narrow line of the record: its frequency, prominence and verdict."""

    frequency_hz: float
    prominence_db: float
    hz_concentration: float
    order_concentration: float
    fixed_in_hz: bool


def _floor(power: FloatArray) -> FloatArray:
    """Running median of ``power`` from medians of blocks of :data:`FLOOR_BLOCK_BINS`."""
    n = power.size
    nb = max(1, n // FLOOR_BLOCK_BINS)
    blocks = power[: nb * FLOOR_BLOCK_BINS].reshape(nb, -1) if n >= FLOOR_BLOCK_BINS else None
    if blocks is None:
        return np.full(n, float(np.median(power)))
    med = np.median(blocks, axis=1)
    centres = (np.arange(nb) + 0.5) * FLOOR_BLOCK_BINS
    return np.interp(np.arange(n), centres, med)


def _spectrum(x: FloatArray, top: float = 1.0) -> FloatArray:
    """|rfft|² of ``x`` (its first fast-FFT length of samples) with a periodic Hann window,
    bins below ``top`` of Nyquist.

    The window is applied in the frequency domain (−¼, ½, −¼ over neighbouring bins: the
    transform of the periodic Hann window), only on the bins kept. Single precision: its
    rounding floor (≈ −140 dB) lies far below any line it is to find.
    """
    n = prev_fast_len(x.size, real=True)
    y = np.asarray(x[:n], dtype=np.float32)
    spec = sp_fft.rfft(y - np.float32(np.mean(y)))
    keep = min(spec.size - 1, math.ceil(top * spec.size) + MAX_SPREAD_BINS + 8)
    if keep < 2:
        return np.abs(spec) ** 2
    win = 0.5 * spec[:keep] - 0.25 * spec[1 : keep + 1]
    win[1:] -= 0.25 * spec[: keep - 1]
    win[0] -= 0.25 * np.conj(spec[1])  # the bin at −1 of a real signal
    return np.asarray(win.real**2 + win.imag**2, dtype=np.float64)


def _concentration(power: FloatArray, floor: FloatArray, k: float, spread: int) -> float:
    """Share of the excess energy of bins k ± (1 + spread) that lies in the peak's ±1 bins.

    The peak is the largest bin within ±1 of ``k``; the excess is the power over the floor's
    mean (median/ln 2: single-transform bins are exponential), not clipped, so noise adds no
    bias; ±1 bin holds ≥ 96 % of a steady tone under a Hann window.
    """
    i = round(k)
    if not 1 <= i < power.size - 1:
        return 0.0
    i = i - 1 + int(np.argmax(power[i - 1 : i + 2]))
    lo, hi = max(0, i - 1 - spread), min(power.size, i + spread + 2)
    excess = power[lo:hi] - floor[lo:hi] / math.log(2.0)
    total = float(excess.sum())
    if not total > 0:
        return 0.0
    return float(np.clip(excess[max(0, i - 1 - lo) : i + 2 - lo].sum() / total, 0.0, 1.0))


def line_candidates(
    power: FloatArray, floor: FloatArray, df_hz: float, max_hz: float
) -> list[tuple[float, float]]:
    """(frequency Hz, prominence dB) of narrow peaks of a spectrum (module docstring, step 1).

    Parameters
    ----------
    power : ndarray
        Hann-windowed power spectrum, bins from 0 Hz.
    floor : ndarray
        Its running median (:func:`_floor`).
    df_hz : float
        Bin width, Hz.
    max_hz : float
        Highest frequency searched, Hz.
    """
    df = df_hz
    top = min(power.size - CORE_BINS - 1, int(max_hz / df))
    first = max(CORE_BINS + 1, math.ceil(MIN_LINE_HZ / df))
    if top <= first:
        return []
    floor = np.maximum(floor, np.finfo(float).tiny)
    ratio = power / floor
    seg = ratio[first:top]
    local = np.ones(seg.size, dtype=bool)
    for d in range(1, CORE_BINS + 1):
        local &= seg >= ratio[first - d : top - d]
        local &= seg > ratio[first + d : top + d]
    peaks = np.flatnonzero(local & (seg > 10 ** (PROMINENCE_DB / 10))) + first
    peaks = peaks[np.argsort(-ratio[peaks])][:MAX_LINES]
    out = []
    for k in sorted(peaks.tolist()):
        # parabolic interpolation of the log spectrum: the frequency within ~0.05 bin
        a, b, c = np.log(power[k - 1 : k + 2])
        den = a - 2 * b + c
        delta = 0.5 * (a - c) / den if den < 0 else 0.0
        out.append(((k + delta) * df, float(10 * np.log10(ratio[k]))))
    return out


def classify(ch: Channel, ang: AngleSignal) -> tuple[list[DiscreteLine], FloatArray]:
    """Candidates of the tracked stretch of ``ch`` with their verdict (module docstring).

    Parameters
    ----------
    ch : Channel
        The time-domain channel that ``ang`` was tracked from (gap-free).
    ang : AngleSignal
        Its order-tracked signal.

    Returns
    -------
    tuple
        (every candidate line, the time-domain samples of the tracked span).
    """
    t = ang.times_s
    first = max(0, math.floor((t[0] - ch.t0_s) * ch.fs_hz))
    last = min(ch.n_samples, math.ceil((t[-1] - ch.t0_s) * ch.fs_hz) + 1)
    x = np.asarray(ch.samples[first:last], dtype=np.float64)
    duration = (last - first) / ch.fs_hz
    n_revs = ang.samples.size / ang.samples_per_rev
    if x.size < 16 or n_revs < 2 or duration <= 0:
        return [], x
    speed = _revolution_speeds(ang)
    if not speed.size or not t[-1] > t[0]:
        return [], x
    mean_hz = n_revs / (t[-1] - t[0])
    spread = _spread(speed)
    top_hz = min(0.45 * ang.samples_per_rev * float(speed.min()), 0.45 * ch.fs_hz)
    p_hz = _spectrum(x, 2.0 * top_hz / ch.fs_hz)
    df = ch.fs_hz / prev_fast_len(x.size, real=True)
    f_hz = _floor(p_hz)
    cands = line_candidates(p_hz, f_hz, df, top_hz)
    if not cands:
        return [], x
    n_ord = prev_fast_len(ang.samples.size, real=True)
    d_ord = ang.samples_per_rev / n_ord  # orders per bin
    top_order = (max(f for f, _ in cands) / mean_hz) / (ang.samples_per_rev / 2.0)
    p_ord = _spectrum(np.asarray(ang.samples), min(1.0, top_order))
    f_ord = _floor(p_ord)
    lines = []
    for f0, prom in cands:
        bins = f0 * spread / df  # how far an order line at f0 would wander, Hz bins
        width = min(MAX_SPREAD_BINS, math.ceil(bins))
        c_hz = _concentration(p_hz, f_hz, f0 / df, width)
        c_ord = _concentration(p_ord, f_ord, f0 / mean_hz / d_ord, width)
        # too steady a speed to tell: kept (it may be one of the dense lattice of orders)
        fixed = (
            bins >= MIN_SPREAD_BINS
            and spread >= MIN_SPEED_SPREAD
            and (c_hz >= MIN_HZ_CONCENTRATION and c_hz - c_ord >= MIN_CONCENTRATION_GAIN)
        )
        lines.append(DiscreteLine(f0, prom, c_hz, c_ord, fixed))
    return lines, x


def _revolution_speeds(ang: AngleSignal) -> FloatArray:
    """Shaft speed of each whole revolution of ``ang``, rev/s."""
    per_rev = np.diff(np.asarray(ang.times_s)[:: ang.samples_per_rev])
    return np.asarray(1.0 / per_rev[per_rev > 0], dtype=np.float64)


def _spread(speed: FloatArray) -> float:
    """Relative speed change over the revolutions (max − min over the mean)."""
    return float((speed.max() - speed.min()) / speed.mean()) if speed.size else 0.0


def steady_speed(ang: AngleSignal) -> bool:
    """Whether the speed of ``ang`` varies by less than :data:`MIN_SPEED_SPREAD` (relative):
    too little for any line to be told from an order, so none is cancelled.
    """
    return _spread(_revolution_speeds(ang)) < MIN_SPEED_SPREAD


def cancel_lines(ang: AngleSignal, frequencies_hz: Sequence[float]) -> AngleSignal:
    """``ang`` less the least-squares fit of sinusoids at ``frequencies_hz`` (step 3).

    Each line is ``Re(Σ_p c_p P_p(τ) e^{2πi f t})`` with Legendre polynomials ``P_p`` of the
    normalised time τ ∈ [−1, 1] up to :data:`AMPLITUDE_DEGREE`, evaluated at the instants of
    the angle samples (``ang.times_s``), all lines fitted jointly.

    Parameters
    ----------
    ang : AngleSignal
        Order-tracked signal.
    frequencies_hz : sequence of float
        Frequencies of the lines, Hz.
    """
    if not len(frequencies_hz):
        return ang
    t = np.asarray(ang.times_s, dtype=np.float64)
    tau = 2.0 * (t - t[0]) / max(t[-1] - t[0], 1e-12) - 1.0
    legendre = np.polynomial.legendre.legvander(tau, AMPLITUDE_DEGREE)
    cols = []
    for f in frequencies_hz:
        phase = 2.0 * np.pi * f * (t - t[0])
        cols += [legendre * np.cos(phase)[:, None], legendre * np.sin(phase)[:, None]]
    # the mean is fitted with the lines (so that it does not leak into them) and kept
    design = np.hstack([np.ones((t.size, 1)), *cols])
    y = np.asarray(ang.samples, dtype=np.float64)
    try:  # normal equations: a dozen columns of well-separated sinusoids are well conditioned
        with warnings.catch_warnings():
            warnings.simplefilter("error", linalg.LinAlgWarning)
            coef = linalg.solve(design.T @ design, design.T @ y, assume_a="pos", check_finite=False)
    except (linalg.LinAlgError, linalg.LinAlgWarning, ValueError):
        coef = linalg.lstsq(design, y, check_finite=False)[0]
    return AngleSignal(
        samples=y - design[:, 1:] @ coef[1:],
        shaft=ang.shaft,
        samples_per_rev=ang.samples_per_rev,
        times_s=ang.times_s,
        start_rev=ang.start_rev,
        channel=ang.channel,
        unit=ang.unit,
    )


def remove_discrete_lines(ch: Channel, ang: AngleSignal) -> tuple[AngleSignal, list[DiscreteLine]]:
    """``ang`` without the lines of ``ch`` that are fixed in Hz, and every candidate found.

    Parameters
    ----------
    ch : Channel
        The time-domain channel ``ang`` was tracked from (gap-free).
    ang : AngleSignal
        Its order-tracked signal.

    Returns
    -------
    tuple
        (``ang`` less the fixed lines, every candidate; none is looked for at a
        :func:`steady_speed`, where none could be told from an order).
    """
    if steady_speed(ang):
        return ang, []
    lines, _ = classify(ch, ang)
    return cancel_lines(ang, [ln.frequency_hz for ln in lines if ln.fixed_in_hz]), lines
