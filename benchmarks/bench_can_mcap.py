"""CAN and MCAP acquisition throughput, each against a reference measured in the same run.

* MCAP read (``mcap_io.read``) vs a plain numpy reference (``np.frombuffer`` over the same
  float32 bytes read from a raw file): MB/s, samples/s and the ratio.
* BLF replay as fast as possible (``replay://FILE?rate=0``: python-can BLF reader + the
  incremental DAQ decoder) for 4 channels at 25.6 kHz, as a multiple of real time
  (target ≥ 20×), and the numpy 24-bit kernel vs per-frame cantools decoding.

Run: ``python -m benchmarks bench_can_mcap``.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from epicycle.acquisition import can_log, dbc, mcap_io, streams
from epicycle.acquisition.base import ReadOptions
from epicycle.core import Channel, Recording

FS_HZ = 25600.0
N_CHANNELS = 4


def _best_of(fn: Callable[[], object], repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        started = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - started)
    return best


def _recording(duration_s: float, seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    n = int(duration_s * FS_HZ)
    q = 2.0**-17 * dbc.STANDARD_GRAVITY_M_PER_S2
    chans = [
        Channel(f"acc{k}", np.round(rng.normal(0, 20.0, n) / q) * q, FS_HZ, "acceleration", "m/s^2")
        for k in range(N_CHANNELS)
    ]
    t = np.arange(n) / FS_HZ
    chans.append(Channel("tacho", 5.0 * (np.sin(2 * np.pi * 50.0 * t) > 0), FS_HZ, "tacho", "V"))
    return Recording(chans)


def bench_mcap(folder: Path, duration_s: float = 60.0) -> None:
    rec = _recording(duration_s).select([f"acc{k}" for k in range(N_CHANNELS)])
    path = folder / "bench.mcap"
    mcap_io.write(rec, path)
    raw = folder / "bench.f32"
    raw.write_bytes(np.stack([c.samples for c in rec.channels.values()]).astype("<f4").tobytes())
    n_samples = N_CHANNELS * rec["acc0"].n_samples
    mbytes = 4 * n_samples / 1e6
    t_mcap = _best_of(lambda: mcap_io.read(path, ReadOptions()))
    t_ref = _best_of(lambda: np.frombuffer(raw.read_bytes(), "<f4").astype(np.float64))
    print(
        f"MCAP read   : {mbytes / t_mcap:8.1f} MB/s  {n_samples / t_mcap / 1e6:7.2f} Msamples/s"
        f"  ({mbytes:.1f} MB, file {path.stat().st_size / 1e6:.1f} MB)"
    )
    print(f"numpy ref   : {mbytes / t_ref:8.1f} MB/s  {n_samples / t_ref / 1e6:7.2f} Msamples/s")
    print(f"ratio MCAP / numpy reference throughput: {t_ref / t_mcap:.3f}")


def bench_blf(folder: Path, duration_s: float = 10.0) -> None:
    rec = _recording(duration_s, seed=1)
    path = folder / "bench.blf"
    can_log.write(rec, path)
    n_frames = sum(1 for _ in can_log.iter_frames(path))

    def replay() -> None:
        with streams.open_replay(f"replay://{path}?rate=0&block=4096") as source:
            for _ in source:
                pass

    t_replay = _best_of(replay, repeat=2)
    t_read = _best_of(lambda: sum(1 for _ in can_log.iter_frames(path)), repeat=2)
    print(
        f"BLF replay  : {duration_s:.0f} s of {N_CHANNELS} ch × {FS_HZ:.0f} Hz "
        f"({n_frames} frames) decoded in {t_replay:.3f} s"
    )
    print(f"real-time multiple (target >= 20): {duration_s / t_replay:.1f}x")
    print(
        f"python-can BLF parsing alone: {duration_s / t_read:.1f}x real time "
        f"({t_read / t_replay:.0%} of the replay time)"
    )
    bench_kernel()


def bench_kernel(n_frames: int = 4000) -> None:
    layout = dbc.load_layout()
    rng = np.random.default_rng(2)
    counts = rng.integers(-(1 << 23), 1 << 23, size=(n_frames, dbc.SAMPLES_PER_FRAME))
    payloads = dbc.encode_accel_payloads(counts, 0)
    rows = [p.tobytes() for p in payloads]
    t_numpy = _best_of(lambda: dbc.decode_accel_payloads(payloads))
    t_cantools = _best_of(
        lambda: [dbc.decode_accel_cantools(layout, 0x200, r) for r in rows], repeat=1
    )
    print(
        f"24-bit kernel: numpy {n_frames / t_numpy / 1e6:.2f} Mframes/s, cantools "
        f"{n_frames / t_cantools / 1e3:.1f} kframes/s; ratio numpy/cantools: "
        f"{t_cantools / t_numpy:.0f}x"
    )


def main() -> None:
    """Print the MCAP and BLF throughput ratios."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        bench_mcap(folder)
        bench_blf(folder)


if __name__ == "__main__":
    main()
