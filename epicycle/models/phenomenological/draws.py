"""The random properties of one simulated machine and record, drawn from one seed.

Everything a real machine does not tell you in advance is drawn here, per record: mesh
harmonic amplitudes and phases, the sun–ring mesh phase offset, pass-window width and floor,
structural resonances (1.5–6 kHz, 1–5 % damping), the fault's tooth and flank and its
modulation and impact strengths, the ring defect's position, shaft unbalance, carrier
eccentricity, line frequency and its harmonics, the pink share of the noise and the sensor
gain error. Ranges follow the orders of magnitude of Feng & Zuo (2012), Lei et al. (2014,
"Condition monitoring and fault diagnosis of planetary gearboxes: a review", Measurement 48)
and Randall & Antoni (2011, "Rolling element bearing diagnostics — a tutorial", MSSP 25) for
impact-excited resonances. :func:`draw_machine` is a pure function of the generator state, so a
seed gives the same record.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from epicycle.models.phenomenological.paths import PassWindow

RESONANCE_BAND_HZ = (1500.0, 6000.0)
MAX_HARMONICS = 6
#: Impact amplitude at severity 1 over the first ring-mesh harmonic (uniform range): on the
#: best path a severe defect's impacts peak at 2–6× the healthy vibration RMS (≈ half the
#: first harmonic), a clearly impulsive signal at 30 dB SNR that sinks into 6 dB noise
#: outside its resonance band; severity 0.5 halves it.
IMPACT_PER_MESH = (1.0, 3.0)


@dataclass(frozen=True)
class Resonance:
    """One structural resonance: natural frequency (Hz), damping ratio, relative gain."""

    freq_hz: float
    damping: float
    gain: float


@dataclass(frozen=True)
class MachineDraw:
    """Random properties of one record (module docstring); amplitudes in m/s² at the
    reference speed before the sensor gain.
    """

    ring_amplitudes: tuple[float, ...]
    ring_phases_rad: tuple[float, ...]
    sun_amplitudes: tuple[float, ...]
    sun_phases_rad: tuple[float, ...]
    sun_ring_offset_cycles: float
    planet_scatter: tuple[float, ...]
    window: PassWindow
    ring_path_width_rev: float
    sun_path_gain: float
    sun_path_share: float
    level_exponent: float
    resonances: tuple[Resonance, ...]
    impact_amplitude: float
    impact_jitter: float
    modulation_depth: float
    modulation_phase_rad: float
    modulation_width_cycles: float
    fault_tooth_rev: float
    ring_defect_rev: float
    flank: str
    unbalance_sun: float
    unbalance_carrier: float
    unbalance_phases_rad: tuple[float, float]
    eccentricity: float
    eccentricity_phase_rad: float
    line_hz: float
    line_amplitudes: tuple[float, ...]
    line_phases_rad: tuple[float, ...]
    pink_share: float
    gain: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-able copy (recording metadata)."""
        d = asdict(self)
        d["window"] = {"width_rev": self.window.width_rev, "floor": self.window.floor}
        return d


def _harmonics(
    rng: np.random.Generator, first: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    ratios = rng.uniform(0.25, 0.8, MAX_HARMONICS - 1)
    amps = first * np.concatenate(([1.0], np.cumprod(ratios)))
    return tuple(amps.tolist()), tuple(rng.uniform(-np.pi, np.pi, MAX_HARMONICS).tolist())


def draw_machine(
    rng: np.random.Generator,
    n_planets: int,
    fs_hz: float,
    *,
    flank: str | None = None,
    gain: float | None = None,
    planet_scatter: bool = True,
    confounders: bool = True,
    fault_rng: np.random.Generator | None = None,
) -> MachineDraw:
    """Draw one record's random properties.

    Parameters
    ----------
    rng : numpy.random.Generator
        Seeded generator (the only source of randomness).
    n_planets : int
        Number of planets N.
    fs_hz : float
        Sample rate, Hz (resonances are kept below 0.45·fs).
    flank : {"ring", "sun", "both"}, optional
        Loaded flank of a planet fault (random when ``None``).
    gain : float, optional
        Sensor gain error (log-uniform 0.5–2 when ``None``).
    planet_scatter : bool
        Per-planet mesh amplitude scatter (±10 %; off for analytic checks).
    confounders : bool
        Shaft unbalance, carrier eccentricity and line frequency (off: all zero).
    fault_rng : numpy.random.Generator, optional
        Source of the fault's properties (tooth, flank, ring-defect position, modulation and
        impact strength), so that one machine can carry different faults; default ``rng``.

    Returns
    -------
    MachineDraw
    """
    first = float(np.exp(rng.uniform(np.log(1.0), np.log(5.0))))
    ring_a, ring_p = _harmonics(rng, first)
    sun_a, sun_p = _harmonics(rng, first * rng.uniform(0.3, 0.8))
    scatter = rng.uniform(0.9, 1.1, n_planets) if planet_scatter else np.ones(n_planets)
    top = min(RESONANCE_BAND_HZ[1], 0.45 * fs_hz)
    n_res = int(rng.integers(1, 4))
    res_gain = rng.uniform(0.3, 1.0, n_res)
    resonances = tuple(
        Resonance(float(rng.uniform(RESONANCE_BAND_HZ[0], top)), float(rng.uniform(0.01, 0.05)), g)
        for g in (res_gain / res_gain.sum()).tolist()
    )
    spacing = 1.0 / n_planets
    window = PassWindow(float(rng.uniform(0.15, 0.35) * spacing), float(rng.uniform(0.03, 0.2)))
    on = 1.0 if confounders else 0.0
    line_first = on * first * rng.uniform(0.01, 0.1)
    machine = dict(
        ring_amplitudes=ring_a,
        ring_phases_rad=ring_p,
        sun_amplitudes=sun_a,
        sun_phases_rad=sun_p,
        sun_ring_offset_cycles=float(rng.uniform(0.0, 1.0)),
        planet_scatter=tuple(scatter.tolist()),
        window=window,
        ring_path_width_rev=float(rng.uniform(0.1, 0.3)),
        sun_path_gain=float(rng.uniform(0.3, 0.7)),
        sun_path_share=float(rng.uniform(0.5, 0.9)),
        level_exponent=float(rng.uniform(1.0, 2.0)),
        resonances=resonances,
        unbalance_sun=on * first * float(rng.uniform(0.02, 0.15)),
        unbalance_carrier=on * first * float(rng.uniform(0.02, 0.15)),
        unbalance_phases_rad=(float(rng.uniform(-np.pi, np.pi)), float(rng.uniform(-np.pi, np.pi))),
        eccentricity=on * float(rng.uniform(0.0, 0.1)),
        eccentricity_phase_rad=float(rng.uniform(-np.pi, np.pi)),
        line_hz=float(rng.choice([50.0, 60.0])),
        line_amplitudes=tuple((line_first * np.array([1.0, 0.5, 0.3, 0.2])).tolist()),
        line_phases_rad=tuple(rng.uniform(-np.pi, np.pi, 4).tolist()),
        pink_share=float(rng.uniform(0.0, 0.6)),
        gain=float(gain if gain is not None else np.exp(rng.uniform(np.log(0.5), np.log(2.0)))),
    )
    fr = rng if fault_rng is None else fault_rng
    return MachineDraw(
        **machine,  # type: ignore[arg-type]
        impact_amplitude=float(first * fr.uniform(*IMPACT_PER_MESH)),
        impact_jitter=float(fr.uniform(0.05, 0.25)),
        modulation_depth=float(fr.uniform(0.15, 0.4)),
        modulation_phase_rad=float(fr.choice([-1.0, 1.0]) * fr.uniform(0.1, 0.4)),
        modulation_width_cycles=float(fr.uniform(0.4, 1.0)),
        fault_tooth_rev=float(fr.uniform(0.0, 1.0)),
        ring_defect_rev=float(fr.uniform(0.0, 1.0)),
        flank=flank if flank is not None else str(fr.choice(["ring", "sun", "both"])),
    )
