"""Seeded mutation fuzzing of every reader family: read or clear error, never hang or crash.

A short run per family is part of the default suite; the full run (1000 mutations per
family, about a minute per family) is marked slow. Counts per family are printed (``-s``)
and written to ``$EPICYCLE_FUZZ_REPORT`` when set. Real seed files need ``EPICYCLE_DATA``;
without it the families fall back to files epicycle writes (TDMS and MDF4 have none).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from .fuzz import FAMILIES, WRITTEN_SEEDS, Outcome, fuzz_family

#: Characters a single damaged file may make the readers log at WARNING (the CLI's level).
MAX_LOG_CHARS = 2000


def _data_dir() -> Path | None:
    value = os.environ.get("EPICYCLE_DATA")
    return Path(value) if value and Path(value).is_dir() else None


def _check(outcome: Outcome, n: int) -> None:
    summary = outcome.as_dict()
    print(json.dumps({k: v for k, v in summary.items() if k != "examples"}))
    report = os.environ.get("EPICYCLE_FUZZ_REPORT")
    if report:
        with open(report, "a", encoding="utf-8") as f:
            f.write(json.dumps(summary) + "\n")
    assert summary["mutations"] == n
    bad = {k: summary["examples"].get(k) for k in ("hang", "crash", "escape")}
    assert summary["hangs"] == 0, bad
    assert summary["crashes"] == 0, bad
    assert summary["escapes"] == 0, bad
    # the mutations do reach the parsers: some files are refused, and the readers were run
    assert summary["clear_errors"] > 0
    assert summary["max_log_chars"] <= MAX_LOG_CHARS


def _available(family: str) -> bool:
    return _data_dir() is not None or family in WRITTEN_SEEDS


@pytest.mark.parametrize("family", FAMILIES)
def test_fuzz_quick(family: str) -> None:
    if not _available(family):
        pytest.skip("EPICYCLE_DATA is not set (no seed files for this family)")
    _check(fuzz_family(family, 60, data_dir=_data_dir(), seed=1), 60)


@pytest.mark.slow
@pytest.mark.parametrize("family", FAMILIES)
def test_fuzz_thousand_mutations(family: str) -> None:
    if not _available(family):
        pytest.skip("EPICYCLE_DATA is not set (no seed files for this family)")
    _check(fuzz_family(family, 1000, data_dir=_data_dir(), seed=0), 1000)
