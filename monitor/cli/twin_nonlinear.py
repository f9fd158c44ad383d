"""``gearwatch twin bifurcation|lyapunov|orbit|paper-c``: paper c's nonlinear model and benchmarks."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from ._common import UsageError, cluster_options, err, gearbox, positive_int, print_json, setting, sweep_range, write_png

__all__ = ["register"]

MODELS = ("bevel", "sdof", "lorenz", "duffing")
# parameters that must stay > 0 when swept (a forcing frequency of 0 has no period)
POSITIVE_PARAMS = {"omega", "frequency"}


def _common(p: argparse.ArgumentParser, *, default_model: str, models: tuple[str, ...] = MODELS) -> None:
    p.add_argument(
        "--model",
        choices=models,
        default=default_model,
        help="bevel: paper c's multi-state bevel model; sdof: the Kahraman-Singh backlash oscillator; "
        "lorenz, duffing: Lyapunov benchmarks (default: %(default)s)",
    )
    p.add_argument(
        "--gearbox",
        metavar="CFG",
        default=None,
        help="for --model bevel: take the line of action and contact ratio from this gearbox config "
        "(default: paper c's 10/16 differential pair)",
    )
    p.add_argument(
        "--set",
        action="append",
        type=setting,
        metavar="NAME=VALUE",
        help="set a model parameter, for example --set epsilon=0.3 (repeatable)",
    )
    p.add_argument("--transient", type=positive_int, default=300, help="forcing periods discarded (default: %(default)s)")
    p.add_argument("--record", type=positive_int, default=100, help="forcing periods recorded (default: %(default)s)")
    p.add_argument(
        "--steps",
        type=positive_int,
        default=128,
        help="RK4 steps per forcing period; switches are located inside steps (default: %(default)s)",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON document on stdout")


def register(tsub: Any) -> None:
    b = tsub.add_parser(
        "bifurcation",
        help="bifurcation diagram against omega or epsilon",
        description="Sweep a parameter and record the Poincaré time section; with continuation each value "
        "starts from the last state, and sweeping up and down shows hysteresis. Runs on every core.",
    )
    _common(b, default_model="bevel", models=("bevel", "sdof"))
    b.add_argument(
        "--param",
        default="omega",
        help="parameter to sweep: omega or epsilon (or any numeric model parameter; default %(default)s)",
    )
    b.add_argument("--range", type=sweep_range, required=True, metavar="A:B:N", help="N values from A to B")
    b.add_argument("--directions", default="up", help="up, down or up,down (default: %(default)s)")
    b.add_argument("--no-continuation", action="store_true", help="start every value from the static state")
    b.add_argument("--lyapunov", action="store_true", help="also compute the largest Lyapunov exponent per value")
    b.add_argument("--plot", metavar="FILE", help="write the diagram as PNG")
    cluster_options(b, "the values (each direction a task with continuation; runs of values without)")
    b.set_defaults(func=bifurcation, compiles="nonlinear")
    ly = tsub.add_parser(
        "lyapunov",
        help="Lyapunov spectrum of a model",
        description="Tangent-space Lyapunov exponents with Gram-Schmidt renormalisation each period; "
        "switches are mapped through saltation matrices.",
    )
    _common(ly, default_model="bevel")
    ly.add_argument("--exponents", type=positive_int, default=None, help="how many, at most the model's dimension (default: all)")
    ly.set_defaults(func=lyapunov, record=1000, compiles="nonlinear")
    o = tsub.add_parser(
        "orbit",
        help="one steady motion: N-P-Q class, Poincaré maps and phase portrait",
        description="Simulate one steady motion, classify it N-P-Q (paper c) and plot its phase portrait and Poincaré sections.",
    )
    _common(o, default_model="bevel", models=("bevel", "sdof"))
    o.add_argument("--plot", metavar="FILE", help="write phase portrait and Poincaré maps as PNG")
    o.set_defaults(func=orbit, compiles="nonlinear")
    pc = tsub.add_parser(
        "paper-c",
        help="reproduce paper c's findings as PNG figures",
        description="Bifurcation diagrams against omega and epsilon and the Poincaré maps of "
        "1-0-0, 2-2-0 and chaotic motion of paper c's 10/16 differential pair.",
    )
    pc.add_argument("--out", default="paper-c-figures", metavar="DIR", help="output folder (default: %(default)s)")
    pc.add_argument("--values", type=positive_int, default=200, help="values per sweep (default: %(default)s)")
    pc.add_argument("--json", action="store_true", help="print the figure paths as JSON on stdout")
    pc.set_defaults(func=paper_c, compiles="nonlinear")


def _system(args: argparse.Namespace) -> Any:
    from twin.nonlinear_setup import build_system

    geometry = contact_ratio = None
    if args.gearbox:
        g = gearbox(args.gearbox).twin_geometry()  # exit 2 naming the missing [geometry] keys
        geometry, contact_ratio = g.bevel_geometry(), g.contact_ratio
        if args.model == "bevel" and contact_ratio is None:
            err(f"note: {args.gearbox} gives no [geometry] contact_ratio; k(t) uses paper c's 1.353")
    if args.gearbox and args.model != "bevel":
        raise UsageError(f"--gearbox applies to --model bevel, not {args.model}")
    try:
        return build_system(args.model, geometry=geometry, contact_ratio=contact_ratio, settings=args.set or ())
    except ValueError as exc:
        raise UsageError(f"--set {exc}") from None


def bifurcation(args: argparse.Namespace) -> int:
    from twin import nonlinear_setup as setup

    system = _system(args)
    lo, hi, n = args.range
    directions = tuple(d.strip() for d in args.directions.split(","))
    bad = [d for d in directions if d not in ("up", "down")]
    if bad:
        raise UsageError(f"--directions {args.directions!r}: {bad[0]!r} is not up or down")
    param = setup.parameter_name(args.model, args.param)
    floats = sorted(name for name, v in setup.settings_of(system).items() if type(v) is float)
    if param not in floats:
        raise UsageError(f"--param {args.param}: {args.model} has no such parameter; choose one of {', '.join(floats)}")
    if param in POSITIVE_PARAMS and not (lo > 0 and hi > 0):
        raise UsageError(f"--range {lo:g}:{hi:g}:{n}: {args.param} must be > 0 at every value (it sets the forcing period)")
    t0 = time.perf_counter()
    b = _sweep(args, system, param, directions)
    elapsed = time.perf_counter() - t0
    err(f"{n} values x {len(directions)} direction(s) x {args.transient + args.record} periods in {elapsed:.2f} s")
    if args.plot:
        from twin.nonlinear_plots import plot_bifurcation

        write_png(args.plot, plot_bifurcation(b, backlash=getattr(system, "backlash", getattr(system, "gap", None))))
    if args.json:
        print_json({**b.to_dict(), "model": args.model, "elapsed_s": elapsed, "settings": setup.settings_of(system)})
        return 0
    print(f"{param:>10s}  " + "  ".join(f"{d:>30s}" for d in directions))
    for j, v in enumerate(b.values):
        cells = []
        for d in range(len(directions)):
            c, lam = b.classes[d][j], b.lyapunov_max[d][j]
            extra = f" λ={lam:+.3f}" if math.isfinite(lam) else ""
            cells.append(f"{c.label:>9s} sep {c.separations_per_period:4.2f} back {c.back_contacts_per_period:4.2f}{extra}")
        print(f"{v:10.4f}  " + "  ".join(f"{c:>30s}" for c in cells))
    return 0


def _sweep(args: argparse.Namespace, system: Any, param: str, directions: tuple[str, ...]) -> Any:
    """The bifurcation sweep, here (numba's threads) or with --workers/--scheduler on Dask: the same
    diagram, value for value (tested)."""
    from twin import nonlinear_setup as setup

    lo, hi, n = args.range
    options = {"n_transient": args.transient, "n_record": args.record, "steps_per_period": args.steps,
               "directions": directions, "continuation": not args.no_continuation, "lyapunov": args.lyapunov}  # fmt: skip
    if not (args.workers or args.scheduler):
        return setup.bifurcation_sweep(system, param, lo, hi, n, **options)
    from ..offline.distributed import DaskSession

    with DaskSession(workers=args.workers, scheduler=args.scheduler) as session:
        bar = f"bifurcation on {session.workers} Dask worker(s)" if sys.stderr.isatty() else None

        def run(calls: list[tuple[Any, ...]]) -> list[Any]:
            return session.map(setup.bifurcation_piece, calls, progress=bar)

        return setup.bifurcation_sweep(system, param, lo, hi, n, pieces=4 * session.workers, run_pieces=run, **options)


def lyapunov(args: argparse.Namespace) -> int:
    from twin import nonlinear as nl
    from twin import nonlinear_setup as setup

    system = _system(args)
    k = system.dimension if args.exponents is None else args.exponents
    if k > system.dimension:
        raise UsageError(
            f"--exponents {k}: {args.model} has {system.dimension} state variables, so at most {system.dimension} exponents"
        )
    t0 = time.perf_counter()
    orbit = nl.simulate(system, n_transient=args.transient, n_record=args.record, steps_per_period=args.steps, n_lyapunov=k)
    elapsed = time.perf_counter() - t0
    lyap = orbit.lyapunov
    cls = orbit.classify() if hasattr(system, "mesh_switch_index") else None
    if args.json:
        print_json(
            {
                "model": args.model,
                "exponents": lyap.tolist(),
                "sum": float(lyap.sum()),
                "includes_time_direction": False,
                "motion": cls.label if cls else None,
                "periods": args.record,
                "elapsed_s": elapsed,
                "settings": setup.settings_of(system),
            }
        )
        return 0
    span = "renormalisation intervals of" if system.autonomous else "forcing periods of"
    print(f"{args.model}: {k} Lyapunov exponent(s) over {args.record} {span} {system.period:.4g} ({elapsed:.2f} s)")
    for i, v in enumerate(lyap, 1):
        print(f"  λ{i} = {v:+.5f}")
    print(f"  sum = {lyap.sum():+.5f}" + ("" if system.autonomous else "  (the time direction adds a 0)"))
    if cls:
        print(f"motion: {cls.label}")
    return 0


def orbit(args: argparse.Namespace) -> int:
    from twin import nonlinear as nl
    from twin import nonlinear_setup as setup

    system = _system(args)
    o = nl.simulate(
        system,
        n_transient=args.transient,
        n_record=args.record,
        steps_per_period=args.steps,
        n_lyapunov=1,
        trajectory_stride=max(1, args.steps // 64),
    )
    cls = o.classify()
    if args.plot:
        from twin.nonlinear_plots import plot_orbit

        write_png(args.plot, plot_orbit(o))
    doc = {
        "model": args.model,
        "motion": cls.label,
        "period": cls.period,
        "separations_per_period": cls.separations_per_period,
        "back_contacts_per_period": cls.back_contacts_per_period,
        "lyapunov_max": float(o.lyapunov[0]),
        "switches": o.switches,
        "grazing": o.grazing,
        "poincare_time_section": o.strobe[:, o.mesh_coordinate].tolist(),
        "settings": setup.settings_of(system),
    }
    if args.json:
        print_json(doc)
        return 0
    print(
        f"{args.model}: motion {cls.label}, separations/period {cls.separations_per_period:.3f}, "
        f"back contacts/period {cls.back_contacts_per_period:.3f}, λ_max {o.lyapunov[0]:+.4f}"
    )
    return 0


def paper_c(args: argparse.Namespace) -> int:
    from ingest import atomic_write
    from twin.paper_c import paper_c_figures

    t0 = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, data in paper_c_figures(n_values=args.values).items():
        atomic_write(out / name, data)
        paths.append(out / name)
    err(f"{len(paths)} figures in {time.perf_counter() - t0:.1f} s")
    if args.json:
        print_json({"figures": [str(p) for p in paths]})
    else:
        for p in paths:
            print(p)
    return 0
