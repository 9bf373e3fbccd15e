"""Locate the configs shipped with epicycle (in a wheel or in a source checkout)."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def configs_dir() -> Path:
    """Folder of shipped configs: ``epicycle/configs`` (wheel) or ``configs/`` (checkout)."""
    for candidate in (_PACKAGE / "configs", _PACKAGE.parent / "configs"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError("epicycle's shipped configs folder is missing from this installation")


def config_path(name: str) -> Path:
    """Path of a shipped config, e.g. ``config_path("cantabria_b2b.toml")``."""
    path = configs_dir() / name
    if not path.is_file():
        shipped = sorted(p.name for p in configs_dir().iterdir())
        raise FileNotFoundError(f"no shipped config {name!r}; shipped are {shipped}")
    return path
