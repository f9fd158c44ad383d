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
import os
import struct
import tempfile
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from ._files import publish
from .blocks import DataQuality, SampleBlock, ScalarSeries
from .errors import CorruptLogError, IngestError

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
# A chunk's uncompressed size is taken from its header; refuse sizes no real writer produces so a
# flipped bit cannot ask for a huge allocation.
_MAX_CHUNK_UNCOMPRESSED = 1 << 30
_MAX_COMPRESSION_RATIO = 1000


def encode_block_cdr(block: SampleBlock) -> bytes:
    """Serialize `block` as a CDR (little-endian) ``gearwatch_msgs/msg/SampleBlock`` message."""
    unit = block.unit.encode("utf-8") + b"\x00"
    head = (
        _CDR_LE_HEADER
        + _BLOCK_FIXED.pack(int(block.start_ns), float(block.rate_hz), int(block.sequence), len(unit))
        + unit
    )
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
    if not rate_hz > 0 or not np.isfinite(rate_hz):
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
        self._scalar_schema = self._writer.register_schema(
            SCALAR_SCHEMA_NAME, "jsonschema", json.dumps(SCALAR_SCHEMA).encode()
        )
        self._channels: dict[str, int] = {}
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
        self._writer.finish()
        self._file.close()
        if self._tmp is not None:
            publish(self._tmp, self.path)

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


class _GuardedStream:
    """A read-only file wrapper that refuses reads longer than what is left in the file.

    MCAP records carry 64-bit lengths; a damaged length must fail here, before anything allocates it.
    """

    def __init__(self, raw: IO[bytes], size: int, path: str) -> None:
        self._raw = raw
        self._size = size
        self._path = path
        self.position = 0

    def read(self, n: int = -1) -> bytes:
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
        return data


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
        raise CorruptLogError(
            path, offset, f"chunk decompressed to {len(data)} bytes, header says {chunk.uncompressed_size}"
        )
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CorruptLogError(path, offset, "chunk CRC mismatch (bit flip or overwritten data)")
    return data


def iter_raw_messages(path: str | os.PathLike[str], quality: DataQuality | None = None) -> Iterator[RawMessage]:
    """Every message of an MCAP file in file order, with schema and channel, in bounded memory.

    Damage does not raise: the messages before it are yielded and the damage is recorded in
    `quality` (``truncated`` set, the error text naming file and byte offset). A chunk whose CRC
    does not match is skipped and counted, and reading goes on with the next record.
    """
    spath = os.fspath(path)
    q = quality if quality is not None else DataQuality(spath)
    try:
        size = os.path.getsize(spath)
    except OSError as exc:
        raise IngestError(f"{spath}: cannot open: {exc.strerror}") from exc
    q.bytes_total = size
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(spath, "rb", buffering=1 << 20) as raw:
        guarded = _GuardedStream(raw, size, spath)

        def position() -> int:
            return guarded.position

        reader = StreamReader(guarded, emit_chunks=True, record_size_limit=size)  # type: ignore[arg-type]
        records = reader.records
        while True:
            offset = position()
            try:
                record = next(records)
            except StopIteration:
                break
            except CorruptLogError as exc:
                _damaged(q, exc)
                break
            except (McapError, ValueError, struct.error, UnicodeDecodeError, EOFError, OSError) as exc:
                _damaged(q, CorruptLogError(spath, offset, _describe(exc)))
                break
            q.records += 1
            q.bytes_read = position()
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                yield _raw(
                    record.channel_id,
                    record.sequence,
                    record.log_time,
                    record.publish_time,
                    record.data,
                    channels,
                    schemas,
                    q,
                )
            elif isinstance(record, Chunk):
                try:
                    data = _decompress(record, spath, offset)
                except CorruptLogError as exc:
                    q.skip("damaged chunk", str(exc))
                    continue
                except Exception as exc:  # the compressors raise their own error types
                    q.skip("damaged chunk", f"{spath} at byte {offset}: chunk does not decompress: {exc}")
                    continue
                yield from _iter_chunk(data, spath, offset, schemas, channels, q)
        q.bytes_read = position()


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


def _iter_chunk(
    data: bytes,
    path: str,
    chunk_offset: int,
    schemas: dict[int, Schema],
    channels: dict[int, Channel],
    q: DataQuality,
) -> Iterator[RawMessage]:
    view = memoryview(data)
    pos, end = 0, len(data)
    header = _RECORD_HEADER.size
    while pos + header <= end:
        op, length = _RECORD_HEADER.unpack_from(data, pos)
        body = pos + header
        stop = body + length
        if stop > end:
            q.skip(
                "damaged chunk",
                f"{path}: record at byte {pos} of the chunk at byte {chunk_offset} runs past the chunk end",
            )
            return
        if op == _OP_MESSAGE and length >= _MESSAGE_HEADER.size:
            cid, seq, log_time, publish_time = _MESSAGE_HEADER.unpack_from(data, body)
            yield _raw(cid, seq, log_time, publish_time, view[body + _MESSAGE_HEADER.size : stop], channels, schemas, q)
        elif op in (_OP_SCHEMA, _OP_CHANNEL):
            sub = ReadDataStream(io.BytesIO(view[body:stop]))
            try:
                if op == _OP_SCHEMA:
                    schema = Schema.read(sub)
                    schemas[schema.id] = schema
                else:
                    channel = Channel.read(sub)
                    channels[channel.id] = channel
            except (McapError, struct.error, UnicodeDecodeError, ValueError) as exc:
                q.skip("damaged record", f"{path}: record in chunk at byte {chunk_offset}: {_describe(exc)}")
        q.records += 1
        pos = stop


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


class McapSource:
    """Iterate an MCAP file as :class:`SampleBlock` and :class:`ScalarSeries` items.

    Parameters
    ----------
    path : path-like
        The MCAP file.
    topics : collection of str, optional
        Only these topics; others are passed over (and counted as ``"topic not selected"``).

    Messages whose schema gearwatch does not know are counted in ``quality.skipped_by_reason``;
    messages that fail to decode are counted and the first few named (topic, log time, reason).
    After iteration ``quality`` tells whether the file was complete.
    """

    def __init__(self, path: str | os.PathLike[str], topics: set[str] | None = None) -> None:
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise IngestError(f"{self.path}: no such file")
        self.topics = topics
        self.quality = DataQuality(self.path)

    def __iter__(self) -> Iterator[Decoded]:
        q = self.quality
        decoders: dict[int, Decoder | None] = {}
        for msg in iter_raw_messages(self.path, q):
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
            try:
                yield decoder(msg, msg.channel.topic)
            except (ValueError, UnicodeDecodeError, struct.error) as exc:
                q.skip(
                    "undecodable message",
                    f"{self.path}: topic {msg.channel.topic!r} at log time {msg.log_time} ns: {exc}",
                )

    def _choose(self, msg: RawMessage) -> Decoder | None:
        if msg.channel is None or msg.schema is None:
            return None
        if self.topics is not None and msg.channel.topic not in self.topics:
            return None
        key = (msg.schema.encoding, msg.schema.name, msg.channel.message_encoding)
        return DECODERS.get(key)


_UNSET: Any = object()
