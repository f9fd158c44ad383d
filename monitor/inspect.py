"""``gearwatch inspect``: what a log holds, without analyzing it."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ingest import IngestError, McapSource, SampleBlock, can_io, open_log
from ingest.mcap_io import iter_raw_messages

__all__ = ["inspect_can_log", "inspect_log"]


def inspect_log(path: str | os.PathLike[str], *, dbc: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Channels (topic, schema, encoding, message and sample counts, rate, unit), time span, quality.

    A CAN log (see :func:`inspect_can_log`) lists its ids instead, decoded through `dbc` if given.
    """
    if can_io.is_can_log(path):
        return inspect_can_log(path, dbc=dbc)
    if dbc is not None:
        raise IngestError(f"{path}: --dbc applies to CAN logs ({', '.join(can_io.CAN_SUFFIXES)}), not to this file")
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


def inspect_can_log(path: str | os.PathLike[str], *, dbc: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """A CAN log's ids (frame counts, median rate, payload lengths, extended/FD flags, time span) and,
    with a DBC, each id's message and signals (name, unit, decoded count, range, choices)."""
    frames = can_io.read_can_log(path)
    db = can_io.load_dbc(dbc) if dbc is not None else None
    decoded: dict[int, list[can_io.DecodedSignal]] = {}
    if db is not None:
        for sig in can_io.decode_frames(frames, db):
            decoded.setdefault(sig.arbitration_id, []).append(sig)
    messages = {int(m.frame_id): m for m in db.messages} if db is not None else {}
    ids = []
    for fid in frames.ids():
        idx = frames.select(fid)
        t = frames.time_s[idx]
        entry: dict[str, Any] = {
            "id": f"0x{fid:X}",
            "arbitration_id": fid,
            "extended": bool(frames.is_extended[idx].any()),
            "fd": bool(frames.is_fd[idx].any()),
            "frames": len(idx),
            "rate_hz": can_io.frame_rate_hz(t),
            "lengths": sorted({int(v) for v in frames.length[idx]}),
            "first_s": float(t[0]),
            "last_s": float(t[-1]),
        }
        message = messages.get(fid)
        if message is not None:
            entry["message"] = message.name
            entry["signals"] = [
                {
                    "name": s.name,
                    "unit": s.unit,
                    "values": len(s.values),
                    "min": float(np.min(s.values)) if len(s.values) else None,
                    "max": float(np.max(s.values)) if len(s.values) else None,
                    **({"choices": {str(k): v for k, v in s.choices.items()}} if s.choices else {}),
                }
                for s in decoded.get(fid, [])
            ]
        ids.append(entry)
    q = frames.quality
    t_all = frames.time_s
    return {
        "path": frames.path,
        "format": "can",
        "dbc": None if dbc is None else os.fspath(dbc),
        "bytes": q.bytes_total,
        "messages": len(frames),
        "start_s": float(t_all.min()) if len(t_all) else None,
        "end_s": float(t_all.max()) if len(t_all) else None,
        "duration_s": float(t_all.max() - t_all.min()) if len(t_all) else 0.0,
        "can_ids": ids,
        "remote_frames": int(np.count_nonzero(frames.is_remote)),
        "error_frames": int(np.count_nonzero(frames.is_error)),
        "quality": q.to_dict(),
    }
