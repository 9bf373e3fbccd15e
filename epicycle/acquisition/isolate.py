"""Run a C-library reader in a forked child with a time limit: no crash, no hang.

h5py (libhdf5) and asammdf (its C record extractor) parse in C, where a damaged file can
loop forever (libhdf5 reading an attribute of a corrupted object header, found by fuzzing)
or corrupt the heap and abort the interpreter (asammdf's VLSD ``extract`` trusting offsets).
Neither can be interrupted or caught from Python. :func:`read_isolated` forks, reads in the
child and ships the recording back through a pipe; a child that does not answer within the
time limit is killed, a child that dies is reported, and both become a
:class:`~epicycle.errors.CorruptFileError` naming the file.

The recording comes back as a JSON header plus raw float64 sample buffers (no pickle: the
parent never unpickles anything derived from a user's file). Log records of the child are
sent along and re-emitted in the parent, so the usual routing applies. ``os.fork`` is used
directly, not ``multiprocessing``, so that it also works inside pool and Dask workers
(daemonic processes may not start multiprocessing children).
"""

from __future__ import annotations

import datetime as dt
import faulthandler
import json
import logging
import os
import select
import signal
import struct
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from epicycle.core import Channel, Recording, SensorInfo
from epicycle.errors import AcquisitionError, CorruptFileError, EpicycleError

log = logging.getLogger(__name__)

#: Seconds any read may take, plus :data:`SECONDS_PER_MB` per MB of file (a busy machine).
BASE_TIMEOUT_S = 120.0
SECONDS_PER_MB = 2.0
#: Environment variable overriding the whole time limit, seconds.
TIMEOUT_ENV = "EPICYCLE_READ_TIMEOUT_S"
#: Environment variable that turns isolation off (``0``), e.g. under a debugger.
ISOLATION_ENV = "EPICYCLE_READ_ISOLATION"
_LEN = struct.Struct("<Q")


def isolation_available() -> bool:
    """Whether reads can be isolated here (``os.fork`` exists and it is not turned off)."""
    return hasattr(os, "fork") and os.environ.get(ISOLATION_ENV, "1") != "0"


def timeout_for(path: Path) -> float:
    """Time limit of reading ``path``: the environment's, else base + per-MB allowance, s."""
    env = os.environ.get(TIMEOUT_ENV)
    if env:
        return float(env)
    return BASE_TIMEOUT_S + SECONDS_PER_MB * path.stat().st_size / 1e6


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.NOTSET)
        self.items: list[tuple[str, int, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        try:
            msg = record.getMessage()
        except (TypeError, ValueError):
            msg = str(record.msg)
        self.items.append((record.name, record.levelno, msg[:4000]))


def _encode(rec: Recording) -> tuple[dict[str, Any], list[bytes]]:
    chans = list(rec.channels.values())
    head = {
        "channels": [
            {
                "name": c.name,
                "fs_hz": c.fs_hz,
                "quantity": c.quantity,
                "unit": c.unit,
                "t0_s": c.t0_s,
                "sensor": asdict(c.sensor) if c.sensor is not None else None,
                "gaps": [list(g) for g in c.gaps],
                "n": int(c.samples.size),
            }
            for c in chans
        ],
        "start_time": rec.start_time.isoformat() if rec.start_time is not None else None,
        "source": rec.source,
        "metadata": json.loads(json.dumps(dict(rec.metadata), default=str)),
        "history": list(rec.history),
    }
    return head, [np.ascontiguousarray(c.samples, dtype="<f8").tobytes() for c in chans]


def _decode(head: dict[str, Any], payload: bytes) -> Recording:
    channels, pos = [], 0
    for spec in head["channels"]:
        n = int(spec["n"]) * 8
        samples = np.frombuffer(payload, dtype="<f8", count=n // 8, offset=pos).astype(np.float64)
        pos += n
        sensor = SensorInfo(**spec["sensor"]) if spec["sensor"] is not None else None
        channels.append(
            Channel(
                spec["name"],
                samples,
                spec["fs_hz"],
                spec["quantity"],
                spec["unit"],
                spec["t0_s"],
                sensor,
                tuple((int(a), int(b)) for a, b in spec["gaps"]),
            )
        )
    start = head["start_time"]
    return Recording(
        channels,
        dt.datetime.fromisoformat(start) if start else None,
        head["source"],
        head["metadata"],
        head["history"],
    )


def _collect(fd: int, pid: int, limit_s: float, path: Path, what: str) -> bytes:
    chunks: list[bytes] = []
    deadline = time.monotonic() + limit_s
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            os.kill(pid, signal.SIGKILL)
            raise CorruptFileError(
                str(path),
                None,
                f"{what} did not finish reading within {limit_s:.0f} s: the file is damaged "
                f"(or larger than the limit allows: set {TIMEOUT_ENV})",
            )
        ready, _, _ = select.select([fd], [], [], min(left, 1.0))
        if ready:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                return b"".join(chunks)
            chunks.append(chunk)


def read_isolated(
    func: Callable[[], Recording], path: Path, what: str, timeout_s: float | None = None
) -> Recording:
    """``func()`` (a read of ``path``) run in a forked child within a time limit.

    Parameters
    ----------
    func : callable
        Reads the file and returns the recording (runs in the child).
    path : Path
        The file, for messages and the default time limit (:func:`timeout_for`).
    what : str
        The library, for messages (``"asammdf"``).
    timeout_s : float, optional
        Time limit, seconds.

    Raises
    ------
    CorruptFileError
        The child hit the time limit or died (signal), or the reader raised it.
    AcquisitionError
        The reader raised another epicycle error (same message).
    """
    limit = timeout_for(path) if timeout_s is None else timeout_s
    rfd, wfd = os.pipe()
    with warnings.catch_warnings():
        # Python >= 3.12 warns when forking a process that runs threads (a lock held by
        # another thread would deadlock the child): here the time limit ends that case too
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # pragma: no cover - the child's coverage is not collected
        os.close(rfd)
        code = 0
        try:
            _run_child(wfd, func)
        except BaseException:
            code = 1
        os._exit(code)
    os.close(wfd)
    try:
        raw = _collect(rfd, pid, limit, path, what)
    finally:
        os.close(rfd)
        _, status = os.waitpid(pid, 0)
    if len(raw) < _LEN.size:
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        why = f"signal {signal.Signals(sig).name}" if sig else f"exit {os.WEXITSTATUS(status)}"
        raise CorruptFileError(str(path), None, f"{what} crashed on this file ({why})")
    (n,) = _LEN.unpack_from(raw)
    head = json.loads(raw[_LEN.size : _LEN.size + n])
    for name, level, msg in head.get("logs", []):
        logging.getLogger(name).log(level, "%s", msg)
    if not head["ok"]:
        if head.get("corrupt"):
            raise CorruptFileError(head["path"], head["offset"], head["reason"])
        if head.get("epicycle"):
            raise AcquisitionError(head["message"])
        raise CorruptFileError(str(path), None, f"{what} failed: {head['type']}: {head['message']}")
    return _decode(head, raw[_LEN.size + n :])


def _run_child(fd: int, func: Callable[[], Recording]) -> None:
    # what the C library or glibc writes to stderr on a crash is replaced by our message
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    faulthandler.disable()  # its traceback dump would go to a stream of the parent's
    records = _Records()
    logging.getLogger().handlers[:] = [records]
    for lg in list(logging.root.manager.loggerDict.values()):
        if isinstance(lg, logging.Logger):
            lg.handlers[:] = []
            lg.propagate = True
    buffers: list[bytes] = []
    head: dict[str, Any]
    try:
        meta, buffers = _encode(func())
        head = {"ok": True, **meta}
    except BaseException as err:
        head = {"ok": False, "type": type(err).__name__, "message": str(err)}
        head["epicycle"] = isinstance(err, EpicycleError)
        head["corrupt"] = isinstance(err, CorruptFileError)
        if isinstance(err, CorruptFileError):
            head.update(path=err.path, offset=err.offset, reason=err.reason)
    head["logs"] = records.items
    text = json.dumps(head, default=str).encode()
    with os.fdopen(fd, "wb") as out:
        out.write(_LEN.pack(len(text)))
        out.write(text)
        for buf in buffers:
            out.write(buf)
