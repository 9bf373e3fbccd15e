"""The indicator table: every condition indicator of a recording, one row per window.

Gearbox mode (``cfg.gearbox`` given): speed (tacho, else vibration) → order tracking of the
ring sensor in carrier angle (M·Q samples per carrier revolution, Q samples per mesh tooth) →
per window of whole carrier revolutions: carrier TSA, separated planet averages, sun average
(:mod:`.tsa`), their regular/residual/difference signals (:mod:`.residual`), statistics and
gear metrics (:mod:`.metrics`), planetary fault evidence (:mod:`.evidence`) and operating
descriptors (:mod:`.operating`). A recording with data gaps is processed per gap-free stretch;
windows never straddle a gap.

Generic mode (no ``[gearbox]``, or a held carrier where no planet passes the sensor):
the kinematics-free descriptors of every sensor channel (:mod:`.generic`, the same
columns a generic baseline is commissioned on) in fixed-length time windows.

Planet-pass phase: the configured ``[[sensors]] angle_deg`` when the speed comes from a tacho,
else estimated from the data (:func:`.tsa.planet_pass_phase`) on the first window and kept.
Every row also reports the data's own estimate and the modulation depth, and a warning is
logged when a configured angle disagrees with the data (info when a ring-fixed event or a
window shorter than a planet hunting period explains it, :mod:`.pass_phase_check`).

Column names are stable snake_case:

* carrier average: ``tsa_{rms,peak,crest_factor,skewness,kurtosis}``, ``residual_*``,
  ``difference_*`` (same statistics), gear metrics ``tsa_{fm0,fm4,m6a,m8a,na4,na4_star,nb4,
  energy_ratio,sideband_level_factor,sideband_index}``, averaging quality ``tsa_n_averages``,
  ``tsa_noise_rms``, ``tsa_coverage``;
* separated averages ``planet<k>_*`` (k = 1 … N) and ``sun_*``: the same set with the gear's
  name as prefix (``planet2_fm4``, ``sun_residual_kurtosis``);
* evidence (dB over the local noise floor): ``planet<k>_fault_db``, ``sun_fault_db``,
  ``ring_fault_db``; ``planet<k>_local_db``, the same planet evidence in the local-path
  averages that the rigid-body ring motion cannot spread between planets
  (:mod:`.local_separation`); ``planet<k>_band_db``, ``sun_band_db``, ``ring_band_db``, of the
  band above the kept orders where impacts ring (:mod:`.band_envelope`); lines ``sun_env_db``,
  ``planet_env_db``, ``sun_sideband_db``, ``planet_sideband_db`` (envelope, order spectrum);
* ``raw_*`` statistics of the time signal; ``n_carrier_revs``, ``sensor_angle_deg``,
  ``sensor_angle_estimated_deg``, ``planet_pass_modulation``;
* operating: ``rpm_mean``, ``rpm_min``, ``rpm_max`` (of the ``[operating]`` shaft, else the
  tacho's), ``regime``, ``speed_quality``, ``load_nm`` (with a torque channel), ``t_start_s``,
  ``t_end_s``.

NA4/NB4 use a running baseline over the windows so far, in time order (Zakrajsek et al. 1993).

Computation: the averages are formed window by window (:mod:`.tsa`); the statistics and gear
metrics of each gear are then computed over all windows at once, one row per average (the
row-wise forms of :mod:`.metrics`, one FFT over all rows), with the running baselines updated
row by row. :func:`window_row` (the streaming form) is the same code on one window.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from epicycle.config import GearboxConfig
from epicycle.core import AngleSignal, Channel, FloatArray, Recording, SpeedProfile
from epicycle.errors import SignalError
from epicycle.kinematics import GearTrain, PlanetaryStage, classify_phasing
from epicycle.pipeline import evidence as ev
from epicycle.pipeline import metrics as mt
from epicycle.pipeline.average_columns import IndicatorState, average_rows
from epicycle.pipeline.band_envelope import (
    band_envelope_signal,
    band_evidence_db,
    band_windows,
    envelope_grid,
    resonance_band_hz,
    select_band,
)
from epicycle.pipeline.generic import generic_table
from epicycle.pipeline.line_removal import remove_discrete_lines
from epicycle.pipeline.operating import operating, torque_channel, window_quality
from epicycle.pipeline.pass_phase_check import (
    check_config_angle,
    ring_event_db,
    separation_angle_deg,
)
from epicycle.pipeline.trace import IndicatorTrace, JudgedAverages
from epicycle.pipeline.tsa import averages as tsa
from epicycle.pipeline.tsa.local_separation import local_planet_averages
from epicycle.pipeline.tsa.residual import OrderModel
from epicycle.pipeline.tsa.windows import (
    carrier_windows,
    planet_hunting_revs,
    window_span_s,
)
from epicycle.threads import with_single_thread_blas

if TYPE_CHECKING:
    import pandas as pd

log = logging.getLogger(__name__)

#: Samples per mesh tooth Q (rounded up to a multiple of the planet count).
SAMPLES_PER_TOOTH = 12
#: Low-pass of the carrier-angle tracking where it cannot decimate (``order_track``'s
#: ``anti_alias``): content above the kept orders is removed, never folded into them (#17);
#: where tooth impacts ring it is read as its own evidence (``*_band_db``, :mod:`.band_envelope`).
PLANETARY_ANTI_ALIAS = True
#: Cancel narrow lines fixed in Hz (line pickup) before the averages (:mod:`.line_removal`):
#: over seconds they leak into the low sun orders and mesh sidebands the evidence reads.
REMOVE_DISCRETE_LINES = True
#: Healthy planet-pass sidebands per side treated as regular in the carrier TSA.
CARRIER_REGULAR_SIDEBANDS = ev.REGULAR_PLANET_PASS_SIDEBANDS


@dataclass(frozen=True)
class PlanetaryContext:
    """Everything fixed by the configuration that the window computations need."""

    stage: PlanetaryStage
    train: GearTrain
    channel: str
    mesh: int
    samples_per_tooth: int
    config_sensor_angle_deg: float | None
    settings: tsa.SeparationSettings
    top_carrier_hz: float | None = None

    @classmethod
    def from_config(
        cls, cfg: GearboxConfig, channel: str, speed_source: str = "tacho"
    ) -> PlanetaryContext:
        """Context of ``channel`` (a configured sensor) in a gearbox config.

        The configured sensor angle refers to the carrier angle at the first tacho pulse; a
        speed estimated from vibration has an arbitrary angle origin, so the pass phase is
        then always estimated from the data.
        """
        train = GearTrain.from_config(cfg)
        angle = cfg.sensor(channel).angle_deg if speed_source == "tacho" else None
        stage = train.stage
        n = stage.n_planets
        q = n * math.ceil(SAMPLES_PER_TOOTH / n)
        top = None
        if cfg.operating is not None:  # the configured top speed, carrier rev/s
            shaft = cfg.operating.shaft or stage.input
            top = cfg.operating.rpm_max / 60.0 * abs(train.ratio("carrier", shaft))
        return cls(
            stage=stage,
            train=train,
            channel=channel,
            mesh=tsa.mesh_per_carrier_rev(stage),
            samples_per_tooth=q,
            config_sensor_angle_deg=angle,
            settings=tsa.SeparationSettings(samples_per_tooth=q),
            top_carrier_hz=top,
        )

    @property
    def samples_per_rev(self) -> int:
        """Carrier-angle samples per revolution M·Q."""
        return self.mesh * self.samples_per_tooth

    @property
    def max_order(self) -> float:
        """Highest carrier order the tracker must keep: (EVIDENCE_HARMONICS + ½)·M."""
        return min(0.45 * self.samples_per_rev, (ev.EVIDENCE_HARMONICS + 0.5) * self.mesh)

    @property
    def envelope_grid(self) -> tuple[int, float]:
        """Band envelope's carrier grid: (samples per revolution, highest kept carrier order)."""
        q, top = envelope_grid(self.mesh, self.stage.n_planets)
        return self.mesh * q, top

    def carrier_model(self) -> OrderModel:
        """Carrier TSA: mesh M with ±3 planet-pass sidebands (every order if unequally spaced)."""
        if classify_phasing(self.stage).spacing == "equal":
            return OrderModel(self.mesh, 1, self.stage.n_planets, CARRIER_REGULAR_SIDEBANDS)
        return OrderModel(self.mesh, 1, 1, CARRIER_REGULAR_SIDEBANDS * self.stage.n_planets)


# --------------------------------------------------------------------------- one window


def _sensor_angle(
    phase: tsa.PlanetPassPhase,
    ctx: PlanetaryContext,
    state: IndicatorState,
    ring_event: float = float("nan"),
    window_revs: float = float("inf"),
) -> float:
    """Separation angle: the configured sensor angle, else the first window's estimate.

    The configured angle (carrier frame at the first tacho pulse, docs/architecture.md) fixes which
    planet is planet 1 and is checked against the data (:mod:`.pass_phase_check`, with the
    window's ring evidence and length). Without it the planets are only known up to a cyclic
    shift, and the windows are centred where the mesh-band envelope peaks
    (:func:`.pass_phase_check.separation_angle_deg`); ``phase.sensor_angle_deg`` (the
    geometric pass from the sidebands) is reported next to it. Kept for later windows.
    """
    if state.sensor_angle_deg is None:
        state.sensor_angle_deg = separation_angle_deg(phase, ctx.config_sensor_angle_deg)
        if ctx.config_sensor_angle_deg is not None:
            state.sensor_angle_source = "config"
            check_config_angle(
                phase,
                state.sensor_angle_deg,
                ctx.stage.n_planets,
                ring_event_db=ring_event,
                window_revs=window_revs,
                hunting_revs=planet_hunting_revs(ctx.stage),
            )
        else:
            state.sensor_angle_source = "estimated"
            log.info(
                "sensor angle estimated from the data: planet-pass %s %.1f°, mesh-band envelope "
                "peak %.1f° (used for the separation; mod %.0f°)",
                phase.method,
                phase.sensor_angle_deg,
                state.sensor_angle_deg,
                360.0 / ctx.stage.n_planets,
            )
    return state.sensor_angle_deg


@dataclass(frozen=True, eq=False)
class _WindowAverages:
    """The averages of one window and their evidence columns (:func:`_window_averages`)."""

    carrier: tsa.SyncAverage
    planets: list[tsa.SyncAverage]
    sun: tsa.SyncAverage
    planet_fault_db: list[float]
    sun_fault_db: float
    tail: dict[str, float]


def _window_averages(
    win: AngleSignal, ctx: PlanetaryContext, state: IndicatorState, band: AngleSignal | None
) -> _WindowAverages:
    """Carrier TSA, separated planet and sun averages and the evidence of one window.

    ``band``: the same window of the band envelope (:mod:`.band_envelope`; None: NaN columns).
    """
    st = ctx.stage
    carrier = tsa.carrier_tsa(win, st)
    phase = tsa.planet_pass_phase(carrier, st, ctx.max_order)
    ring_db = float("nan")
    if state.sensor_angle_deg is None and ctx.config_sensor_angle_deg is not None:
        ring_db = ring_event_db(carrier, st, ctx.max_order)
    beta = _sensor_angle(phase, ctx, state, ring_db, win.n_revs)
    tail = {"ring_fault_db": ev.ring_fault_db(carrier, st)}
    planets, sun = tsa.separate(win, st, beta, ctx.settings)
    tail.update(_local_evidence(win, ctx, beta))
    tail.update(band_evidence_db(band, st, beta, ctx.settings.window))
    if win.n_revs >= 4:
        tail.update(ev.spectral_evidence_db(win, carrier, st))
    else:
        keys = ("sun_env_db", "planet_env_db", "sun_sideband_db", "planet_sideband_db")
        tail.update(dict.fromkeys(keys, float("nan")))
    tail["n_carrier_revs"] = float(win.n_revs)
    tail["sensor_angle_deg"] = beta
    tail["sensor_angle_estimated_deg"] = phase.sensor_angle_deg
    tail["planet_pass_modulation"] = phase.modulation
    return _WindowAverages(
        carrier=carrier,
        planets=planets,
        sun=sun,
        planet_fault_db=[ev.planet_fault_db(avg, st) for avg in planets],
        sun_fault_db=ev.sun_fault_db(sun, st),
        tail=tail,
    )


def _local_evidence(win: AngleSignal, ctx: PlanetaryContext, beta: float) -> dict[str, float]:
    """``planet<k>_local_db`` (:mod:`.local_separation`); NaN for windows shorter than a
    planet hunting period, whose tooth bins are not seen across the revolution.
    """
    keys = [f"planet{k + 1}_local_db" for k in range(ctx.stage.n_planets)]
    if win.n_revs < planet_hunting_revs(ctx.stage):
        return dict.fromkeys(keys, float("nan"))
    local = local_planet_averages(win, ctx.stage, beta, ctx.settings, convergence=False)
    return dict(zip(keys, ev.planet_fault_dbs(local, ctx.stage), strict=True))


def _indicator_rows(
    parts: list[_WindowAverages], ctx: PlanetaryContext, state: IndicatorState
) -> list[dict[str, float]]:
    """The indicator columns of windows whose averages are ``parts`` (in time order)."""
    if not parts:
        return []
    st = ctx.stage
    carrier = average_rows(
        [p.carrier for p in parts], ctx.carrier_model(), ["tsa"] * len(parts), state
    )
    flat = [avg for p in parts for avg in p.planets]
    planets = average_rows(flat, OrderModel(st.planet_teeth), [a.name for a in flat], state)
    suns = average_rows(
        [p.sun for p in parts], OrderModel(st.sun_teeth), ["sun"] * len(parts), state
    )
    rows = []
    n = st.n_planets
    for i, part in enumerate(parts):
        row = carrier[i]
        for k, avg in enumerate(part.planets):
            row.update(planets[i * n + k])
            row[f"{avg.name}_fault_db"] = part.planet_fault_db[k]
        row.update(suns[i])
        row["sun_fault_db"] = part.sun_fault_db
        row.update(part.tail)
        rows.append(row)
    return rows


#: Windows whose gear metrics are computed together: bounds the memory on long records (the
#: averages of a batch are held at once), well above where the vectorisation gain saturates.
WINDOW_BATCH = 32


def windows_indicators(
    wins: list[AngleSignal],
    ctx: PlanetaryContext,
    state: IndicatorState,
    sink: list[JudgedAverages] | None = None,
    bands: list[AngleSignal | None] | None = None,
) -> list[dict[str, float]]:
    """All angle-domain indicators of windows of whole carrier revolutions, in time order.

    The averages are formed window by window (:mod:`.tsa`), then every gear metric is
    computed once over the averages of a gear in a batch of up to :data:`WINDOW_BATCH`
    windows (:func:`average_rows`). Updates ``state`` (running baselines in window order;
    the sensor angle on first use), also for the windows before one that fails, as
    window-by-window processing would.

    Parameters
    ----------
    wins : list of AngleSignal
        Windows of whole carrier revolutions of the ring sensor, in time order.
    ctx : PlanetaryContext
        Configuration context (stage, channel, samples per tooth).
    state : IndicatorState
        Running state (NA4/NB4 baselines, sensor angle), updated.
    sink : list, optional
        Receives every window's averages (:class:`~epicycle.pipeline.trace.JudgedAverages`,
        what the report draws).
    bands : list, optional
        The same windows of the resonance-band envelope (:func:`track_band`; default none:
        the ``*_band_db`` columns are NaN).

    Returns
    -------
    list of dict
        The angle-domain columns of each window.
    """
    rows: list[dict[str, float]] = []
    envelopes = list(bands) if bands is not None else [None] * len(wins)
    if len(envelopes) != len(wins):
        raise SignalError(f"{len(envelopes)} band-envelope windows for {len(wins)} windows")
    for first in range(0, len(wins), WINDOW_BATCH):
        parts: list[_WindowAverages] = []
        try:
            stop = first + WINDOW_BATCH
            for win, band in zip(wins[first:stop], envelopes[first:stop], strict=True):
                parts.append(_window_averages(win, ctx, state, band))
                if sink is not None:
                    sink.append(_judged(win, parts[-1]))
        finally:
            rows += _indicator_rows(parts, ctx, state)
    return rows


def _judged(win: AngleSignal, part: _WindowAverages) -> JudgedAverages:
    t0, t1 = window_span_s(win)
    beta = part.tail["sensor_angle_deg"]
    return JudgedAverages(t0, t1, win.n_revs, part.carrier, tuple(part.planets), part.sun, beta)


def window_indicators(
    win: AngleSignal, ctx: PlanetaryContext, state: IndicatorState
) -> dict[str, float]:
    """All angle-domain indicators of one window of whole carrier revolutions.

    Updates ``state`` (running baselines; the sensor angle on first use).
    """
    return windows_indicators([win], ctx, state)[0]


def window_profile(
    win: AngleSignal, train: GearTrain, shaft: str, quality: float = 1.0
) -> SpeedProfile:
    """Speed profile of ``shaft`` rebuilt from the sample times of a carrier-angle window.

    Knots every quarter carrier revolution (the tracker placed the samples on the profile, so
    this is the same smooth curve); angles scaled by |ratio(shaft, carrier)| (rigid-body
    kinematics). Used for the operating columns in batch and streaming alike.

    Parameters
    ----------
    win : AngleSignal
        A carrier-angle window (sample times, s).
    train : GearTrain
        The gear train (ratio of ``shaft`` to the carrier).
    shaft : str
        Shaft whose profile is rebuilt.
    quality : float
        Speed quality to attach, [0, 1].
    """
    step = max(1, win.samples_per_rev // 4)
    n = win.samples.size
    idx = np.append(np.arange(0, n, step), n - 1)
    t1 = window_span_s(win)[1]
    times = np.append(win.times_s[idx], t1)
    angles = np.append(
        win.start_rev + idx / win.samples_per_rev, win.start_rev + n / win.samples_per_rev
    )
    ratio = 1.0 if shaft == "carrier" else abs(train.ratio(shaft, "carrier"))
    return SpeedProfile(shaft, times, angles * ratio, quality=float(np.clip(quality, 0.0, 1.0)))


def window_row(
    win: AngleSignal,
    ctx: PlanetaryContext,
    state: IndicatorState,
    *,
    raw: FloatArray,
    torque: Channel | None,
    speed_quality: float,
    report_shaft: str,
    sink: list[JudgedAverages] | None = None,
    band: AngleSignal | None = None,
) -> dict[str, float | str]:
    """One table row: indicators of ``win``, raw statistics, operating descriptors.

    Parameters
    ----------
    win : AngleSignal
        Whole carrier revolutions of the ring sensor.
    ctx, state : PlanetaryContext, IndicatorState
        Configuration context and running state (updated).
    raw : ndarray
        Time-domain samples of the sensor over the window (for the ``raw_*`` statistics).
    torque : Channel, optional
        Torque channel (``load_nm``).
    speed_quality : float
        Speed quality of the window, [0, 1].
    report_shaft : str
        Shaft whose rpm the operating columns report.
    sink : list, optional
        Receives the window's :class:`~epicycle.pipeline.trace.JudgedAverages`.
    band : AngleSignal, optional
        The same window of the resonance-band envelope (``*_band_db``; NaN without).
    """
    rows = window_rows(
        [win],
        ctx,
        state,
        raws=[raw],
        torque=torque,
        speed_qualities=[speed_quality],
        report_shaft=report_shaft,
        sink=sink,
        bands=[band],
    )
    return rows[0]


def window_rows(
    wins: list[AngleSignal],
    ctx: PlanetaryContext,
    state: IndicatorState,
    *,
    raws: list[FloatArray],
    torque: Channel | None,
    speed_qualities: list[float],
    report_shaft: str,
    sink: list[JudgedAverages] | None = None,
    bands: list[AngleSignal | None] | None = None,
) -> list[dict[str, float | str]]:
    """:func:`window_row` of successive windows (one raw block and speed quality each).

    Same rows as one :func:`window_row` call per window in time order; the gear metrics are
    computed over all windows at once (:func:`windows_indicators`, which fills ``sink``).

    Parameters
    ----------
    wins : list of AngleSignal
        Windows of whole carrier revolutions of the ring sensor, in time order.
    ctx, state : PlanetaryContext, IndicatorState
        Configuration context and running state (updated).
    raws : list of ndarray
        Time-domain samples of the sensor over each window (``raw_*`` statistics).
    torque : Channel, optional
        Torque channel (``load_nm``).
    speed_qualities : list of float
        Speed quality of each window, [0, 1].
    report_shaft : str
        Shaft whose rpm the operating columns report.
    sink : list, optional
        Receives each window's :class:`~epicycle.pipeline.trace.JudgedAverages`.
    bands : list, optional
        The same windows of the resonance-band envelope (:func:`track_band`).

    Returns
    -------
    list of dict
        One table row per window.
    """
    rows: list[dict[str, float | str]] = [
        dict(r) for r in windows_indicators(wins, ctx, state, sink, bands)
    ]
    for row, win, raw, quality in zip(rows, wins, raws, speed_qualities, strict=True):
        t0, t1 = window_span_s(win)
        row.update(mt.finite_statistics(raw, "raw"))
        profile = window_profile(win, ctx.train, report_shaft, quality)
        row.update(operating(profile, t0, t1, torque).columns())
    return rows


def raw_samples(ch: Channel, t0_s: float, t1_s: float) -> FloatArray:
    """Samples of ``ch`` with t0_s <= t < t1_s."""
    a = max(0, math.ceil((t0_s - ch.t0_s) * ch.fs_hz - 1e-9))
    b = max(a, math.ceil((t1_s - ch.t0_s) * ch.fs_hz - 1e-9))
    return np.asarray(ch.samples[a:b], dtype=np.float64)


# --------------------------------------------------------------------------- entry points


def primary_channel(rec: Recording, cfg: GearboxConfig, channel: str | None = None) -> str:
    """``channel`` if given, else the first configured sensor present in ``rec``."""
    if channel is not None:
        rec[channel]  # raises KeyError naming the channels
        return channel
    for sensor in cfg.sensors:
        if sensor.channel in rec:
            return sensor.channel
    raise SignalError(
        f"{rec.source or 'recording'}: none of the configured sensors "
        f"{[s.channel for s in cfg.sensors]} is in the recording ({rec.channel_names})"
    )


def track_carrier(
    rec: Recording, cfg: GearboxConfig, speed: SpeedProfile | None, channel: str
) -> tuple[AngleSignal, SpeedProfile, PlanetaryContext]:
    """Speed profile and the carrier-angle signal of ``channel`` (the colleague modules).

    Parameters
    ----------
    rec : Recording
        The recording.
    cfg : GearboxConfig
        Its configuration (gear train, tacho, sensor angle).
    speed : SpeedProfile, optional
        Precomputed speed profile (default: from the tacho, else from vibration).
    channel : str
        Accelerometer channel to order-track.
    """
    from epicycle.pipeline.resample import order_track
    from epicycle.pipeline.speed.tacho import speed_profile

    profile = speed if speed is not None else speed_profile(rec, cfg)
    ctx = PlanetaryContext.from_config(cfg, channel, profile.source)
    ang = order_track(
        rec,
        profile,
        channel=channel,
        shaft="carrier",
        samples_per_rev=ctx.samples_per_rev,
        max_order=ctx.max_order,
        train=ctx.train,
        anti_alias=PLANETARY_ANTI_ALIAS,
    )
    if REMOVE_DISCRETE_LINES:
        ang = remove_discrete_lines(rec[channel], ang)[0]
    return ang, profile, ctx


def track_band(
    rec: Recording,
    profile: SpeedProfile,
    ctx: PlanetaryContext,
    band_hz: tuple[float, float] | None = None,
) -> tuple[AngleSignal | None, tuple[float, float] | None]:
    """The resonance-band envelope of ``ctx.channel`` in carrier angle and its band, Hz.

    On the grid of :func:`.band_envelope.envelope_grid`; the band above the kept orders of
    :func:`track_carrier` (at the ``[operating]`` top speed when configured) most impulsive
    in ``rec`` (:func:`.band_envelope.select_band`) unless ``band_hz`` is given (a stream's
    band, chosen on its first segment). ``(None, None)`` when no band lies above the kept
    orders.

    Parameters
    ----------
    rec : Recording
        One gap-free stretch of the recording.
    profile : SpeedProfile
        Its speed profile.
    ctx : PlanetaryContext
        The configuration context (channel, kept orders, top speed).
    band_hz : tuple of float, optional
        The band to demodulate, Hz (default: chosen in ``rec``).

    Returns
    -------
    tuple
        (envelope in carrier angle or None, the band in Hz or None).
    """
    ch = rec[ctx.channel]
    if band_hz is None:
        above = resonance_band_hz(
            profile,
            ch.fs_hz,
            max_order=ctx.max_order,
            train=ctx.train,
            top_carrier_hz=ctx.top_carrier_hz,
        )
        if above is None or ch.gaps:
            return None, None
        band_hz = select_band(np.asarray(ch.samples), ch.fs_hz, above[0])
    env = band_envelope_signal(
        rec, profile, channel=ctx.channel, grid=ctx.envelope_grid, train=ctx.train,
        band_hz=band_hz,
    )  # fmt: skip
    return env, band_hz


def report_shaft(cfg: GearboxConfig, profile: SpeedProfile) -> str:
    """Shaft the operating rpm refer to: the ``[operating]`` shaft, else the profile's."""
    if cfg.operating is not None and cfg.operating.shaft is not None:
        return cfg.operating.shaft
    return profile.shaft


@with_single_thread_blas
def indicators(
    rec: Recording,
    cfg: GearboxConfig,
    *,
    window_revs: int | None = None,
    speed: SpeedProfile | None = None,
    channel: str | None = None,
    window_s: float | None = None,
    state: IndicatorState | None = None,
    trace: IndicatorTrace | None = None,
) -> pd.DataFrame:
    """Condition indicators of a recording: one row per window, one column per indicator.

    Parameters
    ----------
    rec : Recording
        The recording (accelerometer + tacho/speed, optional torque channel).
    cfg : GearboxConfig
        Gearbox configuration; without ``[gearbox]`` the generic mode runs.
    window_revs : int, optional
        Window length in whole carrier revolutions, non-overlapping (default: one window with
        every whole carrier revolution).
    speed : SpeedProfile, optional
        Precomputed speed profile (default: :func:`epicycle.pipeline.speed.tacho.speed_profile`).
    channel : str, optional
        Accelerometer channel (default: the first configured sensor in the recording; in
        generic mode every configured sensor).
    window_s : float, optional
        Generic mode only: window length, s (default: the generic baseline's window,
        :class:`epicycle.pipeline.generic.GenericSettings`).
    state : IndicatorState, optional
        Running state to continue (NA4/NB4 baselines over earlier recordings, the pass
        phase); updated in place. Default: a fresh state.
    trace : IndicatorTrace, optional
        Filled in place with the speed profile, carrier-angle signals and window averages
        the table was computed from (:mod:`epicycle.pipeline.trace`; the report draws them).

    Returns
    -------
    pandas.DataFrame
        Columns as in the module docstring; ``attrs`` holds ``shaft`` (rpm reference),
        ``speed_source``, ``channel``, ``sensor_angle_source``.
    """
    import pandas as pd

    if cfg.gearbox is None:
        return generic_table(rec, cfg, channel=channel, window_s=window_s)
    ch = primary_channel(rec, cfg, channel)
    if GearTrain.from_config(cfg).ratio("carrier") == 0.0:
        log.warning(
            "%s: the carrier is held (star arrangement): no planet passes the sensor, so no "
            "planetary TSA; computing the kinematics-free indicators",
            rec.source or "recording",
        )
        return generic_table(rec, cfg, channel=ch, window_s=window_s)
    state = IndicatorState() if state is None else state
    rows: list[dict[str, float | str]] = []
    source, shaft = "none", default_report_shaft(cfg)
    for part in gap_free_parts(rec, ch):
        try:
            part_rows, source, shaft = _part_rows(part, cfg, speed, ch, window_revs, state, trace)
        except SignalError as err:
            if part is rec:
                if rec.source and rec.source not in str(err):
                    raise SignalError(f"{rec.source}: {err}") from err
                raise
            log.warning("%s: segment %.2f–%.2f s skipped: %s", rec.source, *_span(part, ch), err)
            continue
        rows += part_rows
    if not rows:
        raise SignalError(f"{rec.source or 'recording'}: no gap-free stretch holds one window")
    table = pd.DataFrame(rows)
    table.attrs.update(
        shaft=shaft,
        speed_source=source,
        channel=ch,
        sensor_angle_source=state.sensor_angle_source,
    )
    return table


def _span(rec: Recording, channel: str) -> tuple[float, float]:
    c = rec[channel]
    return c.t0_s, c.t0_s + c.duration_s


def default_report_shaft(cfg: GearboxConfig) -> str:
    """The ``[operating]`` shaft, else the tacho's, else the carrier."""
    if cfg.operating is not None and cfg.operating.shaft is not None:
        return cfg.operating.shaft
    return cfg.tacho.shaft if cfg.tacho is not None else "carrier"


def gap_free_parts(rec: Recording, channel: str) -> list[Recording]:
    """The recording itself when ``channel`` has no gap, else one slice per gap-free stretch."""
    ch = rec[channel]
    if not ch.gaps:
        return [rec]
    return [
        rec.slice_time(ch.t0_s + a / ch.fs_hz, ch.t0_s + b / ch.fs_hz) for a, b in ch.segments()
    ]


def _part_rows(
    rec: Recording,
    cfg: GearboxConfig,
    speed: SpeedProfile | None,
    ch: str,
    window_revs: int | None,
    state: IndicatorState,
    trace: IndicatorTrace | None,
) -> tuple[list[dict[str, float | str]], str, str]:
    ang, profile, ctx = track_carrier(rec, cfg, speed, ch)
    if trace is not None:
        trace.channel, trace.profile = ch, profile
        trace.tracks.append(ang)
    shaft = report_shaft(cfg, profile)
    torque = torque_channel(rec)
    wins = carrier_windows(ang, window_revs)
    bands = band_windows(track_band(rec, profile, ctx)[0], wins, window_revs)
    spans = [window_span_s(win) for win in wins]
    rows = window_rows(
        wins,
        ctx,
        state,
        raws=[raw_samples(rec[ch], t0, t1) for t0, t1 in spans],
        torque=torque,
        speed_qualities=[window_quality(profile, t0, t1) for t0, t1 in spans],
        report_shaft=shaft,
        sink=None if trace is None else trace.windows,
        bands=bands,
    )
    return rows, profile.source, shaft
