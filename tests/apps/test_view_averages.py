"""The live view draws the daemon's own window averages (issue #16): computed once, passed on.

The daemon's processing hands each window's carrier, planet and sun averages to its consumers
with the window's row; the live view draws the latest of them at its next map update and
computes no averages of its own.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from epicycle.apps.monitor.daemon import consumer_items
from epicycle.apps.monitor.hooks import DropQueue
from epicycle.apps.monitor.processing import Processor, ProcessorSettings
from epicycle.apps.viewer.live import LiveConsumer, LiveView
from epicycle.apps.viewer.stream import _judge
from epicycle.apps.viewer.updates import Bars, UpdateQueue
from epicycle.config import GearboxConfig, load_config
from epicycle.pipeline.streaming import StreamSettings
from epicycle.pipeline.trace import JudgedAverages
from epicycle.rules import load_rules

MINIMAL = Path(__file__).resolve().parents[2] / "configs" / "minimal.toml"


@pytest.fixture(scope="module")
def daemon_items(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Any, ...]]:
    """What the daemon hands its consumers for a 6 s bench run-up in 2-revolution windows."""
    from epicycle.acquisition import open_stream, write
    from tests.apps.test_orders_cmd import _bench_recording

    path = tmp_path_factory.mktemp("averages") / "runup.csv"
    write(_bench_recording(6.0), path)
    cfg = load_config(MINIMAL)
    settings = ProcessorSettings(StreamSettings(2))
    proc = Processor(cfg, _judge(load_rules(), None), settings, "view", "test")
    items: list[tuple[Any, ...]] = []
    with open_stream(f"replay://{path}?rate=0", config=cfg) as source:
        for position, block in enumerate(source):
            items += consumer_items(proc.push(block, position), block)
    items += consumer_items(proc.finish(), None)
    return items


def _view(cfg: GearboxConfig, items: list[tuple[Any, ...]]) -> tuple[LiveView, list[Any]]:
    """The live view (on the stream's clock, as ``--save``) fed ``items``; its updates."""
    out = UpdateQueue(maxsize=1_000_000, lossless=True)
    view = LiveView(cfg, out, stream_clock=True)
    queue = DropQueue("viewer", len(items) + 1)
    for item in items:
        queue.offer(item)
    queue.close()
    consumer = LiveConsumer(queue, view)
    consumer.run()  # in this thread: the test reads what it sent
    assert consumer.error is None
    out.close()
    updates = []
    while (u := out.get()) is not None:
        updates.append(u)
    return view, updates


def test_the_view_draws_the_daemons_window_averages_unchanged(
    daemon_items: list[tuple[Any, ...]], monkeypatch: pytest.MonkeyPatch
) -> None:
    from epicycle.pipeline.tsa import averages as tsa

    windows = [item for item in daemon_items if item[0] == "window"]
    # 15 carrier revolutions in 2-revolution windows; each brings the averages of its row
    assert len(windows) == 7
    for _, row, _, avg in windows:
        assert isinstance(avg, JudgedAverages)
        assert (avg.t_start_s, avg.t_end_s) == (row["t_start_s"], row["t_end_s"])
        assert avg.n_revs == row["n_carrier_revs"] == 2
        assert avg.sensor_angle_deg == row["sensor_angle_deg"]
    # the view computes no synchronous average of its own (counted where every one is formed)
    calls = {"carrier_tsa": 0, "separate": 0}
    for name in calls:
        real = getattr(tsa, name)

        def counted(*args: Any, _real: Any = real, _name: str = name, **kw: Any) -> Any:
            calls[_name] += 1
            return _real(*args, **kw)

        monkeypatch.setattr(tsa, name, counted)
    cfg = load_config(MINIMAL)
    view, updates = _view(cfg, daemon_items)
    assert calls == {"carrier_tsa": 0, "separate": 0}
    assert view.counts.windows == 7
    assert view.counts.map_updates >= 3
    by_window = {row["window"]: avg for _, row, _, avg in windows}
    bars = [u for u in updates if isinstance(u, Bars)]
    paths = ("carrier", "planet1", "planet2", "planet3", "sun")
    drawn: dict[str, list[Bars]] = {p: [b for b in bars if b.path == f"/tsa/{p}"] for p in paths}
    # one set of averages per map update that followed new windows: the latest window's
    n = view.counts.averages
    assert 1 <= n <= min(view.counts.windows, view.counts.ticks)
    assert {len(v) for v in drawn.values()} == {n}
    assert len([b for b in bars if b.path == "/tsa/carrier/passes"]) == n
    shown = [b.stamp.window for b in drawn["carrier"]]
    assert shown == sorted(set(shown))
    assert shown[-1] == 6  # the last window's, drawn at the end
    for i, window in enumerate(shown):
        assert window is not None
        avg = by_window[window]
        # exactly the arrays the daemon judged, at the window's own stamp
        np.testing.assert_array_equal(drawn["carrier"][i].values, avg.carrier.samples)
        for k in range(3):
            np.testing.assert_array_equal(drawn[f"planet{k + 1}"][i].values, avg.planets[k].samples)
        np.testing.assert_array_equal(drawn["sun"][i].values, avg.sun.samples)
        row = next(r for _, r, _, _ in windows if r["window"] == window)
        assert drawn["sun"][i].stamp.time_s == row["t_end_s"]
        # the abscissa in teeth: sun teeth over the sun average's length
        teeth = drawn["sun"][i].abscissa
        assert teeth[-1] == pytest.approx(avg.sun.teeth * (1 - 1 / avg.sun.samples.size))


def test_windows_without_averages_draw_none(daemon_items: list[tuple[Any, ...]]) -> None:
    """A producer that hands no averages: the snapshots are still analysed (maps), but no
    average is drawn — the view does not fall back to computing its own.
    """
    stripped = [item[:3] if item[0] == "window" else item for item in daemon_items]
    view, updates = _view(load_config(MINIMAL), stripped)
    assert view.counts.windows == 7
    assert view.counts.map_updates >= 3
    assert view.counts.averages == 0
    assert not [u for u in updates if u.path.startswith("/tsa/")]


def test_waveform_runs_split_where_blocks_do_not_follow() -> None:
    """The min/max rows are reduced per run of blocks without holes: a hole or another rate
    starts a new run, exactly where :func:`_follows` says a block does not continue the last.
    """
    from epicycle.apps.viewer.live import _follows, _runs
    from epicycle.core import Channel

    def ch(t0_s: float, n: int, fs_hz: float = 100.0) -> Channel:
        return Channel("a", np.zeros(n), fs_hz, "acceleration", "m/s^2", t0_s)

    # 0–1 s, 1–1.5 s (follows), hole, 2–3 s, 3–3.5 s at 200 Hz (another rate), 3.5–4 s
    parts = [ch(0.0, 100), ch(1.0, 50), ch(2.0, 100), ch(3.0, 100, 200.0), ch(3.5, 100, 200.0)]
    runs = _runs(parts)
    assert [len(r) for r in runs] == [2, 1, 2]
    assert [r[0] for r in runs] == [parts[0], parts[2], parts[3]]
    for run in runs:
        assert all(_follows(a, b) for a, b in itertools.pairwise(run))
    assert _runs(parts[:1]) == [parts[:1]]
    assert _runs([]) == []
