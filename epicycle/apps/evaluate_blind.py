"""``epicycle evaluate --simulator phenomenological``: blind cases from the independent model.

Options and runner of the blind evaluation (:mod:`epicycle.rules.blind`): the LPM baseline
``--baseline`` judges the cases as it is (zero-shot) and after commissioning on
``--commissioning-records`` healthy records of each simulated machine; nothing is tuned to
these cases.
"""

from __future__ import annotations

import argparse
import json

from epicycle.config import load_config
from epicycle.errors import ConfigError

SIMULATORS = ("lpm", "phenomenological")


def add_options(p: argparse.ArgumentParser) -> None:
    """The ``--simulator`` choice and the blind-evaluation options."""
    p.add_argument(
        "--simulator",
        choices=SIMULATORS,
        default="lpm",
        help="fresh cases from the LPM (default) or from the independent phenomenological model",
    )
    g = p.add_argument_group("phenomenological simulator (--simulator phenomenological)")
    g.add_argument("--machines", type=int, default=4, help="simulated machines (4)")
    g.add_argument("--snr-db", type=float, default=6.0, help="SNR of the records, dB (6)")
    g.add_argument(
        "--mode",
        choices=("zero-shot", "commissioned", "both"),
        default="both",
        help="LPM baseline as is, commissioned on each machine's healthy records, or both",
    )
    g.add_argument(
        "--commissioning-records", type=int, default=3, help="healthy records per machine (3)"
    )
    g.add_argument("--severities", default="0.5,1", help="fault sizes, comma-separated (0.5,1)")


def run_blind(args: argparse.Namespace) -> int:
    """Simulate the blind cases, judge them, print the report."""
    from epicycle.rules.baseline import load_baseline
    from epicycle.rules.blind import MODES, BlindSettings, run_blind
    from epicycle.rules.ruleset import load_rules

    cfg = load_config(args.config)
    try:
        severities = tuple(float(x) for x in args.severities.split(",") if x.strip())
    except ValueError as err:
        raise ConfigError("--severities", f"{args.severities!r}: {err}") from err
    st = BlindSettings(
        machines=args.machines,
        duration_s=12.0 if args.duration_s is None else args.duration_s,
        fs_hz=args.fs_hz,
        snr_db=args.snr_db,
        severities=severities,
        commissioning_records=args.commissioning_records,
        seed=args.seed,
    )
    modes = MODES if args.mode == "both" else (args.mode,)
    report = run_blind(
        cfg,
        load_baseline(args.baseline),
        st,
        rules=load_rules(args.rules),
        modes=modes,
        # evaluate's own --workers (when the command has one): processes, one machine each
        workers=int(getattr(args, "workers", None) or 1),
    )
    print(json.dumps(report.to_json_dict(), indent=2) if args.json else report.format())
    return 0
