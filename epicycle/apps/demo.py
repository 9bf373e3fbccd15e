"""``epicycle demo``: the main job end to end.

Until diagnosis lands (apps issue) the demo prints the kinematics of the study's bench:
shaft speeds, mesh and fault frequencies, orders and the dominant ring-sensor lines.
"""

from __future__ import annotations

import argparse

from epicycle.apps.kinematics_cmd import format_table
from epicycle.config import load_config
from epicycle.kinematics import GearTrain
from epicycle.resources import config_path


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    p = sub.add_parser("demo", help="run the main job end to end on the study's bench")
    p.add_argument("--speed-rpm", type=float, default=1498.5, help="input speed, rpm")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the bench's kinematics table."""
    cfg = load_config(config_path("cantabria_b2b.toml"))
    train = GearTrain.from_config(cfg)
    print("epicycle demo — the study's back-to-back bench, test set")
    print(format_table(train, train.frequencies(args.speed_rpm)))
    return 0
