"""Bounds on what python-can's log readers may consume: bytes, line length and frames.

python-can's text readers (ASC, TRC, candump) iterate ``for line in file``: finite, but a
corrupt file without newlines is one line of the whole file (all of it in memory, then
matched by regular expressions), and a gzipped log can inflate without limit. Its BLF
reader can loop forever on a damaged object (:mod:`epicycle.acquisition.blf_check`).
:class:`BoundedLines` hands the text readers lines no longer than :data:`MAX_LINE_CHARS`
and stops a gzipped log that inflates past :data:`MAX_GZIP_RATIO` × its size;
:func:`capped_frames` stops any reader that yields more frames than its file can hold.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from epicycle.errors import CorruptFileError

#: Longest line of a text CAN log (a CAN FD ASC line with 64 data bytes is ~300 chars).
MAX_LINE_CHARS = 64 * 1024
#: Largest inflation of a gzipped text log (real ASC logs compress 5-10×).
MAX_GZIP_RATIO = 200
#: Slack added to the gzip bound so that tiny files are never refused, characters.
GZIP_SLACK_CHARS = 64 << 20


class BoundedLines:
    """A text file object for python-can's readers that refuses endless lines and inflation.

    Parameters
    ----------
    handle : text file object
        The opened log (plain or gzip text mode); closed by :meth:`close`.
    path : Path
        The file, for error messages.
    max_chars : int, optional
        Characters the whole log may hold (gzip bound), unlimited when None.
    """

    def __init__(self, handle: IO[str], path: Path, max_chars: int | None = None) -> None:
        self._handle = handle
        self._path = path
        self._max_chars = max_chars
        self._chars = 0
        self._line = 0
        self.name = str(path)

    def __iter__(self) -> BoundedLines:
        # one stateful iterator: python-can reads the header, then goes on from there
        return self

    def __next__(self) -> str:
        line = self._handle.readline(MAX_LINE_CHARS + 1)
        if not line:
            raise StopIteration
        self._line += 1
        self._chars += len(line)
        if len(line) > MAX_LINE_CHARS:
            raise CorruptFileError(
                str(self._path), f"line {self._line}", f"line longer than {MAX_LINE_CHARS} chars"
            )
        if self._max_chars is not None and self._chars > self._max_chars:
            raise CorruptFileError(
                str(self._path),
                f"line {self._line}",
                f"inflates past {self._max_chars} characters ({MAX_GZIP_RATIO}× the file)",
            )
        return line

    def __bool__(self) -> bool:
        return True

    def close(self) -> None:
        """Close the underlying file."""
        self._handle.close()

    def __enter__(self) -> BoundedLines:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def gzip_char_bound(path: Path) -> int:
    """Characters a gzipped text log of this size may inflate to."""
    return MAX_GZIP_RATIO * path.stat().st_size + GZIP_SLACK_CHARS


def capped_frames(frames: Iterable[Any], path: Path, limit: int, what: str) -> Iterator[Any]:
    """``frames``, stopped with a CorruptFileError once more than ``limit`` come out.

    A reader that yields more frames than its file has objects (or lines) is looping.

    Parameters
    ----------
    frames : iterable
        The reader's frames (messages, lines, …), passed through unchanged.
    path : Path
        The file being read, named in the error.
    limit : int
        Most frames the file can hold (its object or line count).
    what : str
        What ``limit`` counts (e.g. ``"objects"``), for the error message.

    Yields
    ------
    Any
        The frames of ``frames``, in order, up to ``limit`` of them.

    Raises
    ------
    CorruptFileError
        When frame ``limit + 1`` comes out.
    """
    for count, frame in enumerate(frames, start=1):
        if count > limit:
            raise CorruptFileError(str(path), f"frame {count}", f"more frames than {what}")
        yield frame
