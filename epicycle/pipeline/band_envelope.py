"""Resonance-band envelope in carrier angle: where tooth impacts ring, above the kept orders.

The planetary chain order-tracks the ring sensor with an anti-alias low-pass at its kept
orders ((EVIDENCE_HARMONICS + ½)·M carrier orders, :mod:`.indicator_table`), so content above
that band is removed, not folded into the fault orders. A local tooth fault, however, shows
most clearly where its impacts excite structural resonances, typically 1.5–6 kHz, above the
low mesh harmonics (Randall 2011, *Vibration-based Condition Monitoring*, ch. 5; McFadden &
Smith 1985 for the planet-pass transfer path of a ring sensor). This module demodulates that
band instead of folding it:

1. the band lies in what the tracker's low-pass removes, above its stop edge at the top
   carrier speed (``TRANSITION · max_order · f_hi``, :func:`resonance_band_hz`): of the
   bands of width fs/8 there, the one whose complex envelope has the largest spectral
   kurtosis (:func:`select_band`; Antoni 2006, 2007), so the machine's own resonance;
2. its squared envelope (:func:`squared_envelope`, from one FFT, critically decimated) is a
   low-frequency signal that carries each impact's time and the pass-window weight of the
   path it took;
3. the envelope is order-tracked in carrier angle on the same grid as the vibration, with
   the anti-alias low-pass, so the separated averages of :mod:`.tsa` and the fault orders of
   :mod:`.evidence` apply to it unchanged: a planet's tooth fault repeats once per planet
   revolution in that planet's envelope average, a sun fault in the sun's, a ring defect (fixed
   in space, met by every planet once per carrier revolution) at multiples of N in the
   carrier average.

The levels are read in dB against a noise null measured in the same window (the sun over
the spread of its per-planet averages, each planet against the other planets, the ring over
its carrier TSA's even/odd half-difference, :func:`band_evidence_db`), so they do not depend
on the sensor gain, the resonances' frequencies or the simulator that made the record.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import fft as sp_fft
from scipy.fft import next_fast_len

from epicycle.core import AngleSignal, Channel, FloatArray, Recording, SpeedProfile
from epicycle.kinematics import GearTrain, PlanetaryStage, shaft_profile
from epicycle.pipeline import evidence as ev
from epicycle.pipeline.envelope import spectral_kurtosis
from epicycle.pipeline.resample import TRANSITION, order_track
from epicycle.pipeline.tsa import averages as tsa
from epicycle.pipeline.tsa.averages import SyncAverage
from epicycle.pipeline.tsa.by_planet import separate_by_planet
from epicycle.pipeline.tsa.windows import carrier_windows

#: The band must span at least this fraction of the channel's Nyquist frequency to be read.
MIN_BAND_FRACTION = 0.1
#: Width of the demodulated band, fraction of the sample rate (Nyquist/4: level 2 of the
#: kurtogram, wide enough for a resonance of 1–5 % damping at a few kHz).
BAND_FRACTION = 1.0 / 8.0
#: Length of the record's end on which the band's spectral kurtosis is estimated, s.
SK_EXCERPT_S = 2.0
#: Cosine taper at each end of the record before its FFT, s.
END_TAPER_S = 0.01
#: Samples per mesh tooth of the envelope's angle grid (rounded up to a multiple of N): the
#: envelope of an impact train is read up to about 3 harmonics of a gear's mesh order in its
#: average, half the vibration's resolution, at half its cost.
ENVELOPE_SAMPLES_PER_TOOTH = 6
#: Highest carrier order kept in the envelope, mesh orders (below 0.45 of its grid's rate).
ENVELOPE_MESH_ORDERS = 2.5


def envelope_grid(mesh: int, n_planets: int) -> tuple[int, float]:
    """(samples per tooth Q, highest kept carrier order) of the envelope's carrier grid.

    Parameters
    ----------
    mesh : int
        Mesh events per carrier revolution M.
    n_planets : int
        Number of planets N (Q is a multiple of N, so the planets' bin offsets are whole).
    """
    q = n_planets * math.ceil(ENVELOPE_SAMPLES_PER_TOOTH / n_planets)
    return q, min(0.45 * mesh * q, ENVELOPE_MESH_ORDERS * mesh)


def resonance_band_hz(
    speed: SpeedProfile,
    fs_hz: float,
    *,
    max_order: float,
    train: GearTrain,
    top_carrier_hz: float | None = None,
) -> tuple[float, float] | None:
    """(low, high) edges of the band above the carrier tracker's kept orders, Hz.

    The low edge is the tracker's stop edge at the top carrier speed: ``top_carrier_hz`` (the
    configured ``[operating]`` maximum, so that every record and stream segment of a machine
    reads the same band), else the record's own top speed. ``None`` when less than
    :data:`MIN_BAND_FRACTION` of the Nyquist frequency lies above it.

    Parameters
    ----------
    speed : SpeedProfile
        Speed profile of any shaft of ``train``.
    fs_hz : float
        Sample rate of the channel, Hz.
    max_order : float
        Highest carrier order the tracking keeps.
    train : GearTrain
        The gear train (moves the profile to the carrier).
    top_carrier_hz : float, optional
        Highest carrier speed of the machine, rev/s.
    """
    f_hi = top_carrier_hz
    if f_hi is None:
        carrier = speed if speed.shaft == "carrier" else shaft_profile(speed, train, "carrier")
        # the tracker's band edge at the top speed (plan_resampling's band_hz), from the knots
        rate = np.abs(np.diff(carrier.angle_rev) / np.diff(carrier.times_s))
        f_hi = float(rate.max()) if rate.size else 0.0
    if not f_hi > 0:
        return None
    nyquist = fs_hz / 2.0
    low = TRANSITION * max_order * f_hi
    if not math.isfinite(low) or nyquist - low < MIN_BAND_FRACTION * nyquist:
        return None
    return low, nyquist


def select_band(x: FloatArray, fs_hz: float, low_hz: float) -> tuple[float, float]:
    """The band above ``low_hz`` whose complex envelope is most impulsive, (low, high) Hz.

    Read on the first :data:`SK_EXCERPT_S` of ``x`` (a stream's first segment holds the same
    samples, so stream and batch choose the same band). Candidates: bands of width
    :data:`BAND_FRACTION`·fs starting every half width from ``low_hz`` (level 2 of Antoni's
    kurtogram grid, shifted above the kept orders), else the whole band above ``low_hz``; the
    one of largest spectral kurtosis (:func:`.envelope.spectral_kurtosis`; Antoni 2006,
    MSSP 20(2)) of its critically sampled complex envelope wins: the record's own resonance.

    Parameters
    ----------
    x : ndarray
        Samples of the record.
    fs_hz : float
        Sample rate, Hz.
    low_hz : float
        Lowest frequency of the band, Hz.
    """
    n = 8 * next_fast_len(math.ceil(min(x.size, SK_EXCERPT_S * fs_hz) / 8))
    y = np.asarray(x[:n], dtype=np.float32)
    spectrum = sp_fft.rfft(y - np.float32(np.mean(y)), n)
    first = math.ceil(low_hz * n / fs_hz)
    size = n // 8  # a fast FFT length
    bins = [(a, a + size) for a in range(first, n // 2 - size + 1, size // 2)]
    if not bins:
        return low_hz, fs_hz / 2.0
    scores = [spectral_kurtosis(sp_fft.ifft(spectrum[a:b])) for a, b in bins]
    a, b = bins[int(np.argmax(scores))]
    return a * fs_hz / n, b * fs_hz / n


def squared_envelope(
    x: FloatArray, fs_hz: float, band_hz: tuple[float, float]
) -> tuple[FloatArray, float]:
    """Squared envelope of the band ``band_hz`` of ``x``, critically decimated.

    From one FFT of the record (ends tapered over :data:`END_TAPER_S`, so the circular
    transform has no jump): the band's bins, shifted to zero frequency on a grid D times
    coarser, give the complex envelope at fs/D, where D is the largest integer with band
    width ≤ fs/(2D) (the squared envelope's two-sided band then fits its rate).

    Parameters
    ----------
    x : ndarray
        Samples of the record.
    fs_hz : float
        Sample rate, Hz.
    band_hz : tuple of float
        (low, high) edges of the band, Hz.

    Returns
    -------
    tuple
        (|analytic band signal|² at the samples 0, D, 2D, … of ``x``, the rate fs/D in Hz).
    """
    # single precision: rounding noise ≈ −140 dB re the signal, half the FFT time
    y = np.asarray(x, dtype=np.float32) - np.float32(np.mean(x))
    taper = min(y.size // 8, math.ceil(END_TAPER_S * fs_hz))
    if taper > 1:
        ramp = (0.5 - 0.5 * np.cos(np.pi * np.arange(taper) / taper)).astype(np.float32)
        y[:taper] *= ramp
        y[-taper:] *= ramp[::-1]
    lo, hi = band_hz
    step = max(1, math.floor(fs_hz / (2.0 * (hi - lo))))
    n_fft = step * next_fast_len(math.ceil(y.size / step))
    spectrum = sp_fft.rfft(y, n_fft)
    m = n_fft // step
    a = math.ceil(lo * n_fft / fs_hz)
    band = spectrum[a : min(math.floor(hi * n_fft / fs_hz), a + m // 2)]
    # |analytic signal| at sample k·step is (2/n_fft)·|Σ_j X[a+j] e^{2πi jk/m}|; one sample
    # more than the record spans, so the envelope covers the vibration's last sample
    c = sp_fft.ifft(band, m) * (2.0 * m / n_fft)
    count = min(m, math.ceil(y.size / step) + 1)
    env = np.abs(c[:count]) ** 2
    return np.asarray(env, dtype=np.float64), fs_hz / step


def band_envelope_signal(
    rec: Recording,
    speed: SpeedProfile,
    *,
    channel: str,
    grid: tuple[int, float],
    train: GearTrain,
    band_hz: tuple[float, float],
) -> AngleSignal | None:
    """Squared envelope of ``band_hz`` of ``channel`` in carrier angle (module docstring).

    Parameters
    ----------
    rec : Recording
        The recording (one gap-free stretch of ``channel``).
    speed : SpeedProfile
        Its speed profile.
    channel : str
        Accelerometer channel.
    grid : tuple
        (samples per carrier revolution, highest kept carrier order) of the envelope
        (:func:`envelope_grid`).
    train : GearTrain
        The gear train.
    band_hz : tuple of float
        The band (:func:`resonance_band_hz`, :func:`select_band`), Hz.

    Returns
    -------
    AngleSignal or None
        The envelope (unit²) in whole carrier revolutions; ``None`` when the channel has
        gaps (the batch table tracks each gap-free stretch on its own).
    """
    ch = rec[channel]
    if ch.gaps:
        return None
    env, rate = squared_envelope(ch.samples, ch.fs_hz, band_hz)
    unit = f"({ch.unit})^2" if ch.unit else ""
    env_ch = Channel(ch.name, env, rate, ch.quantity, unit, ch.t0_s)
    return order_track(
        Recording([env_ch], source=rec.source),
        speed,
        channel=channel,
        shaft="carrier",
        samples_per_rev=grid[0],
        max_order=grid[1],
        train=train,
        anti_alias=True,
    )


def band_windows(
    band: AngleSignal | None, wins: list[AngleSignal], window_revs: int | None
) -> list[AngleSignal | None]:
    """The windows of the envelope ``band`` matching ``wins`` (same revolutions), else None.

    Parameters
    ----------
    band : AngleSignal, optional
        The envelope in carrier angle (:func:`band_envelope_signal`).
    wins : list of AngleSignal
        The windows of the vibration.
    window_revs : int, optional
        Their length, carrier revolutions (``carrier_windows``' argument).
    """
    if band is None:
        return [None] * len(wins)
    envs = carrier_windows(band, window_revs)
    if [(e.start_rev, e.n_revs) for e in envs] != [(w.start_rev, w.n_revs) for w in wins]:
        return [None] * len(wins)
    return list(envs)


def band_fault_orders(avg: SyncAverage, stage: PlanetaryStage, leak_period: int) -> FloatArray:
    """Fault orders of a separated envelope average, clear of its regular content.

    The squared envelope of a ring sensor is the mesh impacts (carrier orders h·M, h = 0 the
    envelope's mean) seen through the planets' pass windows, i.e. lines h·M ± j·N (McFadden &
    Smith 1985), of which :data:`.evidence.REGULAR_PLANET_PASS_SIDEBANDS`·N per side are
    taken as regular (:func:`.evidence.ring_fault_orders`). In an average of a gear of Z
    teeth they fall at h·Z ± j·N·Z/M, mostly between its integer orders, and leak into the
    neighbours (McFadden 1991); with the first sidebands of distributed faults (run-out,
    eccentricity: Randall 1982, J. Mech. Des. 104) they are the regular part of the average
    (Stewart 1977's difference signal removes the same). The fault orders of
    :func:`.evidence.fault_orders` farther than that span from every h·Z (h ≥ 0) remain.

    Parameters
    ----------
    avg : SyncAverage
        The separated average (its ``teeth`` Z and samples per rev).
    stage : PlanetaryStage
        The planetary stage (N, M).
    leak_period : int
        Orders where another component leaks coherently (:func:`.evidence.fault_orders`).
    """
    k = ev.fault_orders(avg, leak_period=leak_period)
    sidebands = ev.REGULAR_PLANET_PASS_SIDEBANDS * stage.n_planets
    span = sidebands * avg.teeth / tsa.mesh_per_carrier_rev(stage)
    return np.asarray(k[np.abs(k - avg.teeth * np.round(k / avg.teeth)) > span], np.float64)


def _order_spectra(x: list[FloatArray], k: NDArray[np.int_]) -> NDArray[np.complex128]:
    """Complex order lines ``k`` of each period in ``x`` (rows), normalised like Parseval."""
    return np.asarray([np.fft.rfft(v)[k] / v.size for v in x], dtype=np.complex128)


def _ratio_db(signal: float, floor: float) -> float:
    return float(10.0 * np.log10(signal / floor)) if floor > 0 and signal > 0 else float("nan")


def sun_band_db(suns: list[FloatArray], stage: PlanetaryStage) -> float:
    """Sun evidence of the envelope: mean of the N per-planet sun averages over their spread, dB.

    Every planet meets every sun tooth, so a sun fault is common to the N sun averages of
    :func:`.tsa.by_planet.separate_by_planet`; noise, and content that is not
    sun-synchronous, differ between them. Power of their mean at :func:`band_fault_orders`
    over its noise power estimated from their spread, Σ_n |A_n − Ā|²/(N(N−1)): a noise-only
    envelope reads 0 dB with the spread of an F(2K, 2K(N−1)) ratio, K the number of orders.

    Parameters
    ----------
    suns : list of ndarray
        The per-planet sun averages (one sun revolution each, same grid).
    stage : PlanetaryStage
        The planetary stage.
    """
    n = len(suns)
    if n == 0:
        return float("nan")
    grid = SyncAverage(
        name="sun", samples=suns[0], teeth=stage.sun_teeth, n_averages=0.0, noise_rms=0.0,
        coverage=1.0, convergence=np.zeros(0), noise_samples=np.zeros_like(suns[0]),
    )  # fmt: skip
    k = band_fault_orders(grid, stage, ev.leak_period(stage, "sun")).astype(int)
    if n < 2 or k.size == 0:
        return float("nan")
    a = _order_spectra(suns, k)
    mean = a.mean(axis=0)
    floor = float(np.sum(np.abs(a - mean) ** 2)) / (n * (n - 1))
    return _ratio_db(float(np.sum(np.abs(mean) ** 2)), floor)


def planet_band_dbs(planets: list[SyncAverage], stage: PlanetaryStage) -> list[float]:
    """Planet evidence of the envelope: each planet against the others, dB.

    A local fault is on one planet; what all planets share (the same healthy tooth pattern,
    the leak of other shafts into identical windows) is not its evidence. Planet n reads the
    power of A_n − Ā_(others) at :func:`band_fault_orders`, scaled by (N−1)/N, over the
    others' own spread Σ_(j≠n) |A_j − Ā_(others)|²/(N−2): the floor does not hold planet
    n's fault, so the faulty planet reads its fault and its neighbours read low; a
    noise-only envelope reads 0 dB (F(2K, 2K(N−2)) ratio). NaN with fewer than 3 planets.

    Parameters
    ----------
    planets : list of SyncAverage
        The separated planet averages of one window.
    stage : PlanetaryStage
        The planetary stage.
    """
    n = len(planets)
    if n < 3:
        return [float("nan")] * n
    k = band_fault_orders(planets[0], stage, ev.leak_period(stage, "planet")).astype(int)
    if k.size == 0:
        return [float("nan")] * n
    a = _order_spectra([p.samples for p in planets], k)
    out = []
    for i in range(n):
        others = np.delete(a, i, axis=0)
        centre = others.mean(axis=0)
        signal = float(np.sum(np.abs(a[i] - centre) ** 2)) * (n - 1) / n
        floor = float(np.sum(np.abs(others - centre) ** 2)) / (n - 2)
        out.append(_ratio_db(signal, floor))
    return out


def band_evidence_db(
    band: AngleSignal | None,
    stage: PlanetaryStage,
    sensor_angle_deg: float,
    window: str = "hann",
) -> dict[str, float]:
    """``planet<k>_band_db``, ``sun_band_db``, ``ring_band_db`` of one envelope window.

    The envelope separated like the vibration (same sensor angle and windows), each planet
    against the others (:func:`planet_band_dbs`), the sun over the spread of its per-planet
    averages (:func:`sun_band_db`), both at the orders clear of the envelope's regular
    content (:func:`band_fault_orders`), so a healthy gearbox's envelope reads a noise null
    (issue #17: the even/odd floor of :mod:`.evidence` read a healthy LPM sun at −25 … +25
    dB in steady records); the ring at :func:`.evidence.ring_fault_orders` of the carrier TSA
    over its own floor (orders clear of the mesh and pass lines: a ring defect's sharp,
    fixed-path impacts, not the smooth pass modulation). NaN without an envelope.

    Parameters
    ----------
    band : AngleSignal, optional
        The envelope in carrier angle, whole revolutions of one window.
    stage : PlanetaryStage
        The planetary stage.
    sensor_angle_deg : float
        Sensor angle of the separation, degrees.
    window : str
        Pass-window shape of the separation (:func:`.tsa.averages.pass_window`), default width.
    """
    keys = [f"planet{k + 1}_band_db" for k in range(stage.n_planets)] + ["sun_band_db"]
    if band is None:
        return dict.fromkeys([*keys, "ring_band_db"], float("nan"))
    m = tsa.mesh_per_carrier_rev(stage)
    settings = tsa.SeparationSettings(window=window, samples_per_tooth=band.samples_per_rev // m)
    planets, suns = separate_by_planet(band, stage, sensor_angle_deg, settings)
    values = [*planet_band_dbs(planets, stage), sun_band_db(suns, stage)]
    out = dict(zip(keys, values, strict=True))
    out["ring_band_db"] = ev.ring_fault_db(tsa.carrier_tsa(band, stage), stage)
    return out
