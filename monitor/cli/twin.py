"""``gearwatch twin ...``: the command group of the twin's studies."""

from __future__ import annotations

from typing import Any

from . import twin_calibrate, twin_linear, twin_nonlinear, twin_sensitivity, twin_validate

__all__ = ["register"]


def register(sub: Any) -> None:
    t = sub.add_parser(
        "twin",
        help="the gear-pair twin: 8-DOF modes, response, Kv, thermal rise; nonlinear dynamics (bifurcation, lyapunov, orbit)",
        description="Run the twin's dynamic models.",
    )
    tsub = t.add_subparsers(dest="twin_command", metavar="SUBCOMMAND")
    twin_nonlinear.register(tsub)
    twin_linear.register(tsub)
    twin_sensitivity.register(tsub)
    twin_calibrate.register(tsub)
    twin_validate.register(tsub)
