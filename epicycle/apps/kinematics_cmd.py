"""``epicycle kinematics``: characteristic frequencies and orders of a configured gearbox."""

from __future__ import annotations

import argparse
import json
import math

from epicycle.config import load_config
from epicycle.errors import ConfigError
from epicycle.kinematics import GearTrain, Kinematics, classify_phasing


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``kinematics`` subcommand."""
    p = sub.add_parser("kinematics", help="characteristic frequencies and orders")
    p.add_argument("--config", required=True, help="gearbox config (TOML)")
    p.add_argument(
        "--speed-rpm",
        type=float,
        default=None,
        help="input member speed, rpm (default: [operating] rpm_max, else 1000)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the kinematics table or JSON."""
    cfg = load_config(args.config)
    if cfg.gearbox is None:
        raise ConfigError("gearbox", f"{args.config}: kinematics need a [gearbox] section")
    rpm = args.speed_rpm
    if rpm is None:
        rpm = cfg.operating.rpm_max if cfg.operating is not None else 1000.0
    if not math.isfinite(rpm) or rpm < 0:
        raise ConfigError("--speed-rpm", f"must be a non-negative number, got {rpm}")
    train = GearTrain.from_config(cfg)
    kin = train.frequencies(rpm)
    if args.json:
        print(json.dumps(kin.to_json_dict(), indent=2))
    else:
        print(format_table(train, kin))
    return 0


def format_table(train: GearTrain, kin: Kinematics) -> str:
    """Human-readable kinematics table."""
    st = train.stage
    phasing = classify_phasing(st)
    rows = [
        f"planetary stage Zs={st.sun_teeth} Zp={st.planet_teeth} Zr={st.ring_teeth} "
        f"N={st.n_planets}, fixed {st.fixed}, input {st.input} at {kin.input_rpm:g} rpm",
        f"set: {phasing.case}",
        "",
        f"{'shaft':<18}{'Hz':>12}{'rpm':>12}",
    ]
    rows += [f"{s:<18}{f:>12.4f}{60 * f:>12.2f}" for s, f in kin.shafts_hz.items()]
    rows += ["", f"{'event':<24}{'Hz':>12}"]
    rows.append(f"{'gear mesh (GMF)':<24}{kin.gmf_hz:>12.4f}")
    rows += [f"{'fault ' + k:<24}{v:>12.4f}" for k, v in kin.fault_hz.items()]
    rows.append(f"{'planet pass':<24}{kin.planet_pass_hz:>12.4f}")
    rows += [
        f"{'dominant line near ' + str(h + 1) + 'xGMF':<24}{f:>12.4f}"
        for h, f in enumerate(kin.dominant_line_hz)
    ]
    rows += ["", "orders " + "  ".join(f"{k:>10}" for k in ("gmf", "sun", "planet", "ring"))]
    for shaft, o in kin.orders.items():
        vals = ["—" if o[k] is None else f"{o[k]:.4f}" for k in ("gmf", "sun", "planet", "ring")]
        rows.append(f"{shaft:<7}" + "  ".join(f"{v:>10}" for v in vals))
    return "\n".join(rows)
