"""Non-linear torsional model: Newton–Raphson, linear limit, load path, recordings."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from epicycle.config import config_from_dict
from epicycle.errors import ConfigError, ModelError
from epicycle.models import nonlinear as nl
from tests.conftest import CONFIGS


@pytest.fixture(scope="module")
def single_set():
    """The study's test set alone (3 + N DOF): the bench config without [lpm.bench]."""
    with open(CONFIGS / "cantabria_b2b.toml", "rb") as fh:
        data = tomllib.load(fh)
    del data["lpm"]["bench"]
    cfg = config_from_dict(data)
    return cfg, nl.torsional_model(cfg)


@pytest.fixture(scope="module")
def bench(bench_config):
    return bench_config, nl.torsional_model(bench_config)


def _drive(fs_hz, n, rpm, load):
    t = np.arange(n) / fs_hz
    w = rpm * math.pi / 30
    return nl.Drive(t, w * t, np.full(n, w), np.zeros(n), np.broadcast_to(load, (n,)).copy())


def test_dof_counts_and_rigid_body_motion(single_set, bench) -> None:
    _, one = single_set
    _, two = bench
    assert one.inertia_kgm2.size == 6
    assert two.inertia_kgm2.size == 12
    for model in (one, two):
        np.testing.assert_allclose(model.mesh_matrix() @ model.rigid, 0.0, atol=1e-12)
        assert model.rigid[model.dof("test.carrier")] == pytest.approx(16 / 81, rel=2e-4)


def test_newton_raphson_converges_quadratically(single_set) -> None:
    cfg, model = single_set
    load = np.array([300.0] + [3000.0] * 5)  # a load jump: step 1 starts far from its solution
    drive = _drive(2000.0, 6, 100.0, load)
    opts = nl.NonlinearOptions(trace_step=1, rtol=1e-13, max_iter=30)
    res = nl.integrate_nonlinear(model, cfg.lpm, drive, options=opts)
    n = model.inertia_kgm2.size
    rows = res.trace[np.isfinite(res.trace[:, n])]
    err = np.linalg.norm(rows[:, :n] - rows[-1, :n], axis=1)[:-1]
    err = err[err > 1e-13 * err[0]]
    assert err.size >= 3
    ratio = err[1:] / err[:-1] ** 2
    late = ratio[-2:]
    assert late.max() / late.min() < 3.0  # e_{k+1} ≈ C·e_k²
    assert np.all(err[1:] / err[:-1] < 1e-2)
    assert np.all(np.diff(rows[:, n]) < 0)  # residual norms fall monotonically


def _linear_newmark(model, cmat, kt, rhs, q0, h):
    """Plain linear time-varying Newmark (average acceleration), one dense solve per step."""
    g = model.mesh_matrix()
    mass = np.diag(model.inertia_kgm2)
    x, v = q0.copy(), np.zeros_like(q0)
    a = np.linalg.solve(mass, rhs[0] - (model.stiffness + g.T @ (kt[0][:, None] * g)) @ x)
    out = [a]
    for i in range(1, rhs.shape[0]):
        k = model.stiffness + g.T @ (kt[i][:, None] * g)
        lhs = 4 / h**2 * mass + 2 / h * cmat + k
        b = rhs[i] + mass @ (4 / h**2 * x + 4 / h * v + a) + cmat @ (2 / h * x + v)
        xn = np.linalg.solve(lhs, b)
        an = 4 / h**2 * (xn - x) - 4 / h * v - a
        v = 2 / h * (xn - x) - v
        x, a = xn, an
        out.append(a)
    return np.array(out)


@pytest.mark.parametrize("which", ["single_set", "bench"])
def test_reduces_to_the_linear_model(request, which) -> None:
    cfg, model = request.getfixturevalue(which)
    drive = _drive(20000.0, 300, 1500.0, 300.0)
    opts = nl.NonlinearOptions(hertz=False, contact_loss=False)
    res = nl.integrate_nonlinear(model, cfg.lpm, drive, options=opts)
    assert np.all(res.iterations[1:] == 1)  # a linear step converges in one correction
    oriented = res.model
    cmat = nl.damping_matrix(oriented, cfg.lpm, nl.mean_stiffness_matrix(oriented))
    rhs = np.zeros((drive.time_s.size, model.inertia_kgm2.size))
    rhs[:, model.load_dof] = res.load_scale * drive.load_nm
    acc = _linear_newmark(
        oriented, cmat, res.tooth_stiffness_n_per_m, rhs, res.static_rad, 1 / 20000.0
    )
    scale = np.abs(acc).max()
    np.testing.assert_allclose(res.acceleration_rad_s2, acc, atol=1e-7 * scale)
    # the non-linearity switched on changes the answer (the test can fail)
    full = nl.integrate_nonlinear(model, cfg.lpm, drive)
    assert np.abs(full.acceleration_rad_s2 - acc).max() > 1e-3 * scale


def test_bench_load_path(bench) -> None:
    cfg, model = bench
    res = nl.integrate_nonlinear(model, cfg.lpm, _drive(20000.0, 400, 1500.0, 300.0))
    rb_ring = model.geometry.ring_planet.driven.base_radius_m
    rings = [
        i
        for i, m in enumerate(res.model.meshes)
        if m.kind == "ring_planet" and m.set_name == "test"
    ]
    carried = res.mesh_force_n[:, rings].sum(axis=1).mean() * rb_ring
    assert carried == pytest.approx(300.0, rel=0.02)  # the arm torque passes the test meshes
    assert np.all(res.mesh_force_n.mean(axis=0) > 0)  # loaded flanks are the front flanks
    te = res.transmission_error_m.mean(axis=0)
    assert np.all((te > 1e-7) & (te < 1e-4))  # micrometres of static transmission error


def test_divergence_names_step_and_time(single_set) -> None:
    cfg, model = single_set
    opts = nl.NonlinearOptions(max_iter=0, rtol=1e-16)
    with pytest.raises(ModelError, match=r"step 1 \(t = 0\.000050 s\)"):
        nl.integrate_nonlinear(model, cfg.lpm, _drive(20000.0, 10, 1500.0, 300.0), options=opts)


def test_contact_loss_under_a_spall(bench) -> None:
    cfg, model = bench
    drive = _drive(20000.0, 4000, 1500.0, 100.0)
    res = nl.integrate_nonlinear(model, cfg.lpm, drive, defects=(nl.PRESETS["study-spall"],))
    names = res.mesh_names
    spalled = names.index("test.sun_planet1")
    healthy = names.index("test.sun_planet2")
    lost = np.mean(res.mesh_force_n == 0.0, axis=0)
    assert lost[spalled] > 0.01  # the pair unloads while the spall is in contact
    assert lost[spalled] > 2 * lost[healthy]
    clean = nl.integrate_nonlinear(model, cfg.lpm, drive)
    assert np.all(clean.mesh_force_n > 0)


def test_simulate_nonlinear_recording(bench_config) -> None:
    rec = nl.simulate_nonlinear(
        bench_config,
        regime="stationary",
        fault="sun-crack",
        speed_rpm=1498.5,
        duration_s=0.25,
        fs_hz=20000.0,
    )
    assert rec.channel_names == ["acc_ring", "tacho", "torque"]
    assert rec["acc_ring"].quantity == "acceleration"
    assert rec["acc_ring"].unit == "m/s^2"
    tacho = rec["tacho"].samples
    rises = int(np.sum(np.diff(tacho) > 2.5))
    carrier_revs = 1498.5 / 60 * 16 / 81 * 0.25
    assert abs(rises - 130 * carrier_revs) <= 1.5
    torque = rec["torque"].samples.mean()
    assert torque == pytest.approx(300.0 * 16 / 65, rel=0.03)  # sun torque of the loop
    meta = rec.metadata
    assert meta["defects"][0]["kind"] == "RootCrack"
    assert meta["meshes"]["test.sun_planet1"]["force_mean_n"] > 0
    assert 1.0 <= meta["newton_iterations_mean"] <= 5.0


def test_simulate_rejects_unknown_names(bench_config) -> None:
    with pytest.raises(ConfigError, match="regime"):
        nl.simulate_nonlinear(
            bench_config, regime="sprint", fault="none", duration_s=0.01, fs_hz=1000.0
        )
    with pytest.raises(ConfigError, match="fault"):
        nl.simulate_nonlinear(
            bench_config, regime="stationary", fault="dent", duration_s=0.01, fs_hz=1000.0
        )


def test_defect_replaces_the_fault_preset_on_the_same_gear(bench_config) -> None:
    small = nl.parse_defect("crack:length_mm=1,angle_deg=45")
    rec = nl.simulate_nonlinear(
        bench_config,
        regime="stationary",
        fault="planet-spall+sun-crack",
        defect=small,
        duration_s=0.02,
        fs_hz=20000.0,
    )
    kinds = [(d["kind"], d["gear"]) for d in rec.metadata["defects"]]
    assert kinds == [("Spall", "planet"), ("RootCrack", "sun")]
    assert rec.metadata["defects"][1]["length_m"] == pytest.approx(0.001)


def test_kernel_matches_a_slow_root_finding_newmark(single_set) -> None:
    """Independent reference: scipy's root finder on each Newmark step, force law from hertz."""
    from scipy.optimize import root

    from epicycle.models.hertz import mesh_force_n

    cfg, model = single_set
    h = 1 / 20000.0
    drive = _drive(20000.0, 120, 3000.0, 100.0)  # the spalled tooth meets the sun at ~4 ms
    opts = nl.NonlinearOptions(rtol=1e-12)
    spall = (nl.PRESETS["study-spall"],)
    res = nl.integrate_nonlinear(model, cfg.lpm, drive, defects=spall, options=opts)
    m = res.model
    assert np.any(res.mesh_force_n == 0.0)  # contact loss happens inside the window
    g = m.mesh_matrix()
    mass = np.diag(m.inertia_kgm2)
    cmat = nl.damping_matrix(m, cfg.lpm, nl.mean_stiffness_matrix(m))
    kt, coeff = res.tooth_stiffness_n_per_m, res.palmgren_coefficient
    backlash = nl.NonlinearOptions().backlash_m

    def forces(x, i):
        out = []
        for k, d in enumerate(g @ x):
            if kt[i, k] <= 0:
                out.append(0.0)
                continue
            length = (4.05e-8 / coeff[i, k]) ** (1 / 0.85) / 1e3  # Palmgren A(l) inverted
            out.append(mesh_force_n(d, kt[i, k], length, backlash)[0])
        return np.array(out)

    x, v, a = res.static_rad.copy(), np.zeros(6), np.zeros(6)
    for i in range(1, 120):
        rhs = np.zeros(6)
        rhs[m.load_dof] = res.load_scale * drive.load_nm[i]

        def residual(xn, i=i, rhs=rhs, x=x, v=v, a=a):
            an = 4 / h**2 * (xn - x) - 4 / h * v - a
            vn = 2 / h * (xn - x) - v
            return mass @ an + cmat @ vn + m.stiffness @ xn + g.T @ forces(xn, i) - rhs

        sol = root(residual, x + h * v + h * h / 4 * a, method="hybr", tol=1e-14)
        xn = sol.x
        an = 4 / h**2 * (xn - x) - 4 / h * v - a
        v, a, x = 2 / h * (xn - x) - v, an, xn
        scale = np.abs(res.acceleration_rad_s2[i]).max()
        np.testing.assert_allclose(res.acceleration_rad_s2[i], a, atol=1e-5 * scale)


def _episodes(mask: np.ndarray) -> int:
    return int(np.sum(np.diff(mask.astype(int)) == 1) + mask[0])


def test_defects_act_only_on_their_meshes_at_their_fault_rates(bench) -> None:
    _, model = bench
    fs, rpm = 20000.0, 1500.0
    drive = _drive(fs, 10000, rpm, 300.0)  # 0.5 s
    healthy = nl.mesh_tables(model, drive, (), nl.NonlinearOptions(), np.ones(12))[0]
    names = [m.name for m in model.meshes]
    crack = nl.mesh_tables(
        model, drive, (nl.PRESETS["study-crack"],), nl.NonlinearOptions(), np.ones(12)
    )[0]
    spall = nl.mesh_tables(
        model, drive, (nl.PRESETS["study-spall"],), nl.NonlinearOptions(), np.ones(12)
    )[0]
    f_in = rpm / 60
    sun_relative_revs = f_in * (1 - 16 / 81) * 0.5  # the cracked tooth meets each planet once
    planet_relative_revs = f_in * 16 * (1 - 16 / 81) / 24 * 0.5
    for k, name in enumerate(names):
        crack_dips = _episodes(crack[:, k] < healthy[:, k] * (1 - 1e-9))
        spall_dips = _episodes(spall[:, k] < healthy[:, k] * (1 - 1e-9))
        if name.startswith("test.sun_planet"):
            assert abs(crack_dips - sun_relative_revs) <= 1, name
        else:
            assert crack_dips == 0, name
        if name in ("test.sun_planet1", "test.ring_planet1"):
            assert abs(spall_dips - planet_relative_revs) <= 1, name
        else:
            assert spall_dips == 0, name
