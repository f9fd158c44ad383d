"""The report's diagnosis parts: the executive summary in words, the figures of each diagnosis
(envelope spectrum with the defect lines, order spectrum with the sidebands, TSA residual per
shaft) and the trend across the logs of a campaign."""

from __future__ import annotations

import html
import math
import os
from typing import Any

import numpy as np
import pandas as pd

from features.settings import BEARING_DEFECT_NAMES
from twin.plots import figure, fixed_layout
from twin.plots import png as png_bytes

from ..alarms.session import AlarmRun
from ..config import GearboxConfig
from ..offline.summary import LogAnalysis, duration_text, twin_words

__all__ = ["diagnosis_figure_jobs", "executive_summary", "rms_sd_note", "trend_section"]


def _best_views(analyses: list[LogAnalysis], ch: str) -> tuple[tuple[Any, str] | None, dict[str, tuple[Any, str]]]:
    """Over all logs: the envelope view with the strongest bearing evidence and, per shaft, the TSA
    view with the highest FM4, each with its log's name."""
    env: tuple[Any, str] | None = None
    tsa: dict[str, tuple[Any, str]] = {}
    for a in analyses:
        got = a.views.get(ch)
        if not got:
            continue
        e, shafts = got
        name = os.path.basename(a.path)
        if e is not None and (env is None or e.score_db > env[0].score_db):
            env = (e, name)
        for shaft, v in shafts.items():
            if shaft not in tsa or v.fm4 > tsa[shaft][0].fm4:
                tsa[shaft] = (v, name)
    return env, tsa


def diagnosis_figure_jobs(
    config: GearboxConfig, analyses: list[LogAnalysis], t0_ns: int
) -> list[tuple[str, Any, tuple[Any, ...]]]:
    """The diagnosis figures of each accelerometer as figure jobs (:func:`monitor.report.html.figure_jobs`)."""
    jobs: list[tuple[str, Any, tuple[Any, ...]]] = []
    measured = config.feature_settings.measured_shaft
    for s in config.sensors_of("accelerometer"):
        env, tsa = _best_views(analyses, s.name)
        if env is not None:
            jobs.append((f"{s.name}-envelope", _envelope_plot, (env[0], env[1], s.name, t0_ns)))
        if measured in tsa:
            view, log = tsa[measured]
            orders = config.analysis.sideband_orders
            jobs.append((f"{s.name}-order-spectrum", _order_spectrum_plot, (view, log, s.name, measured, orders, t0_ns)))
        if tsa:
            jobs.append((f"{s.name}-tsa-residual", _tsa_residual_plot, (tsa, s.name, t0_ns)))
    return jobs


def _at(start_ns: int, t0_ns: int) -> str:
    return f"{(start_ns - t0_ns) / 1e9:.1f} s"


def _envelope_plot(view: Any, log: str, ch: str, t0_ns: int) -> bytes:
    """The envelope spectrum of the window with the strongest bearing evidence, each defect's three
    expected harmonics marked (its colour), the measured fundamental dotted, the verdict in the legend."""
    top_line = max((v["expected_hz"] for v in view.lines.values() if math.isfinite(v["expected_hz"])), default=100.0)
    top = min(3.6 * top_line + view.shaft_hz, len(view.amplitude) * view.df_hz)
    f = np.arange(len(view.amplitude)) * view.df_hz
    sel = (f > 0) & (f <= top)
    fig, axes = figure(1, 1, (9, 3.8))
    ax = axes[0, 0]
    ax.plot(f[sel], view.amplitude[sel], color="#333", linewidth=0.8, label="envelope spectrum")
    verdicts = ("none", "possible", "likely")
    for j, (key, v) in enumerate(view.lines.items()):
        bearing, defect = key.rsplit("_", 1)
        colour = f"C{j % 10}"
        verdict = verdicts[int(v["verdict"])] if math.isfinite(v["verdict"]) else "not rated"
        for h in range(1, 4):
            ax.axvline(h * v["expected_hz"], color=colour, linestyle="--", alpha=0.7, linewidth=1,
                       label=f"{bearing} {BEARING_DEFECT_NAMES.get(defect, defect)} {v['expected_hz']:.1f} Hz ×1–3: "
                             f"{verdict} in this window"
                       if h == 1 else None)  # fmt: skip
    ax.set_xlim(0, top)
    ax.set_xlabel("envelope frequency (Hz)")
    ax.set_ylabel("envelope amplitude (m/s²)")
    lo, hi = view.band_hz
    # two lines: one did not fit the figure ("... (strongest bearir"); the log's own verdict, over all its
    # windows, is the summary's -- this is the one window that shows the evidence best
    ax.set_title(f"{ch}: envelope of the {lo:.0f}–{hi:.0f} Hz band, the window with the strongest bearing evidence\n"
                 f"at {_at(view.start_ns, t0_ns)} of {log} (the log's verdict over all windows: the summary)",
                 fontsize=10)  # fmt: skip
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    fixed_layout(fig, top=0.6)  # the title's two lines
    return png_bytes(fig, tight=False)


def _order_spectrum_plot(view: Any, log: str, ch: str, shaft: str, orders: int, t0_ns: int) -> bytes:
    """The measured shaft's TSA on its order axis, up to half an order past the last mesh harmonic
    shown; mesh orders and their shaft-order sidebands (1..orders) marked."""
    tsa = view.signals.tsa
    m = len(tsa)
    amp = np.abs(np.fft.rfft(tsa - tsa.mean())) * 2.0 / m
    z = view.teeth
    top = min(3.5 * z, len(amp) - 1)
    k = np.arange(len(amp))
    sel = (k >= 1) & (k <= top)
    fig, axes = figure(1, 1, (9, 3.8))
    ax = axes[0, 0]
    ax.semilogy(k[sel], amp[sel] + 1e-12, color="#333", linewidth=0.8, marker=".", markersize=2, label="TSA order spectrum")
    for h in range(1, int(top // z) + 1):
        ax.axvline(h * z, color="C3", alpha=0.8, linewidth=1.2, label="mesh orders" if h == 1 else None)
        for n in range(1, orders + 1):
            for side in (-1, 1):
                ax.axvline(h * z + side * n, color="C1", alpha=0.5, linestyle=":", linewidth=1,
                           label=f"sidebands ±1–{orders} orders" if h == 1 and n == 1 and side == -1 else None)  # fmt: skip
    ax.set_xlim(0, top)
    lo = float(np.percentile(amp[sel], 5)) if sel.any() else 1e-6
    ax.set_ylim(max(lo / 3, 1e-9), None)
    ax.set_xlabel(f"order of the {shaft} shaft ({view.shaft_hz:.2f} Hz; mesh = order {z})")
    ax.set_ylabel("amplitude (m/s²)")
    ax.set_title(f"{ch}: order spectrum of the {shaft} TSA, the window with the highest FM4 ({view.fm4:.2f})\n"
                 f"at {_at(view.start_ns, t0_ns)} of {log}", fontsize=10)  # fmt: skip
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3, which="both")
    fixed_layout(fig, top=0.6)
    return png_bytes(fig, tight=False)


def _tsa_residual_plot(views: dict[str, tuple[Any, str]], ch: str, t0_ns: int) -> bytes:
    """Per shaft, the residual of its TSA over one revolution (the window with its highest FM4),
    tooth pitches as the grid: a localized fault shows as an event on one tooth."""
    shafts = list(views)
    fig, axes = figure(len(shafts), 1, (9, 2.8 * len(shafts)))
    for ax, shaft in zip(axes[:, 0], shafts, strict=True):
        view, log = views[shaft]
        r = view.signals.residual
        angle = np.arange(len(r)) * 360.0 / len(r)
        ax.plot(angle, r, color="C0", linewidth=0.9, label="residual")
        ax.plot(angle, view.signals.difference, color="C1", linewidth=0.6, alpha=0.7, label="difference")
        for tooth in range(view.teeth + 1):
            ax.axvline(tooth * 360.0 / view.teeth, color="#bbb", linewidth=0.5, zorder=0)
        ax.set_xlim(0, 360)
        ax.set_ylabel("m/s²")
        # two lines: on the demo's log name one ran past the figure (tests/test_report_figures.py)
        ax.set_title(f"{ch}: {shaft} shaft ({view.teeth} teeth, grid = one tooth), TSA residual, FM4 {view.fm4:.2f}\n"
                     f"the window at {_at(view.start_ns, t0_ns)} of {log}", fontsize=10)  # fmt: skip
        ax.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("shaft angle (°)")
    fixed_layout(fig, top=0.6, hspace=0.85)  # each panel's two-line title over the tick labels above
    return png_bytes(fig, tight=False)


def rms_sd_note(summary: dict[str, Any], ch: str) -> str | None:
    """Why the RMS and SD lines lie on each other, where they do."""
    c = summary.get("channels", {}).get(ch, {})
    rms, sd = c.get("rms_mean"), c.get("sd_mean")
    if not (isinstance(rms, float) and isinstance(sd, float) and rms > 0):
        return None
    if abs(rms - sd) <= 1e-3 * rms:
        return (f"{ch}: RMS and SD coincide (within {100 * abs(rms - sd) / rms:.2g} %): RMS² = SD² + mean², and the "
                "accelerometer signal has no mean (an AC-coupled channel), so the two are the same number.")  # fmt: skip
    return None


def _words_gear(shaft: str, g: dict[str, Any]) -> str:
    med = g.get("medians", {})
    n = sum(g.get("windows", {}).values())
    worst = g["verdict"]
    count = g.get("windows", {}).get(worst, 0) if worst != "none" else g.get("windows", {}).get("none", 0)
    fm4 = med.get("fm4")
    growth = med.get("residual_rms_rel")
    ev = f"FM4 median {fm4:.2f} (3 is healthy)" if isinstance(fm4, float) else "no FM4"
    if isinstance(growth, float):
        ev += f", residual at {growth:.2f}× its baseline"
    return f"{shaft} shaft: <b>{html.escape(worst)}</b> — {ev}; {count} of {n} windows say so"


def executive_summary(
    config: GearboxConfig, analyses: list[LogAnalysis], df: pd.DataFrame, summary: dict[str, Any], alarms: AlarmRun | None
) -> list[str]:
    """The report's first section: what was analyzed, at what operating point, the verdicts, the
    alarms and the data quality, in sentences."""
    items = []
    total_s = sum(a.report.duration_s for a in analyses)
    items.append(f"<b>{len(analyses)} log(s)</b>, {duration_text(total_s)} of data, {summary.get('frames', 0)} analysis "
                 f"windows of {config.analysis.window_s:g} s.")  # fmt: skip
    op = []
    if "speed_rpm" in df and df["speed_rpm"].notna().any():
        sp = df["speed_rpm"]
        op.append(f"pinion speed {sp.median():.0f} rpm (range {sp.min():.0f}–{sp.max():.0f})")
    for s in config.sensors.values():
        col = {"torque": f"{s.name}_nm", "temperature": f"{s.name}_c"}.get(s.kind)
        if col and col in df and df[col].notna().any():
            unit = "N·m" if s.kind == "torque" else "°C"
            op.append(f"{s.name.replace('_', ' ')} {df[col].min():.1f}–{df[col].max():.1f} {unit}")
    if op:
        items.append("Operating point: " + "; ".join(op) + ".")
    for ch, c in summary.get("channels", {}).items():
        verdicts = []
        for shaft, g in c.get("gears", {}).items():
            verdicts.append(_words_gear(shaft, g))
        for b, entry in c.get("bearings", {}).items():
            if b == "envelope_band":
                continue
            named = [
                f"{BEARING_DEFECT_NAMES.get(k, k)}: <b>{d['verdict']}</b>"
                for k, d in entry["defects"].items()
                if d["verdict"] != "none"
            ]
            said = ", ".join(named) if named else "<b>no defect</b> in the envelope"
            if not entry.get("windows_judged", 1):
                said = f"not judged ({html.escape(entry['why'])})"
            verdicts.append(f"bearing {html.escape(b)}: " + said)
        if c.get("iso20816_3_zone"):
            verdicts.append(f"ISO 20816-3 zone <b>{c['iso20816_3_zone']}</b> (RMS velocity median "
                            f"{c['velocity_rms_mm_s_median']:.2f} mm/s)")  # fmt: skip
        if verdicts:
            items.append(f"<b>{html.escape(ch)}</b>: " + "; ".join(verdicts) + ".")
    base = summary.get("gear_baseline", {})
    if base.get("source") == "baseline logs":
        items.append(f"Gear baseline: the healthy runs {', '.join(html.escape(os.path.basename(x)) for x in base['logs'])}.")
    elif base:
        items.append(f"Gear baseline: each log's first {base.get('records')} windows (no --baseline given).")
    scuff = summary.get("scuffing", {})
    if isinstance(scuff, dict) and isinstance(scuff.get("min_safety"), float):
        by = scuff.get("windows_by_risk", {})
        worst = next((k for k in ("critical", "high", "elevated", "low") if by.get(k)), "low")
        items.append(f"Scuffing: lowest safety S_B {scuff['min_safety']:.2f} at {scuff['min_safety_time_s']:.1f} s, worst risk "
                     f"<b>{worst}</b> (contact temperature up to {scuff['max_contact_temp_c']:.0f} °C against "
                     f"{scuff['scuffing_temp_c']:.0f} °C).")  # fmt: skip
        worst_why = scuff.get("reasons", {}).get(worst)
        if worst_why:
            items.append(f"Scuffing risk <b>{worst}</b>: {html.escape(worst_why)}; bulk temperature "
                         f"{html.escape(scuff['bulk_temperature'])}. The risk comes from S_B alone.")  # fmt: skip
        forecast = scuff.get("forecast", {})
        if forecast.get("words"):
            items.append(f"Scuffing forecast: {html.escape(forecast['words'])}.")
    elif isinstance(scuff, dict) and scuff.get("why"):
        items.append(f"Scuffing: not rated ({html.escape(str(scuff['why']))}).")
    life = summary.get("life", {})
    if isinstance(life, dict) and life.get("words"):
        items.append(f"Remaining useful life: {html.escape(life['words'])}.")
    twin = twin_words(summary.get("twin"))
    if twin:
        items.append(html.escape(twin[0].upper() + twin[1:]) + ".")
    if alarms is not None and alarms.states:
        r = alarms.raised_counts()
        items.append(f"Alarms: <b>{r['alert']}</b> raised at alert or worse, <b>{r['danger']}</b> at danger, over "
                     f"{len(alarms.states)} rules.")  # fmt: skip
    else:
        items.append("Alarms: the config has no alarm rules.")
    bad = [a for a in analyses if not a.quality.clean or a.report.unmapped_topics or a.report.silent_sensors]
    problems = f"<b>{len(bad)} log(s) with problems</b> (below, under Logs and data quality)."
    items.append("Data quality: " + ("every log read clean." if not bad else problems))
    for w in summary.get("warnings", []):
        items.append(f"<span class='bad'>Warning: {html.escape(str(w))}</span>")
    return ["<section id='summary'><h2>Summary</h2><ul>", *(f"<li>{i}</li>" for i in items), "</ul></section>"]


def trend_section(config: GearboxConfig, df: pd.DataFrame) -> list[str]:
    """One row per log (in time order) of the campaign's key indicators: the trend a person reads
    across runs. Nothing for a single log."""
    if "log" not in df or df["log"].nunique() < 2:
        return []
    fs = config.feature_settings
    accels = [s.name for s in config.sensors_of("accelerometer")]
    cols: list[tuple[str, str, str]] = [("time_s", "start (s)", ".1f"), ("windows", "windows", "d")]
    if "speed_rpm" in df:
        cols.append(("speed_rpm", "speed (rpm)", ".0f"))
    for ch in accels:
        cols += [(f"{ch}.rms", f"{ch} RMS (m/s²)", ".4f"), (f"{ch}.kurtosis", f"{ch} kurtosis", ".2f")]
        for shaft, teeth, _ in fs.shafts():
            if teeth and f"{ch}.{shaft}_fm4" in df:
                cols += [(f"{ch}.{shaft}_fm4", f"{shaft} FM4", ".2f"), (f"{ch}.{shaft}_na4_star", f"{shaft} NA4*", ".2f"),
                         (f"{ch}.{shaft}_verdict", f"{shaft} faulty windows", "")]  # fmt: skip
    rows = []
    for log, g in sorted(df.groupby("log"), key=lambda kv: float(kv[1]["time_s"].min())):
        row: dict[str, str] = {"log": html.escape(str(log))}
        for key, _, fmt in cols:
            if key == "windows":
                row[key] = str(len(g))
            elif key.endswith("_verdict"):
                rated = g[key].to_numpy(dtype=float)
                row[key] = f"{int(np.count_nonzero(rated > 0))} of {int(np.isfinite(rated).sum())}"
            elif key == "time_s":
                row[key] = format(float(g[key].min()), fmt)
            elif key in g:
                v = float(g[key].median())
                row[key] = format(v, fmt) if math.isfinite(v) else ""
        rows.append(row)
    head = "<th>log</th>" + "".join(f"<th>{html.escape(t)}</th>" for _, t, _ in cols)
    body = "".join(
        "<tr><td style='text-align:left'>"
        + r["log"]
        + "</td>"
        + "".join(f"<td>{r.get(k, '')}</td>" for k, _, _ in cols)
        + "</tr>"
        for r in rows
    )
    return ["<section id='trend'><h2>Trend across the logs</h2><p>Medians per log, in time order.</p>",
            f"<table><tr>{head}</tr>{body}</table></section>"]  # fmt: skip
