"""Operator actions on stored alarms (``gearwatch alarms ack|shelve|unshelve|...``).

An action needs no rules: it is a stimulus to the alarm's ISA-18.2 state machine
(:class:`~monitor.alarms.states.AlarmStatus`), applied to the state the store holds and written
back with its event in one transaction. Its time is the gearbox's clock -- the end of the last
window the engine evaluated -- so a shelf's expiry is measured in the same time as the frames;
the wall-clock time goes into the event's note.
"""

from __future__ import annotations

import datetime as dt
import difflib
from typing import Any

from ..alarms.engine import AlarmEvent
from ..alarms.rules import check_shelf_s, direction_name, severity_name
from ..alarms.states import OPERATOR_ACTIONS, AlarmStatus, Transition
from .errors import StoreError
from .sqlite import AlarmStore

__all__ = ["ACTIONS", "apply_action", "resolve_gearbox"]

ACTIONS = OPERATOR_ACTIONS
_NS = 1_000_000_000


def resolve_gearbox(store: AlarmStore, gearbox: str | None) -> str:
    """The gearbox an action or listing is about: the one given, or the store's only one."""
    known = store.gearboxes()
    if gearbox is not None:
        if gearbox not in known:
            raise StoreError(f"the store has no gearbox {gearbox!r} (it has {', '.join(known) or 'none'})")
        return gearbox
    if len(known) != 1:
        raise StoreError(f"the store holds {len(known)} gearboxes ({', '.join(known) or 'none'}): name one with --gearbox")
    return known[0]


class UnknownAlarmError(StoreError, LookupError):
    """An action or a query names an alarm the store does not hold for that gearbox (a usage error:
    the command line exits 2)."""


def unknown_alarm(gearbox: str, alarm: str, known: list[str]) -> str:
    """The message for an alarm name the gearbox does not have, with the nearest it has.

    >>> unknown_alarm("rig", "rms_hgh", ["rms_high", "kurtosis_high"])
    "gearbox 'rig' has no stored alarm 'rms_hgh' (did you mean 'rms_high'?); it has rms_high, kurtosis_high"
    """
    near = difflib.get_close_matches(alarm, known, n=1, cutoff=0.6)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return f"gearbox {gearbox!r} has no stored alarm {alarm!r}{hint}; it has {', '.join(known) or 'none'}"


def operator_note(action: str, note: str = "", *, operator: str = "operator", duration_s: float | None = None) -> str:
    """An operator action's note: who, the wall time (UTC, to the microsecond: with it, every action
    is its own event, :func:`~monitor.store.sqlite.event_id`), the operator's words and, for a
    shelf, how long."""
    wall = dt.datetime.now(dt.UTC).isoformat(timespec="microseconds")
    text = f"by {operator or 'operator'} at {wall}" + (f": {note}" if note else "")
    if action == "shelve":
        text += " (until unshelved)" if duration_s is None else f" (for {duration_s:g} s)"
    return text


def apply_action(
    store: AlarmStore,
    gearbox: str,
    alarm: str,
    action: str,
    *,
    note: str = "",
    duration_s: float | None = None,
    operator: str = "operator",
) -> AlarmEvent | None:
    """Apply `action` to the stored `alarm`; the event it made (None when it changed nothing:
    acknowledging an acknowledged alarm, unshelving one that is not shelved)."""
    if action not in ACTIONS:
        raise ValueError(f"{action=} must be one of {ACTIONS}")
    state = store.engine_state(gearbox)
    rules = (state or {}).get("rules", {})
    if alarm not in rules:
        raise UnknownAlarmError(unknown_alarm(gearbox, alarm, list(rules)))
    assert state is not None
    entry = rules[alarm]
    status = AlarmStatus.from_dict(entry["status"])
    now = int(state.get("last_time_ns") or 0)
    step: Transition | None
    if action == "shelve":
        check_shelf_s(duration_s)
        step = status.shelve(None if duration_s is None else now + round(duration_s * _NS))
    else:
        step = getattr(status, action)()
    if step is None:
        return None
    kind, before, after = step
    text = operator_note(action, note, operator=operator, duration_s=duration_s)
    event = AlarmEvent(
        gearbox, alarm, now, kind, str(before), str(after), severity_name(status.level), direction_name(status.level), note=text
    )
    entry["status"] = status.to_dict()
    entry["since_ns"] = now
    row: dict[str, Any] = {
        "state": str(status.state()),
        "severity": severity_name(status.level),
        "direction": direction_name(status.level),
        "since_ns": now,
        "last_value": entry.get("last_value"),
        "raised": entry.get("raised", 0),
    }
    store.save(gearbox, state, [event], {alarm: row})
    return event
