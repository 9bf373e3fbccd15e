"""The planetary indicator chain never folds content above its kept orders (issue #17 item 4).

A ring signal of planet-pass-windowed mesh vibration plus a strong tone locked to a carrier
order that an unfiltered M·Q-per-revolution angle grid would fold onto a ring fault order
(a multiple of N far from every mesh harmonic): for every tacho type (130-band carrier tape,
1/rev carrier keyphasor, 1/rev keyphasor on the sun, a 60-tooth sun wheel with two missing
teeth), stationary and in a run-up, the carrier TSA holds nothing at the folded order and the
angle-domain indicators equal those of the signal without the tone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.config import GearboxConfig, config_from_dict, load_config
from epicycle.core import AngleSignal, Channel, Recording
from epicycle.kinematics import GearTrain
from epicycle.pipeline import indicator_table as it
from epicycle.pipeline.tsa import averages as tsa
from tests.conftest import CONFIGS
from tests.pipeline.speed import analog_tacho, run_up

FS_HZ = 20480.0
DURATION_S = 6.0
#: name: (config, [tacho] keys, carrier speed at start and end, rev/s)
CASES = {
    "carrier-130": ("cantabria_b2b.toml", {}, (4.9, 4.9)),
    "carrier-130-runup": ("cantabria_b2b.toml", {}, (2.5, 4.9)),
    "carrier-1": ("cantabria_b2b.toml", {"pulses_per_rev": 1}, (4.9, 4.9)),
    "sun-1": ("four_planet_sun_keyphasor.toml", {}, (3.8, 3.8)),
    "sun-1-runup": ("four_planet_sun_keyphasor.toml", {}, (1.9, 3.8)),
    "sun-60-missing-2": (
        "four_planet_sun_keyphasor.toml",
        {"pulses_per_rev": 60, "missing_pulses": 2},
        (3.8, 3.8),
    ),
}
#: Columns that must not see the tone (the envelope columns read the band above the kept
#: orders on purpose, where the tone lives).
COLUMNS = ("tsa_rms", "tsa_kurtosis", "ring_fault_db", "sun_fault_db", "sun_rms")


def _config(name: str, tacho: dict[str, object]) -> GearboxConfig:
    data = load_config(CONFIGS / name).model_dump()
    data["tacho"].update(tacho)
    return config_from_dict(data)


def _missing_tooth_tacho(theta: np.ndarray, ppr: int, missing: int) -> np.ndarray:
    """Analog wheel signal with ``missing`` consecutive teeth removed once per revolution."""
    x = analog_tacho(theta, ppr)
    tooth = np.floor(np.mod(theta, 1.0) * ppr).astype(int)
    return np.where(tooth >= ppr - missing, x.min(), x)


def _record(cfg: GearboxConfig, carrier_hz: tuple[float, float], strong_order: float) -> Recording:
    """Windowed mesh of every planet (+ a tone at carrier order ``strong_order``) and the tacho."""
    assert cfg.tacho is not None
    train = GearTrain.from_config(cfg)
    stage = train.stage
    ratio = abs(train.ratio(cfg.tacho.shaft) / train.ratio("carrier"))  # tacho revs per carrier
    t = np.arange(int(DURATION_S * FS_HZ)) / FS_HZ
    carrier = run_up(carrier_hz[0], carrier_hz[1], DURATION_S)(t)
    shaft = carrier * ratio
    ppr = cfg.tacho.pulses_per_rev
    missing = cfg.tacho.missing_pulses
    # the speed profile's angle 0 is the first tacho edge (the first after the gap of a wheel)
    first = np.ceil(shaft[0] * ppr + 1e-9) / ppr
    if missing:
        first = math.ceil(shaft[0] + 1e-9)
    th = carrier - first / ratio
    beta = cfg.sensors[0].angle_deg or 0.0
    m, n = tsa.mesh_per_carrier_rev(stage), stage.n_planets
    rng = np.random.default_rng(3)
    x = 0.1 * rng.standard_normal(t.size)
    for a in stage.planet_angles_rad:
        d = np.mod(th - (beta / 360 - a / (2 * math.pi)) + 0.5, 1.0) - 0.5
        lobe = np.where(np.abs(d) < 0.5 / n, np.cos(n * np.pi * d) ** 2, 0.0)
        p = m * th + m * a / (2 * math.pi)
        x = x + lobe * (np.cos(2 * np.pi * p) + 0.3 * np.cos(4 * np.pi * p + 0.4))
    if strong_order:
        x = x + 2.0 * np.cos(2 * np.pi * strong_order * th)
    tacho = _missing_tooth_tacho(shaft, ppr, missing) if missing else analog_tacho(shaft, ppr)
    return Recording(
        [
            Channel(cfg.tacho.channel, tacho, FS_HZ, quantity="tacho", unit="V"),
            Channel(cfg.sensors[0].channel, x, FS_HZ, quantity="acceleration", unit="m/s^2"),
        ],
        source="memory",
    )


def _folded_order(ctx: it.PlanetaryContext) -> int:
    """A ring fault order (multiple of N, > 3N from every mesh harmonic) inside the kept band."""
    m, n = ctx.mesh, ctx.stage.n_planets
    k = n * round(1.5 * m / n)
    assert min(abs(k - m), abs(k - 2 * m)) > 3 * n
    assert k < ctx.max_order
    return k


def _carrier_tsa(rec: Recording, cfg: GearboxConfig) -> tuple[AngleSignal, it.PlanetaryContext]:
    ang, _, ctx = it.track_carrier(rec, cfg, None, cfg.sensors[0].channel)
    return ang, ctx


@pytest.mark.parametrize("case", sorted(CASES))
def test_tone_above_the_kept_orders_leaves_the_planetary_chain_alone(case: str) -> None:
    name, tacho, speeds = CASES[case]
    cfg = _config(name, tacho)
    ang0, ctx = _carrier_tsa(_record(cfg, speeds, 0.0), cfg)
    folded = _folded_order(ctx)
    strong = ctx.samples_per_rev - folded  # folds onto `folded` on an unfiltered grid
    assert strong > 1.2 * ctx.max_order
    assert strong * speeds[1] < 0.45 * FS_HZ
    rec = _record(cfg, speeds, float(strong))
    ang, _ = _carrier_tsa(rec, cfg)
    spec = np.abs(np.fft.rfft(tsa.carrier_tsa(ang, ctx.stage).samples)) / ctx.samples_per_rev
    spec0 = np.abs(np.fft.rfft(tsa.carrier_tsa(ang0, ctx.stage).samples)) / ctx.samples_per_rev
    # the tone's amplitude is 2: folded, it would read about 2 at `folded` (see below);
    # what is left is the noise's, within the FIR's -100 dB stop band of the tone
    assert 2 * spec[folded] < 1e-3, spec[folded]
    kept = int(ctx.max_order)
    leak = 2 * np.abs(spec[: kept + 1] - spec0[: kept + 1]).max()
    # < -66 dB re the tone at every kept order: what is left is the FIR's end transient of
    # the tone (odd-reflected ends, first and last ~15 ms), spread at the noise's level
    assert leak < 1e-3, leak
    window = min(ang.n_revs, 24)
    with_tone = it.indicators(rec, cfg, window_revs=window)
    without = it.indicators(_record(cfg, speeds, 0.0), cfg, window_revs=window)
    for col in COLUMNS:
        a, b = float(with_tone[col].iloc[0]), float(without[col].iloc[0])
        # dB columns near 0 dB (noise over noise) move by tenths with the filter's -100 dB
        # leak of the tone; folded, the tone would put a line 60 dB above the TSA's noise on a
        # ring order
        tol = 1.0 if col.endswith("_db") else 0.0
        assert a == pytest.approx(b, rel=2e-3, abs=tol), (col, a, b)


def test_without_the_low_pass_the_tone_folds(monkeypatch: pytest.MonkeyPatch) -> None:
    """The check above can fail: with the filter off the tone lands on the ring fault order."""
    monkeypatch.setattr(it, "PLANETARY_ANTI_ALIAS", False)
    cfg = _config("cantabria_b2b.toml", {})
    _, ctx = _carrier_tsa(_record(cfg, (4.9, 4.9), 0.0), cfg)
    folded = _folded_order(ctx)
    ang, _ = _carrier_tsa(_record(cfg, (4.9, 4.9), float(ctx.samples_per_rev - folded)), cfg)
    spec = np.abs(np.fft.rfft(tsa.carrier_tsa(ang, ctx.stage).samples)) / ctx.samples_per_rev
    assert 2 * spec[folded] > 1.0
