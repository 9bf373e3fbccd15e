"""``epicycle evaluate``: fresh LPM cases → confusion matrix, PD at the designed PFA, ROC-AUC.

``--simulator phenomenological`` judges blind cases of the independent model instead
(:mod:`epicycle.apps.evaluate_blind`).
"""

from __future__ import annotations

import argparse
import json

from epicycle.apps import evaluate_blind
from epicycle.apps.baseline_cmd import add_defect_model_option
from epicycle.apps.batch import add_batch_options, batch_mapper
from epicycle.config import load_config
from epicycle.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``evaluate`` subcommand."""
    p = sub.add_parser("evaluate", help="evaluate a baseline on fresh simulated cases")
    p.add_argument("--config", required=True, help="gearbox config (TOML)")
    p.add_argument("--baseline", required=True, help="baseline JSON")
    p.add_argument("--cases", type=int, default=20, help="cases per class (healthy, each fault)")
    p.add_argument("--seed", type=int, default=1000, help="seed of the fresh cases")
    p.add_argument(
        "--duration-s",
        type=float,
        default=None,
        help="simulated seconds per case (LPM: 8, lengthened up to 8× to hold 3 windows; "
        "phenomenological: 12)",
    )
    p.add_argument("--fs-hz", type=float, default=20480.0, help="simulated sample rate, Hz")
    p.add_argument(
        "--window-revs",
        type=int,
        default=None,
        help="indicator window, carrier revolutions (default: the baseline's)",
    )
    p.add_argument("--rules", default=None, help="rules TOML (default: shipped rules)")
    add_defect_model_option(p)
    evaluate_blind.add_options(p)
    add_batch_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate, judge and print the evaluation."""
    from epicycle.rules.baseline import load_baseline
    from epicycle.rules.evaluate import evaluate
    from epicycle.rules.montecarlo import MonteCarloSettings
    from epicycle.rules.ruleset import load_rules

    if args.simulator == "phenomenological":
        return evaluate_blind.run_blind(args)
    cfg = load_config(args.config)
    if cfg.lpm is None:
        raise ConfigError("lpm", f"{args.config}: evaluation simulates cases and needs [lpm]")
    if args.cases < 1:
        raise ConfigError("--cases", f"must be positive, got {args.cases}")
    base = load_baseline(args.baseline)
    window = args.window_revs or base.extractor.get("window_revs")
    st = MonteCarloSettings(
        duration_s=8.0 if args.duration_s is None else args.duration_s,
        fs_hz=args.fs_hz,
        window_revs=window,
        defect_model=args.defect_model,
    )
    report = evaluate(
        cfg,
        base,
        cases=args.cases,
        seed=args.seed,
        rules=load_rules(args.rules),
        settings=st,
        mapper=batch_mapper(args),
    )
    print(json.dumps(report.to_json_dict(), indent=2) if args.json else report.format())
    return 0
