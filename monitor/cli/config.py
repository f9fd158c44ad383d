"""``gearwatch config check``: validate gearbox configs, every problem at once."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import print_json

__all__ = ["register"]


def register(sub: Any) -> None:
    c = sub.add_parser("config", help="gearbox config tools", description="Gearbox config tools.")
    csub = c.add_subparsers(dest="config_command", metavar="SUBCOMMAND")
    cc = csub.add_parser(
        "check",
        help="validate configs, reporting every problem",
        description="Validate gearbox configs and report every problem in each.",
    )
    cc.add_argument("configs", nargs="+", metavar="CFG")
    cc.add_argument("--json", action="store_true", help="print the result as one JSON document on stdout")
    cc.set_defaults(func=check)


def check(args: argparse.Namespace) -> int:
    from ..config import ConfigError, load_config, resolve_config_path

    results = []
    for name in args.configs:
        path = resolve_config_path(name)
        try:
            cfg = load_config(path)
        except ConfigError as exc:
            results.append({"config": str(path), "ok": False, "problems": [str(p) for p in exc.problems]})
            if not args.json:
                print(f"{path}: {len(exc.problems)} problem(s)")
                for p in exc.problems:
                    print(f"  {p}")
            continue
        twin = [str(p) for p in cfg.twin_missing]
        results.append({"config": str(path), "ok": True, "gearbox": cfg.id, "problems": [], "missing_for_twin": twin})
        if not args.json:
            g = cfg.geometry
            pair = f"{g.pinion_teeth}/{g.gear_teeth} teeth" if g is not None else "no gear mesh"
            note = f"; {len(twin)} key(s) the twin would need are not given" if twin else ""
            print(f"{path}: ok ({cfg.id}: {pair}, {len(cfg.sensors)} sensors, {len(cfg.alarms)} alarm limits{note})")
    bad = sum(not r["ok"] for r in results)
    if args.json:
        print_json({"ok": bad == 0, "configs": results})
    return 2 if bad else 0
