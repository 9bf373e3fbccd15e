"""Shared fixtures: configs and the optional real-data folder (``EPICYCLE_DATA``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from epicycle.config import GearboxConfig, load_config

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The real-data folder named by ``EPICYCLE_DATA``; skips the test when unset."""
    value = os.environ.get("EPICYCLE_DATA")
    if not value:
        pytest.skip("EPICYCLE_DATA is not set")
    path = Path(value)
    if not path.is_dir():
        pytest.skip(f"EPICYCLE_DATA={value} is not a folder")
    return path


@pytest.fixture(scope="session")
def bench_config() -> GearboxConfig:
    """The study's back-to-back bench (configs/cantabria_b2b.toml)."""
    return load_config(CONFIGS / "cantabria_b2b.toml")


@pytest.fixture(scope="session")
def minimal_config() -> GearboxConfig:
    """The minimal config of docs/architecture.md."""
    return load_config(CONFIGS / "minimal.toml")
