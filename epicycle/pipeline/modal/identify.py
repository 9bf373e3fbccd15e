"""Modes from an FRF-like matrix: pLSCF over orders, stabilization, selection, LSFD, MPC.

One chain for FRFs, order functions and operational half-spectra (the references of ``H`` are
the inputs, the orders or the reference channels). Operational half-spectra carry the decay
rate of their exponential window, removed from the poles after selection; deterministic lines
(mesh harmonics, shaft orders) then show as near-zero damping and are split off as harmonics
when they sit at a kinematic frequency or are practically undamped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from epicycle.pipeline.modal.half_spectra import (
    correct_exponential_window,
    half_spectra_from_cpsd,
    welch_cpsd,
)
from epicycle.pipeline.modal.lscf import plscf
from epicycle.pipeline.modal.lsfd import lsfd
from epicycle.pipeline.modal.mac import mpc
from epicycle.pipeline.modal.references import POWER_TOL, principal_references
from epicycle.pipeline.modal.stabilization import (
    StabilityCriteria,
    StablePole,
    select_poles,
    stabilization,
)

ComplexArray = NDArray[np.complex128]
#: PolyMAX/Test.Lab defaults (module :mod:`~epicycle.pipeline.modal.stabilization`).
DEFAULT_CRITERIA = StabilityCriteria()


@dataclass(frozen=True)
class IdentifiedMode:
    """One identified mode (frequency Hz, damping fraction, MPC, stable orders, shape)."""

    frequency_hz: float
    damping_ratio: float
    mpc: float
    stable_orders: int
    shape: ComplexArray


@dataclass(frozen=True)
class ModalResult:
    """Modes, flagged harmonics (Hz), the stabilization diagram and the references used.

    ``reference_power`` (OMA) is the band covariance's eigenvalues relative to the largest;
    ``n_references`` of them were kept as principal references
    (:mod:`~epicycle.pipeline.modal.references`).
    """

    modes: list[IdentifiedMode]
    harmonics_hz: list[float] = field(default_factory=list)
    diagram: list[StablePole] = field(default_factory=list)
    n_references: int = 0
    reference_power: list[float] = field(default_factory=list)


def identify_matrix(
    freqs_hz: ArrayLike,
    h: ArrayLike,
    band_hz: tuple[float, float],
    *,
    max_order: int = 32,
    criteria: StabilityCriteria = DEFAULT_CRITERIA,
    beta_per_s: float = 0.0,
    dt_s: float | None = None,
) -> tuple[list[IdentifiedMode], list[StablePole]]:
    """Poly-reference LSCF, stabilization, pole selection and LSFD on ``h[f, output, ref]``.

    Parameters
    ----------
    freqs_hz : array_like
        Frequency lines, Hz.
    h : array_like
        ``(n_freq, n_outputs, n_references)`` complex data.
    band_hz : (float, float)
        Fitted band, Hz.
    max_order : int
        Highest pLSCF polynomial order (orders 1…max_order are solved).
    criteria : StabilityCriteria
        Stabilization and selection rules.
    beta_per_s : float
        Exponential-window decay to remove from the selected poles (half-spectra), 1/s.
    dt_s : float or None
        z-domain basis sample time (:func:`~epicycle.pipeline.modal.lscf.plscf`), s.

    Returns
    -------
    modes, diagram
        Modes sorted by frequency (damping corrected for ``beta_per_s``), and the diagram.
    """
    f = np.asarray(freqs_hz, dtype=float)
    hh = np.asarray(h, dtype=complex)
    poles, _ = plscf(f, hh, range(1, max_order + 1), band_hz, dt_s)
    diagram = stabilization(poles, criteria)
    selected = select_poles(diagram, criteria)
    if not selected:
        return [], diagram
    fw = np.array([s.frequency_hz for s in selected])
    zw = np.array([s.damping_ratio for s in selected])
    wn = 2 * np.pi * fw
    lam_w = -zw * wn + 1j * wn * np.sqrt(1 - zw**2)
    sel = (f >= band_hz[0]) & (f <= band_hz[1])
    _, shapes, _ = lsfd(f[sel], hh[sel], lam_w, dt_s=dt_s)
    fc, zc = correct_exponential_window(fw, zw, beta_per_s)
    modes = [
        IdentifiedMode(float(fc[i]), float(zc[i]), mpc(shapes[i]), s.stable_orders, shapes[i])
        for i, s in enumerate(selected)
    ]
    return modes, diagram


def split_harmonics(
    modes: list[IdentifiedMode],
    lines_hz: ArrayLike,
    *,
    frequency_tol: float = 0.01,
    line_damping_max: float = 0.01,
    undamped_max: float = 0.002,
) -> tuple[list[IdentifiedMode], list[float]]:
    """Separate deterministic lines from structural modes.

    Parameters
    ----------
    modes : list of IdentifiedMode
        Operational modes (window-corrected damping).
    lines_hz : array_like
        Kinematic line frequencies (mesh harmonics, shaft orders) at the record's speed, Hz.
    frequency_tol : float
        Relative distance to a line that counts as "at" it.
    line_damping_max : float
        A pole at a line with damping below this is a harmonic.
    undamped_max : float
        A pole anywhere with damping below this is a harmonic (a sinusoid of unknown origin).

    Returns
    -------
    modes, harmonics_hz
        The modes left, and the frequencies flagged as harmonics.
    """
    lines = np.asarray(lines_hz, dtype=float).ravel()
    keep, flagged = [], []
    for m in modes:
        near = lines.size > 0 and bool(
            np.min(np.abs(lines - m.frequency_hz)) <= frequency_tol * m.frequency_hz
        )
        if m.damping_ratio < undamped_max or (near and m.damping_ratio < line_damping_max):
            flagged.append(m.frequency_hz)
        else:
            keep.append(m)
    return keep, flagged


def identify_oma(
    records: Sequence[ArrayLike],
    fs_hz: float,
    band_hz: tuple[float, float],
    *,
    lines_hz: ArrayLike = (),
    max_order: int = 32,
    criteria: StabilityCriteria = DEFAULT_CRITERIA,
    segment_s: float = 4.0,
    max_lag_s: float = 0.5,
    reference_power_tol: float = POWER_TOL,
) -> ModalResult:
    """Operational modal analysis of stationary multichannel records.

    The Welch cross-spectra of several records (same channels, same rate) are averaged; the
    references are the band's principal components above ``reference_power_tol``
    (:func:`~epicycle.pipeline.modal.references.principal_references`: as many as the
    response has independent directions, the lines left out), every channel an output.

    Parameters
    ----------
    records : sequence of array_like
        Each ``(n_channels ≥ 2, n_samples)`` responses.
    fs_hz : float
        Sample rate, Hz.
    band_hz : (float, float)
        Band to identify in, Hz.
    lines_hz : array_like
        Kinematic lines to flag as harmonics (:func:`split_harmonics`) and to leave out of
        the reference choice, Hz.
    max_order, criteria
        As for :func:`identify_matrix`.
    segment_s, max_lag_s
        Welch segment and correlation length
        (:func:`~epicycle.pipeline.modal.half_spectra.half_spectra`), s.
    reference_power_tol : float
        Smallest band power of a kept reference direction relative to the strongest;
        0 keeps one reference per channel.

    Returns
    -------
    ModalResult
    """
    spectra = []
    freqs_w = np.zeros(0)
    nper = 0
    for x in records:
        xx = np.asarray(x, dtype=float)
        if xx.ndim != 2 or xx.shape[0] < 2:
            raise ValueError("OMA needs at least two response channels")
        if not 0 < round(max_lag_s * fs_hz) <= round(segment_s * fs_hz) // 2:
            raise ValueError("max_lag_s must be positive and at most half of segment_s")
        freqs_w, cpsd, nper = welch_cpsd(xx, fs_hz, segment_s=segment_s)
        spectra.append(cpsd)
    if not spectra:
        raise ValueError("no records")
    if len({s.shape for s in spectra}) != 1:
        raise ValueError("records differ in channels")
    cpsd_mean = np.mean(spectra, axis=0)
    weights, power = principal_references(
        freqs_w, cpsd_mean, band_hz, lines_hz=lines_hz, power_tol=reference_power_tol
    )
    freqs, s_plus, beta = half_spectra_from_cpsd(
        cpsd_mean @ weights, fs_hz, nper, max_lag_s=max_lag_s
    )
    # The exponential window adds β/ω to each pole's damping: widen the ceiling accordingly.
    ceiling = criteria.damping_max + beta / (2 * np.pi * max(band_hz[0], 1e-9))
    crit = replace(criteria, damping_max=ceiling)
    modes, diagram = identify_matrix(
        freqs,
        s_plus,
        band_hz,
        max_order=max_order,
        criteria=crit,
        beta_per_s=beta,
        dt_s=1.0 / fs_hz,
    )
    modes, harmonics = split_harmonics(modes, lines_hz)
    modes = [m for m in modes if m.damping_ratio <= criteria.damping_max]
    return ModalResult(modes, harmonics, diagram, weights.shape[1], power.tolist())
