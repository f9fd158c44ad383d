"""The offline results of one analysis, as tables and a JSON summary (pure: no files written).

:class:`LogAnalysis` is what the pipeline produced for one log; :func:`frames_table` puts the
frames of every log in one table, :func:`summarize` makes the JSON summary (per channel, ISO 20816
zones, the temperature-step table, data quality).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from features import FeatureFrame, SpectrumSummary
from features.gear import LOAD_GAP_MIN_NM, LOAD_GAP_REL
from features.settings import indicator_units
from features.severity import ISO20816_3_ZONES, ISO20816_9_CLASS_II, zone
from ingest import DataQuality

from ..config import GearboxConfig
from ..core.frames import frame_row, temperature_column
from ..core.pipeline import PipelineReport

__all__ = [
    "LogAnalysis",
    "frames_table",
    "quality_notes",
    "summarize",
    "temperature_steps",
]


@dataclass(slots=True)
class LogAnalysis:
    """What the analysis of one log produced."""

    path: str
    frames: list[FeatureFrame]
    quality: DataQuality
    spectra: dict[str, SpectrumSummary]
    # what the pipeline saw besides the frames: time span, unmapped topics, silent sensors, ...
    report: PipelineReport = field(default_factory=PipelineReport)
    # what the run gives as a healthy gear baseline: channel -> shaft -> GearBaseline
    gear_baselines: dict[str, dict[str, Any]] = field(default_factory=dict)
    # per channel: (EnvelopeView | None, {shaft: TsaView}), the windows the diagnosis figures draw
    views: dict[str, Any] = field(default_factory=dict)
    # where an array file's channels got their rate: "file", "flag", "config", "config default"
    rate_sources: dict[str, str] = field(default_factory=dict)
    # a snapshot series (ingest.snapshots): its layout in words, files, interval and times
    series: dict[str, Any] | None = None


def quality_notes(a: LogAnalysis) -> list[str]:
    """One line per data-quality problem of an analyzed log (its error messages not included)."""
    q = a.quality
    notes = list(q.notes)
    if q.truncated:
        notes.append("file damaged or truncated; the readable part was analyzed")
    notes.extend(f"skipped {n}: {reason}" for reason, n in q.skipped_by_reason.items())
    notes.extend(f"{n} gap(s) in {ch}" for ch, n in q.gaps_by_channel.items())
    notes.extend(f"{n} item(s) on topic {t} that no sensor in the config names" for t, n in a.report.unmapped_topics.items())
    notes.extend(f"no data for sensor {name}" for name in a.report.silent_sensors)
    notes.extend(f"channel {col!r} taken as sensor {name}" for col, name in a.report.aliases.items())
    return notes


def frames_table(analyses: list[LogAnalysis]) -> pd.DataFrame:
    """All frames of all logs as one table: one row per window, ``log`` naming the file."""
    df = pd.DataFrame([frame_row(f, os.path.basename(a.path)) for a in analyses for f in a.frames])
    if len(df):
        df["time_s"] = (df["start_ns"] - df["start_ns"].min()) / 1e9
    return df


def duration_text(seconds: float) -> str:
    """A span in words a reader takes in at once.

    >>> duration_text(5140.1), duration_text(30.8), duration_text(0.1), duration_text(93784)
    ('1 h 25 min 40 s', '30.8 s', '0.100 s', '1 d 2 h 3 min')
    """
    s = float(seconds)
    if s < 1:
        return f"{s:.3f} s"
    if s < 60:
        return f"{s:.1f} s"
    days, rest = divmod(round(s), 86400)
    hours, rest = divmod(rest, 3600)
    minutes, secs = divmod(rest, 60)
    parts = [(days, "d"), (hours, "h"), (minutes, "min")] + ([(secs, "s")] if not days else [])
    first = next(i for i, (v, _) in enumerate(parts) if v)
    return " ".join(f"{v} {u}" for v, u in parts[first:] if v)


def life_summary(tracker: Any, df: pd.DataFrame) -> dict[str, Any]:
    """The summary's ``life`` section: the health indicator, its baseline and onset, and the last
    window's remaining useful life with its interval and where it came from (the trend after the
    onset, or the fleet's lives before it), in numbers and words."""
    if tracker is None:
        return {"ran": False, "why": "no [life] section in the config"}
    cfg = tracker.settings
    t0 = int(df["start_ns"].min()) if len(df) else 0
    out: dict[str, Any] = {
        "ran": True,
        "indicator": cfg.input,
        "unit": cfg.unit,
        "threshold": cfg.threshold,
        "model": cfg.model,
        "interval": cfg.interval,
        "baseline": {"median": _num(tracker.median), "sigma": _num(tracker.sigma), "windows": cfg.baseline_windows},
        "onset_level": _num(tracker.onset_level),
        "onset": None,
    }
    if tracker.onset_ns is not None:
        out["onset"] = {"time_ns": int(tracker.onset_ns), "time_s": (int(tracker.onset_ns) - t0) / 1e9}
    if "life.rul_h" not in df or not len(df):
        return out | {"words": "no window of the health indicator yet"}
    last = df.iloc[-1]
    rul = {k: _num(float(last[f"life.{k}"])) for k in ("rul_h", "rul_low_h", "rul_high_h")}
    onset = bool(last["life.onset"] == 1.0)
    source = "trend" if onset and rul["rul_h"] is not None else ("fleet lives" if rul["rul_h"] is not None else None)
    over = np.flatnonzero(df[cfg.input].to_numpy(np.float64) >= cfg.threshold) if cfg.input in df else np.zeros(0, int)
    out["last"] = {"time_ns": int(last["end_ns"]), "health": _num(float(last["life.health"])), **rul, "source": source}
    if len(over):
        at = int(df["end_ns"].iloc[over[0]])
        out["threshold_reached"] = {"time_ns": at, "time_s": (at - t0) / 1e9}
    p = f"{100 * cfg.interval:g} %"
    if rul["rul_h"] is None:
        rise = f"the trend after the onset does not rise towards {cfg.threshold:g} {cfg.unit}"
        why = "no degradation onset yet" if not onset else rise
        words = f"{cfg.input}: {why}"
    elif rul["rul_h"] == 0.0:
        words = f"none left: {cfg.input} is at its threshold {cfg.threshold:g} {cfg.unit} in the last window"
    else:
        hi = "beyond the trend" if rul["rul_high_h"] is None else f"{rul['rul_high_h']:.3g} h"
        lo = rul["rul_low_h"] if rul["rul_low_h"] is not None else math.nan
        if source == "trend":
            basis = f"on the {cfg.model} trend of {cfg.input} since its onset at {duration_text(out['onset']['time_s'])}"
        else:
            basis = f"from the fleet's lives {list(cfg.prior_life_h)} h, no degradation onset yet"
        words = f"{rul['rul_h']:.3g} h ({p}: {lo:.3g} h to {hi}) to {cfg.input} = {cfg.threshold:g} {cfg.unit}, {basis}"
    if len(over):
        words += f"; the threshold was reached at {duration_text(out['threshold_reached']['time_s'])}"
    return out | {"words": words}


def _num(x: float) -> float | None:
    return x if math.isfinite(x) else None


def summarize(config: GearboxConfig, analyses: list[LogAnalysis], df: pd.DataFrame) -> dict[str, object]:
    """The JSON summary: per log and channel, the temperature-step table, data quality and what
    suggests the config does not fit (``warnings``)."""
    with warnings.catch_warnings():  # empty columns (no speed): fit_warnings says so in words
        warnings.filterwarnings("ignore", message="All-NaN slice encountered", category=RuntimeWarning)
        warnings.filterwarnings("ignore", message="Mean of empty slice", category=RuntimeWarning)
        return _summarize(config, analyses, df)


def _summarize(config: GearboxConfig, analyses: list[LogAnalysis], df: pd.DataFrame) -> dict[str, object]:
    logs = []
    for a in analyses:
        logs.append(
            {
                "path": a.path,
                "duration_s": round(a.report.duration_s, 6),
                "duration": duration_text(a.report.duration_s),
                "frames": len(a.frames),
                **({"snapshot_series": a.series} if a.series is not None else {}),
                "quality": a.quality.to_dict(),
                "unmapped_topics": a.report.unmapped_topics,
                "silent_sensors": a.report.silent_sensors,
                "notes": quality_notes(a),
            }
        )
    channels: dict[str, dict[str, object]] = {}
    for s in config.sensors_of("accelerometer"):
        entry = _channel_summary(config, df, s.name)
        if entry:
            came_in = sorted({a.report.input_units[s.name] for a in analyses if s.name in a.report.input_units})
            entry = {"unit": "m/s^2", "input_units": came_in, **entry}  # every input is converted to SI
            channels[s.name] = entry
    summary: dict[str, object] = {
        "gearbox": config.id,
        "config": config.path,
        "window_s": config.analysis.window_s,
        "overlap": config.analysis.overlap,
        "frames": len(df),
        "logs": logs,
        "channels": channels,
    }
    summary["warnings"] = fit_warnings(config, analyses, df)
    tcol = temperature_column(config, df)
    if tcol is not None:
        summary["temperature_steps"] = temperature_steps(df, config, tcol)
    return summary


# a real mesh line sits within slip and speed-reading error of z n / 60 (well under 0.5 %); a median
# shift beyond this says the config's teeth or the speed do not belong to the log
MESH_FIT_REL = 0.005


def fit_warnings(config: GearboxConfig, analyses: list[LogAnalysis], df: pd.DataFrame) -> list[str]:
    """What suggests the config does not fit the logs: a sample rate other than the sensor's, a mesh
    line away from z n / 60, no shaft speed for the speed-dependent indicators."""
    out: list[str] = []
    for a in analyses:
        for name, rate in a.report.rates_hz.items():
            want = config.sensors[name].rate_hz
            if want and abs(rate - want) > 1e-3 * want:
                out.append(f"{a.path}: {name} is sampled at {rate:g} Hz, not the {want:g} Hz of [sensors.{name}] rate_hz")
    for s in config.sensors_of("accelerometer"):
        shift = df.get(f"{s.name}.mesh_shift_rel")
        if shift is None:
            continue
        finite = shift.to_numpy(dtype=float)
        finite = finite[np.isfinite(finite)]
        if not len(finite):
            out.append(
                f"{s.name}: no shaft speed in any window (no speed channel in the log for the config's speed "
                "sensor, and no --speed-rpm): the mesh, sideband and other speed-dependent indicators are empty"
            )
        elif float(np.median(np.abs(finite))) > MESH_FIT_REL:
            exp = float(np.nanmedian(df[f"{s.name}.mesh_expected_hz"]))
            meas = float(np.nanmedian(df[f"{s.name}.mesh_measured_hz"]))
            out.append(
                f"{s.name}: the mesh line expected at {exp:.2f} Hz (z n / 60) is measured at {meas:.2f} Hz "
                f"({100 * float(np.median(finite)):+.2f} %): the config's teeth or the speed do not fit this log"
            )
    for a in analyses:
        out += assumed_rate_warnings(config, a, df)
    return out


# sampling rates DAQ systems use: the candidates a wrong assumed rate is checked against
COMMON_RATES_HZ = (5000.0, 8000.0, 10000.0, 10240.0, 12000.0, 12800.0, 16000.0, 16384.0, 20000.0, 20480.0, 24000.0,
                   25000.0, 25600.0, 32000.0, 32768.0, 40000.0, 44100.0, 48000.0, 50000.0, 51200.0, 64000.0, 96000.0,
                   100000.0, 102400.0)  # fmt: skip
_LINE_PROMINENCE = 10.0  # a line stands this much over the median of the bins about it (20 dB)


def assumed_rate_warnings(config: GearboxConfig, a: LogAnalysis, df: pd.DataFrame) -> list[str]:
    """Where an array file's rate is not the file's own (given by --rate-hz or the config), check it:
    a steady mesh line sits within a fraction of a bin of z n / 60, so a median offset beyond half
    the window's resolution says the rate (or the speed) is wrong; the mean spectrum then names the
    likely rate -- the common DAQ rate that puts the mesh harmonics on lines the file has."""
    assumed = {ch: src for ch, src in a.rate_sources.items() if src != "file"}
    if not assumed:
        return []
    rows = df[df["log"] == Path(a.path).name] if "log" in df else df
    resolution_hz = 1.0 / config.analysis.window_s
    out = []
    for s in config.sensors_of("accelerometer"):
        exp_col, meas_col = f"{s.name}.mesh_expected_hz", f"{s.name}.mesh_measured_hz"
        if exp_col not in rows or not len(rows):
            continue
        exp, meas = rows[exp_col].to_numpy(dtype=float), rows[meas_col].to_numpy(dtype=float)
        ok = np.isfinite(exp) & np.isfinite(meas)
        if not ok.any():
            continue
        off = float(np.median(np.abs(meas[ok] - exp[ok])))
        if off <= 0.5 * resolution_hz:
            continue
        rate = a.report.rates_hz.get(s.name)
        source = {"flag": "--rate-hz", "config": f"[sensors.{s.name}] rate_hz", "config default": "the config's rate_hz"}
        given = source.get(next(iter(assumed.values())), "")
        e = float(np.median(exp[ok]))
        likely = _likely_rate(a.spectra.get(s.name), e, rate or 0.0, config.analysis.n_harmonics)
        if likely is None and float(np.median(np.abs(meas[ok] / exp[ok] - 1.0))) > MESH_FIT_REL:
            continue  # fit_warnings' "teeth or speed do not fit" says it, and no rate explains it better
        hint = (f"the file's spectrum has the mesh harmonics where a rate of {likely:g} Hz puts them: check the rate "
                f"(--rate-hz {likely:g})" if likely else "check the rate and the speed")  # fmt: skip
        out.append(
            f"{a.path}: {s.name}: the mesh line expected at {e:.2f} Hz is measured at {float(np.median(meas[ok])):.2f} Hz, "
            f"{off:.2f} Hz off (a steady line sits within half the {resolution_hz:g} Hz resolution); the sampling rate "
            f"{rate:g} Hz is not the file's own (from {given}): {hint}"
        )
    return out


def _likely_rate(spectrum: Any, mesh_hz: float, assumed_hz: float, harmonics: int) -> float | None:
    """The common rate (:data:`COMMON_RATES_HZ`) whose mesh harmonics, seen at the assumed rate,
    fall on the most lines of the mean spectrum that stand :data:`_LINE_PROMINENCE` over their
    neighbourhood; None when none does better than the assumed rate."""
    if spectrum is None or not assumed_hz or not math.isfinite(mesh_hz) or mesh_hz <= 0:
        return None
    freq, amp = np.asarray(spectrum.freq_hz), np.asarray(spectrum.mean_amplitude)
    df = float(freq[1] - freq[0])
    least = 1e-3 * float(amp[1:].max(initial=0.0))  # a line within 60 dB of the strongest (not rounding noise)

    def score(apparent_hz: float) -> float:
        total = 0.0
        for h in range(1, min(harmonics, 3) + 1):
            k = round(h * apparent_hz / df)
            if not 20 < k < len(amp) - 20:
                continue
            peak = float(amp[k - 2 : k + 3].max())
            floor = float(np.median(amp[k - 20 : k + 21]))
            if floor > 0 and peak >= least and peak / floor >= _LINE_PROMINENCE:
                total += math.log10(peak / floor)
        return total

    own = score(mesh_hz)
    best = max(((score(mesh_hz * assumed_hz / r), r) for r in COMMON_RATES_HZ if r != assumed_hz), default=(0.0, 0.0))
    return best[1] if best[0] > max(own, 0.0) else None


def twin_words(tw: dict[str, Any] | None) -> str | None:
    """The summary's twin section in one sentence (the command line and the report's Summary)."""
    if not tw:
        return None
    if not tw.get("ran"):
        return f"twin: not run ({tw.get('why')})"
    if "stiffness_dev_rel_final" not in tw:  # another twin model: what it ran over
        return f"twin ({tw.get('model', 'model')} over {tw.get('frames', 0)} frames)"
    words = (
        f"twin (Kalman filter over {tw['frames']} frames, {tw['gated']} gated): mesh stiffness "
        f"{100 * tw['stiffness_dev_rel_final']:+.2f} % ± {200 * tw['stiffness_dev_sd_final']:.2f} % (2σ) from the "
        f"thermal path's prediction at the end; sensor gain {100 * (math.exp(tw['bias_final']) - 1):+.1f} %"
    )
    c = tw.get("consistency", {})
    if "nis_mean" in c:
        lo, hi = c["band"]
        words += f"; mean NIS {c['nis_mean']:.2f} (expected {c['expected']}, 95 % band {lo:.2f}-{hi:.2f}: {c['verdict']})"
    if c.get("frames_mismatched"):
        words += (f"; model mismatch in {c['frames_mismatched']} of {c['frames_judged']} judged frames "
                  "(the stiffness is not told there: calibrate the twin, or look for a structural change)")  # fmt: skip
    if tw.get("frames_outside_surface"):
        from ..core.twin_run import surface_span_words

        words += f"; {tw['frames_outside_surface']} frames beyond its surface's {surface_span_words(tw['surface'])} left out"
    p = tw.get("predicted_rms", {})
    if p.get("frames"):
        words += f"; predicted RMS within {100 * p['median_abs_rel_error']:.1f} % of the measured (median)"
    return words


def _channel_summary(config: GearboxConfig, df: pd.DataFrame, name: str) -> dict[str, object]:
    """One accelerometer's summary from the indicators its groups computed (any subset of groups)."""
    cols = [c for c in df.columns if c.startswith(f"{name}.")]
    if not cols or not len(df):
        return {}
    entry: dict[str, object] = {}
    stats = (("rms", "mean"), ("sd", "mean"), ("peak", "max"), ("kurtosis", "mean"), ("crest_factor", "mean"))
    for indicator, how in stats:
        col = f"{name}.{indicator}"
        if col in df:
            entry[f"{indicator}_{how}"] = _f(df[col].max() if how == "max" else df[col].mean())
    exp_col, meas_col = f"{name}.mesh_expected_hz", f"{name}.mesh_measured_hz"
    if exp_col in df and meas_col in df:
        exp, meas = df[exp_col], df[meas_col]
        rel = (meas - exp) / exp
        entry.update(
            mesh_expected_hz=_f(exp.median()),
            mesh_measured_hz=_f(meas.median()),
            mesh_error_rel=_f(rel.median()),
            mesh_error_rel_max=_f(rel.abs().max()),
        )
    entry.update(_severity(config, df, name))
    bearings = _bearings(config, df, name)
    if bearings:
        entry["bearings"] = bearings
    gears = gear_diagnosis(config, df, name)
    if gears:
        entry["gears"] = gears
    shifts = {k: v for k, v in ((k, _shift(df, f"{name}.{col}")) for k, col in
                                (("mesh_shift", "mesh_shift_rel"), ("resonance", "resonance_hz"))) if v}  # fmt: skip
    if shifts:
        entry["shifts"] = shifts
    units = indicator_units(config.feature_settings)
    entry["indicators"] = {
        c.split(".", 1)[1]: {
            "median": _f(df[c].median()),
            "max": _f(df[c].max()),
            "last": _f(df[c].iloc[-1]),
            "unit": units.get(c.split(".", 1)[1], ""),
        }
        for c in cols
    }
    return entry


# a defect over a log: likely where half its rated windows say so; possible where a fifth say at
# least possible -- healthy windows say possible in at most 5 % (tests/test_bearing.py)
LOG_LIKELY_SHARE, LOG_POSSIBLE_SHARE = 0.5, 0.2


def _bearings(config: GearboxConfig, df: pd.DataFrame, channel: str) -> dict[str, object]:
    """Each configured bearing's defects over the log (features.bearing per window): the verdict
    (LOG_LIKELY_SHARE / LOG_POSSIBLE_SHARE of the windows), the windows per verdict, the median
    measured line and the fundamental's median prominence; and the envelope band."""
    from features.bearing import VERDICTS
    from features.settings import BEARING_DEFECTS

    out: dict[str, object] = {}
    for b in config.bearings.values():
        defects: dict[str, dict[str, Any]] = {}
        judged = 0
        for k in BEARING_DEFECTS:
            col = f"{channel}.{b.name}_{k}_verdict"
            if col not in df:
                continue
            v = df[col].to_numpy(dtype=float)
            rated = v[np.isfinite(v)]
            counts = {name: int(np.count_nonzero(rated == i)) for i, name in enumerate(VERDICTS)}
            n = len(rated)
            judged = max(judged, n)
            verdict = "none"
            if n and counts["likely"] >= LOG_LIKELY_SHARE * n:
                verdict = "likely"
            elif n and counts["likely"] + counts["possible"] >= LOG_POSSIBLE_SHARE * n:
                verdict = "possible"
            defects[k] = {"verdict": verdict, "windows": counts,
                          "measured_hz_median": _f(df[f"{channel}.{b.name}_{k}_hz"].median()),
                          "prominence_db_median": _f(df[f"{channel}.{b.name}_{k}_prominence_db"].median())}  # fmt: skip
        if defects:
            entry: dict[str, Any] = {"shaft": b.shaft, "defects": defects, "windows_judged": judged}
            if not judged:  # the defect lines need the shaft speed: without it nothing was sought
                entry["why"] = "no shaft speed in any window (give --speed-rpm, or a speed sensor)"
            out[b.name] = entry
    band = f"{channel}.kurtogram_bw_hz"
    if out and band in df:
        med = {k: _f(df[f"{channel}.{c}"].median()) for k, c in
               (("width_hz_median", "kurtogram_bw_hz"), ("centre_hz_median", "kurtogram_fc_hz"),
                ("min_width_hz_median", "envelope_band_min_hz"))}  # fmt: skip
        out["envelope_band"] = med
    return out


def gear_diagnosis(config: GearboxConfig, df: pd.DataFrame, channel: str) -> dict[str, object]:
    """Per shaft, the gear verdict over the windows (features.gear_diagnosis per window; a verdict
    the log takes where at least LOG_LIKELY_SHARE of the rated windows give it, the worse first),
    the windows per verdict and the evidence: the TSA indicators' medians and the sideband lines
    about the first mesh harmonic. Which shaft's TSA each is computed on is the key."""
    from features.gear_diagnosis import FM4_LOCALIZED, GEAR_VERDICTS, RESIDUAL_GROWTH

    fs = config.feature_settings
    out: dict[str, object] = {}
    for shaft, teeth, _ in fs.shafts():
        col = f"{channel}.{shaft}_verdict"
        if col not in df or not teeth:
            continue
        v = df[col].to_numpy(dtype=float)
        rated = v[np.isfinite(v)]
        counts = {name: int(np.count_nonzero(rated == i)) for i, name in enumerate(GEAR_VERDICTS)}
        verdict = "none"
        for i in (2, 1):
            if len(rated) and counts[GEAR_VERDICTS[i]] >= LOG_LIKELY_SHARE * len(rated):
                verdict = GEAR_VERDICTS[i]
                break
        evidence = ("fm4", "na4", "na4_star", "fm4_star", "nb4", "er", "residual_rms_rel")
        med = {k: _f(df[f"{channel}.{shaft}_{k}"].median()) for k in evidence if f"{channel}.{shaft}_{k}" in df}
        lines = {k: _f(df[c].median()) for k, c in (("h1_lines", f"{channel}.sb_{shaft}_h1_lines"),
                                                    ("h1_peak_db", f"{channel}.sb_{shaft}_h1_peak_db"),
                                                    ("h1_peak_hz", f"{channel}.sb_{shaft}_h1_peak_hz")) if c in df}  # fmt: skip
        growth_col, fm4_col = f"{channel}.{shaft}_residual_rms_rel", f"{channel}.{shaft}_fm4"
        unjudged = 0
        if growth_col in df and fm4_col in df:  # a TSA record, but no healthy baseline at its load
            unjudged = int((df[fm4_col].notna() & df[growth_col].isna()).sum())
        out[shaft] = {
            "tsa_on": f"the {shaft} shaft ({teeth} teeth)",
            "verdict": verdict,
            "windows": counts,
            "windows_without_baseline_at_their_load": unjudged,
            "medians": med,
            "sidebands": lines,
            "rule": f"localized tooth fault: FM4 >= {FM4_LOCALIZED:g}; distributed wear: residual RMS >= "
            f"{RESIDUAL_GROWTH:g} x its baseline's; the log's verdict where {LOG_LIKELY_SHARE:.0%} of the windows give it",
        }
    return out


def shift_statistics(values: np.ndarray) -> tuple[float, float, float, float]:
    """(median, robust SD, change, noise) of a shift indicator over the windows: the SD from the
    median absolute deviation (1.4826 MAD, so windows where the line search jumps to another peak
    do not widen it), the change from the first to the last tenth of the windows as the difference
    of their medians, and its noise, two standard errors of that difference (a median's is
    1.2533 SD / sqrt(n)). A change within the noise is a wobble, not a trend."""
    v = values[np.isfinite(values)]
    if len(v) < 2:
        return math.nan, math.nan, math.nan, math.nan
    centre = float(np.median(v))
    sd = 1.4826 * float(np.median(np.abs(v - centre)))
    k = max(1, len(v) // 10)
    change = float(np.median(v[-k:]) - np.median(v[:k]))
    return centre, sd, change, 2 * 1.2533 * sd * math.sqrt(2.0 / k)


def _shift(df: pd.DataFrame, col: str) -> dict[str, object]:
    """A shift indicator over the windows with its uncertainty (:func:`shift_statistics`)."""
    if col not in df:
        return {}
    centre, sd, change, noise = shift_statistics(df[col].to_numpy(dtype=float))
    if not math.isfinite(centre):
        return {}
    return {"median": _f(centre), "sd_robust": _f(sd), "first_to_last": _f(change), "noise": _f(noise),
            "significant": bool(abs(change) > noise)}  # fmt: skip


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


def torque_classes(torque_nm: np.ndarray, gap_rel: float = LOAD_GAP_REL, gap_min_nm: float = LOAD_GAP_MIN_NM) -> np.ndarray:
    """Each window's torque class (0, 1, ... from the lightest; -1 without a torque): the windows'
    torques split where two neighbouring levels differ by more than `gap_rel` of the larger (and
    `gap_min_nm`), so a 20 N*m run with a 100 N*m episode is two classes and a steady run one.

    >>> torque_classes(np.array([20.1, 19.9, 100.2, 99.8, np.nan, 20.0])).tolist()
    [0, 0, 1, 1, -1, 0]
    """
    t = np.asarray(torque_nm, dtype=float)
    out = np.full(len(t), -1, dtype=np.int64)
    ok = np.isfinite(t)
    if not ok.any():
        return out
    order = np.argsort(t[ok], kind="stable")
    sorted_t = t[ok][order]
    jumps = np.diff(sorted_t) > np.maximum(gap_min_nm, gap_rel * np.abs(sorted_t[1:]))
    labels = np.concatenate(([0], np.cumsum(jumps)))
    got = np.empty(len(sorted_t), dtype=np.int64)
    got[order] = labels
    out[ok] = got
    return out


def temperature_steps(df: pd.DataFrame, config: GearboxConfig, tcol: str, step_c: float = 10.0) -> dict[str, object]:
    """RMS and SD per `step_c` band of temperature, their change from the first band, and a fit.

    The fit is RMS (and SD) linear in temperature over the windows; ``rise_per_40k`` is its slope
    times 40 K over its value at the lowest temperature -- comparable with paper b's 40->80 degC
    increases. It is made only when the temperature spans at least one step: a slope over a
    fraction of a kelvin (a constant-temperature run's sensor noise) says nothing about 40 K.
    Torque levels are not mixed (the vibration rises with the load far more than with the
    temperature): where the windows hold several (:func:`torque_classes`), the table and the fit
    are of the class with the most windows (``torque_class_nm``), and ``by_torque`` holds each
    class's own.
    """
    out: dict[str, object] = {"temperature_column": tcol, "step_c": step_c, "channels": {}}
    temps = df[tcol].to_numpy(dtype=float)
    ok = np.isfinite(temps)
    if not ok.any():
        return out
    torque = next((f"{s.name}_nm" for s in config.sensors_of("torque") if f"{s.name}_nm" in df), None)
    tq = df[torque].to_numpy(dtype=float) if torque is not None else np.zeros(len(df))
    classes = torque_classes(tq) if torque is not None else np.zeros(len(df), dtype=np.int64)
    sizes = {int(c): int(np.count_nonzero(ok & (classes == c))) for c in set(classes[ok].tolist()) if c >= 0}
    table: dict[str, object] = {}
    for s in config.sensors_of("accelerometer"):
        if f"{s.name}.rms" not in df:
            continue
        if len(sizes) <= 1:
            table[s.name] = _steps(df, s.name, temps, ok, step_c, tcol)
            continue
        main = max(sizes, key=lambda c: (sizes[c], -c))
        by = []
        for c in sorted(sizes):
            sel = ok & (classes == c)
            by.append({"torque_nm": [float(tq[sel].min()), float(tq[sel].max())], "windows": int(sel.sum()),
                       **_steps(df, s.name, temps, sel, step_c, tcol)})  # fmt: skip
        entry = dict(_steps(df, s.name, temps, ok & (classes == main), step_c, tcol))
        entry["torque_class_nm"] = by[sorted(sizes).index(main)]["torque_nm"]
        entry["by_torque"] = by
        table[s.name] = entry
    out["channels"] = table
    return out


def _steps(df: pd.DataFrame, ch: str, temps: np.ndarray, ok: np.ndarray, step_c: float, tcol: str) -> dict[str, object]:
    """One channel's per-band table and linear fit over the windows `ok`."""
    lo = math.floor(np.nanmin(temps[ok]) / step_c) * step_c
    bands = np.floor((temps - lo) / step_c).astype(int)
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
            v = float(df[f"{ch}.{ind}"].to_numpy()[sel].mean())
            first.setdefault(ind, v)
            entry[ind] = v
            entry[f"{ind}_change_pct"] = 100.0 * (v / first[ind] - 1.0)
        rows.append(entry)
    fit: dict[str, float | None] = {}
    tmin = float(np.nanmin(temps[ok]))
    for ind in ("rms", "sd"):
        y = df[f"{ch}.{ind}"].to_numpy(dtype=float)
        good = ok & np.isfinite(y)
        if good.sum() >= 3 and np.ptp(temps[good]) >= step_c:
            slope, icept = np.polyfit(temps[good], y[good], 1)
            fit[f"{ind}_slope_per_k"] = float(slope)
            fit[f"{ind}_rise_per_40k_pct"] = float(100.0 * slope * 40.0 / (icept + slope * tmin))
    out: dict[str, object] = {"steps": rows, "fit": fit}
    if not fit:
        n = int(np.count_nonzero(ok))
        out["fit_note"] = (f"no fit: {n} window(s), under 3" if n < 3 else
                           f"no fit: {tcol} spans {float(np.ptp(temps[ok])):.2f} K, under one {step_c:g} K step")  # fmt: skip
    return out
