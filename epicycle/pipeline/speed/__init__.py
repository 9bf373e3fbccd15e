"""Speed from a recording: tacho pulses to a speed profile (:mod:`.tacho`, which also dispatches to
the vibration-only estimate), tacholess speed from vibration (:mod:`.tacholess`,
:mod:`.tacholess_ridge`).

The public names of :mod:`epicycle.pipeline.speed.tacho` are re-exported here, so
``from epicycle.pipeline.speed import speed_profile`` keeps working.
"""

from __future__ import annotations

from epicycle.kinematics import shaft_profile
from epicycle.pipeline.speed.tacho import (
    FLAG_EXTRA_REMOVED,
    FLAG_GOOD,
    FLAG_INDEX_GAP,
    FLAG_INSERTED,
    FLAG_MISSING_BEFORE,
    FLAG_OUTLIER,
    KNOTS_PER_PULSE,
    MIN_REVS_FOR_JOINT,
    MIN_TACHO_QUALITY,
    PulseTrain,
    band_errors,
    clean_pulses,
    detect_edges,
    profile_from_edges,
    profile_from_speed_channel,
    smooth_knots,
    speed_profile,
    speed_quality,
    tacho_profile,
)

__all__ = [
    "FLAG_EXTRA_REMOVED",
    "FLAG_GOOD",
    "FLAG_INDEX_GAP",
    "FLAG_INSERTED",
    "FLAG_MISSING_BEFORE",
    "FLAG_OUTLIER",
    "KNOTS_PER_PULSE",
    "MIN_REVS_FOR_JOINT",
    "MIN_TACHO_QUALITY",
    "PulseTrain",
    "band_errors",
    "clean_pulses",
    "detect_edges",
    "profile_from_edges",
    "profile_from_speed_channel",
    "shaft_profile",
    "smooth_knots",
    "speed_profile",
    "speed_quality",
    "tacho_profile",
]
