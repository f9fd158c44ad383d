"""MQTT fan-out of the service (paho-mqtt), from the store's outbox.

The gearbox workers never talk to the broker: they queue each message in the store's ``outbox``
in the same transaction as the events it reports. :class:`MqttPublisher` drains the outbox in
order on its own thread -- an alarm event (QoS 1) is deleted only when the broker has acknowledged
it (PUBACK), a feature update (QoS 0) when it is handed to the socket. While the broker is away the
messages wait on disk, bounded (``max_outbox``: the oldest feature updates are dropped first,
counted; alarm events never), and go out in their order when it returns; a kill -9 of the service
loses none either. Delivery is at least once: a message whose PUBACK was lost with the connection
is sent again, and every alarm message carries its ``event_id`` so a subscriber can drop the
repeat.

Topics (``gearwatch/<gearbox>/...``): ``state`` (retained, QoS 1: the alarm states and the last
frame), ``features/<channel>`` (retained, QoS 0: the last frame's indicators), ``twin`` and
``life`` (retained, QoS 0: the twin's outputs, the remaining useful life), ``alarms/<alarm>``
(QoS 1, not retained: each event once). ``gearwatch/status/<gearboxes>`` -- the service's own,
named by the ids of its gearboxes, comma-separated -- is ``online`` (retained) while the service is
connected and ``offline`` -- the last will, so the broker says it when the service dies -- after.
"""

from __future__ import annotations

import json
import logging
import threading
import time
import uuid
from typing import TYPE_CHECKING, Any
from urllib.parse import parse_qsl, urlsplit

from ..store.backends import open_store
from ..store.sqlite import OutboxMessage, event_id, finite_or_none
from .batch import Batch, Sink

if TYPE_CHECKING:
    from ..alarms.engine import AlarmEvent
    from ..config import GearboxConfig

__all__ = ["MqttPublisher", "MqttTopics", "parse_mqtt_uri", "topic_prefix"]

log = logging.getLogger("gearwatch.serve")


_STATE_KEYS = ("state", "severity", "since_ns", "last_value", "raised")


def topic_prefix(gearbox: str, root: str = "gearwatch") -> str:
    """The gearbox's MQTT topic tree: ``<root>/<gearbox>/...`` (``+ # /`` in an id become ``_``)."""
    safe = "".join("_" if ch in "+#/" else ch for ch in gearbox)
    return f"{root}/{safe}"


class MqttTopics(Sink):
    """The broker's topics of one gearbox (module docstring), as a sink
    (:class:`~monitor.publish.sinks.Sink`): each batch's messages go to the store's outbox with the
    batch, and :class:`MqttPublisher` delivers them."""

    def __init__(self, config: GearboxConfig, *, root: str = "gearwatch") -> None:
        self.id = config.id
        self.prefix = topic_prefix(config.id, root)
        self._channels = [s.name for s in config.sensors_of("accelerometer")]

    def outbox(self, batch: Batch) -> list[tuple[OutboxMessage, AlarmEvent | None]]:
        out: list[tuple[OutboxMessage, AlarmEvent | None]] = []
        for r in batch.rows:
            by_ch: dict[str, dict[str, float | None]] = {ch: {} for ch in self._channels}
            twin: dict[str, float | None] = {}
            life: dict[str, float | None] = {}
            for k, v in r.items():  # one pass over the frame's few hundred columns
                ch, dot, name = k.partition(".")
                if not dot:
                    continue
                if ch in by_ch:
                    by_ch[ch][name] = finite_or_none(v)
                elif ch == "twin":
                    twin[name] = finite_or_none(v)
                elif ch == "life":
                    life[name] = finite_or_none(v)
            for ch, values in by_ch.items():
                doc = {"gearbox": self.id, "frame": r["frame"], "end_ns": int(r["end_ns"]), "values": values}
                out.append((OutboxMessage(f"{self.prefix}/features/{ch}", json.dumps(doc), 0, True), None))
            if twin:
                doc = {"gearbox": self.id, "frame": r["frame"], "end_ns": int(r["end_ns"]), **twin}
                out.append((OutboxMessage(f"{self.prefix}/twin", json.dumps(doc), 0, True), None))
            if life:  # the remaining useful life (hours; null: none yet, or the trend does not head there)
                doc = {"gearbox": self.id, "frame": r["frame"], "end_ns": int(r["end_ns"]), **life}
                out.append((OutboxMessage(f"{self.prefix}/life", json.dumps(doc), 0, True), None))
        for e in batch.events:
            doc = e.to_dict() | {"event_id": event_id(e)}
            topic = f"{self.prefix}/alarms/{e.alarm or '_gearbox'}"
            out.append((OutboxMessage(topic, json.dumps(doc), 1, False), e))
        last = batch.rows[-1] if batch.rows else None
        state_doc = {
            "gearbox": self.id, "online": True, "frame": last["frame"] if last else None,
            "end_ns": int(last["end_ns"]) if last else batch.last_end_ns,
            "alarms": {k: {kk: v[kk] for kk in _STATE_KEYS} for k, v in batch.states.items()},
        }  # fmt: skip
        out.append((OutboxMessage(f"{self.prefix}/state", json.dumps(state_doc), 1, True), None))
        return out


class MqttUriError(ValueError):
    """A ``--mqtt`` the service cannot use."""


MQTT_USERNAME_ENV = "GEARWATCH_MQTT_USERNAME"
MQTT_PASSWORD_ENV = "GEARWATCH_MQTT_PASSWORD"
_TLS_OPTIONS = ("ca", "cert", "key")


def parse_mqtt_uri(uri: str, *, password_file: str | None = None) -> dict[str, Any]:
    """``mqtt://[user@]host[:port][/root]`` or, over TLS, ``mqtts://...`` (port 8883 unless given;
    ``?ca=FILE`` the CA bundle that signed the broker's certificate, default the system's;
    ``?cert=FILE&key=FILE`` a client certificate) as paho's connection settings. The password comes
    from `password_file` (its first line), else ``GEARWATCH_MQTT_PASSWORD``, else the URI -- where
    ``ps`` shows it to every user of the machine; the user name from the URI, else
    ``GEARWATCH_MQTT_USERNAME``."""
    import os

    p = urlsplit(uri)
    if p.scheme not in ("mqtt", "tcp", "mqtts", "ssl") or not p.hostname:
        raise MqttUriError(
            f"--mqtt {uri!r}: expected mqtt://HOST[:PORT][/ROOT] or mqtts://..., for example mqtt://127.0.0.1:1883"
        )
    tls = p.scheme in ("mqtts", "ssl")
    try:
        port = p.port or (8883 if tls else 1883)
    except ValueError:
        raise MqttUriError(f"--mqtt {uri!r}: the port is not a number") from None
    options = dict(parse_qsl(p.query))
    unknown = sorted(set(options) - set(_TLS_OPTIONS))
    if unknown or (options and not tls):
        what = f"unknown option {unknown[0]!r}" if unknown else "ca/cert/key are TLS options: mqtts://"
        raise MqttUriError(f"--mqtt {uri!r}: {what} (mqtts:// takes ?ca=FILE, ?cert=FILE&key=FILE)")
    if ("cert" in options) != ("key" in options):
        raise MqttUriError(f"--mqtt {uri!r}: cert and key go together (the client certificate and its key)")
    for key in _TLS_OPTIONS:
        if key in options and not os.path.isfile(options[key]):
            raise MqttUriError(f"--mqtt {uri!r}: {key}={options[key]}: no such file")
    password = p.password
    if password_file is not None:
        try:
            with open(password_file, encoding="utf-8") as fh:
                password = fh.readline().rstrip("\r\n")
        except OSError as exc:
            raise MqttUriError(f"--mqtt-password-file {password_file}: {exc.strerror or exc}") from None
    elif os.environ.get(MQTT_PASSWORD_ENV):
        password = os.environ[MQTT_PASSWORD_ENV]
    username = p.username or os.environ.get(MQTT_USERNAME_ENV) or None
    root = p.path.strip("/") or "gearwatch"
    return {"host": p.hostname, "port": port, "username": username, "password": password, "root": root,
            "tls": {k: options.get(k) for k in _TLS_OPTIONS} if tls else None}  # fmt: skip


class MqttPublisher:
    """Drains the outbox of the store at `db_path` to the broker (module docstring)."""

    def __init__(
        self,
        uri: str,
        db_path: str,
        *,
        client_id: str | None = None,
        max_outbox: int = 100_000,
        metrics: Any = None,
        ack_timeout_s: float = 5.0,
        gearboxes: list[str] | None = None,
        password_file: str | None = None,
    ) -> None:
        import paho.mqtt.client as mqtt

        self.settings = parse_mqtt_uri(uri, password_file=password_file)
        self.db_path = db_path
        self.max_outbox = max_outbox
        self.gearboxes = gearboxes  # whose messages this publisher delivers (a fleet store holds others')
        self.metrics = metrics
        self.ack_timeout_s = ack_timeout_s
        # one status topic per service, named by its gearboxes (stable across restarts): a shared
        # one was marked offline by whichever service stopped, though others ran
        self.status_topic = f"{self.settings['root']}/status/{','.join(sorted(gearboxes or [])) or 'all'}"
        self.delivered = 0
        self.dropped = 0
        self._stop = threading.Event()
        self._connected = threading.Event()
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id or f"gearwatch-{uuid.uuid4().hex[:8]}")
        if self.settings["username"]:
            self.client.username_pw_set(self.settings["username"], self.settings["password"])
        tls = self.settings["tls"]
        if tls is not None:  # the broker's certificate checked against `ca` (or the system's CAs), and its name
            import ssl

            self.client.tls_set(ca_certs=tls["ca"], certfile=tls["cert"], keyfile=tls["key"], tls_version=ssl.PROTOCOL_TLS_CLIENT)
        self.client.will_set(self.status_topic, "offline", qos=1, retain=True)
        self.client.reconnect_delay_set(min_delay=1, max_delay=4)
        self.client.on_connect = self._on_connect
        self.client.on_disconnect = self._on_disconnect
        self.thread = threading.Thread(target=self._run, name="mqtt-publisher", daemon=True)

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def _on_connect(self, client: Any, userdata: Any, flags: Any, reason: Any, properties: Any) -> None:
        if getattr(reason, "is_failure", False):
            log.warning("broker refused the connection", extra={"reason": str(reason)})
            return
        client.publish(self.status_topic, "online", qos=1, retain=True)
        self._connected.set()
        log.info("connected to the broker", extra={"host": self.settings["host"], "port": self.settings["port"]})

    def _on_disconnect(self, client: Any, userdata: Any, flags: Any, reason: Any, properties: Any) -> None:
        if self._connected.is_set() and not self._stop.is_set():
            log.warning("lost the broker; messages wait in the outbox", extra={"reason": str(reason)})
        self._connected.clear()

    def start(self) -> None:
        self.client.connect_async(self.settings["host"], self.settings["port"], keepalive=10)
        self.client.loop_start()
        self.thread.start()

    def stop(self, drain_s: float = 5.0) -> None:
        """Deliver what is queued (up to `drain_s` while connected), say ``offline``, disconnect."""
        deadline = time.monotonic() + drain_s
        store = open_store(self.db_path, reader=True)
        try:
            while time.monotonic() < deadline and self.connected and store.outbox_size(self.gearboxes) > 0:
                time.sleep(0.05)
        finally:
            store.close()
        self._stop.set()
        self.thread.join(timeout=5)
        if self.connected:
            self.client.publish(self.status_topic, "offline", qos=1, retain=True).wait_for_publish(timeout=2)
        self.client.disconnect()
        self.client.loop_stop()

    def _run(self) -> None:
        store = open_store(self.db_path)
        try:
            while not self._stop.is_set():
                dropped = store.trim_outbox(self.max_outbox, self.gearboxes)
                if dropped:
                    self.dropped += dropped
                    if self.metrics is not None:
                        self.metrics.mqtt_dropped.inc(dropped)
                    log.warning("outbox full: dropped the oldest feature updates", extra={"dropped": dropped})
                if self.metrics is not None:
                    self.metrics.mqtt_outbox.set(store.outbox_size(self.gearboxes))
                    self.metrics.mqtt_connected.set(1.0 if self.connected else 0.0)
                if not self.connected:
                    self._connected.wait(0.2)
                    continue
                batch = store.outbox(200, self.gearboxes)
                if not batch:
                    self._stop.wait(0.05)
                    continue
                done = self._send(batch)
                if done:
                    store.outbox_done(done)
                    self.delivered += len(done)
        except Exception:
            log.exception("the MQTT publisher failed")
        finally:
            store.close()

    def _send(self, batch: list[Any]) -> list[int]:
        """Publish `batch` in order; the ids the broker has. Stops at the first message that is not
        acknowledged (the rest wait, so the order holds)."""
        import paho.mqtt.client as mqtt

        done: list[int] = []
        for m in batch:
            if not self.connected:
                break
            info = self.client.publish(m.topic, m.payload, qos=m.qos, retain=m.retain)
            if info.rc != mqtt.MQTT_ERR_SUCCESS:
                break
            if m.qos > 0:
                try:
                    info.wait_for_publish(timeout=self.ack_timeout_s)
                except (RuntimeError, ValueError):
                    break
                if not info.is_published():
                    break
            done.append(m.id)
        return done
