"""Identify → calibrate round trip: OMA of a perturbed LPM's response recovers the perturbation."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import write
from epicycle.apps.cli import main
from epicycle.config import config_from_dict
from epicycle.core import Channel, Recording
from epicycle.models.lpm.assembly import assemble
from epicycle.models.lpm.calibration import calibrate
from epicycle.models.lpm.modal import modes_of
from epicycle.models.lpm.modal_targets import read_targets
from epicycle.models.lpm.params import model_params
from tests.models.lpm.test_calibration import _perturbed, _single_set_raw
from tests.pipeline.modal import modal_model as mm

pytest.importorskip("h5py")

FS = 25600.0
ZETA = 0.02


@pytest.mark.slow
def test_identify_then_calibrate_recovers_a_sun_mesh_perturbation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    raw = _single_set_raw()
    raw["lpm"]["dof"] = "torsional"
    truth = 1.2
    perturbed = _perturbed(raw, {"sun_mesh": truth})
    modes = modes_of(assemble(model_params(config_from_dict(perturbed))))
    # The perturbed LPM's exact linear response to random forces on every DOF, by modal
    # superposition of its M-orthonormal modes with 2 % modal damping (each mode integrated
    # exactly); channels are the model's DOFs.
    phi = np.hstack([m.shapes for m in modes.modes])
    fn = np.concatenate([[m.frequency_hz] * m.multiplicity for m in modes.modes])
    n = int(40 * FS)
    rng = np.random.default_rng(11)
    force = rng.normal(size=(phi.shape[0], n))
    y = mm.modal_response(force, FS, phi, phi, fn, np.full(fn.size, ZETA))
    y += 0.01 * np.std(y) * rng.normal(size=y.shape)
    names = [f"dof{i}" for i in range(phi.shape[0])]
    rec = tmp_path / "lpm.h5"
    write(
        Recording(
            [Channel(c, v, FS, "acceleration", "m/s^2") for c, v in zip(names, y, strict=True)]
        ),
        rec,
    )
    cfg = tmp_path / "generic.toml"
    cfg.write_text("".join(f'[[sensors]]\nchannel = "{c}"\n\n' for c in names))
    out = tmp_path / "identify.json"
    argv = ["identify", str(rec), "--config", str(cfg), "--method", "oma", "--band", "200:12000",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    doc = json.loads(out.read_text())
    got = [m["frequency_hz"] for m in doc["modes"]]
    assert got == pytest.approx([m.frequency_hz for m in modes.modes], rel=0.005)
    for m in doc["modes"]:
        assert m["damping_ratio"] == pytest.approx(ZETA, rel=0.10)
    result = calibrate(copy.deepcopy(raw), read_targets(out), ("sun_mesh",))
    assert result.scales["sun_mesh"] == pytest.approx(truth, rel=0.01)
    assert result.mean_error_before > 0.02
    assert result.mean_error_after < 0.005
