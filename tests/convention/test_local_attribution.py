"""The local-path planet averages name the spalled planet on the LPM bench, both planet sets.

The LPM ring sensor hears the planets through their pass windows and through the ring's
rigid-body motion, which spreads a spall over the neighbours' windowed averages (see
``test_sensor_angle.test_planet_spall_is_attributed_to_its_planet`` for the margin that
leaves). One planet hunting period (24 carrier revolutions) is averaged.
"""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.models import simulate
from epicycle.models.lpm.defects import ToothDefect
from epicycle.pipeline import evidence as ev
from epicycle.pipeline.indicator_table import (
    PLANETARY_ANTI_ALIAS,
    PlanetaryContext,
    carrier_windows,
)
from epicycle.pipeline.resample import order_track
from epicycle.pipeline.speed.tacho import speed_profile
from epicycle.pipeline.tsa.local_separation import local_planet_averages
from epicycle.pipeline.tsa.windows import default_window_revs
from tests.convention import FS_HZ, LOAD_NM, REACTION_SET, SPEED_RPM, TEST_SET, bench_with

#: Long enough for one 24-revolution window at 1500 rpm of the sun (4.94 carrier rev/s).
DURATION_S = 5.2


#: Read over the planets' common floor (:func:`epicycle.pipeline.evidence.planet_fault_dbs`): a
#: planet-2 spall at 90° read 6.6/5.3/1.7 dB on planets 1/2/3 over each planet's own floor,
#: which its own revolution-to-revolution variation inflates (issue #17).
CASES = [
    (beta, angles, planet)
    for beta, angles in ((90.0, TEST_SET), (300.0, REACTION_SET))
    for planet in (1, 2, 3)
]


@pytest.mark.parametrize(("beta", "angles", "planet"), CASES)
def test_local_evidence_names_the_spalled_planet(
    beta: float, angles: tuple[float, ...], planet: int
) -> None:
    cfg = bench_with(beta, angles)
    rec = simulate(
        cfg,
        defects=(ToothDefect("planet-spall", 0.5, 0.3, planet=planet - 1),),
        speed_rpm=SPEED_RPM,
        load_nm=LOAD_NM,
        duration_s=DURATION_S,
        fs_hz=FS_HZ,
    )
    ctx = PlanetaryContext.from_config(cfg, "acc_ring")
    ang = order_track(
        rec,
        speed_profile(rec, cfg),
        channel="acc_ring",
        shaft="carrier",
        samples_per_rev=ctx.samples_per_rev,
        max_order=ctx.max_order,
        train=ctx.train,
        anti_alias=PLANETARY_ANTI_ALIAS,
    )
    (win,) = carrier_windows(ang, default_window_revs(cfg))
    local = local_planet_averages(win, ctx.stage, beta, ctx.settings, convergence=False)
    db = np.array(ev.planet_fault_dbs(local, ctx.stage))
    others = np.delete(db, planet - 1)
    assert int(np.argmax(db)) == planet - 1, db
    assert db[planet - 1] > others.max() + 2.0, db
