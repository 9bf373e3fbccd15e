"""The ``modal`` and ``simulate`` subcommands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from epicycle.apps import modal_cmd, simulate_cmd

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "cantabria_b2b.toml"


def _parse(module: object, argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    module.register(sub)  # type: ignore[attr-defined]
    return parser.parse_args(argv)


def test_modal_json(capsys: pytest.CaptureFixture[str]) -> None:
    args = _parse(
        modal_cmd, ["modal", "--config", str(CONFIG), "--json", "--dof", "planar", "--single-set"]
    )
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rigid_body_modes"] == 1
    assert set(out["modes"][0]) == {"frequency_hz", "multiplicity", "type"}
    freqs = [m["frequency_hz"] for m in out["modes"]]
    assert freqs == sorted(freqs)
    assert sum(m["multiplicity"] for m in out["modes"]) == 17
    assert {m["multiplicity"] for m in out["modes"] if m["type"] == "T"} == {2}


def test_modal_table(capsys: pytest.CaptureFixture[str]) -> None:
    args = _parse(modal_cmd, ["modal", "--config", str(CONFIG)])
    assert args.func(args) == 0
    assert "72 DOF, 1 rigid-body mode" in capsys.readouterr().out


def test_simulate_writes_a_recording(tmp_path: Path) -> None:
    from epicycle import acquisition

    out = tmp_path / "sim.csv"
    args = _parse(
        simulate_cmd,
        ["simulate", "--config", str(CONFIG), "--regime", "run-up", "--fault", "sun-crack",
         "--rpm-from", "100", "--rpm-to", "600", "--duration", "0.2", "--fs", "5120",
         "--single-set", "--dof", "planar", "--out", str(out)],
    )  # fmt: skip
    assert args.func(args) == 0
    rec = acquisition.read(out)
    assert {"acc_ring", "tacho", "torque"} <= set(rec.channel_names)
    assert rec["acc_ring"].n_samples == 1024


def test_cli_choices_mirror_the_model_names() -> None:
    # the CLI keeps its own tuples so that building the parser does not import the models
    from epicycle.models.lpm.defects import FAULTS
    from epicycle.models.scenarios import REGIMES

    assert simulate_cmd.REGIMES == REGIMES
    assert simulate_cmd.FAULTS == FAULTS
