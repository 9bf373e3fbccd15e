"""Pure helpers of the viewer's images and the live view's pacing (no rerun needed)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from epicycle.apps.viewer import images as im
from epicycle.apps.viewer.updates import MapImage, Series, UpdateQueue
from epicycle.config import GearboxConfig
from epicycle.core import Recording


def test_encode_db_codes_the_fixed_range() -> None:
    amp = np.array([[1.0, 0.1, 1e-3, 1e-6, np.nan]])
    codes = im.encode_db(amp)
    meter = im.depth_meter()
    # 0, -20, -60 dB, clipped at -60, NaN → 0 ("no data")
    np.testing.assert_array_equal(codes[0, [0, 3, 4]], [65535, 1, 0])
    assert (codes[0, 0] - codes[0, 1]) / meter == pytest.approx(20.0, abs=1e-3)
    assert codes[0, 2] == 1
    # against a fixed reference: the same amplitude keeps its code as the image grows
    ref = im.encode_db(np.array([[0.5]]), ref=1.0)[0, 0]
    assert (65535 - ref) / meter == pytest.approx(20 * np.log10(2.0), abs=1e-3)


def test_rpm_bins_are_power_means_and_merge_pairwise() -> None:
    bins = im.RpmBins(10.0, 2)
    bins.add(np.array([101.0, 109.0, 125.0]), np.array([[3.0, 0.0], [4.0, 2.0], [1.0, 1.0]]))
    rpm, amp = bins.image()
    np.testing.assert_allclose(rpm, [105.0, 115.0, 125.0])
    np.testing.assert_allclose(amp[0], [np.sqrt((9 + 16) / 2), np.sqrt(2.0)])
    assert np.all(np.isnan(amp[1]))  # no frame between 110 and 120 rpm
    # a speed range beyond MAX_RPM_ROWS bins doubles the bin width, merging pairs exactly
    wide = im.RpmBins(1.0, 1)
    wide.add(np.array([0.5, 1.5, 450.5]), np.array([[1.0], [3.0], [2.0]]))
    assert wide.step_rpm == 2.0
    rpm, amp = wide.image()
    assert rpm.size <= im.MAX_RPM_ROWS
    assert amp[0, 0] == pytest.approx(np.sqrt((1 + 9) / 2))
    assert rpm[-1] == pytest.approx(451.0)


def test_minmax_keeps_every_extreme() -> None:
    x = np.array([0.0, 5.0, -1.0, 2.0, 7.0, 3.0, -4.0])
    lo, hi = im.minmax(x, 3)
    np.testing.assert_array_equal(lo, [-1.0, 2.0, -4.0])
    np.testing.assert_array_equal(hi, [5.0, 7.0, -4.0])


def test_ticks_rows_and_stretch() -> None:
    assert im.nice_step(47.0, 5) == 10.0
    assert im.nice_step(0.3, 3) == 0.1
    np.testing.assert_allclose(im.axis_ticks(123.0, 178.0, 6), [130, 140, 150, 160, 170])
    # upward image of 4 rows: value index 0 is the bottom row (pixel centre 3.5)
    np.testing.assert_allclose(
        im.row_of(np.array([1.0, 2, 3, 4]), np.array([1.0, 4.0])), [3.5, 0.5]
    )
    assert im.stretch_factor(14, 206) == 7
    assert im.stretch_factor(400, 200) == 1
    assert im.stretched(np.eye(2, dtype=np.uint16), 3).shape == (6, 2)


def _bench_blocks(duration_s: float, block: int = 4096) -> list[Recording]:
    from epicycle.pipeline.streaming import split_blocks
    from tests.apps.test_orders_cmd import _bench_recording

    return split_blocks(_bench_recording(duration_s), block)


def test_live_view_maps_at_most_once_per_period(minimal_config: GearboxConfig) -> None:
    pytest.importorskip("epicycle.pipeline.resample")
    from epicycle.apps.viewer.live import LiveView

    out = UpdateQueue(maxsize=100_000)
    view = LiveView(minimal_config, out, period_s=0.5)
    blocks = _bench_blocks(6.0)
    started = time.monotonic()
    for b in blocks:
        view.block(b)
        view.tick()
    view.finish()
    elapsed = time.monotonic() - started
    out.close()
    got = []
    while (u := out.get()) is not None:
        got.append(u)
    maps = [u for u in got if isinstance(u, MapImage) and u.path == "/orders/rpm_map"]
    # wall-clock pacing: one snapshot when due, plus the final one
    assert 1 <= view.counts.ticks <= 2 + elapsed / 0.5
    assert len(maps) == view.counts.map_updates <= view.counts.ticks
    # min/max rows: at most 100 a second of stream (fewer when merged because the blocks came
    # faster than real time), and the envelope keeps the waveform's extremes exactly
    wave = {
        k: np.concatenate([u.values for u in got if isinstance(u, Series) and u.path == p])
        for k, p in (("lo", "/waveform/acc_ring/min"), ("hi", "/waveform/acc_ring/max"))
    }
    assert wave["lo"].size == wave["hi"].size <= len(blocks) * 50
    samples = np.concatenate([b["acc_ring"].samples for b in blocks])
    assert wave["lo"].min() == samples.min()
    assert wave["hi"].max() == samples.max()


def test_live_view_without_a_vibration_channel_draws_waveforms_only(
    minimal_config: GearboxConfig,
) -> None:
    import math

    from epicycle.apps.viewer import content
    from epicycle.apps.viewer.live import WAVEFORM_ROWS_PER_TICK, LiveView

    out = UpdateQueue(maxsize=100_000)
    view = LiveView(minimal_config, out)
    blocks = [b.select(["tacho"]) for b in _bench_blocks(6.0)]
    for b in blocks:
        view.block(b)
    view.finish()
    out.close()
    got = []
    while (u := out.get()) is not None:
        got.append(u)
    # nothing to order-track: no snapshot, no image, but the tacho's min/max envelope
    assert view.counts.ticks == 0
    assert not [u for u in got if isinstance(u, MapImage)]
    samples = np.concatenate([b["tacho"].samples for b in blocks])
    lo = np.concatenate([u.values for u in got if u.path == "/waveform/tacho/min"])
    hi = np.concatenate([u.values for u in got if u.path == "/waveform/tacho/max"])
    # one contiguous run, reduced and sent at the end: ceil(N / k) rows, merged down to at
    # most WAVEFORM_ROWS_PER_TICK (k = fs / WAVEFORM_RATE_HZ samples a row)
    k = round(blocks[0]["tacho"].fs_hz / content.WAVEFORM_RATE_HZ)
    rows = math.ceil(samples.size / k)
    merged = math.ceil(rows / math.ceil(rows / WAVEFORM_ROWS_PER_TICK))
    assert lo.size == hi.size == merged
    assert lo.min() == samples.min()
    assert hi.max() == samples.max()
