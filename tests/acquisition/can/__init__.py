"""Tests of the CAN FD DAQ layout, CAN logs, MCAP recordings and stream sources.

Shared helpers build small known recordings: a waveform quantised to the DAQ's 24-bit
counts and tacho edges on the 1/256-sample grid, so round trips can be checked exactly.
"""

from __future__ import annotations

import datetime as dt

import numpy as np

from epicycle.acquisition import dbc
from epicycle.core import Channel, Recording

FS_HZ = 25600.0
#: m/s² per count of the shipped DBC (2^-17 g).
Q_SI = 2.0**-17 * dbc.STANDARD_GRAVITY_M_PER_S2


def edges_and_pulse(
    n_samples: int, seed: int, mean_gap_samples: int = 40
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random alternating tacho edges on the 1/256-sample grid and the pulse train they give.

    Returns (edges in 1/256 sample, rising flags, 0/5 V pulse train). The pulse train is built
    with an obviously-correct loop: from each edge's first sample on, the level is the edge's.
    """
    rng = np.random.default_rng(seed)
    gaps = rng.integers(mean_gap_samples * 128, mean_gap_samples * 384, size=4 * n_samples)
    edges = 300 + np.cumsum(gaps)
    edges = edges[edges < (n_samples - 1) * 256]
    rising = np.arange(edges.size) % 2 == 0
    pulse = np.zeros(n_samples)
    for edge, up in zip(edges, rising, strict=True):
        first = -(-int(edge) // 256)
        pulse[first:] = 5.0 if up else 0.0
    return edges, rising, pulse


def daq_recording(
    n_samples: int = 4000,
    n_channels: int = 2,
    seed: int = 0,
    start: dt.datetime | None = dt.datetime(2026, 3, 1, 12, 0, tzinfo=dt.UTC),
    tacho: bool = True,
) -> Recording:
    """A DAQ-like recording: sines + noise quantised to 24-bit counts, and a tacho."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) / FS_HZ
    chans = []
    for k in range(n_channels):
        x = 20.0 * np.sin(2 * np.pi * (317.0 + 41 * k) * t) + rng.normal(0, 3.0, n_samples)
        chans.append(Channel(f"acc{k}", np.round(x / Q_SI) * Q_SI, FS_HZ, "acceleration", "m/s^2"))
    metadata = {}
    if tacho:
        edges, rising, pulse = edges_and_pulse(n_samples, seed + 1)
        chans.append(Channel("tacho", pulse, FS_HZ, "tacho", "V"))
        times = edges / 256.0 / FS_HZ
        metadata = {
            "tacho_edges_s": times[rising].tolist(),
            "tacho_falling_edges_s": times[~rising].tolist(),
        }
    return Recording(chans, start_time=start, source="generated", metadata=metadata)


def assert_same_channels(a: Recording, b: Recording, atol: float = 0.0) -> None:
    """Channel names, lengths, starts, gaps and samples (NaN in gaps) agree."""
    assert a.channel_names == b.channel_names
    for name in a.channel_names:
        ca, cb = a[name], b[name]
        assert ca.n_samples == cb.n_samples, name
        assert ca.fs_hz == cb.fs_hz, name
        assert abs(ca.t0_s - cb.t0_s) < 1e-9, name
        assert ca.gaps == cb.gaps, name
        np.testing.assert_allclose(ca.samples, cb.samples, rtol=0, atol=atol, err_msg=name)
