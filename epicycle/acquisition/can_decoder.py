"""The incremental decoder of the CAN FD vibration DAQ: frames in, Recording blocks out.

:class:`FrameDecoder` is the one decoder of the DAQ (layout in ``configs/daq_canfd.dbc``, see
:mod:`epicycle.acquisition.dbc`). Frames go in one at a time (from a log file read by
:mod:`epicycle.acquisition.can_log`, a replayed log or a live bus) and consecutive
:class:`~epicycle.core.Recording` blocks come out, so batch and live data go through exactly
the same code.

Lost data is never joined silently: frames are placed by their 24-bit sample index, every
sample no frame delivered is NaN and declared in ``Channel.gaps``, and the lost spans are
listed in ``StreamHealth.gaps_s`` and logged. Sequence counters cross-check the index.
Frames the DBC does not know are counted and skipped; malformed DAQ frames are counted as
decode errors and skipped, never fatal.
"""

from __future__ import annotations

import bisect
import datetime as dt
import logging
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from epicycle.acquisition import dbc
from epicycle.acquisition.base import StreamHealth
from epicycle.acquisition.units import gaps_from_nan
from epicycle.core import Channel, Recording, SensorInfo, sensitivity_v_per_m_s2
from epicycle.errors import AcquisitionError

if TYPE_CHECKING:
    import can

    from epicycle.config import GearboxConfig

log = logging.getLogger(__name__)

#: Tacho pulse levels of the rebuilt pulse train, volts.
TACHO_HIGH_V = 5.0
#: How far (samples) the stream may run ahead of a missing frame before it is declared lost.
DEFAULT_MAX_LAG_SAMPLES = 8192
_HALF = 1 << 23
_FIXED = dbc.EDGE_COUNTS_PER_SAMPLE

FloatArray = NDArray[np.float64]
I64Array = NDArray[np.int64]


class _SampleBuffer:
    """Samples of one channel from absolute sample index ``start`` on, with a have-mask."""

    def __init__(self, start: int) -> None:
        self.start = start
        self.high = start
        self.data = np.full(0, np.nan)
        self.have = np.zeros(0, dtype=bool)

    def _ensure(self, stop: int) -> None:
        need = stop - self.start
        if need <= self.data.size:
            return
        size = max(need, 2 * self.data.size, 1024)
        data, have = np.full(size, np.nan), np.zeros(size, dtype=bool)
        data[: self.data.size], have[: self.have.size] = self.data, self.have
        self.data, self.have = data, have

    def write(self, first: I64Array, values: FloatArray) -> tuple[int, int]:
        """Store frames starting at ``first`` (abs. indices); returns (late, duplicate) counts."""
        width = values.shape[1]
        late = first < self.start
        first, values = first[~late], values[~late]
        if first.size == 0:
            return int(late.sum()), 0
        self._ensure(int(first.max()) + width)
        cells = (first - self.start)[:, None] + np.arange(width)
        dup = int(self.have[cells].all(axis=1).sum())
        self.data[cells] = values
        self.have[cells] = True
        self.high = max(self.high, int(first.max()) + width)
        return int(late.sum()), dup

    def mark(self, first: int, stop: int) -> bool:
        """Mark ``[first, stop)`` as covered; False (nothing marked) if it starts too late."""
        if first < self.start:
            return False
        self._ensure(stop)
        self.have[first - self.start : stop - self.start] = True
        self.high = max(self.high, stop)
        return True

    def take(self, n: int) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Remove and return the first ``n`` samples (NaN / False where nothing arrived)."""
        self._ensure(self.start + n)
        data, have = self.data[:n].copy(), self.have[:n].copy()
        self.data, self.have = self.data[n:], self.have[n:]
        self.start += n
        self.high = max(self.high, self.start)
        return data, have


@dataclass
class _SampleClock:
    """Where the stream is on the DAQ's sample index: origin, unwrap reference, emitted samples."""

    #: Absolute index of the first sample (``None`` until the first DAQ frame).
    origin: int | None = None
    #: Highest absolute index seen: the reference that unwraps the next 24-bit index.
    ref: int = 0
    #: Samples emitted so far, counted from ``origin``.
    emitted: int = 0
    #: (timestamp, absolute index) of the first acceleration frame, for the start time.
    first_accel: tuple[float, int] | None = None
    #: Latest frame timestamp seen (out-of-order frames are counted against it), s.
    last_ts: float | None = None

    def unwrap(self, index24: I64Array) -> I64Array:
        """Absolute sample indices of 24-bit ones, nearest to the reference."""
        if self.origin is None:
            self.origin = self.ref = int(index24[0])
        delta = (index24 - self.ref + _HALF) % dbc.INDEX_MODULUS - _HALF
        return self.ref + delta

    def next_buffer(self) -> _SampleBuffer:
        """An empty buffer that starts at the next sample to emit."""
        assert self.origin is not None
        return _SampleBuffer(self.origin + self.emitted)

    def start_time(self, fs: float | None) -> dt.datetime | None:
        """Absolute time of sample index0: first frame time minus its position and fill time."""
        if self.first_accel is None or fs is None or self.origin is None:
            return None
        ts, first = self.first_accel
        if ts < 1e8:  # relative timestamps (ASC, candump without date): no absolute time
            return None
        t0 = ts - (first - self.origin + dbc.SAMPLES_PER_FRAME) / fs
        return dt.datetime.fromtimestamp(t0, tz=dt.UTC)


@dataclass
class _AccelState:
    """Per acceleration frame id: sample buffer, last (sequence, index) and missing samples."""

    buffers: dict[int, _SampleBuffer] = field(default_factory=dict)
    seq: dict[int, tuple[int, int]] = field(default_factory=dict)
    missing: Counter[int] = field(default_factory=Counter)


@dataclass
class _TachoState:
    """The tacho frames: covered samples, sequence counter, lost frames, pending edges."""

    #: Which samples some tacho frame covered (values unused).
    buffer: _SampleBuffer | None = None
    seq: int | None = None
    lost: int = 0
    #: Edge positions in 1/``_FIXED`` samples (absolute index), sorted, and their direction.
    edges: list[int] = field(default_factory=list)
    rising: list[bool] = field(default_factory=list)
    #: Pulse level at the end of the last emitted block, V.
    level: float = 0.0

    def count_sequence(self, seq: int) -> None:
        """Count frames lost between this frame's sequence counter and the previous one."""
        if self.seq is not None:
            jump = (seq - self.seq) % 256
            self.lost += jump - 1 if 1 < jump < 128 else 0
        self.seq = seq

    def add_edges(self, base: int, edges_fixed: Sequence[int], rising: Sequence[bool]) -> None:
        """Insert a frame's edges (offsets from its base sample) in time order."""
        for edge, up in zip(edges_fixed, rising, strict=True):
            at = bisect.bisect_right(self.edges, base * _FIXED + edge)
            self.edges.insert(at, base * _FIXED + edge)
            self.rising.insert(at, up)

    def block(
        self, origin: int, a: int, b: int, fs: float
    ) -> tuple[FloatArray, NDArray[np.bool_], list[float], list[float]]:
        """Rebuild the pulse train of samples [a, b) from the edges (edge → first sample after)."""
        assert self.buffer is not None
        _, have = self.buffer.take(b - a)
        start = origin + a
        k = bisect.bisect_left(self.edges, (origin + b) * _FIXED)
        edges = np.array(self.edges[:k], dtype=np.int64)
        rising = np.array(self.rising[:k], dtype=bool)
        del self.edges[:k], self.rising[:k]
        first_sample = -((-edges) // _FIXED) - start
        last = np.searchsorted(first_sample, np.arange(b - a), side="right") - 1
        if rising.size:
            level = np.where(last >= 0, rising[np.maximum(last, 0)] * TACHO_HIGH_V, self.level)
            self.level = TACHO_HIGH_V if rising[-1] else 0.0
        else:
            level = np.full(b - a, self.level)
        times = ((edges / _FIXED) - origin) / fs
        return level.astype(float), have, times[rising].tolist(), times[~rising].tolist()


@dataclass(frozen=True)
class ChannelMap:
    """Names and sensor info given to the DAQ channels (DBC names by default)."""

    names: Mapping[str, str]
    sensors: Mapping[str, SensorInfo]


# --------------------------------------------------------------------------- channel names


def channel_map(layout: dbc.DaqLayout, config: GearboxConfig | None) -> ChannelMap:
    """Map DAQ channels to a gearbox config: accelerometer k → ``config.sensors[k]``.

    The tacho frame becomes ``config.tacho.channel``. Without a config the DBC names stay.
    """
    if config is None:
        return ChannelMap({}, {})
    specs = sorted(layout.accel.values(), key=lambda s: s.daq_index)
    names: dict[str, str] = {}
    sensors: dict[str, SensorInfo] = {}
    for spec, sensor in zip(specs, config.sensors, strict=False):
        names[spec.channel] = sensor.channel
        mv_per_g = sensor.sensitivity_mv_per_g
        sensors[sensor.channel] = SensorInfo(
            location=sensor.location,
            direction=sensor.direction,
            angle_deg=sensor.angle_deg,
            sensitivity_v_per_unit=None if mv_per_g is None else sensitivity_v_per_m_s2(mv_per_g),
        )
    if config.tacho is not None:
        names[layout.tacho_channel] = config.tacho.channel
    return ChannelMap(names, sensors)


def rename_for_config(rec: Recording, config: GearboxConfig) -> Recording:
    """Give decoded DAQ channels the config's names (file reads; streams use :func:`channel_map`).

    Accelerometer channel k becomes ``config.sensors[k].channel`` and the tacho channel
    ``config.tacho.channel``, unless the recording already has those names.
    """
    names: dict[str, str] = {}
    accel = [c.name for c in rec.by_quantity("acceleration")]
    wanted = [s.channel for s in config.sensors]
    if not any(w in rec for w in wanted):
        names.update(zip(accel, wanted, strict=False))
    tachos = rec.by_quantity("tacho")
    if config.tacho is not None and tachos and config.tacho.channel not in rec:
        names[tachos[0].name] = config.tacho.channel
    if not names:
        return rec
    channels = [replace(c, name=names.get(c.name, c.name)) for c in rec.channels.values()]
    return Recording(channels, rec.start_time, rec.source, rec.metadata, rec.history)


# --------------------------------------------------------------------------- decoder


class FrameDecoder:
    """Incremental decoder: CAN frames in, consecutive Recording blocks out.

    Parameters
    ----------
    layout : DaqLayout
        The DAQ layout (from the DBC).
    block_samples : int
        Samples per emitted block (the last block at :meth:`flush` may be shorter).
    fs_hz : float, optional
        Sample rate to use until (or if never) a config frame announces it, Hz.
    mapping : ChannelMap, optional
        Channel names and sensor info (see :func:`channel_map`).
    source : str
        Path or URI recorded in each block.
    health : StreamHealth, optional
        Counters to update (a new one by default).
    max_lag_samples : int
        A block is emitted once every channel has reached its end, or once any channel is
        this many samples past it (missing data becomes a gap).
    batch_frames : int
        Frames decoded together by the numpy kernel.

    Notes
    -----
    Emitted blocks depend only on the frames, not on how they are batched or on the block
    size, so ``concatenate`` of the blocks equals the file read for any block size.
    """

    def __init__(
        self,
        layout: dbc.DaqLayout,
        *,
        block_samples: int = 4096,
        fs_hz: float | None = None,
        mapping: ChannelMap | None = None,
        source: str = "",
        health: StreamHealth | None = None,
        max_lag_samples: int = DEFAULT_MAX_LAG_SAMPLES,
        batch_frames: int = 512,
    ) -> None:
        if block_samples < 1:
            raise ValueError(f"block_samples must be >= 1, got {block_samples}")
        self.layout = layout
        self.block_samples = int(block_samples)
        self.health = health if health is not None else StreamHealth()
        self.mapping = mapping or ChannelMap({}, {})
        self.source = source
        self.max_lag = int(max_lag_samples)
        self.batch = max(1, int(batch_frames))
        self.unknown_ids: Counter[int] = Counter()
        self.ignored_frames = 0
        self.sequence_errors = 0
        self.edges_s: list[float] = []
        self.falling_edges_s: list[float] = []
        self.daq_config: dbc.DaqConfig | None = None
        self._fs = fs_hz
        self._fs_option = fs_hz
        self._pending: list[can.Message] = []
        self._clock = _SampleClock()
        self._accel = _AccelState()
        self._tacho = _TachoState()
        self._expected: tuple[int, ...] | None = None
        self._expect_tacho = False
        self._scale = {f: (s.si_per_count, s.si_offset) for f, s in layout.accel.items()}
        self._daq_ids = layout.daq_ids

    # ---------------------------------------------------------------- public API

    @property
    def fs_hz(self) -> float | None:
        """Sample rate in use (config frame, else the ``fs_hz`` given), Hz."""
        return self._fs

    @property
    def daq_frames(self) -> int:
        """Frames seen so far that belong to the DAQ layout."""
        return self.health.frames - sum(self.unknown_ids.values()) - self.ignored_frames

    def feed(self, msg: can.Message) -> list[Recording]:
        """Take one frame; return the blocks it completes (often none).

        Frames are only queued here; every check runs per batch in :meth:`poll`, which keeps
        the per-frame cost to a list append (BLF replay at > 20× real time).
        """
        pending = self._pending
        pending.append(msg)
        if len(pending) >= self.batch:
            return self.poll()
        return []

    def poll(self) -> list[Recording]:
        """Decode buffered frames now; return the blocks that are complete."""
        self._process()
        return self._ready(final=False)

    def flush(self) -> list[Recording]:
        """End of stream: decode everything and emit the remaining samples.

        Raises
        ------
        AcquisitionError
            If no DAQ frame was seen (the message lists the frame ids seen), or no sample
            rate is known.
        """
        self._process()
        if self._clock.origin is None:
            bad = (
                f", {self.health.decode_errors} malformed DAQ-id frames"
                if (self.health.decode_errors)
                else ""
            )
            raise AcquisitionError(
                f"{self.source or 'CAN stream'}: no DAQ frames found; frame ids seen: "
                f"{self.ids_seen_text()} ({self.ignored_frames} error/remote frames{bad}; "
                f"layout {self.layout.path})"
            )
        return self._ready(final=True)

    def ids_seen_text(self, limit: int = 12) -> str:
        """The most frequent unknown frame ids with counts, for error messages."""
        if not self.unknown_ids:
            return "none"
        top = self.unknown_ids.most_common(limit)
        more = len(self.unknown_ids) - len(top)
        text = ", ".join(f"0x{fid:X} ({n}×)" for fid, n in top)
        return text + (f" and {more} more" if more > 0 else "")

    def summary(self) -> dict[str, object]:
        """Decoder counters beyond StreamHealth, JSON-ready."""
        return {
            "unknown_frames": sum(self.unknown_ids.values()),
            "unknown_ids": sorted(self.unknown_ids),
            "ignored_frames": self.ignored_frames,
            "sequence_errors": self.sequence_errors,
            **self.health.as_dict(),
        }

    # ---------------------------------------------------------------- decoding

    def _process(self) -> None:
        msgs, self._pending = self._pending, []
        if not msgs:
            return
        msgs = self._screen(msgs)
        layout = self.layout
        for msg in msgs:
            if msg.arbitration_id == layout.config_id:
                self._on_config(msg)
        accel = [m for m in msgs if m.arbitration_id in layout.accel]
        if accel:
            self._on_accel(accel)
        for msg in msgs:
            if msg.arbitration_id == layout.tacho_id:
                self._on_tacho(msg)

    def _screen(self, msgs: list[can.Message]) -> list[can.Message]:
        """Count every frame; keep the DAQ ones (error, remote and unknown frames skipped)."""
        health = self.health
        health.frames += len(msgs)
        health.bytes += sum(len(m.data) for m in msgs)
        stamps = np.fromiter((m.timestamp for m in msgs), dtype=float, count=len(msgs))
        clock = self._clock
        last = clock.last_ts if clock.last_ts is not None else stamps[0]
        running = np.maximum.accumulate(np.concatenate(([last], stamps)))
        health.out_of_order_frames += int(np.count_nonzero(stamps < running[:-1]))
        clock.last_ts = float(running[-1])
        daq = self._daq_ids
        keep = []
        for m in msgs:
            if m.is_error_frame or m.is_remote_frame:
                self.ignored_frames += 1
            elif m.is_extended_id or m.arbitration_id not in daq:
                self.unknown_ids[m.arbitration_id] += 1
            else:
                keep.append(m)
        return keep

    def _on_config(self, msg: can.Message) -> None:
        try:
            cfg = dbc.decode_config(self.layout, bytes(msg.data))
        except Exception as err:  # cantools DecodeError and ValueError: a bad frame
            self._bad_frame(msg, err)
            return
        if self.daq_config is not None and cfg.fs_hz != self.daq_config.fs_hz:
            log.warning(
                "%s: config frame changes the rate to %s Hz (ignored)", self.source, cfg.fs_hz
            )
            self.health.decode_errors += 1
            return
        if self.daq_config is None:
            if self._fs_option is not None and self._fs_option != cfg.fs_hz:
                log.warning(
                    "%s: fs_hz=%s given but the DAQ announces %s Hz; using the DAQ's",
                    self.source,
                    self._fs_option,
                    cfg.fs_hz,
                )
            self.daq_config, self._fs = cfg, cfg.fs_hz
            if self._expected is None:
                ids = sorted(self.layout.accel, key=lambda f: self.layout.accel[f].daq_index)
                self._freeze(tuple(ids[: cfg.n_channels]), cfg.tacho)

    def _bad_frame(self, msg: can.Message, err: Exception) -> None:
        self.health.decode_errors += 1
        log.debug(
            "%s: bad frame 0x%X at %.6f s skipped: %s",
            self.source,
            msg.arbitration_id,
            msg.timestamp,
            err,
        )

    def _decode_accel(
        self, msgs: Sequence[can.Message]
    ) -> tuple[I64Array, I64Array, I64Array, FloatArray]:
        good = [m for m in msgs if len(m.data) == dbc.FD_PAYLOAD_BYTES]
        for m in msgs:
            if len(m.data) != dbc.FD_PAYLOAD_BYTES:
                self._bad_frame(m, ValueError(f"{len(m.data)} bytes, expected 64"))
        if not good:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, empty, np.zeros((0, dbc.SAMPLES_PER_FRAME))
        ids = np.fromiter((m.arbitration_id for m in good), dtype=np.int64, count=len(good))
        raw = np.frombuffer(b"".join([m.data for m in good]), dtype=np.uint8)
        seq, index, counts = dbc.decode_accel_payloads(raw.reshape(len(good), -1))
        scale = np.array([self._scale[int(f)][0] for f in ids])
        offset = np.array([self._scale[int(f)][1] for f in ids])
        values = counts * scale[:, None] + offset[:, None]
        for row, m in enumerate(good):
            if not self.layout.accel[m.arbitration_id].fast:
                s, i, v = dbc.decode_accel_cantools(self.layout, m.arbitration_id, bytes(m.data))
                seq[row], index[row], values[row] = s, i, v
        return ids, seq, index, values

    def _on_accel(self, msgs: Sequence[can.Message]) -> None:
        ids, seq, index, values = self._decode_accel(msgs)
        if ids.size == 0:
            return
        clock = self._clock
        first = clock.unwrap(index)
        if clock.first_accel is None:
            clock.first_accel = (float(msgs[0].timestamp), int(first[0]))
        for fid in np.unique(ids).tolist():
            sel = ids == fid
            if self._expected is not None and fid not in self._expected:
                self.health.decode_errors += int(sel.sum())
                continue
            self._check_sequence(fid, seq[sel], first[sel])
            buf = self._buffer(fid)
            late, dup = buf.write(first[sel], values[sel])
            self.health.late_frames += late
            self.health.out_of_order_frames += dup
            if late and self.health.late_frames == late:  # first time: say what it may mean
                log.warning(
                    "%s: frame 0x%X arrived after its block was emitted (late frame, or the "
                    "DAQ restarted its sample index); dropped and counted",
                    self.source,
                    fid,
                )
        clock.ref = max(clock.ref, int(first.max()))

    def _buffer(self, fid: int) -> _SampleBuffer:
        buffers = self._accel.buffers
        if fid not in buffers:
            buffers[fid] = self._clock.next_buffer()
        return buffers[fid]

    def _check_sequence(self, fid: int, seq: I64Array, first: I64Array) -> None:
        """Cross-check sequence counters against sample indices (both reveal lost frames)."""
        prev = self._accel.seq.get(fid)
        if prev is not None:
            seq = np.concatenate(([prev[0]], seq))
            first = np.concatenate(([prev[1]], first))
        dseq = np.diff(seq) % 256
        dframes = np.diff(first) // dbc.SAMPLES_PER_FRAME
        forward = dframes > 0
        bad = int(np.count_nonzero(dseq[forward] != dframes[forward] % 256))
        if bad:
            self.sequence_errors += bad
            log.warning(
                "%s: frame 0x%X: %d sequence counter(s) disagree with the sample index",
                self.source,
                fid,
                bad,
            )
        self._accel.seq[fid] = (int(seq[-1]), int(first[-1]))

    def _on_tacho(self, msg: can.Message) -> None:
        try:
            frame = dbc.decode_tacho(self.layout, bytes(msg.data))
        except Exception as err:  # cantools DecodeError and ValueError: a bad frame
            self._bad_frame(msg, err)
            return
        if self._expected is not None and not self._expect_tacho:
            self.health.decode_errors += 1
            return
        tacho = self._tacho
        tacho.count_sequence(frame.seq)
        base = int(self._clock.unwrap(np.array([frame.base_index], dtype=np.int64))[0])
        if tacho.buffer is None:
            tacho.buffer = self._clock.next_buffer()
        if not tacho.buffer.mark(base, base + frame.window):
            self.health.late_frames += 1
            return
        tacho.add_edges(base, frame.edges_fixed, frame.rising)

    # ---------------------------------------------------------------- emission

    def _freeze(self, ids: tuple[int, ...], tacho: bool) -> None:
        self._expected = ids
        self._expect_tacho = tacho and self.layout.tacho_id is not None
        buffers = self._accel.buffers
        for fid in list(buffers):
            if fid not in ids:
                del buffers[fid]
                log.warning(
                    "%s: frames 0x%X are not announced by the DAQ config (skipped)",
                    self.source,
                    fid,
                )

    def _can_emit(self, final: bool) -> bool:
        clock = self._clock
        if clock.origin is None:
            return False
        ahead = clock.ref - clock.origin - clock.emitted
        if self._fs is None:
            if final:
                raise AcquisitionError(
                    f"{self.source}: no sample rate: no DAQ config frame ({self.layout.path}) "
                    "and no fs_hz given"
                )
            if ahead > 64 * self.max_lag:
                raise AcquisitionError(
                    f"{self.source}: no DAQ config frame announced the sample rate within "
                    f"{ahead} samples and no fs_hz was given"
                )
            return False
        if self._expected is None:
            if not (final or ahead >= self.max_lag):
                return False
            self._freeze(
                tuple(sorted(self._accel.buffers, key=lambda f: self.layout.accel[f].daq_index)),
                self._tacho.buffer is not None,
            )
        return True

    def _ready(self, final: bool) -> list[Recording]:
        if not self._can_emit(final):
            return []
        assert self._expected is not None
        clock, tacho = self._clock, self._tacho
        assert clock.origin is not None
        buffers = [self._buffer(f) for f in self._expected]
        if self._expect_tacho:
            if tacho.buffer is None:
                tacho.buffer = clock.next_buffer()
            buffers.append(tacho.buffer)
        blocks = []
        while buffers:
            a = clock.emitted
            highs = [b.high - clock.origin for b in buffers]
            if final:
                if max(highs) <= a:
                    break
                stop = min(a + self.block_samples, max(highs))
            else:
                stop = a + self.block_samples
                if not (min(highs) >= stop or max(highs) >= stop + self.max_lag):
                    break
            blocks.append(self._emit(a, stop))
        return blocks

    def _emit(self, a: int, b: int) -> Recording:
        assert self._fs is not None
        assert self._expected is not None
        fs, n = self._fs, b - a
        channels = []
        for fid in self._expected:
            samples, have = self._accel.buffers[fid].take(n)
            self._accel.missing[fid] += int(n - have.sum())
            name = self.layout.accel[fid].channel
            channels.append(self._channel(name, samples, have, a, "acceleration", "m/s^2"))
        rising: list[float] = []
        falling: list[float] = []
        if self._expect_tacho:
            assert self._clock.origin is not None
            level, have, rising, falling = self._tacho.block(self._clock.origin, a, b, fs)
            channels.append(self._channel(self.layout.tacho_channel, level, have, a, "tacho", "V"))
        self._clock.emitted = b
        self.health.blocks += 1
        self.health.lost_frames = self._tacho.lost + sum(
            m // dbc.SAMPLES_PER_FRAME for m in self._accel.missing.values()
        )
        self._note_gaps(channels)
        self.edges_s.extend(rising)
        self.falling_edges_s.extend(falling)
        metadata = {
            "format": "can",
            "dbc": self.layout.path,
            "fs_hz": fs,
            "daq_sample_index0": self._clock.origin,
            "tacho_edges_s": rising,
            "tacho_falling_edges_s": falling,
        }
        return Recording(
            channels,
            start_time=self._clock.start_time(self._fs),
            source=self.source,
            metadata=metadata,
        )

    def _channel(
        self,
        name: str,
        samples: FloatArray,
        have: NDArray[np.bool_],
        a: int,
        quantity: str,
        unit: str,
    ) -> Channel:
        assert self._fs is not None
        samples = np.where(have, samples, np.nan)
        out = self.mapping.names.get(name, name)
        return Channel(
            out,
            samples,
            self._fs,
            quantity=quantity,
            unit=unit,
            t0_s=a / self._fs,
            sensor=self.mapping.sensors.get(out),
            gaps=gaps_from_nan(samples),
        )

    def _note_gaps(self, channels: Sequence[Channel]) -> None:
        spans = sorted(
            (c.t0_s + g0 / c.fs_hz, c.t0_s + g1 / c.fs_hz, c.name)
            for c in channels
            for g0, g1 in c.gaps
        )
        gaps = self.health.gaps_s
        for start, end, name in spans:
            if gaps and start <= gaps[-1][1] + 1e-12:
                gaps[-1] = (gaps[-1][0], max(end, gaps[-1][1]))
            else:
                gaps.append((start, end))
                log.warning(
                    "%s: no data on %s from %.6f s to %.6f s (lost frames)",
                    self.source,
                    name,
                    start,
                    end,
                )
