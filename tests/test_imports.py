"""`import epicycle` stays light: heavy optional libraries load only when used."""

from __future__ import annotations

import subprocess
import sys

HEAVY = (
    "rerun",
    "dask",
    "distributed",
    "sklearn",
    "matplotlib",
    "can",
    "cantools",
    "mcap",
    "pyuff",
    "nptdms",
    "asammdf",
    "h5py",
    "pyarrow",
)


def test_import_epicycle_loads_no_heavy_module() -> None:
    code = (
        "import sys, epicycle, epicycle.core, epicycle.config, epicycle.kinematics;"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_cli_parser_builds_without_heavy_modules() -> None:
    code = (
        "import sys; from epicycle.apps.cli import build_parser; build_parser();"
        f"print(sorted(m for m in {(*HEAVY, 'scipy.signal', 'numba')!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
