"""What to simulate with the phenomenological model: regime, fault and acquisition."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

from epicycle.errors import ConfigError
from epicycle.models.phenomenological.faults import COMPONENTS
from epicycle.models.phenomenological.speed import REGIMES

#: LPM fault names (``epicycle simulate --fault``) and the component they damage.
FAULT_ALIASES = {
    "none": "none",
    "sun": "sun",
    "planet": "planet",
    "ring": "ring",
    "sun-crack": "sun",
    "planet-spall": "planet",
    "ring-spall": "ring",
}
FLANKS = ("ring", "sun", "both")


@dataclass(frozen=True)
class PhenoScenario:
    """One record of the phenomenological model.

    Parameters
    ----------
    regime : str
        ``stationary``, ``run-up``, ``run-down``, ``variable-speed``.
    speed_rpm : float
        Input-member speed of a stationary record, rpm.
    rpm_from, rpm_to : float
        Ramp ends (run-up/run-down) or limits (variable speed), rpm.
    fault : str
        ``none``, ``sun``, ``planet``, ``ring`` (or the LPM names ``sun-crack``,
        ``planet-spall``, ``ring-spall``).
    severity : float
        Fault size, 1 = the reference defect (0.5 and 1 are the two evaluation sizes).
    planet : int
        Damaged planet, 1-based.
    flank : str, optional
        Loaded flank of a planet fault: ``ring``, ``sun`` or ``both`` (random when ``None``).
    snr_db : float, optional
        Healthy vibration RMS over noise RMS, dB (no noise when ``None``).
    duration_s, fs_hz : float
        Record length (s) and sample rate (Hz).
    tacho_joint_error_rev : float
        Shift of the tape joint (last band), revolutions of the tacho shaft.
    gain : float, optional
        Sensor gain error (random log-uniform 0.5–2 when ``None``).
    confounders : bool
        Shaft unbalance, carrier eccentricity and line frequency.
    planet_scatter : bool
        ±10 % planet-to-planet mesh amplitude scatter.
    load_nm : float, optional
        Torque on the fixed ring; when given the record holds a ``torque`` channel (sun-shaft
        torque, N·m) as the LPM's does.
    """

    regime: str = "stationary"
    speed_rpm: float = 1500.0
    rpm_from: float = 600.0
    rpm_to: float = 1500.0
    fault: str = "none"
    severity: float = 1.0
    planet: int = 1
    flank: str | None = None
    snr_db: float | None = 20.0
    duration_s: float = 12.0
    fs_hz: float = 20480.0
    tacho_joint_error_rev: float = 0.0
    gain: float | None = None
    confounders: bool = True
    planet_scatter: bool = True
    load_nm: float | None = None

    def __post_init__(self) -> None:
        if self.regime not in REGIMES:
            raise ConfigError("regime", f"{self.regime!r} is not one of {REGIMES}")
        if self.fault not in FAULT_ALIASES:
            raise ConfigError("fault", f"{self.fault!r} is not one of {sorted(FAULT_ALIASES)}")
        if self.flank is not None and self.flank not in FLANKS:
            raise ConfigError("flank", f"{self.flank!r} is not one of {FLANKS}")
        for key in ("speed_rpm", "rpm_from", "rpm_to", "duration_s", "fs_hz"):
            value = float(getattr(self, key))
            if not math.isfinite(value) or value <= 0:
                raise ConfigError(key, f"must be a positive number, got {value}")
        if not math.isfinite(self.severity) or self.severity < 0:
            raise ConfigError("severity", f"must be a non-negative number, got {self.severity}")
        if self.gain is not None and not (math.isfinite(self.gain) and self.gain > 0):
            raise ConfigError("gain", f"must be a positive number, got {self.gain}")
        if self.duration_s * self.fs_hz < 64:
            raise ConfigError("duration_s", "the record would hold fewer than 64 samples")

    @property
    def component(self) -> str:
        """The damaged component: ``none``, ``sun``, ``planet`` or ``ring``."""
        comp = FAULT_ALIASES[self.fault]
        assert comp in COMPONENTS
        return comp

    def with_(self, **fields: Any) -> PhenoScenario:
        """A copy with ``fields`` replaced (unknown names are a ConfigError)."""
        unknown = set(fields) - set(asdict(self))
        if unknown:
            raise ConfigError(sorted(unknown)[0], "is not a PhenoScenario field")
        return replace(self, **fields)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able copy (recording metadata)."""
        return asdict(self)
