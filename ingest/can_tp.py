"""Transport protocols: DBC messages longer than a classic frame, put together from their frames.

A DBC message longer than 8 bytes whose frames are classic CAN is sent in pieces. Two layouts
are put together here, each into one reassembled frame under the DBC message's id, so
:func:`ingest.can_io.decode_frames` decodes it like any other:

* **ISO-TP** (ISO 15765-2, UDS diagnostics; 11-bit ids): a first frame ``1L LL d...`` (12-bit
  length) and consecutive frames ``2N d...`` (N = 1, 2, ... modulo 16); single frames ``0L d...``.
  The payload kept is the first frame from its second byte (length byte, service, data) and each
  consecutive frame from its second byte — the layout the CSS Electronics ``tp_uds`` DBCs describe
  (``service`` at byte 1).
* **NMEA 2000 fast packets** (29-bit ids, matched by PGN): byte 0 holds a 3-bit sequence and a 5-bit
  frame counter; frame 0 carries the total length in byte 1 and data from byte 2, later frames
  data from byte 1.

29-bit ids are matched by J1939/NMEA 2000 PGN (priority and source address ignored; PDU1 PGNs
without their destination byte). A sequence that breaks off (a missing or repeated piece) is
dropped and counted. J1939's own TP.CM/TP.DT transport is not put together.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .blocks import DataQuality
from .can_io import MAX_DATA, CanFrames

__all__ = ["decode_log", "j1939_pgn", "reassemble_transport"]


def j1939_pgn(can_id: np.ndarray | int) -> np.ndarray:
    """Parameter group numbers of 29-bit ids: DP/EDP, PF, and PS when PF >= 240 (PDU2)."""
    ids = np.asarray(can_id, dtype=np.int64)
    pf = (ids >> 16) & 0xFF
    pgn = (ids >> 8) & 0x3FFFF
    return np.where(pf >= 240, pgn, pgn & 0x3FF00)


def _isotp(frames: CanFrames, idx: np.ndarray, q: DataQuality, name: str) -> list[tuple[int, bytes]]:
    out: list[tuple[int, bytes]] = []
    buf = bytearray()
    want = 0
    nxt = 0
    broken = 0
    for k in idx.tolist():
        d = bytes(frames.data[k, : frames.length[k]])
        if not d:
            continue
        kind = d[0] >> 4
        if kind == 0:  # single frame
            out.append((int(frames.time_ns[k]), d[: 1 + (d[0] & 0xF)]))
            buf, want = bytearray(), 0
        elif kind == 1 and len(d) >= 2:  # first frame
            broken += 1 if want else 0
            want = ((d[0] & 0xF) << 8) | d[1]
            buf = bytearray(d[1:])
            nxt = 1
        elif kind == 2 and want:
            if d[0] & 0xF != nxt % 16:
                broken += 1
                buf, want = bytearray(), 0
                continue
            buf += d[1:]
            nxt += 1
            if len(buf) >= want + 1:  # the kept length byte, then `want` bytes
                out.append((int(frames.time_ns[k]), bytes(buf[: want + 1])))
                buf, want = bytearray(), 0
    if broken:
        q.skipped_by_reason[f"ISO-TP sequence broken off ({name})"] = broken
    return out


def _fast_packet(frames: CanFrames, idx: np.ndarray, q: DataQuality, name: str) -> list[tuple[int, bytes]]:
    out: list[tuple[int, bytes]] = []
    broken = 0
    state: dict[int, tuple[int, int, int, bytearray]] = {}  # source id -> (sequence, next frame, total, data)
    for k in idx.tolist():
        d = bytes(frames.data[k, : frames.length[k]])
        if len(d) < 2:
            continue
        sender = int(frames.arbitration_id[k])
        seq, counter = d[0] >> 5, d[0] & 0x1F
        if counter == 0:
            if sender in state:
                broken += 1
            state[sender] = (seq, 1, d[1], bytearray(d[2:]))
        else:
            cur = state.get(sender)
            if cur is None or cur[0] != seq or cur[1] != counter:
                if cur is not None:
                    broken += 1
                    del state[sender]
                continue
            state[sender] = (seq, counter + 1, cur[2], cur[3] + d[1:])
        s = state[sender]
        if len(s[3]) >= s[2]:
            out.append((int(frames.time_ns[k]), bytes(s[3][: s[2]])))
            del state[sender]
    if broken:
        q.skipped_by_reason[f"fast-packet sequence broken off ({name})"] = broken
    return out


def reassemble_transport(frames: CanFrames, db: Any, *, quality: DataQuality | None = None) -> CanFrames:
    """The DBC's long messages put together from classic frames (ISO-TP for 11-bit ids, NMEA 2000
    fast packets for 29-bit ids matched by PGN), as frames under each message's own DBC id."""
    q = quality if quality is not None else frames.quality
    rows: list[tuple[int, int, bool, bytes]] = []
    pgns = j1939_pgn(frames.arbitration_id)
    data_frames = ~(frames.is_remote | frames.is_error)
    for m in db.messages:
        if int(m.length) <= 8:
            continue
        fid = int(m.frame_id)
        if m.is_extended_frame:
            idx = np.flatnonzero(data_frames & frames.is_extended & ~frames.is_fd & (pgns == j1939_pgn(fid)))
            pieces = _fast_packet(frames, idx, q, m.name)
        else:
            idx = np.flatnonzero(data_frames & ~frames.is_extended & ~frames.is_fd & (frames.arbitration_id == fid))
            pieces = _isotp(frames, idx, q, m.name)
        rows += [(t, fid, bool(m.is_extended_frame), payload) for t, payload in pieces]
    rows.sort(key=lambda r: r[0])
    n = len(rows)
    data = np.zeros((n, MAX_DATA), dtype=np.uint8)
    length = np.zeros(n, dtype=np.uint8)
    cut = 0
    for i, (_, _, _, payload) in enumerate(rows):
        p = payload[:MAX_DATA]
        cut += len(payload) > MAX_DATA
        data[i, : len(p)] = np.frombuffer(p, dtype=np.uint8)
        length[i] = len(p)
    if cut:
        q.skipped_by_reason["transport message longer than 64 bytes (cut)"] = cut
    return CanFrames(
        f"{frames.path} (transport messages)",
        np.array([r[0] for r in rows], dtype=np.int64),
        np.array([r[1] for r in rows], dtype=np.uint32),
        np.array([r[2] for r in rows], dtype=bool),
        np.ones(n, dtype=bool),  # carried as one long frame
        np.zeros(n, dtype=bool),
        np.zeros(n, dtype=bool),
        np.full(n, None, dtype=object),
        length,
        data,
        q,
    )


def decode_log(
    frames: CanFrames, db: Any, *, quality: DataQuality | None = None, ignore_ids: set[int] | None = None
) -> list[Any]:
    """Every DBC signal of a log: messages in one frame by their id (a 29-bit DBC message with no
    frame of its exact id matched by PGN, J1939 style), long messages through their transport
    protocol (:func:`reassemble_transport`). Frames of `ignore_ids` are decoded elsewhere (not
    counted as unknown)."""
    from .can_io import decode_frames

    q = quality if quality is not None else frames.quality
    long_ids = {int(m.frame_id) for m in db.messages if int(m.length) > 8 and not _has_fd(frames, int(m.frame_id))}
    present = set(frames.ids())
    by_pgn = [m for m in db.messages if m.is_extended_frame and int(m.length) <= 8 and int(m.frame_id) not in present]
    view = frames
    if by_pgn:
        ids = frames.arbitration_id.copy()
        pgns = j1939_pgn(ids)
        for m in by_pgn:
            ids[frames.is_extended & (pgns == j1939_pgn(int(m.frame_id)))] = int(m.frame_id)
        view = CanFrames(frames.path, frames.time_ns, ids, frames.is_extended, frames.is_fd, frames.is_remote,
                         frames.is_error, frames.channel, frames.length, frames.data, q)  # fmt: skip
    long_pgns = {int(j1939_pgn(i)) for i in long_ids if i > 0x7FF}
    skip = set(long_ids) | {int(i) for i in frames.ids() if i > 0x7FF and int(j1939_pgn(i)) in long_pgns} | (ignore_ids or set())
    direct = _Only(db, {int(m.frame_id) for m in db.messages} - long_ids)
    out = list(decode_frames(view, direct, quality=q, ignore_ids=skip))
    if long_ids:
        long_db = _Only(db, long_ids)
        out += decode_frames(reassemble_transport(frames, long_db, quality=q), long_db, quality=q)
    return out


def _has_fd(frames: CanFrames, fid: int) -> bool:
    return bool(np.any(frames.is_fd & (frames.arbitration_id == fid)))


class _Only:
    """A DBC's messages with the given ids."""

    def __init__(self, db: Any, ids: set[int]) -> None:
        self.messages = [m for m in db.messages if int(m.frame_id) in ids]
