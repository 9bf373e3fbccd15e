"""Viewer back-pressure: a producer feeding an absent viewer keeps its throughput (issue 16).

Scenario: a producer computes one order-map frame per step (a 65 536-point windowed FFT of a
noisy mesh signal, the map's cost per frame) and hands the viewer a 200 × 1200 uint16
order-map image, a spectrum curve, a speed row and an event per step, through the
non-lossless :class:`~epicycle.apps.viewer.updates.UpdateQueue`, to a
:class:`~epicycle.apps.viewer.rerun_sink.RerunSink` connected to a gRPC address where no
viewer listens (rerun 0.41's ``log()`` blocks once its buffer is full). The reference is the
same producer without a viewer, measured in the same run. Target: ratio ≥ 0.9; drops are
counted, the producer never waits.

Run: ``OMP_NUM_THREADS=1 python -m benchmarks bench_viewer``.
"""

from __future__ import annotations

import socket
import time

import numpy as np

from epicycle.apps.viewer.rerun_sink import RerunSink
from epicycle.apps.viewer.updates import Curve, Event, MapImage, Series, Stamp, UpdateQueue

STEPS = 300
N_FFT = 1 << 16
ROWS, COLS = 200, 1200


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _produce(queue: UpdateQueue | None, rng: np.random.Generator) -> float:
    t = np.arange(N_FFT) / N_FFT
    win = np.hanning(N_FFT)
    image = np.zeros((ROWS, COLS), dtype=np.uint16)
    orders = np.arange(COLS, dtype=np.float64) * 0.25
    t0 = time.perf_counter()
    for i in range(STEPS):
        x = np.cos(2 * np.pi * 65 * 64 * t) + 0.3 * rng.standard_normal(N_FFT)
        spec = np.abs(np.fft.rfft(x * win))[:COLS]
        db = 20 * np.log10(spec / spec.max() + 1e-6)
        image[i % ROWS] = (1 + (np.clip(db, -60, 0) + 60) * 1000).astype(np.uint16)
        if queue is not None:
            stamp = Stamp(float(i), i * 1000)
            queue.put(MapImage("/orders/map", stamp, image.copy(), 1000.0))
            queue.put(Curve("/orders/spectrum", stamp, orders, -db))
            queue.put(Series("/speed/rpm", (stamp,), np.array([1500.0])))
            queue.put(Event("/events", stamp, f"frame {i}", "INFO"))
    return STEPS / (time.perf_counter() - t0)


def main() -> None:
    """Print producer throughput with an absent viewer against the bare producer."""
    rng = np.random.default_rng(1)
    _produce(None, rng)  # warm-up
    bare = _produce(None, rng)
    queue = UpdateQueue(maxsize=256)
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    sink = RerunSink(queue, connect=url)
    fed = _produce(queue, rng)
    sink.close(timeout_s=2.0)
    print(f"bare producer        {bare:8.1f} frames/s")
    print(f"absent viewer        {fed:8.1f} frames/s  ratio {fed / bare:.3f} (target >= 0.9)")
    print(
        f"sent {sink.logged} updates, dropped {queue.drops.heavy} heavy (superseded) "
        f"and {queue.drops.light} light (queue full) of {4 * STEPS}"
    )


if __name__ == "__main__":
    main()
