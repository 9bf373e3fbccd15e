"""Fixtures of the monitor tests: simulated bench streams as MCAP files and a rules file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.apps.monitor import CONFIG, ROOT, RULES_TOML, write_mcap

pytest.importorskip("mcap")
pytest.importorskip("epicycle.pipeline.resample")

__all__ = ["CONFIG", "ROOT"]
DURATION_S = 40.0
FAULT_FROM_S = 20.0


@pytest.fixture(scope="session")
def streams_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("monitor_streams")


@pytest.fixture(scope="session")
def rules_file(streams_dir: Path) -> Path:
    # literal levels in dB of planet fault evidence: healthy windows of this simulator read
    # -2…+2 dB (seed 0); with the anti-aliased chain (issue #17) a study-size planet-3 spall
    # reads 19–20 dB and spreads up to 5.3 dB onto its neighbours' windowed averages (12.6–13
    # and 1–2 dB when the kHz band was folded in); the tests run other seeds
    path = streams_dir / "rules.toml"
    path.write_text(RULES_TOML.format(alert=7.0, alert_off=5.0, alarm=10.0, alarm_off=8.0))
    return path


@pytest.fixture(scope="session")
def healthy_mcap(streams_dir: Path) -> Path:
    return write_mcap(streams_dir / "healthy.mcap", DURATION_S, seed=11)


@pytest.fixture(scope="session")
def faulty_mcap(streams_dir: Path) -> Path:
    return write_mcap(streams_dir / "faulty.mcap", DURATION_S, fault_from_s=FAULT_FROM_S, seed=12)
