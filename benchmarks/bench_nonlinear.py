"""Real-time factor of the non-linear torsional bench model (12 DOF) at a 20 kHz step.

Target: ≥ 20× real time. Printed, for 2 s of the stationary bench at 1498.5 rpm and 300 N·m
after compilation (best and median wall time of ``REPEATS`` round-robin runs, best process CPU
time, and the 1-minute load average, since other processes share the cores): the real-time
factor and the Newton corrections and tangent factorisations per step of the default model
(tabulated contact law, full Newton), of the modified Newton option (``reuse_tangent``), of
the direct contact-law solve (the previous implementation's law, the reference computed in this
run: its ratio is the table's speed-up), with a looser tolerance, and of the linear limit; the
differences of the options against the default; and the compiled kernel's speed-up over the
same kernel run as plain Python on a short segment.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from epicycle.config import load_config
from epicycle.models.nonlinear import model as nl
from epicycle.models.nonlinear import nr_newmark

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "cantabria_b2b.toml"
FS_HZ = 20_000.0
DURATION_S = 2.0
REPEATS = 5


def _drive(duration_s: float) -> nl.Drive:
    t = np.arange(round(duration_s * FS_HZ)) / FS_HZ
    w = 1498.5 * math.pi / 30.0
    return nl.Drive(t, w * t, np.full_like(t, w), np.zeros_like(t), np.full_like(t, 300.0))


def _timed(
    run: Callable[[], nl.NonlinearResult], repeats: int = REPEATS
) -> tuple[list[float], nl.NonlinearResult]:
    walls, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run()
        walls.append(time.perf_counter() - start)
    assert result is not None
    return walls, result


def _difference(a: nl.NonlinearResult, b: nl.NonlinearResult) -> float:
    """Max acceleration difference relative to the largest RMS acceleration of ``b``."""
    ref = b.acceleration_rad_s2
    return float(np.abs(a.acceleration_rad_s2 - ref).max() / ref.std(axis=0).max())


def main() -> None:
    """Print real-time factors, iterations and factorisations per step, and speed-ups."""
    cfg = load_config(CONFIG)
    lpm = cfg.lpm
    assert lpm is not None
    model = nl.torsional_model(cfg)
    drive = _drive(DURATION_S)
    nl.integrate_nonlinear(model, lpm, _drive(0.01))  # compile (or load the numba cache)
    print(f"load average (1 min) {os.getloadavg()[0]:.2f}; {REPEATS} runs of {DURATION_S:g} s")
    variants = {
        "default": nl.NonlinearOptions(),
        "modified Newton": nl.NonlinearOptions(reuse_tangent=True),
        "direct law": nl.NonlinearOptions(tabulated_law=False),
        "rtol 1e-6": nl.NonlinearOptions(rtol=1e-6),
        "linear limit": nl.NonlinearOptions(hertz=False, contact_loss=False),
    }
    walls: dict[str, list[float]] = {label: [] for label in variants}
    cpu: dict[str, list[float]] = {label: [] for label in variants}
    results = {}
    for _ in range(REPEATS):  # round robin: a burst of load hits every variant alike
        for label, opts in variants.items():

            def run(o: nl.NonlinearOptions = opts) -> nl.NonlinearResult:
                return nl.integrate_nonlinear(model, lpm, drive, options=o)

            start = time.process_time()
            wall, results[label] = _timed(run, 1)
            cpu[label].append(time.process_time() - start)
            walls[label] += wall
    best = {label: min(w) for label, w in walls.items()}
    for label, res in results.items():
        median = statistics.median(walls[label])
        print(
            f"{label:>15}: real-time factor best {DURATION_S / best[label]:5.1f}x, median "
            f"{DURATION_S / median:5.1f}x (CPU time: {DURATION_S / min(cpu[label]):5.1f}x) at "
            f"{FS_HZ / 1e3:g} kHz (target >= 20x); per step: "
            f"corrections {res.iterations[1:].mean():.2f} (max {res.iterations.max()}), "
            f"factorisations {res.factorisations[1:].mean():.2f}"
        )
    ref = results["default"]
    for label in ("modified Newton", "direct law", "rtol 1e-6"):
        diff = _difference(results[label], ref)
        print(f"{label} vs default: max acceleration difference {diff:.1e} of the RMS")
    print(f"tabulated vs direct contact law: {best['direct law'] / best['default']:.2f}x faster")
    short = _drive(0.05)
    fast, _ = _timed(lambda: nl.integrate_nonlinear(model, lpm, short), repeats=3)
    compiled = nl.newmark_nr
    nl.newmark_nr = nr_newmark._newmark_nr_py
    try:
        slow, _ = _timed(lambda: nl.integrate_nonlinear(model, lpm, short), repeats=1)
    finally:
        nl.newmark_nr = compiled
    print(f"compiled kernel vs plain-Python kernel (0.05 s segment): {min(slow) / min(fast):6.1f}x")


if __name__ == "__main__":
    main()
