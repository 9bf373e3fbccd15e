"""How close the bench LPM can get to its hammer test within defensible bounds (issue #13).

Reproduces the section "Calibration within defensible bounds" of docs/lpm_reading.md:

1. ``floor``: a rigorous lower bound of the mean frequency error for every bound width. Each
   stiffness group adds a positive semi-definite K_g, so every eigenvalue of K(s) is
   non-decreasing in every scale (Weyl's monotonicity theorem; Horn & Johnson 2013, *Matrix
   Analysis*, Cor. 4.3.12): no scales inside the box give a k-th natural frequency below the
   k-th one at its soft corner (every scale at its lower bound). With an order-preserving
   pairing the j-th measured mode meets a model mode of index ≥ j, so its error is at least
   max(0, f_j,soft/f_j,measured − 1) — whatever the types; the same holds within the R and
   within the T family (their subspaces are fixed by the cyclic symmetry), which gives the floor
   with the study's types.
2. ``fit``: the best fit found (``epicycle.models.lpm.calibration.calibrate`` with
   ``--params detailed``, 33 groups, a weak prior 1e-3 toward the tabulated values, random
   starts) for each bound width, with the study's types and with types ignored.
3. ``modes``: per-mode residuals of the best defensible fits (bearings/shafts/restraint ×0.1–×10,
   meshes ×0.5–×2) and the DOF family that carries each paired model mode's kinetic energy.
4. ``arm``: the test ring with the inertia of its load arm and hanging masses added (a mass the
   LPM does not hold), refitted within the defensible bounds.

Run: ``PYTHONPATH=. python docs/lpm_calibration_bounds.py [floor|fit|modes|arm] [--starts N]``.
"""

from __future__ import annotations

import argparse
import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from epicycle.config import read_toml
from epicycle.models.lpm.calibration import Calibration, calibrate, linear_stiffness
from epicycle.models.lpm.calibration_groups import expand
from epicycle.models.lpm.modal import modes_of
from epicycle.models.lpm.modal_targets import TargetMode, read_targets

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "cantabria_b2b.toml"
TARGETS = ROOT / "configs" / "cantabria_b2b_hammer_modes.csv"
#: (bearings, shafts and restraint ×1/W–×W, meshes ×1/Wm–×Wm)
WIDTHS = ((2, 2), (5, 2), (10, 2), (10, 10), (100, 2), (100, 100), (1000, 1000))
PRIOR = 1e-3
FloatArray = NDArray[np.float64]


def patterns(width: float, mesh_width: float) -> tuple[tuple[str, tuple[float, float]], ...]:
    """Bound patterns of one width (meshes first)."""
    return (("*mesh", (1 / mesh_width, mesh_width)), ("*", (1 / width, width)))


def _typed_floor(modes: list[tuple[float, str]], targets: tuple[TargetMode, ...]) -> FloatArray:
    """Per-target floor when pairing within each type (the targets' order)."""
    out = np.zeros(len(targets))
    for kind in {t.type for t in targets}:
        rows = [i for i, t in enumerate(targets) if t.type == kind]
        order = sorted(rows, key=lambda i: targets[i].frequency_hz)
        model = np.sort([f for f, k in modes if k == kind])[: len(order)]
        for i, f in zip(order, model, strict=False):
            out[i] = max(0.0, f / targets[i].frequency_hz - 1)
    return out


def floor(raw: dict[str, Any], targets: tuple[TargetMode, ...]) -> None:
    """Print the rigorous lower bounds of the mean error for every width (module docstring).

    Untyped: all eigenvalues with multiplicity. Typed: the R and T families are the
    eigenvalues of (K, M) on the axisymmetric and first-harmonic subspaces, which the cyclic
    symmetry fixes whatever the scales (Lin & Parker 1999), so the same monotonicity holds
    within each family and the j-th R target meets an R mode at or above the corner's j-th.
    """
    groups = expand(("detailed",))
    lin = linear_stiffness(raw, groups)
    measured = np.sort([t.frequency_hz for t in targets])
    print("width  mesh  eig<=819Hz  R<=819Hz  lowest_Hz  floor_untyped_%  floor_typed_%")
    for w, wm in WIDTHS:
        lo = np.asarray([1 / wm if g.endswith("mesh") else 1 / w for g in groups])
        lam = scipy.linalg.eigh(lin.K(lo), lin.assembly.M, eigvals_only=True)
        f = np.sqrt(np.clip(lam, 0, None)) / (2 * math.pi)
        f = f[f > 1.0]  # the bench's one rigid-body mode: the loop turning as a whole
        lb = np.maximum(0.0, f[: measured.size] / measured - 1)
        typed = modes_of(lin.assembly, lin.K(lo)).typed_frequencies()
        n_r = sum(1 for x, k in typed if k == "R" and x <= 819)
        tf = _typed_floor(typed, targets)
        print(
            f"×{w:<5g}×{wm:<4g} {int(np.sum(f <= 819)):>8d} {n_r:>9d} {f[0]:>10.0f}"
            f" {100 * lb.mean():>14.1f} {100 * tf.mean():>14.1f}"
        )
        print("      per mode untyped:", " ".join(f"{100 * v:.0f}" for v in lb))
        print("      per mode typed:  ", " ".join(f"{100 * v:.0f}" for v in tf))


def fit(
    raw: dict[str, Any], targets: tuple[TargetMode, ...], w: float, wm: float, starts: int
) -> Calibration:
    """Best fit of the detailed groups within one width."""
    return calibrate(
        raw,
        targets,
        ("detailed",),
        bound_patterns=patterns(w, wm),
        prior_weight=PRIOR,
        starts=starts,
        seed=0,
    )


def _summary(c: Calibration) -> str:
    err = np.abs([m.error_after for m in c.modes])
    at = sum(
        1
        for g, s in c.scales.items()
        if s <= c.bounds_of(g)[0] * 1.001 or s >= c.bounds_of(g)[1] / 1.001
    )
    return (
        f"{100 * c.mean_error_after:6.2f} %  within 2 %: {int(np.sum(err <= 0.02)):2d}/20  "
        f"within 5 %: {int(np.sum(err <= 0.05)):2d}/20  groups at a bound: {at}/{len(c.scales)}"
    )


def untyped(targets: tuple[TargetMode, ...]) -> tuple[TargetMode, ...]:
    """The targets without their (study-model) types."""
    return tuple(TargetMode(t.frequency_hz, t.damping_ratio, None) for t in targets)


def family(energy: dict[str, float]) -> str:
    """The bodies holding most of a mode's kinetic energy (≥ 15 %), e.g. ``test.ring 80%``."""
    top = sorted(energy.items(), key=lambda kv: -kv[1])
    return ", ".join(f"{k} {100 * v:.0f}%" for k, v in top if v >= 0.15) or top[0][0]


def per_mode(raw: dict[str, Any], targets: tuple[TargetMode, ...], starts: int) -> None:
    """Residuals of the best defensible fits and the bodies of each paired mode."""
    from epicycle.models.lpm.calibration import _Problem, _observe

    for label, tg in (("types of Table 2.7", targets), ("types ignored", untyped(targets))):
        c = fit(raw, tg, 10, 2, starts)
        print(f"\n== defensible bounds, {label}: {_summary(c)}")
        groups = tuple(c.scales)
        lin = linear_stiffness(raw, groups)
        keys, rows = _observe(lin.assembly, tg)
        problem = _Problem(lin, tg, keys, rows)
        modes = problem.modes(np.asarray([c.scales[g] for g in groups]))
        idx = problem.pair(modes)
        print(" target Hz type   model Hz type  err %   bodies (kinetic energy)")
        for t, i in zip(tg, idx, strict=True):
            m = modes.modes[i]
            print(
                f"{t.frequency_hz:>10.0f} {t.type or '-':>4} {m.frequency_hz:>10.1f} {m.type:>4}"
                f" {100 * (m.frequency_hz / t.frequency_hz - 1):>6.1f}   {family(m.energy)}"
            )
        print(
            "scales:",
            ", ".join(f"{g} ×{s:.3g}" for g, s in c.scales.items() if abs(math.log(s)) > 0.01),
        )


def with_arm(raw: dict[str, Any], arm_kgm2: float) -> dict[str, Any]:
    """``raw`` with ``arm_kgm2`` added to the test ring's polar inertia (load arm and masses)."""
    out = copy.deepcopy(raw)
    ring = out["lpm"]["ring"]
    test = out["lpm"]["bench"].setdefault("test", {}).setdefault("ring", {})
    test["inertia_kgm2"] = ring["inertia_kgm2"] + arm_kgm2
    # the tilts keep the ring's own inertia: the arm is a lever in the ring's plane
    test["tilting_inertia_kgm2"] = ring["inertia_kgm2"] / 2
    return out


def main() -> None:
    """Run the chosen part (module docstring)."""
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "part", choices=("floor", "fit", "modes", "arm", "all"), default="all", nargs="?"
    )
    ap.add_argument("--starts", type=int, default=20)
    ap.add_argument(
        "--widths", default=None, help="W/Wm,... (default: all of WIDTHS), e.g. 100/2,1000/1000"
    )
    args = ap.parse_args()
    raw = read_toml(CONFIG, "config")
    targets = read_targets(TARGETS)
    if args.part in ("floor", "all"):
        floor(raw, targets)
    if args.part in ("fit", "all"):
        print("\nbest fits (detailed groups, prior 1e-3)")
        widths = WIDTHS
        if args.widths:
            widths = tuple(
                tuple(float(v) for v in item.split("/")) for item in args.widths.split(",")
            )  # type: ignore[assignment]
        for w, wm in widths:
            for label, tg in (("typed", targets), ("untyped", untyped(targets))):
                c = fit(raw, tg, w, wm, args.starts)
                print(f"×{w:<5g} meshes ×{wm:<5g} {label:<8} {_summary(c)}", flush=True)
    if args.part in ("modes", "all"):
        per_mode(raw, targets, args.starts)
    if args.part in ("arm", "all"):
        print("\ntest ring + load-arm inertia J (kg·m²), defensible bounds")
        groups = expand(("detailed",))
        for arm in (0.0, 10.0, 20.0, 34.0, 50.0):
            r = with_arm(raw, arm)
            lin = linear_stiffness(r, groups)
            soft = np.asarray([0.5 if g.endswith("mesh") else 0.1 for g in groups])
            lam = scipy.linalg.eigh(lin.K(soft), lin.assembly.M, eigvals_only=True)
            f = np.sqrt(np.clip(lam, 0, None)) / (2 * math.pi)
            f = f[f > 1.0]
            measured = np.sort([t.frequency_hz for t in targets])
            lb = np.maximum(0.0, f[: measured.size] / measured - 1)
            tf = _typed_floor(modes_of(lin.assembly, lin.K(soft)).typed_frequencies(), targets)
            first = modes_of(lin.assembly).modes[0].frequency_hz
            line = (
                f"J {arm:5.1f}: lowest mode (tabulated stiffness) {first:6.1f} Hz;"
                f" floor untyped {100 * lb.mean():.1f} %, typed {100 * tf.mean():.1f} %"
            )
            if arm in (0.0, 34.0):
                line += f"\n   best typed {_summary(fit(r, targets, 10, 2, args.starts))}"
                line += (
                    f"\n   best untyped {_summary(fit(r, untyped(targets), 10, 2, args.starts))}"
                )
            print(line, flush=True)


if __name__ == "__main__":
    main()
