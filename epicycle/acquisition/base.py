"""Shared types of the acquisition layer: format entries, read options, stream sources.

A *file format* is one module with a ``read`` function (and optionally ``write`` and
``sniff``), named by a :class:`FileFormat` entry in the registry table. A *stream* is a
:class:`Source`: an iterator of :class:`~epicycle.core.Recording` blocks with health
counters, used identically for live buses, replayed files and growing MCAP files, so that the
pipeline's streaming processors serve batch and live data alike.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Protocol, runtime_checkable

from epicycle.core import Recording

#: Hard cap on any allocation derived from a file header (samples per channel), so that a
#: corrupt header cannot exhaust memory (xarray/mcap habit, docs/style.md).
MAX_SAMPLES_PER_CHANNEL = 2_000_000_000 // 8
#: Hard cap on the number of channels a header may announce.
MAX_CHANNELS = 4096


@dataclass(frozen=True)
class ReadOptions:
    """Explicit reader options (no ``**kwargs`` pass-through that swallows typos).

    Parameters
    ----------
    fs_hz : float, optional
        Sample rate for files that carry none (CSV without a time column, ...), Hz.
    time_column : str, optional
        Name of the time column (CSV, Parquet), seconds.
    channels : tuple of str, optional
        Read only these channels.
    dbc : str, optional
        DBC file decoding CAN frames (CAN logs, MDF4 bus logging).
    start_s, end_s : float, optional
        Time range to read, seconds from the recording start (MCAP and large files).
    """

    fs_hz: float | None = None
    time_column: str | None = None
    channels: tuple[str, ...] | None = None
    dbc: str | None = None
    start_s: float | None = None
    end_s: float | None = None


@dataclass(frozen=True)
class FileFormat:
    """One registry line: how to read (and maybe write) one file format.

    Parameters
    ----------
    name : str
        Short format name (``"uff58"``).
    suffixes : tuple of str
        Lower-case file suffixes, longest first where they nest (``".asc.gz"``).
    module : str
        Adapter module, imported lazily (``"epicycle.acquisition.uff"``).
    extra : str
        Install extra that provides the module's dependencies (``"files"``, ``"can"``).
    requires : tuple of str
        Importable third-party packages the module needs.
    writable : bool
        The module has ``write(recording, path) -> None``.
    sniffable : bool
        The module has ``sniff(head: bytes) -> bool`` (used where suffixes are ambiguous).
    isolate : bool
        Read in a forked child with a time limit (:mod:`epicycle.acquisition.isolate`): the
        library parses in C, where a damaged file can hang or crash the interpreter.

    Notes
    -----
    The module must define ``read(path: Path, options: ReadOptions) -> Recording``.
    """

    name: str
    suffixes: tuple[str, ...]
    module: str
    extra: str = "files"
    requires: tuple[str, ...] = ()
    writable: bool = False
    sniffable: bool = False
    isolate: bool = False


@dataclass
class StreamHealth:
    """Counters of a stream (a bad frame is counted and skipped, never fatal)."""

    frames: int = 0
    bytes: int = 0
    blocks: int = 0
    lost_frames: int = 0
    decode_errors: int = 0
    late_frames: int = 0
    out_of_order_frames: int = 0
    gaps_s: list[tuple[float, float]] = field(default_factory=list)

    def as_dict(self) -> dict[str, object]:
        """Counters as a JSON-ready dict."""
        return {
            "frames": self.frames,
            "bytes": self.bytes,
            "blocks": self.blocks,
            "lost_frames": self.lost_frames,
            "decode_errors": self.decode_errors,
            "late_frames": self.late_frames,
            "out_of_order_frames": self.out_of_order_frames,
            "gaps_s": [list(g) for g in self.gaps_s],
        }


@runtime_checkable
class Source(Protocol):
    """A stream of consecutive :class:`Recording` blocks (same channels, same rates).

    Blocks follow each other on each channel's sample clock; lost data appears as declared
    gaps, so ``epicycle.core.concatenate(list(source))`` rebuilds the whole recording.
    Sources are context managers and ``close()`` is idempotent.
    """

    uri: str
    health: StreamHealth

    def __iter__(self) -> Iterator[Recording]: ...

    def close(self) -> None:
        """Stop the source and release its resources (idempotent)."""
        ...

    def __enter__(self) -> Source: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


def suffix_of(path: Path, suffixes: tuple[str, ...]) -> str | None:
    """The longest entry of ``suffixes`` that ends ``path``'s name (case-insensitive)."""
    name = path.name.lower()
    matches = [s for s in suffixes if name.endswith(s)]
    return max(matches, key=len) if matches else None
