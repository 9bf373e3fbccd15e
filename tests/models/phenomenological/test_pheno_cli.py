"""``epicycle simulate --model phenomenological`` and ``evaluate --simulator`` options."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import read
from epicycle.apps import evaluate_cmd, simulate_cmd
from epicycle.config import load_config
from epicycle.errors import ConfigError
from epicycle.models.phenomenological import simulate_phenomenological
from tests.conftest import CONFIGS

FOUR = CONFIGS / "four_planet_sun_keyphasor.toml"


def _parse(module: object, argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    module.register(sub)  # type: ignore[attr-defined]
    return parser.parse_args(argv)


def test_simulate_phenomenological_writes_the_api_record(tmp_path: Path) -> None:
    out = tmp_path / "ring.h5"
    argv = [
        "simulate", "--config", str(FOUR), "--model", "phenomenological", "--fault",
        "ring-spall", "--regime", "run-up", "--rpm-from", "600", "--rpm-to", "1500",
        "--duration", "1", "--snr-db", "6", "--seed", "3", "--out", str(out),
    ]  # fmt: skip
    args = _parse(simulate_cmd, argv)
    assert args.func(args) == 0
    rec = read(out)
    api = simulate_phenomenological(
        load_config(FOUR), seed=3, fault="ring", regime="run-up", rpm_from=600.0,
        rpm_to=1500.0, duration_s=1.0, snr_db=6.0,
    )  # fmt: skip
    for name in ("acc_ring", "tacho"):
        assert np.allclose(rec[name].samples, api.channels[name].samples)


def test_simulate_phenomenological_refuses_what_it_cannot_model(tmp_path: Path) -> None:
    for extra in (["--regime", "variable-load"], ["--fault", "planet-spall+sun-crack"]):
        argv = ["simulate", "--config", str(FOUR), "--model", "phenomenological"]
        args = _parse(simulate_cmd, [*argv, *extra, "--out", str(tmp_path / "x.h5")])
        with pytest.raises(ConfigError):
            args.func(args)


def test_evaluate_options() -> None:
    args = _parse(evaluate_cmd, ["evaluate", "--config", str(FOUR), "--baseline", "b.json"])
    assert args.simulator == "lpm"
    assert args.duration_s is None  # each simulator has its own default (8 s / 12 s)
    args = _parse(
        evaluate_cmd,
        ["evaluate", "--config", str(FOUR), "--baseline", "b.json", "--simulator",
         "phenomenological", "--machines", "2", "--mode", "zero-shot", "--severities", "1"],
    )  # fmt: skip
    assert (args.simulator, args.machines, args.mode) == ("phenomenological", 2, "zero-shot")


def test_lpm_signature_adapter() -> None:
    from epicycle.models.phenomenological import simulate_lpm_signature

    cfg = load_config(FOUR)
    a = simulate_lpm_signature(
        cfg, fault="sun-crack", noise_snr_db=6.0, seed=1, duration_s=0.5, speed_rpm=900.0,
        variant=None, tacho_joint_error_rev=0.0,
    )  # fmt: skip
    b = simulate_phenomenological(
        cfg, seed=1, fault="sun", snr_db=6.0, duration_s=0.5, speed_rpm=900.0
    )
    assert np.array_equal(a.channels["acc_ring"].samples, b.channels["acc_ring"].samples)
    with pytest.raises(ConfigError, match="load_points"):
        simulate_lpm_signature(cfg, duration_s=0.5, load_points=((0.0, 1.0),))
