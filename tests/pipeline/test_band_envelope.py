"""Resonance-band envelope evidence (issue #17): analytic envelopes and a planet's impacts.

* The squared envelope of an amplitude-modulated carrier in the band is the squared
  modulation, on the decimated grid, exactly (away from the tapered ends).
* The band of largest spectral kurtosis is the one where impacts ring, not a stronger
  stationary tone.
* Impacts of one planet's tooth, ringing a 4 kHz resonance and heard through that planet's
  pass window, raise that planet's ``planet<k>_band_db`` only; a healthy record reads about
  0 dB; the kept-band chain does not see the resonance at all.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epicycle.config import load_config
from epicycle.core import Channel, Recording
from epicycle.kinematics import GearTrain
from epicycle.pipeline import band_envelope as be
from epicycle.pipeline.indicator_table import indicators
from tests.conftest import CONFIGS
from tests.pipeline.speed import analog_tacho

FS_HZ = 20480.0


def test_squared_envelope_of_an_am_tone_is_the_squared_modulation() -> None:
    t = np.arange(int(4 * FS_HZ)) / FS_HZ
    mod = 1.0 + 0.5 * np.cos(2 * np.pi * 7.0 * t)
    x = mod * np.cos(2 * np.pi * 4000.0 * t) + 0.3 * np.cos(2 * np.pi * 300.0 * t)
    env, rate = be.squared_envelope(x, FS_HZ, (3000.0, 5560.0))
    assert rate == FS_HZ / 4
    k = np.arange(env.size)
    inside = (k > 0.05 * rate) & (k < env.size - 1 - 0.05 * rate)
    expected = (1.0 + 0.5 * np.cos(2 * np.pi * 7.0 * k / rate)) ** 2
    np.testing.assert_allclose(env[inside], expected[inside], atol=2e-3)


def test_select_band_finds_the_ringing_not_the_tone() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(int(3 * FS_HZ)) / FS_HZ
    x = 0.2 * rng.standard_normal(t.size) + 2.0 * np.cos(2 * np.pi * 7000.0 * t)
    for t0 in np.arange(0.01, 3.0, 0.05):  # impacts ringing 4.5 kHz, 2 % damping
        dt = t - t0
        decay = np.exp(-0.02 * 2 * np.pi * 4500.0 * np.maximum(dt, 0.0))
        x += np.where(dt >= 0, decay, 0.0) * np.sin(2 * np.pi * 4500.0 * dt)
    lo, hi = be.select_band(x, FS_HZ, 1500.0)
    assert lo < 4500.0 < hi
    assert not lo < 7000.0 < hi
    assert hi - lo == pytest.approx(FS_HZ / 8, rel=1e-3)


def _planet_impacts(spalled: int | None) -> tuple[Recording, object]:
    """Bench ring signal: windowed mesh of 3 planets, impacts of ``spalled``'s tooth 5."""
    cfg = load_config(CONFIGS / "cantabria_b2b.toml")
    stage = GearTrain.from_config(cfg).stage
    f_c = 4.9  # carrier rev/s (sun 1500 rpm)
    t = np.arange(int(10.0 * FS_HZ)) / FS_HZ
    theta = f_c * t
    th = theta - np.ceil(theta[0] * 130 + 1e-9) / 130
    beta = 90.0
    m, n, zp = stage.ring_teeth, stage.n_planets, stage.planet_teeth
    rng = np.random.default_rng(4)
    x = 0.3 * rng.standard_normal(t.size)
    for k, a in enumerate(stage.planet_angles_rad):
        d = np.mod(th - (beta / 360 - a / (2 * math.pi)) + 0.5, 1.0) - 0.5
        lobe = np.where(np.abs(d) < 0.5 / n, np.cos(n * np.pi * d) ** 2, 0.0)
        p = m * th + m * a / (2 * math.pi)  # mesh cycles of planet k (its tooth count)
        x += lobe * np.cos(2 * np.pi * p)
        if spalled == k + 1:
            # the planet's tooth 5 meets the ring once per planet revolution (Z_p mesh cycles)
            hits = np.flatnonzero(np.diff(np.floor((p - 5.0) / zp)) > 0)
            ring = np.zeros(t.size)
            tail = np.arange(int(0.01 * FS_HZ)) / FS_HZ
            pulse = np.exp(-0.02 * 2 * np.pi * 4000.0 * tail) * np.sin(2 * np.pi * 4000.0 * tail)
            for i in hits[hits + pulse.size < t.size]:
                ring[i : i + pulse.size] += 2.0 * pulse
            x += lobe * ring
    tacho = analog_tacho(theta, 130)
    rec = Recording(
        [
            Channel("tacho", tacho, FS_HZ, quantity="tacho", unit="V"),
            Channel("acc_ring", x, FS_HZ, quantity="acceleration", unit="m/s^2"),
        ],
        source="memory",
    )
    return rec, cfg


@pytest.mark.parametrize("spalled", [1, 3])
def test_planet_impacts_raise_that_planets_band_evidence(spalled: int) -> None:
    rec, cfg = _planet_impacts(spalled)
    row = indicators(rec, cfg, window_revs=24).iloc[0]  # type: ignore[arg-type]
    band = np.array([row[f"planet{k}_band_db"] for k in (1, 2, 3)])
    others = np.delete(band, spalled - 1)
    assert band[spalled - 1] > 10.0, band
    assert band[spalled - 1] > others.max() + 6.0, band
    # the kept orders never see the 4 kHz ringing: the vibration's averages stay healthy
    healthy = indicators(_planet_impacts(None)[0], cfg, window_revs=24).iloc[0]  # type: ignore[arg-type]
    kept = [f"planet{k}_fault_db" for k in (1, 2, 3)]
    np.testing.assert_allclose(row[kept].to_numpy(float), healthy[kept].to_numpy(float), atol=1.5)
    assert np.all(np.abs([healthy[f"planet{k}_band_db"] for k in (1, 2, 3)]) < 3.0)


def test_envelope_grid_keeps_whole_bin_offsets() -> None:
    for mesh, n in ((65, 3), (81, 4), (70, 5)):
        q, top = be.envelope_grid(mesh, n)
        assert q % n == 0
        assert top <= 0.45 * mesh * q
        assert top >= 2.0 * mesh  # mesh harmonics 1-2 of the envelope are kept
