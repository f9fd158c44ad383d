"""A commented starting config for a new gearbox, and the reference of every key (from the schema)."""

from __future__ import annotations

from .schema import (
    ALARM_CLASS_KEYS,
    ALARM_KEYS,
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
    TWIN_KEYS,
)
from .units import UNITS
from .validation import MISSING, Key

__all__ = ["config_reference", "config_template", "sensor_name"]


def config_template(
    gearbox_id: str,
    *,
    teeth: tuple[int, int] | None,
    accelerometers: list[str],
    rate_hz: float = 20000.0,
    unit: str = "m/s^2",
) -> str:
    """A gearbox config that analyzes as it is: the tooth counts (or none, for a rig without a
    gear mesh), one accelerometer per channel name, and the optional sections commented."""
    lines = [
        "# gearwatch gearbox config: `gearwatch config check THIS.toml` validates it;",
        "# every key, its unit and default: docs/config-reference.md (or `gearwatch config reference`).",
        "",
        "[gearbox]",
        f'id = "{gearbox_id}"',
        'description = ""',
        '# dbc = "gearwatch-rig.dbc"     # the CAN database, for CAN logs',
        "",
    ]
    if teeth is not None:
        lines += [
            "[geometry]                     # the tooth counts give the mesh lines (z n / 60)",
            f"pinion_teeth = {teeth[0]}",
            f"gear_teeth = {teeth[1]}",
            "# the twin (gearwatch twin ..., simulate) also needs module_mm, face_width_mm,",
            "# normal_pressure_angle_deg, mean_spiral_angle_deg and the [material], [operating], [dynamics] sections",
            "",
        ]
    else:
        lines += ["# no [geometry]: a rig without a gear mesh (bearing and time-domain indicators only)", ""]
    for topic in accelerometers:
        lines += [
            f"[sensors.{sensor_name(topic)}]",
            'kind = "accelerometer"',
            f'topic = "{topic}"               # the log topic, CAN signal, array column or variable (glob patterns allowed)',
            f'unit = "{unit}"',
            f"rate_hz = {rate_hz:g}",
            "# full_scale = 500.0            # readings at the sensor's range are counted as clipped",
            "",
        ]
    lines += [
        "# [sensors.speed]",
        '# kind = "speed"',
        '# topic = "/rig/speed/pinion"',
        '# unit = "rpm"',
        '# shaft = "pinion"',
        "",
        "# [bearings.drive_end]          # defect lines in the envelope spectrum",
        '# shaft = "pinion"',
        "# rolling_elements = 9",
        "# ball_diameter_mm = 7.94",
        "# pitch_diameter_mm = 39.04",
        "",
        "[analysis]",
        "window_s = 1.0",
        "overlap = 0.5",
        f"features = {_groups(teeth is not None)}",
        "",
        "# [alarms.rms_high]             # docs/alarms.md",
        '# indicator = "rms"',
        f'# channel = "{sensor_name(accelerometers[0]) if accelerometers else "accel"}"',
        "# alert_high = 6.0",
        "# danger_high = 10.0",
        "# deadband = 0.5",
        "# on_delay_s = 3",
        "# off_delay_s = 10",
    ]
    return "\n".join(lines) + "\n"


def sensor_name(topic: str) -> str:
    """A TOML table name for a sensor read from `topic`: its letters, digits, '-' and '_'.

    >>> sensor_name("/rig/accel/pinion_housing")
    'rig_accel_pinion_housing'
    """
    cleaned = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in topic).strip("_")
    return cleaned or "accel"


def _groups(mesh: bool) -> str:
    from features.settings import DEFAULT_GROUPS, NO_MESH_GROUPS

    groups = DEFAULT_GROUPS if mesh else NO_MESH_GROUPS
    return "[" + ", ".join(f'"{g}"' for g in groups) + "]"


def _describe(k: Key) -> tuple[str, str, str, str]:
    kind = {
        "number": "number",
        "integer": "integer",
        "string": "string",
        "boolean": "boolean",
        "numbers": "list of numbers",
        "strings": "list of strings",
        "bands": "list of [low, high]",
    }[k.kind]
    if k.kind == "numbers" and k.length:
        kind = f"{k.length} numbers"
    if k.name == "features":
        kind = "list of groups"
    if k.choices:
        kind += ": " + ", ".join(f"`{c}`" for c in k.choices)
    bounds = ""
    if k.kind in ("number", "integer"):
        bounds = " ".join(p for p in k.expected().split() if p not in ("a", "an", "number", "integer", k.unit)).strip()
    if k.needed_by:
        default = f"required by {k.needed_by}"
    elif k.default is MISSING:
        default = "required"
    elif k.default is None:
        default = "from the tooth counts and the shaft angle" if k.name.startswith("pitch_cone") else "(none)"
    elif isinstance(k.default, tuple) and all(isinstance(v, int | float) for v in k.default):
        default = f"`[{', '.join(f'{v:g}' for v in k.default)}]`"
    elif isinstance(k.default, bool):
        default = f"`{str(k.default).lower()}`"
    else:
        default = f"`{k.default!r}`".replace("'", '"')
    return kind, k.unit, bounds, default


def config_reference() -> str:
    """Every key of every section: type, unit, bounds and default (Markdown, from the schema)."""
    sections = [
        ("[gearbox]", GEARBOX_KEYS, "the gearbox's id (letters, digits, -, _, .), a description, the CAN database"),
        ("[geometry]", GEOMETRY_KEYS, "the gear pair; the tooth counts give the mesh lines, the rest is the twin's"),
        ("[material]", MATERIAL_KEYS, "the twin's gear material (SI)"),
        (
            "[sensors.NAME]",
            SENSOR_KEYS,
            "one table per sensor; `rate_hz` is required for accelerometers and tachs, "
            "`shaft` applies to speed, torque and tach sensors, `pulses_per_rev` and `threshold` to tachs",
        ),
        ("[operating]", OPERATING_KEYS, "the operating envelope and test points (the twin's commands)"),
        ("[analysis]", ANALYSIS_KEYS, "analysis windows and indicator groups (`features`: a list of the groups)"),
        ("[bearings.NAME]", BEARING_KEYS, "a rolling-element bearing, for its defect lines in the envelope"),
        ("[dynamics]", DYNAMICS_KEYS, "the twin's lumped masses, inertias, bearing stiffness and damping"),
        (
            "[thermal]",
            THERMAL_KEYS,
            "the twin's thermal path (docs/twin-thermal.md): its three calibration parameters `e_t`, "
            "`film_damping_share` and `setup_temp_c` (ranges: twin.thermal.THERMAL_RANGES), the modulus slope and "
            "the oil's datasheet viscosities; every key has its default",
        ),
        ("[oil]", OIL_KEYS, "the gear oil of the twin's scuffing rating (without this section: no rating)"),
        (
            "[rating]",
            RATING_KEYS,
            "the scuffing rating's load factors (twin.scuffing.LoadFactors): K_A, and the mounting and contact-pattern "
            "check that give K_Hbeta-be of ISO 10300-1 Table 4 (K_Bbeta = 1.5 K_Hbeta-be); K_v and K_Balpha come from "
            "the operating point; the defaults are the standard's when nothing is known",
        ),
        (
            "[twin]",
            TWIN_KEYS,
            "the Kalman twin's measurement model, as `twin calibrate` writes it: each indicator's (the RMS and the "
            "first four mesh lines) log offset from the response surface and its noise, the calibration's residuals; "
            "without them 0 and `noise_rel`",
        ),
        (
            "[alarms.NAME]",
            ALARM_KEYS,
            "an alarm rule (docs/alarms.md): its input is exactly one of `indicator` (of the accelerometer "
            "`channel`), `signal` (a slow sensor; speed in rpm), `quality` (`silent` of the sensor `channel`) "
            "or `twin`; alert and danger levels on either side, fixed or learned from a baseline "
            '(`baseline_windows` with `alert_k`/`danger_k`); `vote` is [M, N]; `measure = "rate"` sets '
            "the limits in the input's unit per hour",
        ),
        (
            "[[alarms.NAME.classes]]",
            ALARM_CLASS_KEYS,
            "an operating class of a rule: the bands ([low, high)) of speed, torque and temperature it "
            "covers and its own limits (unset: the rule's); classes of one rule may not overlap, and a "
            "rule with classes is not evaluated outside all of them",
        ),
        (
            "[snapshots]",
            SNAPSHOT_KEYS,
            "a folder of short snapshot files read as one recording with true times (docs/snapshots-and-life.md): "
            "`files` is a glob, `time` says where each file's time comes from (its index times `interval_s`, the "
            "clock columns of its first row, or a `manifest`), `columns` names headerless columns",
        ),
        (
            "[life]",
            LIFE_KEYS,
            "the remaining useful life of one health indicator (docs/snapshots-and-life.md): its failure `threshold` "
            "(or an ISO 20816-3 `threshold_zone`), the degradation model, the onset test and the forgetting factor",
        ),
        (
            "[retention]",
            RETENTION_KEYS,
            "how long the alarm store keeps this gearbox's feature frames and alarm events, in data time before the "
            "newest frame (unset: for ever); `serve` and `analyze --db` prune as they write; states are never pruned",
        ),
    ]
    named = {title.strip("[]").split(".")[0] for title, _, _ in sections}
    assert named == set(SECTIONS), f"sections without a reference: {set(SECTIONS) - named}"
    out = [
        "# Gearbox config reference",
        "",
        "Generated from `monitor/config/schema.py` by `gearwatch config reference` (a test keeps this file",
        "equal to it). A key marked *required by twin and simulate* may be left out of a config that only",
        "analyzes logs; those commands name each one that is missing.",
        "",
        f"Units a sensor may be given in: {', '.join(f'`{u}`' for u in UNITS)}.",
    ]
    for title, keys, what in sections:
        out += [
            "",
            f"## {title}",
            "",
            what[0].upper() + what[1:] + ".",
            "",
            "| key | type | unit | bounds | default |",
            "| --- | --- | --- | --- | --- |",
        ]
        for k in keys:
            kind, unit, bounds, default = _describe(k)
            out.append(f"| `{k.name}` | {kind} | {unit} | {bounds} | {default} |")
    return "\n".join(out) + "\n"
