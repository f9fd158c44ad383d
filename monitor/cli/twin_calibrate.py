"""``gearwatch twin calibrate LOG... --gearbox CFG``: the thermal path fitted to healthy runs; and
``gearwatch twin campaign``: paper b's 27 cases on the twin, calibrated on two."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ._common import add_gearbox_argument, cluster_options, err, gearbox, positive_float, print_json, write_png

__all__ = ["register"]


def register(tsub: Any) -> None:
    p = tsub.add_parser(
        "calibrate",
        help="fit the thermal path (E_t, the set-up temperature) and the twin's measurement model to healthy runs",
        description="Analyze the healthy baseline LOGs, then fit the thermal path's stiffness parameters, E_t and "
        "the set-up temperature (each inside its range, twin.thermal.THERMAL_RANGES), and each indicator's log offset "
        "so that the twin's response surface reproduces each window's RMS and first four mesh harmonics (bounded "
        "least squares, twin.calibrate); then the Kalman filter's measurement noise from the fit's residuals, scaled "
        "so the filter's mean NIS on these runs is its expected value. Writes the fit as a config overlay ([thermal] "
        "and [twin]) to stack on the config: --gearbox CFG --gearbox OVERLAY.",
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="healthy runs of the gearbox (MCAP, CAN, arrays)")
    add_gearbox_argument(p)
    p.add_argument("--out", default="calibrated.toml", metavar="FILE", help="the overlay to write (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print the fit as JSON on stdout")
    p.set_defaults(func=run, compiles=True)
    c = tsub.add_parser(
        "campaign",
        help="paper b's 27 cases (400/800/1200 rpm x 20/60/100 N·m x 40/60/80 °C) on the twin beside the paper",
        description="Simulate paper b's campaign with the rig simulator, analyze each run as a log, calibrate E_t "
        "on two of the six cases paper b reports (1200 and 800 rpm at 20 N·m), and print the 40→80 °C RMS and SD "
        "rises of all six beside the paper's, with the 400 rpm rises the paper does not report; then the fidelity "
        "measures (direction, ordering, the 20/100 N·m ratios, leave-one-out beside the 1/F rule: 72 more runs).",
    )
    add_gearbox_argument(c, default="scuffing-rig")
    c.add_argument("--seconds", type=positive_float, default=4.0, help="seconds simulated per case (default %(default)s)")
    c.add_argument("--plot", metavar="FILE", help="write a PNG of the rises beside paper b's")
    c.add_argument("--json", action="store_true", help="print the campaign as JSON on stdout")
    measures = c.add_mutually_exclusive_group()
    measures.add_argument(
        "--robustness",
        action="store_true",
        help="also run the leave-one-out with each parameter not calibrated at -10 %% and +10 %% (9 parameters, "
        "18 x 72 runs: minutes; a move of the worst error by 1 point or more is a knife edge)",
    )
    measures.add_argument(
        "--no-fidelity",
        action="store_true",
        help="leave the fidelity measures out (their 72 runs are half the campaign's time): the calibration "
        "and the 27 cases only",
    )
    cluster_options(c, "the cases (each a task: the calibration's 4 per step, then the 27)")
    c.set_defaults(func=campaign, compiles=True)


def campaign(args: argparse.Namespace) -> int:
    from ..offline.campaign import run_campaign

    config = gearbox(args.gearbox, args.gearbox_default)
    config.twin_parts()  # exit 2 naming what the config lacks

    def say(message: str) -> None:
        err(f"  {message} ...")

    measures = {"measure_robustness": args.robustness, "measure_fidelity": not args.no_fidelity}
    if args.workers or args.scheduler:
        from ..offline.campaign import _case
        from ..offline.distributed import DaskSession

        with DaskSession(workers=args.workers, scheduler=args.scheduler) as session:
            result = run_campaign(config, seconds=args.seconds, progress=say, run_cases=lambda calls: session.map(_case, calls),
                                  **measures)  # fmt: skip
    else:
        result = run_campaign(config, seconds=args.seconds, progress=say, **measures)
    if args.plot:
        write_png(args.plot, _campaign_png(result))
    if args.json:
        print_json(result)
        return 0
    e_t = result["thermal_path"]["e_t"]
    print(f"{config.id}: paper b's campaign on the twin, E_t = {e_t:.4g} calibrated on 1200 and 800 rpm at 20 N·m")
    print("  pinion rpm  pinion N·m   RMS rise: twin / paper (pp)        SD rise: twin / paper (pp)")
    for r in result["reported"]:
        mark = "  (calibration)" if r["calibration_case"] else ""
        rms = f"{r['rms_rise_pct']:6.2f} % / {r['paper_rms_rise_pct']:6.2f} % ({r['rms_diff_pp']:+5.2f})"
        sd = f"{r['sd_rise_pct']:6.2f} % / {r['paper_sd_rise_pct']:6.2f} % ({r['sd_diff_pp']:+5.2f})"
        print(f"  {r['speed_rpm']:10.0f}  {r['pinion_torque_nm']:10.0f}   {rms}   {sd}{mark}")
    for r in result["not_reported"]:
        rms, sd = r["rms_rise_pct"], r["sd_rise_pct"]
        print(f"  {r['speed_rpm']:10.0f}  {r['pinion_torque_nm']:10.0f}   {rms:6.2f} % (paper b: not reported)    {sd:6.2f} %")
    print(f"  the four cases not calibrated on: worst difference {result['held_out_worst_diff_pp']:.2f} pp")
    if "fidelity" in result:
        _print_fidelity(result["fidelity"])
    return 0


def _print_fidelity(f: dict[str, Any]) -> None:
    """The campaign's fidelity measures (:mod:`monitor.offline.fidelity`) in words."""
    yes = {True: "holds", False: "FAILS"}
    order = ", ".join(f"{s} rpm {yes[ok]}" for s, ok in f["ordering_by_torque"].items())
    print(f"  direction (every rise positive) {yes[f['direction']]}; 20 > 60 > 100 N·m: {order}; "
          f"1200 > 800 rpm at 20 N·m {yes[f['ordering_1200_over_800_at_20nm']]}")  # fmt: skip
    for s, r in f["ratio_20_over_100"].items():
        within = "within" if r["within"] else "NOT within"
        print(f"  20/100 N·m rise ratio at {s} rpm: twin {r['twin']:.2f}, paper b {r['paper']:.2f} "
              f"({100 * r['relative_difference']:+.0f} %, {within} ±{100 * f['ratio_tolerance']:.0f} %)")  # fmt: skip
    loo = f["leave_one_out"]
    print(f"  leave-one-out (E_t fitted to five cases, the sixth predicted; error outside paper b's SD..RMS band): "
          f"twin mean {loo['twin_mean_error_pp']:.2f} pp, worst {loo['twin_worst_error_pp']:.2f} pp; the 1/F rule "
          f"mean {loo['baseline_mean_error_pp']:.2f} pp, worst {loo['baseline_worst_error_pp']:.2f} pp")  # fmt: skip
    rob = f.get("robustness")
    if rob is not None:
        print(f"  robustness (each parameter not calibrated at -10 % / +10 %; the worst left-out error, "
              f"{rob['nominal_worst_error_pp']:.2f} pp as configured):")  # fmt: skip
        for name, r in rob["parameters"].items():
            a, b = r["worst_error_pp"].values()
            edge = ""
            if r["knife_edge"]:  # name the case the change moves: where the largest move's worst fold lies
                f = max(r["worst_error_pp"], key=lambda k: abs(r["worst_error_pp"][k] - rob["nominal_worst_error_pp"]))
                case = r["worst_case"][f]
                edge = f"  KNIFE EDGE (x{f}: worst at {case['speed_rpm']:g} rpm / {case['torque_nm']:g} N·m)"
            outside = "  (a change stopped at its documented range's end)" if r["inside_range"] is False else ""
            print(f"    {name:28s} {a:5.2f} / {b:5.2f} pp (moves {r['move_pp']:.2f}){edge}{outside}")


def _campaign_png(result: dict[str, Any]) -> bytes:
    from twin.plots import figure, png

    rows = result["reported"] + result["not_reported"]
    labels = [f"{r['speed_rpm']:.0f} rpm\n{r['torque_nm']:.0f} N·m" for r in rows]
    x = list(range(len(rows)))
    fig, axes = figure(1, 2, (12, 4.2), layout="constrained")
    for ax, key, name in ((axes[0, 0], "rms", "RMS"), (axes[0, 1], "sd", "SD")):
        ax.bar([i - 0.2 for i in x], [r[f"{key}_rise_pct"] for r in rows], width=0.4, color="C0", label="twin")
        ax.bar([i + 0.2 for i in x[: len(result["reported"])]], [r[f"paper_{key}_rise_pct"] for r in result["reported"]],
               width=0.4, color="C3", label="paper b")  # fmt: skip
        ax.set_xticks(x, labels, fontsize=7)
        ax.set_ylabel(f"{name} rise 40 → 80 °C (%)")
        ax.set_title(f"{name} rise, the twin beside paper b")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis="y")
    e_t = result["thermal_path"]["e_t"]
    fig.suptitle(f"paper b's campaign on the twin: E_t {e_t:.3g} calibrated on 1200 and 800 rpm at 20 N·m")
    return png(fig)


def run(args: argparse.Namespace) -> int:
    from twin.calibrate import overlay_toml

    from ..offline.analyze import analyze_log, source_options
    from ..offline.calibration import calibrate_twin

    config = gearbox(args.gearbox)
    options = source_options(config)
    analyses = [analyze_log(log, config, options=options, keep_spectra=False) for log in args.logs]
    if not any(a.frames for a in analyses):
        err(f"error: nothing to calibrate on: no analysis window in {', '.join(args.logs)}")
        return 1
    cal = calibrate_twin(config, analyses, progress=not args.json)
    if isinstance(cal, str):
        err(f"error: nothing to calibrate on: {cal}")
        return 1
    Path(args.out).write_text(overlay_toml(cal, source=", ".join(Path(x).name for x in args.logs)), encoding="utf-8")
    if args.json:
        print_json({"gearbox": config.id, "logs": args.logs, "overlay": args.out, **cal.to_dict()})
        return 0
    p, sd = cal.path, cal.sd
    misfit = 100 * cal.residual_rms
    print(f"{config.id}: thermal path fitted to {cal.frames} windows of {len(args.logs)} log(s), misfit {misfit:.2f} %")
    print(
        f"  E_t {p.e_t:.4g} ± {sd['e_t']:.2g}, set up at {p.setup_temp_c:.3g} ± {sd['setup_temp_c']:.2g} °C, "
        f"sensor gain {cal.gain:.4f} ± {sd['gain']:.2g} (the film's damping share stays at {p.film_damping_share:g})"
    )
    offsets = ", ".join(f"{k} {v:+.3f}" for k, v in zip(cal.indicators, cal.offsets, strict=True))
    print(
        f"  the twin's measurement model: log offsets {offsets}; noise "
        + ", ".join(f"{100 * v:.1f} %" for v in cal.noise)
        + f" (matched to the filter's innovations: mean NIS = {len(cal.indicators)}, one per indicator)"
    )
    if cal.at_bounds:
        print(f"  at the range's bound: {', '.join(cal.at_bounds)} (the runs want a value outside it)")
    for warning in cal.warnings():
        err(f"warning: {warning}")
    print(f"overlay: {args.out} (use: --gearbox {args.gearbox[0]} --gearbox {args.out})")
    return 0
