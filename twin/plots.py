"""Figures of the twin's studies as PNG bytes (the caller writes them where it wants).

matplotlib's object API (``matplotlib.figure.Figure``) is used directly: no pyplot state, no
backend switch at import, nothing imported until a figure is drawn.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np

__all__ = ["campbell_png", "figure", "fixed_layout", "png", "response_png", "subplots", "sweep_png", "thermal_png"]


def figure(nrows: int, ncols: int, size: tuple[float, float], **kwargs: Any) -> tuple[Any, Any]:
    """A new figure and its (nrows, ncols) array of axes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, **kwargs)
    axes = subplots(fig, nrows, ncols, squeeze=False)
    return fig, axes


def subplots(fig: Any, nrows: int = 1, ncols: int = 1, **kwargs: Any) -> Any:
    """`fig`'s grid of axes (``Figure.subplots``'s keywords) with their titles at a fixed height,
    the title's pad above the axes. By default matplotlib moves each title clear of top tick labels
    at every draw, a search through every axes' ticks that was a quarter of a many-panel figure's
    time (measured on the report's); no figure here has tick labels on top."""
    import matplotlib

    with matplotlib.rc_context({"axes.titley": 1.0}):  # read when an axes is made
        return fig.subplots(nrows, ncols, **kwargs)


def fixed_layout(
    fig: Any,
    *,
    left: float = 0.8,
    right: float = 0.25,
    top: float = 0.4,
    bottom: float = 0.55,
    hspace: float = 0.45,
    wspace: float = 0.8,
) -> None:
    """Place a figure's grid of axes by fixed margins and gaps, in inches (a tick label of 10 pt is
    about 0.15 in high; an axis label and its tick labels need about 0.55 in, a title line 0.25 in),
    so it is drawn once. A layout engine lays a figure out again on every draw, and ``savefig``
    draws such a figure twice (a dry run for the layout, then the picture), as it does one it crops
    (``bbox_inches="tight"``): on the report's figures that was 30-60 % of their time. Save the
    figure with ``png(fig, tight=False)``; ``tests/test_report_figures.py`` checks that nothing a
    report's figure draws lies outside it or on another panel."""
    w, h = fig.get_size_inches()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    axes_h = (h - top - bottom - (rows - 1) * hspace) / rows
    axes_w = (w - left - right - (cols - 1) * wspace) / cols
    fig.subplots_adjust(left=left / w, right=1 - right / w, top=1 - top / h, bottom=bottom / h,
                        hspace=hspace / axes_h, wspace=wspace / axes_w)  # fmt: skip


def png(fig: Any, *, dpi: int = 110, tight: bool | None = None) -> bytes:
    """The figure as PNG bytes, cropped to what it draws (``bbox_inches="tight"``) unless `tight` is
    False or, with `tight` None, a layout engine already placed everything: cropping draws the
    figure twice (a third of a many-axes figure's time, measured)."""
    if tight is None:
        tight = fig.get_layout_engine() is None
    buf = io.BytesIO()
    # zlib level 1, not PIL's 6: a report's ten figures encode in about 30 % less time (measured
    # 0.30 -> 0.22 s for a spectrogram figure) for files about 14 % larger
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None, pil_kwargs={"compress_level": 1})
    return buf.getvalue()


def response_png(study: Any, title: str) -> bytes:
    """Mesh force, DTE and the housing acceleration spectrum of a :class:`twin.studies.ResponseStudy`."""
    from .studies import housing_spectrum

    r, mesh_hz = study.response, study.mesh_hz
    fig, axes = figure(3, 1, (9, 8), layout="constrained")
    ax_f, ax_d, ax_s = axes[:, 0]
    t_ms = (r.time_s - r.time_s[0]) * 1e3
    keep = np.ones(len(t_ms), dtype=bool)
    shocks = study.report.get("meshing_shocks")
    if shocks and mesh_hz:
        # three mesh periods, so the shape within one is readable, with the contact's events marked
        keep = t_ms <= 3e3 / mesh_hz
        u0 = mesh_hz * float(r.time_s[0])
        for e, colour in zip(shocks["events"], ("C2", "C2", "C3", "C3"), strict=True):
            for k in range(-1, 4):
                t_e = (k + e["phase"] - (u0 % 1.0)) / mesh_hz * 1e3
                if 0 <= t_e <= 3e3 / mesh_hz:
                    for ax in (ax_f, ax_d):
                        ax.axvline(t_e, color=colour, alpha=0.5, linestyle="--" if "toe" in e["event"] else ":")
        ax_f.set_title("green: a tooth pair enters the zone of action (dashed: toe, dotted: heel); red: it leaves", fontsize=9)
    ax_f.plot(t_ms[keep], r.mesh_force_n[keep], color="C0", linewidth=1.0)
    ax_f.set_ylabel("mesh force (N)")
    ax_d.plot(t_ms[keep], r.dte_m[keep] * 1e6, color="C1", linewidth=1.0)
    ax_d.set_ylabel("DTE (µm)")
    ax_d.set_xlabel("time (ms)")
    f, amp = housing_spectrum(study)
    floor = float(np.max(amp)) * 1e-6 if len(amp) and np.max(amp) > 0 else 1e-12
    ax_s.semilogy(f, np.maximum(amp, floor), color="C2", linewidth=0.8)
    ax_s.set_ylim(bottom=floor)
    if mesh_hz:
        for k in range(1, 6):
            ax_s.axvline(k * mesh_hz, color="C3", alpha=0.4, linestyle=":")
        ax_s.set_xlim(0, min(f[-1], 6.5 * mesh_hz))
    else:  # a run-up: up to where 99.9 % of the spectrum's power lies, and a fifth more
        power = np.cumsum(amp * amp)
        edge = float(f[min(int(np.searchsorted(power, 0.999 * power[-1])), len(f) - 1)]) if power[-1] > 0 else float(f[-1])
        ax_s.set_xlim(0, min(float(f[-1]), 1.2 * edge))
    ax_s.set_xlabel("frequency (Hz)")
    ax_s.set_ylabel("housing accel. (m/s²)")
    fig.suptitle(title)
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3, which="both")
    return png(fig)


def sweep_png(report: dict[str, Any], title: str) -> bytes:
    """Kv over speed with the mesh mode's critical speeds dotted."""
    speeds, kv = np.asarray(report["speeds_rpm"]), np.asarray(report["kv"])
    fig, axes = figure(1, 1, (9, 4))
    ax = axes[0, 0]
    ax.plot(speeds, kv, color="C0", marker=".", linewidth=1, label="twin: max dynamic / static mesh force")
    if "iso10300_kv" in report:
        fpt = report.get("iso10300_pitch_deviation_um")
        label = "ISO 10300-1 Method B K_v" + (f" (f_pt {fpt:g} µm)" if fpt is not None else "")
        ax.plot(speeds, report["iso10300_kv"], color="C2", linewidth=1.5, label=label)
        ax.legend(loc="upper left", fontsize=9)
    for k, rpm in report["critical_rpm"].items():
        if speeds[0] <= rpm <= speeds[-1]:
            ax.axvline(rpm, color="C3", alpha=0.5, linestyle=":")
            ax.text(rpm, ax.get_ylim()[1], f"{k}×", color="C3", ha="center", va="bottom", fontsize=8)
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("dynamic factor Kv")
    ax.set_title(f"{title}; dotted: k × mesh = mesh mode {report['mesh_mode_hz']:.0f} Hz", pad=14)
    ax.grid(alpha=0.3)
    return png(fig)


def campbell_png(
    freqs_hz: np.ndarray,
    energy: np.ndarray,
    *,
    pinion_teeth: int,
    speed_range_rpm: tuple[float, float],
    n_harmonics: int,
    title: str,
) -> bytes:
    """Campbell diagram: mesh harmonics against pinion speed over the modes, up to the mesh mode; the
    crossings of a harmonic with a mode holding mesh strain energy (critical speeds) are marked."""
    lo, hi = speed_range_rpm
    rpm = np.linspace(lo, hi, 200)
    fig, axes = figure(1, 1, (8, 5))
    ax = axes[0, 0]
    top = 0.0
    for k in range(1, n_harmonics + 1):
        f = k * pinion_teeth * rpm / 60.0
        top = max(top, float(f[-1]))
        ax.plot(rpm, f, color="C0", linewidth=1)
        ax.text(rpm[-1], f[-1], f" {k}x", va="center", fontsize=8, color="C0")
    # up to the mesh mode (the mode with most of its strain energy in the mesh) even when the
    # harmonics stay below it, so the mode that matters is always on the plot
    mesh_mode = float(freqs_hz[int(np.argmax(energy))]) if len(energy) else 0.0
    ceiling = max(1.3 * top, 1.1 * mesh_mode)
    labelled: list[float] = []
    for f, e in zip(freqs_hz, energy, strict=True):
        if 0 < f < ceiling:
            ax.axhline(f, color="C3" if e > 0.5 else "0.6", linewidth=2 if e > 0.5 else 0.8, alpha=0.8)
            if all(abs(f - g) > 0.04 * ceiling for g in labelled):  # repeated (symmetric) modes labelled once
                ax.text(rpm[0], f, f"{f:.0f} Hz ({e:.0%} mesh)", va="bottom", fontsize=7)
                labelled.append(float(f))
            if e >= 0.01:  # the crossings with the mesh harmonics: critical speeds, marked
                for k in range(1, n_harmonics + 1):
                    n_crit = 60.0 * f / (k * pinion_teeth)
                    if lo <= n_crit <= hi:
                        ax.plot(n_crit, f, "o", color="C3" if e > 0.5 else "0.3", markersize=5)
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_ylim(0, ceiling)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return png(fig)


def thermal_png(report: dict[str, Any], *, title: str) -> bytes:
    """``twin thermal``'s report: the RMS rise against the pinion torque beside paper b's RMS and SD
    rises, and the mesh mode cold and hot (the light load's softer mesh sits lower)."""
    rows = report["rows"]
    tq = np.array([r["pinion_torque_nm"] for r in rows])
    fig, axes = figure(1, 2, (10, 4), layout="constrained")
    ax, ax_m = axes[0]
    same = all(abs(r["rms_rise"] - r["sd_rise"]) < 1e-9 for r in rows)
    ax.plot(
        tq, [100 * r["rms_rise"] for r in rows], "o-", color="C0", label="twin, RMS = SD (AC-coupled)" if same else "twin, RMS"
    )
    if not same:
        ax.plot(tq, [100 * r["sd_rise"] for r in rows], "o--", color="C2", label="twin, SD")
    for key, marker, colour, name in (
        ("paper_b_rms_rise", "s", "C3", "paper b, RMS"),
        ("paper_b_sd_rise", "^", "C1", "paper b, SD"),
    ):
        have = [(t, 100 * r[key]) for t, r in zip(tq, rows, strict=True) if r.get(key) is not None]
        if have:
            ax.plot(*zip(*have, strict=True), marker, color=colour, linestyle="none", label=name)
    ax.set_xlabel("pinion torque (N·m)")
    ax.set_ylabel(f"rise {report['oil_temp_c'][0]:g} → {report['oil_temp_c'][1]:g} °C oil (%)")
    ax.set_ylim(bottom=min(0.0, 1.2 * min(100 * r["rms_rise"] for r in rows)))
    ax.legend(fontsize=8)
    p = report["thermal_path"]
    fit = report.get("fit")
    fitted = f", fitted to a ratio of {fit['target_ratio']:g}" if fit else ""
    coupling = "" if report.get("model") == "geometry" else f"E_t {p['e_t']:.3g}, "  # the geometry has no E_t
    ax.set_title(f"{title}: {coupling}film damping share {p['film_damping_share']:.2g}{fitted}", fontsize=9)
    ax_m.plot(tq, [r["mesh_mode_cold_hz"] for r in rows], "o-", color="C0", label="cold")
    ax_m.plot(tq, [r["mesh_mode_hot_hz"] for r in rows], "o--", color="C3", label="hot")
    ax_m.set_xlabel("pinion torque (N·m)")
    ax_m.set_ylabel("mesh mode (Hz)")
    ax_m.set_title(f"mesh damping ratio {rows[0]['mesh_damping_cold']:.3g} → {rows[0]['mesh_damping_hot']:.3g}", fontsize=9)
    ax_m.legend(fontsize=8)
    return png(fig)
