"""PNG plots of the nonlinear twin: bifurcation diagrams, Poincare maps and phase portraits."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .nonlinear import Bifurcation, Orbit
from .plots import figure, png

__all__ = ["plot_bifurcation", "plot_orbit"]

_DIRECTION_COLOURS = {"up": "tab:blue", "down": "tab:orange"}
_STATE_COLOURS = {"contact": "tab:green", "separation": "tab:orange", "back": "tab:red"}


def _figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Any, Any]:
    return figure(nrows, ncols, size, layout="constrained")


def plot_bifurcation(b: Bifurcation, *, backlash: float | None = 1.0, title: str | None = None) -> bytes:
    """The time-section points against the swept parameter, with the largest Lyapunov exponent below.

    Each direction of the sweep has its colour (hysteresis shows as two branches); +-D are
    marked, so points above +D are driving-side contact, below -D back-side contact.
    """
    has_lyap = bool(np.any(np.isfinite(b.lyapunov_max)))
    fig, axes = _figure(2 if has_lyap else 1, 1, (9.0, 6.5 if has_lyap else 4.5))
    ax = axes[0, 0]
    for d, direction in enumerate(b.directions):
        x = np.repeat(b.values, b.points.shape[2])
        ax.plot(
            x,
            b.points[d].ravel(),
            ".",
            ms=2.6 if direction == "up" else 1.2,
            color=_DIRECTION_COLOURS.get(direction, "k"),
            alpha=0.7,
            label=f"sweep {direction}",
        )
    if backlash is not None and b.coordinate in (0, 6):
        for y, name in ((backlash, "+D: driving-side contact above"), (-backlash, "-D: back-side contact below")):
            ax.axhline(y, color="0.5", lw=0.8, ls="--")
            ax.annotate(
                name,
                xy=(1.0, y),
                xycoords=("axes fraction", "data"),
                xytext=(-4, 2),
                textcoords="offset points",
                ha="right",
                va="bottom",
                fontsize=8,
                color="0.35",
            )
    ax.legend(loc="best", fontsize=8, markerscale=4)
    ax.set_xlabel(_param_label(b.param))
    ax.set_ylabel("x_n at t = 2πk/ω  (Poincaré section Γ_n)" if b.coordinate in (0, 6) else f"state {b.coordinate}")
    ax.set_title(title or f"Bifurcation diagram against {b.param}")
    if has_lyap:
        ax2 = axes[1, 0]
        for d, direction in enumerate(b.directions):
            ax2.plot(
                b.values,
                b.lyapunov_max[d],
                ".-",
                ms=3,
                lw=0.8,
                color=_DIRECTION_COLOURS.get(direction, "k"),
                label=f"sweep {direction}",
            )
        ax2.axhline(0.0, color="0.3", lw=0.8)
        ax2.set_xlabel(_param_label(b.param))
        ax2.set_ylabel("largest Lyapunov exponent λ_max")
        ax2.legend(loc="best", fontsize=8)
        ax2.set_title("λ_max > 0: chaos")
    return png(fig)


def _param_label(param: str) -> str:
    return {"omega": "mesh frequency ω (dimensionless)", "epsilon": "transmission error ε (dimensionless)"}.get(param, param)


def plot_orbit(orbit: Orbit, *, title: str | None = None) -> bytes:
    """Phase portrait of the mesh coordinate with the three Poincare sections and a time history."""
    sys = orbit.system
    i = orbit.mesh_coordinate
    n = sys.dimension // 2
    gap = float(sys.switches()[1][-1]) if sys.switches()[1].size else math.nan
    cls = orbit.classify()
    fig, axes = _figure(2, 2, (10.0, 8.0))
    ax = axes[0, 0]
    if orbit.trajectory.size:
        x, v = orbit.trajectory[:, 1 + i], orbit.trajectory[:, 1 + i + n]
        ax.plot(x, v, lw=0.4, color="0.4")
    ax.plot(orbit.strobe[:, i], orbit.strobe[:, i + n], "o", ms=3, color="tab:blue", label="Γ_n (time section)")
    for g in (gap, -gap):
        ax.axvline(g, color="0.5", ls="--", lw=0.8)
    ax.set_xlabel("x_n")
    ax.set_ylabel("x_n'")
    ax.set_title("Phase portrait")
    ax.legend(loc="best", fontsize=8)

    ax = axes[0, 1]
    ax.plot(orbit.strobe[:, i], orbit.strobe[:, i + n], ".", ms=4, color="tab:blue")
    ax.set_xlabel("x_n")
    ax.set_ylabel("x_n'")
    ax.set_title(f"Γ_n: {orbit.strobe.shape[0]} periods")

    ax = axes[1, 0]
    period = sys.period
    for (a, b), name, colour in (
        ((1, 0), "Γ_p: driving-side contact lost (x_n = +D)", "tab:orange"),
        ((0, -1), "Γ_k: back-side contact begins (x_n = -D)", "tab:red"),
    ):
        rows = orbit.mesh_transitions(a, b)
        phase = np.mod(rows[:, 0], period) / period * 2 * math.pi
        ax.plot(phase, rows[:, 4 + i + n], ".", ms=4, color=colour, label=f"{name} ({len(phase)})")
    ax.set_xlabel("mesh phase ωt mod 2π at the switch")
    ax.set_ylabel("x_n' at the switch")
    ax.set_xlim(0, 2 * math.pi)
    ax.set_title("Meshing-state sections")
    ax.legend(loc="best", fontsize=7)

    ax = axes[1, 1]
    if orbit.trajectory.size:
        t = orbit.trajectory[:, 0]
        keep = t <= t[0] + min(8, orbit.strobe.shape[0]) * period
        ax.plot((t[keep] - t[0]) / period, orbit.trajectory[keep, 1 + i], lw=0.8, color="tab:blue")
    for g in (gap, -gap):
        ax.axhline(g, color="0.5", ls="--", lw=0.8)
    ax.set_xlabel("t / (2π/ω)  (forcing periods)")
    ax.set_ylabel("x_n")
    ax.set_title("Time history (±D dashed)")
    lam = f", λ_max = {orbit.lyapunov[0]:+.4f}" if orbit.lyapunov.size else ""
    fig.suptitle(
        title
        or f"{type(sys).__name__}: motion {cls.label} "
        f"(separations/period {cls.separations_per_period:.2f}, back contacts/period "
        f"{cls.back_contacts_per_period:.2f}{lam})",
        fontsize=10,
    )
    return png(fig)
