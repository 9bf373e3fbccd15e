"""Tacholess speed: accuracy and confidence on the LPM and on a non-LPM gear signal.

* **LPM** — ``epicycle.models.simulate`` with ``configs/cantabria_b2b.toml`` (ring sensor of
  the 16/24/65, 3-planet set), tacho channel dropped, stationary 1000 rpm, run-up
  300 → 1500 rpm and saw-tooth variable speed 500 → 1200 rpm (10 s, 20.48 kHz), white
  measurement noise at 30/20/10/0 dB SNR, several seeds. Truth: the simulated tacho.
* **Fixed-axis gear** — an independent generator (not the LPM, not a planetary set): a 23/37
  spur pair on a housing sensor, mesh harmonics shaped by a structural resonance, AM
  sidebands at both shaft orders, shaft lines; stationary 1800 rpm, run-up 600 → 3000 rpm,
  ±20 % sinusoidal speed wobble. Truth: the analytic angle.

Error: |speed/true − 1| over 0.2 s windows (angle differences) between 0.5 s and 9.5 s,
pooled over seeds: median and 95th percentile (%). ``conf`` = ``SpeedProfile.quality``.
Runtime as a multiple of real time for the tacholess estimate alone.

Run: ``python -m benchmarks bench_tacholess``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from epicycle.config import load_config
from epicycle.core import Channel, Recording, SpeedProfile
from epicycle.pipeline.speed.tacho import speed_profile
from epicycle.pipeline.speed.tacholess import tacholess_from_config, tacholess_profile

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "cantabria_b2b.toml"
FS_HZ = 20_480.0
DURATION_S = 10.0
SNRS_DB = (30.0, 20.0, 10.0, 0.0)
SEEDS = (1, 2)
LPM_REGIMES: dict[str, dict[str, object]] = {
    "stationary": {"regime": "stationary", "speed_rpm": 1000.0},
    "run-up": {"regime": "run-up", "rpm_from": 300.0, "rpm_to": 1500.0},
    "variable-speed": {"regime": "variable-speed", "rpm_from": 500.0, "rpm_to": 1200.0},
}
PINION_TEETH, GEAR_TEETH = 23, 37

Angle = Callable[[np.ndarray], np.ndarray]


def _errors(est: SpeedProfile, truth: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """|speed ratio − 1| in %, over 0.2 s windows centred on 0.5 … 9.5 s."""
    t = np.linspace(0.5, DURATION_S - 0.5, 400)
    h = 0.1
    ratio = (est.angle_at(t + h) - est.angle_at(t - h)) / (truth(t + h) - truth(t - h))
    return np.asarray(np.abs(ratio - 1.0) * 100.0)


def _row(name: str, errs: list[np.ndarray], confs: list[float], secs: list[float]) -> None:
    e = np.concatenate(errs)
    rt = DURATION_S / float(np.mean(secs))
    print(
        f"{name:34s} median {np.median(e):7.3f} %   p95 {np.percentile(e, 95):8.3f} %   "
        f"conf {np.mean(confs):4.2f} [{min(confs):4.2f}-{max(confs):4.2f}]   {rt:5.1f}x real time"
    )


def lpm() -> None:
    """Accuracy on the LPM of the study's bench (tacho dropped)."""
    from epicycle import models

    cfg = load_config(CONFIG)
    for regime, kwargs in LPM_REGIMES.items():
        for snr in SNRS_DB:
            errs, confs, secs = [], [], []
            for seed in SEEDS:
                rec = models.simulate(
                    cfg,
                    duration_s=DURATION_S,
                    fs_hz=FS_HZ,
                    noise_snr_db=snr,
                    seed=seed,
                    **kwargs,  # type: ignore[arg-type]
                )
                truth = speed_profile(rec, cfg)
                start = time.perf_counter()
                est = tacholess_from_config(Recording([rec["acc_ring"]]), cfg)
                secs.append(time.perf_counter() - start)
                errs.append(_errors(est, truth.angle_at))
                confs.append(est.quality)
            _row(f"LPM {regime} {snr:.0f} dB", errs, confs, secs)


def fixed_axis_signal(angle: Angle, snr_db: float, seed: int) -> np.ndarray:
    """Housing acceleration of a 23/37 spur pair; ``angle`` is the pinion angle (rev)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(DURATION_S * FS_HZ)) / FS_HZ
    th1 = angle(t)
    th2 = th1 * PINION_TEETH / GEAR_TEETH
    mesh_hz = np.gradient(th1, t) * PINION_TEETH
    am = 1.0 + 0.3 * np.cos(2 * np.pi * th1) + 0.2 * np.cos(2 * np.pi * th2 + 1.0)
    x = 0.3 * np.cos(2 * np.pi * th1) + 0.2 * np.cos(4 * np.pi * th1 + 0.5)
    for h in range(1, 6):
        ratio = h * mesh_hz / 1800.0  # a structural resonance at 1.8 kHz, 5 % damping
        gain = 1.0 / np.sqrt((1 - ratio**2) ** 2 + (0.1 * ratio) ** 2)
        x = x + gain / h * am * np.cos(2 * np.pi * h * PINION_TEETH * th1 + rng.uniform(0, 6.3))
    noise = rng.normal(size=t.size) * np.std(x) * 10 ** (-snr_db / 20)
    return np.asarray(x + noise)


def _fixed_axis_regimes() -> dict[str, Angle]:
    def stationary(t: np.ndarray) -> np.ndarray:
        return 30.0 * t

    def run_up(t: np.ndarray) -> np.ndarray:
        return 10.0 * t + 0.5 * (40.0 / DURATION_S) * t**2

    def wobble(t: np.ndarray) -> np.ndarray:
        return 30.0 * (t - 0.2 * (np.cos(2 * np.pi * 0.3 * t) - 1) / (2 * np.pi * 0.3))

    return {"stationary": stationary, "run-up": run_up, "wobble": wobble}


def fixed_axis() -> None:
    """Accuracy on the non-LPM fixed-axis gear signal (comb: GMF harmonics of the pinion)."""
    orders = PINION_TEETH * np.arange(1.0, 4.0)
    for regime, angle in _fixed_axis_regimes().items():
        for snr in SNRS_DB:
            errs, confs, secs = [], [], []
            for seed in SEEDS:
                ch = Channel("acc", fixed_axis_signal(angle, snr, seed), FS_HZ)
                start = time.perf_counter()
                est = tacholess_profile(ch, orders, (300.0, 3600.0), shaft="pinion")
                secs.append(time.perf_counter() - start)
                errs.append(_errors(est, angle))
                confs.append(est.quality)
            _row(f"fixed-axis {regime} {snr:.0f} dB", errs, confs, secs)


def noise_only() -> None:
    """Confidence on pure noise (white and red), bench config: should be near 0."""
    cfg = load_config(CONFIG)
    confs = []
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        white = rng.normal(size=int(DURATION_S * FS_HZ))
        for x in (white, np.cumsum(white) * 0.01 + white):
            confs.append(
                tacholess_from_config(Recording([Channel("acc_ring", x, FS_HZ)]), cfg).quality
            )
    print(f"{'pure noise (white, red)':34s} conf {np.mean(confs):4.2f} max {max(confs):4.2f}")


def main() -> None:
    """Print accuracy, confidence and speed of the tacholess estimate."""
    lpm()
    fixed_axis()
    noise_only()
