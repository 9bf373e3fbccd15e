"""Analytic checks of the phenomenological model: lines, planet summation, fault events,
tacho edges, sensor-angle convention, SNR and determinism."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from epicycle.config import GearboxConfig, load_config
from epicycle.errors import ConfigError
from epicycle.kinematics import GearTrain
from epicycle.models.phenomenological import PhenoScenario, simulate_phenomenological
from epicycle.models.phenomenological.speed import integrated_revs, speed_rpm_at
from tests.conftest import CONFIGS

FS = 20480.0


def _cfg(name: str, **tacho: Any) -> GearboxConfig:
    cfg = load_config(CONFIGS / name)
    if tacho:
        assert cfg.tacho is not None
        cfg = cfg.model_copy(update={"tacho": cfg.tacho.model_copy(update=tacho)})
    return cfg


B2B = "cantabria_b2b.toml"
FOUR = "four_planet_sun_keyphasor.toml"


def _carrier_hz(cfg: GearboxConfig, input_rpm: float) -> float:
    return abs(GearTrain.from_config(cfg).ratio("carrier")) * input_rpm / 60.0


def _clean(cfg: GearboxConfig, input_rpm: float, duration_s: float, **kw: Any) -> np.ndarray:
    """Constant-speed, noise-free, confounder-free acceleration (rpm_from = rpm_to)."""
    sc = PhenoScenario(
        regime="run-up", rpm_from=input_rpm, rpm_to=input_rpm, duration_s=duration_s, fs_hz=FS,
        snr_db=None, confounders=False, planet_scatter=False, gain=1.0,
    )  # fmt: skip
    rec = simulate_phenomenological(cfg, sc, seed=kw.pop("seed", 5), **kw)
    return rec.channels["acc_ring"].samples


@pytest.mark.parametrize(("name", "carrier_hz", "revs"), [(B2B, 5.0, 20), (FOUR, 4.75, 19)])
def test_healthy_lines_only_at_carrier_orders_multiple_of_n(
    name: str, carrier_hz: float, revs: int
) -> None:
    """Equal spacing: Σ over planets keeps only carrier orders k·N (McFadden & Smith 1985),
    concentrated around the mesh harmonics h·Z_r·f_c (SPEC §2)."""
    cfg = _cfg(name)
    gb = cfg.gearbox
    assert gb is not None
    rpm = carrier_hz * 60.0 / abs(GearTrain.from_config(cfg).ratio("carrier"))
    x = _clean(cfg, rpm, revs / carrier_hz)  # 4 s: whole carrier turns and samples
    spec = np.abs(np.fft.rfft(x)) / x.size
    per_order = revs  # FFT bins per carrier order: the record holds whole carrier turns
    bins = np.arange(spec.size)
    on_grid = bins % (per_order * gb.planets) == 0
    top = spec.max()
    assert spec[~on_grid].max() < 1e-9 * top
    # the strongest line lies within N orders of the first mesh harmonic Z_r·f_c
    peak_order = np.argmax(spec) / per_order
    harmonics = np.arange(1, 7) * gb.ring_teeth
    assert np.min(np.abs(peak_order - harmonics)) <= gb.planets
    # and most of the energy sits within ±2N orders of the mesh harmonics
    order = bins / per_order
    near = np.min(np.abs(order[:, None] - harmonics[None, :]), axis=1) <= 2 * gb.planets
    assert np.sum(spec[near] ** 2) > 0.9 * np.sum(spec**2)


def test_unequal_spacing_breaks_the_cancellation() -> None:
    """The b2b test set's planets are at 60/180/300° (equal); moved to 0/100/250° lines appear
    off the k·N grid — the cancellation is a property of the geometry, not of the model."""
    cfg = _cfg(B2B)
    gb = cfg.gearbox
    assert gb is not None
    cfg = cfg.model_copy(
        update={"gearbox": gb.model_copy(update={"planet_angles_deg": (0.0, 100.0, 250.0)})}
    )
    rpm = 5.0 * 60.0 / abs(GearTrain.from_config(cfg).ratio("carrier"))
    x = _clean(cfg, rpm, 4.0)
    spec = np.abs(np.fft.rfft(x)) / x.size
    off = np.arange(spec.size) % (20 * 3) != 0
    assert spec[off].max() > 1e-3 * spec.max()


def test_confounder_lines_at_shaft_and_line_frequencies() -> None:
    cfg = _cfg(FOUR)
    rpm = 1500.0  # sun 25 Hz, carrier 4.75 Hz; 4 s: whole turns of both
    sc = PhenoScenario(
        regime="run-up", rpm_from=rpm, rpm_to=rpm, duration_s=4.0, snr_db=None,
        planet_scatter=False, gain=1.0,
    )  # fmt: skip
    rec = simulate_phenomenological(cfg, sc, seed=2)
    x = rec.channels["acc_ring"].samples
    spec = np.abs(np.fft.rfft(x)) * 2 / x.size
    f = np.fft.rfftfreq(x.size, 1 / FS)
    draws = rec.metadata["draws"]

    def at(hz: float) -> float:
        return float(spec[np.argmin(np.abs(f - hz))])

    assert at(25.0) == pytest.approx(draws["unbalance_sun"], rel=1e-6)
    # carrier once-per-turn: unbalance plus the eccentricity's modulation share one bin
    assert at(4.75) > 0.5 * draws["unbalance_carrier"]
    line = draws["line_hz"]
    assert at(line) == pytest.approx(draws["line_amplitudes"][0], rel=1e-6)
    assert at(3 * line) == pytest.approx(draws["line_amplitudes"][2], rel=1e-6)


def _events(cfg: GearboxConfig, fault: str, rpm: float, **kw: Any) -> np.ndarray:
    from epicycle.models.phenomenological.angles import fixed_ring_train, stage_angles
    from epicycle.models.phenomenological.draws import draw_machine
    from epicycle.models.phenomenological.faults import Geometry, fault_effects

    train = fixed_ring_train(cfg)
    st = train.stage
    t = np.arange(int(4 * FS)) / FS
    knots = ((0.0, rpm), (4.0, rpm))
    ang = stage_angles(st, train, 3.7 + integrated_revs(t, knots), speed_rpm_at(t, knots))
    draw = draw_machine(np.random.default_rng(1), st.n_planets, FS, **kw)
    alphas = np.asarray(st.planet_angles_rad) / (2 * math.pi)
    geo = Geometry(st.sun_teeth, st.planet_teeth, st.ring_teeth, alphas, 0.1)
    w = np.ones((t.size, st.n_planets))
    fx = fault_effects(
        fault, 1.0, 0, geo, ang, t, draw, w, np.ones(t.size), np.random.default_rng()
    )
    return fx.impact_times_s


@pytest.mark.parametrize("name", [B2B, FOUR])
@pytest.mark.parametrize(
    ("fault", "key", "flank"),
    [("sun", "sun", None), ("ring", "ring", None), ("planet", "planet", "ring"),
     ("planet", "planet", "sun"), ("planet", "planet_both_flanks", "both")],
)  # fmt: skip
def test_fault_events_at_the_kinematic_fault_frequency(
    name: str, fault: str, key: str, flank: str | None
) -> None:
    """Impact instants repeat at the fault frequencies of SPEC §2 (epicycle.kinematics)."""
    cfg = _cfg(name)
    rpm = 1500.0
    t = _events(cfg, fault, rpm, flank=flank)
    rate = GearTrain.from_config(cfg).event_rates()[key] * rpm / 60.0
    assert t.size == pytest.approx(4.0 * rate, abs=1.0)
    # equal spacing (sun, ring: the planets are equally spaced; planet: half a turn apart)
    assert np.allclose(np.diff(t), 1.0 / rate, rtol=1e-6)


def test_ring_defect_path_is_fixed_in_space_planet_path_moves() -> None:
    """Ring-defect impacts keep one amplitude whatever planet rolls over the defect; a planet
    fault's impacts follow its pass window (amplitude swings by > 3× over a carrier turn)."""
    cfg = _cfg(B2B)
    base = dict(
        regime="run-up", rpm_from=1500.0, rpm_to=1500.0, duration_s=4.0, snr_db=None,
        confounders=False, planet_scatter=False, gain=1.0, severity=1.0,
    )  # fmt: skip
    from epicycle.models.phenomenological import synth

    amps = {}
    orig = synth.ringing

    def spy(times: Any, a: Any, *args: Any) -> Any:
        amps["a"] = np.asarray(a)
        return orig(times, a, *args)

    synth.ringing = spy  # type: ignore[assignment]
    try:
        simulate_phenomenological(cfg, PhenoScenario(fault="ring", **base), seed=3)  # type: ignore[arg-type]
        ring = amps["a"]
        simulate_phenomenological(
            cfg,
            PhenoScenario(fault="planet", flank="ring", **base),
            seed=3,  # type: ignore[arg-type]
        )
        planet = amps["a"]
    finally:
        synth.ringing = orig  # type: ignore[assignment]
    # jitter aside (≤ 25 % sd), the ring's amplitudes do not depend on the carrier angle
    assert np.std(np.log(ring)) < 0.35
    assert planet.max() / planet.min() > 3.0


def _edges(x: np.ndarray, edge: str) -> np.ndarray:
    """Mid-level crossings with linear interpolation (fractional sample index)."""
    mid = 0.5 * (x.max() + x.min())
    above = x >= mid
    hit = np.flatnonzero(
        (~above[:-1] & above[1:]) if edge == "rising" else (above[:-1] & ~above[1:])
    )
    return hit + (mid - x[hit]) / (x[hit + 1] - x[hit])


@pytest.mark.parametrize("shaft", ["carrier", "sun", "planet"])
@pytest.mark.parametrize("ppr", [1, 2, 37, 130])
@pytest.mark.parametrize("edge", ["rising", "falling"])
def test_tacho_edges_at_band_angles(shaft: str, ppr: int, edge: str) -> None:
    """Every band-start edge sits at shaft angle i/ppr (the joint band shifted by its error),
    and the angle origin is the first edge in the record."""
    cfg = _cfg(B2B, shaft=shaft, pulses_per_rev=ppr, edge=edge)
    joint = 0.2 / ppr
    sc = PhenoScenario(
        regime="run-up", rpm_from=600.0, rpm_to=1500.0, duration_s=3.0, snr_db=None,
        tacho_joint_error_rev=joint,
    )  # fmt: skip
    rec = simulate_phenomenological(cfg, sc, seed=11)
    x = rec.channels["tacho"].samples
    idx = _edges(x, edge)
    # the model's own angles, recomputed from its speed law (start angle from the metadata)
    knots = ((0.0, 600.0), (3.0, 1500.0))
    train = GearTrain.from_config(cfg)
    per_input = (
        abs(train.ratio("planet") - train.ratio("carrier"))
        if shaft == "planet"
        else abs(train.ratio(shaft))
    )
    revs = rec.metadata["start_input_rev"] + integrated_revs(idx / FS, knots)
    pos = np.mod(per_input * revs * ppr, ppr)
    band = np.floor(pos + 0.5).astype(int) % ppr
    expected = np.where(band == ppr - 1, joint * ppr, 0.0) if ppr > 1 else joint * ppr
    frac = pos - np.floor(pos + 0.5)
    frac = np.where((band == ppr - 1) & (ppr > 1), pos - (ppr - 1), frac)
    assert np.allclose(frac, expected, atol=2e-5 * ppr)
    carrier0 = abs(train.ratio("carrier")) * (
        rec.metadata["start_input_rev"] + integrated_revs(np.array([idx[0] / FS]), knots)
    )
    assert rec.metadata["angle_origin_carrier_deg"] == pytest.approx(360 * carrier0[0], abs=1e-3)


def test_missing_pulses_are_absent() -> None:
    cfg = _cfg(B2B, shaft="sun", pulses_per_rev=60, missing_pulses=2)
    sc = PhenoScenario(regime="run-up", rpm_from=1200.0, rpm_to=1200.0, duration_s=2.0, snr_db=None)
    x = simulate_phenomenological(cfg, sc, seed=1).channels["tacho"].samples
    n = _edges(x, "rising").size
    assert n == pytest.approx(40 * 58, abs=2)  # 20 Hz × 2 s turns × 58 bands


@pytest.mark.parametrize("name", [B2B, FOUR])
def test_sensor_angle_convention(name: str) -> None:
    """Planet k passes the sensor when the carrier angle measured from the first tacho edge
    is angle_deg − planet_angle_k (README "Sensor angle and planet-pass phase")."""
    cfg = _cfg(name)
    gb = cfg.gearbox
    assert gb is not None
    assert cfg.tacho is not None
    rpm = 1500.0
    fc = _carrier_hz(cfg, rpm)
    sc = PhenoScenario(
        regime="run-up", rpm_from=rpm, rpm_to=rpm, duration_s=3.0, snr_db=None,
        confounders=False, planet_scatter=False, gain=1.0,
    )  # fmt: skip
    rec = simulate_phenomenological(cfg, sc, seed=8)
    t_edge = _edges(rec.channels["tacho"].samples, cfg.tacho.edge)[0] / FS
    x = rec.channels["acc_ring"].samples
    power = np.convolve(x**2, np.ones(int(FS / 100)) / int(FS / 100), mode="same")
    t = np.arange(x.size) / FS
    theta = np.mod(360.0 * fc * (t - t_edge), 360.0)
    spacing = 360.0 / gb.planets
    # average the mesh power over many turns in 1° carrier bins, folded by the planet spacing
    folded = np.floor(np.mod(theta, spacing)).astype(int)
    prof = np.bincount(folded, power, int(spacing)) / np.bincount(folded, None, int(spacing))
    peak = float(np.argmax(prof)) + 0.5
    angles = gb.planet_angles_deg or [360.0 * k / gb.planets for k in range(gb.planets)]
    sensor = cfg.sensors[0].angle_deg
    assert sensor is not None
    expected = np.mod(sensor - angles[0], spacing)
    off = (peak - expected + spacing / 2) % spacing - spacing / 2
    assert abs(off) < 3.0


@pytest.mark.parametrize("snr_db", [6.0, 30.0])
@pytest.mark.parametrize("fault", ["none", "sun"])
def test_snr_as_specified(snr_db: float, fault: str) -> None:
    """Noise RMS = healthy vibration RMS / 10^(SNR/20), whatever the fault and the gain."""
    cfg = _cfg(B2B)
    sc = PhenoScenario(duration_s=2.0, snr_db=snr_db, fault=fault, severity=1.0)
    noisy = simulate_phenomenological(cfg, sc, seed=4).channels["acc_ring"].samples
    clean = simulate_phenomenological(cfg, sc, seed=4, snr_db=None).channels["acc_ring"].samples
    healthy = simulate_phenomenological(cfg, sc, seed=4, snr_db=None, fault="none")
    h = healthy.channels["acc_ring"].samples
    noise = noisy - clean
    ratio_db = 20 * np.log10(np.sqrt(np.mean(h**2)) / np.sqrt(np.mean(noise**2)))
    assert ratio_db == pytest.approx(snr_db, abs=1e-9)


def test_determinism_by_seed_and_fault_only_difference() -> None:
    cfg = _cfg(FOUR)
    sc = PhenoScenario(duration_s=1.0, snr_db=10.0)
    a = simulate_phenomenological(cfg, sc, seed=7)
    b = simulate_phenomenological(cfg, sc, seed=7)
    c = simulate_phenomenological(cfg, sc, seed=8)
    for ch in ("acc_ring", "tacho"):
        assert np.array_equal(a.channels[ch].samples, b.channels[ch].samples)
    assert not np.allclose(a.channels["acc_ring"].samples, c.channels["acc_ring"].samples)
    assert a.metadata["draws"] == b.metadata["draws"] != c.metadata["draws"]
    # same seed, with a fault: the healthy parts (machine, noise, tacho) are identical
    f = simulate_phenomenological(cfg, sc, seed=7, fault="ring")
    assert np.array_equal(f.channels["tacho"].samples, a.channels["tacho"].samples)
    assert f.metadata["draws"] == a.metadata["draws"]


def test_exact_angle_of_a_run_up() -> None:
    """Piecewise-linear speed: the angle is the closed-form quadratic (and its slope the speed)."""
    t = np.linspace(-1.0, 13.0, 1401)
    knots = ((0.0, 600.0), (12.0, 1500.0))
    revs = integrated_revs(t, knots)
    inside = (t >= 0) & (t <= 12)
    ti = t[inside]
    assert np.allclose(revs[inside], 10.0 * ti + 0.5 * (25.0 - 10.0) / 12.0 * ti**2, atol=1e-9)
    assert revs[t < 0] == pytest.approx(10.0 * t[t < 0])
    assert np.allclose(
        np.gradient(revs, t)[inside][1:-1] * 60, speed_rpm_at(ti, knots)[1:-1], rtol=1e-3
    )


def test_bad_input_is_a_config_error() -> None:
    cfg = _cfg(B2B)
    with pytest.raises(ConfigError, match="regime"):
        PhenoScenario(regime="variable-load")
    with pytest.raises(ConfigError, match="planet"):
        simulate_phenomenological(cfg, PhenoScenario(fault="planet", planet=4, duration_s=0.5))
    with pytest.raises(ConfigError, match="half a band"):
        simulate_phenomenological(cfg, PhenoScenario(duration_s=0.5, tacho_joint_error_rev=0.01))
    gb = cfg.gearbox
    assert gb is not None
    held = cfg.model_copy(update={"gearbox": gb.model_copy(update={"fixed": "carrier"})})
    with pytest.raises(ConfigError, match="fixed ring"):
        simulate_phenomenological(held, PhenoScenario(duration_s=0.5))


def test_five_planets_cancel_too() -> None:
    """A 20/30/80 five-planet set ((Z_s + Z_r)/N = 20): only carrier orders 5k remain."""
    cfg = _cfg(FOUR)
    gb = cfg.gearbox
    assert gb is not None
    five = {"sun_teeth": 20, "planet_teeth": 30, "ring_teeth": 80, "planets": 5}
    cfg = cfg.model_copy(update={"gearbox": gb.model_copy(update=five)})
    rpm = 5.0 * 60.0 / abs(GearTrain.from_config(cfg).ratio("carrier"))  # carrier 5 Hz
    x = _clean(cfg, rpm, 4.0)
    spec = np.abs(np.fft.rfft(x)) / x.size
    off = np.arange(spec.size) % (20 * 5) != 0
    assert spec[off].max() < 1e-9 * spec.max()


def test_variable_speed_stays_within_its_limits() -> None:
    cfg = _cfg(B2B)
    sc = PhenoScenario(regime="variable-speed", rpm_from=500.0, rpm_to=1200.0, duration_s=6.0)
    rec = simulate_phenomenological(cfg, sc, seed=3)
    assert 500.0 <= rec.metadata["rpm_min"] < rec.metadata["rpm_max"] <= 1200.0
    assert rec.metadata["rpm_max"] - rec.metadata["rpm_min"] > 50.0


@pytest.mark.parametrize("name", [B2B, FOUR])
@pytest.mark.parametrize(("fault", "key"), [("sun", "sun"), ("ring", "ring")])
def test_fault_line_in_the_envelope_spectrum(name: str, fault: str, key: str) -> None:
    """The fault's own signal (faulty − healthy record of one seed) has its strongest envelope
    line near the fault frequency exactly at it (SPEC §2)."""
    from scipy import signal

    cfg = _cfg(name)
    rpm = 1500.0
    healthy = _clean(cfg, rpm, 4.0, seed=21)
    faulty = _clean(cfg, rpm, 4.0, seed=21, fault=fault, severity=1.0)
    env = np.abs(signal.hilbert(faulty - healthy))
    spec = np.abs(np.fft.rfft((env - env.mean()) * np.hanning(env.size)))
    f = np.fft.rfftfreq(env.size, 1 / FS)
    line = GearTrain.from_config(cfg).event_rates()[key] * rpm / 60.0
    band = (f > 0.6 * line) & (f < 1.4 * line)
    assert f[band][np.argmax(spec[band])] == pytest.approx(line, abs=0.5)  # 0.25 Hz bins
