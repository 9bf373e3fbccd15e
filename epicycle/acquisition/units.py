"""Unit labels → SI, and construction of SI channels from raw reader output.

Every reader hands its raw samples and the file's unit label to :func:`make_channel`, which
converts to the SI unit of the quantity (g → m/s², mV → V, U/min → rpm, ...) with the
factors of the SI brochure (BIPM 2019, 9th ed.; standard gravity g_n = 9.80665 m/s², CGPM
1901) and turns NaN runs into declared gaps. Unknown labels are kept verbatim with quantity
``"other"`` and logged, so that nothing is silently rescaled.

The project keeps rotational speed in rpm and torque in N·m (docs/architecture.md channel
conventions), so those are the "SI" targets of speed and torque here.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from epicycle.core import STANDARD_GRAVITY_M_PER_S2 as STANDARD_GRAVITY_M_PER_S2
from epicycle.core import Channel, SensorInfo, sensitivity_v_per_m_s2

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class UnitInfo:
    """What a unit label means: the SI label, the factor to it, the physical quantity."""

    si_unit: str
    factor: float
    quantity: str


def _entries() -> dict[str, UnitInfo]:
    g = STANDARD_GRAVITY_M_PER_S2
    table: dict[tuple[str, ...], UnitInfo] = {
        ("m/s^2", "m/s2", "ms^-2", "ms-2", "m*s^-2"): UnitInfo("m/s^2", 1.0, "acceleration"),
        ("mm/s^2", "mm/s2"): UnitInfo("m/s^2", 1e-3, "acceleration"),
        ("g", "gn", "g0"): UnitInfo("m/s^2", g, "acceleration"),
        ("mg",): UnitInfo("m/s^2", 1e-3 * g, "acceleration"),
        ("m/s", "ms^-1"): UnitInfo("m/s", 1.0, "velocity"),
        ("mm/s",): UnitInfo("m/s", 1e-3, "velocity"),
        ("in/s", "ips"): UnitInfo("m/s", 0.0254, "velocity"),
        ("km/h", "kph", "kmh"): UnitInfo("m/s", 1.0 / 3.6, "velocity"),
        ("m",): UnitInfo("m", 1.0, "displacement"),
        ("mm",): UnitInfo("m", 1e-3, "displacement"),
        ("um", "µm", "μm", "micron"): UnitInfo("m", 1e-6, "displacement"),
        ("v", "volt", "volts"): UnitInfo("V", 1.0, "voltage"),
        ("mv", "millivolt", "millivolts"): UnitInfo("V", 1e-3, "voltage"),
        ("uv", "µv", "μv"): UnitInfo("V", 1e-6, "voltage"),
        ("rpm", "r/min", "rev/min", "1/min", "u/min", "min^-1", "min-1"): UnitInfo(
            "rpm", 1.0, "speed"
        ),
        ("rad/s",): UnitInfo("rpm", 60.0 / (2.0 * math.pi), "speed"),
        ("rev/s", "rps", "r/s"): UnitInfo("rpm", 60.0, "speed"),
        ("deg/s", "°/s"): UnitInfo("rpm", 60.0 / 360.0, "speed"),
        ("n*m", "nm", "n.m", "newton*meter", "newton*metre"): UnitInfo("N*m", 1.0, "torque"),
        ("kn*m", "knm", "kn.m"): UnitInfo("N*m", 1e3, "torque"),
        ("n", "newton"): UnitInfo("N", 1.0, "force"),
        ("kn",): UnitInfo("N", 1e3, "force"),
        ("rad",): UnitInfo("rad", 1.0, "angle"),
        ("deg", "°", "degree", "degrees"): UnitInfo("rad", math.pi / 180.0, "angle"),
        ("m/m", "strain"): UnitInfo("m/m", 1.0, "strain"),
        ("ue", "µe", "µε", "μe", "με", "microstrain"): UnitInfo("m/m", 1e-6, "strain"),
        ("pa",): UnitInfo("Pa", 1.0, "other"),
        ("kpa",): UnitInfo("Pa", 1e3, "other"),
        ("bar",): UnitInfo("Pa", 1e5, "other"),
    }
    return {label: info for labels, info in table.items() for label in labels}


UNITS: dict[str, UnitInfo] = _entries()
"""Normalised unit label → :class:`UnitInfo` (see :func:`normalise_label`)."""

#: SI unit label of each quantity (the invariant every reader's output satisfies).
SI_UNIT_OF: dict[str, str] = {
    "acceleration": "m/s^2",
    "velocity": "m/s",
    "displacement": "m",
    "tacho": "V",
    "voltage": "V",
    "speed": "rpm",
    "torque": "N*m",
    "force": "N",
    "angle": "rad",
    "strain": "m/m",
}

_BRACKETS = re.compile(r"^[\[(](.*)[\])]$")


def normalise_label(label: str) -> str:
    """Canonical spelling of a unit label, for table look-up.

    Case-folded, blanks removed, ``²``/``**2`` → ``^2``, ``·`` → ``*``; surrounding
    brackets dropped (``"[m/s²]"`` → ``"m/s^2"``).
    """
    text = label.strip()
    match = _BRACKETS.match(text)
    if match:
        text = match.group(1)
    text = text.replace("²", "^2").replace("**", "^").replace("·", "*").replace("⋅", "*")
    return "".join(text.split()).casefold()


def unit_info(label: str) -> UnitInfo | None:
    """The :class:`UnitInfo` of ``label``, or ``None`` when the label is unknown or empty."""
    return UNITS.get(normalise_label(label))


def to_si(samples: NDArray[np.float64], label: str) -> tuple[NDArray[np.float64], str, str]:
    """Convert samples given in ``label`` units to SI.

    Returns
    -------
    samples, si_unit, quantity
        Unknown labels are returned verbatim (factor 1) with quantity ``"other"``.
    """
    info = unit_info(label)
    if info is None:
        if label.strip():
            log.info("unknown unit label %r kept verbatim (quantity 'other')", label)
        return samples, label.strip(), "other"
    if info.factor == 1.0:
        return samples, info.si_unit, info.quantity
    return samples * info.factor, info.si_unit, info.quantity


def gaps_from_nan(samples: NDArray[np.float64]) -> tuple[tuple[int, int], ...]:
    """Half-open ``[start, stop)`` ranges of the non-finite runs of ``samples``."""
    bad = ~np.isfinite(samples)
    if not bad.any():
        return ()
    edges = np.flatnonzero(np.diff(np.concatenate(([0], bad.view(np.int8), [0]))))
    return tuple((int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True))


def make_channel(
    name: str,
    samples: ArrayLike,
    fs_hz: float,
    unit: str,
    *,
    quantity: str | None = None,
    t0_s: float = 0.0,
    sensor: SensorInfo | None = None,
) -> Channel:
    """A :class:`~epicycle.core.Channel` in SI units from a reader's raw samples.

    Parameters
    ----------
    name : str
        Channel name, kept verbatim.
    samples : array_like
        Raw samples in ``unit``; non-finite samples become declared gaps (NaN).
    fs_hz : float
        Sample rate, Hz.
    unit : str
        Unit label as written in the file.
    quantity : str, optional
        Quantity stated by the file; overrides the one implied by the unit when the unit
        is SI for that quantity already (``"tacho"`` in V, say).
    t0_s : float
        Time of the first sample, s.
    sensor : SensorInfo, optional
        Transducer metadata.
    """
    raw = np.asarray(samples, dtype=np.float64)
    values, si_unit, implied = to_si(raw, unit)
    if quantity is not None and SI_UNIT_OF.get(quantity) == si_unit:
        implied = quantity
    finite = np.isfinite(values)
    if not finite.all():
        values = np.where(finite, values, np.nan)  # ±inf are lost samples too
    return Channel(
        name=name,
        samples=values,
        fs_hz=fs_hz,
        quantity=implied,
        unit=si_unit,
        t0_s=t0_s,
        sensor=sensor,
        gaps=gaps_from_nan(values),
    )


def volts_to_acceleration(channel: Channel, sensitivity_mv_per_g: float) -> Channel:
    """Apply an accelerometer sensitivity to a channel recorded in volts.

    a [m/s²] = u [V] / (S [mV/g] · 1e-3 / g_n)  (IEEE Std 1451.4 TEDS convention: sensitivity
    at the reference frequency, volts per unit of the physical quantity).
    """
    v_per_unit = sensitivity_v_per_m_s2(sensitivity_mv_per_g)
    base = channel.sensor or SensorInfo()
    sensor = SensorInfo(base.location, base.direction, base.angle_deg, v_per_unit)
    return channel.with_samples(
        channel.samples / v_per_unit, quantity="acceleration", unit="m/s^2", sensor=sensor
    )


#: Standard DAQ sample rates: 2^a·3^b·5^c·7^d Hz (covers 1024·k, 25.6 kHz/51.2 kHz families,
#: 44.1/48/96 kHz audio, decimal rates), up to 10 MHz.
def _standard_rates() -> NDArray[np.float64]:
    rates = {
        2**a * 3**b * 5**c * 7**d
        for a in range(24)
        for b in range(3)
        for c in range(8)
        for d in range(3)
    }
    return np.array(sorted(r for r in rates if r <= 10_000_000), dtype=np.float64)


STANDARD_RATES_HZ = _standard_rates()


def snap_rate_hz(increment_s: float, significant_digits: int = 6) -> float:
    """Sample rate from a rounded sample increment, snapped to a standard DAQ rate.

    Formats that store the increment with few digits (UFF 58 writes ``%13.5e``, i.e. 6
    significant digits) lose the exact rate: 1/51200 s is stored as 1.95312e-05 s, which
    reads as 51200.13 Hz. A standard rate whose increment rounds to the stored one is
    taken instead; otherwise ``1/increment_s`` is returned unchanged.
    """
    if not math.isfinite(increment_s) or increment_s <= 0:
        raise ValueError(f"sample increment must be positive, got {increment_s!r}")
    exponent = math.floor(math.log10(increment_s))
    half_ulp = 0.5 * 10.0 ** (exponent - significant_digits + 1)
    lo, hi = 1.0 / (increment_s + half_ulp), 1.0 / (increment_s - half_ulp)
    raw = 1.0 / increment_s
    i = int(np.searchsorted(STANDARD_RATES_HZ, lo))
    candidates = STANDARD_RATES_HZ[i : int(np.searchsorted(STANDARD_RATES_HZ, hi, "right"))]
    if candidates.size == 0:
        return raw
    return float(candidates[np.argmin(np.abs(candidates - raw))])
