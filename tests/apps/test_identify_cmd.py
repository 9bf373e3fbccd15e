"""``epicycle identify --method oma`` end to end: files, config, JSON contract, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import write
from epicycle.apps.cli import main
from epicycle.core import Channel, Recording
from epicycle.models.lpm.modal_targets import read_targets
from tests.pipeline.modal import modal_model as mm

pytest.importorskip("h5py")

FS = 2048.0
SUN_RPM = 900.0
#: GMF of a 16/24/65 stage with fixed ring and input sun: 65 · 16/81 · f_sun.
GMF_ORDER_SUN = 65 * 16 / 81
CONFIG = """
[gearbox]
sun_teeth = 16
planet_teeth = 24
ring_teeth = 65
planets = 3
fixed = "ring"
input = "sun"

[tacho]
channel = "tacho"
shaft = "sun"
pulses_per_rev = 4
{sensors}
"""


def _config(tmp_path: Path, names: list[str]) -> Path:
    sensors = "".join(f'\n[[sensors]]\nchannel = "{n}"\n' for n in names)
    path = tmp_path / f"gearbox_{len(names)}.toml"
    path.write_text(CONFIG.format(sensors=sensors))
    return path


def _record(tmp_path: Path, duration_s: float, *, rpm_end: float = SUN_RPM, seed: int = 1) -> Path:
    n = int(duration_s * FS)
    rng = np.random.default_rng(seed)
    y = mm.modal_response(rng.normal(size=(2, n)), FS, mm.shapes(4, seed=1), mm.shapes(2, seed=2))
    rpm = np.linspace(SUN_RPM, rpm_end, n)
    sun_rev = np.cumsum(rpm / 60.0) / FS
    gmf_phase = 2 * np.pi * GMF_ORDER_SUN * sun_rev
    level = np.std(y)
    y += level * (0.6 * np.sin(gmf_phase) + 0.3 * np.sin(2 * gmf_phase + 1.0))[None]
    y += 0.02 * level * rng.normal(size=y.shape)
    tacho = np.where((4 * sun_rev) % 1.0 < 0.5, 5.0, 0.0)
    chans = [Channel(f"acc{i}", y[i], FS, "acceleration", "m/s^2") for i in range(4)]
    chans.append(Channel("tacho", tacho, FS, "tacho", "V"))
    path = tmp_path / f"run_{duration_s:g}_{rpm_end:g}.h5"
    write(Recording(chans, source="test"), path)
    return path


def test_oma_end_to_end_json_is_a_calibrate_target(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = _config(tmp_path, [f"acc{i}" for i in range(4)])
    rec = _record(tmp_path, 120.0)
    out = tmp_path / "identify.json"
    png = tmp_path / "stab.png"
    argv = [
        "identify", str(rec), "--config", str(cfg), "--method", "oma", "--band", "50:700",
        "--json", "--out", str(out), "--png", str(png),
    ]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc == json.loads(out.read_text())
    assert set(doc) == {"method", "recordings", "orders", "modes", "crossings", "harmonics_flagged"}
    assert doc["method"] == "oma"
    assert doc["recordings"] == [str(rec)]
    assert doc["orders"] == pytest.approx([GMF_ORDER_SUN * k for k in (1, 2, 3)])
    freqs = [m["frequency_hz"] for m in doc["modes"]]
    assert freqs == pytest.approx(list(mm.FN_HZ), rel=0.005)
    for m, z in zip(doc["modes"], mm.ZETA, strict=True):
        assert m["damping_ratio"] == pytest.approx(z, rel=0.10)
        assert set(m["shape"]) == {"acc0", "acc1", "acc2", "acc3"}
        assert all(len(v) == 2 for v in m["shape"].values())
        assert 0.95 < m["mpc"] <= 1.0
    gmf_hz = GMF_ORDER_SUN * SUN_RPM / 60.0
    assert sorted(doc["harmonics_flagged"]) == pytest.approx([gmf_hz, 2 * gmf_hz], rel=1e-3)
    # crossing map: order o of the sun meets mode f at 60 f / o rpm, up to the recorded speed
    for c in doc["crossings"]:
        assert c["shaft"] == "sun"
        assert c["rpm"] == pytest.approx(60 * c["frequency_hz"] / c["order"])
        assert c["rpm"] <= SUN_RPM * 1.001
    assert {(round(c["order"], 3), round(c["frequency_hz"])) for c in doc["crossings"]} >= {
        (round(GMF_ORDER_SUN, 3), 120)
    }
    targets = read_targets(out)
    assert [t.frequency_hz for t in targets] == pytest.approx(freqs)
    assert png.stat().st_size > 10_000


def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    short = _record(tmp_path, 20.0)
    cfg4 = _config(tmp_path, [f"acc{i}" for i in range(4)])
    base = ["--config", str(cfg4), "--method", "oma"]
    assert main(["identify", str(short), *base]) == 2
    assert "too short" in capsys.readouterr().err
    ramp = _record(tmp_path, 40.0, rpm_end=1500.0)
    assert main(["identify", str(ramp), *base]) == 2
    assert "not stationary" in capsys.readouterr().err
    cfg1 = _config(tmp_path, ["acc0"])
    assert main(["identify", str(short), "--config", str(cfg1), "--method", "oma"]) == 2
    assert "at least two" in capsys.readouterr().err
    ok = _record(tmp_path, 40.0)
    assert main(["identify", str(ok), *base, "--band", "700:50"]) == 2
    assert "--band" in capsys.readouterr().err
