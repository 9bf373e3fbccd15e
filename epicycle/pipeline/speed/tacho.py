"""Tacho pulses → shaft angle and speed (:class:`~epicycle.core.SpeedProfile`).

The chain is the classic computed-order-tracking front end (Fyfe & Munck 1997, "Analysis of
computed order tracking", Mech. Syst. Signal Process. 11(2); Blough 2003, "A survey of DSP
methods for rotating machinery analysis", Proc. IMAC XXI):

1. **Edges** — a Schmitt trigger with automatic levels (robust low/high percentiles of the
   pulse channel, hysteresis between 30 % and 70 % of the swing) finds the rising (or
   falling) edges; each edge time is refined to the sub-sample crossing of the 50 % level by
   linear interpolation. A record that starts inside a pulse gives no false edge, because the
   trigger state before the first decided sample is taken from that sample. Exact edge times
   from a CAN DAQ (``Recording.metadata["tacho_edges_s"]``) bypass detection; a ``speed``
   channel (rpm) is integrated to angle instead.
2. **Integrity** — each pulse interval is compared with the running median of its neighbours
   (robust to speed changes): an interval near k× the reference spans k angular steps (missing
   pulses, or the index gap of a missing-tooth wheel); a pair of short intervals adding up to
   one step betrays an extra (spurious) pulse, which is removed. Per-pulse flags record what
   was done (:data:`FLAG_GOOD` ...).
3. **Tape joint** — a zebra tape's joint (or any encoder's uneven divisions) puts the same
   angular error on the same band every revolution. The per-band angular positions are learnt
   by averaging, over all revolutions, the time residuals of each band against a one-revolution
   centred moving average of the edge times (which cancels any once-per-revolution pattern
   exactly), normalised by the local pulse period — the encoder-error estimation of
   Bonnardot, Randall & Guillet 2005 ("Extraction of second-order cyclostationary sources —
   application to vibration analysis", MSSP 19) and Fyfe & Munck 1997 in averaged form.
4. **Profile** — knots (edge time, corrected angle) go into ``SpeedProfile`` (monotone PCHIP),
   with an overall speed-quality score in [0, 1].

Without a usable tacho, :func:`speed_profile` falls back to the tacholess estimate of
:mod:`epicycle.pipeline.speed.tacholess`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from epicycle.config import GearboxConfig
from epicycle.core import Channel, FloatArray, Recording, SpeedProfile
from epicycle.errors import SignalError
from epicycle.jit import compiled
from epicycle.kinematics import GearTrain, shaft_profile

log = logging.getLogger(__name__)

#: Per-pulse flags (bit field) in ``SpeedProfile.pulse_flags``.
FLAG_GOOD = 0
FLAG_MISSING_BEFORE = 1  # one or more pulses were missing just before this one
FLAG_EXTRA_REMOVED = 2  # a spurious pulse next to this one was removed
FLAG_OUTLIER = 4  # interval not close to a whole number of steps
FLAG_INDEX_GAP = 8  # the index gap of a missing-tooth wheel ends at this pulse
FLAG_INSERTED = 16  # knot inserted between pulses by the smooth (C2) angle fit

#: Knots per pulse interval of the smooth angle fit handed to SpeedProfile (PCHIP).
KNOTS_PER_PULSE = 4

#: Below this quality the tacho is treated as failed and the vibration estimate is used.
MIN_TACHO_QUALITY = 0.5
#: Revolutions needed before a tape-joint (per-band) correction is learnt.
MIN_REVS_FOR_JOINT = 4
#: Stride of the subset the automatic levels are taken from, and the subset size beyond which
#: blocks are used instead (percentiles of 2^16 samples of a pulse train suffice).
_LEVEL_STRIDE = 8
_LEVEL_SUBSET = 1 << 16
#: Trigger levels as fractions of the pulse swing (hysteresis band) and the timing level.
_LOW_LEVEL, _MID_LEVEL, _HIGH_LEVEL = 0.3, 0.5, 0.7
#: Intervals around each pulse used for the running reference period.
_REFERENCE_HALF_WINDOW = 4
#: An interval off a whole number of steps by more than this fraction is an outlier.
_STEP_TOLERANCE = 0.3
#: Band errors smaller than this many standard errors are not corrected.
_SIGNIFICANCE = 3.0
#: Relative timing jitter at which the quality score drops to 0.
_JITTER_AT_ZERO_QUALITY = 0.2


@dataclass(frozen=True)
class PulseTrain:
    """Tacho edges with their angular step counts and flags.

    Parameters
    ----------
    times_s : ndarray
        Edge times, s (after extra-pulse removal).
    step_index : ndarray of int
        Angular position of each edge in pulse steps from the first edge (0, 1, 2, ...
        with jumps over missing pulses).
    flags : ndarray of int
        Per-edge flags (bit field of ``FLAG_*``).
    pulses_per_rev : int
        Angular steps per revolution (missing teeth included).
    """

    times_s: FloatArray
    step_index: NDArray[np.int_]
    flags: NDArray[np.int_]
    pulses_per_rev: int


# --------------------------------------------------------------------------- edge detection


def detect_edges(
    samples: ArrayLike, fs_hz: float, *, edge: str = "rising", t0_s: float = 0.0
) -> FloatArray:
    """Edge times of an analog pulse signal, s, with sub-sample interpolation.

    Schmitt trigger with automatic levels: the pulse low and high levels are the 1st and
    99th percentiles; the trigger switches at 30 % / 70 % of the swing and the edge time is the
    linear-interpolated crossing of 50 % (Fyfe & Munck 1997, §3: timing errors of the tacho set
    the order-tracking accuracy).

    Parameters
    ----------
    samples : array_like
        Pulse signal (V); NaN samples (gaps) never produce edges.
    fs_hz : float
        Sample rate, Hz.
    edge : {"rising", "falling"}
        Which edge marks a pulse.
    t0_s : float
        Time of the first sample, s.

    Returns
    -------
    ndarray
        Edge times, s, increasing.
    """
    x = np.asarray(samples, dtype=np.float64)
    if edge not in ("rising", "falling"):
        raise SignalError(f"tacho edge must be 'rising' or 'falling', got {edge!r}")
    if edge == "falling":
        x = -x
    subset = _level_subset(x)
    subset = subset[np.isfinite(subset)]
    if subset.size < 4:
        return np.empty(0)
    low, high = np.percentile(subset, [1.0, 99.0])
    swing = high - low
    if not swing > 0:
        return np.empty(0)
    levels = (low + _LOW_LEVEL * swing, low + _MID_LEVEL * swing, low + _HIGH_LEVEL * swing)
    kernel = _edge_kernel()
    if kernel is not None:
        out = np.empty(x.size // 2 + 1)
        count = kernel(np.ascontiguousarray(x), *levels, out)
        return t0_s + out[:count] / fs_hz
    state = _schmitt_state(x, levels[0], levels[2])
    switch_on = np.flatnonzero(np.diff(state.astype(np.int8)) == 1) + 1
    return t0_s + _mid_crossings(x, switch_on, levels[1]) / fs_hz


def _level_subset(x: FloatArray) -> FloatArray:
    """Samples the automatic levels are taken from: every 8th sample, or on long records
    2^16 samples in 64 evenly spread contiguous blocks (contiguous, so that a pulse period
    commensurate with a stride cannot hide one of the two levels).
    """
    if x.size <= _LEVEL_STRIDE * _LEVEL_SUBSET:
        return x[::_LEVEL_STRIDE] if x.size > 64 * _LEVEL_STRIDE else x
    block = _LEVEL_SUBSET // 64
    starts = np.linspace(0, x.size - block, 64).astype(np.int64)
    return np.asarray(x[starts[:, None] + np.arange(block)].ravel())


def _edges_py(x: FloatArray, low: float, mid: float, high: float, out: FloatArray) -> int:
    """Schmitt trigger + last mid-level crossing, one pass (compiled with numba when present).

    Same rule as the numpy path (:func:`_schmitt_state`, :func:`_mid_crossings`).
    """
    state = -1  # undecided until the first sample outside the hysteresis band
    last_up = -1
    count = 0
    for i in range(x.size):
        v = x[i]
        if i > 0 and x[i - 1] < mid <= v:
            last_up = i - 1
        if v >= high:
            if state == 0 and last_up >= 0:
                j = last_up
                out[count] = j + (mid - x[j]) / (x[j + 1] - x[j])
                count += 1
            state = 1
        elif v <= low:
            state = 0
    return count


def _edge_kernel() -> Callable[..., int] | None:
    """The compiled :func:`_edges_py`, or ``None`` without numba."""
    return compiled(_edges_py)


def _schmitt_state(x: FloatArray, low: float, high: float) -> NDArray[np.bool_]:
    """Trigger state per sample: on above ``high``, off below ``low``, else held."""
    decided = (x >= high) | (x <= low)
    index = np.where(decided, np.arange(x.size), 0)
    np.maximum.accumulate(index, out=index)
    # before the first decided sample, hold that sample's state (record starts mid-pulse)
    first = int(np.argmax(decided)) if decided.any() else 0
    index[:first] = first
    return np.asarray(x[index] >= high)


def _mid_crossings(x: FloatArray, switch_on: NDArray[np.int_], mid: float) -> FloatArray:
    """Fractional sample index of the last upward ``mid`` crossing before each switch-on."""
    above = x >= mid
    up = np.flatnonzero(~above[:-1] & above[1:])  # x[j] < mid <= x[j+1]
    if up.size == 0 or switch_on.size == 0:
        return np.empty(0)
    pos = np.searchsorted(up, switch_on, side="left") - 1
    keep = pos >= 0
    j = up[pos[keep]]
    frac = (mid - x[j]) / (x[j + 1] - x[j])
    return np.unique(j + frac)


# --------------------------------------------------------------------------- integrity


def clean_pulses(
    edge_times_s: ArrayLike, pulses_per_rev: int, *, missing_pulses: int = 0
) -> PulseTrain:
    """Remove extra pulses and assign angular steps across missing ones.

    Each interval is divided by the running median of the surrounding intervals (a reference
    period that follows run-ups); a ratio near an integer k ≥ 2 means k − 1 pulses are missing
    (or, once per revolution, the index gap of a wheel with ``missing_pulses`` teeth removed);
    two consecutive short intervals summing to about one period mean one spurious pulse
    (Fyfe & Munck 1997; Brandt, *Noise and Vibration Analysis*, 2011, §12.4 on tacho cleaning).

    Parameters
    ----------
    edge_times_s : array_like
        Raw edge times, s.
    pulses_per_rev : int
        Angular divisions per revolution, missing teeth included (60 for a 60−2 wheel).
    missing_pulses : int
        Teeth removed at the wheel's index position (0 for a tape or a plain keyphasor).

    Returns
    -------
    PulseTrain
    """
    t = np.asarray(edge_times_s, dtype=np.float64)
    if t.size < 3:
        raise SignalError(f"tacho: {t.size} pulses found, at least 3 are needed")
    n_raw = t.size
    t, flags, reference = _remove_extra_pulses(t)
    if t.size != n_raw:  # intervals merged: a new reference (else the same intervals)
        reference = _reference_period(np.diff(t))
    ratio = np.diff(t) / reference
    steps = np.maximum(np.rint(ratio), 1).astype(np.int64)
    off = np.abs(ratio - steps) > _STEP_TOLERANCE
    flags[1:] |= np.where(steps > 1, FLAG_MISSING_BEFORE, 0) | np.where(off, FLAG_OUTLIER, 0)
    if missing_pulses:
        gap = steps == missing_pulses + 1
        flags[1:] = np.where(gap, (flags[1:] & ~FLAG_MISSING_BEFORE) | FLAG_INDEX_GAP, flags[1:])
    step_index = np.concatenate(([0], np.cumsum(steps)))
    return PulseTrain(t, step_index, flags, int(pulses_per_rev))


def _reference_period(intervals: FloatArray) -> FloatArray:
    """Running median of the neighbouring intervals (itself excluded by a two-sided median)."""
    size = 2 * _REFERENCE_HALF_WINDOW + 1
    if intervals.size < size:
        return np.full(intervals.size, np.median(intervals))
    return np.asarray(ndimage.median_filter(intervals, size=size, mode="nearest"))


def _remove_extra_pulses(t: FloatArray) -> tuple[FloatArray, NDArray[np.int_], FloatArray]:
    """Drop edges that split one normal interval into two short ones.

    Returns the kept edge times, their flags and the reference period of the input's
    intervals (:func:`_reference_period`).
    """
    d = np.diff(t)
    reference = _reference_period(d)
    ratio = d / reference
    pair = ratio[:-1] + ratio[1:]
    short = np.minimum(ratio[:-1], ratio[1:]) < 1.0 - _STEP_TOLERANCE
    extra = np.flatnonzero(short & (np.abs(pair - 1.0) < _STEP_TOLERANCE)) + 1
    # of two overlapping candidates keep the first; each removal merges two intervals
    if extra.size:
        keep_first = np.concatenate(([True], np.diff(extra) > 1))
        extra = extra[keep_first]
    keep = np.ones(t.size, dtype=bool)
    keep[extra] = False
    flags = np.zeros(t.size, dtype=np.int64)
    flags[np.minimum(extra + 1, t.size - 1)] |= FLAG_EXTRA_REMOVED
    if extra.size:
        log.info("tacho: removed %d extra pulse(s)", extra.size)
    return t[keep], flags[keep], reference


# --------------------------------------------------------------------------- tape joint


def band_errors(train: PulseTrain) -> FloatArray:
    """Angular error of each band (pulse position), in pulse steps, learnt over revolutions.

    The residual of each edge time against a smooth trend that is blind to any
    once-per-revolution pattern is converted to angle by the local pulse period, and its
    median per band over all revolutions is the band's error (Bonnardot et al. 2005; Fyfe &
    Munck 1997 on encoder geometry errors). The trend is ``2·M − M∘M`` with ``M`` the centred
    one-revolution moving average: every term cancels a P-periodic sequence exactly, and the
    combination keeps cubic trends (a run-up) without bias. The result has zero mean.

    Parameters
    ----------
    train : PulseTrain
        Cleaned pulses.

    Returns
    -------
    ndarray
        ``pulses_per_rev`` values: true band position minus nominal, in steps. Zeros when
        fewer than :data:`MIN_REVS_FOR_JOINT` revolutions are available.
    """
    ppr = train.pulses_per_rev
    n_steps = int(train.step_index[-1])
    if ppr < 3 or n_steps < (MIN_REVS_FOR_JOINT + 2) * ppr:
        return np.zeros(ppr)
    grid = np.arange(n_steps + 1)
    t_grid = np.interp(grid, train.step_index, train.times_s)
    once = _one_rev_moving_average(t_grid, ppr)
    trend = 2.0 * once - _one_rev_moving_average(once, ppr)
    # an edge fired late sits at a larger angle than nominal: error = +Δt / period
    residual = (t_grid - trend) / np.gradient(trend)
    measured = np.zeros(n_steps + 1, dtype=bool)
    measured[train.step_index] = True
    residual[~measured] = np.nan
    n_full = residual.size // ppr
    table = residual[: n_full * ppr].reshape(n_full, ppr)
    seen = np.count_nonzero(np.isfinite(table), axis=0) >= MIN_REVS_FOR_JOINT
    errors = np.zeros(ppr)
    if not seen.any():
        return errors
    # bands never seen (missing teeth) keep their nominal position
    seen_table = table[:, seen]
    median = _column_median(seen_table)
    errors[seen] = median
    errors[seen] -= errors[seen].mean()
    # keep only errors that stand out of their own scatter (hard threshold at 3σ of the
    # median): a correction built from noise would add once-per-rev sidebands of its own
    spread = _column_median(np.abs(seen_table - median))
    count = np.count_nonzero(np.isfinite(seen_table), axis=0)
    sigma = 1.4826 * spread * np.sqrt(np.pi / 2.0 / count)
    errors[seen] = np.where(np.abs(errors[seen]) > _SIGNIFICANCE * sigma, errors[seen], 0.0)
    return errors


def _column_median(table: FloatArray) -> FloatArray:
    """Median of each column ignoring NaN (NaN for a column of NaN only), as ``np.nanmedian``.

    One sort of the whole table (NaN sorts last) and the mean of the two middle non-NaN
    values per column: numpy's nanmedian of many short columns goes through masked arrays and
    is ~10× slower, with the same result.
    """
    if table.shape[0] == 0:
        return np.full(table.shape[1], np.nan)
    ordered = np.sort(table, axis=0)
    count = np.count_nonzero(~np.isnan(table), axis=0)
    high = np.minimum(count // 2, table.shape[0] - 1)
    low = np.where(count % 2 == 1, high, np.maximum(high - 1, 0))
    cols = np.arange(table.shape[1])
    out = (ordered[low, cols] + ordered[high, cols]) / 2.0
    return np.asarray(np.where(count > 0, out, np.nan), dtype=np.float64)


def _one_rev_moving_average(x: FloatArray, period: int) -> FloatArray:
    """Centred moving average over one period (half weights at the ends for even periods).

    NaN where the window does not fit. Running sums (O(n)); the values are sample times of
    one record, so cancellation in the cumulative sum stays far below a pulse period.
    """
    half = period // 2
    out = np.full(x.size, np.nan)
    finite = np.flatnonzero(np.isfinite(x))
    if finite.size and (finite[0] > 0 or finite[-1] < x.size - 1):
        # NaN ends (an average of an average): average the finite core only
        lo, hi = int(finite[0]), int(finite[-1]) + 1
        if np.all(np.isfinite(x[lo:hi])):
            out[lo:hi] = _one_rev_moving_average(x[lo:hi], period)
            return out
    if x.size <= 2 * half or finite.size < x.size:
        return out
    csum = np.concatenate(([0.0], np.cumsum(x - x[0])))
    centre = np.arange(half, x.size - half)
    window = csum[centre + half + 1] - csum[centre - half]  # x[k-h] .. x[k+h]
    if period % 2 == 0:
        window -= 0.5 * ((x[centre - half] - x[0]) + (x[centre + half] - x[0]))
    out[half : x.size - half] = window / period + x[0]
    return out


# --------------------------------------------------------------------------- quality


def speed_quality(train: PulseTrain, band_error_steps: FloatArray, coverage: float) -> float:
    """Overall speed-quality score in [0, 1].

    Product of (i) the fraction of pulses without flags, (ii) a timing-jitter term
    ``1 − jitter / 0.2`` where jitter is the robust (MAD) spread of the interval ratios after
    the band correction, and (iii) the fraction of the record covered by pulses.
    """
    flagged = np.count_nonzero(
        train.flags & (FLAG_OUTLIER | FLAG_EXTRA_REMOVED | FLAG_MISSING_BEFORE)
    )
    good_fraction = 1.0 - flagged / train.flags.size
    angle = train.step_index + band_error_steps[train.step_index % train.pulses_per_rev]
    rate = np.diff(angle) / np.diff(train.times_s)
    rel = rate[1:] / rate[:-1] - 1.0
    jitter = 1.4826 * float(np.median(np.abs(rel - np.median(rel)))) if rel.size else 1.0
    jitter_term = max(0.0, 1.0 - jitter / _JITTER_AT_ZERO_QUALITY)
    return float(np.clip(good_fraction * jitter_term * coverage, 0.0, 1.0))


# --------------------------------------------------------------------------- profiles


def profile_from_edges(
    edge_times_s: ArrayLike,
    pulses_per_rev: int,
    *,
    shaft: str,
    missing_pulses: int = 0,
    joint_correction: bool = True,
    record_span_s: tuple[float, float] | None = None,
) -> SpeedProfile:
    """Speed profile from tacho edge times (cleaning, tape-joint correction, quality).

    Parameters
    ----------
    edge_times_s : array_like
        Edge times, s.
    pulses_per_rev : int
        Angular divisions per revolution (missing teeth included).
    shaft : str
        Shaft carrying the tape / wheel.
    missing_pulses : int
        Teeth missing at the index position of the wheel.
    joint_correction : bool
        Learn and apply per-band angular positions (tape joint, uneven divisions).
    record_span_s : (float, float), optional
        Start and end of the recording, s, for the coverage part of the quality.

    Returns
    -------
    SpeedProfile
        ``source="tacho"``; angle 0 at the first edge (at the index gap for a missing-tooth
        wheel, when one is seen).
    """
    train = clean_pulses(edge_times_s, pulses_per_rev, missing_pulses=missing_pulses)
    errors = band_errors(train) if joint_correction else np.zeros(pulses_per_rev)
    coverage = 1.0
    if record_span_s is not None and record_span_s[1] > record_span_s[0]:
        spanned = train.times_s[-1] - train.times_s[0]
        coverage = min(1.0, spanned / (record_span_s[1] - record_span_s[0]) * 1.02)
    quality = speed_quality(train, errors, coverage)
    steps = train.step_index.astype(np.float64)
    steps = steps + errors[train.step_index % pulses_per_rev]
    steps -= _index_offset(train, missing_pulses)
    times, angles, flags = smooth_knots(train.times_s, steps / pulses_per_rev, train.flags)
    return SpeedProfile(
        shaft=shaft,
        times_s=times,
        angle_rev=angles,
        source="tacho",
        quality=quality,
        pulse_flags=flags,
    )


def smooth_knots(
    times_s: FloatArray, angle_rev: FloatArray, flags: NDArray[np.int_]
) -> tuple[FloatArray, FloatArray, NDArray[np.int_]]:
    """Refine pulse knots with a C2 interpolating cubic spline (not-a-knot).

    ``SpeedProfile`` interpolates its knots with PCHIP, whose slope estimate is only
    second-order accurate; a cubic spline through the pulses is fourth-order accurate for a
    smooth angle (de Boor 1978, *A Practical Guide to Splines*), which matters across missing
    pulses and for high orders. :data:`KNOTS_PER_PULSE` spline samples per interval are handed
    on (flagged :data:`FLAG_INSERTED`); where the spline would not be monotone (a shaft at
    rest) the pulses are used as they are.
    """
    from scipy.interpolate import CubicSpline

    angle = np.maximum.accumulate(angle_rev)
    if times_s.size < 4 or KNOTS_PER_PULSE < 2:
        return times_s, angle, flags
    frac = np.arange(KNOTS_PER_PULSE) / KNOTS_PER_PULSE
    fine_t = (times_s[:-1, None] + np.diff(times_s)[:, None] * frac).ravel()
    fine_t = np.append(fine_t, times_s[-1])
    fine_a = CubicSpline(times_s, angle)(fine_t)
    if np.any(np.diff(fine_a) <= 0):
        return times_s, angle, flags
    fine_flags = np.full(fine_t.size, FLAG_INSERTED, dtype=np.int64)
    fine_flags[::KNOTS_PER_PULSE] = flags
    return fine_t, fine_a, fine_flags


def _index_offset(train: PulseTrain, missing_pulses: int) -> float:
    """Step index of the first index mark (end of the missing-tooth gap), else 0."""
    if not missing_pulses:
        return 0.0
    marks = np.flatnonzero(train.flags & FLAG_INDEX_GAP)
    if marks.size == 0:
        return 0.0
    first = int(train.step_index[marks[0]])
    return float(first - (first // train.pulses_per_rev) * train.pulses_per_rev)


def profile_from_speed_channel(channel: Channel, *, shaft: str) -> SpeedProfile:
    """Speed profile by integrating an rpm channel (trapezoidal rule) to angle.

    Parameters
    ----------
    channel : Channel
        ``quantity="speed"``, unit rpm. Gaps are bridged by linear interpolation of rpm.
    shaft : str
        Shaft the speed belongs to.
    """
    t = channel.times_s
    rpm = np.asarray(channel.samples, dtype=np.float64)
    ok = np.isfinite(rpm)
    if ok.sum() < 2:
        raise SignalError(f"speed channel {channel.name!r}: fewer than 2 valid samples")
    rpm = np.abs(np.interp(t, t[ok], rpm[ok]))
    rev_per_s = rpm / 60.0
    angle = np.concatenate(([0.0], np.cumsum(0.5 * (rev_per_s[1:] + rev_per_s[:-1]) * np.diff(t))))
    quality = float(ok.mean())
    return SpeedProfile(shaft=shaft, times_s=t, angle_rev=angle, source="tacho", quality=quality)


def tacho_profile(rec: Recording, cfg: GearboxConfig) -> SpeedProfile | None:
    """Profile from the configured tacho (edge metadata, pulse channel or rpm channel).

    Returns ``None`` when the recording holds no tacho information.
    """
    tacho = cfg.tacho
    if tacho is None:
        return None
    span = (0.0, rec.duration_s)
    edges = rec.metadata.get("tacho_edges_s")
    if edges is not None and len(edges) >= 3:
        return profile_from_edges(
            np.asarray(edges, dtype=np.float64),
            tacho.pulses_per_rev,
            shaft=tacho.shaft,
            missing_pulses=tacho.missing_pulses,
            record_span_s=span,
        )
    if tacho.channel not in rec:
        return None
    ch = rec[tacho.channel]
    if ch.quantity == "speed":
        return profile_from_speed_channel(ch, shaft=tacho.shaft)
    found = detect_edges(ch.samples, ch.fs_hz, edge=tacho.edge, t0_s=ch.t0_s)
    if found.size < 3:
        raise SignalError(
            f"tacho channel {tacho.channel!r}: {found.size} pulses found, at least 3 needed"
        )
    return profile_from_edges(
        found,
        tacho.pulses_per_rev,
        shaft=tacho.shaft,
        missing_pulses=tacho.missing_pulses,
        record_span_s=(ch.t0_s, ch.t0_s + ch.duration_s),
    )


def speed_profile(rec: Recording, cfg: GearboxConfig, *, shaft: str | None = None) -> SpeedProfile:
    """Shaft angle and speed of a recording: tacho when present and healthy, else vibration.

    The tacho (``[tacho]`` of the config) is used when it yields a quality of at least
    :data:`MIN_TACHO_QUALITY`; otherwise the speed is estimated from the first configured
    accelerometer by tracking the mesh order (:func:`epicycle.pipeline.speed.tacholess.
    tacholess_profile`). ``SpeedProfile.source`` says which was used.

    Parameters
    ----------
    rec : Recording
        The recording.
    cfg : GearboxConfig
        Gearbox configuration (a ``[gearbox]`` section is needed to change shaft or to
        estimate speed from vibration).
    shaft : str, optional
        Shaft to express the profile on (default: the tacho's shaft; without tacho, the
        ``[operating]`` shaft or the input member).

    Raises
    ------
    SignalError
        If neither the tacho nor the vibration gives a speed.
    """
    profile = _tacho_or_none(rec, cfg)
    if profile is None or profile.quality < MIN_TACHO_QUALITY:
        profile = _vibration_fallback(rec, cfg, profile)
    if shaft is None or shaft == profile.shaft:
        return profile
    if cfg.gearbox is None:
        raise SignalError(f"speed_profile: shaft {shaft!r} needs a [gearbox] section")
    return shaft_profile(profile, GearTrain.from_config(cfg), shaft)


def _vibration_fallback(
    rec: Recording, cfg: GearboxConfig, tacho: SpeedProfile | None
) -> SpeedProfile:
    """The vibration estimate, unless a (poor) tacho profile scores better."""
    from epicycle.pipeline.speed.tacholess import tacholess_from_config

    try:
        estimate = tacholess_from_config(rec, cfg)
    except SignalError:
        if tacho is None:
            raise
        log.warning("tacho quality %.2f is low and no vibration estimate exists", tacho.quality)
        return tacho
    if tacho is not None and tacho.quality >= estimate.quality:
        return tacho
    log.info("speed from vibration (quality %.2f)", estimate.quality)
    return estimate


def _tacho_or_none(rec: Recording, cfg: GearboxConfig) -> SpeedProfile | None:
    try:
        return tacho_profile(rec, cfg)
    except SignalError as err:
        log.warning("tacho unusable (%s); trying the vibration", err)
        return None
