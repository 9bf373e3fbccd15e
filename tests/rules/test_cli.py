"""``epicycle baseline`` and ``epicycle evaluate`` through the CLI entry point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from epicycle.apps import cli
from epicycle.rules.baseline import load_baseline

ROOT = Path(__file__).resolve().parents[2]
MINE = ("epicycle.apps.baseline_cmd", "epicycle.apps.evaluate_cmd")


def test_commands_are_registered() -> None:
    assert set(MINE) <= set(cli.SUBCOMMANDS)


def _generic_config(tmp_path: Path) -> Path:
    path = tmp_path / "generic.toml"
    path.write_text(
        '[recording]\nfs_hz = 5000.0\n\n[[sensors]]\nchannel = "a1"\n\n'
        '[[sensors]]\nchannel = "a2"\n',
        encoding="utf-8",
    )
    return path


def _csv(tmp_path: Path, name: str, seed: int, tone: float) -> Path:
    rng = np.random.default_rng(seed)
    k = np.arange(40_000)
    a1 = np.sin(2 * np.pi * tone * k) + 0.3 * rng.normal(size=k.size)
    a2 = 0.5 * np.sin(2 * np.pi * 2 * tone * k) + 0.3 * rng.normal(size=k.size)
    path = tmp_path / name
    pd.DataFrame({"a1": a1, "a2": a2}).to_csv(path, index=False)
    return path


def test_generic_commissioning_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = _generic_config(tmp_path)
    files = [str(_csv(tmp_path, f"h{i}.csv", i, 0.07)) for i in range(3)]
    out = tmp_path / "b.json"
    code = cli.main(
        ["baseline", "--config", str(cfg), "--out", str(out), "--from-recordings", *files, "--json"]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert "hi:unknown" in summary
    base = load_baseline(out)
    assert base.provenance.kind == "commissioned"
    assert len(base.provenance.recordings) == 3
    assert base.extractor["kind"] == "generic"
    assert set(base.extractor["reference_spectra"]) == {"a1", "a2"}


def test_generic_mode_requires_recordings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = cli.main(
        ["baseline", "--config", str(_generic_config(tmp_path)), "--out", str(tmp_path / "b.json")]
    )
    assert code == 2
    assert "--from-recordings" in capsys.readouterr().err


def test_evaluate_needs_lpm(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(
        [
            "evaluate",
            "--config",
            str(ROOT / "configs" / "minimal.toml"),
            "--baseline",
            str(tmp_path / "none.json"),
        ]
    )
    assert code == 2
    assert "lpm" in capsys.readouterr().err


def test_bad_baseline_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema_version": 0}', encoding="utf-8")
    code = cli.main(
        [
            "evaluate",
            "--config",
            str(ROOT / "configs" / "cantabria_b2b.toml"),
            "--baseline",
            str(bad),
        ]
    )
    assert code == 2
    assert "schema_version" in capsys.readouterr().err
