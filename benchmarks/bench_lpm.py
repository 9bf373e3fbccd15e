"""LPM throughput: real-time factor of simulate() and of the Newmark/Woodbury integration.

Cases: the study's 72-DOF back-to-back bench (3d) and a planar single set (18 DOF), 10 s at a
20 480 Hz step. Reference: a straightforward Newmark that assembles K(t) and calls
``numpy.linalg.solve`` every step
(:func:`epicycle.models.solver.integrate.newmark_direct`), run on a shorter span and
extrapolated linearly in the number of steps.
Targets: ≥ 10× real time (bench), ≥ 100× (planar set), ≥ 10× faster than the reference.
Wall-clock times are reported with the process CPU time of the same calls: on a shared
machine the wall clock also counts the waits for a core, the CPU time only the run's own work.
"""

from __future__ import annotations

import os
import time

import numpy as np
from numpy.typing import NDArray

from epicycle.config import GearboxConfig, load_config
from epicycle.models import simulate
from epicycle.models.lpm.assembly import mesh_force_per_nm
from epicycle.models.lpm.defects import defects_for
from epicycle.models.lpm.mesh import MeshStiffness, build_laws
from epicycle.models.lpm.params import Variant
from epicycle.models.lpm.simulate import (
    FloatArray,
    Model,
    Motion,
    build_model,
    default_input_rpm,
    mesh_stiffness,
    nominal_motion,
    reference_load_nm,
    run_model,
    system_matrices,
)
from epicycle.models.scenarios import build_scenario
from epicycle.models.solver.integrate import NewmarkSystem, newmark_direct
from epicycle.resources import config_path
from epicycle.threads import single_thread_blas

DURATION_S = 10.0
FS_HZ = 20480.0
REFERENCE_S = 0.25
REPEATS = 5
CASES: tuple[tuple[str, Variant, bool], ...] = (
    ("bench 3d (72 DOF)", "3d", True),
    ("planar single set (18 DOF)", "planar", False),
)


Inputs = tuple[Model, Motion, FloatArray, NewmarkSystem, FloatArray]


def _inputs(cfg: GearboxConfig, duration_s: float, variant: Variant, bench: bool) -> Inputs:
    model = build_model(cfg, variant=variant, bench=bench)
    n = round(duration_s * FS_HZ)
    grid = np.asarray((np.arange(n + 1) - 1.0) / FS_HZ, dtype=np.float64)
    scen = build_scenario(
        "stationary", grid, speed_rpm=1498.5, rpm_from=None, rpm_to=None, load_nm=300.0,
        default_rpm=default_input_rpm(cfg, model.train),
    )  # fmt: skip
    motion = nominal_motion(model, scen)
    ref = reference_load_nm(cfg) * mesh_force_per_nm(model.params)
    laws: dict[tuple[int, str], MeshStiffness] = dict(build_laws(model.params, model.facts, ref))
    k_grid = mesh_stiffness(model, motion, laws, defects_for("sun-crack"))
    system, K = system_matrices(model, scen, FS_HZ)
    return model, motion, k_grid, system, K


def _integration_time(cfg: GearboxConfig, variant: Variant, bench: bool) -> tuple[float, float]:
    """Wall and CPU time of :func:`run_model` alone (the integration with its matrix set-up)."""
    with single_thread_blas():
        model, motion, k_grid, system, K = _inputs(cfg, DURATION_S, variant, bench)
        t0, c0 = time.perf_counter(), time.process_time()
        run_model(model, motion, k_grid, system, K)
        return time.perf_counter() - t0, time.process_time() - c0


def _simulate_time(cfg: GearboxConfig, variant: Variant, bench: bool) -> tuple[float, float]:
    """Wall and CPU time of the whole :func:`simulate` call a user makes."""
    t0, c0 = time.perf_counter(), time.process_time()
    simulate(
        cfg, fault="sun-crack", duration_s=DURATION_S, fs_hz=FS_HZ, speed_rpm=1498.5,
        variant=variant, bench=bench,
    )  # fmt: skip
    return time.perf_counter() - t0, time.process_time() - c0


def _best_median(times: list[float]) -> str:
    best, median = min(times), float(np.median(times))
    rtf = f"real-time factor best {DURATION_S / best:6.1f}x, median {DURATION_S / median:6.1f}x"
    return f"best {best:6.3f} s, median {median:6.3f} s ({rtf})"


def _wall_cpu(times: list[tuple[float, float]]) -> str:
    wall, cpu = [t[0] for t in times], [t[1] for t in times]
    return f"{_best_median(wall)}\n    CPU time          {_best_median(cpu)}"


def _reference_time(cfg: GearboxConfig, variant: Variant, bench: bool) -> float:
    """Per-step numpy.linalg.solve Newmark over REFERENCE_S, extrapolated to DURATION_S."""
    model, motion, k_grid, system, K = _inputs(cfg, REFERENCE_S, variant, bench)
    asm = model.assembly
    n = k_grid.shape[0] - 1
    shapes = (K @ np.linalg.lstsq(K, asm.load_force, rcond=None)[0])[:, None]
    load = motion.load_nm
    dt = 1.0 / FS_HZ

    def index(t: FloatArray) -> NDArray[np.int_]:
        return np.rint(t / dt).astype(int)

    t0 = time.perf_counter()
    with single_thread_blas():  # the fair setting for 18–72 DOF solves (epicycle.threads)
        newmark_direct(
            system, dt_s=dt, n_steps=n, q0=np.zeros(asm.n_dof), v0=np.zeros(asm.n_dof),
            stiffness=lambda t: k_grid[index(t)], force_shapes=shapes,
            force_gains=lambda t: load[index(t)][:, None],
        )  # fmt: skip
    return (time.perf_counter() - t0) * DURATION_S / REFERENCE_S


def main() -> None:
    """Print real-time factors (best and median of :data:`REPEATS`) and the speed-up over the
    reference for both cases, with the machine load (other jobs share the cores)."""
    cfg = load_config(config_path("cantabria_b2b.toml"))
    t0 = time.perf_counter()
    simulate(cfg, duration_s=0.05)  # compile the kernels (cached on disk afterwards)
    print(f"first call (kernel compile or cache load): {time.perf_counter() - t0:.2f} s")
    simulate(cfg, duration_s=0.05, variant="planar", bench=False)
    print(f"load average (1, 5, 15 min): {os.getloadavg()}, {REPEATS} repeats")
    for name, variant, bench in CASES:
        full = [_simulate_time(cfg, variant, bench) for _ in range(REPEATS)]
        integ = [_integration_time(cfg, variant, bench) for _ in range(REPEATS)]
        ref = _reference_time(cfg, variant, bench)
        print(f"{name}: {DURATION_S:g} s at {FS_HZ:g} Hz")
        print(f"  simulate()          {_wall_cpu(full)}")
        print(f"  integration only    {_wall_cpu(integ)}")
        print(f"  reference (solve)   {ref:7.3f} s  (extrapolated from {REFERENCE_S:g} s)")
        best_full, best_integ = min(t[0] for t in full), min(t[0] for t in integ)
        ratio = f"integration {ref / best_integ:6.1f}x, simulate() {ref / best_full:6.1f}x"
        print(f"  speed-up vs reference (best): {ratio}")
    print(f"load average at the end (1, 5, 15 min): {os.getloadavg()}")


if __name__ == "__main__":
    main()
