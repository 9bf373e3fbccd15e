"""OBMA of a simulated LPM run-up (the study's test set, planar, three ring accelerometers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from epicycle.acquisition import write
from epicycle.apps.identify_obma import identify_obma_files, mode_type
from epicycle.config import config_from_dict
from epicycle.models import modal, simulate
from tests.models.lpm.test_calibration import _single_set_raw

pytest.importorskip("h5py")

FS = 20480.0
ORDERS = (65.0, 130.0, 195.0)  # GMF ×1…3 of the carrier (fixed 65-tooth ring)
#: Rayleigh damping through 2 % at 500 Hz and at 1000 Hz.
DAMPING = {"ratio_low": 0.02, "ratio_high": 0.02, "frequency_low_hz": 500.0,
           "frequency_high_hz": 1000.0}  # fmt: skip


def _rayleigh(f_hz: float) -> float:
    w1, w2, w = 2 * np.pi * 500.0, 2 * np.pi * 1000.0, 2 * np.pi * f_hz
    return 0.02 * (w1 * w2 / w + w) / (w1 + w2)


def test_obma_of_an_lpm_run_up_finds_the_mode_the_mesh_orders_excite(tmp_path: Path) -> None:
    raw = _single_set_raw()
    raw["sensors"] = [{"channel": f"acc{i}", "angle_deg": a} for i, a in enumerate((0, 100, 230))]
    raw["lpm"]["damping"] = DAMPING
    cfg = config_from_dict(raw)
    rec = simulate(cfg, regime="run-up", rpm_from=300, rpm_to=1500, duration_s=12.0, fs_hz=FS,
                   seed=1)  # fmt: skip
    path = tmp_path / "runup.h5"
    write(rec, path)
    res, names, orders, band, shaft, swept = identify_obma_files(
        [str(path)], cfg, None, "300:1300", 32
    )  # default orders: the GMF ×1…3 of the tacho shaft
    assert names == ["acc0", "acc1", "acc2"]
    assert orders == pytest.approx(list(ORDERS))
    assert shaft == "carrier"
    assert swept[1] == pytest.approx(1500 * 16 / 81, rel=0.01)  # the carrier's top speed
    # With equally spaced planets, GMF harmonic l excites the rotational modes when l·Z_r/N is
    # an integer and the translational ones when it is ±1 off (Parker 2000, J. Sound Vib. 236):
    # ×3 (order 195) drives R modes, ×1 and ×2 T modes. Crossed inside the swept band:
    lo, hi = swept
    expected = []
    for m in modal(cfg).modes:
        drivers = [o for o in ORDERS if (o / 65.0) % 3 == 0] if m.type == "R" else ORDERS[:2]
        if (
            m.type in ("R", "T")
            and band[0] < m.frequency_hz < band[1]
            and any(lo <= 60 * m.frequency_hz / o <= hi for o in drivers)
        ):
            expected.append(m.frequency_hz)
    assert expected == pytest.approx([522.4], abs=0.5)
    found = [m for m in res.modal.modes if abs(m.frequency_hz / expected[0] - 1) < 0.005]
    assert len(found) == 1
    assert found[0].damping_ratio == pytest.approx(_rayleigh(expected[0]), rel=0.10)
    # its drive comes from order 195 (3 × GMF), not from 130: it is typed rotational
    drive = res.order_drive[res.modal.modes.index(found[0])]
    assert max(drive, key=lambda o: drive[o]) == 195.0
    assert drive[130.0] < 0.3
    assert mode_type(cfg, shaft, drive) == "R"
    # no mode where an order stops at the top speed
    for o in ORDERS:
        end_hz = o * hi / 60.0
        assert all(abs(m.frequency_hz / end_hz - 1) > 0.01 for m in res.modal.modes)


def test_oma_of_a_stationary_lpm_record_finds_the_same_mode_and_flags_gmf_harmonics() -> None:
    """Stationary 1000 rpm of the sun with a random load torque (broadband input).

    The load drives the rotational mode through one path, seen alike at every ring sensor:
    OMA fits it with one principal reference (three channel references gave stable spurious
    poles at 703 and 938 Hz, :mod:`epicycle.pipeline.modal.references`).
    """
    from epicycle.apps.identify_cmd import MAX_LAG_S, SEGMENT_S, _lines_hz
    from epicycle.pipeline.modal import identify_oma

    raw = _single_set_raw()
    raw["sensors"] = [{"channel": f"acc{i}", "angle_deg": a} for i, a in enumerate((0, 100, 230))]
    raw["lpm"]["damping"] = DAMPING
    cfg = config_from_dict(raw)
    duration = 40.0
    rng = np.random.default_rng(2)
    t_pts = np.arange(0.0, duration, 1 / 4096.0)
    torque = 300.0 + 20.0 * rng.normal(size=t_pts.size)
    load = tuple(zip(t_pts.tolist(), torque.tolist(), strict=True))
    rec = simulate(cfg, regime="stationary", speed_rpm=1000, duration_s=duration, fs_hz=FS,
                   seed=1, load_points=load)  # fmt: skip
    x = np.vstack([rec.channels[f"acc{i}"].samples for i in range(3)])
    carrier_hz = 1000 * 16 / 81 / 60
    lines = _lines_hz(cfg, carrier_hz, list(ORDERS), 1000.0)
    gmf = 65 * carrier_hz
    # the test's short segments and the CLI's defaults (4 s Welch segments, 0.5 s lags)
    for segment_s, max_lag_s in ((1.0, 0.1), (SEGMENT_S, MAX_LAG_S)):
        res = identify_oma([x], FS, (300.0, 1000.0), lines_hz=lines, segment_s=segment_s,
                           max_lag_s=max_lag_s)  # fmt: skip
        assert res.n_references == 1
        assert [m.frequency_hz for m in res.modes] == pytest.approx([522.4], rel=0.005)
        assert res.modes[0].damping_ratio == pytest.approx(_rayleigh(522.4), rel=0.10)
        # the mesh line in band (4 × GMF = 856 Hz, with its carrier-order sideband) is a harmonic
        assert res.harmonics_hz
        for f in res.harmonics_hz:
            assert min(abs(f / (k * gmf) - 1) for k in range(1, 5)) < 0.01
