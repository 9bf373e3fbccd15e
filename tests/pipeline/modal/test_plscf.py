"""pLSCF + stabilization + automatic selection + LSFD on analytic modal models."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.pipeline.modal import (
    StabilityCriteria,
    auto_mac,
    correct_exponential_window,
    identify_matrix,
    identify_oma,
    mac,
    mpc,
    plscf,
    split_harmonics,
    subspace_mac,
)
from epicycle.pipeline.modal.stabilization import StablePole, select_poles
from tests.pipeline.modal import modal_model as mm

BAND = (50.0, 700.0)


def _noisy_frf(noise: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    f = np.linspace(20.0, 720.0, 1401)
    phi = mm.shapes(5, seed=1)
    h = mm.frf(f, phi, mm.shapes(2, seed=2))
    # noise relative to the level on each line, as in an H1 estimate of limited coherence
    h = h * (1 + noise * (rng.normal(size=h.shape) + 1j * rng.normal(size=h.shape)) / np.sqrt(2))
    return f, h, phi


def _check_modes(modes, phi=None) -> None:  # type: ignore[no-untyped-def]
    assert len(modes) == mm.FN_HZ.size, [m.frequency_hz for m in modes]
    for m, fn, z in zip(modes, mm.FN_HZ, mm.ZETA, strict=True):
        assert m.frequency_hz == pytest.approx(fn, rel=0.005)
        assert m.damping_ratio == pytest.approx(z, rel=0.10)
        assert m.stable_orders >= 5
    if phi is not None:
        shapes = np.array([m.shape for m in modes]).T
        assert np.diag(mac(shapes, phi)) == pytest.approx(1.0, abs=0.01)
        assert all(m.mpc > 0.98 for m in modes)  # proportional damping: real shapes


@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_frf_modes_shapes_and_noise_poles_rejected(noise: float) -> None:
    f, h, phi = _noisy_frf(noise)
    modes, diagram = identify_matrix(f, h, BAND, max_order=24)
    _check_modes(modes, phi)
    # the diagram does hold spurious poles: selection, not the estimator, removes them
    assert len({round(p.frequency_hz) for p in diagram}) > 3 * mm.FN_HZ.size


def test_exact_poles_from_noise_free_frf() -> None:
    f, h, _ = _noisy_frf(0.0)
    poles, dt = plscf(f, h, [8], BAND)
    assert dt == pytest.approx(1 / (2 * BAND[1]))
    for fn, z in zip(mm.FN_HZ, mm.ZETA, strict=True):
        k = int(np.argmin(np.abs(poles[0].frequency_hz - fn)))
        assert poles[0].frequency_hz[k] == pytest.approx(fn, rel=1e-4)
        assert poles[0].damping_ratio[k] == pytest.approx(z, rel=1e-3)


def test_pure_noise_gives_no_mode() -> None:
    rng = np.random.default_rng(5)
    f = np.linspace(20.0, 720.0, 1401)
    h = rng.normal(size=(f.size, 4, 2)) + 1j * rng.normal(size=(f.size, 4, 2))
    modes, _ = identify_matrix(f, h, BAND, max_order=24)
    assert modes == []


def test_mac_and_mpc_invariants() -> None:
    phi = mm.shapes(6, seed=4)
    assert np.diag(auto_mac(phi)) == pytest.approx(1.0)
    assert mac(phi[:, 0], -3.0j * phi[:, 0])[0, 0] == pytest.approx(1.0)  # scale invariant
    assert mac([1.0, 0.0], [0.0, 1.0])[0, 0] == 0.0
    assert mpc(phi[:, 0] * np.exp(0.7j)) == pytest.approx(1.0)
    assert mpc(np.array([1.0, 1j])) == pytest.approx(0.0, abs=1e-12)
    # subspace MAC: any vector of the span gives 1, one column is the MAC, orthogonal gives 0
    assert subspace_mac(phi[:, :2], phi[:, 0] - 2.5j * phi[:, 1]) == pytest.approx(1.0)
    assert subspace_mac(phi[:, 0], phi[:, 1]) == pytest.approx(mac(phi[:, 0], phi[:, 1])[0, 0])
    q, _ = np.linalg.qr(phi)
    assert subspace_mac(q[:, :2], q[:, 2]) == pytest.approx(0.0, abs=1e-20)
    assert subspace_mac(phi[:, :2], np.zeros(6)) == 0.0


def test_m_orthogonal_lpm_modes() -> None:
    from epicycle.config import load_config
    from epicycle.models.lpm.assembly import assemble
    from epicycle.models.lpm.modal import modes_of
    from epicycle.models.lpm.params import model_params
    from tests.models.lpm.test_calibration import BENCH

    asm = assemble(model_params(load_config(BENCH), variant="planar", bench=False))
    shapes = np.hstack([m.shapes for m in modes_of(asm).modes])
    weighted = mac(shapes, shapes, weight=asm.M)
    assert weighted == pytest.approx(np.eye(shapes.shape[1]), abs=1e-8)
    # plain MAC of M-orthogonal modes is not 0 where the mass matrix is not ∝ I
    assert np.max(auto_mac(shapes) - np.eye(shapes.shape[1])) > 1e-3


def test_exponential_window_correction_is_exact() -> None:
    lam = mm.eigenvalues()
    beta = 7.0
    lw = lam - beta
    fw, zw = np.abs(lw) / (2 * np.pi), -lw.real / np.abs(lw)
    f, z = correct_exponential_window(fw, zw, beta)
    assert f == pytest.approx(mm.FN_HZ, rel=1e-12)
    assert z == pytest.approx(mm.ZETA, rel=1e-10)


def test_oma_on_exactly_integrated_response_flags_the_harmonic() -> None:
    fs = 2048.0
    n = int(240 * fs)
    rng = np.random.default_rng(1)
    phi = mm.shapes(4, seed=1)
    y = mm.modal_response(rng.normal(size=(2, n)), fs, phi, mm.shapes(2, seed=2))
    t = np.arange(n) / fs
    line_hz = 200.0
    y += (
        0.5
        * np.std(y)
        * np.sin(2 * np.pi * line_hz * t)[None]
        * np.array([1, 0.5, -0.3, 0.2])[:, None]
    )
    y += 0.02 * np.std(y) * rng.normal(size=y.shape)
    result = identify_oma([y], fs, BAND, lines_hz=[line_hz, 2 * line_hz])
    _check_modes(result.modes, phi)
    assert result.harmonics_hz == [pytest.approx(line_hz, rel=1e-3)]
    # without the kinematic line the sinusoid is still flagged: it is undamped
    kept, flagged = split_harmonics(result.modes, [])
    assert len(kept) == 3
    assert flagged == []
    alone = identify_oma([y], fs, BAND, lines_hz=[])
    assert alone.harmonics_hz == [pytest.approx(line_hz, rel=1e-3)]


def test_criteria_are_applied() -> None:
    f, h, _ = _noisy_frf(0.05)
    strict = StabilityCriteria(min_stable=30)  # more orders than the diagram has
    modes, _ = identify_matrix(f, h, BAND, max_order=24, criteria=strict)
    assert modes == []


def _pole(order: int, f_hz: float) -> StablePole:
    return StablePole(order, f_hz, 0.02, np.ones(2, dtype=complex), True, True, True)


def test_a_pole_stable_only_at_the_top_orders_is_not_a_mode() -> None:
    # orders 2…32: a mode stable from order 3 on, and a computational pole that appears at
    # order 23 and stays (10 of 31 orders: above min_stable_fraction, all of it at the top)
    diagram = [_pole(o, 500.0) for o in range(3, 33)]
    diagram += [_pole(o, 9000.0) for o in range(23, 33)]
    diagram += [StablePole(2, 100.0, 0.02, np.ones(2, dtype=complex), False, False, False)]
    picked = select_poles(diagram, StabilityCriteria())
    assert [round(p.frequency_hz) for p in picked] == [500]
    late_ok = select_poles(diagram, StabilityCriteria(low_order_fraction=1.0))
    assert [round(p.frequency_hz) for p in late_ok] == [500, 9000]
