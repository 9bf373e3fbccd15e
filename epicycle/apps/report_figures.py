"""Figures of one recording's report page, drawn from what the diagnosis judged.

The diagnosis carries its intermediate results (:class:`epicycle.pipeline.trace.IndicatorTrace`):
the speed profile, the carrier-angle order track of the judged channel and the averages of each
window with the sensor angle the planets were separated at. The figures are drawn from those
arrays; nothing is order-tracked or separated again. Speed profile; order spectrum (carrier
orders, of the judged track) — the frame-mean raw spectrum beside the synchronous average's,
with zooms on the dominant ring-sensor line of each mesh harmonic and the sun / planet / ring
fault sidebands around it labelled (docs/spec.md §2); order map (order × rpm, dB re max, the mesh
lines labelled); the carrier TSA with the planet passes and the separated planet and sun
averages against their teeth (McFadden 1991); the findings against their thresholds. The
drawing convention is :mod:`epicycle.apps.plot_convention`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epicycle.apps import plot_convention as pc
from epicycle.apps import report
from epicycle.config import GearboxConfig
from epicycle.core import Recording
from epicycle.errors import EpicycleError, SignalError
from epicycle.kinematics import GearTrain, dominant_lines, ring_sensor_lines
from epicycle.pipeline.spectra import OrderMap
from epicycle.pipeline.trace import IndicatorTrace, JudgedAverages

if TYPE_CHECKING:
    from epicycle.apps.orders import OrdersResult

log = logging.getLogger(__name__)


def write_recording_report(
    rec: Recording,
    cfg: GearboxConfig,
    diagnosis: Mapping[str, Any],
    folder: Path,
    defaults_used: bool = False,
    trace: IndicatorTrace | None = None,
) -> tuple[Path, Path]:
    """Figures and the Markdown/HTML page of one recording into ``folder``.

    Parameters
    ----------
    rec : Recording
        The recording (generic mode: its spectrum is drawn).
    cfg : GearboxConfig
        Its configuration.
    diagnosis : Mapping
        Its Diagnosis JSON.
    folder : Path
        Output folder (created).
    defaults_used : bool
        Whether the default LPM set the baseline (a note on the page).
    trace : IndicatorTrace, optional
        The diagnosis's intermediate results (``Diagnosis.trace``); the gearbox figures are
        drawn from them, and are left out (with a note) without them.

    Returns
    -------
    tuple of Path
        The Markdown and HTML pages.
    """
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
            figures += _gearbox_figures(rec, cfg, folder, stem, trace)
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


def judged_orders(trace: IndicatorTrace, train: GearTrain) -> OrdersResult:
    """Order spectrum and order map of the judged carrier-angle track (carrier orders).

    Parameters
    ----------
    trace : IndicatorTrace
        The diagnosis's intermediate results (a planetary table).
    train : GearTrain
        The gear train (the highest order drawn: 3 × GMF + 10, within the track's band).

    Returns
    -------
    OrdersResult
        Profile, channel, spectrum, map and signal of the longest judged stretch.
    """
    from epicycle.apps.orders import OrdersResult, default_max_order
    from epicycle.pipeline.spectra import order_map, order_spectrum

    sig, prof = trace.longest_track(), trace.profile
    if sig is None or prof is None:
        raise SignalError("the diagnosis kept no order track (no planetary indicator table)")
    top = min(default_max_order(train, "carrier"), 0.45 * sig.samples_per_rev)
    spectrum = order_spectrum(sig, max_order=top)
    revs = max(1, min(16, sig.n_revs // 8))
    omap = order_map(sig, revs_per_frame=revs, max_order=top) if sig.n_revs >= revs else None
    return OrdersResult(prof, trace.channel, spectrum, omap, sig)


def _gearbox_figures(
    rec: Recording,
    cfg: GearboxConfig,
    folder: Path,
    stem: str,
    trace: IndicatorTrace | None,
) -> list[tuple[str, Path]]:
    if trace is None:
        raise SignalError("no intermediate results of the diagnosis were given to draw")
    train = GearTrain.from_config(cfg)
    result = judged_orders(trace, train)
    prof = result.profile
    t = np.linspace(prof.t_start_s, prof.t_end_s, 2000)
    unit = rec[result.channel].unit
    top = float(result.spectrum.orders[-1])
    shaft = "carrier"  # the judged track is sampled in carrier angle
    marks = pc.kinematic_marks(train, shaft, top)
    out = [
        (
            "Speed profile",
            report.plot_speed(t, prof.rpm_at(t), prof.shaft, folder / f"{stem}_speed.png"),
        )
    ]
    view = spectrum_view(result)
    if view is not None:
        out.append(
            (
                "Order spectrum: raw and synchronous, zoomed around the mesh harmonics",
                report.plot_synchronous_spectrum(
                    view,
                    shaft,
                    unit,
                    marks,
                    mesh_zooms(train, shaft, top),
                    folder / f"{stem}_orders.png",
                ),
            )
        )
    if result.order_map is not None:
        omap = display_order_map(result.order_map)
        by_time = not varies_in_speed(omap)
        out.append(
            (
                "Order map",
                report.plot_order_map(
                    omap.orders,
                    omap.time_s if by_time else omap.rpm,
                    omap.amplitude,
                    shaft,
                    folder / f"{stem}_ordermap.png",
                    marks,
                    "time [s]" if by_time else None,
                ),
            )
        )
    averages = judged_averages(trace, train)
    if averages:
        out.append(
            (
                "Synchronous averages (carrier, planets, sun)",
                report.plot_averages(averages, unit, folder / f"{stem}_averages.png"),
            )
        )
    return out


#: Rows of the order map of a run-up (rpm bins).
MAP_RPM_ROWS = 40
#: Mesh harmonics zoomed in the order-spectrum figure.
ZOOM_HARMONICS = 3


#: Relative speed span below which a map is drawn against time (stationary operation).
STATIONARY_SPAN = 0.05


def varies_in_speed(omap: OrderMap) -> bool:
    """Whether the frames span more than :data:`STATIONARY_SPAN` of their mean speed."""
    mean = float(np.mean(np.abs(omap.rpm))) if omap.rpm.size else 0.0
    return mean > 0 and float(np.ptp(omap.rpm)) > STATIONARY_SPAN * mean


def display_order_map(omap: OrderMap) -> OrderMap:
    """The map as drawn: a run-up's frames RMS-averaged in :data:`MAP_RPM_ROWS` rpm bins.

    Averaging the frames of one speed bin (power mean) steadies the noise floor so that a
    line one order bin wide stands out as a line (Brandt 2011, *Noise and Vibration
    Analysis*, §12). Stationary maps keep their frames (drawn against time).
    """
    if varies_in_speed(omap) and omap.rpm.size > 8:
        return omap.binned(float(np.ptp(omap.rpm)) / MAP_RPM_ROWS)
    return omap


def spectrum_view(result: Any) -> report.SpectrumView | None:
    """Raw (frame-mean), synchronous-average and fine spectra of an ``OrdersResult``."""
    from epicycle.pipeline.tsa import averages as tsa

    sig, omap = result.signal, result.order_map
    if sig is None or omap is None or sig.n_revs < 2:
        return None
    top = float(result.spectrum.orders[-1])
    raw = np.sqrt(np.mean(omap.amplitude**2, axis=0))
    avg = tsa.synchronous_average(sig).samples
    coeffs = np.fft.rfft(avg) / avg.size
    orders = np.arange(coeffs.size, dtype=np.float64)
    amp = 2.0 * np.abs(coeffs)
    keep = (orders <= top) & (orders > 0)
    return report.SpectrumView(
        raw=(omap.orders, raw),
        synchronous=(orders[keep], amp[keep]),
        fine=(result.spectrum.orders, result.spectrum.amplitude),
        revolutions=int(sig.n_revs),
    )


def mesh_zooms(
    train: GearTrain, shaft: str, max_order: float
) -> list[tuple[float, float, list[pc.OrderMark]]]:
    """Zooms on the dominant ring-sensor line of each mesh harmonic, fault sidebands labelled."""
    half = pc.zoom_span(train, shaft)
    carrier = abs(train.ratio("carrier", shaft) - train.ratio("ring", shaft))
    marks = pc.kinematic_marks(train, shaft, max_order)
    out = []
    for line in dominant_lines(ring_sensor_lines(train.stage, ZOOM_HARMONICS)):
        centre = line.carrier_order * carrier
        if centre > max_order:
            break
        labels = [m for m in marks if abs(m.order - centre) <= half]
        out.append((centre, half, labels + pc.sideband_marks(train, shaft, centre, half)))
    return out


def judged_averages(trace: IndicatorTrace, train: GearTrain) -> list[report.AverageTrace]:
    """Carrier TSA, planet and sun averages of the judged window averaged over most revolutions.

    The arrays are the ones the indicator row was computed from, the planet passes marked at
    the sensor angle the planets were separated at.
    """
    win = trace.longest_window()
    return [] if win is None else average_traces(win, train)


def average_traces(win: JudgedAverages, train: GearTrain) -> list[report.AverageTrace]:
    """Carrier TSA, planet and sun averages of one judged window, as drawn.

    The planet passes are marked on the carrier TSA at the sensor angle the planets were
    separated at (McFadden 1991).
    """
    from epicycle.pipeline.tsa import averages as tsa

    passes = tuple(float(p) for p in tsa.pass_angles_rev(train.stage, win.sensor_angle_deg))
    car = win.carrier
    out = [report.AverageTrace("carrier TSA", car.samples, car.teeth, passes)]
    out += [
        report.AverageTrace(f"planet {i + 1}", p.samples, p.teeth)
        for i, p in enumerate(win.planets)
    ]
    out.append(report.AverageTrace("sun", win.sun.samples, win.sun.teeth))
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
