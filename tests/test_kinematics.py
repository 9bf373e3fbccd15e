"""Kinematics: Willis' equation, docs/spec.md §2 identities and check values, phasing, sidebands."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from epicycle.apps.cli import main
from epicycle.kinematics import (
    GearTrain,
    PlanetaryStage,
    classify_phasing,
    dominant_lines,
    mesh_phases,
    ring_sensor_lines,
)
from tests.conftest import CONFIGS

MEMBERS = ("sun", "carrier", "ring")
PAIRS = [(f, i) for f in MEMBERS for i in MEMBERS if f != i]


@st.composite
def stages(draw: Any) -> PlanetaryStage:
    zs = draw(st.integers(5, 120))
    zp = draw(st.integers(5, 120))
    zr = zs + 2 * zp + draw(st.integers(-2, 2))
    n = draw(st.integers(1, 7))
    fixed, inp = draw(st.sampled_from(PAIRS))
    return PlanetaryStage.equally_spaced(zs, zp, zr, n, fixed, inp)  # type: ignore[arg-type]


@given(stages(), st.floats(1.0, 6000.0))
def test_willis_and_identities(stage: PlanetaryStage, rpm: float) -> None:
    w = stage.unit_speeds()
    zs, zp, zr, n = stage.sun_teeth, stage.planet_teeth, stage.ring_teeth, stage.n_planets
    assert w[stage.fixed] == 0.0
    assert w[stage.input] == 1.0
    assert (w["sun"] - w["carrier"]) * zs == pytest.approx(-(w["ring"] - w["carrier"]) * zr)
    assert (w["planet"] - w["carrier"]) * zp == pytest.approx((w["ring"] - w["carrier"]) * zr)
    kin = GearTrain(stage).frequencies(rpm)
    f = {k: v for k, v in kin.shafts_hz.items()}
    fm = kin.gmf_hz
    fin = rpm / 60
    sign = dict(w)
    fs, fc, fr = (sign[m] * fin for m in ("sun", "carrier", "ring"))
    assert fm == pytest.approx(zs * abs(fs - fc))
    assert fm == pytest.approx(zr * abs(fr - fc))
    assert f["planet_relative"] == pytest.approx(fm / zp)
    assert kin.fault_hz["sun"] == pytest.approx(n * fm / zs)
    assert kin.fault_hz["planet"] == pytest.approx(fm / zp)
    assert kin.fault_hz["planet_both_flanks"] == pytest.approx(2 * fm / zp)
    assert kin.fault_hz["ring"] == pytest.approx(n * fm / zr)
    assert kin.planet_pass_hz == pytest.approx(n * abs(fr - fc))
    assert all(v >= 0 for v in f.values())
    for shaft in MEMBERS:
        o = kin.orders[shaft]
        if f[shaft] == 0:
            assert o["gmf"] is None
        else:
            assert o["gmf"] == pytest.approx(fm / f[shaft])


def test_spec_check_values(minimal_config: Any) -> None:
    kin = GearTrain.from_config(minimal_config).frequencies(1498.5)
    assert kin.shafts_hz["sun"] == pytest.approx(24.975)
    assert kin.shafts_hz["carrier"] == pytest.approx(4.9333, abs=1e-4)
    assert kin.gmf_hz == pytest.approx(320.67, abs=0.005)
    assert kin.fault_hz["sun"] == pytest.approx(60.13, abs=0.005)
    assert kin.fault_hz["planet"] == pytest.approx(13.36, abs=0.005)
    assert kin.fault_hz["ring"] == pytest.approx(14.80, abs=0.005)
    assert kin.planet_pass_hz == pytest.approx(14.80, abs=0.005)
    assert kin.dominant_line_hz[0] == pytest.approx(325.6, abs=0.05)
    sun, carrier = kin.orders["sun"], kin.orders["carrier"]
    assert sun["gmf"] == pytest.approx(12.840, abs=5e-4)
    assert sun["sun"] == pytest.approx(2.407, abs=5e-4)
    assert carrier["gmf"] == pytest.approx(65.0)
    assert carrier["sun"] == pytest.approx(12.1875)
    assert carrier["planet"] == pytest.approx(2.708, abs=5e-4)
    assert carrier["ring"] == pytest.approx(3.0)


def test_surviving_lines_are_multiples_of_n_for_equal_spacing() -> None:
    stage = PlanetaryStage.equally_spaced(16, 24, 65, 3)
    lines = ring_sensor_lines(stage, harmonics=3)
    assert lines
    assert all(line.carrier_order % 3 == 0 for line in lines)
    best = dominant_lines(lines)
    assert [b.carrier_order for b in best] == [66, 129, 195]
    # |f_max − f_m| ≤ N·fc/2 (docs/spec.md §2)
    assert all(abs(b.sideband) <= 1.5 for b in best)


def test_unequal_spacing_keeps_other_orders() -> None:
    angles = tuple(math.radians(a) for a in (0.0, 360 * 30 / 81, 360 * 51 / 81))
    stage = PlanetaryStage(16, 24, 65, angles)
    lines = ring_sensor_lines(stage, harmonics=1)
    assert any(line.carrier_order % 3 != 0 for line in lines)
    assert classify_phasing(stage).spacing == "unequal"


def test_phasing_classification() -> None:
    seq = classify_phasing(PlanetaryStage.equally_spaced(16, 24, 65, 3))
    assert (seq.spacing, seq.phasing) == ("equal", "sequential")
    in_phase = classify_phasing(PlanetaryStage.equally_spaced(21, 18, 57, 3))  # 57/3 = 19
    assert (in_phase.spacing, in_phase.phasing) == ("equal", "in-phase")
    assert seq.case == "equally spaced, sequentially phased"


def test_mesh_phases_match_spec_formula() -> None:
    stage = PlanetaryStage.equally_spaced(16, 24, 65, 3)
    ph = mesh_phases(stage)
    assert ph["ring"] == pytest.approx(np.mod(65 * np.arange(3) / 3, 1))
    assert ph["sun"] == pytest.approx(np.mod(-16 * np.arange(3) / 3, 1))


def test_parallel_stage_orders() -> None:
    stage = PlanetaryStage.equally_spaced(16, 24, 65, 3)
    train = GearTrain(stage, (("hss", "carrier", 90, 18),))
    assert abs(train.ratio("hss", "carrier")) == pytest.approx(5.0)
    orders = train.orders("hss")
    assert orders["gmf"] == pytest.approx(13.0)  # 65 per carrier rev / 5
    assert train.event_rates()["gmf_hss"] == pytest.approx(90 * abs(train.ratio("carrier")))


def test_fixed_shaft_cannot_be_reference() -> None:
    train = GearTrain(PlanetaryStage.equally_spaced(16, 24, 65, 3))
    with pytest.raises(ValueError, match="fixed"):
        train.ratio("sun", reference="ring")


def test_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        ["kinematics", "--config", str(CONFIGS / "minimal.toml"), "--speed-rpm", "1498.5", "--json"]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {
        "input_rpm",
        "shafts_hz",
        "gmf_hz",
        "fault_hz",
        "planet_pass_hz",
        "orders",
        "dominant_line_hz",
    }
    assert set(out["shafts_hz"]) >= {"sun", "carrier", "ring", "planet", "planet_relative"}
    assert set(out["orders"]) >= {"sun", "carrier", "ring"}
    assert out["gmf_hz"] == pytest.approx(320.667, abs=1e-3)
    assert len(out["dominant_line_hz"]) == 3


def test_cli_bad_config_exits_2(tmp_path: Any, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text((CONFIGS / "minimal.toml").read_text().replace("planets = 3", "planets = 4"))
    assert main(["kinematics", "--config", str(bad), "--json"]) == 2
    assert "gearbox.planets" in capsys.readouterr().err
