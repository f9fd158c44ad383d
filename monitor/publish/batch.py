"""What a sink is fed (:mod:`.sinks`): one committed batch of one gearbox as neutral rows, and
the sink protocol."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from ..alarms.engine import AlarmEvent
    from ..store.sqlite import OutboxMessage

__all__ = ["Batch", "Sink"]


@dataclass(frozen=True, slots=True)
class Batch:
    """One committed step of one gearbox, as neutral rows.

    ``rows``: one per frame (``frame``, ``window``, ``start_ns``, ``end_ns``, ``channel.indicator``
    values, ``twin.*``); ``events``: the alarm events the step raised, in order; ``states``: each
    alarm's state after them (``state``, ``severity``, ``since_ns``, ``last_value``, ``raised``);
    ``last_end_ns``: the newest frame's end (the last one before when the step closed none);
    ``trace``: the engine's per-window values and limits of these frames, where kept.
    """

    gearbox: str
    rows: Sequence[Mapping[str, Any]]
    events: Sequence[AlarmEvent]
    states: Mapping[str, Mapping[str, Any]]
    last_end_ns: int | None = None
    trace: Mapping[str, Any] = field(default_factory=dict)


class Sink(Protocol):
    """An output of the service's gearbox worker (module docstring). A sink that subclasses this
    inherits a no-op for each step it has nothing to do in."""

    def item(self, item: Any) -> None:
        """Each raw item as the worker reads it (a recording keeps them; most sinks ignore them)."""
        return None

    def outbox(self, batch: Batch) -> list[tuple[OutboxMessage, AlarmEvent | None]]:
        """Messages to queue in the store with the batch, each with the event it reports (None: a
        state or value update, queued whenever the batch is)."""
        return []

    def written(self, batch: Batch) -> None:
        """The batch is stored."""
        return None

    def close(self) -> None:
        """The worker stops."""
        return None
