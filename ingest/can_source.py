"""A CAN log as gearwatch blocks and series: counter-clocked sample runs and decoded slow signals.

A DBC message with the attribute ``GwSampleRateHz`` (see ``configs/gearwatch-rig.dbc``) is a *sample
run*: a ``SampleCounter`` signal (the index of the frame's first sample) and
``GwSamplesPerFrame`` sample signals of one format. Its sample times come from the counter and
the rate, anchored to the log clock once (the median of frame time minus the frame's last-sample
time, rounded to 1 us, the resolution of candump and coarser than float timestamps): jittery
frame timestamps move nothing. Counter steps other than the frame's sample count are reported:

* a larger step is a gap: the missing frames are counted per channel, named with their time, and
  the samples resume after the gap (never interpolated);
* a repeated counter is a duplicate frame, dropped and counted;
* a smaller step (a frame that overlaps the last) is dropped and counted; frames out of counter
  order are put in order and counted.

The drift of the counter clock against the log clock (ppm, a least-squares slope) and the
timestamp jitter are reported per channel. Every other message's signals become scalar series
named ``Message.Signal`` on the log clock (rounded to 1 us).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .blocks import DataQuality, SampleBlock, ScalarSeries
from .can_io import CanFrames, load_dbc, needed_bytes, read_can_log, signal_values
from .can_tp import decode_log
from .errors import IngestError
from .source import Closing

__all__ = ["CanSource", "SampleRunLayout", "log_time_ns", "run_blocks", "sample_run_layouts", "sample_runs"]

COUNTER_SIGNAL = "SampleCounter"


@dataclass(frozen=True, slots=True)
class SampleRunLayout:
    """How one DBC message carries a run of samples."""

    message: Any  # cantools Message
    rate_hz: float
    counter: Any  # cantools Signal
    samples: tuple[Any, ...]  # cantools Signals, in sample order
    unit: str
    packed_dtype: str | None  # e.g. "<i2" when the samples are contiguous, byte-aligned integers
    packed_offset: int  # byte offset of the first sample when packed

    @property
    def per_frame(self) -> int:
        return len(self.samples)

    @property
    def name(self) -> str:
        return str(self.message.name)


def _attribute(message: Any, name: str) -> float | None:
    attrs = getattr(getattr(message, "dbc", None), "attributes", None) or {}
    attr = attrs.get(name)
    return None if attr is None else float(attr.value)


def sample_run_layouts(db: Any, rates_hz: dict[str, float] | None = None) -> dict[int, SampleRunLayout]:
    """The sample-run messages of `db` by frame id; `rates_hz` (message name -> Hz) overrides or adds
    ``GwSampleRateHz``."""
    out: dict[int, SampleRunLayout] = {}
    for m in db.messages:
        rate = (rates_hz or {}).get(m.name) or _attribute(m, "GwSampleRateHz")
        if not rate:
            continue
        counter = next((s for s in m.signals if s.name == COUNTER_SIGNAL), None)
        if counter is None:
            raise IngestError(f"DBC message {m.name} has GwSampleRateHz but no {COUNTER_SIGNAL} signal")
        samples = tuple(sorted((s for s in m.signals if s is not counter), key=lambda s: _first_bit(s)))
        if not samples:
            raise IngestError(f"DBC message {m.name} has GwSampleRateHz but no sample signals")
        per = _attribute(m, "GwSamplesPerFrame")
        if per and int(per) != len(samples):
            raise IngestError(f"DBC message {m.name}: GwSamplesPerFrame = {int(per)} but {len(samples)} sample signals")
        units = {s.unit or "" for s in samples}
        if len(units) != 1:
            raise IngestError(f"DBC message {m.name}: sample signals in different units {sorted(units)}")
        out[int(m.frame_id)] = SampleRunLayout(m, float(rate), counter, samples, units.pop(), *_packed(samples))
    return out


def _first_bit(s: Any) -> int:
    if s.byte_order == "big_endian":
        result: int = (s.start // 8) * 8 + (7 - s.start % 8)
        return result
    return int(s.start)


def _packed(samples: tuple[Any, ...]) -> tuple[str | None, int]:
    """A numpy dtype when the samples are contiguous little-endian integers of one size and
    scaling (the fast path: one view of the payload bytes), else None."""
    s0 = samples[0]
    size = int(s0.length)
    if size not in (8, 16, 32) or s0.is_float or s0.start % 8:
        return None, 0
    for k, s in enumerate(samples):
        same = (s.length, s.is_signed, s.is_float, s.byte_order, s.scale, s.offset) == (
            s0.length, s0.is_signed, s0.is_float, "little_endian", s0.scale, s0.offset
        )  # fmt: skip
        if not same or s.start != s0.start + k * size:
            return None, 0
    kind = "i" if s0.is_signed else "u"
    return f"<{kind}{size // 8}", s0.start // 8


def _samples_matrix(frames: CanFrames, idx: np.ndarray, layout: SampleRunLayout) -> np.ndarray:
    """(frames, per_frame) physical samples of the frames `idx`."""
    s0 = layout.samples[0]
    if layout.packed_dtype is not None:
        size = int(np.dtype(layout.packed_dtype).itemsize)
        raw = np.ascontiguousarray(frames.data[idx, layout.packed_offset : layout.packed_offset + size * layout.per_frame])
        ints: npt.NDArray[np.integer[Any]] = raw.view(layout.packed_dtype).reshape(len(idx), layout.per_frame)
        return ints * float(s0.scale) + float(s0.offset)
    data = frames.data[idx]
    return np.stack([signal_values(data, s)[0] for s in layout.samples], axis=1)


@dataclass(slots=True)
class _Run:
    """A stretch of frames whose counters follow each other."""

    channel: str
    rate_hz: float
    unit: str
    start_index: int  # sample index of the first sample (counter clock)
    values: np.ndarray  # (frames, per_frame) physical


@dataclass(slots=True)
class RunState:
    """What a sample-run stream carries from one batch of frames to the next (a live bus)."""

    anchor_ns: int | None = None  # the counter clock's time of sample 0
    last_raw: int | None = None  # last counter as sent (for unwrapping)
    last: int | None = None  # last counter, unwrapped


def _add(q: DataQuality, reason: str, n: int) -> None:
    q.skipped_by_reason[reason] = q.skipped_by_reason.get(reason, 0) + n


def sample_runs(
    frames: CanFrames, layout: SampleRunLayout, q: DataQuality, state: RunState | None = None
) -> tuple[int, list[_Run]]:
    """(anchor_ns, runs): the counter clock's time of sample 0 and the contiguous runs of one
    sample-run message, with every gap, duplicate, overlap and reordering counted in `q`.

    With `state` (a stream read in batches), the anchor is the first batch's, counters continue
    from the last batch (a frame at or before the last counter is dropped and counted; a jump is a
    gap), and the clock's drift is not estimated.
    """
    fid = int(layout.message.frame_id)
    name = layout.name
    per = layout.per_frame
    idx = frames.select(fid)
    need = max(needed_bytes(s) for s in (layout.counter, *layout.samples))
    short = frames.length[idx] < need
    if short.any():
        _add(q, "sample frame shorter than its DBC message", int(short.sum()))
        first = int(idx[np.flatnonzero(short)[0]])
        q.error(
            f"{frames.path}: {int(short.sum())} {name} frame(s) shorter than {need} bytes, "
            f"first frame {first} ({int(frames.length[first])} bytes)"
        )
        idx = idx[~short]
    if not len(idx):
        return (state.anchor_ns or 0) if state is not None else 0, []
    counter_raw = signal_values(frames.data[idx], layout.counter)[1].astype(np.int64)
    bits = int(layout.counter.length)
    previous = state.last_raw if state is not None else None
    # unwrap the counter: each step taken modulo 2**bits, a wrap never mistaken for a jump back
    chain = np.concatenate([[previous], counter_raw]) if previous is not None else counter_raw
    steps = np.diff(chain)
    if bits < 63:
        wrap = np.int64(1) << np.int64(bits)
        steps = np.where(steps < -(wrap // 2), steps + wrap, steps)
    if previous is not None and state is not None and state.last is not None:
        counter = state.last + np.cumsum(steps)
    else:
        counter = np.concatenate([[counter_raw[0]], counter_raw[0] + np.cumsum(steps)])
    t = frames.time_ns[idx]  # int64 ns
    order = np.argsort(counter, kind="stable")
    if np.any(order != np.arange(len(order))):
        _add(q, "frame out of counter order (put in order)", int(np.count_nonzero(order != np.arange(len(order)))))
        counter, t, idx = counter[order], t[order], idx[order]
    step = np.diff(counter)
    dup = np.concatenate([[False], step == 0])
    overlap = np.concatenate([[False], (step > 0) & (step < per)])
    if state is not None and state.last is not None:
        late = counter <= state.last
        dup |= late & (counter == state.last)
        overlap |= late & (counter != state.last)
        first_step = counter - state.last
        overlap |= (first_step > 0) & (first_step < per) & (np.arange(len(counter)) == 0)
    if dup.any():
        _add(q, "repeated frame (same sample counter)", int(dup.sum()))
    if overlap.any():
        _add(q, "frame overlapping the previous (counter step < samples per frame)", int(overlap.sum()))
        first = int(np.flatnonzero(overlap)[0])
        q.error(f"{frames.path}: {name}: a frame overlaps the samples before it at t = {t[first] / 1e9:.6f} s")
    keep = ~(dup | overlap)
    counter, t, idx = counter[keep], t[keep], idx[keep]
    if not len(counter):
        return (state.anchor_ns or 0) if state is not None else 0, []
    if state is not None and state.anchor_ns is not None:
        anchor_ns = state.anchor_ns
    else:
        # the counter clock on the log clock: time of sample 0, from each frame's last sample
        t0_ns = int(t[0])
        rel_sample_s = (counter - counter[0] + per) / layout.rate_hz
        offsets = (t - t0_ns) / 1e9 - rel_sample_s  # exact differences of int64 ns
        med = float(np.median(offsets))
        anchor_ns = (round(t0_ns / 1000) + round(med * 1e6 - float(counter[0]) * 1e6 / layout.rate_hz)) * 1000
        clock: dict[str, float | int] = {"anchor_ns": int(anchor_ns), "frames": len(counter)}
        if state is None and len(counter) >= 3 and float(np.ptp(rel_sample_s)) > 0:
            slope, icept = np.polyfit(rel_sample_s, offsets, 1)
            clock["drift_ppm"] = float(slope * 1e6)
            clock["jitter_us"] = float(np.std(offsets - (slope * rel_sample_s + icept)) * 1e6)
        q.clock_by_channel[name] = clock
    # gaps: split into runs (the first frame also against the last batch's)
    chain = np.concatenate([[state.last], counter]) if state is not None and state.last is not None else counter
    t_chain = np.concatenate([[np.nan], t / 1e9]) if len(chain) > len(counter) else t / 1e9
    shift = len(chain) - len(counter)
    cuts_chain = np.flatnonzero(np.diff(chain) != per) + 1
    dropped = 0
    for c in cuts_chain:
        missing = (int(chain[c] - chain[c - 1]) - per) / per
        dropped += math.ceil(missing)
        q.error(
            f"{frames.path}: {name}: sample counter jumps {int(chain[c - 1])} -> {int(chain[c])} at t = {t_chain[c]:.6f} s: "
            f"{missing:g} frame(s) ({int(chain[c] - chain[c - 1]) - per} samples) missing"
        )
    if len(cuts_chain):
        q.gaps_by_channel[name] = q.gaps_by_channel.get(name, 0) + len(cuts_chain)
        q.dropped_frames_by_channel[name] = q.dropped_frames_by_channel.get(name, 0) + dropped
    cuts = [int(c) - shift for c in cuts_chain if int(c) - shift > 0]
    values = _samples_matrix(frames, idx, layout)
    runs = []
    for a, b in zip([0, *cuts], [*cuts, len(counter)], strict=True):
        runs.append(_Run(name, layout.rate_hz, layout.unit, int(counter[a]), values[a:b]))
    if state is not None:
        # carry the newest counter and its raw value (the unwrapped value modulo the counter's range)
        state.anchor_ns, state.last = anchor_ns, int(counter[-1])
        state.last_raw = state.last % (1 << bits) if bits < 63 else state.last
    return anchor_ns, runs


def run_blocks(
    anchor_ns: int, runs: list[_Run], layout: SampleRunLayout, *, frames_per_block: int | None = None, first_seq: int = 0
) -> list[SampleBlock]:
    """Sample blocks of contiguous runs on the counter clock (``anchor_ns`` = time of sample 0), each
    at most `frames_per_block` frames long (None: a block per run), numbered from `first_seq`."""
    out = []
    seq = first_seq
    for run in runs:
        step = frames_per_block or max(len(run.values), 1)
        for a in range(0, len(run.values), step):
            start_ns = anchor_ns + round((run.start_index + a * layout.per_frame) * 1e9 / layout.rate_hz)
            out.append(SampleBlock(run.channel, start_ns, layout.rate_hz, run.values[a : a + step].ravel(), seq, run.unit))
            seq += 1
    return out


def log_time_ns(time_ns: np.ndarray) -> np.ndarray:
    """A CAN log's timestamps (int64 ns) rounded to 1 us: candump's resolution, and the grid every
    CAN format shares, so a run's BLF and candump logs give the same series."""
    t = np.asarray(time_ns, dtype=np.int64)
    return (t + 500) // 1000 * 1000


class CanSource(Closing):
    """A CAN log decoded through a DBC into :class:`SampleBlock` and :class:`ScalarSeries`, in time order.

    Parameters
    ----------
    path : path
        A CAN log (:data:`ingest.can_io.CAN_SUFFIXES`).
    dbc : path
        The database that says what the frames hold (required).
    sample_rates_hz : dict, optional
        Sample rate per sample-run message name, overriding the DBC's ``GwSampleRateHz``.
    block_s : float
        Longest sample block yielded (s).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        dbc: str | os.PathLike[str] | None = None,
        *,
        sample_rates_hz: dict[str, float] | None = None,
        block_s: float = 0.1,
    ) -> None:
        self.path = str(path)
        if dbc is None:
            raise IngestError(
                f"{path}: a CAN log needs a DBC to say what its frames hold: give --dbc FILE, or dbc = ... in the "
                "gearbox config's [gearbox] section (gearwatch's own layout: configs/gearwatch-rig.dbc)"
            )
        self.dbc_path = str(dbc)
        self.db = load_dbc(dbc)
        self.frames = read_can_log(path)
        self.quality: DataQuality = self.frames.quality
        self.layouts = sample_run_layouts(self.db, sample_rates_hz)
        self.block_s = block_s

    def __iter__(self) -> Iterator[SampleBlock | ScalarSeries]:
        q = self.quality
        items: list[tuple[int, int, SampleBlock | ScalarSeries]] = []
        for layout in self.layouts.values():
            anchor_ns, runs = sample_runs(self.frames, layout, q)
            per_block = max(1, round(self.block_s * layout.rate_hz / layout.per_frame))
            for block in run_blocks(anchor_ns, runs, layout, frames_per_block=per_block):
                items.append((block.start_ns, 0, block))
        slow = _SlowDb(self.db, set(self.layouts))
        for sig in decode_log(self.frames, slow, quality=q, ignore_ids=set(self.layouts)):
            if not len(sig.time_ns):
                continue
            t_ns = log_time_ns(sig.time_ns)
            channel = f"{sig.message}.{sig.name}"
            # 1 s pieces, so slow values arrive beside the samples of their time
            edges = np.flatnonzero(np.diff(t_ns // 1_000_000_000)) + 1
            for a, b in zip(np.concatenate([[0], edges]), np.concatenate([edges, [len(t_ns)]]), strict=True):
                items.append((int(t_ns[a]), 1, ScalarSeries(channel, t_ns[a:b], sig.values[a:b], sig.unit)))
        items.sort(key=lambda it: (it[0], it[1]))
        for _, _, item in items:
            yield item


class _SlowDb:
    """The DBC's messages other than the sample runs (what :func:`decode_frames` decodes as scalars)."""

    def __init__(self, db: Any, skip_ids: set[int]) -> None:
        self.messages = [m for m in db.messages if int(m.frame_id) not in skip_ids]
