"""Alarm rules: what one ``[alarms.NAME]`` section of a gearbox config says, as types.

A rule watches one input column of the feature frames: an indicator of an accelerometer
(``accel_pinion.rms``), a slow signal (``oil_temp_c``), a data-quality count (``quality.clipped``),
an ISO 20816 zone (``accel_pinion.iso20816_zone``, zones A-D as 1-4) or a twin output
(``twin.s_b``) or the remaining useful life (``life.rul_h``, :mod:`monitor.alarms.life`). Its
limits are two levels on each side -- *alert* and *danger*, the names of
Bently Nevada's and SKF's racks (survey section 3) -- fixed, or learned from a baseline as
median + k sigma (sigma from the median absolute deviation, so outliers in the learning period do
not lift the limit), or set per operating class.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field

from .measures import LearnedLimits, Measure, Value

__all__ = [
    "INPUT_KINDS",
    "MAX_DURATION_S",
    "QUALITY_INPUTS",
    "TWIN_INPUTS",
    "AlarmRule",
    "Limits",
    "OperatingClass",
    "check_shelf_s",
    "direction_name",
    "life_span_rules",
    "severity_name",
]

INPUT_KINDS = ("indicator", "signal", "quality", "zone", "twin", "life")
PIPELINE_ALARM = "pipeline"
"""The alarm ``serve`` raises when a gearbox's pipeline stops (its worker died): stored and published
like a rule's event, so a control room sees it; no rule may take the name."""
# data-quality inputs: counts of what the pipeline found in a window (the gearbox's readers and the
# sample cleaning), and "silent" (1 where a sensor has no data in the window)
QUALITY_INPUTS = ("clipped", "gaps", "dropped_frames", "skipped", "shed", "silent")
# the twin's per-frame outputs (DESIGN's TwinEstimate); frames carry them once the Kalman twin runs
TWIN_INPUTS = ("stiffness_dev_rel", "residual_rms", "residual_sd", "nis_mean", "model_mismatch", "s_b", "risk_level")

_NAN = math.nan

MAX_DURATION_S = 1e9
"""The longest delay, window, start-up or shelf the engine represents, in seconds (31.7 years):
frame times are int64 nanoseconds since 1970 (at most 9.22e18, the year 2262), so a duration added
to today's time overflows past about 7e9 s. The config's keys and the shelve actions hold to it."""


def check_shelf_s(duration_s: float | None) -> None:
    """A shelf's length in seconds (None: until unshelved): ValueError unless > 0 and at most
    :data:`MAX_DURATION_S`."""
    if duration_s is not None and not 0 < duration_s <= MAX_DURATION_S:
        raise ValueError(f"a shelf of {duration_s:g} s: it must be > 0 and at most {MAX_DURATION_S:g} s")


def severity_name(level: int) -> str:
    """``"alert"``/``"danger"`` of a signed condition level (+-1, +-2); ``""`` for 0."""
    return ("", "alert", "danger")[min(abs(level), 2)]


def direction_name(level: int) -> str:
    """``"high"``/``"low"`` of a signed condition level; ``""`` for 0."""
    return "" if level == 0 else ("high" if level > 0 else "low")


@dataclass(frozen=True, slots=True)
class Limits:
    """Alert and danger levels on both sides; NaN where a level is not set.

    A high level is reached at ``value >= limit``, a low one at ``value <= limit``.
    """

    alert_high: float = _NAN
    danger_high: float = _NAN
    alert_low: float = _NAN
    danger_low: float = _NAN

    def levels(self) -> tuple[float, float, float, float]:
        return (self.alert_high, self.danger_high, self.alert_low, self.danger_low)

    def any(self) -> bool:
        return any(math.isfinite(v) for v in self.levels())

    def order_problem(self) -> str | None:
        """What is out of order (danger_low < alert_low < alert_high < danger_high, where set)."""
        chain = [("danger_low", self.danger_low), ("alert_low", self.alert_low)]
        chain += [("alert_high", self.alert_high), ("danger_high", self.danger_high)]
        set_ = [(n, v) for n, v in chain if math.isfinite(v)]
        for (n1, v1), (n2, v2) in itertools.pairwise(set_):
            if not v1 < v2:
                return f"{n2} = {v2:g} above {n1} = {v1:g}"
        return None


@dataclass(frozen=True, slots=True)
class OperatingClass:
    """A band of the operating point with its own limits (SKF's "operating classes", the racks'
    speed bands). Ranges are ``[low, high)``; None: any value."""

    name: str
    speed_rpm: tuple[float, float] | None = None
    torque_nm: tuple[float, float] | None = None
    temperature_c: tuple[float, float] | None = None
    limits: Limits | None = None  # None: the rule's limits (fixed or learned for this class)

    def bands(self) -> dict[str, tuple[float, float]]:
        out = {"speed_rpm": self.speed_rpm, "torque_nm": self.torque_nm, "temperature_c": self.temperature_c}
        return {k: v for k, v in out.items() if v is not None}

    def overlaps(self, other: OperatingClass) -> bool:
        """Whether some operating point lies in both (a dimension either leaves open overlaps)."""
        for key in ("speed_rpm", "torque_nm", "temperature_c"):
            a, b = getattr(self, key), getattr(other, key)
            if a is not None and b is not None and not (a[0] < b[1] and b[0] < a[1]):
                return False
        return True


@dataclass(frozen=True, slots=True)
class AlarmRule:
    """One alarm of a gearbox: its input, limits and the logic that turns values into a condition.

    ``measure`` is the rule's kind (:mod:`monitor.alarms.measures`): the input's value, or its
    least-squares slope (:class:`~monitor.alarms.measures.Rate`, limits then in the input's unit
    per hour). ``learn`` learns the limits the rule leaves unset from the first evaluated windows
    (per operating class, :class:`~monitor.alarms.measures.LearnedLimits`). ``vote = (M, N)``: a
    level counts when M of the last N windows reach it. Delays in seconds of frame time.
    ``startup_s``: suppressed by design for that long after the machine starts (the speed rises
    above ``running_above_rpm``); no evaluation while stopped. ``steady_pct``: no evaluation while
    the speed changed by more than that from the last window.
    """

    name: str
    kind: str  # one of INPUT_KINDS
    input: str  # the frames' column the rule reads
    unit: str = ""
    limits: Limits = field(default_factory=Limits)
    deadband: float = 0.0
    on_delay_s: float = 0.0
    off_delay_s: float = 0.0
    vote: tuple[int, int] = (1, 1)
    measure: Measure = field(default_factory=Value)
    learn: LearnedLimits | None = None
    startup_s: float = 0.0
    running_above_rpm: float = 10.0
    steady_pct: float | None = None
    latch: bool = False
    classes: tuple[OperatingClass, ...] = ()
    speed_column: str | None = None  # the frames' columns that place a window in a class
    torque_column: str | None = None
    temperature_column: str | None = None
    description: str = ""

    @property
    def learns(self) -> bool:
        return self.learn is not None


def life_span_rules(rules: dict[str, AlarmRule], span_s: float) -> dict[str, AlarmRule]:
    """`rules` with each ``baseline_share`` (a share of a life) as the time span it is of a life
    `span_s` long: ``analyze`` knows the whole recording's span before it evaluates."""
    out = {}
    for name, r in rules.items():
        if r.learn is not None and math.isfinite(r.learn.share):
            r = dataclasses.replace(r, learn=dataclasses.replace(r.learn, span_s=r.learn.share * span_s))
        out[name] = r
    return out
