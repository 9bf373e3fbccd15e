"""Positive power half-spectra of operational responses from Welch cross-spectra.

Welch CPSDs (zero-padded to twice the segment so that the inverse transform is the linear,
not circular, correlation) are turned into correlation functions; the Hann segment window's
lag taper is divided out exactly (its normalised autocorrelation); positive lags are kept and
weighted by an exponential window ``e^{−βτ}`` (the lag-0 value halved), whose Fourier transform
is the positive half-spectrum ``S⁺(ω)`` with the same modal decomposition as an FRF (Peeters &
Van der Auweraer 2005, "PolyMAX: a revolution in operational modal analysis", Proc. IOMAC; Cauberghe
2004, PhD thesis, VUB, ch. 3). The window adds exactly ``β`` to every pole's decay rate, which
:func:`correct_exponential_window` removes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def welch_cpsd(
    x: ArrayLike, fs_hz: float, *, segment_s: float = 4.0
) -> tuple[FloatArray, ComplexArray, int]:
    """Welch cross-spectra ``S[f, output, reference]`` of all channel pairs, positive half.

    Hann segments with 50 % overlap, zero-padded to twice the segment so that their inverse
    transform is the linear (not circular) correlation (:func:`half_spectra_from_cpsd`).

    Parameters
    ----------
    x : array_like
        ``(n_channels, n_samples)`` responses in SI units.
    fs_hz : float
        Sample rate, Hz.
    segment_s : float
        Welch segment length, s.

    Returns
    -------
    freqs_hz : ndarray
        Frequency lines, Hz (resolution ``1/(2 segment_s)``).
    cpsd : ndarray
        ``(n_freq, n_channels, n_channels)`` positive half of the two-sided density,
        ``E[out(t+τ) ref(t)]`` transformed (shape along the outputs).
    segment : int
        Segment length, samples.
    """
    xx = np.asarray(x, dtype=float)
    if xx.ndim != 2:
        raise ValueError(f"x must be (n_channels, n_samples), got shape {xx.shape}")
    n_s = xx.shape[1]
    nper = round(segment_s * fs_hz)
    if nper > n_s:
        raise ValueError(
            f"record of {n_s / fs_hz:.3g} s is shorter than one {segment_s:g} s segment"
        )
    xc = xx - xx.mean(axis=1, keepdims=True)
    # scipy's csd is conj(X)·Y: the reference goes first so that the output lags, R(τ) =
    # E[out(t+τ) ref(t)], whose residues are φ gᵀ (shape along the outputs).
    freqs, s = signal.csd(
        xc[None, :, :],
        xc[:, None, :],
        fs=fs_hz,
        window="hann",
        nperseg=nper,
        noverlap=nper // 2,
        nfft=2 * nper,
        detrend=False,
        axis=-1,
    )
    s = np.moveaxis(s, -1, 0)  # (n_f, n_ch, n_refs), one-sided
    s[1:-1] *= 0.5  # back to the two-sided density's positive half
    return np.asarray(freqs, dtype=float), np.asarray(s, dtype=complex), int(nper)


def half_spectra_from_cpsd(
    cpsd: ArrayLike,
    fs_hz: float,
    segment: int,
    *,
    max_lag_s: float = 0.5,
    end_weight: float = 0.1,
) -> tuple[FloatArray, ComplexArray, float]:
    """Positive half-spectra from Welch cross-spectra (:func:`welch_cpsd`).

    Parameters
    ----------
    cpsd : array_like
        ``(n_freq, n_outputs, n_refs)`` cross-spectra of :func:`welch_cpsd`; the references may
        be real linear combinations of channels (the transform is linear in them).
    fs_hz : float
        Sample rate, Hz.
    segment : int
        The Welch segment length the spectra were formed with, samples.
    max_lag_s : float
        Longest correlation lag kept, s (≤ half the segment).
    end_weight : float
        Exponential window value at the longest lag (sets ``β = −ln(end_weight)/max_lag_s``).

    Returns
    -------
    freqs_hz : ndarray
        Frequency lines, Hz (resolution ``1/(2 max_lag_s)``).
    s_plus : ndarray
        ``(n_freq, n_outputs, n_refs)`` complex half-spectra.
    beta_per_s : float
        Decay rate the exponential window added to every pole, 1/s.
    """
    s = np.asarray(cpsd, dtype=complex)
    nper = int(segment)
    lags = round(max_lag_s * fs_hz)
    if not 0 < lags <= nper // 2:
        raise ValueError("max_lag_s must be positive and at most half of segment_s")
    corr = np.fft.irfft(s, n=2 * nper, axis=0)[:lags]
    w = signal.get_window("hann", nper, fftbins=True)
    taper = np.correlate(w, w, mode="full")[nper - 1 : nper - 1 + lags]
    corr = corr / (taper / taper[0])[:, None, None]
    beta = -np.log(end_weight) / max_lag_s
    tau = np.arange(lags) / fs_hz
    win = np.exp(-beta * tau)
    win[0] *= 0.5
    s_plus = np.fft.rfft(corr * win[:, None, None], n=2 * lags, axis=0)
    freqs = np.fft.rfftfreq(2 * lags, d=1.0 / fs_hz)
    return np.asarray(freqs, dtype=float), np.asarray(s_plus, dtype=complex), float(beta)


def half_spectra(
    x: ArrayLike,
    fs_hz: float,
    *,
    refs: list[int] | None = None,
    segment_s: float = 4.0,
    max_lag_s: float = 0.5,
    end_weight: float = 0.1,
) -> tuple[FloatArray, ComplexArray, float]:
    """Positive half-spectra ``S⁺[f, output, reference]`` of a multichannel stationary record.

    Parameters
    ----------
    x : array_like
        ``(n_channels, n_samples)`` responses in SI units.
    fs_hz : float
        Sample rate, Hz.
    refs : list of int or None
        Reference channel indices (default: all channels).
    segment_s : float
        Welch segment length, s (Hann, 50 % overlap).
    max_lag_s, end_weight : float
        Correlation length (s) and exponential window (:func:`half_spectra_from_cpsd`).

    Returns
    -------
    freqs_hz, s_plus, beta_per_s
        As :func:`half_spectra_from_cpsd`, ``s_plus`` of shape ``(n_freq, n_channels, n_refs)``.
    """
    _, s, nper = welch_cpsd(x, fs_hz, segment_s=segment_s)
    if refs is not None:
        s = s[:, :, list(refs)]
    return half_spectra_from_cpsd(s, fs_hz, nper, max_lag_s=max_lag_s, end_weight=end_weight)


def correct_exponential_window(
    frequency_hz: ArrayLike, damping_ratio: ArrayLike, beta_per_s: float
) -> tuple[FloatArray, FloatArray]:
    """Remove the decay ``β`` an exponential window added: ``λ = λ_w + β``.

    Parameters
    ----------
    frequency_hz, damping_ratio : array_like
        Poles measured on windowed data (undamped frequency, Hz; damping fraction).
    beta_per_s : float
        The window's decay rate, 1/s.

    Returns
    -------
    frequency_hz, damping_ratio : ndarray
        Corrected poles (damping may come out ≤ 0 for undamped lines: sinusoids).
    """
    wn = 2 * np.pi * np.asarray(frequency_hz, dtype=float)
    z = np.asarray(damping_ratio, dtype=float)
    lam = -z * wn + 1j * wn * np.sqrt(np.clip(1 - z**2, 0, None)) + beta_per_s
    w = np.abs(lam)
    return w / (2 * np.pi), -lam.real / w
