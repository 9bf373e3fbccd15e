"""``epicycle orders``: the Orders JSON from an in-memory recording, and end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from epicycle.apps.orders import analyse_orders
from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording
from tests.pipeline.speed import analog_tacho, run_up

FS = 8192.0


def _bench_recording(duration_s: float = 6.0) -> Recording:
    angle = run_up(2.0, 3.0, duration_s)  # carrier rev/s
    t = np.arange(int(duration_s * FS)) / FS
    theta = angle(t)
    theta0 = np.ceil(theta[0] * 130 + 1e-9) / 130
    th = theta - theta0
    acc = 2.0 * np.cos(2 * np.pi * 66 * th) + 0.8 * np.cos(2 * np.pi * 63 * th)
    acc += 0.3 * np.cos(2 * np.pi * 3 * th) + 0.1 * np.cos(2 * np.pi * 132 * th)
    return Recording(
        [
            Channel("tacho", analog_tacho(theta, 130), FS, quantity="tacho", unit="V"),
            Channel("acc_ring", acc, FS, quantity="acceleration", unit="m/s^2"),
        ],
        source="memory",
    )


def test_orders_json_contract(minimal_config: GearboxConfig) -> None:
    result = analyse_orders(_bench_recording(), minimal_config)
    report = result.to_json_dict("run.csv")
    assert set(report) == {
        "recording",
        "shaft",
        "speed_source",
        "rpm",
        "speed_quality",
        "order_spectrum",
        "peaks",
    }
    assert report["shaft"] == "carrier"
    assert report["speed_source"] == "tacho"
    # one-revolution means: the first/last revolution (0.5 s, 0.33 s) centred in from the ends
    assert report["rpm"]["min"] == pytest.approx(60 * (2.0 + 0.25 / 6), rel=0.005)
    assert report["rpm"]["max"] == pytest.approx(60 * (3.0 - 0.167 / 6), rel=0.005)
    assert report["rpm"]["mean"] == pytest.approx(150.0, rel=0.01)
    assert report["speed_quality"] > 0.95
    spec = report["order_spectrum"]
    assert len(spec["orders"]) == len(spec["amplitude"])
    assert max(spec["orders"]) <= 3 * 65 + 10
    peaks = report["peaks"]
    assert len(peaks) >= 20
    assert [round(p["order"], 3) for p in peaks[:4]] == [66.0, 63.0, 3.0, 132.0]
    np.testing.assert_allclose(
        [p["amplitude"] for p in peaks[:4]], [2.0, 0.8, 0.3, 0.1], rtol=0.005
    )
    amps = [p["amplitude"] for p in peaks]
    assert amps == sorted(amps, reverse=True)
    json.dumps(report)  # serialisable as is


def test_orders_on_sun_shaft(minimal_config: GearboxConfig) -> None:
    report = analyse_orders(_bench_recording(), minimal_config, shaft="sun").to_json_dict("x")
    assert report["shaft"] == "sun"
    assert report["peaks"][0]["order"] == pytest.approx(66 * 16 / 81, abs=0.02)
    assert report["rpm"]["mean"] == pytest.approx(150.0 * 81 / 16, rel=0.01)


def test_orders_cli_end_to_end(tmp_path: Path, minimal_config: GearboxConfig) -> None:
    from epicycle import acquisition
    from epicycle.apps import cli

    path = tmp_path / "run.csv"
    acquisition.write(_bench_recording(3.0), path)
    acquisition.read(path, config=minimal_config)
    config = Path(__file__).resolve().parents[2] / "configs" / "minimal.toml"
    png = tmp_path / "orders.png"
    parser = cli.build_parser()
    if "orders" not in parser._subparsers._group_actions[0].choices:  # type: ignore[union-attr]
        from epicycle.apps import orders_cmd

        sub = parser._subparsers._group_actions[0]  # type: ignore[union-attr]
        orders_cmd.register(sub)
    args = parser.parse_args(
        ["orders", str(path), "--config", str(config), "--json", "--png", str(png)]
    )
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert args.func(args) == 0
    report = json.loads(out.getvalue())
    assert report["recording"] == str(path)
    assert report["peaks"][0]["order"] == pytest.approx(66.0, abs=0.01)
    assert png.stat().st_size > 10_000
