"""Third-party reader logging, routed through epicycle's loggers at a readable length.

npTDMS and asammdf attach their own console handlers at import, so whatever they log goes
to the terminal whatever the CLI's level — npTDMS logs the undecodable bytes of a damaged
property (30 kB of binary for one corrupt TDMS file), asammdf prints channel dumps to
stdout. While a file is read, :func:`routed_library_logs` takes the records of the reader
libraries (their own handlers detached, propagation stopped), and afterwards

* if the read succeeded, re-emits at most :data:`MAX_RECORDS` of them on the adapter's
  epicycle logger, at their level but no higher than WARNING, each shortened to
  :data:`MAX_CHARS` characters with control and binary characters escaped;
* if the read failed, re-emits them at DEBUG only: the error raised names the file and
  what is wrong, and the library's view of the same damage is noise to a user.

Text a library prints to stdout during the read (``capture_stdout``) is kept the same way
at DEBUG, so that ``--json -`` output stays valid JSON.
"""

from __future__ import annotations

import contextlib
import io
import logging
from collections.abc import Iterator

#: Loggers of the libraries behind the readers (children included).
LIBRARY_LOGGERS = (
    "nptdms",
    "asammdf",
    "can",
    "cantools",
    "canmatrix",
    "pyuff",
    "h5py",
    "mcap",
    "pyarrow",
    "scipy",
)
#: Records re-emitted per read; the rest are counted in one line.
MAX_RECORDS = 5
#: Characters kept of one record's message.
MAX_CHARS = 240


def shorten(text: str, limit: int = MAX_CHARS) -> str:
    """``text`` on one line, control/binary characters escaped, cut to ``limit`` characters."""
    clean = "".join(
        c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text
    )
    if len(clean) <= limit:
        return clean
    return f"{clean[:limit]}… ({len(text)} characters)"


class _Collector(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.NOTSET)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def _message(record: logging.LogRecord) -> str:
    try:
        return record.getMessage()
    except (TypeError, ValueError):  # a library's bad format string
        return str(record.msg)


def _library_loggers() -> list[logging.Logger]:
    names = [
        n
        for n in logging.root.manager.loggerDict
        if any(n == p or n.startswith(p + ".") for p in LIBRARY_LOGGERS)
    ]
    return [logging.getLogger(n) for n in sorted(set(names) | set(LIBRARY_LOGGERS))]


def _emit(target: logging.Logger, records: list[logging.LogRecord], failed: bool) -> None:
    shown = records[:MAX_RECORDS]
    for rec in shown:
        level = logging.DEBUG if failed else min(rec.levelno, logging.WARNING)
        target.log(level, "%s: %s", rec.name, shorten(_message(rec)))
    if len(records) > len(shown):
        level = logging.DEBUG if failed else max(r.levelno for r in records[len(shown) :])
        target.log(
            min(level, logging.WARNING),
            "%d more messages from the reader libraries",
            len(records) - len(shown),
        )


@contextlib.contextmanager
def routed_library_logs(target: logging.Logger, capture_stdout: bool = False) -> Iterator[None]:
    """Collect the reader libraries' log records (and stdout) while the body runs.

    Parameters
    ----------
    target : logging.Logger
        The epicycle logger the records are re-emitted on (the adapter's).
    capture_stdout : bool
        Also keep what is printed to ``sys.stdout`` (asammdf's debug dumps).
    """
    collector = _Collector()
    saved = []
    for lg in _library_loggers():
        saved.append((lg, lg.handlers[:], lg.propagate))
        top = lg.name in LIBRARY_LOGGERS
        # children keep propagating to their library's top logger (where an adapter may
        # listen, as the TDMS one does for truncation warnings); only the top one collects
        lg.handlers[:] = [collector] if top else []
        lg.propagate = not top
    printed = io.StringIO()
    failed = True
    try:
        with contextlib.redirect_stdout(printed) if capture_stdout else contextlib.nullcontext():
            yield
        failed = False
    finally:
        for lg, handlers, propagate in saved:
            lg.handlers[:] = handlers
            lg.propagate = propagate
        _emit(target, collector.records, failed)
        text = printed.getvalue()
        if text:
            target.debug("reader library printed %d characters: %s", len(text), shorten(text))
