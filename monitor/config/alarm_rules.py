"""``[alarms.NAME]`` sections -> :class:`~monitor.alarms.rules.AlarmRule` (docs/alarms.md).

Every problem is collected in the file's :class:`Checker` like any other section's: an unknown
indicator or channel, no input or two, limits out of order, a learned limit without its learning
period, a vote M > N, operating classes that overlap or name a band the gearbox has no sensor for.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from ..alarms.measures import LearnedLimits, parse_measure
from ..alarms.rules import PIPELINE_ALARM, AlarmRule, Limits, OperatingClass
from .schema import ALARM_CLASS_KEYS, ALARM_KEYS, SensorConfig
from .validation import Checker, Key

__all__ = ["ZONE_INDICATOR", "parse_alarms"]

ZONE_INDICATOR = "iso20816_zone"  # derived from velocity_rms_mm_s: zones A-D as 1-4
_RENAMED = {"warn": "alert_high", "alarm": "danger_high"}
# a slow sensor's column suffix and unit, as rules read it (speed in rpm)
_SLOW = {"temperature": ("_c", "degC"), "torque": ("_nm", "N*m"), "speed": ("_rpm", "rpm")}


def _limits(v: dict[str, Any]) -> Limits:
    def num(key: str) -> float:
        x = v.get(key)
        return math.nan if x is None else float(x)

    return Limits(num("alert_high"), num("danger_high"), num("alert_low"), num("danger_low"))


_Sensors = dict[str, SensorConfig]
_Input = tuple[str, str, str]  # (kind, column, unit)


def _indicator_input(c: Checker, sec: str, name: str, channel: str | None, sensors: _Sensors,
                     allowed: Mapping[str, str] | None) -> _Input:  # fmt: skip
    """An accelerometer's indicator (``zone``: the ISO 20816 zone derived from the velocity)."""
    accels = [s.name for s in sensors.values() if s.kind == "accelerometer"]
    if channel not in accels:
        c.problem(f"[{sec}] channel", channel, f"one of the config's accelerometers {accels}")
    if allowed is not None and name not in allowed:
        c.problem(f"[{sec}] indicator", name, f"one of the indicators the config computes {list(allowed)}")
    if name == ZONE_INDICATOR:
        return "zone", f"{channel}.{name}", "zone (A-D = 1-4)"
    return "indicator", f"{channel}.{name}", allowed.get(name, "") if allowed is not None else ""


def _signal_input(c: Checker, sec: str, name: str, channel: str | None, sensors: _Sensors,
                  allowed: Mapping[str, str] | None) -> _Input:  # fmt: skip
    """A slow sensor's value (speed in rpm)."""
    slow = [s.name for s in sensors.values() if s.kind in _SLOW]
    sensor = sensors.get(name)
    if sensor is None or sensor.kind not in _SLOW:
        c.problem(f"[{sec}] signal", name, f"one of the config's slow sensors {slow}")
        return "signal", "", ""
    suffix, unit = _SLOW[sensor.kind]
    return "signal", name + suffix, unit


def _quality_input(c: Checker, sec: str, name: str, channel: str | None, sensors: _Sensors,
                   allowed: Mapping[str, str] | None) -> _Input:  # fmt: skip
    """A data-quality count per window, or one sensor's silence."""
    if name == "silent":
        if channel not in sensors:
            c.problem(f"[{sec}] channel", channel, f"the sensor to watch, one of {list(sensors)}")
        return "quality", f"quality.{channel}.silent", "1 = no data in the window"
    return "quality", f"quality.{name}", "count per window"


def _twin_input(c: Checker, sec: str, name: str, channel: str | None, sensors: _Sensors,
                allowed: Mapping[str, str] | None) -> _Input:  # fmt: skip
    """One of the twin's per-frame outputs."""
    return "twin", f"twin.{name}", ""


def _life_input(c: Checker, sec: str, name: str, channel: str | None, sensors: _Sensors,
                allowed: Mapping[str, str] | None) -> _Input:  # fmt: skip
    """One of the remaining useful life's per-frame outputs (the [life] section's)."""
    return "life", f"life.{name}", "h" if name.startswith("rul") else ""


# the input kinds, by the key that names them: each parses its own input (a new kind is one
# function and one entry; the schema's ALARM_KEYS holds its key)
INPUT_KINDS: dict[str, Callable[..., _Input]] = {
    "indicator": _indicator_input,
    "signal": _signal_input,
    "quality": _quality_input,
    "twin": _twin_input,
    "life": _life_input,
}
_TAKES_CHANNEL = {"indicator": "any", "quality": "silent"}  # which kinds name a channel (quality: "silent" only)


def _input(c: Checker, sec: str, v: dict[str, Any], sensors: _Sensors, allowed: Mapping[str, str] | None) -> _Input:
    """(kind, column, unit) of the rule's input."""
    given = [k for k in INPUT_KINDS if v[k] is not None]
    if len(given) != 1:
        c.problem(
            f"[{sec}] {'/'.join(INPUT_KINDS)}",
            {k: v[k] for k in given} or None,
            "exactly one input: indicator (with channel), signal, quality, twin or life",
        )
        return "indicator", "", ""
    kind = given[0]
    name, channel = v[kind], v["channel"]
    takes = _TAKES_CHANNEL.get(kind)
    if channel is not None and not (takes == "any" or takes == name):
        c.problem(
            f"[{sec}] channel", channel, f"no channel with {kind} = {name!r} (channel goes with indicator, or quality = 'silent')"
        )
    return INPUT_KINDS[kind](c, sec, name, channel, sensors, allowed)


def _classes(c: Checker, sec: str, raw: Any, sensors: dict[str, SensorConfig]) -> tuple[OperatingClass, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        c.problem(f"[{sec}] classes", raw, "an array of tables ([[alarms.NAME.classes]])")
        return ()
    kinds = {s.kind for s in sensors.values()}
    out: list[OperatingClass] = []
    for i, t in enumerate(raw):
        where = f"{sec}.classes[{i}]"
        v = c.read(t, where, ALARM_CLASS_KEYS)
        bands = {k: v[k] for k in ("speed_rpm", "torque_nm", "temperature_c")}
        if not any(b is not None for b in bands.values()):
            c.problem(f"[{where}]", t, "at least one band: speed_rpm, torque_nm or temperature_c")
        for key, kind in (("speed_rpm", "speed"), ("torque_nm", "torque"), ("temperature_c", "temperature")):
            if bands[key] is not None and kind not in kinds:
                c.problem(f"[{where}] {key}", list(bands[key]), f"a band of a sensor the gearbox has (it has no {kind} sensor)")
        limits = _limits(v)
        why = limits.order_problem()
        if why:
            c.problem(f"[{where}] limits", list(limits.levels()), f"danger_low < alert_low < alert_high < danger_high ({why})")
        cls = OperatingClass(
            v["name"], bands["speed_rpm"], bands["torque_nm"], bands["temperature_c"], limits if limits.any() else None
        )
        for other in out:
            if other.name == cls.name:
                c.problem(f"[{where}] name", cls.name, "a name no other class of the rule has")
            elif cls.overlaps(other):
                c.problem(f"[{where}]", cls.bands(), f"bands that do not overlap class {other.name!r} {other.bands()}")
        out.append(cls)
    return tuple(out)


def _rule(
    c: Checker,
    name: str,
    sec: str,
    at: dict[str, Any],
    keys: tuple[Key, ...],
    sensors: dict[str, SensorConfig],
    allowed: Mapping[str, str] | None,
) -> AlarmRule:
    for old, new in _RENAMED.items():
        if old in at:
            c.problem(f"[{sec}] {old}", at[old], f"the key {new!r} (alarm levels are alert and danger; {old!r} was renamed)")
    body = {k: x for k, x in at.items() if k not in ("classes", *_RENAMED)}
    v = c.read(body, sec, keys)
    kind, column, unit = _input(c, sec, v, sensors, allowed)
    limits = _limits(v)
    why = limits.order_problem()
    if why:
        c.problem(f"[{sec}] limits", list(limits.levels()), f"danger_low < alert_low < alert_high < danger_high ({why})")
    classes = _classes(c, sec, at.get("classes"), sensors)
    m, n = v["vote"]
    if v["sustained_windows"] is not None:  # "sustained for N windows": a vote of N in N
        if "vote" in body:
            c.problem(f"[{sec}] sustained_windows", v["sustained_windows"], "either sustained_windows or vote, not both")
        m = n = v["sustained_windows"]
    if not (float(m).is_integer() and float(n).is_integer() and m <= n <= 100):
        c.problem(f"[{sec}] vote", list(v["vote"]), "[M, N]: whole numbers with 1 <= M <= N <= 100")
    ks = [v["alert_k"], v["danger_k"]]
    periods = [k for k in ("baseline_windows", "baseline_s", "baseline_share") if v[k]]
    if any(k is not None for k in ks) != bool(periods) or len(periods) > 1:
        c.problem(
            f"[{sec}] {'/'.join(periods) or 'baseline_windows'}",
            {k: v[k] for k in periods} if len(periods) > 1 else v[periods[0] if periods else "baseline_windows"],
            "one learning period (baseline_windows > 0, baseline_s or baseline_share) exactly when alert_k or danger_k is given",
        )
    if None not in ks and not ks[0] < ks[1]:
        c.problem(f"[{sec}] danger_k", ks[1], f"more than alert_k = {ks[0]:g}")
    learns = any(k is not None for k in ks)
    if not (limits.any() or learns or any(cl.limits is not None for cl in classes)):
        c.problem(f"[{sec}]", name, "at least one limit: alert_high, danger_high, alert_low, danger_low, or alert_k/danger_k")
    temps = [s.name for s in sensors.values() if s.kind == "temperature"]
    tname = v["class_temperature"] or (temps[0] if temps else None)
    if v["class_temperature"] is not None and v["class_temperature"] not in temps:
        c.problem(f"[{sec}] class_temperature", v["class_temperature"], f"one of the config's temperature sensors {temps}")
    torque = next((s for s in sensors.values() if s.kind == "torque"), None)
    measure = parse_measure(v)  # the schema's choices hold the name
    learn = None
    if learns and periods:
        span = v["baseline_s"] if v["baseline_s"] is not None else math.nan
        share = v["baseline_share"] if v["baseline_share"] is not None else math.nan
        learn = LearnedLimits(v["baseline_windows"], math.nan if ks[0] is None else ks[0],
                              math.nan if ks[1] is None else ks[1], v["baseline_side"], span, share)  # fmt: skip
    if v["measure"] not in ("median", "ewma") and "smooth_windows" in body:
        c.problem(f"[{sec}] smooth_windows", v["smooth_windows"], 'no smooth_windows without measure = "median" or "ewma"')
    return AlarmRule(
        name=name,
        kind=kind,
        input=column,
        unit=measure.unit(unit),
        limits=limits,
        deadband=v["deadband"],
        on_delay_s=v["on_delay_s"],
        off_delay_s=v["off_delay_s"],
        vote=(int(m), int(n)) if math.isfinite(m) and math.isfinite(n) else (1, 1),
        measure=measure,
        learn=learn,
        startup_s=v["startup_s"],
        running_above_rpm=v["running_above_rpm"],
        steady_pct=v["steady_pct"] if v["steady_pct"] is not None else (5.0 if classes else None),
        latch=v["latch"],
        classes=classes,
        speed_column="speed_rpm",  # the analysis speed of every window (speed sensor, tach or vibration)
        torque_column=None if torque is None else torque.name + "_nm",
        temperature_column=None if tname is None else tname + "_c",
        description=v["description"],
    )


def parse_alarms(
    c: Checker, table: dict[str, Any], sensors: dict[str, SensorConfig], allowed: Mapping[str, str] | None
) -> dict[str, AlarmRule]:
    """The rules of a config's ``[alarms]`` table; `allowed` are the indicators it computes (None:
    not known, as another section has problems; indicator names are then not checked)."""
    keys = {k.name: k for k in ALARM_KEYS}
    keys["indicator"] = keys["indicator"].but(choices=None)  # checked with the channel, one message
    out: dict[str, AlarmRule] = {}
    for name, sec, at in c.subtables(table, "alarms"):
        if name == PIPELINE_ALARM:
            why = f"another name: {name!r} is the alarm serve raises when a gearbox's pipeline stops"
            c.problem(f"[alarms.{name}]", name, why)
            continue
        out[name] = _rule(c, name, sec, at, tuple(keys.values()), sensors, allowed)
    return out
