"""Structure check of a BLF file before python-can reads it: every object must make progress.

python-can 4.6's ``BLFReader`` walks the objects of each log container with
``pos = pos + obj_size`` and no check of ``obj_size``; an object whose size field is 0 keeps
``pos`` where it is and the loop never ends — silently when the object type is unknown,
yielding the same frame forever when it is a CAN frame, logging one warning per turn when
the header version is unknown (``can/io/blf.py``, ``BLFReader._parse_data``). A 612-byte
python-can test file with 256 bytes zeroed hangs it. This module walks the file exactly as
python-can does (outer objects, log containers, zlib inflate, the 8-byte search for the next
``LOBJ``, objects continued in the next container) and refuses, naming the byte offset,

* an object smaller than its base and v1/v2 headers (32 bytes) or than its header size,
* an unknown container compression,
* a container that inflates past its declared size or :data:`MAX_INFLATED` (python-can
  inflates without a limit),

and counts the objects, so that the reader can be stopped if it ever yields more frames
than there are objects (:func:`check_blf` returns the count).

Reference: Vector Informatik, "BLF logging format"; T. Lorenz, *Vector BLF* library (the
layout python-can follows).
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from epicycle.errors import CorruptFileError

FILE_HEADER = struct.Struct("<4sLBBBBBBBBQQLL8H8H")
OBJ_BASE = struct.Struct("<4sHHLL")
CONTAINER = struct.Struct("<H6xL4x")
#: Base object header + the smaller of the v1/v2 headers (python-can unpacks both).
MIN_OBJECT_BYTES = OBJ_BASE.size + 16
LOG_CONTAINER = 10
NO_COMPRESSION, ZLIB_DEFLATE = 0, 2
#: Largest container payload accepted after inflation (python-can writes 128 KiB).
MAX_INFLATED = 64 << 20
#: Largest total inflated size relative to the file size (zlib's limit is ~1032:1).
MAX_INFLATE_RATIO = 1100


def _inflate(path: Path, at: int, method: int, declared: int, payload: bytes) -> bytes:
    if method == NO_COMPRESSION:
        return payload
    if method != ZLIB_DEFLATE:
        raise CorruptFileError(str(path), at, f"BLF container compression {method} is unknown")
    limit = declared if 0 < declared <= MAX_INFLATED else MAX_INFLATED
    inflater = zlib.decompressobj()
    try:
        out = inflater.decompress(payload, limit)
    except zlib.error as err:
        raise CorruptFileError(str(path), at, f"BLF container does not inflate: {err}") from err
    if inflater.unconsumed_tail:
        # python-can inflates without a limit: a container that would grow past its own
        # declared size (a zip bomb, or a corrupt size) is refused before it does
        raise CorruptFileError(str(path), at, f"BLF container inflates past {limit} bytes")
    return out


def _walk(path: Path, data: bytes, at: int) -> tuple[int, int]:
    """Objects inside ``data`` (python-can's walk); returns (count, bytes left for the next)."""
    pos, count, end = 0, 0, len(data)
    while True:
        start = data.find(b"LOBJ", pos, pos + 8)
        if start < 0:
            if pos + 8 > end:
                return count, end - pos
            raise CorruptFileError(str(path), f"byte {at} (log container)", f"no object at +{pos}")
        if start + OBJ_BASE.size > end:
            return count, end - pos
        _, header_size, _, obj_size, _ = OBJ_BASE.unpack_from(data, start)
        if start + obj_size > end and obj_size >= MIN_OBJECT_BYTES:
            return count, end - pos  # continues in the next container
        if obj_size < MIN_OBJECT_BYTES or header_size > obj_size:
            raise CorruptFileError(
                str(path),
                f"byte {at} (log container), object at +{start}",
                f"BLF object of {obj_size} bytes (header {header_size}) cannot hold its header",
            )
        count += 1
        pos = start + obj_size


def _containers(f: BinaryIO, path: Path, size: int) -> Iterator[tuple[int, int, int, bytes]]:
    """(offset, compression, declared size, payload) of each log container, in file order."""
    while True:
        at = f.tell()
        base = f.read(OBJ_BASE.size)
        if not base:
            return
        if len(base) < OBJ_BASE.size:
            raise CorruptFileError(str(path), at, "BLF object header cut short")
        signature, _, _, obj_size, obj_type = OBJ_BASE.unpack(base)
        if signature != b"LOBJ":
            raise CorruptFileError(str(path), at, f"no BLF object signature ({signature!r})")
        if obj_size < OBJ_BASE.size or at + obj_size > size:
            raise CorruptFileError(str(path), at, f"BLF object of {obj_size} bytes")
        body = f.read(obj_size - OBJ_BASE.size)
        f.read(obj_size % 4)
        if obj_type != LOG_CONTAINER:
            continue
        if len(body) < CONTAINER.size:
            raise CorruptFileError(str(path), at, "BLF container header cut short")
        method, declared = CONTAINER.unpack_from(body)
        yield at, method, declared, body[CONTAINER.size :]


def check_blf(path: Path) -> int:
    """Walk a BLF file's objects; return how many objects the containers hold.

    Raises
    ------
    CorruptFileError
        An object that cannot hold its header (the case that makes python-can loop forever),
        an unknown compression, or a container that inflates past its size.
    """
    size = os.path.getsize(path)
    total_inflated, count = 0, 0
    tail = b""
    with open(path, "rb") as f:
        head = f.read(FILE_HEADER.size)
        if len(head) < FILE_HEADER.size or head[:4] != b"LOGG":
            raise CorruptFileError(str(path), 0, "not a BLF file (no LOGG header)")
        header_size = FILE_HEADER.unpack(head)[1]
        if not FILE_HEADER.size <= header_size <= size:
            raise CorruptFileError(str(path), 4, f"BLF header size {header_size}")
        f.seek(header_size)
        for at, method, declared, payload in _containers(f, path, size):
            data = _inflate(path, at, method, declared, payload)
            total_inflated += len(data)
            if total_inflated > MAX_INFLATE_RATIO * size + MAX_INFLATED:
                raise CorruptFileError(str(path), at, "BLF containers inflate beyond any real log")
            data = tail + data
            found, left = _walk(path, data, at)
            count += found
            tail = data[len(data) - left :] if left else b""
    return count
