"""MCAP in and out: gearwatch's own block schema, JSON scalars, and a damage-tolerant reader.

Layout written by :class:`McapLogWriter` (readable by the official ``mcap`` CLI and by Foxglove):

* high-rate channels: schema ``gearwatch_msgs/msg/SampleBlock`` (encoding ``ros2msg``), messages in
  ``cdr``; one message per block, ``log_time`` = time of the first sample;
* slow channels (temperature, speed, torque): schema ``gearwatch.Scalar`` (``jsonschema``), messages in
  ``json`` ``{"value": 41.2, "unit": "degC"}``, ``log_time`` = sample time.

:class:`McapSource` reads a file record by record and chunk by chunk, so memory stays bounded by one
chunk however long the recording is. A damaged or truncated file yields everything before the damage
and records the damage (file, byte offset, what) in its :class:`~ingest.blocks.DataQuality`.
"""

from __future__ import annotations

import io
import json
import math
import os
import struct
import tempfile
import time
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numba as nb
import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Schema
from mcap.writer import CompressionType, Writer

from ._files import publish
from .blocks import DataQuality, SampleBlock, ScalarSeries
from .errors import CorruptLogError, IngestError
from .source import Closing

__all__ = [
    "BLOCK_SCHEMA_NAME",
    "BLOCK_SCHEMA_TEXT",
    "SCALAR_SCHEMA_NAME",
    "McapLogWriter",
    "McapSource",
    "RawMessage",
    "decode_block_cdr",
    "encode_block_cdr",
    "iter_raw_messages",
]

BLOCK_SCHEMA_NAME = "gearwatch_msgs/msg/SampleBlock"
BLOCK_SCHEMA_TEXT = """\
# One contiguous, uniformly sampled block of one channel (gearwatch).
# The channel is the MCAP topic; samples are in the SI unit named by `unit`.
int64 start_ns      # time of samples[0], UTC nanoseconds
float64 rate_hz     # sampling rate
uint64 sequence     # block number within the channel
string unit         # for example "m/s^2"
float32[] samples
"""
SCALAR_SCHEMA_NAME = "gearwatch.Scalar"
SCALAR_SCHEMA = {
    "title": SCALAR_SCHEMA_NAME,
    "description": "One value of a slow channel (temperature, speed, torque); time is the log time.",
    "type": "object",
    "properties": {"value": {"type": "number"}, "unit": {"type": "string"}},
    "required": ["value"],
}

_CDR_LE_HEADER = b"\x00\x01\x00\x00"
_BLOCK_FIXED = struct.Struct("<qdQI")  # start_ns, rate_hz, sequence, len(unit)+1
_MESSAGE_HEADER = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_RECORD_HEADER = struct.Struct("<BQ")
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05
_OP_FOOTER, _OP_CHUNK = 0x02, 0x06
_PARSED = frozenset((_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK))
_MAGIC = b"\x89MCAP0\r\n"
# A chunk's uncompressed size is taken from its header; refuse sizes no real writer produces so a
# flipped bit cannot ask for a huge allocation.
_MAX_CHUNK_UNCOMPRESSED = 1 << 30
_MAX_COMPRESSION_RATIO = 1000


def encode_block_cdr(block: SampleBlock) -> bytes:
    """Serialize `block` as a CDR (little-endian) ``gearwatch_msgs/msg/SampleBlock`` message."""
    unit = block.unit.encode("utf-8") + b"\x00"
    head = _CDR_LE_HEADER + _BLOCK_FIXED.pack(int(block.start_ns), float(block.rate_hz), int(block.sequence), len(unit)) + unit
    pad = (-(len(head) - 4)) % 4  # CDR aligns relative to the end of the encapsulation header
    samples = np.ascontiguousarray(block.samples, dtype="<f4")
    return head + b"\x00" * pad + struct.pack("<I", samples.size) + samples.tobytes()


def decode_block_cdr(data: bytes | memoryview, channel: str) -> SampleBlock:
    """Decode a CDR ``SampleBlock`` message without copying its samples.

    Raises
    ------
    ValueError
        When the message is shorter than its own length fields say or the rate is not positive.
    """
    if len(data) < 4 + _BLOCK_FIXED.size or bytes(data[:2]) != b"\x00\x01":
        raise ValueError(f"not a little-endian CDR SampleBlock ({len(data)} bytes)")
    start_ns, rate_hz, sequence, unit_len = _BLOCK_FIXED.unpack_from(data, 4)
    pos = 4 + _BLOCK_FIXED.size
    if unit_len < 1 or pos + unit_len + 4 > len(data):
        raise ValueError(f"unit string length {unit_len} runs past the message end")
    unit = bytes(data[pos : pos + unit_len - 1]).decode("utf-8", errors="replace")
    pos += unit_len
    pos += (-(pos - 4)) % 4
    (count,) = struct.unpack_from("<I", data, pos)
    pos += 4
    if pos + 4 * count > len(data):
        raise ValueError(f"sample count {count} runs past the message end ({len(data)} bytes)")
    if not rate_hz > 0 or not math.isfinite(rate_hz):  # a Python float: math, not a numpy call per block
        raise ValueError(f"rate_hz={rate_hz} must be > 0")
    samples = np.frombuffer(data, dtype="<f4", count=count, offset=pos)
    return SampleBlock(channel, int(start_ns), float(rate_hz), samples, int(sequence), unit)


class McapLogWriter:
    """Write gearwatch blocks and scalars to an MCAP file.

    The file is written to a temporary name beside `path` and moved into place by :meth:`close`,
    so a crashed writer never leaves a half file under the final name (``atomic=False`` writes in
    place, for a log another process tails while it grows).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "run.mcap")
    >>> with McapLogWriter(path) as w:
    ...     w.write_block(SampleBlock("/accel", 0, 20000.0, np.zeros(100), unit="m/s^2"))
    ...     w.write_scalar("/oil_temp", 0, 40.0, "degC")
    >>> [type(item).__name__ for item in McapSource(path)]
    ['SampleBlock', 'ScalarSeries']
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        compression: str = "zstd",
        chunk_size: int = 256 << 10,
        atomic: bool = True,
        metadata: dict[str, str] | None = None,
    ) -> None:
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"{compression=} must be one of {sorted(kinds)}")
        self.path = Path(path)
        self._atomic = atomic
        if atomic:
            fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", dir=self.path.parent or ".")
            self._tmp: Path | None = Path(tmp)
            self._file: IO[bytes] = os.fdopen(fd, "wb")
        else:
            self._tmp = None
            self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
        self._writer.start(profile="", library="gearwatch")
        self._block_schema = self._writer.register_schema(BLOCK_SCHEMA_NAME, "ros2msg", BLOCK_SCHEMA_TEXT.encode())
        self._scalar_schema = self._writer.register_schema(SCALAR_SCHEMA_NAME, "jsonschema", json.dumps(SCALAR_SCHEMA).encode())
        self._channels: dict[str, int] = {}
        self._json_schemas: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        if metadata:
            self._writer.add_metadata("gearwatch", {str(k): str(v) for k, v in metadata.items()})
        self._closed = False

    def _channel(self, topic: str, schema_id: int, encoding: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            cid = self._writer.register_channel(topic, encoding, schema_id)
            self._channels[topic] = cid
        return cid

    def write_block(self, block: SampleBlock) -> None:
        """Append one high-rate block; its topic is ``block.channel``."""
        cid = self._channel(block.channel, self._block_schema, "cdr")
        seq = self._sequence.get(block.channel, 0)
        self._sequence[block.channel] = seq + 1
        self._writer.add_message(cid, int(block.start_ns), encode_block_cdr(block), int(block.start_ns), seq)

    def write_json(self, topic: str, schema_name: str, schema: Mapping[str, object], time_ns: int, doc: object) -> None:
        """Append one JSON message on `topic`, described by the JSON Schema `schema` (registered once
        under `schema_name`): self-describing for Foxglove and the other MCAP readers."""
        sid = self._json_schemas.get(schema_name)
        if sid is None:
            sid = self._json_schemas[schema_name] = self._writer.register_schema(
                schema_name, "jsonschema", json.dumps(schema).encode()
            )
        cid = self._channel(topic, sid, "json")
        payload = json.dumps(doc, allow_nan=False).encode()
        self._writer.add_message(cid, int(time_ns), payload, int(time_ns))

    def write_scalar(self, channel: str, time_ns: int, value: float, unit: str) -> None:
        """Append one value of a slow channel."""
        cid = self._channel(channel, self._scalar_schema, "json")
        payload = json.dumps({"value": float(value), "unit": unit}).encode()
        self._writer.add_message(cid, int(time_ns), payload, int(time_ns))

    def close(self) -> None:
        """Write the summary and move the file into place."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()  # type: ignore[no-untyped-call]  # the mcap library has no annotations
        self._file.close()
        if self._tmp is not None:
            publish(self._tmp, self.path)

    def flush(self) -> None:
        """Push the finished chunks to the file, so a reader following it sees them (the chunk
        being filled stays in memory until it is full or the writer closes)."""
        self._file.flush()

    def abort(self) -> None:
        """Close without keeping the file (used when the producer failed)."""
        if self._closed:
            return
        self._closed = True
        self._file.close()
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> McapLogWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


@dataclass(slots=True)
class Follow:
    """Reading a file that is still being written: poll every `poll_s` for more, and end after
    `idle_timeout_s` without growth (or when `stop` is set)."""

    poll_s: float = 0.05
    idle_timeout_s: float = 2.0
    stop: Any = None  # a threading.Event, or None
    idled: bool = False  # the reading ended because the file stopped growing (not at its footer, not stopped)

    def stopped(self) -> bool:
        return bool(self.stop is not None and self.stop.is_set())


class _GuardedStream:
    """A read-only file wrapper that refuses reads longer than what is left in the file.

    MCAP records carry 64-bit lengths; a damaged length must fail here, before anything allocates it.
    """

    def __init__(self, raw: IO[bytes], size: int, path: str, follow: Follow | None = None) -> None:
        self._raw = raw
        self._size = size
        self._path = path
        self.position = 0
        self.follow = follow

    def wait_for(self, n: int) -> bool:
        """In follow mode, wait until `n` more bytes exist (True) or the file stops growing for
        ``idle_timeout_s`` (False); otherwise whether they exist now."""
        if self._size - self.position >= n:
            return True
        if self.follow is None:
            return False
        idle = 0.0
        while True:
            self._size = os.fstat(self._raw.fileno()).st_size
            if self._size - self.position >= n:
                return True
            if self.follow.stopped():
                return False
            if idle >= self.follow.idle_timeout_s:
                self.follow.idled = True
                return False
            time.sleep(self.follow.poll_s)
            idle += self.follow.poll_s

    def read(self, n: int = -1) -> bytes:
        if n > 0 and self.follow is not None:
            self.wait_for(n)
        remaining = self._size - self.position
        if n < 0:
            n = remaining
        if n > remaining:
            raise CorruptLogError(
                self._path,
                self.position,
                f"a record asks for {n} bytes but only {remaining} remain (truncated file or damaged length)",
            )
        data = self._raw.read(n)
        self.position += len(data)
        if len(data) < n:
            raise CorruptLogError(self._path, self.position, "file ends inside a record (truncated)")
        return data

    def skip(self, n: int) -> None:
        """Pass over `n` bytes without reading them (refused past the end, like :meth:`read`)."""
        if self.follow is not None:
            self.wait_for(n)
        remaining = self._size - self.position
        if n > remaining:
            raise CorruptLogError(
                self._path,
                self.position,
                f"a record asks for {n} bytes but only {remaining} remain (truncated file or damaged length)",
            )
        self._raw.seek(n, os.SEEK_CUR)
        self.position += n


@dataclass(frozen=True, slots=True)
class RawMessage:
    """One message as stored, with its channel and schema (either may be ``None`` if never seen)."""

    channel: Channel | None
    schema: Schema | None
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: memoryview | bytes


def _decompress(chunk: Chunk, path: str, offset: int) -> bytes:
    if chunk.uncompressed_size > _MAX_CHUNK_UNCOMPRESSED or (
        chunk.compression and chunk.uncompressed_size > _MAX_COMPRESSION_RATIO * max(len(chunk.data), 1)
    ):
        raise CorruptLogError(path, offset, f"chunk claims {chunk.uncompressed_size} uncompressed bytes")
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    else:
        raise CorruptLogError(path, offset, f"unknown chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise CorruptLogError(path, offset, f"chunk decompressed to {len(data)} bytes, header says {chunk.uncompressed_size}")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CorruptLogError(path, offset, "chunk CRC mismatch (bit flip or overwritten data)")
    return data


def iter_raw_messages(path: str | os.PathLike[str], quality: DataQuality | None = None) -> Iterator[RawMessage]:
    """Every message of an MCAP file in file order, with schema and channel, in bounded memory.

    Damage does not raise: the messages before it are yielded and the damage is recorded in
    `quality` (``truncated`` set, the error text naming file and byte offset). A chunk whose CRC
    does not match is skipped and counted, and reading goes on with the next record.
    """
    for item in _iter_items(path, quality, None):
        assert isinstance(item, RawMessage)  # no batch: one RawMessage per message
        yield item


def _iter_items(
    path: str | os.PathLike[str],
    quality: DataQuality | None,
    batch: Callable[[Channel | None, Schema | None], bool] | None,
    follow: Follow | None = None,
) -> Iterator[RawMessage | MessageRun]:
    """:func:`iter_raw_messages`, with the channels `batch` accepts (given channel and schema) coming out of
    chunks as :class:`MessageRun` instead of one :class:`RawMessage` per message. With `follow`, a
    file still being written is read as it grows, and its end without a footer is not damage."""
    spath = os.fspath(path)
    q = quality if quality is not None else DataQuality(spath)
    try:
        size = os.path.getsize(spath)
    except OSError as exc:
        raise IngestError(f"{spath}: cannot open: {exc.strerror}") from exc
    q.bytes_total = size
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(spath, "rb", buffering=0 if follow is not None else 1 << 20) as raw:
        guarded = _GuardedStream(raw, size, spath, follow)
        try:
            magic = guarded.read(len(_MAGIC)) if guarded.wait_for(len(_MAGIC)) else raw.read()
            if not magic:
                raise CorruptLogError(spath, 0, "the file is empty (0 bytes)")
            if magic != _MAGIC:
                raise CorruptLogError(spath, 0, f"starts with {bytes(magic[:8])!r}, not the MCAP magic (not an MCAP file)")
            while True:
                offset = guarded.position
                if not guarded.wait_for(1):
                    if follow is not None:
                        break  # the writer paused longer than the idle timeout: the stream ends here
                    raise CorruptLogError(spath, offset, "file ends without a footer (truncated)")
                if follow is not None and not guarded.wait_for(_RECORD_HEADER.size):
                    break
                head = guarded.read(_RECORD_HEADER.size)
                op, length = _RECORD_HEADER.unpack(head)
                if follow is not None and not guarded.wait_for(length):
                    break  # a record still being written when the writer went quiet
                q.records += 1
                if op not in _PARSED:
                    # index, statistics, attachments, metadata, summary offsets: passed over unread
                    guarded.skip(length)
                    q.bytes_read = guarded.position
                    if op == _OP_FOOTER:
                        if guarded.read(len(_MAGIC)) != _MAGIC:
                            raise CorruptLogError(spath, guarded.position - len(_MAGIC), "footer not followed by the MCAP magic")
                        break
                    continue
                body = guarded.read(length)
                q.bytes_read = guarded.position
                if op == _OP_MESSAGE:
                    if length < _MESSAGE_HEADER.size:
                        raise CorruptLogError(spath, offset, f"message record of {length} bytes, shorter than its header")
                    cid, seq, log_time, publish_time = _MESSAGE_HEADER.unpack_from(body, 0)
                    yield _raw(cid, seq, log_time, publish_time, memoryview(body)[_MESSAGE_HEADER.size :], channels, schemas, q)
                    continue
                stream = ReadDataStream(io.BytesIO(body))
                if op == _OP_SCHEMA:
                    schema = Schema.read(stream)
                    schemas[schema.id] = schema
                elif op == _OP_CHANNEL:
                    channel = Channel.read(stream)
                    channels[channel.id] = channel
                else:  # a chunk
                    chunk = Chunk.read(stream)
                    try:
                        data = _decompress(chunk, spath, offset)
                    except CorruptLogError as exc:
                        q.skip("damaged chunk", str(exc))
                        continue
                    except Exception as exc:  # the compressors raise their own error types
                        q.skip("damaged chunk", f"{spath} at byte {offset}: chunk does not decompress: {exc}")
                        continue
                    yield from _iter_chunk(data, spath, offset, schemas, channels, q, batch)
        except CorruptLogError as exc:
            _damaged(q, exc)
        except (McapError, ValueError, struct.error, UnicodeDecodeError, EOFError, OSError) as exc:
            _damaged(q, CorruptLogError(spath, guarded.position, _describe(exc)))
        q.bytes_read = guarded.position


def _describe(exc: BaseException) -> str:
    name = type(exc).__name__
    text = str(exc)
    if name == "EndOfFile" or isinstance(exc, EOFError):
        return "file ends inside a record (truncated)"
    return f"{name}: {text}" if text else name


def _damaged(q: DataQuality, exc: CorruptLogError) -> None:
    q.truncated = True
    q.error(str(exc))


def _raw(
    channel_id: int,
    sequence: int,
    log_time: int,
    publish_time: int,
    data: memoryview | bytes,
    channels: dict[int, Channel],
    schemas: dict[int, Schema],
    q: DataQuality,
) -> RawMessage:
    channel = channels.get(channel_id)
    schema = schemas.get(channel.schema_id) if channel is not None else None
    topic = channel.topic if channel is not None else f"<channel {channel_id}>"
    q.messages += 1
    q.messages_by_channel[topic] = q.messages_by_channel.get(topic, 0) + 1
    return RawMessage(channel, schema, channel_id, sequence, log_time, publish_time, data)


@dataclass(frozen=True, slots=True)
class MessageRun:
    """Consecutive messages of one channel with one length, from one chunk: ``rows[i]`` is message
    i's data (a view-free copy, shape (messages, length)), ``log_time[i]`` its log time."""

    channel: Channel | None
    schema: Schema | None
    channel_id: int
    rows: np.ndarray
    log_time: np.ndarray


@nb.njit(cache=True)
def _chunk_records(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Opcode, body start and body length of every record in a decompressed chunk; the byte
    offset of a record that runs past the end (-1 if none)."""
    n = len(buf)
    cap = n // 9 + 1
    ops = np.empty(cap, np.uint8)
    starts = np.empty(cap, np.int64)
    lengths = np.empty(cap, np.int64)
    k = 0
    pos = 0
    while pos + 9 <= n:
        length = 0
        for b in range(8):
            length |= int(buf[pos + 1 + b]) << (8 * b)
        if length < 0 or pos + 9 + length > n:
            return ops[:k], starts[:k], lengths[:k], pos
        ops[k] = buf[pos]
        starts[k] = pos + 9
        lengths[k] = length
        k += 1
        pos += 9 + length
    return ops[:k], starts[:k], lengths[:k], -1


def _le(buf: np.ndarray, at: np.ndarray, size: int) -> np.ndarray:
    """Little-endian unsigned integers of `size` bytes at offsets `at` (vectorized)."""
    cols = buf[at[:, None] + np.arange(size)]
    return np.ascontiguousarray(cols).view(f"<u{size}")[:, 0]


def _iter_chunk(
    data: bytes,
    path: str,
    chunk_offset: int,
    schemas: dict[int, Schema],
    channels: dict[int, Channel],
    q: DataQuality,
    batch: Callable[[Channel | None, Schema | None], bool] | None = None,
) -> Iterator[RawMessage | MessageRun]:
    """The messages of one decompressed chunk, record headers found by one compiled scan and
    message headers read for all messages at once. Channels for which `batch` says so come as
    :class:`MessageRun` (no Python object per message)."""
    buf = np.frombuffer(data, np.uint8)
    ops, starts, lengths, bad_at = _chunk_records(buf)
    view = memoryview(data)
    is_msg = (ops == _OP_MESSAGE) & (lengths >= _MESSAGE_HEADER.size)
    others = np.flatnonzero(~is_msg)
    bounds = [*others.tolist(), len(ops)]
    i = 0
    for stop_at in bounds:
        if stop_at > i:  # messages i .. stop_at - 1
            st = starts[i:stop_at]
            cids = _le(buf, st, 2).astype(np.int64)
            logs = _le(buf, st + 6, 8)
            lens = lengths[i:stop_at] - _MESSAGE_HEADER.size
            seqs = _le(buf, st + 2, 4).tolist()
            pubs = _le(buf, st + 14, 8).tolist()
            log_list, len_list, st_list = logs.tolist(), lens.tolist(), st.tolist()
            cuts = np.flatnonzero((np.diff(cids) != 0) | (np.diff(lens) != 0)) + 1
            for a, b in zip([0, *cuts.tolist()], [*cuts.tolist(), len(st)], strict=True):
                cid = int(cids[a])
                q.records += b - a
                channel = channels.get(cid)
                schema = schemas.get(channel.schema_id) if channel is not None else None
                if batch is not None and batch(channel, schema):
                    topic = channel.topic if channel is not None else f"<channel {cid}>"
                    q.messages += b - a
                    q.messages_by_channel[topic] = q.messages_by_channel.get(topic, 0) + (b - a)
                    first = st[a:b] + _MESSAGE_HEADER.size
                    rows = buf[first[:, None] + np.arange(int(lens[a]))]
                    yield MessageRun(channel, schema, cid, rows, logs[a:b].astype(np.int64))
                    continue
                for k in range(a, b):
                    body = st_list[k] + _MESSAGE_HEADER.size
                    yield _raw(cid, seqs[k], log_list[k], pubs[k], view[body : body + len_list[k]], channels, schemas, q)
        if stop_at < len(ops):
            op, at, length = int(ops[stop_at]), int(starts[stop_at]), int(lengths[stop_at])
            q.records += 1
            if op in (_OP_SCHEMA, _OP_CHANNEL):
                sub = ReadDataStream(io.BytesIO(view[at : at + length]))
                try:
                    if op == _OP_SCHEMA:
                        schema = Schema.read(sub)
                        schemas[schema.id] = schema
                    else:
                        channel = Channel.read(sub)
                        channels[channel.id] = channel
                except (McapError, struct.error, UnicodeDecodeError, ValueError) as exc:
                    q.skip("damaged record", f"{path}: record in chunk at byte {chunk_offset}: {_describe(exc)}")
        i = stop_at + 1
    if bad_at >= 0:
        q.skip("damaged chunk", f"{path}: record at byte {bad_at} of the chunk at byte {chunk_offset} runs past the chunk end")


Decoded = SampleBlock | ScalarSeries
Decoder = Callable[[RawMessage, str], Decoded]


def _decode_scalar(msg: RawMessage, topic: str) -> ScalarSeries:
    obj = json.loads(bytes(msg.data))
    if not isinstance(obj, dict) or "value" not in obj:
        raise ValueError("JSON scalar has no 'value' key")
    value = float(obj["value"])
    unit = str(obj.get("unit", ""))
    return ScalarSeries(topic, np.array([msg.log_time], dtype=np.int64), np.array([value]), unit)


def _decode_block(msg: RawMessage, topic: str) -> SampleBlock:
    return decode_block_cdr(msg.data, topic)


# (schema encoding, schema name, message encoding) -> decoder. Later readers (ROS 2 Imu,
# Temperature, protobuf) register here.
DECODERS: dict[tuple[str, str, str], Decoder] = {
    ("ros2msg", BLOCK_SCHEMA_NAME, "cdr"): _decode_block,
    ("jsonschema", SCALAR_SCHEMA_NAME, "json"): _decode_scalar,
}


def _decode_temperature(msg: RawMessage, topic: str) -> ScalarSeries:
    from .ros2 import decode_temperature

    return decode_temperature(msg.data, topic, msg.log_time)


DECODERS[("ros2msg", "sensor_msgs/msg/Temperature", "cdr")] = _decode_temperature
# Decoders that gather many messages into one block (one sample per message): schema name -> kind.
BATCH_SCHEMAS = {("ros2msg", "sensor_msgs/msg/Imu", "cdr"): "imu"}


def _bag_file_names(meta: Path) -> list[str]:
    """The files a rosbag2 ``metadata.yaml`` lists (``rosbag2_bagfile_information.relative_file_paths``)."""
    import yaml

    try:
        doc = yaml.safe_load(meta.read_text(encoding="utf-8", errors="replace"))
    except yaml.YAMLError as exc:
        raise IngestError(f"{meta}: not valid YAML ({exc})") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    names = info.get("relative_file_paths") if isinstance(info, dict) else None
    if names is None:
        return []
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise IngestError(f"{meta}: rosbag2_bagfile_information.relative_file_paths = {names!r}: expected a list of file names")
    return names


def recording_files(path: str | os.PathLike[str]) -> list[Path]:
    """The MCAP files of one recording: the file itself, or a rosbag2 folder's files in the order its
    ``metadata.yaml`` lists them (``relative_file_paths``), else its ``*.mcap`` files by name."""
    p = Path(path)
    if not p.is_dir():
        return [p]
    meta = p / "metadata.yaml"
    listed = [p / name for name in _bag_file_names(meta)] if meta.is_file() else []
    files = [f for f in listed if f.suffix == ".mcap"] or sorted(p.glob("*.mcap"))
    if not files:
        raise IngestError(f"{p}: a folder with no .mcap files (and no metadata.yaml naming any)")
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise IngestError(f"{p}: metadata.yaml lists files that are not there: {missing}")
    return files


class McapSource(Closing):
    """Iterate an MCAP recording as :class:`SampleBlock` and :class:`ScalarSeries` items.

    Parameters
    ----------
    path : path-like
        An MCAP file, or a folder holding one recording split over several files (a rosbag2 bag:
        the files of ``metadata.yaml``, else every ``*.mcap`` by name), read as one.
    topics : collection of str, optional
        Only these topics; others are passed over (and counted as ``"topic not selected"``).
    sample_rates_hz : dict, optional
        Sample rate of per-sample topics (ROS 2 Imu), by topic or axis channel; by default the
        mean step of the header stamps.
    follow : Follow, optional
        Read a file that is still being written (``McapLogWriter(..., atomic=False)``, another
        recorder) as it grows, until it is finished or stays the same size for the idle timeout.

    Known schemas: gearwatch's SampleBlock and JSON scalars, ROS 2 ``sensor_msgs/msg/Imu`` (its three
    linear acceleration axes as ``<topic>/linear_acceleration/x|y|z``) and
    ``sensor_msgs/msg/Temperature``, and protobuf types with gearwatch's fields
    (:mod:`ingest.protobuf_io`). Messages whose schema gearwatch does not know are counted in
    ``quality.skipped_by_reason``; messages that fail to decode are counted and the first few named
    (topic, log time, reason). Attachments and metadata records are passed over. After iteration
    ``quality`` tells whether the recording was complete.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        topics: set[str] | None = None,
        *,
        sample_rates_hz: dict[str, float] | None = None,
        follow: Follow | None = None,
    ) -> None:
        self.follow = follow
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise IngestError(f"{self.path}: no such file")
        self.files = recording_files(self.path)
        self.topics = topics
        self.sample_rates_hz = sample_rates_hz
        self.quality = DataQuality(self.path)

    def __iter__(self) -> Iterator[Decoded]:
        from .ros2 import ImuDecoder, imu_rate

        q = self.quality
        batch: dict[str, ImuDecoder] = {}

        def bulk(channel: Channel | None, schema: Schema | None) -> bool:
            if channel is None or schema is None or (self.topics is not None and channel.topic not in self.topics):
                return False
            return (schema.encoding, schema.name, channel.message_encoding) in BATCH_SCHEMAS

        for file in self.files:
            decoders: dict[int, Decoder | str | None] = {}
            for msg in _iter_items(file, q, bulk, self.follow):
                if isinstance(msg, MessageRun):
                    assert msg.channel is not None
                    topic = msg.channel.topic
                    imu = batch.get(topic)
                    if imu is None:
                        imu = batch[topic] = ImuDecoder(topic, q, imu_rate(self.sample_rates_hz, topic))
                    yield from imu.add_rows(msg.rows, msg.log_time)
                    continue
                decoder = decoders.get(msg.channel_id, _UNSET)
                if decoder is _UNSET:
                    decoder = self._choose(msg)
                    decoders[msg.channel_id] = decoder
                if decoder is None:
                    topic = msg.channel.topic if msg.channel else f"<channel {msg.channel_id}>"
                    if self.topics is not None and topic not in self.topics:
                        q.skip("topic not selected")
                    else:
                        schema = msg.schema.name if msg.schema else "<none>"
                        q.skip(f"unknown schema {schema!r}")
                    continue
                assert msg.channel is not None  # a decoder is only chosen for a known channel
                topic = msg.channel.topic
                try:
                    if isinstance(decoder, str):
                        imu = batch.get(topic)
                        if imu is None:
                            imu = batch[topic] = ImuDecoder(topic, q, imu_rate(self.sample_rates_hz, topic))
                        yield from imu.add(msg.data, msg.log_time)
                    else:
                        yield decoder(msg, topic)
                except (ValueError, UnicodeDecodeError, struct.error) as exc:
                    q.skip("undecodable message", f"{file}: topic {topic!r} at log time {msg.log_time} ns: {exc}")
        for topic, imu in batch.items():
            try:
                yield from imu.finish()
            except ValueError as exc:
                q.skip("undecodable message", f"{self.path}: topic {topic!r}: {exc}")

    def _choose(self, msg: RawMessage) -> Decoder | str | None:
        if msg.channel is None or msg.schema is None:
            return None
        if self.topics is not None and msg.channel.topic not in self.topics:
            return None
        if msg.schema.encoding == "protobuf" and msg.channel.message_encoding == "protobuf":
            return self._protobuf(msg.schema)
        key = (msg.schema.encoding, msg.schema.name, msg.channel.message_encoding)
        return BATCH_SCHEMAS.get(key) or DECODERS.get(key)

    def _protobuf(self, schema: Schema) -> Decoder | None:
        from .protobuf_io import protobuf_decoder

        try:
            decode = protobuf_decoder(schema.name, bytes(schema.data))
        except ValueError as exc:
            self.quality.error(f"{self.path}: {exc}")
            return None
        if decode is None:
            return None

        def run(msg: RawMessage, topic: str) -> Decoded:
            result: SampleBlock | ScalarSeries = decode(msg.data, topic, msg.log_time)
            return result

        return run


_UNSET: Any = object()
