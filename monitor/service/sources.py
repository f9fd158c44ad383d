"""``serve --source URI``: what a live source's address means, and the source it opens.

============================================  ===================================================
``replay://PATH?speed=4``                     any log gearwatch reads, released at 4x real time
                                              (``speed=1``: real time; ``speed=0``: as fast as the
                                              pipelines take it, which never sheds)
``replay://PATH?speed=10&loop=2160``          the log played 2160 times end to end, each pass's
                                              times moved on by the log's span: a soak test of
                                              hours or days from one recording (quality counts:
                                              the first pass's)
``follow://PATH.mcap``                        an MCAP file while a recorder writes it; ends when
                                              the file is finished or stops growing (``idle_s=``)
``can://INTERFACE/CHANNEL``                   a python-can bus (``virtual``, ``socketcan``,
                                              ``udp_multicast``, vendor interfaces), decoded with
                                              the gearbox's DBC (``?dbc=FILE`` to name another;
                                              ``&bitrate=`` and other ``can.Bus`` keywords pass on)
============================================  ===================================================
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qsl, unquote, urlsplit

__all__ = ["SCHEMES", "SourceError", "SourceSpec", "open_source", "parse_source"]

SCHEMES = ("replay", "follow", "can")


class SourceError(ValueError):
    """A ``--source`` the service cannot open; the message names the URI and what is wrong."""


@dataclass(frozen=True, slots=True)
class SourceSpec:
    """A parsed ``--source``."""

    uri: str
    scheme: str
    target: str  # the path, or the CAN interface
    channel: str = ""  # the CAN channel
    options: dict[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """The name frames carry as their ``log`` (a frame id is ``name#window``)."""
        if self.scheme == "can":
            return f"can:{self.target}/{self.channel}"
        return os.path.basename(self.target)

    @property
    def paced(self) -> bool:
        """Whether items come at the pace of time (then a full queue sheds rather than waits)."""
        return self.scheme == "can" or (self.scheme == "replay" and float(self.options.get("speed", "1")) > 0)


_OPTIONS = {"replay": ("speed", "loop"), "follow": ("idle_s",)}
MAX_LOOPS = 1_000_000
_CAN_INTEGERS = ("bitrate", "data_bitrate")


def _finite(text: str) -> float | None:
    """`text` as a finite number, or None."""
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def parse_source(uri: str) -> SourceSpec:
    """``--source``'s URI as a :class:`SourceSpec` (module docstring), or a :class:`SourceError`."""
    parts = urlsplit(uri)
    if parts.scheme not in SCHEMES:
        raise SourceError(f"--source {uri!r}: the scheme must be one of {', '.join(s + '://' for s in SCHEMES)}")
    options = dict(parse_qsl(parts.query, keep_blank_values=True))
    if parts.scheme == "can":
        channel = parts.path.strip("/")
        if not parts.netloc or not channel:
            raise SourceError(f"--source {uri!r}: a CAN source is can://INTERFACE/CHANNEL, for example can://virtual/rig")
        for key in _CAN_INTEGERS:  # python-can's bus keywords that are numbers (the rest pass on as text)
            if key in options and not options[key].isdigit():
                raise SourceError(f"--source {uri!r}: {key}={options[key]!r} must be a whole number (bits per second)")
        return SourceSpec(uri, "can", parts.netloc, unquote(channel), options)
    known = _OPTIONS[parts.scheme]
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise SourceError(f"--source {uri!r}: unknown option(s) {', '.join(unknown)} for {parts.scheme}:// (it takes "
                          f"{', '.join(known)})")  # fmt: skip
    path = unquote(parts.netloc + parts.path)
    if not path:
        raise SourceError(f"--source {uri!r}: no file named (for example {parts.scheme}://run.mcap)")
    if parts.scheme == "replay":
        speed = _finite(options.get("speed", "1"))  # inf shed every item: 0 is as fast as possible
        if speed is None or speed < 0:
            raise SourceError(
                f"--source {uri!r}: speed={options['speed']!r} must be a finite number >= 0 (0: as fast as possible)"
            )
    if parts.scheme == "replay" and "loop" in options:
        loops = options["loop"]
        if not loops.isdigit() or not 1 <= int(loops) <= MAX_LOOPS:
            raise SourceError(f"--source {uri!r}: loop={loops!r} must be a whole number of passes, 1..{MAX_LOOPS}")
    if parts.scheme == "follow" and "idle_s" in options:
        idle = _finite(options["idle_s"])
        if idle is None or idle <= 0:
            raise SourceError(f"--source {uri!r}: idle_s={options['idle_s']!r} must be a number of seconds > 0")
    if parts.scheme == "follow" and not path.endswith(".mcap"):
        raise SourceError(f"--source {uri!r}: follow:// reads a growing MCAP file (.mcap)")
    return SourceSpec(uri, parts.scheme, path, "", options)


def open_source(
    spec: SourceSpec,
    *,
    options: Any,
    stop: threading.Event,
    fast_until_ns: int | None = None,
    caught_up: Callable[[], None] | None = None,
) -> tuple[Iterator[Any], Any, Callable[[], str | None]]:
    """The items of `spec`, its :class:`~ingest.DataQuality` (`options`: the readers'
    :class:`~ingest.SourceOptions` from the gearbox config) and, once the items end, why they
    ended where that is a fault (a followed recording that stopped growing), else None. The
    iteration ends when `stop` is set, at the next item. A replay releases the items that end before `fast_until_ns` (what a
    restarted service had already evaluated) at once, and paces the rest once `caught_up` returns
    (:func:`ingest.live.replay`)."""
    from ingest import open_log
    from ingest.live import CanBusSource, follow_mcap, replay

    if spec.scheme == "can":
        dbc = spec.options.get("dbc") or options.dbc
        if dbc is None:
            raise SourceError(f"--source {spec.uri!r}: a CAN source needs a DBC: the gearbox's dbc key, or ?dbc=FILE")
        bus_kwargs: dict[str, Any] = {"interface": spec.target, "channel": spec.channel}
        for key, value in spec.options.items():
            if key != "dbc":
                bus_kwargs[key] = int(value) if value.isdigit() else value
        # a quiet bus does not end the service's stream: it waits (checking `stop` every 0.2 s)
        bus = CanBusSource(bus_kwargs, dbc, sample_rates_hz=options.sample_rates_hz, stop=stop, idle_timeout_s=0.2,
                           end_on_idle=False)  # fmt: skip
        return _until(iter(bus), stop, bus), bus.quality, _normal
    if spec.scheme == "follow":
        idle_s = float(spec.options.get("idle_s", "5"))
        src = follow_mcap(spec.target, stop=stop, idle_timeout_s=idle_s)
        follow = src.follow
        assert follow is not None

        def stalled() -> str | None:
            if not follow.idled:
                return None
            return f"stalled: the recording stopped growing for {idle_s:g} s before its end (no MCAP footer)"

        return _until(iter(src), stop, src), src.quality, stalled
    src = open_log(spec.target, options)
    speed = float(spec.options.get("speed", "1"))
    passes = int(spec.options.get("loop", "1"))
    items = iter(src) if passes == 1 else _looped(src, lambda: open_log(spec.target, options), passes)
    paced = replay(items, speed=speed if speed > 0 else None, stop=stop, unpaced_until_ns=fast_until_ns,
                   caught_up=caught_up)  # fmt: skip
    return _until(paced, stop, src), src.quality, _normal


def _looped(first: Any, reopen: Callable[[], Any], passes: int) -> Iterator[Any]:
    """The items of `first`, then of `passes` - 1 more openings of the same log, each moved on in
    time by the log's span (its first sample to the end of its last block), so the passes join end
    to end as one longer recording."""
    import dataclasses

    from ingest import SampleBlock

    lo, hi = None, None
    for item in first:
        if isinstance(item, SampleBlock):
            start, end = item.start_ns, item.end_ns
        elif len(item.time_ns):
            start, end = int(item.time_ns[0]), int(item.time_ns[-1])
        else:
            yield item
            continue
        lo, hi = (start, end) if lo is None or hi is None else (min(lo, start), max(hi, end))
        yield item
    if lo is None or hi is None:
        return
    span = hi - lo
    for k in range(1, passes):
        with reopen() as again:
            for item in again:
                if isinstance(item, SampleBlock):
                    yield dataclasses.replace(item, start_ns=item.start_ns + k * span)
                else:
                    yield dataclasses.replace(item, time_ns=item.time_ns + k * span)


def _normal() -> str | None:
    return None


def _until(items: Iterator[Any], stop: threading.Event, owner: Any) -> Iterator[Any]:
    try:
        for item in items:
            if stop.is_set():
                break
            yield item
    finally:
        close = getattr(owner, "close", None)
        if close is not None:
            close()
