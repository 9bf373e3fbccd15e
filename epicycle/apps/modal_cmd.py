"""``epicycle modal``: natural frequencies, multiplicities and R/T/P types of the LPM."""

from __future__ import annotations

import argparse
import json

from epicycle.config import load_config


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``modal`` subcommand."""
    p = sub.add_parser("modal", help="LPM natural frequencies, multiplicity and type (R/T/P)")
    p.add_argument("--config", required=True, help="gearbox config (TOML)")
    p.add_argument(
        "--dof", choices=("planar", "3d", "torsional"), default=None, help="override [lpm] dof"
    )
    p.add_argument(
        "--single-set", action="store_true", help="one planetary set even if [lpm.bench] exists"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the mode table or the JSON object of docs/architecture.md."""
    from epicycle.models.lpm.modal import modal

    cfg = load_config(args.config)
    modes = modal(cfg, variant=args.dof, bench=False if args.single_set else None)
    if args.json:
        print(json.dumps(modes.to_json_dict(), indent=2))
        return 0
    print(f"{modes.dof} DOF, {modes.rigid_body_modes} rigid-body mode(s)")
    print(f"{'f [Hz]':>12}  {'mult':>4}  type")
    for m in modes.modes:
        print(f"{m.frequency_hz:>12.2f}  {m.multiplicity:>4}  {m.type}")
    return 0
