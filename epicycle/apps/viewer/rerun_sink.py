"""The one module that talks to rerun: a thread draining an :class:`UpdateQueue`.

Timelines: ``time`` (duration, s), ``carrier_mrev`` (sequence) and ``window`` (sequence).
Large data is never static (static data is never dropped by rerun's memory limit); only the
order marks, a few hundred points, are. Sinks: ``save`` (an .rrd file) or ``connect`` (a
viewer's gRPC URL, e.g. ``rerun+http://127.0.0.1:9876/proxy``).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np

from epicycle.apps.viewer.updates import (
    Curve,
    Event,
    MapImage,
    Marks,
    Series,
    Stamp,
    Update,
    UpdateQueue,
)

#: Colours of the event levels (alert amber, alarm red).
_LEVEL_COLOURS = {"INFO": (200, 200, 200), "WARN": (255, 176, 0), "ERROR": (220, 40, 40)}


def _blueprint() -> Any:
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="/orders/map", name="Order map (dB re max, order →)"),
                rrb.Spatial2DView(origin="/orders/spectrum", name="Order spectrum (dB)"),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/speed", name="Speed (rpm) and quality"),
                rrb.TimeSeriesView(origin="/indicators", name="Indicators"),
                rrb.TextLogView(origin="/events", name="Events"),
                row_shares=[1, 2, 1],
            ),
            column_shares=[3, 2],
        ),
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
    recording_id : str, optional
        Recording id (default: a new one).
    """

    def __init__(
        self,
        queue: UpdateQueue,
        *,
        save: Path | None = None,
        connect: str | None = None,
        recording_id: str | None = None,
    ) -> None:
        import rerun as rr

        if (save is None) == (connect is None):
            raise ValueError("exactly one of save or connect")
        self.queue = queue
        self.logged = 0
        self.error: BaseException | None = None
        self._rr = rr
        self._rec = rr.RecordingStream("epicycle", recording_id=recording_id)
        bp = _blueprint()
        if save is not None:
            self._rec.save(str(save), default_blueprint=bp)
        else:
            self._rec.connect_grpc(connect, default_blueprint=bp)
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
        rr = self._rr
        rec = self._rec
        if isinstance(u, MapImage):
            self._stamp(u.stamp)
            top = float(np.iinfo(np.uint16).max)
            rec.log(
                u.path,
                rr.DepthImage(
                    u.depth,
                    meter=u.meter,
                    colormap="viridis",
                    depth_range=[0.0, top / u.meter],
                ),
            )
        elif isinstance(u, Curve):
            self._stamp(u.stamp)
            rec.log(u.path, rr.LineStrips2D([np.column_stack([u.x, u.y])]))
        elif isinstance(u, Marks):
            strips = [[[x, u.y0], [x, u.y1]] for x in u.x]
            rec.log(
                u.path,
                rr.LineStrips2D(strips, labels=list(u.labels), show_labels=True),
                static=True,
            )
        elif isinstance(u, Series):
            indexes = [
                rr.TimeColumn("time", duration=[s.time_s for s in u.stamps]),
                rr.TimeColumn("carrier_mrev", sequence=[s.carrier_mrev for s in u.stamps]),
            ]
            if all(s.window is not None for s in u.stamps):
                indexes.append(rr.TimeColumn("window", sequence=[s.window for s in u.stamps]))
            rec.send_columns(u.path, indexes=indexes, columns=rr.Scalars.columns(scalars=u.values))
        elif isinstance(u, Event):
            self._stamp(u.stamp)
            rec.log(u.path, rr.TextLog(u.text, level=u.level, color=_LEVEL_COLOURS[u.level]))
