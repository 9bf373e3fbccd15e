"""Order spectra, order maps, STFT maps and order tracks (order functions).

All amplitudes are **peak** amplitudes in the signal's unit: a component
``A·cos(2π·o·θ + φ)`` (θ in revolutions of the reference shaft) reads ``A`` at order ``o``
with phase ``φ`` (rad, referred to θ = 0 of the shaft), whatever the window — the window's
coherent gain is divided out (Harris 1978, "On the use of windows for harmonic analysis with
the discrete Fourier transform", Proc. IEEE 66(1)).

* :func:`order_dft` — DFT at arbitrary, non-integer orders (docs/spec.md §5:
  a = (1/N)·Σ x(nΔθ)·cos(2π·o·nΔθ), b likewise with sin), through the chirp-z transform for
  evenly spaced orders (Rabiner, Schafer & Rader 1969).
* :func:`order_spectrum` — FFT of whole revolutions (order resolution 1/revolutions).
* :func:`order_map` — order spectra of successive frames of whole revolutions against rpm,
  optionally binned in rpm (Brandt 2011, *Noise and Vibration Analysis*, §12).
* :func:`stft_map` — time–frequency map (docs/spec.md §5: Hamming 1000 samples, 50 % overlap).
* :func:`order_function` — amplitude and phase of one order against rpm with
  order-proportional (frames of fixed revolutions) or constant (frames of fixed duration)
  bandwidth (Blough 2003).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal as sps

from epicycle.core import AngleSignal, FloatArray
from epicycle.errors import SignalError

ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class OrderSpectrum:
    """Peak amplitude and phase against order.

    Attributes
    ----------
    orders : ndarray
        Orders of ``shaft`` (events per revolution).
    amplitude : ndarray
        Peak amplitude, signal unit.
    phase_rad : ndarray
        Phase of the cosine at θ = 0 of the shaft, rad.
    shaft : str
        Reference shaft.
    window : str, optional
        Window over the whole record when ``orders`` are the record's DFT bins (spacing
        1/revolutions, from :func:`order_spectrum`): :meth:`peaks` then interpolates with that
        window's kernel. ``None`` for other order grids.
    """

    orders: FloatArray
    amplitude: FloatArray
    phase_rad: FloatArray
    shaft: str
    window: str | None = None

    def peaks(self, count: int = 20, min_order: float = 0.0) -> list[tuple[float, float]]:
        """The ``count`` strongest local maxima ``(order, amplitude)``, strongest first.

        On DFT bins of a Hann or boxcar window, each peak's order and amplitude come from
        the window's interpolated DFT (:func:`interpolated_peak`: exact for a lone tone at any
        non-integer order, where the bin amplitude scallops by up to 15 % and a parabola
        through the dB values reads 4 % high); otherwise the order is refined by parabolic
        interpolation of the dB amplitude over the three bins around it (Smith & Serra 1987,
        PARSHL).
        """
        a = self.amplitude
        if a.size < 3:
            return []
        inner = np.flatnonzero((a[1:-1] >= a[:-2]) & (a[1:-1] > a[2:])) + 1
        inner = inner[self.orders[inner] >= min_order]
        best = inner[np.argsort(a[inner])[::-1][:count]]
        kernel = self.window if self.window in _INTERPOLATED_WINDOWS else None
        if kernel is not None:
            out = [interpolated_peak(self.orders, a, int(k), kernel) for k in best]
        else:
            out = [_parabolic_peak(self.orders, a, int(k)) for k in best]
        return sorted(out, key=lambda peak: -peak[1])


#: Windows whose interpolated DFT :func:`interpolated_peak` knows.
_INTERPOLATED_WINDOWS = ("hann", "boxcar")


def interpolated_peak(
    orders: FloatArray, amplitude: FloatArray, k: int, window: str
) -> tuple[float, float]:
    """Order and peak amplitude of a tone from the DFT bin ``k`` and its larger neighbour.

    Interpolated DFT (Grandke 1983, "Interpolation algorithms for discrete Fourier transforms
    of weighted signals", IEEE Trans. Instrum. Meas. 32(2)): with α = |X_{k±1}|/|X_k| the
    ratio of the larger neighbour, the tone lies δ bins from k towards it, δ = α/(1 + α)
    for the boxcar and δ = (2α − 1)/(1 + α) for the Hann window, and its amplitude is
    |X_k|/|W(δ)| with the window's normalised kernel W(δ) = sinc(δ) (boxcar) or
    sinc(δ)/(1 − δ²) (Hann). Exact for one tone on the bin grid of whole revolutions
    (an integer order gives δ = 0); the other lines' leakage sets the error otherwise.

    Parameters
    ----------
    orders, amplitude : ndarray
        DFT bins (evenly spaced orders) and their peak amplitudes (coherent gain divided out).
    k : int
        Index of a local maximum, 0 < k < size − 1.
    window : str
        ``"hann"`` or ``"boxcar"``.

    Returns
    -------
    tuple of float
        (order, peak amplitude in the signal's unit).
    """
    side = 1 if amplitude[k + 1] >= amplitude[k - 1] else -1
    alpha = float(amplitude[k + side] / amplitude[k]) if amplitude[k] > 0 else 0.0
    if window == "hann":
        delta = float(np.clip((2.0 * alpha - 1.0) / (1.0 + alpha), 0.0, 0.5))
        gain = float(np.sinc(delta) / (1.0 - delta * delta))
    else:
        delta = float(np.clip(alpha / (1.0 + alpha), 0.0, 0.5))
        gain = float(np.sinc(delta))
    step = float(orders[k + 1] - orders[k])
    return float(orders[k] + side * delta * step), float(amplitude[k] / gain)


def _parabolic_peak(x: FloatArray, a: FloatArray, k: int) -> tuple[float, float]:
    db = 20.0 * np.log10(np.maximum(a[k - 1 : k + 2], 1e-300))
    denom = db[0] - 2.0 * db[1] + db[2]
    shift = 0.5 * (db[0] - db[2]) / denom if denom < 0 else 0.0
    shift = float(np.clip(shift, -0.5, 0.5))
    step = x[k + 1] - x[k]
    peak_db = db[1] - 0.25 * (db[0] - db[2]) * shift
    return float(x[k] + shift * step), float(10.0 ** (peak_db / 20.0))


def window_values(name: str, n: int) -> FloatArray:
    """Periodic window of length ``n`` (``"hann"``, ``"hamming"``, ``"flattop"``, ...)."""
    try:
        return np.asarray(sps.get_window(name, n, fftbins=True), dtype=np.float64)
    except ValueError as err:
        raise SignalError(f"unknown window {name!r}: {err}") from err


def order_dft(sig: AngleSignal, orders: ArrayLike, *, window: str = "hann") -> OrderSpectrum:
    """DFT of an angle-domain signal at arbitrary (non-integer) orders.

    X(o) = Σ w_n·x_n·exp(−i·2π·o·θ_n) / Σ w_n, amplitude 2|X|, phase arg X (θ_n absolute shaft
    angle, revolutions). Evenly spaced orders use the chirp-z transform (O(N log N)); others
    a direct sum in blocks.

    Parameters
    ----------
    sig : AngleSignal
        Angle-domain signal.
    orders : array_like
        Orders to evaluate (≥ 0).
    window : str
        Window name (scipy.signal.get_window), applied over the whole signal.
    """
    o = np.atleast_1d(np.asarray(orders, dtype=np.float64))
    x = sig.samples
    w = window_values(window, x.size)
    xw = x * w
    if o.size > 2 and np.allclose(np.diff(o), o[1] - o[0], rtol=1e-9, atol=1e-12):
        coeffs = _czt_orders(xw, sig.samples_per_rev, o)
    else:
        coeffs = _direct_orders(xw, sig.samples_per_rev, o)
    coeffs = coeffs * np.exp(-2j * np.pi * o * sig.start_rev) / w.sum()
    return _spectrum_from(o, coeffs, sig.shaft)


def _czt_orders(xw: FloatArray, spr: int, o: FloatArray) -> ComplexArray:
    step = (o[1] - o[0]) / spr
    czt = sps.CZT(xw.size, o.size, w=np.exp(-2j * np.pi * step), a=np.exp(2j * np.pi * o[0] / spr))
    return np.asarray(czt(xw), dtype=np.complex128)


def _direct_orders(xw: FloatArray, spr: int, o: FloatArray) -> ComplexArray:
    n = np.arange(xw.size) / spr
    out = np.empty(o.size, dtype=np.complex128)
    block = max(1, 2_000_000 // max(xw.size, 1))
    for i in range(0, o.size, block):
        out[i : i + block] = np.exp(-2j * np.pi * np.outer(o[i : i + block], n)) @ xw
    return out


def _spectrum_from(
    orders: FloatArray, coeffs: ComplexArray, shaft: str, window: str | None = None
) -> OrderSpectrum:
    amp = 2.0 * np.abs(coeffs)
    amp[orders == 0] /= 2.0
    return OrderSpectrum(orders, amp, np.angle(coeffs), shaft, window)


def order_spectrum(
    sig: AngleSignal, *, window: str = "hann", max_order: float | None = None
) -> OrderSpectrum:
    """Order spectrum of all whole revolutions of ``sig`` (FFT, resolution 1/revolutions).

    Parameters
    ----------
    sig : AngleSignal
        Angle-domain signal (at least one whole revolution).
    window : str
        Window over the whole record; ``"boxcar"`` is exact for integer orders
        (whole revolutions are periodic), ``"hann"`` (default) tolerates non-integer ones.
    max_order : float, optional
        Keep orders up to this value.
    """
    n = sig.n_revs * sig.samples_per_rev
    if n == 0:
        raise SignalError(f"order_spectrum: {sig.channel!r} holds no whole revolution")
    w = window_values(window, n)
    coeffs = np.fft.rfft(sig.samples[:n] * w) / w.sum()
    orders = np.arange(coeffs.size) / sig.n_revs
    if max_order is not None:
        keep = orders <= max_order
        orders, coeffs = orders[keep], coeffs[keep]
    coeffs = coeffs * np.exp(-2j * np.pi * orders * sig.start_rev)
    return _spectrum_from(orders, coeffs, sig.shaft, window)


@dataclass(frozen=True)
class OrderMap:
    """Order spectra of successive frames.

    Attributes
    ----------
    orders : ndarray
        Orders (columns).
    rpm : ndarray
        Mean shaft speed of each frame (rows), rpm.
    time_s : ndarray
        Centre time of each frame, s.
    amplitude : ndarray
        Peak amplitude, ``rpm.size × orders.size``.
    shaft : str
        Reference shaft.
    """

    orders: FloatArray
    rpm: FloatArray
    time_s: FloatArray
    amplitude: FloatArray
    shaft: str

    def binned(self, rpm_step: float) -> OrderMap:
        """Frames averaged (RMS of amplitudes) within rpm bins of width ``rpm_step``.

        Empty bins are dropped; ``rpm`` becomes the bin centres, ``time_s`` the mean time.
        """
        if not rpm_step > 0:
            raise SignalError(f"rpm_step must be positive, got {rpm_step}")
        index = np.floor(self.rpm / rpm_step).astype(np.int64)
        bins, inverse = np.unique(index, return_inverse=True)
        counts = np.bincount(inverse).astype(np.float64)
        power = np.zeros((bins.size, self.orders.size))
        np.add.at(power, inverse, self.amplitude**2)
        times = np.bincount(inverse, weights=self.time_s) / counts
        return OrderMap(
            self.orders,
            (bins + 0.5).astype(np.float64) * rpm_step,
            times,
            np.sqrt(power / counts[:, None]),
            self.shaft,
        )


def order_map(
    sig: AngleSignal,
    *,
    revs_per_frame: int = 8,
    overlap: float = 0.5,
    window: str = "hann",
    max_order: float | None = None,
) -> OrderMap:
    """Order map: order spectra of frames of ``revs_per_frame`` revolutions vs frame rpm.

    Parameters
    ----------
    sig : AngleSignal
        Angle-domain signal.
    revs_per_frame : int
        Revolutions per frame (order resolution 1/revs_per_frame).
    overlap : float
        Frame overlap fraction in [0, 1).
    window : str
        Window per frame.
    max_order : float, optional
        Keep orders up to this value.
    """
    spr = sig.samples_per_rev
    frame = revs_per_frame * spr
    if revs_per_frame < 1 or not 0.0 <= overlap < 1.0:
        raise SignalError("order_map: revs_per_frame >= 1 and 0 <= overlap < 1 are needed")
    if sig.samples.size < frame:
        raise SignalError(f"order_map: fewer than {revs_per_frame} revolutions in the signal")
    hop = max(spr, round(frame * (1.0 - overlap) / spr) * spr)
    starts = np.arange(0, sig.samples.size - frame + 1, hop)
    frames = np.lib.stride_tricks.sliding_window_view(sig.samples, frame)[starts]
    w = window_values(window, frame)
    coeffs = np.fft.rfft(frames * w, axis=1) / w.sum()
    amp = 2.0 * np.abs(coeffs)
    amp[:, 0] /= 2.0
    orders = np.arange(coeffs.shape[1]) / revs_per_frame
    durations = sig.times_s[starts + frame - 1] - sig.times_s[starts]
    rpm = 60.0 * (frame - 1) / spr / durations
    centre = 0.5 * (sig.times_s[starts] + sig.times_s[starts + frame - 1])
    if max_order is not None:
        keep = orders <= max_order
        orders, amp = orders[keep], amp[:, keep]
    return OrderMap(orders, rpm, centre, amp, sig.shaft)


@dataclass(frozen=True)
class StftMap:
    """Time–frequency amplitude map (peak amplitudes)."""

    frequencies_hz: FloatArray
    time_s: FloatArray
    amplitude: FloatArray  # time × frequency


#: Frames transformed by one FFT call in :func:`stft_map` (bounds its working memory).
STFT_FRAMES_PER_FFT = 512


def stft_map(
    samples: ArrayLike,
    fs_hz: float,
    *,
    window_samples: int = 1000,
    overlap: float = 0.5,
    window: str = "hamming",
    t0_s: float = 0.0,
) -> StftMap:
    """Short-time Fourier transform magnitude with peak-amplitude scaling.

    Defaults are the study's run-up analysis (docs/spec.md §5: Hamming, 1000 samples, 50 % overlap);
    the frames of ``scipy.signal.ShortTimeFFT`` (centred on multiples of the hop, those fully
    inside the record only; Allen & Rabiner 1977), transformed together: one FFT over the
    frames as rows of a strided view, :data:`STFT_FRAMES_PER_FFT` at a time (the magnitudes
    equal ``ShortTimeFFT.stft``'s to rounding; tested).

    Parameters
    ----------
    samples : array_like
        Time-domain samples.
    fs_hz : float
        Sample rate, Hz.
    window_samples : int
        Frame length, samples.
    overlap : float
        Frame overlap, fraction in [0, 1).
    window : str
        Window name (scipy.signal.get_window).
    t0_s : float
        Time of the first sample, s.
    """
    x = np.asarray(samples, dtype=np.float64)
    n = window_samples
    if n < 4 or x.size < n:
        raise SignalError(f"stft_map: need at least {n} samples, got {x.size}")
    w = window_values(window, n)
    w /= w.sum()
    hop = max(1, round(n * (1.0 - overlap)))
    # frame p is centred on sample p·hop (ShortTimeFFT's slices): the first and last p whose
    # frame lies inside the record
    mid = n // 2
    first = -(-mid // hop)
    last = (x.size - n + mid) // hop + 1
    index = np.arange(first, last)
    frames = np.lib.stride_tricks.sliding_window_view(x, n)
    amp = np.empty((index.size, n // 2 + 1))
    for a in range(0, index.size, STFT_FRAMES_PER_FFT):
        p = index[a : a + STFT_FRAMES_PER_FFT]
        amp[a : a + p.size] = np.abs(np.fft.rfft(frames[p * hop - mid] * w, axis=1))
    amp *= 2.0
    amp[:, 0] /= 2.0
    freq = np.fft.rfftfreq(n, 1.0 / fs_hz).astype(np.float64)
    return StftMap(freq, (t0_s + index * (hop / fs_hz)).astype(np.float64), amp)


@dataclass(frozen=True)
class OrderFunction:
    """Amplitude and phase of one order against speed (an order track)."""

    order: float
    rpm: FloatArray
    time_s: FloatArray
    amplitude: FloatArray
    phase_rad: FloatArray
    bandwidth: str


def order_function(
    sig: AngleSignal,
    order: float,
    *,
    revs_per_frame: float | None = 8.0,
    bandwidth_hz: float | None = None,
    window: str = "hann",
) -> OrderFunction:
    """Order track: amplitude and phase of ``order`` frame by frame, against rpm.

    Order-proportional bandwidth (``revs_per_frame``): frames of a fixed number of
    revolutions, bandwidth ∝ speed. Constant bandwidth (``bandwidth_hz``): frames of fixed
    duration 2/bandwidth_hz s (Hann main-lobe half width), windowed in time; the angle-uniform
    samples are weighted by dt/dθ so that the sum approximates the time integral (Blough 2003,
    order-tracking bandwidth). Hop is half a frame.

    Parameters
    ----------
    sig : AngleSignal
        Angle-domain signal.
    order : float
        Order to track (non-integer allowed).
    revs_per_frame : float, optional
        Frame length in revolutions (order-proportional bandwidth).
    bandwidth_hz : float, optional
        Constant bandwidth, Hz; takes precedence when given.
    window : str
        Frame window.
    """
    if bandwidth_hz is not None:
        if not bandwidth_hz > 0:
            raise SignalError(f"bandwidth_hz must be positive, got {bandwidth_hz}")
        bounds = _time_frames(sig, 2.0 / bandwidth_hz)
        return _order_function(sig, order, bounds, window, time_weighted=True)
    if revs_per_frame is None or not revs_per_frame > 0:
        raise SignalError("order_function: give revs_per_frame or bandwidth_hz")
    frame = max(4, round(revs_per_frame * sig.samples_per_rev))
    starts = np.arange(0, sig.samples.size - frame + 1, max(1, frame // 2))
    bounds = np.column_stack((starts, starts + frame))
    return _order_function(sig, order, bounds, window, time_weighted=False)


def _time_frames(sig: AngleSignal, duration_s: float) -> NDArray[np.int_]:
    t = sig.times_s
    centres = np.arange(t[0] + duration_s / 2, t[-1] - duration_s / 2 + 1e-12, duration_s / 2)
    if centres.size == 0:
        raise SignalError("order_function: record shorter than one constant-bandwidth frame")
    lo = np.searchsorted(t, centres - duration_s / 2)
    hi = np.searchsorted(t, centres + duration_s / 2)
    return np.column_stack((lo, hi))


def _order_function(
    sig: AngleSignal, order: float, bounds: NDArray[np.int_], window: str, *, time_weighted: bool
) -> OrderFunction:
    theta = sig.angle_rev
    dt = np.gradient(sig.times_s)
    carrier = sig.samples * np.exp(-2j * np.pi * order * theta)
    rows = []
    for lo, hi in bounds:
        if hi - lo < 4:
            continue
        if time_weighted:
            u = (sig.times_s[lo:hi] - sig.times_s[lo]) / (sig.times_s[hi - 1] - sig.times_s[lo])
            w = 0.5 - 0.5 * np.cos(2 * np.pi * u) if window == "hann" else np.ones(hi - lo)
            w = w * dt[lo:hi]
        else:
            w = window_values(window, hi - lo)
        c = np.dot(carrier[lo:hi], w) / w.sum()
        if time_weighted:  # window centred in time: mean speed, mid time
            rpm = 60.0 * (theta[hi - 1] - theta[lo]) / (sig.times_s[hi - 1] - sig.times_s[lo])
            centre = 0.5 * (sig.times_s[lo] + sig.times_s[hi - 1])
        else:  # window centred in angle: speed and time at the centre sample
            mid = (lo + hi) // 2
            rpm = 60.0 / (sig.samples_per_rev * dt[mid])
            centre = sig.times_s[mid]
        rows.append((rpm, centre, c))
    if not rows:
        raise SignalError("order_function: no complete frame")
    rpm, time, c = (np.array(v) for v in zip(*rows, strict=True))
    amp = 2.0 * np.abs(c) if order != 0 else np.abs(c)
    kind = "order-proportional" if not time_weighted else "constant"
    return OrderFunction(float(order), rpm, time, amp, np.angle(c), kind)
