"""The ``gearwatch`` command line.

Every command has ``--help``. With ``--json`` a command prints one JSON document on stdout and
everything else on stderr. Exit codes: 0 success, 1 the work failed (a damaged log under
``--strict``, an unreadable file), 2 a usage or config error.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from ingest import IngestError

from .config import ConfigError, GearboxConfig, builtin_configs, load_config, resolve_config_path
from .twin_cli import TwinUsageError, add_twin_parser

__all__ = ["main"]


def _err(*args: object) -> None:
    print(*args, file=sys.stderr)


def _load(name: str) -> GearboxConfig:
    return load_config(resolve_config_path(name))


def _range(text: str) -> tuple[float, float]:
    try:
        if ":" in text:
            a, b = text.split(":", 1)
            return float(a), float(b)
        v = float(text)
        return v, v
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number or A:B (for example 40:80)") from None


def _print_summary_table(summary: dict[str, Any], out: Any = None) -> None:
    out = out or sys.stdout
    channels = summary.get("channels", {})
    for ch, c in channels.items():
        print(
            f"\n{ch}: RMS {c['rms_mean']:.4f} m/s², SD {c['sd_mean']:.4f} m/s², kurtosis {c['kurtosis_mean']:.3f}",
            file=out,
        )
        if c.get("mesh_expected_hz") is not None and c.get("mesh_measured_hz") is not None:
            print(
                f"  mesh frequency: expected {c['mesh_expected_hz']:.3f} Hz (z·n/60), measured "
                f"{c['mesh_measured_hz']:.3f} Hz, error {100 * c['mesh_error_rel']:+.4f} %",
                file=out,
            )
    steps = summary.get("temperature_steps")
    if isinstance(steps, dict):
        for ch, entry in steps.get("channels", {}).items():
            print(f"\n{ch} per {steps['step_c']:g} °C step of {steps['temperature_column']}:", file=out)
            print(
                f"  {'band °C':>11} {'windows':>7} {'RMS m/s²':>9} {'ΔRMS %':>8} {'SD m/s²':>9} {'ΔSD %':>8}", file=out
            )
            for r in entry["steps"]:
                band = f"{r['from_c']:.0f}–{r['to_c']:.0f}"
                print(
                    f"  {band:>11} {r['windows']:>7d} {r['rms']:>9.4f} {r['rms_change_pct']:>+8.2f} "
                    f"{r['sd']:>9.4f} {r['sd_change_pct']:>+8.2f}",
                    file=out,
                )
            fit = entry.get("fit", {})
            if fit:
                print(
                    f"  linear fit: RMS {fit['rms_rise_per_40k_pct']:+.2f} % and SD {fit['sd_rise_per_40k_pct']:+.2f} % "
                    "per 40 K",
                    file=out,
                )
    for log in summary.get("logs", []):
        q = log["quality"]
        if log["notes"] or q["errors"]:
            print(f"\ndata quality of {log['path']}:", file=out)
            for note in log["notes"]:
                print(f"  {note}", file=out)
            for e in q["errors"][:5]:
                print(f"  {e}", file=out)


def _cmd_analyze(args: argparse.Namespace) -> int:
    from .offline import run_analysis

    config = _load(args.gearbox)
    t0 = time.perf_counter()
    res = run_analysis(
        args.logs,
        config,
        args.out,
        constant_speed_rpm=args.speed_rpm,
        progress=None if not args.json else False,
        dbc=args.dbc,
        rate_hz=args.rate_hz,
        unit=args.unit,
        scale=args.scale,
    )
    damaged = [a.path for a in res.analyses if a.quality.truncated]
    for a in res.analyses:
        for e in a.quality.errors[:3]:
            _err(f"warning: {e}")
        if a.quality.truncated:
            _err(f"warning: {a.path} is damaged; analyzed the readable {a.duration_s:.2f} s ({len(a.frames)} windows)")
    if args.json:
        print(json.dumps(res.summary))
    else:
        print(f"analyzed {len(args.logs)} log(s), {len(res.table)} windows in {time.perf_counter() - t0:.1f} s")
        _print_summary_table(res.summary)
        print(f"\nfeatures: {res.parquet}\nsummary:  {res.summary_json}\nreport:   {res.report}")
    return 1 if (args.strict and damaged) else 0


def _spec_from(
    config: GearboxConfig, speed_rpm: float, torque_nm: float, oil: tuple[float, float], duration_s: float, seed: int
) -> Any:
    from twin import RigRunSpec

    accel = config.sensors_of("accelerometer")[0]
    return RigRunSpec(
        pinion_teeth=config.geometry.pinion_teeth,
        gear_teeth=config.geometry.gear_teeth,
        speed_rpm=speed_rpm,
        torque_nm=torque_nm,
        oil_temp_start_c=oil[0],
        oil_temp_end_c=oil[1],
        duration_s=duration_s,
        rate_hz=accel.rate_hz or 20000.0,
        seed=seed,
    )


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .simulate import simulate_to_log

    config = _load(args.gearbox)
    spec = _spec_from(config, args.speed_rpm, args.torque_nm, args.oil_temp_c, args.duration_s, args.seed)
    path = simulate_to_log(config, spec, args.out, model=args.model)
    _err(f"wrote {path} ({spec.duration_s:g} s at {spec.rate_hz:g} Hz, {spec.speed_rpm:g} rpm, {spec.torque_nm:g} N·m)")
    if args.json:
        print(json.dumps({"out": str(path), "bytes": path.stat().st_size}))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .offline import run_analysis
    from .simulate import simulate_to_log

    t0 = time.perf_counter()
    config = load_config(builtin_configs()["scuffing-rig"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "scuffing-rig-1200rpm-20Nm-40to80C.mcap"
    spec = _spec_from(config, 1200.0, 20.0, (40.0, 80.0), args.duration_s, 0)
    _err(
        f"simulating the scuffing rig (16/27 teeth) at 1200 rpm, 20 N·m, oil 40→80 °C, "
        f"{spec.duration_s:g} s at {spec.rate_hz:g} Hz ..."
    )
    simulate_to_log(config, spec, log, model="twin")
    _err(f"wrote {log} ({log.stat().st_size / 1e6:.1f} MB); analyzing ...")
    res = run_analysis([str(log)], config, out)
    summary = res.summary
    if args.json:
        print(json.dumps(summary))
        return 0
    from twin import PAPER_B_RMS_RISE, PAPER_B_SD_RISE

    print(
        f"gearwatch demo: scuffing rig, 1200 rpm, 20 N·m, oil 40→80 °C ({spec.duration_s:g} s simulated, "
        f"{len(res.table)} windows of {config.analysis.window_s:g} s)"
    )
    _print_summary_table(summary)
    print(
        f"\npaper b (Zheng et al. 2025) measured at 1200 rpm / 20 N·m for 40→80 °C oil: "
        f"RMS +{100 * PAPER_B_RMS_RISE[(1200.0, 20.0)]:.2f} %, SD +{100 * PAPER_B_SD_RISE[(1200.0, 20.0)]:.2f} %"
        "\n(the run above is the 8-DOF twin with paper b's thermal stiffness; its coefficient E_t is not yet"
        " calibrated, so the rise agrees in direction, not yet in size)"
    )
    print(f"\nlog:      {log}\nfeatures: {res.parquet}\nreport:   {res.report}")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_config_check(args: argparse.Namespace) -> int:
    results = []
    bad = 0
    for name in args.configs:
        path = resolve_config_path(name)
        try:
            cfg = load_config(path)
            results.append({"config": str(path), "ok": True, "gearbox": cfg.id, "problems": []})
            if not args.json:
                print(
                    f"{path}: ok ({cfg.id}: {cfg.geometry.pinion_teeth}/{cfg.geometry.gear_teeth} teeth, "
                    f"{len(cfg.sensors)} sensors, {len(cfg.alarms)} alarm limits)"
                )
        except ConfigError as exc:
            bad += 1
            results.append({"config": str(path), "ok": False, "problems": [str(p) for p in exc.problems]})
            if not args.json:
                print(f"{path}: {len(exc.problems)} problem(s)")
                for p in exc.problems:
                    print(f"  {p}")
    if args.json:
        print(json.dumps({"ok": bad == 0, "configs": results}))
    return 2 if bad else 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from .inspect import inspect_log

    report = inspect_log(args.log, dbc=args.dbc, rate_hz=args.rate_hz)
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"{report['path']}: {report['bytes']} bytes, {report['messages']} messages, {report['duration_s']:.3f} s")
    for cid in report.get("can_ids", []):
        kind = ("extended" if cid["extended"] else "standard") + (" FD" if cid["fd"] else "")
        name = f" {cid['message']}" if "message" in cid else ""
        print(f"  {cid['id']}{name}: {cid['frames']} frames ({kind}), {cid['rate_hz']:.4g} Hz, bytes {cid['lengths']}")
        for sig in cid.get("signals", []):
            rng = f" [{sig['min']:.6g} .. {sig['max']:.6g}]" if sig["values"] else ""
            print(f"      {sig['name']}: {sig['values']} values{rng} {sig['unit']}")
    for m in report.get("messages_by_pgn_or_transport", []):
        print(f"  {m['id']} {m['message']} (by PGN or transport protocol):")
        for sig in m["signals"]:
            rng = f" [{sig['min']:.6g} .. {sig['max']:.6g}]" if sig["values"] else ""
            print(f"      {sig['name']}: {sig['values']} values{rng} {sig['unit']}")
    for ch in report.get("channels", []):
        rate = f", {ch['rate_hz']:g} Hz" if ch.get("rate_hz") else ""
        samples = f", {ch['samples']} samples" if ch.get("samples") else ""
        print(
            f"  {ch['topic']}: {ch['messages']} messages [{ch['schema']} / {ch['encoding']}]{samples}{rate}"
            f"{', unit ' + ch['unit'] if ch.get('unit') else ''}"
        )
    q = report["quality"]
    print("data quality: " + ("clean" if q["clean"] else "problems"))
    for reason, n in q["skipped_by_reason"].items():
        print(f"  skipped {n}: {reason}")
    for e in q["errors"][:10]:
        print(f"  {e}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gearwatch",
        description="Condition monitoring of gearbox vibration with a physics twin of a spiral bevel gear pair.",
        epilog=f"shipped gearbox configs (use the name or a path): {', '.join(sorted(builtin_configs()))}",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    d = sub.add_parser(
        "demo",
        help="simulate a scuffing-rig run, analyze it and print the table (no arguments needed)",
        description="Simulate the paper-b scuffing rig at 1200 rpm / 20 N·m with the oil ramping "
        "40→80 °C, write it as MCAP, analyze it and print RMS/SD per temperature step.",
    )
    d.add_argument("--out", default="gearwatch-demo", help="output folder (default: %(default)s)")
    d.add_argument("--duration-s", type=float, default=60.0, help="simulated seconds (default: %(default)s)")
    d.add_argument("--json", action="store_true", help="print the summary as one JSON document on stdout")
    d.set_defaults(func=_cmd_demo)

    a = sub.add_parser(
        "analyze",
        help="features, summary and HTML report of rig logs",
        description="Analyze rig logs: a Parquet feature table, a JSON summary and an HTML report.",
    )
    a.add_argument(
        "logs",
        nargs="+",
        metavar="LOG",
        help="rig log(s): .mcap (or a folder of one split recording), CAN logs (.blf .asc .log .trc), "
        "arrays (.csv .wav .mat .npy)",
    )
    a.add_argument(
        "--rate-hz", type=float, default=None, help="sampling rate of array files (default: the file's, else the sensor's)"
    )
    a.add_argument("--unit", default=None, help="unit of array values, e.g. m/s^2 or g (default: the sensor's unit)")
    a.add_argument("--scale", type=float, default=1.0, help="factor on array values (WAV: on the +-1 full scale)")
    a.add_argument("--dbc", metavar="FILE", help="DBC for CAN logs (default: the config's [gearbox] dbc)")
    a.add_argument("--gearbox", required=True, metavar="CFG", help="gearbox config (path or shipped name)")
    a.add_argument("--out", default="gearwatch-out", metavar="DIR", help="output folder (default: %(default)s)")
    a.add_argument(
        "--speed-rpm",
        type=float,
        default=None,
        help="constant pinion-side speed to assume when the log has no speed channel",
    )
    a.add_argument(
        "--strict", action="store_true", help="exit 1 when a log is damaged (the readable part is still analyzed)"
    )
    a.add_argument("--json", action="store_true", help="print the summary as one JSON document on stdout")
    a.set_defaults(func=_cmd_analyze)

    s = sub.add_parser(
        "simulate",
        help="write a simulated rig log",
        description="Simulate a rig run with the rig signal model and write it as a rig log.",
    )
    s.add_argument("--gearbox", required=True, metavar="CFG", help="gearbox config (path or shipped name)")
    s.add_argument("--speed-rpm", type=float, required=True, help="pinion speed (rpm)")
    s.add_argument("--torque-nm", type=float, required=True, help="pinion torque (N·m)")
    s.add_argument(
        "--oil-temp-c",
        type=_range,
        default=(40.0, 40.0),
        metavar="A[:B]",
        help="oil temperature, constant or ramping from A to B (°C; default 40)",
    )
    s.add_argument("--duration-s", type=float, default=30.0, help="seconds (default: %(default)s)")
    s.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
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
    s.set_defaults(func=_cmd_simulate)

    i = sub.add_parser(
        "inspect",
        help="what a log holds, and its data quality",
        description="List a log's channels with message counts, schemas, rates and time span (a CAN "
        "log: its ids, decoded with --dbc), and its data-quality report, without analyzing it.",
    )
    i.add_argument("log", metavar="LOG")
    i.add_argument("--dbc", metavar="FILE", help="decode a CAN log's frames with this DBC (signal names, units, ranges)")
    i.add_argument("--rate-hz", type=float, default=None, help="sampling rate of an array file that does not hold one")
    i.add_argument("--json", action="store_true", help="print the report as one JSON document on stdout")
    i.set_defaults(func=_cmd_inspect)

    c = sub.add_parser("config", help="gearbox config tools", description="Gearbox config tools.")
    csub = c.add_subparsers(dest="config_command", metavar="SUBCOMMAND")
    cc = csub.add_parser(
        "check",
        help="validate configs, reporting every problem",
        description="Validate gearbox configs and report every problem in each.",
    )
    cc.add_argument("configs", nargs="+", metavar="CFG")
    cc.add_argument("--json", action="store_true", help="print the result as one JSON document on stdout")
    cc.set_defaults(func=_cmd_config_check)

    add_twin_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help(sys.stderr)
        return 2
    try:
        code: int = args.func(args)
        return code
    except (ConfigError, TwinUsageError) as exc:
        _err(f"error: {exc}")
        return 2
    except IngestError as exc:
        _err(f"error: {exc}")
        return 1
    except (OSError, ValueError) as exc:
        _err(f"error: {exc}")
        return 1
    except KeyboardInterrupt:
        _err("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
