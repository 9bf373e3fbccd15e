"""Order tracking never folds content above the kept orders back into them (issue #17).

Every tacho type the configs carry (130-band carrier tape, 1/rev keyphasor on the sun), every
shaft the spectrum can refer to, stationary and run-up: a strong tone placed where an
unfiltered angle grid would fold it onto order ``top/2`` must leave nothing there, while a
weaker in-band line at a non-integer order keeps its amplitude within 1 %.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from epicycle.apps.orders import analyse_orders, samples_per_rev_for
from epicycle.config import GearboxConfig, load_config
from epicycle.core import Channel, Recording
from epicycle.kinematics import GearTrain
from epicycle.pipeline.speed import shaft_profile, speed_profile
from tests.conftest import CONFIGS
from tests.pipeline.speed import analog_tacho, run_up

FS_HZ = 20480.0
#: (config, tacho shaft speed at start and end, rev/s)
CASES = {
    "carrier-130ppr": ("cantabria_b2b.toml", (4.9, 4.9)),
    "carrier-130ppr-runup": ("cantabria_b2b.toml", (2.0, 4.9)),
    "sun-1ppr": ("four_planet_sun_keyphasor.toml", (20.0, 20.0)),
    "sun-1ppr-runup": ("four_planet_sun_keyphasor.toml", (10.0, 20.0)),
}


def _record(cfg: GearboxConfig, f0: float, f1: float, duration_s: float, tone) -> Recording:  # type: ignore[no-untyped-def]
    """Tacho on the configured shaft and ``tone(θ_tacho_shaft, t)`` on the ring sensor."""
    assert cfg.tacho is not None
    t = np.arange(int(duration_s * FS_HZ)) / FS_HZ
    theta = run_up(f0, f1, duration_s)(t)
    ppr = cfg.tacho.pulses_per_rev
    theta0 = np.ceil(theta[0] * ppr + 1e-9) / ppr  # the profile's angle 0: the first edge
    return Recording(
        [
            Channel("tacho", analog_tacho(theta, ppr), FS_HZ, quantity="tacho", unit="V"),
            Channel("acc_ring", tone(theta - theta0, t), FS_HZ, quantity="acceleration"),
        ],
        source="memory",
    )


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("shaft", ["sun", "carrier"])
def test_tone_above_the_kept_orders_does_not_fold(case: str, shaft: str) -> None:
    name, (f0, f1) = CASES[case]
    cfg = load_config(CONFIGS / name)
    train = GearTrain.from_config(cfg)
    assert cfg.tacho is not None
    ratio = abs(train.ratio(shaft) / train.ratio(cfg.tacho.shaft))  # shaft rev per tacho rev
    duration = 4.0
    # the analysed shaft's kept band and angle sampling, as analyse_orders chooses them
    probe = _record(cfg, f0, f1, duration, lambda th, t: np.zeros_like(t))
    prof = shaft_profile(speed_profile(probe, cfg), train, shaft)
    top = 3.0 * float(train.orders(shaft)["gmf"]) + 10.0
    spr = samples_per_rev_for(prof, top)
    folded_to = 0.37 * top  # where an unfiltered angle grid would fold the strong tone
    strong = spr - folded_to  # shaft orders, beyond the low-pass transition
    assert strong > 1.2 * top
    weak = 0.5 * round(0.61 * top) + 0.25  # a quarter order inside the band

    def tone(th: np.ndarray, t: np.ndarray) -> np.ndarray:
        th_shaft = th * ratio
        return np.cos(2 * np.pi * strong * th_shaft) + 0.05 * np.cos(2 * np.pi * weak * th_shaft)

    result = analyse_orders(_record(cfg, f0, f1, duration, tone), cfg, shaft=shaft)
    spec = result.spectrum
    assert spec.orders.max() <= top
    near = np.abs(spec.orders - folded_to) < 1.0
    assert 20 * np.log10(spec.amplitude[near].max()) < -80.0  # re the strong tone's 1.0
    order, amp = result.to_json_dict("x")["peaks"][0].values()
    assert order == pytest.approx(weak, abs=0.01)
    assert amp == pytest.approx(0.05, rel=0.01)


def test_issue_case_orders_json(tmp_path: Path) -> None:
    """Sun at 1200 rpm, 1/rev on the sun, 20480 Hz: a 1718.9 Hz line and order 28.8.

    Before the fix ``epicycle orders --json`` listed its strongest peak at order 42.056 (the
    1718.9 Hz line, order 85.944 of the sun, folded about the angle grid's Nyquist order 64).
    """
    from epicycle import acquisition
    from epicycle.apps import cli

    cfg_path = CONFIGS / "four_planet_sun_keyphasor.toml"
    cfg = load_config(cfg_path)
    rec = _record(
        cfg,
        20.0,
        20.0,
        6.0,
        lambda th, t: np.cos(2 * np.pi * 1718.9 * t) + 0.3 * np.cos(2 * np.pi * 28.8 * th),
    )
    path = tmp_path / "issue17.csv"
    acquisition.write(rec, path)
    args = cli.build_parser().parse_args(["orders", str(path), "--config", str(cfg_path), "--json"])
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert args.func(args) == 0
    report = json.loads(out.getvalue())
    peaks = report["peaks"]
    assert peaks[0]["order"] == pytest.approx(28.8, abs=0.005)
    assert peaks[0]["amplitude"] == pytest.approx(0.3, rel=0.01)
    assert all(p["amplitude"] < 1e-4 for p in peaks[1:])  # no folded 42.056, nothing else
    orders = np.asarray(report["order_spectrum"]["orders"])
    amps = np.asarray(report["order_spectrum"]["amplitude"])
    assert amps[np.abs(orders - 42.056) < 0.5].max() < 1e-4
