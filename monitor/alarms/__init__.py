"""The per-gearbox alarm engine: rules from the config, ISA-18.2 alarm states, and their store.

``rules`` holds the rule types the config parses into; ``states`` the ISA-18.2 / IEC 62682 state
machine of one alarm; ``kernel`` the compiled condition loop (deadband, M-of-N voting, on- and
off-delays) with its slow reference; ``engine`` evaluates a gearbox's rules over feature frames and
turns condition changes into :class:`~monitor.alarms.engine.AlarmEvent` s; ``store`` keeps events,
states, baselines and frames in SQLite. The engine's input columns come from the frames through
:mod:`monitor.core.alarm_inputs`, outside this package: ``config`` imports ``alarms`` (the rule types),
never the other way.

The engine is a pure core: no files, no clock of its own (time comes from the frames), so the
offline ``analyze`` and the streaming service run the same code.

Submodules are imported on first use (the config loader needs only ``rules``, and the command
line starts faster without numba).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .engine import AlarmEngine, AlarmEvent, AlarmInputs
    from .rules import AlarmRule, Limits, OperatingClass
    from .states import AlarmState

__all__ = ["AlarmEngine", "AlarmEvent", "AlarmInputs", "AlarmRule", "AlarmState", "Limits", "OperatingClass"]

_WHERE = {
    "AlarmEngine": "engine",
    "AlarmEvent": "engine",
    "AlarmInputs": "engine",
    "AlarmRule": "rules",
    "Limits": "rules",
    "OperatingClass": "rules",
    "AlarmState": "states",
}


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'monitor.alarms' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)
