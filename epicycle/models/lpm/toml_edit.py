"""Rewrite scalar values of a TOML document in place, keeping its comments and layout.

The calibrated config must stay a readable, commented copy of the one it came from, so values
are replaced on their own line (``key = value  # comment``) rather than re-serialised. A key
absent from its table is appended after that table's last key line; a missing table is added
at the end. Only plain ``[table]`` headers and one-line ``key = value`` entries are handled —
the form of every shipped config; anything else is left untouched.
"""

from __future__ import annotations

import math
import re

_HEADER = re.compile(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$")
_ARRAY_HEADER = re.compile(r"^\s*\[\[([^\[\]]+)\]\]")
_ENTRY = re.compile(r"^(\s*)([A-Za-z0-9_-]+)(\s*=\s*)([^#]*?)(\s*)(#.*)?$")


def format_float(value: float) -> str:
    """A TOML float literal with 6 significant digits (``1.5e+08`` → ``1.5e8``)."""
    if not math.isfinite(value):
        raise ValueError(f"cannot write a non-finite value {value!r} to TOML")
    text = f"{value:.6g}"
    if "e" in text:
        mant, exp = text.split("e")
        text = f"{mant}e{int(exp)}"
    elif "." not in text:
        text += ".0"
    return text


def _replace_in_place(lines: list[str], pending: dict[str, float]) -> dict[str, int]:
    """Set the keys of ``pending`` found in ``lines`` (popping them); last key line per table."""
    table = ""
    last_line: dict[str, int] = {}
    for i, line in enumerate(lines):
        if _ARRAY_HEADER.match(line):
            table = "\0array"
            continue
        head = _HEADER.match(line)
        if head:
            table = head.group(1).strip()
            last_line[table] = i
            continue
        entry = _ENTRY.match(line)
        if not entry or table == "\0array":
            continue
        last_line[table] = i
        path = f"{table}.{entry.group(2)}" if table else entry.group(2)
        if path in pending:
            new = format_float(pending.pop(path))
            comment = entry.group(6) or ""
            pad = entry.group(5) if comment else ""
            lines[i] = f"{entry.group(1)}{entry.group(2)}{entry.group(3)}{new}{pad}{comment}"
    return last_line


def set_values(text: str, values: dict[str, float]) -> str:
    """``text`` with the dotted keys of ``values`` set (see the module docstring).

    Parameters
    ----------
    text : str
        A TOML document.
    values : dict
        ``"table.sub.key" -> value``.

    Returns
    -------
    str
        The rewritten document.
    """
    lines = text.splitlines()
    pending = dict(values)
    last_line = _replace_in_place(lines, pending)
    inserts: dict[int, list[str]] = {}
    appended: dict[str, list[str]] = {}
    for path, value in pending.items():
        table, _, key = path.rpartition(".")
        entry_text = f"{key} = {format_float(value)}"
        if table in last_line:
            inserts.setdefault(last_line[table], []).append(entry_text)
        else:
            appended.setdefault(table, []).append(entry_text)
    out: list[str] = []
    for i, line in enumerate(lines):
        out.append(line)
        out.extend(inserts.get(i, []))
    for table, entries in appended.items():
        out += ["", f"[{table}]", *entries]
    return "\n".join(out) + "\n"
