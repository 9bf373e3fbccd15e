"""Computed order tracking: resample a channel uniformly in the angle of a shaft.

Method (Fyfe & Munck 1997, "Analysis of computed order tracking", MSSP 11(2); Blough 2003,
"A survey of DSP methods for rotating machinery analysis", IMAC XXI):

1. **Plan** — from the lowest and highest shaft speed over the record (f_lo, f_hi, rev/s) and
   the highest order to keep (``max_order``): the time-domain band to keep is
   ``max_order·f_hi`` (transition to 1.2× that). Angle sampling at ``samples_per_rev``·D per
   revolution is alias-free *into the kept orders* when ``band_stop/f_lo + max_order ≤
   samples_per_rev·D``; D (≥ 1, at most 8) is the internal angular oversampling.
2. **Zero-phase band limiting** — a linear-phase Kaiser-window FIR low-pass (−100 dB stop
   band, odd-reflected ends, overlap-add blocks: short FFTs that stay in cache) at the full
   rate, or, when the band is more than :data:`FIR_MAX_DECIMATION`× below what the spline
   needs, an FFT-domain low-pass with a raised-cosine transition (after removing the straight
   line through the end samples, so the periodic extension has no jump) which also lowers the
   sample rate so that the band edge sits at ≤ 1/16 of the new rate. When no decimation is
   possible the block FIR still runs at the full rate (``anti_alias``): content above the
   band would otherwise fold into the kept orders wherever the angle grid samples below the
   time rate (a 1718.9 Hz line read at order 42.056 of a sun at 1200 rpm, issue #17).
3. **Interpolation** — a cubic B-spline of the band-limited samples (Unser 1999, "Splines:
   a perfect fit for signal and image processing", IEEE SPM 16(6); compiled with numba when
   installed, else ``scipy.ndimage``), evaluated at the times the shaft passes the uniform
   angle grid (``SpeedProfile.time_at``). At 1/16 of the sample rate its error is about
   −95 dB; at full band it is the same interpolant as a cubic spline through the samples.
4. **Angle-domain decimation** (only when D > 1) — the same FIR (FFT-domain filter on short
   records) at ``max_order`` and reduction to ``samples_per_rev``.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import fft as sp_fft
from scipy import ndimage
from scipy.fft import next_fast_len

from epicycle.core import AngleSignal, Channel, FloatArray, Recording, SpeedProfile
from epicycle.errors import SignalError
from epicycle.jit import compiled
from epicycle.kinematics import GearTrain, shaft_profile

log = logging.getLogger(__name__)

#: Transition band of the anti-alias low-pass: stop edge = this × pass edge.
TRANSITION = 1.2
#: Largest internal angular oversampling factor.
MAX_OVERSAMPLE = 8
#: After decimation the stop edge sits at most at this fraction of the sample rate.
SPLINE_BAND_FRACTION = 1.0 / 16.0
#: Degree of the interpolating B-spline.
SPLINE_ORDER = 3
#: Stop-band attenuation of the block-FIR low-pass, dB.
FIR_ATTENUATION_DB = 100.0
#: The block FIR replaces the FFT filter unless that one would decimate by more than this
#: (measured: the FIR plus a full-rate spline is faster up to about 4×; beyond, the FIR grows).
FIR_MAX_DECIMATION = 4
#: Percentile of the shaft speed taken as "lowest speed" (ignores a brief stop).
LOW_SPEED_PERCENTILE = 1.0


@dataclass(frozen=True)
class ResamplePlan:
    """Filter and sampling choices of one order-tracking run.

    Attributes
    ----------
    max_order : float
        Highest order kept free of aliasing, orders of the tracked shaft.
    band_hz : float
        Pass edge of the time-domain low-pass, Hz (``inf`` when none is applied).
    oversample : int
        Internal angular oversampling factor D.
    speed_lo_hz, speed_hi_hz : float
        Lowest (1st percentile) and highest shaft speed, rev/s.
    """

    max_order: float
    band_hz: float
    oversample: int
    speed_lo_hz: float
    speed_hi_hz: float


def order_track(
    rec: Recording,
    speed: SpeedProfile,
    *,
    channel: str,
    shaft: str | None = None,
    samples_per_rev: int = 1024,
    max_order: float | None = None,
    train: GearTrain | None = None,
    anti_alias: bool = True,
) -> AngleSignal:
    """Resample ``channel`` uniformly in the angle of ``shaft`` (computed order tracking).

    Parameters
    ----------
    rec : Recording
        The recording.
    speed : SpeedProfile
        Angle of a shaft vs time (from :func:`epicycle.pipeline.speed.tacho.speed_profile`).
    channel : str
        Channel to resample.
    shaft : str, optional
        Reference shaft (default ``speed.shaft``); another shaft needs ``train``.
    samples_per_rev : int
        Output samples per revolution of ``shaft``.
    max_order : float, optional
        Highest order to keep alias-free (default: the largest that needs no internal
        oversampling, ``samples_per_rev / (1 + 1.2·f_hi/f_lo)``, at most 0.45·samples_per_rev).
    train : GearTrain, optional
        Kinematics, to move the profile to ``shaft``.
    anti_alias : bool
        Low-pass at ``max_order`` also when the sample rate cannot be lowered (default).
        ``False`` filters only where it decimates, so content above the band folds into the
        kept orders where the angle grid samples below the time rate (the planetary chain's
        former behaviour, :data:`epicycle.pipeline.indicator_table.PLANETARY_ANTI_ALIAS`).

    Returns
    -------
    AngleSignal
        Whole revolutions of ``shaft``, ``times_s`` the time of each sample.

    Raises
    ------
    SignalError
        If the channel has data gaps in the span, or less than one revolution is covered.
    """
    profile = _profile_on(speed, shaft, train)
    return resample_channel(rec[channel], profile, samples_per_rev, max_order, anti_alias)


def _profile_on(speed: SpeedProfile, shaft: str | None, train: GearTrain | None) -> SpeedProfile:
    if shaft is None or shaft == speed.shaft:
        return speed
    if train is None:
        raise SignalError(
            f"order_track: speed is for shaft {speed.shaft!r}; tracking {shaft!r} needs `train`"
        )
    return shaft_profile(speed, train, shaft)


def resample_channel(
    ch: Channel,
    profile: SpeedProfile,
    samples_per_rev: int,
    max_order: float | None = None,
    anti_alias: bool = True,
) -> AngleSignal:
    """Angle-domain resampling of one channel (see the module docstring for the method).

    Parameters
    ----------
    ch : Channel
        Time-domain channel.
    profile : SpeedProfile
        Speed profile of the shaft whose angle is the new axis.
    samples_per_rev : int
        Output samples per revolution.
    max_order : float, optional
        Highest order to keep.
    anti_alias : bool
        Low-pass below the lowest speed's Nyquist order before resampling.
    """
    if samples_per_rev < 2:
        raise SignalError(f"samples_per_rev must be >= 2, got {samples_per_rev}")
    t_lo, t_hi = _common_span(ch, profile)
    start_rev = math.ceil(float(profile.angle_at(t_lo)) - 1e-9)
    n_revs = math.floor(float(profile.angle_at(t_hi)) + 1e-9) - start_rev
    if n_revs < 1:
        raise SignalError(f"channel {ch.name!r}: less than one whole revolution is covered")
    plan = plan_resampling(profile, (t_lo, t_hi), ch.fs_hz, samples_per_rev, max_order)
    spr_int = samples_per_rev * plan.oversample
    angles = start_rev + np.arange(n_revs * spr_int) / spr_int
    times = np.clip(profile.time_at(angles), t_lo, t_hi)
    first, last = _sample_range(ch, t_lo, t_hi)
    x = ch.samples[first:last]
    values = bandlimited_interpolate(
        x, ch.fs_hz, ch.t0_s + first / ch.fs_hz, times, plan.band_hz, anti_alias=anti_alias
    )
    if plan.oversample > 1:
        stop = min(TRANSITION * plan.max_order, samples_per_rev / 2) / samples_per_rev
        values = angle_decimate(values, plan.oversample, plan.max_order / samples_per_rev, stop)
        times = times[:: plan.oversample]
    return AngleSignal(
        samples=values,
        shaft=profile.shaft,
        samples_per_rev=samples_per_rev,
        times_s=times,
        start_rev=float(start_rev),
        channel=ch.name,
        unit=ch.unit,
    )


def _common_span(ch: Channel, profile: SpeedProfile) -> tuple[float, float]:
    t_lo = max(ch.t0_s, profile.t_start_s)
    t_hi = min(ch.t0_s + (ch.n_samples - 1) / ch.fs_hz, profile.t_end_s)
    if t_hi <= t_lo:
        raise SignalError(f"channel {ch.name!r} and the speed profile do not overlap in time")
    return t_lo, t_hi


def _sample_range(ch: Channel, t_lo: float, t_hi: float) -> tuple[int, int]:
    first = max(0, math.floor((t_lo - ch.t0_s) * ch.fs_hz))
    last = min(ch.n_samples, math.ceil((t_hi - ch.t0_s) * ch.fs_hz) + 1)
    for a, b in ch.gaps:
        if a < last and b > first:
            raise SignalError(
                f"channel {ch.name!r}: data gap at samples [{a}, {b}) inside the tracked span; "
                "order-track each gap-free segment separately (Recording.slice_time)"
            )
    return first, last


def plan_resampling(
    profile: SpeedProfile,
    span_s: tuple[float, float],
    fs_hz: float,
    samples_per_rev: int,
    max_order: float | None,
) -> ResamplePlan:
    """Choose the anti-alias band and the internal oversampling (module docstring, step 1).

    Parameters
    ----------
    profile : SpeedProfile
        The speed profile of the tracked shaft.
    span_s : tuple of float
        (start, end) of the resampled stretch, s.
    fs_hz : float
        Sample rate of the channel, Hz.
    samples_per_rev : int
        Angle-domain samples per revolution of the output.
    max_order : float, optional
        Highest order to keep (default: Nyquist of the output).
    """
    grid = np.linspace(span_s[0], span_s[1], 2048)
    rate = np.abs(profile.rpm_at(grid)) / 60.0
    f_hi = float(rate.max())
    f_lo = max(float(np.percentile(rate, LOW_SPEED_PERCENTILE)), 1e-3 * f_hi)
    if not f_hi > 0:
        raise SignalError("the shaft does not turn in the tracked span")
    spr = float(samples_per_rev)
    if max_order is None:
        max_order = min(0.45 * spr, spr / (1.0 + TRANSITION * f_hi / f_lo))
    if not 0 < max_order < spr / 2:
        raise SignalError(f"max_order must lie in (0, samples_per_rev/2), got {max_order}")
    band_hz = max_order * f_hi
    stop_hz = min(TRANSITION * band_hz, fs_hz / 2)
    oversample = max(1, math.ceil((stop_hz / f_lo + max_order) / spr - 1e-9))
    if oversample > MAX_OVERSAMPLE:
        oversample = MAX_OVERSAMPLE
        stop_hz = (MAX_OVERSAMPLE * spr - max_order) * f_lo
        band_hz = stop_hz / TRANSITION
        log.warning(
            "speed range %.1f:1 too wide for alias-free order %.1f at all speeds; above "
            "%.1f Hz (order %.1f at top speed) is filtered out",
            f_hi / f_lo,
            max_order,
            band_hz,
            band_hz / f_hi,
        )
    if TRANSITION * band_hz >= fs_hz / 2:
        band_hz = math.inf
    return ResamplePlan(float(max_order), band_hz, oversample, f_lo, f_hi)


def bandlimited_interpolate(
    x: FloatArray,
    fs_hz: float,
    t0_s: float,
    t_query_s: FloatArray,
    band_hz: float,
    *,
    anti_alias: bool = True,
) -> FloatArray:
    """Values of the band-limited signal at arbitrary times (zero-phase low-pass + spline).

    Parameters
    ----------
    x : ndarray
        Uniform samples.
    fs_hz : float
        Sample rate, Hz.
    t0_s : float
        Time of ``x[0]``, s.
    t_query_s : ndarray
        Query times, s, inside the span of ``x``.
    band_hz : float
        Pass edge of the low-pass, Hz (``inf``: none; transition to 1.2× the edge).
    anti_alias : bool
        Filter also when the rate cannot be lowered (else only when it decimates).
    """
    y = np.asarray(x)
    rate = fs_hz
    if math.isfinite(band_hz):
        n_pad = next_fast_len(y.size, real=True)
        stop_hz = TRANSITION * band_hz
        n_out = next_fast_len(math.ceil(stop_hz / SPLINE_BAND_FRACTION * n_pad / fs_hz), real=True)
        if n_out >= n_pad and not anti_alias:
            pass  # the caller accepts folding above the band (order_track's anti_alias)
        elif n_out * FIR_MAX_DECIMATION >= n_pad and y.size > 4 * _fir_taps(
            band_hz, stop_hz, fs_hz
        ):
            # little to decimate: a FIR by blocks beats one FFT of the whole record
            y = fir_lowpass(y, band_hz / fs_hz, stop_hz / fs_hz, single=True)
        else:
            n_out = min(n_out, n_pad)
            y = fft_lowpass(
                y, n_pad, n_out, band_hz * n_pad / fs_hz, stop_hz * n_pad / fs_hz, single=True
            )
            rate = fs_hz * n_out / n_pad
    return spline_interpolate(y, (t_query_s - t0_s) * rate)


def angle_decimate(
    x: FloatArray, factor: int, pass_cycles: float, stop_cycles: float
) -> FloatArray:
    """Zero-phase low-pass and keep every ``factor``-th sample (same length as ``x[::factor]``).

    ``pass_cycles`` and ``stop_cycles`` are transition edges in cycles per *output* sample.
    A block FIR (:func:`fir_lowpass`) on long records, the FFT-domain filter on short ones.

    Parameters
    ----------
    x : ndarray
        Angle-domain samples.
    factor : int
        Decimation factor.
    pass_cycles : float
        Pass-band edge, cycles per output sample.
    stop_cycles : float
        Stop-band edge, cycles per output sample.
    """
    n_keep = math.ceil(x.size / factor)
    if x.size > 4 * _fir_taps(pass_cycles / factor, stop_cycles / factor, 1.0):
        return fir_lowpass(x, pass_cycles / factor, stop_cycles / factor, step=factor, single=True)
    n_out = next_fast_len(n_keep, real=True)
    n_pad = n_out * factor
    y = fft_lowpass(x, n_pad, n_out, pass_cycles * n_out, stop_cycles * n_out)
    return y[:n_keep]


def _fir_taps(pass_hz: float, stop_hz: float, fs_hz: float) -> int:
    """Odd length of the Kaiser-window low-pass of :func:`fir_lowpass` for these edges."""
    from scipy.signal import kaiserord

    count, _ = kaiserord(FIR_ATTENUATION_DB, 2.0 * (stop_hz - pass_hz) / fs_hz)
    return int(count) | 1


@functools.lru_cache(maxsize=16)
def _kaiser_lowpass(pass_cycles: float, stop_cycles: float) -> FloatArray:
    """Linear-phase low-pass taps: Kaiser window, cut-off mid-transition (Kaiser 1974)."""
    from scipy.signal import firwin, kaiserord

    count, beta = kaiserord(FIR_ATTENUATION_DB, 2.0 * (stop_cycles - pass_cycles))
    taps = firwin(
        int(count) | 1, 0.5 * (pass_cycles + stop_cycles), window=("kaiser", beta), fs=1.0
    )
    return np.asarray(taps, dtype=np.float64)


def fir_lowpass(
    x: FloatArray, pass_cycles: float, stop_cycles: float, *, step: int = 1, single: bool = False
) -> FloatArray:
    """Zero-phase FIR low-pass by overlap-add blocks, every ``step``-th output kept.

    Kaiser-window design (Kaiser 1974, "Nonrecursive digital filter design using the I0-sinh
    window function", Proc. IEEE ISCAS) for :data:`FIR_ATTENUATION_DB` of stop-band
    attenuation (pass-band ripple of the same order, ≈ 1e-5); the odd, symmetric filter has
    an integer delay, removed exactly. The ends are extended by odd reflection about the end
    samples (value and slope continue, as in ``filtfilt``'s padding), so no edge step rings.
    Block convolution (``scipy.signal.oaconvolve``) keeps the FFTs short and in cache, which
    beats one FFT of a long record.

    Parameters
    ----------
    x : ndarray
        Uniform samples (longer than the filter).
    pass_cycles, stop_cycles : float
        Transition edges, cycles per input sample.
    step : int
        Output decimation (the caller's band must fit below the new Nyquist).
    single : bool
        Filter in single precision (rounding noise ≈ −140 dB re the signal RMS).
    """
    from scipy.signal import oaconvolve

    dtype = np.float32 if single else np.float64
    taps = _kaiser_lowpass(round(pass_cycles, 12), round(stop_cycles, 12)).astype(dtype)
    half = taps.size // 2
    if x.size <= half + 1:
        raise SignalError(f"fir_lowpass: {x.size} samples are fewer than the filter's half length")
    padded = np.empty(x.size + 2 * half, dtype=dtype)
    padded[half : half + x.size] = x
    padded[:half] = 2.0 * x[0] - x[half:0:-1]
    padded[half + x.size :] = 2.0 * x[-1] - x[-2 : -half - 2 : -1]
    y = oaconvolve(padded, taps, mode="valid")
    return np.asarray(y[::step], dtype=np.float64)


def spline_interpolate(y: FloatArray, positions: FloatArray) -> FloatArray:
    """Cubic B-spline interpolation of uniform samples at fractional ``positions``.

    Mirror boundaries (Unser 1999). Uses the compiled kernels (:func:`_cubic_prefilter_py`,
    :func:`_cubic_eval_py`) when numba is installed, else ``scipy.ndimage`` (same result to
    rounding; a test checks it).
    """
    y = np.ascontiguousarray(y, dtype=np.float64)
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    kernels = _kernels()
    if kernels is not None and y.size > _PREFILTER_TAIL + 2:
        prefilter, evaluate = kernels
        coeffs = np.empty_like(y)
        prefilter(y, coeffs)
        out = np.empty(pos.size)
        evaluate(coeffs, pos, out)
        return out
    coeffs = ndimage.spline_filter1d(y, order=SPLINE_ORDER, mode="mirror")
    res = ndimage.map_coordinates(
        coeffs, pos[np.newaxis, :], order=SPLINE_ORDER, prefilter=False, mode="mirror"
    )
    return np.asarray(res, dtype=np.float64)


#: Pole of the cubic B-spline prefilter, √3 − 2 (Unser, Aldroubi & Eden 1993, IEEE TSP 41(2)).
_CUBIC_POLE = math.sqrt(3.0) - 2.0
#: Samples summed for the causal initial value (|z|^n < 1e-16).
_PREFILTER_TAIL = 30


def _cubic_prefilter_py(x: FloatArray, c: FloatArray) -> None:
    """B-spline coefficients of ``x``: causal + anticausal pass of the pole, mirror ends."""
    n = x.size
    z = _CUBIC_POLE
    acc = 0.0
    zk = 1.0
    for k in range(_PREFILTER_TAIL):
        acc += zk * x[k]
        zk *= z
    c[0] = 6.0 * acc
    for k in range(1, n):
        c[k] = 6.0 * x[k] + z * c[k - 1]
    c[n - 1] = (z / (z * z - 1.0)) * (z * c[n - 2] + c[n - 1])
    for k in range(n - 2, -1, -1):
        c[k] = z * (c[k + 1] - c[k])


def _cubic_eval_py(c: FloatArray, pos: FloatArray, out: FloatArray) -> None:
    """Evaluate the cubic B-spline with coefficients ``c`` at ``pos`` (mirror ends)."""
    last = c.size - 1
    for j in range(pos.size):
        x = pos[j]
        i = int(np.floor(x))
        f = x - i
        f2 = f * f
        f3 = f2 * f
        w0 = (1.0 - f) ** 3 / 6.0
        w1 = (3.0 * f3 - 6.0 * f2 + 4.0) / 6.0
        w2 = (-3.0 * f3 + 3.0 * f2 + 3.0 * f + 1.0) / 6.0
        w3 = f3 / 6.0
        if 1 <= i <= last - 2:
            out[j] = w0 * c[i - 1] + w1 * c[i] + w2 * c[i + 1] + w3 * c[i + 2]
        else:
            out[j] = (
                w0 * c[_mirror(i - 1, last)]
                + w1 * c[_mirror(i, last)]
                + w2 * c[_mirror(i + 1, last)]
                + w3 * c[_mirror(i + 2, last)]
            )


def _mirror(k: int, last: int) -> int:
    if k < 0:
        return -k
    if k > last:
        return 2 * last - k
    return k


def _kernels() -> tuple[Callable[..., None], Callable[..., None]] | None:
    """Compiled (prefilter, evaluate) kernels, or ``None`` without numba (compiled once)."""
    prefilter = compiled(_cubic_prefilter_py, helpers=(_mirror,))
    evaluate = compiled(_cubic_eval_py, helpers=(_mirror,))
    if prefilter is None or evaluate is None:
        return None
    return prefilter, evaluate


def fft_lowpass(
    x: FloatArray,
    n_pad: int,
    n_out: int,
    pass_bin: float,
    stop_bin: float,
    *,
    single: bool = False,
) -> FloatArray:
    """Zero-phase FFT-domain low-pass with a raised-cosine transition, resampled.

    The straight line through the first and last samples is removed (so the record starts
    and ends at zero), the record is zero-padded to ``n_pad`` samples (a fast FFT length),
    filtered and resampled to ``n_out`` samples over the padded span (spacing
    ``n_pad / n_out`` input samples), and the line is restored. Only outputs within the
    original span are returned.

    Parameters
    ----------
    x : ndarray
        Uniform samples.
    n_pad : int
        FFT length (≥ ``x.size``).
    n_out : int
        Output samples over the padded span (≤ ``n_pad``); the band must fit below its
        Nyquist bin.
    pass_bin, stop_bin : float
        Transition edges in DFT bins of the padded record.
    single : bool
        Compute the FFTs in single precision.
    """
    n = x.size
    line_step = (x[-1] - x[0]) / max(n - 1, 1)
    # float32: twice as fast, rounding noise ≈ −140 dB re the signal RMS
    residual: NDArray[np.floating] = np.arange(n, dtype=np.float32 if single else np.float64)
    residual *= -line_step
    residual += x
    residual -= x[0]
    spectrum = sp_fft.rfft(residual, n_pad, overwrite_x=True)
    keep = min(spectrum.size, n_out // 2 + 1)
    k = np.arange(keep, dtype=np.float64)
    gain = np.clip((stop_bin - k) / max(stop_bin - pass_bin, 1e-12), 0.0, 1.0)
    gain = 0.5 - 0.5 * np.cos(np.pi * gain)
    y = sp_fft.irfft(spectrum[:keep] * gain.astype(spectrum.real.dtype), n_out) * (n_out / n_pad)
    inside = min(n_out, math.floor((n - 1 + 1e-9) * n_out / n_pad) + 1)
    out = np.arange(inside, dtype=np.float64)
    out *= line_step * (n_pad / n_out)
    out += x[0]
    out += y[:inside]
    return out
