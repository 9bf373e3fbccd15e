"""The CAN FD vibration-DAQ frame layout: DBC loading, vectorised decoding and encoding.

The layout (``configs/daq_canfd.dbc``, documented in its comments) has three frame roles,
named in the DBC by the message attribute ``EpicycleRole``:

* ``config`` — low-rate status frame: sample rate, number of accelerometer channels, flags;
* ``accel`` — one 64-byte frame per 20 samples of one accelerometer channel: an 8-bit
  sequence counter, the 24-bit sample-clock index of the first sample and 20 signed 24-bit
  samples (2⁻¹⁷ g per count);
* ``tacho`` — the edges of the tacho signal inside a sample window, as offsets in 1/256
  sample from the window start (sub-sample edge timing on the DAQ clock).

The DBC stays the single source of truth: scales, units and channel names (attribute
``EpicycleChannel``) are read from it with cantools. Decoding 24-bit samples one signal at a
time through cantools costs ~50 µs per frame, so payloads are decoded in bulk with numpy
when the DBC has the byte-aligned little-endian layout; any other layout falls back to
cantools (same numbers, slower). The vectorised kernel is checked against cantools in the
tests.

References
----------
ISO 11898-1:2015, CAN FD frame format (64-byte payloads).
Vector Informatik, "DBC file format documentation", v1.0.5 (2007).
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from epicycle.core import STANDARD_GRAVITY_M_PER_S2 as STANDARD_GRAVITY_M_PER_S2
from epicycle.core import Channel, Recording
from epicycle.errors import AcquisitionError, MissingDependencyError

log = logging.getLogger(__name__)

#: Samples carried by one accelerometer frame.
SAMPLES_PER_FRAME = 20
#: Edge fields carried by one tacho frame.
EDGES_PER_FRAME = 12
#: Fixed-point resolution of tacho edge times, counts per sample.
EDGE_COUNTS_PER_SAMPLE = 256
#: Modulus of the 24-bit sample index.
INDEX_MODULUS = 1 << 24
#: Payload length of the CAN FD frames, bytes.
FD_PAYLOAD_BYTES = 64
#: FLAGS bit 0 of the config frame: tacho frames are streamed.
FLAG_TACHO = 0x01
#: Largest tacho window one frame can describe, samples (16-bit WINDOW field).
MAX_TACHO_WINDOW = 0xFFFF

_UNIT_TO_SI = {"g": STANDARD_GRAVITY_M_PER_S2, "m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0}

U8Array = NDArray[np.uint8]
I64Array = NDArray[np.int64]
FloatArray = NDArray[np.float64]


def default_dbc_path() -> Path:
    """Path of the shipped DAQ layout, ``configs/daq_canfd.dbc``."""
    from epicycle.resources import config_path

    return config_path("daq_canfd.dbc")


@dataclass(frozen=True)
class AccelSpec:
    """One accelerometer frame of the layout.

    Parameters
    ----------
    frame_id : int
        CAN identifier.
    channel : str
        Channel name (DBC attribute ``EpicycleChannel``, else the message name).
    daq_index : int
        Position among the accelerometer frames, ordered by identifier.
    si_per_count : float
        m/s² per raw count (DBC scale × unit factor).
    si_offset : float
        m/s² offset (DBC offset × unit factor).
    fast : bool
        True when the signals have the byte-aligned layout the numpy kernel decodes.
    """

    frame_id: int
    channel: str
    daq_index: int
    si_per_count: float
    si_offset: float
    fast: bool


@dataclass(frozen=True, eq=False)
class DaqLayout:
    """The DAQ frame layout of one DBC file.

    Build it with :func:`load_layout`; ``database`` is the cantools database.
    """

    database: Any
    path: str
    accel: dict[int, AccelSpec]
    tacho_id: int | None
    tacho_channel: str
    config_id: int | None

    @property
    def daq_ids(self) -> frozenset[int]:
        """Every identifier the layout decodes."""
        ids = set(self.accel)
        ids.update(i for i in (self.tacho_id, self.config_id) if i is not None)
        return frozenset(ids)

    def accel_by_index(self, daq_index: int) -> AccelSpec:
        """The accelerometer frame of DAQ channel ``daq_index``."""
        for spec in self.accel.values():
            if spec.daq_index == daq_index:
                return spec
        raise AcquisitionError(
            f"{self.path}: the DBC defines {len(self.accel)} accelerometer frames, "
            f"none for DAQ channel {daq_index}"
        )


def _cantools() -> Any:
    try:
        import cantools
    except ImportError as err:
        raise MissingDependencyError("cantools", "can", "decoding CAN frames") from err
    return cantools


def python_can() -> Any:
    """The python-can package (MissingDependencyError naming the ``can`` extra if absent)."""
    try:
        import can
    except ImportError as err:
        raise MissingDependencyError("python-can", "can", "CAN frames") from err
    return can


def _attribute(message: Any, name: str) -> str:
    dbc = getattr(message, "dbc", None)
    attrs = getattr(dbc, "attributes", None) or {}
    attr = attrs.get(name)
    return "" if attr is None else str(attr.value)


def _is_fast_layout(message: Any) -> bool:
    """True when SEQ, SAMPLE_INDEX and S00..S19 sit where the numpy kernel expects them."""
    expected = [("SEQ", 0, 8, False), ("SAMPLE_INDEX", 8, 24, False)]
    expected += [(f"S{k:02d}", 32 + 24 * k, 24, True) for k in range(SAMPLES_PER_FRAME)]
    try:
        signals = [message.get_signal_by_name(name) for name, *_ in expected]
    except KeyError:
        return False
    scales = {(s.scale, s.offset) for s in signals[2:]}
    layout_ok = all(
        s.start == start
        and s.length == length
        and s.byte_order == "little_endian"
        and bool(s.is_signed) == signed
        for s, (_, start, length, signed) in zip(signals, expected, strict=True)
    )
    return layout_ok and len(scales) == 1 and message.length == FD_PAYLOAD_BYTES


def _accel_spec(message: Any, daq_index: int, path: str) -> AccelSpec:
    sample = message.get_signal_by_name("S00")
    unit = (sample.unit or "g").strip()
    if unit not in _UNIT_TO_SI:
        raise AcquisitionError(
            f"{path}: {message.name}.S00 has unit {unit!r}; expected one of {sorted(_UNIT_TO_SI)}"
        )
    factor = _UNIT_TO_SI[unit]
    channel = _attribute(message, "EpicycleChannel") or message.name.lower()
    return AccelSpec(
        frame_id=int(message.frame_id),
        channel=channel,
        daq_index=daq_index,
        si_per_count=float(sample.scale) * factor,
        si_offset=float(sample.offset) * factor,
        fast=_is_fast_layout(message),
    )


def load_layout(path: str | Path | None = None) -> DaqLayout:
    """Load a DAQ layout from a DBC file (default: the shipped ``daq_canfd.dbc``).

    Frames are classified by the message attribute ``EpicycleRole`` (``config``, ``accel``,
    ``tacho``); messages without it are ignored, so a vehicle DBC with a DAQ appended works.

    Raises
    ------
    AcquisitionError
        If the file cannot be parsed or defines no accelerometer frame.
    """
    dbc_path = Path(path) if path is not None else default_dbc_path()
    try:
        database = _cantools().database.load_file(str(dbc_path))
    except (OSError, ValueError) as err:  # cantools raises ParseError (a ValueError subclass)
        raise AcquisitionError(f"{dbc_path}: cannot load DBC ({err})") from err
    except Exception as err:  # cantools' parser errors do not share one base class
        raise AcquisitionError(f"{dbc_path}: cannot load DBC ({err})") from err
    roles: dict[str, list[Any]] = {"accel": [], "tacho": [], "config": []}
    for message in database.messages:
        role = _attribute(message, "EpicycleRole")
        if role in roles:
            roles[role].append(message)
    accel_msgs = sorted(roles["accel"], key=lambda m: m.frame_id)
    if not accel_msgs:
        raise AcquisitionError(f'{dbc_path}: no message has EpicycleRole "accel"')
    accel = {int(m.frame_id): _accel_spec(m, k, str(dbc_path)) for k, m in enumerate(accel_msgs)}
    tacho = roles["tacho"][0] if roles["tacho"] else None
    config = roles["config"][0] if roles["config"] else None
    return DaqLayout(
        database=database,
        path=str(dbc_path),
        accel=accel,
        tacho_id=None if tacho is None else int(tacho.frame_id),
        tacho_channel=(_attribute(tacho, "EpicycleChannel") or "tacho") if tacho else "tacho",
        config_id=None if config is None else int(config.frame_id),
    )


# --------------------------------------------------------------------------- accel frames


def decode_accel_payloads(payloads: U8Array) -> tuple[I64Array, I64Array, NDArray[np.int32]]:
    """Decode many accelerometer payloads at once (numpy kernel).

    Parameters
    ----------
    payloads : ndarray of uint8, shape (n, 64)
        Raw CAN FD payloads with the layout of ``daq_canfd.dbc``.

    Returns
    -------
    seq : ndarray of int64, shape (n,)
        8-bit frame counters.
    index : ndarray of int64, shape (n,)
        24-bit sample index of the first sample of each frame.
    counts : ndarray of int32, shape (n, 20)
        Raw signed sample counts (multiply by ``AccelSpec.si_per_count``).

    Notes
    -----
    Each 24-bit little-endian sample is placed in the top three bytes of an int32 and shifted
    right arithmetically by 8 bits, which sign-extends it (two's complement, ISO/IEC 9899 §6.5.7
    arithmetic shift as implemented by numpy).
    """
    n = payloads.shape[0]
    seq = payloads[:, 0].astype(np.int64)
    head = payloads[:, 1:4].astype(np.int64)
    index = head[:, 0] | (head[:, 1] << 8) | (head[:, 2] << 16)
    wide = np.zeros((n, SAMPLES_PER_FRAME, 4), dtype=np.uint8)
    wide[:, :, 1:] = payloads[:, 4:FD_PAYLOAD_BYTES].reshape(n, SAMPLES_PER_FRAME, 3)
    counts = wide.view("<i4").reshape(n, SAMPLES_PER_FRAME) >> 8
    return seq, index, counts.astype(np.int32, copy=False)


def decode_accel_cantools(
    layout: DaqLayout, frame_id: int, payload: bytes
) -> tuple[int, int, NDArray[np.float64]]:
    """Decode one accelerometer frame through cantools (reference and fallback path).

    Returns ``(seq, index, samples_si)`` with the samples in m/s².
    """
    spec = layout.accel[frame_id]
    message = layout.database.get_message_by_frame_id(frame_id)
    values = message.decode(payload, decode_choices=False, scaling=False)
    counts = np.array([values[f"S{k:02d}"] for k in range(SAMPLES_PER_FRAME)], dtype=float)
    samples = counts * spec.si_per_count + spec.si_offset
    return int(values["SEQ"]), int(values["SAMPLE_INDEX"]), samples


def encode_accel_payloads(
    counts: NDArray[np.integer[Any]], first_index: int, first_seq: int = 0
) -> U8Array:
    """Pack raw sample counts into consecutive accelerometer payloads.

    Parameters
    ----------
    counts : ndarray of int, shape (n_frames, 20)
        Signed 24-bit counts (``round(value_si / si_per_count)``).
    first_index : int
        Sample-clock index of the first sample (taken modulo 2²⁴).
    first_seq : int
        Sequence counter of the first frame (modulo 256).

    Returns
    -------
    ndarray of uint8, shape (n_frames, 64)
    """
    counts = np.asarray(counts, dtype=np.int64)
    if counts.size and (counts.min() < -(1 << 23) or counts.max() >= (1 << 23)):
        raise AcquisitionError("accelerometer counts exceed the signed 24-bit range")
    n = counts.shape[0]
    out = np.zeros((n, FD_PAYLOAD_BYTES), dtype=np.uint8)
    frames = np.arange(n, dtype=np.int64)
    out[:, 0] = (first_seq + frames) % 256
    index = (first_index + SAMPLES_PER_FRAME * frames) % INDEX_MODULUS
    out[:, 1:4] = _le_bytes(index, 3)
    raw = np.asarray(counts & 0xFFFFFF, dtype="<u4").view(np.uint8).reshape(n, -1, 4)
    out[:, 4:] = raw[:, :, :3].reshape(n, -1)
    return out


def _le_bytes(values: I64Array, width: int) -> U8Array:
    v = np.asarray(values, dtype="<u8")
    return v.view(np.uint8).reshape(v.size, 8)[:, :width]


# --------------------------------------------------------------------------- tacho frames


@dataclass(frozen=True)
class TachoFrame:
    """Content of one tacho frame.

    ``edges_fixed`` are edge times in 1/256 sample *relative to* ``base_index``.
    """

    seq: int
    base_index: int
    window: int
    edges_fixed: tuple[int, ...]
    rising: tuple[bool, ...]


def decode_tacho(layout: DaqLayout, payload: bytes) -> TachoFrame:
    """Decode a tacho frame through cantools (low rate: ~100 frames/s at most).

    Raises
    ------
    ValueError
        If the payload is malformed (wrong length, more than 12 edges).
    """
    message = layout.database.get_message_by_frame_id(layout.tacho_id)
    values = message.decode(payload, decode_choices=False, scaling=False)
    n_edges = int(values["N_EDGES"])
    if n_edges > EDGES_PER_FRAME:
        raise ValueError(f"tacho frame announces {n_edges} edges (at most {EDGES_PER_FRAME})")
    polarity = int(values["POLARITY"])
    edges = tuple(int(values[f"E{k:02d}"]) for k in range(n_edges))
    if any(b < a for a, b in itertools.pairwise(edges)):
        raise ValueError("tacho frame edges are not in time order")
    if edges and edges[-1] >= int(values["WINDOW"]) * EDGE_COUNTS_PER_SAMPLE:
        raise ValueError("tacho frame edge lies outside its window")
    return TachoFrame(
        seq=int(values["SEQ"]),
        base_index=int(values["BASE_INDEX"]),
        window=int(values["WINDOW"]),
        edges_fixed=edges,
        rising=tuple(bool(polarity >> k & 1) for k in range(n_edges)),
    )


def encode_tacho(layout: DaqLayout, frame: TachoFrame) -> bytes:
    """Pack one tacho frame (inverse of :func:`decode_tacho`)."""
    message = layout.database.get_message_by_frame_id(layout.tacho_id)
    values: dict[str, int] = {
        "SEQ": frame.seq % 256,
        "N_EDGES": len(frame.edges_fixed),
        "POLARITY": sum(1 << k for k, r in enumerate(frame.rising) if r),
        "BASE_INDEX": frame.base_index % INDEX_MODULUS,
        "WINDOW": frame.window,
    }
    for k in range(EDGES_PER_FRAME):
        values[f"E{k:02d}"] = frame.edges_fixed[k] if k < len(frame.edges_fixed) else 0
    return bytes(message.encode(values, scaling=False, padding=True))


def split_tacho_edges(
    edges_fixed: Sequence[int], rising: Sequence[bool], n_samples: int, window_samples: int
) -> list[TachoFrame]:
    """Group absolute edge times into consecutive tacho frames covering ``[0, n_samples)``.

    Parameters
    ----------
    edges_fixed : sequence of int
        Edge times from sample 0, 1/256 sample, increasing, all below ``256 * n_samples``.
    rising : sequence of bool
        Polarity of each edge.
    n_samples : int
        Samples covered.
    window_samples : int
        Nominal window of one frame; a window closes earlier when 12 edges are buffered.
    """
    window_samples = max(1, min(window_samples, MAX_TACHO_WINDOW))
    frames: list[TachoFrame] = []
    edges = np.asarray(edges_fixed, dtype=np.int64)
    base, k, seq = 0, 0, 0
    while base < n_samples:
        end = min(base + window_samples, n_samples)
        inside = int(np.searchsorted(edges, end * EDGE_COUNTS_PER_SAMPLE, side="left")) - k
        if inside > EDGES_PER_FRAME:
            end = int(edges[k + EDGES_PER_FRAME] // EDGE_COUNTS_PER_SAMPLE)
            inside = int(np.searchsorted(edges, end * EDGE_COUNTS_PER_SAMPLE)) - k
        chosen = edges[k : k + inside] - base * EDGE_COUNTS_PER_SAMPLE
        frames.append(
            TachoFrame(
                seq % 256,
                base,
                end - base,
                tuple(int(e) for e in chosen),
                tuple(bool(r) for r in rising[k : k + inside]),
            )
        )
        base, k, seq = end, k + inside, seq + 1
    return frames


# --------------------------------------------------------------------------- config frame


@dataclass(frozen=True)
class DaqConfig:
    """Content of the config/status frame."""

    fs_hz: float
    n_channels: int
    tacho: bool
    flags: int
    protocol_version: int = 1


def decode_config(layout: DaqLayout, payload: bytes) -> DaqConfig:
    """Decode the config/status frame.

    Raises
    ------
    ValueError
        If the frame is malformed or announces an impossible rate or channel count.
    """
    message = layout.database.get_message_by_frame_id(layout.config_id)
    values = message.decode(payload, decode_choices=False)
    fs_hz = float(values["SAMPLE_RATE"])
    n_channels = int(values["N_CHANNELS"])
    if fs_hz <= 0 or not 0 < n_channels <= len(layout.accel):
        raise ValueError(f"config frame announces {n_channels} channels at {fs_hz} Hz")
    flags = int(values["FLAGS"])
    return DaqConfig(
        fs_hz, n_channels, bool(flags & FLAG_TACHO), flags, int(values["PROTOCOL_VERSION"])
    )


def encode_config(layout: DaqLayout, config: DaqConfig) -> bytes:
    """Pack the config/status frame (inverse of :func:`decode_config`)."""
    message = layout.database.get_message_by_frame_id(layout.config_id)
    flags = (config.flags & ~FLAG_TACHO) | (FLAG_TACHO if config.tacho else 0)
    values = {
        "PROTOCOL_VERSION": config.protocol_version,
        "N_CHANNELS": config.n_channels,
        "FLAGS": flags,
        "RESERVED": 0,
        "SAMPLE_RATE": config.fs_hz,
    }
    return bytes(message.encode(values, padding=True))


# --------------------------------------------------------------------------- writing

#: Nominal window of one tacho frame when few edges arrive, samples.
TACHO_WINDOW_SAMPLES = 1280
#: Period of the config/status frame, seconds.
CONFIG_PERIOD_S = 1.0


def pulse_edges(samples: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Edges of a pulse signal: mid-level crossings, linearly interpolated (samples, rising).

    The threshold is the mid-point of the finite range (the usual tacho trigger level,
    ISO 10816-1 Annex on keyphasor conditioning); crossings next to NaN are ignored.
    """
    x = np.asarray(samples, dtype=float)
    finite = np.isfinite(x)
    if finite.sum() < 2:
        return np.zeros(0), np.zeros(0, dtype=bool)
    thr = 0.5 * (np.nanmin(x) + np.nanmax(x))
    above = x >= thr
    n = np.flatnonzero((above[1:] != above[:-1]) & finite[1:] & finite[:-1])
    frac = (thr - x[n]) / (x[n + 1] - x[n])
    return n + frac, above[n + 1]


def _tacho_edges_fixed(
    rec: Recording, tacho: Channel, fs: float, index0: int
) -> tuple[I64Array, NDArray[np.bool_]]:
    """Edge times (1/256 sample from ``index0``): exact metadata edges when present."""
    rising_s = rec.metadata.get("tacho_edges_s")
    if rising_s is not None:
        falling_s = rec.metadata.get("tacho_falling_edges_s") or []
        times = np.concatenate((np.asarray(rising_s, float), np.asarray(falling_s, float)))
        rising = np.concatenate((np.ones(len(rising_s), bool), np.zeros(len(falling_s), bool)))
        positions = times * fs - index0
    else:
        positions, rising = pulse_edges(tacho.samples)
        positions = positions + round(tacho.t0_s * fs) - index0
    order = np.argsort(positions, kind="stable")
    return np.round(positions[order] * EDGE_COUNTS_PER_SAMPLE).astype(np.int64), rising[order]


@dataclass
class _Frames:
    """Frames being assembled for writing: timestamps (s) and messages, sorted at the end."""

    times: list[float]
    msgs: list[Any]

    def add(self, ts: float, frame_id: int, data: bytes, fd: bool = True) -> None:
        can = python_can()
        self.times.append(ts)
        self.msgs.append(
            can.Message(
                timestamp=ts,
                arbitration_id=frame_id,
                is_extended_id=False,
                is_fd=fd,
                bitrate_switch=fd,
                data=data,
            )
        )

    def sorted(self) -> list[Any]:
        order = np.argsort(np.asarray(self.times), kind="stable")
        return [self.msgs[i] for i in order]


def _add_accel(
    frames: _Frames, spec: AccelSpec, ch: Channel, fs: float, t_base: float, index0: int
) -> None:
    n_frames = ch.n_samples // SAMPLES_PER_FRAME
    if n_frames * SAMPLES_PER_FRAME != ch.n_samples:
        log.info(
            "%s: last %d samples do not fill a frame and are not written",
            ch.name,
            ch.n_samples - n_frames * SAMPLES_PER_FRAME,
        )
    x = ch.samples[: n_frames * SAMPLES_PER_FRAME].reshape(n_frames, -1)
    valid = np.all(np.isfinite(x), axis=1)
    counts = np.round((np.where(np.isfinite(x), x, 0.0) - spec.si_offset) / spec.si_per_count)
    if counts.size and np.abs(counts).max() >= 1 << 23:
        peak = float(np.nanmax(np.abs(x)))
        raise AcquisitionError(
            f"channel {ch.name!r}: peak {peak:.4g} m/s² exceeds the DAQ "
            f"full scale {spec.si_per_count * (1 << 23):.4g} m/s²"
        )
    first = round(ch.t0_s * fs) - index0
    payloads = encode_accel_payloads(counts.astype(np.int64), first)
    for j in np.flatnonzero(valid).tolist():
        ts = t_base + (first + SAMPLES_PER_FRAME * (j + 1)) / fs + spec.daq_index * 1e-7
        frames.add(ts, spec.frame_id, payloads[j].tobytes())


def _add_tacho(
    frames: _Frames,
    layout: DaqLayout,
    rec: Recording,
    tacho: Channel,
    fs: float,
    t_base: float,
    index0: int,
) -> None:
    start = round(tacho.t0_s * fs) - index0
    edges, rising = _tacho_edges_fixed(rec, tacho, fs, start)
    keep = (edges >= 0) & (edges < tacho.n_samples * EDGE_COUNTS_PER_SAMPLE)
    chunks = split_tacho_edges(
        edges[keep].tolist(), rising[keep].tolist(), tacho.n_samples, TACHO_WINDOW_SAMPLES
    )
    valid = tacho.valid_mask()
    assert layout.tacho_id is not None
    for chunk in chunks:
        if not valid[chunk.base_index : chunk.base_index + chunk.window].all():
            continue  # part of the window has no data: the frame is lost
        shifted = TachoFrame(
            chunk.seq, chunk.base_index + start, chunk.window, chunk.edges_fixed, chunk.rising
        )
        ts = t_base + (start + chunk.base_index + chunk.window) / fs + 5e-8
        frames.add(ts, layout.tacho_id, encode_tacho(layout, shifted))


def encode_recording(rec: Recording, layout: DaqLayout | None = None) -> list[Any]:
    """Frames a DAQ with ``layout`` would send for ``rec`` (inverse of the decoder).

    Acceleration channels become DAQ channels 0, 1, ... in order; the first tacho channel
    becomes tacho frames (exact edges from ``metadata["tacho_edges_s"]`` when present, else
    mid-level crossings of the pulse signal). Frames touching a gap are not sent, so gaps
    come back as lost frames. Other quantities are not carried by the layout (logged).

    Raises
    ------
    AcquisitionError
        If there is no acceleration channel, rates differ, or samples exceed full scale.
    """
    layout = layout or load_layout()
    accel, tachos = rec.by_quantity("acceleration"), rec.by_quantity("tacho")
    if not accel:
        raise AcquisitionError(f"{rec.source or 'recording'}: no acceleration channel to encode")
    if len(accel) > len(layout.accel):
        raise AcquisitionError(
            f"{len(accel)} acceleration channels; the DBC {layout.path} carries {len(layout.accel)}"
        )
    fs = accel[0].fs_hz
    used = [*accel, *tachos[:1]]
    if any(c.fs_hz != fs for c in used):
        raise AcquisitionError(
            f"DAQ channels share one sample clock; rates differ: "
            f"{sorted({c.fs_hz for c in used})} Hz"
        )
    for ch in rec.channels.values():
        if ch not in used:
            log.warning(
                "channel %r (%s) is not carried by the DAQ layout; not written",
                ch.name,
                ch.quantity,
            )
    t_base = rec.start_time.timestamp() if rec.start_time is not None else 0.0
    index0 = min(round(c.t0_s * fs) for c in used)
    frames = _Frames([], [])
    config = DaqConfig(fs, len(accel), bool(tachos), 0)
    duration = max(c.n_samples for c in used) / fs
    for k in range(int(duration // CONFIG_PERIOD_S) + 1):
        frames.add(
            t_base + index0 / fs + k * CONFIG_PERIOD_S - 1e-6,
            layout.config_id or 0,
            encode_config(layout, config),
            fd=False,
        )
    for k, ch in enumerate(accel):
        _add_accel(frames, layout.accel_by_index(k), ch, fs, t_base + index0 / fs, index0)
    if tachos and layout.tacho_id is not None:
        _add_tacho(frames, layout, rec, tachos[0], fs, t_base + index0 / fs, index0)
    return frames.sorted()
