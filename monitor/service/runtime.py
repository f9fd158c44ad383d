"""``gearwatch serve``: live sources -> one pipeline per gearbox -> store / broker / HTTP.

Threads: one per source (it reads and hands each item to its gearboxes' bounded queues), one per
gearbox (:class:`~monitor.service.gearbox.GearboxWorker`), the MQTT publisher draining the store's
outbox, and the asyncio loop on the main thread serving HTTP. SIGTERM and SIGINT stop the sources,
let the workers finish what is queued and commit it, deliver the outbox while the broker is there,
and close the store; SIGHUP (or ``POST /api/reload``) re-reads the configs, validated first.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import logging
import signal
import ssl
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

from ..config import ConfigError, GearboxConfig, load_config, resolve_config_path
from ..core.reading import source_options
from ..store.backends import open_store
from .gearbox import GearboxWorker
from .metrics import ServiceMetrics
from .sources import SourceSpec, open_source
from .tokens import token_from

__all__ = ["GearboxSpec", "Service", "ServiceStartError", "configure_logging", "parse_http_address", "tls_context",
           "token_from"]  # fmt: skip

log = logging.getLogger("gearwatch.serve")

_STANDARD = set(vars(logging.makeLogRecord({}))) | {"message", "asctime", "taskName"}


class _JsonFormatter(logging.Formatter):
    """One JSON object per line: time, level, logger, message and the record's extra fields."""

    def format(self, record: logging.LogRecord) -> str:
        doc: dict[str, Any] = {
            "time": self.formatTime(record, "%Y-%m-%dT%H:%M:%S") + f".{int(record.msecs):03d}Z",
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        doc.update({k: v for k, v in vars(record).items() if k not in _STANDARD})
        if record.exc_info:
            doc["exception"] = self.formatException(record.exc_info)
        return json.dumps(doc, default=str)


class _TextFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        extra = " ".join(f"{k}={v}" for k, v in vars(record).items() if k not in _STANDARD)
        text = f"{self.formatTime(record, '%H:%M:%S')} {record.levelname.lower():7} {record.getMessage()}"
        text = f"{text}  {extra}" if extra else text
        return text + ("\n" + self.formatException(record.exc_info) if record.exc_info else "")


def configure_logging(fmt: str = "text", level: int = logging.INFO) -> None:
    """The service's log on stderr: plain lines, or JSON lines (``--log-format json``)."""
    import time as _time

    handler = logging.StreamHandler(sys.stderr)
    formatter: logging.Formatter = _JsonFormatter() if fmt == "json" else _TextFormatter()
    formatter.converter = _time.gmtime
    handler.setFormatter(formatter)
    root = logging.getLogger("gearwatch")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False


def tls_context(cert: str, key: str) -> ssl.SSLContext:
    """The HTTPS server's context: the certificate chain and its key (PEM), TLS 1.2 or later.
    ValueError naming the file that cannot be used."""
    context = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    try:
        context.load_cert_chain(cert, key)
    except FileNotFoundError as exc:
        raise ValueError(f"--tls-cert/--tls-key: no such file {exc.filename}") from None
    except ssl.SSLError as exc:
        raise ValueError(f"--tls-cert {cert} / --tls-key {key}: not a certificate chain and its key ({exc.reason})") from None
    return context


def parse_http_address(text: str) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT`` (loopback) or ``[::1]:PORT`` as (host, port)."""
    host, sep, port = text.rpartition(":")
    if not sep:
        raise ValueError(f"--http {text!r}: expected HOST:PORT, for example 127.0.0.1:8765")
    host = host.strip("[]") or "127.0.0.1"
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f"--http {text!r}: the port {port!r} is not a number") from None
    if not 0 <= number <= 65535:
        raise ValueError(f"--http {text!r}: the port must be 0..65535")
    return host, number


LIVE_SECTIONS = ("description", "alarms", "oil", "oil_temperature_sensor", "rating", "retention")
"""The config's parts a reload applies to a running gearbox: the alarm rules, the scuffing rating's
oil and load factors, retention (the worker and the core read them at each step). The rest -- the
sensors, the analysis windows, the geometry and the twin's sections, [snapshots], [life] -- shape
the pipeline, the twin or the life tracker built at start: a reload names them as needing a restart
and keeps them as they run."""


class ServiceStartError(Exception):
    """The service could not start (its HTTP address cannot be bound): the command fails (exit 1)."""


@dataclass(frozen=True)
class GearboxSpec:
    """One gearbox of the service (``--gearbox`` or an ``--add-gearbox``): its config files (the
    first, then overlays) and the loaded config."""

    files: tuple[str, ...]
    config: GearboxConfig

    def reloaded(self) -> GearboxSpec:
        """The same files read again (ConfigError with every problem when they no longer validate)."""
        config = load_config(resolve_config_path(self.files[0]), [resolve_config_path(f) for f in self.files[1:]])
        return GearboxSpec(self.files, config)


class Service:
    """The running service (module docstring)."""

    def __init__(
        self,
        gearboxes: list[GearboxSpec],
        sources: list[SourceSpec],
        *,
        db_path: str,
        http: tuple[str, int] | None = ("127.0.0.1", 8765),
        mqtt_uri: str | None = None,
        token: str | None = None,
        queue_items: int = 256,
        exit_when_done: bool = False,
        record_dir: str | None = None,
        read_token: str | None = None,
        allowed_hosts: tuple[str, ...] = (),
        tls: ssl.SSLContext | None = None,
        mqtt_password_file: str | None = None,
    ) -> None:
        if len(sources) not in (1, len(gearboxes)):
            raise ValueError(
                f"{len(sources)} --source for {len(gearboxes)} gearbox(es) (--gearbox, then each --add-gearbox): "
                "give one source for all, or one each"
            )
        ids = [g.config.id for g in gearboxes]
        if len(set(ids)) != len(ids):
            raise ValueError(f"two gearboxes have the same id ({', '.join(ids)}): each gearbox needs its own")
        self.specs = {g.config.id: g for g in gearboxes}
        self.sources = sources
        self.db_path = db_path
        self.http = http
        self.token = token
        self.read_token = read_token  # None: reads open (refused beyond loopback by the CLI unless --open-reads)
        self.allowed_hosts = allowed_hosts  # Host header names besides IPs, localhost and this machine's
        self.tls = tls
        self.exit_when_done = exit_when_done
        self.metrics = ServiceMetrics()
        self.started = time.monotonic()
        self.stopping = threading.Event()
        self.url: str | None = None
        open_store(db_path).close()  # create or migrate the store once, before the threads open theirs
        self._reader = open_store(db_path, reader=True)
        self._reader_lock = threading.Lock()
        self.api: Any = None
        self.publisher: Any = None
        if mqtt_uri is not None:
            from ..publish.mqtt import MqttPublisher

            self.publisher = MqttPublisher(mqtt_uri, db_path, metrics=self.metrics, gearboxes=list(self.specs),
                                           password_file=mqtt_password_file)  # fmt: skip
        root = self.publisher.settings["root"] if self.publisher is not None else "gearwatch"
        self.workers: dict[str, GearboxWorker] = {}
        # the broker's messages are queued only for a broker: without --mqtt nothing would send or
        # trim them (measured: 725 rows, 1.72 MB, per 2 minutes of data)
        sinks = ("mqtt",) if self.publisher is not None else ()
        for i, g in enumerate(gearboxes):
            src = sources[i if len(sources) > 1 else 0]
            self.workers[g.config.id] = GearboxWorker(
                g.config, db_path, src.name, queue_items=queue_items, paced=src.paced, on_update=self._update,
                metrics=self.metrics, mqtt_root=root, record_dir=record_dir, sinks=sinks,
            )  # fmt: skip
        self._source_threads: list[threading.Thread] = []
        self.source_errors: dict[str, str] = {}  # source URI -> why it failed (or stalled)
        self._stalled: set[str] = set()  # of those, the sources that ended early rather than failed
        self._source_stop = threading.Event()

    # -- what the HTTP API asks -------------------------------------------------------------

    def _update(self, gearbox: str, points: list[dict[str, Any]], events: list[dict[str, Any]]) -> None:
        if self.api is not None:
            self.api.broadcast(gearbox, points, events)

    def health(self) -> dict[str, Any]:
        boxes = {gid: {"frames": w.state.frames, "error": w.state.error, "source_ended": w.state.source_ended,
                       "shed_samples": w.state.shed_samples} for gid, w in self.workers.items()}  # fmt: skip
        bad = any(b["error"] for b in boxes.values()) or bool(self.source_errors)
        mqtt = None
        if self.publisher is not None:
            p = self.publisher
            mqtt = {"connected": p.connected, "delivered": p.delivered, "dropped": p.dropped}
        return {"status": "degraded" if bad else "ok", "uptime_s": round(time.monotonic() - self.started, 3),
                "gearboxes": boxes, "sources": {s.uri: self.source_errors.get(s.uri, "ok") for s in self.sources},
                "mqtt": mqtt, "writes": bool(self.token), "reads": "token" if self.read_token else "open"}  # fmt: skip

    def read_events(self, gearbox: str, limit: int) -> list[dict[str, Any]]:
        from ..store.sqlite import event_id

        with self._reader_lock:
            events = self._reader.events(gearbox, limit=limit)
        return [e.to_dict() | {"event_id": event_id(e)} for e in events]

    def read_frames(
        self, gearbox: str, *, limit: int, from_ns: int | None = None, to_ns: int | None = None
    ) -> list[dict[str, Any]]:
        """Stored frames of `gearbox` in a data-time range (the API's history)."""
        with self._reader_lock:
            return self._reader.frames(gearbox, from_ns=from_ns, to_ns=to_ns, limit=limit)

    def reload(self) -> dict[str, Any]:
        """Re-read every gearbox's config and, only if all validate, apply their live parts
        (:data:`LIVE_SECTIONS`) to the running gearboxes; the answer says what was applied and what
        changed that needs a restart (kept as it runs until then)."""
        fresh: dict[str, GearboxSpec] = {}
        errors: list[str] = []
        for gid, spec in self.specs.items():
            try:
                new = spec.reloaded()
            except ConfigError as exc:
                errors += [str(p) for p in exc.problems] or [str(exc)]
                continue
            if new.config.id != gid:
                errors.append(f"{spec.files[0]}: the gearbox id changed from {gid!r} to {new.config.id!r} (restart to rename)")
            fresh[gid] = new
        if errors:
            log.warning("config reload rejected; the running config is kept", extra={"errors": errors})
            return {"reloaded": False, "errors": errors}
        restart: dict[str, list[str]] = {}
        applied: dict[str, list[str]] = {}
        for gid, new in fresh.items():
            old = self.specs[gid].config
            changed = [f.name for f in dataclasses.fields(old) if getattr(old, f.name) != getattr(new.config, f.name)]
            if [c for c in changed if c not in LIVE_SECTIONS]:
                restart[gid] = [c for c in changed if c not in LIVE_SECTIONS]
            if [c for c in changed if c in LIVE_SECTIONS]:
                applied[gid] = [c for c in changed if c in LIVE_SECTIONS]
            # what runs from now on: the new live sections on the running rest (a restart applies the rest)
            running = dataclasses.replace(old, **{name: getattr(new.config, name) for name in LIVE_SECTIONS})
            self.workers[gid].reload(running)
            self.specs[gid] = GearboxSpec(new.files, running)
        log.info("config reloaded", extra={"gearboxes": list(fresh), "applied": applied, "restart_needed": restart})
        return {"reloaded": True, "errors": [], "alarm_rules": {g: sorted(s.config.alarms) for g, s in fresh.items()},
                "applied": applied, "restart_needed": restart}  # fmt: skip

    # -- running ----------------------------------------------------------------------------

    def _read_source(self, spec: SourceSpec, workers: list[GearboxWorker]) -> None:
        from ingest.live import item_time_ns

        config = workers[0].config
        resume = [getattr(w, "engine", None) for w in workers]
        times = [e.last_time_ns for e in resume if e is not None and e.last_time_ns is not None]
        fast_until = min(times) if times and len(times) == len(workers) else None
        try:

            def caught_up() -> None:  # the replay's pace starts once the catch-up is evaluated
                for w in workers:
                    w.drain(self._source_stop)

            items, quality, why_ended = open_source(spec, options=source_options(config), stop=self._source_stop,
                                                    fast_until_ns=fast_until, caught_up=caught_up)  # fmt: skip
            log.info("reading the source", extra={"source": spec.uri, "gearboxes": [w.id for w in workers]})
            for w in workers:  # what the source itself counts (dropped CAN frames) reaches the frames
                if w.ready.is_set():
                    w.pipeline.source_quality = quality
            for item in items:
                catching_up = fast_until is not None and item_time_ns(item) <= fast_until
                for w in workers:
                    w.offer(item, wait=catching_up)
            if quality.errors:
                log.warning("the source had damage", extra={"source": spec.uri, "errors": quality.errors[:5]})
            fault = why_ended()
            if fault is not None:  # a recorder that stopped: not a normal end (health says it, 503)
                self.source_errors[spec.uri] = fault
                self._stalled.add(spec.uri)
                log.warning("the source ended early", extra={"source": spec.uri, "why": fault})
        except Exception as exc:
            self.source_errors[spec.uri] = f"{type(exc).__name__}: {exc}"
            log.error("the source failed", extra={"source": spec.uri, "error": self.source_errors[spec.uri]})
        finally:
            for w in workers:
                w.end()

    def store_size(self) -> int:
        """The store's size on disk, in bytes (the ``gearwatch_store_bytes`` gauge, read when scraped)."""
        with self._reader_lock:
            return self._reader.size_bytes()

    def start_pipelines(self) -> None:
        """Open every gearbox (each takes its writer lease: ServiceStartError when another service
        holds one), then start the publisher and the sources."""
        for w in self.workers.values():
            w.api_url = self.url or ""
            w.start()
        for w in self.workers.values():  # opened: the engines hold the resume point, the pipelines exist
            while not w.ready.wait(0.01) and w.state.error is None and not w.wait(0):
                pass
        refused = [str(w.lease_refused) for w in self.workers.values() if w.lease_refused is not None]
        if refused:  # the caller's shutdown stops the workers that did open
            raise ServiceStartError("; ".join(refused))
        for gid, worker in self.workers.items():
            self.metrics.pipeline_up.labels(gid).set_function(worker.up)
        self.metrics.store_bytes.set_function(self.store_size)
        if self.publisher is not None:
            self.publisher.start()
        groups = [list(self.workers.values())] if len(self.sources) == 1 else [[w] for w in self.workers.values()]
        for spec, workers in zip(self.sources, groups, strict=True):
            t = threading.Thread(target=self._read_source, args=(spec, workers), name=f"source-{spec.name}", daemon=True)
            t.start()
            self._source_threads.append(t)

    def done(self) -> bool:
        """Every source ended and every worker has committed its last frame (or died)."""
        workers_done = all(w.state.source_ended or w.state.error is not None for w in self.workers.values())
        return workers_done and not any(t.is_alive() for t in self._source_threads)

    def shutdown(self) -> None:
        """Stop the sources, let the workers commit what is queued, deliver the outbox, close."""
        self._source_stop.set()
        for t in self._source_threads:
            t.join(timeout=5)
        for w in self.workers.values():
            w.stop()
        for w in self.workers.values():
            w.wait(30)
        if self.publisher is not None and self.publisher.thread.ident is not None:  # started
            self.publisher.stop()
        with self._reader_lock:
            self._reader.close()
        log.info("stopped", extra={"frames": {g: w.state.frames for g, w in self.workers.items()}})

    async def _serve(self) -> None:
        from aiohttp import web

        from .http import build_app

        loop = asyncio.get_running_loop()
        if threading.current_thread() is threading.main_thread():  # a service inside a test runs on a thread
            for sig in (signal.SIGTERM, signal.SIGINT):
                loop.add_signal_handler(sig, self.stopping.set)
            loop.add_signal_handler(signal.SIGHUP, lambda: loop.run_in_executor(None, self.reload))
        runner = None
        if self.http is not None:
            app, self.api = build_app(self)
            self.api.loop = loop
            runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=2.0)
            await runner.setup()
            host, port = self.http
            site = web.TCPSite(runner, host, port, ssl_context=self.tls)
            try:
                await site.start()
            except OSError as exc:  # a port in use, an address not this machine's: said in one line
                await runner.cleanup()
                raise ServiceStartError(f"--http {host}:{port}: cannot listen there ({exc.strerror or exc})") from None
            sockets = getattr(site._server, "sockets", None) or ()
            bound = sockets[0].getsockname() if sockets else (host, port)
            shown = f"[{bound[0]}]" if ":" in str(bound[0]) else str(bound[0])
            self.url = f"{'https' if self.tls is not None else 'http'}://{shown}:{bound[1]}/"
            log.info("listening", extra={"url": self.url})
        try:
            self.start_pipelines()
            while not self.stopping.is_set():
                await asyncio.sleep(0.1)
                if self.exit_when_done and self.done():
                    break
                dead = {g: w.state.error for g, w in self.workers.items() if w.state.error is not None}
                if dead:  # a pipeline that stopped does not come back by itself: exit non-zero, for a supervisor
                    log.error("a gearbox's pipeline stopped: the service exits so that its supervisor restarts it",
                              extra={"gearboxes": dead})  # fmt: skip
                    break
                failed = {u: why for u, why in self.source_errors.items() if u not in self._stalled}
                if failed and self.done():  # a source that failed gives nothing more: the same, once committed
                    log.error("a source failed: the service exits so that its supervisor restarts it",
                              extra={"sources": failed})  # fmt: skip
                    break
        finally:
            if self.api is not None:
                self.api.close()
            await loop.run_in_executor(None, self.shutdown)
            if runner is not None:
                await runner.cleanup()

    def run(self) -> int:
        """Serve until SIGTERM/SIGINT (or, with ``exit_when_done``, the sources' end); 1 when a
        source failed or a worker died, else 0."""
        with contextlib.suppress(KeyboardInterrupt):
            asyncio.run(self._serve())
        return 1 if self.source_errors or any(w.state.error for w in self.workers.values()) else 0
