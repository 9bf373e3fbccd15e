"""Principal references for OMA: a single-path response with travelling mesh lines."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.pipeline.modal import identify_oma
from epicycle.pipeline.modal.half_spectra import welch_cpsd
from epicycle.pipeline.modal.references import principal_references
from tests.pipeline.modal import modal_model as mm

FS = 20480.0
ANGLES = np.deg2rad([0.0, 100.0, 230.0])  # three ring sensors
FN_HZ = np.array([522.0, 789.0, 901.0, 1421.0])
ZETA = np.array([0.02, 0.018, 0.018, 0.02])
#: (Hz, circumferential wave number, amplitude re the response rms): 4 × GMF + f_c is strong
LINES = [(424.7, 2, 0.05), (434.6, 2, 0.02), (632.0, 3, 0.02), (652.0, 3, 0.02),
         (849.4, 4, 0.05), (859.25, 4, 0.3), (1066.7, 5, 0.05)]  # fmt: skip


def _planetary_like(weak: float, seconds: float = 40.0, seed: int = 3) -> np.ndarray:
    """Ring accelerations of an analytic planetary-like model under a random load torque.

    Rotational modes (522, 1421 Hz) look the same at every ring sensor and take the one
    broadband path; the translational pair (789, 901 Hz: cos/sin of the sensor angle) is
    driven ``weak`` times as hard through two other paths; the mesh lines are travelling
    patterns (phase k·θ across the sensors), as on the LPM's ring.
    """
    rng = np.random.default_rng(seed)
    n = int(seconds * FS)
    phi = np.array([[1.0, np.cos(a), np.sin(a), 1.0] for a in ANGLES])
    y = mm.modal_response(rng.normal(size=(1, n)), FS, phi, np.array([[1.0, 0, 0, 1.0]]),
                          FN_HZ, ZETA)  # fmt: skip
    gamma_t = weak * np.array([[0, 1.0, 0.3, 0], [0, 0.2, 1.0, 0]])
    y += mm.modal_response(rng.normal(size=(2, n)), FS, phi, gamma_t, FN_HZ, ZETA)
    t = np.arange(n) / FS
    level = float(np.std(y[0]))
    for f_hz, k, a in LINES:
        phase = 2 * np.pi * f_hz * t[None] - k * ANGLES[:, None] + rng.uniform(0, 6)
        y += a * level * np.cos(phase)
    return y


def test_one_path_response_gets_one_reference_and_only_its_mode() -> None:
    y = _planetary_like(weak=0.01)
    kinematic = [428.0, 642.0, 856.0]  # the GMF harmonics the CLI would pass
    res = identify_oma([y], FS, (300.0, 1000.0), lines_hz=kinematic)
    assert res.n_references == 1
    assert res.reference_power[1] < 0.01
    assert [m.frequency_hz for m in res.modes] == pytest.approx([522.0], rel=0.005)
    assert res.modes[0].damping_ratio == pytest.approx(0.02, rel=0.10)
    assert any(abs(f - 859.25) < 0.5 for f in res.harmonics_hz)
    for f in res.harmonics_hz:  # every flagged harmonic is a line of the data
        assert min(abs(f / line - 1) for line, _, _ in LINES) < 0.002
    # Every channel a reference: the denominator's freedom in the two reference directions
    # that hold only the weak paths and the lines fits a pole that is neither a mode nor a
    # line (the failure this module exists for)
    every = identify_oma([y], FS, (300.0, 1000.0), lines_hz=kinematic, reference_power_tol=0.0)
    assert every.n_references == 3
    found = [m.frequency_hz for m in every.modes] + list(every.harmonics_hz)
    truth = [*FN_HZ, *(line for line, _, _ in LINES)]
    assert any(min(abs(f / g - 1) for g in truth) > 0.01 for f in found)


def test_lines_are_left_out_of_the_reference_choice() -> None:
    y = _planetary_like(weak=0.0, seconds=12.0)
    f, s, _ = welch_cpsd(y, FS, segment_s=1.0)
    band = (300.0, 1000.0)
    w, power = principal_references(f, s, band, lines_hz=[line for line, _, _ in LINES])
    assert w.shape == (3, 1)
    assert power[1] < 1e-5  # one path: rank one once the lines are out
    # the virtual reference is the rotational pattern (equal at every sensor)
    assert np.abs(w[:, 0]) == pytest.approx(np.full(3, 1 / np.sqrt(3)), rel=1e-3)
    # unlisted lines are found as narrow peaks: still one reference
    w, power = principal_references(f, s, band)
    assert w.shape == (3, 1)
    assert power[1] < 0.01


def test_independent_paths_keep_their_references() -> None:
    rng = np.random.default_rng(4)
    phi = mm.shapes(4, seed=1)
    y = mm.modal_response(rng.normal(size=(2, 60 * 2048)), 2048.0, phi, mm.shapes(2, seed=2))
    f, s, _ = welch_cpsd(y, 2048.0, segment_s=4.0)
    w, power = principal_references(f, s, (50.0, 700.0))
    # two forces but three modes: the band's responses span the three shapes
    assert w.shape == (4, 3)
    assert power[3] < 1e-6
    assert w.T @ w == pytest.approx(np.eye(3), abs=1e-12)
    resid = phi - w @ (w.T @ phi)
    assert np.linalg.norm(resid) < 1e-3 * np.linalg.norm(phi)
