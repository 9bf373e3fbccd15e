"""Baselines: healthy indicator distributions per operating bin, limits, fused health indicators.

A baseline is a JSON document (never pickle), versioned by ``schema_version`` and validated on
load (errors name the dotted key). It holds, for each indicator and operating bin
(speed × load, plus the pooled bin ``all``), a tail model (:mod:`epicycle.rules.thresholds`)
whose limits at the designed ``pfa_alert`` / ``pfa_alarm`` are reported with their intervals;
for each component a fused health indicator (HI); detection rates when faulty data was given;
and provenance.

Limit intervals count *runs*, not windows: when the healthy table says which run (``case``) or
recording each window came from, every tail is fitted with ``n_eff`` = the number of distinct
runs in its bin, since windows of one run share its operating point and scatter
(:mod:`epicycle.rules.thresholds`, effective sample size). Schema version 2 adds that ``n_eff``
and the defect model of the faulty runs (``provenance.defect_model``); version-1 documents,
which lack both, still load (their intervals count windows).

Fused health indicator (Bechhoefer & Bernhard 2007, "A generalized process for optimal
threshold setting in HUMS", IEEE Aerospace Conf.): each indicator of the component is mapped
to a z-score through its transform and healthy mean/spread in the window's operating bin, the
z-vector is whitened through the healthy correlation (Ledoit–Wolf shrinkage, Ledoit & Wolf
2004, so few samples still give a positive definite matrix), and HI = √(zᵀ R⁻¹ z). Under H0
with Gaussian z, HI² of a *new* window is Hotelling T² with estimated mean and covariance:
HI² · n(n−p)/(p(n+1)(n−1)) ~ F(p, n−p) (Tracy, Young & Mason 1992, phase-II limit), which
gives the HI limits and widens them when n is small. Rules with ``fusion = "max"`` use the
one-sided max-z HI of :mod:`epicycle.rules.fusion` instead (the shipped component rules).

Operating-point normalisation (:mod:`epicycle.rules.normalise`): when the healthy table has
speed/load columns and enough windows, each indicator's expected healthy trend over the
operating envelope is regressed out before any tail is fitted; limits, z-scores and PD then
refer to normalised values (``Baseline.prepare``).

Commissioning update (:func:`commission`): the prior (LPM) NIG belief of each transformed
indicator is rescaled to ``prior_strength`` ν0 pseudo-observations and updated conjugately with
the machine's healthy windows, so the data dominate once n ≫ ν0 (Murphy 2007); the HI
correlation is the ν0-weighted mix of prior and data correlations (the posterior mean under an
inverse-Wishart prior of ν0 degrees of freedom, Gelman et al. 2013 §3.6). Without a prior
the flat-prior posterior of the data alone is used. Commissioning on recordings (planetary
indicators with a gearbox, generic descriptors without) is :mod:`epicycle.rules.commissioning`;
limits for records shorter than one window are :mod:`epicycle.rules.window_classes`.
"""

from __future__ import annotations

from epicycle.rules.baseline.commission import (
    commission,
    recording_predictive,
)
from epicycle.rules.baseline.fit import (
    build_baseline,
    detection_rates,
    health_fusions,
    health_groups,
)
from epicycle.rules.baseline.schema import (
    ALL,
    MIN_BIN_GROUPS,
    MIN_BIN_SAMPLES,
    READABLE_VERSIONS,
    SCHEMA_VERSION,
    Baseline,
    BinDoc,
    Bins,
    DefectDoc,
    DefectModelDoc,
    HealthDoc,
    IndicatorDoc,
    Limit,
    NigDoc,
    Provenance,
    TailDoc,
    TransformDoc,
    WindowDoc,
    baseline_from_dict,
    hotelling_limit,
    indicator_columns,
    load_baseline,
    mahalanobis,
    shrunk_correlation,
)
from epicycle.rules.baseline.schema import _column as _column

__all__ = [
    "ALL",
    "MIN_BIN_GROUPS",
    "MIN_BIN_SAMPLES",
    "READABLE_VERSIONS",
    "SCHEMA_VERSION",
    "Baseline",
    "BinDoc",
    "Bins",
    "DefectDoc",
    "DefectModelDoc",
    "HealthDoc",
    "IndicatorDoc",
    "Limit",
    "NigDoc",
    "Provenance",
    "TailDoc",
    "TransformDoc",
    "WindowDoc",
    "baseline_from_dict",
    "build_baseline",
    "commission",
    "detection_rates",
    "health_fusions",
    "health_groups",
    "hotelling_limit",
    "indicator_columns",
    "load_baseline",
    "mahalanobis",
    "recording_predictive",
    "shrunk_correlation",
]
