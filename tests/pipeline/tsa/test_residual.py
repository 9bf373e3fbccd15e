"""Regular, residual and difference signals: exact order removal on one period."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.errors import SignalError
from epicycle.pipeline.tsa.residual import (
    OrderModel,
    decompose,
    difference_signal,
    order_mask,
    regular_signal,
    residual_signal,
)

N = 960
THETA = np.arange(N) / N


def _tone(order: int, amp: float = 1.0, phase: float = 0.0) -> np.ndarray:
    return amp * np.cos(2 * np.pi * order * THETA + phase)


def test_fixed_axis_definitions() -> None:
    m = 24
    shaft = _tone(1, 0.5)
    mesh = _tone(m, 2.0) + _tone(2 * m, 1.0, 0.4)
    first_sb = _tone(m - 1, 0.3) + _tone(m + 1, 0.2)
    second_sb = _tone(m + 2, 0.1)
    fault = _tone(7, 0.05) + _tone(101, 0.04)
    x = 3.0 + shaft + mesh + first_sb + second_sb + fault
    model = OrderModel(m, shaft_orders=1)
    np.testing.assert_allclose(residual_signal(x, model), first_sb + second_sb + fault, atol=1e-12)
    np.testing.assert_allclose(difference_signal(x, model), second_sb + fault, atol=1e-12)
    np.testing.assert_allclose(regular_signal(x, model), shaft + mesh + first_sb, atol=1e-12)
    sigs = decompose(x, model)
    np.testing.assert_allclose(sigs.regular + sigs.difference + 3.0, x, atol=1e-12)
    np.testing.assert_allclose(sigs.residual, residual_signal(x, model), atol=1e-12)
    np.testing.assert_allclose(sigs.difference, difference_signal(x, model), atol=1e-12)
    np.testing.assert_allclose(sigs.regular, regular_signal(x, model), atol=1e-12)


def test_planetary_carrier_model_keeps_non_planet_pass_lines() -> None:
    m, n = 65, 3
    # healthy ring-sensor lines of a sequentially phased set: multiples of 3 near 65 and 130
    healthy = _tone(63, 0.5) + _tone(66, 1.0) + _tone(69, 0.4) + _tone(72, 0.1) + _tone(132, 0.6)
    carrier_sb = _tone(64, 0.05)  # a carrier-order sideband (not a planet-pass line)
    far_line = _tone(78, 0.07)  # a multiple of 3 farther than 2·3 from 65
    x = healthy + carrier_sb + far_line
    model = OrderModel(m, shaft_orders=0, sideband_step=n, n_regular_sidebands=2)
    res = residual_signal(x, model)
    np.testing.assert_allclose(res, carrier_sb + _tone(72, 0.1) + far_line, atol=1e-12)
    diff = difference_signal(x, model)  # one more planet-pass line each side: 72 goes too
    np.testing.assert_allclose(diff, carrier_sb + far_line, atol=1e-12)


def test_order_mask_content() -> None:
    mask = order_mask(64, OrderModel(10, shaft_orders=2, sideband_step=1), n_sidebands=1)
    assert sorted(np.flatnonzero(mask)) == [0, 1, 2, 9, 10, 11, 19, 20, 21, 29, 30, 31]
    mask = order_mask(200, OrderModel(65, shaft_orders=0, sideband_step=3), n_sidebands=1)
    assert sorted(np.flatnonzero(mask)) == [0, 63, 66]


def test_bad_models() -> None:
    with pytest.raises(SignalError):
        OrderModel(0)
    with pytest.raises(SignalError):
        OrderModel(10, shaft_orders=-1)
    with pytest.raises(SignalError):
        residual_signal([1.0, np.nan, 0.0, 1.0], OrderModel(1))
