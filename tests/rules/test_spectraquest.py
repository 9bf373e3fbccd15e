"""Generic mode end to end on real recordings (SpectraQuest gearbox, healthy vs broken tooth).

Fixed-axis gearbox, no tacho, unknown fs and geometry: a baseline commissioned on some
healthy loads must flag the broken-tooth files at every load and not the held-back healthy
ones. Files are read with pandas directly (no dependency on the acquisition readers).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from epicycle.config import GearboxConfig, load_config
from epicycle.core import Channel, Recording
from epicycle.rules import commission_recordings
from epicycle.rules.baseline import baseline_from_dict
from epicycle.rules.diagnosis import diagnose
from epicycle.rules.ruleset import load_rules

ROOT = Path(__file__).resolve().parents[2]
LOADS = (0, 30, 60, 90)


@pytest.fixture(scope="module")
def generic_cfg() -> GearboxConfig:
    return load_config(ROOT / "configs" / "generic_example.toml")


@pytest.fixture(scope="module")
def recordings(data_dir: Path, generic_cfg: GearboxConfig) -> dict[str, Recording]:
    folder = data_dir / "gearbox_spectraquest"
    fs = generic_cfg.recording.fs_hz
    assert fs is not None
    out = {}
    for cond in "hb":
        for load in LOADS:
            name = f"{cond}30hz{load}"
            df = pd.read_csv(folder / f"{name}.csv.gz")
            chans = [Channel(c, df[c].to_numpy(dtype=float), fs, "acceleration") for c in df]
            out[name] = Recording(chans, source=name)
    return out


@pytest.mark.parametrize(
    "train",
    [(0, 30, 90), (0, 30, 60), (0, 90)],
    ids=["interpolate-60", "extrapolate-90", "two-loads"],
)
def test_commissioned_baseline_flags_broken_tooth_only(
    recordings: dict[str, Recording], generic_cfg: GearboxConfig, train: tuple[int, ...]
) -> None:
    rules = load_rules()
    base = commission_recordings([recordings[f"h30hz{x}"] for x in train], generic_cfg, rules=rules)
    base = baseline_from_dict(base.to_json_dict())  # what a user loads from disk
    verdicts, windows = {}, []
    for name, rec in recordings.items():
        if name.startswith("h") and int(name[5:]) in train:
            continue
        d = diagnose(rec, generic_cfg, base, rules)
        verdicts[name] = d.verdict
        assert all(f.component == "unknown" for f in d.findings)
        if name.startswith("h"):
            windows.append(d.indicators["hi:unknown"])
    assert all(verdicts[f"b30hz{x}"] == "alarm" for x in LOADS), verdicts
    held_back = [n for n in verdicts if n.startswith("h")]
    assert held_back
    assert all(verdicts[n] == "healthy" for n in held_back), verdicts
    assert np.all(np.array(windows) < base.health["unknown"].alert)
