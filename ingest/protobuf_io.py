"""Protobuf-encoded MCAP channels: the message type built from the schema's FileDescriptorSet (as
the MCAP protobuf profile stores it), then read through gearwatch's field convention:

* a message with a repeated numeric ``samples`` field and a numeric ``rate_hz`` field is a sample
  block (``start_ns`` if present, else the log time; ``unit`` if present);
* a message with a numeric ``value`` field is a scalar at the log time (``unit`` if present).

Any other protobuf type is passed over and counted, like an unknown schema.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .blocks import SampleBlock, ScalarSeries

__all__ = ["protobuf_decoder"]

_NUMERIC = {1, 2, 3, 4, 5, 6, 7, 13, 15, 16, 17, 18}  # FieldDescriptor.TYPE_* of numbers (not bool/string/bytes)


def _message_class(schema_name: str, data: bytes) -> Any:
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(data)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # add files once their dependencies are in (the set need not be ordered)
        added = [f for f in pending if all(_has_file(pool, d) for d in f.dependency)]
        if not added:
            raise ValueError(f"protobuf schema {schema_name}: unresolved imports {[list(f.dependency) for f in pending]}")
        for f in added:
            pool.Add(f)
            pending.remove(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def _has_file(pool: Any, name: str) -> bool:
    try:
        pool.FindFileByName(name)
    except KeyError:
        return False
    return True


def protobuf_decoder(schema_name: str, data: bytes) -> Any:
    """A decoder ``(message bytes, topic, log_time) -> SampleBlock | ScalarSeries`` for one protobuf
    schema, or None when the type follows neither convention. Raises ValueError for a schema that
    does not parse."""
    try:
        cls = _message_class(schema_name, data)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"protobuf schema {schema_name}: {exc}") from None
    fields = {f.name: f for f in cls.DESCRIPTOR.fields}

    def numeric(name: str, repeated: bool = False) -> bool:
        f = fields.get(name)
        if f is None or f.type not in _NUMERIC:
            return False
        is_repeated = f.is_repeated if hasattr(f, "is_repeated") else f.label == f.LABEL_REPEATED  # protobuf < 5
        return bool(is_repeated) == repeated

    has_unit = "unit" in fields
    if numeric("samples", repeated=True) and numeric("rate_hz"):
        has_start = numeric("start_ns")

        def block(payload: Any, topic: str, log_time: int) -> SampleBlock:
            m = cls.FromString(bytes(payload))
            rate = float(m.rate_hz)
            if not rate > 0:
                raise ValueError(f"rate_hz = {rate} is not positive")
            start = int(m.start_ns) if has_start and m.start_ns else log_time
            return SampleBlock(topic, start, rate, np.asarray(m.samples, dtype=np.float64), 0, m.unit if has_unit else "")

        return block
    if numeric("value"):

        def scalar(payload: Any, topic: str, log_time: int) -> ScalarSeries:
            m = cls.FromString(bytes(payload))
            unit = m.unit if has_unit else ""
            return ScalarSeries(topic, np.array([log_time], dtype=np.int64), np.array([float(m.value)]), unit)

        return scalar
    return None
