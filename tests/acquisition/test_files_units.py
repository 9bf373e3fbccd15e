"""Unit normalisation, NaN gaps and rate snapping, each checked against a slow loop."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from epicycle.acquisition.units import (
    STANDARD_GRAVITY_M_PER_S2,
    STANDARD_RATES_HZ,
    gaps_from_nan,
    make_channel,
    normalise_label,
    snap_rate_hz,
    to_si,
    unit_info,
)


@pytest.mark.parametrize(
    ("label", "factor", "si", "quantity"),
    [
        ("g", STANDARD_GRAVITY_M_PER_S2, "m/s^2", "acceleration"),
        ("[g]", STANDARD_GRAVITY_M_PER_S2, "m/s^2", "acceleration"),
        ("m/s²", 1.0, "m/s^2", "acceleration"),
        ("m/s2", 1.0, "m/s^2", "acceleration"),
        ("mV", 1e-3, "V", "voltage"),
        ("Volts", 1.0, "V", "voltage"),
        ("U/  min", 1.0, "rpm", "speed"),
        ("rad/s", 60.0 / (2 * math.pi), "rpm", "speed"),
        ("N·m", 1.0, "N*m", "torque"),
        ("kN*m", 1e3, "N*m", "torque"),
        ("mm/s", 1e-3, "m/s", "velocity"),
        ("µm", 1e-6, "m", "displacement"),
        ("km/h", 1 / 3.6, "m/s", "velocity"),
    ],
)
def test_unit_table(label: str, factor: float, si: str, quantity: str) -> None:
    values, unit, q = to_si(np.array([1.0, -2.0]), label)
    np.testing.assert_allclose(values, [factor, -2 * factor], rtol=1e-15)
    assert (unit, q) == (si, quantity)


def test_unknown_unit_kept_verbatim_and_logged(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="epicycle.acquisition.units"):
        values, unit, q = to_si(np.array([3.0]), " furlong/fortnight ")
    assert (unit, q, values[0]) == ("furlong/fortnight", "other", 3.0)
    assert "furlong/fortnight" in caplog.text
    assert unit_info("") is None
    assert normalise_label("( M/S ** 2 )") == "m/s^2"


def test_file_quantity_wins_only_when_units_agree() -> None:
    assert make_channel("t", [0.0, 5.0], 10.0, "V", quantity="tacho").quantity == "tacho"
    ch = make_channel("a", [0.0, 1.0], 10.0, "V", quantity="acceleration")
    assert (ch.quantity, ch.unit) == ("voltage", "V")  # volts need a sensitivity first
    ch = make_channel("a", [1.0], 10.0, "g", quantity="acceleration")
    assert ch.samples[0] == STANDARD_GRAVITY_M_PER_S2


def _slow_gaps(x: np.ndarray) -> list[tuple[int, int]]:
    out, start = [], None
    for i, v in enumerate(x):
        if not math.isfinite(v) and start is None:
            start = i
        if math.isfinite(v) and start is not None:
            out.append((start, i))
            start = None
    if start is not None:
        out.append((start, len(x)))
    return out


def test_gaps_from_nan_matches_slow_loop() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = rng.normal(size=int(rng.integers(0, 40)))
        x[rng.random(x.size) < 0.3] = np.nan
        if x.size:
            x[rng.random(x.size) < 0.05] = np.inf
        assert list(gaps_from_nan(x)) == _slow_gaps(x)
    ch = make_channel("a", [1.0, np.nan, np.inf, 2.0], 1.0, "m/s^2")
    assert ch.gaps == ((1, 3),)


def _slow_snap(inc: float) -> float:
    stored = f"{inc:13.5e}"
    fits = [r for r in STANDARD_RATES_HZ if f"{1.0 / r:13.5e}" == stored]
    return float(min(fits, key=lambda r: abs(r - 1.0 / inc))) if fits else 1.0 / inc


@pytest.mark.parametrize(
    "fs_hz",
    [
        51200.0,
        25600.0,
        65536.0,
        44100.0,
        48000.0,
        20480.0,
        3200.0,
        12800.0,
        96000.0,
        1000.0,
        2048.0,
        10240.0,
        204800.0,
        100.0,
        12.5,
    ],
)
def test_rates_snap_back_after_six_digits(fs_hz: float) -> None:
    stored = float(f"{1.0 / fs_hz:13.5e}")
    assert snap_rate_hz(stored) == fs_hz
    assert snap_rate_hz(stored) == _slow_snap(stored)


def test_snap_matches_slow_loop_and_leaves_odd_rates() -> None:
    rng = np.random.default_rng(5)
    for fs in rng.uniform(10.0, 200_000.0, 200):
        stored = float(f"{1.0 / fs:13.5e}")
        assert snap_rate_hz(stored) == pytest.approx(_slow_snap(stored), rel=1e-12)
    assert snap_rate_hz(float(f"{1 / 12345.6:13.5e}")) == pytest.approx(12345.6, rel=1e-5)
    with pytest.raises(ValueError, match="positive"):
        snap_rate_hz(0.0)
