"""The separated averages kept apart by planet: planets and one sun average per planet's window.

:func:`.averages.separate` assembles the windows of all N planets into one sun average. Kept
apart, the N sun averages are N estimates of the same thing: every planet meets every sun
tooth, so the sun's own (tooth-synchronous) content is common to all of them, while the
additive noise of disjoint samples is independent, and content that is not sun-synchronous
(other shafts, the planet-pass modulation, lines at fixed frequencies of a steady record)
enters each of them through a different pass window and tooth offset. Their spread is then a
noise floor of the sun average measured without the even/odd split of the revolutions, which
fails when the sun tooth at the pass centre advances by an odd count per carrier revolution:
even revolutions then weight other teeth than odd ones, and deterministic content leaks into
the half-difference (issue #17, docs/evidence-transfer.md). McFadden (1991, J. Sound Vib.
144) for the windowing and assembly.
"""

from __future__ import annotations

from epicycle.core import AngleSignal, FloatArray
from epicycle.kinematics import PlanetaryStage
from epicycle.pipeline.tsa.averages import (
    SeparationSettings,
    SyncAverage,
    _fill_empty,
    _pass_samples,
    _planets_from,
    _sun_bins,
    _weighted_bin_mean,
)


def separate_by_planet(
    sig: AngleSignal,
    stage: PlanetaryStage,
    sensor_angle_deg: float,
    settings: SeparationSettings | None = None,
) -> tuple[list[SyncAverage], list[FloatArray]]:
    """Planet averages and, per planet's pass window, its own average of the sun.

    Same windows and planet averages as :func:`.averages.separate`; the n-th sun average is
    the weighted mean, per sun bin, of the samples of planet n's windows only (bins no window
    covered are interpolated, as there).

    Parameters
    ----------
    sig : AngleSignal
        The ring sensor (or its envelope) in carrier angle, whole revolutions.
    stage : PlanetaryStage
        The planetary stage.
    sensor_angle_deg : float
        Sensor angle in the carrier frame at angle 0, degrees.
    settings : SeparationSettings, optional
        Window and samples per tooth (default :class:`.averages.SeparationSettings`).

    Returns
    -------
    tuple
        (``planet1`` … ``planetN`` averages, N sun averages of Z_s·Q samples each).
    """
    passes, m, q = _pass_samples(sig, stage, sensor_angle_deg, settings or SeparationSettings())
    n_bins = stage.sun_teeth * q
    suns = []
    for ps, bins in zip(passes, _sun_bins(passes, stage, q), strict=True):
        avg, wsum = _weighted_bin_mean(ps.x, bins, ps.w, n_bins)
        suns.append(_fill_empty(avg, wsum > 0))
    return _planets_from(passes, stage, m, q, sig.unit), suns
