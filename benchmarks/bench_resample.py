"""Angle-domain resampling: speed and accuracy against a straightforward reference.

Signal: 60 s run-up of the study's bench, sun 300 → 1500 rpm (carrier 0.99 → 4.94 Hz, 5×),
one accelerometer at 25.6 kHz with tones at carrier orders 3, 65 and 2000 (9.9 kHz at top
speed, 0.39·fs), plus the 130-band zebra-tape tacho on the carrier.

* **Resampling alone** — both methods interpolate the same accelerometer samples at the same
  angle-uniform times (4096 samples per carrier revolution): the reference is a per-sample
  ``scipy.interpolate.CubicSpline`` of the signal; epicycle is
  :func:`epicycle.pipeline.resample.bandlimited_interpolate` (cubic B-spline, no band limit
  needed here). Accuracy: RMS error against the analytic signal at those times, per tone.
* **Chain** — tacho edges → SpeedProfile → order_track (1024/rev, default max order, with
  anti-aliasing) → order map, as a multiple of real time.

Run: ``python -m benchmarks bench_resample``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from scipy.interpolate import CubicSpline

from epicycle.core import Channel, Recording
from epicycle.pipeline.resample import bandlimited_interpolate, order_track
from epicycle.pipeline.spectra import order_map
from epicycle.pipeline.speed.tacho import detect_edges, profile_from_edges

FS_HZ = 25_600.0
DURATION_S = 60.0
PPR = 130
CARRIER_HZ = (300.0 / 60 * 16 / 81, 1500.0 / 60 * 16 / 81)
ORDERS = (3.0, 65.0, 2000.0)
SPR = 4096


def _theta(t: np.ndarray) -> np.ndarray:
    f0, f1 = CARRIER_HZ
    return f0 * t + 0.5 * (f1 - f0) / DURATION_S * t**2


def _signals() -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    t = np.arange(int(DURATION_S * FS_HZ)) / FS_HZ
    theta = _theta(t)
    tacho = 2.5 + 2.5 * np.tanh(4.0 * np.sin(2 * np.pi * PPR * theta))
    tones = [np.cos(2 * np.pi * o * theta) for o in ORDERS]
    return t, tacho, tones


def _best_of(fn: Callable[[], object], repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _error_db(got: np.ndarray, truth: np.ndarray) -> float:
    inner = slice(SPR, -SPR)  # both methods differ only in boundary handling at the ends
    err = np.sqrt(np.mean((got[inner] - truth[inner]) ** 2)) / np.sqrt(0.5)
    return float(20 * np.log10(max(err, 1e-300)))


def resampling_alone() -> None:
    """Interpolation kernel against CubicSpline at the same angle-uniform times."""
    t, _, tones = _signals()
    revs = int(np.floor(_theta(t[-1]))) - 1
    angles = 1.0 + np.arange(revs * SPR) / SPR
    f0, f1 = CARRIER_HZ
    slope = (f1 - f0) / DURATION_S
    t_query = (-f0 + np.sqrt(f0**2 + 2 * slope * angles)) / slope  # exact inverse of θ(t)
    x = tones[2]
    t_ref = _best_of(lambda: CubicSpline(t, x)(t_query), repeat=2)
    t_new = _best_of(lambda: bandlimited_interpolate(x, FS_HZ, 0.0, t_query, np.inf))
    print(f"resampling alone, {x.size} samples -> {t_query.size} angle samples:")
    print(f"  reference CubicSpline   {t_ref * 1e3:8.1f} ms")
    print(f"  epicycle                {t_new * 1e3:8.1f} ms")
    print(f"  speed ratio             {t_ref / t_new:8.1f}x")
    for order, tone in zip(ORDERS, tones, strict=True):
        truth = np.cos(2 * np.pi * order * angles)
        ref = _error_db(CubicSpline(t, tone)(t_query), truth)
        new = _error_db(bandlimited_interpolate(tone, FS_HZ, 0.0, t_query, np.inf), truth)
        top_hz = order * CARRIER_HZ[1]
        print(
            f"  order {order:6.0f} (≤ {top_hz:7.0f} Hz): RMS error reference {ref:7.1f} dB, "
            f"epicycle {new:7.1f} dB"
        )


def chain() -> None:
    """Speed → resample → order map throughput, multiple of real time."""
    _, tacho, tones = _signals()
    x = tones[0] + tones[1] + 0.1 * tones[2]
    rec = Recording(
        [
            Channel("tacho", tacho, FS_HZ, quantity="tacho", unit="V"),
            Channel("acc", x, FS_HZ, quantity="acceleration", unit="m/s^2"),
        ]
    )

    def speed_and_resample() -> object:
        edges = detect_edges(rec["tacho"].samples, FS_HZ)
        prof = profile_from_edges(edges, PPR, shaft="carrier", record_span_s=(0, DURATION_S))
        return order_track(rec, prof, channel="acc", samples_per_rev=1024)

    def full() -> object:
        sig = speed_and_resample()
        return order_map(sig, revs_per_frame=8)  # type: ignore[arg-type]

    t_speed = _best_of(speed_and_resample)
    t_full = _best_of(full)
    print("chain on 60 s (1 accelerometer + tacho at 25.6 kHz):")
    rt_speed, rt_full = DURATION_S / t_speed, DURATION_S / t_full
    print(f"  speed + resample        {t_speed * 1e3:8.1f} ms = {rt_speed:7.0f}x real time")
    print(f"  + order map             {t_full * 1e3:8.1f} ms = {rt_full:7.0f}x real time")


def main() -> None:
    """Print speed ratios and accuracies."""
    from epicycle.pipeline.resample import _kernels

    print("spline kernels:", "numba" if _kernels() is not None else "scipy.ndimage (no numba)")
    resampling_alone()
    chain()


if __name__ == "__main__":
    main()
