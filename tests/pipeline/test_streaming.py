"""Streaming indicators: block-size invariance, equality with the batch table, state, memory."""

from __future__ import annotations

import json

import numpy as np
import pytest

from epicycle.config import GearboxConfig
from epicycle.core import Recording, concatenate
from epicycle.errors import SignalError
from epicycle.pipeline.indicator_table import indicators
from epicycle.pipeline.streaming import (
    ChannelBuffer,
    IndicatorStream,
    StreamSettings,
    StreamState,
    split_blocks,
)
from tests.pipeline.tsa import Defects, synthetic_recording

SETTINGS = StreamSettings(window_revs=8, segment_s=3.0, margin_s=0.75)


@pytest.fixture(scope="module")
def recording() -> Recording:
    return synthetic_recording(duration_s=9.0, defects=Defects(planet=3))


@pytest.fixture(scope="module")
def one_block(recording: Recording, bench_config: GearboxConfig):
    return IndicatorStream(bench_config, SETTINGS).run([recording])


def _numeric(table) -> np.ndarray:
    return table[[c for c in table.columns if c != "regime"]].to_numpy(float)


@pytest.mark.parametrize("block", [997, 4099, 32768])
def test_block_size_invariance(recording, bench_config, one_block, block: int) -> None:
    blocks = split_blocks(recording, block)
    assert concatenate(blocks)["acc_ring"].n_samples == recording["acc_ring"].n_samples
    table = IndicatorStream(bench_config, SETTINGS).run(blocks)
    assert list(table.columns) == list(one_block.columns)
    np.testing.assert_array_equal(_numeric(table), _numeric(one_block))
    assert (table["regime"] == one_block["regime"]).all()


def test_matches_batch_table(recording, bench_config, one_block) -> None:
    batch = indicators(recording, bench_config, window_revs=8)
    assert len(batch) == len(one_block) == 5
    skip = {"speed_quality"}  # the per-segment tacho quality differs from the record's
    for col in batch.columns:
        if col in skip or col == "regime":
            continue
        # the envelope comes from each segment's own FFT (same band, edges within a bin and
        # the brick-wall's tails cut at the margins): noise-level dB agree to hundredths
        atol = 0.1 if col.endswith("_band_db") else 1e-6
        np.testing.assert_allclose(one_block[col], batch[col], rtol=1e-4, atol=atol, err_msg=col)
    assert batch.filter(like="_band_db").notna().all().all()
    assert (one_block["regime"] == batch["regime"]).all()


def test_sliding_windows(recording, bench_config, one_block) -> None:
    table = IndicatorStream(
        bench_config, StreamSettings(8, hop_revs=4, segment_s=3.0, margin_s=0.75)
    ).run(split_blocks(recording, 5003))
    assert len(table) == 2 * len(one_block) - 1 or len(table) == 2 * len(one_block)
    # every second sliding window is a non-overlapping one; the indicators that carry no
    # running baseline are then identical
    for col in ["tsa_fm4", "planet3_fault_db", "raw_rms", "rpm_mean", "t_start_s"]:
        np.testing.assert_allclose(
            table[col].iloc[::2].to_numpy()[: len(one_block)], one_block[col]
        )


def test_state_round_trip_through_json(recording, bench_config, one_block) -> None:
    blocks = split_blocks(recording, 7919)
    first = IndicatorStream(bench_config, SETTINGS)
    rows = []
    for b in blocks[:9]:
        rows += first.push(b)
    saved = json.dumps(first.state.to_dict())
    resumed = IndicatorStream(
        bench_config, SETTINGS, state=StreamState.from_dict(json.loads(saved))
    )
    for b in blocks[9:]:
        rows += resumed.push(b)
    rows += resumed.flush()
    import pandas as pd

    np.testing.assert_allclose(_numeric(pd.DataFrame(rows)), _numeric(one_block), rtol=1e-12)


def test_memory_is_bounded(recording, bench_config) -> None:
    stream = IndicatorStream(bench_config, SETTINGS)
    fs = recording["acc_ring"].fs_hz
    # window (8 revs ≈ 1.6 s) + segment + 2 margins, with slack
    limit = (1.7 + SETTINGS.segment_s + 2 * SETTINGS.margin_s + 1.0) * fs
    for b in split_blocks(recording, 2048):
        stream.push(b)
        assert max(buf.samples.size for buf in stream.state.buffers.values()) < limit
        assert stream.state.angle_samples.size < 20 * 780


def test_lost_block_restarts_windows(recording, bench_config) -> None:
    blocks = split_blocks(recording, 20480)
    kept = blocks[:4] + blocks[5:]  # one second lost: declared as a gap, never joined silently
    table = IndicatorStream(bench_config, SETTINGS).run(kept)
    assert len(table) >= 2
    assert not ((table["t_start_s"] < 5.0) & (table["t_end_s"] > 4.0)).any()


def test_channel_buffer_clock() -> None:
    import epicycle.core as core

    buf = ChannelBuffer("x", 10.0, "acceleration", "m/s^2", 1.0, 0, np.zeros(0))
    buf.append(core.Channel("x", np.arange(5.0), 10.0, "acceleration", "m/s^2", t0_s=1.0))
    buf.append(core.Channel("x", np.arange(5.0, 8.0), 10.0, "acceleration", "m/s^2", t0_s=1.7))
    assert buf.samples.size == 10
    assert np.isnan(buf.samples[5:7]).all()
    ch = buf.channel(1.2, 2.0)
    assert ch.t0_s == pytest.approx(1.2)
    assert ch.gaps == ((3, 5),)
    buf.trim_before(1.45)
    assert buf.start_index == 5
    with pytest.raises(SignalError):
        buf.append(core.Channel("x", np.arange(2.0), 10.0, "acceleration", "m/s^2", t0_s=1.5))
    assert ChannelBuffer.from_dict(json.loads(json.dumps(buf.to_dict()))).to_dict() == buf.to_dict()


def test_settings_are_checked(bench_config) -> None:
    with pytest.raises(SignalError):
        StreamSettings(0)
    with pytest.raises(SignalError):
        StreamSettings(4, hop_revs=0)
