"""Acquisition: files, CAN and MCAP to Recordings and streams of blocks, and back.

``read(path)`` reads any registered file format into a :class:`~epicycle.core.Recording`
with SI units, ``write(recording, path)`` writes the writable ones, ``open_stream(uri)``
opens a live or replayed stream, ``formats()`` lists the registry. Adapters load lazily.
"""

from __future__ import annotations

from epicycle.acquisition.base import FileFormat, ReadOptions, Source, StreamHealth
from epicycle.acquisition.registry import detect_format, formats, open_stream, read, write

__all__ = [
    "FileFormat",
    "ReadOptions",
    "Source",
    "StreamHealth",
    "detect_format",
    "formats",
    "open_stream",
    "read",
    "write",
]
