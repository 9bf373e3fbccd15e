"""Detailed calibration groups, per-group bounds, the prior, twins, and the independent check."""

from __future__ import annotations

import importlib.util
import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.linalg

from epicycle.apps.cli import main
from epicycle.config import config_from_dict, load_config, read_toml
from epicycle.errors import ConfigError
from epicycle.models.lpm.assembly import assemble
from epicycle.models.lpm.calibration import calibrate, linear_stiffness
from epicycle.models.lpm.calibration_groups import (
    PARAMETER_SETS,
    expand,
    group_bounds,
    scaled_values,
    set_value,
)
from epicycle.models.lpm.modal import modal, modes_of
from epicycle.models.lpm.modal_targets import TargetMode, read_targets
from epicycle.models.lpm.params import model_params
from epicycle.models.lpm.study_modes import BENCH_MEASURED_MODES, type_matched_errors
from tests.models.lpm.test_calibration import BENCH, HAMMER, _single_set_raw

DOCS = Path(__file__).resolve().parents[3] / "docs"


def _bench_raw() -> dict[str, Any]:
    return read_toml(BENCH, "config")


def _apply(raw: dict[str, Any], scales: dict[str, float]) -> dict[str, Any]:
    out = _deep(raw)
    for path, value in scaled_values(raw, scales).items():
        set_value(out, path, value)
    return out


def _deep(raw: dict[str, Any]) -> dict[str, Any]:
    return {k: _deep(v) if isinstance(v, dict) else v for k, v in raw.items()}


def _targets(raw: dict[str, Any]) -> tuple[TargetMode, ...]:
    modes = modes_of(assemble(model_params(config_from_dict(raw))))
    return tuple(TargetMode(f, None, t) for f, t in modes.typed_frequencies())


def test_per_set_groups_write_overrides_and_leave_the_other_set_alone() -> None:
    raw = _bench_raw()
    values = scaled_values(raw, {"test_ring_radial": 2.0, "reaction_sun_tilt": 0.5})
    assert values == {
        "lpm.bench.test.ring.bearing_stiffness_n_per_m": 2 * 8e8,
        # the reaction set's sun tilt is overridden in the config: read from the override
        "lpm.bench.reaction.sun.tilting_stiffness_nm_per_rad": 0.5 * 6e9,
    }
    params = model_params(config_from_dict(_apply(raw, {"test_ring_radial": 2.0})))
    reaction, test = params.sets
    assert test.ring.bearing_n_per_m == 1.6e9
    assert reaction.ring.bearing_n_per_m == 8e8


def test_detailed_groups_recover_a_per_set_perturbation_of_the_bench() -> None:
    raw = _bench_raw()
    truth = {"test_ring_radial": 1.3, "reaction_carrier_axial": 0.8, "sun_shaft_torsional": 1.5}
    targets = _targets(_apply(raw, truth))
    result = calibrate(raw, targets, tuple(truth), bounds=(0.2, 5.0))
    for group, scale in truth.items():
        assert result.scales[group] == pytest.approx(scale, rel=1e-3)
    assert result.mean_error_after < 1e-6


def test_the_detailed_set_covers_every_stiffness_once() -> None:
    raw = _bench_raw()
    groups = expand(("detailed",))
    assert groups == PARAMETER_SETS["detailed"]
    lin = linear_stiffness(raw, groups)  # raises if two groups overlap or one enters non-linearly
    # what no group scales: only the reaction ring's bolted (rigid) torsion
    rest = lin.K_rest
    j = lin.assembly.dof_names.index("reaction.ring.u")
    rigid = np.zeros_like(rest)
    rigid[j, j] = rest[j, j]
    np.testing.assert_allclose(rest, rigid, atol=1e-6 * np.abs(rest).max())
    assert rest[j, j] == pytest.approx(1e10 / 0.1247**2)


def test_overlapping_groups_are_refused() -> None:
    raw = _bench_raw()
    with pytest.raises(ConfigError, match="overlaps"):
        linear_stiffness(raw, ("bearing", "test_sun_radial"))
    with pytest.raises(ConfigError, match="overlaps"):
        linear_stiffness(raw, ("mesh", "sun_mesh"))
    linear_stiffness(raw, ("test_sun_radial", "reaction_sun_radial"))  # same source, both write


def test_eigenvalues_grow_with_every_scale() -> None:
    # the premise of the error floor in docs/lpm_reading.md (Weyl): each K_g is PSD
    raw = _bench_raw()
    lin = linear_stiffness(raw, expand(("detailed",)))
    rng = np.random.default_rng(3)
    M = lin.assembly.M
    for _ in range(5):
        s = np.exp(rng.uniform(-2, 2, len(lin.groups)))
        s2 = s * np.exp(rng.uniform(0, 1, len(lin.groups)))
        lam = scipy.linalg.eigh(lin.K(s), M, eigvals_only=True)
        lam2 = scipy.linalg.eigh(lin.K(s2), M, eigvals_only=True)
        assert np.all(lam2 >= lam - 1e-9 * np.abs(lam).max())
        assert np.any(lam2 > lam * 1.01)


def test_group_bounds_patterns_and_report() -> None:
    raw = _single_set_raw()
    truth = {"sun_mesh": 1.25, "bearing": 0.8}
    targets = _targets(_apply(raw, truth))
    result = calibrate(raw, targets, tuple(truth), bound_patterns=(("*mesh", (0.9, 1.1)),))
    assert result.scales["sun_mesh"] == pytest.approx(1.1, rel=1e-9)  # held at its bound
    assert result.bounds_of("bearing") == (0.1, 10.0)
    report = result.to_json_dict()["parameters"]
    assert report["sun_mesh"] == {
        "scale": pytest.approx(1.1),
        "bounds": [0.9, 1.1],
        "at_bound": True,
    }
    assert report["bearing"]["at_bound"] is False
    assert group_bounds(("a_mesh", "b"), (0.1, 10), (("*mesh", (0.5, 2.0)),)) == {
        "a_mesh": (0.5, 2.0),
        "b": (0.1, 10),
    }
    with pytest.raises(ConfigError, match="0 < low < 1 < high"):
        group_bounds(("a",), (0.1, 10), (("*", (2.0, 3.0)),))


def test_prior_allows_more_parameters_than_targets() -> None:
    raw = _single_set_raw()
    targets = _targets(_apply(raw, {"sun_mesh": 1.2}))[:2]
    params = ("sun_mesh", "ring_mesh", "bearing")
    with pytest.raises(ConfigError, match="2 target modes for 3 parameters"):
        calibrate(raw, targets, params)
    result = calibrate(raw, targets, params, prior_weight=0.1)
    assert result.prior_weight == 0.1
    assert result.condition == np.inf  # two targets cannot identify three scales alone
    assert result.regularised_condition is not None
    assert result.regularised_condition < 1e3
    # the prior costs a little fit: the error is small but not zero, scales stay near 1
    assert result.mean_error_after < result.mean_error_before
    assert all(0.5 < s < 2 for s in result.scales.values())
    with pytest.raises(ConfigError, match="prior_weight"):
        calibrate(raw, targets, params, prior_weight=-1.0)


def test_coincident_twins_count_as_two_modes() -> None:
    modes = modal(load_config(BENCH))
    twins = [m for m in modes.modes if m.type == "R" and m.multiplicity == 2]
    assert twins  # the two sets' 949 Hz ring-axial twins fall within the grouping tolerance
    listed = modes.typed_frequencies()
    for m in twins:
        assert listed.count((m.frequency_hz, "R")) == 2
    pairs = [m for m in modes.modes if m.type == "T" and m.multiplicity == 2]
    assert all(listed.count((m.frequency_hz, "T")) == 1 for m in pairs)
    assert len(listed) == len(modes.modes) + len(twins)


def test_cli_bounds_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "c.toml"
    argv = ["calibrate", "--config", str(BENCH), "--targets", str(HAMMER), "--out", str(out)]
    argv += ["--params", "restraint,sun_mesh", "--bound", "restraint=0.5,2", "--defensible-bounds"]
    assert main(argv) == 0
    report = json.loads(out.with_suffix(".report.json").read_text())
    assert report["parameters"]["restraint"]["bounds"] == [0.5, 2.0]
    assert report["parameters"]["sun_mesh"]["bounds"] == [0.5, 2.0]
    assert 0.5 <= report["parameters"]["restraint"]["scale"] <= 2.0
    capsys.readouterr()
    bad = [*argv[:-3], "--bound", "restraint:0.5,2"]
    assert main(bad) == 2
    assert "--bound" in capsys.readouterr().err
    bad = [*argv[:-3], "--bound", "restraint=2,3"]
    assert main(bad) == 2
    assert "0 < LOW < 1 < HIGH" in capsys.readouterr().err


def _independent_check() -> Any:
    spec = importlib.util.spec_from_file_location("lpm_check", DOCS / "lpm_independent_check.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(("reading", "single"), [("study", False), ("physical", True)])
def test_independent_numpy_model_agrees_with_the_assembly(reading: str, single: bool) -> None:
    check = _independent_check()
    raw = tomllib.loads(BENCH.read_text(encoding="utf-8"))
    f_here = check.frequencies(*check.build(raw, reading, single))
    f_ours = check.ours(raw, reading, single)
    assert f_here.size == (35 if single else 71)
    np.testing.assert_allclose(f_ours, f_here, rtol=1e-8)


def test_defensible_bounds_cannot_reach_2_percent_on_table_3_1() -> None:
    # docs/lpm_reading.md, "Calibration within defensible bounds": at the soft corner of the
    # box (bearings, shafts, restraint ×0.1, meshes ×0.5) every eigenvalue is at its minimum
    # (test above), so with an order-preserving pairing the j-th measured mode is matched by a
    # mode at or above the corner's j-th frequency: a floor of the mean error for any scales.
    raw = _bench_raw()
    groups = expand(("detailed",))
    lin = linear_stiffness(raw, groups)
    soft = np.asarray([0.5 if g.endswith("mesh") else 0.1 for g in groups])
    lam = scipy.linalg.eigh(lin.K(soft), lin.assembly.M, eigvals_only=True)
    f = np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)
    f = f[f > 1.0]  # the loop's rigid-body rotation
    measured = np.sort([t.frequency_hz for t in read_targets(HAMMER)])
    floor = np.maximum(0.0, f[: measured.size] / measured - 1)
    assert f[0] == pytest.approx(168.0, abs=1.0)  # the test ring on its restraint ×0.1
    assert floor.mean() == pytest.approx(0.144, abs=0.002)
    assert floor.mean() > 0.02
    # with the study's types: the R family is fixed by the cyclic symmetry, so the same bound
    # holds within it; the corner has 10 R modes below 819 Hz where Table 3.1 has 16
    targets = read_targets(HAMMER)
    corner = modes_of(lin.assembly, lin.K(soft)).typed_frequencies()
    typed = []
    for kind in ("R", "T"):
        t = np.sort([x.frequency_hz for x in targets if x.type == kind])
        m = np.sort([hz for hz, k in corner if k == kind])[: t.size]
        typed += list(np.maximum(0.0, m / t - 1))
    assert sum(1 for hz, k in corner if k == "R" and hz <= 819) == 10
    assert np.mean(typed) == pytest.approx(0.973, abs=0.002)


def test_detailed_fit_reads_back_at_its_reported_error(tmp_path: Path) -> None:
    # the written TOML (6 significant digits) must score what the fit reported: with twins
    # merged by the grouping tolerance a 97 % fit once read back at 146 %
    out = tmp_path / "d.toml"
    argv = ["calibrate", "--config", str(BENCH), "--targets", str(HAMMER), "--out", str(out)]
    argv += ["--params", "detailed", "--defensible-bounds", "--prior-weight", "1e-3"]
    assert main(argv) == 0
    report = json.loads(out.with_suffix(".report.json").read_text())
    assert len(report["parameters"]) == 33
    assert report["regularised_condition_number"] is not None
    cfg = load_config(out)
    assert cfg.lpm is not None
    assert cfg.lpm.bench is not None
    assert cfg.lpm.bench.test.ring is not None  # per-set values written as overrides
    errors = type_matched_errors(modal(cfg).typed_frequencies(), BENCH_MEASURED_MODES)
    assert np.mean(errors) == pytest.approx(report["mean_frequency_error_after"], rel=1e-3)
    assert report["mean_frequency_error_after"] >= 0.973 - 1e-3  # not below the proven floor
