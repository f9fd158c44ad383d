"""Live sources: a python-can bus, a growing MCAP file, and a replay of any log in real time.

All of them yield the same :class:`SampleBlock` and :class:`ScalarSeries` items as the offline
readers, so the streaming extractor (and ``gearwatch serve``) cannot tell them apart:

* :class:`CanBusSource` reads frames from any python-can bus (``virtual``, ``socketcan``,
  ``udp_multicast``, vendor interfaces) in batches of ``batch_s`` and decodes each batch like a CAN
  log (:mod:`ingest.can_source`): sample runs on the counter clock, anchored by the first batch,
  counters carried from batch to batch (gaps, repeats, overlaps counted), slow signals as series;
* :func:`follow_mcap` reads an MCAP file while it is being written (``McapLogWriter(...,
  atomic=False)`` or another recorder), ending when the file is finished or stops growing;
* :func:`replay` paces the items of any source by their timestamps at ``speed`` x real time;
  :func:`send_log` puts the frames of a CAN log on a bus at their recorded pace (a rig on a
  desk).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .blocks import DataQuality, SampleBlock, ScalarSeries
from .can_io import decode_frames, frames_from_messages, load_dbc, read_can_log
from .can_source import RunState, _SlowDb, log_time_ns, run_blocks, sample_run_layouts, sample_runs
from .mcap_io import Follow, McapSource
from .source import Closing

__all__ = ["CanBusSource", "follow_mcap", "item_time_ns", "replay", "send_log"]

Item = SampleBlock | ScalarSeries


class CanBusSource(Closing):
    """Frames from a python-can bus, decoded through a DBC, as blocks and series.

    Parameters
    ----------
    bus : can.BusABC or dict
        An open bus, or the keyword arguments of ``can.Bus`` (``{"interface": "virtual",
        "channel": "rig"}``); a bus opened here is shut down at the end.
    dbc : path
        The database of the frames.
    batch_s : float
        Frames are gathered this long (bus time) before a batch is decoded.
    idle_timeout_s : float
        The stream ends after this long without a frame (with `end_on_idle`; otherwise the frames
        gathered so far are decoded then, and the stream waits on until `stop`).
    max_frames : int, optional
        End after this many frames.
    stop : threading.Event, optional
        Set it to end the stream.

    As a context manager, leaving the ``with`` block ends the stream and shuts down a bus opened here.
    """

    def __init__(
        self,
        bus: Any,
        dbc: str | os.PathLike[str],
        *,
        sample_rates_hz: dict[str, float] | None = None,
        batch_s: float = 0.1,
        idle_timeout_s: float = 1.0,
        max_frames: int | None = None,
        stop: threading.Event | None = None,
        end_on_idle: bool = True,
    ) -> None:
        import can

        self._own = isinstance(bus, dict)
        self.bus = can.Bus(**bus) if isinstance(bus, dict) else bus
        self.path = f"can bus {getattr(self.bus, 'channel_info', '') or bus}"
        self.db = load_dbc(dbc)
        self.layouts = sample_run_layouts(self.db, sample_rates_hz)
        self.slow = _SlowDb(self.db, set(self.layouts))
        self.batch_s = batch_s
        self.idle_timeout_s = idle_timeout_s
        self.max_frames = max_frames
        self.stop = stop or threading.Event()
        self.end_on_idle = end_on_idle
        self.quality = DataQuality(self.path)
        self.frames_seen = 0
        self._closed = False

    def __iter__(self) -> Iterator[Item]:
        states = {fid: RunState() for fid in self.layouts}
        seqs = dict.fromkeys(self.layouts, 0)
        pending: list[Any] = []
        first_t: float | None = None
        try:
            while not self.stop.is_set():
                msg = self.bus.recv(timeout=self.idle_timeout_s)
                if msg is None:
                    if self.end_on_idle:
                        break
                    if pending:  # a quiet bus: what came so far is decoded now, not at the next frame
                        yield from self._decode(pending, states, seqs)
                        pending, first_t = [], None
                    continue
                self.frames_seen += 1
                pending.append(msg)
                if first_t is None:
                    first_t = msg.timestamp
                full = self.max_frames is not None and self.frames_seen >= self.max_frames
                if msg.timestamp - first_t >= self.batch_s or full:
                    yield from self._decode(pending, states, seqs)
                    pending, first_t = [], None
                if full:
                    break
            if pending:
                yield from self._decode(pending, states, seqs)
        finally:
            self._shutdown()

    def close(self) -> None:
        """End the stream (a running iteration stops at its next frame) and release the bus."""
        self.stop.set()
        self._shutdown()

    def _shutdown(self) -> None:
        if self._own and not self._closed:  # a bus opened here is shut down once
            self._closed = True
            self.bus.shutdown()

    def _decode(self, msgs: list[Any], states: dict[int, RunState], seqs: dict[int, int]) -> Iterator[Item]:
        frames = frames_from_messages(msgs, path=self.path)
        q = self.quality
        q.messages += len(frames)
        q.records += len(frames)
        for fid, layout in self.layouts.items():
            anchor_ns, runs = sample_runs(frames, layout, q, states[fid])
            blocks = run_blocks(anchor_ns, runs, layout, first_seq=seqs[fid])
            seqs[fid] += len(blocks)
            yield from blocks
        for sig in decode_frames(frames, self.slow, quality=q, ignore_ids=self.layouts):
            if len(sig.time_ns):
                yield ScalarSeries(f"{sig.message}.{sig.name}", log_time_ns(sig.time_ns), sig.values, sig.unit)


def follow_mcap(
    path: str | os.PathLike[str],
    *,
    poll_s: float = 0.05,
    idle_timeout_s: float = 2.0,
    stop: threading.Event | None = None,
    **options: Any,
) -> McapSource:
    """An MCAP file read while it is written: a :class:`~ingest.mcap_io.McapSource` that waits for
    more data at the end of the file, until the footer or `idle_timeout_s` without growth."""
    return McapSource(path, follow=Follow(poll_s, idle_timeout_s, stop), **options)


def item_time_ns(item: Item) -> int:
    """When a live source would have `item`: a block at its end (when its last sample exists), a
    series at its first value."""
    if isinstance(item, SampleBlock):
        return int(item.end_ns)
    return int(item.time_ns[0]) if len(item.time_ns) else 0


def replay(
    items: Iterable[Item],
    *,
    speed: float | None = 1.0,
    stop: threading.Event | None = None,
    unpaced_until_ns: int | None = None,
    caught_up: Callable[[], None] | None = None,
) -> Iterator[Item]:
    """The items of a source, each released when its time (:func:`item_time_ns`) comes at `speed` x
    real time (None: as fast as they come). Items up to `unpaced_until_ns` are released at once (a
    restarted service catching up on what it had evaluated), and `caught_up` is called before the
    pace starts (it may wait until they are evaluated: a pace started beside a backlog sheds what
    does not fit behind it); setting `stop` ends the wait and the stream."""
    start_wall: float | None = None
    start_t = 0
    for item in items:
        t = item_time_ns(item)
        if speed is not None and (unpaced_until_ns is None or t > unpaced_until_ns):
            if start_wall is None:
                if caught_up is not None and unpaced_until_ns is not None:
                    caught_up()
                start_wall, start_t = time.monotonic(), t
            wait = (t - start_t) / 1e9 / speed - (time.monotonic() - start_wall)
            if wait > 0:
                if stop is None:
                    time.sleep(wait)
                elif stop.wait(wait):
                    return
        yield item


def send_log(path: str | os.PathLike[str], bus: Any, *, speed: float | None = 1.0, stop: threading.Event | None = None) -> int:
    """Send every data frame of a CAN log to a python-can `bus` at its recorded pace (`speed` x real
    time; None: back to back). Returns the frames sent."""
    import can

    frames = read_can_log(path)
    t0_log = float(frames.time_s[0]) if len(frames) else 0.0
    t0 = time.monotonic()
    sent = 0
    for k in range(len(frames)):
        if stop is not None and stop.is_set():
            break
        if frames.is_error[k]:
            continue
        if speed is not None:
            wait = (float(frames.time_s[k]) - t0_log) / speed - (time.monotonic() - t0)
            if wait > 0:
                time.sleep(wait)
        msg = can.Message(
            timestamp=float(frames.time_s[k]),
            arbitration_id=int(frames.arbitration_id[k]),
            is_extended_id=bool(frames.is_extended[k]),
            is_fd=bool(frames.is_fd[k]),
            bitrate_switch=bool(frames.is_fd[k]),
            is_remote_frame=bool(frames.is_remote[k]),
            data=bytes(frames.data[k, : frames.length[k]]),
        )
        bus.send(msg)
        sent += 1
    return sent
