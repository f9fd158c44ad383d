"""Offline analysis: a rig log through ingest and features into frames, a summary and tables.

One code path for every log format: the log's reader yields blocks and series, the gearbox config
says which topic is which sensor and in which unit, values are turned into SI, and the streaming
extractor makes the frames (the same extractor a live monitor uses).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from features import ExtractorConfig, FeatureFrame, SpectrumSummary, StreamingExtractor
from features.severity import ISO20816_3_ZONES, ISO20816_9_CLASS_II, zone
from ingest import DataQuality, SampleBlock, ScalarSeries, can_io, open_log
from ingest.arrays import ARRAY_SUFFIXES, ArraySource
from ingest.timeline import BlockTimeline, clean_samples

from .config import UNITS, GearboxConfig, SensorConfig, feature_settings

__all__ = ["LogAnalysis", "analyze_log", "column_for", "extractor_config", "frames_table", "quality_notes", "summarize"]

Progress = Callable[[int, int], None]  # (bytes read, bytes total)


def column_for(sensor: SensorConfig) -> str:
    """Name of a slow sensor's column in frames and tables, with its SI unit."""
    suffix = {"temperature": "_c", "speed": "_rad_s", "torque": "_nm"}[sensor.kind]
    return sensor.name + suffix


def extractor_config(config: GearboxConfig, *, constant_speed_rpm: float | None = None) -> ExtractorConfig:
    """The feature extractor set up for `config`'s sensors, analysis windows and indicator groups."""
    accels = tuple(s.name for s in config.sensors_of("accelerometer"))
    slow = [s for s in config.sensors.values() if s.kind not in ("accelerometer", "tach")]
    speed = config.speed_sensor
    tach = config.tach_sensor
    an = config.analysis
    return ExtractorConfig(
        accel_channels=accels,
        settings=feature_settings(config.geometry, config.sensors, an, config.bearings),
        scalar_channels=tuple(column_for(s) for s in slow),
        speed_channel=column_for(speed) if speed is not None else None,
        constant_speed_rad_s=None if constant_speed_rpm is None else constant_speed_rpm * math.pi / 30.0,
        window_s=an.window_s,
        overlap=an.overlap,
        speed_source=an.speed_source,
        tacholess_range_rpm=an.tacholess_range_rpm,
        tach_channel=tach.name if tach is not None else None,
        tach_pulses_per_rev=tach.pulses_per_rev if tach is not None else 1,
        tach_threshold=tach.threshold if tach is not None and tach.threshold is not None else 2.5,
    )


@dataclass(slots=True)
class LogAnalysis:
    """What the analysis of one log produced."""

    path: str
    frames: list[FeatureFrame]
    quality: DataQuality
    spectra: dict[str, SpectrumSummary]
    start_ns: int | None = None
    end_ns: int | None = None
    unmapped_topics: dict[str, int] = field(default_factory=dict)
    silent_sensors: list[str] = field(default_factory=list)
    aliases: dict[str, str] = field(default_factory=dict)  # array column -> the sensor it was taken as

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9


def _si(unit: str, fallback: str) -> tuple[float, float]:
    entry = UNITS.get(unit) or UNITS.get(fallback)
    return (entry[1], entry[2]) if entry else (1.0, 0.0)


def analyze_log(
    path: str | os.PathLike[str],
    config: GearboxConfig,
    *,
    constant_speed_rpm: float | None = None,
    keep_spectra: bool = True,
    progress: Progress | None = None,
    dbc: str | os.PathLike[str] | None = None,
    rate_hz: float | None = None,
    unit: str | None = None,
    scale: float = 1.0,
) -> LogAnalysis:
    """Analyze one rig log with `config`.

    The log is read once, in bounded memory; damage in the file ends the read at the damage and is
    recorded in the returned ``quality``: everything before it is analyzed. A CAN log is decoded
    with `dbc` (default: the config's ``[gearbox] dbc``); sensors name their signals with
    ``can_signal``. Plain arrays (CSV, WAV, .mat, .npy) take `rate_hz` and `unit` (default: the
    sensor's); a file with one column feeds a config's only accelerometer.
    """
    accels = config.sensors_of("accelerometer")
    rates = {s.topic: s.rate_hz for s in (*accels, *config.sensors_of("tach")) if s.rate_hz}
    options: dict[str, object] = {}
    suffix = Path(path).suffix.lower()
    if can_io.is_can_log(path):
        options["dbc"] = dbc or config.dbc
    elif suffix in ARRAY_SUFFIXES:
        options.update(rate_hz=rate_hz, sample_rates_hz=rates, unit=unit or "", scale=scale)
        if len(accels) == 1:
            options["default_rate_hz"] = accels[0].rate_hz
    elif suffix == ".mcap" or Path(path).is_dir():
        options["sample_rates_hz"] = rates
    source = open_log(path, **options)
    by_topic = {s.topic: s for s in config.sensors.values()}
    by_topic.update({s.can_signal: s for s in config.sensors.values() if s.can_signal})
    aliases: dict[str, str] = {}
    if isinstance(source, ArraySource) and len(source.channels) == 1 and len(accels) == 1:
        # one column and one accelerometer: that column is the accelerometer, whatever its name
        only = source.channels[0]
        if only not in by_topic:
            by_topic[only] = accels[0]
            aliases[only] = accels[0].name
    ex = StreamingExtractor(extractor_config(config, constant_speed_rpm=constant_speed_rpm), keep_spectra=keep_spectra)
    frames: list[FeatureFrame] = []
    unmapped: dict[str, int] = {}
    seen: set[str] = set()
    start_ns: int | None = None
    end_ns: int | None = None
    scales: dict[str, tuple[float, float]] = {}
    q = source.quality
    timeline = BlockTimeline(q)
    step = 0
    for item in source:
        sensor = by_topic.get(item.channel)
        if sensor is None:
            unmapped[item.channel] = unmapped.get(item.channel, 0) + 1
            continue
        seen.add(sensor.name)
        key = f"{sensor.name}|{item.unit}"
        si = scales.get(key)
        if si is None:
            si = scales[key] = _si(item.unit, sensor.unit)
        factor, offset = si
        if isinstance(item, SampleBlock):
            if sensor.kind not in ("accelerometer", "tach"):
                q.skip(
                    "block on a slow sensor's topic",
                    f"{source.path}: topic {item.channel!r} carries sample blocks but [sensors.{sensor.name}] is a {sensor.kind}",
                )
                continue
            block = timeline.accept(item)
            if block is None:
                continue
            full_scale = None
            if sensor.full_scale is not None and factor:  # the sensor's range, in the log's unit
                full_scale = sensor.full_scale * _si(sensor.unit, sensor.unit)[0] / factor
            for piece in clean_samples(block, q, full_scale=full_scale):
                x = piece.samples * factor + offset if (factor, offset) != (1.0, 0.0) else piece.samples
                ex.add_samples(sensor.name, piece.start_ns, piece.rate_hz, x)
            first, last = item.start_ns, item.end_ns
        elif isinstance(item, ScalarSeries):
            if sensor.kind == "tach":
                q.skip(
                    "scalars on a tach's topic",
                    f"{source.path}: topic {item.channel!r} carries scalar values "
                    f"but [sensors.{sensor.name}] is a tach (a pulse waveform in sample blocks)",
                )
                continue
            ex.add_scalars(column_for(sensor), item.time_ns, item.values * factor + offset)
            first, last = int(item.time_ns[0]), int(item.time_ns[-1])
        else:  # pragma: no cover - readers yield only the two kinds
            continue
        start_ns = first if start_ns is None else min(start_ns, first)
        end_ns = last if end_ns is None else max(end_ns, last)
        frames.extend(ex.frames())
        step += 1
        if progress is not None and step % 64 == 0:
            progress(q.bytes_read, q.bytes_total)
    frames.extend(ex.flush())
    if progress is not None:
        progress(q.bytes_read, q.bytes_total)
    for ch, n in ex.gaps.items():
        q.gaps_by_channel[ch] = q.gaps_by_channel.get(ch, 0) + n
    silent = [name for name in config.sensors if name not in seen]
    return LogAnalysis(source.path, frames, q, ex.spectra, start_ns, end_ns, unmapped, silent, aliases)


def quality_notes(a: LogAnalysis) -> list[str]:
    """One line per data-quality problem of an analyzed log (its error messages not included)."""
    q = a.quality
    notes = []
    if q.truncated:
        notes.append("file damaged or truncated; the readable part was analyzed")
    notes.extend(f"skipped {n}: {reason}" for reason, n in q.skipped_by_reason.items())
    notes.extend(f"{n} gap(s) in {ch}" for ch, n in q.gaps_by_channel.items())
    notes.extend(f"{n} item(s) on topic {t} that no sensor in the config names" for t, n in a.unmapped_topics.items())
    notes.extend(f"no data for sensor {name}" for name in a.silent_sensors)
    notes.extend(
        f"column {col!r} taken as sensor {name} (the file's only column, the config's only accelerometer)"
        for col, name in a.aliases.items()
    )
    return notes


def frames_table(analyses: list[LogAnalysis]) -> pd.DataFrame:
    """All frames of all logs as one table: one row per window, ``log`` naming the file."""
    rows = []
    for a in analyses:
        for f in a.frames:
            row: dict[str, object] = {"log": os.path.basename(a.path)}
            row.update(f.to_row())
            rows.append(row)
    df = pd.DataFrame(rows)
    if "speed_rad_s" in df:
        df["speed_rpm"] = df["speed_rad_s"] * 30.0 / math.pi
    if len(df):
        df["time_s"] = (df["start_ns"] - df["start_ns"].min()) / 1e9
    return df


def _temperature_column(config: GearboxConfig, df: pd.DataFrame) -> str | None:
    temps = [s for s in config.sensors_of("temperature") if column_for(s) in df]
    if not temps:
        return None
    oil = [s for s in temps if "oil" in s.name]
    return column_for((oil or temps)[0])


def summarize(config: GearboxConfig, analyses: list[LogAnalysis], df: pd.DataFrame) -> dict[str, object]:
    """The JSON summary: per log and channel, the temperature-step table, and data quality."""
    logs = []
    for a in analyses:
        logs.append(
            {
                "path": a.path,
                "duration_s": round(a.duration_s, 6),
                "frames": len(a.frames),
                "quality": a.quality.to_dict(),
                "unmapped_topics": a.unmapped_topics,
                "silent_sensors": a.silent_sensors,
                "notes": quality_notes(a),
            }
        )
    channels: dict[str, dict[str, object]] = {}
    for s in config.sensors_of("accelerometer"):
        col = f"{s.name}.rms"
        if col not in df or not len(df):
            continue
        exp = df[f"{s.name}.mesh_expected_hz"]
        meas = df[f"{s.name}.mesh_measured_hz"]
        rel = (meas - exp) / exp
        channels[s.name] = {
            "rms_mean": _f(df[col].mean()),
            "sd_mean": _f(df[f"{s.name}.sd"].mean()),
            "peak_max": _f(df[f"{s.name}.peak"].max()),
            "kurtosis_mean": _f(df[f"{s.name}.kurtosis"].mean()),
            "crest_factor_mean": _f(df[f"{s.name}.crest_factor"].mean()),
            "mesh_expected_hz": _f(exp.median()),
            "mesh_measured_hz": _f(meas.median()),
            "mesh_error_rel": _f(rel.median()),
            "mesh_error_rel_max": _f(rel.abs().max()),
        }
        channels[s.name].update(_severity(config, df, s.name))
        channels[s.name]["indicators"] = {
            c.split(".", 1)[1]: {"median": _f(df[c].median()), "max": _f(df[c].max()), "last": _f(df[c].iloc[-1])}
            for c in df.columns
            if c.startswith(f"{s.name}.")
        }
    summary: dict[str, object] = {
        "gearbox": config.id,
        "config": config.path,
        "window_s": config.analysis.window_s,
        "overlap": config.analysis.overlap,
        "frames": len(df),
        "logs": logs,
        "channels": channels,
    }
    tcol = _temperature_column(config, df)
    if tcol is not None:
        summary["temperature_steps"] = temperature_steps(df, config, tcol)
    return summary


def _severity(config: GearboxConfig, df: pd.DataFrame, channel: str) -> dict[str, object]:
    """ISO 20816 zones of the channel's median and highest broadband RMS velocity."""
    col = f"{channel}.velocity_rms_mm_s"
    if col not in df or not len(df):
        return {}
    an = config.analysis
    b3 = ISO20816_3_ZONES[(an.iso_machine_group, an.iso_support)]
    med, top = float(df[col].median()), float(df[col].max())
    return {
        "velocity_rms_mm_s_median": _f(med),
        "velocity_rms_mm_s_max": _f(top),
        "iso20816_3_class": f"group {an.iso_machine_group} {an.iso_support}",
        "iso20816_3_zone": zone(med, b3),
        "iso20816_3_zone_worst": zone(top, b3),
        "iso20816_9_zone": zone(med, ISO20816_9_CLASS_II),
        "iso20816_9_zone_worst": zone(top, ISO20816_9_CLASS_II),
    }


def _f(v: object) -> float | None:
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def temperature_steps(df: pd.DataFrame, config: GearboxConfig, tcol: str, step_c: float = 10.0) -> dict[str, object]:
    """RMS and SD per `step_c` band of temperature, their change from the first band, and a fit.

    The fit is RMS (and SD) linear in temperature over all windows; ``rise_per_40k`` is its slope
    times 40 K over its value at the lowest temperature -- comparable with paper b's 40->80 degC
    increases.
    """
    out: dict[str, object] = {"temperature_column": tcol, "step_c": step_c, "channels": {}}
    temps = df[tcol].to_numpy(dtype=float)
    ok = np.isfinite(temps)
    if not ok.any():
        return out
    lo = math.floor(np.nanmin(temps) / step_c) * step_c
    bands = np.floor((temps - lo) / step_c).astype(int)
    table: dict[str, object] = {}
    for s in config.sensors_of("accelerometer"):
        if f"{s.name}.rms" not in df:
            continue
        rows = []
        first: dict[str, float] = {}
        for b in sorted(set(bands[ok].tolist())):
            sel = ok & (bands == b)
            entry: dict[str, float | int | None] = {
                "from_c": lo + b * step_c,
                "to_c": lo + (b + 1) * step_c,
                "mean_temp_c": _f(temps[sel].mean()),
                "windows": int(sel.sum()),
            }
            for ind in ("rms", "sd"):
                v = float(df[f"{s.name}.{ind}"].to_numpy()[sel].mean())
                first.setdefault(ind, v)
                entry[ind] = v
                entry[f"{ind}_change_pct"] = 100.0 * (v / first[ind] - 1.0)
            rows.append(entry)
        fit: dict[str, float | None] = {}
        tmin = float(np.nanmin(temps))
        for ind in ("rms", "sd"):
            y = df[f"{s.name}.{ind}"].to_numpy(dtype=float)
            good = ok & np.isfinite(y)
            if good.sum() >= 3 and np.ptp(temps[good]) > 0:
                slope, icept = np.polyfit(temps[good], y[good], 1)
                fit[f"{ind}_slope_per_k"] = float(slope)
                fit[f"{ind}_rise_per_40k_pct"] = float(100.0 * slope * 40.0 / (icept + slope * tmin))
        table[s.name] = {"steps": rows, "fit": fit}
    out["channels"] = table
    return out
