"""Paper c's findings, reproduced as figures: ``gearwatch twin paper-c --out DIR``.

Each figure goes with a test in ``tests/test_nonlinear.py`` that asserts the same finding:

1. ``omega_sweep.png``: eps = 0.18, omega 0.2..3 up and down: 1-0-0 at low omega, tooth
   separation (1-1-0) and period doubling (2-2-0) as omega rises.
2. ``epsilon_sweep.png``: omega = 1.6, eps 0.02..0.8: grazing into 1-1-0, period doubling to
   2-2-0, chaos with separation and back-side contact (lambda_max > 0), then 1-1-1.
3. ``omega_sweep_eps0.4.png``: eps = 0.4: chaotic windows in omega where driving-side contact,
   separation and back-side contact coexist.
4. ``orbit_1-0-0.png``, ``orbit_2-2-0.png``, ``orbit_chaos.png``: phase portraits and the
   Gamma_n, Gamma_p, Gamma_k Poincare sections of the three kinds of motion.
"""

from __future__ import annotations

import numpy as np

from .nonlinear import bifurcation_diagram, example_differential_bevel, simulate
from .nonlinear_plots import plot_bifurcation, plot_orbit

__all__ = ["paper_c_figures"]


def paper_c_figures(*, n_values: int = 200, steps_per_period: int = 128) -> dict[str, bytes]:
    """The figures listed in the module docstring, as PNG bytes by file name."""
    figures: dict[str, bytes] = {}
    m = example_differential_bevel()
    b = bifurcation_diagram(
        m, "omega", np.linspace(0.2, 3.0, n_values), directions=("up", "down"), lyapunov=True, steps_per_period=steps_per_period
    )
    figures["omega_sweep.png"] = plot_bifurcation(b, title="Paper c, ε = 0.18: 1-0-0 at low ω, then 1-1-0 and 2-2-0 (separation)")
    b = bifurcation_diagram(
        example_differential_bevel(omega=1.6),
        "epsilon",
        np.linspace(0.02, 0.8, n_values),
        directions=("up", "down"),
        lyapunov=True,
        steps_per_period=steps_per_period,
    )
    figures["epsilon_sweep.png"] = plot_bifurcation(
        b, title="Paper c, ω = 1.6: grazing, period doubling, chaos with back-side contact"
    )
    b = bifurcation_diagram(
        example_differential_bevel(epsilon=0.4),
        "omega",
        np.linspace(0.2, 3.0, n_values),
        directions=("up", "down"),
        lyapunov=True,
        steps_per_period=steps_per_period,
    )
    figures["omega_sweep_eps0.4.png"] = plot_bifurcation(
        b, title="ε = 0.4: chaotic windows with contact, separation and back-side contact"
    )
    for name, kw in (
        ("orbit_1-0-0", {"omega": 0.5}),
        ("orbit_2-2-0", {"omega": 2.2}),
        ("orbit_chaos", {"omega": 2.4, "epsilon": 0.4}),
    ):
        orbit = simulate(
            example_differential_bevel(**kw), n_record=300, steps_per_period=steps_per_period, n_lyapunov=1, trajectory_stride=2
        )
        figures[f"{name}.png"] = plot_orbit(orbit)
    return figures
