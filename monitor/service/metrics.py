"""The service's Prometheus metrics (prometheus_client), one registry per service.

Names follow Prometheus' conventions: a ``gearwatch_`` prefix, the unit as a suffix
(``_seconds``, ``_samples_total``, ``_newtons_per_meter``), counters ending in ``_total``, and a
``gearbox`` label on everything per gearbox.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["ServiceMetrics"]

_STATES = ("normal", "unacknowledged", "acknowledged", "rtn_unacknowledged", "latched", "shelved",
           "suppressed_by_design", "out_of_service")  # fmt: skip


class ServiceMetrics:
    """The metrics `gearwatch serve` exposes on ``/metrics``."""

    def __init__(self) -> None:
        from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

        self.registry = CollectorRegistry()
        r = self.registry
        self.frames_total = Counter("gearwatch_frames_processed_total", "Analysis windows processed", ["gearbox"], registry=r)
        self.shed_total = Counter("gearwatch_shed_samples_total", "Samples shed because a pipeline could not keep up",
                                  ["gearbox"], registry=r)  # fmt: skip
        self.events_total = Counter("gearwatch_alarm_events_total", "Alarm events stored", ["gearbox", "kind"], registry=r)
        self.queue_depth = Gauge("gearwatch_queue_depth_items", "Items waiting in a gearbox's queue", ["gearbox"], registry=r)
        self.latency = Histogram(
            "gearwatch_processing_latency_seconds",
            "From the arrival of a window's last sample to its frame, twin estimate and alarm events being stored",
            ["gearbox"],
            buckets=(0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0),
            registry=r,
        )
        self.alarms = Gauge("gearwatch_alarms", "Alarms in each ISA-18.2 state", ["gearbox", "state"], registry=r)
        self.stiffness = Gauge("gearwatch_twin_stiffness_newtons_per_meter", "The twin's mesh stiffness estimate",
                               ["gearbox"], registry=r)  # fmt: skip
        self.stiffness_dev = Gauge("gearwatch_twin_stiffness_deviation_ratio",
                                   "The stiffness estimate's deviation from the thermal path's prediction", ["gearbox"],
                                   registry=r)  # fmt: skip
        self.safety = Gauge("gearwatch_scuffing_safety_factor_ratio", "The scuffing safety factor S_B", ["gearbox"], registry=r)
        self.mismatch = Gauge("gearwatch_twin_model_mismatch", "1 while the twin's model does not explain the frames "
                              "(the stiffness gauges then hold their last told value)", ["gearbox"], registry=r)  # fmt: skip
        self.rul = Gauge("gearwatch_remaining_useful_life_hours", "The [life] section's remaining useful life: the "
                         "median and the interval's bounds", ["gearbox", "bound"], registry=r)  # fmt: skip
        self.store_bytes = Gauge("gearwatch_store_bytes", "The alarm store's size on disk (SQLite: the file and its "
                                 "write-ahead log; PostgreSQL: gearwatch's tables)", registry=r)  # fmt: skip
        self.pipeline_up = Gauge("gearwatch_pipeline_up", "1 while a gearbox's pipeline runs, 0 once it stopped",
                                 ["gearbox"], registry=r)  # fmt: skip
        self.mqtt_outbox = Gauge("gearwatch_mqtt_outbox_messages", "Messages waiting for the broker", registry=r)
        self.mqtt_connected = Gauge("gearwatch_mqtt_connected", "1 while connected to the broker", registry=r)
        self.mqtt_dropped = Counter("gearwatch_mqtt_dropped_messages_total",
                                    "Feature messages dropped from a full outbox (never alarm events)",
                                    registry=r)  # fmt: skip

    def frames(self, gearbox: str, n: int, latency_s: float, last: Mapping[str, Any], queue_items: int) -> None:
        self.frames_total.labels(gearbox).inc(n)
        self.latency.labels(gearbox).observe(latency_s)
        self.queue_depth.labels(gearbox).set(queue_items)
        for gauge, key in ((self.stiffness, "twin.stiffness_n_m"), (self.stiffness_dev, "twin.stiffness_dev_rel"),
                           (self.safety, "twin.s_b"), (self.mismatch, "twin.model_mismatch")):  # fmt: skip
            v = last.get(key)
            if isinstance(v, float) and math.isfinite(v):
                gauge.labels(gearbox).set(v)
        for bound, key in (("median", "life.rul_h"), ("low", "life.rul_low_h"), ("high", "life.rul_high_h")):
            v = last.get(key)
            if isinstance(v, float) and not math.isnan(v):  # +Inf: the trend does not head to the threshold
                self.rul.labels(gearbox, bound).set(v)

    def shed(self, gearbox: str, samples: int) -> None:
        self.shed_total.labels(gearbox).inc(samples)

    def events(self, gearbox: str, stored: Sequence[Any], states: Mapping[str, Mapping[str, Any]]) -> None:
        for e in stored:
            self.events_total.labels(gearbox, e.kind).inc()
        counts = dict.fromkeys(_STATES, 0)
        for s in states.values():
            counts[str(s["state"])] = counts.get(str(s["state"]), 0) + 1
        for state, n in counts.items():
            self.alarms.labels(gearbox, state).set(n)

    def exposition(self) -> tuple[bytes, str]:
        from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

        return generate_latest(self.registry), CONTENT_TYPE_LATEST
