"""Resonance-band envelope in carrier angle: where tooth impacts ring, above the kept orders.

The planetary chain order-tracks the ring sensor with an anti-alias low-pass at its kept
orders ((EVIDENCE_HARMONICS + ½)·M carrier orders, :mod:`.indicator_table`), so content above
that band is removed, not folded into the fault orders. A local tooth fault, however, shows
most clearly where its impacts excite structural resonances, typically 1.5–6 kHz, above the
low mesh harmonics (Randall 2011, *Vibration-based Condition Monitoring*, ch. 5; McFadden &
Smith 1985 for the planet-pass transfer path of a ring sensor). This module demodulates that
band instead of folding it:

1. the band lies in what the tracker's low-pass removes, above its stop edge at the top
   carrier speed (``TRANSITION · max_order · f_hi``, :func:`.resample.plan_resampling`): of the
   bands of width fs/8 there, the one whose complex envelope has the largest spectral
   kurtosis (:func:`select_band`; Antoni 2006, 2007), so each record's own resonance;
2. its squared envelope (:func:`squared_envelope`, from one FFT, critically decimated) is a
   low-frequency signal that carries each impact's time and the pass-window weight of the
   path it took;
3. the envelope is order-tracked in carrier angle on the same grid as the vibration, with
   the anti-alias low-pass, so the separated averages of :mod:`.tsa` and the fault orders of
   :mod:`.evidence` apply to it unchanged: a planet's tooth fault repeats once per planet
   revolution in that planet's envelope average, a sun fault in the sun's, a ring defect (fixed
   in space, met by every planet once per carrier revolution) at multiples of N in the
   carrier average.

The levels are read in dB over the noise floor of the same average (its even/odd
half-difference), so they do not depend on the sensor gain, the resonances' frequencies or
the simulator that made the record.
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
    speed: SpeedProfile, fs_hz: float, *, max_order: float, train: GearTrain
) -> tuple[float, float] | None:
    """(low, high) edges of the band above the carrier tracker's kept orders, Hz.

    ``None`` when the tracker keeps (nearly) the whole band, i.e. when less than
    :data:`MIN_BAND_FRACTION` of the Nyquist frequency lies above its stop edge.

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
    """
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


def select_band(
    spectrum: NDArray[np.complex128], fs_hz: float, n_fft: int, low_hz: float
) -> tuple[int, int]:
    """DFT bins [a, b) of the band above ``low_hz`` whose complex envelope is most impulsive.

    Candidates: bands of :data:`BAND_FRACTION`·n_fft bins (width fs/8) starting every half
    width from ``low_hz`` (level 2 of Antoni's kurtogram grid, shifted to the band above the kept
    orders), else the whole band above ``low_hz``; the one of largest spectral kurtosis
    (:func:`.envelope.spectral_kurtosis`; Antoni 2006, MSSP 20(2)) of its critically
    sampled complex envelope wins, so a record's own resonance is demodulated.

    Parameters
    ----------
    spectrum : ndarray
        ``rfft`` of the record over ``n_fft`` points.
    fs_hz : float
        Sample rate, Hz.
    n_fft : int
        FFT length.
    low_hz : float
        Lowest frequency of the band, Hz.
    """
    nyquist_bin = n_fft // 2
    first = math.ceil(low_hz * n_fft / fs_hz)
    size = int(BAND_FRACTION * n_fft)  # a fast FFT length (n_fft is a multiple of 8)
    bins = [(a, a + size) for a in range(first, nyquist_bin - size + 1, size // 2)]
    if not bins:
        bins = [(first, nyquist_bin)]
    scores = [spectral_kurtosis(sp_fft.ifft(spectrum[a:b])) for a, b in bins]
    return bins[int(np.argmax(scores))]


def squared_envelope(x: FloatArray, fs_hz: float, low_hz: float) -> tuple[FloatArray, float]:
    """Squared envelope of the most impulsive band above ``low_hz`` (:func:`select_band`).

    The band is chosen (:func:`select_band`) on the last :data:`SK_EXCERPT_S` of the
    record; the envelope is computed from one FFT of the record (ends tapered over
    :data:`END_TAPER_S`, so the circular transform has no jump): the band's bins, shifted
    to zero frequency on a grid D times coarser, give the complex envelope at fs/D, where D
    is the largest integer with band width ≤ fs/(2D) (the squared envelope's two-sided band
    then fits its rate).

    Parameters
    ----------
    x : ndarray
        Samples of the record.
    fs_hz : float
        Sample rate, Hz.
    low_hz : float
        Lowest frequency of the band, Hz.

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
    width = min(BAND_FRACTION * fs_hz, fs_hz / 2.0 - low_hz)
    step = max(1, math.floor(fs_hz / (2.0 * width)))
    # n_fft a multiple of 8·step: whole candidate bands of n_fft/8 bins, of fast length
    n_fft = 8 * step * next_fast_len(math.ceil(y.size / (8 * step)))
    spectrum = sp_fft.rfft(y, n_fft)
    # the band is chosen on the record's last seconds (the top speed of a run-up), at a
    # fraction of the cost of the whole record's candidate envelopes
    n_sk = 8 * next_fast_len(math.ceil(min(y.size, SK_EXCERPT_S * fs_hz) / 8))
    a_sk, _ = select_band(sp_fft.rfft(y[-n_sk:], n_sk), fs_hz, n_sk, low_hz)
    a = round(a_sk * n_fft / n_sk)
    b = a + int(BAND_FRACTION * n_fft)
    m = n_fft // step
    band = spectrum[a : min(b, a + m // 2)]
    # |analytic signal| at sample k·step is (2/n_fft)·|Σ_j X[a+j] e^{2πi jk/m}|
    c = sp_fft.ifft(band, m) * (2.0 * m / n_fft)
    env = np.abs(c[: math.ceil(y.size / step)]) ** 2
    return np.asarray(env, dtype=np.float64), fs_hz / step


def band_envelope_signal(
    rec: Recording,
    speed: SpeedProfile,
    *,
    channel: str,
    samples_per_rev: int,
    max_order: float,
    train: GearTrain,
    kept_band: float,
) -> AngleSignal | None:
    """Squared envelope of the band above the kept orders, in carrier angle (module docstring).

    The band lies above what ``order_track(..., shaft="carrier", max_order=kept_band)``
    keeps; the envelope is tracked on its own grid of
    ``samples_per_rev`` per carrier revolution up to ``max_order`` (same revolutions).

    Parameters
    ----------
    rec : Recording
        The recording (one gap-free stretch of ``channel``).
    speed : SpeedProfile
        Its speed profile.
    channel : str
        Accelerometer channel.
    samples_per_rev : int
        Carrier-angle samples per revolution of the envelope (:func:`envelope_grid`).
    max_order : float
        Highest carrier order of the envelope kept.
    train : GearTrain
        The gear train.
    kept_band : float
        Highest carrier order the vibration's tracking keeps.

    Returns
    -------
    AngleSignal or None
        The envelope (unit²) in whole carrier revolutions; ``None`` when no band lies above
        the kept orders (:func:`resonance_band_hz`) and when the channel has gaps (the batch
        table tracks each gap-free stretch on its own).
    """
    ch = rec[channel]
    if ch.gaps:
        return None
    band = resonance_band_hz(speed, ch.fs_hz, max_order=kept_band, train=train)
    if band is None:
        return None
    env, rate = squared_envelope(ch.samples, ch.fs_hz, band[0])
    unit = f"({ch.unit})^2" if ch.unit else ""
    env_ch = Channel(ch.name, env, rate, ch.quantity, unit, ch.t0_s)
    return order_track(
        Recording([env_ch], source=rec.source),
        speed,
        channel=channel,
        shaft="carrier",
        samples_per_rev=samples_per_rev,
        max_order=max_order,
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


def band_evidence_db(
    band: AngleSignal | None,
    stage: PlanetaryStage,
    sensor_angle_deg: float,
    window: str = "hann",
) -> dict[str, float]:
    """``planet<k>_band_db``, ``sun_band_db``, ``ring_band_db`` of one envelope window.

    The fault orders of :mod:`.evidence` in the separated averages and the carrier TSA of the
    envelope, separated like the vibration (same sensor angle and windows), in dB over each
    average's own noise floor; NaN without an envelope.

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
    planets, sun = tsa.separate(band, stage, sensor_angle_deg, settings)
    values = [ev.planet_fault_db(avg, stage) for avg in planets] + [ev.sun_fault_db(sun, stage)]
    out = dict(zip(keys, values, strict=True))
    out["ring_band_db"] = ev.ring_fault_db(tsa.carrier_tsa(band, stage), stage)
    return out
