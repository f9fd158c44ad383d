"""The HTML report of an analysis: one self-contained file with its plots embedded as PNG."""

from __future__ import annotations

import base64
import html
import json
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from features import SpectrumSummary
from features.gear_diagnosis import FM4_LOCALIZED
from features.orders import spectra_on_orders
from features.severity import ISO20816_3_ZONES
from ingest import atomic_write
from twin.plots import fixed_layout, subplots
from twin.plots import png as png_bytes

from ..alarms.session import AlarmRun
from ..config import GearboxConfig
from ..core.pipeline import column_for
from ..offline.summary import LogAnalysis, duration_text, quality_notes, shift_statistics
from .alarm_charts import alarm_section, alarm_timeline_png, time_unit
from .diagnosis import diagnosis_figure_jobs, executive_summary, rms_sd_note, trend_section

__all__ = ["FigureJob", "figure_jobs", "render_plots", "twin_figure_job", "write_report"]


def _subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], **kwargs: Any) -> tuple[Any, Any]:
    """A figure from matplotlib's object API (no pyplot state, no backend switch)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, subplots(fig, nrows, ncols, **kwargs)


FigureJob = tuple[str, Callable[..., "bytes | None"], tuple[Any, ...]]


def _columns(df: pd.DataFrame, *names: str) -> pd.DataFrame:
    """The columns of `df` a figure draws (those present), so a figure job is cheap to send to
    another process (the whole table is hundreds of columns)."""
    return df[[c for c in dict.fromkeys(names) if c in df]]


def figure_jobs(config: GearboxConfig, analyses: list[LogAnalysis], df: pd.DataFrame) -> list[FigureJob]:
    """The report's figures of each accelerometer as jobs, in the report's order: (name, function,
    arguments); the function called with its arguments gives the PNG bytes, or None when the data
    do not make the figure. The arguments hold only what the figure draws: ``analyze --workers``
    renders the jobs on the Dask workers while the client runs the twin."""
    jobs: list[FigureJob] = []
    temps = [column_for(s) for s in config.sensors_of("temperature") if column_for(s) in df]
    for s in config.sensors_of("accelerometer"):
        ch = s.name
        if f"{ch}.rms" not in df or not len(df):
            continue
        rms, sd = f"{ch}.rms", f"{ch}.sd"
        jobs.append((f"{ch}-rms-time", _rms_time_plot, (config, _columns(df, "time_s", rms, sd, *temps), ch, temps)))
        if temps:
            tc = next((c for c in temps if "oil" in c), temps[0])
            jobs.append((f"{ch}-rms-temperature", _rms_temperature_plot, (_columns(df, tc, rms, sd), ch, tc)))
        owners = [a for a in analyses if ch in a.spectra and a.spectra[ch].count]
        if owners:
            sp = owners[0].spectra[ch]
            mesh_col = f"{ch}.mesh_expected_hz"
            mesh = float(np.nanmedian(df[mesh_col])) if mesh_col in df and df[mesh_col].notna().any() else math.nan
            top = min(sp.freq_hz[-1], (config.analysis.n_harmonics + 1.5) * mesh if np.isfinite(mesh) else sp.freq_hz[-1])
            jobs.append((f"{ch}-spectrum", _spectrum_plot, (config, sp, mesh, top, ch)))
            if sp.spectrogram_db:
                jobs.append((f"{ch}-spectrogram", _spectrogram_plot, (config, sp, top, ch)))
            own = df[df["log"] == os.path.basename(owners[0].path)]
            jobs.append((f"{ch}-order-map", _order_map_plot, (config, sp, _columns(own, "speed_rad_s"), ch)))
        drawn = _columns(df, "time_s", *_diagnostics_columns(config, df, ch))
        jobs.append((f"{ch}-diagnostics", _diagnostics_plot, (config, drawn, ch)))
    t0_ns = int(df["start_ns"].min()) if len(df) else 0
    return jobs + diagnosis_figure_jobs(config, analyses, t0_ns)


def twin_figure_job(config: GearboxConfig, df: pd.DataFrame) -> FigureJob:
    """The twin's figure as a job (:func:`figure_jobs`): it needs the twin's columns."""
    accels = config.sensors_of("accelerometer")
    rms = [f"{accels[0].name}.rms"] if accels else []
    twin_cols = [str(c) for c in df if str(c).startswith("twin.")] if accels else []
    return "twin-stiffness-scuffing", _twin_plot, (config, _columns(df, "end_ns", "time_s", *rms, *twin_cols))


def life_figure_job(config: GearboxConfig, df: pd.DataFrame) -> FigureJob:
    """The remaining useful life's figure as a job: it needs the ``life.*`` columns."""
    life = config.life
    cols = [str(c) for c in df if str(c).startswith("life.")] + ([life.input] if life is not None and life.input in df else [])
    return "life-trend", _life_plot, (config, _columns(df, "time_s", "end_ns", *cols))


def _life_plot(config: GearboxConfig, df: pd.DataFrame) -> bytes | None:
    """The health indicator over the life with its onset and threshold, and the RUL with its
    interval; beside it, the RUL that was true if the first window at the threshold was the end."""
    life = config.life
    if life is None or "life.rul_h" not in df or not len(df):
        return None
    t_s = df["time_s"].to_numpy(dtype=float)
    per, unit = time_unit(float(t_s[-1] - t_s[0]))
    t = t_s / per
    fig, axes = _subplots(2, 1, figsize=(9, 6), sharex=True, squeeze=False)
    ax = axes[0, 0]
    raw = df[life.input].to_numpy(dtype=float) if life.input in df else np.full(len(df), np.nan)
    ax.plot(t, raw, color="0.6", linewidth=0.7, label=life.input)
    ax.plot(t, df["life.health"], color="C0", linewidth=1.2, label=f"health: rolling median of {life.smooth_windows}")
    units = life.unit.replace("^2", "²")
    ax.axhline(life.threshold, color="C3", linewidth=1.2, label=f"threshold {life.threshold:g} {units}")
    onset = df["life.onset"].to_numpy(dtype=float) == 1.0
    if onset.any():
        ax.axvline(t[np.argmax(onset)], color="C1", linestyle="--", linewidth=1, label="degradation onset")
    finite = raw[np.isfinite(raw) & (raw > 0)]
    if len(finite) and max(finite.max(), life.threshold) / finite.min() > 20:
        ax.set_yscale("log")
    ax.set_ylabel(units or "value")
    ax.set_title(f"health indicator {life.input} and its failure threshold", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax = axes[1, 0]
    rul = df["life.rul_h"].to_numpy(dtype=float)
    lo, hi = df["life.rul_low_h"].to_numpy(dtype=float), df["life.rul_high_h"].to_numpy(dtype=float)
    top = np.nanmax(np.where(np.isfinite(hi), hi, np.nan)) if np.isfinite(hi).any() else 1.0
    ax.fill_between(t, lo, np.where(np.isfinite(hi), hi, top * 1.2), color="C2", alpha=0.2, step="post",
                    label=f"{100 * life.interval:g} % interval")  # fmt: skip
    ax.plot(t, rul, color="C2", linewidth=1.2, label=f"RUL ({life.model} trend after the onset; fleet lives before)")
    over = np.flatnonzero(raw >= life.threshold)
    if len(over):
        end_h = t_s[over[0]] / 3600.0
        ax.plot(t[: over[0] + 1], end_h - t_s[: over[0] + 1] / 3600.0, color="k", linestyle=":", linewidth=1,
                label="true RUL, the first window at the threshold as the end")  # fmt: skip
    ax.set_ylim(0, top * 1.25 if math.isfinite(top) and top > 0 else 1.0)
    ax.set_ylabel("remaining useful life (h)")
    ax.set_xlabel(f"time ({unit})")
    ax.legend(fontsize=8, loc="upper right")
    for a in axes[:, 0]:
        a.grid(alpha=0.3)
    fixed_layout(fig, hspace=0.15)
    return png_bytes(fig, tight=False)


def render_plots(config: GearboxConfig, analyses: list[LogAnalysis], df: pd.DataFrame) -> dict[str, bytes]:
    """The report's figures as PNG bytes, by name."""
    plots: dict[str, bytes] = {}
    for name, draw, args in [*figure_jobs(config, analyses, df), twin_figure_job(config, df), life_figure_job(config, df)]:
        png = draw(*args)
        if png is not None:
            plots[name] = png
    return plots


def _rms_time_plot(config: GearboxConfig, df: pd.DataFrame, ch: str, temps: list[str]) -> bytes:
    t = df["time_s"].to_numpy()
    per, unit = time_unit(float(t[-1] - t[0]) if len(t) else 0.0)
    t = t / per
    fig, ax = _subplots(figsize=(9, 3.6))
    ax.plot(t, df[f"{ch}.rms"], label="RMS", color="C0")
    ax.plot(t, df[f"{ch}.sd"], label="SD", color="C1", linestyle="--")
    ax.set_xlabel(f"time ({unit})")
    ax.set_ylabel("acceleration (m/s²)")
    ax.grid(alpha=0.3)
    if temps:
        ax2 = ax.twinx()
        for j, tc in enumerate(temps):
            ax2.plot(t, df[tc], color=f"C{3 + j}", alpha=0.6, label=tc)
        ax2.set_ylabel("temperature (°C)")
        lines = ax.get_lines() + ax2.get_lines()
        ax.legend(lines, [str(ln.get_label()) for ln in lines], loc="upper left", fontsize=8)
    else:
        ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{ch}: RMS and SD per {config.analysis.window_s:g} s window")
    fixed_layout(fig, right=0.8 if temps else 0.25)  # the temperature axis's labels on the right
    return png_bytes(fig, tight=False)


def _rms_temperature_plot(df: pd.DataFrame, ch: str, tc: str) -> bytes:
    fig, ax = _subplots(figsize=(6.5, 4))
    x = df[tc].to_numpy(dtype=float)
    for ind, color, marker in (("rms", "C0", "o"), ("sd", "C1", "s")):
        y = df[f"{ch}.{ind}"].to_numpy(dtype=float)
        ax.scatter(x, y, s=10, color=color, marker=marker, alpha=0.6, label=ind.upper())
        good = np.isfinite(x) & np.isfinite(y)
        if good.sum() >= 3 and np.ptp(x[good]) > 0:
            k, b = np.polyfit(x[good], y[good], 1)
            xs = np.linspace(x[good].min(), x[good].max(), 2)
            ax.plot(xs, k * xs + b, color=color, linewidth=1)
    ax.set_xlabel(f"{tc} (°C)")
    ax.set_ylabel("acceleration (m/s²)")
    ax.set_title(f"{ch}: RMS and SD against temperature")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fixed_layout(fig)
    return png_bytes(fig, tight=False)


def _spectrum_plot(config: GearboxConfig, sp: SpectrumSummary, mesh: float, top: float, ch: str) -> bytes:
    """The mean amplitude spectrum to half the sampling rate (the structural modes and the envelope's
    band lie far above the mesh harmonics), with the bands the analysis uses shaded, and below it the
    mesh harmonics close up."""
    nyquist = float(sp.freq_hz[-1])
    fig, (full, zoom) = _subplots(2, 1, figsize=(9, 6.6))
    shades = ("C2", "C1", "C9", "C5", "C6", "C8")
    bands = [
        (lo, hi, f"band RMS {lo:g}–{hi:g} Hz", shades[i % len(shades)]) for i, (lo, hi) in enumerate(config.analysis.bands_hz)
    ]
    if config.analysis.resonance_band_hz is not None:
        lo, hi = config.analysis.resonance_band_hz
        bands.append((lo, hi, f"resonance search {lo:g}–{hi:g} Hz", "C4"))  # purple: not a band colour above
    if config.analysis.envelope_band_hz is not None:
        lo, hi = config.analysis.envelope_band_hz
        bands.append((lo, hi, f"envelope band {lo:g}–{hi:g} Hz", "C1"))
    for ax, hi in ((full, nyquist), (zoom, top)):
        sel = sp.freq_hz <= hi
        ax.semilogy(sp.freq_hz[sel], sp.mean_amplitude[sel] + 1e-9, color="C0", linewidth=0.7)
        ax.set_xlim(0.0, hi)
        if np.isfinite(mesh):
            for h in range(1, config.analysis.n_harmonics + 1):
                if h * mesh <= hi:
                    ax.axvline(h * mesh, color="C3", alpha=0.5, linestyle=":")
                    ax.text(h * mesh, 1.0, f"{h}×", color="C3", ha="center", va="bottom", fontsize=8,
                            transform=ax.get_xaxis_transform())  # fmt: skip
        for lo, b_hi, label, color in bands:
            if lo < hi:
                ax.axvspan(lo, min(b_hi, hi), color=color, alpha=0.10, label=label)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("amplitude (m/s²)")
        ax.grid(alpha=0.3, which="both")
    if bands:
        full.legend(fontsize=8, loc="upper right")
    full.set_title(f"{ch}: mean amplitude spectrum to {nyquist:.0f} Hz (half the sampling rate)", fontsize=10, pad=14)
    what = f"the mesh harmonics of {mesh:.2f} Hz" if np.isfinite(mesh) else "no mesh frequency (no speed)"
    zoom.set_title(f"{ch}: 0–{top:.0f} Hz, {what}", fontsize=10, pad=14)
    # above each panel its title and the harmonics' labels; between them the upper one's x axis
    fixed_layout(fig, top=0.6, hspace=1.05)
    return png_bytes(fig, tight=False)


def _spectrogram_plot(config: GearboxConfig, sp: SpectrumSummary, top: float, ch: str) -> bytes:
    """Every window's spectrum to half the sampling rate (`top`, the mesh harmonics' span, is drawn
    close up in the spectrum figure)."""
    z, (t0, t1) = _time_columns(sp)
    f = sp.spectrogram_freq_hz
    per, unit = time_unit(t1 - t0)
    fig, ax = _subplots(figsize=(9, 3.8))
    vmax = float(np.nanmax(z))
    extent = (t0 / per, t1 / per, float(f[0]), float(f[-1]))
    img = ax.imshow(z, origin="lower", aspect="auto", extent=extent, interpolation="nearest", cmap="magma", vmin=vmax - 60,
                    vmax=vmax)  # fmt: skip
    fig.colorbar(img, ax=ax, label="power (dB re 1 (m/s²)²)")
    ax.set_xlabel(f"window start ({unit})")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"{ch}: spectrogram to {float(sp.freq_hz[-1]):.0f} Hz ({config.analysis.window_s:g} s Hann windows)")
    fixed_layout(fig, right=0.25)  # the colour bar and its label lie within the axes' grid cell
    return png_bytes(fig, tight=False)


SPECTROGRAM_COLUMNS = 900  # about the figure's width in pixels: more time columns draw nothing more


def _time_columns(sp: SpectrumSummary) -> tuple[np.ndarray, tuple[float, float]]:
    """The spectrogram as an image of at most :data:`SPECTROGRAM_COLUMNS` equal time bins (the
    windows' mean power in dB within each, NaN where none falls: a gap), and its time span in s.
    A mesh of every window (pcolormesh) cost a bearing life's 2803 snapshots 100 MB a figure."""
    z = np.asarray(sp.spectrogram_db, dtype=np.float32)  # (windows, bins)
    t = (np.asarray(sp.spectrogram_t_ns, dtype=np.int64) - sp.spectrogram_t_ns[0]) / 1e9
    n = min(len(t), SPECTROGRAM_COLUMNS)
    if n == len(t) and (n < 3 or np.allclose(np.diff(t), np.diff(t)[0], rtol=1e-3)):
        step = float(t[1] - t[0]) if n > 1 else 1.0
        return z.T, (float(t[0]) - step / 2, float(t[-1]) + step / 2)
    edges = np.linspace(float(t[0]), float(t[-1]) + 1e-9, n + 1)
    col = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, n - 1)
    total = np.zeros((n, z.shape[1]), dtype=np.float64)
    np.add.at(total, col, z)
    count = np.bincount(col, minlength=n)
    with np.errstate(invalid="ignore"):
        image = (total / count[:, None]).T
    return image, (float(edges[0]), float(edges[-1]))


def _twin_plot(config: GearboxConfig, df: pd.DataFrame) -> bytes | None:
    """The Kalman twin over time: the mesh stiffness it estimates (with its 2-sigma band) against
    the thermal path's prediction, where it tells one; its consistency (the sliding NIS against its
    band and the model-mismatch limit); the RMS it predicts against the measured one; and the
    scuffing safety S_B with its risk bands."""
    if "twin.nis" not in df or not np.isfinite(df["twin.nis"].to_numpy(dtype=float)).any():
        return None
    from twin.kalman import consistency_limits

    d = df.sort_values("end_ns")
    t = d["time_s"].to_numpy(dtype=float)
    scuff = "twin.s_b" in d and bool(np.isfinite(d["twin.s_b"].to_numpy(dtype=float)).any())
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 10.6 if scuff else 8.2))
    axes = subplots(fig, 4 if scuff else 3, 1, sharex=True, squeeze=False)
    mismatch = d["twin.model_mismatch"].to_numpy(dtype=float) == 1.0 if "twin.model_mismatch" in d else np.zeros(len(d), bool)
    ax = axes[0, 0]
    s, th = d["twin.stiffness_factor"].to_numpy(dtype=float), d["twin.thermal_factor"].to_numpy(dtype=float)
    sd = d["twin.stiffness_dev_sd"].to_numpy(dtype=float) * th
    ax.fill_between(t, s - 2 * sd, s + 2 * sd, color="C0", alpha=0.25, label="estimate ± 2σ")
    ax.plot(t, s, color="C0", label="estimated (Kalman filter)")
    if "twin.stiffness_dev_smoothed" in d:
        ax.plot(t, th * (1 + d["twin.stiffness_dev_smoothed"].to_numpy(dtype=float)), color="C2", linewidth=1,
                label="smoothed (RTS)")  # fmt: skip
    ax.plot(t, th, color="C3", linestyle="--", label="thermal path's prediction")
    ax.set_ylabel("mesh stiffness / ISO stiffness")
    told = np.isfinite(s)
    note = "" if told.all() else " (not told before its first consistency judgement, nor where the model does not fit)"
    ax.set_title("the twin's mesh stiffness" + note, fontsize=10)
    ax.legend(fontsize=8, loc="best")
    ax = axes[1, 0]
    f = config.filter
    m, n = len(f.indicators), f.nis_window
    (lo, hi), limit = consistency_limits(f)
    ax.plot(t, d["twin.nis"], color="C7", linewidth=0.8, alpha=0.6, label="NIS of each frame")
    ax.plot(t, d["twin.nis_mean"], color="C0", label=f"mean over {n} frames")
    ax.axhspan(lo, hi, color="C2", alpha=0.15, label=f"its 95 % band ({m} indicators)")
    ax.axhline(limit, color="C3", linestyle=":", label="model mismatch above")
    if mismatch.any():
        ax.fill_between(t, 0, 1, where=mismatch, transform=ax.get_xaxis_transform(), color="C3", alpha=0.12,
                        label="model mismatch")  # fmt: skip
    ax.set_yscale("log")
    ax.set_ylabel("NIS (chi-square)")
    ax.legend(fontsize=8, loc="best", ncol=2)
    ax = axes[2, 0]
    ch = config.sensors_of("accelerometer")[0].name
    ax.plot(t, d[f"{ch}.rms"], color="C0", label=f"measured RMS ({ch})")
    ax.plot(t, d["twin.predicted_rms"], color="C1", linestyle="--", label="the twin's prediction (before each frame)")
    ax.set_ylabel("acceleration RMS (m/s²)")
    ax.legend(fontsize=8, loc="best")
    if scuff:
        ax = axes[3, 0]
        ax.plot(t, d["twin.s_b"], color="C4", label="S_B (flash-temperature method)")
        for lo_s, hi_s, colour, name in ((0, 1, "C3", "critical"), (1, 1.5, "C1", "high"), (1.5, 2, "C8", "elevated")):
            ax.axhspan(lo_s, hi_s, color=colour, alpha=0.15, label=name)
        ax.set_ylim(0, max(3.0, float(np.nanmax(d["twin.s_b"].to_numpy(dtype=float))) * 1.1))
        ax.set_ylabel("scuffing safety S_B")
        ax.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    for a in axes[:, 0]:
        a.grid(alpha=0.3)
    fixed_layout(fig, hspace=0.15)
    return png_bytes(fig, tight=False)


def _order_map_plot(config: GearboxConfig, sp: SpectrumSummary, df: pd.DataFrame, ch: str) -> bytes | None:
    """The order-rpm map of a log whose speed changes by more than 10 % (a run-up or coast-down):
    each window's spectrum on the measured shaft's order axis, rows in rpm order, mesh orders marked."""
    if "speed_rad_s" not in df or not sp.spectrogram_db or len(sp.spectrogram_db) != len(df):
        return None
    shaft_hz = df["speed_rad_s"].to_numpy(dtype=float) / (2 * np.pi)
    good = np.isfinite(shaft_hz) & (shaft_hz > 0)
    if good.sum() < 3 or np.max(shaft_hz[good]) < 1.1 * np.min(shaft_hz[good]):
        return None
    speed = config.tach_sensor if config.analysis.speed_source == "tach" else config.speed_sensor
    shaft = speed.shaft if speed is not None and speed.shaft else "pinion"
    teeth = config.teeth_on(shaft)
    if teeth is None:  # no gear mesh: no mesh orders to map
        return None
    top = (config.analysis.n_harmonics + 0.5) * teeth
    orders = np.arange(0.0, top, 0.25)
    order_of = np.argsort(shaft_hz[good])
    z = spectra_on_orders(sp.spectrogram_freq_hz, np.array(sp.spectrogram_db)[good][order_of], shaft_hz[good][order_of], orders)
    rpm = 60.0 * shaft_hz[good][order_of]
    fig, ax = _subplots(figsize=(9, 4))
    vmax = float(np.nanmax(z))
    img = ax.pcolormesh(orders, rpm, z, shading="nearest", cmap="magma", vmin=vmax - 60, vmax=vmax)
    fig.colorbar(img, ax=ax, label="power (dB re 1 (m/s²)²)")
    for h in range(1, config.analysis.n_harmonics + 1):
        ax.axvline(h * teeth, color="w", alpha=0.4, linestyle=":", linewidth=0.8)
    ax.set_xlabel(f"order of the {shaft} shaft (mesh = {teeth})")
    ax.set_ylabel(f"{shaft} speed (rpm)")
    ax.set_title(f"{ch}: order–rpm map from the {config.analysis.window_s:g} s windows")
    fixed_layout(fig, right=0.25)
    return png_bytes(fig, tight=False)


def _diagnostics_columns(config: GearboxConfig, df: pd.DataFrame, ch: str) -> list[str]:
    """The columns of `ch` that :func:`_diagnostics_plot` draws (those in `df`), and the temperature
    its configured housing mode follows."""
    from ..core.frames import temperature_column

    gear = [f"{ch}.{sh}_{k}" for sh in ("pinion", "gear") for k in ("fm4", "na4")]
    drawn = (f"{ch}.velocity_rms_mm_s", *gear, f"{ch}.mesh_shift_rel", f"{ch}.resonance_hz", temperature_column(config, df))
    return [c for c in drawn if c is not None and c in df]


def _diagnostics_plot(config: GearboxConfig, df: pd.DataFrame, ch: str) -> bytes | None:
    """Severity against its ISO zones, gear indicators of both shafts, mesh and resonance shift."""
    t = df["time_s"].to_numpy()
    per, t_unit = time_unit(float(t[-1] - t[0]) if len(t) else 0.0)
    t = t / per
    panels = []
    if f"{ch}.velocity_rms_mm_s" in df:
        panels.append("severity")
    gear_cols = [c for c in _diagnostics_columns(config, df, ch) if c.endswith(("_fm4", "_na4"))]
    # FM4 has a fault threshold (4: a localized fault); NA4 -- the residual's kurtosis over the run's
    # mean variance -- is a trend with none, so it gets its own panel rather than FM4's line
    panels += [k for k in ("fm4", "na4") if any(c.endswith(f"_{k}") for c in gear_cols)]
    if f"{ch}.mesh_shift_rel" in df:
        panels.append("shift")
    if not panels:
        return None
    fig, axes = _subplots(len(panels), 1, figsize=(9, 2.6 * len(panels)), sharex=True, squeeze=False)
    for ax, kind in zip(axes[:, 0], panels, strict=True):
        if kind == "severity":
            an = config.analysis
            ab, bc, cd = ISO20816_3_ZONES[(an.iso_machine_group, an.iso_support)]
            v = df[f"{ch}.velocity_rms_mm_s"].to_numpy(dtype=float)
            top = max(float(np.nanmax(v)) * 1.2 if np.isfinite(v).any() else cd, 1.3 * cd)
            zones = ((0, ab, "#d9f0d3", "A"), (ab, bc, "#fff7bc", "B"), (bc, cd, "#fdd0a2", "C"), (cd, top, "#fcbba1", "D"))
            for lo, hi, color, name in zones:
                ax.axhspan(lo, hi, color=color, alpha=0.7, linewidth=0)
                ax.text(t[0], (lo + min(hi, top)) / 2, f" {name}", va="center", fontsize=8, color="#555")
            ax.plot(t, v, color="C0", marker=".", linewidth=1)
            ax.set_ylim(0, top)
            ax.set_ylabel("RMS velocity (mm/s)")
            ax.set_title(
                f"{ch}: {an.severity_band_hz[0]:g}–{an.severity_band_hz[1]:g} Hz RMS velocity against ISO 20816-3 "
                f"group {an.iso_machine_group} {an.iso_support} zones",
                fontsize=10,
            )
        elif kind in ("fm4", "na4"):
            for c in (c for c in gear_cols if c.endswith(f"_{kind}")):
                shaft = c.split(".", 1)[1].split("_", 1)[0]
                ax.plot(t, df[c], label=f"{shaft} {kind.upper()}", color="C0" if shaft == "pinion" else "C1", linewidth=1)
            ax.axhline(3.0, color="k", linestyle=":", linewidth=0.8, label="3: Gaussian (healthy)")
            if kind == "fm4":
                ax.axhline(FM4_LOCALIZED, color="C3", linestyle=":", linewidth=1, label=f"{FM4_LOCALIZED:g}: localized fault")
                ax.set_title(f"{ch}: FM4 of each shaft (kurtosis of the TSA's difference signal)", fontsize=10)
            else:
                ax.set_title(f"{ch}: NA4 of each shaft (the residual's kurtosis over the run's mean variance: a trend, "
                             "no fault threshold)", fontsize=10)  # fmt: skip
            ax.set_ylabel(kind.upper())
            ax.legend(fontsize=8, ncol=4, loc="upper left")
        else:
            series = [(100 * df[f"{ch}.mesh_shift_rel"].to_numpy(dtype=float), "C3", "mesh line − kinematic")]
            expected = None
            if f"{ch}.resonance_hz" in df:
                r = df[f"{ch}.resonance_hz"].to_numpy(dtype=float)
                head = slice(0, max(3, len(r) // 10))
                ref = float(np.nanmedian(r[head])) if np.isfinite(r).any() else np.nan
                series.append((100 * (r / ref - 1), "C4", f"resonance shift from {ref:.1f} Hz"))
                expected = _housing_shift(config, df, ch, head)
            for y, colour, label in series:
                centre, sd, change, noise = shift_statistics(y)  # robust: windows that jump peaks do not widen it
                if not math.isfinite(centre):
                    continue
                ax.axhspan(centre - 2 * sd, centre + 2 * sd, color=colour, alpha=0.12)
                verdict = "within the noise" if not abs(change) > noise else "a real change"
                ax.plot(t, y, color=colour, linewidth=1,
                        label=f"{label}: {change:+.2g} % first→last tenth, noise ±{noise:.2g} % — {verdict}")  # fmt: skip
            if expected is not None:
                y, words = expected
                ax.plot(t, y, color="k", linestyle="--", linewidth=1, label=words)
            ax.set_ylabel("shift (%)")
            ax.set_title(f"{ch}: mesh-frequency and resonance shift, ±2σ of the windows' scatter shaded", fontsize=10)
            ax.legend(fontsize=8, loc="lower left")
        ax.grid(alpha=0.3, which="both")
    axes[-1, 0].set_xlabel(f"time ({t_unit})")
    fixed_layout(fig, top=0.35, hspace=0.4)  # a title over each panel; the x axis is shared
    return png_bytes(fig, tight=False)


def _housing_shift(config: GearboxConfig, df: pd.DataFrame, ch: str, head: slice) -> tuple[np.ndarray, str] | None:
    """The shift of `ch`'s configured housing mode (twin.housing) at each window's oil temperature,
    from its median over the windows `head` (as the measured resonance's is), and its legend; None
    without a mode or a temperature."""
    from ..core.frames import temperature_column

    sensor = config.sensors.get(ch)
    mode = sensor.chain().housing if sensor is not None and sensor.kind == "accelerometer" else None
    col = temperature_column(config, df)
    if mode is None or col is None:
        return None
    f = mode.frequency_at(df[col].to_numpy(dtype=float))
    if not np.isfinite(f[head]).any():
        return None
    ref = float(np.nanmedian(f[head]))
    return 100 * (f / ref - 1), f"configured housing mode at the {col} ({mode.frequency_hz:g} Hz at 20 °C)"


_CAPTIONS = {
    "rms-time": "{ch}: RMS and SD of the housing acceleration per window over time (with the temperatures, where logged)",
    "rms-temperature": "{ch}: RMS against temperature",
    "spectrum": "{ch}: amplitude spectrum with the mesh harmonics",
    "spectrogram": "{ch}: spectrogram",
    "order-map": "{ch}: order map over the run",
    "diagnostics": "{ch}: severity against the ISO zones, TSA indicators of both shafts, mesh-frequency and resonance shift",
    "envelope": "{ch}: bearing diagnosis — envelope spectrum of the window with the strongest evidence, defect lines marked",
    "order-spectrum": "{ch}: gear diagnosis — order spectrum of the measured shaft's TSA, mesh orders and sidebands marked",
    "tsa-residual": "{ch}: gear diagnosis — TSA residual of each shaft over one revolution, one grid cell per tooth",
}


def _caption(name: str) -> str:
    """A figure's caption in words (the figure names are the report's keys)."""
    if name == "twin-stiffness-scuffing":
        return "the Kalman twin: mesh stiffness estimate with its 2σ band, predicted against measured RMS, scuffing safety S_B"
    if name == "alarm timeline":
        return "alarm inputs with their limits, alert and danger spans shaded"
    if name == "life-trend":
        return "remaining useful life: the health indicator, its onset and threshold; the RUL with its interval"
    for key, text in sorted(_CAPTIONS.items(), key=lambda kv: -len(kv[0])):  # "order-spectrum" before "spectrum"
        if name.endswith("-" + key):
            return text.format(ch=name[: -len(key) - 1])
    return name


def _pct(v: object) -> float | None:
    return 100.0 * v if isinstance(v, float) and math.isfinite(v) else None


def _table(rows: list[dict[str, object]], columns: list[tuple[str, str, str]]) -> str:
    head = "".join(f"<th>{html.escape(title)}</th>" for _, title, _ in columns)
    body = []
    for r in rows:
        cells = []
        for key, _, fmt in columns:
            v = r.get(key)
            cells.append(f"<td>{'' if v is None else html.escape(format(v, fmt) if fmt else str(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def write_report(
    path: str | os.PathLike[str],
    config: GearboxConfig,
    analyses: list[LogAnalysis],
    df: pd.DataFrame,
    summary: dict[str, object],
    alarms: AlarmRun | None = None,
    plots: Mapping[str, bytes] | None = None,
) -> Path:
    """Write the self-contained HTML report to `path`; with `plots` (the figures by name, the alarm
    timeline under ``"alarm timeline"``, as ``analyze --workers`` renders them) none is drawn here."""
    t0_ns = int(df["start_ns"].min()) if len(df) else 0
    if plots is None:
        plots = render_plots(config, analyses, df)
        timeline = alarm_timeline_png(alarms, t0_ns) if alarms is not None and alarms.states else None
    else:
        plots = dict(plots)
        timeline = plots.pop("alarm timeline", None)
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>gearwatch report: {html.escape(config.id)}</title>",
        "<style>body{font-family:system-ui,sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #ccc;padding:3px 8px;"
        "text-align:right;font-size:0.9em}th{background:#f3f3f3}img{max-width:100%;margin:0.5em 0}"
        ".bad{color:#a00}.ok{color:#070}code{background:#f5f5f5;padding:0 3px}</style></head><body>",
        f"<h1>gearwatch analysis — {html.escape(config.id)}</h1>",
        f"<p>{html.escape(config.description)}<br>config <code>{html.escape(config.path)}</code>, "
        f"{summary['frames']} windows of {config.analysis.window_s:g} s "
        f"({100 * config.analysis.overlap:g} % overlap)</p>",
        *executive_summary(config, analyses, df, summary, alarms),
        *trend_section(config, df),
        "<h2>Logs and data quality</h2>",
    ]
    for a in analyses:
        q = a.quality
        state = (
            "<span class='ok'>clean</span>" if q.clean and not a.report.unmapped_topics else "<span class='bad'>problems</span>"
        )
        span = duration_text(a.report.duration_s)
        if a.series is not None:
            step = a.series.get("interval_s") or {}
            every = f", one every {step['median']:g} s" if step else ""
            what = f"a snapshot series of {a.series['files_read']} files{every}, {len(a.frames)} windows"
        else:
            what = f"{len(a.frames)} windows, {q.messages} messages"
        parts.append(f"<p><code>{html.escape(a.path)}</code>: {span}, {what} — {state}</p>")
        details = quality_notes(a)
        details.extend(q.errors[:10])
        if details:
            parts.append("<ul>" + "".join(f"<li>{html.escape(d)}</li>" for d in details) + "</ul>")
    channels = summary.get("channels", {})
    if isinstance(channels, dict) and channels:
        parts.append("<h2>Indicators</h2>")
        rows = [{"channel": ch, **vals, "mesh_error_pct": _pct(vals.get("mesh_error_rel"))} for ch, vals in channels.items()]
        parts.append(
            _table(
                rows,
                [
                    ("channel", "channel", ""),
                    ("rms_mean", "RMS mean (m/s²)", ".4f"),
                    ("sd_mean", "SD mean (m/s²)", ".4f"),
                    ("peak_max", "peak max (m/s²)", ".3f"),
                    ("kurtosis_mean", "kurtosis", ".3f"),
                    ("mesh_expected_hz", "mesh expected (Hz)", ".3f"),
                    ("mesh_measured_hz", "mesh measured (Hz)", ".3f"),
                    ("mesh_error_pct", "mesh error (%)", "+.4f"),
                ],
            )
        )
        for ch in channels:
            note = rms_sd_note(summary, ch)
            if note:
                parts.append(f"<p>{html.escape(note)}</p>")
        for ch, vals in channels.items():
            if vals.get("iso20816_3_zone"):
                parts.append(
                    f"<p><b>{html.escape(ch)}</b>: RMS velocity {config.analysis.severity_band_hz[0]:g}–"
                    f"{config.analysis.severity_band_hz[1]:g} Hz median {vals['velocity_rms_mm_s_median']:.3f} mm/s, "
                    f"max {vals['velocity_rms_mm_s_max']:.3f} mm/s — ISO 20816-3 ({html.escape(vals['iso20816_3_class'])}) "
                    f"zone {vals['iso20816_3_zone']} (worst window {vals['iso20816_3_zone_worst']}); ISO 20816-9 "
                    f"class II gear unit zone {vals['iso20816_9_zone']} (worst {vals['iso20816_9_zone_worst']})</p>"
                )
            ind = vals.get("indicators")
            if isinstance(ind, dict) and ind:
                parts.append(f"<details><summary>{html.escape(ch)}: all {len(ind)} indicators</summary>")
                parts.append(
                    _table(
                        [{"name": k, **v} for k, v in ind.items()],
                        [("name", "indicator", ""), ("median", "median", ".5g"), ("max", "max", ".5g"), ("last", "last", ".5g")],
                    )
                )
                parts.append("</details>")
    steps = summary.get("temperature_steps")
    if isinstance(steps, dict):
        for ch, entry in steps.get("channels", {}).items():
            parts.append(
                f"<h3>{html.escape(ch)}: RMS and SD per {steps['step_c']:g} °C step of "
                f"{html.escape(str(steps['temperature_column']))}</h3>"
            )
            parts.append(
                _table(
                    entry["steps"],
                    [
                        ("from_c", "from °C", ".0f"),
                        ("to_c", "to °C", ".0f"),
                        ("windows", "windows", "d"),
                        ("rms", "RMS (m/s²)", ".4f"),
                        ("rms_change_pct", "ΔRMS %", "+.2f"),
                        ("sd", "SD (m/s²)", ".4f"),
                        ("sd_change_pct", "ΔSD %", "+.2f"),
                    ],
                )
            )
            fit = entry.get("fit", {})
            if fit:
                parts.append(
                    "<p>Linear fit over all windows: RMS "
                    f"{fit.get('rms_rise_per_40k_pct', float('nan')):+.2f} % per 40 K, SD "
                    f"{fit.get('sd_rise_per_40k_pct', float('nan')):+.2f} % per 40 K.</p>"
                )
    parts += alarm_section(alarms, t0_ns, timeline)
    parts.append("<h2>Plots</h2>")
    for name, png in plots.items():
        b64 = base64.b64encode(png).decode("ascii")
        parts.append(
            f"<figure><img alt='{html.escape(name)}' src='data:image/png;base64,{b64}'>"
            f"<figcaption>{html.escape(_caption(name))}</figcaption></figure>"
        )
    raw = base64.b64encode(json.dumps(summary, indent=1).encode("utf-8")).decode("ascii")
    parts.append(
        "<h2>Summary (JSON)</h2><p>Every number of this report, as <code>summary.json</code> beside it: "
        f"<a download='summary.json' href='data:application/json;base64,{raw}'>download summary.json</a></p>"
    )
    parts.append("</body></html>")
    out = Path(path)
    atomic_write(out, "\n".join(parts))
    return out
