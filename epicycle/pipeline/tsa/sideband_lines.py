"""The carrier-TSA lines the sideband pass-phase estimate reads.

Used by :func:`epicycle.pipeline.tsa.averages.sideband_pass_phase`.

For equally spaced, sequentially phased planets a ring sensor's planet-pass window puts its
lines at carrier orders k ≡ 0 (mod N) next to each mesh harmonic h·M (McFadden & Smith 1985);
the lines the ring's rigid-body motion also occupies, which every sensor position sees, are
left out (Parker & Lin 2004, "Mesh phasing relationships in planetary and epicyclic gears",
J. Mech. Des. 126).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["RIGID_RING_ORDERS", "WEIGHT_RING_ORDERS", "sideband_line_sets", "sideband_lines"]

#: Carrier orders q = k − h·M next to each mesh harmonic that the rigid-body motion of the ring
#: occupies: its rotation (q = 0) and translation (q = ±1) (Parker & Lin 2004).
RIGID_RING_ORDERS = 1
#: The same once the mesh forces are modulated once per carrier revolution (the weight of the
#: planets and the carrier, the gravity of the LPM): the ring's translation then also answers at
#: h·M ± 1 in the carrier frame, which the ring-fixed sensor sees at q = ±2 (four-planet LPM,
#: 19/31/81 at 1500 rpm: the pass phase 34.6° off with these lines, 0.3° without, 0.0° without
#: gravity). Left out wherever the remaining lines still fix the pass (:func:`sideband_lines`).
WEIGHT_RING_ORDERS = 2


def _resolves_pass(lines: list[tuple[int, NDArray[np.int_]]], n: int) -> bool:
    """True when S(β) of these lines repeats every 360°/N only, not more often.

    S(β) = Σ_h |Σ_q Y_q·e^{iqβ}|² holds the terms e^{i(q − q')β} of the offsets of one harmonic,
    so its period is 2π/g, g the gcd of those differences (all multiples of N).
    """
    g = 0
    for _, k in lines:
        for d in np.abs(k[1:] - k[0]):
            g = math.gcd(g, int(d))
    return g == n


def sideband_lines(
    m: int, n: int, top: float, rigid: int = RIGID_RING_ORDERS
) -> list[tuple[int, NDArray[np.int_]]]:
    """Per mesh harmonic h: the planet-pass lines k ≡ 0 (mod N), rigid < |k − h·M| < 2N, k < top.

    Harmonics with h·M ≡ 0 (mod N) are left out: their lines sit at q = ±N only, whose score
    |W_N·e^{iNβ}·Y₊ + W_−N·e^{−iNβ}·Y₋|² repeats every 180°/N — it is as high at the mid-point
    between two passes as at a pass, so it adds nothing to the estimate and dilutes its branch
    contrast (with the band limited to the tracker's orders they can dominate the energy).

    Parameters
    ----------
    m : int
        Mesh periods per carrier revolution M.
    n : int
        Planets N.
    top : float
        Highest carrier order read (exclusive).
    rigid : int
        Largest |q| left out for the ring's rigid-body motion.
    """
    out = []
    for h in range(1, int(top // m) + 1):
        if (h * m) % n == 0:
            continue
        k = np.arange(h * m - 2 * n + 1, h * m + 2 * n)
        k = k[(k % n == 0) & (np.abs(k - h * m) > rigid) & (k < top)]
        if k.size:
            out.append((h, k))
    return out


def sideband_line_sets(m: int, n: int, top: float) -> list[list[tuple[int, NDArray[np.int_]]]]:
    """The line sets to try, in order: beyond :data:`WEIGHT_RING_ORDERS` when those lines
    still fix the pass (:func:`_resolves_pass`; 4 and more planets: for 16/24/65 the lines
    beyond ±2 repeat every 40°), then beyond :data:`RIGID_RING_ORDERS`.

    Parameters
    ----------
    m : int
        Mesh periods per carrier revolution M.
    n : int
        Planets N.
    top : float
        Highest carrier order read (exclusive).
    """
    narrow = sideband_lines(m, n, top)
    wide = sideband_lines(m, n, top, WEIGHT_RING_ORDERS)
    return [wide, narrow] if wide and _resolves_pass(wide, n) else [narrow]
