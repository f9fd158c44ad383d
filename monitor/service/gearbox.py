"""One gearbox inside ``gearwatch serve``: its pipeline, twin and alarm engine on their own thread.

A :class:`GearboxWorker` takes a live source's items from a bounded queue and hands each to the same
core as ``analyze`` (:class:`~monitor.core.gearbox.GearboxCore`: the pipeline's frames, the scuffing rating
and the Kalman twin on each frame, the alarm engine); the worker is what is left: the queue, the
operator's commands, and the step's outputs. After each batch of frames it writes, in one store
transaction, the frames, the alarm events and states, the engine's and the filter's state and the
broker messages (the outbox), so a restart --
kill -9 included -- continues from the last committed batch: frames up to the stored engine time
are recognised when the source replays them and are not evaluated again, and event ids make a
second write of an event a no-op.

The queue is the backpressure point: a paced source (a bus, a replay at real time) that finds it
full sheds the item rather than fall behind; every shed sample is counted (the pipeline stamps them
on the next frame as its ``quality.shed`` input, for a data-quality alarm; a metric; a log line).
Operator actions (acknowledge, shelve, ...) and config reloads come from other threads as commands
the worker runs between items.

The workers of one process share one compute lane (:data:`COMPUTE_LANE`): a worker holds it while
its pipeline takes an item and while its frames go through the twin, the alarm engine and the
store's commit. Under CPython's GIL the workers' Python code runs one at a time
anyway; without the lane, the gearboxes whose windows close together (a test floor on one clock,
one replayed campaign) share the interpreter in 5 ms turns, every one of them finishes near the end
of the whole batch and the hand-overs cost CPU of their own. With it they are served first come,
first served: at 20 synchronised 4-channel gearboxes the p99 latency fell from about 240 ms to
about 130 ms and the process's CPU from 48 % to 29 % of a core (``python -m bench serve``). For
more gearboxes than one core carries, run one ``serve`` process per core (one store file each, or
one PostgreSQL store).
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import logging
import queue
import random
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..alarms.engine import AlarmEngine, AlarmEvent
from ..alarms.rules import PIPELINE_ALARM
from ..alarms.states import OPERATOR_ACTIONS
from ..config import GearboxConfig
from ..core.gearbox import GearboxCore, Step
from ..core.pipeline import Pipeline
from ..publish.sinks import Batch, Sink, open_sink
from ..store.actions import operator_note
from ..store.backends import open_store
from ..store.lease import LEASE_TTL_S, RUNNING, Lease, LeaseHeldError, new_lease
from ..store.sqlite import AlarmStore, event_id, finite_or_none

__all__ = ["ACTIONS", "PIPELINE_ALARM", "GearboxWorker", "LiveState"]

log = logging.getLogger("gearwatch.serve")

ACTIONS = OPERATOR_ACTIONS
END = object()  # the source has ended
TREND_POINTS = 7200  # an hour of 0.5 s hops
PRUNE_EVERY_NS = 60_000_000_000  # retention: prune at most once a minute of data time (or a tenth of the span)


class LeaseLostError(RuntimeError):
    """Another process took the gearbox's writer lease (this one stalled past its expiry)."""


COMPUTE_LANE = threading.Lock()
"""The one compute lane of this process's gearbox workers (module docstring)."""


def _sample_count(item: Any) -> int:
    samples = getattr(item, "samples", None)
    return int(samples.size) if samples is not None else len(getattr(item, "values", ()))


@dataclass
class LiveState:
    """What the HTTP API and the dashboard read (a snapshot under the worker's lock)."""

    frames: int = 0
    resumed_frames: int = 0  # frames of a replayed source that the store had already evaluated
    shed_samples: int = 0
    shed_items: int = 0
    last_end_ns: int | None = None
    latest: dict[str, Any] = field(default_factory=dict)
    trend: collections.deque[dict[str, Any]] = field(default_factory=lambda: collections.deque(maxlen=TREND_POINTS))
    recent: collections.deque[dict[str, Any]] = field(default_factory=lambda: collections.deque(maxlen=120))
    source_ended: bool = False
    error: str | None = None
    latency_s: collections.deque[float] = field(default_factory=lambda: collections.deque(maxlen=4096))


class GearboxWorker:
    """One gearbox of the service (module docstring).

    Parameters
    ----------
    config : GearboxConfig
    db_path : path
        The SQLite store (opened on the worker's own thread).
    source_name : str
        The name the frames carry (their ids are ``name#window``).
    queue_items : int
        The bounded queue's length, in items.
    paced : bool
        Whether the source comes at the pace of time (a full queue sheds) or can wait (it blocks).
    on_update : callable, optional
        Called (on the worker's thread) with the gearbox id and the new trend points and events after
        each batch: the dashboard's live stream.
    metrics : object, optional
        :class:`~monitor.service.metrics.ServiceMetrics`.
    record_dir : path, optional
        Record the raw items and the results (frames, twin, per-window limits, events) as MCAP in this
        folder, one file per run (the ``record`` sink, :class:`~monitor.publish.mcap.McapRecording`).
    sinks : names
        The outputs each committed batch goes to (:data:`monitor.publish.sinks.SINKS`); ``mqtt``
        queues the broker's messages in the store's outbox.
    """

    core: GearboxCore  # these two are opened on the worker's thread
    store: AlarmStore

    def __init__(
        self,
        config: GearboxConfig,
        db_path: str,
        source_name: str,
        *,
        queue_items: int = 256,
        paced: bool = True,
        on_update: Callable[[str, list[dict[str, Any]], list[dict[str, Any]]], None] | None = None,
        metrics: Any = None,
        mqtt_root: str = "gearwatch",
        record_dir: str | None = None,
        sinks: Sequence[str] = ("mqtt",),
    ) -> None:
        self.config = config
        self.record_dir = record_dir
        self.mqtt_root = mqtt_root
        self.sink_names = (*sinks, *(("record",) if record_dir is not None else ()))
        self.sinks: list[Sink] = []  # opened on the worker's thread (monitor.publish.sinks)
        self.id = config.id
        self.db_path = db_path
        self.source_name = source_name
        self.queue: queue.Queue[Any] = queue.Queue(maxsize=queue_items)
        self.paced = paced
        self.on_update = on_update
        self.metrics = metrics
        self.state = LiveState()
        self.lock = threading.RLock()
        self._commands: queue.Queue[tuple[Callable[[], Any], concurrent.futures.Future[Any]]] = queue.Queue()
        self._stop = threading.Event()
        self._done = threading.Event()
        self.ready = threading.Event()  # the store, engine, twin and pipeline are open
        self._states: dict[str, Any] = {}
        self.api_url = ""  # the service's HTTP API, written into the writer lease (CLI actions go there)
        self.lease_ttl_s = LEASE_TTL_S
        self._lease: Lease | None = None
        self._renewed = 0.0  # monotonic time of the lease's last renewal
        self._renew_after_s = self._next_renewal_s()
        self.lease_refused: LeaseHeldError | None = None  # another service writes this gearbox
        self._pruned_ns: int | None = None  # data time of the last retention pass
        self._limits: dict[str, dict[str, Any]] = {}  # each rule's limits at the newest frame (limits())
        self.thread = threading.Thread(target=self._run, name=f"gearbox-{config.id}", daemon=True)
        self._accel = next((s.name for s in config.sensors_of("accelerometer")), "")

    @property
    def engine(self) -> AlarmEngine:
        return self.core.engine

    @property
    def pipeline(self) -> Pipeline:
        return self.core.pipeline

    # -- the source's side ------------------------------------------------------------------

    def offer(self, item: Any, *, wait: bool = False) -> bool:
        """Put one item of the source on the queue; a paced source that finds it full sheds the
        item (counted) unless told to `wait` (a replay catching up after a restart). False when it
        was shed."""
        entry = (time.monotonic(), item)
        if wait or not self.paced:
            while not (self._stop.is_set() or self._done.is_set()):  # a dead worker takes nothing: do not wait on it
                try:
                    self.queue.put(entry, timeout=0.2)
                    return True
                except queue.Full:
                    continue
            return False
        try:
            self.queue.put_nowait(entry)
            return True
        except queue.Full:
            n = _sample_count(item)
            with self.lock:
                self.state.shed_samples += n
                self.state.shed_items += 1
            core = getattr(self, "core", None)
            if core is not None:
                core.pipeline.shed_samples += n
            if self.metrics is not None:
                self.metrics.shed(self.id, n)
            if self.state.shed_items == 1 or self.state.shed_items % 100 == 0:
                log.warning("falling behind: shed items", extra={"gearbox": self.id, "shed_items": self.state.shed_items,
                                                                  "shed_samples": self.state.shed_samples})  # fmt: skip
            return False

    def drain(self, stop: threading.Event | None = None) -> None:
        """Wait until the worker has taken every queued item and finished the one it was on (or
        stopped, or `stop` is set): a restarted replay starts its pace after the catch-up."""
        while not (self._stop.is_set() or self._done.is_set() or (stop is not None and stop.is_set())):
            if self.queue.unfinished_tasks == 0:  # every item put was taken and processed (task_done)
                return
            time.sleep(0.01)

    def end(self) -> None:
        """The source has ended: the worker closes the pipeline after what is queued."""
        while not self._stop.is_set():
            try:
                self.queue.put((time.monotonic(), END), timeout=0.2)
                return
            except queue.Full:
                continue

    # -- other threads' side ----------------------------------------------------------------

    def call(self, fn: Callable[[], Any], timeout_s: float = 10.0) -> Any:
        """Run `fn` on the worker's thread between items (it owns the engine and the store); its
        result, or its exception."""
        fut: concurrent.futures.Future[Any] = concurrent.futures.Future()
        self._commands.put((fn, fut))
        return fut.result(timeout=timeout_s)

    def act(
        self, action: str, alarm: str, *, note: str = "", duration_s: float | None = None, operator: str = "operator"
    ) -> list[dict[str, Any]]:
        """An operator action on one alarm at the stream's current time (after a restart, before a
        new frame: the last time the store holds); the events it caused (stored, and queued for the
        broker), each its own event with who and the wall time in its note. KeyError for an alarm
        the gearbox does not have."""
        if action not in ACTIONS:
            raise ValueError(f"unknown action {action!r} (one of {', '.join(ACTIONS)})")

        def run() -> list[dict[str, Any]]:
            t = self.state.last_end_ns or self.engine.last_time_ns or 0
            text = operator_note(action, note, operator=operator, duration_s=duration_s)
            if action == "shelve":
                events = self.engine.shelve(alarm, t, duration_s, text)
            else:
                events = getattr(self.engine, action)(alarm, t, text)
            self._commit(events, [])
            return [e.to_dict() | {"event_id": event_id(e)} for e in events]

        result: list[dict[str, Any]] = self.call(run)
        return result

    def reload(self, config: GearboxConfig) -> None:
        """Use `config`'s alarm rules from now on (states of rules kept by name continue; a rule
        no longer in `config` is dropped from the store's alarm states)."""

        def run() -> None:
            removed = sorted(set(self.engine.rules) - set(config.alarms))
            self.core.reload(config)
            self.config = config
            if removed:  # a removed rule leaves the state table (its events stay: the audit trail)
                self.store.drop_alarms(self.id, removed)
                self._commit([], [])
                log.info("alarm rules removed", extra={"gearbox": self.id, "alarms": removed})
            with self.lock:
                self._states = self.engine.states()

        self.call(run)

    def stop(self) -> None:
        self._stop.set()

    def wait(self, timeout_s: float | None = None) -> bool:
        return self._done.wait(timeout_s)

    def snapshot(self, trend_points: int = TREND_POINTS) -> dict[str, Any]:
        """The live state as JSON-ready data."""
        with self.lock:
            s = self.state
            trend = list(s.trend)[-trend_points:]
            return {
                "gearbox": self.id, "source": self.source_name, "frames": s.frames, "resumed_frames": s.resumed_frames,
                "shed_samples": s.shed_samples, "shed_items": s.shed_items, "queue_items": self.queue.qsize(),
                "queue_capacity": self.queue.maxsize, "last_end_ns": s.last_end_ns, "source_ended": s.source_ended,
                "error": s.error, "latest": dict(s.latest), "alarms": self.alarm_states(), "trend": trend,
            }  # fmt: skip

    def up(self) -> float:
        """1.0 while the pipeline runs, 0.0 once it stopped (the ``gearwatch_pipeline_up`` gauge)."""
        return float(self.state.error is None)

    def alarm_states(self) -> dict[str, Any]:
        with self.lock:
            return {k: {kk: vv for kk, vv in v.items() if kk != "baselines"} for k, v in self._states.items()}

    # -- the worker's thread ----------------------------------------------------------------

    def start(self) -> None:
        self.thread.start()

    def _open(self) -> None:
        self.store = open_store(self.db_path)
        lease = new_lease(self.api_url, self.lease_ttl_s)
        held = self.store.take_lease(self.id, lease)
        if held is not None:
            self.lease_refused = LeaseHeldError(self.id, held, getattr(self.store, "path", self.db_path))
            raise self.lease_refused
        self._lease, self._renewed = lease, time.monotonic()
        saved = self.store.engine_state(self.id)
        resume_ns: int | None = saved.get("last_time_ns") if saved else None
        self.core = GearboxCore(self.config, source=self.source_name, engine_state=saved, resume_ns=resume_ns,
                                twin_state=self.store.service_state(self.id, "twin"))  # fmt: skip
        self._states = self.engine.states()
        self._load_history()
        self._keep_limits()
        why_not = self.core.prepare()
        if why_not is not None:
            log.info("the twin is off", extra={"gearbox": self.id, "why": why_not})
        options = {"mqtt_root": self.mqtt_root, "record_dir": self.record_dir, "source": self.source_name}
        self.sinks = [open_sink(name, self.config, **options) for name in self.sink_names]
        if resume_ns is not None:
            log.info("resuming from the store", extra={"gearbox": self.id, "resume_ns": resume_ns})
        self.ready.set()

    def _run(self) -> None:
        try:
            self._open()
            while not (self._stop.is_set() and self.queue.empty()):
                self._run_commands()
                self._renew_lease()
                try:
                    t_in, item = self.queue.get(timeout=0.05)
                except queue.Empty:
                    continue
                try:
                    self._take(t_in, item)
                finally:
                    self.queue.task_done()  # drain() waits for none left unfinished
            self._run_commands()
        except Exception as exc:  # a worker that dies says why: on the API, in the log and as an alarm
            with self.lock:
                self.state.error = f"{type(exc).__name__}: {exc}"
            if isinstance(exc, LeaseHeldError):
                log.error("another service writes this gearbox", extra={"gearbox": self.id, "why": str(exc)})
            else:
                log.exception("gearbox worker failed", extra={"gearbox": self.id})
                if not isinstance(exc, LeaseLostError):
                    self._raise_stopped(self.state.error)
        finally:
            store = getattr(self, "store", None)
            if store is not None:
                if self._lease is not None:
                    RUNNING.discard(self._lease.holder)  # even where the store is gone (it then expires)
                    with contextlib.suppress(Exception):
                        store.release_lease(self.id, self._lease.holder)
                store.close()
            for sink in self.sinks:
                sink.close()
            self._done.set()

    def _take(self, t_in: float, item: Any) -> None:
        """One queued item (or the source's end) through the core, and its step out."""
        if item is END:
            with COMPUTE_LANE:
                self._process(self.core.close(), t_in)
            with self.lock:
                self.state.source_ended = True
            log.info("source ended", extra={"gearbox": self.id, "frames": self.state.frames})
            return
        with COMPUTE_LANE:
            for sink in self.sinks:
                sink.item(item)
            self._process(self.core.feed(item), t_in)

    def _renew_lease(self) -> None:
        """Renew the writer lease every sixth to third of its life, at random (workers started
        together renewing at one instant queued 20 store transactions behind each other and put
        about 90 ms on the p99 latency of 20 gearboxes, ``bench serve``); LeaseLostError when
        another took it."""
        if self._lease is None or time.monotonic() - self._renewed < self._renew_after_s:
            return
        lease = new_lease(self.api_url, self.lease_ttl_s, holder=self._lease.holder)
        held = self.store.take_lease(self.id, lease)
        if held is not None:
            raise LeaseLostError(f"gearbox {self.id!r}: the writer lease was taken by {held.describe()}")
        self._lease, self._renewed = lease, time.monotonic()
        self._renew_after_s = self._next_renewal_s()

    def _next_renewal_s(self) -> float:
        """A random sixth to third of the lease's life: workers started together renew apart."""
        return self.lease_ttl_s / 3 * random.uniform(0.5, 1.0)

    def _raise_stopped(self, why: str) -> None:
        """The pipeline stopped: its alarm, stored and queued for the broker (best effort: the
        store itself may be what failed)."""
        store = getattr(self, "store", None)
        core = getattr(self, "core", None)
        if store is None:
            return
        t = self.state.last_end_ns or (core.engine.last_time_ns if core is not None else None) or 0
        event = AlarmEvent(self.id, PIPELINE_ALARM, int(t), "raise", "normal", "unacknowledged", "danger",
                           note=f"the gearbox's pipeline stopped: {why}")  # fmt: skip
        batch = Batch(self.id, [], [event], self._states, self.state.last_end_ns)
        try:
            outbox = [m for sink in self.sinks for m in sink.outbox(batch)]
            stored = store.add_events(self.id, [event], outbox)
        except Exception:
            log.exception("the pipeline's stop could not be stored", extra={"gearbox": self.id})
            return
        if self.metrics is not None:
            self.metrics.events(self.id, stored, self._states)
        if self.on_update is not None:
            self.on_update(self.id, [], [event.to_dict() | {"event_id": event_id(event)}])

    def _prune(self) -> None:
        """Retention (the config's [retention]): at most once a minute of data time (or a tenth of
        the shorter span), the frames and events older than their span before the newest frame
        leave the store."""
        keep, newest = self.config.retention, self.state.last_end_ns
        if not keep.prunes or newest is None:
            return
        spans = [s for s in (keep.frames_s, keep.events_s) if s is not None]
        every_ns = min(PRUNE_EVERY_NS, round(0.1 * min(spans) * 1e9))
        if self._pruned_ns is not None and newest - self._pruned_ns < every_ns:
            return
        frames_before, events_before = keep.cutoffs_ns(newest)
        frames, events = self.store.prune(self.id, frames_before_ns=frames_before, events_before_ns=events_before)
        self._pruned_ns = newest
        if frames or events:
            log.debug("pruned", extra={"gearbox": self.id, "frames": frames, "events": events})

    def _run_commands(self) -> None:
        while True:
            try:
                fn, fut = self._commands.get_nowait()
            except queue.Empty:
                return
            try:
                fut.set_result(fn())
            except Exception as exc:
                fut.set_exception(exc)

    def _process(self, step: Step, t_in: float) -> None:
        """A step's frames and events into the store and out to the broker and the dashboard (the
        caller holds the compute lane from the item that closed the window to the commit: measured,
        a commit outside it -- waiting for the GIL behind the next worker -- or a second turn in the
        lane after the features each put 15-20 ms on the p99 latency)."""
        if step.resumed:
            with self.lock:
                self.state.resumed_frames += step.resumed
        if not step:
            return
        self._commit(step.events, step.rows)
        latency = time.monotonic() - t_in
        self._publish_live(step.rows, step.events, latency)

    def _commit(self, events: list[AlarmEvent], records: list[dict[str, Any]]) -> None:
        """The batch, with each sink's outbox messages, in one store transaction; then the sinks."""
        states = self.engine.states()
        batch = Batch(self.id, records, events, states, self.state.last_end_ns, self.engine.trace)
        outbox = [m for sink in self.sinks for m in sink.outbox(batch)]
        twin_state = self.core.twin.state_dict()
        stored = self.store.save(self.id, self.core.saved_state(), events, states, frames=records,
                                 service={"twin": twin_state} if twin_state else None, outbox=outbox)  # fmt: skip
        for sink in self.sinks:
            sink.written(batch)
        with self.lock:
            self._states = states
            if records:
                self.state.last_end_ns = int(records[-1]["end_ns"])
        if records:
            self._prune()
        if self.metrics is not None:
            self.metrics.events(self.id, stored, states)

    def _points(self, records: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """The dashboard's trend points of frames: the first accelerometer's RMS and SD, every
        accelerometer's RMS, the mesh-frequency shift, the twin's stiffness deviation and S_B."""
        a, accels = self._accel, [s.name for s in self.config.sensors_of("accelerometer")]
        points = []
        for r in records:
            shift, dev = finite_or_none(r.get(f"{a}.mesh_shift_rel")), finite_or_none(r.get("twin.stiffness_dev_rel"))
            points.append({
                "t_ns": int(r["end_ns"]), "rms": finite_or_none(r.get(f"{a}.rms")), "sd": finite_or_none(r.get(f"{a}.sd")),
                "rms_channels": {ch: finite_or_none(r.get(f"{ch}.rms")) for ch in accels},
                "mesh_shift_pct": None if shift is None else 100.0 * shift,
                "stiffness_dev_pct": None if dev is None else 100.0 * dev, "s_b": finite_or_none(r.get("twin.s_b")),
            })  # fmt: skip
        return points

    def limits(self) -> list[dict[str, Any]]:
        """Each rule's input column and its limits as evaluated at the newest frame (fixed, per
        operating class or learned; None where a level is not set): the dashboard's chart lines."""
        with self.lock:
            return [dict(v) for v in self._limits.values()]

    def _keep_limits(self) -> None:
        """Each rule's limits at the newest frame it evaluated (the engine's trace of the last
        step); before any (a restart whose frames were all evaluated), the levels its next frame
        meets: fixed, or learned from the stored baseline."""
        kept = {}
        for name, rule in self.engine.rules.items():
            got = self.engine.trace.get(name)
            if got is not None and len(got[2]):
                levels = got[2][-1]
            elif name not in self._limits and (standing := self.engine.standing_levels(name)) is not None:
                levels = standing
            else:
                continue
            kept[name] = {"alarm": name, "input": rule.input, "unit": rule.unit, "measure": type(rule.measure).__name__.lower(),
                          **dict(zip(("alert_high", "danger_high", "alert_low", "danger_low"),
                                     [finite_or_none(v) for v in levels], strict=True))}  # fmt: skip
        with self.lock:
            self._limits.update(kept)
            for gone in set(self._limits) - set(self.engine.rules):
                del self._limits[gone]

    def _load_history(self) -> None:
        """After a restart: the last hour of stored frames as the dashboard's trend and recent
        frames (it started empty though the store had every frame)."""
        rows = self.store.frames(self.id, limit=TREND_POINTS)
        if not rows:
            return
        hour_ago = int(rows[-1]["end_ns"]) - 3_600_000_000_000
        rows = [r for r in rows if int(r["end_ns"]) >= hour_ago]
        with self.lock:
            s = self.state
            s.trend.extend(self._points(rows))
            s.recent.extend(rows)  # a deque of its own length: the newest stay
            s.latest = dict(rows[-1])
            s.last_end_ns = int(rows[-1]["end_ns"])

    def _publish_live(self, records: list[dict[str, Any]], events: list[AlarmEvent], latency_s: float) -> None:
        points = self._points(records)
        evs = [e.to_dict() | {"event_id": event_id(e)} for e in events]
        self._keep_limits()
        with self.lock:
            s = self.state
            s.frames += len(records)
            s.trend.extend(points)
            s.recent.extend(records)
            s.latest = {k: (finite_or_none(v) if not isinstance(v, str) else v) for k, v in records[-1].items()}
            s.latency_s.append(latency_s)
        if self.metrics is not None:
            self.metrics.frames(self.id, len(records), latency_s, records[-1], self.queue.qsize())
        if self.on_update is not None:
            self.on_update(self.id, points, evs)
