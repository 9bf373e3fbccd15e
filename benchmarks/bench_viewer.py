"""Viewer back-pressure: the monitor keeps its throughput with ``--view`` and no viewer (issue 16).

Scenario: the realistic live case. The whole daemon (``epicycle monitor``) replays the bench
stream of :mod:`benchmarks.bench_monitor` (4 accelerometers at 25.6 kHz + the carrier tacho,
60 s) as fast as it can (``replay://FILE?rate=0``), with the live view of ``--view URL``
attached to its drop-counting consumer queue: the view keeps the latest 4 s, reduces the
blocks to min/max waveform rows 32 blocks at a time, sends them and the windows' trends once a
second and, at most once a second and at most 5 % of the time, order-tracks the latest
snapshot into the order × rpm and order × time maps, the spectrogram, the spectrum and the
averages, and hands them to the rerun thread — connected to a gRPC address where no viewer
listens (rerun 0.41's ``log()`` blocks once its buffer is full). The reference is the same
daemon without a viewer, measured in the same run, alternating runs (median of ``ROUNDS``).
Target: ratio ≥ 0.9; drops are counted and printed, processing never waits. Beside it, the
ratio of the process CPU seconds of the same work (bare / with the view: all threads, rerun's
own included), which a loaded machine disturbs less than wall-clock throughput.
A paced replay (rate 4, as bench_monitor's latency) with and without the absent viewer gives
the decision latency p50/p99 beside it, where the view does tick about once a second.

Run: ``OMP_NUM_THREADS=1 python -m benchmarks bench_viewer``.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.bench_monitor import RULES, _config, write_stream
from epicycle.apps.monitor import MonitorOptions, run_monitor
from epicycle.apps.viewer.stream import start_live_view
from epicycle.config import load_config

DURATION_S = 120.0
ROUNDS = 5
PACED_S = 40.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class _Run:
    """One daemon run and the CPU seconds of every thread of the process during it."""

    summary: Any
    cpu_s: float


def _run(
    stream: Path, config: Path, rules: Path, db: Path, consumers: list[Any], rate: float = 0.0
) -> _Run:
    cpu0 = time.process_time()
    run = run_monitor(
        MonitorOptions(
            source=f"replay://{stream}?rate={rate:g}",
            config=config,
            events=db,
            rules=rules,
            install_signals=False,
            consumers=consumers,
        )
    )
    return _Run(run, time.process_time() - cpu0)


def main() -> None:
    """Print the daemon's throughput with an absent viewer against without one."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        config = _config(folder)
        rules = folder / "rules.toml"
        rules.write_text(RULES)
        stream = folder / "stream.mcap"
        write_stream(stream, DURATION_S)
        cfg = load_config(config)
        short = folder / "short.mcap"
        write_stream(short, PACED_S)
        # imports and compiled kernels load in the first run of each kind: not in round 0
        for fed_view in (False, True):
            session = start_live_view(cfg, connect=f"rerun+http://127.0.0.1:{_free_port()}/proxy")
            _run(short, config, rules, folder / f"warm{fed_view}.db", [session.queue] * fed_view)
            session.close()
        bare, fed, sessions = [], [], []
        for i in range(ROUNDS):
            bare.append(_run(stream, config, rules, folder / f"bare{i}.db", []))
            url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
            session = start_live_view(cfg, connect=url)
            fed.append(_run(stream, config, rules, folder / f"view{i}.db", [session.queue]))
            reached = session.close()
            sessions.append((session, reached))
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        for i, (b, f, (s, reached)) in enumerate(zip(bare, fed, sessions, strict=True)):
            bs, fs = b.summary, f.summary
            print(
                f"round {i}: bare {bs.sustained_x:5.1f}x {b.cpu_s:.2f} s CPU, absent viewer "
                f"{fs.sustained_x:5.1f}x {f.cpu_s:.2f} s CPU ({fs.windows} windows = "
                f"{bs.windows}); "
                f"view: {s.summary()}" + ("" if not reached else " (a viewer answered?)")
            )
        lat = {}
        for name in ("bare", "viewed"):
            session = start_live_view(cfg, connect=f"rerun+http://127.0.0.1:{_free_port()}/proxy")
            queues = [session.queue] if name == "viewed" else []
            run = _run(short, config, rules, folder / f"paced_{name}.db", queues, rate=4.0)
            session.close()
            lat[name] = np.percentile(1e3 * np.asarray(run.summary.latencies_s), [50, 99])
            if name == "viewed":
                print(f"paced (rate 4) view: {session.summary()}")
        print(
            f"paced decision latency p50/p99: without viewer {lat['bare'][0]:.1f}/"
            f"{lat['bare'][1]:.1f} ms, with an absent viewer {lat['viewed'][0]:.1f}/"
            f"{lat['viewed'][1]:.1f} ms"
        )
        ratios = [
            f.summary.sustained_x / b.summary.sustained_x for b, f in zip(bare, fed, strict=True)
        ]
        ratio = float(np.median(ratios))
        cpu = float(np.median([b.cpu_s / f.cpu_s for b, f in zip(bare, fed, strict=True)]))
        print(
            f"viewer: monitor throughput with --view and no viewer / without --view "
            f"{ratio:.3f} (median of {ROUNDS}; target >= 0.9); process CPU without / with "
            f"{cpu:.3f}"
        )


if __name__ == "__main__":
    main()
