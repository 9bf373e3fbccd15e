"""epicycle: condition-monitoring diagnostics for planetary gearboxes.

Stable entry points (ARCHITECTURE.md "Python API")::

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
    "load_config",
]
