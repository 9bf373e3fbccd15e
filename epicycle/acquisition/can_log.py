"""CAN logs (.blf, .asc, .asc.gz, .trc, .log): reading, selecting and writing.

A file read feeds every frame to the one DAQ decoder, :class:`FrameDecoder`
(:mod:`epicycle.acquisition.can_decoder`, re-exported here with :class:`ChannelMap`), and
concatenates the blocks it emits, so batch and live data go through exactly the same code.
Corrupt or truncated logs raise :class:`~epicycle.errors.CorruptFileError` naming the file.

References
----------
Vector Informatik, "BLF logging format" and "ASC logging format" (CANoe documentation);
python-can 4.6 ``can.io`` readers and writers.
"""

from __future__ import annotations

import gzip
import logging
import os
import struct
import zlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from epicycle.acquisition import dbc
from epicycle.acquisition.base import ReadOptions
from epicycle.acquisition.blf_check import check_blf
from epicycle.acquisition.can_decoder import (
    DEFAULT_MAX_LAG_SAMPLES as DEFAULT_MAX_LAG_SAMPLES,
)
from epicycle.acquisition.can_decoder import TACHO_HIGH_V as TACHO_HIGH_V
from epicycle.acquisition.can_decoder import ChannelMap as ChannelMap
from epicycle.acquisition.can_decoder import FrameDecoder
from epicycle.acquisition.log_bounds import BoundedLines, capped_frames, gzip_char_bound
from epicycle.core import Recording, concatenate
from epicycle.errors import AcquisitionError, CorruptFileError

if TYPE_CHECKING:
    import can


log = logging.getLogger(__name__)

#: Blocks emitted by a file read (memory per block, not a limit on file length).
FILE_BLOCK_SAMPLES = 1 << 16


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
    frame (docs/ecosystem.md), so an ASC round trip loses ``start_time``.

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
