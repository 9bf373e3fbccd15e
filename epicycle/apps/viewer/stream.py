"""Live views of streams: ``epicycle view URI`` and the viewer of ``epicycle monitor --view``.

:func:`start_live_view` builds the chain consumer queue → :class:`~.live.LiveConsumer` thread
→ bounded :class:`~.updates.UpdateQueue` → :class:`~.rerun_sink.RerunSink` thread. The daemon
hands its :class:`~epicycle.apps.monitor.hooks.DropQueue` to its consumers; ``view URI`` runs
the daemon's own :class:`~epicycle.apps.monitor.processing.Processor` on the stream sources of
:func:`epicycle.acquisition.open_stream` and feeds the same queue, so both show the same
view. A live viewer is best effort (drops counted); a saved stream waits instead, so the
file is complete.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from epicycle.apps.monitor.hooks import DropQueue
from epicycle.apps.viewer.rerun_sink import RerunSink
from epicycle.apps.viewer.updates import UpdateQueue
from epicycle.config import GearboxConfig
from epicycle.errors import ConfigError
from epicycle.kinematics import GearTrain
from epicycle.rules.ruleset import RuleSet

if TYPE_CHECKING:
    from epicycle.apps.viewer.live import LiveConsumer, LiveView

#: Items the viewer's consumer queue holds (blocks and windows) before it drops the oldest.
CONSUMER_ITEMS = 256
#: Longest wait for a live viewer at the end, s (an absent one must not hold the exit).
CLOSE_TIMEOUT_S = 2.0


def average_names(cfg: GearboxConfig) -> tuple[str, ...]:
    """``/tsa/<name>`` entities of a configuration: carrier, each planet, sun."""
    if cfg.gearbox is None:
        return ()
    n = GearTrain.from_config(cfg).stage.n_planets
    return ("carrier", *(f"planet{i}" for i in range(1, n + 1)), "sun")


@dataclass
class LiveSession:
    """A running live view: feed :attr:`queue`, then :meth:`close`."""

    queue: DropQueue
    view: LiveView
    consumer: LiveConsumer
    sink: RerunSink
    lossless: bool

    def offer(self, item: tuple[Any, ...]) -> None:
        """Hand an item to the view; a saved view waits for room instead of dropping."""
        while self.lossless and len(self.queue) >= self.queue.maxsize:
            if not self.consumer.is_alive():
                break
            time.sleep(0.002)
        self.queue.offer(item)

    def offer_step(self, block: Any, step: Any) -> None:
        """A processing step as the daemon offers it: the block, each window with the step's
        events, or the events alone when no window closed.
        """
        from epicycle.apps.monitor.daemon import consumer_items

        for item in consumer_items(step, block):
            self.offer(item)

    def close(self, timeout_s: float | None = CLOSE_TIMEOUT_S) -> bool:
        """Stop the consumer (it draws the last snapshot), then the sink; True if delivered."""
        self.queue.close()
        self.consumer.join(None if self.lossless else 60.0)
        delivered = self.sink.close(None if self.lossless else timeout_s)
        if self.consumer.error is not None:
            raise self.consumer.error
        return delivered

    def summary(self) -> str:
        """What was sent and what was dropped where."""
        c = self.view.counts
        out = self.sink.queue.drops
        return (
            f"{c.blocks} blocks, {c.windows} windows, {c.events} events, "
            f"{c.map_updates} map updates, {c.averages} averages ({c.ticks} snapshots, "
            f"{c.busy_s:.1f} s of analysis); "
            f"dropped {self.queue.dropped} consumer items, {out.heavy} superseded images, "
            f"{out.light} light updates"
        )


def start_live_view(
    cfg: GearboxConfig,
    *,
    save: Path | None = None,
    connect: str | None = None,
    serve: int | None = None,
    budget_bytes: int | None = None,
    maxsize: int = CONSUMER_ITEMS,
) -> LiveSession:
    """Start the consumer and rerun threads of a live view.

    Parameters
    ----------
    cfg : GearboxConfig
        Configuration of the machine.
    save, connect, serve : Path, str or int, optional
        Exactly one: an .rrd file (ticks on the stream's clock, nothing dropped), a viewer's
        gRPC URL, or a loopback port to serve.
    budget_bytes : int, optional
        Size budget of the images of a saved view, bytes.
    maxsize : int
        Capacity of the consumer queue, items.
    """
    lossless = save is not None
    updates = UpdateQueue(lossless=lossless)
    # the sink first: a viewer hears from us before the analysis modules are even imported
    sink = RerunSink(updates, save=save, connect=connect, serve=serve, averages=average_names(cfg))
    from epicycle.apps.viewer.live import LiveConsumer, LiveView

    view = LiveView(
        cfg, updates, stream_clock=lossless, budget_bytes=budget_bytes if lossless else None
    )
    queue = DropQueue("viewer", maxsize)
    consumer = LiveConsumer(queue, view)
    consumer.start()
    return LiveSession(queue, view, consumer, sink, lossless)


def _judge(rules: RuleSet, baseline: Any | None) -> Any:
    from epicycle.rules.stream_judge import StreamJudge

    if baseline is None:
        # without a baseline nothing is judged: the view shows indicators and system events
        off = tuple(r.model_copy(update={"enabled": False}) for r in rules.rules)
        rules = rules.model_copy(update={"rules": off})
    return StreamJudge(rules, baseline)


def view_stream(
    uri: str,
    cfg: GearboxConfig,
    *,
    baseline: Any | None,
    rules: RuleSet,
    save: Path | None = None,
    connect: str | None = None,
    serve: int | None = None,
    budget_bytes: int | None = None,
    on_sent: Callable[[Any], None] | None = None,
    window_revs: int | None = None,
    session: LiveSession | None = None,
) -> LiveSession:
    """Run a stream through the daemon's processing into a live view; returns it closed.

    Parameters
    ----------
    uri : str
        Stream URI (``replay://FILE?rate=R``, ``mcap://FILE``, ``can://…``).
    cfg : GearboxConfig
        Configuration (needs a gearbox, as the daemon).
    baseline : Baseline, optional
        Healthy baseline: windows are judged and their events shown.
    rules : RuleSet
        Decision rules.
    save, connect, serve : Path, str or int, optional
        Where the view goes (:func:`start_live_view`).
    budget_bytes : int, optional
        Size budget of a saved view's images, bytes.
    on_sent : callable, optional
        Called with the sink when the stream has ended (``--serve`` waits there).
    window_revs : int, optional
        Carrier revolutions per window (default: the baseline's, else whole planet hunting
        periods, as the monitor).
    session : LiveSession, optional
        A live view already started (:func:`start_live_view`; then ``save``, ``connect``,
        ``serve`` and ``budget_bytes`` are its own).
    """
    if cfg.gearbox is None:
        raise ConfigError("gearbox", "a stream view needs a [gearbox] section (as the monitor)")
    if session is None:
        session = start_live_view(
            cfg, save=save, connect=connect, serve=serve, budget_bytes=budget_bytes
        )
    session.view.use_levels(baseline, rules)
    from epicycle.acquisition import open_stream
    from epicycle.apps.monitor.daemon import source_identity
    from epicycle.apps.monitor.processing import Processor, ProcessorSettings
    from epicycle.pipeline.streaming import StreamSettings
    from epicycle.pipeline.tsa.windows import default_window_revs

    revs = window_revs
    if revs is None and baseline is not None:
        revs = dict(baseline.extractor).get("window_revs")
    settings = ProcessorSettings(StreamSettings(int(revs or default_window_revs(cfg))))
    try:
        proc = Processor(cfg, _judge(rules, baseline), settings, "view", source_identity(uri))
        session.offer_step(None, _start(proc, uri))
        with open_stream(uri, config=cfg) as source:
            for position, block in enumerate(source):
                session.offer_step(block, proc.push(block, position))
        session.offer_step(None, proc.finish())
        if on_sent is not None:
            session.queue.close()
            session.consumer.join()
            on_sent(session.sink)
    finally:
        session.close()
    return session


def _start(proc: Any, uri: str) -> Any:
    from epicycle.apps.monitor.processing import Step

    return Step(events=[proc.system("view_start", 0, {"source": uri})])
