"""``epicycle monitor``: wiring of source → processing → store, publishers, recorder, HTTP.

Threads joined by bounded queues (research/daemon-viewer.md §5.1): the source thread
(:mod:`.source`), processing in the calling thread (:mod:`.processing`; signals arrive
here), and the store thread, which commits each window's events with the checkpoint in one
SQLite transaction (:mod:`.store`) *before* waking the publishers (:mod:`.publish`). The
recorder and any viewer are consumers behind drop-counting queues (:mod:`.hooks`) and can
never block processing. A finite source ends the run: drain, persist, exit 0; SIGTERM/SIGINT
stop the source, process what was queued, persist and exit 0 without flushing the partial
window, so a restart on the same database and source resumes exactly.
"""

from __future__ import annotations

import collections
import logging
import queue
import signal
import threading
import time
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from epicycle import __version__
from epicycle.apps.monitor import store
from epicycle.apps.monitor.events import Event, file_hash
from epicycle.apps.monitor.hooks import DropQueue
from epicycle.apps.monitor.http import HttpServer, Metrics, health_doc
from epicycle.apps.monitor.operator import Change
from epicycle.apps.monitor.ops import rss_bytes, sd_notify, watchdog_interval_s
from epicycle.apps.monitor.processing import Processor, ProcessorSettings, Step
from epicycle.apps.monitor.publish import JsonlPublisher, MqttPublisher, Publisher
from epicycle.apps.monitor.recorder import Recorder, RecordSettings
from epicycle.apps.monitor.source import Item, SourceReader, is_live
from epicycle.errors import EpicycleError

log = logging.getLogger("epicycle.monitor")

RAISED = ("alert_raised", "alarm_raised")


@dataclass
class MonitorOptions:
    """Everything ``epicycle monitor`` is told (CLI flags; see the README section)."""

    source: str
    config: Path
    events: Path
    baseline: Path | None = None
    rules: Path | None = None
    record: RecordSettings | None = None
    http: str | None = None
    mqtt: str | None = None
    machine: str = "gearbox"
    jsonl: Path | None = None
    window_revs: int | None = None
    hop_revs: int | None = None
    stall_s: float = 10.0
    #: undelivered events of one sink above which an ``outbox_backlog`` event is raised
    backlog_events: int = 1000
    #: set it to stop the run as SIGTERM does (embedding, tests)
    stop: threading.Event | None = None
    queue_blocks: int = 64
    install_signals: bool = True
    consumers: list[DropQueue] = field(default_factory=list)


@dataclass
class RunSummary:
    """What a run did (returned to the CLI, tests and the benchmark)."""

    blocks: int = 0
    windows: int = 0
    events: int = 0
    stream_s: float = 0.0
    elapsed_s: float = 0.0
    latencies_s: list[float] = field(default_factory=list)
    peak_rss_bytes: int = 0
    resumed_from: int = 0
    http_port: int | None = None
    #: sustained rate: stream seconds after the first block per wall second of processing
    sustained_x: float = 0.0


def source_identity(uri: str) -> str:
    """The source's identity in event ids: the URI without pacing, its file path resolved."""
    parts = urllib.parse.urlsplit(uri)
    params = [
        (k, v) for k, v in urllib.parse.parse_qsl(parts.query) if k not in ("rate", "idle", "poll")
    ]
    target = urllib.parse.unquote(parts.netloc + parts.path)
    if parts.scheme in ("replay", "mcap"):
        target = str(Path(target).resolve())
    return f"{parts.scheme}://{target}?{urllib.parse.urlencode(sorted(params))}"


class _StoreThread(threading.Thread):
    """Commits steps in order, then wakes publishers; relays pending acknowledgements."""

    def __init__(
        self, db: Path, info: store.RunInfo, metrics: Metrics, publishers: list[Publisher]
    ):
        super().__init__(name="store", daemon=True)
        self.q: queue.Queue[Any] = queue.Queue(maxsize=64)
        self.db, self.info, self.metrics, self.publishers = db, info, metrics, publishers
        self.acks: collections.deque[tuple[int, dict[str, Any] | None, str]] = collections.deque()
        self.overrides: collections.deque[Change] = collections.deque()
        self._seen_overrides: set[int] = set()
        self.db_ok = True
        self.db_errors: collections.deque[str] = collections.deque()
        self.error: BaseException | None = None
        self._seen_acks: set[int] = set()
        self.latencies: list[float] = []

    def run(self) -> None:
        con = store.connect(self.db)
        try:
            while True:
                try:
                    entry = self.q.get(timeout=0.5)
                except queue.Empty:
                    self._relay_acks(con)
                    continue
                if entry is None:
                    break
                step, arrival, state = entry
                self._commit(con, step, arrival, state)
                self._relay_acks(con)
            store.checkpoint_wal(con)
        finally:
            con.close()

    def _commit(self, con: Any, step: Step, arrival: float | None, state: dict[str, Any]) -> None:
        last = ""
        for attempt in range(5):
            try:
                store.commit(
                    con,
                    step.events,
                    self.info,
                    step.checkpoint,
                    step.acks_applied,
                    step.requests_applied,
                )
                if not self.db_ok:  # recovered: the failure becomes an event of its own
                    self.db_errors.append(last)
                self.db_ok = True
                break
            except Exception as err:  # disk full, locked: report, retry, never drop silently
                self.db_ok = False
                last = f"{type(err).__name__}: {err}"
                log.error("database error (attempt %d): %s", attempt + 1, err)
                time.sleep(0.2 * (attempt + 1))
        else:
            self.error = EpicycleError(f"{self.db}: cannot commit events after 5 attempts")
            return
        for ev in step.events:
            if ev.kind in ("capture_saved", "capture_deleted"):
                self._capture_row(con, ev)
        if arrival is not None and step.rows:
            lat = time.perf_counter() - arrival
            self.metrics.observe_latency(lat)
            self.latencies.append(lat)
        for ev in step.events:
            self.metrics.inc(self.metrics.events, stream=ev.stream, kind=ev.kind)
        self.metrics.inc(self.metrics.windows, step.windows_judged, result="judged")
        self.metrics.inc(self.metrics.windows, step.windows_gated, result="gated")
        for p in self.publishers:
            if isinstance(p, MqttPublisher):
                p.set_state(state)
            p.wake.set()

    def _capture_row(self, con: Any, ev: Event) -> None:
        p = ev.payload
        cid = str(p.get("capture_id", ""))
        if ev.kind == "capture_saved":
            store.add_capture(
                con,
                cid,
                str(p.get("path")),
                float(p.get("t0_s", 0)),
                float(p.get("t1_s", 0)),
                str(p.get("reason", "")),
                int(p.get("bytes", 0)),
            )
        else:
            store.mark_capture_deleted(con, cid)

    def _relay_acks(self, con: Any) -> None:
        for ack in store.pending_acks(con):
            if ack["id"] in self._seen_acks:
                continue
            self._seen_acks.add(ack["id"])
            self.acks.append((ack["id"], store.event_by_id(con, ack["event_id"]), ack["by"] or ""))
        for req in store.pending_overrides(con):
            if req["id"] not in self._seen_overrides:
                self._seen_overrides.add(req["id"])
                self.overrides.append(_change(req))


def _load(opts: MonitorOptions) -> tuple[Any, Any, Any]:
    from epicycle.config import load_config
    from epicycle.rules import load_baseline, load_rules

    cfg = load_config(opts.config)
    base = load_baseline(opts.baseline) if opts.baseline is not None else None
    rules = load_rules(opts.rules)
    if base is None:
        refs = [
            r.name
            for r in rules.rules
            if r.enabled
            and any(isinstance(v, str) for v in (r.alert, r.alert_off, r.alarm, r.alarm_off))
        ]
        if refs:
            raise EpicycleError(
                f"rules {refs} set their levels from a baseline: give --baseline B.json, or "
                f"--rules with numeric levels ({opts.rules or 'the shipped rules'})"
            )
    return cfg, base, rules


def _settings(cfg: Any, base: Any, opts: MonitorOptions) -> ProcessorSettings:
    from epicycle.pipeline.streaming import StreamSettings
    from epicycle.pipeline.tsa.windows import default_window_revs

    revs = opts.window_revs
    if revs is None and base is not None:
        revs = dict(base.extractor).get("window_revs")
    if revs is None:
        revs = default_window_revs(cfg)
    return ProcessorSettings(StreamSettings(int(revs), opts.hop_revs))


def run_monitor(opts: MonitorOptions) -> RunSummary:
    """Run the daemon until its source ends or a signal stops it (module docstring)."""
    daemon = _Daemon(opts)
    try:
        daemon.loop()
    finally:
        daemon.shutdown()
    return daemon.result()


class _Daemon:
    """The wiring of one run (see the module docstring); :func:`run_monitor` drives it."""

    def __init__(self, opts: MonitorOptions) -> None:
        from epicycle.rules.stream_judge import StreamJudge

        self.started = time.perf_counter()
        self.opts = opts
        cfg, base, rules = _load(opts)
        if cfg.gearbox is None:
            raise EpicycleError(f"{opts.config}: the monitor needs a [gearbox] section")
        self.info = store.RunInfo(
            file_hash(str(opts.config)),
            file_hash(str(opts.baseline) if opts.baseline else None),
            __version__,
        )
        sid = source_identity(opts.source)
        self.live = is_live(opts.source)
        settings = _settings(cfg, base, opts)
        self.proc = Processor(cfg, StreamJudge(rules, base), settings, opts.machine, sid)
        self.summary = RunSummary()
        con = store.connect(opts.events)
        cp = store.load_checkpoint(con, sid)
        if cp is not None:
            self.proc.restore(cp, live=self.live)
            self.summary.resumed_from = 0 if self.live else cp.position
        self.proc.runs += 1
        self.metrics = Metrics.create(enabled=opts.http is not None or _has_prometheus())
        jsonl = opts.jsonl or opts.events.with_suffix(".jsonl")
        self.publishers: list[Publisher] = [JsonlPublisher(opts.events, jsonl, self.metrics)]
        if opts.mqtt:
            self.publishers.append(
                MqttPublisher(opts.events, opts.mqtt, opts.machine, self.metrics)
            )
        self.writer = _StoreThread(opts.events, self.info, self.metrics, self.publishers)
        self.inbox: collections.deque[Event] = collections.deque()
        self.recorder = self._recorder(sid)
        self.consumers = list(opts.consumers) + ([self.recorder.queue] if self.recorder else [])
        self.in_q: queue.Queue[Item] = queue.Queue(maxsize=opts.queue_blocks)
        # a live source numbers its blocks on from the checkpoint (event ids stay distinct);
        # a finite one is read again from its start and skips what was processed
        skip, first = (0, self.proc.position) if self.live else (self.proc.position, 0)
        self.reader = SourceReader(opts.source, cfg, self.in_q, skip=skip, first_position=first)
        self.stopping = threading.Event()
        self.finished = threading.Event()
        self.server = HttpServer(opts.http, self.metrics, self.health) if opts.http else None
        self.summary.http_port = self.server.port if self.server else None
        self.old_handlers = (
            _install_signals(self.stopping, self.reader) if opts.install_signals else {}
        )
        self.error: str | None = None
        self.peak = 0
        self._first_done, self._first_end, self._ready = 0.0, 0.0, False
        self._dropped_seen: dict[str, int] = {}
        self._backlog_high: dict[str, bool] = {}
        self._start(con, restarted_live=self.live and cp is not None)
        con.close()

    def _recorder(self, sid: str) -> Recorder | None:
        if self.opts.record is None:
            return None
        meta = {
            "config_hash": self.info.config_hash,
            "baseline_hash": self.info.baseline_hash,
            "code_version": __version__,
            "source": self.opts.source,
        }

        def emit(kind: str, capture_id: str, payload: dict[str, Any]) -> None:
            ev = self.proc.system(kind, 0, {"capture_id": capture_id, **payload}, a=capture_id)
            self.inbox.append(ev)

        return Recorder(self.opts.record, sid_tag(sid), meta, emit)

    def health(self) -> dict[str, Any]:
        """The ``/health`` document."""
        return health_doc(
            last_block_wall=self.reader.last_block_wall,
            stall_s=self.opts.stall_s,
            lag_s=self.reader.lag_s,
            backlog=sum(p.backlog for p in self.publishers),
            db_ok=self.writer.db_ok,
            source=self.opts.source,
            finished=self.finished.is_set(),
            overrides=self.proc.operator.doc(),
        )

    def _start(self, con: Any, restarted_live: bool) -> None:
        proc, info = self.proc, self.info
        start_ev = proc.system(
            "daemon_start",
            proc.runs,
            {
                "config": str(self.opts.config),
                "config_hash": info.config_hash,
                "baseline_hash": info.baseline_hash,
                "code_version": __version__,
                "source": self.opts.source,
                "resumed_from_block": self.summary.resumed_from,
            },
            a=proc.position,
        )
        if restarted_live:
            start_ev.payload["stream_state"] = (
                "live source restarted: windows start afresh; the downtime is a stream_gap "
                "event at the first block"
            )
        for p in self.publishers:
            p.start()
        self.writer.start()
        if self.recorder:
            self.recorder.start()
        if self.server:
            self.server.start()
        first = Step(events=[start_ev])
        rules_file = str(self.opts.rules or "of the shipped rules")
        for change in proc.operator.from_rules(proc.judge.rules, rules_file):
            first.events.extend(proc.operator_change(change))
        _apply_acks(proc, con, first)
        for req in store.pending_overrides(con):
            first.events.extend(proc.operator_change(_change(req)))
            first.requests_applied.append(int(req["id"]))
            self.writer._seen_overrides.add(int(req["id"]))
        first.checkpoint = proc.checkpoint()
        self.writer.q.put((first, None, proc.state_doc()))
        for c in self.consumers:
            # a view draws the trends with the levels judged here (not loaded a second time)
            c.offer(("levels", proc.judge.baseline, proc.judge.rules))
        self._offer(first, None)
        self.reader.start()

    # ------------------------------------------------------------------ main loop

    def loop(self) -> None:
        """Process queue items until the source ends, fails or a signal stops it."""
        wd = watchdog_interval_s()
        last_wd = time.monotonic()
        while True:
            try:
                item = self.in_q.get(timeout=min(wd or 0.5, 0.5))
            except queue.Empty:
                item = None
            if wd and time.monotonic() - last_wd > wd:
                sd_notify("WATCHDOG=1")
                last_wd = time.monotonic()
            self.metrics.set(self.metrics.queue_depth, self.in_q.qsize(), queue="source")
            self.metrics.set(self.metrics.queue_depth, self.writer.q.qsize(), queue="store")
            if self.writer.error is not None:
                raise self.writer.error
            if (
                self.opts.stop is not None
                and self.opts.stop.is_set()
                and not self.stopping.is_set()
            ):
                self.stopping.set()
                self.reader.stop()
            if item is not None and not self._handle(item):
                return

    def _handle(self, item: Item) -> bool:
        """One queue item; False when the run ends."""
        proc = self.proc
        if item.kind == "block" and item.block is not None:
            # how long the block waited for processing (queue wait: zero when keeping up)
            self.reader.lag_s = time.perf_counter() - item.arrival
            self.metrics.set(self.metrics.lag, self.reader.lag_s)
            step = _block_step(proc, item, self.reader, self.inbox, self.writer, self.summary)
            self.writer.q.put((step, item.arrival, proc.state_doc()))
            self._offer(step, item.block)
            self._after_block()
        elif item.kind == "system":
            kind = str(item.info.pop("kind"))
            key = proc.position * 1000 + int(item.info.get("attempt", 0))
            ev = proc.system(kind, key, item.info)
            self.writer.q.put((Step(events=[ev]), None, proc.state_doc()))
            self._offer(Step(events=[ev]), None)
        elif item.kind == "error":
            self.error = str(item.info.get("error"))
            return False
        elif item.kind == "end":
            if item.skipped:
                ev = _skipped_event(proc, item)
                self.writer.q.put(
                    (Step(events=[ev], checkpoint=proc.checkpoint()), None, proc.state_doc())
                )
            if not self.stopping.is_set():
                step = proc.finish()
                self.summary.windows += len(step.rows)
                self.writer.q.put((step, time.perf_counter(), proc.state_doc()))
                self._offer(step, None)
            return False
        return True

    def _offer(self, step: Step, block: Any) -> None:
        events = [event_dict(e) for e in step.events]
        for c in self.consumers:
            if block is not None:
                c.offer(("block", block))
            for row in step.rows:
                c.offer(("window", row, events))
            if events and not step.rows:  # system events of a block that closed no window
                c.offer(("events", events))

    def _after_block(self) -> None:
        m, s = self.metrics, self.summary
        m.inc(m.blocks)
        m.set(m.frames_lost, self.reader.health.lost_frames)
        m.set(m.decode_errors, self.reader.health.decode_errors)
        for c in self.consumers:
            m.set(m.dropped, c.dropped, consumer=c.name)
        if s.blocks % 16 == 0:
            self._watch_consumers()
        if not self._ready:
            sd_notify("READY=1\nSTATUS=monitoring " + self.opts.source)
            self._ready = True
            self._first_done, self._first_end = time.perf_counter(), s.stream_s
        elif s.stream_s > self._first_end:
            span = time.perf_counter() - self._first_done
            s.sustained_x = (s.stream_s - self._first_end) / max(span, 1e-9)
        if s.blocks % 64 == 0:
            rss = rss_bytes()
            self.peak = max(self.peak, rss)
            m.set(m.rss, rss)

    def _watch_consumers(self) -> None:
        """System events for consumer drops, outbox backlogs and recovered database errors."""
        proc, pos = self.proc, self.proc.position
        for c in self.consumers:
            seen = self._dropped_seen.get(c.name, 0)
            if c.dropped > seen:
                kind = "viewer_dropped" if c.name == "viewer" else "consumer_dropped"
                self._dropped_seen[c.name] = c.dropped
                payload = {"consumer": c.name, "dropped": c.dropped - seen, "total": c.dropped}
                self.inbox.append(proc.system(kind, pos, payload, a=c.name))
        for p in self.publishers:
            high = p.backlog > self.opts.backlog_events
            if high != self._backlog_high.get(p.sink, False):
                self._backlog_high[p.sink] = high
                payload = {"sink": p.sink, "backlog": p.backlog, "high": high}
                self.inbox.append(proc.system("outbox_backlog", pos, payload, a=p.sink, b=high))
        while self.writer.db_errors:
            err = self.writer.db_errors.popleft()
            self.inbox.append(proc.system("db_error", pos, {"error": err}, a=err))

    # ------------------------------------------------------------------ shutdown

    def shutdown(self) -> None:
        """Stop the source, finish captures, persist the last step, stop the consumers."""
        self.finished.set()
        sd_notify("STOPPING=1")
        self.reader.stop()
        if self.recorder:
            self.recorder.stop()
            self.recorder.join(timeout=60)
        reason = "error" if self.error else ("signal" if self.stopping.is_set() else "source ended")
        stop_ev = self.proc.system(
            "daemon_stop",
            self.proc.runs,
            {
                "reason": reason,
                "blocks": self.summary.blocks,
                "windows": self.summary.windows,
                "peak_rss_bytes": max(self.peak, rss_bytes()),
                "source_health": self.reader.health.as_dict(),
            },
            a=self.proc.position,
        )
        final = Step(events=[*_drain(self.inbox), stop_ev], checkpoint=self.proc.checkpoint())
        self.writer.q.put((final, None, self.proc.state_doc()))
        events = [event_dict(e) for e in final.events]
        for c in self.opts.consumers:
            c.offer(("events", events))  # a view logs the stop too
            c.close()
        self.writer.q.put(None)
        self.writer.join(timeout=60)
        for p in self.publishers:
            p.stop()
        for p in self.publishers:
            p.join(timeout=10)
        if self.server:
            self.server.stop()
        for sig, h in self.old_handlers.items():
            signal.signal(sig, h)

    def result(self) -> RunSummary:
        """The run summary (raises the run's error, if any)."""
        if self.error:
            raise EpicycleError(f"{self.opts.source}: {self.error}")
        if self.writer.error is not None:
            raise self.writer.error
        s = self.summary
        s.elapsed_s = time.perf_counter() - self.started
        s.latencies_s = self.writer.latencies
        s.peak_rss_bytes = max(self.peak, rss_bytes())
        return s


def _block_step(
    proc: Processor,
    item: Item,
    reader: SourceReader,
    inbox: collections.deque[Event],
    writer: _StoreThread,
    summary: RunSummary,
) -> Step:
    block = item.block
    assert block is not None
    extra = _drain(inbox)
    if item.skipped:
        extra.append(_skipped_event(proc, item))
    lost = proc.frames_lost_event(reader.health.lost_frames, item.position)
    if lost is not None:
        extra.append(lost)
    step = proc.push(block, item.position, extra)
    _apply_writer_acks(proc, writer, step)
    summary.blocks += 1
    summary.windows += len(step.rows)
    chans = list(block.channels.values())
    if chans:
        summary.stream_s = max(summary.stream_s, max(c.t0_s + c.duration_s for c in chans))
    if step.events and step.checkpoint is None:
        step.checkpoint = proc.checkpoint()
    return step


def _skipped_event(proc: Processor, item: Item) -> Event:
    span = item.skipped_span or (0.0, 0.0)
    return proc.system(
        "windows_skipped",
        item.position,
        {
            "blocks_skipped": item.skipped,
            "from_s": span[0],
            "to_s": span[1],
            "reason": "processing behind the live source",
        },
        t_s=span[0],
        value=float(item.skipped),
    )


def _apply_acks(proc: Processor, con: Any, step: Step) -> None:
    for ack in store.pending_acks(con):
        _one_ack(proc, step, ack["id"], store.event_by_id(con, ack["event_id"]), ack["by"] or "")


def _change(req: dict[str, Any]) -> Change:
    """An ``operator_requests`` row as a :class:`Change`."""
    return Change(
        str(req["action"]),
        str(req["target"] or ""),
        bool(req["active"]),
        str(req["by"] or ""),
        str(req["reason"] or ""),
        int(req["id"]),
    )


def _apply_writer_acks(proc: Processor, writer: _StoreThread, step: Step) -> None:
    while writer.overrides:
        change = writer.overrides.popleft()
        if change.request in step.requests_applied:
            continue
        step.events.extend(proc.operator_change(change))
        step.requests_applied.append(change.request)
        step.checkpoint = proc.checkpoint()
    while writer.acks:
        ack_id, event, by = writer.acks.popleft()
        if ack_id in step.acks_applied:
            continue
        _one_ack(proc, step, ack_id, event, by)
        if step.checkpoint is None:
            step.checkpoint = proc.checkpoint()


def _one_ack(
    proc: Processor, step: Step, ack_id: int, event: dict[str, Any] | None, by: str
) -> None:
    step.acks_applied.append(ack_id)
    if event is None or event["kind"] not in RAISED:
        step.events.append(
            proc.system(
                "ack_rejected",
                ack_id,
                {
                    "reason": "not a raised alert/alarm event",
                    "event": None if event is None else event["event_id"],
                },
            )
        )
        return
    step.events.extend(proc.acknowledge(ack_id, event, by))


def _drain(inbox: collections.deque[Event]) -> list[Event]:
    out = []
    while inbox:
        out.append(inbox.popleft())
    return out


def event_dict(e: Event) -> dict[str, Any]:
    """An event as the consumers receive it (the ``events`` row without its payload)."""
    return {
        "id": e.id,
        "stream": e.stream,
        "kind": e.kind,
        "rule": e.rule,
        "level": e.level,
        "component": e.component,
        "planet": e.planet,
        "indicator": e.indicator,
        "value": e.value,
        "threshold": e.threshold,
        "window": e.window,
    }


def sid_tag(sid: str) -> str:
    """Short hash of a source identity (capture file names)."""
    import hashlib

    return hashlib.sha256(sid.encode()).hexdigest()[:8]


def _has_prometheus() -> bool:
    try:
        import prometheus_client  # noqa: F401
    except ImportError:
        return False
    return True


def _install_signals(stopping: threading.Event, reader: SourceReader) -> dict[int, Any]:
    def handler(signum: int, frame: Any) -> None:
        log.info("signal %d: draining and stopping", signum)
        stopping.set()
        reader.stop()

    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
