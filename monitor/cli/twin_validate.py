"""``gearwatch twin validate --gearbox CFG``: how far to trust the Kalman twin on a gearbox, against a
truth it does not share (monitor.offline.validation)."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import add_gearbox_argument, err, gearbox, non_negative_int, positive_float, print_json

__all__ = ["register"]


def register(tsub: Any) -> None:
    p = tsub.add_parser(
        "validate",
        help="the Kalman twin against a truth it does not share: per case the true and estimated stiffness, NIS, flags",
        description="Simulate rig runs with a truth structurally unlike the twin's surface (the loaded tooth contact, "
        "state-dependent engagement; its thermal path off, bearings x0.67 and x1.5, a housing resonance, a drifting "
        "sensor, a true 10 % stiffness loss; every mesh line scattering by the window-to-window scatter of a real "
        "healthy recording), calibrate the twin on two healthy runs as `twin calibrate` does, then analyze each case "
        "as a log. Per case: the true stiffness deviation, the filter's estimate with its 2 sigma, the 2 sigma "
        "coverage, mean NEES and NIS against its 95 % band, the first window flagged inconsistent, and pass or fail. "
        "About 30 s for the eight cases.",
    )
    add_gearbox_argument(p)
    p.add_argument("--case", action="append", metavar="NAME", help="run only this case (repeatable; default: all)")
    p.add_argument("--speed-rpm", type=positive_float, help="the pinion speed (default: the config's rated speed)")
    p.add_argument("--torque-nm", type=positive_float, help="the pinion torque (default: the middle test torque)")
    p.add_argument("--duration-s", type=positive_float, default=40.0, help="seconds per case (default %(default)s)")
    p.add_argument("--seed", type=non_negative_int, default=0, metavar="N",
                   help="the noise draws of the truth and of the calibration's runs: another seed, another draw of the "
                        "same cases (default %(default)s; the same seed gives the same result)")  # fmt: skip
    p.add_argument("--no-calibrate", action="store_true", help="run the config's twin as it is, without calibrating it first")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.set_defaults(func=run, compiles=True)


def run(args: argparse.Namespace) -> int:
    from ..offline.validation import validate_twin

    config = gearbox(args.gearbox)
    config.twin_parts()  # exit 2 naming what the config lacks
    try:
        result = validate_twin(config, speed_rpm=args.speed_rpm, torque_nm=args.torque_nm, duration_s=args.duration_s,
                               cases=args.case, calibrate=not args.no_calibrate, seed=args.seed,
                               progress=None if args.json else (lambda m: err(f"  {m} ...")))  # fmt: skip
    except ValueError as exc:
        err(f"error: {exc}")
        return 2
    if args.json:
        print_json(result)
        return 0
    op = result["operating_point"]
    print(f"{config.id}: the Kalman twin against the loaded-contact truth at {op['pinion_speed_rpm']:g} rpm, "
          f"{op['pinion_torque_nm']:g} N·m, oil {op['oil_temp_c'][0]:g}→{op['oil_temp_c'][1]:g} °C, {op['duration_s']:g} s "
          f"per case, seed {result['seed']}")  # fmt: skip
    cal = result["calibration"]
    if cal:
        noise = ", ".join(f"{100 * v:.1f} %" for v in cal["noise"])
        path = cal["thermal_path"]
        print(f"  calibrated on two healthy runs ({', '.join(f'{t:g}' for t in cal['torques_nm'])} N·m): "
              f"E_t {path['e_t']:.3g}, set-up {path['setup_temp_c']:.3g} °C, noise {noise}")  # fmt: skip
        for warning in cal.get("warnings", []):
            print(f"  the calibration: {warning}")
    print(f"  {'case':16} {'kind':10} {'d true':>8} {'d ± 2σ':>16} {'err σ':>6} {'cov 2σ':>6} {'NEES':>6} "
          f"{'NIS':>6} {'band':>11} {'flag at':>7}  verdict")  # fmt: skip
    for r in result["cases"]:
        flag = str(r["first_flag_window"]) if r["first_flag_window"] is not None else "-"
        verdict = "pass" if r["pass"] else f"FAIL ({r['why']})"
        if "d_final" not in r:
            told = f"stiffness told in {r['frames_told']} of {r['frames']} frames, {r['gated']} gated"
            print(f"  {r['case']:16} {r['kind']:10} {100 * r['d_true_final']:+7.2f}% {told:>48} {flag:>7}  {verdict}")
            continue
        band = f"{r['nis_band'][0]:.2f}-{r['nis_band'][1]:.2f}" if r["nis_band"] else "-"
        nis = f"{r['nis_mean']:.2f}" if r["nis_mean"] is not None else "-"
        print(f"  {r['case']:16} {r['kind']:10} {100 * r['d_true_final']:+7.2f}% "
              f"{100 * r['d_final']:+7.2f} ± {200 * r['d_sd_final']:5.2f}% {r['error_sigma_final']:+6.1f} "
              f"{100 * r['coverage_2sigma']:5.0f}% {r['nees_mean']:6.2f} {nis:>6} {band:>11} {flag:>7}  {verdict}")  # fmt: skip
    print(f"{result['passed']} of {len(result['cases'])} cases pass")
    return 0
