"""Paper c's nonlinear models chosen and set up by name, as the command line and configs name them:
:data:`MODELS`, parameter names as paper c writes them, a parameter sweep over a range."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields, replace
from typing import Any

import numpy as np

from .errors import TwinError
from .geometry import BevelGeometry
from .nonlinear import (
    BacklashOscillator,
    Bifurcation,
    DuffingOscillator,
    Lorenz,
    MultistateBevel,
    bifurcation_diagram,
    example_differential_bevel,
)

__all__ = ["MODELS", "SDOF_ALIASES", "bifurcation_sweep", "build_system", "parameter_name", "settings_of"]

MODELS = ("bevel", "sdof", "lorenz", "duffing")
# names a user may say for the SDOF oscillator's parameters, as paper c names the bevel's
SDOF_ALIASES = {"epsilon": "alt_force", "mean_load": "mean_force", "F": "mean_force"}


def parameter_name(model: str, name: str) -> str:
    """The model's own name of a parameter a user names as paper c does (``epsilon`` on the SDOF)."""
    return SDOF_ALIASES.get(name, name) if model == "sdof" else name


def build_system(
    model: str,
    *,
    geometry: BevelGeometry | None = None,
    contact_ratio: float | None = None,
    settings: Sequence[tuple[str, float]] = (),
) -> Any:
    """One of :data:`MODELS` with its defaults, paper c's bevel taking the line of action from
    `geometry` when given, and each (name, value) of `settings` applied.

    Raises
    ------
    TwinError
        For a model or parameter name the model does not have (the message lists the known ones).
    """
    if model not in MODELS:
        raise TwinError(f"no model {model!r}; choose one of {', '.join(MODELS)}")
    system: Any
    if model == "bevel":
        if geometry is not None:
            system = MultistateBevel.from_geometry(geometry, contact_ratio=contact_ratio or 1.353)
        else:
            system = example_differential_bevel()
    elif geometry is not None:
        raise TwinError(f"a gearbox geometry applies to the bevel model, not {model}")
    else:
        system = {"sdof": BacklashOscillator, "lorenz": Lorenz, "duffing": DuffingOscillator}[model]()
    numeric = {f.name for f in fields(system) if isinstance(getattr(system, f.name), int | float)}
    changes: dict[str, Any] = {}
    for name, value in settings:
        key = parameter_name(model, name)
        if key not in numeric:
            raise TwinError(
                f"{name}={value:g}: {model} has no numeric parameter {key!r}; choose one of {', '.join(sorted(numeric))}"
            )
        changes[key] = bool(value) if isinstance(getattr(system, key), bool) else value
    return replace(system, **changes)


def settings_of(system: Any) -> dict[str, Any]:
    """Every parameter of a model, by name (JSON-ready)."""
    return {f.name: getattr(system, f.name) for f in fields(system)}


def bifurcation_sweep(system: Any, param: str, lo: float, hi: float, n: int, **options: Any) -> Bifurcation:
    """:func:`bifurcation_diagram` over `n` values of `param` evenly from `lo` to `hi`."""
    return bifurcation_diagram(system, param, np.linspace(lo, hi, n), **options)
