"""epicycle: condition-monitoring diagnostics for planetary gearboxes.

Stable entry points (docs/architecture.md "Python API")::

    import epicycle
    cfg = epicycle.load_config("gearbox.toml")
"""

from __future__ import annotations

__version__ = "0.1.0"

from epicycle.config import GearboxConfig, load_config
from epicycle.core import AngleSignal, Channel, Recording, SpeedProfile
from epicycle.errors import (
    AcquisitionError,
    ConfigError,
    CorruptFileError,
    EpicycleError,
    MissingDependencyError,
    ModelError,
    SignalError,
    UnknownFormatError,
)

_LAZY = {
    "read": ("epicycle.acquisition", "read"),
    "write": ("epicycle.acquisition", "write"),
    "open_stream": ("epicycle.acquisition", "open_stream"),
    "diagnose": ("epicycle.rules", "diagnose"),
}
_SUBPACKAGES = ("acquisition", "pipeline", "models", "rules", "apps", "kinematics")


def __getattr__(name: str) -> object:
    """Lazy attributes: heavy sub-packages load on first use, not on ``import epicycle``."""
    import importlib

    if name in _LAZY:
        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    if name in _SUBPACKAGES:
        return importlib.import_module(f"epicycle.{name}")
    raise AttributeError(f"module 'epicycle' has no attribute {name!r}")


__all__ = [
    "AcquisitionError",
    "AngleSignal",
    "Channel",
    "ConfigError",
    "CorruptFileError",
    "EpicycleError",
    "GearboxConfig",
    "MissingDependencyError",
    "ModelError",
    "Recording",
    "SignalError",
    "SpeedProfile",
    "UnknownFormatError",
    "__version__",
    "diagnose",
    "load_config",
    "open_stream",
    "read",
    "write",
]
