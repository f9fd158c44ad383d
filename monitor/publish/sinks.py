"""The output seam: sinks fed neutral rows, each mapping them to its own topics or file.

A gearbox worker of ``serve`` hands every committed batch -- the frames as table rows
(:func:`monitor.core.frames.frame_row` with the ``twin.*`` columns), the alarm events and each
alarm's state after them -- to its sinks as one :class:`Batch`. A sink may add messages to the
store's outbox (:meth:`Sink.outbox`: written in the same transaction as the events they report,
delivered later from the store, so a crash loses or duplicates none) and may act once the batch is
stored (:meth:`Sink.written`). :data:`SINKS` names them: ``mqtt`` (:class:`.mqtt.MqttTopics`, the
broker's topics) and ``record`` (:class:`.mcap.McapRecording`, ``serve --record``). Another output
-- OPC UA, Kafka -- is one more module with one class and one line here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .batch import Batch, Sink

if TYPE_CHECKING:
    from ..config import GearboxConfig

__all__ = ["SINKS", "Batch", "Sink", "open_sink"]


SinkFactory = Callable[..., Sink]


def _mqtt(config: GearboxConfig, **options: Any) -> Sink:
    from .mqtt import MqttTopics

    return MqttTopics(config, root=options.get("mqtt_root", "gearwatch"))


def _record(config: GearboxConfig, **options: Any) -> Sink:
    from .mcap import McapRecording

    return McapRecording(config, options["record_dir"], source=options.get("source", ""))


SINKS: dict[str, SinkFactory] = {"mqtt": _mqtt, "record": _record}


def open_sink(name: str, config: GearboxConfig, **options: Any) -> Sink:
    """The sink `name` (:data:`SINKS`) for one gearbox."""
    try:
        factory = SINKS[name]
    except KeyError:
        raise ValueError(f"no output {name!r}; known: {', '.join(sorted(SINKS))}") from None
    return factory(config, **options)
