"""CAN logs: frames read into columns, and DBC signals decoded for all frames of an id at once.

Reading goes through python-can's ``LogReader`` (BLF, ASC and ``.asc.gz``, candump ``.log``, TRC,
CSV), one pass, into :class:`CanFrames` — flat numpy columns and a ``(frames, 64)`` byte matrix.
A reader that fails part-way (a damaged BLF container, a malformed text line) ends the read there:
the frames before it are kept and the error, naming the file and the frame number, goes into the
:class:`~ingest.blocks.DataQuality` report.

Decoding (:func:`decode_frames`) takes a cantools database and, per message id, extracts every
signal of every frame with numpy bit operations — no Python call per frame. Intel (little-endian)
and Motorola (big-endian) layouts, signed and IEEE float signals, scale and offset, multiplexing
(cascaded too: a signal is present where its multiplexer is present and has one of its values).
Frames shorter than their DBC message are not decoded; they are counted per id.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ._files import publish
from .blocks import DataQuality
from .can_flags import FLAG_ERROR, FLAG_EXTENDED, FLAG_FD, FLAG_REMOTE
from .errors import IngestError, UnsupportedLogError

__all__ = [
    "CAN_SUFFIXES",
    "CanFrames",
    "DecodedSignal",
    "decode_frames",
    "frame_rate_hz",
    "frames_from_messages",
    "is_can_csv",
    "is_can_log",
    "load_dbc",
    "needed_bytes",
    "read_can_log",
    "signal_values",
    "write_can_log",
]

# What python-can's LogReader opens (".gz" variants through the inner suffix).
CAN_SUFFIXES = (".blf", ".asc", ".log", ".trc", ".csv", ".mf4")
MAX_DATA = 64
# The header row of python-can's CSV log layout (a CSV without it is plain arrays).
CAN_CSV_HEADER = "timestamp,arbitration_id,extended,remote,error,dlc,data"


@dataclass(slots=True)
class CanFrames:
    """Frames of one CAN log as columns (row i is frame i, in file order).

    ``data[i, :length[i]]`` holds frame i's payload; the rest of the row is zero.
    """

    path: str
    time_ns: npt.NDArray[np.int64]  # the log's timestamps (UTC ns where the log is absolute)
    arbitration_id: np.ndarray  # uint32
    is_extended: np.ndarray  # bool
    is_fd: np.ndarray  # bool
    is_remote: np.ndarray  # bool
    is_error: np.ndarray  # bool
    channel: np.ndarray  # object: the log's channel names/numbers (None where absent)
    length: np.ndarray  # uint8, payload bytes
    data: np.ndarray  # uint8 (frames, 64)
    quality: DataQuality = field(default_factory=lambda: DataQuality(""))

    def __len__(self) -> int:
        return len(self.time_ns)

    @property
    def time_s(self) -> np.ndarray:
        """The timestamps in seconds (float64: for display and rates; ``time_ns`` is exact)."""
        return self.time_ns / 1e9

    def ids(self) -> list[int]:
        """Arbitration ids of the data frames, ascending."""
        return sorted(int(v) for v in np.unique(self.arbitration_id[self._data_frames()]))

    def _data_frames(self) -> np.ndarray:
        result: np.ndarray = ~(self.is_remote | self.is_error)
        return result

    def select(self, arbitration_id: int) -> np.ndarray:
        """Indices of the data frames (not remote, not error) with `arbitration_id`."""
        return np.flatnonzero((self.arbitration_id == arbitration_id) & self._data_frames())


def seconds_to_ns(t_s: Any, offset_ns: int = 0) -> np.ndarray:
    """Float seconds (python-can's timestamps) as int64 ns: whole seconds exactly, the fraction
    rounded to the nanosecond (a float of the epoch seconds holds about 0.2 us)."""
    t = np.asarray(t_s, dtype=np.float64)
    whole = np.floor(t)
    return whole.astype(np.int64) * 1_000_000_000 + np.round((t - whole) * 1e9).astype(np.int64) + np.int64(offset_ns)


def _can_suffix(path: Path) -> str:
    suffixes = [s.lower() for s in path.suffixes]
    if suffixes and suffixes[-1] == ".gz":
        suffixes = suffixes[:-1]
    return suffixes[-1] if suffixes else ""


def is_can_log(path: str | os.PathLike[str]) -> bool:
    """Whether `path` is a CAN log: its suffix is one of the CAN formats (``.gz`` of them included);
    a ``.csv`` only with python-can's CAN header row (else it is plain arrays)."""
    suffix = _can_suffix(Path(path))
    if suffix == ".csv":
        return is_can_csv(path)
    return suffix in CAN_SUFFIXES


def is_can_csv(path: str | os.PathLike[str]) -> bool:
    """Whether a CSV file (compressed ones too) is in python-can's CAN log layout (its header row)."""
    from .arrays import open_text

    try:
        with open_text(Path(path)) as f:
            first = f.readline().strip().replace(" ", "")
    except (OSError, EOFError, ValueError):
        return False
    return bool(first.startswith(CAN_CSV_HEADER))


def read_can_log(path: str | os.PathLike[str]) -> CanFrames:
    """Every frame of a CAN log, as columns.

    Raises
    ------
    UnsupportedLogError
        For a suffix python-can cannot read.
    IngestError
        When the file does not exist or nothing at all could be read from it.
    """
    import can

    p = Path(path)
    if _can_suffix(p) not in CAN_SUFFIXES:
        raise UnsupportedLogError(f"{p}: not a CAN log python-can reads (suffixes {', '.join(CAN_SUFFIXES)}, or .gz of them)")
    if not p.is_file():
        raise IngestError(f"{p}: no such file")
    q = DataQuality(str(p), bytes_total=p.stat().st_size)
    suffix = p.suffix.lower()
    if suffix in (".blf", ".log"):
        return _read_fast(p, q, suffix)
    if suffix == ".mf4":
        return _read_mf4(p, q)
    rows = _Rows()
    try:
        reader = can.LogReader(str(p))
    except Exception as exc:  # python-can raises what its parsers raise
        raise IngestError(f"{p}: python-can could not open it: {type(exc).__name__}: {exc}") from None
    try:
        for msg in reader:
            rows.add(msg)
    except Exception as exc:  # a damaged file: keep what came before
        q.truncated = True
        q.error(f"{p}: reading stopped after frame {len(rows.times)}: {type(exc).__name__}: {exc}")
    finally:
        stop = getattr(reader, "stop", None)
        if callable(stop):
            try:
                stop()
            except Exception:  # closing a damaged file may fail again; the read is done
                pass
    _check_text_end(p, q, rows)
    q.bytes_read = q.bytes_total if not q.truncated else 0
    return rows.columns(str(p), q)


def _text_tail(p: Path, size: int = 512) -> bytes:
    """The last `size` bytes of a text log's content (decompressed for .gz)."""
    if p.suffix.lower() == ".gz":
        import gzip

        with gzip.open(p, "rb") as f:
            data = f.read()
        return data[-size:]
    with open(p, "rb") as f:
        f.seek(max(p.stat().st_size - size, 0))
        return f.read()


def _last_line(text: bytes) -> str:
    """The last line of a log's bytes, decoded and shortened for a message."""
    return text[max(text.rfind(b"\n"), text.rfind(b"\r")) + 1 :].decode("utf-8", "replace").strip()[:80]


def _note_no_line_end(p: Path, q: DataQuality, text: bytes) -> None:
    q.notes.append(f"{p}: the last line has no line end ({_last_line(text)!r}): the file may have been cut there")


def _check_text_end(p: Path, q: DataQuality, rows: _Rows) -> None:
    """A text log cut short. A last frame with fewer data bytes than its length says was cut inside
    its line: it is left out, counted, and the file marked damaged. A last line without its line
    end, and an ASC log without its closing ``End TriggerBlock``, are noted (real logs end so too)."""
    try:
        tail = _text_tail(p)
    except (OSError, EOFError):
        return
    if not tail:
        return
    if not tail.endswith((b"\n", b"\r")):
        if rows.payloads and len(rows.payloads[-1]) < rows.dlcs[-1]:
            rows.drop_last()
            q.truncated = True
            last = _last_line(tail)
            q.skip("frame cut at the end of the file", f"{p}: the file ends inside its last frame ({last!r}); left out")
        else:
            _note_no_line_end(p, q, tail)
    if _can_suffix(p) == ".asc" and b"end triggerblock" not in tail.lower():
        q.notes.append(f"{p}: no 'End TriggerBlock' at its end: the log may have been cut short")


def _read_mf4(p: Path, q: DataQuality) -> CanFrames:
    """An ASAM MDF 4 bus-logging file (CAN_DataFrame, CAN_RemoteFrame, CAN_ErrorFrame groups, as
    CAN loggers write them) through asammdf, column by column; times are the file's start time
    plus each frame's offset, as python-can's MF4Reader gives them. What asammdf prints or logs is
    kept out of stdout and stderr (its messages go to the data-quality report); a group cut short
    keeps the frames all its columns hold, the rest counted as lost."""
    try:
        from asammdf import MDF
    except ImportError:
        raise UnsupportedLogError(f"{p}: reading MF4 needs asammdf (pip install 'gearwatch[mf4]')") from None
    with _quiet_asammdf(p, q):
        try:
            mdf = MDF(str(p))
        except Exception as exc:  # asammdf raises many types on damaged files
            raise IngestError(f"{p}: asammdf could not open it: {type(exc).__name__}: {exc}") from None
        try:
            start_ns = round(mdf.header.start_time.timestamp() * 1e6) * 1000  # the header holds microseconds
            parts = _mf4_parts(mdf, p, q, start_ns)
            raw = p.read_bytes()  # for the cut checks below, read once
            cut = _mf4_open_records_cut(mdf, raw) or _mf4_block_past_end(raw)
        finally:
            mdf.close()
            del mdf
    if parts:
        cols = {k: np.concatenate([part[k] for part in parts]) for k in parts[0]}
        order = np.argsort(cols["time_ns"], kind="stable")
        cols = {k: v[order] for k, v in cols.items()}
    else:
        cols = {"time_ns": np.zeros(0, np.int64), "id": np.zeros(0, np.uint32), "ext": np.zeros(0, bool), "fd": np.zeros(0, bool),
                "remote": np.zeros(0, bool), "error": np.zeros(0, bool), "channel": np.zeros(0, np.int64),
                "length": np.zeros(0, np.uint8), "data": np.zeros((0, MAX_DATA), np.uint8)}  # fmt: skip
    if cut is not None:  # asammdf reads a cut block as far as it goes, silently
        q.truncated = True
        q.error(f"{p}: {cut}; the frames before the damage were kept")
    q.bytes_read = q.bytes_total if not q.truncated else 0
    q.records = q.messages = len(cols["time_ns"])
    channel = np.array(cols["channel"].tolist(), dtype=object)
    frames = CanFrames(
        str(p), cols["time_ns"], cols["id"], cols["ext"], cols["fd"], cols["remote"], cols["error"], channel,
        cols["length"], cols["data"], q,
    )  # fmt: skip
    _count(frames)
    return frames


def _mf4_open_records_cut(mdf: Any, raw: bytes) -> str | None:
    """Where a streaming logger's open data block (``##DT`` of length 24: records up to the end of
    the file) ends inside a record: its records are walked by their ids and sizes (a size of 0 is a
    variable-length record with a uint32 length first)."""
    n = len(raw)
    walked: set[int] = set()
    for g in mdf.groups:
        dg = g.data_group
        at = int(getattr(dg, "data_block_addr", 0) or 0)
        if at in walked or at < 64 or at + 24 > n or raw[at : at + 4] != b"##DT":
            continue
        walked.add(at)
        if struct.unpack_from("<Q", raw, at + 8)[0] != 24:  # a closed block: its length is checked elsewhere
            continue
        sizes, id_len = dict(g.record_size), int(dg.record_id_len)
        if id_len not in (1, 2, 4, 8):
            continue
        pos = at + 24
        while pos < n:
            start = pos
            if pos + id_len > n:
                return f"cut inside a record at byte {start} of its open data block"
            rid = int.from_bytes(raw[pos : pos + id_len], "little")
            pos += id_len
            size = sizes.get(rid)
            if size is None:
                return f"an unknown record id {rid} at byte {start} of its open data block (damaged there)"
            if size == 0:
                if pos + 4 > n:
                    return f"cut inside a record at byte {start} of its open data block"
                size = int.from_bytes(raw[pos : pos + 4], "little") + 4
            pos += size
            if pos > n:
                return f"cut inside a record at byte {start} of its open data block ({pos - n} of its bytes missing)"
    return None


def _mf4_block_past_end(raw: bytes) -> str | None:
    """Where an MDF 4 file is cut: the first block whose declared length runs past the end of the
    file (block headers ``##XX``, 8-byte aligned: id, 4 reserved bytes, uint64 length, uint64 link
    count; a streaming logger's open ``##DT`` of length 24 has no end to check)."""
    n = len(raw)
    pos = raw.find(b"##", 64)
    while pos != -1 and pos + 24 <= n:
        tag = raw[pos + 2 : pos + 4]
        if pos % 8 == 0 and tag.isalpha() and tag.isupper():
            length, links = struct.unpack_from("<QQ", raw, pos + 8)
            if 24 + 8 * links <= length < 1 << 40 and pos + length > n:
                return f"cut inside its ##{tag.decode()} block at byte {pos} ({pos + length - n} of its {length} bytes missing)"
        pos = raw.find(b"##", pos + 1)
    return None


@contextlib.contextmanager
def _quiet_asammdf(p: Path, q: DataQuality) -> Iterator[None]:
    """asammdf's prints (stdout) and log records (stderr) during a read, into the quality report."""
    import logging

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            q.error(f"{p}: asammdf: {record.getMessage()}")

    logger = logging.getLogger("asammdf")
    handler, propagate, handlers = Keep(), logger.propagate, list(logger.handlers)
    for h in handlers:
        logger.removeHandler(h)
    logger.addHandler(handler)
    logger.propagate = False
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            yield
    finally:
        logger.removeHandler(handler)
        for h in handlers:
            logger.addHandler(h)
        logger.propagate = propagate


def _mf4_parts(mdf: Any, p: Path, q: DataQuality, start_ns: int) -> list[dict[str, np.ndarray]]:
    parts: list[dict[str, np.ndarray]] = []
    for gi, group in enumerate(mdf.groups):
        names = {c.name for c in group.channels}
        kind = next((k for k in ("CAN_DataFrame", "CAN_RemoteFrame", "CAN_ErrorFrame") if k in names), None)
        n = int(group.channel_group.cycles_nr)
        if kind is None or n == 0:
            continue
        try:
            part, kept = _mf4_group(mdf, gi, kind, names, n, start_ns)
        except Exception as exc:  # a group asammdf cannot read at all: keep the others
            q.truncated = True
            q.error(f"{p}: MF4 group {gi} ({kind}) could not be read: {type(exc).__name__}: {exc}")
            continue
        if kept < n:  # a column ends early: the file is cut inside this group's records
            q.truncated = True
            q.skipped_by_reason["MF4 frames lost at the damage"] = (
                q.skipped_by_reason.get("MF4 frames lost at the damage", 0) + n - kept
            )
            q.error(f"{p}: MF4 group {gi} ({kind}) holds {kept} of its {n} frames whole; the last {n - kept} are lost")
        parts.append(part)
    return parts


def _mf4_group(mdf: Any, gi: int, kind: str, names: set[str], n: int, start_ns: int) -> tuple[dict[str, np.ndarray], int]:
    """The columns of one CAN frame group of an MF4 file, cut to the rows every column holds (a
    damaged file's columns can end early), and that row count."""
    raw: dict[str, np.ndarray] = {}

    def column(field: str) -> np.ndarray | None:
        name = f"{kind}.{field}"
        if name not in names:
            return None
        if name not in raw:
            raw[name] = np.asarray(mdf.get(name, group=gi, samples_only=True)[0])
        return raw[name]

    t = np.asarray(mdf.get_master(gi), dtype=np.float64)
    present = [c for c in (column(f) for f in ("ID", "IDE", "EDL", "BusChannel", "DataLength", "DataBytes")) if c is not None]
    kept = min([len(t), n, *(len(c) for c in present)])

    def values(field: str, dtype: Any, default: Any = 0) -> np.ndarray:
        c = column(field)
        if c is None:
            return np.full(kept, default, dtype=dtype)
        return c[:kept].astype(dtype).reshape(kept, -1)[:, 0]

    data = np.zeros((kept, MAX_DATA), dtype=np.uint8)
    length = np.zeros(kept, dtype=np.uint8)
    b_all = column("DataBytes") if kind == "CAN_DataFrame" else None
    if b_all is not None:
        b = b_all[:kept].astype(np.uint8).reshape(kept, -1)[:, :MAX_DATA]
        length = np.minimum(values("DataLength", np.int64, b.shape[1]), b.shape[1]).astype(np.uint8)
        data[:, : b.shape[1]] = b
        data[np.arange(MAX_DATA)[None, :] >= length[:, None]] = 0
    part = {
        "time_ns": seconds_to_ns(t[:kept], start_ns),
        "id": (values("ID", np.uint64) & np.uint64(0x1FFFFFFF)).astype(np.uint32),
        "ext": values("IDE", bool, False),
        "fd": values("EDL", bool, False),
        "remote": np.full(kept, kind == "CAN_RemoteFrame"),
        "error": np.full(kept, kind == "CAN_ErrorFrame"),
        "channel": values("BusChannel", np.int64),
        "length": length,
        "data": data,
    }
    return part, kept


def _read_fast(p: Path, q: DataQuality, suffix: str) -> CanFrames:
    """BLF and candump through the compiled readers (:mod:`ingest._can_fast`)."""
    from . import _can_fast

    raw = p.read_bytes()
    if suffix == ".blf":
        try:
            cols, problems, damaged = _can_fast.read_blf_columns(raw)
        except _can_fast.BlfError as exc:
            raise UnsupportedLogError(f"{p}: not a BLF file ({exc})") from None
        channel = np.array(cols["channel"].tolist(), dtype=object)
        for problem in problems:
            q.error(f"{p}: {problem}")
        q.truncated = damaged
    else:
        if raw and not raw.endswith((b"\n", b"\r")):  # candump gives no length to check a cut line by
            _note_no_line_end(p, q, raw)
        cols, names, bad_lines, n_bad = _can_fast.parse_candump(raw)
        channel = np.array(names, dtype=object)
        if n_bad:
            q.skipped_by_reason["candump line that does not parse"] = n_bad
            shown = ", ".join(str(b) for b in bad_lines[:10])
            q.error(f"{p}: {n_bad} line(s) do not parse as candump -L (lines {shown}{', ...' if n_bad > 10 else ''}); skipped")
    flags = cols["flags"]
    error = (flags & FLAG_ERROR) != 0
    channel[error] = None
    remote = (flags & FLAG_REMOTE) != 0
    if remote.any():  # a remote frame requests data and carries none
        cols["length"][remote] = 0
        cols["data"][remote] = 0
    q.bytes_read = q.bytes_total if not q.truncated else 0
    q.records = q.messages = len(flags)
    frames = CanFrames(
        str(p),
        cols["time_ns"],
        cols["arbitration_id"],
        (flags & FLAG_EXTENDED) != 0,
        (flags & FLAG_FD) != 0,
        remote,
        error,
        channel,
        cols["length"],
        cols["data"],
        q,
    )
    _count(frames)
    return frames


class _Rows:
    """python-can messages collected row by row before they become columns."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.ids: list[int] = []
        self.flags: list[tuple[bool, bool, bool, bool]] = []
        self.channels: list[object] = []
        self.payloads: list[bytes] = []
        self.dlcs: list[int] = []

    def drop_last(self) -> None:
        for column in (self.times, self.ids, self.flags, self.channels, self.payloads, self.dlcs):
            column.pop()

    def add(self, msg: Any) -> None:
        self.dlcs.append(0 if msg.is_remote_frame or msg.is_error_frame else int(msg.dlc or 0))
        self.times.append(float(msg.timestamp))
        self.ids.append(int(msg.arbitration_id))
        self.flags.append((bool(msg.is_extended_id), bool(msg.is_fd), bool(msg.is_remote_frame), bool(msg.is_error_frame)))
        self.channels.append(msg.channel)
        self.payloads.append(bytes(msg.data[:MAX_DATA]))

    def columns(self, path: str, q: DataQuality) -> CanFrames:
        return _columns(path, self.times, self.ids, self.flags, self.channels, self.payloads, q)


def _columns(
    path: str,
    times: list[float],
    ids: list[int],
    flags: list[tuple[bool, bool, bool, bool]],
    channels: list[object],
    payloads: list[bytes],
    q: DataQuality,
) -> CanFrames:
    n = len(times)
    data = np.zeros((n, MAX_DATA), dtype=np.uint8)
    length = np.zeros(n, dtype=np.uint8)
    for i, b in enumerate(payloads):
        if b:
            data[i, : len(b)] = np.frombuffer(b, dtype=np.uint8)
            length[i] = len(b)
    fl = np.array(flags, dtype=bool).reshape(n, 4)
    q.records = q.messages = n
    frames = CanFrames(
        path,
        seconds_to_ns(np.array(times, dtype=np.float64)),
        np.array(ids, dtype=np.uint32),
        fl[:, 0],
        fl[:, 1],
        fl[:, 2],
        fl[:, 3],
        np.array(channels, dtype=object),
        length,
        data,
        q,
    )
    _count(frames)
    return frames


def _count(frames: CanFrames) -> None:
    q = frames.quality
    if len(frames) == 0 and not q.errors:
        q.error(f"{frames.path}: no CAN frames in it (an empty log)")
    ids, counts = np.unique(frames.arbitration_id[frames._data_frames()], return_counts=True)
    for i, c in zip(ids.tolist(), counts.tolist(), strict=True):
        q.messages_by_channel[f"0x{i:X}"] = c
    errors = int(np.count_nonzero(frames.is_error))
    if errors:
        q.skipped_by_reason["error frame"] = errors


def frames_from_messages(messages: Iterable[Any], path: str = "(frames in memory)") -> CanFrames:
    """:class:`CanFrames` from python-can ``Message`` objects (frames built in memory, a live bus)."""
    rows = _Rows()
    for msg in messages:
        rows.add(msg)
    return rows.columns(path, DataQuality(path))


def load_dbc(path: str | os.PathLike[str], *, strict: bool = True) -> Any:
    """A cantools database from a DBC (or other cantools-readable) file.

    Raises
    ------
    IngestError
        Naming the file and cantools' reason (a signal outside its message, a syntax error, ...).
    """
    import cantools

    p = Path(path)
    if not p.is_file():
        raise IngestError(f"{p}: no such DBC file")
    try:
        return cantools.database.load_file(str(p), strict=strict)
    except Exception as exc:
        raise IngestError(f"{p}: not a valid CAN database: {type(exc).__name__}: {exc}") from None


@dataclass(frozen=True, slots=True)
class DecodedSignal:
    """One DBC signal over the frames that carry it."""

    message: str
    name: str
    arbitration_id: int
    unit: str
    time_ns: npt.NDArray[np.int64]  # the frames' log times
    values: np.ndarray  # float64 physical values (raw * scale + offset)
    raw: np.ndarray  # int64 raw values (float signals: the IEEE value)
    choices: dict[int, str]

    @property
    def time_s(self) -> np.ndarray:
        """The frames' times in seconds (float64; ``time_ns`` is exact)."""
        return self.time_ns / 1e9


class _Bits:
    """Rows of payload bytes unpacked to bits once, in both orders, for all signals of a message."""

    def __init__(self, data: np.ndarray) -> None:
        self.data = np.ascontiguousarray(data, dtype=np.uint8)
        self._little: np.ndarray | None = None
        self._big: np.ndarray | None = None

    def raw(self, start: int, length: int, big_endian: bool) -> np.ndarray:
        """Unsigned raw values (uint64) of the signal at DBC `start` bit with `length` bits."""
        n = self.data.shape[0]
        padded = np.zeros((n, 64), dtype=np.uint8)
        if big_endian:
            if self._big is None:
                self._big = np.unpackbits(self.data, axis=1, bitorder="big")  # bit p: byte p//8 from its MSB
            msb = (start // 8) * 8 + (7 - start % 8)
            padded[:, 64 - length :] = self._big[:, msb : msb + length]
            return np.packbits(padded, axis=1, bitorder="big").view(">u8")[:, 0].astype(np.uint64)
        if self._little is None:
            self._little = np.unpackbits(self.data, axis=1, bitorder="little")  # bit p: byte p//8 from its LSB
        padded[:, :length] = self._little[:, start : start + length]
        return np.packbits(padded, axis=1, bitorder="little").view("<u8")[:, 0].astype(np.uint64)


def signal_values(data: np.ndarray | _Bits, signal: Any) -> tuple[np.ndarray, np.ndarray]:
    """(physical float64, raw) values of a cantools `signal` in each row of payload bytes `data`.

    Raw values are int64 (uint64 for an unsigned 64-bit signal; float64 for an IEEE float signal);
    physical = raw * scale + offset, as cantools computes it.
    """
    bits = data if isinstance(data, _Bits) else _Bits(data)
    length = int(signal.length)
    u = bits.raw(int(signal.start), length, signal.byte_order == "big_endian")
    raw: np.ndarray
    if signal.is_float:
        with np.errstate(invalid="ignore"):  # signalling NaN patterns in random or damaged bytes
            raw = u.astype(np.uint32).view(np.float32).astype(np.float64) if length == 32 else u.view(np.float64).copy()
    elif signal.is_signed:
        if length == 64:
            raw = u.view(np.int64).copy()
        else:
            sign = np.uint64(1) << np.uint64(length - 1)
            raw = (u ^ sign).astype(np.int64) - np.int64(1 << (length - 1))
    else:
        raw = u.astype(np.int64) if length < 64 else u
    return raw.astype(np.float64) * float(signal.scale) + float(signal.offset), raw


def needed_bytes(signal: Any) -> int:
    """Payload bytes a frame needs to hold all of `signal`."""
    start, length = int(signal.start), int(signal.length)
    if signal.byte_order == "big_endian":
        msb = (start // 8) * 8 + (7 - start % 8)
        return (msb + length - 1) // 8 + 1
    return (start + length - 1) // 8 + 1


def decode_frames(
    frames: CanFrames, db: Any, *, quality: DataQuality | None = None, ignore_ids: Iterable[int] = ()
) -> list[DecodedSignal]:
    """Every signal of every DBC message that occurs in `frames`, decoded for all its frames at once.

    Frames of an id that the DBC does not define are counted in `quality` (``"CAN id not in the
    DBC"``, except `ignore_ids`, decoded elsewhere); frames too short for a signal are not decoded for it and are counted too
    (``"frame shorter than its DBC message"``), with the first offending frame named.
    """
    q = quality if quality is not None else frames.quality
    out: list[DecodedSignal] = []
    known = {int(i) for i in ignore_ids}
    for message in db.messages:
        fid = int(message.frame_id)
        known.add(fid)
        idx = frames.select(fid)
        if message.is_extended_frame is not None and len(idx):
            idx = idx[frames.is_extended[idx] == bool(message.is_extended_frame)]
        if not len(idx) or not message.signals:
            continue
        need = max(needed_bytes(sg) for sg in message.signals)
        bits = _Bits(frames.data[idx, : min(MAX_DATA, need)])
        lengths = frames.length[idx]
        t = frames.time_ns[idx]
        present: dict[str, np.ndarray] = {}
        raw_of: dict[str, np.ndarray] = {}
        for sig in _dependency_order(message.signals):
            mask = lengths >= needed_bytes(sig)
            mux_name = sig.multiplexer_signal
            if mux_name is not None and sig.multiplexer_ids:
                mux_raw, mux_ok = raw_of.get(mux_name), present.get(mux_name)
                if mux_raw is None or mux_ok is None:
                    continue
                mask &= mux_ok & np.isin(mux_raw, np.asarray(list(sig.multiplexer_ids), dtype=np.int64))
            phys, raw = signal_values(bits, sig)
            present[sig.name] = mask
            raw_of[sig.name] = raw
            sel = np.flatnonzero(mask)
            choices = {int(k): str(v) for k, v in (sig.choices or {}).items()}
            out.append(DecodedSignal(message.name, sig.name, fid, sig.unit or "", t[sel], phys[sel], raw[sel], choices))
        short = np.flatnonzero(lengths < need)
        if len(short):
            reason = "frame shorter than its DBC message"
            q.skipped_by_reason[reason] = q.skipped_by_reason.get(reason, 0) + len(short)
            first = int(idx[short[0]])
            q.error(
                f"{frames.path}: {len(short)} frame(s) of id 0x{fid:X} ({message.name}) have fewer than the "
                f"{need} bytes its signals need; first: frame {first} at t = {frames.time_ns[first] / 1e9:.6f} s, "
                f"{int(frames.length[first])} bytes (signals that fit were decoded)"
            )
    unknown = [i for i in frames.ids() if i not in known]
    if unknown:
        count = int(np.count_nonzero(np.isin(frames.arbitration_id, np.asarray(unknown, dtype=np.uint32))))
        q.skipped_by_reason["CAN id not in the DBC"] = q.skipped_by_reason.get("CAN id not in the DBC", 0) + count
    return out


def _dependency_order(signals: Iterable[Any]) -> list[Any]:
    """Signals with every multiplexer before the signals it selects."""
    sigs = list(signals)
    by_name = {s.name: s for s in sigs}
    done: list[Any] = []
    seen: set[str] = set()

    def visit(s: Any, depth: int = 0) -> None:
        if s.name in seen or depth > len(sigs):
            return
        parent = by_name.get(s.multiplexer_signal) if s.multiplexer_signal else None
        if parent is not None:
            visit(parent, depth + 1)
        seen.add(s.name)
        done.append(s)

    for s in sigs:
        visit(s)
    return done


def frame_rate_hz(time_s: np.ndarray) -> float:
    """Median frame rate of a run of timestamps (NaN with fewer than two)."""
    if len(time_s) < 2:
        return math.nan
    dt = np.diff(np.sort(time_s))
    dt = dt[dt > 0]
    return float(1.0 / np.median(dt)) if len(dt) else math.nan


def write_can_log(path: str | os.PathLike[str], messages: Iterable[Any]) -> Path:
    """Write python-can ``Message`` objects to a CAN log whose format python-can picks from the
    suffix (``.blf``, ``.log`` candump, ``.asc``), atomically: a temporary file beside it, then
    ``os.replace``."""
    import tempfile

    import can

    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in (".blf", ".log", ".asc"):
        raise UnsupportedLogError(f"{out}: CAN output is written as .blf, .log (candump) or .asc")
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=suffix, dir=out.parent)
    os.close(fd)
    try:
        writer = can.Logger(tmp)
        try:
            for msg in messages:
                writer.on_message_received(msg)
        finally:
            writer.stop()
        publish(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
