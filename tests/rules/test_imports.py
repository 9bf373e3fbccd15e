"""Importing the rules package stays light: no scikit-learn, LPM or pipeline at import time."""

from __future__ import annotations

import subprocess
import sys


def test_rules_import_is_light() -> None:
    code = (
        "import sys, epicycle.rules, epicycle.apps.baseline_cmd, epicycle.apps.evaluate_cmd;"
        "heavy = [m for m in ('sklearn', 'epicycle.models', 'epicycle.pipeline.indicator_table')"
        " if m in sys.modules]; print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
