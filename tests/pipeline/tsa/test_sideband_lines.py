"""Line sets of the sideband pass-phase estimate: rigid-ring orders out, the pass still fixed."""

from __future__ import annotations

import numpy as np

from epicycle.pipeline.tsa.sideband_lines import sideband_line_sets, sideband_lines


def _offsets(lines: list[tuple[int, np.ndarray]], m: int) -> dict[int, list[int]]:
    return {h: sorted(int(q) for q in k - h * m) for h, k in lines}


def test_three_planets_keep_the_q2_lines_that_fix_the_pass() -> None:
    """16/24/65: beyond ±2 the lines of every harmonic are 9 orders apart (S repeats every
    40°), so only the rotation/translation orders 0, ±1 are left out.
    """
    sets = sideband_line_sets(65, 3, 283.5)
    assert len(sets) == 1
    got = _offsets(sets[0], 65)
    assert got[1] == [-5, -2, 4]
    assert got[2] == [-4, 2, 5]
    assert 3 not in got  # 3·65 ≡ 0 (mod 3): lines at ±N only
    wide = _offsets(sideband_lines(65, 3, 283.5, rigid=2), 65)
    assert all(np.gcd.reduce(np.diff(q)) == 9 for q in wide.values())


def test_four_planets_try_the_lines_beyond_q2_first() -> None:
    """19/31/81: beyond ±2 the offsets still differ by 4 (the pass fixed mod 90°)."""
    wide, narrow = sideband_line_sets(81, 4, 283.5)
    assert _offsets(wide, 81) == {1: [-5, 3, 7], 2: [-6, 6], 3: [-7, -3, 5]}
    assert _offsets(narrow, 81) == {1: [-5, 3, 7], 2: [-6, -2, 2, 6], 3: [-7, -3, 5]}
