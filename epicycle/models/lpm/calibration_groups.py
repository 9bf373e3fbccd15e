"""Parameter groups of the LPM calibration: which config keys one scale multiplies.

A group is a set of :class:`Key` s; calibrating it multiplies every key by one scale s_g, so the
mean stiffness is linear in the scales (:mod:`epicycle.models.lpm.calibration`). Two families:

* coarse groups (``sun_mesh``, ``bearing``, ``tilt``, …): one scale for a kind of stiffness of
  every body of both sets — the few-parameter fits and the automatic choice by sensitivity;
* detailed groups, one scale per set, body and direction (``test_ring_radial``,
  ``reaction_planet_tilt``, …) and per shaft direction (``sun_shaft_axial``, …): the
  per-body/per-direction uncertainty of model updating (Friswell & Mottershead 1995, *Finite
  Element Model Updating in Structural Dynamics*, §7.2: parameters chosen where the model is
  uncertain, not where it is sensitive). A per-set group writes its value as a bench override
  (``lpm.bench.<set>.<body>.<key>``), read from the override when present, else from the table
  both sets share.

:data:`PARAMETER_SETS` names ready-made choices (``detailed``: every detailed group);
:data:`DEFENSIBLE_BOUNDS` the bounds of the issue's review (meshes ×0.5–×2: the spread of
mesh-stiffness formulas, ISO 6336-1 against FE; bearings, shafts and restraints ×0.1–×10: rolling-
bearing and joint stiffness is uncertain by an order of magnitude, Lim & Singh 1990, J. Sound
Vib. 139).
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from typing import Any

from epicycle.errors import ConfigError

_BODIES = ("sun", "ring", "carrier")
_SETS = ("reaction", "test")
_DIRECTIONS = {
    "radial": "bearing_stiffness_n_per_m",
    "axial": "axial_stiffness_n_per_m",
    "tilt": "tilting_stiffness_nm_per_rad",
}
_SHAFT_DIRECTIONS = {
    "flexural": "flexural_stiffness_n_per_m",
    "torsional": "torsional_stiffness_nm_per_rad",
    "axial": "axial_stiffness_n_per_m",
    "tilt": "tilting_stiffness_nm_per_rad",
}


@dataclass(frozen=True)
class Key:
    """One scaled value: written at ``path``, read from the first of ``sources`` present."""

    path: str
    sources: tuple[str, ...]


def overlapping(a: str, b: str) -> bool:
    """True when group ``a`` writes a key that group ``b`` reads or writes, or vice versa."""
    wa, wb = {k.path for k in GROUPS[a]}, {k.path for k in GROUPS[b]}
    ra = {p for k in GROUPS[a] for p in k.sources}
    rb = {p for k in GROUPS[b] for p in k.sources}
    return bool(wa & (wb | rb) or wb & ra)


def _same(*paths: str) -> tuple[Key, ...]:
    return tuple(Key(p, (p,)) for p in paths)


def _keys(bodies: tuple[str, ...], key: str) -> tuple[Key, ...]:
    """``lpm.<body>.<key>`` and its per-set bench overrides."""
    base = tuple(f"lpm.{b}.{key}" for b in bodies)
    return _same(*base, *(f"lpm.bench.{s}.{b}.{key}" for s in _SETS for b in bodies))


def _shaft(name: str) -> tuple[Key, ...]:
    return _same(*(f"lpm.bench.{name}.{k}" for k in _SHAFT_DIRECTIONS.values()))


def _per_set(set_name: str, body: str, key: str) -> tuple[Key, ...]:
    path = f"lpm.bench.{set_name}.{body}.{key}"
    return (Key(path, (path, f"lpm.{body}.{key}")),)


_COARSE: dict[str, tuple[Key, ...]] = {
    "sun_mesh": _same("lpm.mesh.sun_planet_stiffness_n_per_m"),
    "ring_mesh": _same("lpm.mesh.ring_planet_stiffness_n_per_m"),
    "mesh": _same(
        "lpm.mesh.sun_planet_stiffness_n_per_m", "lpm.mesh.ring_planet_stiffness_n_per_m"
    ),
    "bearing": _keys(_BODIES, "bearing_stiffness_n_per_m"),
    "axial": _keys(_BODIES, "axial_stiffness_n_per_m"),
    "planet_bearing": _keys(("planet",), "bearing_stiffness_n_per_m")
    + _keys(("planet",), "axial_stiffness_n_per_m"),
    "tilt": _keys((*_BODIES, "planet"), "tilting_stiffness_nm_per_rad"),
    "sun_shaft": _shaft("sun_shaft"),
    "carrier_shaft": _shaft("carrier_shaft"),
    "restraint": _same("lpm.bench.test_ring_torsional_stiffness_nm_per_rad"),
}
_DETAILED: dict[str, tuple[Key, ...]] = {
    f"{s}_{b}_{d}": _per_set(s, b, key)
    for s in _SETS
    for b in (*_BODIES, "planet")
    for d, key in _DIRECTIONS.items()
}
_DETAILED.update(
    {
        f"{shaft}_{d}": _same(f"lpm.bench.{shaft}.{key}")
        for shaft in ("sun_shaft", "carrier_shaft")
        for d, key in _SHAFT_DIRECTIONS.items()
        if d != "tilt"  # the table gives no shaft tilting stiffness
    }
)

#: Parameter groups: name → the keys one scale multiplies (keys absent are skipped).
GROUPS: dict[str, tuple[Key, ...]] = {**_COARSE, **_DETAILED}
#: Candidates of the automatic choice (disjoint coarse groups).
CANDIDATES = tuple(g for g in _COARSE if g != "mesh")
#: Named choices of ``--params``.
PARAMETER_SETS: dict[str, tuple[str, ...]] = {
    "detailed": ("sun_mesh", "ring_mesh", *_DETAILED, "restraint"),
}
#: Bounds (low, high) of the issue's review, by group-name pattern (first match wins).
DEFENSIBLE_BOUNDS: tuple[tuple[str, tuple[float, float]], ...] = (
    ("*mesh", (0.5, 2.0)),
    ("*", (0.1, 10.0)),
)


def expand(params: tuple[str, ...]) -> tuple[str, ...]:
    """``params`` with the names of :data:`PARAMETER_SETS` replaced by their groups."""
    out: list[str] = []
    for p in params:
        out += PARAMETER_SETS.get(p, (p,))
    return tuple(out)


def group_bounds(
    groups: tuple[str, ...],
    default: tuple[float, float],
    patterns: tuple[tuple[str, tuple[float, float]], ...] = (),
) -> dict[str, tuple[float, float]]:
    """Bounds of every group: the first ``fnmatch`` pattern matching its name, else ``default``.

    Raises
    ------
    ConfigError
        Bounds that do not bracket the nominal scale 1 (0 < low < 1 < high).
    """
    out = {}
    for g in groups:
        lo, hi = next((b for pat, b in patterns if fnmatch.fnmatchcase(g, pat)), default)
        if not (0 < lo < 1 < hi):
            raise ConfigError("bounds", f"{g}: need 0 < low < 1 < high, got ({lo:g}, {hi:g})")
        out[g] = (lo, hi)
    return out


def get_value(raw: dict[str, Any], path: str) -> float | None:
    """The number at dotted ``path`` of the parsed config, or None."""
    node: Any = raw
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return float(node) if isinstance(node, int | float) and not isinstance(node, bool) else None


def set_value(raw: dict[str, Any], path: str, value: float) -> None:
    """Write ``value`` at dotted ``path``, creating the tables on the way."""
    *head, last = path.split(".")
    node = raw
    for part in head:
        node = node.setdefault(part, {})
    node[last] = value


def scaled_values(raw: dict[str, Any], scales: dict[str, float]) -> dict[str, float]:
    """New values of every config key touched by ``scales``.

    Parameters
    ----------
    raw : dict
        Parsed TOML config.
    scales : dict
        Group of :data:`GROUPS` → scale factor.

    Returns
    -------
    dict
        Dotted key path → scaled value (SI, the key's own unit); keys whose sources are all
        absent from ``raw`` are skipped.
    """
    out: dict[str, float] = {}
    for group, s in scales.items():
        for key in GROUPS[group]:
            found = (get_value(raw, p) for p in key.sources)
            v = next((x for x in found if x is not None), None)
            if v is not None:
                out[key.path] = v * s
    return out


def present(raw: dict[str, Any], groups: tuple[str, ...] = CANDIDATES) -> tuple[str, ...]:
    """The ``groups`` with at least one key set in ``raw``."""
    paths = {g: [p for k in GROUPS[g] for p in k.sources] for g in groups}
    return tuple(g for g in groups if any(get_value(raw, p) is not None for p in paths[g]))
