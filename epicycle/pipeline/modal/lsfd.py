"""Least-squares frequency-domain (LSFD) estimate of residues and mode shapes for known poles.

With the poles fixed, ``H_oj(ω) = Σ_i [R_oji/(jω − λ_i) + R*_oji/(jω − λ*_i)] + LR_oj/(jω)² +
UR_oj`` is linear in the complex residues and the real lower/upper residual terms; it is solved
per reference by real least squares on stacked real and imaginary parts. Each mode's shape is
the dominant left singular vector of its residue matrix ``R_i = φ_i L_iᵀ`` (Peeters et al. 2004,
Shock and Vibration 11, section 4; Heylen, Lammens & Sas, "Modal Analysis Theory and Testing",
KU Leuven 1997).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

ComplexArray = NDArray[np.complex128]


def lsfd(
    freqs_hz: ArrayLike,
    h: ArrayLike,
    eigenvalues: ArrayLike,
    *,
    residuals: bool = True,
    dt_s: float | None = None,
) -> tuple[ComplexArray, ComplexArray, ComplexArray]:
    """Residues, shapes and the reconstructed matrix for given poles.

    Parameters
    ----------
    freqs_hz : array_like
        ``(n_freq,)`` frequency lines (already band-limited), Hz.
    h : array_like
        ``(n_freq, n_outputs, n_references)`` complex data.
    eigenvalues : array_like
        ``(n_modes,)`` poles ``λ_i`` with positive imaginary part, rad/s.
    residuals : bool
        Fit lower and upper residual terms for out-of-band modes.
    dt_s : float or None
        Sample time of data that are sums of discrete-time modes (half-spectra of a sampled
        record): the basis is then ``1/(1 − e^{λΔt} e^{−jωΔt})`` instead of ``1/(jω − λ)``,
        which differs markedly well below Nyquist.

    Returns
    -------
    residues : ndarray
        ``(n_modes, n_outputs, n_references)``.
    shapes : ndarray
        ``(n_modes, n_outputs)``, each scaled to unit largest magnitude with that entry real
        positive.
    fitted : ndarray
        The model evaluated on ``freqs_hz``, shaped like ``h``.
    """
    f = np.asarray(freqs_hz, dtype=float)
    hh = np.asarray(h, dtype=complex)
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    jw = 1j * 2 * np.pi * f
    if dt_s is None:
        a = 1.0 / (jw[:, None] - lam[None, :])
        b = 1.0 / (jw[:, None] - lam.conj()[None, :])
    else:
        zinv = np.exp(-jw * dt_s)[:, None]
        a = 1.0 / (1.0 - np.exp(lam * dt_s)[None, :] * zinv)
        b = 1.0 / (1.0 - np.exp(lam.conj() * dt_s)[None, :] * zinv)
    cols = [a + b, 1j * (a - b)]  # real and imaginary parts of R
    if residuals:
        cols += [(1.0 / jw**2)[:, None], np.ones((f.size, 1), dtype=complex)]
    basis = np.hstack(cols)
    n_m = lam.size
    real_basis = np.vstack([basis.real, basis.imag])
    col_scale = np.linalg.norm(real_basis, axis=0)
    col_scale[col_scale == 0] = 1.0
    n_f, n_o, n_r = hh.shape
    rhs = hh.reshape(n_f, n_o * n_r)
    real_rhs = np.vstack([rhs.real, rhs.imag])
    x = np.linalg.lstsq(real_basis / col_scale, real_rhs, rcond=None)[0] / col_scale[:, None]
    res = (x[:n_m] + 1j * x[n_m : 2 * n_m]).reshape(n_m, n_o, n_r)
    fitted = (basis @ x).reshape(n_f, n_o, n_r)
    shapes = np.zeros((n_m, n_o), dtype=complex)
    for i in range(n_m):
        u, s, _ = np.linalg.svd(res[i], full_matrices=False)
        phi = u[:, 0] * s[0]
        k = int(np.argmax(np.abs(phi)))
        shapes[i] = phi / phi[k] if abs(phi[k]) > 0 else phi
    return res, shapes, fitted
