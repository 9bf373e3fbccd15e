"""Principal references for operational half-spectra: as many as the response has directions.

A right matrix-fraction pLSCF model with ``m`` references holds ``m·p`` poles at order ``p``.
When the band's response is driven through fewer independent paths than there are channels
(a gearbox under a random load torque: one path, every ring sensor sees the rotational mode
alike), the half-spectrum matrix is numerically rank-deficient in its references; the extra
reference directions carry no independent modal information, and the denominator's freedom in
them is spent on whatever small deterministic remainder lies there (weakly driven modes,
sidebands, modulation products), which stabilises like a mode over many orders. On a stationary
LPM record of a planetary set whose band response is rank one to 6·10⁻⁴ (1 Hz Welch lines, the
mesh line excluded), three channel references gave stable spurious poles at 703 and 938 Hz
beside the true 522 Hz mode; one principal reference gave the mode alone.

The references are therefore the principal components of the band: the eigenvectors of the
real part of the band's cross-spectral matrices, each line normalised by its trace (so that a
weak low-frequency mode that dominates its own lines counts as much as a strong one: acceleration
power grows with frequency), whose eigenvalue is at least ``power_tol`` of the largest, as
virtual reference channels ``r = Vᵀ x``. An eigenvalue is the fraction of the response power
its direction holds at the average line. The half-spectra are linear in the references, so
``S⁺ V`` are exactly the half-spectra of those virtual channels and the residues keep their
shapes along all outputs. Fewer references than outputs is the reference-based form of
output-only identification (Peeters & De Roeck 1999, "Reference-based stochastic subspace
identification for output-only modal analysis", MSSP 13(6), 855–878); the rank of the spectral
matrix counts the independent excitation paths (Brincker, Zhang & Andersen 2001, "Modal
identification of output-only systems using frequency domain decomposition", Smart Mater.
Struct. 10, 441–445). Measured: the planetary record above, 0.0035 and 0.0023 beside 1 (one
reference); a torsional LPM driven on all six DOFs (five modal coordinates, one a repeated
planet pair, 1 % sensor noise, 200–12 000 Hz), 0.27, 0.27, 0.23, 0.018 and 0.006 for the
noise (five references; with power instead of trace-normalised lines the 523 Hz mode's
direction holds 5·10⁻⁵ of the band and is lost).
A mode is a pole common to every reference, but a weak one is fitted only where some
reference holds it above the tails of the others, and a repeated root needs as many references
as its multiplicity; both keep their directions while these hold ``power_tol`` of the response
at the average line, and below that a direction holds little but the deterministic remainder
described above.

Deterministic lines are left out of the covariance: a line whose phase changes across the
sensors (a travelling mesh pattern, modal phase collinearity ≈ 0) is one sinusoid but spans two
real directions, and a strong one would bring back a reference the response does not need (it
stays in the fit, seen by the kept references, and is flagged as a harmonic there). Lines are
the kinematic frequencies given and any peak of the spectral trace standing
``LINE_PEAK_RATIO`` above its running median (at the Welch resolution a sinusoid is narrower
than a damped mode; detection from the statistics of the band-filtered response, e.g. its
kurtosis, is the alternative: Jacobsen, Andersen & Brincker 2006, "Using enhanced frequency
domain decomposition as a robust technique to harmonic excitation in operational modal
analysis", Proc. ISMA).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

FloatArray = NDArray[np.float64]

#: Relative eigenvalue of the band covariance below which a reference direction is dropped.
POWER_TOL = 0.01
#: Spectral-trace peak over its running median that marks a frequency line as a sinusoid.
LINE_PEAK_RATIO = 10.0
#: Running-median width of the line detector, frequency lines.
LINE_MEDIAN_LINES = 31


def line_mask(
    freqs_hz: ArrayLike,
    trace: ArrayLike,
    lines_hz: ArrayLike = (),
    *,
    line_tol: float = 0.01,
) -> NDArray[np.bool_]:
    """Frequency lines holding a deterministic line (kinematic or detected narrow peak).

    Parameters
    ----------
    freqs_hz : array_like
        Frequency lines, Hz.
    trace : array_like
        Real spectral trace ``Σ_c S_cc(f)`` (auto-spectra summed over channels) on those lines.
    lines_hz : array_like
        Kinematic line frequencies (mesh harmonics, shaft orders), Hz.
    line_tol : float
        Relative half-width around a kinematic line that counts as the line.

    Returns
    -------
    ndarray of bool
        True on the lines to leave out.
    """
    f = np.asarray(freqs_hz, dtype=float)
    tr = np.asarray(trace, dtype=float)
    med = ndimage.median_filter(tr, size=LINE_MEDIAN_LINES, mode="nearest")
    out = tr > LINE_PEAK_RATIO * np.maximum(med, np.finfo(float).tiny)
    for line in np.asarray(lines_hz, dtype=float).ravel():
        out |= np.abs(f - line) <= line_tol * line
    return np.asarray(out, dtype=bool)


def principal_references(
    freqs_hz: ArrayLike,
    cpsd: ArrayLike,
    band_hz: tuple[float, float],
    *,
    lines_hz: ArrayLike = (),
    power_tol: float = POWER_TOL,
) -> tuple[FloatArray, FloatArray]:
    """Real virtual-reference weights ``V`` (``n_channels × k``) for the band.

    Parameters
    ----------
    freqs_hz : array_like
        Frequency lines of ``cpsd``, Hz.
    cpsd : array_like
        ``(n_freq, n_channels, n_channels)`` Welch cross-spectra
        (:func:`~epicycle.pipeline.modal.half_spectra.welch_cpsd`).
    band_hz : (float, float)
        Band to identify in, Hz.
    lines_hz : array_like
        Kinematic lines to leave out of the covariance (:func:`line_mask`), Hz.
    power_tol : float
        Keep the directions whose share of the response power at the average line is at
        least this fraction of the largest's; 0 keeps every channel's direction.

    Returns
    -------
    weights : ndarray
        ``(n_channels, k)`` orthonormal columns, strongest first (virtual references
        ``r = Vᵀ x``; half-spectra ``S⁺ V``).
    power : ndarray
        ``(n_channels,)`` eigenvalues of the trace-normalised band covariance relative to
        the largest.
    """
    f = np.asarray(freqs_hz, dtype=float)
    s = np.asarray(cpsd, dtype=complex)
    if s.ndim != 3 or s.shape[1] != s.shape[2] or s.shape[0] != f.size:
        raise ValueError(f"cpsd must be (n_freq, n_ch, n_ch) on {f.size} lines, got {s.shape}")
    inband = (f >= band_hz[0]) & (f <= band_hz[1])
    if not np.any(inband):
        raise ValueError(f"no frequency line in the band {band_hz[0]:g}–{band_hz[1]:g} Hz")
    trace = np.real(np.einsum("fcc->f", s))
    use = inband & ~line_mask(f, trace, lines_hz)
    if np.count_nonzero(use) < max(8, inband.sum() // 4):
        use = inband  # a band that is mostly lines: the lines are the response
    weight = 1.0 / np.maximum(trace[use], np.finfo(float).tiny)
    cov = np.real(np.einsum("f,fij->ij", weight, s[use]))
    cov = 0.5 * (cov + cov.T)
    lam, vec = np.linalg.eigh(cov)
    order = np.argsort(lam)[::-1]
    lam, vec = lam[order], vec[:, order]
    top = max(float(lam[0]), np.finfo(float).tiny)
    power = np.clip(lam / top, 0.0, None)
    k = max(int(np.count_nonzero(power >= power_tol)), 1)
    return np.asarray(vec[:, :k], dtype=float), np.asarray(power, dtype=float)
