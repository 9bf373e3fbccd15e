"""The one module that talks to rerun: a thread draining an :class:`UpdateQueue`.

Timelines: ``time`` (duration, s), ``carrier_mrev`` (sequence) and ``window`` (sequence).
Large data is never static (static data is never dropped by rerun's memory limit); only the
order marks, axis ticks and state colours, a few hundred points, are. Sinks: ``save`` (an .rrd
file), ``connect`` (a viewer's gRPC URL, e.g. ``rerun+http://127.0.0.1:9876/proxy``) or
``serve`` (a gRPC server of our own on 127.0.0.1: ``GrpcServerSink``, since ``serve_grpc``
binds all interfaces; research/daemon-viewer.md §1.5).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import urllib.parse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from epicycle.apps.viewer.updates import (
    Bars,
    Curve,
    Event,
    MapImage,
    Marks,
    Series,
    Stamp,
    Stamps,
    State,
    Ticks,
    Update,
    UpdateQueue,
)

#: Colours of the event levels (alert amber, alarm red).
_LEVEL_COLOURS = {"INFO": (200, 200, 200), "WARN": (255, 176, 0), "ERROR": (220, 40, 40)}
#: Component states and their colours on the state lanes.
STATE_COLOURS = {
    "healthy": (40, 170, 80),
    "alert": (255, 176, 0),
    "alarm": (220, 40, 40),
    "sensor_fault": (150, 150, 150),
    "not_judged": (110, 110, 110),
}
#: Memory the gRPC server of ``--serve`` keeps for late viewers (oldest temporal data first).
SERVER_MEMORY_LIMIT = "256MiB"


def rerun_cli() -> str | None:
    """Path of the ``rerun`` CLI of this environment (beside the interpreter, else PATH)."""
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else shutil.which("rerun")


def web_viewer_url(grpc_url: str, web_port: int) -> str:
    """Browser URL of the web viewer on ``web_port`` showing ``grpc_url``."""
    query = urllib.parse.urlencode({"url": grpc_url})
    return f"http://127.0.0.1:{web_port}/?{query}"


@dataclass
class WebViewer:
    """rerun's web viewer served by its CLI on 127.0.0.1 (its own process group)."""

    process: subprocess.Popen[bytes]

    def stop(self) -> None:
        """Stop the CLI and the viewer binary it started."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()


def start_web_viewer(grpc_url: str, web_port: int) -> WebViewer:
    """Serve rerun's web viewer for ``grpc_url`` on 127.0.0.1:``web_port``.

    ``rr.serve_web_viewer`` binds all interfaces; the CLI's ``--serve-web --bind 127.0.0.1``
    with a URL hosts only the web page, on loopback (research/daemon-viewer.md §1.5).
    """
    from epicycle.errors import MissingDependencyError

    cli = rerun_cli()
    if cli is None:
        raise MissingDependencyError("rerun-sdk", "viewer", "the web viewer (its `rerun` CLI)")
    args = [cli, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web_port)]
    proc = subprocess.Popen(
        [*args, grpc_url],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    return WebViewer(proc)


def _tick_points(rr: Any, x: np.ndarray, y: np.ndarray, labels: tuple[str, ...]) -> Any:
    return rr.Points2D(
        np.column_stack([x, y]), labels=list(labels), show_labels=True, radii=0.5,
        colors=(230, 230, 230),
    )  # fmt: skip


def blueprint(averages: tuple[str, ...] = ()) -> Any:
    """One screen: maps on top, spectrum/averages/speed in the middle, trends/states/events.

    ``averages`` are the ``/tsa/<name>`` entities (carrier, planets, sun), one bar chart each.
    """
    import rerun.blueprint as rrb

    tsa = [rrb.BarChartView(origin=f"/tsa/{n}", name=f"{n} average (x: teeth)") for n in averages]
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin="/orders/rpm_map", name="Order × rpm (dB re max)"),
                rrb.Spatial2DView(origin="/orders/map", name="Order × time (dB re max)"),
                rrb.Spatial2DView(origin="/spectrogram", name="STFT spectrogram (Hz × time)"),
                column_shares=[2, 2, 1],
            ),
            rrb.Horizontal(
                rrb.Spatial2DView(origin="/orders/spectrum", name="Order spectrum (dB re max)"),
                *([rrb.Grid(*tsa, name="Averages")] if tsa else []),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="/speed", name="Speed (rpm) and quality"),
                    rrb.TimeSeriesView(origin="/waveform", name="Waveform (min/max)"),
                ),
                column_shares=[2, 2, 1] if tsa else [2, 1],
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/indicators", name="Indicators and limits"),
                rrb.Vertical(
                    rrb.StateTimelineView(origin="/state", name="Component states"),
                    rrb.TextLogView(origin="/events", name="Events"),
                    row_shares=[1, 2],
                ),
                column_shares=[3, 2],
            ),
            row_shares=[3, 2, 2],
        ),
        rrb.TimePanel(timeline="time"),
        collapse_panels=True,
    )


class RerunSink:
    """Drains ``queue`` into one rerun recording on a background thread.

    Parameters
    ----------
    queue : UpdateQueue
        Updates from the producer.
    save : Path, optional
        Write an .rrd file.
    connect : str, optional
        gRPC URL of a running viewer.
    serve : int, optional
        Host a gRPC server on 127.0.0.1 at this port (``GrpcServerSink``; never all
        interfaces) that viewers connect to.
    recording_id : str, optional
        Recording id (default: a new one).
    averages : tuple of str
        Names of the ``/tsa/<name>`` averages the blueprint lays out.
    """

    def __init__(
        self,
        queue: UpdateQueue,
        *,
        save: Path | None = None,
        connect: str | None = None,
        serve: int | None = None,
        recording_id: str | None = None,
        averages: tuple[str, ...] = (),
    ) -> None:
        import rerun as rr

        if sum(x is not None for x in (save, connect, serve)) != 1:
            raise ValueError("exactly one of save, connect or serve")
        self.queue = queue
        self.logged = 0
        self.error: BaseException | None = None
        self.url: str | None = connect
        self._rr = rr
        self._configured: set[str] = set()
        self._indexes: tuple[Stamps, list[Any]] | None = None
        self._rec = rr.RecordingStream("epicycle", recording_id=recording_id)
        bp = blueprint(averages)
        if save is not None:
            self._rec.save(str(save), default_blueprint=bp)
        elif connect is not None:
            self._rec.connect_grpc(connect, default_blueprint=bp)
        else:
            assert serve is not None
            server = rr.GrpcServerSink(
                bind_ip="127.0.0.1", port=serve, server_memory_limit=SERVER_MEMORY_LIMIT
            )
            self.url = server.uri
            self._rec.set_sinks(server, default_blueprint=bp)
        self._thread = threading.Thread(target=self._run, name="rerun-sink", daemon=True)
        self._thread.start()

    def close(self, timeout_s: float | None = None) -> bool:
        """Close the queue, wait for the thread to drain it, flush the recording.

        Parameters
        ----------
        timeout_s : float, optional
            Longest wait for the drain and the flush, s (a live viewer that went away must not
            hold the producer); ``None`` waits until everything is written (``--save``).

        Returns
        -------
        bool
            True when every queued update was logged and flushed in time.
        """
        self.queue.close()
        self._thread.join(timeout_s)
        drained = not self._thread.is_alive()
        if not drained:
            # rerun's flush waits on its full batcher channel whatever its timeout: leave the
            # blocked thread (a daemon) and whatever it holds to the process exit
            return False
        try:
            self._rec.flush(timeout_sec=1e38 if timeout_s is None else timeout_s)
        except RuntimeError:  # rerun: "Flush timed out - not all log messages were sent"
            drained = False
        if drained:
            self._rec.disconnect()
        if self.error is not None:
            raise self.error
        return drained

    def _run(self) -> None:
        try:
            while (item := self.queue.get()) is not None:
                self._log(item)
                self.logged += 1
        except BaseException as exc:  # reported by close(); the producer must not hang
            self.error = exc
            while self.queue.get() is not None:
                pass

    def _stamp(self, s: Stamp) -> None:
        rec = self._rec
        rec.reset_time()
        rec.set_time("time", duration=s.time_s)
        rec.set_time("carrier_mrev", sequence=s.carrier_mrev)
        if s.window is not None:
            rec.set_time("window", sequence=s.window)

    def _log(self, u: Update) -> None:
        rec = self._rec
        if isinstance(u, Series):
            self._columns(u)
            return
        stamp = getattr(u, "stamp", None)
        if stamp is not None:
            self._stamp(stamp)
        if isinstance(u, State) and u.path not in self._configured:
            self._configured.add(u.path)
            colours = _state_configuration(self._rr)
            rec.log(u.path, colours, static=True)
        rec.log(u.path, self._archetype(u), static=stamp is None)
        if isinstance(u, MapImage) and u.row_ticks is not None:
            rows, labels = u.row_ticks
            # left of the image, outside it
            x = np.full(rows.shape, -0.06 * u.depth.shape[1])
            rec.log(u.path + "/rows", _tick_points(self._rr, x, rows, labels))

    def _archetype(self, u: Update) -> Any:
        rr = self._rr
        if isinstance(u, MapImage):
            # depth_range is in raw image values (not metres): the whole code range, so the
            # colour map spans exactly the fixed 60 dB (seen in the web viewer: a range in
            # metres saturated everything above the floor)
            top = float(np.iinfo(u.depth.dtype).max)
            return rr.DepthImage(u.depth, meter=u.meter, colormap="viridis", depth_range=[0.0, top])
        if isinstance(u, Ticks):
            return _tick_points(rr, u.x, u.y, u.labels)
        if isinstance(u, Bars):
            return rr.BarChart(u.values, abscissa=u.abscissa)
        if isinstance(u, State):
            return rr.StateChange(state=u.state)
        if isinstance(u, Curve):
            return rr.LineStrips2D([np.column_stack([u.x, u.y])])
        if isinstance(u, Marks):
            strips = [[[x, u.y0], [x, u.y1]] for x in u.x]
            return rr.LineStrips2D(strips, labels=list(u.labels), show_labels=True)
        assert isinstance(u, Event)
        return rr.TextLog(u.text, level=u.level, color=_LEVEL_COLOURS[u.level])

    def _columns(self, u: Series) -> None:
        rr = self._rr
        st = u.stamps
        if self._indexes is None or self._indexes[0] is not st:
            # series sent together share their stamps (a waveform's min and max): built once
            indexes = [
                rr.TimeColumn("time", duration=st.time_s),
                rr.TimeColumn("carrier_mrev", sequence=st.carrier_mrev),
            ]
            if st.window is not None:
                indexes.append(rr.TimeColumn("window", sequence=st.window))
            self._indexes = (st, indexes)
        self._rec.send_columns(
            u.path, indexes=self._indexes[1], columns=rr.Scalars.columns(scalars=u.values)
        )


def _state_configuration(rr: Any) -> Any:
    """The static colours and labels of every state lane (:data:`STATE_COLOURS`)."""
    return rr.StateConfiguration(
        values=list(STATE_COLOURS),
        labels=list(STATE_COLOURS),
        colors=list(STATE_COLOURS.values()),
    )
