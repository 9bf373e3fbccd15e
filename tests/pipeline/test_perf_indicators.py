"""The vectorised indicator table equals a plain per-window, per-average reference loop.

The reference below is the straightforward form of the table: for every window, carrier TSA,
the planet and sun averages (the single-purpose :mod:`.tsa` functions), each average's
residual/difference/regular signal by its own FFT (:mod:`.residual` single functions) and
every statistic and gear metric by its 1-D definition in :mod:`.metrics`, one call per value.
The fast path computes the gear metrics over all windows at once (2-D, row-wise).
"""

from __future__ import annotations

import dataclasses
import importlib

import numpy as np
import pandas as pd
import pytest

from epicycle.config import GearboxConfig
from epicycle.core import AngleSignal, Recording
from epicycle.errors import SignalError
from epicycle.pipeline import evidence as ev
from epicycle.pipeline import metrics as mt
from epicycle.pipeline.operating import operating, torque_channel, window_quality
from epicycle.pipeline.tsa import averages as tsa
from epicycle.pipeline.tsa.local_separation import local_planet_averages
from epicycle.pipeline.tsa.residual import (
    OrderModel,
    decompose,
    decompose_rows,
    difference_signal,
    regular_signal,
    residual_signal,
)
from epicycle.pipeline.tsa.windows import planet_hunting_revs
from tests.pipeline.tsa import Defects, synthetic_recording

# the package attribute ``epicycle.pipeline.indicators`` is the function
ind = importlib.import_module("epicycle.pipeline.indicator_table")

RTOL, ATOL = 1e-9, 1e-12


# --------------------------------------------------------------------------- reference loop


def _reference_average(
    avg: tsa.SyncAverage, model: OrderModel, prefix: str, state: ind.IndicatorState
) -> dict[str, float]:
    x = avg.samples
    residual = residual_signal(x, model)
    difference = difference_signal(x, model)
    regular = regular_signal(x, model)
    head = "" if prefix == "tsa" else f"{prefix}_"
    out: dict[str, float] = {}
    for name, sig in (
        (prefix, x),
        (f"{head}residual", residual),
        (f"{head}difference", difference),
    ):
        out[f"{name}_rms"] = mt.rms(sig)
        out[f"{name}_peak"] = mt.peak(sig)
        out[f"{name}_crest_factor"] = mt.crest_factor(sig)
        out[f"{name}_skewness"] = mt.skewness(sig)
        out[f"{name}_kurtosis"] = mt.kurtosis(sig)
    m = model
    base = state.baseline(f"{prefix}_residual")
    running = base.update(mt.residual_variance(residual))
    env = mt.nb4_envelope(x, m.mesh_order)
    env_running = state.baseline(f"{prefix}_envelope").update(mt.residual_variance(env))
    out[f"{prefix}_fm0"] = mt.fm0(
        x, m.mesh_order, sideband_step=m.sideband_step, n_sidebands=m.n_regular_sidebands
    )
    out[f"{prefix}_fm4"] = mt.fm4(difference)
    out[f"{prefix}_m6a"] = mt.m6a(difference)
    out[f"{prefix}_m8a"] = mt.m8a(difference)
    out[f"{prefix}_na4"] = mt.na4(residual, running)
    out[f"{prefix}_na4_star"] = mt.na4(residual, base.star_variance)
    out[f"{prefix}_nb4"] = mt.nb4(env, env_running)
    out[f"{prefix}_energy_ratio"] = mt.energy_ratio(difference, regular)
    out[f"{prefix}_sideband_level_factor"] = mt.sideband_level_factor(
        x, m.mesh_order, m.sideband_step
    )
    out[f"{prefix}_sideband_index"] = mt.sideband_index(x, m.mesh_order, m.sideband_step)
    out[f"{prefix}_n_averages"] = avg.n_averages
    out[f"{prefix}_noise_rms"] = avg.noise_rms
    out[f"{prefix}_coverage"] = avg.coverage
    return out


def _reference_window(
    win: AngleSignal, ctx: ind.PlanetaryContext, state: ind.IndicatorState
) -> dict[str, float]:
    st = ctx.stage
    carrier = tsa.carrier_tsa(win, st)
    phase = tsa.planet_pass_phase(carrier, st, ctx.max_order)
    beta = ind._sensor_angle(phase, ctx, state)
    out = _reference_average(carrier, ctx.carrier_model(), "tsa", state)
    for avg in tsa.planet_averages(win, st, beta, ctx.settings):
        out.update(_reference_average(avg, OrderModel(st.planet_teeth), avg.name, state))
        out[f"{avg.name}_fault_db"] = ev.planet_fault_db(avg, st)
    sun = tsa.sun_average(win, st, beta, ctx.settings)
    out.update(_reference_average(sun, OrderModel(st.sun_teeth), "sun", state))
    out["sun_fault_db"] = ev.sun_fault_db(sun, st)
    out["ring_fault_db"] = ev.ring_fault_db(carrier, st)
    for local in local_planet_averages(win, st, beta, ctx.settings):
        long_enough = win.n_revs >= planet_hunting_revs(st)
        out[f"{local.name}_local_db"] = ev.planet_fault_db(local, st) if long_enough else np.nan
    if win.n_revs >= 4:
        out.update(ev.spectral_evidence_db(win, carrier, st))
    else:
        for key in ("sun_env_db", "planet_env_db", "sun_sideband_db", "planet_sideband_db"):
            out[key] = float("nan")
    out["n_carrier_revs"] = float(win.n_revs)
    out["sensor_angle_deg"] = beta
    out["sensor_angle_estimated_deg"] = phase.sensor_angle_deg
    out["planet_pass_modulation"] = phase.modulation
    return out


def _reference_table(
    rec: Recording, cfg: GearboxConfig, window_revs: int, state: ind.IndicatorState
) -> pd.DataFrame:
    ang, profile, ctx = ind.track_carrier(rec, cfg, None, "acc_ring")
    shaft = ind.report_shaft(cfg, profile)
    rows = []
    for win in ind.carrier_windows(ang, window_revs):
        t0, t1 = ind.window_span_s(win)
        row: dict[str, float | str] = dict(_reference_window(win, ctx, state))
        raw = ind.raw_samples(rec["acc_ring"], t0, t1)
        raw = raw[np.isfinite(raw)]
        row.update(
            raw_rms=mt.rms(raw),
            raw_peak=mt.peak(raw),
            raw_crest_factor=mt.crest_factor(raw),
            raw_skewness=mt.skewness(raw),
            raw_kurtosis=mt.kurtosis(raw),
        )
        quality = window_quality(profile, t0, t1)
        win_profile = ind.window_profile(win, ctx.train, shaft, quality)
        row.update(operating(win_profile, t0, t1, torque_channel(rec)).columns())
        rows.append(row)
    return pd.DataFrame(rows)


def _assert_tables_equal(fast: pd.DataFrame, slow: pd.DataFrame) -> None:
    # the resonance-band envelope columns are per window, not batched (no reference here;
    # test_streaming checks them against the stream)
    fast = fast.drop(columns=[c for c in fast.columns if c.endswith("_band_db")])
    slow = slow.drop(columns=[c for c in slow.columns if c.endswith("_band_db")])
    assert list(fast.columns) == list(slow.columns)
    assert len(fast) == len(slow)
    for col in fast.columns:
        if not pd.api.types.is_numeric_dtype(fast[col]):
            assert (fast[col] == slow[col]).all(), col
        else:
            np.testing.assert_allclose(fast[col], slow[col], rtol=RTOL, atol=ATOL, err_msg=col)


# --------------------------------------------------------------------------- tables


@pytest.fixture(scope="module")
def spall_recording() -> Recording:
    return synthetic_recording(duration_s=6.0, defects=Defects(planet=2))


def test_table_equals_the_per_window_reference(
    spall_recording: Recording, bench_config: GearboxConfig
) -> None:
    state_fast, state_slow = ind.IndicatorState(), ind.IndicatorState()
    fast = ind.indicators(spall_recording, bench_config, window_revs=6, state=state_fast)
    slow = _reference_table(spall_recording, bench_config, 6, state_slow)
    assert len(fast) == 4
    _assert_tables_equal(fast, slow)
    # the running NA4/NB4 baselines end in the same state, keys in the same order
    a, b = state_fast.to_dict(), state_slow.to_dict()
    assert list(a["baselines"]) == list(b["baselines"])
    for key, base in a["baselines"].items():
        ref = b["baselines"][key]
        assert base["count"] == ref["count"] == 4
        assert base["total"] == pytest.approx(ref["total"], rel=1e-12)
        assert (base["frozen_variance"] is None) == (ref["frozen_variance"] is None)


def test_lpm_run_up_equals_the_reference(bench_config: GearboxConfig) -> None:
    from epicycle.models import simulate

    sim = simulate(bench_config, regime="run-up", fault="planet-spall", duration_s=5, seed=1)
    fast = ind.indicators(sim, bench_config, window_revs=2)
    slow = _reference_table(sim, bench_config, 2, ind.IndicatorState())
    assert len(fast) >= 3
    _assert_tables_equal(fast, slow)


@pytest.mark.slow
def test_benchmark_run_up_equals_the_reference(bench_config: GearboxConfig) -> None:
    """The recording of benchmarks/bench_pipeline.py (60 s run-up, 25.6 kHz, planet-2 spall)."""
    from benchmarks.bench_pipeline import run_up_recording

    rec = run_up_recording()
    fast = ind.indicators(rec, bench_config, window_revs=16)
    slow = _reference_table(rec, bench_config, 16, ind.IndicatorState())
    assert len(fast) == 10
    _assert_tables_equal(fast, slow)
    assert fast["planet2_fault_db"].median() > fast["planet1_fault_db"].median() + 6.0


def test_estimated_pass_phase_equals_the_reference(
    spall_recording: Recording, bench_config: GearboxConfig
) -> None:
    ang, _, ctx = ind.track_carrier(spall_recording, bench_config, None, "acc_ring")
    ctx = dataclasses.replace(ctx, config_sensor_angle_deg=None)
    wins = ind.carrier_windows(ang, 8)
    fast_state, slow_state = ind.IndicatorState(), ind.IndicatorState()
    fast = ind.windows_indicators(wins, ctx, fast_state)
    slow = [_reference_window(w, ctx, slow_state) for w in wins]
    assert fast_state.sensor_angle_source == slow_state.sensor_angle_source == "estimated"
    _assert_tables_equal(pd.DataFrame(fast), pd.DataFrame(slow))


def test_single_window_row_equals_the_batch(
    spall_recording: Recording, bench_config: GearboxConfig
) -> None:
    """The streaming form calls window_indicators once per window: same numbers."""
    ang, _, ctx = ind.track_carrier(spall_recording, bench_config, None, "acc_ring")
    wins = ind.carrier_windows(ang, 6)
    batch_state, single_state = ind.IndicatorState(), ind.IndicatorState()
    batch = ind.windows_indicators(wins, ctx, batch_state)
    single = [ind.window_indicators(w, ctx, single_state) for w in wins]
    _assert_tables_equal(pd.DataFrame(batch), pd.DataFrame(single))


def test_average_rows_rejects_mixed_lengths(
    spall_recording: Recording, bench_config: GearboxConfig
) -> None:
    ang, _, ctx = ind.track_carrier(spall_recording, bench_config, None, "acc_ring")
    win = ind.carrier_windows(ang, 6)[0]
    carrier = tsa.carrier_tsa(win, ctx.stage)
    planets, _ = tsa.separate(win, ctx.stage, 90.0, ctx.settings)
    state = ind.IndicatorState()
    with pytest.raises(SignalError, match="one length"):
        ind.average_rows([carrier, planets[0]], OrderModel(24), ["tsa", "planet1"], state)
    with pytest.raises(SignalError, match="one prefix"):
        ind.average_rows([carrier], ctx.carrier_model(), [], state)
    assert not state.baselines


def test_batches_of_windows_equal_one_batch(
    spall_recording: Recording, bench_config: GearboxConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    ang, _, ctx = ind.track_carrier(spall_recording, bench_config, None, "acc_ring")
    wins = ind.carrier_windows(ang, 3)
    assert len(wins) >= 7
    whole_state, split_state = ind.IndicatorState(), ind.IndicatorState()
    whole = ind.windows_indicators(wins, ctx, whole_state)
    monkeypatch.setattr(ind, "WINDOW_BATCH", 3)
    split = ind.windows_indicators(wins, ctx, split_state)
    _assert_tables_equal(pd.DataFrame(split), pd.DataFrame(whole))
    assert split_state.to_dict() == whole_state.to_dict()


def test_state_is_updated_up_to_a_failing_window(
    spall_recording: Recording, bench_config: GearboxConfig
) -> None:
    ang, _, ctx = ind.track_carrier(spall_recording, bench_config, None, "acc_ring")
    good = ind.carrier_windows(ang, 6)[0]
    samples = good.samples.copy()
    samples[100] = np.nan
    bad = dataclasses.replace(good, samples=samples)
    state = ind.IndicatorState()
    with pytest.raises(SignalError):
        ind.windows_indicators([good, good, bad], ctx, state)
    assert state.baselines["tsa_residual"].count == 2
    assert state.baselines["planet3_envelope"].count == 2


# --------------------------------------------------------------------------- row-wise kernels


def _rows(seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.gamma(2.0, size=(7, 288)) - 2.0
    x[1] = 2.5  # constant: zero variance
    x[2] = 0.0  # all zero: zero RMS
    x[3] += 3.0 * np.cos(2 * np.pi * 24 * np.arange(288) / 288)
    return x


def test_row_statistics_equal_the_1d_definitions() -> None:
    x = _rows()
    cols = mt.row_statistics(x, "s")
    single = {
        "rms": mt.rms,
        "peak": mt.peak,
        "crest_factor": mt.crest_factor,
        "skewness": mt.skewness,
        "kurtosis": mt.kurtosis,
    }
    assert list(cols) == [f"s_{k}" for k in single]
    for name, fn in single.items():
        ref = np.array([fn(row) for row in x])
        np.testing.assert_allclose(cols[f"s_{name}"], ref, rtol=1e-12, atol=1e-15, err_msg=name)
    np.testing.assert_allclose(mt.row_rms(x), [mt.rms(row) for row in x], rtol=1e-14)


def test_row_moments_and_normalised_moments() -> None:
    x = _rows()
    moments = mt.row_normalised_moments(x, (4, 6, 8))
    for k, fn in ((4, mt.fm4), (6, mt.m6a), (8, mt.m8a)):
        np.testing.assert_allclose(moments[k], [fn(row) for row in x], rtol=1e-12)
    var = mt.row_central_moments(x, (2,))[2]
    np.testing.assert_allclose(var, [mt.residual_variance(row) for row in x], rtol=1e-14)
    base = np.array([1.0, 0.0, -1.0, 2.0, np.nan, 0.5, 3.0])
    ref = [mt.na4(row, b) for row, b in zip(x, base, strict=True)]
    np.testing.assert_allclose(mt.row_na4(x, base), ref, rtol=1e-12)


def test_row_gear_metrics_equal_the_1d_definitions() -> None:
    x = _rows()
    spec = np.fft.rfft(x, axis=1)
    for step, nsb in ((1, 0), (3, 2)):
        ref = [mt.fm0(row, 24, sideband_step=step, n_sidebands=nsb) for row in x]
        got = mt.row_fm0(x, 24, sideband_step=step, n_sidebands=nsb, spectrum=spec)
        np.testing.assert_allclose(got, ref, rtol=1e-12)
        np.testing.assert_allclose(mt.row_fm0(x, 24, sideband_step=step, n_sidebands=nsb), ref)
        slf, si = mt.row_sidebands(x, 24, step, spec)
        np.testing.assert_allclose(
            slf, [mt.sideband_level_factor(row, 24, step) for row in x], rtol=1e-12
        )
        np.testing.assert_allclose(si, [mt.sideband_index(row, 24, step) for row in x], rtol=1e-12)
    env = mt.row_nb4_envelope(x, 24)
    for got, row in zip(env, x, strict=True):
        np.testing.assert_allclose(got, mt.nb4_envelope(row, 24), rtol=1e-12, atol=1e-12)
    y = _rows(seed=4)
    np.testing.assert_allclose(
        mt.row_energy_ratio(x, y), [mt.energy_ratio(a, b) for a, b in zip(x, y, strict=True)]
    )
    orders = [0, 1, 24, 144]
    amps = mt.row_harmonic_amplitudes(x, orders, spec)
    for got, row in zip(amps, x, strict=True):
        np.testing.assert_allclose(got, mt.harmonic_amplitudes(row, orders), rtol=1e-12)


def test_row_kernels_reject_bad_input() -> None:
    with pytest.raises(SignalError):
        mt.row_statistics(np.array([[1.0, np.nan, 2.0]]), "s")
    with pytest.raises(SignalError):
        mt.row_statistics(np.arange(5.0), "s")  # 1-D
    with pytest.raises(SignalError):
        mt.row_harmonic_amplitudes(np.ones((2, 8)), [5])
    with pytest.raises(SignalError):
        decompose_rows(np.ones((2, 3)), OrderModel(1))


def test_decompose_rows_equals_the_single_functions() -> None:
    x = _rows()[[0, 3, 4]]
    for model in (OrderModel(24), OrderModel(24, 1, 3, 2)):
        sigs = decompose_rows(x, model)
        assert sigs.spectrum is not None
        np.testing.assert_allclose(sigs.spectrum, np.fft.rfft(x, axis=1))
        for i, row in enumerate(x):
            np.testing.assert_allclose(sigs.residual[i], residual_signal(row, model), atol=1e-12)
            np.testing.assert_allclose(
                sigs.difference[i], difference_signal(row, model), atol=1e-12
            )
            np.testing.assert_allclose(sigs.regular[i], regular_signal(row, model), atol=1e-12)
            one = decompose(row, model)
            np.testing.assert_array_equal(one.residual, sigs.residual[i])


def test_raw_statistics_of_a_long_block_equal_the_definitions() -> None:
    x = np.random.default_rng(5).standard_t(5, size=300_001) + 4.0
    cols = mt.statistics(x, "raw")
    assert cols["raw_rms"] == pytest.approx(mt.rms(x), rel=1e-12)
    assert cols["raw_peak"] == mt.peak(x)
    assert cols["raw_skewness"] == pytest.approx(mt.skewness(x), rel=1e-10)
    assert cols["raw_kurtosis"] == pytest.approx(mt.kurtosis(x), rel=1e-10)
    y = x.copy()
    y[[3, 77]] = [np.nan, np.inf]
    assert mt.finite_statistics(y, "raw") == mt.statistics(np.delete(x, [3, 77]), "raw")
    assert mt.finite_statistics(x, "raw") == cols
    with pytest.raises(SignalError):
        mt.statistics(y, "raw")
    with pytest.raises(SignalError):
        mt.finite_statistics(np.array([1.0, np.nan]), "raw")
    # a finite record whose sum overflows is still accepted
    assert mt.peak(np.array([1e308, 1e308, -1.0])) == 1e308


def test_moment_kernel_and_numpy_path_equal_the_definitions() -> None:
    rng = np.random.default_rng(6)
    for n in (2, 3, 5, 8, 1001):
        x = rng.gamma(1.5, size=n) * 3.0 - 1.0
        d = x - x.mean()
        ref = (x.mean(), np.mean(d**2), np.mean(d**3), np.mean(d**4), np.max(np.abs(x)))
        paths = [mt._moment_sums_py(x), mt._moment_sums_numpy(x)]
        kernel = mt._moment_kernel()
        if kernel is not None:
            paths.append(kernel(x))
        for got in paths:
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-14)
    y = np.array([1.0, np.nan, 2.0, 3.0, 4.0])
    assert np.isnan(mt._moment_sums_py(y)[0])  # the caller's cue for the checked path


def test_mean_load_equals_the_full_time_mask() -> None:
    from epicycle.core import Channel
    from epicycle.pipeline.operating import mean_load_nm

    rng = np.random.default_rng(8)
    ch = Channel("torque", 300.0 + rng.standard_normal(5000), 1000.0, "torque", "N*m", t0_s=0.25)
    t = ch.times_s
    spans = [(0.25, 0.3), (0.0, 9.0), (1.2345, 1.2346), (3.0, 3.0005), (4.9, 6.0), (7.0, 8.0)]
    spans += [(-np.inf, 1.0), (2.0, np.inf), (-np.inf, np.inf), (-5.0, -1.0)]
    for t0, t1 in spans:
        inside = ch.samples[(t >= t0) & (t < t1)]
        ref = float(np.mean(inside)) if inside.size else float("nan")
        got = mean_load_nm(ch, t0, t1)
        assert (np.isnan(ref) and np.isnan(got)) or got == ref, (t0, t1)
    # window edges exactly on sample times
    for k in (0, 17, 4999):
        assert mean_load_nm(ch, t[k], t[k] + 0.5e-3) == ch.samples[k]
