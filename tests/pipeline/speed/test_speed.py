"""Tacho → SpeedProfile: edges, integrity, tape joint, quality, shafts (analytic truth)."""

from __future__ import annotations

import numpy as np
import pytest

from epicycle.config import GearboxConfig, config_from_dict
from epicycle.core import Channel, Recording
from epicycle.errors import SignalError
from epicycle.kinematics import GearTrain, shaft_profile
from epicycle.pipeline.speed.tacho import (
    FLAG_EXTRA_REMOVED,
    FLAG_INDEX_GAP,
    FLAG_MISSING_BEFORE,
    band_errors,
    clean_pulses,
    detect_edges,
    profile_from_edges,
    speed_profile,
)
from tests.pipeline.speed import analog_tacho, recording, run_up, true_edges

FS = 25_600.0
PPR = 130


def _slow_edges(x: np.ndarray, fs: float) -> np.ndarray:
    """Obviously-correct Schmitt trigger loop (reference for the vectorised kernel)."""
    low, high = np.percentile(x, [1.0, 99.0])
    lo, mid, hi = low + 0.3 * (high - low), low + 0.5 * (high - low), low + 0.7 * (high - low)
    state = None
    out = []
    last_below_mid = None
    for i, v in enumerate(x):
        if v < mid:
            last_below_mid = i
        if state is None:
            if v >= hi or v <= lo:
                state = v >= hi
            continue
        if not state and v >= hi:
            j = last_below_mid
            out.append((j + (mid - x[j]) / (x[j + 1] - x[j])) / fs)
            state = True
        elif state and v <= lo:
            state = False
    return np.array(out)


def test_edges_match_slow_loop_and_truth() -> None:
    angle = run_up(2.0, 3.0, 0.5)
    t = np.arange(int(0.5 * FS)) / FS
    x = analog_tacho(angle(t), PPR)
    fast = detect_edges(x, FS)
    np.testing.assert_allclose(fast, _slow_edges(x, FS), atol=1e-12)
    truth = true_edges(angle, PPR, 0.5)
    n = min(truth.size, fast.size)
    assert abs(truth.size - fast.size) <= 1
    assert np.max(np.abs(fast[:n] - truth[:n])) * FS < 0.1  # sub-sample accuracy


def test_falling_edges_and_start_mid_pulse() -> None:
    t = np.arange(int(0.2 * FS)) / FS
    theta = 0.002 + 2.0 * t  # u = 0.26 + 260 t: the record starts inside a pulse
    x = analog_tacho(theta, PPR)
    assert x[0] > 4.0
    rising = detect_edges(x, FS)
    falling = detect_edges(x, FS, edge="falling")
    # no false rising edge at t = 0: the first one is the next band (u = 1)
    np.testing.assert_allclose(rising[0], 0.74 / 260.0, atol=0.1 / FS)
    # the pulse in progress ends at u = 0.5: a genuine falling edge
    np.testing.assert_allclose(falling[0], 0.24 / 260.0, atol=0.1 / FS)
    np.testing.assert_allclose(rising[:20] - falling[:20], 0.5 / 260.0, atol=0.1 / FS)


def test_missing_and_extra_pulses_corrected() -> None:
    angle = run_up(3.0, 4.0, 2.0)
    t = np.arange(int(2.0 * FS)) / FS
    x = analog_tacho(angle(t), PPR, missing=[100, 101, 500, 777], extra=[300, 650])
    edges = detect_edges(x, FS)
    train = clean_pulses(edges, PPR)
    truth = true_edges(angle, PPR, 2.0)
    assert train.times_s.size == truth.size - 4  # extras removed, missing not invented
    assert np.count_nonzero(train.flags & FLAG_MISSING_BEFORE) == 3
    assert np.count_nonzero(train.flags & FLAG_EXTRA_REMOVED) == 2
    prof = profile_from_edges(edges, PPR, shaft="carrier", joint_correction=False)
    # angle at every kept edge equals the true pulse angle
    true_angle = angle(prof.times_s) - angle(prof.times_s[0])
    assert np.max(np.abs(prof.angle_rev - true_angle)) < 1e-4
    rpm_err = prof.rpm_at(t[1000:-1000]) - 60 * (3.0 + 0.5 * t[1000:-1000])
    assert np.max(np.abs(rpm_err)) < 1.0  # < 0.5 % at 180-240 rpm, gaps included
    assert np.median(np.abs(rpm_err)) < 0.2
    assert 0.9 < prof.quality < 1.0


def test_missing_tooth_wheel_index() -> None:
    ppr, missing = 60, 2
    angle = run_up(5.0, 6.0, 2.0)
    t = np.arange(int(2.0 * FS)) / FS
    theta = angle(t) + 0.3  # the index (start of the 60-2 gap) is not at the record start
    drop = [k for k in range(0, 800) if k % ppr in (ppr - 2, ppr - 1)]
    x = analog_tacho(theta, ppr, missing=drop)
    edges = detect_edges(x, FS)
    prof = profile_from_edges(edges, ppr, shaft="sun", missing_pulses=missing)
    train = clean_pulses(edges, ppr, missing_pulses=missing)
    assert np.count_nonzero(train.flags & FLAG_INDEX_GAP) >= 10
    assert np.count_nonzero(train.flags & FLAG_MISSING_BEFORE) == 0
    # angle is referred to the index: whole revolutions at the pulse after each gap
    true_angle = theta[0] + (angle(prof.times_s) - angle(0.0))
    offset = prof.angle_rev - true_angle
    np.testing.assert_allclose(offset, offset[0], atol=1e-4)
    assert abs(np.round(offset[0] * ppr) - offset[0] * ppr) < 1e-2
    assert abs(np.mod(-offset[0], 1.0)) < 1e-3 or abs(np.mod(-offset[0], 1.0) - 1) < 1e-3
    assert prof.quality > 0.95


def _joint_errors() -> np.ndarray:
    err = np.zeros(PPR)
    err[0] = 0.3  # the joint band sits 0.3 band late: one long, one short interval
    return err - err.mean()


def test_tape_joint_learnt_and_ripple_reduced() -> None:
    duration = 12.0
    angle = run_up(4.0, 5.0, duration)
    t = np.arange(int(duration * FS)) / FS
    x = analog_tacho(angle(t), PPR, band_error_steps=_joint_errors())
    edges = detect_edges(x, FS)
    learnt = band_errors(clean_pulses(edges, PPR))
    # band numbering starts at the first detected edge: compare up to a circular shift
    shift = int(np.argmax(learnt))
    np.testing.assert_allclose(np.roll(learnt, -shift), _joint_errors(), atol=3e-3)
    raw = profile_from_edges(edges, PPR, shaft="carrier", joint_correction=False)
    fixed = profile_from_edges(edges, PPR, shaft="carrier")
    tq = t[int(0.5 * FS) : int(11.5 * FS) : 7]
    truth = 60.0 * (4.0 + tq / duration)
    ripple_raw = np.std(raw.rpm_at(tq) - truth)
    ripple_fixed = np.std(fixed.rpm_at(tq) - truth)
    assert ripple_raw / ripple_fixed > 20.0  # stated factor: ≥ 20× less once-per-rev ripple


def test_quality_drops_on_jittery_tacho() -> None:
    rng = np.random.default_rng(3)
    times = np.arange(1, 2000) / (PPR * 5.0)
    clean = profile_from_edges(times, PPR, shaft="carrier")
    jitter = times + rng.normal(0.0, 0.3 / (PPR * 5.0), times.size)
    noisy = profile_from_edges(np.sort(jitter), PPR, shaft="carrier")
    assert clean.quality > 0.99
    assert noisy.quality < 0.5


def test_coverage_lowers_quality() -> None:
    times = np.arange(1, 1000) / (PPR * 5.0)  # pulses cover ~1.5 s of a 6 s record
    prof = profile_from_edges(times, PPR, shaft="carrier", record_span_s=(0.0, 6.0))
    assert 0.2 < prof.quality < 0.3


def test_shaft_profile_ratio() -> None:
    cfg = _cfg()
    train = GearTrain.from_config(cfg)
    carrier = profile_from_edges(np.arange(1, 600) / (PPR * 4.9333), PPR, shaft="carrier")
    sun = shaft_profile(carrier, train, "sun")
    np.testing.assert_allclose(sun.rpm_at([0.5]), 4.9333 * 60 * 81 / 16, rtol=1e-6)
    assert sun.shaft == "sun"
    with pytest.raises(SignalError):
        shaft_profile(carrier, train, "ring")


def _cfg(extra_tacho: str = "") -> GearboxConfig:
    data = {
        "gearbox": {
            "sun_teeth": 16,
            "planet_teeth": 24,
            "ring_teeth": 65,
            "planets": 3,
            "fixed": "ring",
            "input": "sun",
        },
        "tacho": {"channel": "tacho", "shaft": "carrier", "pulses_per_rev": PPR},
        "sensors": [{"channel": "acc_ring", "angle_deg": 90}],
        "operating": {"shaft": "sun", "rpm_min": 200.0, "rpm_max": 1600.0},
    }
    return config_from_dict(data)


def test_speed_profile_uses_tacho_metadata_and_speed_channel() -> None:
    cfg = _cfg()
    angle = run_up(2.0, 2.5, 1.0)
    t = np.arange(int(FS)) / FS
    rec = recording(FS, tacho=(analog_tacho(angle(t), PPR), "tacho"))
    prof = speed_profile(rec, cfg)
    assert prof.source == "tacho"
    assert prof.shaft == "carrier"
    np.testing.assert_allclose(prof.rpm_at([0.5]), 60 * 2.25, rtol=1e-4)
    sun = speed_profile(rec, cfg, shaft="sun")
    np.testing.assert_allclose(sun.rpm_at([0.5]), 60 * 2.25 * 81 / 16, rtol=1e-4)
    # exact edges from a CAN DAQ win over detection
    edges = true_edges(angle, PPR, 1.0)
    meta = Recording(rec.channels.values(), metadata={"tacho_edges_s": list(edges)})
    exact = speed_profile(meta, cfg)
    np.testing.assert_allclose(exact.times_s[::4], edges)  # 4 smooth-fit knots per pulse
    np.testing.assert_allclose(exact.angle_rev[::4], np.arange(edges.size) / PPR, atol=1e-9)
    # an rpm channel as tacho is integrated to angle
    rpm = Channel("tacho", 60 * (2.0 + 0.5 * t), FS, quantity="speed", unit="rpm")
    from_rpm = speed_profile(Recording([rpm]), cfg)
    np.testing.assert_allclose(from_rpm.angle_at([0.8]), angle(np.array([0.8])), rtol=1e-6)


def test_too_few_pulses_raise() -> None:
    with pytest.raises(SignalError):
        clean_pulses([0.1, 0.2], PPR)


def test_numpy_and_compiled_edge_paths_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    from epicycle.pipeline.speed import tacho as speed

    angle = run_up(2.0, 3.0, 0.5)
    t = np.arange(int(0.5 * FS)) / FS
    x = analog_tacho(angle(t), PPR, extra=[40])
    compiled = detect_edges(x, FS)
    monkeypatch.setattr(speed, "_edge_kernel", lambda: None)
    np.testing.assert_allclose(detect_edges(x, FS), compiled, atol=1e-12)
