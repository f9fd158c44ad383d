"""The ISA-18.2 / IEC 62682 state machine of one alarm.

The states are the standard's A-H (survey section 4; OPC UA Part 9 gives the same as orthogonal
flags): A normal, B unacknowledged (active, not acknowledged), C acknowledged (active), D returned
to normal unacknowledged, E latched (returned to normal, held until an operator resets it), F
shelved, G suppressed by design, H out of service. :class:`AlarmStatus` keeps the flags that
decide the state and :meth:`AlarmStatus.state` names it; each method applies one stimulus and
returns the transition it made (``kind``, state before, state after) or None when it changed
nothing. Nothing here knows rules, frames or a clock: the engine and the ``alarms`` command both
drive it.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

__all__ = ["OPERATOR_ACTIONS", "AlarmState", "AlarmStatus", "Transition"]

OPERATOR_ACTIONS = ("acknowledge", "shelve", "unshelve", "remove_from_service", "return_to_service")
"""The stimuli an operator gives an alarm (each an :class:`AlarmStatus` method of that name); the
events they make have the same kinds."""


class AlarmState(StrEnum):
    NORMAL = "normal"  # A
    UNACKNOWLEDGED = "unacknowledged"  # B
    ACKNOWLEDGED = "acknowledged"  # C
    RTN_UNACKNOWLEDGED = "rtn_unacknowledged"  # D
    LATCHED = "latched"  # E
    SHELVED = "shelved"  # F
    SUPPRESSED = "suppressed_by_design"  # G
    OUT_OF_SERVICE = "out_of_service"  # H


Transition = tuple[str, AlarmState, AlarmState]  # (kind, before, after)


@dataclass(slots=True)
class AlarmStatus:
    """The flags behind one alarm's state.

    ``level`` is the annunciated condition: 0 none, +1/+2 alert/danger high, -1/-2 low. While the
    alarm is shelved, suppressed or out of service the condition is still followed (``condition``)
    but not annunciated; when it comes back, the state follows the condition then.
    """

    level: int = 0  # the annunciated condition level
    condition: int = 0  # the rule's condition level, annunciated or not
    acked: bool = True
    latched: bool = False  # returned to normal while latching: held until reset
    latching: bool = False
    shelved_until_ns: int | None = None  # shelved (a one-shot shelve has no expiry: -1)
    suppressed: bool = False
    out_of_service: bool = False

    def state(self) -> AlarmState:
        if self.out_of_service:
            return AlarmState.OUT_OF_SERVICE
        if self.shelved_until_ns is not None:
            return AlarmState.SHELVED
        if self.suppressed:
            return AlarmState.SUPPRESSED
        if self.level != 0:
            return AlarmState.ACKNOWLEDGED if self.acked else AlarmState.UNACKNOWLEDGED
        if self.latched:
            return AlarmState.LATCHED
        return AlarmState.NORMAL if self.acked else AlarmState.RTN_UNACKNOWLEDGED

    def _hidden(self) -> bool:
        return self.out_of_service or self.shelved_until_ns is not None or self.suppressed

    def _step(self, kind: str, before: AlarmState) -> Transition | None:
        after = self.state()
        return (kind, before, after) if (after != before or kind in ("escalate", "deescalate")) else None

    def condition_to(self, level: int) -> Transition | None:
        """The rule's condition changed to `level`: raise, escalate, de-escalate or clear."""
        before = self.state()
        old = self.level
        self.condition = level
        if self._hidden() or level == old:
            return None
        if level == 0:
            self.level = 0
            if self.latching:
                self.latched = True
            return self._step("clear", before)
        self.latched = False
        self.level = level
        if old == 0 or (old > 0) != (level > 0):
            self.acked = False
            return self._step("raise", before)
        if abs(level) > abs(old):
            self.acked = False  # a higher severity annunciates again
            return self._step("escalate", before)
        return self._step("deescalate", before)

    def acknowledge(self) -> Transition | None:
        """An operator acknowledges: B -> C, D -> A; in E it resets the latch (E -> A)."""
        before = self.state()
        if before in (AlarmState.UNACKNOWLEDGED, AlarmState.RTN_UNACKNOWLEDGED):
            self.acked = True
            return self._step("acknowledge", before)
        if before is AlarmState.LATCHED:
            self.latched = False
            self.acked = True
            return self._step("reset", before)
        return None

    def _reveal(self, kind: str, before: AlarmState) -> Transition | None:
        """Back from shelved / suppressed / out of service: the state follows the condition now."""
        if self._hidden():
            return self._step(kind, before)
        self.level = self.condition
        self.latched = False
        self.acked = self.level == 0
        return self._step(kind, before)

    def shelve(self, until_ns: int | None) -> Transition | None:
        """Shelve (``until_ns`` None: a one-shot shelve, until unshelved by hand)."""
        if self.out_of_service or self.shelved_until_ns is not None:
            return None
        before = self.state()
        self.shelved_until_ns = -1 if until_ns is None else int(until_ns)
        self.level = 0
        return self._step("shelve", before)

    def unshelve(self, *, expired: bool = False) -> Transition | None:
        if self.shelved_until_ns is None:
            return None
        before = self.state()
        self.shelved_until_ns = None
        return self._reveal("shelve_expired" if expired else "unshelve", before)

    def shelf_expired(self, time_ns: int) -> bool:
        return self.shelved_until_ns is not None and self.shelved_until_ns >= 0 and time_ns >= self.shelved_until_ns

    def suppress(self) -> Transition | None:
        if self.suppressed:
            return None
        before = self.state()
        self.suppressed = True
        if not (self.out_of_service or self.shelved_until_ns is not None):
            self.level = 0
        return self._step("suppress", before)

    def unsuppress(self) -> Transition | None:
        if not self.suppressed:
            return None
        before = self.state()
        self.suppressed = False
        return self._reveal("unsuppress", before)

    def remove_from_service(self) -> Transition | None:
        if self.out_of_service:
            return None
        before = self.state()
        self.out_of_service = True
        self.level = 0
        return self._step("remove_from_service", before)

    def return_to_service(self) -> Transition | None:
        if not self.out_of_service:
            return None
        before = self.state()
        self.out_of_service = False
        return self._reveal("return_to_service", before)

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}  # all scalars: asdict's deep copy costs

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AlarmStatus:
        known = {k: data[k] for k in cls.__dataclass_fields__ if k in data}
        return cls(**known)
