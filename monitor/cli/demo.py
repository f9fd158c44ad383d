"""``gearwatch demo``: the main job on embedded defaults."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ._common import err, positive_float, print_json
from .analyze import print_alarms, print_summary

__all__ = ["register"]


def register(sub: Any) -> None:
    d = sub.add_parser(
        "demo",
        help="simulate a scuffing-rig run, analyze it and print the table (no arguments needed)",
        description="Simulate the paper-b scuffing rig at 1200 rpm / 20 N·m with the oil ramping "
        "40→80 °C, write it as MCAP, analyze it and print RMS/SD per temperature step.",
    )
    d.add_argument("--out", default="gearwatch-demo", help="output folder (default: %(default)s)")
    d.add_argument("--duration-s", type=positive_float, default=60.0, help="simulated seconds (default: %(default)s)")
    d.add_argument("--json", action="store_true", help="print the summary as one JSON document on stdout")
    d.set_defaults(func=run, compiles=True)


def run(args: argparse.Namespace) -> int:
    from twin import PAPER_B_RMS_RISE, PAPER_B_SD_RISE

    from ..config import builtin_configs, load_config
    from ..offline.analyze import run_analysis
    from ..offline.simulate import rig_run_spec, simulate_to_log

    t0 = time.perf_counter()
    config = load_config(builtin_configs()["scuffing-rig"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "scuffing-rig-1200rpm-20Nm-40to80C.mcap"
    spec = rig_run_spec(config, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(40.0, 80.0), duration_s=args.duration_s)
    err(
        f"simulating the scuffing rig (16/27 teeth) at 1200 rpm, 20 N·m, oil 40→80 °C, "
        f"{spec.duration_s:g} s at {spec.rate_hz:g} Hz ..."
    )
    simulate_to_log(config, spec, log, model="twin")
    err(f"wrote {log} ({log.stat().st_size / 1e6:.1f} MB); analyzing ...")
    res = run_analysis([str(log)], config, out)
    if args.json:
        print_json(res.summary)
        return 0
    print(
        f"gearwatch demo: scuffing rig, 1200 rpm, 20 N·m, oil 40→80 °C ({spec.duration_s:g} s simulated, "
        f"{len(res.table)} windows of {config.analysis.window_s:g} s)"
    )
    print_summary(res.summary)
    print_alarms(res.alarms)
    print(
        f"\npaper b (Zheng et al. 2025) measured at 1200 rpm / 20 N·m for 40→80 °C oil: "
        f"RMS +{100 * PAPER_B_RMS_RISE[(1200.0, 20.0)]:.2f} %, SD +{100 * PAPER_B_SD_RISE[(1200.0, 20.0)]:.2f} %"
        "\n(the run above is the 8-DOF twin with paper b's thermal stiffness; its coefficient E_t is not yet"
        " calibrated, so the rise agrees in direction, not yet in size)"
    )
    print(f"\nlog:      {log}\nfeatures: {res.parquet}\nreport:   {res.report}")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0
