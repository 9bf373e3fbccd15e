"""``epicycle calibrate``: recovery of known parameters, MAC pairing, the shipped bench configs."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from epicycle.apps.cli import main
from epicycle.config import config_from_dict, load_config, read_toml
from epicycle.errors import ConfigError
from epicycle.models.lpm.assembly import assemble
from epicycle.models.lpm.calibration import (
    _Problem,
    calibrate,
    fit_rayleigh,
    linear_stiffness,
    scaled_values,
)
from epicycle.models.lpm.modal import modal, modes_of
from epicycle.models.lpm.modal_targets import TargetMode, mac_matrix, pair_modes, read_targets
from epicycle.models.lpm.params import model_params
from epicycle.models.lpm.study_modes import (
    BENCH_MEASURED_MODES,
    STUDY_MODEL_MODES,
    type_matched_errors,
)
from epicycle.models.lpm.toml_edit import set_values

CONFIGS = Path(__file__).resolve().parents[3] / "configs"
BENCH = CONFIGS / "cantabria_b2b.toml"
CALIBRATED = CONFIGS / "cantabria_b2b_calibrated.toml"
HAMMER = CONFIGS / "cantabria_b2b_hammer_modes.csv"


def _single_set_raw() -> dict[str, Any]:
    """The bench's test set alone, planar (18 DOF): the small model of these tests."""
    raw = read_toml(BENCH, "config")
    del raw["lpm"]["bench"]
    raw["lpm"]["dof"] = "planar"
    return raw


def _perturbed(raw: dict[str, Any], scales: dict[str, float]) -> dict[str, Any]:
    out = copy.deepcopy(raw)
    for path, value in scaled_values(raw, scales).items():
        *head, last = path.split(".")
        node = out
        for part in head:
            node = node[part]
        node[last] = value
    return out


def _modes(raw: dict[str, Any]):  # type: ignore[no-untyped-def]
    return modes_of(assemble(model_params(config_from_dict(raw))))


@pytest.mark.parametrize("starts", [1, 3])
def test_recovers_a_known_perturbation(starts: int) -> None:
    raw = _single_set_raw()
    truth = {"sun_mesh": 1.25, "bearing": 0.8, "planet_bearing": 1.4}
    modes = _modes(_perturbed(raw, truth)).modes
    targets = tuple(TargetMode(m.frequency_hz, None, m.type) for m in modes)
    result = calibrate(raw, targets, tuple(truth), starts=starts)
    assert result.starts == starts
    for group, scale in truth.items():
        assert result.scales[group] == pytest.approx(scale, rel=1e-3)
    assert result.mean_error_before > 0.02  # the perturbation is visible
    assert result.mean_error_after < 1e-6


def test_a_parameter_the_targets_do_not_see_is_reported() -> None:
    raw = _single_set_raw()
    rotational = tuple(
        TargetMode(m.frequency_hz, None, m.type) for m in _modes(raw).modes if m.type == "R"
    )
    result = calibrate(raw, rotational, ("ring_mesh", "bearing"))  # bearings: translation only
    assert result.unidentified == ("bearing",)
    assert result.scales["ring_mesh"] == pytest.approx(1.0, rel=1e-6)


def test_analytic_sensitivities_match_finite_differences() -> None:
    raw = _single_set_raw()
    lin = linear_stiffness(raw, ("sun_mesh", "ring_mesh", "bearing"))
    targets = tuple(TargetMode(m.frequency_hz, None, m.type) for m in _modes(raw).modes)
    problem = _Problem(lin, targets, [], np.zeros((0, lin.assembly.n_dof)))
    x = np.log([1.1, 0.9, 1.2])
    _, J = problem.residual_and_jac(x)
    h = 1e-6
    for g in range(3):
        dx = np.zeros(3)
        dx[g] = h
        fd = (problem.residual_and_jac(x + dx)[0] - problem.residual_and_jac(x - dx)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, g], fd, rtol=1e-5, atol=1e-8)


def test_mac_pairing_survives_shuffled_frequencies() -> None:
    raw = _single_set_raw()
    model = _modes(raw)
    measured = _modes(_perturbed(raw, {"sun_mesh": 1.1}))
    asm = assemble(model_params(config_from_dict(raw)))
    picks = [i for i, m in enumerate(measured.modes) if m.multiplicity == 1][:6]
    rows = np.eye(asm.n_dof)
    shapes = [measured.modes[i].shapes[:, 0].astype(complex) for i in picks]
    shuffled_hz = np.asarray([measured.modes[i].frequency_hz for i in picks])[::-1].copy()
    types = [None] * len(picks)
    model_hz = np.asarray([m.frequency_hz for m in model.modes])
    model_types = [m.type for m in model.modes]
    mac = mac_matrix(list(shapes), [rows @ m.shapes for m in model.modes])
    by_mac = pair_modes(shuffled_hz, types, model_hz, model_types, mac)
    assert list(by_mac) == picks  # the shapes find their modes whatever the frequencies say
    by_freq = pair_modes(shuffled_hz, types, model_hz, model_types)
    assert list(by_freq) != picks  # and frequency alone would be fooled


def test_pairing_respects_types() -> None:
    idx = pair_modes(np.array([100.0, 110.0]), ["T", "R"], np.array([101.0, 109.0]), ["R", "T"])
    assert list(idx) == [1, 0]
    with pytest.raises(ConfigError, match="by type"):
        pair_modes(np.array([100.0]), ["P"], np.array([101.0]), ["R"])


def test_rayleigh_fit_recovers_alpha_beta() -> None:
    f = np.array([50.0, 200.0, 800.0])
    w = 2 * np.pi * f
    alpha, beta = 3.0, 2e-5
    a, b = fit_rayleigh(f, alpha / (2 * w) + beta * w / 2)
    assert a == pytest.approx(alpha, rel=1e-9)
    assert b == pytest.approx(beta, rel=1e-9)


def test_toml_edit_keeps_comments_and_round_trips() -> None:
    text = BENCH.read_text(encoding="utf-8")
    new = set_values(
        text,
        {
            "lpm.mesh.sun_planet_stiffness_n_per_m": 1.234e8,
            "lpm.damping.frequency_low_hz": 76.0,
            "lpm.bench.sun_shaft.torsional_stiffness_nm_per_rad": 4.0e4,
        },
    )
    cfg = config_from_dict(__import__("tomllib").loads(new))
    assert cfg.lpm is not None
    assert cfg.lpm.bench is not None
    assert cfg.lpm.mesh.sun_planet_stiffness_n_per_m == 1.234e8
    assert cfg.lpm.damping.frequency_low_hz == 76.0
    assert cfg.lpm.bench.sun_shaft.torsional_stiffness_nm_per_rad == 4.0e4
    assert "# base radius" in new
    assert new.count("\n") == text.count("\n") + 1


def _bench_modes(path: Path) -> list[tuple[float, str]]:
    return modal(load_config(path)).typed_frequencies()  # coincident twins counted twice


def test_published_config_against_table_2_7_is_pinned() -> None:
    # No reading of the study's parameters reproduces Table 2.7 (docs/lpm_reading.md): the
    # published config holds the physically consistent reading; this pins its distance so
    # that a change to the model or the config shows up here.
    errors = type_matched_errors(_bench_modes(BENCH), STUDY_MODEL_MODES)
    assert len(errors) == 18
    assert np.mean(errors) == pytest.approx(3.681, rel=1e-3)


@pytest.mark.xfail(strict=True, reason="no reading reproduces Table 2.7 (docs/lpm_reading.md)")
def test_published_config_reproduces_table_2_7_within_3_percent() -> None:
    assert np.mean(type_matched_errors(_bench_modes(BENCH), STUDY_MODEL_MODES)) <= 0.03


def test_calibrated_config_against_table_3_1() -> None:
    errors = type_matched_errors(_bench_modes(CALIBRATED), BENCH_MEASURED_MODES)
    assert len(errors) == 20
    assert np.mean(errors) == pytest.approx(0.0431, abs=5e-4)  # documented in the config


@pytest.mark.xfail(
    strict=True,
    reason="best typed fit is 4.3 % with scales down to ×0.001; within bearings ×0.1–×10 and"
    " meshes ×0.5–×2 the floor is 97 % (docs/lpm_reading.md, test_calibration_groups.py)",
)
def test_calibrated_config_meets_2_percent() -> None:
    assert np.mean(type_matched_errors(_bench_modes(CALIBRATED), BENCH_MEASURED_MODES)) <= 0.02


def test_hammer_targets_file() -> None:
    targets = read_targets(HAMMER)
    assert [(t.frequency_hz, t.type) for t in targets] == list(BENCH_MEASURED_MODES)
    assert targets[13].damping_ratio == pytest.approx(0.0008)


def test_cli_writes_a_loadable_calibrated_config(tmp_path: Path) -> None:
    out = tmp_path / "c2.toml"
    code = main(
        ["calibrate", "--config", str(BENCH), "--targets", str(HAMMER), "--out", str(out),
         "--params", "restraint,sun_shaft"]
    )  # fmt: skip
    assert code == 0
    cfg = load_config(out)
    report = __import__("json").loads(out.with_suffix(".report.json").read_text())
    s = report["parameters"]["restraint"]["scale"]
    assert cfg.lpm is not None
    assert cfg.lpm.bench is not None
    assert cfg.lpm.bench.test_ring_torsional_stiffness_nm_per_rad == pytest.approx(
        7.9e6 * s, rel=1e-5
    )
    assert cfg.lpm.damping.frequency_low_hz == 76.0
    assert report["mean_frequency_error_after"] < report["mean_frequency_error_before"]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("frequency_hz,damping_ratio\n", "no target modes"),
        ("frequency_hz\n100\nnan\n", "row 3: frequency_hz must be finite"),
        ("frequency_hz\n100\n200\n", "2 target modes for 3 parameters"),
        ("hz\n100\n", "frequency_hz column"),
        ("frequency_hz,damping_ratio\n100,abc\n", "damping_ratio is not a number"),
    ],
)
def test_bad_targets_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, message: str
) -> None:
    targets = tmp_path / "t.csv"
    targets.write_text(content)
    out = str(tmp_path / "o.toml")
    argv = ["calibrate", "--config", str(BENCH), "--targets", str(targets), "--out", out]
    argv += ["--params", "sun_mesh,ring_mesh,bearing"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert str(targets) in err or "targets" in err


def test_study_convention_is_the_hand_converted_physical_model() -> None:
    raw = read_toml(BENCH, "config")
    study = copy.deepcopy(raw)
    study["lpm"]["convention"] = "study"
    hand = copy.deepcopy(raw)
    lpm = hand["lpm"]
    for body in ("sun", "ring", "carrier", "planet"):
        t = lpm[body]
        r2 = t["radius_m"] ** 2
        t["tilting_inertia_kgm2"] = t["inertia_kgm2"]
        t["inertia_kgm2"] *= 2
        t["torsional_stiffness_nm_per_rad"] = t.get("torsional_stiffness_nm_per_rad", 0.0) * r2
        t["tilting_stiffness_nm_per_rad"] *= r2
        for s in ("reaction", "test"):
            over = lpm["bench"].get(s, {}).get(body, {})
            if "tilting_stiffness_nm_per_rad" in over:
                over["tilting_stiffness_nm_per_rad"] *= r2
    lpm["bench"]["test_ring_torsional_stiffness_nm_per_rad"] *= lpm["ring"]["radius_m"] ** 2
    for shaft, body in (("sun_shaft", "sun"), ("carrier_shaft", "carrier")):
        lpm["bench"][shaft]["torsional_stiffness_nm_per_rad"] *= lpm[body]["radius_m"] ** 2
    f_study = [m.frequency_hz for m in _modes(study).modes]
    f_hand = [m.frequency_hz for m in _modes(hand).modes]
    np.testing.assert_allclose(f_study, f_hand, rtol=1e-9)
    assert f_study[0] < 100.0  # the restraint on ρ is 7.9e6·r² N·m/rad: the ring mode drops


def test_convention_is_validated() -> None:
    raw = read_toml(BENCH, "config")
    raw["lpm"]["convention"] = "thesis"
    with pytest.raises(ConfigError, match="convention"):
        config_from_dict(raw)


def test_identify_json_targets(tmp_path: Path) -> None:
    doc = {
        "method": "obma",
        "recordings": ["r.uff"],
        "orders": [65.0],
        "modes": [
            {"frequency_hz": 76.0, "damping_ratio": 0.01, "mpc": 0.9, "stable_orders": 5,
             "shape": {"test.ring.u": [1.0, 0.0], "acc_ring": [0.2, -0.1]}},
            {"frequency_hz": 136.0, "damping_ratio": 0.02, "type": "R"},
        ],
        "crossings": [],
        "harmonics_flagged": [],
    }  # fmt: skip
    path = tmp_path / "identify.json"
    path.write_text(__import__("json").dumps(doc))
    targets = read_targets(path)
    assert [t.frequency_hz for t in targets] == [76.0, 136.0]
    assert targets[0].shape == {"test.ring.u": 1 + 0j, "acc_ring": 0.2 - 0.1j}
    assert targets[1].type == "R"
    assert targets[0].type is None
    doc["modes"][0]["shape"]["acc_ring"] = [0.2]  # type: ignore[index]
    path.write_text(__import__("json").dumps(doc))
    with pytest.raises(ConfigError, match=r"modes\[0\].shape.acc_ring: expected \[re, im\]"):
        read_targets(path)


def test_toml_edit_appends_missing_keys_and_tables() -> None:
    text = "[a]\nx = 1.0  # keep\n\n[b]\ny = 2\n"
    new = set_values(text, {"a.x": 3.5, "a.z": 1e-7, "c.d.w": 2.0})
    doc = __import__("tomllib").loads(new)
    assert doc == {"a": {"x": 3.5, "z": 1e-7}, "b": {"y": 2}, "c": {"d": {"w": 2.0}}}
    assert "x = 3.5  # keep" in new


def test_calibration_pairs_by_mac_when_targets_carry_shapes() -> None:
    raw = _single_set_raw()
    truth = {"ring_mesh": 0.7, "bearing": 1.3}
    perturbed = _perturbed(raw, truth)
    asm = assemble(model_params(config_from_dict(perturbed)))
    targets = tuple(
        TargetMode(
            m.frequency_hz,
            None,
            None,
            {
                name: complex(v)
                for name, v in zip(asm.dof_names, asm.T @ m.shapes[:, 0], strict=True)
            },
        )
        for m in _modes(perturbed).modes  # a pair's first vector: MAC spans the model's pair
    )
    result = calibrate(raw, targets, tuple(truth))
    assert result.pairing == "type + MAC"
    for group, scale in truth.items():
        assert result.scales[group] == pytest.approx(scale, rel=1e-3)
