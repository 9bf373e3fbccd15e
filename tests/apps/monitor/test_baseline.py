"""The production path: the shipped rules with a baseline (fused health indicators)."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from epicycle.acquisition.mcap_io import iter_blocks
from epicycle.config import load_config
from epicycle.pipeline.streaming import IndicatorStream, StreamSettings
from epicycle.rules import build_baseline, load_rules
from tests.apps.monitor import run_events, write_mcap
from tests.apps.monitor.conftest import CONFIG


@pytest.mark.slow
def test_shipped_rules_with_a_commissioned_baseline(
    streams_dir, faulty_mcap, healthy_mcap, tmp_path
) -> None:
    """Baseline fitted on other healthy seeds; the monitor then judges fresh streams."""
    cfg = load_config(CONFIG)
    tables = []
    for seed in (61, 62, 63, 64, 65):
        path = write_mcap(streams_dir / f"commission_{seed}.mcap", 90.0, seed=seed)
        tables.append(IndicatorStream(cfg, StreamSettings(24)).run(iter_blocks(path)))
    healthy = pd.concat(tables, ignore_index=True)
    assert len(healthy) >= 90
    base = build_baseline(healthy, rules=load_rules(), extractor={"window_revs": 24})
    bpath = tmp_path / "B.json"
    base.save(bpath)
    faulty = run_events(f"mcap://{faulty_mcap}", tmp_path / "f.db", None, baseline=bpath)
    raised = [r for r in faulty if r["kind"].endswith("_raised")]
    assert raised
    assert {r["component"] for r in raised} <= {"planet"}  # the spall, not the sun or ring
    assert all(r["indicator"].startswith("hi:planet") for r in raised)
    assert all(r["baseline_hash"] for r in faulty)
    start = json.loads(faulty[0]["payload_json"])
    assert start["baseline_hash"] == faulty[0]["baseline_hash"]
    healthy_run = run_events(f"mcap://{healthy_mcap}", tmp_path / "h.db", None, baseline=bpath)
    assert not [r for r in healthy_run if r["kind"].endswith("_raised")]
