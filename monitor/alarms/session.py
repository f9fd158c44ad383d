"""What one evaluation of a gearbox's alarm rules found, for the summary, the report and the exit code.

``analyze`` runs its logs through :class:`monitor.core.gearbox.GearboxCore` (whose engine continues from a
store's saved state when given) and :func:`alarm_run` gathers the engine's events, states, bad
actors and floods into an :class:`AlarmRun`.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

from .engine import AlarmEngine, AlarmEvent
from .rules import AlarmRule

__all__ = ["SEVERITIES", "AlarmRun", "alarm_run", "alarm_table"]

SEVERITIES = ("alert", "danger")


@dataclass(slots=True)
class AlarmRun:
    """What one evaluation found."""

    gearbox: str
    events: list[AlarmEvent]
    states: dict[str, dict[str, Any]]
    bad_actors: dict[str, Any]
    floods: int
    in_flood: bool
    windows: int
    already_evaluated: int = 0  # windows a store had evaluated before (left out)
    continued: bool = False  # the engine continued from a stored state
    missing_inputs: dict[str, str] = field(default_factory=dict)  # rule -> its input no frame has
    trace: dict[str, Any] = field(default_factory=dict)

    def raised(self, severity: str) -> list[AlarmEvent]:
        """Raises (and escalations) in this run of `severity` or worse."""
        worst = SEVERITIES.index(severity)
        return [e for e in self.events if e.kind in ("raise", "escalate") and SEVERITIES.index(e.severity) >= worst]

    def raised_counts(self) -> dict[str, int]:
        """How many raises (and escalations) of each severity or worse this run had."""
        return {s: len(self.raised(s)) for s in SEVERITIES}

    def to_dict(self) -> dict[str, Any]:
        return {
            "rules": len(self.states),
            "windows_evaluated": self.windows,
            "windows_already_in_store": self.already_evaluated,
            "continued_from_store": self.continued,
            "raised": self.raised_counts(),
            "events": [e.to_dict() for e in self.events],
            "states": self.states,
            "floods": self.floods,
            "in_flood": self.in_flood,
            "bad_actors": self.bad_actors,
            "missing_inputs": self.missing_inputs,
        }


_SCUFFING_INPUTS = ("twin.s_b", "twin.risk_level")


def _missing(rules: Mapping[str, AlarmRule], columns: Collection[str]) -> dict[str, str]:
    out = {}
    for name, rule in rules.items():
        if rule.input not in columns:
            why = ""
            if rule.kind == "twin" and rule.input in _SCUFFING_INPUTS:
                why = " (the scuffing rating needs an [oil] section and the frames' torque, speed and oil temperature)"
            elif rule.kind == "twin":
                why = " (the stiffness and residual outputs come with the Kalman twin, which needs the twin's config sections)"
            out[name] = f"{rule.input}: in no frame{why}"
    return out


def alarm_run(
    engine: AlarmEngine, events: list[AlarmEvent], columns: Collection[str], windows: int, continued: bool, trace: dict[str, Any]
) -> AlarmRun:
    """What `engine` found over `windows` frames (the ones before its stored time included) whose
    inputs had `columns`: its `events`, states, bad actors and floods, the rules' `trace`."""
    return AlarmRun(
        engine.gearbox,
        events,
        engine.states(),
        engine.bad_actors(),
        engine.floods,
        engine.in_flood,
        windows - engine.already_evaluated,
        engine.already_evaluated,
        continued,
        _missing(engine.rules, columns),
        trace,
    )


def alarm_table(run: AlarmRun) -> list[str]:
    """The short table the command line prints: each alarm's state, raises and last value."""
    if not run.states:
        return []
    lines = [f"{'alarm':<20} {'state':<20} {'severity':<8} {'raised':>6}  {'last value':>12}  input"]
    for name, s in run.states.items():
        last = s["last_value"]
        shown = "" if last is None else f"{last:.4g}"
        lines.append(f"{name:<20} {s['state']:<20} {s['severity'] or '-':<8} {s['raised']:>6}  {shown:>12}  {s['input']}")
    return lines
