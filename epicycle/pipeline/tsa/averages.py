"""Time-synchronous averaging for planetary gear sets: carrier TSA, planet separation, sun average.

Carrier TSA
    Average of whole carrier revolutions of an angle-domain signal (Braun 1975, "The
    extraction of periodic waveforms by time domain averaging", Acustica 32; McFadden 1987,
    "A revised model for the extraction of periodic waveforms by time domain averaging",
    MSSP 1(1)).

Planet separation and sun average
    McFadden & Howard's technique (McFadden 1991, "A technique for calculating the time domain
    averages of the vibration of the individual planet gears and the sun gear in an epicyclic
    gearbox", J. Sound Vib. 144(1)), with smooth weighting windows in place of McFadden's
    rectangular tooth segments (McFadden 1994, "Window functions for the calculation of the
    time domain averages of the vibration of the individual planet gears and sun gear in an
    epicyclic gearbox", J. Vib. Acoust. 116; Forrester 1996, PhD thesis, RMIT, which found Hann
    windows best): every sample of the ring-sensor signal is weighted by a window centred on the
    carrier angle at which a planet passes the sensor and added to that planet's (or the sun's)
    average at the tooth position it belongs to; the sum of weights normalises each bin, so
    uneven tooth coverage (Samuel & Pines 2005, "A review of vibration-based techniques for
    helicopter transmission diagnostics", J. Sound Vib. 282) never biases the average.

Kinematics used (ring-sensor fixed to the housing, AngleSignal in carrier angle θ, revs)
    * M = mesh events per carrier revolution = Z_r·|ω_r − ω_c|/|ω_c| (Z_r with the ring fixed,
      Z_s with the sun fixed); it must be an integer.
    * planet n sits at α_n in the carrier frame and passes a sensor at β (same frame, t = 0
      of the first tacho pulse) at carrier angle θ_n = (β − α_n)/2π mod 1;
    * a planet turns M/Z_p revolutions relative to the carrier per carrier revolution, so one
      planet-relative revolution takes Z_p/M carrier revolutions and the planet tooth in mesh
      advances by M mod Z_p teeth per pass: all Z_p teeth are met at the pass centre after
      Z_p/gcd(M, Z_p) carrier revolutions (24 for the bench, 65/24);
    * the sun turns σ·M/Z_s revolutions relative to the carrier per carrier revolution
      (σ = sign of (ω_s − ω_c)/ω_c); the sun tooth meshing with planet n at θ is
      Z_s·α_n/2π − σ·M·θ (teeth), so each planet window adds a different part of the sun.

The angle signal is (re)sampled to Q samples per mesh tooth (L = M·Q per carrier revolution);
carrier sample i (counted from carrier angle 0) then falls on planet bin (i + Q·M·α_n/2π) mod
Z_p·Q and sun bin (σ·i − Q·Z_s·α_n/2π) mod Z_s·Q. The offsets are rounded as planet 1's
(a common shift) plus each planet's offset from planet 1, which is exact for equally spaced
planets when Q is a multiple of N, and otherwise within 1/(2Q) tooth. Non-hunting tooth
counts leave teeth unseen at the pass centre (:func:`default_width_rev` widens the window
for the planets; a held sun always shows the sensor the same teeth, which
``SyncAverage.coverage`` reports). Bin 0 of a planet average is the planet tooth in mesh with
the fixed member at carrier angle 0 (up to the unknown assembly phase of that planet); bin 0
of the sun average is the sun tooth facing planet 1 at carrier angle 0. Averages are in time
order.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import resample_poly

from epicycle.core import AngleSignal, FloatArray
from epicycle.errors import SignalError
from epicycle.kinematics import PlanetaryStage
from epicycle.pipeline.tsa.sideband_lines import sideband_line_sets

WINDOWS = ("hann", "tukey", "rect")


@dataclass(frozen=True, eq=False)
class SyncAverage:
    """One synchronous average over whole revolutions of one gear.

    Parameters
    ----------
    name : str
        ``"carrier"``, ``"planet1"`` … ``"planetN"``, ``"sun"``.
    samples : ndarray
        One revolution of the average (in the signal's unit).
    teeth : int
        Mesh events per revolution of the averaged period (its mesh order).
    n_averages : float
        Effective number of revolutions averaged (median over bins of the Kish effective count
        (Σw)²/Σw² for windowed averages; the number of revolutions for the carrier TSA).
    noise_rms : float
        Estimated RMS of the non-synchronous residue left in the average: the scatter of the
        contributing samples about the average divided by √(effective count), RMS over bins.
    coverage : float
        Fraction of bins that received data (1 for the carrier TSA).
    convergence : ndarray
        Relative RMS change of the average as each carrier revolution is added,
        ‖a_k − a_{k−1}‖/‖a_final‖ for k = 2 … (decays like 1/k for a converging average).
    noise_samples : ndarray
        Half the difference of the averages of even and odd carrier revolutions: one
        realisation of the noise left in the average (its spectrum is the noise floor used by
        :mod:`epicycle.pipeline.evidence`).
    unit : str
        Unit of ``samples``.
    """

    name: str
    samples: FloatArray
    teeth: int
    n_averages: float
    noise_rms: float
    coverage: float
    convergence: FloatArray
    noise_samples: FloatArray
    unit: str = ""

    @property
    def samples_per_rev(self) -> int:
        """Samples per revolution of the average."""
        return int(self.samples.size)


@dataclass(frozen=True)
class PlanetPassPhase:
    """Sensor angle as seen through the planet-pass modulation.

    ``sensor_angle_deg`` is in the carrier frame convention of the config, known modulo
    360/N degrees (identical planets cannot be told apart by the envelope);
    ``modulation`` is |c_N|/c_0 of the envelope (0 = no planet-pass modulation); ``source`` is
    ``"config"`` or ``"estimated"``; ``method`` says which estimator gave the angle
    (``"sidebands"`` or ``"envelope"``, :func:`planet_pass_phase`); ``envelope_angle_deg`` is
    where the mesh-band envelope peaks (:func:`envelope_pass_phase`): the geometric pass when
    the sensor hears each planet only through its local path, shifted by the interference
    with the rigid-body ring motion otherwise (None when not computed).
    """

    sensor_angle_deg: float
    modulation: float
    source: str
    method: str = "envelope"
    envelope_angle_deg: float | None = None


# --------------------------------------------------------------------------- kinematics


def mesh_per_carrier_rev(stage: PlanetaryStage) -> int:
    """Mesh events per carrier revolution, M = Z_r·|ω_r − ω_c|/|ω_c| (integer).

    Raises
    ------
    SignalError
        When the carrier is held (no planet pass) or M is not an integer.
    """
    w = stage.unit_speeds()
    if w["carrier"] == 0.0:
        raise SignalError("planetary TSA: the carrier is fixed, planets never pass the sensor")
    m = stage.ring_teeth * abs(w["ring"] - w["carrier"]) / abs(w["carrier"])
    if abs(m - round(m)) > 1e-9:
        raise SignalError(f"planetary TSA: {m:.4f} mesh events per carrier rev is not whole")
    return round(m)


def _sun_direction(stage: PlanetaryStage) -> int:
    w = stage.unit_speeds()
    return 1 if (w["sun"] - w["carrier"]) / w["carrier"] > 0 else -1


def pass_angles_rev(stage: PlanetaryStage, sensor_angle_deg: float) -> FloatArray:
    """Carrier angle (revs, in [0, 1)) at which each planet passes the sensor: (β − α_n)/2π."""
    alpha = np.asarray(stage.planet_angles_rad) / (2 * math.pi)
    return np.asarray(np.mod(sensor_angle_deg / 360.0 - alpha, 1.0), dtype=np.float64)


# --------------------------------------------------------------------------- helpers


def _check_carrier(sig: AngleSignal, what: str) -> None:
    if sig.shaft != "carrier":
        raise SignalError(f"{what}: needs an AngleSignal in carrier angle, got {sig.shaft!r}")
    if sig.n_revs < 1:
        raise SignalError(f"{what}: {sig.channel or 'signal'} holds no whole carrier revolution")
    if not np.all(np.isfinite(sig.samples)):
        raise SignalError(f"{what}: {sig.channel or 'signal'} has non-finite samples (gaps)")


def tooth_grid(sig: AngleSignal, mesh_per_rev: int, samples_per_tooth: int) -> FloatArray:
    """Whole carrier revolutions of ``sig`` resampled to ``mesh_per_rev·samples_per_tooth``/rev.

    Polyphase FIR resampling (uniform in angle, so exact up to the filter's stop band); a
    no-op when ``sig.samples_per_rev`` already equals the target.
    """
    target = mesh_per_rev * samples_per_tooth
    x = sig.samples[: sig.n_revs * sig.samples_per_rev]
    if target == sig.samples_per_rev:
        return np.asarray(x, dtype=np.float64)
    g = math.gcd(target, sig.samples_per_rev)
    y = resample_poly(x, target // g, sig.samples_per_rev // g)
    return np.asarray(y[: sig.n_revs * target], dtype=np.float64)


def default_samples_per_tooth(sig: AngleSignal, mesh_per_rev: int, n_planets: int) -> int:
    """Samples per tooth Q: S/M when whole, else the smallest multiple of N ≥ S/M."""
    if sig.samples_per_rev % mesh_per_rev == 0:
        return sig.samples_per_rev // mesh_per_rev
    return n_planets * math.ceil(sig.samples_per_rev / mesh_per_rev / n_planets)


def pass_window(
    dtheta_rev: FloatArray, width_rev: float, window: str = "hann", taper: float = 0.5
) -> FloatArray:
    """Weights of a planet-pass window at carrier-angle offsets ``dtheta_rev`` from its centre.

    ``hann`` (Forrester 1996), ``tukey`` (flat top, cosine tapers of total fraction ``taper``)
    or ``rect`` (McFadden 1991), of total width ``width_rev`` carrier revolutions.

    Parameters
    ----------
    dtheta_rev : ndarray
        Carrier-angle offsets from the window's centre, revolutions.
    width_rev : float
        Total width of the window, carrier revolutions.
    window : str
        ``"hann"``, ``"tukey"`` or ``"rect"``.
    taper : float
        Tukey only: total fraction of the width in the cosine tapers.
    """
    u = np.asarray(dtheta_rev, dtype=np.float64) / width_rev
    inside = np.abs(u) < 0.5
    if window == "rect":
        return inside.astype(np.float64)
    if window == "hann":
        return np.where(inside, np.cos(np.pi * u) ** 2, 0.0)
    if window == "tukey":
        edge = 0.5 - taper / 2
        ramp = np.cos(np.pi * (np.abs(u) - edge) / taper) ** 2
        return np.where(np.abs(u) <= edge, 1.0, np.where(inside, ramp, 0.0))
    raise SignalError(f"window {window!r} is not one of {WINDOWS}")


@dataclass(frozen=True, eq=False)
class _Accumulated:
    avg: FloatArray
    neff: FloatArray
    noise2: FloatArray
    convergence: FloatArray
    half_difference: FloatArray


def _weighted_bin_mean(
    x: FloatArray, bins: NDArray[np.int_], w: FloatArray, n_bins: int
) -> tuple[FloatArray, FloatArray]:
    """Weighted mean of ``x`` per bin (0 where no weight) and the weight sum per bin."""
    wsum = np.asarray(np.bincount(bins, w, n_bins), dtype=np.float64)
    acc = np.bincount(bins, w * x, n_bins)
    covered = wsum > 0
    avg = np.zeros(n_bins)
    avg[covered] = acc[covered] / wsum[covered]
    return avg, wsum


def _weighted_average(
    x: FloatArray, bins: NDArray[np.int_], w: FloatArray, n_bins: int, chunk: NDArray[np.int_]
) -> _Accumulated:
    """Bin-wise weighted mean, effective counts, noise, convergence and odd/even noise."""
    avg, wsum = _weighted_bin_mean(x, bins, w, n_bins)
    covered = wsum > 0
    w2sum = np.bincount(bins, w * w, n_bins)
    dev = np.bincount(bins, w * (x - avg[bins]) ** 2, n_bins)
    neff = np.zeros(n_bins)
    neff[covered] = wsum[covered] ** 2 / w2sum[covered]
    noise2 = np.zeros(n_bins)
    ok = neff > 1.0
    # unbiased weighted variance (reliability weights), divided by the effective count
    noise2[ok] = dev[ok] / wsum[ok] * neff[ok] / (neff[ok] - 1.0) / neff[ok]
    n_chunks = int(chunk.max()) + 1
    flat = chunk * n_bins + bins
    shape = (n_chunks, n_bins)
    acc_c = np.asarray(np.bincount(flat, w * x, n_chunks * n_bins), np.float64).reshape(shape)
    w_c = np.asarray(np.bincount(flat, w, n_chunks * n_bins), np.float64).reshape(shape)
    return _Accumulated(
        avg=_fill_empty(avg, covered),
        neff=neff,
        noise2=noise2,
        convergence=_convergence(acc_c, w_c, avg),
        half_difference=_half_difference(acc_c, w_c),
    )


def _convergence(acc_c: FloatArray, w_c: FloatArray, final: FloatArray) -> FloatArray:
    """Relative RMS change of the running average after each chunk (carrier revolution)."""
    if acc_c.shape[0] < 2:
        return np.zeros(0)
    acc, wsum = np.cumsum(acc_c, 0), np.cumsum(w_c, 0)
    both = (wsum[1:] > 0) & (wsum[:-1] > 0)
    safe = np.where(wsum > 0, wsum, 1.0)
    avgs = acc / safe
    step = np.where(both, avgs[1:] - avgs[:-1], 0.0)
    scale = float(np.sqrt(np.mean(final**2)))
    if scale == 0.0:
        return np.zeros(acc_c.shape[0] - 1)
    return np.asarray(np.sqrt(np.mean(step**2, axis=1)) / scale, dtype=np.float64)


def _half_difference(acc_c: FloatArray, w_c: FloatArray) -> FloatArray:
    """(A_even − A_odd)/2 of the averages of even and odd revolutions: a noise realisation.

    Its spectrum estimates, order by order, the non-synchronous residue left in the full
    average (same variance for equal halves), whatever the noise colour or anti-alias filter.
    Zero where a bin lacks data in either half (and everywhere for a single revolution).
    """
    sums = [(acc_c[p::2].sum(0), w_c[p::2].sum(0)) for p in (0, 1)]
    ok = (sums[0][1] > 0) & (sums[1][1] > 0)
    out = np.zeros(acc_c.shape[1])
    out[ok] = 0.5 * (sums[0][0][ok] / sums[0][1][ok] - sums[1][0][ok] / sums[1][1][ok])
    return out


def _fill_empty(avg: FloatArray, covered: NDArray[np.bool_]) -> FloatArray:
    """Periodic linear interpolation over bins that received no data."""
    if covered.all() or not covered.any():
        return avg
    idx = np.arange(avg.size)
    return np.asarray(np.interp(idx, idx[covered], avg[covered], period=avg.size), dtype=np.float64)


def _summary(name: str, acc: _Accumulated, teeth: int, unit: str) -> SyncAverage:
    covered = acc.neff > 0
    avg = acc.avg
    avg.setflags(write=False)
    return SyncAverage(
        name=name,
        samples=avg,
        teeth=teeth,
        n_averages=float(np.median(acc.neff[covered])) if covered.any() else 0.0,
        noise_rms=float(np.sqrt(np.mean(acc.noise2))),
        coverage=float(np.mean(covered)),
        convergence=acc.convergence,
        noise_samples=acc.half_difference,
        unit=unit,
    )


# --------------------------------------------------------------------------- carrier TSA


def synchronous_average(sig: AngleSignal, *, teeth: int = 0, name: str = "") -> SyncAverage:
    """Time-synchronous average of all whole revolutions of ``sig`` (Braun 1975; McFadden 1987).

    Parameters
    ----------
    sig : AngleSignal
        Angle-domain signal; its ``n_revs`` whole revolutions are averaged.
    teeth : int
        Mesh order of the averaged shaft (stored for the gear metrics).
    name : str
        Name of the average (default: the shaft name).

    Returns
    -------
    SyncAverage
        ``n_averages`` = number of revolutions; ``noise_rms`` = RMS over bins of the
        revolution-to-revolution scatter / √N; ``convergence`` after each revolution.
    """
    if sig.n_revs < 1:
        raise SignalError(f"TSA: {sig.channel or 'signal'} holds no whole revolution")
    revs = sig.revolutions()
    if not np.all(np.isfinite(revs)):
        raise SignalError(f"TSA: {sig.channel or 'signal'} has non-finite samples (gaps)")
    n, s = revs.shape
    bins = np.tile(np.arange(s), n)
    chunk = np.repeat(np.arange(n), s)
    acc = _weighted_average(revs.ravel(), bins, np.ones(n * s), s, chunk)
    return _summary(name or sig.shaft, acc, teeth, sig.unit)


def carrier_tsa(sig: AngleSignal, stage: PlanetaryStage) -> SyncAverage:
    """Carrier-synchronous TSA of a carrier-angle signal; ``teeth`` = M (mesh per carrier rev)."""
    _check_carrier(sig, "carrier TSA")
    return synchronous_average(sig, teeth=mesh_per_carrier_rev(stage), name="carrier")


# --------------------------------------------------------------------------- planet pass phase


#: Branch contrast (S(β̂) − S(β̂ + 180°/N))/S(β̂) below which the sidebands cannot tell a pass
#: from the mid-point between two passes (transmission window wider than the planet spacing).
MIN_SIDEBAND_CONTRAST = 0.15
#: Noise contrast 2·√(E_noise/E): about 2.5 times the contrast seen on noise-dominated lines.
NOISE_CONTRAST_FACTOR = 2.0
#: Grid points per 360°/N of the sideband phase search (then parabolic refinement).
PHASE_GRID_POINTS = 2400


def estimate_planet_pass_phase(
    sig: AngleSignal, stage: PlanetaryStage, max_order: float | None = None
) -> PlanetPassPhase:
    """Sensor angle β from the planet-pass sidebands (or envelope) of the carrier TSA.

    See :func:`planet_pass_phase` (``max_order``: the tracker's alias-free band, carrier orders).
    """
    return planet_pass_phase(carrier_tsa(sig, stage), stage, max_order)


def _band_top(tsa: SyncAverage, max_order: float | None) -> float:
    """Highest carrier order the phase estimators read: the tracker's kept band, else Nyquist.

    Above ``max_order`` the order tracker's anti-alias low-pass rolls off (its transition band,
    to 1.2·max_order, weights neighbouring sidebands unequally), so lines there carry the
    filter's shape and not the planet-pass window's.
    """
    nyquist = tsa.samples.size / 2
    return nyquist if max_order is None else min(nyquist, max_order)


def envelope_pass_phase(
    tsa: SyncAverage, stage: PlanetaryStage, max_order: float | None = None
) -> tuple[float, float]:
    """(β in degrees, modulation |c_N|/c_0) from the TSA's mesh-band envelope.

    The amplitude seen by a ring sensor peaks when a planet passes it (McFadden & Smith 1985,
    Proc. IMechE C 199), so the envelope E(θ) of the carrier TSA's mesh band is a train of N
    lobes centred on θ_n = (β − α_n)/2π. For equally spaced planets its N-th Fourier
    coefficient c_N has phase −N(β − α_1), hence β = α_1 − arg(c_N)/N (mod 360°/N). Exact for
    any symmetric transmission window, but biased by vibration every sensor position sees
    (rigid-body ring motion), which interferes with the passing planet's.
    """
    m = tsa.teeth
    n = stage.n_planets
    spec = np.fft.fft(tsa.samples)
    k = np.fft.fftfreq(tsa.samples.size, 1.0 / tsa.samples.size)
    band = (k >= m / 2) & (k < _band_top(tsa, max_order))
    env = np.abs(np.fft.ifft(np.where(band, 2.0 * spec, 0.0)))
    theta = np.arange(env.size) / env.size
    c_n = np.mean(env * np.exp(-2j * np.pi * n * theta))
    c_0 = float(np.mean(env))
    beta = math.degrees(stage.planet_angles_rad[0]) - math.degrees(np.angle(c_n)) / n
    return float(np.mod(beta, 360.0)), float(abs(c_n) / c_0) if c_0 > 0 else 0.0


def _equally_spaced(stage: PlanetaryStage) -> bool:
    step = np.diff(np.r_[stage.planet_angles_rad, stage.planet_angles_rad[0] + 2 * math.pi])
    return bool(np.allclose(step, 2 * math.pi / stage.n_planets, atol=1e-6))


@dataclass(frozen=True)
class SidebandPhase:
    """Result of :func:`sideband_pass_phase`.

    ``sensor_angle_deg`` maximises the sideband score S(β); ``contrast`` is
    (S(β̂) − S(β̂ + 180°/N))/S(β̂), how well the lines tell a pass from the mid-point between
    two passes; ``noise_contrast`` = 2·√(E_noise/E), a bound on the contrast the residual noise
    alone can produce (E, E_noise: energy of the lines used in the average and in its
    even/odd half-difference).
    """

    sensor_angle_deg: float
    contrast: float
    noise_contrast: float

    @property
    def trusted(self) -> bool:
        """Contrast at least :data:`MIN_SIDEBAND_CONTRAST` and the noise's own contrast."""
        return self.contrast >= max(MIN_SIDEBAND_CONTRAST, self.noise_contrast)


def sideband_pass_phase(
    tsa: SyncAverage, stage: PlanetaryStage, max_order: float | None = None
) -> SidebandPhase | None:
    """Sensor angle β from the phase progression of the planet-pass sidebands.

    A ring sensor weighting each planet's mesh vibration by a transmission window w of the
    carrier angle (McFadden & Smith 1985) receives, for equally spaced, sequentially phased
    planets, only carrier orders k ≡ 0 (mod N) around each mesh harmonic h·M, with
    X(k) = N·F_h·W_q·e^{ikα_1}·e^{−iqβ}, q = k − h·M (W_q: Fourier coefficients of w). The
    rigid-body ring motion (rotation and translation, which every sensor position sees) falls
    on q = 0, ±1 only (the ring's rotation is excited where h·Z_r ≡ 0, its translation where
    h·Z_r ± 1 ≡ 0 (mod N): Parker & Lin 2004, "Mesh phasing relationships in planetary and
    epicyclic gears", J. Mech. Des. 126; a translation whirling at the mesh frequency in the
    carrier frame reaches a fixed sensor at carrier order h·M ± 1), and its dynamic phase,
    which depends on load and speed, biases the envelope; a once-per-revolution modulation of
    the mesh forces (the bodies' weight) adds q = ±2 (:mod:`.sideband_lines`). Those lines are
    left out (the ±2 ones first, where the other lines fix the pass and give a trusted branch
    contrast, :func:`~.sideband_lines.sideband_line_sets`); β maximises
    S(β) = Σ_h |Σ_q X(k)·e^{−ikα_1}·e^{iqβ}|², which assumes W_q > 0 for |q| < 2N (the main
    lobe of a smooth window no wider than the planet spacing, e.g. docs/spec.md §3's Hann
    lobe). Lines at or above ``max_order`` (the order tracker's kept band, carrier orders;
    default the TSA's Nyquist order) are not used. ``None`` when the planets are not equally
    spaced or no line is available.
    """
    if not _equally_spaced(stage):
        return None
    spec = np.fft.fft(tsa.samples) / tsa.samples.size
    noise = np.fft.fft(tsa.noise_samples, n=tsa.samples.size) / tsa.samples.size
    found = None
    for lines in sideband_line_sets(tsa.teeth, stage.n_planets, _band_top(tsa, max_order)):
        found = _sideband_estimate(spec, noise, lines, stage, tsa.teeth)
        if found is not None and found.trusted:
            return found
    return found


def _sideband_estimate(
    spec: NDArray[np.complex128],
    noise: NDArray[np.complex128],
    lines: list[tuple[int, NDArray[np.int_]]],
    stage: PlanetaryStage,
    mesh: int,
) -> SidebandPhase | None:
    """:func:`sideband_pass_phase` on one line set (spectra of the TSA and its noise)."""
    if not lines:
        return None
    step = 2 * math.pi / stage.n_planets / PHASE_GRID_POINTS
    beta = _phase_grid(stage.n_planets)
    score = _sideband_score(spec, lines, stage, mesh)
    best = int(np.argmax(score))
    if score[best] <= 0.0:
        return None
    opposite = score[(best + PHASE_GRID_POINTS // 2) % PHASE_GRID_POINTS]
    used = np.concatenate([k for _, k in lines])
    e_ratio = float(np.sum(np.abs(noise[used]) ** 2) / np.sum(np.abs(spec[used]) ** 2))
    peak = beta[best] + _parabolic_offset(score, best, step)
    return SidebandPhase(
        sensor_angle_deg=math.degrees(peak),
        contrast=float((score[best] - opposite) / score[best]),
        noise_contrast=NOISE_CONTRAST_FACTOR * math.sqrt(e_ratio),
    )


def _sideband_score(
    spec: NDArray[np.complex128],
    lines: list[tuple[int, NDArray[np.int_]]],
    stage: PlanetaryStage,
    mesh: int,
) -> FloatArray:
    """S(β) = Σ_h |Σ_q X(k)·e^{−ikα_1}·e^{iqβ}|² on the grid :func:`_phase_grid` (rad)."""
    n = stage.n_planets
    score = np.zeros(PHASE_GRID_POINTS)
    alpha1 = stage.planet_angles_rad[0]
    for h, k in lines:
        y = spec[k] * np.exp(-1j * k * alpha1)
        score += np.abs(_phase_matrix(n, tuple((k - h * mesh).tolist())) @ y) ** 2
    return score


@functools.lru_cache(maxsize=8)
def _phase_grid(n_planets: int) -> FloatArray:
    """The β grid of :func:`sideband_pass_phase`: 0 … 360°/N in PHASE_GRID_POINTS steps, rad."""
    step = 2 * math.pi / n_planets / PHASE_GRID_POINTS
    beta = np.arange(PHASE_GRID_POINTS, dtype=np.float64) * step
    beta.setflags(write=False)
    return beta


@functools.lru_cache(maxsize=64)
def _phase_matrix(n_planets: int, offsets: tuple[int, ...]) -> NDArray[np.complex128]:
    """exp(i·q·β) on the β grid for the sideband offsets q (the same for every window)."""
    m = np.exp(1j * np.outer(_phase_grid(n_planets), np.asarray(offsets)))
    m.setflags(write=False)
    return m


def _parabolic_offset(score: FloatArray, i: int, step: float) -> float:
    """Sub-grid offset of a periodic grid maximum (parabola through 3 points), grid units·step."""
    a, b, c = score[i - 1], score[i], score[(i + 1) % score.size]
    den = a - 2 * b + c
    return float(0.5 * (a - c) / den * step) if den < 0 else 0.0


def planet_pass_phase(
    tsa: SyncAverage, stage: PlanetaryStage, max_order: float | None = None
) -> PlanetPassPhase:
    """Sensor angle β (mod 360°/N) of a carrier TSA: planet-pass sidebands, else envelope.

    The sideband estimate (:func:`sideband_pass_phase`) is immune to the rigid-body ring
    motion a real ring sensor also sees; it is used when its branch contrast reaches both
    :data:`MIN_SIDEBAND_CONTRAST` and the contrast the TSA noise alone could give. Otherwise
    (a transmission window wider than the planet spacing puts nearly all planet-pass energy
    on the lines next to the mesh harmonics; noise; unequally spaced planets) the mesh-band
    envelope phase (:func:`envelope_pass_phase`) is used. ``modulation`` is always the
    envelope's |c_N|/c_0. ``max_order``: the order tracker's kept band (carrier orders), above
    which neither estimator reads.
    """
    env_beta, modulation = envelope_pass_phase(tsa, stage, max_order)
    side = sideband_pass_phase(tsa, stage, max_order)
    if side is not None and side.trusted:
        beta, method = float(np.mod(side.sensor_angle_deg, 360.0)), "sidebands"
    else:
        beta, method = env_beta, "envelope"
    return PlanetPassPhase(
        sensor_angle_deg=beta,
        modulation=modulation,
        source="estimated",
        method=method,
        envelope_angle_deg=env_beta,
    )


def phase_mismatch_deg(a_deg: float, b_deg: float, n_planets: int) -> float:
    """Smallest difference between two sensor angles modulo 360°/N, degrees (≥ 0)."""
    period = 360.0 / n_planets
    return float(abs((a_deg - b_deg + period / 2) % period - period / 2))


# --------------------------------------------------------------------------- planet / sun


@dataclass(frozen=True)
class SeparationSettings:
    """Window settings of the planet separation (McFadden 1994; Forrester 1996).

    ``width_rev`` is the window length in carrier revolutions (default
    :func:`default_width_rev`: 1/N, the planet-pass lobe of docs/spec.md §3, unless the tooth counts
    need more); ``samples_per_tooth`` is Q (default from the signal).
    """

    window: str = "hann"
    width_rev: float | None = None
    samples_per_tooth: int | None = None


@dataclass(frozen=True, eq=False)
class _PassSamples:
    """The samples one planet's pass window covers, with weights and global sample indices."""

    x: FloatArray
    w: FloatArray
    index: NDArray[np.int_]
    chunk: NDArray[np.int_]


def default_width_rev(stage: PlanetaryStage) -> float:
    """Pass-window length, carrier revs: 1/N, widened for non-hunting planet tooth counts.

    At the pass centre the planet tooth in mesh advances by M mod Z_p teeth per carrier
    revolution, so only Z_p/g teeth (g = gcd(M, Z_p)) are ever met there, g teeth apart; the
    window must span more than g teeth, (g + 1)/M carrier revolutions, for every tooth to be
    averaged (e.g. a held sun, M = Z_s = 16 with Z_p = 24: g = 8).
    """
    m = mesh_per_carrier_rev(stage)
    g = math.gcd(m, stage.planet_teeth)
    return min(1.0, max(1.0 / stage.n_planets, (g + 1) / m if g > 1 else 0.0))


def _pass_samples(
    sig: AngleSignal, stage: PlanetaryStage, sensor_angle_deg: float, settings: SeparationSettings
) -> tuple[list[_PassSamples], int, int]:
    """Per planet: the windowed samples on the tooth grid; also M and Q.

    The window is periodic in carrier angle, so it is evaluated on one revolution of the grid
    and only the samples where it is non-zero are kept (1/N of the data for width 1/N).
    """
    _check_carrier(sig, "planet separation")
    if settings.window not in WINDOWS:
        raise SignalError(f"planet separation: window {settings.window!r} not in {WINDOWS}")
    m = mesh_per_carrier_rev(stage)
    width = settings.width_rev if settings.width_rev is not None else default_width_rev(stage)
    if not 0 < width <= 1:
        raise SignalError(f"planet separation: width_rev must lie in (0, 1], got {width}")
    q = settings.samples_per_tooth or default_samples_per_tooth(sig, m, stage.n_planets)
    per_rev = m * q
    x2d = tooth_grid(sig, m, q).reshape(sig.n_revs, per_rev)
    rev_base = (round(sig.start_rev) + np.arange(sig.n_revs)) * per_rev
    grid = np.arange(per_rev) / per_rev
    out = []
    for centre in pass_angles_rev(stage, sensor_angle_deg):
        w_rev = pass_window(np.mod(grid - centre + 0.5, 1.0) - 0.5, width, settings.window)
        sel = np.flatnonzero(w_rev > 0)
        out.append(
            _PassSamples(
                x=x2d[:, sel].ravel(),
                w=np.tile(w_rev[sel], sig.n_revs),
                index=(rev_base[:, None] + sel[None, :]).ravel(),
                chunk=np.repeat(np.arange(sig.n_revs), sel.size),
            )
        )
    return out, m, q


def _bin_offset(stage: PlanetaryStage, bins_per_rev: int, alpha_rad: float) -> int:
    """round(bins_per_rev·α_1/2π) + round(bins_per_rev·(α_n − α_1)/2π): planet-to-planet
    offsets are rounded on their own so that a common fractional part cannot flip them.
    """
    first = stage.planet_angles_rad[0]
    rel = (alpha_rad - first) / (2 * math.pi)
    return round(bins_per_rev * first / (2 * math.pi)) + round(bins_per_rev * rel)


def planet_averages(
    sig: AngleSignal,
    stage: PlanetaryStage,
    sensor_angle_deg: float,
    settings: SeparationSettings | None = None,
) -> list[SyncAverage]:
    """Separated average of each planet over whole planet revolutions (McFadden 1991).

    Parameters
    ----------
    sig : AngleSignal
        Ring-sensor signal in carrier angle (``shaft="carrier"``), whole revolutions.
    stage : PlanetaryStage
        Tooth counts and planet angles.
    sensor_angle_deg : float
        Sensor angle β in the carrier frame convention (config ``[[sensors]] angle_deg`` or
        :func:`estimate_planet_pass_phase`).
    settings : SeparationSettings, optional
        Window shape/width and samples per tooth.

    Returns
    -------
    list of SyncAverage
        ``planet1`` … ``planetN``, Z_p·Q samples each, ``teeth`` = Z_p.
    """
    passes, m, q = _pass_samples(sig, stage, sensor_angle_deg, settings or SeparationSettings())
    return _planets_from(passes, stage, m, q, sig.unit)


def _planets_from(
    passes: list[_PassSamples], stage: PlanetaryStage, m: int, q: int, unit: str
) -> list[SyncAverage]:
    n_bins = stage.planet_teeth * q
    out = []
    for n, (ps, alpha) in enumerate(zip(passes, stage.planet_angles_rad, strict=True)):
        bins = np.mod(ps.index + _bin_offset(stage, q * m, alpha), n_bins)
        acc = _weighted_average(ps.x, bins, ps.w, n_bins, ps.chunk)
        out.append(_summary(f"planet{n + 1}", acc, stage.planet_teeth, unit))
    return out


def sun_average(
    sig: AngleSignal,
    stage: PlanetaryStage,
    sensor_angle_deg: float,
    settings: SeparationSettings | None = None,
) -> SyncAverage:
    """Average of the sun over whole sun revolutions relative to the carrier (McFadden 1991).

    Each planet's pass window sees the sun teeth meshing with that planet; the windows of all
    planets are assembled into one sun revolution (tooth Z_s·α_n/2π − σ·M·θ meets planet n at
    carrier angle θ). Parameters as :func:`planet_averages`; ``teeth`` = Z_s.

    Parameters
    ----------
    sig : AngleSignal
        The ring sensor in carrier angle (whole revolutions).
    stage : PlanetaryStage
        The planetary stage.
    sensor_angle_deg : float
        Sensor angle in the carrier frame at angle 0, degrees.
    settings : SeparationSettings, optional
        Window and samples per tooth.
    """
    passes, _, q = _pass_samples(sig, stage, sensor_angle_deg, settings or SeparationSettings())
    return _sun_from(passes, stage, q, sig.unit)


def _sun_bins(passes: list[_PassSamples], stage: PlanetaryStage, q: int) -> list[NDArray[np.int_]]:
    """Per planet's window: the sun-average bin (of Z_s·Q) of each of its samples (McFadden
    1991: tooth Z_s·α_n/2π − σ·M·θ meets planet n at carrier angle θ).
    """
    n_bins = stage.sun_teeth * q
    sigma = _sun_direction(stage)
    return [
        np.mod(sigma * ps.index - _bin_offset(stage, q * stage.sun_teeth, alpha), n_bins)
        for ps, alpha in zip(passes, stage.planet_angles_rad, strict=True)
    ]


def _sun_from(passes: list[_PassSamples], stage: PlanetaryStage, q: int, unit: str) -> SyncAverage:
    n_bins = stage.sun_teeth * q
    bins = _sun_bins(passes, stage, q)
    acc = _weighted_average(
        np.concatenate([ps.x for ps in passes]),
        np.concatenate(bins),
        np.concatenate([ps.w for ps in passes]),
        n_bins,
        np.concatenate([ps.chunk for ps in passes]),
    )
    return _summary("sun", acc, stage.sun_teeth, unit)


def separate(
    sig: AngleSignal,
    stage: PlanetaryStage,
    sensor_angle_deg: float,
    settings: SeparationSettings | None = None,
) -> tuple[list[SyncAverage], SyncAverage]:
    """Planet averages and the sun average in one pass (shares the windowed samples).

    Same results as :func:`planet_averages` and :func:`sun_average`.

    Parameters
    ----------
    sig : AngleSignal
        The ring sensor in carrier angle (whole revolutions).
    stage : PlanetaryStage
        The planetary stage (tooth counts, planet angles).
    sensor_angle_deg : float
        Sensor angle in the carrier frame at angle 0, degrees.
    settings : SeparationSettings, optional
        Window and samples per tooth (default :class:`SeparationSettings`).
    """
    passes, m, q = _pass_samples(sig, stage, sensor_angle_deg, settings or SeparationSettings())
    return _planets_from(passes, stage, m, q, sig.unit), _sun_from(passes, stage, q, sig.unit)
