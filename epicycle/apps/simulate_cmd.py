"""``epicycle simulate``: LPM simulation of a regime and fault → a recording file."""

from __future__ import annotations

import argparse
import logging

from epicycle.config import load_config

log = logging.getLogger(__name__)

REGIMES = ("stationary", "run-up", "run-down", "variable-load", "variable-speed")
FAULTS = ("none", "planet-spall", "sun-crack", "ring-spall", "planet-spall+sun-crack")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subcommand."""
    p = sub.add_parser("simulate", help="LPM simulation → recording file (format from extension)")
    p.add_argument("--config", required=True, help="gearbox config (TOML)")
    p.add_argument("--regime", choices=REGIMES, default="stationary")
    p.add_argument("--fault", choices=FAULTS, default="none")
    p.add_argument("--severity", type=float, default=1.0, help="defect size (1 = the study's)")
    p.add_argument("--speed-rpm", type=float, default=None, help="input-member speed, rpm")
    p.add_argument("--rpm-from", type=float, default=None, help="ramp/saw-tooth start, rpm")
    p.add_argument("--rpm-to", type=float, default=None, help="ramp/saw-tooth end, rpm")
    p.add_argument("--load-nm", type=float, default=300.0, help="load torque, N·m")
    p.add_argument("--duration", type=float, default=10.0, help="seconds")
    p.add_argument("--fs", type=float, default=20480.0, help="sample rate, Hz")
    p.add_argument("--seed", type=int, default=None, help="noise seed")
    p.add_argument("--snr-db", type=float, default=None, help="measurement noise SNR, dB")
    p.add_argument("--tacho-joint-error-rev", type=float, default=0.0, help="tape-joint shift")
    p.add_argument("--dof", choices=("planar", "3d", "torsional"), default=None)
    p.add_argument("--single-set", action="store_true", help="ignore [lpm.bench]")
    p.add_argument("--out", required=True, help="output recording (.uff, .mat, .csv, .h5, ...)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate and write the recording."""
    from epicycle.acquisition import write
    from epicycle.models import simulate

    cfg = load_config(args.config)
    rec = simulate(
        cfg,
        regime=args.regime,
        fault=args.fault,
        severity=args.severity,
        speed_rpm=args.speed_rpm,
        rpm_from=args.rpm_from,
        rpm_to=args.rpm_to,
        load_nm=args.load_nm,
        duration_s=args.duration,
        fs_hz=args.fs,
        seed=args.seed,
        noise_snr_db=args.snr_db,
        tacho_joint_error_rev=args.tacho_joint_error_rev,
        variant=args.dof,
        bench=False if args.single_set else None,
    )
    write(rec, args.out)
    log.info("wrote %s (%d channels, %.1f s)", args.out, len(rec.channels), rec.duration_s)
    return 0
