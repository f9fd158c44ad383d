"""The alarms in the HTML report: a timeline over each rule's input, and the event table.

Per rule, the input against time with its limits drawn (fixed, per class or learned: the limits
each window was evaluated against), the windows in alert and danger shaded, and a marker at each
raise, escalation and clear. Under it, one strip per rule with the ISA-18.2 state over time.
"""

from __future__ import annotations

import html
import math
from typing import Any

import numpy as np

from twin.plots import png as png_bytes
from twin.plots import subplots

from ..alarms.session import AlarmRun

__all__ = ["alarm_section", "alarm_timeline_png", "time_unit"]

_LEVEL_COLORS = {1: "#f0b400", 2: "#d62728"}
_MARKERS = {"raise": ("^", "#d62728"), "escalate": ("^", "#8b0000"), "clear": ("v", "#2ca02c"), "deescalate": ("v", "#f0b400")}


def alarm_timeline_png(run: AlarmRun, t0_ns: int) -> bytes | None:
    """The alarm timeline (None without a rule that had values)."""
    from matplotlib.figure import Figure

    shown = [(name, tr) for name, tr in run.trace.items() if np.any(np.isfinite(tr[1]))]
    if not shown:
        return None
    height = 1.0 + 2.1 * len(shown)
    fig = Figure(figsize=(9, height))
    axes = subplots(fig, len(shown), 1, sharex=True, squeeze=False)[:, 0]
    # fixed margins, drawn once: a layout engine and cropping took 50 % of this figure's time
    # (0.71 against 0.36 s for 8 rules over 7600 windows, measured); tick labels fit 0.8 in
    fig.subplots_adjust(left=0.11, right=0.98, top=1 - 0.35 / height, bottom=0.55 / height, hspace=0.35)
    by_alarm: dict[str, list[Any]] = {}
    for e in run.events:
        by_alarm.setdefault(e.alarm, []).append(e)
    last = max(int(np.max(tr[0])) for _, tr in shown)
    per, t_unit = time_unit((last - t0_ns) / 1e9)
    for ax, (name, (t, values, limits, levels)) in zip(axes, shown, strict=True):
        x = (np.asarray(t) - t0_ns) / 1e9 / per
        ax.plot(x, values, color="C0", linewidth=1, label=run.states[name]["input"])
        for col, (label, style) in enumerate(
            (("alert high", "--"), ("danger high", "-"), ("alert low", "--"), ("danger low", "-"))
        ):
            lim = limits[:, col]
            if np.any(np.isfinite(lim)):
                ax.step(x, lim, where="post", color=_LEVEL_COLORS[1 + col % 2], linestyle=style, linewidth=1, label=label)
        for lv, color in _LEVEL_COLORS.items():
            active = np.abs(levels) == lv
            if np.any(active):
                ax.fill_between(
                    x, 0, 1, where=active, transform=ax.get_xaxis_transform(), color=color, alpha=0.15, step="post", linewidth=0
                )
        for e in by_alarm.get(name, []):
            marker = _MARKERS.get(e.kind)
            if marker is not None and math.isfinite(e.value):
                ax.plot(
                    (e.time_ns - t0_ns) / 1e9 / per, e.value, marker=marker[0], color=marker[1], markersize=7, linestyle="none"
                )
        state = run.states[name]
        for cname, b in (state.get("baselines") or {}).items():  # a learned limit's healthy band: where it came from
            if b.get("learned_ns") is None or b.get("median") is None:
                continue
            at = (int(b["learned_ns"]) - t0_ns) / 1e9 / per
            ax.axvspan(float(x[0]), at, color="0.85", alpha=0.5, linewidth=0, label="learning" if cname == "all" else None)
            ax.hlines(b["median"], at, float(x[-1]), colors="0.4", linestyles=":", linewidth=1,
                      label="learned median" + ("" if cname == "all" else f" ({cname})"))  # fmt: skip
        ax.set_title(f"{name}: {state['raised']} raised, now {state['state']}", fontsize=9, loc="left")
        unit = (state.get("unit") or "value").replace("^2", "²").replace("degC", "°C").replace("N*m", "N·m")
        ax.set_ylabel(unit, fontsize=8)  # the rule's input unit (per hour for a rate)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", ncols=3)
    axes[-1].set_xlabel(f"time ({t_unit})")
    return png_bytes(fig, tight=False)


def time_unit(span_s: float) -> tuple[float, str]:
    """The unit a time axis spanning `span_s` reads best in: (seconds per unit, its name). A
    bearing's life of snapshots reads in hours, a test run in seconds.

    >>> time_unit(30.0), time_unit(5140.0), time_unit(28030.0), time_unit(4e5)
    ((1.0, 's'), (60.0, 'min'), (3600.0, 'h'), (86400.0, 'd'))
    """
    for per, unit in ((86400.0, "d"), (3600.0, "h"), (60.0, "min")):
        if span_s >= 3 * per:
            return per, unit
    return 1.0, "s"


def alarm_section(run: AlarmRun | None, t0_ns: int, timeline: bytes | None) -> list[str]:
    """The report's alarm section: the table of alarms, the timeline (:func:`alarm_timeline_png`'s
    PNG, drawn by the caller), the events."""
    if run is None or not run.states:
        return ["<h2>Alarms</h2><p>The config has no alarm rules.</p>"]
    import base64

    parts = ["<h2>Alarms</h2>"]
    raised = run.raised_counts()
    parts.append(
        f"<p>{len(run.states)} rules over {run.windows} windows: {raised['alert']} alarms raised at alert or worse, "
        f"{raised['danger']} at danger; {run.floods} alarm flood(s)"
        + (
            f"; {run.already_evaluated} windows were in the store already and were not evaluated again"
            if run.already_evaluated
            else ""
        )
        + ".</p>"
    )
    bad = run.bad_actors
    if bad["top"]:
        top = ", ".join(f"{html.escape(b['alarm'])} ({b['raised']})" for b in bad["top"])
        parts.append(f"<p>Raised most often: {top} — {100 * bad['top_share']:.0f} % of all {bad['total_raised']} raises.</p>")
    rows = "".join(
        f"<tr><td style='text-align:left'>{html.escape(n)}</td><td>{html.escape(s['state'])}</td><td>{s['severity'] or '-'}</td>"
        f"<td>{s['raised']}</td><td>{s['evaluated']}</td><td style='text-align:left'>"
        f"{html.escape(', '.join(f'{k}: {v}' for k, v in s['not_evaluated'].items()))}</td></tr>"
        for n, s in run.states.items()
    )
    parts.append(
        "<table><tr><th>alarm</th><th>state</th><th>severity</th><th>raised</th><th>windows evaluated</th>"
        f"<th>windows not evaluated</th></tr>{rows}</table>"
    )
    for name, why in run.missing_inputs.items():
        parts.append(f"<p class='bad'>{html.escape(name)}: {html.escape(why)}</p>")
    if timeline is not None:
        b64 = base64.b64encode(timeline).decode("ascii")
        parts.append(
            f"<figure><img alt='alarm timeline' src='data:image/png;base64,{b64}'>"
            "<figcaption>alarm timeline</figcaption></figure>"
        )
    if run.events:
        ev = "".join(
            f"<tr><td>{(e.time_ns - t0_ns) / 1e9:.1f}</td><td style='text-align:left'>{html.escape(e.alarm or '(gearbox)')}</td>"
            f"<td>{html.escape(e.kind)}</td><td>{html.escape(e.state_after)}</td><td>{e.severity}</td>"
            f"<td>{_g(e.value)}</td><td>{_g(e.limit)}</td>"
            f"<td>{html.escape(e.op_class)}</td><td>{html.escape(e.frame)}</td></tr>"
            for e in run.events[:500]
        )
        parts.append(
            "<table><tr><th>time (s)</th><th>alarm</th><th>event</th><th>state after</th><th>severity</th><th>value</th>"
            f"<th>limit</th><th>class</th><th>frame</th></tr>{ev}</table>"
        )
    return parts


def _g(x: float) -> str:
    return f"{x:.4g}" if math.isfinite(x) else ""
