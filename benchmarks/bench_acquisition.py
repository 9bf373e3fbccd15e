"""Read throughput of UFF 58b through ``epicycle.acquisition.read`` vs a plain numpy read.

The reference is ``np.fromfile`` of exactly the binary data blocks of the same file (offsets
found beforehand, not timed): the floor any UFF reader can reach. Printed: MB/s and samples/s
of both, and the ratio reference_time / epicycle_time (1.0 = as fast as numpy).
Uses the real 4-channel 3.2 kHz test-lab record when ``EPICYCLE_DATA`` is set, else a
generated 58b file.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from epicycle.acquisition import read, write
from epicycle.core import Channel, Recording

REAL = "formats/uff58/MPSTD#Set001_2024_10_08_10_27_07.uff"
REPEATS = 5


def _blocks(path: Path) -> list[tuple[int, int, str]]:
    """(offset, count, dtype) of every 58b binary block (data follow 13 header lines)."""
    data = path.read_bytes()
    out = []
    pos = data.find(b"    -1")
    while pos >= 0:
        lines = data[pos:].split(b"\n", 13)
        header = lines[1]
        if len(lines) > 13 and header[:7].strip() == b"58b":
            start = pos + sum(len(ln) + 1 for ln in lines[:13])
            n_bytes = int(header[31:43])
            dtype = "<f8" if int(lines[8][:10]) in (4, 6) else "<f4"
            out.append((start, n_bytes // np.dtype(dtype).itemsize, dtype))
            pos = start + n_bytes
        else:
            pos += 6
        pos = data.find(b"    -1", pos)
        if out and pos == out[-1][0] + out[-1][1] * np.dtype(out[-1][2]).itemsize:
            pos = data.find(b"    -1", pos + 6)  # the closing tag of that dataset
    return out


def _generated(folder: Path) -> Path:
    rng = np.random.default_rng(0)
    chans = [
        Channel(f"acc{k}", rng.normal(size=400_000), 25600.0, "acceleration", "m/s^2")
        for k in range(2)
    ]
    path = folder / "bench.uff"
    write(Recording(chans), path)
    return path


def _best(fn: object) -> float:
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t)
    return min(times)


def run(path: Path) -> dict[str, float]:
    """Timings and throughputs for one 58b file."""
    blocks = _blocks(path)
    n_samples = sum(count for _, count, _ in blocks)
    size_mb = path.stat().st_size / 1e6
    ref = _best(lambda: [np.fromfile(path, dtype=d, count=c, offset=o) for o, c, d in blocks])
    ours = _best(lambda: read(path))
    with_pyuff = _best(lambda: _pyuff_read(path))
    rec = read(path)
    first = next(iter(rec.channels.values()))
    o, c, d = blocks[0]
    assert np.array_equal(first.samples, np.fromfile(path, dtype=d, count=c, offset=o))
    return {
        "file_mb": size_mb,
        "samples": float(n_samples),
        "epicycle_mb_s": size_mb / ours,
        "numpy_mb_s": size_mb / ref,
        "epicycle_samples_s": n_samples / ours,
        "numpy_samples_s": n_samples / ref,
        "ratio": ref / ours,
        "pyuff_mb_s": size_mb / with_pyuff,
        "ratio_vs_pyuff": with_pyuff / ours,
    }


def _pyuff_read(path: Path) -> list[object]:
    """pyuff 2.5.8's own reader (struct-unpacked 58b blocks), the library alternative."""
    import pyuff

    sets = pyuff.UFF(str(path)).read_sets()
    return sets if isinstance(sets, list) else [sets]


def main() -> None:
    """Print the UFF58b read throughput and its ratio to np.fromfile."""
    data = os.environ.get("EPICYCLE_DATA")
    with tempfile.TemporaryDirectory() as tmp:
        real = Path(data) / REAL if data else None
        path = real if real is not None and real.is_file() else _generated(Path(tmp))
        r = run(path)
    print(f"UFF58b read of {path.name}: {r['file_mb']:.1f} MB, {r['samples']:.0f} samples")
    print(
        f"  epicycle.read : {r['epicycle_mb_s']:8.1f} MB/s  {r['epicycle_samples_s']:.3g} samples/s"
    )
    print(f"  np.fromfile   : {r['numpy_mb_s']:8.1f} MB/s  {r['numpy_samples_s']:.3g} samples/s")
    print(f"  pyuff.read_sets: {r['pyuff_mb_s']:7.1f} MB/s")
    print(f"  ratio numpy_time / epicycle_time = {r['ratio']:.3f}")
    print(f"  ratio pyuff_time / epicycle_time = {r['ratio_vs_pyuff']:.1f}")


if __name__ == "__main__":
    main()
