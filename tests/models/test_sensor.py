"""Sensor models: planet-pass window, ring acceleration, tacho pulses, noise."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.kinematics import hann_lobe_spectrum
from epicycle.models.sensor import (
    add_noise,
    planet_pass_window,
    ring_sensor_acceleration,
    tacho_pulses,
)


def test_window_is_a_hann_lobe_of_width_2pi_over_n() -> None:
    n = 3
    assert planet_pass_window(np.array([0.0]), n)[0] == pytest.approx(1.0)
    assert planet_pass_window(np.array([np.pi / n - 1e-9, 2 * np.pi]), n) == pytest.approx(
        [0.0, 1.0], abs=1e-8
    )
    assert planet_pass_window(np.array([np.pi / 2]), n)[0] == 0.0
    # its Fourier series in the carrier angle is the closed form used by the kinematics
    phi = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
    w = planet_pass_window(phi, n)
    coef = np.abs(np.fft.rfft(w)) / len(phi)
    m = np.arange(1, 8)
    np.testing.assert_allclose(coef[m] / coef[0], hann_lobe_spectrum(m, n), atol=1e-6)


def test_equal_planets_add_up_to_planet_pass_modulation() -> None:
    carrier = np.linspace(0, 2 * np.pi, 1000, endpoint=False)
    planets = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    force = np.ones((carrier.size, 3))
    acc = ring_sensor_acceleration(force, planets, carrier, 0.5, 2.0, 0.0, np.zeros(carrier.size))
    expected = 0.5 * (1 + np.cos(3 * (carrier - 0.5))) / 2.0
    np.testing.assert_allclose(acc, expected, atol=1e-12)


def test_tacho_pulses_and_joint() -> None:
    angle = np.linspace(0, 2, 200_000, endpoint=False)
    x = tacho_pulses(angle, 10)
    rising = np.flatnonzero(np.diff(x) > 0) + 1
    assert rising.size == 19  # 20 bands in 2 revolutions, the first starts high at t = 0
    np.testing.assert_allclose(np.diff(angle[rising]), 0.1, atol=1e-4)
    shifted = tacho_pulses(angle, 10, joint_error_rev=0.02)
    r2 = np.flatnonzero(np.diff(shifted) > 0) + 1
    gaps = np.diff(angle[r2])
    assert gaps.max() == pytest.approx(0.12, abs=1e-4)
    assert gaps.min() == pytest.approx(0.08, abs=1e-4)
    missing = tacho_pulses(angle, 10, missing_pulses=2)
    assert np.flatnonzero(np.diff(missing) > 0).size == 19 - 4
    falling = tacho_pulses(angle, 10, edge="falling")
    np.testing.assert_array_equal(falling, 5.0 - x)
    with pytest.raises(ValueError, match="half a band"):
        tacho_pulses(angle, 10, joint_error_rev=0.06)


def test_noise_at_snr() -> None:
    rng = np.random.default_rng(1)
    x = np.sin(np.linspace(0, 200, 100_000))
    y = add_noise(x, 20.0, rng)
    assert 20 * np.log10(np.std(x) / np.std(y - x)) == pytest.approx(20.0, abs=0.1)
    assert add_noise(x, None, rng) is x
