"""``gearwatch config check``: validate gearbox configs, every problem at once."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import positive_float, print_json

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
    cn = csub.add_parser(
        "new",
        help="print a commented starting config for a new gearbox",
        description="Print a gearbox config that analyzes as it is (redirect it to a file), with the optional "
        "sections commented: gearwatch config new --teeth 23:37 --accelerometer ch1 > my.toml",
    )
    cn.add_argument("--id", default="my-gearbox", help="the gearbox id (default: %(default)s)")
    cn.add_argument("--teeth", type=_teeth, default=None, metavar="Z1:Z2", help="pinion and gear teeth (none: no gear mesh)")
    cn.add_argument("--accelerometer", action="append", metavar="TOPIC", help="an accelerometer's topic or column (repeatable)")
    cn.add_argument("--rate-hz", type=positive_float, default=20000.0, help="the accelerometers' rate (default: %(default)s)")
    cn.add_argument("--unit", default="m/s^2", choices=("m/s^2", "g"), help="the accelerometers' unit (default: %(default)s)")
    cn.set_defaults(func=new)
    cr = csub.add_parser("reference", help="print every config key with its unit and default (Markdown)")
    cr.set_defaults(func=reference)


def _teeth(text: str) -> tuple[int, int]:
    try:
        z1, z2 = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected Z1:Z2, for example 23:37") from None
    if z1 < 5 or z2 < 5:
        raise argparse.ArgumentTypeError(f"{text!r}: a gear has at least 5 teeth")
    return z1, z2


def new(args: argparse.Namespace) -> int:
    from ..config.template import config_template

    print(config_template(args.id, teeth=args.teeth, accelerometers=args.accelerometer or ["accel"], rate_hz=args.rate_hz,
                          unit=args.unit), end="")  # fmt: skip
    return 0


def reference(args: argparse.Namespace) -> int:
    from ..config.template import config_reference

    print(config_reference(), end="")
    return 0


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
            print(f"{path}: ok ({cfg.id}: {pair}, {len(cfg.sensors)} sensors, {len(cfg.alarms)} alarm rules{note})")
            for t in twin:  # named, not only counted (the twin commands and the scuffing rating need them)
                print(f"  {t}")
    bad = sum(not r["ok"] for r in results)
    if args.json:
        print_json({"ok": bad == 0, "configs": results})
    return 2 if bad else 0
