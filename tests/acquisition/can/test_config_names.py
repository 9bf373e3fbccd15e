"""A CAN log read with a gearbox config gets the config's channel names."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from epicycle.acquisition import read, write
from epicycle.models import simulate


def test_blf_of_a_simulated_run_reads_back_under_config_names(
    tmp_path: Path, bench_config: Any
) -> None:
    rec = simulate(
        bench_config, duration_s=0.5, fs_hz=20480.0, seed=3, bench=False, variant="torsional"
    )
    path = tmp_path / "run.blf"
    write(rec.select(["acc_ring", "tacho"]), path)
    back = read(path, config=bench_config)
    assert {"acc_ring", "tacho"} <= set(back.channel_names)
    n = min(back["acc_ring"].n_samples, rec["acc_ring"].n_samples)
    assert n > 0.9 * rec["acc_ring"].n_samples
    step = 9.80665 * 2.0**-17  # 24-bit DAQ quantisation
    assert np.max(np.abs(back["acc_ring"].samples[:n] - rec["acc_ring"].samples[:n])) <= step
