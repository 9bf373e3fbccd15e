"""Modal vector correlation: MAC, auto-MAC and modal phase collinearity (MPC)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def mac(phi_a: ArrayLike, phi_b: ArrayLike, weight: ArrayLike | None = None) -> FloatArray:
    """Modal assurance criterion between the columns of two shape matrices (squared form).

    ``MAC_ij = |φa_i^H φb_j|² / ((φa_i^H φa_i)(φb_j^H φb_j))``, Allemang & Brown 1982, "A
    correlation coefficient for modal vector analysis", Proc. 1st IMAC.

    Parameters
    ----------
    phi_a, phi_b : array_like
        Shapes as columns, ``(n_dof, n_a)`` and ``(n_dof, n_b)`` (a 1-D vector is one column);
        real or complex.
    weight : array_like or None
        Optional symmetric positive weighting ``W`` (e.g. the mass matrix):
        ``|φa^H W φb|² / ((φa^H W φa)(φb^H W φb))``; M-orthogonal modes then give exactly 0.

    Returns
    -------
    ndarray
        ``(n_a, n_b)`` values in [0, 1].
    """
    a = np.asarray(phi_a, dtype=complex)
    b = np.asarray(phi_b, dtype=complex)
    a = a[:, None] if a.ndim == 1 else a
    b = b[:, None] if b.ndim == 1 else b
    if a.shape[0] != b.shape[0]:
        raise ValueError(f"shapes have {a.shape[0]} and {b.shape[0]} DOFs")
    wb = b if weight is None else np.asarray(weight, dtype=float) @ b
    wa = a if weight is None else np.asarray(weight, dtype=float) @ a
    num = np.abs(a.conj().T @ wb) ** 2
    den = np.outer(np.real(np.sum(a.conj() * wa, axis=0)), np.real(np.sum(b.conj() * wb, axis=0)))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    return np.asarray(out.real, dtype=float)


def subspace_mac(basis: ArrayLike, v: ArrayLike) -> float:
    """MAC of ``v`` with the nearest vector of the span of ``basis``'s columns.

    ``‖Qᴴv‖² / ‖v‖²`` with ``Q`` an orthonormal basis of the span; for one column it is the
    :func:`mac`. A repeated root's vectors are arbitrary inside their eigenspace (planet modes of
    an axisymmetric set, from one model order to the next or between test and model), and only
    the space is comparable.

    Parameters
    ----------
    basis : array_like
        ``(n_dof, k)`` vectors spanning the space (a 1-D vector is one column), real or complex.
    v : array_like
        ``(n_dof,)`` vector.

    Returns
    -------
    float
        In [0, 1]; 0 for a zero ``v``.
    """
    b = np.asarray(basis, dtype=complex)
    b = b[:, None] if b.ndim == 1 else b
    vv = np.asarray(v, dtype=complex).ravel()
    if b.shape[0] != vv.size:
        raise ValueError(f"basis has {b.shape[0]} DOFs, the vector {vv.size}")
    norm = float(np.real(np.vdot(vv, vv)))
    if norm <= 0:
        return 0.0
    q, _ = np.linalg.qr(b)
    proj = q.conj().T @ vv
    return float(np.real(np.vdot(proj, proj)) / norm)


def auto_mac(phi: ArrayLike) -> FloatArray:
    """MAC of a shape set with itself (:func:`mac`), ``(n, n)`` with ones on the diagonal."""
    return mac(phi, phi)


def mpc(phi: ArrayLike) -> float:
    """Modal phase collinearity of one complex shape (1 = all DOFs in phase or anti-phase).

    Pappa, Elliott & Schenk 1993, "Consistent-mode indicator for the eigensystem realization
    algorithm", J. Guidance 16(5): eigenvalue form of the 2×2 covariance of the real and
    imaginary parts, ``MPC = ((λ1 − λ2)/(λ1 + λ2))²``.

    Parameters
    ----------
    phi : array_like
        One complex shape, ``(n_dof,)``.

    Returns
    -------
    float
        MPC in [0, 1]; 1.0 for a real (normal-mode) shape.
    """
    v = np.asarray(phi, dtype=complex).ravel()
    x = np.vstack([v.real, v.imag])
    lam = np.linalg.eigvalsh(x @ x.T)
    total = float(lam.sum())
    if total <= 0:
        return 0.0
    return float(((lam[1] - lam[0]) / total) ** 2)
