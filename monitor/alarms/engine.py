"""The alarm engine of one gearbox: its rules over a stream of feature frames -> alarm events.

:meth:`AlarmEngine.process` takes the next frames (:class:`AlarmInputs`: each window's end time,
its id and the input columns) and returns the :class:`AlarmEvent` s they caused. For each rule it
works out, per window, the measured value (or its trend), the operating class, whether the window
is evaluated at all, and the limits (fixed, per class, or learned from the baseline); the compiled
:mod:`~monitor.alarms.kernel` turns that into condition levels, and only where a level changes
does Python drive the ISA-18.2 state machine (:mod:`~monitor.alarms.states`). So the cost per
rule-window is the kernel's, and a batch of one frame (the streaming service) or of a whole log
(``analyze``) gives the same events.

The engine has no clock: time is the frames' (``time_ns``, the window's end). Operator actions
(acknowledge, shelve, out of service) take the time they happen at. :meth:`AlarmEngine.state_dict`
is everything needed to continue (JSON-ready), so a restart -- or a second ``analyze --db`` --
goes on where the last stopped.

Alarm floods follow ISA-18.2 (survey section 4): a flood starts when more than 10 alarms were raised
in the last 10 minutes of the gearbox and ends when fewer than 5 were.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .kernel import condition_levels, new_state
from .rules import AlarmRule, check_shelf_s, direction_name, severity_name
from .states import AlarmStatus, Transition

__all__ = ["FLOOD_END", "FLOOD_START", "FLOOD_WINDOW_S", "AlarmEngine", "AlarmEvent", "AlarmInputs"]

FLOOD_WINDOW_S = 600.0
FLOOD_START = 10  # more than this many raised in the window starts a flood
FLOOD_END = 5  # fewer than this ends it
_SIGMA = 1.482602218505602  # MAD -> sigma of a normal distribution
_SIGMA_FLOOR = 0.01  # a learned sigma is at least 1 % of |median| (a constant baseline still has a band)
_NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class AlarmInputs:
    """Frames as the engine reads them: window end times (int64 ns, increasing), ids, columns."""

    time_ns: np.ndarray
    frame_ids: Sequence[str]
    columns: Mapping[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.time_ns)

    def column(self, name: str | None) -> np.ndarray | None:
        if name is None or name not in self.columns:
            return None
        return np.asarray(self.columns[name], dtype=np.float64)

    def slice(self, start: int, stop: int | None = None) -> AlarmInputs:
        """Frames ``start`` to ``stop`` (the rest with no ``stop``)."""
        cut = slice(start, stop)
        return AlarmInputs(self.time_ns[cut], self.frame_ids[cut], {k: v[cut] for k, v in self.columns.items()})


@dataclass(frozen=True, slots=True)
class AlarmEvent:
    """A state change of one alarm (DESIGN's AlarmEvent): raise, escalate, de-escalate, clear,
    acknowledge, reset, shelve, unshelve, shelve_expired, suppress, unsuppress,
    remove_from_service, return_to_service; or of the gearbox (``alarm`` ""): flood_start,
    flood_end. With the value and limit that caused it, the operating class and the frame."""

    gearbox: str
    alarm: str
    time_ns: int
    kind: str
    state_before: str
    state_after: str
    severity: str = ""  # "alert" / "danger" of the level the alarm is at after the event (before, for a clear)
    direction: str = ""  # "high" / "low"
    value: float = math.nan
    limit: float = math.nan
    op_class: str = ""
    frame: str = ""
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}  # all scalars: asdict's deep copy costs
        for k in ("value", "limit"):
            d[k] = None if not math.isfinite(d[k]) else d[k]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> AlarmEvent:
        known = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        for k in ("value", "limit"):
            known[k] = math.nan if known.get(k) is None else float(known[k])
        return cls(**known)


@dataclass(slots=True)
class _Baseline:
    values: list[float] = field(default_factory=list)
    median: float = math.nan
    sigma: float = math.nan
    learned_ns: int | None = None
    started_ns: int | None = None  # the first value's time (a baseline over a time span)

    def learned(self) -> bool:
        return self.learned_ns is not None

    def to_dict(self) -> dict[str, Any]:  # asdict's deep copy costs the service per frame
        return {"values": list(self.values), "median": self.median, "sigma": self.sigma, "learned_ns": self.learned_ns,
                "started_ns": self.started_ns}  # fmt: skip

    def finish(self, time_ns: int) -> None:
        x = np.asarray(self.values)
        self.median = float(np.median(x))
        mad = float(np.median(np.abs(x - self.median)))
        self.sigma = max(_SIGMA * mad, _SIGMA_FLOOR * abs(self.median), 1e-12)
        self.learned_ns = int(time_ns)
        self.values = []


@dataclass(slots=True)
class _RuleState:
    status: AlarmStatus
    cond: np.ndarray
    ring: np.ndarray
    baselines: dict[str, _Baseline] = field(default_factory=dict)
    memory: dict[str, Any] = field(default_factory=dict)  # the measure kind's (monitor.alarms.measures)
    running_since_ns: int | None = None
    was_running: bool | None = None  # None: no window seen yet
    last_speed_rpm: float = math.nan
    last_value: float = math.nan
    since_ns: int | None = None  # when the alarm entered its present state
    raised: int = 0
    evaluated: int = 0
    skipped: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.status.to_dict(),
            "cond": self.cond.tolist(),
            "ring": self.ring.tolist(),
            "baselines": {k: b.to_dict() for k, b in self.baselines.items()},
            "memory": self.memory,
            "running_since_ns": self.running_since_ns,
            "was_running": self.was_running,
            "last_speed_rpm": _json_float(self.last_speed_rpm),
            "last_value": _json_float(self.last_value),
            "since_ns": self.since_ns,
            "raised": self.raised,
            "evaluated": self.evaluated,
            "skipped": self.skipped,
        }

    @classmethod
    def new(cls, rule: AlarmRule) -> _RuleState:
        cond, ring = new_state(rule.vote[1])
        return cls(AlarmStatus(latching=rule.latch), cond, ring)

    @classmethod
    def from_dict(cls, rule: AlarmRule, d: Mapping[str, Any]) -> _RuleState:
        st = cls.new(rule)
        st.status = AlarmStatus.from_dict(d["status"])
        st.status.latching = rule.latch
        if len(d["ring"]) == len(st.ring):  # the vote's N unchanged: the vote continues
            st.cond = np.asarray(d["cond"], dtype=np.int64)
            st.ring = np.asarray(d["ring"], dtype=np.int8)
        else:
            st.cond[0] = int(d["cond"][0])
        st.baselines = {k: _Baseline(**b) for k, b in d["baselines"].items()}
        if "memory" in d:
            st.memory = dict(d["memory"])
        elif d.get("rate_t"):  # a state saved before the measure kinds were objects
            st.memory = {"t": list(d["rate_t"]), "v": [float(x) for x in d["rate_v"]]}
        st.running_since_ns, st.was_running = d["running_since_ns"], d["was_running"]
        st.last_speed_rpm = _float(d["last_speed_rpm"])
        st.last_value = _float(d["last_value"])
        st.since_ns, st.raised, st.evaluated = d["since_ns"], d["raised"], d["evaluated"]
        st.skipped = dict(d["skipped"])
        return st


def _json_float(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _float(x: Any) -> float:
    return math.nan if x is None else float(x)


_SKIP_REASONS = ("no value", "stopped", "start-up", "not steady", "outside every class", "learning baseline", "no limit")


class AlarmEngine:
    """The rules of one gearbox and their alarms' states.

    Parameters
    ----------
    gearbox : str
        The gearbox id (it goes into every event).
    rules : mapping of name to AlarmRule
        The config's ``alarms``.
    state : dict, optional
        A :meth:`state_dict` to continue from (rules added since start fresh; removed ones are
        dropped).
    """

    def __init__(self, gearbox: str, rules: Mapping[str, AlarmRule], state: Mapping[str, Any] | None = None) -> None:
        self.gearbox = gearbox
        self.rules = dict(rules)
        for name, r in self.rules.items():
            if r.learn is not None and math.isfinite(r.learn.share) and not math.isfinite(r.learn.span_s):
                raise ValueError(
                    f"alarm {name!r}: baseline_share = {r.learn.share:g} is a share of a whole life, which only analyze "
                    "knows (life_span_rules); give baseline_s or baseline_windows for a live service"
                )
        saved = dict(state or {})
        rule_states = saved.get("rules", {})
        self._rules = {
            name: _RuleState.from_dict(r, rule_states[name]) if name in rule_states else _RuleState.new(r)
            for name, r in self.rules.items()
        }
        self.last_time_ns: int | None = saved.get("last_time_ns")
        self.in_flood: bool = bool(saved.get("in_flood", False))
        self.floods: int = int(saved.get("floods", 0))
        self._recent_raises: list[int] = list(saved.get("recent_raises", []))
        self.already_evaluated = 0  # windows not after last_time_ns, left out of this session
        # per rule, of the last process() call: (time_ns, values, limits, levels) for plots
        self.trace: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}

    # -- state ------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue (JSON-ready)."""
        return {
            "gearbox": self.gearbox,
            "last_time_ns": self.last_time_ns,
            "in_flood": self.in_flood,
            "floods": self.floods,
            "recent_raises": self._recent_raises,
            "rules": {name: st.to_dict() for name, st in self._rules.items()},
        }

    def status(self, alarm: str) -> AlarmStatus:
        return self._state(alarm).status

    def standing_levels(self, name: str) -> tuple[float, ...] | None:
        """The (alert_high, danger_high, alert_low, danger_low) rule `name` evaluates its next window
        against where they do not depend on the window: a rule without operating classes, with
        fixed levels, or with a learned baseline (its levels from the stored median and sigma, as
        :meth:`_limits` gives them). None while the baseline is still learning, for a rule with
        classes, or for one with no level at all."""
        rule = self.rules[name]
        if rule.classes:
            return None
        fixed = rule.limits.levels()
        if rule.learn is None:
            return fixed if rule.limits.any() else None
        b = self._rules[name].baselines.get("all")
        return rule.learn.levels(b.median, b.sigma, fixed) if b is not None and b.learned() else None

    def states(self) -> dict[str, dict[str, Any]]:
        """Each alarm's state now: ISA-18.2 state, severity, direction, since when, last value,
        raise count, evaluated windows and why others were not."""
        out: dict[str, dict[str, Any]] = {}
        for name, st in self._rules.items():
            s = st.status
            lv = s.level if s.level else s.condition
            out[name] = {
                "state": str(s.state()),
                "severity": severity_name(lv),
                "direction": "" if lv == 0 else ("high" if lv > 0 else "low"),
                "since_ns": st.since_ns,
                "last_value": _json_float(st.last_value),
                "raised": st.raised,
                "evaluated": st.evaluated,
                "not_evaluated": {k: v for k, v in st.skipped.items() if v},
                "input": self.rules[name].input,
                "unit": self.rules[name].unit,
                "baselines": {
                    c: {"median": b.median, "sigma": b.sigma, "learned_ns": b.learned_ns}
                    for c, b in st.baselines.items()
                    if b.learned()
                },
            }
        return out

    def bad_actors(self, top: int = 10) -> dict[str, Any]:
        """The alarms raised most often and their share of all raises (an ISA-18.2 KPI)."""
        counts = sorted(((st.raised, n) for n, st in self._rules.items() if st.raised), reverse=True)
        total = sum(c for c, _ in counts)
        head = counts[:top]
        return {
            "total_raised": total,
            "top": [{"alarm": n, "raised": c} for c, n in head],
            "top_share": (sum(c for c, _ in head) / total) if total else 0.0,
        }

    def _state(self, alarm: str) -> _RuleState:
        st = self._rules.get(alarm)
        if st is None:
            raise KeyError(f"gearbox {self.gearbox!r} has no alarm {alarm!r} (it has {', '.join(self._rules) or 'none'})")
        return st

    # -- operator actions -------------------------------------------------------------------

    def _act(self, alarm: str, time_ns: int, step: Transition | None, note: str) -> list[AlarmEvent]:
        if step is None:
            return []
        st = self._state(alarm)
        st.since_ns = int(time_ns)
        kind, before, after = step
        lv = st.status.level
        return [
            AlarmEvent(
                self.gearbox, alarm, int(time_ns), kind, str(before), str(after), severity_name(lv), direction_name(lv), note=note
            )
        ]

    def acknowledge(self, alarm: str, time_ns: int, note: str = "") -> list[AlarmEvent]:
        return self._act(alarm, time_ns, self._state(alarm).status.acknowledge(), note)

    def shelve(self, alarm: str, time_ns: int, duration_s: float | None, note: str = "") -> list[AlarmEvent]:
        """Shelve for `duration_s` of frame time (None: until unshelved)."""
        check_shelf_s(duration_s)
        until = None if duration_s is None else int(time_ns + round(duration_s * _NS))
        return self._act(alarm, time_ns, self._state(alarm).status.shelve(until), note)

    def unshelve(self, alarm: str, time_ns: int, note: str = "") -> list[AlarmEvent]:
        return self._act(alarm, time_ns, self._state(alarm).status.unshelve(), note)

    def remove_from_service(self, alarm: str, time_ns: int, note: str = "") -> list[AlarmEvent]:
        return self._act(alarm, time_ns, self._state(alarm).status.remove_from_service(), note)

    def return_to_service(self, alarm: str, time_ns: int, note: str = "") -> list[AlarmEvent]:
        return self._act(alarm, time_ns, self._state(alarm).status.return_to_service(), note)

    # -- evaluation -------------------------------------------------------------------------

    def process(self, inputs: AlarmInputs) -> list[AlarmEvent]:
        """Evaluate every rule over the next frames; the events, in time order.

        Windows that end at or before the last one evaluated are left out (counted in
        ``already_evaluated``): analyzing a log twice into one store raises nothing twice.
        """
        t_all = np.asarray(inputs.time_ns, dtype=np.int64)
        if len(t_all) and np.any(np.diff(t_all) < 0):
            raise ValueError("AlarmEngine.process: frames must come in time order (time_ns increasing)")
        self.trace = {}  # this call's only (a rule not evaluated now has no stale entry)
        if self.last_time_ns is not None and len(t_all):
            first_new = int(np.searchsorted(t_all, self.last_time_ns, side="right"))
            self.already_evaluated += first_new
            inputs = inputs.slice(first_new)
        if not len(inputs):
            return []
        events: list[AlarmEvent] = []
        for name, rule in self.rules.items():
            events += self._evaluate(rule, self._rules[name], inputs)
        events.sort(key=lambda e: (e.time_ns, e.alarm))
        events = self._floods(events, np.asarray(inputs.time_ns, dtype=np.int64))
        self.last_time_ns = int(inputs.time_ns[-1])
        return events

    def _evaluate(self, rule: AlarmRule, st: _RuleState, x: AlarmInputs) -> list[AlarmEvent]:
        t = np.asarray(x.time_ns, dtype=np.int64)
        n = len(t)
        raw = x.column(rule.input)
        values = np.full(n, math.nan) if raw is None else raw
        values = rule.measure.evaluate(st.memory, t, values)
        speed = x.column(rule.speed_column)
        running = np.ones(n, dtype=bool) if speed is None else ~(speed <= rule.running_above_rpm)
        startup = _startup(st, t, running, rule.startup_s)
        steady = _steady(st, speed, n, rule.steady_pct)
        cls = self._classes(rule, x, n)
        has_value = np.isfinite(values)
        usable = has_value & running & ~startup & steady & (cls >= 0)
        limits, learning = self._limits(rule, st, t, values, usable, cls)
        eligible = usable & ~learning & np.any(np.isfinite(limits), axis=1)
        for reason, mask in zip(
            _SKIP_REASONS,
            (
                ~has_value,
                has_value & ~running,
                running & startup,
                ~startup & running & ~steady,
                cls < 0,
                learning,
                usable & ~learning & ~eligible,
            ),
            strict=True,
        ):
            count = int(np.count_nonzero(mask))
            if count:
                st.skipped[reason] = st.skipped.get(reason, 0) + count
        st.evaluated += int(np.count_nonzero(eligible))
        finite = np.flatnonzero(has_value)
        if len(finite):
            st.last_value = float(values[finite[-1]])
        levels = condition_levels(
            values,
            t,
            eligible,
            limits,
            deadband=rule.deadband,
            vote_m=rule.vote[0],
            on_delay_ns=round(rule.on_delay_s * _NS),
            off_delay_ns=round(rule.off_delay_s * _NS),
            state=st.cond,
            ring=st.ring,
        )
        self.trace[rule.name] = (t, values, limits, levels)
        return self._annunciate(rule, st, x, levels, values, limits, startup, cls)

    def _classes(self, rule: AlarmRule, x: AlarmInputs, n: int) -> np.ndarray:
        """Each window's operating class (index into ``rule.classes``; 0 without classes; -1 in none)."""
        if not rule.classes:
            return np.zeros(n, dtype=np.int64)
        cols = {
            "speed_rpm": x.column(rule.speed_column),
            "torque_nm": x.column(rule.torque_column),
            "temperature_c": x.column(rule.temperature_column),
        }
        out = np.full(n, -1, dtype=np.int64)
        for i, c in enumerate(rule.classes):
            inside = np.ones(n, dtype=bool)
            for key, (lo, hi) in c.bands().items():
                col = cols[key]
                inside &= np.zeros(n, dtype=bool) if col is None else (col >= lo) & (col < hi)
            out[(out < 0) & inside] = i
        return out

    def _limits(
        self, rule: AlarmRule, st: _RuleState, t: np.ndarray, values: np.ndarray, usable: np.ndarray, cls: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each window's (alert_high, danger_high, alert_low, danger_low), and which windows the
        baseline learns from (those are not evaluated)."""
        n = len(t)
        limits = np.empty((n, 4))
        learning = np.zeros(n, dtype=bool)
        names = [c.name for c in rule.classes] or ["all"]
        for i, cname in enumerate(names):
            own = rule.classes[i].limits if rule.classes else None
            base = (own or rule.limits).levels()
            in_class = cls == i
            limits[in_class] = base
            if rule.learn is None:
                continue
            b = st.baselines.setdefault(cname, _Baseline())
            idx = np.flatnonzero(in_class & usable)
            start = 0
            if not b.learned():
                span = rule.learn.span_s
                if math.isfinite(span):  # the windows of the first span_s of frame time
                    if b.started_ns is None and len(idx):
                        b.started_ns = int(t[idx[0]])
                    end = None if b.started_ns is None else b.started_ns + round(span * 1e9)
                    take = idx[t[idx] < end] if end is not None else idx[:0]
                    done = end is not None and bool(np.any(t[idx] >= end))
                else:
                    take = idx[: rule.learn.windows - len(b.values)]
                    done = len(b.values) + len(take) >= rule.learn.windows
                b.values += [float(v) for v in values[take]]
                learning[take] = True
                if not done or not b.values:
                    limits[in_class] = math.nan
                    continue
                b.finish(int(t[take[-1]]) if len(take) else int(t[0]))
                start = int(take[-1]) + 1 if len(take) else 0
                before = np.flatnonzero(in_class)
                limits[before[before < start]] = math.nan
            learned = rule.learn.levels(b.median, b.sigma, base)
            after = np.flatnonzero(in_class)
            limits[after[after >= start]] = learned
        limits[cls < 0] = math.nan
        return limits, learning

    def _annunciate(
        self,
        rule: AlarmRule,
        st: _RuleState,
        x: AlarmInputs,
        levels: np.ndarray,
        values: np.ndarray,
        limits: np.ndarray,
        startup: np.ndarray,
        cls: np.ndarray,
    ) -> list[AlarmEvent]:
        """Drive the ISA-18.2 state machine where something changes: a condition level, the
        start-up suppression, a shelf's expiry."""
        s = st.status
        t = x.time_ns
        prev_level = np.concatenate(([s.condition], levels[:-1]))
        prev_sup = np.concatenate(([s.suppressed], startup[:-1]))
        points = np.flatnonzero((levels != prev_level) | (startup != prev_sup))
        if s.shelved_until_ns is not None and s.shelved_until_ns >= 0:
            expiry = int(np.searchsorted(t, s.shelved_until_ns, side="left"))
            if expiry < len(t):
                points = np.union1d(points, [expiry])
        events: list[AlarmEvent] = []
        names = [c.name for c in rule.classes]
        for i in points.tolist():
            ti = int(t[i])
            steps: list[Transition | None] = []
            if s.shelf_expired(ti):
                steps.append(s.unshelve(expired=True))
            if startup[i] != s.suppressed and rule.startup_s > 0:
                steps.append(s.suppress() if startup[i] else None)
            old = s.level
            step = s.condition_to(int(levels[i]))
            if not startup[i] and s.suppressed:
                steps.append(s.unsuppress())
            for done in (*steps, step):
                if done is None:
                    continue
                kind, before, after = done
                lv = s.level if kind != "clear" else old
                col = _limit_slot(lv)
                events.append(
                    AlarmEvent(
                        self.gearbox,
                        rule.name,
                        ti,
                        kind,
                        str(before),
                        str(after),
                        severity_name(lv) if kind in ("raise", "escalate", "deescalate", "clear") else severity_name(s.level),
                        direction_name(lv),
                        float(values[i]),
                        float(limits[i, col]) if col is not None else math.nan,
                        names[int(cls[i])] if names and cls[i] >= 0 else "",
                        str(x.frame_ids[i]),
                    )
                )
                st.since_ns = ti
                if kind in ("raise", "escalate"):
                    st.raised += 1
        return events

    def _floods(self, events: list[AlarmEvent], frame_t: np.ndarray) -> list[AlarmEvent]:
        raises = [e.time_ns for e in events if e.kind in ("raise", "escalate")]
        window = int(FLOOD_WINDOW_S * _NS)
        recent = np.asarray(sorted(self._recent_raises + raises), dtype=np.int64)
        check = np.union1d(frame_t, np.asarray(raises, dtype=np.int64))
        counts = np.searchsorted(recent, check, side="right") - np.searchsorted(recent, check - window, side="right")
        out = list(events)
        for ti, count in zip(check.tolist(), counts.tolist(), strict=True):
            if not self.in_flood and count > FLOOD_START:
                self.in_flood, kind = True, "flood_start"
                self.floods += 1
            elif self.in_flood and count < FLOOD_END:
                self.in_flood, kind = False, "flood_end"
            else:
                continue
            note = f"{count} alarms raised in the last {FLOOD_WINDOW_S / 60:g} min"
            out.append(AlarmEvent(self.gearbox, "", int(ti), kind, "", "", value=float(count), note=note))
        last = int(frame_t[-1]) if len(frame_t) else 0
        self._recent_raises = [int(v) for v in recent if v > last - window]
        out.sort(key=lambda e: (e.time_ns, e.alarm != "", e.alarm))
        return out


def _limit_slot(level: int) -> int | None:
    return {1: 0, 2: 1, -1: 2, -2: 3}.get(level)


def _startup(st: _RuleState, t: np.ndarray, running: np.ndarray, startup_s: float) -> np.ndarray:
    """Windows inside the start-up suppression: within `startup_s` of the machine starting (the
    speed rising above the running threshold, or the first window ever seen running)."""
    n = len(t)
    starts = np.flatnonzero(running & ~np.concatenate(([bool(st.was_running)], running[:-1])))
    since = np.full(n, -1, dtype=np.int64)
    if st.running_since_ns is not None and st.was_running:
        since[:] = st.running_since_ns
    for i in starts.tolist():
        since[i:] = t[i]
    since[~running] = -1
    st.was_running = bool(running[-1])
    st.running_since_ns = int(since[-1]) if since[-1] >= 0 else None
    if startup_s <= 0:
        return np.zeros(n, dtype=bool)
    return (since >= 0) & (t - since < round(startup_s * _NS))


def _steady(st: _RuleState, speed: np.ndarray | None, n: int, steady_pct: float | None) -> np.ndarray:
    """Windows whose speed changed by at most `steady_pct` % from the window before (all of them
    without a speed column or a tolerance)."""
    if speed is None:
        return np.ones(n, dtype=bool)
    prev = np.concatenate(([st.last_speed_rpm], speed[:-1]))
    st.last_speed_rpm = float(speed[-1])
    if steady_pct is None:
        return np.ones(n, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        change = np.abs(speed - prev) / np.abs(prev)
    return ~(change > steady_pct / 100.0)  # NaN (no window before, or no speed): steady
