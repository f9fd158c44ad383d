"""Paper c's nonlinear models chosen and set up by name, as the command line and configs name them:
:data:`MODELS`, parameter names as paper c writes them, a parameter sweep over a range."""

from __future__ import annotations

from collections.abc import Callable, Sequence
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

__all__ = [
    "MODELS",
    "SDOF_ALIASES",
    "bifurcation_piece",
    "bifurcation_pieces",
    "bifurcation_sweep",
    "build_system",
    "join_bifurcations",
    "parameter_name",
    "settings_of",
]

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


def bifurcation_sweep(
    system: Any,
    param: str,
    lo: float,
    hi: float,
    n: int,
    *,
    run_pieces: Callable[[list[tuple[Any, ...]]], list[Bifurcation]] | None = None,
    pieces: int = 1,
    **options: Any,
) -> Bifurcation:
    """:func:`bifurcation_diagram` over `n` values of `param` evenly from `lo` to `hi`; with
    `run_pieces` (e.g. a Dask cluster's map of :func:`bifurcation_piece` over argument tuples) split
    into :func:`bifurcation_pieces` run there and joined: the same diagram."""
    values = np.linspace(lo, hi, n)
    if run_pieces is None:
        return bifurcation_diagram(system, param, values, **options)
    directions = tuple(options.pop("directions", ("up",)))
    continuation = bool(options.get("continuation", True))
    split = bifurcation_pieces(values, directions, continuation=continuation, pieces=pieces)
    return join_bifurcations(run_pieces([(system, param, v, d, options) for v, d in split]), continuation=continuation)


def bifurcation_pieces(
    values: np.ndarray, directions: tuple[str, ...], *, continuation: bool, pieces: int
) -> list[tuple[np.ndarray, tuple[str, ...]]]:
    """How a sweep splits into independent runs of :func:`bifurcation_diagram`, (values, directions)
    each, for many processes: with continuation one per direction (each is one chain of states);
    without, the sorted values cut into at most `pieces` contiguous runs. :func:`join_bifurcations`
    puts the diagrams back together, equal to the one run's (tested)."""
    vals = np.sort(np.asarray(values, dtype=float))
    if continuation:
        return [(vals, (d,)) for d in directions]
    return [(chunk, directions) for chunk in np.array_split(vals, max(1, min(pieces, len(vals)))) if len(chunk)]


def bifurcation_piece(
    system: Any, param: str, values: np.ndarray, directions: tuple[str, ...], options: dict[str, Any]
) -> Bifurcation:
    """One of :func:`bifurcation_pieces` (a task's work)."""
    return bifurcation_diagram(system, param, values, directions=directions, **options)  # type: ignore[arg-type]


def join_bifurcations(parts: Sequence[Bifurcation], *, continuation: bool) -> Bifurcation:
    """The diagram of :func:`bifurcation_pieces`'s runs, in their order: their directions side by
    side (continuation) or their values end to end."""
    first = parts[0]
    if continuation:  # one direction each
        return Bifurcation(
            first.param, first.values, tuple(d for p in parts for d in p.directions), first.coordinate,
            np.concatenate([p.points for p in parts]), tuple(c for p in parts for c in p.classes),
            np.concatenate([p.lyapunov_max for p in parts]), np.concatenate([p.switches for p in parts]),
        )  # fmt: skip
    classes = tuple(tuple(c for p in parts for c in p.classes[d]) for d in range(len(first.directions)))
    return Bifurcation(
        first.param, np.concatenate([p.values for p in parts]), first.directions, first.coordinate,
        np.concatenate([p.points for p in parts], axis=1), classes,
        np.concatenate([p.lyapunov_max for p in parts], axis=1), np.concatenate([p.switches for p in parts], axis=1),
    )  # fmt: skip
