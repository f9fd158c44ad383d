"""``gearwatch inspect``: what a log holds, without analyzing it."""

from __future__ import annotations

import os
from typing import Any

from ingest import IngestError, McapSource, SampleBlock, open_log
from ingest.mcap_io import iter_raw_messages

__all__ = ["inspect_log"]


def inspect_log(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Channels (topic, schema, encoding, message and sample counts, rate, unit), time span, quality."""
    source = open_log(path)
    if not isinstance(source, McapSource):  # pragma: no cover - only MCAP is registered so far
        raise IngestError(f"{path}: inspect supports MCAP logs so far")
    channels: dict[str, dict[str, Any]] = {}
    t_min: int | None = None
    t_max: int | None = None
    for msg in iter_raw_messages(source.path, source.quality):
        topic = msg.channel.topic if msg.channel else f"<channel {msg.channel_id}>"
        entry = channels.setdefault(
            topic,
            {
                "topic": topic,
                "schema": msg.schema.name if msg.schema else "",
                "encoding": msg.channel.message_encoding if msg.channel else "",
                "messages": 0,
            },
        )
        entry["messages"] = int(entry["messages"]) + 1
        t_min = msg.log_time if t_min is None else min(t_min, msg.log_time)
        t_max = msg.log_time if t_max is None else max(t_max, msg.log_time)
    # Decode once more for sample counts, rates and units of the kinds gearwatch knows.
    decoded = McapSource(source.path)
    for item in decoded:
        found = channels.get(item.channel)
        if found is None:
            continue
        entry = found
        entry["unit"] = item.unit
        if isinstance(item, SampleBlock):
            entry["samples"] = int(entry.get("samples", 0)) + len(item.samples)
            entry["rate_hz"] = item.rate_hz
            t_max = max(t_max or item.end_ns, item.end_ns)
    q = source.quality
    return {
        "path": source.path,
        "bytes": q.bytes_total,
        "messages": q.messages,
        "start_ns": t_min,
        "end_ns": t_max,
        "duration_s": 0.0 if t_min is None or t_max is None else (t_max - t_min) / 1e9,
        "channels": sorted(channels.values(), key=lambda c: str(c["topic"])),
        "quality": {**q.to_dict(), **{k: v for k, v in decoded.quality.to_dict().items() if k == "skipped_by_reason"}},
    }
