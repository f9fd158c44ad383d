"""Loading a gearbox config: TOML -> the declared keys of each section -> the packages' types.

:func:`load_config` collects *every* problem in a file (unknown keys, wrong types, values out of
range, inconsistent geometry, dangling references) and raises one :class:`ConfigError` listing them,
each naming the file, the ``[section] key``, the bad value and what was expected.
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from features.settings import (
    ALL_GROUPS,
    DEFAULT_GROUPS,
    MESH_GROUPS,
    NO_MESH_GROUPS,
    AnalysisSettings,
    BearingSpec,
    indicator_units,
)
from ingest.snapshots import SnapshotLayout
from twin.dynamics import DynamicsSpec
from twin.errors import TwinError
from twin.filter_settings import TWIN_INDICATORS, FilterSettings
from twin.geometry import GearDrawing, pitch_cone_angles_deg
from twin.material import GearMaterial
from twin.scuffing import LoadFactors, Lubricant
from twin.thermal import ThermalPath

from ..alarms.life import LifeSettings
from .alarm_rules import ZONE_INDICATOR, parse_alarms
from .schema import (
    ACCELEROMETER_ONLY,
    ANALYSIS_KEYS,
    BEARING_KEYS,
    DYNAMICS_KEYS,
    GEARBOX_KEYS,
    GEOMETRY_KEYS,
    LIFE_KEYS,
    MATERIAL_KEYS,
    OIL_KEYS,
    OPERATING_KEYS,
    RATING_KEYS,
    RETENTION_KEYS,
    SECTIONS,
    SENSOR_KEYS,
    SNAPSHOT_KEYS,
    THERMAL_KEYS,
    TWIN,
    TWIN_KEYS,
    TWIN_SECTIONS,
    Gearbox,
    OperatingConfig,
    Retention,
    SensorConfig,
)
from .units import TACH_DEFAULT_THRESHOLD, units_for
from .validation import MISSING, Checker, ConfigError, ConfigProblem, Key

__all__ = ["builtin_configs", "builtin_dbcs", "load_config", "resolve_config_path"]


def _read_toml(spath: str) -> dict[str, Any]:
    """One config file's TOML, or a ConfigError naming what is wrong with the file."""
    try:
        text = Path(spath).read_text(encoding="utf-8")
    except FileNotFoundError:
        shipped = sorted(builtin_configs())
        near = difflib.get_close_matches(Path(spath).stem, shipped, n=1, cutoff=0.6)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        expected = f"an existing gearbox config file, or a shipped one by name: {', '.join(shipped)}{hint}"
        raise ConfigError([ConfigProblem(spath, "(file)", MISSING, expected)]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError([ConfigProblem(spath, "(file)", str(exc), "a readable UTF-8 text file")]) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError([ConfigProblem(spath, "(syntax)", str(exc), "valid TOML")]) from None


def _overlay(base: dict[str, Any], top: dict[str, Any]) -> None:
    """`top` stacked on `base` in place: tables merge key by key, any other value replaces."""
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _overlay(base[key], value)
        else:
            base[key] = value


def load_config(path: str | os.PathLike[str], overlays: Sequence[str | os.PathLike[str]] = ()) -> Gearbox:
    """Read and validate one gearbox config, with `overlays` stacked on it in order (a
    calibration's ``[thermal]``, a rig's own alarm limits): their tables merge key by key into the
    config's, their other values replace its. Problems name the files (``rig.toml + cal.toml``).

    Raises
    ------
    ConfigError
        Listing every problem: unreadable file, TOML syntax (with line and column), unknown or
        missing keys, wrong types, values out of range, inconsistent geometry, dangling references.
    """
    spath = os.fspath(path)
    data = _read_toml(spath)
    names = [spath]
    for o in overlays:
        _overlay(data, _read_toml(os.fspath(o)))
        names.append(os.fspath(o))
    c = Checker(" + ".join(names))
    c.unknown(data, "(top level)", list(SECTIONS))
    tables = {name: c.table(data, name, required=required) for name, required in SECTIONS.items()}
    for name in TWIN_SECTIONS:
        if name not in data:
            c.deferred.append(ConfigProblem(spath, f"[{name}]", MISSING, f"a table (section) (needed by {TWIN})"))
    gb = c.read(tables["gearbox"], "gearbox", GEARBOX_KEYS)
    gid = gb["id"]
    if isinstance(gid, str) and gid and not all(ch.isalnum() or ch in "-_." for ch in gid):
        c.problem("[gearbox] id", gid, "letters, digits, '-', '_' and '.' only")
    dbc = _dbc(c, spath, gb["dbc"])
    geometry = _geometry(c, tables["geometry"]) if "geometry" in data else None
    material = _twin_section(c, tables["material"], "material", MATERIAL_KEYS, GearMaterial)
    sensors = _sensors(c, tables["sensors"])
    operating = _operating(c, tables["operating"]) if "operating" in data else None
    bearings = _bearings(c, tables["bearings"])
    analysis = _analysis(c, tables["analysis"], has_mesh=geometry is not None, has_bearings=bool(bearings))
    dynamics = _twin_section(c, tables["dynamics"], "dynamics", DYNAMICS_KEYS, DynamicsSpec)
    parts = (geometry, material, sensors, operating, analysis, dynamics)
    thermal = _thermal(c, tables["thermal"])
    oil, oil_sensor = _oil(c, tables["oil"], sensors) if "oil" in data else (None, None)
    rating = _rating(c, tables["rating"])
    twin_filter = _twin_filter(c, tables["twin"], analysis.n_harmonics)
    extra = (thermal, oil, oil_sensor, rating, twin_filter, tuple(c.deferred))
    gearbox = Gearbox(spath, gid, gb["description"], *parts, {}, bearings, dbc, *extra)
    # the indicators rules may name, with their units (None: unknown while other sections have
    # problems; not checked)
    allowed = None if c.problems else indicator_units(gearbox.feature_settings)
    if allowed is not None and "velocity_rms_mm_s" in allowed:
        allowed[ZONE_INDICATOR] = "zone (A-D = 1-4)"
    alarms = parse_alarms(c, tables["alarms"], sensors, allowed)
    _cross_checks(c, geometry, sensors, operating, analysis, bearings)
    _can_checks(c, dbc, sensors)
    snapshots = _snapshots(c, tables["snapshots"], sensors) if "snapshots" in data else None
    life = _life(c, tables["life"], sensors, allowed, analysis) if "life" in data else None
    retention = Retention(**c.read(tables["retention"], "retention", RETENTION_KEYS))
    if c.problems:
        raise ConfigError(c.problems)
    return Gearbox(spath, gid, gb["description"], *parts, alarms, bearings, dbc, *extra, snapshots=snapshots, life=life,
                   retention=retention)  # fmt: skip


def _life(
    c: Checker, t: dict[str, Any], sensors: dict[str, SensorConfig], allowed: dict[str, str] | None, analysis: AnalysisSettings
) -> LifeSettings | None:
    """The remaining useful life's health indicator (an accelerometer's indicator), its threshold
    (a value, or an ISO 20816-3 zone's boundary) and its model."""
    before = len(c.problems)
    v = c.read(t, "life", LIFE_KEYS)
    zone = v.pop("threshold_zone")
    if (v["threshold"] is None) == (zone is None):
        c.problem("[life] threshold", v["threshold"], "exactly one of threshold (in the indicator's unit) and threshold_zone")
    elif zone is not None:
        if v["indicator"] != "velocity_rms_mm_s":
            c.problem("[life] threshold_zone", zone, 'indicator = "velocity_rms_mm_s" (the ISO 20816 zones are RMS velocities)')
        # ISO 20816-3's zone boundaries A/B, B/C, C/D for the machine group and support (features.severity
        # loads scipy: only here, so that config check stays light)
        from features.severity import ISO20816_3_ZONES

        v["threshold"] = ISO20816_3_ZONES[(analysis.iso_machine_group, analysis.iso_support)]["BCD".index(zone)]
    accels = [s.name for s in sensors.values() if s.kind == "accelerometer"]
    channel = v.pop("channel") or (accels[0] if accels else None)
    if channel not in accels:
        c.problem("[life] channel", channel, f"one of the config's accelerometers {accels}")
    indicator = v.pop("indicator")
    if allowed is not None and indicator not in allowed:
        c.problem("[life] indicator", indicator, f"one of the indicators the config computes {list(allowed)}")
    if len(c.problems) != before:
        return None
    unit = allowed.get(indicator, "") if allowed is not None else ""
    return LifeSettings(f"{channel}.{indicator}", unit=unit, prior_life_h=tuple(v.pop("prior_life_h")), **v)


def _snapshots(c: Checker, t: dict[str, Any], sensors: dict[str, SensorConfig]) -> SnapshotLayout | None:
    """The snapshot series' layout; its channel columns must name sensors' topics."""
    before = len(c.problems)
    v = c.read(t, "snapshots", SNAPSHOT_KEYS)
    if len(c.problems) != before:
        return None
    try:
        layout = SnapshotLayout(**v)
    except ValueError as e:
        key = {"index": "interval_s", "clock": "columns", "manifest": "manifest"}.get(v["time"], "time")
        c.problem(f"[snapshots] {key}", v.get(key), str(e))
        return None
    if v["start_utc"] is not None:
        try:
            layout.start_ns  # noqa: B018 -- parsed here, so a wrong time is a config problem
        except ValueError as e:
            c.problem("[snapshots] start_utc", v["start_utc"], str(e))
    topics = {s.topic for s in sensors.values()}
    named = [name for _, name in layout.channel_columns]
    if named and not topics.intersection(named):
        c.problem("[snapshots] columns", list(v["columns"]), f"channel columns that are sensors' topics ({sorted(topics)})")
    return layout


def _thermal(c: Checker, t: dict[str, Any]) -> ThermalPath:
    """The twin's thermal path (twin.thermal; every key has its default): a wrong value is a
    problem, and the defaults stand in for it."""
    before = len(c.problems)
    values = c.read(t, "thermal", THERMAL_KEYS)
    if len(c.problems) != before:
        return ThermalPath()
    try:
        return ThermalPath(**values)
    except TwinError as e:  # the keys together: the oil's viscosity must fall from 40 to 100 degC
        c.problem("[thermal] oil_viscosity_100c_mm2_s", values["oil_viscosity_100c_mm2_s"], str(e))
        return ThermalPath()


def _twin_filter(c: Checker, t: dict[str, Any], harmonics: int) -> FilterSettings:
    """The Kalman twin's measurement model (every key has its default: no calibration): the RMS and
    as many of the default mesh lines as the analysis computes."""
    before = len(c.problems)
    v = c.read(t, "twin", TWIN_KEYS)
    indicators = tuple(n for n in TWIN_INDICATORS if not n.startswith("mesh_h") or int(n[6:].split("_")[0]) <= harmonics)
    if len(c.problems) != before:
        return FilterSettings(indicators=indicators)
    try:
        return FilterSettings(indicators=indicators, noise_rel=v["noise_rel"], noise_by_indicator=tuple(v["indicator_noise"]),
                              offsets=tuple(v["indicator_offsets"]))  # fmt: skip
    except TwinError as e:
        key = "indicator_noise" if "noise" in str(e) else "indicator_offsets"
        got = v[key]
        wrong_length = len(got) != len(indicators)
        why = f"one value per indicator {list(indicators)} (got {len(got)})" if wrong_length else "every value > 0"
        c.problem(f"[twin] {key}", got, why)
        return FilterSettings(indicators=indicators)


def _rating(c: Checker, t: dict[str, Any]) -> LoadFactors:
    """The scuffing rating's load factors (every key has its default)."""
    v = c.read(t, "rating", RATING_KEYS)
    try:
        return LoadFactors(v["application_factor"], v["mounting"], v["contact_pattern"])
    except (TwinError, TypeError):  # a value c.read has already reported
        return LoadFactors()


def _oil(c: Checker, t: dict[str, Any], sensors: dict[str, SensorConfig]) -> tuple[Lubricant | None, str | None]:
    """The gear oil of the scuffing rating and the temperature sensor that measures it."""
    before = len(c.problems)
    v = c.read(t, "oil", OIL_KEYS)
    temps = [s.name for s in sensors.values() if s.kind == "temperature"]
    name: str | None = v.pop("temperature_sensor")
    if name is None:
        oily = [n for n in temps if "oil" in n] or temps
        name = oily[0] if oily else None
        if name is None:
            c.problem("[oil] temperature_sensor", MISSING, "a kind = 'temperature' sensor (the oil's) for the scuffing rating")
    elif name not in temps:
        c.problem("[oil] temperature_sensor", name, f"one of the temperature sensors {temps}")
    if len(c.problems) != before:
        return None, None
    return Lubricant(**v), name


def _twin_section(c: Checker, t: dict[str, Any], sec: str, keys: tuple[Key, ...], kind: Any) -> Any:
    """A section only the twin's commands need: its type, or None when it is absent or incomplete
    (the missing keys are kept for those commands to report)."""
    if not t:  # absent: the section itself is what the twin's commands will name
        return None
    before = len(c.deferred)
    values = c.read(t, sec, keys)
    return kind(**values) if len(c.deferred) == before else None


def _geometry(c: Checker, t: dict[str, Any]) -> GearDrawing:
    sec = "geometry"
    v = c.read(t, sec, GEOMETRY_KEYS)
    z1, z2, sigma, beta = v["pinion_teeth"], v["gear_teeth"], v["shaft_angle_deg"], v["mean_spiral_angle_deg"]
    h1, h2 = v["pinion_hand"], v["gear_hand"]
    hands = ("left", "right", "straight")
    if h1 in hands and h2 in hands and beta is not None and beta > 0 and (h1 == h2 or "straight" in (h1, h2)):
        c.problem(f"[{sec}] gear_hand", h2, f"the opposite hand to pinion_hand = {h1!r} for a spiral pair")
    d1 = d2 = math.nan
    if z1 >= 5 and z2 >= 5 and 0 < sigma < 180:
        d1, d2 = pitch_cone_angles_deg(z1, z2, sigma)
    p1 = d1 if v["pitch_cone_pinion_deg"] is None else v["pitch_cone_pinion_deg"]
    p2 = d2 if v["pitch_cone_gear_deg"] is None else v["pitch_cone_gear_deg"]
    if math.isfinite(d1) and math.isfinite(p1) and abs(p1 - d1) > 0.1:
        c.problem(f"[{sec}] pitch_cone_pinion_deg", p1, f"{d1:.3f} deg (from {z1}/{z2} teeth and the shaft angle) within 0.1")
    if math.isfinite(p1) and math.isfinite(p2) and math.isfinite(sigma) and abs(p1 + p2 - sigma) > 0.01:
        c.problem(f"[{sec}] pitch_cone_gear_deg", p2, f"shaft_angle_deg - pitch_cone_pinion_deg = {sigma - p1:.4f}")
    b, b_eff = v["face_width_mm"], v["effective_face_width_mm"]
    if b is not None and b_eff is not None and b_eff > b:
        c.problem(f"[{sec}] effective_face_width_mm", b_eff, f"at most face_width_mm = {b:g}")
    v.update(pitch_cone_pinion_deg=p1, pitch_cone_gear_deg=p2)
    return GearDrawing(**v)


def _sensor_key(name: str) -> Key:
    return next(k for k in SENSOR_KEYS if k.name == name)


def _sensors(c: Checker, t: dict[str, Any]) -> dict[str, SensorConfig]:
    sensors: dict[str, SensorConfig] = {}
    topics: dict[str, str] = {}
    for name, sec, st in c.subtables(t, "sensors"):
        c.unknown(st, sec, [k.name for k in SENSOR_KEYS])
        kind = c.value(st, sec, _sensor_key("kind"))
        unit = c.value(st, sec, _sensor_key("unit").but(choices=units_for(kind)))
        keys = {k.name: k for k in SENSOR_KEYS if k.name not in ("kind", "unit")}
        if kind in ("accelerometer", "tach"):
            keys["rate_hz"] = keys["rate_hz"].but(default=MISSING)
        if kind in ("speed", "torque", "tach"):
            keys["shaft"] = keys["shaft"].but(default="pinion")
        elif "shaft" not in st:
            keys.pop("shaft")
        if kind == "tach":
            keys["threshold"] = keys["threshold"].but(default=TACH_DEFAULT_THRESHOLD.get(unit, 0.5), unit=str(unit))
        else:
            for key in ("pulses_per_rev", "threshold"):
                keys.pop(key)
                if key in st:
                    c.problem(f"[{sec}] {key}", st[key], f"no {key} on a {kind} sensor (only a kind = 'tach' has one)")
        keys["full_scale"] = keys["full_scale"].but(unit=str(unit))
        if kind != "accelerometer":
            for key in ACCELEROMETER_ONLY:
                keys.pop(key)
                if key in st:
                    c.problem(f"[{sec}] {key}", st[key], f"no {key} on a {kind} sensor (an accelerometer's chain)")
        v = {k.name: c.value(st, sec, k) for k in keys.values()}
        topic = v["topic"]
        if topic in topics:
            c.problem(f"[{sec}] topic", topic, f"a topic no other sensor uses ([sensors.{topics[topic]}] has it)")
        topics[topic] = name
        if kind not in ("speed", "torque", "tach"):
            v["shaft"] = None
        if v.get("coupling") == "ac" and (v.get("bias_m_s2") or v.get("bias_drift_m_s2_per_k")):
            c.problem(f"[{sec}] coupling", "ac", "'dc' for a bias_m_s2 or its drift (an AC-coupled chain passes no bias)")
        mode_hz, rate = v.get("housing_mode_hz"), v.get("rate_hz")
        if mode_hz is not None and rate is not None and not mode_hz < 0.45 * rate:
            c.problem(
                f"[{sec}] housing_mode_hz",
                mode_hz,
                f"a mode below 0.45 x the sensor's rate_hz {rate:g} (its Nyquist, with room for the band)",
            )
        if mode_hz is None:
            for key in ("housing_damping_ratio", "housing_mode_gain"):
                if key in st:
                    c.problem(f"[{sec}] {key}", st[key], f"a housing_mode_hz for the {key} to belong to (none: a rigid housing)")
        sensors[name] = SensorConfig(name=name, kind=kind, unit=unit, **v)
    if t and not any(s.kind == "accelerometer" for s in sensors.values()):
        c.problem("[sensors]", sorted(t), "at least one sensor with kind = 'accelerometer'")
    for kind in ("speed", "tach"):
        named = [s.name for s in sensors.values() if s.kind == kind]
        if len(named) > 1:
            c.problem("[sensors]", named, f"at most one sensor with kind = '{kind}'")
    return sensors


def _operating(c: Checker, t: dict[str, Any]) -> OperatingConfig | None:
    sec = "operating"
    op = _twin_section(c, t, sec, OPERATING_KEYS, OperatingConfig)
    if op is None:
        return None
    lo, hi = op.speed_range_rpm
    if math.isfinite(op.rated_speed_rpm) and hi > lo and not lo <= op.rated_speed_rpm <= hi:
        c.problem(f"[{sec}] rated_speed_rpm", op.rated_speed_rpm, f"a speed inside speed_range_rpm = [{lo:g}, {hi:g}]")
    return op


def _analysis(c: Checker, t: dict[str, Any], *, has_mesh: bool, has_bearings: bool) -> AnalysisSettings:
    sec = "analysis"
    rest = [k for k in ANALYSIS_KEYS if k.name != "features"]
    c.unknown(t, sec, [k.name for k in ANALYSIS_KEYS])
    v = {k.name: c.value(t, sec, k) for k in rest}
    # without a gear mesh (no [geometry]) the default set is what needs no tooth count
    default = DEFAULT_GROUPS if has_mesh else (*NO_MESH_GROUPS, *(("envelope",) if has_bearings else ()))
    features = t.get("features", list(default))
    if not isinstance(features, list) or not features or not all(isinstance(f, str) and f in ALL_GROUPS for f in features):
        c.problem(f"[{sec}] features", features, f"a non-empty list of groups from {list(ALL_GROUPS)}")
        features = list(default)
    needs_teeth = [f for f in features if f in MESH_GROUPS]
    if needs_teeth and not has_mesh:
        need = "they need [geometry] pinion_teeth and gear_teeth"
        c.problem(f"[{sec}] features", features, f"groups without {needs_teeth}: {need}")
        features = [f for f in features if f not in MESH_GROUPS] or list(NO_MESH_GROUPS)
    if v["speed_source"] == "vibration" and not has_mesh:
        c.problem(f"[{sec}] speed_source", "vibration", "'channel' or 'tach': the speed from vibration needs the mesh line")
    if v["speed_source"] == "vibration" and v["tacholess_range_rpm"] is None:
        c.problem(f"[{sec}] tacholess_range_rpm", MISSING, '[low, high] rpm: speed_source = "vibration" needs it')
    return AnalysisSettings(features=tuple(features), **v)


def _bearings(c: Checker, t: dict[str, Any]) -> dict[str, BearingSpec]:
    out: dict[str, BearingSpec] = {}
    for name, sec, bt in c.subtables(t, "bearings"):
        v = c.read(bt, sec, BEARING_KEYS)
        ball, pitch = v["ball_diameter_mm"], v["pitch_diameter_mm"]
        if math.isfinite(ball) and math.isfinite(pitch) and not ball < pitch:
            c.problem(f"[{sec}] pitch_diameter_mm", pitch, f"more than ball_diameter_mm = {ball:g}")
        out[name] = BearingSpec(name=name, **v)
    return out


def _dbc(c: Checker, config_path: str, value: str | None) -> str | None:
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


def _can_checks(c: Checker, dbc: str | None, sensors: dict[str, SensorConfig]) -> None:
    """Every ``can_signal`` names a message (sample runs) or ``Message.Signal`` of the DBC."""
    mapped = [s for s in sensors.values() if s.can_signal]
    if not mapped:
        return
    if dbc is None:
        c.problem("[gearbox] dbc", MISSING, f"a DBC: sensors {[s.name for s in mapped]} name CAN signals")
        return
    from ingest.dbc_names import dbc_names
    from ingest.errors import IngestError

    from .cache_dirs import user_cache_dir

    try:  # the names only, kept per DBC content: cantools' import is 0.7 s of every process
        messages = dbc_names(dbc, user_cache_dir("", "GEARWATCH_CACHE_DIR") / "dbc")
    except IngestError as exc:
        c.problem("[gearbox] dbc", dbc, f"a valid DBC ({exc})")
        return
    for s in mapped:
        message, _, signal = str(s.can_signal).partition(".")
        m = messages.get(message)
        if m is None or (signal and signal not in m):
            known = sorted(messages) if m is None else [f"{message}.{name}" for name in m]
            expected = f"a message or Message.Signal of {Path(dbc).name}: {known[:12]}"
            c.problem(f"[sensors.{s.name}] can_signal", s.can_signal, expected)


def _cross_checks(
    c: Checker,
    g: GearDrawing | None,
    sensors: dict[str, SensorConfig],
    op: OperatingConfig | None,
    an: AnalysisSettings,
    bearings: dict[str, BearingSpec],
) -> None:
    """Checks that need several sections: is there a tach for ``speed_source = "tach"``, are a
    mesh-less rig's bearings on the measured shaft, can the accelerometers see the mesh harmonics?"""
    if an.speed_source == "tach" and not any(s.kind == "tach" for s in sensors.values()):
        c.problem("[analysis] speed_source", "tach", "a sensor with kind = 'tach' in [sensors] for it")
    if g is None:
        kind = "tach" if an.speed_source == "tach" else "speed"
        measured = next((s.shaft for s in sensors.values() if s.kind == kind and s.shaft), "pinion")
        for b in bearings.values():
            if b.shaft != measured:
                why = "without [geometry] teeth the other shaft's speed is unknown"
                c.problem(f"[bearings.{b.name}] shaft", b.shaft, f"{measured!r}, the shaft whose speed is measured ({why})")
        return
    if op is None:
        return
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
