"""Window-by-window judging of rule groups: the streaming form of :func:`diagnosis.judge_group`.

The batch diagnosis runs :func:`epicycle.rules.decide.run` over a whole indicator table; a
monitor sees one row at a time. :class:`StreamJudge` keeps one
:class:`~epicycle.rules.decide.DecisionState` per rule group and characteristic series and
advances them with :func:`~epicycle.rules.decide.step` (batch = loop over this step), with the
same series (fused health indicator or each indicator), per-bin levels and gates as the batch
path. Each call returns the group *transitions* of the reported level (raised, cleared) and the
gate openings/closings, so the caller persists events instead of the states' growing in-memory
event list (it is drained here: :attr:`DecisionState.events` stays empty).

The state is JSON-able (:meth:`StreamJudge.state_dict`), so a daemon can checkpoint it with the
window it belongs to and resume exactly (ObsPy trigger model; Skolnik 2008 §7 for k-of-n).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd

from epicycle.rules import decide
from epicycle.rules.baseline import Baseline
from epicycle.rules.diagnosis import group_series, rule_levels
from epicycle.rules.ruleset import OPERATING_COLUMNS, Group, RuleSet

_SEVERITY = {"alert": decide.ALERT, "alarm": decide.ALARM}


@dataclass(frozen=True)
class Transition:
    """A change of one group's reported level, or of its gate (``kind`` names which)."""

    group: str
    component: str
    planet: int | None
    kind: str  # alert_raised | alarm_raised | level_cleared | not_judged
    from_level: int
    to_level: int
    indicator: str
    value: float
    threshold: float
    reason: str = ""


def gate_reason(row: Mapping[str, Any], group: Group, bad_sensors: Sequence[str]) -> str:
    """Why a window is not judged by ``group`` ('' when its gates are open)."""
    g = group.rule.gates
    needed = set(bad_sensors) if g.sensors is None else set(g.sensors) & set(bad_sensors)
    if needed:
        return "sensor:" + ",".join(sorted(needed))
    rpm = _num(row.get("rpm_mean"))
    if (g.rpm_min is not None or g.rpm_max is not None) and "rpm_mean" in row:
        if not math.isfinite(rpm):
            return "rpm:unknown"
        if (g.rpm_min is not None and rpm < g.rpm_min) or (
            g.rpm_max is not None and rpm > g.rpm_max
        ):
            return f"rpm:{rpm:.1f} outside [{g.rpm_min}, {g.rpm_max}]"
    if g.min_speed_quality > 0 and "speed_quality" in row:
        q = _num(row.get("speed_quality"))
        if not (math.isfinite(q) and q >= g.min_speed_quality):
            return f"speed_quality:{q:.3f} < {g.min_speed_quality}"
    if g.regimes is not None and "regime" in row and str(row["regime"]) not in g.regimes:
        return f"regime:{row['regime']}"
    load = _num(row.get("load_nm"))
    if (g.load_nm_min is not None or g.load_nm_max is not None) and "load_nm" in row:
        lo_bad = g.load_nm_min is not None and not load >= g.load_nm_min
        hi_bad = g.load_nm_max is not None and not load <= g.load_nm_max
        if lo_bad or hi_bad:
            return f"load_nm:{load:.1f} outside [{g.load_nm_min}, {g.load_nm_max}]"
    return ""


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


class StreamJudge:
    """Rule groups judged one indicator row at a time (module docstring).

    Parameters
    ----------
    rules : RuleSet
        The rules.
    baseline : Baseline, optional
        Healthy baseline for referenced levels and fused health indicators.
    state : mapping, optional
        :meth:`state_dict` output to resume from.
    """

    def __init__(
        self,
        rules: RuleSet,
        baseline: Baseline | None = None,
        state: Mapping[str, Any] | None = None,
    ) -> None:
        self.rules = rules
        self.baseline = baseline
        self.states: dict[str, dict[str, decide.DecisionState]] = {}
        self.gated: dict[str, str] = {}
        self._groups: dict[str, Group] | None = None
        self._columns: list[str] = []
        self._needed: list[str] | None = None
        if state:
            self.states = {
                g: {s: decide.DecisionState.from_dict(d) for s, d in series.items()}
                for g, series in state.get("states", {}).items()
            }
            self.gated = dict(state.get("gated", {}))
            if state.get("columns"):  # the groups are known before the next row
                self.groups(list(state["columns"]))

    def state_dict(self) -> dict[str, Any]:
        """JSON-able state of every group and series."""
        return {
            "states": {
                g: {s: st.to_dict() for s, st in series.items()}
                for g, series in self.states.items()
            },
            "gated": dict(self.gated),
            "columns": list(self._columns),
        }

    def groups(self, columns: Sequence[str]) -> dict[str, Group]:
        """The rule groups of the indicator columns (fixed at the first row)."""
        if self._groups is None:
            self._columns = list(columns)
            self._groups = self.rules.groups(columns)
        return self._groups

    def known_groups(self) -> dict[str, Group]:
        """The rule groups fixed at the first row (empty before it)."""
        return dict(self._groups or {})

    def reported(self) -> dict[str, int]:
        """Reported level (latched until acknowledged) of every group seen."""
        return {g: self._reported(g) for g in self.states}

    def _reported(self, key: str) -> int:
        series = self.states.get(key, {})
        if not series:
            return decide.HEALTHY
        rule = self._groups[key].rule if self._groups and key in self._groups else None
        cap = _SEVERITY[rule.severity] if rule is not None else decide.ALARM
        return min(max(s.reported for s in series.values()), cap)

    def acknowledge(self, key: str) -> tuple[int, int]:
        """Acknowledge group ``key``: latches drop to the current level; (before, after)."""
        before = self._reported(key)
        self.states[key] = {s: decide.acknowledge(st) for s, st in self.states.get(key, {}).items()}
        return before, self._reported(key)

    def step(
        self,
        row: Mapping[str, Any],
        bad_sensors: Sequence[str] = (),
        window: int | None = None,
        unlatched: Collection[str] = (),
    ) -> list[Transition]:
        """Judge one window's row; returns the transitions it caused (oldest group first).

        Parameters
        ----------
        row : mapping
            The window's indicator row (indicators and operating columns).
        bad_sensors : sequence of str
            Channels with a blocking sensor finding in the window (they close the gates).
        window : int, optional
            Window index recorded in the decision states.
        unlatched : collection of str
            Group keys judged without latching: a bypassed or inhibited rule raises no
            alarm, so nothing may stay latched for when it is released.

        Returns
        -------
        list of Transition
            Raised/cleared levels and gate changes of this window.
        """
        groups = self.groups(list(row))
        if self._needed is None:
            needed = set(OPERATING_COLUMNS)
            for g in groups.values():
                needed.update(g.columns)
            if self.baseline is not None:
                needed.update(self.baseline.indicators)
            self._needed = [c for c in row if c in needed]
        # only the columns the groups read: a 1-row frame of every indicator costs ~40 ms
        table = pd.DataFrame({k: [row[k]] for k in self._needed if k in row})
        out: list[Transition] = []
        for key, group in groups.items():
            latch = group.rule.latch and key not in unlatched
            out.extend(self._step_group(key, group, table, row, bad_sensors, window, latch))
        return out

    def _step_group(
        self,
        key: str,
        group: Group,
        table: pd.DataFrame,
        row: Mapping[str, Any],
        bad: Sequence[str],
        window: int | None,
        latch: bool,
    ) -> list[Transition]:
        rule = group.rule
        comp, planet = rule.component, group.planet
        before = self._reported(key)
        reason = gate_reason(row, group, bad)
        gate_open = not reason
        series = self.states.setdefault(key, {})
        best: tuple[float, str, float, float] | None = None  # (score, name, value, threshold)
        judged_any = False
        for name, values, bins in group_series(table, self.baseline, group):
            value = float(values[0])
            lv = rule_levels(self.baseline, rule, name, str(bins[0]))
            st = series.get(name, decide.DecisionState())
            new = decide.step(
                st,
                value,
                lv,
                k=rule.persistence.k,
                n=rule.persistence.n,
                gate_open=gate_open,
                latch=latch,
                index=window,
            )
            series[name] = replace(new, events=())  # transitions go to the caller, not memory
            if gate_open and np.isfinite(value):
                judged_any = True
                thr = lv.alarm_on if new.reported >= decide.ALARM else lv.alert_on
                margin = value - thr
                if best is None or (new.reported, margin) > (
                    series[best[1]].reported,
                    best[2] - best[3],
                ):
                    best = (margin, name, value, thr)
        out: list[Transition] = []
        if not judged_any:
            why = reason or "value:not finite"
            if self.gated.get(key) != why:
                self.gated[key] = why
                name = best[1] if best else (group.columns[0] if group.columns else "")
                out.append(
                    Transition(
                        key,
                        comp,
                        planet,
                        "not_judged",
                        before,
                        before,
                        name,
                        math.nan,
                        math.nan,
                        why,
                    )
                )
            return out
        if key in self.gated:
            del self.gated[key]
        after = self._reported(key)
        if after != before and best is not None:
            kind = (
                "level_cleared"
                if after < before
                else ("alarm_raised" if after == decide.ALARM else "alert_raised")
            )
            out.append(
                Transition(key, comp, planet, kind, before, after, best[1], best[2], best[3])
            )
        return out
