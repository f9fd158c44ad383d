"""Gearbox configs: one TOML file per gearbox, validated completely before anything runs.

Loading collects *every* problem in a file (unknown keys, wrong types, values out of range,
inconsistent geometry, dangling references) and raises one :class:`ConfigError` that lists them,
each naming the file, the ``[section] key``, the bad value and what was expected.
"""

from __future__ import annotations

import itertools
import math
import os
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from features.window import ALL_GROUPS, DEFAULT_GROUPS, BearingSpec, FeatureSettings, indicator_names

__all__ = [
    "SENSOR_KINDS",
    "UNITS",
    "AlarmLimit",
    "AnalysisConfig",
    "ConfigError",
    "ConfigProblem",
    "DynamicsConfig",
    "GearboxConfig",
    "GeometryConfig",
    "MaterialConfig",
    "OperatingConfig",
    "SensorConfig",
    "builtin_configs",
    "load_config",
    "resolve_config_path",
]

SENSOR_KINDS = ("accelerometer", "temperature", "speed", "torque", "tach")
# unit as written in a log or config -> (quantity, factor, offset) so that SI = value * factor + offset
UNITS: dict[str, tuple[str, float, float]] = {
    "m/s^2": ("accelerometer", 1.0, 0.0),
    "m/s2": ("accelerometer", 1.0, 0.0),
    "g": ("accelerometer", 9.80665, 0.0),
    "degC": ("temperature", 1.0, 0.0),
    "C": ("temperature", 1.0, 0.0),
    "K": ("temperature", 1.0, -273.15),
    "rpm": ("speed", 2.0 * math.pi / 60.0, 0.0),
    "rad/s": ("speed", 1.0, 0.0),
    "Hz": ("speed", 2.0 * math.pi, 0.0),
    "N*m": ("torque", 1.0, 0.0),
    "N.m": ("torque", 1.0, 0.0),
    "Nm": ("torque", 1.0, 0.0),
    "kN*m": ("torque", 1000.0, 0.0),
    "V": ("tach", 1.0, 0.0),
    "1": ("tach", 1.0, 0.0),  # a logic level, 0 or 1
}
# The pulse threshold of a tach when its config gives none: half of TTL's 5 V, half of a logic 1.
TACH_DEFAULT_THRESHOLD = {"V": 2.5, "1": 0.5}
INDICATORS = ("rms", "sd", "peak", "crest_factor", "kurtosis", "mesh_h1_amp", "mesh_shift_rel")


@dataclass(frozen=True, slots=True)
class ConfigProblem:
    """One thing wrong in a config file."""

    path: str
    key: str  # "[section] key"
    value: Any
    expected: str

    def __str__(self) -> str:
        shown = "(missing)" if self.value is _MISSING else repr(self.value)
        return f"{self.path}: {self.key} = {shown}: expected {self.expected}"


class ConfigError(ValueError):
    """A config file that cannot be used; ``problems`` lists everything wrong in it."""

    def __init__(self, problems: list[ConfigProblem]) -> None:
        self.problems = problems
        lines = [str(p) for p in problems]
        super().__init__(f"{len(problems)} problem(s) in gearbox config:\n  " + "\n  ".join(lines))


@dataclass(frozen=True, slots=True)
class GeometryConfig:
    """Gear pair geometry. Angles in degrees, lengths in mm, as gear drawings give them."""

    pinion_teeth: int
    gear_teeth: int
    module_mm: float
    face_width_mm: float
    normal_pressure_angle_deg: float
    mean_spiral_angle_deg: float
    shaft_angle_deg: float
    pinion_hand: str
    gear_hand: str
    pitch_cone_pinion_deg: float
    pitch_cone_gear_deg: float
    contact_ratio: float | None = None

    @property
    def ratio(self) -> float:
        """Gear ratio z2 / z1."""
        return self.gear_teeth / self.pinion_teeth


@dataclass(frozen=True, slots=True)
class MaterialConfig:
    """Gear material, SI."""

    name: str
    density_kg_m3: float
    youngs_modulus_pa: float
    poisson_ratio: float
    thermal_expansion_per_k: float
    thermal_conductivity_w_m_k: float
    specific_heat_j_kg_k: float


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """One sensor: which log topic or CAN signal it is, what it measures, in which unit."""

    name: str
    kind: str
    topic: str
    unit: str
    rate_hz: float | None = None
    shaft: str | None = None
    location: str = ""
    sensitivity_mv_per_g: float | None = None
    pulses_per_rev: int = 1  # a tach's pulses per revolution of its shaft
    threshold: float | None = None  # a tach's pulse threshold, in its unit
    can_signal: str | None = None  # in a CAN log: "Message.Signal", or "Message" for a sample run
    full_scale: float | None = None  # an accelerometer's range (its unit): readings there are clipped


@dataclass(frozen=True, slots=True)
class OperatingConfig:
    """Operating envelope and the rig's test points."""

    rated_speed_rpm: float
    rated_torque_nm: float
    speed_range_rpm: tuple[float, float]
    torque_range_nm: tuple[float, float]
    oil_temp_range_c: tuple[float, float]
    test_speeds_rpm: tuple[float, ...] = ()
    test_torques_nm: tuple[float, ...] = ()
    test_oil_temps_c: tuple[float, ...] = ()


@dataclass(frozen=True, slots=True)
class AnalysisConfig:
    """Feature windows and which indicators each computes (see :mod:`features.window`)."""

    window_s: float = 1.0
    overlap: float = 0.5
    n_harmonics: int = 5
    features: tuple[str, ...] = DEFAULT_GROUPS
    bands_hz: tuple[tuple[float, float], ...] = ((800.0, 1200.0),)
    sideband_orders: int = 3
    resonance_band_hz: tuple[float, float] | None = None
    severity_band_hz: tuple[float, float] = (10.0, 1000.0)
    iso_machine_group: int = 2
    iso_support: str = "rigid"
    kurtogram_levels: int = 7
    baseline_records: int = 10
    speed_source: str = "channel"
    tacholess_range_rpm: tuple[float, float] | None = None


@dataclass(frozen=True, slots=True)
class DynamicsConfig:
    """Lumped-parameter values for the twin (masses kg, inertias kg*m**2, stiffness N/m)."""

    pinion_mass_kg: float
    gear_mass_kg: float
    pinion_inertia_kg_m2: float
    gear_inertia_kg_m2: float
    bearing_stiffness_n_m: float
    bearing_damping_ratio: float
    mesh_damping_ratio: float


@dataclass(frozen=True, slots=True)
class AlarmLimit:
    """A two-level limit on one indicator of one accelerometer."""

    name: str
    indicator: str
    channel: str
    warn: float
    alarm: float


@dataclass(frozen=True, slots=True)
class GearboxConfig:
    """A whole gearbox config, validated."""

    path: str
    id: str
    description: str
    geometry: GeometryConfig
    material: MaterialConfig
    sensors: dict[str, SensorConfig]
    operating: OperatingConfig
    analysis: AnalysisConfig
    dynamics: DynamicsConfig
    alarms: dict[str, AlarmLimit] = field(default_factory=dict)
    bearings: dict[str, BearingSpec] = field(default_factory=dict)
    dbc: str | None = None  # the CAN database of the rig's CAN logs (resolved path)

    def sensors_of(self, kind: str) -> list[SensorConfig]:
        """Sensors of one kind, in file order."""
        return [s for s in self.sensors.values() if s.kind == kind]

    @property
    def speed_sensor(self) -> SensorConfig | None:
        found = self.sensors_of("speed")
        return found[0] if found else None

    @property
    def tach_sensor(self) -> SensorConfig | None:
        found = self.sensors_of("tach")
        return found[0] if found else None

    @property
    def feature_settings(self) -> FeatureSettings:
        """What each analysis window computes for this gearbox (:func:`feature_settings`)."""
        return feature_settings(self.geometry, self.sensors, self.analysis, self.bearings)

    def teeth_on(self, shaft: str) -> int:
        """Tooth count of the gear on `shaft` (``"pinion"`` or ``"gear"``)."""
        return self.geometry.pinion_teeth if shaft == "pinion" else self.geometry.gear_teeth


_MISSING: Any = object()


class _Checker:
    """Reads typed values out of TOML tables, collecting problems instead of stopping at the first."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.problems: list[ConfigProblem] = []

    def problem(self, key: str, value: Any, expected: str) -> None:
        self.problems.append(ConfigProblem(self.path, key, value, expected))

    def table(self, data: dict[str, Any], name: str, *, required: bool = True) -> dict[str, Any]:
        value = data.get(name, _MISSING)
        if value is _MISSING:
            if required:
                self.problem(f"[{name}]", _MISSING, "a table (section)")
            return {}
        if not isinstance(value, dict):
            self.problem(f"[{name}]", value, "a table (section)")
            return {}
        return value

    def subtables(self, table: dict[str, Any], section: str) -> Iterator[tuple[str, str, dict[str, Any]]]:
        """(name, "section.name", table) of each ``[section.name]``; anything else is a problem."""
        for name, sub in table.items():
            sec = f"{section}.{name}"
            if not isinstance(sub, dict):
                self.problem(f"[{sec}]", sub, "a table (section)")
                continue
            yield name, sec, sub

    def unknown(self, table: dict[str, Any], section: str, allowed: set[str]) -> None:
        for key in table:
            if key not in allowed:
                near = _closest(key, allowed)
                hint = f" (did you mean {near!r}?)" if near else ""
                self.problem(f"[{section}] {key}", table[key], f"one of the known keys {sorted(allowed)}{hint}")

    def number(
        self,
        table: dict[str, Any],
        section: str,
        key: str,
        *,
        default: Any = _MISSING,
        integer: bool = False,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        unit: str = "",
    ) -> Any:
        where = f"[{section}] {key}"
        value = table.get(key, _MISSING)
        kind = "an integer" if integer else "a number"
        bounds = _bounds_text(gt, ge, lt, le)
        expected = f"{kind}{bounds}{' ' + unit if unit else ''}"
        if value is _MISSING:
            if default is _MISSING:
                self.problem(where, _MISSING, expected)
                return math.nan if not integer else 0
            return default
        if isinstance(value, bool) or not isinstance(value, int | float) or (integer and not isinstance(value, int)):
            self.problem(where, value, expected)
            return math.nan if not integer else 0
        v = float(value)
        if (
            not math.isfinite(v)
            or (gt is not None and not v > gt)
            or (ge is not None and not v >= ge)
            or (lt is not None and not v < lt)
            or (le is not None and not v <= le)
        ):
            self.problem(where, value, expected)
        return int(value) if integer else v

    def string(
        self,
        table: dict[str, Any],
        section: str,
        key: str,
        *,
        default: Any = _MISSING,
        choices: tuple[str, ...] | None = None,
    ) -> Any:
        where = f"[{section}] {key}"
        value = table.get(key, _MISSING)
        expected = f"one of {list(choices)}" if choices else "a string"
        if value is _MISSING:
            if default is _MISSING:
                self.problem(where, _MISSING, expected)
                return ""
            return default
        if not isinstance(value, str) or (choices is not None and value not in choices):
            self.problem(where, value, expected)
            return value if isinstance(value, str) else ""
        return value

    def numbers(
        self,
        table: dict[str, Any],
        section: str,
        key: str,
        *,
        length: int | None = None,
        default: Any = _MISSING,
        ge: float | None = None,
        increasing: bool = False,
    ) -> tuple[float, ...]:
        where = f"[{section}] {key}"
        value = table.get(key, _MISSING)
        shape = f"a list of {length} numbers" if length else "a list of numbers"
        expected = shape + (" in increasing order" if increasing else "") + (_bounds_text(None, ge, None, None))
        if value is _MISSING:
            if default is _MISSING:
                self.problem(where, _MISSING, expected)
            return tuple(default) if default is not _MISSING else ()
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
        ):
            self.problem(where, value, expected)
            return ()
        vals = tuple(float(v) for v in value)
        if (
            (length is not None and len(vals) != length)
            or (increasing and any(b <= a for a, b in itertools.pairwise(vals)))
            or (ge is not None and any(v < ge for v in vals))
        ):
            self.problem(where, value, expected)
        return vals


def _bounds_text(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    parts = []
    if gt is not None:
        parts.append(f"> {gt:g}")
    if ge is not None:
        parts.append(f">= {ge:g}")
    if lt is not None:
        parts.append(f"< {lt:g}")
    if le is not None:
        parts.append(f"<= {le:g}")
    return (" " + " and ".join(parts)) if parts else ""


def _closest(key: str, allowed: set[str]) -> str | None:
    import difflib

    found = difflib.get_close_matches(key, sorted(allowed), n=1, cutoff=0.6)
    return found[0] if found else None


def pitch_cone_angles_deg(z1: int, z2: int, shaft_angle_deg: float) -> tuple[float, float]:
    """Pitch cone angles from tooth counts: tan(d1) = sin(S) / (z2/z1 + cos(S)), d2 = S - d1."""
    s = math.radians(shaft_angle_deg)
    d1 = math.degrees(math.atan2(math.sin(s), z2 / z1 + math.cos(s)))
    return d1, shaft_angle_deg - d1


def _geometry(c: _Checker, data: dict[str, Any]) -> GeometryConfig:
    sec = "geometry"
    t = c.table(data, sec)
    keys = {
        "pinion_teeth",
        "gear_teeth",
        "module_mm",
        "face_width_mm",
        "normal_pressure_angle_deg",
        "mean_spiral_angle_deg",
        "shaft_angle_deg",
        "pinion_hand",
        "gear_hand",
        "pitch_cone_pinion_deg",
        "pitch_cone_gear_deg",
        "contact_ratio",
    }
    c.unknown(t, sec, keys)
    z1 = c.number(t, sec, "pinion_teeth", integer=True, ge=5)
    z2 = c.number(t, sec, "gear_teeth", integer=True, ge=5)
    module = c.number(t, sec, "module_mm", gt=0, le=50, unit="mm")
    face = c.number(t, sec, "face_width_mm", gt=0, unit="mm")
    alpha = c.number(t, sec, "normal_pressure_angle_deg", ge=10, le=30, unit="deg")
    beta = c.number(t, sec, "mean_spiral_angle_deg", ge=0, lt=60, unit="deg")
    sigma = c.number(t, sec, "shaft_angle_deg", default=90.0, gt=0, lt=180, unit="deg")
    hands = ("left", "right", "straight")
    h1 = c.string(t, sec, "pinion_hand", default="left", choices=hands)
    h2 = c.string(t, sec, "gear_hand", default="right", choices=hands)
    if h1 in hands and h2 in hands and beta > 0 and (h1 == h2 or "straight" in (h1, h2)):
        c.problem(f"[{sec}] gear_hand", h2, f"the opposite hand to pinion_hand = {h1!r} for a spiral pair")
    d1 = d2 = math.nan
    if z1 >= 5 and z2 >= 5 and 0 < sigma < 180:
        d1, d2 = pitch_cone_angles_deg(z1, z2, sigma)
    p1 = c.number(t, sec, "pitch_cone_pinion_deg", default=d1, gt=0, lt=90, unit="deg")
    p2 = c.number(t, sec, "pitch_cone_gear_deg", default=d2, gt=0, lt=180, unit="deg")
    if math.isfinite(d1) and math.isfinite(p1) and abs(p1 - d1) > 0.1:
        c.problem(f"[{sec}] pitch_cone_pinion_deg", p1, f"{d1:.3f} deg (from {z1}/{z2} teeth and the shaft angle) within 0.1")
    if math.isfinite(p1) and math.isfinite(p2) and math.isfinite(sigma) and abs(p1 + p2 - sigma) > 0.01:
        c.problem(f"[{sec}] pitch_cone_gear_deg", p2, f"shaft_angle_deg - pitch_cone_pinion_deg = {sigma - p1:.4f}")
    eps = c.number(t, sec, "contact_ratio", default=None, ge=1.0, le=4.0) if "contact_ratio" in t else None
    return GeometryConfig(z1, z2, module, face, alpha, beta, sigma, h1, h2, p1, p2, eps)


def _material(c: _Checker, data: dict[str, Any]) -> MaterialConfig:
    sec = "material"
    t = c.table(data, sec)
    c.unknown(
        t,
        sec,
        {
            "name",
            "density_kg_m3",
            "youngs_modulus_pa",
            "poisson_ratio",
            "thermal_expansion_per_k",
            "thermal_conductivity_w_m_k",
            "specific_heat_j_kg_k",
        },
    )
    return MaterialConfig(
        name=c.string(t, sec, "name", default="steel"),
        density_kg_m3=c.number(t, sec, "density_kg_m3", ge=1000, le=25000, unit="kg/m^3"),
        youngs_modulus_pa=c.number(t, sec, "youngs_modulus_pa", ge=1e9, le=1e12, unit="Pa"),
        poisson_ratio=c.number(t, sec, "poisson_ratio", gt=0, lt=0.5),
        thermal_expansion_per_k=c.number(t, sec, "thermal_expansion_per_k", gt=0, lt=1e-4, unit="1/K"),
        thermal_conductivity_w_m_k=c.number(t, sec, "thermal_conductivity_w_m_k", gt=0, unit="W/(m*K)"),
        specific_heat_j_kg_k=c.number(t, sec, "specific_heat_j_kg_k", gt=0, unit="J/(kg*K)"),
    )


def _sensors(c: _Checker, data: dict[str, Any]) -> dict[str, SensorConfig]:
    t = c.table(data, "sensors")
    sensors: dict[str, SensorConfig] = {}
    topics: dict[str, str] = {}
    for name, sec, st in c.subtables(t, "sensors"):
        keys = {"kind", "topic", "unit", "rate_hz", "shaft", "location", "sensitivity_mv_per_g", "pulses_per_rev", "threshold"}
        keys.update(("can_signal", "full_scale"))
        c.unknown(st, sec, keys)
        kind = c.string(st, sec, "kind", choices=SENSOR_KINDS)
        topic = c.string(st, sec, "topic")
        units_for_kind = tuple(u for u, (q, _, _) in UNITS.items() if q == kind) or tuple(UNITS)
        unit = c.string(st, sec, "unit", choices=units_for_kind)
        rate = None
        if kind in ("accelerometer", "tach"):
            rate = c.number(st, sec, "rate_hz", gt=0, le=1e6, unit="Hz")
        elif "rate_hz" in st:
            rate = c.number(st, sec, "rate_hz", gt=0, le=1e6, unit="Hz")
        shaft = None
        if kind in ("speed", "torque", "tach"):
            shaft = c.string(st, sec, "shaft", default="pinion", choices=("pinion", "gear"))
        pulses, threshold = 1, None
        if kind == "tach":
            pulses = c.number(st, sec, "pulses_per_rev", default=1, integer=True, ge=1, le=100000)
            threshold = c.number(st, sec, "threshold", default=TACH_DEFAULT_THRESHOLD.get(unit, 0.5), unit=str(unit))
        else:
            for key in ("pulses_per_rev", "threshold"):
                if key in st:
                    c.problem(f"[{sec}] {key}", st[key], f"no {key} on a {kind} sensor (only a kind = 'tach' has one)")
        sens = c.number(st, sec, "sensitivity_mv_per_g", gt=0, unit="mV/g") if "sensitivity_mv_per_g" in st else None
        if topic in topics:
            c.problem(f"[{sec}] topic", topic, f"a topic no other sensor uses ([sensors.{topics[topic]}] has it)")
        topics[topic] = name
        can_signal = c.string(st, sec, "can_signal", default=None)
        full_scale = c.number(st, sec, "full_scale", gt=0, unit=str(unit)) if "full_scale" in st else None
        location = c.string(st, sec, "location", default="")
        sensors[name] = SensorConfig(
            name, kind, topic, unit, rate, shaft, location, sens, pulses, threshold, can_signal, full_scale
        )
    if t and not any(s.kind == "accelerometer" for s in sensors.values()):
        c.problem("[sensors]", sorted(t), "at least one sensor with kind = 'accelerometer'")
    for kind in ("speed", "tach"):
        named = [s.name for s in sensors.values() if s.kind == kind]
        if len(named) > 1:
            c.problem("[sensors]", named, f"at most one sensor with kind = '{kind}'")
    return sensors


def _operating(c: _Checker, data: dict[str, Any]) -> OperatingConfig:
    sec = "operating"
    t = c.table(data, sec)
    c.unknown(
        t,
        sec,
        {
            "rated_speed_rpm",
            "rated_torque_nm",
            "speed_range_rpm",
            "torque_range_nm",
            "oil_temp_range_c",
            "test_speeds_rpm",
            "test_torques_nm",
            "test_oil_temps_c",
        },
    )
    op = OperatingConfig(
        rated_speed_rpm=c.number(t, sec, "rated_speed_rpm", gt=0, unit="rpm"),
        rated_torque_nm=c.number(t, sec, "rated_torque_nm", gt=0, unit="N*m"),
        speed_range_rpm=_pair(c.numbers(t, sec, "speed_range_rpm", length=2, ge=0, increasing=True)),
        torque_range_nm=_pair(c.numbers(t, sec, "torque_range_nm", length=2, increasing=True)),
        oil_temp_range_c=_pair(c.numbers(t, sec, "oil_temp_range_c", length=2, ge=-60, increasing=True)),
        test_speeds_rpm=c.numbers(t, sec, "test_speeds_rpm", default=(), ge=0),
        test_torques_nm=c.numbers(t, sec, "test_torques_nm", default=()),
        test_oil_temps_c=c.numbers(t, sec, "test_oil_temps_c", default=()),
    )
    lo, hi = op.speed_range_rpm
    if math.isfinite(op.rated_speed_rpm) and hi > lo and not lo <= op.rated_speed_rpm <= hi:
        c.problem(f"[{sec}] rated_speed_rpm", op.rated_speed_rpm, f"a speed inside speed_range_rpm = [{lo:g}, {hi:g}]")
    return op


def _pair(v: tuple[float, ...]) -> tuple[float, float]:
    return (v[0], v[1]) if len(v) == 2 else (math.nan, math.nan)


def _analysis(c: _Checker, data: dict[str, Any]) -> AnalysisConfig:
    sec = "analysis"
    t = c.table(data, sec, required=False)
    keys = {
        "window_s", "overlap", "n_harmonics", "features", "bands_hz", "sideband_orders", "resonance_band_hz",
        "severity_band_hz", "iso_machine_group", "iso_support", "kurtogram_levels", "baseline_records",
        "speed_source", "tacholess_range_rpm",
    }  # fmt: skip
    c.unknown(t, sec, keys)
    features = t.get("features", list(DEFAULT_GROUPS))
    if not isinstance(features, list) or not all(isinstance(f, str) and f in ALL_GROUPS for f in features) or not features:
        c.problem(f"[{sec}] features", features, f"a non-empty list of groups from {list(ALL_GROUPS)}")
        features = list(DEFAULT_GROUPS)
    bands_raw = t.get("bands_hz", [[800.0, 1200.0]])
    bands: list[tuple[float, float]] = []
    if not isinstance(bands_raw, list):
        c.problem(f"[{sec}] bands_hz", bands_raw, "a list of [low, high] pairs in Hz")
    else:
        for i, band in enumerate(bands_raw):
            ok = (
                isinstance(band, list)
                and len(band) == 2
                and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in band)
                and 0 <= band[0] < band[1]
            )
            if not ok:
                c.problem(f"[{sec}] bands_hz[{i}]", band, "a pair [low, high] Hz with 0 <= low < high")
            else:
                bands.append((float(band[0]), float(band[1])))
    resonance = c.numbers(t, sec, "resonance_band_hz", length=2, default=(), ge=0, increasing=True)
    severity = c.numbers(t, sec, "severity_band_hz", length=2, default=(10.0, 1000.0), ge=0, increasing=True)
    speed_source = c.string(t, sec, "speed_source", default="channel", choices=("channel", "vibration", "tach"))
    tacholess = c.numbers(t, sec, "tacholess_range_rpm", length=2, default=(), ge=0, increasing=True)
    if speed_source == "vibration" and not tacholess:
        c.problem(f"[{sec}] tacholess_range_rpm", _MISSING, '[low, high] rpm: speed_source = "vibration" needs it')
    return AnalysisConfig(
        window_s=c.number(t, sec, "window_s", default=1.0, gt=0, le=60, unit="s"),
        overlap=c.number(t, sec, "overlap", default=0.5, ge=0, lt=1),
        n_harmonics=c.number(t, sec, "n_harmonics", default=5, integer=True, ge=1, le=20),
        features=tuple(features),
        bands_hz=tuple(bands),
        sideband_orders=c.number(t, sec, "sideband_orders", default=3, integer=True, ge=1, le=10),
        resonance_band_hz=_pair(resonance) if resonance else None,
        severity_band_hz=_pair(severity),
        iso_machine_group=c.number(t, sec, "iso_machine_group", default=2, integer=True, ge=1, le=2),
        iso_support=c.string(t, sec, "iso_support", default="rigid", choices=("rigid", "flexible")),
        kurtogram_levels=c.number(t, sec, "kurtogram_levels", default=7, integer=True, ge=1, le=10),
        baseline_records=c.number(t, sec, "baseline_records", default=10, integer=True, ge=1),
        speed_source=speed_source,
        tacholess_range_rpm=_pair(tacholess) if tacholess else None,
    )


def _bearings(c: _Checker, data: dict[str, Any]) -> dict[str, BearingSpec]:
    t = c.table(data, "bearings", required=False)
    out: dict[str, BearingSpec] = {}
    for name, sec, bt in c.subtables(t, "bearings"):
        c.unknown(bt, sec, {"shaft", "rolling_elements", "ball_diameter_mm", "pitch_diameter_mm", "contact_angle_deg"})
        ball = c.number(bt, sec, "ball_diameter_mm", gt=0, unit="mm")
        pitch = c.number(bt, sec, "pitch_diameter_mm", gt=0, unit="mm")
        if math.isfinite(ball) and math.isfinite(pitch) and not ball < pitch:
            c.problem(f"[{sec}] pitch_diameter_mm", pitch, f"more than ball_diameter_mm = {ball:g}")
        out[name] = BearingSpec(
            name=name,
            shaft=c.string(bt, sec, "shaft", choices=("pinion", "gear")),
            rolling_elements=c.number(bt, sec, "rolling_elements", integer=True, ge=3),
            ball_diameter_mm=ball,
            pitch_diameter_mm=pitch,
            contact_angle_deg=c.number(bt, sec, "contact_angle_deg", default=0.0, ge=0, lt=90, unit="deg"),
        )
    return out


def _dynamics(c: _Checker, data: dict[str, Any]) -> DynamicsConfig:
    sec = "dynamics"
    t = c.table(data, sec)
    keys = {
        "pinion_mass_kg",
        "gear_mass_kg",
        "pinion_inertia_kg_m2",
        "gear_inertia_kg_m2",
        "bearing_stiffness_n_m",
        "bearing_damping_ratio",
        "mesh_damping_ratio",
    }
    c.unknown(t, sec, keys)
    return DynamicsConfig(
        pinion_mass_kg=c.number(t, sec, "pinion_mass_kg", gt=0, unit="kg"),
        gear_mass_kg=c.number(t, sec, "gear_mass_kg", gt=0, unit="kg"),
        pinion_inertia_kg_m2=c.number(t, sec, "pinion_inertia_kg_m2", gt=0, unit="kg*m^2"),
        gear_inertia_kg_m2=c.number(t, sec, "gear_inertia_kg_m2", gt=0, unit="kg*m^2"),
        bearing_stiffness_n_m=c.number(t, sec, "bearing_stiffness_n_m", gt=0, unit="N/m"),
        bearing_damping_ratio=c.number(t, sec, "bearing_damping_ratio", ge=0, lt=1),
        mesh_damping_ratio=c.number(t, sec, "mesh_damping_ratio", ge=0, lt=1),
    )


def _alarms(
    c: _Checker, data: dict[str, Any], sensors: dict[str, SensorConfig], allowed: tuple[str, ...]
) -> dict[str, AlarmLimit]:
    t = c.table(data, "alarms", required=False)
    out: dict[str, AlarmLimit] = {}
    accels = [s.name for s in sensors.values() if s.kind == "accelerometer"]
    for name, sec, at in c.subtables(t, "alarms"):
        c.unknown(at, sec, {"indicator", "channel", "warn", "alarm"})
        indicator = c.string(at, sec, "indicator", choices=allowed)
        channel = c.string(at, sec, "channel", choices=tuple(accels) if accels else None)
        warn = c.number(at, sec, "warn")
        alarm = c.number(at, sec, "alarm")
        if math.isfinite(warn) and math.isfinite(alarm) and not warn < alarm:
            c.problem(f"[{sec}] alarm", alarm, f"a value above warn = {warn:g}")
        out[name] = AlarmLimit(name, indicator, channel, warn, alarm)
    return out


def load_config(path: str | os.PathLike[str]) -> GearboxConfig:
    """Read and validate one gearbox config.

    Raises
    ------
    ConfigError
        Listing every problem: unreadable file, TOML syntax (with line and column), unknown or
        missing keys, wrong types, values out of range, inconsistent geometry, dangling references.
    """
    spath = os.fspath(path)
    c = _Checker(spath)
    try:
        text = Path(spath).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError([ConfigProblem(spath, "(file)", _MISSING, "an existing gearbox config file")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError([ConfigProblem(spath, "(file)", str(exc), "a readable UTF-8 text file")]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError([ConfigProblem(spath, "(syntax)", str(exc), "valid TOML")]) from None
    top = {"gearbox", "geometry", "material", "sensors", "operating", "analysis", "dynamics", "alarms", "bearings"}
    c.unknown(data, "(top level)", top)
    gb = c.table(data, "gearbox")
    c.unknown(gb, "gearbox", {"id", "description", "dbc"})
    gid = c.string(gb, "gearbox", "id")
    if isinstance(gid, str) and gid and not all(ch.isalnum() or ch in "-_." for ch in gid):
        c.problem("[gearbox] id", gid, "letters, digits, '-', '_' and '.' only")
    description = c.string(gb, "gearbox", "description", default="")
    dbc = _dbc(c, spath, c.string(gb, "gearbox", "dbc", default=None))
    geometry = _geometry(c, data)
    material = _material(c, data)
    sensors = _sensors(c, data)
    operating = _operating(c, data)
    analysis = _analysis(c, data)
    dynamics = _dynamics(c, data)
    bearings = _bearings(c, data)
    allowed: tuple[str, ...] = INDICATORS
    if not c.problems:
        allowed = tuple(indicator_names(feature_settings(geometry, sensors, analysis, bearings)))
    alarms = _alarms(c, data, sensors, allowed)
    _cross_checks(c, geometry, sensors, operating, analysis)
    _can_checks(c, dbc, sensors)
    if c.problems:
        raise ConfigError(c.problems)
    return GearboxConfig(
        spath, gid, description, geometry, material, sensors, operating, analysis, dynamics, alarms, bearings, dbc
    )


def _dbc(c: _Checker, config_path: str, value: str | None) -> str | None:
    """The DBC a config names: a file beside the config, or a shipped one by name."""
    if not value:
        return None
    beside = Path(config_path).parent / value
    if beside.is_file():
        return str(beside)
    shipped = resources.files("gearwatch_configs")
    for name in (value, value + ".dbc"):
        candidate = shipped / name
        if candidate.is_file():
            return str(candidate)
    c.problem("[gearbox] dbc", value, f"a DBC file beside the config ({beside}) or a shipped one ({', '.join(builtin_dbcs())})")
    return None


def builtin_dbcs() -> list[str]:
    """The CAN databases shipped with gearwatch (file names)."""
    return sorted(p.name for p in resources.files("gearwatch_configs").iterdir() if p.name.endswith(".dbc"))


def _can_checks(c: _Checker, dbc: str | None, sensors: dict[str, SensorConfig]) -> None:
    """Every ``can_signal`` names a message (sample runs) or ``Message.Signal`` of the DBC."""
    mapped = [s for s in sensors.values() if s.can_signal]
    if not mapped:
        return
    if dbc is None:
        c.problem("[gearbox] dbc", _MISSING, f"a DBC: sensors {[s.name for s in mapped]} name CAN signals")
        return
    from ingest import IngestError
    from ingest.can_io import load_dbc

    try:
        db = load_dbc(dbc)
    except IngestError as exc:
        c.problem("[gearbox] dbc", dbc, f"a valid DBC ({exc})")
        return
    messages = {m.name: m for m in db.messages}
    for s in mapped:
        assert s.can_signal is not None
        message, _, signal = s.can_signal.partition(".")
        m = messages.get(message)
        if m is None or (signal and signal not in {sg.name for sg in m.signals}):
            known = sorted(messages) if m is None else [f"{message}.{sg.name}" for sg in m.signals]
            expected = f"a message or Message.Signal of {Path(dbc).name}: {known[:12]}"
            c.problem(f"[sensors.{s.name}] can_signal", s.can_signal, expected)


def feature_settings(
    geometry: GeometryConfig, sensors: dict[str, SensorConfig], analysis: AnalysisConfig, bearings: dict[str, BearingSpec]
) -> FeatureSettings:
    """What each analysis window computes for this gearbox: the measured shaft is the one whose
    speed the analysis uses (the tach's with ``speed_source = "tach"``, else the speed sensor's; the
    pinion without one)."""
    kind = "tach" if analysis.speed_source == "tach" else "speed"
    speed = next((s for s in sensors.values() if s.kind == kind), None)
    shaft = speed.shaft if speed is not None and speed.shaft else "pinion"
    z1, z2 = geometry.pinion_teeth, geometry.gear_teeth
    measured, mate = (z1, z2) if shaft == "pinion" else (z2, z1)
    return FeatureSettings(
        measured_teeth=measured,
        mate_teeth=mate,
        measured_shaft=shaft,
        groups=analysis.features,
        n_harmonics=analysis.n_harmonics,
        sideband_orders=analysis.sideband_orders,
        bands_hz=analysis.bands_hz,
        resonance_band_hz=analysis.resonance_band_hz,
        severity_band_hz=analysis.severity_band_hz,
        kurtogram_levels=analysis.kurtogram_levels,
        bearings=tuple(bearings.values()),
        baseline_records=analysis.baseline_records,
    )


def _cross_checks(
    c: _Checker, g: GeometryConfig, sensors: dict[str, SensorConfig], op: OperatingConfig, an: AnalysisConfig
) -> None:
    """Checks that need several sections: is there a tach for ``speed_source = "tach"``, can the
    accelerometers see the mesh harmonics?"""
    if an.speed_source == "tach" and not any(s.kind == "tach" for s in sensors.values()):
        c.problem("[analysis] speed_source", "tach", "a sensor with kind = 'tach' in [sensors] for it")
    top_speed = op.speed_range_rpm[1]
    if not (math.isfinite(top_speed) and g.pinion_teeth >= 5):
        return
    top_harmonic_hz = an.n_harmonics * g.pinion_teeth * top_speed / 60.0
    for s in sensors.values():
        if s.kind == "accelerometer" and s.rate_hz and math.isfinite(s.rate_hz) and s.rate_hz / 2 <= top_harmonic_hz:
            c.problem(
                f"[sensors.{s.name}] rate_hz",
                s.rate_hz,
                f"more than {2 * top_harmonic_hz:g} Hz: mesh harmonic {an.n_harmonics} reaches "
                f"{top_harmonic_hz:g} Hz at the top of speed_range_rpm",
            )


def builtin_configs() -> dict[str, Path]:
    """The gearbox configs shipped with gearwatch, by name (file stem)."""
    root = resources.files("gearwatch_configs")
    return {Path(p.name).stem: Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml")}


def resolve_config_path(name_or_path: str) -> Path:
    """A config path as given, or the shipped config of that name (``scuffing-rig``)."""
    p = Path(name_or_path)
    if p.exists() or p.suffix == ".toml" or os.sep in name_or_path:
        return p
    shipped = builtin_configs()
    return shipped.get(name_or_path, p)
