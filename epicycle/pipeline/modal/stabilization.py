"""Stabilization diagram over model order and automatic pole selection.

A pole of order ``p`` is *stable* when a pole of order ``p − 1`` lies within the frequency
tolerance (default 1 %), the damping tolerance (5 %, relative) and whose participation
vectors correlate above the MAC limit (0.98) — the PolyMAX/Test.Lab defaults (Peeters et al.
2004, Shock and Vibration 11); for a repeated root the vector is compared with the subspace of
the nearby poles of the order below. Poles above the damping ceiling are discarded first. Automatic
selection clusters the stable poles in frequency (single linkage within the frequency
tolerance, as in the hierarchical step of Neu et al. 2017, "Fully automated operational modal
analysis using multi-stage clustering", MSSP 84) and keeps a cluster as a mode only when it
holds stable poles of at least ``min_stable`` different orders and of at least
``min_stable_fraction`` of the orders solved (spurious poles from noise or from the extra poles
of a many-reference model stabilise over a few orders only); the mode's pole is the member
nearest the cluster's median frequency at the highest order.

A mode must also be stable below the top orders: at least ``min_stable`` of its stable orders
must lie in the lowest ``low_order_fraction`` of the orders solved. An over-parametrised fit
places computational poles in empty parts of the band that, once they appear, stabilise like
modes over the last orders (on the exact modal response of a torsional LPM with a 200–12000 Hz
band: a pole at 11.66 kHz with 0.9 % damping, stable in orders 23–32 only, beside four true
modes stable from orders 3–9 on); the growth of such poles with model order is what the
stabilization diagram is read for (Peeters et al. 2004).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epicycle.pipeline.modal.lscf import Poles
from epicycle.pipeline.modal.mac import subspace_mac

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StabilityCriteria:
    """Stabilization criteria (fractions) and selection rules."""

    frequency_tol: float = 0.01
    damping_tol: float = 0.05
    mac_min: float = 0.98
    damping_max: float = 0.2
    min_stable: int = 5
    min_stable_fraction: float = 0.3
    low_order_fraction: float = 0.6


@dataclass(frozen=True)
class StablePole:
    """One pole in the stabilization diagram and its stability flags."""

    order: int
    frequency_hz: float
    damping_ratio: float
    participation: NDArray[np.complex128]
    stable_frequency: bool
    stable_damping: bool
    stable_vector: bool

    @property
    def stable(self) -> bool:
        """Stable in frequency, damping and vector."""
        return self.stable_frequency and self.stable_damping and self.stable_vector


@dataclass(frozen=True)
class SelectedPole:
    """A mode picked from the diagram: its pole, spread and how many orders carry it."""

    frequency_hz: float
    damping_ratio: float
    participation: NDArray[np.complex128]
    stable_orders: int
    frequency_std_hz: float
    damping_std: float


def stabilization(
    poles: list[Poles], criteria: StabilityCriteria | None = None
) -> list[StablePole]:
    """Flag every pole of every order against the poles of the order below.

    Parameters
    ----------
    poles : list of Poles
        Output of :func:`epicycle.pipeline.modal.lscf.plscf`, ascending order.
    criteria : StabilityCriteria
        Tolerances (module docstring).

    Returns
    -------
    list of StablePole
        All poles under the damping ceiling, with their flags (the first order has none).
    """
    criteria = criteria or StabilityCriteria()
    out: list[StablePole] = []
    prev: Poles | None = None
    for cur in sorted(poles, key=lambda q: q.order):
        ok = (cur.damping_ratio > 0) & (cur.damping_ratio <= criteria.damping_max)
        for k in np.flatnonzero(ok):
            f, z, v = cur.frequency_hz[k], cur.damping_ratio[k], cur.participation[k]
            sf = sd = sv = False
            if prev is not None and prev.frequency_hz.size:
                df = np.abs(prev.frequency_hz - f) / f
                j = int(np.argmin(df))
                sf = bool(df[j] <= criteria.frequency_tol)
                sd = bool(abs(prev.damping_ratio[j] - z) <= criteria.damping_tol * z)
                near = df <= criteria.frequency_tol
                if sf:
                    sv = subspace_mac(prev.participation[near].T, v) >= criteria.mac_min
            out.append(StablePole(cur.order, float(f), float(z), v, sf, sd, sv))
        prev = cur
    return out


def select_poles(
    diagram: list[StablePole], criteria: StabilityCriteria | None = None
) -> list[SelectedPole]:
    """Automatic pole selection by frequency clustering of the stable poles.

    Parameters
    ----------
    diagram : list of StablePole
        Output of :func:`stabilization`.
    criteria : StabilityCriteria
        ``frequency_tol`` links poles of one cluster; ``min_stable`` different orders, and
        ``min_stable_fraction`` of the orders in the diagram, make a mode, when at least
        ``min_stable`` of them lie in the lowest ``low_order_fraction`` of the orders.

    Returns
    -------
    list of SelectedPole
        Modes, ascending frequency.
    """
    criteria = criteria or StabilityCriteria()
    stable = sorted((p for p in diagram if p.stable), key=lambda p: p.frequency_hz)
    clusters: list[list[StablePole]] = []
    for p in stable:
        if clusters and p.frequency_hz - clusters[-1][-1].frequency_hz <= (
            criteria.frequency_tol * p.frequency_hz
        ):
            clusters[-1].append(p)
        else:
            clusters.append([p])
    solved = sorted({p.order for p in diagram})
    n_orders = len(solved)
    need = max(criteria.min_stable, math.ceil(criteria.min_stable_fraction * n_orders))
    low = solved[max(math.ceil(criteria.low_order_fraction * n_orders) - 1, 0)] if solved else 0
    out = []
    for c in clusters:
        orders = {p.order for p in c}
        if len(orders) < need or sum(o <= low for o in orders) < criteria.min_stable:
            continue
        f = np.array([p.frequency_hz for p in c])
        z = np.array([p.damping_ratio for p in c])
        f_med = float(np.median(f))
        top = max(orders)
        rep = min((p for p in c if p.order == top), key=lambda p: abs(p.frequency_hz - f_med))
        out.append(
            SelectedPole(
                frequency_hz=f_med,
                damping_ratio=float(np.median(z)),
                participation=rep.participation,
                stable_orders=len(orders),
                frequency_std_hz=float(np.std(f)),
                damping_std=float(np.std(z)),
            )
        )
    return out
