"""Full diagnostic chain throughput: speed → resample → TSA/planet separation → indicators → map.

Scenario (issue 4): a 60 s run-up of the study's bench (sun 150 → 1500 rpm, carrier tacho with
130 pulses per revolution, ring fixed, planets at 60/180/300°, sensor at 90°), one ring
accelerometer at 25.6 kHz. Target: ≥ 500× real time on one core. The reference is the
recording's own duration (real time) measured in the same run; the planet-separation kernel is
also timed against the obviously-correct per-sample loop of the tests on a short piece.

Each stage is timed as the smallest CPU time of :data:`REPEATS` calls, every call of the
order tracking on a fresh ``SpeedProfile`` (so the cached inverse interpolator is paid once per
pass, as in one run of the chain); the 1-minute load average is printed next to the numbers.

Run: ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python -m benchmarks
bench_pipeline``.
"""

from __future__ import annotations

import importlib.util
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from epicycle.config import load_config
from epicycle.core import AngleSignal, Channel, Recording, SpeedProfile
from epicycle.kinematics import GearTrain

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "cantabria_b2b.toml"
DURATION_S = 60.0
FS_HZ = 25600.0
TARGET = 500.0


def run_up_recording(seed: int = 0) -> Recording:
    """Ring-sensor signal of a linear run-up: planet-pass-modulated mesh, a planet-2 spall."""
    cfg = load_config(CONFIG)
    train = GearTrain.from_config(cfg)
    ratio = abs(train.ratio("carrier"))
    t = np.arange(round(DURATION_S * FS_HZ)) / FS_HZ
    f0, f1 = 150.0 / 60 * ratio, 1500.0 / 60 * ratio  # carrier rev/s
    theta = f0 * t + 0.5 * (f1 - f0) / DURATION_S * t**2 + 0.2 / 130
    m, zp = 65, 24
    x = np.zeros(t.size)
    for n, alpha in enumerate((60.0, 180.0, 300.0)):
        a = alpha / 360.0
        d = np.mod(theta - (90.0 / 360 - a) + 0.5, 1.0) - 0.5
        lobe = np.where(np.abs(d) < 1 / 3, np.cos(1.5 * np.pi * d) ** 2, 0.0) + 0.1
        p = m * (theta + a)
        part = np.cos(2 * np.pi * p)
        if n == 1:
            part += 2.0 * np.exp(-(((np.mod(p - 5.0 + zp / 2, zp) - zp / 2) / 0.2) ** 2))
        x += lobe * part * (0.2 + (t / DURATION_S) ** 2)
    x += 0.3 * np.random.default_rng(seed).standard_normal(t.size)
    tacho = 2.5 * (1.0 + np.tanh(3.0 * np.cos(2 * np.pi * 130 * theta)))
    return Recording(
        [
            Channel("acc_ring", x, FS_HZ, "acceleration", "m/s^2"),
            Channel("tacho", tacho, FS_HZ, "tacho", "V"),
        ],
        source="bench_pipeline",
    )


def _slow_planet_bin_loop(sig: AngleSignal, q: int, beta_deg: float) -> None:
    """The tests' obviously-correct per-sample loop for planet 1."""
    m, zp, alpha = 65, 24, math.radians(60.0)
    acc = np.zeros(zp * q)
    wsum = np.zeros(zp * q)
    centre = (beta_deg / 360 - alpha / (2 * math.pi)) % 1.0
    for i, x in enumerate(sig.samples):
        theta = i / (m * q)
        d = (theta - centre + 0.5) % 1.0 - 0.5
        w = math.cos(math.pi * d * 3) ** 2 if abs(d) < 1 / 6 else 0.0
        b = round(((m * theta + m * alpha / (2 * math.pi)) % zp) * q) % (zp * q)
        acc[b] += w * x
        wsum[b] += w


#: Repetitions of each stage; the smallest CPU time is kept (on a shared machine the other
#: processes only ever add time, through cache and memory-bandwidth contention).
REPEATS = 7


def _best_of(repeats: int, fn: Callable[[], object]) -> float:
    """Smallest CPU time of ``repeats`` calls, s (the machine is shared: CPU, not wall time)."""
    best = math.inf
    for _ in range(repeats):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def _best_with_fresh(
    repeats: int, speed: SpeedProfile, fn: Callable[[SpeedProfile], object]
) -> float:
    """:func:`_best_of` with a new copy of ``speed`` per call, made outside the timing.

    ``SpeedProfile`` keeps its inverse interpolator once built; a copy per call makes every
    repetition pay for it, as one pass of the chain does.
    """
    best = math.inf
    for _ in range(repeats):
        fresh = SpeedProfile(
            speed.shaft,
            speed.times_s,
            speed.angle_rev,
            speed.source,
            speed.quality,
            speed.pulse_flags,
        )
        t = time.process_time()
        fn(fresh)
        best = min(best, time.process_time() - t)
    return best


def main() -> None:
    """Print the real-time factor of the full chain and the per-stage times."""
    if importlib.util.find_spec("epicycle.pipeline.resample") is None:
        print("bench_pipeline: skipped, epicycle.pipeline.resample is missing")
        return
    from epicycle.pipeline.indicator_table import indicators, track_carrier
    from epicycle.pipeline.spectra import order_map
    from epicycle.pipeline.speed.tacho import speed_profile
    from epicycle.pipeline.tsa import averages as tsa
    from epicycle.pipeline.tsa.windows import default_window_revs

    cfg = load_config(CONFIG)
    rec = run_up_recording()
    speed = speed_profile(rec, cfg)
    ang, _, ctx = track_carrier(rec, cfg, speed, "acc_ring")
    table = indicators(rec, cfg, window_revs=16, speed=speed)
    # the product's default window (a planet hunting period), where planet<k>_local_db is formed
    hunt = default_window_revs(cfg)
    load_before = os.getloadavg()[0]
    r = REPEATS
    stages = {
        "speed (tacho)": _best_of(r, lambda: speed_profile(rec, cfg)),
        "resample (order tracking)": _best_with_fresh(
            r, speed, lambda sp: track_carrier(rec, cfg, sp, "acc_ring")
        ),
        "indicators incl. resample": _best_with_fresh(
            r, speed, lambda sp: indicators(rec, cfg, window_revs=16, speed=sp)
        ),
        "order map": _best_of(r, lambda: order_map(ang, revs_per_frame=8, max_order=ctx.max_order)),
        f"indicators, {hunt}-rev windows + local-path": _best_with_fresh(
            r, speed, lambda sp: indicators(rec, cfg, window_revs=hunt, speed=sp)
        ),
    }
    load_after = os.getloadavg()[0]
    total = stages["speed (tacho)"] + stages["indicators incl. resample"] + stages["order map"]
    mine = stages["indicators incl. resample"] - stages["resample (order tracking)"]

    print(f"recording: {DURATION_S:.0f} s run-up, 1 accelerometer at {FS_HZ:.0f} Hz + tacho")
    print(
        f"load average (1 min) {load_before:.2f} before, {load_after:.2f} after, on "
        f"{os.cpu_count()} cores; best of {REPEATS} CPU times per stage"
    )
    print(f"windows: {len(table)} of 16 carrier revs; order map {len(ang.samples)} samples")
    for name, sec in stages.items():
        print(f"  {name:<40s} {sec * 1e3:8.1f} ms CPU")
    factor = DURATION_S / total
    verdict = "meets" if factor >= TARGET else "MISSES"
    print(f"full chain: {total:.3f} s CPU -> {factor:.0f}x real time ({verdict} {TARGET:.0f}x)")
    print(f"TSA + separation + indicators alone: {DURATION_S / mine:.0f}x real time")
    wide = (
        total
        - stages["indicators incl. resample"]
        + stages[f"indicators, {hunt}-rev windows + local-path"]
    )
    print(
        f"full chain, {hunt}-rev windows with local-path planet averages: {wide:.3f} s CPU -> "
        f"{DURATION_S / wide:.0f}x real time"
    )
    best = table["planet2_fault_db"].median()
    others = table[["planet1_fault_db", "planet3_fault_db"]].median().max()
    print(f"planet-2 spall evidence (median over windows): {best:.1f} dB vs {others:.1f} dB")

    n = 20 * ang.samples_per_rev
    piece = AngleSignal(ang.samples[:n], "carrier", ang.samples_per_rev, ang.times_s[:n])
    q = ctx.samples_per_tooth
    settings = tsa.SeparationSettings(samples_per_tooth=q)
    slow = _best_of(1, lambda: _slow_planet_bin_loop(piece, q, 90.0))
    fast = _best_of(3, lambda: tsa.planet_averages(piece, ctx.stage, 90.0, settings)) / 3
    print(f"planet separation kernel: {slow / fast:.0f}x faster than the per-sample loop")
