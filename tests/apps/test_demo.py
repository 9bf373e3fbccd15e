"""`epicycle demo` runs the whole product end to end (small settings)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from epicycle.apps.cli import main
from epicycle.apps.demo import FLEET


@pytest.mark.slow
def test_demo_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    code = main(
        ["demo", "--out", str(out), "--duration", "8", "--baseline-runs", "8", "--workers", "1"]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "recording" in text
    assert "simulated" in text
    files = sorted(p.name for p in (out / "fleet").iterdir())
    assert files == sorted(m.name + m.suffix for m in FLEET)
    diagnoses = json.loads((out / "diagnosis.json").read_text())
    assert len(diagnoses) == len(FLEET)
    assert all(d["verdict"] in {"healthy", "alert", "alarm"} for d in diagnoses)
    assert (out / "report" / "index.md").is_file()
    assert (out / "baseline.json").is_file()
    rrd = out / "demo.rrd"
    try:
        import rerun  # noqa: F401
    except ImportError:
        assert not rrd.exists()
        return
    # the viewer file of the planet-spall run-up, within the 50 MB
    assert 0 < rrd.stat().st_size <= 50 * 1024 * 1024
    assert f"open with: rerun {rrd}" in text
    import rerun as rr

    paths = {str(c.entity_path) for c in rr.chunk.RrdReader(rrd).stream()}
    assert {"/orders/map", "/orders/spectrum", "/speed/rpm", "/events"} <= paths
    assert any(p.startswith("/indicators/hi_") for p in paths)
