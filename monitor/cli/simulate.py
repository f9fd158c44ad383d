"""``gearwatch simulate``: a rig log from the twin."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import (
    UsageError,
    add_gearbox_argument,
    episode,
    err,
    gearbox,
    non_negative_int,
    positive_float,
    print_json,
    range_a_b,
)

__all__ = ["register"]


def register(sub: Any) -> None:
    s = sub.add_parser(
        "simulate",
        help="write a simulated rig log",
        description="Simulate a rig run with the 8-DOF twin (or the signal model) and write it as a rig log.",
    )
    add_gearbox_argument(s)
    s.add_argument("--speed-rpm", type=positive_float, required=True, help="pinion speed (rpm)")
    s.add_argument("--torque-nm", type=positive_float, required=True, help="pinion torque (N·m)")
    s.add_argument(
        "--oil-temp-c",
        type=range_a_b,
        default=(40.0, 40.0),
        metavar="A[:B]",
        help="oil temperature, constant or ramping from A to B (°C; default 40)",
    )
    s.add_argument("--duration-s", type=positive_float, default=30.0, help="seconds (default: %(default)s)")
    s.add_argument(
        "--episode",
        type=episode,
        default=None,
        metavar="START:END:TORQUE",
        help="a torque episode: the torque at TORQUE N·m from START to END s (a fault or overload to test alarms on)",
    )
    s.add_argument(
        "--start-s",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="start the run this long after the simulator's epoch, 2025-02-13T00:00Z (a later run; default: 0)",
    )
    s.add_argument("--seed", type=non_negative_int, default=0, help="random seed (default: %(default)s)")
    s.add_argument(
        "--model",
        choices=("twin", "signal"),
        default="twin",
        help="the 8-DOF twin with thermal stiffness, or the pre-twin signal model calibrated to paper b (default: %(default)s)",
    )
    s.add_argument(
        "--out", required=True, metavar="LOG", help="output log: .mcap, or a CAN log in the config's DBC layout (.blf .log .asc)"
    )
    s.add_argument("--json", action="store_true", help="print what was written as JSON on stdout")
    s.set_defaults(func=run, compiles=True)


def run(args: argparse.Namespace) -> int:
    from ..offline.simulate import outside_envelope, rig_run_spec, simulate_to_log

    config = gearbox(args.gearbox)
    spec = rig_run_spec(
        config,
        speed_rpm=args.speed_rpm,
        torque_nm=args.torque_nm,
        oil_temp_c=args.oil_temp_c,
        duration_s=args.duration_s,
        seed=args.seed,
    )
    if args.episode is not None and args.episode.end_s > args.duration_s:
        raise UsageError(f"--episode ends at {args.episode.end_s:g} s, after the run's --duration-s {args.duration_s:g}")
    for warning in outside_envelope(config, args.speed_rpm, [args.torque_nm] + ([args.episode.torque_nm] if args.episode else []),
                                    args.oil_temp_c):  # fmt: skip
        err(f"warning: {warning}")
    path = simulate_to_log(config, spec, args.out, model=args.model, episode=args.episode, start_s=args.start_s)
    err(f"wrote {path} ({spec.duration_s:g} s at {spec.rate_hz:g} Hz, pinion {spec.speed_rpm:g} rpm, "
        f"pinion torque {spec.torque_nm:g} N·m)")  # fmt: skip
    if args.json:
        print_json({"out": str(path), "bytes": path.stat().st_size})
    return 0
