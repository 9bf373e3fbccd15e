"""Figures of one recording's report page, computed with the same pipeline as the diagnosis.

Speed profile, order spectrum with the kinematic orders marked (GMF harmonics, the dominant
ring-sensor lines of the planet summation, and the sun / planet / ring fault sidebands around
them — docs/spec.md §2), order map (order × rpm), the carrier TSA with the separated planet and sun
averages (McFadden 1991), and the findings against their thresholds.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from epicycle.apps import report
from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.errors import EpicycleError
from epicycle.kinematics import GearTrain, dominant_lines, ring_sensor_lines

log = logging.getLogger(__name__)

#: Fault sidebands marked on each side of a dominant line.
SIDEBANDS = 2


def fault_marks(train: GearTrain, shaft: str, harmonics: int = 3) -> dict[str, list[float]]:
    """Orders of ``shaft`` to mark: GMF harmonics, dominant lines and fault sidebands."""
    orders = train.orders(shaft)
    gmf = orders["gmf"]
    if gmf is None:
        return {}
    carrier = abs(train.ratio("carrier", shaft) - train.ratio("ring", shaft))
    dominant = [
        ln.carrier_order * carrier
        for ln in dominant_lines(ring_sensor_lines(train.stage, harmonics))
    ]
    marks: dict[str, list[float]] = {
        "GMF harmonics": [h * gmf for h in range(1, harmonics + 1)],
        "dominant ring-sensor lines": dominant,
    }
    for fault in ("sun", "planet", "ring"):
        step = orders[fault]
        if step:
            marks[f"{fault} fault sidebands"] = [
                d + k * step for d in dominant for k in range(-SIDEBANDS, SIDEBANDS + 1) if k
            ]
    return marks


def write_recording_report(
    rec: Recording,
    cfg: GearboxConfig,
    diagnosis: Mapping[str, Any],
    folder: Path,
    defaults_used: bool = False,
) -> tuple[Path, Path]:
    """Figures and the Markdown/HTML page of one recording into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = report.slug(str(diagnosis.get("recording", rec.source)))
    notes = []
    if defaults_used:
        notes.append(
            "The config has no [lpm]: the default model (the study's bench scaled to "
            "these tooth counts) set the baseline."
        )
    figures: list[tuple[str, Path]] = []
    try:
        if cfg.gearbox is None:
            figures += _generic_figures(rec, cfg, folder, stem)
        else:
            figures += _gearbox_figures(rec, cfg, folder, stem, diagnosis_angle_deg(diagnosis))
    except EpicycleError as err:
        notes.append(f"Some figures could not be drawn: {err}")
        log.warning("%s: figures incomplete: %s", rec.source, err)
    findings = list(diagnosis.get("findings", []))
    if findings:
        figures.append(
            (
                "Indicators against thresholds",
                report.plot_indicators(findings, folder / f"{stem}_indicators.png"),
            )
        )
    page = report.RecordingPage(
        str(diagnosis.get("recording", rec.source)), diagnosis, figures, notes
    )
    return report.write_page(page, folder)


def _gearbox_figures(
    rec: Recording,
    cfg: GearboxConfig,
    folder: Path,
    stem: str,
    judged_angle_deg: float | None,
) -> list[tuple[str, Path]]:
    from epicycle.apps.orders import analyse_orders

    result = analyse_orders(rec, cfg)
    prof = result.profile
    train = GearTrain.from_config(cfg)
    t = np.linspace(prof.t_start_s, prof.t_end_s, 2000)
    unit = rec[result.channel].unit
    out = [
        (
            "Speed profile",
            report.plot_speed(t, prof.rpm_at(t), prof.shaft, folder / f"{stem}_speed.png"),
        ),
        (
            "Order spectrum",
            report.plot_order_spectrum(
                result.spectrum.orders,
                result.spectrum.amplitude,
                prof.shaft,
                unit,
                fault_marks(train, prof.shaft),
                folder / f"{stem}_orders.png",
            ),
        ),
    ]
    if result.order_map is not None:
        omap = result.order_map
        span = float(np.ptp(omap.rpm))
        if span > 0 and omap.rpm.size > 8:
            omap = omap.binned(span / 40)
        out.append(
            (
                "Order map",
                report.plot_order_map(
                    omap.orders,
                    omap.rpm,
                    omap.amplitude,
                    prof.shaft,
                    folder / f"{stem}_ordermap.png",
                ),
            )
        )
    averages = _averages(rec, cfg, result.channel, prof, judged_angle_deg)
    if averages:
        out.append(
            (
                "Synchronous averages (carrier, planets, sun)",
                report.plot_averages(averages, unit, folder / f"{stem}_averages.png"),
            )
        )
    return out


def diagnosis_angle_deg(diagnosis: Mapping[str, Any]) -> float | None:
    """The sensor angle the diagnosis separated the planets with (its indicator table), degrees.

    Parameters
    ----------
    diagnosis : Mapping
        The Diagnosis JSON of the recording.

    Returns
    -------
    float or None
        ``indicators["sensor_angle_deg"]`` when finite, else ``None``.
    """
    value = diagnosis.get("indicators", {}).get("sensor_angle_deg")
    return float(value) if value is not None and np.isfinite(value) else None


def _averages(
    rec: Recording, cfg: GearboxConfig, channel: str, prof: Any, judged_angle_deg: float | None
) -> dict[str, np.ndarray]:
    """Carrier, planet and sun averages, separated at the angle the diagnosis used."""
    from epicycle.pipeline.indicator_table import separation_angle_deg
    from epicycle.pipeline.resample import order_track
    from epicycle.pipeline.tsa import averages as tsa

    train = GearTrain.from_config(cfg)
    stage = train.stage
    m = tsa.mesh_per_carrier_rev(stage)
    sig = order_track(
        rec,
        prof,
        channel=channel,
        shaft="carrier",
        samples_per_rev=16 * m,
        max_order=6.0 * m,
        train=train,
    )
    if sig.n_revs < 2:
        return {}
    carrier = tsa.carrier_tsa(sig, stage)
    out = {"carrier TSA": carrier.samples}
    angle = judged_angle_deg
    if angle is None:
        configured = [s.angle_deg for s in cfg.sensors if s.channel == channel]
        phase = tsa.planet_pass_phase(carrier, stage)
        angle = separation_angle_deg(phase, configured[0] if configured else None)
    planets, sun = tsa.separate(sig, stage, angle)
    out.update({f"planet {i + 1}": p.samples for i, p in enumerate(planets)})
    out["sun"] = sun.samples
    return out


def _generic_figures(
    rec: Recording, cfg: GearboxConfig, folder: Path, stem: str
) -> list[tuple[str, Path]]:
    """Amplitude spectrum of the first configured sensor (no kinematics in generic mode)."""
    name = next((s.channel for s in cfg.sensors if s.channel in rec), None)
    if name is None:
        return []
    ch = rec[name]
    x = ch.samples[ch.valid_mask()]
    n = 1 << int(np.log2(max(min(x.size, 1 << 16), 16)))
    spec = 2 * np.abs(np.fft.rfft(x[:n] * np.hanning(n))) / (0.5 * n)
    freq = np.fft.rfftfreq(n, 1 / ch.fs_hz)
    return [
        (
            "Amplitude spectrum",
            report.plot_order_spectrum(
                freq, spec, "Hz", ch.unit, {}, folder / f"{stem}_spectrum.png"
            ),
        )
    ]
