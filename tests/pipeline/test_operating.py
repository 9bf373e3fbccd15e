"""Operating descriptors: rpm statistics, regime, quality and load of a window."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.core import Channel, SpeedProfile
from epicycle.errors import SignalError
from epicycle.pipeline import operating as op


def _profile(rpm_of_t, duration_s: float = 10.0, flags: np.ndarray | None = None) -> SpeedProfile:
    t = np.linspace(0.0, duration_s, 2001)
    rev_per_s = rpm_of_t(t) / 60.0
    angle = np.concatenate(([0.0], np.cumsum(0.5 * (rev_per_s[1:] + rev_per_s[:-1]) * np.diff(t))))
    return SpeedProfile(
        "carrier", t, angle, pulse_flags=flags if flags is not None else np.zeros(t.size, int)
    )


def test_stationary_statistics() -> None:
    sp = _profile(lambda t: 300.0 + 0.0 * t)
    o = op.operating(sp, 1.0, 9.0)
    assert o.regime == "stationary"
    assert o.rpm_mean == pytest.approx(300.0, rel=1e-6)
    assert o.rpm_min == pytest.approx(300.0, rel=1e-4)
    assert o.rpm_max == pytest.approx(300.0, rel=1e-4)
    assert o.load_nm is None
    assert "load_nm" not in o.columns()


@pytest.mark.parametrize(
    ("rpm", "regime"),
    [
        (lambda t: 100.0 + 50.0 * t, "run-up"),
        (lambda t: 600.0 - 40.0 * t, "run-down"),
        (lambda t: 100.0 + 500.0 * (1 - np.exp(-t / 3.0)), "run-up"),  # non-linear ramp
        (lambda t: 850.0 + 350.0 * np.sign(np.sin(2 * np.pi * t / 4.0)), "variable"),
        (lambda t: 500.0 + 100.0 * np.sin(2 * np.pi * t / 3.0), "variable"),
        (lambda t: 500.0 + 5.0 * np.sin(2 * np.pi * t), "stationary"),
    ],
)
def test_regimes(rpm, regime: str) -> None:
    assert op.operating(_profile(rpm), 0.0, 10.0).regime == regime


def test_regime_is_robust_to_rpm_noise() -> None:
    rng = np.random.default_rng(5)
    t = np.linspace(0, 10, 64)
    rpm = 100 + 50 * t + rng.normal(0, 3, t.size)
    assert op.classify_regime(t, rpm) == "run-up"
    with pytest.raises(SignalError):
        op.classify_regime(t[:2], rpm[:2])


def test_run_up_statistics() -> None:
    o = op.operating(_profile(lambda t: 100.0 + 50.0 * t), 2.0, 6.0)
    assert o.rpm_min == pytest.approx(200.0, rel=1e-3)
    assert o.rpm_max == pytest.approx(400.0, rel=1e-3)
    assert o.rpm_mean == pytest.approx(300.0, rel=1e-3)
    assert (o.t_start_s, o.t_end_s) == (2.0, 6.0)


def test_load_and_quality() -> None:
    flags = np.zeros(2001, int)
    flags[200:400] = 1  # 1.0–2.0 s flagged
    sp = _profile(lambda t: 300.0 + 0 * t, flags=flags)
    fs = 1000.0
    torque = Channel("torque", 250.0 + 50.0 * (np.arange(10000) >= 5000), fs, "torque", "N*m")
    o = op.operating(sp, 0.0, 5.0, torque)
    assert o.load_nm == pytest.approx(250.0)
    assert o.speed_quality == pytest.approx(1 - 200 / 1001, abs=2e-3)
    assert op.operating(sp, 5.0, 10.0, torque).load_nm == pytest.approx(300.0)
    assert op.operating(sp, 5.0, 10.0).speed_quality == 1.0
    with pytest.raises(SignalError):
        op.operating(sp, 3.0, 3.0)


def test_theil_sen_matches_scipy() -> None:
    from scipy.stats import theilslopes

    rng = np.random.default_rng(8)
    t = np.sort(rng.uniform(0, 5, 40))
    y = 3.0 * t + rng.standard_t(1.5, t.size)
    assert op.theil_sen_slope(t, y) == pytest.approx(theilslopes(y, t)[0], rel=1e-12)


def test_inserted_knots_do_not_lower_the_quality() -> None:
    """The smooth angle fit inserts 3 knots per tacho pulse: they are not defects."""
    from epicycle.pipeline.speed.tacho import FLAG_INSERTED, FLAG_OUTLIER

    flags = np.full(2001, FLAG_INSERTED)
    flags[::4] = 0
    sp = _profile(lambda t: 300.0 + 0 * t, flags=flags.copy())
    assert op.operating(sp, 0.0, 10.0).speed_quality == 1.0
    flags[800:1000] |= FLAG_OUTLIER  # 4.0–5.0 s: an outlier interval
    sp = _profile(lambda t: 300.0 + 0 * t, flags=flags)
    assert op.operating(sp, 0.0, 10.0).speed_quality == pytest.approx(1 - 200 / 2001, abs=2e-3)


def test_tacho_windows_of_a_clean_simulation_have_full_quality() -> None:
    from epicycle.config import load_config
    from epicycle.models import simulate
    from epicycle.pipeline import indicators
    from epicycle.resources import config_path

    cfg = load_config(config_path("cantabria_b2b.toml"))
    rec = simulate(cfg, speed_rpm=1000.0, duration_s=6.0, seed=1, noise_snr_db=30.0)
    table = indicators(rec, cfg, window_revs=4)
    assert (table["speed_quality"] > 0.99).all()
