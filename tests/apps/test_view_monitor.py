"""``monitor --view``: the view draws with the daemon's own baseline and rules (loaded once)
and shows the daemon's system events, its start first."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.apps.monitor import stored_events
from tests.apps.test_view import commissioned, rerun_receiver

rr = pytest.importorskip("rerun")

MINIMAL = Path(__file__).resolve().parents[2] / "configs" / "minimal.toml"


@pytest.fixture(scope="module")
def machine(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return commissioned(tmp_path_factory.mktemp("commissioned"))


def _count_loads(monkeypatch: pytest.MonkeyPatch) -> Counter[str]:
    import epicycle.rules as rules

    loads: Counter[str] = Counter()
    for name in ("load_baseline", "load_rules"):
        real = getattr(rules, name)

        def counted(*args: Any, _real: Any = real, _name: str = name, **kw: Any) -> Any:
            loads[_name] += 1
            return _real(*args, **kw)

        monkeypatch.setattr(rules, name, counted)
    return loads


def _read(path: Path) -> tuple[Counter[str], dict[str, list[float]], list[str]]:
    """Temporal rows per entity, their scalars, and the event texts of a saved view."""
    rows: Counter[str] = Counter()
    values: dict[str, list[float]] = {}
    texts: list[str] = []
    for chunk in rr.chunk.RrdReader(path).stream():
        if chunk.is_static:
            continue
        entity = str(chunk.entity_path)
        rows[entity] += chunk.num_rows
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            column = batch.column("Scalars:scalars").to_pylist()
            values.setdefault(entity, []).extend(v[0] for v in column)
        if entity == "/events":
            texts += [v[0] for v in batch.column("TextLog:text").to_pylist()]
    return rows, values, texts


def test_monitor_view_draws_the_daemons_levels_and_system_events(
    machine: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from epicycle.apps.monitor import MonitorOptions, run_monitor
    from epicycle.apps.viewer.stream import start_live_view
    from epicycle.config import load_config
    from epicycle.rules import load_baseline

    base_path, faulty = machine
    base = load_baseline(base_path)
    loads = _count_loads(monkeypatch)
    out = tmp_path / "monitor.rrd"
    # a saved view behind a queue that holds the whole run: nothing dropped
    session = start_live_view(load_config(MINIMAL), save=out, maxsize=100_000)
    db = tmp_path / "events.db"
    summary = run_monitor(
        MonitorOptions(
            source=f"replay://{faulty}?rate=0", config=MINIMAL, events=db,
            baseline=base_path, install_signals=False, consumers=[session.queue],
        )
    )  # fmt: skip
    session.close()
    assert session.queue.dropped == 0
    # the daemon loaded its baseline and rules once and handed them to the view
    assert loads == {"load_baseline": 1, "load_rules": 1}
    rows, values, texts = _read(out)
    his = sorted(p for p in rows if p.startswith("/indicators/hi_") and p.count("/") == 2)
    assert his
    assert summary.windows >= 5
    for path in his:
        # one row per window, each with the level the daemon judged it against
        assert rows[path] == rows[path + "/alert"] == rows[path + "/alarm"] == summary.windows
        name = "hi:" + path.removeprefix("/indicators/hi_")
        np.testing.assert_allclose(values[path + "/alert"], base.level(name, "alert"))
        np.testing.assert_allclose(values[path + "/alarm"], base.level(name, "alarm"))
    # every event the daemon stored is one log row of the view, its start first
    stored = stored_events(db)
    assert rows["/events"] == len(texts) == len(stored) == session.view.counts.events
    assert texts[0] == "system daemon_start"
    kinds = Counter(e["kind"] for e in stored)
    assert kinds["daemon_start"] == 1
    assert Counter(t.split()[1] for t in texts) == kinds


def test_monitor_view_cli_loads_the_baseline_and_rules_once(
    machine: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from epicycle.apps.cli import main

    base_path, faulty = machine
    loads = _count_loads(monkeypatch)
    with rerun_receiver() as url:
        code = main(
            [
                *("monitor", "--source", f"replay://{faulty}?rate=0", "--config", str(MINIMAL)),
                *("--events", str(tmp_path / "ev.db"), "--baseline", str(base_path)),
                *("--view", url, "--plain-logs"),
            ]
        )
    assert code == 0
    assert loads == {"load_baseline": 1, "load_rules": 1}
