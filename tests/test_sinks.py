"""The output seam (issue 30 part 3): a sink registered by name gets every committed batch of a
``serve`` gearbox worker as neutral rows, and its outbox messages are stored in the batch's own
transaction. The expected values are the store's own rows, written by the same worker: what a sink
saw must be exactly what was committed."""

from __future__ import annotations

import json
import time

import pytest

from ingest import open_log
from monitor.publish import sinks as sink_seam
from monitor.publish.mqtt import MqttTopics
from monitor.store.backends import open_store
from monitor.store.sqlite import OutboxMessage


class Probe:
    """A sink that keeps what it was given, and queues one message per batch."""

    def __init__(self, config, **options):
        self.batches, self.items, self.closed = [], 0, False

    def item(self, item):
        self.items += 1

    def outbox(self, batch):
        return [(OutboxMessage("probe/batch", json.dumps({"frames": len(batch.rows)}), 1, False), None)]

    def written(self, batch):
        self.batches.append(batch)

    def close(self):
        self.closed = True


def _run_worker(gearbox, db, log_path, **kwargs):
    from monitor.service.gearbox import GearboxWorker

    w = GearboxWorker(gearbox, str(db), "probe-run", paced=False, queue_items=64, **kwargs)
    w.start()
    with open_log(str(log_path)) as log:
        n_items = 0
        for item in log:
            w.offer(item)
            n_items += 1
    w.end()
    deadline = time.monotonic() + 120
    while not w.state.source_ended and w.state.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    w.stop()
    w.wait(30)
    assert w.state.error is None, w.state.error
    return w, n_items


def test_a_registered_sink_gets_every_committed_batch_and_its_messages_share_the_transaction(
    rig_config, short_rig_log, tmp_path, monkeypatch
):
    probes = []

    def factory(config, **options):
        probes.append(Probe(config, **options))
        return probes[-1]

    monkeypatch.setitem(sink_seam.SINKS, "probe", factory)
    w, n_items = _run_worker(rig_config, tmp_path / "s.db", short_rig_log, sinks=("mqtt", "probe"))
    (probe,) = probes
    assert probe.closed and probe.items == n_items
    store = open_store(str(tmp_path / "s.db"))
    try:
        rows = [r for b in probe.batches for r in b.rows]
        assert len(rows) == store.frame_count(rig_config.id) == w.state.frames > 0
        events = [e.to_dict() for b in probe.batches for e in b.events]
        assert events and events == [e.to_dict() for e in store.events(rig_config.id)]
        # the probe's message of every batch was queued with it, in the mqtt sink's order
        queued = [m for m in store.outbox(limit=100_000) if m.topic == "probe/batch"]
        assert [json.loads(m.payload)["frames"] for m in queued] == [len(b.rows) for b in probe.batches]
        final = probe.batches[-1].states
        assert {a: s["state"] for a, s in final.items()} == {s["alarm"]: s["state"] for s in store.alarm_states(rig_config.id)}
    finally:
        store.close()


def test_the_mqtt_sink_maps_a_batch_to_the_documented_topics(rig_config):
    # monitor.publish.mqtt's docstring: state (retained, QoS 1), features/<channel> (retained,
    # QoS 0), twin (retained, QoS 0), alarms/<alarm> (QoS 1, not retained)
    from monitor.alarms.engine import AlarmEvent
    from monitor.publish.sinks import Batch

    row = {"frame": "run#3", "window": 3, "start_ns": 0, "end_ns": 10**9, "accel_pinion.rms": 4.5, "twin.s_b": float("nan")}
    ev = AlarmEvent(rig_config.id, "scuffing", 10**9, "raise", "normal", "unacknowledged", "alert", "high", 1.2, 1.5, "",
                    "run#3", "")  # fmt: skip
    state = {"state": "unacknowledged", "severity": "alert", "since_ns": 10**9, "last_value": 1.2, "raised": 1, "extra": 0}
    got = MqttTopics(rig_config).outbox(Batch(rig_config.id, [row], [ev], {"scuffing": state}))
    topics = {m.topic: (m.qos, m.retain, e is ev) for m, e in got}
    prefix = f"gearwatch/{rig_config.id}"
    accels = [s.name for s in rig_config.sensors_of("accelerometer")]
    assert topics == {
        **{f"{prefix}/features/{ch}": (0, True, False) for ch in accels},
        f"{prefix}/twin": (0, True, False),
        f"{prefix}/alarms/scuffing": (1, False, True),
        f"{prefix}/state": (1, True, False),
    }
    docs = {m.topic: json.loads(m.payload) for m, _ in got}
    assert docs[f"{prefix}/twin"]["s_b"] is None  # NaN is not JSON: null
    assert docs[f"{prefix}/features/accel_pinion"]["values"]["rms"] == 4.5
    assert docs[f"{prefix}/state"]["alarms"]["scuffing"] == {
        k: state[k] for k in ("state", "severity", "since_ns", "last_value", "raised")
    }
    assert "event_id" in docs[f"{prefix}/alarms/scuffing"]


def test_an_unknown_sink_is_named():
    with pytest.raises(ValueError, match=r"no output 'kafka'; known: mqtt, record"):
        sink_seam.open_sink("kafka", None)
