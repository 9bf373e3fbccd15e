"""The DAQ layout: the DBC, the numpy kernel against cantools, encode/decode round trips."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from epicycle.acquisition import dbc
from epicycle.errors import AcquisitionError


@pytest.fixture(scope="module")
def layout() -> dbc.DaqLayout:
    return dbc.load_layout()


def test_shipped_dbc_layout(layout: dbc.DaqLayout) -> None:
    assert len(layout.accel) == 8
    assert sorted(layout.accel) == list(range(0x200, 0x208))
    assert layout.tacho_id == 0x180
    assert layout.config_id == 0x100
    assert all(spec.fast for spec in layout.accel.values())
    spec = layout.accel_by_index(3)
    assert spec.channel == "acc3"
    assert spec.si_per_count == 2.0**-17 * 9.80665
    assert layout.database.get_message_by_frame_id(0x200).is_fd


def test_numpy_kernel_matches_cantools(layout: dbc.DaqLayout) -> None:
    rng = np.random.default_rng(7)
    payloads = rng.integers(0, 256, size=(40, 64), dtype=np.uint8)
    payloads[:3, 4:] = 0xFF  # all -1 counts
    payloads[3, 4:] = 0x00
    seq, index, counts = dbc.decode_accel_payloads(payloads)
    spec = layout.accel[0x201]
    for row in range(payloads.shape[0]):  # slow, obviously correct reference: cantools
        s, i, values = dbc.decode_accel_cantools(layout, 0x201, payloads[row].tobytes())
        assert (s, i) == (seq[row], index[row])
        np.testing.assert_array_equal(counts[row] * spec.si_per_count + spec.si_offset, values)
    assert np.all(counts[:3] == -1)
    assert np.all(counts[3] == 0)


def test_encode_accel_round_trip(layout: dbc.DaqLayout) -> None:
    rng = np.random.default_rng(3)
    counts = rng.integers(-(1 << 23), 1 << 23, size=(30, 20))
    counts[0, :2] = [-(1 << 23), (1 << 23) - 1]
    payloads = dbc.encode_accel_payloads(counts, first_index=(1 << 24) - 40, first_seq=250)
    seq, index, out = dbc.decode_accel_payloads(payloads)
    np.testing.assert_array_equal(out, counts)
    np.testing.assert_array_equal(seq, (250 + np.arange(30)) % 256)
    np.testing.assert_array_equal(index, ((1 << 24) - 40 + 20 * np.arange(30)) % (1 << 24))
    message = layout.database.get_message_by_frame_id(0x200)
    decoded = message.decode(payloads[5].tobytes(), scaling=False)
    assert [decoded[f"S{k:02d}"] for k in range(20)] == counts[5].tolist()


def test_encode_accel_rejects_out_of_range() -> None:
    with pytest.raises(AcquisitionError, match="24-bit"):
        dbc.encode_accel_payloads(np.full((1, 20), 1 << 23), 0)


def test_tacho_frame_round_trip(layout: dbc.DaqLayout) -> None:
    frame = dbc.TachoFrame(
        17, (1 << 24) - 5, 1000, (0, 255, 256, 12345, 255999), (True, False, True, False, True)
    )
    assert dbc.decode_tacho(layout, dbc.encode_tacho(layout, frame)) == frame


def test_tacho_frame_rejects_bad_edges(layout: dbc.DaqLayout) -> None:
    outside = dbc.TachoFrame(0, 0, 10, (10 * 256,), (True,))
    with pytest.raises(ValueError, match="outside"):
        dbc.decode_tacho(layout, dbc.encode_tacho(layout, outside))
    unordered = dbc.TachoFrame(0, 0, 10, (500, 100), (True, False))
    with pytest.raises(ValueError, match="order"):
        dbc.decode_tacho(layout, dbc.encode_tacho(layout, unordered))


def test_split_tacho_edges_covers_everything() -> None:
    rng = np.random.default_rng(5)
    edges = np.sort(rng.choice(256 * 5000, size=400, replace=False))
    rising = (np.arange(400) % 2 == 0).tolist()
    frames = dbc.split_tacho_edges(edges.tolist(), rising, 5000, 1280)
    assert frames[0].base_index == 0
    for a, b in itertools.pairwise(frames):
        assert b.base_index == a.base_index + a.window  # contiguous windows
    assert frames[-1].base_index + frames[-1].window == 5000
    assert all(len(f.edges_fixed) <= 12 for f in frames)
    rebuilt = [f.base_index * 256 + e for f in frames for e in f.edges_fixed]
    assert rebuilt == edges.tolist()
    assert [r for f in frames for r in f.rising] == rising
    assert [f.seq for f in frames] == list(range(len(frames)))


def test_config_frame_round_trip(layout: dbc.DaqLayout) -> None:
    cfg = dbc.DaqConfig(fs_hz=51200.0, n_channels=4, tacho=True, flags=0x05)
    assert dbc.decode_config(layout, dbc.encode_config(layout, cfg)) == cfg
    cfg = dbc.DaqConfig(fs_hz=20480.125, n_channels=1, tacho=False, flags=0)
    assert dbc.decode_config(layout, dbc.encode_config(layout, cfg)).fs_hz == 20480.125


def test_pulse_edges_interpolates_crossings() -> None:
    x = np.array([0.0, 0.0, 2.0, 5.0, 5.0, 1.0, 0.0])
    positions, rising = dbc.pulse_edges(x)
    np.testing.assert_allclose(positions, [2 + 0.5 / 3, 4 + 2.5 / 4])
    assert rising.tolist() == [True, False]


def test_bad_dbc_raises(tmp_path) -> None:
    path = tmp_path / "x.dbc"
    path.write_text("this is not a dbc")
    with pytest.raises(AcquisitionError, match=r"x\.dbc"):
        dbc.load_layout(path)
    plain = tmp_path / "plain.dbc"
    plain.write_text(
        'VERSION ""\n\nBS_:\n\nBU_:\n\nBO_ 1 M: 8 X\n SG_ A : 0|8@1+ (1,0) [0|1] "" X\n'
    )
    with pytest.raises(AcquisitionError, match="accel"):
        dbc.load_layout(plain)
