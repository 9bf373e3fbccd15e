"""Real-time factor of the non-linear torsional bench model (12 DOF) at a 20 kHz step.

Target: ≥ 20× real time. Printed: real-time factor (simulated / wall time, best of three, after
compilation) of the full non-linear model, mean/max Newton iterations per step, the same for the
linear limit (Hertz and contact loss off) and with a looser tolerance (with its error against the
default), and the compiled kernel's speed-up over the same
kernel run as plain Python on a short segment (the reference computed in this run).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from epicycle.config import load_config
from epicycle.models import nonlinear as nl
from epicycle.models import nr_newmark

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "cantabria_b2b.toml"
FS_HZ = 20_000.0


def _drive(duration_s: float) -> nl.Drive:
    t = np.arange(round(duration_s * FS_HZ)) / FS_HZ
    w = 1498.5 * math.pi / 30.0
    return nl.Drive(t, w * t, np.full_like(t, w), np.zeros_like(t), np.full_like(t, 300.0))


def _best(run: object, repeats: int = 3) -> tuple[float, nl.NonlinearResult]:
    best, result = math.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run()  # type: ignore[operator]
        best = min(best, time.perf_counter() - start)
    assert result is not None
    return best, result


def main() -> None:
    """Print the real-time factors, iterations per step and the compiled-kernel speed-up."""
    cfg = load_config(CONFIG)
    assert cfg.lpm is not None
    model = nl.torsional_model(cfg)
    drive = _drive(2.0)
    linear = nl.NonlinearOptions(hertz=False, contact_loss=False)
    loose = nl.NonlinearOptions(rtol=1e-6)
    nl.integrate_nonlinear(model, cfg.lpm, _drive(0.01))  # compile (or load the numba cache)
    results = {}
    for label, opts in (
        ("non-linear", nl.NonlinearOptions()),
        ("rtol 1e-6", loose),
        ("linear limit", linear),
    ):
        wall, res = _best(lambda o=opts: nl.integrate_nonlinear(model, cfg.lpm, drive, options=o))
        results[label] = res
        print(
            f"{label:>12}: real-time factor {2.0 / wall:6.1f}x at {FS_HZ / 1e3:g} kHz "
            f"(target >= 20x); Newton iterations/step mean {res.iterations[1:].mean():.2f} "
            f"max {res.iterations.max()}"
        )
    ref = results["non-linear"].acceleration_rad_s2
    diff = np.abs(results["rtol 1e-6"].acceleration_rad_s2 - ref).max() / ref.std(axis=0).max()
    print(f"rtol 1e-6 vs default 1e-8: max acceleration difference {diff:.1e} of the RMS")
    short = _drive(0.05)
    fast, _ = _best(lambda: nl.integrate_nonlinear(model, cfg.lpm, short))
    compiled = nl.newmark_nr
    nl.newmark_nr = nr_newmark._newmark_nr_py
    try:
        slow, _ = _best(lambda: nl.integrate_nonlinear(model, cfg.lpm, short), repeats=1)
    finally:
        nl.newmark_nr = compiled
    print(f"compiled kernel vs plain-Python kernel (0.05 s segment): {slow / fast:6.1f}x faster")


if __name__ == "__main__":
    main()
