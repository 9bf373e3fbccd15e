"""Streaming form of the indicator table: the same computations on a stream of blocks.

:class:`IndicatorStream` takes :class:`~epicycle.core.Recording` blocks of any length (as a
:class:`~epicycle.acquisition.base.Source` yields them) and emits one indicator row per
sliding window of whole carrier revolutions, with bounded memory and an explicit,
JSON-serialisable :class:`StreamState`.

Design (ObsPy/scipy ``ShortTimeFFT`` habit: process in parts, stitch deterministically):

1. **Speed and order tracking in fixed time segments.** The stream is cut into segments of
   ``segment_s`` seconds anchored at the first sample, whatever the block sizes. Segment j is
   order-tracked from the buffered data [j·T − margin, (j+1)·T + margin] (colleague modules
   ``speed.speed_profile`` and ``resample.order_track``) and contributes the carrier-angle
   samples up to its core end; the margins keep filter and spline edge effects out. Each
   segment's angle is referred to the absolute angle of the previous one at the joint
   (rounded to whole tacho pulses when the speed comes from a tacho), so the angle grid,
   the tooth alignment of the planet averages and the whole-revolution windows run on across
   segments exactly as in one long record.
2. **Windows of whole carrier revolutions.** Angle samples accumulate; every ``hop_revs``
   revolutions a window of ``window_revs`` revolutions is handed to
   :func:`epicycle.pipeline.indicator_table.window_row` — the one-window form of the very
   function the batch table uses (:func:`~epicycle.pipeline.indicator_table.window_rows`).
   The averages each row was computed from are kept beside the rows of the last
   :meth:`IndicatorStream.push` or :meth:`IndicatorStream.flush`
   (:attr:`IndicatorStream.window_averages`), so a viewer shows what was judged without
   computing them again.

Because segmentation depends only on absolute time and data, the rows do not depend on the
block sizes (tested with prime sizes), and the batch mode is this processor over one block.
Compared with :func:`epicycle.pipeline.indicators.indicators` over a whole record, only the
speed estimate differs (per segment instead of per record), by far less than the indicators'
own scatter.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from epicycle.config import GearboxConfig
from epicycle.core import AngleSignal, Channel, FloatArray, Recording, SpeedProfile
from epicycle.errors import SignalError
from epicycle.pipeline import generic
from epicycle.pipeline.generic import GenericSettings

# named imports: the package attribute ``epicycle.pipeline.indicators`` is the function
from epicycle.pipeline.indicator_table import (
    PLANETARY_ANTI_ALIAS,
    REMOVE_DISCRETE_LINES,
    IndicatorState,
    PlanetaryContext,
    default_report_shaft,
    primary_channel,
    track_band,
    window_row,
    window_span_s,
)
from epicycle.pipeline.line_removal import remove_discrete_lines
from epicycle.pipeline.trace import JudgedAverages
from epicycle.threads import with_single_thread_blas

if TYPE_CHECKING:
    import pandas as pd

log = logging.getLogger(__name__)


@dataclass
class ChannelBuffer:
    """Buffered samples of one channel on an integer sample clock; NaN marks lost data.

    ``samples[0]`` is sample ``start_index`` counted from ``origin_s`` (the channel's first
    sample in the stream), so times never accumulate rounding however often it is trimmed.
    """

    name: str
    fs_hz: float
    quantity: str
    unit: str
    origin_s: float
    start_index: int
    samples: FloatArray

    @property
    def end_index(self) -> int:
        """Sample index just after the last buffered sample."""
        return self.start_index + self.samples.size

    @property
    def end_s(self) -> float:
        """Time just after the last buffered sample, s."""
        return self.origin_s + self.end_index / self.fs_hz

    def _index(self, t_s: float) -> int:
        return math.ceil((t_s - self.origin_s) * self.fs_hz - 1e-6)

    def append(self, ch: Channel) -> None:
        """Append a block's channel; a hole in the sample clock becomes NaN (declared gap)."""
        offset = round((ch.t0_s - self.origin_s) * self.fs_hz) - self.end_index
        if offset < 0:
            raise SignalError(f"stream channel {self.name!r}: block at {ch.t0_s:.6f} s overlaps")
        self.samples = np.concatenate((self.samples, np.full(offset, np.nan), ch.samples))

    def trim_before(self, t_s: float) -> None:
        """Drop samples earlier than ``t_s``."""
        n = max(0, min(self.samples.size, self._index(t_s) - self.start_index))
        self.samples = self.samples[n:]
        self.start_index += n

    def channel(self, t_lo: float, t_hi: float) -> Channel:
        """Samples with t_lo <= t < t_hi as a :class:`Channel` (NaN runs declared as gaps)."""
        a = max(self.start_index, self._index(t_lo))
        b = max(a, min(self.end_index, self._index(t_hi)))
        x = self.samples[a - self.start_index : b - self.start_index]
        bad = np.flatnonzero(np.diff(np.r_[0, np.isnan(x).astype(int), 0]))
        gaps = tuple(zip(bad[::2].tolist(), bad[1::2].tolist(), strict=True))
        t0 = self.origin_s + a / self.fs_hz
        return Channel(self.name, x, self.fs_hz, self.quantity, self.unit, t0, None, gaps)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (NaN as null)."""
        return {
            "name": self.name,
            "fs_hz": self.fs_hz,
            "quantity": self.quantity,
            "unit": self.unit,
            "origin_s": self.origin_s,
            "start_index": self.start_index,
            "samples": [None if np.isnan(v) else float(v) for v in self.samples],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ChannelBuffer:
        """Rebuild from :meth:`to_dict` output."""
        x = np.array([np.nan if v is None else v for v in d["samples"]], dtype=np.float64)
        return cls(
            d["name"], d["fs_hz"], d["quantity"], d["unit"], d["origin_s"], d["start_index"], x
        )


@dataclass
class StreamState:
    """Everything an :class:`IndicatorStream` carries from one block to the next.

    ``buffers``: raw samples still needed; ``segment``: next time segment to track;
    ``anchor``: (time, absolute angle of the tacho shaft) at the end of the last tracked
    segment; ``angle_*``: carrier-angle samples not yet consumed, the first at global sample
    index ``angle_start_index``; ``band_*``: the same for the resonance-band envelope on its
    own carrier grid (:mod:`.band_envelope`; empty where a segment had none), ``band_hz`` its
    band, chosen on the first segment; ``next_window_rev``: first
    revolution of the next window; ``qualities``: (t_start, t_end, speed quality) of recent
    segments; ``indicator``: running NA4/NB4 baselines and the sensor angle.
    """

    buffers: dict[str, ChannelBuffer] = field(default_factory=dict)
    stream_t0_s: float | None = None
    segment: int = 0
    anchor: tuple[float, float] | None = None
    angle_samples: FloatArray = field(default_factory=lambda: np.zeros(0))
    angle_times: FloatArray = field(default_factory=lambda: np.zeros(0))
    band_samples: FloatArray = field(default_factory=lambda: np.zeros(0))
    band_times: FloatArray = field(default_factory=lambda: np.zeros(0))
    band_start_index: int = 0
    band_hz: tuple[float, float] | None = None
    angle_start_index: int = 0
    next_window_rev: int | None = None
    qualities: list[tuple[float, float, float]] = field(default_factory=list)
    indicator: IndicatorState = field(default_factory=IndicatorState)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready state (no pickling)."""
        return {
            "buffers": {k: b.to_dict() for k, b in self.buffers.items()},
            "stream_t0_s": self.stream_t0_s,
            "segment": self.segment,
            "anchor": None if self.anchor is None else list(self.anchor),
            "angle_samples": self.angle_samples.tolist(),
            "angle_times": self.angle_times.tolist(),
            "band_samples": self.band_samples.tolist(),
            "band_times": self.band_times.tolist(),
            "band_start_index": self.band_start_index,
            "band_hz": None if self.band_hz is None else list(self.band_hz),
            "angle_start_index": self.angle_start_index,
            "next_window_rev": self.next_window_rev,
            "qualities": [list(q) for q in self.qualities],
            "indicator": self.indicator.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StreamState:
        """Rebuild from :meth:`to_dict` output."""
        anchor = d["anchor"]
        return cls(
            buffers={k: ChannelBuffer.from_dict(v) for k, v in d["buffers"].items()},
            stream_t0_s=d["stream_t0_s"],
            segment=int(d["segment"]),
            anchor=None if anchor is None else (float(anchor[0]), float(anchor[1])),
            angle_samples=np.asarray(d["angle_samples"], dtype=np.float64),
            angle_times=np.asarray(d["angle_times"], dtype=np.float64),
            # a state saved before the envelope existed has none pending
            band_samples=np.asarray(d.get("band_samples", []), dtype=np.float64),
            band_times=np.asarray(d.get("band_times", []), dtype=np.float64),
            band_start_index=int(d.get("band_start_index", 0)),
            band_hz=None if d.get("band_hz") is None else (d["band_hz"][0], d["band_hz"][1]),
            angle_start_index=int(d["angle_start_index"]),
            next_window_rev=d["next_window_rev"],
            qualities=[(float(a), float(b), float(c)) for a, b, c in d["qualities"]],
            indicator=IndicatorState.from_dict(d["indicator"]),
        )


@dataclass(frozen=True)
class StreamSettings:
    """Window and segmentation settings of an :class:`IndicatorStream`.

    ``window_revs`` carrier revolutions per window, a new window every ``hop_revs``
    (default: ``window_revs``, no overlap); speed/order tracking in segments of ``segment_s``
    seconds with ``margin_s`` seconds of context on each side.
    """

    window_revs: int
    hop_revs: int | None = None
    segment_s: float = 4.0
    margin_s: float = 1.0

    def __post_init__(self) -> None:
        hop = self.hop or 0
        if self.window_revs < 1 or hop < 1 or self.margin_s < 0 or self.segment_s <= 0:
            raise SignalError(f"stream settings: invalid {self}")

    @property
    def hop(self) -> int:
        """Revolutions between window starts."""
        return self.window_revs if self.hop_revs is None else self.hop_revs


class IndicatorStream:
    """Incremental indicator table over a stream of blocks (module docstring).

    Parameters
    ----------
    cfg : GearboxConfig
        Gearbox configuration (a ``[gearbox]`` section is required).
    settings : StreamSettings
        Windows and segmentation.
    channel : str, optional
        Accelerometer channel (default: the first configured sensor in the first block).
    state : StreamState, optional
        State to resume from (e.g. :meth:`StreamState.from_dict` of a saved one).
    """

    def __init__(
        self,
        cfg: GearboxConfig,
        settings: StreamSettings,
        *,
        channel: str | None = None,
        state: StreamState | None = None,
    ) -> None:
        if cfg.gearbox is None:
            raise SignalError(
                "IndicatorStream needs a [gearbox] section (generic mode: GenericStream)"
            )
        self.cfg = cfg
        self.settings = settings
        self.channel = channel
        self.state = state if state is not None else StreamState()
        self._ctx: PlanetaryContext | None = None
        #: The carrier, planet and sun averages of the rows the last ``push``/``flush``
        #: returned, one per row in the same order (not part of the state: a consumer's).
        self.window_averages: list[JudgedAverages] = []

    # ------------------------------------------------------------------ public

    @with_single_thread_blas
    def push(self, block: Recording) -> list[dict[str, float | str]]:
        """Add one block; return the rows of the windows it completed (oldest first)."""
        self.window_averages = []
        self._append(block)
        rows: list[dict[str, float | str]] = []
        while self._segment_ready():
            self._track_segment(final=False)
            rows += self._emit_windows()
        self._trim()
        return rows

    @with_single_thread_blas
    def flush(self) -> list[dict[str, float | str]]:
        """End of stream: track what is left and return the last complete windows."""
        self.window_averages = []
        rows: list[dict[str, float | str]] = []
        while self._has_unprocessed():
            self._track_segment(final=not self._segment_ready())
            rows += self._emit_windows()
        return rows

    def run(self, blocks: Iterable[Recording]) -> pd.DataFrame:
        """Push every block, flush, and return the rows as a DataFrame (the batch mode)."""
        import pandas as pd

        rows: list[dict[str, float | str]] = []
        for block in blocks:
            rows += self.push(block)
        rows += self.flush()
        return pd.DataFrame(rows)

    # ------------------------------------------------------------------ buffers

    def _append(self, block: Recording) -> None:
        st = self.state
        if self.channel is None:
            self.channel = primary_channel(block, self.cfg)
        for ch in block.channels.values():
            buf = st.buffers.get(ch.name)
            if buf is None:
                empty = np.zeros(0)
                buf = ChannelBuffer(ch.name, ch.fs_hz, ch.quantity, ch.unit, ch.t0_s, 0, empty)
                st.buffers[ch.name] = buf
            buf.append(ch)
        if st.stream_t0_s is None:
            st.stream_t0_s = min(b.origin_s for b in st.buffers.values())

    def _buffer_end_s(self) -> float:
        return min(b.end_s for b in self.state.buffers.values())

    def _core(self, j: int) -> tuple[float, float]:
        t0 = 0.0 if self.state.stream_t0_s is None else self.state.stream_t0_s
        return t0 + j * self.settings.segment_s, t0 + (j + 1) * self.settings.segment_s

    def _segment_ready(self) -> bool:
        if self.state.stream_t0_s is None:
            return False
        return self._buffer_end_s() >= self._core(self.state.segment)[1] + self.settings.margin_s

    def _has_unprocessed(self) -> bool:
        if self.state.stream_t0_s is None:
            return False
        return self._core(self.state.segment)[0] < self._buffer_end_s()

    def _trim(self) -> None:
        st = self.state
        keep_from = self._core(st.segment)[0] - self.settings.margin_s
        if st.angle_times.size:
            keep_from = min(keep_from, float(st.angle_times[0]))
        for buf in st.buffers.values():
            buf.trim_before(keep_from)
        st.qualities = [q for q in st.qualities if q[1] >= keep_from]

    # ------------------------------------------------------------------ tracking

    def _context(self, speed_source: str = "tacho") -> PlanetaryContext:
        if self._ctx is None:
            if self.channel is None:
                raise SignalError("IndicatorStream: no accelerometer channel known yet")
            self._ctx = PlanetaryContext.from_config(self.cfg, self.channel, speed_source)
        return self._ctx

    def _segment_recording(self, final: bool) -> tuple[Recording, float, float]:
        lo, hi = self._core(self.state.segment)
        end = self._buffer_end_s() if final else hi + self.settings.margin_s
        t0 = self.state.stream_t0_s
        start = lo - self.settings.margin_s if t0 is None else max(t0, lo - self.settings.margin_s)
        chans = [b.channel(start, end) for b in self.state.buffers.values()]
        return Recording(chans, source="stream"), lo, (end if final else hi)

    def _track_segment(self, final: bool) -> None:
        from epicycle.pipeline.resample import order_track
        from epicycle.pipeline.speed.tacho import speed_profile

        rec, core_lo, core_hi = self._segment_recording(final)
        self.state.segment += 1
        try:
            profile = self._absolute(speed_profile(rec, self.cfg))
            ctx = self._context(profile.source)
            ang = order_track(
                rec,
                profile,
                channel=ctx.channel,
                shaft="carrier",
                samples_per_rev=ctx.samples_per_rev,
                max_order=ctx.max_order,
                train=ctx.train,
                anti_alias=PLANETARY_ANTI_ALIAS,
            )
            if REMOVE_DISCRETE_LINES:
                ang = remove_discrete_lines(rec[ctx.channel], ang)[0]
        except SignalError as err:
            log.warning("stream segment %.1f–%.1f s skipped: %s", core_lo, core_hi, err)
            self._restart()
            return
        band, band_hz = track_band(rec, profile, ctx, self.state.band_hz)
        self.state.band_hz = band_hz
        self.state.anchor = (core_hi, float(profile.angle_at(core_hi)))
        self.state.qualities.append((core_lo, core_hi, float(profile.quality)))
        self._keep_angle(ang, core_hi, final)
        self._keep_band(band, core_hi, final)

    def _absolute(self, profile: SpeedProfile) -> SpeedProfile:
        """The segment profile shifted onto the stream's absolute angle."""
        anchor = self.state.anchor
        if anchor is None:
            return profile
        offset = anchor[1] - float(profile.angle_at(anchor[0]))
        tacho = self.cfg.tacho
        if profile.source == "tacho" and tacho is not None and tacho.shaft == profile.shaft:
            step = 1.0 / tacho.pulses_per_rev
            offset = round(offset / step) * step
        return SpeedProfile(
            profile.shaft,
            profile.times_s,
            profile.angle_rev + offset,
            profile.source,
            profile.quality,
            profile.pulse_flags,
        )

    def _restart(self) -> None:
        """After an untrackable segment (gap, no pulses): windows restart on fresh data."""
        st = self.state
        st.anchor = None
        st.angle_samples = np.zeros(0)
        st.angle_times = np.zeros(0)
        st.band_samples = np.zeros(0)
        st.band_times = np.zeros(0)
        st.next_window_rev = None

    def _keep_band(self, band: AngleSignal | None, core_hi: float, final: bool) -> None:
        """Append the segment's envelope samples; a segment without one, or a jump in its
        sample index, restarts the envelope buffer (windows it does not cover get none).
        """
        st = self.state
        if band is None:
            st.band_samples, st.band_times = np.zeros(0), np.zeros(0)
            return
        idx = round(band.start_rev) * band.samples_per_rev + np.arange(band.samples.size)
        expected = st.band_start_index + st.band_samples.size
        keep = idx >= expected if st.band_samples.size else np.ones(idx.size, dtype=bool)
        if not final:
            keep &= band.times_s < core_hi
        if not keep.any():
            return
        first = int(idx[keep][0])
        if st.band_samples.size == 0 or first != expected:
            st.band_start_index = first
            st.band_samples, st.band_times = band.samples[keep], band.times_s[keep]
            return
        st.band_samples = np.concatenate((st.band_samples, band.samples[keep]))
        st.band_times = np.concatenate((st.band_times, band.times_s[keep]))

    def _band_window(self, first_rev: int) -> AngleSignal | None:
        """The envelope of the window starting at ``first_rev`` when buffered, else None."""
        st = self.state
        ctx = self._context()
        spr = ctx.envelope_grid[0]
        a = first_rev * spr - st.band_start_index
        b = a + self.settings.window_revs * spr
        if a < 0 or b > st.band_samples.size:
            return None
        return AngleSignal(
            st.band_samples[a:b], "carrier", spr, st.band_times[a:b], float(first_rev), ctx.channel
        )

    def _drop_band(self, first_rev: int) -> None:
        st = self.state
        ctx = self._context()
        spr = ctx.envelope_grid[0]
        drop = min(st.band_samples.size, max(0, first_rev * spr - st.band_start_index))
        st.band_samples, st.band_times = st.band_samples[drop:], st.band_times[drop:]
        st.band_start_index += drop

    def _keep_angle(self, ang: AngleSignal, core_hi: float, final: bool) -> None:
        st = self.state
        spr = ang.samples_per_rev
        idx = round(ang.start_rev) * spr + np.arange(ang.samples.size)
        expected = st.angle_start_index + st.angle_samples.size
        fresh = st.next_window_rev is None
        keep = (idx >= expected) | fresh
        if not final:
            keep &= ang.times_s < core_hi
        if not keep.any():
            return
        first = int(idx[keep][0])
        if fresh:
            st.angle_start_index = first
            st.next_window_rev = math.ceil(first / spr)
        elif first != expected:
            log.warning(
                "stream: carrier-angle samples %d…%d missing; windows restart", expected, first
            )
            self._restart()
            self._keep_angle(ang, core_hi, final)
            return
        st.angle_samples = np.concatenate((st.angle_samples, ang.samples[keep]))
        st.angle_times = np.concatenate((st.angle_times, ang.times_s[keep]))

    # ------------------------------------------------------------------ windows

    def _emit_windows(self) -> list[dict[str, float | str]]:
        rows = []
        st = self.state
        ctx = self._context()
        spr = ctx.samples_per_rev
        w, hop = self.settings.window_revs, self.settings.hop
        while st.next_window_rev is not None:
            a = st.next_window_rev * spr - st.angle_start_index
            b = a + w * spr
            if a < 0 or b > st.angle_samples.size:
                break
            win = AngleSignal(
                st.angle_samples[a:b],
                "carrier",
                spr,
                st.angle_times[a:b],
                float(st.next_window_rev),
                ctx.channel,
                st.buffers[ctx.channel].unit,
            )
            rows.append(self._row(win, self._band_window(st.next_window_rev)))
            st.next_window_rev += hop
            drop = max(0, st.next_window_rev * spr - st.angle_start_index)
            st.angle_samples = st.angle_samples[drop:]
            st.angle_times = st.angle_times[drop:]
            self._drop_band(st.next_window_rev)
            st.angle_start_index += drop
        return rows

    def _row(self, win: AngleSignal, band: AngleSignal | None) -> dict[str, float | str]:
        st = self.state
        ctx = self._context()
        t0, t1 = window_span_s(win)
        torque = next((b for b in st.buffers.values() if b.quantity == "torque"), None)
        quality = min((q for lo, hi, q in st.qualities if hi > t0 and lo < t1), default=0.0)
        return window_row(
            win,
            ctx,
            st.indicator,
            raw=st.buffers[ctx.channel].channel(t0, t1).samples,
            torque=None if torque is None else torque.channel(t0, t1),
            speed_quality=quality,
            report_shaft=default_report_shaft(self.cfg),
            sink=self.window_averages,
            band=band,
        )


class GenericStream:
    """Streaming form of generic mode: the rows of :func:`.generic.generic_indicators`.

    Same rows as the batch table over the concatenated blocks, whatever the block sizes:
    windows of ``settings.window_samples`` samples, gap-free in every channel, restarting
    after each lost sample (NaN, a hole in the sample clock, or a declared gap). State is one
    :class:`ChannelBuffer` per channel (JSON-serialisable through :meth:`ChannelBuffer.to_dict`).

    Parameters
    ----------
    cfg : GearboxConfig
        The configuration; its ``[[sensors]]`` are the channels (unless ``channels`` is given).
    settings : GenericSettings, optional
        Window and spectrum sizes, samples (default: the generic baseline's).
    reference : mapping, optional
        Channel → commissioned reference log-PSD, dB (adds ``spec_dist__<channel>``).
    channels : sequence of str, optional
        Channels to describe (default: every configured sensor of the first block).
    """

    def __init__(
        self,
        cfg: GearboxConfig,
        settings: GenericSettings | None = None,
        *,
        reference: Mapping[str, Sequence[float]] | None = None,
        channels: Sequence[str] | None = None,
    ) -> None:
        self.cfg = cfg
        self.settings = settings or GenericSettings()
        self.reference = reference
        self.channels = list(channels) if channels is not None else None
        self.buffers: dict[str, ChannelBuffer] = {}

    def _append(self, block: Recording) -> None:
        if self.channels is None:
            self.channels = generic.accelerometers(block, self.cfg)
        for name in self.channels:
            ch = block[name]
            buf = self.buffers.get(name)
            if buf is None:
                buf = ChannelBuffer(name, ch.fs_hz, ch.quantity, ch.unit, ch.t0_s, 0, np.zeros(0))
                self.buffers[name] = buf
            buf.append(ch)
            first = buf.samples.size - ch.n_samples
            for a, b in ch.gaps:  # a declared gap is lost data, as in the batch validity mask
                buf.samples[first + a : first + b] = np.nan
        clocks = {(b.fs_hz, b.origin_s, b.start_index) for b in self.buffers.values()}
        if len(clocks) > 1:
            raise SignalError(
                f"GenericStream: the channels {self.channels} are not on one clock (same rate "
                "and start)"
            )

    def _drop(self, n: int) -> None:
        for buf in self.buffers.values():
            buf.samples, buf.start_index = buf.samples[n:], buf.start_index + n

    def push(self, block: Recording) -> list[dict[str, float | str]]:
        """Add one block; return the rows of the windows it completed."""
        self._append(block)
        bufs = list(self.buffers.values())
        if not bufs:
            return []
        n = self.settings.window_samples
        rows: list[dict[str, float | str]] = []
        while (size := min(b.samples.size for b in bufs)) > 0:
            head = min(n, size)
            bad = np.flatnonzero(~np.all([np.isfinite(b.samples[:head]) for b in bufs], axis=0))
            if bad.size:  # no window can start before the last lost sample
                self._drop(int(bad[-1]) + 1)
                continue
            if size < n:
                break
            rows.append(self._row(bufs))
            self._drop(n)
        return rows

    def _row(self, bufs: list[ChannelBuffer]) -> dict[str, float | str]:
        n = self.settings.window_samples
        first = bufs[0]
        t0 = first.origin_s + first.start_index / first.fs_hz
        row: dict[str, float | str] = {"t_start_s": t0, "t_end_s": t0 + n / first.fs_hz}
        dist: dict[str, float | str] = {}
        for buf in bufs:
            values, lp = generic.window_descriptors(buf.samples[:n], self.settings)
            row.update({f"{k}__{buf.name}": v for k, v in values.items()})
            if self.reference and buf.name in self.reference:
                ref = np.asarray(self.reference[buf.name])
                dist[f"spec_dist__{buf.name}"] = float(
                    generic.log_spectral_distance(lp[None, :], ref)[0]
                )
        row.update(dist)
        return row

    def run(self, blocks: Iterable[Recording]) -> pd.DataFrame:
        """Push every block and return the rows as a DataFrame."""
        import pandas as pd

        rows: list[dict[str, float | str]] = []
        for block in blocks:
            rows += self.push(block)
        return pd.DataFrame(rows)


def split_blocks(rec: Recording, block_samples: int) -> list[Recording]:
    """Cut a recording into consecutive blocks of ``block_samples`` samples of its first channel.

    Other channels are cut at the same times (test and replay helper; rates may differ).
    """
    first = next(iter(rec.channels.values()))
    if block_samples < 1:
        raise SignalError(f"split_blocks: block_samples must be >= 1, got {block_samples}")
    out = []
    for a in range(0, first.n_samples, block_samples):
        t_lo = first.t0_s + a / first.fs_hz
        t_hi = first.t0_s + min(a + block_samples, first.n_samples) / first.fs_hz
        if a + block_samples >= first.n_samples:
            t_hi = rec.duration_s + 1.0  # the last block takes every channel's tail
        out.append(rec.slice_time(t_lo, t_hi))
    return out
