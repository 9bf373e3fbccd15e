"""CAN logs (.blf, .asc, .asc.gz, .trc, .log) and the incremental DAQ frame decoder.

:class:`FrameDecoder` is the one decoder of the CAN FD vibration DAQ (layout in
``configs/daq_canfd.dbc``, see :mod:`epicycle.acquisition.dbc`). Frames go in one at a time
— from a log file, a replayed log or a live bus — and consecutive :class:`Recording` blocks
come out; a file read decodes every frame and concatenates the blocks, so batch and live
data go through exactly the same code.

Lost data is never joined silently: frames are placed by their 24-bit sample index, every
sample no frame delivered is NaN and declared in ``Channel.gaps``, and the lost spans are
listed in ``StreamHealth.gaps_s`` and logged. Sequence counters cross-check the index.
Frames the DBC does not know are counted and skipped; malformed DAQ frames are counted as
decode errors and skipped, never fatal.

References
----------
Vector Informatik, "BLF logging format" and "ASC logging format" (CANoe documentation);
python-can 4.6 ``can.io`` readers and writers.
"""

from __future__ import annotations

import bisect
import datetime as dt
import gzip
import logging
import os
import struct
import zlib
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from epicycle.acquisition import dbc
from epicycle.acquisition.base import ReadOptions, StreamHealth
from epicycle.acquisition.blf_check import check_blf
from epicycle.acquisition.log_bounds import BoundedLines, capped_frames, gzip_char_bound
from epicycle.acquisition.units import gaps_from_nan
from epicycle.core import Channel, Recording, SensorInfo, concatenate
from epicycle.errors import AcquisitionError, CorruptFileError

if TYPE_CHECKING:
    import can


log = logging.getLogger(__name__)

#: Tacho pulse levels of the rebuilt pulse train, volts.
TACHO_HIGH_V = 5.0
#: Blocks emitted by a file read (memory per block, not a limit on file length).
FILE_BLOCK_SAMPLES = 1 << 16
#: How far (samples) the stream may run ahead of a missing frame before it is declared lost.
DEFAULT_MAX_LAG_SAMPLES = 8192
_HALF = 1 << 23
_FIXED = dbc.EDGE_COUNTS_PER_SAMPLE

FloatArray = NDArray[np.float64]
I64Array = NDArray[np.int64]


# --------------------------------------------------------------------------- sample buffers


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


# --------------------------------------------------------------------------- decoder


@dataclass(frozen=True)
class ChannelMap:
    """Names and sensor info given to the DAQ channels (DBC names by default)."""

    names: Mapping[str, str]
    sensors: Mapping[str, SensorInfo]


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
        Channel names and sensor info (see :func:`epicycle.acquisition.streams.channel_map`).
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
        self._last_ts: float | None = None
        self._origin: int | None = None
        self._ref = 0
        self._emitted = 0
        self._first_accel: tuple[float, int] | None = None
        self._acc: dict[int, _SampleBuffer] = {}
        self._seq: dict[int, tuple[int, int]] = {}
        self._missing: Counter[int] = Counter()
        self._tacho: _SampleBuffer | None = None
        self._tacho_seq: int | None = None
        self._tacho_lost = 0
        self._edges: list[int] = []
        self._rising: list[bool] = []
        self._level = 0.0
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
        if self._origin is None:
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
        last = self._last_ts if self._last_ts is not None else stamps[0]
        running = np.maximum.accumulate(np.concatenate(([last], stamps)))
        health.out_of_order_frames += int(np.count_nonzero(stamps < running[:-1]))
        self._last_ts = float(running[-1])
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

    def _unwrap(self, index24: I64Array) -> I64Array:
        if self._origin is None:
            self._origin = self._ref = int(index24[0])
        delta = (index24 - self._ref + _HALF) % dbc.INDEX_MODULUS - _HALF
        return self._ref + delta

    def _on_accel(self, msgs: Sequence[can.Message]) -> None:
        ids, seq, index, values = self._decode_accel(msgs)
        if ids.size == 0:
            return
        first = self._unwrap(index)
        if self._first_accel is None:
            self._first_accel = (float(msgs[0].timestamp), int(first[0]))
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
        self._ref = max(self._ref, int(first.max()))

    def _buffer(self, fid: int) -> _SampleBuffer:
        if fid not in self._acc:
            assert self._origin is not None
            self._acc[fid] = _SampleBuffer(self._origin + self._emitted)
        return self._acc[fid]

    def _check_sequence(self, fid: int, seq: I64Array, first: I64Array) -> None:
        """Cross-check sequence counters against sample indices (both reveal lost frames)."""
        prev = self._seq.get(fid)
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
        self._seq[fid] = (int(seq[-1]), int(first[-1]))

    def _on_tacho(self, msg: can.Message) -> None:
        try:
            frame = dbc.decode_tacho(self.layout, bytes(msg.data))
        except Exception as err:  # cantools DecodeError and ValueError: a bad frame
            self._bad_frame(msg, err)
            return
        if self._expected is not None and not self._expect_tacho:
            self.health.decode_errors += 1
            return
        if self._tacho_seq is not None:
            jump = (frame.seq - self._tacho_seq) % 256
            self._tacho_lost += jump - 1 if 1 < jump < 128 else 0
        self._tacho_seq = frame.seq
        base = int(self._unwrap(np.array([frame.base_index], dtype=np.int64))[0])
        if self._tacho is None:
            assert self._origin is not None
            self._tacho = _SampleBuffer(self._origin + self._emitted)
        if not self._tacho.mark(base, base + frame.window):
            self.health.late_frames += 1
            return
        for edge, rising in zip(frame.edges_fixed, frame.rising, strict=True):
            at = bisect.bisect_right(self._edges, base * _FIXED + edge)
            self._edges.insert(at, base * _FIXED + edge)
            self._rising.insert(at, rising)

    # ---------------------------------------------------------------- emission

    def _freeze(self, ids: tuple[int, ...], tacho: bool) -> None:
        self._expected = ids
        self._expect_tacho = tacho and self.layout.tacho_id is not None
        for fid in list(self._acc):
            if fid not in ids:
                del self._acc[fid]
                log.warning(
                    "%s: frames 0x%X are not announced by the DAQ config (skipped)",
                    self.source,
                    fid,
                )

    def _can_emit(self, final: bool) -> bool:
        if self._origin is None:
            return False
        ahead = self._ref - self._origin - self._emitted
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
                tuple(sorted(self._acc, key=lambda f: self.layout.accel[f].daq_index)),
                self._tacho is not None,
            )
        return True

    def _ready(self, final: bool) -> list[Recording]:
        if not self._can_emit(final):
            return []
        assert self._expected is not None
        assert self._origin is not None
        buffers = [self._buffer(f) for f in self._expected]
        if self._expect_tacho and self._tacho is None:
            self._tacho = _SampleBuffer(self._origin + self._emitted)
        if self._tacho is not None and self._expect_tacho:
            buffers.append(self._tacho)
        blocks = []
        while buffers:
            a = self._emitted
            highs = [b.high - self._origin for b in buffers]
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
            samples, have = self._acc[fid].take(n)
            self._missing[fid] += int(n - have.sum())
            name = self.layout.accel[fid].channel
            channels.append(self._channel(name, samples, have, a, "acceleration", "m/s^2"))
        rising: list[float] = []
        falling: list[float] = []
        if self._expect_tacho:
            level, have, rising, falling = self._tacho_block(a, b)
            channels.append(self._channel(self.layout.tacho_channel, level, have, a, "tacho", "V"))
        self._emitted = b
        self.health.blocks += 1
        self.health.lost_frames = self._tacho_lost + sum(
            m // dbc.SAMPLES_PER_FRAME for m in self._missing.values()
        )
        self._note_gaps(channels)
        self.edges_s.extend(rising)
        self.falling_edges_s.extend(falling)
        metadata = {
            "format": "can",
            "dbc": self.layout.path,
            "fs_hz": fs,
            "daq_sample_index0": self._origin,
            "tacho_edges_s": rising,
            "tacho_falling_edges_s": falling,
        }
        return Recording(
            channels, start_time=self._start_time(), source=self.source, metadata=metadata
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

    def _tacho_block(
        self, a: int, b: int
    ) -> tuple[FloatArray, NDArray[np.bool_], list[float], list[float]]:
        """Rebuild the pulse train of samples [a, b) from the edges (edge → first sample after)."""
        assert self._tacho is not None
        assert self._origin is not None
        assert self._fs is not None
        _, have = self._tacho.take(b - a)
        start = self._origin + a
        k = bisect.bisect_left(self._edges, (self._origin + b) * _FIXED)
        edges = np.array(self._edges[:k], dtype=np.int64)
        rising = np.array(self._rising[:k], dtype=bool)
        del self._edges[:k], self._rising[:k]
        first_sample = -((-edges) // _FIXED) - start
        last = np.searchsorted(first_sample, np.arange(b - a), side="right") - 1
        if rising.size:
            level = np.where(last >= 0, rising[np.maximum(last, 0)] * TACHO_HIGH_V, self._level)
            self._level = TACHO_HIGH_V if rising[-1] else 0.0
        else:
            level = np.full(b - a, self._level)
        times = ((edges / _FIXED) - self._origin) / self._fs
        return level.astype(float), have, times[rising].tolist(), times[~rising].tolist()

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

    def _start_time(self) -> dt.datetime | None:
        """Absolute time of sample index0: first frame time minus its position and fill time."""
        if self._first_accel is None or self._fs is None or self._origin is None:
            return None
        ts, first = self._first_accel
        if ts < 1e8:  # relative timestamps (ASC, candump without date): no absolute time
            return None
        t0 = ts - (first - self._origin + dbc.SAMPLES_PER_FRAME) / self._fs
        return dt.datetime.fromtimestamp(t0, tz=dt.UTC)


# --------------------------------------------------------------------------- log files

_CORRUPT_ERRORS = (
    ValueError,
    IndexError,
    KeyError,
    OverflowError,
    EOFError,
    OSError,
    UnicodeDecodeError,
)


def _reader_class(path: Path) -> tuple[Any, bool, bool]:
    """python-can reader class for a log suffix, whether it is gzipped, whether binary."""
    can = dbc.python_can()
    name = path.name.lower()
    readers = {
        ".asc": can.ASCReader,
        ".blf": can.BLFReader,
        ".trc": can.TRCReader,
        ".log": can.CanutilsLogReader,
    }
    gz = name.endswith(".gz")
    suffix = Path(name[:-3] if gz else name).suffix
    if suffix not in readers:
        raise AcquisitionError(f"{path}: not a CAN log suffix (one of {sorted(readers)}[.gz])")
    return readers[suffix], gz, suffix == ".blf"


def _open_log(path: Path, gz: bool, binary: bool) -> IO[Any] | BoundedLines:
    # we open the file ourselves: python-can leaks its handle when a header fails to parse
    if binary:
        return gzip.open(path, "rb") if gz else open(path, "rb")  # type: ignore[return-value]
    if gz:
        limit = gzip_char_bound(path)
        return BoundedLines(gzip.open(path, "rt", encoding="utf-8", errors="replace"), path, limit)
    return BoundedLines(open(path, encoding="utf-8", errors="replace"), path)


def _check_blf_size(path: Path, reader: Any) -> None:
    """BLF headers store the file size; python-can stops silently at a truncation."""
    declared = int(getattr(reader, "file_size", 0) or 0)
    actual = os.path.getsize(path)
    if declared and declared != actual:
        raise CorruptFileError(
            str(path),
            actual,
            f"BLF header declares {declared} bytes, file has {actual} (truncated or appended)",
        )


#: BLF application id of python-can's writer (and so of epicycle's BLF files).
_PYTHON_CAN_BLF_APP = 5


def _check_blf_count(path: Path, reader: Any, count: int) -> None:
    """Frames read must match the header's object count.

    python-can's reader silently stops at a damaged final zlib stream; for files written by
    python-can (every object is a frame) a shortfall is corruption. Other writers also count
    objects python-can skips (events, triggers), so there a shortfall is only logged.
    """
    declared = int(getattr(reader, "object_count", 0) or 0)
    if not declared or count == declared:
        return
    with open(path, "rb") as f:
        head = f.read(9)
    if len(head) == 9 and head[8] == _PYTHON_CAN_BLF_APP:
        raise CorruptFileError(
            str(path),
            f"frame {count}",
            f"BLF header declares {declared} objects, {count} could be read",
        )
    log.warning(
        "%s: BLF header declares %d objects, %d frames read (other object types?)",
        path,
        declared,
        count,
    )


def iter_frames(path: str | Path) -> Iterator[can.Message]:
    """Raw frames of a CAN log (.blf, .asc, .asc.gz, .trc, .log) as python-can Messages.

    Raises
    ------
    CorruptFileError
        If the file is truncated or malformed.
    """
    path = Path(path)
    if not path.is_file():
        raise AcquisitionError(f"{path}: no such file")
    blf_error = dbc.python_can().io.blf.BLFParseError
    cls, gz, binary = _reader_class(path)
    count = 0
    try:
        # python-can's BLF loop never ends on an object of size 0: walk the file first, and
        # stop the reader if it yields more frames than the file has objects
        objects = check_blf(path) if binary and not gz else None
        with _open_log(path, gz, binary) as handle:
            reader = cls(handle)
            if binary and not gz:
                _check_blf_size(path, reader)
            frames = reader if objects is None else capped_frames(reader, path, objects, "objects")
            for msg in frames:
                count += 1
                yield msg
            if binary:
                _check_blf_count(path, reader, count)
    except (blf_error, zlib.error, struct.error, *_CORRUPT_ERRORS) as err:
        if isinstance(err, AcquisitionError):
            raise
        raise CorruptFileError(str(path), f"frame {count}", f"cannot parse CAN log: {err}") from err


def read(path: Path, options: ReadOptions) -> Recording:
    """Read a CAN log and decode the DAQ frames into accelerometer and tacho channels.

    Parameters
    ----------
    path : Path
        The log file.
    options : ReadOptions
        ``dbc`` (default: ``configs/daq_canfd.dbc``), ``fs_hz`` (used only when the log has
        no config frame), ``channels``, ``start_s`` / ``end_s``.

    Returns
    -------
    Recording
        Accelerations in m/s², the tacho as a 0/5 V pulse train rebuilt on the sample clock;
        ``metadata["tacho_edges_s"]`` holds the exact rising-edge times (s) and
        ``metadata["tacho_falling_edges_s"]`` the falling ones; ``metadata["can"]`` the
        decoder counters (lost frames, gaps, unknown frame ids).

    Raises
    ------
    AcquisitionError
        If the log holds no DAQ frame ("no DAQ frames found; frame ids seen: ...").
    CorruptFileError
        If the file is truncated or malformed.
    """
    layout = dbc.load_layout(options.dbc)
    decoder = FrameDecoder(
        layout, block_samples=FILE_BLOCK_SAMPLES, fs_hz=options.fs_hz, source=str(path)
    )
    blocks: list[Recording] = []
    for msg in iter_frames(path):
        blocks.extend(decoder.feed(msg))
    blocks.extend(decoder.flush())
    return finish_recording(blocks, decoder, options)


def finish_recording(
    blocks: Sequence[Recording], decoder: FrameDecoder, options: ReadOptions
) -> Recording:
    """Concatenate decoded blocks into one recording with the whole edge list and counters."""
    rec = concatenate(blocks)
    metadata = dict(rec.metadata)
    metadata["tacho_edges_s"] = list(decoder.edges_s)
    metadata["tacho_falling_edges_s"] = list(decoder.falling_edges_s)
    metadata["can"] = decoder.summary()
    rec = Recording(rec.channels, rec.start_time, rec.source, metadata, rec.history)
    return select(rec, options)


def select(rec: Recording, options: ReadOptions) -> Recording:
    """Apply ``options.channels`` and ``options.start_s`` / ``end_s`` to a recording."""
    if options.channels is not None:
        missing = [c for c in options.channels if c not in rec]
        if missing:
            raise AcquisitionError(
                f"{rec.source}: no channel(s) {missing}; channels are {rec.channel_names}"
            )
        rec = rec.select(list(options.channels))
    if options.start_s is None and options.end_s is None:
        return rec
    start = options.start_s if options.start_s is not None else 0.0
    end = options.end_s if options.end_s is not None else rec.duration_s
    out = rec.slice_time(start, end)
    metadata = dict(out.metadata)
    for key in ("tacho_edges_s", "tacho_falling_edges_s"):
        if key in metadata:
            metadata[key] = [t for t in metadata[key] if start <= t < end]
    return Recording(out.channels, out.start_time, out.source, metadata, out.history)


def write(recording: Recording, path: Path) -> None:
    """Write a recording as a BLF or ASC log of DAQ frames (layout ``daq_canfd.dbc``).

    BLF keeps CAN FD flags and absolute timestamps; ASC keeps times relative to the first
    frame (ECOSYSTEM.md), so an ASC round trip loses ``start_time``.

    Raises
    ------
    AcquisitionError
        If the suffix is not ``.blf``/``.asc`` or the recording cannot be encoded.
    """
    path = Path(path)
    can = dbc.python_can()
    suffix = path.suffix.lower()
    writers = {".blf": can.BLFWriter, ".asc": can.ASCWriter}
    if suffix not in writers:
        raise AcquisitionError(f"{path}: CAN logs are written as .blf or .asc")
    msgs = dbc.encode_recording(recording)
    writer = writers[suffix](str(path))
    try:
        for msg in msgs:
            writer.on_message_received(msg)
    finally:
        writer.stop()
