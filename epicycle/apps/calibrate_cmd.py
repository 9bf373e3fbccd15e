"""``epicycle calibrate``: fit uncertain LPM stiffnesses and damping to measured modes."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from epicycle.config import load_config, read_toml
from epicycle.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` subcommand."""
    p = sub.add_parser(
        "calibrate", help="fit uncertain LPM parameters to identified or measured modes"
    )
    p.add_argument("--config", required=True, help="gearbox config (TOML) to calibrate")
    p.add_argument(
        "--targets",
        required=True,
        help="measured modes: CSV (frequency_hz[,damping_ratio][,type])"
        " or the JSON of `epicycle identify`",
    )
    p.add_argument("--out", required=True, help="calibrated config to write (TOML)")
    p.add_argument(
        "--params",
        default=None,
        help="comma-separated parameter groups, or 'detailed' (one per set, body and direction;"
        " default: chosen by sensitivity)",
    )
    p.add_argument("--bounds", default=None, help="LOW,HIGH bounds of every scale (default 0.1,10)")
    p.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="PATTERN=LOW,HIGH",
        help="bounds of the groups whose name matches PATTERN (fnmatch; repeatable, first wins)",
    )
    p.add_argument(
        "--defensible-bounds",
        action="store_true",
        help="meshes ×0.5–×2, every other group ×0.1–×10 (after any --bound)",
    )
    p.add_argument(
        "--prior-weight",
        type=float,
        default=0.0,
        help="weight w of the residuals w·ln(scale) pulling every scale toward 1 (default 0)",
    )
    p.add_argument(
        "--starts", type=int, default=1, help="local fits from random starts (default 1: nominal)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    p.add_argument("--report", default=None, help="fit report JSON (default: OUT + .report.json)")
    p.add_argument("--json", action="store_true", help="print the fit report as JSON")
    p.set_defaults(func=run)


def _bounds(text: str | None) -> tuple[float, float]:
    from epicycle.models.lpm.calibration import DEFAULT_BOUNDS

    if text is None:
        return DEFAULT_BOUNDS
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError("--bounds", f"expected LOW,HIGH, got {text!r}") from None
    if not (0 < lo < 1 < hi):
        raise ConfigError("--bounds", f"need 0 < LOW < 1 < HIGH, got {text!r}")
    return lo, hi


def _patterns(args: argparse.Namespace) -> tuple[tuple[str, tuple[float, float]], ...]:
    from epicycle.models.lpm.calibration_groups import DEFENSIBLE_BOUNDS

    out = []
    for text in args.bound:
        pattern, sep, values = text.partition("=")
        if not sep or not pattern:
            raise ConfigError("--bound", f"expected PATTERN=LOW,HIGH, got {text!r}")
        out.append((pattern, _bounds(values)))
    if args.defensible_bounds:
        out += DEFENSIBLE_BOUNDS
    return tuple(out)


def _provenance(config: str, targets: str, result_json: dict[str, Any]) -> str:
    scales = ", ".join(f"{g} ×{v['scale']:.4g}" for g, v in result_json["parameters"].items())
    return (
        f"# Calibrated by `epicycle calibrate` from {config} against {targets}:\n"
        f"# scales {scales}; mean frequency error "
        f"{100 * result_json['mean_frequency_error_before']:.2f} % -> "
        f"{100 * result_json['mean_frequency_error_after']:.2f} % "
        f"({len(result_json['modes'])} modes, pairing by {result_json['pairing']}, "
        f"{result_json['starts']} start(s)).\n"
    )


def run(args: argparse.Namespace) -> int:
    """Fit, write the calibrated config and the report, print a summary."""
    from epicycle.models.lpm.calibration import calibrate
    from epicycle.models.lpm.modal_targets import read_targets
    from epicycle.models.lpm.toml_edit import set_values

    load_config(args.config)  # validate first: errors name the config file
    raw = read_toml(args.config, "config")
    targets = read_targets(args.targets)
    params = None
    if args.params:
        params = tuple(p.strip() for p in args.params.split(",") if p.strip())
    if args.starts < 1:
        raise ConfigError("--starts", f"must be ≥ 1, got {args.starts}")
    result = calibrate(
        raw,
        targets,
        params,
        bounds=_bounds(args.bounds),
        bound_patterns=_patterns(args),
        prior_weight=args.prior_weight,
        starts=args.starts,
        seed=args.seed,
    )
    report = result.to_json_dict()
    text = Path(args.config).read_text(encoding="utf-8")
    out_text = _provenance(args.config, args.targets, report) + set_values(
        text, {**result.values, **result.damping_values}
    )
    out = Path(args.out)
    out.write_text(out_text, encoding="utf-8")
    load_config(out)  # the written config must load again
    report_path = Path(args.report) if args.report else out.with_suffix(".report.json")
    report_path.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    condition = f"condition: {result.condition:.3g}"
    if result.regularised_condition is not None:
        condition += f" (with the prior w = {result.prior_weight:g}: "
        condition += f"{result.regularised_condition:.3g})"
    print(f"{result.status}  pairing: {result.pairing}  {condition}")
    if result.unidentified:
        print(f"  not seen by the targets (left unchanged by the data): {result.unidentified}")
    for g, s in result.scales.items():
        lo, hi = result.bounds_of(g)
        print(f"  {g:<24} ×{s:<10.4g} bounds [{lo:g}, {hi:g}]")
    print(f"{'target Hz':>10} {'type':>4} {'before':>9} {'after':>9} {'err %':>7}")
    for m in result.modes:
        kind = m.type or "-"
        print(
            f"{m.target_hz:>10.2f} {kind:>4} {m.model_hz_before:>9.2f} {m.model_hz_after:>9.2f}"
            f" {100 * m.error_after:>7.2f}"
        )
    print(
        f"mean |error| {100 * result.mean_error_before:.2f} % -> "
        f"{100 * result.mean_error_after:.2f} %; wrote {out} and {report_path}"
    )
    return 0
