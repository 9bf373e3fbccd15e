"""The verdict line and summary of ``epicycle diagnose`` in every mode (generic mode: no rpm).

Generic mode used to crash after writing the JSON (``verdict_line`` formatted ``rpm_min =
None`` with ``:.0f``): exit 1 for a run that had worked. The CLI run on the real SpectraQuest
recordings checks the whole path (needs ``EPICYCLE_DATA``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from epicycle.apps.diagnose_cmd import format_summary, verdict_line

ROOT = Path(__file__).resolve().parents[2]
GENERIC = {
    "recording": "b30hz60.csv.gz",
    "verdict": "alarm",
    "operating": {"shaft": None, "rpm_min": None, "rpm_max": None, "regime": None},
    "findings": [
        {"component": "unknown", "planet": None, "indicator": "hi:unknown", "value": 47.77}
    ],
}


def test_generic_record_line_says_speed_unknown() -> None:
    assert (
        verdict_line(GENERIC)
        == "ALARM    b30hz60.csv.gz (speed unknown) — unknown: hi:unknown = 47.8"
    )


def test_gearbox_record_line_keeps_the_speed_range() -> None:
    record = {
        "recording": "run.uff",
        "verdict": "healthy",
        "operating": {"rpm_min": 589.6, "rpm_max": 590.4, "regime": "stationary"},
        "findings": [],
    }
    assert verdict_line(record) == "HEALTHY  run.uff (590–590 rpm stationary)"


def test_missing_values_never_break_the_summary() -> None:
    record = {"recording": "x", "verdict": None, "operating": None, "findings": [{"value": None}]}
    text = format_summary([record, GENERIC, {"recording": "y", "error": "bad file"}])
    assert "?        x (speed unknown) — ?: None = ?" in text
    assert "ERROR    y: bad file" in text


def test_generic_diagnose_cli_exits_0_with_a_summary(data_dir: Path, tmp_path: Path) -> None:
    sq = data_dir / "gearbox_spectraquest"
    config = ROOT / "configs" / "generic_example.toml"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    cli = [sys.executable, "-m", "epicycle.apps.cli"]
    base = tmp_path / "commissioned.json"
    healthy = [str(sq / f"h30hz{load}.csv.gz") for load in (0, 30, 90)]
    subprocess.run(
        [
            *cli,
            "-q",
            "baseline",
            "--config",
            str(config),
            "--out",
            str(base),
            "--from-recordings",
            *healthy,
        ],
        check=True,
        timeout=900,
        env=env,
    )
    out = tmp_path / "diagnosis.json"
    done = subprocess.run(
        [
            *cli,
            "diagnose",
            str(sq / "b30hz60.csv.gz"),
            "--config",
            str(config),
            "--baseline",
            str(base),
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
    )
    assert done.returncode == 0, done.stderr[-500:]
    assert "(speed unknown)" in done.stdout
    assert json.loads(out.read_text())[0]["verdict"] != "healthy"  # a broken-tooth record
