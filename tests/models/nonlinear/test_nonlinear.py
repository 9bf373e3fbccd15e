"""Non-linear torsional model: Newton–Raphson, linear limit, load path, recordings."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from epicycle.config import config_from_dict
from epicycle.errors import ConfigError, ModelError
from epicycle.models.nonlinear import model as nl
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

    from epicycle.models.tooth.hertz import mesh_force_n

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


# --------------------------------------------------------------------------- fast kernel checks


def _series_root(delta, kt, coeff):
    """Independent reference: brentq on F/k_t + A·F^0.925 = δ."""
    from scipy.optimize import brentq

    return brentq(
        lambda f: f / kt + coeff * f**0.925 - delta, 0.0, kt * delta, xtol=1e-300, rtol=1e-15
    )


def test_tabulated_law_matches_an_independent_root_finder() -> None:
    from epicycle.models.nonlinear import nr_newmark as nr

    table = nr.normalised_law_table()
    rng = np.random.default_rng(5)
    for _ in range(400):
        kt = 10 ** rng.uniform(7.5, 9.5)
        coeff = 10 ** rng.uniform(-9.5, -8.0)
        delta = 10 ** rng.uniform(-8.0, -3.5)
        f0 = float(nr.law_scales(np.array([kt]), np.array([coeff]), True)[0])
        force, slope = nr.mesh_law_table(delta, kt, coeff, f0, 1e-4, 0.0, True, table)
        ref = _series_root(delta, kt, coeff)
        assert force == pytest.approx(ref, rel=1e-12)
        ref_slope = 1.0 / (1.0 / kt + 0.925 * coeff * ref ** (0.925 - 1.0))
        assert slope == pytest.approx(ref_slope, rel=1e-9)


@pytest.mark.parametrize("loss", [True, False])
def test_tabulated_mesh_law_equals_the_direct_law_on_every_branch(loss) -> None:
    from epicycle.models.nonlinear import nr_newmark as nr

    table = nr.normalised_law_table()
    kt, coeff, backlash = 4e8, 2e-9, 1e-4
    f0 = float(nr.law_scales(np.array([kt]), np.array([coeff]), True)[0])
    # front flank, backlash band, back flank, zero, and x = δ/δ₀ below/above the table
    for delta in [2e-5, 1e-7, 0.0, -5e-5, -1.2e-4, -3e-4, 1e-30, 3.0]:
        direct = nr.mesh_law(delta, kt, coeff, backlash, 0.0, loss)
        tab = nr.mesh_law_table(delta, kt, coeff, f0, backlash, 0.0, loss, table)
        assert tab[0] == pytest.approx(direct[0], rel=1e-12, abs=1e-300)  # force
        assert tab[1] == pytest.approx(direct[1], rel=1e-9, abs=1e-300)  # slope (tangent only)
    assert nr.mesh_law_table(1e-5, kt, 0.0, f0, backlash, 0.0, loss, table) == (kt * 1e-5, kt)
    assert nr.mesh_law_table(1e-5, 0.0, coeff, -1.0, backlash, 0.0, loss, table) == (0.0, 0.0)
    # F₀ = −1 (direct solve requested) gives the direct law exactly
    direct = nr.mesh_law(2e-5, kt, coeff, backlash, 0.0, loss)
    assert nr.mesh_law_table(2e-5, kt, coeff, -1.0, backlash, 0.0, loss, table) == direct


def _slow_mesh_tables(model, drive, defects):
    """The previous implementation: np.interp(period=1) and per-element Palmgren coefficients."""
    cycles = model.train.event_rates()["gmf"] * drive.angle_rad / (2 * math.pi)
    kt, coeff = np.zeros((cycles.size, 12)), np.zeros((cycles.size, 12))
    for m, spec in enumerate(model.meshes):
        stiff = model.sun_stiffness if spec.kind == "sun_planet" else model.ring_stiffness
        phase = nl._phases(model, spec)
        frac = np.mod(cycles + phase, 1.0)
        grid = np.arange(nl.TABLE_SAMPLES) / nl.TABLE_SAMPLES
        k = np.interp(frac, grid, nl._periodic_table(stiff), period=1.0)
        count = np.floor(stiff.mesh.contact_ratio - frac) + 1.0
        path = stiff.terms.path_m
        healthy = 1.0 / stiff.terms.tooth_compliance
        for defect in defects:
            ud = nl._defect_cycles(model, spec, defect, cycles, phase)
            if ud is None:
                continue
            terms = nl._damaged_terms(stiff, defect, str(nl.damaged_role(defect, spec.kind)))
            rows = np.flatnonzero(ud <= stiff.mesh.contact_ratio)
            s = ud[rows] * stiff.mesh.base_pitch_m
            with np.errstate(divide="ignore"):
                damaged = 1.0 / terms.tooth_compliance
            k[rows] += np.interp(s, path, damaged) - np.interp(s, path, healthy)
            count[rows] += np.interp(s, path, terms.width_fraction) - 1.0
        length = stiff.mesh.driver.face_width_m * np.maximum(count, 0.0)
        kt[:, m] = np.maximum(k, 0.0)
        coeff[:, m] = np.where(length > 0, nl.palmgren_coefficient(np.maximum(length, 1e-12)), 0)
    return kt, coeff


@pytest.mark.parametrize("fault", ["none", "planet-spall+sun-crack", "ring-spall"])
def test_fast_mesh_tables_match_the_slow_reference(bench, fault) -> None:
    _, model = bench
    drive = _drive(20000.0, 6000, 1500.0, 300.0)
    defects = nl.FAULTS[fault]
    kt, coeff = nl.mesh_tables(model, drive, defects, nl.NonlinearOptions(), np.ones(12))
    ref_kt, ref_coeff = _slow_mesh_tables(model, drive, defects)
    np.testing.assert_allclose(kt, ref_kt, rtol=1e-13, atol=1e-6)
    np.testing.assert_allclose(coeff, ref_coeff, rtol=1e-13, atol=0.0)
    assert not np.array_equal(ref_kt[:, 0], ref_kt[:, 2])  # meshes are out of phase


def test_tabulated_and_direct_laws_give_the_same_run(bench) -> None:
    cfg, model = bench
    drive = _drive(20000.0, 3000, 1500.0, 100.0)
    spall = (nl.PRESETS["study-spall"],)
    tab = nl.integrate_nonlinear(model, cfg.lpm, drive, defects=spall)
    direct = nl.integrate_nonlinear(
        model, cfg.lpm, drive, defects=spall, options=nl.NonlinearOptions(tabulated_law=False)
    )
    assert np.any(tab.mesh_force_n == 0.0)  # contact loss inside the window
    scale = direct.acceleration_rad_s2.std(axis=0).max()
    assert np.abs(tab.acceleration_rad_s2 - direct.acceleration_rad_s2).max() < 1e-6 * scale
    np.testing.assert_array_equal(tab.iterations, direct.iterations)


def test_tabulated_newton_iterates_like_the_direct_one_at_a_late_step(bench) -> None:
    cfg, model = bench
    load = np.array([300.0] * 40 + [3000.0] * 5)  # load jump at step 40, mid-run
    drive = _drive(20000.0, 45, 1500.0, load)
    traces = []
    for tabulated in (True, False):
        opts = nl.NonlinearOptions(trace_step=40, rtol=1e-13, tabulated_law=tabulated)
        res = nl.integrate_nonlinear(model, cfg.lpm, drive, options=opts)
        assert res.factorisations[40] == res.iterations[40]  # full Newton: one per correction
        rows = res.trace[np.isfinite(res.trace[:, 12])]
        assert np.all(np.diff(rows[:, 12]) < 0)  # residual norms fall monotonically
        traces.append(rows)
    tab, direct = traces
    assert tab.shape == direct.shape  # the same number of corrections
    err = np.linalg.norm(direct[:, :12] - direct[-1, :12], axis=1)[:-1]
    ratio = err[1:] / err[:-1]
    assert np.all(np.diff(ratio) < 0)  # superlinear: the contraction improves at every step
    assert ratio[-1] < 1e-3
    np.testing.assert_allclose(tab[:, :12], direct[:, :12], rtol=0, atol=1e-9 * err[0])


def test_modified_newton_keeps_the_residual_test_and_the_accuracy(bench) -> None:
    cfg, model = bench
    drive = _drive(20000.0, 2000, 1500.0, 300.0)
    tight = nl.integrate_nonlinear(
        model, cfg.lpm, drive, options=nl.NonlinearOptions(rtol=1e-12, reuse_tangent=False)
    )
    full = nl.integrate_nonlinear(model, cfg.lpm, drive)
    reuse = nl.integrate_nonlinear(
        model, cfg.lpm, drive, options=nl.NonlinearOptions(reuse_tangent=True)
    )
    assert reuse.factorisations[2:].mean() < 0.8 * full.factorisations[2:].mean()
    assert np.all(reuse.factorisations <= reuse.iterations)
    assert np.all(full.factorisations == full.iterations)
    scale = tight.acceleration_rad_s2.std(axis=0).max()
    err_full = np.abs(full.acceleration_rad_s2 - tight.acceleration_rad_s2).max() / scale
    err_reuse = np.abs(reuse.acceleration_rad_s2 - tight.acceleration_rad_s2).max() / scale
    assert err_full < 1e-4
    assert err_reuse < 1e-4
    # the same residual criterion: the default tolerance is not met with a cap of one correction
    with pytest.raises(ModelError, match="did not converge"):
        nl.integrate_nonlinear(
            model, cfg.lpm, drive, options=nl.NonlinearOptions(reuse_tangent=True, max_iter=1)
        )


@pytest.mark.parametrize("which", ["single_set", "bench"])
def test_modified_newton_reduces_to_the_linear_model(request, which) -> None:
    cfg, model = request.getfixturevalue(which)
    drive = _drive(20000.0, 300, 1500.0, 300.0)
    opts = nl.NonlinearOptions(hertz=False, contact_loss=False, reuse_tangent=True)
    res = nl.integrate_nonlinear(model, cfg.lpm, drive, options=opts)
    assert np.all(res.iterations[1:] <= 2)  # a stale tangent costs at most one correction
    full = nl.integrate_nonlinear(model, cfg.lpm, drive, options=replace(opts, reuse_tangent=False))
    scale = np.abs(full.acceleration_rad_s2).max()
    np.testing.assert_allclose(res.acceleration_rad_s2, full.acceleration_rad_s2, atol=1e-7 * scale)


def _one_mesh_kernel(coeff_value, f0_mode):
    """Run the step kernel on 3 DOFs and one mesh (δ = θ0 + θ1 + θ2), 50 steps."""
    from epicycle.models.nonlinear import nr_newmark as nr

    steps, n, h = 50, 3, 5e-5
    mdiag = np.array([1e-3, 2e-3, 3e-3])
    stiff = np.diag([1e5, 2e5, 3e5])
    khat = 4 / h**2 * np.diag(mdiag) + stiff
    rhs = np.zeros((steps, n))
    rhs[:, 0] = 300.0 * (1 + 0.2 * np.sin(np.arange(steps) / 5))
    kt = np.full((steps, 1), 4e8) * (1 + 0.1 * np.cos(np.arange(steps) / 7))[:, None]
    coeff = np.full((steps, 1), coeff_value)
    f0 = nr.law_scales(kt, coeff, f0_mode == "table")
    state = np.zeros((3, n))
    state[0] = np.linalg.solve(stiff, rhs[0]) * 0.5
    out = [np.zeros((steps, n)), np.zeros((steps, n)), np.zeros((steps, 1)), np.zeros((steps, 1))]
    iters, factor = np.zeros(steps, np.int64), np.zeros(steps, np.int64)
    status = nr.newmark_nr(
        khat, np.zeros((n, n)), mdiag, h, rhs, np.array([[0, 1, 2]]), np.ones((1, 3)), kt,
        coeff, f0, nr.normalised_law_table(), np.array([1e-4]), True, state, 1e-12, 30, False,
        *out, iters, factor, -1, np.zeros((31, n + 1)),
    )  # fmt: skip
    assert status == 0
    return out[2][:, 0], f0


def test_kernel_falls_back_to_the_direct_law_outside_the_table() -> None:
    force_direct, _ = _one_mesh_kernel(1e-12, "direct")
    force_fallback, f0 = _one_mesh_kernel(1e-12, "table")  # x = δ/δ₀ ≈ 2^160: off the table
    assert np.all(f0 > 0)
    assert np.any(force_direct > 0)  # front and back flanks are both exercised
    assert np.any(force_direct < 0)
    np.testing.assert_array_equal(force_fallback, force_direct)
    force_table, _ = _one_mesh_kernel(2e-9, "table")  # the bench's range: read from the table
    force_exact, _ = _one_mesh_kernel(2e-9, "direct")
    assert not np.array_equal(force_table, force_exact)  # a different evaluation path
    np.testing.assert_allclose(force_table, force_exact, rtol=1e-10)
