"""Seeded mutation fuzzing of every file reader, each file read in a watched worker process.

Every mutated file must either read (and meet the adapter contract) or raise one of our
:class:`~epicycle.errors.AcquisitionError`; a read that takes longer than the per-file
bound is a *hang* (the worker is killed and restarted), a worker that dies is a *crash*,
any other exception an *escape*. What a read logs at WARNING and above is captured as the
CLI would print it, so that a library dumping kilobytes to the terminal is seen too.

Run by ``tests/acquisition/test_fuzz.py``; by hand, for the counts per family::

    EPICYCLE_DATA=/work/shared/data python -m tests.acquisition.fuzz --n 1000
"""

from __future__ import annotations

import argparse
import io
import json
import logging
import multiprocessing as mp
import os
import random
import resource
import struct
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

#: Seconds one read of one mutated file may take before it counts as a hang.
DEFAULT_TIMEOUT_S = 20.0
#: Time limit of an isolated (C-library) read inside the harness, seconds.
READ_TIMEOUT_S = 5.0
#: Address-space cap of the worker: a header announcing terabytes must fail, not swap.
WORKER_MEMORY_BYTES = 3 << 30
_CAN = "formats/can/python-can_testdata/"
_CAR = "formats/can/eldominio_vehicle_logs/"
_CSS = "formats/mdf4/css_electronics_canedge/"

#: Real seed files per family (relative to EPICYCLE_DATA) with the DBC their reader needs.
REAL_SEEDS: dict[str, tuple[tuple[str, str | None], ...]] = {
    "can": (
        (_CAN + "test_CanFdMessage64.blf", None),
        (_CAN + "issue_1905.blf", None),
        (_CAN + "test_CanErrorFrameExt.blf", None),
        (_CAN + "test_CanMessage.blf", None),
        (_CAN + "logfile.asc", None),
        (_CAN + "test_CanFdMessage64.asc", None),
        (_CAN + "test_CanMessage.asc.gz", None),
        (_CAN + "test_CanMessage_V2_1.trc", None),
        (_CAN + "test_CanMessage_V1_1.trc", None),
        (_CAR + "camaro_candump-2021-04-18_191854.log", None),
    ),
    "uff": (
        ("formats/uff58/binary8byte.uff", None),
        ("formats/uff58/time-history-not-all-columns-filled.uff", None),
        ("formats/uff58/dataset_milestone_in_header.uff", None),
        ("formats/uff58/non_ascii_header.uff", None),
    ),
    "tdms": (
        ("formats/tdms/raw_timestamps.tdms", None),
        ("formats/tdms/raw1.tdms", None),
        ("formats/tdms/Digital_Input.tdms", None),
        ("formats/tdms/big_endian.tdms", None),
    ),
    "mdf4": (
        ("formats/mdf4/asammdf_testdata/test_metadata.mf4", None),
        (
            _CSS + "data-processing__LOG__FCBF0606__00003482__00000001-60B621D9.MF4",
            _CSS + "data-processing__dbc_files__CSS-Electronics-SAE-J1939-DEMO.dbc",
        ),
    ),
    "mcap": (
        ("formats/mcap/talker.mcap", None),
        ("formats/mcap/test_bag_for_seek_0.mcap", None),
    ),
}
#: Families seeded (also) with files epicycle writes, by suffix.
WRITTEN_SEEDS: dict[str, tuple[str, ...]] = {
    "can": (".blf", ".asc"),
    "uff": (".uff",),
    "mat": (".mat",),
    "hdf5": (".h5",),
    "parquet": (".parquet",),
    "wav": (".wav",),
    "csv": (".csv", ".csv.gz"),
    "mcap": (".mcap",),
}
FAMILIES = ("can", "uff", "tdms", "mdf4", "mat", "hdf5", "parquet", "wav", "csv", "mcap")


@dataclass(frozen=True)
class Seed:
    """One pristine file: its name (suffix chooses the reader), bytes and DBC."""

    name: str
    data: bytes
    dbc: str | None = None


@dataclass
class Outcome:
    """Counts of one family's fuzzing run."""

    family: str
    counts: Counter[str] = field(default_factory=Counter)
    max_log_chars: int = 0
    max_seconds: float = 0.0
    examples: dict[str, list[str]] = field(default_factory=dict)

    def note(self, kind: str, detail: str) -> None:
        self.counts[kind] += 1
        # errors produced by the isolation of C-library readers (time limit, dead child)
        if kind == "error" and "did not finish reading within" in detail:
            self.counts["error_time_limit"] += 1
        if kind == "error" and "crashed on this file" in detail:
            self.counts["error_reader_crashed"] += 1
        if kind != "read" and len(self.examples.setdefault(kind, [])) < 5:
            self.examples[kind].append(detail)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "family": self.family,
            "mutations": sum(self.counts[k] for k in ("error", "read", "hang", "crash", "escape")),
            "clear_errors": self.counts["error"],
            "of_which_time_limit": self.counts["error_time_limit"],
            "of_which_reader_crashed": self.counts["error_reader_crashed"],
            "reads": self.counts["read"],
            "hangs": self.counts["hang"],
            "crashes": self.counts["crash"],
            "escapes": self.counts["escape"],
            "max_log_chars": self.max_log_chars,
            "max_seconds": round(self.max_seconds, 3),
            "examples": self.examples,
        }


# --------------------------------------------------------------------------- mutations

_INTERESTING = (0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0xFFFF, 0x7FFFFFFF, 0x80000000, 0xFFFFFFFF)


def mutate(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """One seeded mutation of ``data`` and a short description of it."""
    buf = bytearray(data)
    n = len(buf)
    kind = rng.choice(("flip", "zero", "int", "truncate", "duplicate", "delete", "int", "flip"))
    at = rng.randrange(n)
    if kind == "flip":
        for _ in range(rng.randint(1, 8)):
            buf[rng.randrange(n)] = rng.randrange(256)
    elif kind == "zero":
        size = rng.choice((1, 4, 16, 64, 256, 512))
        buf[at : at + size] = bytes(len(buf[at : at + size]))
    elif kind == "int":
        value = rng.choice(_INTERESTING)
        if rng.random() < 0.5:
            value = (value * rng.randint(1, 1 << 16)) & 0xFFFFFFFF
        word = struct.pack("<I" if rng.random() < 0.5 else ">I", value)
        buf[at : at + 4] = word[: len(buf[at : at + 4])]
    elif kind == "truncate":
        del buf[at:]
    elif kind == "duplicate":
        size = rng.randint(1, min(n, 4096))
        buf[at:at] = buf[at : at + size]
    else:
        del buf[at : at + rng.randint(1, min(n, 4096))]
    return bytes(buf), f"{kind}@{at}"


# --------------------------------------------------------------------------- worker


def _worker(conn: Connection) -> None:
    """Read files sent over ``conn``; answer (kind, detail, log characters)."""
    resource.setrlimit(resource.RLIMIT_AS, (WORKER_MEMORY_BYTES, WORKER_MEMORY_BYTES))
    # isolated C-library reads get a short limit here, well inside the harness's own
    os.environ["EPICYCLE_READ_TIMEOUT_S"] = str(READ_TIMEOUT_S)
    from epicycle.acquisition import ReadOptions, read
    from epicycle.errors import AcquisitionError

    from .conftest import check_invariants

    sink = io.StringIO()
    handler = logging.StreamHandler(sink)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(logging.WARNING)
    # libraries attach console handlers of their own (npTDMS, asammdf): count what every
    # stream handler would print, and what is printed to stdout, as the terminal would see
    shown = [0]
    emit = logging.StreamHandler.emit

    def counting_emit(self: logging.StreamHandler, record: logging.LogRecord) -> None:  # type: ignore[type-arg]
        shown[0] += len(self.format(record)) + 1
        if self is handler:
            emit(self, record)

    logging.StreamHandler.emit = counting_emit  # type: ignore[method-assign]
    printed = io.StringIO()
    sys.stdout = printed
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        path, dbc = job
        shown[0] = 0
        printed.seek(0)
        printed.truncate()
        try:
            rec = read(path, options=ReadOptions(dbc=dbc))
            check_invariants(rec)
            answer = ("read", "")
        except AcquisitionError as err:
            answer = ("error", f"{type(err).__name__}: {str(err)[:200]}")
        except BaseException as err:
            answer = ("escape", f"{type(err).__name__}: {str(err)[:300]}")
        conn.send((*answer, shown[0] + len(printed.getvalue())))


class Watched:
    """A worker process reading one file at a time, killed and restarted on a hang."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._ctx = mp.get_context("fork")
        self._start()

    def _start(self) -> None:
        self.conn, child = self._ctx.Pipe()
        self.proc = self._ctx.Process(target=_worker, args=(child,), daemon=True)
        self.proc.start()
        child.close()

    def read(self, path: str, dbc: str | None) -> tuple[str, str, int, float]:
        """(kind, detail, log characters, seconds) of reading ``path``."""
        t0 = time.perf_counter()
        self.conn.send((path, dbc))
        if not self.conn.poll(self.timeout_s):
            self.restart()
            return "hang", f"> {self.timeout_s} s", 0, time.perf_counter() - t0
        try:
            kind, detail, chars = self.conn.recv()
        except EOFError:
            code = self.proc.exitcode
            self.restart()
            return "crash", f"worker exit code {code}", 0, time.perf_counter() - t0
        return kind, detail, chars, time.perf_counter() - t0

    def restart(self) -> None:
        """Kill the worker (by its own pid) and start a fresh one."""
        self.proc.kill()
        self.proc.join()
        self.conn.close()
        self._start()

    def close(self) -> None:
        """Stop the worker."""
        self.conn.close()
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()


# --------------------------------------------------------------------------- seeds and runs


def written_seed(suffix: str) -> Seed:
    """A small file of ``suffix`` written by epicycle (DAQ frames for CAN logs)."""
    from epicycle.acquisition import write

    from .conftest import WRITABLE, make_recording

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"written{suffix}"
        if suffix in (".blf", ".asc"):
            from tests.acquisition.can import daq_recording

            write(daq_recording(n_samples=600, n_channels=2), path)
        elif suffix == ".mcap":
            write(make_recording(), path)
        else:
            fmt = next(f for f in WRITABLE if f.suffix == suffix)
            write(make_recording(multi_rate=fmt.multi_rate, gaps=fmt.keeps_gaps), path)
        return Seed(path.name, path.read_bytes())


def seeds(family: str, data_dir: Path | None) -> list[Seed]:
    """Pristine files of ``family``: real samples (when ``data_dir``) and written ones."""
    out = [written_seed(s) for s in WRITTEN_SEEDS.get(family, ())]
    if data_dir is not None:
        for rel, dbc in REAL_SEEDS.get(family, ()):
            path = data_dir / rel
            out.append(Seed(path.name, path.read_bytes(), str(data_dir / dbc) if dbc else None))
    return out


def fuzz_family(
    family: str,
    n: int,
    *,
    data_dir: Path | None,
    seed: int = 0,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    progress: Callable[[int], None] | None = None,
    keep: Path | None = None,
) -> Outcome:
    """Read ``n`` seeded mutations of the family's seed files; count what happened.

    Files that hang, crash or escape are kept in ``keep`` when given.
    """
    pristine = seeds(family, data_dir)
    outcome = Outcome(family)
    if not pristine:
        return outcome
    rng = random.Random(f"{family}:{seed}")
    worker = Watched(timeout_s)
    try:
        with tempfile.TemporaryDirectory(prefix=f"fuzz-{family}-") as tmp:
            for i in range(n):
                src = pristine[i % len(pristine)]
                data, how = mutate(src.data, rng)
                path = Path(tmp) / f"m{i % 2}_{src.name}"
                path.write_bytes(data)
                kind, detail, chars, seconds = worker.read(str(path), src.dbc)
                outcome.note(kind, f"{src.name} {how}: {detail}")
                if keep is not None and kind in ("hang", "crash", "escape"):
                    keep.mkdir(parents=True, exist_ok=True)
                    (keep / f"{family}-{i}-{kind}-{src.name}").write_bytes(data)
                outcome.max_log_chars = max(outcome.max_log_chars, chars)
                outcome.max_seconds = max(outcome.max_seconds, seconds)
                if progress is not None:
                    progress(i)
    finally:
        worker.close()
    return outcome


def main() -> None:
    """Fuzz the families given on the command line and print the counts as JSON lines."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("families", nargs="*", default=list(FAMILIES))
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout-s", type=float, default=DEFAULT_TIMEOUT_S)
    parser.add_argument("--keep", type=Path, help="folder for files that hang/crash/escape")
    args = parser.parse_args()
    env = os.environ.get("EPICYCLE_DATA")
    data_dir = Path(env) if env else None
    for family in args.families:
        t0 = time.perf_counter()
        out = fuzz_family(
            family,
            args.n,
            data_dir=data_dir,
            seed=args.seed,
            timeout_s=args.timeout_s,
            keep=args.keep,
        )
        summary = out.as_dict() | {"wall_s": round(time.perf_counter() - t0, 1)}
        print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()
