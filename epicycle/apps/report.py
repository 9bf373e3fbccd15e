"""Diagnosis report: one Markdown + HTML page per recording with PNG figures, plus tables.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas (no pyplot
global state, safe in worker processes). Every figure function takes plain arrays, so the
report never recomputes signal processing: the caller hands over what the pipeline produced.
"""

from __future__ import annotations

import html
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from epicycle.errors import MissingDependencyError


def _figure(width_in: float = 8.0, height_in: float = 3.2) -> Any:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as err:
        raise MissingDependencyError("matplotlib", "report", "--report figures") from err
    fig = Figure(figsize=(width_in, height_in), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, format="png")
    return path


def plot_speed(times_s: ArrayLike, rpm: ArrayLike, shaft: str, path: Path) -> Path:
    """Speed profile: rpm of ``shaft`` against time (s)."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot(np.asarray(times_s), np.asarray(rpm), lw=1.0)
    ax.set(xlabel="time [s]", ylabel=f"{shaft} speed [rpm]", title="Speed profile")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_order_spectrum(
    orders: ArrayLike,
    amplitude: ArrayLike,
    shaft: str,
    unit: str,
    marks: Mapping[str, Sequence[float]],
    path: Path,
) -> Path:
    """Order spectrum (log amplitude) with kinematic orders marked.

    ``marks`` maps a label (``"GMF"``, ``"sun fault sidebands"``) to the orders to mark.
    """
    fig = _figure(9.0, 3.6)
    ax = fig.add_subplot()
    amp = np.maximum(np.asarray(amplitude, dtype=float), 1e-12)
    ax.semilogy(np.asarray(orders), amp, lw=0.7, color="k")
    colours = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown")
    for (label, values), colour in zip(marks.items(), colours * 4, strict=False):
        for i, order in enumerate(values):
            ax.axvline(
                order, color=colour, lw=0.8, alpha=0.6, ls="--", label=label if i == 0 else None
            )
    ax.set(xlabel=f"order [{shaft}]", ylabel=f"amplitude [{unit}]", title="Order spectrum")
    if marks:
        ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


def plot_order_map(
    orders: ArrayLike, rpm: ArrayLike, amplitude: ArrayLike, shaft: str, path: Path
) -> Path:
    """Order map: amplitude (dB) over order × rpm bins (``amplitude`` shape rpm × orders)."""
    fig = _figure(9.0, 4.0)
    ax = fig.add_subplot()
    amp = np.asarray(amplitude, dtype=float)
    db = 20 * np.log10(np.maximum(amp, 1e-12 * max(float(np.nanmax(amp)), 1e-300)))
    mesh = ax.pcolormesh(np.asarray(orders), np.asarray(rpm), db, shading="nearest", cmap="turbo")
    fig.colorbar(mesh, ax=ax, label="dB")
    ax.set(xlabel=f"order [{shaft}]", ylabel=f"{shaft} speed [rpm]", title="Order map")
    return _save(fig, path)


def plot_averages(averages: Mapping[str, ArrayLike], unit: str, path: Path) -> Path:
    """Time-synchronous averages (carrier, sun, each planet) over one revolution each."""
    n = max(len(averages), 1)
    fig = _figure(9.0, 1.6 * n + 0.6)
    for i, (name, values) in enumerate(averages.items()):
        ax = fig.add_subplot(n, 1, i + 1)
        y = np.asarray(values, dtype=float)
        ax.plot(np.arange(y.size) / max(y.size, 1), y, lw=0.7)
        ax.set_ylabel(f"{name}\n[{unit}]", fontsize=8)
        ax.grid(alpha=0.3)
    if fig.axes:
        fig.axes[-1].set_xlabel("revolution")
    return _save(fig, path)


def plot_indicators(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Indicator values against their thresholds, as a ratio (value / alarm threshold)."""
    fig = _figure(9.0, 0.3 * max(len(rows), 4) + 1.0)
    ax = fig.add_subplot()
    names = [str(r["indicator"]) for r in rows]
    ratio = [
        float(r["value"]) / float(r["threshold"]) if r.get("threshold") else np.nan for r in rows
    ]
    colours = [
        "tab:red"
        if r.get("severity") == "alarm"
        else "tab:orange"
        if r.get("severity") == "alert"
        else "tab:green"
        for r in rows
    ]
    ax.barh(names, ratio, color=colours)
    ax.axvline(1.0, color="k", lw=1.0)
    ax.set(xlabel="value / threshold", title="Indicators against thresholds")
    ax.tick_params(axis="y", labelsize=7)
    return _save(fig, path)


@dataclass
class RecordingPage:
    """Content of one recording's report page."""

    recording: str
    diagnosis: Mapping[str, Any]
    figures: list[tuple[str, Path]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def slug(text: str) -> str:
    """File-system-safe name for a recording path."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", Path(text).name).strip("_") or "recording"


def _findings_rows(diagnosis: Mapping[str, Any]) -> list[list[str]]:
    rows = []
    for f in diagnosis.get("findings", []):
        planet = "" if f.get("planet") is None else str(f["planet"])
        rows.append(
            [
                str(f.get("component", "")),
                planet,
                str(f.get("severity", "")),
                str(f.get("indicator", "")),
                _num(f.get("value")),
                _num(f.get("threshold")),
                _num(f.get("fault_order")),
            ]
        )
    return rows


def _num(value: Any) -> str:
    if value is None:
        return ""
    try:
        return f"{float(value):.4g}"
    except (TypeError, ValueError):
        return str(value)


FINDING_COLUMNS = [
    "component",
    "planet",
    "severity",
    "indicator",
    "value",
    "threshold",
    "fault order",
]


def render_markdown(page: RecordingPage) -> str:
    """The page as Markdown (figures referenced relative to the page)."""
    d = page.diagnosis
    op = d.get("operating", {})
    lines = [f"# {page.recording}", "", f"**Verdict: {d.get('verdict', '?')}**", ""]
    lines.append(
        f"Operating: shaft {op.get('shaft', '?')}, {_num(op.get('rpm_min'))}–"
        f"{_num(op.get('rpm_max'))} rpm, regime {op.get('regime', '?')}"
    )
    lines += ["", *[f"> {n}" for n in page.notes]] if page.notes else []
    rows = _findings_rows(d)
    lines += ["", "## Findings", ""]
    if rows:
        lines.append("| " + " | ".join(FINDING_COLUMNS) + " |")
        lines.append("|" + "---|" * len(FINDING_COLUMNS))
        lines += ["| " + " | ".join(r) + " |" for r in rows]
    else:
        lines.append("No finding.")
    for title, fig in page.figures:
        lines += ["", f"## {title}", "", f"![{title}]({fig.name})"]
    ind = d.get("indicators", {})
    if ind:
        lines += ["", "## Indicators", "", "| indicator | value |", "|---|---|"]
        lines += [f"| {k} | {_num(v)} |" for k, v in sorted(ind.items())]
    return "\n".join(lines) + "\n"


def render_html(page: RecordingPage) -> str:
    """The page as a standalone HTML document."""
    d = page.diagnosis
    esc = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{esc(page.recording)}</title>",
        "<style>body{font-family:sans-serif;max-width:60em;margin:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px}"
        ".alarm{color:#b00}.alert{color:#c60}.healthy{color:#070}</style></head><body>",
        f"<h1>{esc(page.recording)}</h1>",
        f"<p class='{esc(str(d.get('verdict', '')))}'><b>Verdict: "
        f"{esc(str(d.get('verdict', '?')))}</b></p>",
    ]
    parts += [f"<blockquote>{esc(n)}</blockquote>" for n in page.notes]
    rows = _findings_rows(d)
    parts.append("<h2>Findings</h2>")
    if rows:
        parts.append("<table><tr>" + "".join(f"<th>{c}</th>" for c in FINDING_COLUMNS) + "</tr>")
        parts += ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in rows]
        parts.append("</table>")
    else:
        parts.append("<p>No finding.</p>")
    for title, fig in page.figures:
        parts.append(f"<h2>{esc(title)}</h2><img src='{esc(fig.name)}' alt='{esc(title)}'>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_page(page: RecordingPage, folder: Path) -> tuple[Path, Path]:
    """Write ``<slug>.md`` and ``<slug>.html`` into ``folder``; returns both paths."""
    folder.mkdir(parents=True, exist_ok=True)
    name = slug(page.recording)
    md = folder / f"{name}.md"
    page_html = folder / f"{name}.html"
    md.write_text(render_markdown(page), encoding="utf-8")
    page_html.write_text(render_html(page), encoding="utf-8")
    return md, page_html


def write_tables(
    rows: Sequence[Mapping[str, Any]], folder: Path, stem: str = "indicators"
) -> tuple[Path, Path | None]:
    """Indicator rows (one per recording/window) as CSV and, when pyarrow exists, Parquet."""
    folder.mkdir(parents=True, exist_ok=True)
    frame = pd.DataFrame(list(rows))
    csv = folder / f"{stem}.csv"
    frame.to_csv(csv, index=False)
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return csv, None
    parquet = folder / f"{stem}.parquet"
    frame.to_parquet(parquet, index=False)
    return csv, parquet


def write_index(diagnoses: Sequence[Mapping[str, Any]], folder: Path) -> Path:
    """``index.md``: the verdict table of the batch, linking each recording's page."""
    lines = ["# epicycle diagnosis", "", "| recording | verdict | findings |", "|---|---|---|"]
    for d in diagnoses:
        rec = str(d.get("recording", ""))
        verdict = d.get("verdict", d.get("error", "error"))
        n = len(d.get("findings", []))
        lines.append(f"| [{rec}]({slug(rec)}.md) | {verdict} | {n} |")
    path = folder / "index.md"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    (folder / "diagnosis.json").write_text(json.dumps(list(diagnoses), indent=2) + "\n")
    return path
