"""The phenomenological model behind the LPM's ``simulate()`` signature.

So that code written for the LPM (``epicycle.rules.montecarlo.run_cases(simulate=...)``)
can draw its cases from the independent model for *measurement*. Never build a baseline from
it: thresholds come from the LPM or from commissioning only (issue #17), or the check of
transfer is lost.
"""

from __future__ import annotations

from typing import Any

from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.errors import ConfigError
from epicycle.models.phenomenological.scenario import PhenoScenario
from epicycle.models.phenomenological.synth import simulate_phenomenological

#: LPM arguments that have no meaning here and are ignored when left at their defaults.
_IGNORED = ("variant", "bench", "smooth_harmonics", "gravity", "laws", "load_period_s")


def simulate_lpm_signature(
    cfg: GearboxConfig,
    *,
    regime: str = "stationary",
    fault: str = "none",
    severity: float = 1.0,
    speed_rpm: float | None = None,
    rpm_from: float | None = None,
    rpm_to: float | None = None,
    load_nm: float | None = None,
    duration_s: float = 10.0,
    fs_hz: float = 20480.0,
    seed: int | None = None,
    noise_snr_db: float | None = None,
    tacho_joint_error_rev: float = 0.0,
    **rest: Any,
) -> Recording:
    """:func:`simulate_phenomenological` with :func:`epicycle.models.simulate`'s arguments.

    Parameters
    ----------
    cfg : GearboxConfig
        The gearbox.
    regime : str
        stationary | run-up | run-down | variable-speed.
    fault : str
        none | sun-crack | planet-spall | ring-spall.
    severity : float
        Scale of the fault (1: the default severity).
    speed_rpm, rpm_from, rpm_to : float, optional
        Input speed (stationary), or the ramp's ends, rpm.
    load_nm : float, optional
        Load torque, N·m.
    duration_s : float
        Record length, s.
    fs_hz : float
        Sample rate, Hz.
    seed : int, optional
        Seed of the record.
    noise_snr_db : float, optional
        SNR over the healthy vibration, dB.
    tacho_joint_error_rev : float
        Tape-joint error, revolutions. All as for the LPM (the planet fault is on planet 1,
        as the LPM's).
    **rest
        Other LPM arguments: ``defects``, profiles and ``variable-load`` have no equivalent
        and are a ConfigError when given.

    Returns
    -------
    Recording
    """
    unknown = {k for k, v in rest.items() if v is not None and k not in _IGNORED}
    if unknown:
        raise ConfigError(sorted(unknown)[0], "has no equivalent in the phenomenological model")
    sc = PhenoScenario()
    fields: dict[str, Any] = {
        "regime": regime, "fault": fault, "severity": severity, "duration_s": duration_s,
        "fs_hz": fs_hz, "snr_db": noise_snr_db, "tacho_joint_error_rev": tacho_joint_error_rev,
        "load_nm": load_nm,
    }  # fmt: skip
    for key, value in (("speed_rpm", speed_rpm), ("rpm_from", rpm_from), ("rpm_to", rpm_to)):
        if value is not None:
            fields[key] = value
    return simulate_phenomenological(cfg, sc, seed=seed, **fields)
