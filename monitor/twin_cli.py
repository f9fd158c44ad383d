"""``gearwatch twin ...``: the nonlinear twin from the command line (bifurcation, lyapunov, orbit)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from typing import Any

import numpy as np

from .config import load_config, resolve_config_path

__all__ = ["TwinUsageError", "add_twin_parser"]

MODELS = ("bevel", "sdof", "lorenz", "duffing")
# names a user may say for the SDOF oscillator's parameters, as paper c names the bevel's
SDOF_ALIASES = {"epsilon": "alt_force", "mean_load": "mean_force", "F": "mean_force"}


class TwinUsageError(ValueError):
    """A twin command asked for something the model does not have (exit 2, like a usage error)."""


def _err(*args: object) -> None:
    print(*args, file=sys.stderr)


def _sweep_range(text: str) -> tuple[float, float, int]:
    try:
        a, b, n = text.split(":")
        lo, hi, count = float(a), float(b), int(n)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected A:B:N, for example 0.5:3.0:400") from None
    if count < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
        raise argparse.ArgumentTypeError(f"{text!r}: N must be >= 1 and A, B finite numbers")
    return lo, hi, count


def _setting(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE, for example omega=1.6")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: {value!r} is not a number") from None


def _param_name(model: str, name: str) -> str:
    return SDOF_ALIASES.get(name, name) if model == "sdof" else name


def _build_system(args: argparse.Namespace) -> Any:
    from twin import nonlinear as nl
    from twin.geometry import BevelGeometry

    if args.model == "bevel":
        if args.gearbox:
            g = load_config(resolve_config_path(args.gearbox)).geometry
            geometry = BevelGeometry.from_values(
                pinion_teeth=g.pinion_teeth, gear_teeth=g.gear_teeth, module_mm=g.module_mm,
                face_width_mm=g.face_width_mm, normal_pressure_angle_deg=g.normal_pressure_angle_deg,
                mean_spiral_angle_deg=g.mean_spiral_angle_deg, shaft_angle_deg=g.shaft_angle_deg,
                pitch_cone_pinion_deg=g.pitch_cone_pinion_deg)
            if g.contact_ratio is None:
                _err(f"note: {args.gearbox} gives no [geometry] contact_ratio; k(t) uses paper c's 1.353")
            system: Any = nl.MultistateBevel.from_geometry(geometry, contact_ratio=g.contact_ratio or 1.353)
        else:
            system = nl.example_differential_bevel()
    elif args.gearbox:
        raise TwinUsageError(f"--gearbox applies to --model bevel, not {args.model}")
    else:
        system = {"sdof": nl.BacklashOscillator, "lorenz": nl.Lorenz, "duffing": nl.DuffingOscillator}[args.model]()
    numeric = {f.name for f in dataclasses.fields(system) if isinstance(getattr(system, f.name), int | float)}
    changes: dict[str, Any] = {}
    for name, value in args.set or []:
        key = _param_name(args.model, name)
        if key not in numeric:
            raise TwinUsageError(f"--set {name}={value:g}: {args.model} has no numeric parameter {key!r}; "
                             f"choose one of {', '.join(sorted(numeric))}")
        changes[key] = bool(value) if isinstance(getattr(system, key), bool) else value
    return dataclasses.replace(system, **changes)


def _common(p: argparse.ArgumentParser, *, default_model: str, models: tuple[str, ...] = MODELS) -> None:
    p.add_argument("--model", choices=models, default=default_model,
                   help="bevel: paper c's multi-state bevel model; sdof: the Kahraman-Singh backlash oscillator; "
                        "lorenz, duffing: Lyapunov benchmarks (default: %(default)s)")
    p.add_argument("--gearbox", metavar="CFG", default=None,
                   help="for --model bevel: take the line of action and contact ratio from this gearbox config "
                        "(default: paper c's 10/16 differential pair)")
    p.add_argument("--set", action="append", type=_setting, metavar="NAME=VALUE",
                   help="set a model parameter, for example --set epsilon=0.3 (repeatable)")
    p.add_argument("--transient", type=int, default=300, help="forcing periods discarded (default: %(default)s)")
    p.add_argument("--record", type=int, default=100, help="forcing periods recorded (default: %(default)s)")
    p.add_argument("--steps", type=int, default=128,
                   help="RK4 steps per forcing period; switches are located inside steps (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON document on stdout")


def _cmd_bifurcation(args: argparse.Namespace) -> int:
    from twin import nonlinear as nl

    system = _build_system(args)
    lo, hi, n = args.range
    directions = tuple(d.strip() for d in args.directions.split(","))
    param = _param_name(args.model, args.param)
    bad = [d for d in directions if d not in ("up", "down")]
    if bad:
        raise TwinUsageError(f"--directions {args.directions!r}: {bad[0]!r} is not up or down")
    floats = {f.name for f in dataclasses.fields(system) if type(getattr(system, f.name)) is float}
    if param not in floats:
        raise TwinUsageError(f"--param {args.param}: {args.model} has no such parameter; choose one of "
                             f"{', '.join(sorted(floats))}")
    t0 = time.perf_counter()
    b = nl.bifurcation_diagram(system, param, np.linspace(lo, hi, n), n_transient=args.transient,
                               n_record=args.record, steps_per_period=args.steps, directions=directions,
                               continuation=not args.no_continuation, lyapunov=args.lyapunov)
    elapsed = time.perf_counter() - t0
    _err(f"{n} values x {len(directions)} direction(s) x {args.transient + args.record} periods in {elapsed:.2f} s")
    if args.plot:
        from twin.nonlinear_plots import plot_bifurcation

        gap = getattr(system, "backlash", getattr(system, "gap", None))
        _err(f"plot: {plot_bifurcation(b, args.plot, backlash=gap)}")
    if args.json:
        doc = b.to_dict()
        doc.update(model=args.model, elapsed_s=elapsed, settings=_settings(system))
        print(json.dumps(doc))
        return 0
    heads = "  ".join(f"{d:>30s}" for d in directions)
    print(f"{param:>10s}  {heads}")
    for j, v in enumerate(b.values):
        cells = []
        for d in range(len(directions)):
            c = b.classes[d][j]
            lam = b.lyapunov_max[d][j]
            extra = f" λ={lam:+.3f}" if math.isfinite(lam) else ""
            cells.append(f"{c.label:>9s} sep {c.separations_per_period:4.2f} back {c.back_contacts_per_period:4.2f}{extra}")
        print(f"{v:10.4f}  " + "  ".join(f"{c:>30s}" for c in cells))
    return 0


def _settings(system: Any) -> dict[str, Any]:
    return {f.name: getattr(system, f.name) for f in dataclasses.fields(system)}


def _cmd_lyapunov(args: argparse.Namespace) -> int:
    from twin import nonlinear as nl

    system = _build_system(args)
    k = args.exponents if args.exponents else system.dimension
    t0 = time.perf_counter()
    orbit = nl.simulate(system, n_transient=args.transient, n_record=args.record, steps_per_period=args.steps,
                        n_lyapunov=k)
    elapsed = time.perf_counter() - t0
    lyap = orbit.lyapunov
    cls = orbit.classify() if hasattr(system, "mesh_switch_index") else None
    if args.json:
        print(json.dumps({
            "model": args.model, "exponents": lyap.tolist(), "sum": float(lyap.sum()),
            "includes_time_direction": False, "motion": cls.label if cls else None,
            "periods": args.record, "elapsed_s": elapsed, "settings": _settings(system),
        }))
        return 0
    span = "renormalisation intervals of" if system.autonomous else "forcing periods of"
    print(f"{args.model}: {k} Lyapunov exponent(s) over {args.record} {span} {system.period:.4g} ({elapsed:.2f} s)")
    for i, v in enumerate(lyap, 1):
        print(f"  λ{i} = {v:+.5f}")
    print(f"  sum = {lyap.sum():+.5f}" + ("" if system.autonomous else "  (the time direction adds a 0)"))
    if cls:
        print(f"motion: {cls.label}")
    return 0


def _cmd_orbit(args: argparse.Namespace) -> int:
    from twin import nonlinear as nl

    system = _build_system(args)
    orbit = nl.simulate(system, n_transient=args.transient, n_record=args.record, steps_per_period=args.steps,
                        n_lyapunov=1, trajectory_stride=max(1, args.steps // 64))
    cls = orbit.classify()
    if args.plot:
        from twin.nonlinear_plots import plot_orbit

        _err(f"plot: {plot_orbit(orbit, args.plot)}")
    doc = {
        "model": args.model, "motion": cls.label, "period": cls.period,
        "separations_per_period": cls.separations_per_period, "back_contacts_per_period": cls.back_contacts_per_period,
        "lyapunov_max": float(orbit.lyapunov[0]), "switches": orbit.switches, "grazing": orbit.grazing,
        "poincare_time_section": orbit.strobe[:, orbit.mesh_coordinate].tolist(), "settings": _settings(system),
    }
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f"{args.model}: motion {cls.label}, separations/period {cls.separations_per_period:.3f}, "
          f"back contacts/period {cls.back_contacts_per_period:.3f}, λ_max {orbit.lyapunov[0]:+.4f}")
    return 0


def _cmd_paper_c(args: argparse.Namespace) -> int:
    from twin.paper_c import paper_c_figures

    t0 = time.perf_counter()
    paths = paper_c_figures(args.out, n_values=args.values)
    _err(f"{len(paths)} figures in {time.perf_counter() - t0:.1f} s")
    if args.json:
        print(json.dumps({"figures": [str(p) for p in paths]}))
    else:
        for p in paths:
            print(p)
    return 0


def add_twin_parser(sub: Any) -> None:
    t = sub.add_parser("twin", help="the gear-pair twin: nonlinear dynamics (bifurcation, lyapunov, orbit)",
                       description="Run the twin's dynamic models.")
    tsub = t.add_subparsers(dest="twin_command", metavar="SUBCOMMAND")

    b = tsub.add_parser(
        "bifurcation", help="bifurcation diagram against omega or epsilon",
        description="Sweep a parameter and record the Poincaré time section; with continuation each value "
                    "starts from the last state, and sweeping up and down shows hysteresis. Runs on every core.")
    _common(b, default_model="bevel", models=("bevel", "sdof"))
    b.add_argument("--param", default="omega",
                   help="parameter to sweep: omega or epsilon (or any numeric model parameter; default %(default)s)")
    b.add_argument("--range", type=_sweep_range, required=True, metavar="A:B:N", help="N values from A to B")
    b.add_argument("--directions", default="up", help="up, down or up,down (default: %(default)s)")
    b.add_argument("--no-continuation", action="store_true", help="start every value from the static state")
    b.add_argument("--lyapunov", action="store_true", help="also compute the largest Lyapunov exponent per value")
    b.add_argument("--plot", metavar="FILE", help="write the diagram as PNG")
    b.set_defaults(func=_cmd_bifurcation)

    ly = tsub.add_parser("lyapunov", help="Lyapunov spectrum of a model",
                         description="Tangent-space Lyapunov exponents with Gram-Schmidt renormalisation each period; "
                                     "switches are mapped through saltation matrices.")
    _common(ly, default_model="bevel")
    ly.add_argument("--exponents", type=int, default=0, help="how many (default: all)")
    ly.set_defaults(func=_cmd_lyapunov, record=1000)

    o = tsub.add_parser("orbit", help="one steady motion: N-P-Q class, Poincaré maps and phase portrait",
                        description="Simulate one steady motion, classify it N-P-Q (paper c) and plot its "
                                    "phase portrait and Poincaré sections.")
    _common(o, default_model="bevel", models=("bevel", "sdof"))
    o.add_argument("--plot", metavar="FILE", help="write phase portrait and Poincaré maps as PNG")
    o.set_defaults(func=_cmd_orbit)

    pc = tsub.add_parser("paper-c", help="reproduce paper c's findings as PNG figures",
                         description="Bifurcation diagrams against omega and epsilon and the Poincaré maps of "
                                     "1-0-0, 2-2-0 and chaotic motion of paper c's 10/16 differential pair.")
    pc.add_argument("--out", default="paper-c-figures", metavar="DIR", help="output folder (default: %(default)s)")
    pc.add_argument("--values", type=int, default=200, help="values per sweep (default: %(default)s)")
    pc.add_argument("--json", action="store_true", help="print the figure paths as JSON on stdout")
    pc.set_defaults(func=_cmd_paper_c)
