"""Speed without a tacho: track the shaft speed as a ridge of the time–frequency plane.

Method (instantaneous-speed estimation without tacho: Urbanek, Barszcz & Antoni 2013, "A
two-step procedure for estimation of instantaneous rotational speed with large
fluctuations", MSSP 38; ridge extraction by dynamic programming as in Iatsenko, McClintock &
Stefanovska 2016, "Extraction of instantaneous frequencies from ridges in time-frequency
representations of signals", Signal Process. 125; multi-order "harmonic comb" scoring in the
spirit of the pitch-tracking harmonic sum, Hermes 1988, JASA 83):

1. The vibration is band-limited to the band the kinematic lines can occupy (highest comb
   order × top of the configured speed range, with margin) and decimated (zero-phase FFT).
2. STFT magnitude (Hann, zero-padded). Each bin is normalised by the frame's median in the
   band and its log taken, clipped at 0 (a missing line costs nothing, a present line scores
   its prominence).
3. For every candidate shaft speed f on a log-spaced grid, the comb score sums these values at
   the kinematic orders o_k·f (mesh harmonics, the lines a ring sensor of an equally spaced,
   sequentially phased set sees strongest — the multiple of N nearest h·Z_r, SPEC §2,
   McFadden & Smith 1985 — and the planet pass), weighted. Using several lines makes the
   speed unambiguous (the mesh order 65 and the ring-sensor line 66 differ by 1.5 %).
4. The speed path maximises the summed comb score minus a quadratic penalty on relative
   speed jumps between frames (Viterbi), refined per frame by parabolic interpolation, and is
   integrated to angle → ``SpeedProfile(source="vibration")``.
4b. The angle is refined (:data:`PHASE_PASSES` times) from the phases of the comb lines in the
   angle domain, fused over all clean lines by re-weighted least squares
   (:func:`refine_by_phase`): one line's phase also follows its own transfer path (a line
   crossing a resonance turns by up to π), a true angle error moves all lines ∝ order.
5. Confidence = ridge prominence: median over frames of the strongest comb line's level above
   the band median (dB), mapped linearly from 6 dB (0) to 26 dB (1) → ``quality``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from epicycle.config import GearboxConfig
from epicycle.core import Channel, FloatArray, Recording, SpeedProfile
from epicycle.errors import SignalError
from epicycle.kinematics import GearTrain, dominant_lines, ring_sensor_lines
from epicycle.pipeline.envelope import analytic_band
from epicycle.pipeline.resample import fft_lowpass, resample_channel
from epicycle.pipeline.spectra import order_spectrum, window_values

log = logging.getLogger(__name__)

#: Frequency margin around the expected band of the tracked lines.
BAND_MARGIN = 0.15
#: Prominence (dB) mapped to confidence 0 and 1.
PROMINENCE_DB = (6.0, 26.0)
#: Default STFT window, s (hop: a quarter window).
WINDOW_S = 0.5
#: Penalty on a jump of MAX_STEP (relative speed change per hop), in comb-score units.
JUMP_PENALTY = 0.5
#: Largest relative speed change between frames.
MAX_STEP = 0.03
#: Largest speed-grid size.
MAX_GRID = 20_000
#: Grid cells per largest jump in the coarse dynamic-programming pass.
COARSE_JUMPS = 8
#: Half-width of the single-line refinement window, relative to the line frequency.
REFINE_SPAN = 0.015
#: Phase-demodulation refinement passes.
PHASE_PASSES = 2
#: Band SNR (power ratio) a comb line needs to take part in the phase refinement.
MIN_LINE_SNR = 4.0
#: Mesh harmonics in the comb.
COMB_HARMONICS = 3


@dataclass(frozen=True)
class SpeedTrack:
    """Tracked shaft speed: frame times, speed (rev/s) and per-frame prominence (dB)."""

    time_s: FloatArray
    speed_hz: FloatArray
    prominence_db: FloatArray

    @property
    def confidence(self) -> float:
        """Median prominence mapped to [0, 1] (module docstring, step 5)."""
        lo, hi = PROMINENCE_DB
        return float(np.clip((np.median(self.prominence_db) - lo) / (hi - lo), 0.0, 1.0))


def track_speed(
    x: FloatArray,
    fs_hz: float,
    orders: ArrayLike,
    speed_range_hz: tuple[float, float],
    *,
    weights: ArrayLike | None = None,
    window_s: float = WINDOW_S,
    t0_s: float = 0.0,
) -> SpeedTrack:
    """Shaft speed from a vibration by dynamic programming on a multi-order STFT comb.

    Parameters
    ----------
    x : ndarray
        Signal (no gaps).
    fs_hz : float
        Sample rate, Hz.
    orders : array_like
        Orders of the shaft expected in the signal (one order = a plain ridge tracker).
    speed_range_hz : (float, float)
        Speed range of the shaft, rev/s (the search seed).
    weights : array_like, optional
        Weight of each order in the comb (default 1).
    window_s : float
        STFT window, s.
    t0_s : float
        Time of ``x[0]``, s.
    """
    o = np.atleast_1d(np.asarray(orders, dtype=np.float64))
    w = np.ones(o.size) if weights is None else np.asarray(weights, dtype=np.float64)
    lo, hi = speed_range_hz
    if not 0 < lo < hi or np.any(o <= 0) or w.shape != o.shape:
        raise SignalError(f"track_speed: need 0 < low < high and positive orders, got {lo}, {hi}")
    top_hz = o.max() * hi * (1 + BAND_MARGIN)
    y, rate = _decimate_to_band(np.asarray(x, dtype=np.float64), fs_hz, top_hz)
    mag, freqs, centres = _stft(y, rate, window_s)
    level = _normalised_log(mag, freqs, (o.min() * lo * (1 - BAND_MARGIN), top_hz))
    grid = _speed_grid(lo * (1 - BAND_MARGIN), hi * (1 + BAND_MARGIN), freqs[1], o.max())
    index = np.rint(np.outer(o, grid) / freqs[1]).astype(np.int64)
    index = np.minimum(index, freqs.size - 1)
    score = np.tensordot(w, level[:, index], axes=(0, 1))  # frames × grid
    step = math.log(grid[1] / grid[0])
    path = _coarse_to_fine_path(score, max(1, math.ceil(math.log1p(MAX_STEP) / step)))
    coarse = grid[0] * np.exp(step * (path + _parabolic_shift(score, path)))
    on_path = level[np.arange(path.size)[:, None], index[:, path].T]  # frames × orders
    # relative precision of a line's frequency grows with its order and its prominence
    best = int(np.argmax(np.log(o) + np.median(on_path, axis=0)))
    speed = _refine_on_line(mag, freqs, o[best] * coarse) / o[best]
    prominence = 20.0 / math.log(10.0) * on_path.max(axis=1)  # natural log → dB
    return SpeedTrack(np.asarray(centres + t0_s, dtype=np.float64), speed, prominence)


def _refine_on_line(mag: FloatArray, freqs: FloatArray, seed_hz: FloatArray) -> FloatArray:
    """Peak of the line near ``seed_hz`` in each frame (±1.5 %, parabolic on log |X|).

    The second step of Urbanek et al. (2013): the comb gives an unambiguous speed, the
    strongest single line of the comb gives its precise value.
    """
    bin_hz = freqs[1]
    out = np.empty(seed_hz.size)
    for f, seed in enumerate(seed_hz):
        half = max(2, math.ceil(REFINE_SPAN * seed / bin_hz))
        centre = round(seed / bin_hz)
        lo, hi = max(1, centre - half), min(freqs.size - 1, centre + half + 1)
        if hi - lo < 3:
            out[f] = seed
            continue
        k = lo + int(np.argmax(mag[f, lo:hi]))
        a, b, c = np.log(np.maximum(mag[f, k - 1 : k + 2], 1e-300))
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom < 0 else 0.0
        out[f] = (k + float(np.clip(shift, -0.5, 0.5))) * bin_hz
    return out


def _stft(x: FloatArray, rate: float, window_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """STFT magnitude (frames × bins, zero-padded 4×), bin frequencies and frame centres."""
    n_win = max(16, round(window_s * rate))
    if x.size < n_win:
        raise SignalError(
            f"record of {x.size / rate:.2f} s is shorter than one {window_s} s window"
        )
    hop = max(1, n_win // 4)
    frames = np.lib.stride_tricks.sliding_window_view(x, n_win)[::hop]
    w = window_values("hann", n_win)
    n_fft = 4 * n_win
    mag = np.abs(np.fft.rfft((frames - frames.mean(axis=1, keepdims=True)) * w, n_fft, axis=1))
    freqs = np.asarray(np.fft.rfftfreq(n_fft, 1.0 / rate), dtype=np.float64)
    centres = (np.arange(frames.shape[0]) * hop + (n_win - 1) / 2) / rate
    return mag, freqs, np.asarray(centres, dtype=np.float64)


def _normalised_log(mag: FloatArray, freqs: FloatArray, band_hz: tuple[float, float]) -> FloatArray:
    """log(|X| / frame median in the band), clipped at 0; zero outside the band."""
    cols = (freqs >= band_hz[0]) & (freqs <= band_hz[1])
    if np.count_nonzero(cols) < 3:
        raise SignalError(f"speed search band {band_hz} Hz holds fewer than 3 STFT bins")
    median = np.median(mag[:, cols], axis=1, keepdims=True)
    level = np.log(np.maximum(mag, 1e-300) / np.maximum(median, 1e-300))
    return np.where(cols, np.maximum(level, 0.0), 0.0)


def _speed_grid(lo: float, hi: float, bin_hz: float, max_order: float) -> FloatArray:
    """Log-spaced speeds; a step moves the highest order by a quarter bin at the top."""
    step = max(0.25 * bin_hz / (max_order * hi), math.log(hi / lo) / MAX_GRID)
    count = math.ceil(math.log(hi / lo) / step) + 1
    return np.asarray(lo * np.exp(step * np.arange(count)), dtype=np.float64)


def _decimate_to_band(x: FloatArray, fs_hz: float, top_hz: float) -> tuple[FloatArray, float]:
    """Zero-phase low-pass at ``top_hz`` and reduce the rate to about 4× ``top_hz``."""
    target = 4.0 * top_hz
    if target >= fs_hz / 2:
        return np.asarray(x, dtype=np.float64), fs_hz
    n_out = 2 * math.ceil(x.size * target / fs_hz / 2)
    y = fft_lowpass(x, x.size, n_out, 1.1 * top_hz * x.size / fs_hz, 1.3 * top_hz * x.size / fs_hz)
    return y, fs_hz * y.size / x.size


def _coarse_to_fine_path(score: FloatArray, max_jump: int) -> NDArray[np.int_]:
    """Viterbi on a max-pooled grid (≤ :data:`COARSE_JUMPS` cells per jump), then the best fine
    cell within ±1 coarse cell of the coarse path."""
    pool = max(1, math.ceil(max_jump / COARSE_JUMPS))
    n_frames, n = score.shape
    cells = math.ceil(n / pool)
    padded = np.full((n_frames, cells * pool), -np.inf)
    padded[:, :n] = score
    coarse = padded.reshape(n_frames, cells, pool).max(axis=2)
    jump = max(1, math.ceil(max_jump / pool))
    path = _viterbi(coarse, JUMP_PENALTY, jump, float(jump))
    lo = np.clip((path - 1) * pool, 0, n - 1)
    hi = np.clip((path + 2) * pool, 1, n)
    fine = np.empty(n_frames, dtype=np.int64)
    for f in range(n_frames):
        fine[f] = lo[f] + int(np.argmax(score[f, lo[f] : hi[f]]))
    return fine


def _viterbi(
    score: FloatArray, penalty: float, max_jump: int, scale: float = 1.0
) -> NDArray[np.int_]:
    """Best path (one column per row) maximising Σ score − penalty·(Δ/scale)², |Δ| ≤ max_jump."""
    n_frames, n_bins = score.shape
    total = score[0].copy()
    back = np.zeros((n_frames, n_bins), dtype=np.int64)
    jumps = np.arange(-max_jump, max_jump + 1)
    cost = penalty * (jumps / scale) ** 2
    idx = np.arange(n_bins)
    for f in range(1, n_frames):
        best = np.full(n_bins, -np.inf)
        arg = np.zeros(n_bins, dtype=np.int64)
        for j, c in zip(jumps, cost, strict=True):
            src = idx - j
            ok = (src >= 0) & (src < n_bins)
            cand = np.full(n_bins, -np.inf)
            cand[ok] = total[src[ok]] - c
            better = cand > best
            best[better] = cand[better]
            arg[better] = src[better]
        total = best + score[f]
        back[f] = arg
    path = np.empty(n_frames, dtype=np.int64)
    path[-1] = int(np.argmax(total))
    for f in range(n_frames - 1, 0, -1):
        path[f - 1] = back[f, path[f]]
    return path


def _parabolic_shift(score: FloatArray, path: NDArray[np.int_]) -> FloatArray:
    """Sub-grid offset of each path point by parabolic interpolation of the score."""
    k = np.clip(path, 1, score.shape[1] - 2)
    rows = np.arange(path.size)
    a, b, c = score[rows, k - 1], score[rows, k], score[rows, k + 1]
    denom = a - 2 * b + c
    safe = np.where(denom < 0, denom, -1.0)
    shift = np.where(denom < 0, 0.5 * (a - c) / safe, 0.0)
    return np.asarray(np.clip(shift, -0.5, 0.5) + (k - path), dtype=np.float64)


def profile_from_track(
    track: SpeedTrack, *, shaft: str, span_s: tuple[float, float]
) -> SpeedProfile:
    """Integrate the tracked speed (rev/s) to a shaft angle over ``span_s`` (trapezoids).

    The speed is held constant from the first/last frame centre to the span ends.
    """
    speed = track.speed_hz
    t = track.time_s
    if span_s[0] < t[0]:
        t, speed = np.concatenate(([span_s[0]], t)), np.concatenate(([speed[0]], speed))
    if span_s[1] > t[-1]:
        t, speed = np.concatenate((t, [span_s[1]])), np.concatenate((speed, [speed[-1]]))
    steps = 0.5 * (speed[1:] + speed[:-1]) * np.diff(t)
    angle = np.concatenate(([0.0], np.cumsum(np.maximum(steps, 0.0))))
    return SpeedProfile(
        shaft=shaft, times_s=t, angle_rev=angle, source="vibration", quality=track.confidence
    )


def comb_orders(
    train: GearTrain, shaft: str, *, ring_sensor: bool = True
) -> tuple[FloatArray, FloatArray]:
    """Kinematic orders of ``shaft`` for the comb, with weights.

    A ring-fixed sensor (``ring_sensor``) sees the lines of
    :func:`~epicycle.kinematics.ring_sensor_lines` around each mesh harmonic (relative
    predicted amplitude ≥ 0.3, weight = that amplitude; GMF itself only where the planets do
    not cancel it) and the planet pass (weight 0.5); another sensor sees the mesh harmonics
    h·GMF (weight 1), h = 1..:data:`COMB_HARMONICS`.
    """
    orders = train.orders(shaft)
    gmf = orders["gmf"]
    if gmf is None:
        raise SignalError(f"shaft {shaft!r} is fixed: no order to track")
    per_carrier = abs(train.ratio("carrier") - train.ratio("ring")) / abs(train.ratio(shaft))
    table: dict[float, float] = {}
    if not ring_sensor or per_carrier == 0:
        for h in range(1, COMB_HARMONICS + 1):
            table[round(h * float(gmf), 6)] = 1.0
    else:
        lines = ring_sensor_lines(train.stage, COMB_HARMONICS)
        strongest = {line.harmonic: line.amplitude for line in dominant_lines(lines)}
        for line in lines:
            rel = line.amplitude / strongest[line.harmonic]
            if rel >= 0.3:
                key = round(line.carrier_order * per_carrier, 6)
                table[key] = max(table.get(key, 0.0), rel)
        if orders["planet_pass"]:
            table.setdefault(round(float(orders["planet_pass"]), 6), 0.5)
    keys = sorted(table)
    return np.asarray(keys, dtype=np.float64), np.asarray([table[k] for k in keys])


def tacholess_profile(
    ch: Channel,
    orders: ArrayLike,
    shaft_rpm_range: tuple[float, float],
    *,
    shaft: str,
    weights: ArrayLike | None = None,
    window_s: float = WINDOW_S,
) -> SpeedProfile:
    """Speed of ``shaft`` from one vibration channel (module docstring).

    Parameters
    ----------
    ch : Channel
        Vibration channel (no gaps).
    orders, weights : array_like
        Comb orders of ``shaft`` and their weights (:func:`comb_orders`).
    shaft_rpm_range : (float, float)
        Speed range of ``shaft``, rpm (the search seed).
    shaft : str
        Shaft name.
    window_s : float
        STFT window, s.
    """
    if ch.gaps:
        raise SignalError(f"channel {ch.name!r} has data gaps; estimate speed per segment")
    lo, hi = (v / 60.0 for v in shaft_rpm_range)
    track = track_speed(
        ch.samples, ch.fs_hz, orders, (lo, hi), weights=weights, window_s=window_s, t0_s=ch.t0_s
    )
    span = (ch.t0_s, ch.t0_s + (ch.n_samples - 1) / ch.fs_hz)
    profile = profile_from_track(track, shaft=shaft, span_s=span)
    for _ in range(PHASE_PASSES):  # each pass sharpens the lines the next one picks from
        try:
            profile = refine_by_phase(ch, profile, orders)
        except SignalError as err:
            log.info("tacholess: phase refinement stopped (%s)", err)
            break
    return profile


def refine_by_phase(ch: Channel, profile: SpeedProfile, orders: ArrayLike) -> SpeedProfile:
    """Angle correction fused from the phases of all clean comb lines (multi-order).

    The channel is resampled with ``profile``; every comb order is band-passed in the angle
    domain (±40 % of the distance to the nearest other comb order, at most ±1.5 orders;
    zero-padded, non-circular filtering) and the deviation of its analytic phase from
    2π·o·θ, divided by 2π·o, is one estimate of the angle error (Urbanek et al. 2013, step 2;
    Bonnardot et al. 2005, "Use of the acceleration signal of a gearbox in order to perform
    angular resampling (with limited speed fluctuation)", MSSP 19). The estimates are fused
    by re-weighted least squares (:func:`_fused_angle_error`; multi-order fusion as in
    Leclère, André & Antoni 2016, "A multi-order probabilistic approach for Instantaneous
    Angular Speed tracking", MSSP 81): a single line's phase also carries its transfer path
    (a line crossing a resonance turns by up to π), which differs from line to line, while
    a true angle error moves every line in proportion to its order. Before and after the
    resampled whole revolutions the previous profile is kept, shifted by the end corrections.

    Raises
    ------
    SignalError
        Fewer than 4 revolutions, no clean comb line, or a non-monotone corrected angle.
    """
    o = np.unique(np.atleast_1d(np.asarray(orders, dtype=np.float64)))
    halves = _band_halves(o)
    spr = 1 << max(6, math.ceil(math.log2(4.0 * o.max())))
    sig = resample_channel(ch, profile, spr, 1.3 * o.max() if 1.3 * o.max() < spr / 2 else None)
    if sig.n_revs < 4:
        raise SignalError(f"{sig.n_revs} revolutions are too few for phase refinement")
    spec = order_spectrum(sig, max_order=1.3 * o.max())
    snr = _band_snr(spec.orders, spec.amplitude, o, halves)
    use = snr >= MIN_LINE_SNR
    if not np.any(use):
        raise SignalError("no clean comb line inside the resampled band")
    n = sig.n_revs * spr
    theta = sig.angle_rev[:n]
    delta = _fused_angle_error(sig.samples[:n], spr, theta, o[use], halves[use], snr[use])
    log.debug("tacholess: phase refinement fused orders %s", o[use])
    return _corrected_profile(profile, sig.times_s[:n], theta + delta, delta, spr)


def _band_halves(o: FloatArray) -> FloatArray:
    """Half-width of each comb line's band: 40 % of the gap to its nearest neighbour, ≤ 1.5."""
    if o.size == 1:
        return np.array([1.5])
    gaps = np.array([np.min(np.abs(np.delete(o, i) - v)) for i, v in enumerate(o)])
    return np.asarray(np.minimum(1.5, 0.4 * gaps), dtype=np.float64)


def _fused_angle_error(
    x: FloatArray, spr: int, theta: FloatArray, o: FloatArray, half: FloatArray, snr: FloatArray
) -> FloatArray:
    """Fused angle error, rev (zero median): inverse-variance weighted mean of the lines.

    Start weights SNR·o²; then each line is re-weighted by the inverse mean square of its
    deviation from the fusion of the *other* lines (leave-one-out, so a dominant line cannot
    vouch for itself): a line whose phase also wanders with its own path — a resonance, an
    interfering sideband — is trusted less (one re-weighting step of iteratively
    re-weighted least squares).
    """
    errors = np.empty((o.size, theta.size))
    for k, (v, h) in enumerate(zip(o, half, strict=True)):
        z = analytic_band(x, float(spr), (max(v - h, 0.0), v + h), linear=True)
        phase = np.unwrap(np.angle(z) - 2 * np.pi * v * theta)
        errors[k] = (phase - np.median(phase)) / (2 * np.pi * v)
    weights = snr * o**2
    if o.size > 2:
        total = weights @ errors
        others = (total[None, :] - weights[:, None] * errors) / (weights.sum() - weights)[:, None]
        spread = np.mean((errors - others) ** 2, axis=1)
        weights = 1.0 / np.maximum(spread, 1e-12 * np.max(spread) + 1e-300)
    return np.asarray(weights @ errors / weights.sum(), dtype=np.float64)


def _corrected_profile(
    profile: SpeedProfile, times_s: FloatArray, angle_rev: FloatArray, delta: FloatArray, spr: int
) -> SpeedProfile:
    """Knots every 1/16 rev of the corrected angle; outside the resampled span (the partial
    first and last revolution) the previous profile, shifted by the end corrections."""
    step = max(1, spr // 16)
    knots_t, knots_a = times_s[::step], angle_rev[::step]
    gap = knots_t[1] - knots_t[0] if knots_t.size > 1 else 0.0
    head = profile.times_s < knots_t[0] - gap
    tail = profile.times_s > knots_t[-1] + gap
    knots_t = np.concatenate((profile.times_s[head], knots_t, profile.times_s[tail]))
    knots_a = np.concatenate(
        (profile.angle_rev[head] + delta[0], knots_a, profile.angle_rev[tail] + delta[-1])
    )
    if np.any(np.diff(knots_a) <= 0):
        raise SignalError("phase-refined angle is not monotone")
    return SpeedProfile(
        profile.shaft, knots_t, knots_a, source="vibration", quality=profile.quality
    )


def _band_snr(
    orders: FloatArray, amplitude: FloatArray, comb: FloatArray, half: FloatArray
) -> FloatArray:
    """Band SNR of each comb line (0 where it cannot be measured).

    Power within ±half of the order (a smeared line keeps its power there) over the median
    power density of the ±3-order neighbourhood outside the band times the band width; the
    phase-noise variance of the line is ∝ 1/SNR.
    """
    power = amplitude**2
    out = np.zeros(comb.size)
    for i, (o, h) in enumerate(zip(comb, half, strict=True)):
        band = np.abs(orders - o) <= h
        near = (np.abs(orders - o) <= 3.0) & ~band
        if np.count_nonzero(band) < 2 or np.count_nonzero(near) < 4:
            continue
        noise = max(float(np.median(power[near])) * np.count_nonzero(band), 1e-300)
        out[i] = float(power[band].sum()) / noise
    return out


def tacholess_from_config(rec: Recording, cfg: GearboxConfig) -> SpeedProfile:
    """Vibration-based speed of the tacho's shaft (or the operating/input shaft).

    Uses the first configured sensor present in ``rec``, the kinematic comb
    (:func:`comb_orders`) and the ``[operating]`` rpm range (5–100 % of ``rpm_max`` when
    ``rpm_min`` is below that).

    Raises
    ------
    SignalError
        Without a ``[gearbox]`` and ``[operating]`` section, or without a sensor channel.
    """
    if cfg.gearbox is None or cfg.operating is None:
        raise SignalError(
            "speed from vibration needs [gearbox] and [operating] (rpm range) in the config"
        )
    train = GearTrain.from_config(cfg)
    ops = cfg.operating
    ref = ops.shaft or cfg.gearbox.input
    shaft = cfg.tacho.shaft if cfg.tacho is not None else ref
    ratio = abs(train.ratio(shaft, ref))
    lo = max(ops.rpm_min, 0.05 * ops.rpm_max) * ratio
    sensors = [s for s in cfg.sensors if s.channel in rec]
    if not sensors:
        raise SignalError(f"no configured sensor channel in {rec.source or 'the recording'}")
    orders, weights = comb_orders(train, shaft, ring_sensor=sensors[0].location == "ring")
    prof = tacholess_profile(
        rec[sensors[0].channel], orders, (lo, ops.rpm_max * ratio), shaft=shaft, weights=weights
    )
    log.info("speed from vibration of %s: confidence %.2f", shaft, prof.quality)
    return prof
