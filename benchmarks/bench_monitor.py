"""``epicycle monitor`` throughput and decision latency (issue 14).

Scenario: the study's bench at a constant 1498.5 rpm sun speed (planet-3 spall from half-way),
4 accelerometers at 25.6 kHz plus the 130-ppr carrier tacho, written to an epicycle MCAP file
and replayed through the whole daemon (source thread → processing → SQLite store with
checkpoints → JSONL publisher), as ``epicycle monitor --source replay://FILE?rate=0`` does.

* Throughput: stream seconds per wall second after the first block (target ≥ 20× real time;
  the reference is the recording's own duration), and, measured in the same run, the ratio to
  the bare :class:`~epicycle.pipeline.streaming.IndicatorStream` over the same blocks' primary
  accelerometer and tacho (the daemon's overhead: reading and decoding the file in its own
  thread, sensor checks of all four accelerometers and the tacho, rules, one SQLite
  transaction with a checkpoint per window, the JSONL publisher).
* Latency: wall time from the source handing over the block that completes a window to that
  window's decision being committed, in a paced replay (rate 4, so the queue does not back
  up), p50 and p99 (target p99 ≤ 200 ms). Stream-time delay of the windowing itself (up to one
  tracking segment plus its margin, 5 s) is printed separately.

Run: ``OMP_NUM_THREADS=1 python -m benchmarks bench_monitor``.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from epicycle.acquisition.mcap_io import BlockWriter, iter_blocks
from epicycle.apps.monitor import MonitorOptions, run_monitor
from epicycle.config import load_config
from epicycle.core import Channel, Recording
from epicycle.pipeline.streaming import IndicatorStream, StreamSettings

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "cantabria_b2b.toml"
FS_HZ = 25600.0
N_ACCEL = 4
CARRIER_HZ = 4.9333  # sun 1498.5 rpm
RULES = """schema_version = 1
[[rules]]
name = "planet-fault"
component = "planet"
indicators = ["planet*_fault_db"]
health_indicator = false
alert = 4.0
alert_off = 2.0
alarm = 8.0
alarm_off = 5.0
persistence = { k = 2, n = 3 }
"""


def _chunk(
    t0_s: float, duration_s: float, fault_from_s: float, rng: np.random.Generator
) -> Recording:
    """Planet-pass-modulated mesh of the bench's 3 planets, a planet-3 spall, 4 sensors."""
    n = round(duration_s * FS_HZ)
    t = (round(t0_s * FS_HZ) + np.arange(n)) / FS_HZ
    theta = CARRIER_HZ * t + 0.2 / 130
    m, zp = 65, 24
    x = np.zeros(n)
    for k, alpha in enumerate((60.0, 180.0, 300.0)):
        a = alpha / 360.0
        d = np.mod(theta - (90.0 / 360 - a) + 0.5, 1.0) - 0.5
        lobe = np.where(np.abs(d) < 1 / 3, np.cos(1.5 * np.pi * d) ** 2, 0.0) + 0.1
        p = m * (theta + a)
        part = np.cos(2 * np.pi * p) + 0.4 * np.cos(4 * np.pi * p + 0.3)
        if k == 2:
            spall = 3.0 * np.exp(-(((np.mod(p - 5.0 + zp / 2, zp) - zp / 2) / 0.12) ** 2))
            part += np.where(t >= fault_from_s, spall, 0.0)
        x += lobe * part
    tacho = 2.5 * (1.0 + np.tanh(3.0 * np.cos(2 * np.pi * 130 * theta)))
    first = t[0] if n else t0_s
    chans = [
        Channel("acc_ring", x + 0.3 * rng.standard_normal(n), FS_HZ, "acceleration", "m/s^2", first)
    ]
    chans += [
        Channel(
            f"acc{k}", 0.5 * x + 0.3 * rng.standard_normal(n), FS_HZ, "acceleration", "m/s^2", first
        )
        for k in range(1, N_ACCEL)
    ]
    chans.append(Channel("tacho", tacho, FS_HZ, "tacho", "V", first))
    return Recording(chans, source="bench_monitor")


def write_stream(path: Path, duration_s: float, block: int = 4096) -> None:
    """The scenario as an MCAP file of ``block``-sample blocks (written 10 s at a time)."""
    rng = np.random.default_rng(0)
    writer = None
    seq, t = 0, 0.0
    while t < duration_s - 1e-9:
        rec = _chunk(t, min(10.0, duration_s - t), duration_s / 2, rng)
        i0, n = round(t * FS_HZ), rec["acc_ring"].n_samples
        for a in range(0, n, block):
            b = min(a + block, n)
            piece = Recording(
                [
                    Channel(c.name, c.samples[a:b], FS_HZ, c.quantity, c.unit, (i0 + a) / FS_HZ)
                    for c in rec.channels.values()
                ]
            )
            if writer is None:
                writer = BlockWriter(path, piece, block_s=block / FS_HZ)
            writer.write_block(piece, seq)
            seq += 1
        t += 10.0
    assert writer is not None
    writer.close()


def _bare(path: Path) -> float:
    """Throughput (× real time) of the bare IndicatorStream over the same blocks."""
    cfg = load_config(CONFIG)
    # the channels the daemon's indicator stream reads (the others are only sensor-checked)
    blocks = [b.select(["acc_ring", "tacho"]) for b in iter_blocks(path)]
    stream = IndicatorStream(cfg, StreamSettings(24))
    started = time.perf_counter()
    warm_end = 0.0
    for i, b in enumerate(blocks):
        stream.push(b)
        if i == 0:
            started, warm_end = time.perf_counter(), b.duration_s
    stream.flush()
    return (blocks[-1].duration_s - warm_end) / (time.perf_counter() - started)


def _config(folder: Path) -> Path:
    """The bench config with all four accelerometers configured (each one sensor-checked)."""
    text = CONFIG.read_text(encoding="utf-8")
    extra = "".join(
        f'\n[[sensors]]\nchannel = "acc{k}"\nangle_deg = {90 + 90 * k}\nlocation = "ring"\n'
        for k in range(1, N_ACCEL)
    )
    head, sep, tail = text.partition("\n[operating]")
    path = folder / "bench4.toml"
    path.write_text(head + extra + sep + tail, encoding="utf-8")
    return path


def main() -> None:
    """Print throughput, overhead ratio and latency; the last line is the summary."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        config = _config(folder)
        rules = folder / "rules.toml"
        rules.write_text(RULES)
        long = folder / "long.mcap"
        write_stream(long, 120.0)
        fast = run_monitor(
            MonitorOptions(
                source=f"replay://{long}?rate=0",
                config=config,
                events=folder / "a.db",
                rules=rules,
                install_signals=False,
            )
        )
        bare = _bare(long)
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        print(
            f"daemon: {fast.stream_s:.0f} s of stream, {fast.windows} windows, "
            f"{fast.sustained_x:.1f}x real time sustained "
            f"({fast.elapsed_s:.1f} s wall with start-up)"
        )
        print(
            f"bare IndicatorStream: {bare:.1f}x real time; daemon / bare throughput ratio "
            f"{fast.sustained_x / bare:.2f}"
        )
        short = folder / "short.mcap"
        write_stream(short, 60.0)
        paced = run_monitor(
            MonitorOptions(
                source=f"replay://{short}?rate=4",
                config=config,
                events=folder / "b.db",
                rules=rules,
                install_signals=False,
            )
        )
        lat_ms = 1e3 * np.asarray(paced.latencies_s)
        p50, p99 = np.percentile(lat_ms, [50, 99])
        print(
            f"paced replay (rate 4): {lat_ms.size} decisions, latency max {lat_ms.max():.1f} ms; "
            f"windowing delay in stream time ≤ one 4 s tracking segment + 1 s margin"
        )
        print(
            f"monitor: {fast.sustained_x:.1f}× real time ({N_ACCEL} channels at 25.6 kHz), "
            f"decision latency p50 {p50:.1f} ms p99 {p99:.1f} ms"
        )


if __name__ == "__main__":
    main()
