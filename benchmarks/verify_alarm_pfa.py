"""Check the alarm-level false-alarm rate of an LPM baseline on many fresh healthy windows.

The baseline's alarm limits are designed for a PFA of 1e-3 per window and fused HI. This
script simulates fresh healthy cases (seeds the baseline never saw) in chunks on the batch
engine, keeps every window's fused HIs in a CSV checkpoint, and after each chunk writes the
window-level exceedance rate at the alarm (and alert) limit of every HI with its exact
Clopper–Pearson 95 % interval (Clopper & Pearson 1934), plus the rate of windows where any
HI exceeds and the case-level rate. Windows of one case share its scattered parameters, so
the case count is reported next to the window count.

Not a ``bench_*`` module (it runs for an hour): ::

    nice python -m benchmarks.verify_alarm_pfa --baseline B.json --cases 2500 --workers 2 \\
        --seed 910000 --out pfa-check
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from epicycle.apps.batch import batch_mapper
from epicycle.config import load_config
from epicycle.rules.baseline import Baseline, load_baseline
from epicycle.rules.montecarlo import DefectModel, MonteCarloSettings, plan_cases, run_cases
from epicycle.rules.thresholds import exceedance_rate, proportion

ROOT = Path(__file__).resolve().parent.parent


def summarise(base: Baseline, table: pd.DataFrame) -> dict[str, Any]:
    """Exceedance rates at the alert/alarm limits of every fused HI, with intervals."""
    out: dict[str, Any] = {
        "windows": len(table),
        "cases": int(table["case"].nunique()),
        "designed": {"alert": base.pfa_alert, "alarm": base.pfa_alarm},
        "hi": {},
    }
    any_alarm = np.zeros(len(table), dtype=bool)
    for key, doc in base.health.items():
        hi = base.health_indicator(table, key)
        row = {}
        for level, limit in (("alert", doc.alert), ("alarm", doc.alarm)):
            r = exceedance_rate(hi, limit)
            row[level] = {"rate": r.value, "low": r.low, "high": r.high, "n": r.n}
        out["hi"][key] = row
        any_alarm |= np.isfinite(hi) & (hi > doc.alarm)
    r = proportion(int(any_alarm.sum()), len(table))
    out["any_hi_alarm_windows"] = {"rate": r.value, "low": r.low, "high": r.high, "n": r.n}
    per_case = pd.Series(any_alarm).groupby(table["case"].to_numpy()).any()
    r = proportion(int(per_case.sum()), int(per_case.size))
    out["cases_with_an_alarm_window"] = {"rate": r.value, "low": r.low, "high": r.high}
    return out


def main() -> None:
    """Simulate, checkpoint and summarise (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--config", default=str(ROOT / "configs" / "cantabria_b2b.toml"))
    p.add_argument("--baseline", required=True)
    p.add_argument("--cases", type=int, default=2500)
    p.add_argument("--chunk", type=int, default=100)
    p.add_argument("--seed", type=int, default=910000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--scheduler", default=None)
    p.add_argument("--out", type=Path, default=Path("pfa-check"))
    args = p.parse_args()
    cfg = load_config(args.config)
    base = load_baseline(args.baseline)
    st = MonteCarloSettings(window_revs=base.extractor.get("window_revs"))
    st = MonteCarloSettings(window_revs=st.window_for(cfg))
    plan = plan_cases(cfg, args.cases, seed=args.seed)
    mapper = batch_mapper(args)
    args.out.mkdir(parents=True, exist_ok=True)
    table_path = args.out / "windows.csv"
    done = pd.read_csv(table_path) if table_path.exists() else None
    start = int(done["case"].max()) + 1 if done is not None else 0
    t0 = time.perf_counter()
    for first in range(start, len(plan), args.chunk):
        chunk = plan[first : first + args.chunk]
        table = run_cases(
            cfg,
            chunk,
            duration_s=st.duration_s,
            fs_hz=st.fs_hz,
            window_revs=st.window_revs,
            defect_model=DefectModel.for_config(cfg, st.defect_model),
            mapper=mapper,
        )
        done = table if done is None else pd.concat([done, table], ignore_index=True)
        done.to_csv(table_path, index=False)
        summary = summarise(base, done) | {
            "seed": args.seed,
            "baseline": str(args.baseline),
            "wall_s": round(time.perf_counter() - t0, 1),
        }
        (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        print(json.dumps({k: summary[k] for k in ("windows", "cases", "wall_s")}), flush=True)


if __name__ == "__main__":
    main()
