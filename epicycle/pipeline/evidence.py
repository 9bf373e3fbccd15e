"""Planetary fault evidence: levels at the kinematic fault orders over the local noise floor.

Two kinds of evidence, both in dB over a noise floor measured in the same data:

Separated averages (locates the component)
    A local tooth fault of a gear repeats once per revolution of its own average, so it puts
    energy into the orders of that average that are neither mesh harmonics nor shaft orders.
    The floor is the same set of orders in the average's ``noise_samples`` (half the
    difference of the averages of even and odd carrier revolutions, :mod:`.tsa`): a healthy,
    noise-only average reads ≈ 0 dB whatever the noise colour (the local-path planet averages
    share one floor, :func:`planet_fault_dbs`). Orders where another component
    leaks coherently are excluded: a sun tooth meets the same planet teeth every
    g = gcd(Z_s, Z_p) teeth, so sun faults appear in planet averages only at multiples of
    Z_p/g and planet faults in the sun average only at multiples of Z_s/g (McFadden 1991,
    J. Sound Vib. 144; McFadden 1994, J. Vib. Acoust. 116). Ring faults are carrier
    synchronous: they are read in the carrier TSA at multiples of the planet-pass order N
    (every planet hits the defect once per carrier revolution) outside the clusters of
    healthy planet-pass sidebands h·M ± j·N (docs/spec.md §2, :func:`epicycle.kinematics.
    ring_sensor_lines`).

Envelope and order spectra (independent of the separation)
    The ring sensor sees every planet through its pass window, so only the fault lines that
    survive the planet summation appear (McFadden & Smith 1985; Feng & Zuo 2012, "Vibration
    signal models for fault diagnosis of planetary gearboxes", J. Sound Vib. 331). With the
    per-planet fault rate r (carrier orders: M/Z_s for the sun, M/Z_p for a planet), the
    window spectrum W_m (:func:`epicycle.kinematics.hann_lobe_spectrum`) and the sun-mesh
    phase −h·Z_s·α_n/2π, a sun fault puts lines at h·M + q·r + m weighted by
    |Σ_n exp(2πi (m − q − h·Z_s)·α_n/2π)|·W_m (equally spaced planets: only
    m ≡ q + h·Z_s mod N survive; h = 0, q = N, m = 0 is the classical N·|f_s − f_c| of the
    envelope spectrum); a fault on one planet has no summation, so lines h·M + q·r + m
    carry W_m for every m. The envelope spectrum (h = 0) and the order spectrum of the
    non-synchronous part about mesh harmonics 1–3 (h ≥ 1) are both read; each predicted line
    is compared with the median of its neighbouring bins. The spectra cannot tell which planet
    is faulty, and lines of sun and planet faults interleave, so they support the separated
    averages rather than replace them.

Which of this evidence, and which of its thresholds, transfer beyond the LPM (measured on the
phenomenological simulator): docs/evidence-transfer.md.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from epicycle.core import AngleSignal, FloatArray
from epicycle.errors import SignalError
from epicycle.kinematics import PlanetaryStage, classify_phasing, hann_lobe_spectrum
from epicycle.pipeline.tsa.averages import SyncAverage, mesh_per_carrier_rev

#: Highest mesh harmonic whose neighbourhood holds evidence (orders above are mostly filtered).
EVIDENCE_HARMONICS = 3
#: Healthy planet-pass sidebands on each side of a mesh harmonic (ring_sensor_lines default 3·N).
REGULAR_PLANET_PASS_SIDEBANDS = 3


def _ratio_db(signal_power: float, noise_power: float) -> float:
    if not noise_power > 0 or not np.isfinite(signal_power):
        return float("nan")
    return float(10.0 * np.log10(max(signal_power, 1e-300) / noise_power))


def order_power(x: FloatArray, orders: NDArray[np.int_]) -> float:
    """Mean-square content of one period ``x`` at the given orders (Parseval), unit²."""
    spec = np.fft.rfft(x) / x.size
    return float(2.0 * np.sum(np.abs(spec[orders]) ** 2))


def leak_period(stage: PlanetaryStage, member: str) -> int:
    """Order period at which the other gear leaks coherently into ``member``'s average.

    A sun tooth meets the same planet teeth every g = gcd(Z_s, Z_p) teeth (module
    docstring): ``"planet"`` → Z_p/g, ``"sun"`` → Z_s/g.
    """
    teeth = stage.planet_teeth if member == "planet" else stage.sun_teeth
    return teeth // math.gcd(stage.sun_teeth, stage.planet_teeth)


def fault_orders(avg: SyncAverage, *, leak_period: int = 0, shaft_orders: int = 1) -> FloatArray:
    """Orders of a gear's own average where its local faults show (module docstring).

    Orders 1 … (EVIDENCE_HARMONICS + ½)·teeth that are not mesh harmonics, not shaft orders
    (≤ ``shaft_orders``) and not multiples of ``leak_period`` (0: none excluded).
    """
    top = min(avg.samples_per_rev // 2 - 1, int((EVIDENCE_HARMONICS + 0.5) * avg.teeth))
    k = np.arange(shaft_orders + 1, top + 1)
    keep = k % avg.teeth != 0
    if leak_period > 0:
        keep &= k % leak_period != 0
    return np.asarray(k[keep], dtype=np.float64)


def average_fault_db(avg: SyncAverage, orders: FloatArray) -> float:
    """Power of ``avg`` at ``orders`` over the power of its ``noise_samples`` there, dB."""
    k = orders.astype(int)
    if k.size == 0:
        return float("nan")
    return _ratio_db(order_power(avg.samples, k), order_power(avg.noise_samples, k))


def planet_fault_db(avg: SyncAverage, stage: PlanetaryStage) -> float:
    """Fault evidence of one planet from its separated average, dB over its noise floor."""
    leak = leak_period(stage, "planet")
    return average_fault_db(avg, fault_orders(avg, leak_period=leak))


def planet_fault_dbs(avgs: list[SyncAverage], stage: PlanetaryStage) -> list[float]:
    """Fault evidence of each planet over the planets' common noise floor, dB.

    The N planet averages of one window come from the same signal and revolutions, so their
    noise floors are equal; the floor is the median over the planets of their
    ``noise_samples`` power at the fault orders. A planet's own half-difference also holds
    its fault's revolution-to-revolution variation (an LPM planet spall raises it 15-50×
    above the healthy floor in the kept orders), so dividing each planet by its own floor
    penalises the faulty planet and can name a neighbour (issue #17). Same fault orders and
    leak exclusion as :func:`planet_fault_db`.

    Parameters
    ----------
    avgs : list of SyncAverage
        The separated planet averages of one window (same teeth and samples per rev).
    stage : PlanetaryStage
        The planetary stage.

    Returns
    -------
    list of float
        dB per planet, in the order of ``avgs`` (NaN when no order or no floor).
    """
    if not avgs:
        return []
    leak = leak_period(stage, "planet")
    k = fault_orders(avgs[0], leak_period=leak).astype(int)
    if k.size == 0:
        return [float("nan")] * len(avgs)
    floor = float(np.median([order_power(a.noise_samples, k) for a in avgs]))
    return [_ratio_db(order_power(a.samples, k), floor) for a in avgs]


def sun_fault_db(avg: SyncAverage, stage: PlanetaryStage) -> float:
    """Fault evidence of the sun from the sun average, dB over its noise floor."""
    leak = leak_period(stage, "sun")
    return average_fault_db(avg, fault_orders(avg, leak_period=leak))


def ring_fault_orders(n_samples: int, stage: PlanetaryStage) -> FloatArray:
    """Carrier orders where a ring defect shows in the carrier TSA and healthy lines do not.

    Multiples of N (of 1 for unequal spacing), above the shaft order, up to
    (EVIDENCE_HARMONICS + ½)·M, farther than REGULAR_PLANET_PASS_SIDEBANDS·N from every mesh
    harmonic h·M.
    """
    m = mesh_per_carrier_rev(stage)
    equal = classify_phasing(stage).spacing == "equal"
    step = stage.n_planets if equal else 1
    top = min(n_samples // 2 - 1, int((EVIDENCE_HARMONICS + 0.5) * m))
    k = np.arange(step, top + 1, step)
    k = k[k > 1]
    distance = np.abs(k - m * np.round(k / m))
    return np.asarray(k[distance > REGULAR_PLANET_PASS_SIDEBANDS * step], dtype=np.float64)


def ring_fault_db(carrier: SyncAverage, stage: PlanetaryStage) -> float:
    """Fault evidence of the ring from the carrier TSA, dB over its noise floor."""
    return average_fault_db(carrier, ring_fault_orders(carrier.samples_per_rev, stage))


# --------------------------------------------------------------------------- envelope spectrum


@dataclass(frozen=True)
class FaultLine:
    """A predicted envelope-spectrum line: carrier order and weight relative to the strongest."""

    order: float
    weight: float


def _planet_sum(stage: PlanetaryStage, q: int, m: int, h: int, planets: list[int]) -> float:
    """|Σ_n exp(2πi (m − q − h·Z_s) α_n/2π)|/N over the contributing planets."""
    alpha = np.asarray(stage.planet_angles_rad)[planets] / (2 * math.pi)
    k = m - q - h * stage.sun_teeth
    return float(abs(np.sum(np.exp(2j * np.pi * k * alpha))) / len(planets))


def _lines(
    stage: PlanetaryStage,
    rate: float,
    planets: list[int],
    phase_per_planet: bool,
    harmonics: range,
    mesh_harmonic: int = 0,
) -> list[FaultLine]:
    """Lines h·M + q·rate + m (h = ``mesh_harmonic``; h = 0: the envelope spectrum).

    Around a mesh harmonic (h ≥ 1) the fault harmonics q run on both sides (±q); the planet
    sum includes the sun-mesh phase −h·Z_s·α_n/2π (docs/spec.md §3 mesh phasing).
    """
    n = stage.n_planets
    centre = mesh_harmonic * mesh_per_carrier_rev(stage)
    signs = (1, -1) if mesh_harmonic else (1,)
    raw: dict[float, float] = {}
    for q in (sign * q for q in harmonics for sign in signs):
        for m in range(-n, n + 1):
            order = abs(centre + q * rate + m)
            if order < 0.5:
                continue
            s = _planet_sum(stage, q, m, mesh_harmonic, planets) if phase_per_planet else 1.0
            w = s * float(hann_lobe_spectrum(np.array([m]), n)[0]) / abs(q)
            key = round(order, 9)
            raw[key] = max(raw.get(key, 0.0), w)
    top = max(raw.values(), default=0.0)
    lines = [FaultLine(o, w / top) for o, w in raw.items() if top > 0 and w >= 0.3 * top]
    return sorted(lines, key=lambda line: -line.weight)


@functools.lru_cache(maxsize=32)
def sun_fault_lines(stage: PlanetaryStage) -> list[FaultLine]:
    """Envelope lines of a local sun fault that survive the planet summation (carrier orders).

    Harmonics q = 2 … max(N, 2) of the per-planet rate M/Z_s (q = N with m = 0 is the
    classical N·|f_s − f_c|). q = 1 is left out: its lines q·(M/Z_s) + m with m ≡ 1 (mod N)
    are the sun's own rotation orders plus planet-pass orders, where a sun run-out or
    imbalance shows as strongly as a tooth fault (seen on LPM bench simulations).
    """
    rate = mesh_per_carrier_rev(stage) / stage.sun_teeth
    planets = list(range(stage.n_planets))
    return _lines(stage, rate, planets, True, range(2, max(stage.n_planets, 2) + 1))


@functools.lru_cache(maxsize=32)
def planet_fault_lines(stage: PlanetaryStage) -> list[FaultLine]:
    """Envelope lines of a local (one-flank) fault on one planet (carrier orders)."""
    rate = mesh_per_carrier_rev(stage) / stage.planet_teeth
    return _lines(stage, rate, [0], False, range(1, 4))


@functools.lru_cache(maxsize=32)
def sun_sideband_lines(stage: PlanetaryStage) -> list[FaultLine]:
    """Order-spectrum sidebands of a local sun fault about mesh harmonics 1 … 3 that survive
    the planet summation (q = ±2 … ±max(N, 2), as :func:`sun_fault_lines`).
    """
    rate = mesh_per_carrier_rev(stage) / stage.sun_teeth
    planets = list(range(stage.n_planets))
    q = range(2, max(stage.n_planets, 2) + 1)
    return [
        line for h in (1, 2, 3) for line in _lines(stage, rate, planets, True, q, mesh_harmonic=h)
    ]


@functools.lru_cache(maxsize=32)
def planet_sideband_lines(stage: PlanetaryStage) -> list[FaultLine]:
    """Order-spectrum sidebands of a one-planet fault about mesh harmonics 1 … 3."""
    rate = mesh_per_carrier_rev(stage) / stage.planet_teeth
    return [
        line
        for h in (1, 2, 3)
        for line in _lines(stage, rate, [0], False, range(1, 4), mesh_harmonic=h)
    ]


def non_synchronous(sig: AngleSignal, carrier: SyncAverage) -> AngleSignal:
    """Whole revolutions of ``sig`` minus the tiled carrier TSA (the non-synchronous part)."""
    n = sig.n_revs * sig.samples_per_rev
    x = sig.samples[:n] - np.tile(carrier.samples, sig.n_revs)
    return AngleSignal(x, sig.shaft, sig.samples_per_rev, sig.times_s[:n], sig.start_rev)


def envelope_order_signal(sig: AngleSignal, carrier: SyncAverage) -> AngleSignal:
    """Hilbert envelope of the non-synchronous part of the mesh band (carrier angle).

    The carrier TSA is subtracted first (removing the healthy mesh and planet-pass lines),
    then the band from M/2 carrier orders to Nyquist is demodulated (Randall 2011,
    *Vibration-based Condition Monitoring*, ch. 5, envelope analysis).
    """
    ns = non_synchronous(sig, carrier)
    env = _envelope(ns.samples, ns.samples_per_rev, carrier.teeth / 2)
    return AngleSignal(env, ns.shaft, ns.samples_per_rev, ns.times_s, ns.start_rev)


def _envelope(x: FloatArray, samples_per_rev: int, low_order: float) -> FloatArray:
    """|analytic signal| of the orders ≥ ``low_order`` of ``x`` (one-sided spectrum × 2)."""
    n = x.size
    spec = np.fft.rfft(x)
    k = np.arange(spec.size) * samples_per_rev / n
    one_sided = np.zeros(n, dtype=np.complex128)
    keep = (k >= low_order) & (np.arange(spec.size) < (n + 1) // 2)
    one_sided[: spec.size][keep] = 2.0 * spec[keep]
    return np.asarray(np.abs(np.fft.ifft(one_sided)), dtype=np.float64)


@functools.lru_cache(maxsize=8)
def _hann(n: int) -> FloatArray:
    w = np.hanning(n + 1)[:-1]  # periodic Hann
    w.setflags(write=False)
    return w


def _order_amplitudes(
    x: FloatArray, n_revs: int, max_order: float
) -> tuple[FloatArray, FloatArray]:
    """Hann-windowed peak-amplitude order spectrum up to ``max_order`` (orders, amplitude).

    Same estimate as :func:`epicycle.pipeline.spectra.order_spectrum` with ``window="hann"``,
    with the window cached: it runs twice per indicator window (bench_pipeline).
    """
    w = _hann(x.size)
    keep = int(max_order * n_revs) + 1
    amp = 2.0 * np.abs(np.fft.rfft(x * w)[:keep]) / w.sum()
    amp[0] /= 2.0
    return np.arange(amp.size) / n_revs, np.asarray(amp, dtype=np.float64)


def line_levels_db(
    orders: FloatArray, amplitude: FloatArray, lines: list[FaultLine], half_width: int = 12
) -> FloatArray:
    """Each line's amplitude over the median of its neighbouring bins (±``half_width``), dB.

    The line's own bin is the largest of the 3 bins nearest to its order (leakage); the floor
    excludes ±2 bins around it.

    Parameters
    ----------
    orders : ndarray
        Order axis of the spectrum (uniform bins).
    amplitude : ndarray
        Amplitude at each order.
    lines : list of FaultLine
        The lines (order, label) to measure.
    half_width : int
        Bins on each side that form the local noise floor.
    """
    d = float(orders[1] - orders[0])
    out = np.full(len(lines), np.nan)
    c = np.round((np.array([line.order for line in lines]) - orders[0]) / d).astype(int)
    ok = (c - half_width >= 0) & (c + half_width < orders.size)
    if not ok.any():
        return out
    c = c[ok]
    peak = np.max(amplitude[c[:, None] + np.arange(-1, 2)], axis=1)
    offsets = np.r_[np.arange(-half_width, -2), np.arange(3, half_width + 1)]
    floor = np.median(amplitude[c[:, None] + offsets], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        out[ok] = np.where(floor > 0, 20.0 * np.log10(peak / floor), np.nan)
    return out


def _strongest(spec_orders: FloatArray, amp: FloatArray, lines: list[FaultLine]) -> float:
    levels = line_levels_db(spec_orders, amp, lines)
    return float(np.nanmax(levels)) if np.any(np.isfinite(levels)) else float("nan")


def spectral_evidence_db(
    sig: AngleSignal, carrier: SyncAverage, stage: PlanetaryStage
) -> dict[str, float]:
    """Sun and planet fault lines in the envelope and order spectra: strongest level, dB.

    Keys ``sun_env_db``, ``planet_env_db`` (envelope order spectrum, :func:`sun_fault_lines`,
    :func:`planet_fault_lines`) and ``sun_sideband_db``, ``planet_sideband_db`` (order spectrum
    of the non-synchronous part about the mesh harmonics). The spectra cannot tell which
    planet. Needs at least a few carrier revolutions for the lines to separate from integer
    orders.
    """
    if sig.n_revs < 4:
        raise SignalError(f"spectral evidence: {sig.n_revs} carrier revs, at least 4 needed")
    ns = non_synchronous(sig, carrier).samples
    env = _envelope(ns, sig.samples_per_rev, carrier.teeth / 2)
    top = (EVIDENCE_HARMONICS + 0.5) * carrier.teeth + 1
    env_o, env_a = _order_amplitudes(env, sig.n_revs, top)
    raw_o, raw_a = _order_amplitudes(ns, sig.n_revs, top)
    return {
        "sun_env_db": _strongest(env_o, env_a, sun_fault_lines(stage)),
        "planet_env_db": _strongest(env_o, env_a, planet_fault_lines(stage)),
        "sun_sideband_db": _strongest(raw_o, raw_a, sun_sideband_lines(stage)),
        "planet_sideband_db": _strongest(raw_o, raw_a, planet_sideband_lines(stage)),
    }
