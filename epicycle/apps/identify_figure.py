"""Stabilization diagram figure of ``epicycle identify --png`` (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

from epicycle.pipeline.modal import ModalResult


def draw_stabilization(result: ModalResult, band_hz: tuple[float, float], path: Path) -> None:
    """Poles per model order (stable: filled), selected modes and flagged harmonics.

    Parameters
    ----------
    result : ModalResult
        Output of the identification.
    band_hz : (float, float)
        Frequency axis limits, Hz.
    path : Path
        PNG to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5))
    d = result.diagram
    uns = [p for p in d if not p.stable]
    st = [p for p in d if p.stable]
    ax.scatter([p.frequency_hz for p in uns], [p.order for p in uns], s=6, c="0.7", label="pole")
    ax.scatter([p.frequency_hz for p in st], [p.order for p in st], s=10, c="C0", label="stable")
    for m in result.modes:
        ax.axvline(m.frequency_hz, color="C3", lw=1)
    for f in result.harmonics_hz:
        ax.axvline(f, color="C2", lw=1, ls="--")
    ax.set_xlim(*band_hz)
    ax.set_xlabel("frequency (Hz); red: modes, green dashed: harmonics")
    ax.set_ylabel("model order")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
