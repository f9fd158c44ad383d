"""What every command shares: argument types that check values in the user's terms, the usage
error, loading a gearbox config, printing JSON."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

__all__ = [
    "UsageError",
    "err",
    "gearbox",
    "non_negative_float",
    "non_negative_int",
    "positive_float",
    "positive_int",
    "print_json",
    "range_a_b",
    "setting",
    "sweep_range",
    "write_png",
]


class UsageError(Exception):
    """A command was asked for something it cannot do; the message names the flag (exit 2)."""


def err(*args: object) -> None:
    """Print to stderr (stdout is kept for the result, and for the one JSON document of --json)."""
    print(*args, file=sys.stderr)


def writable_folder(flag: str, path: str) -> None:
    """That `path` can be made an output folder (a folder, or created inside the nearest folder
    above it that exists), checked by making a temporary folder there; a usage error naming the
    user's path and why not."""
    import shutil
    import tempfile
    from pathlib import Path

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"{flag} {path}: is a file, not a folder (the outputs go in a folder, created if missing)")
    above = p if p.exists() else next((a for a in p.absolute().parents if a.exists()), Path("/"))
    if not above.is_dir():
        raise UsageError(f"{flag} {path}: {above} is a file, not a folder")
    try:
        shutil.rmtree(tempfile.mkdtemp(prefix=".gearwatch-write-check-", dir=above))
    except OSError as exc:
        raise UsageError(f"{flag} {path}: cannot write in {above} ({exc.strerror or exc})") from None


def utc_time(time_ns: int) -> str:
    """A data time as a person reads it: ISO 8601 in UTC, to the millisecond.

    >>> utc_time(1739404824_250_000_000)
    '2025-02-13T00:00:24.250Z'
    """
    import datetime as dt

    t = dt.datetime.fromtimestamp(time_ns // 1_000_000_000, tz=dt.UTC).replace(microsecond=(time_ns % 1_000_000_000) // 1000)
    return t.strftime("%Y-%m-%dT%H:%M:%S.") + f"{t.microsecond // 1000:03d}Z"


def print_json(doc: Any) -> None:
    print(json.dumps(doc))


OVERLAY_HELP = (
    "; overlays (a calibration's) stack on it, in a repeated --gearbox or after commas: "
    "--gearbox rig.toml --gearbox cal.toml, or --gearbox rig.toml,cal.toml"
)


def add_gearbox_argument(p: Any, *, default: str | None = None, help_text: str | None = None) -> None:
    """``--gearbox CFG`` (required without a default), repeatable: the later files are overlays."""
    text = help_text or "gearbox config (path or shipped name)"
    if default is not None:
        text += f" (default: {default})"
    p.add_argument("--gearbox", action="append", required=default is None, metavar="CFG", help=text + OVERLAY_HELP)
    if default is not None:
        p.set_defaults(gearbox_default=default)


def gearbox_files(given: list[str]) -> list[str]:
    """The files of ``--gearbox`` values, each of which may list several after commas, in order."""
    return [f.strip() for text in given for f in text.split(",") if f.strip()]


def gearbox(name: str | list[str] | None, default: str | None = None) -> Any:
    """The gearbox config at a path, or a shipped one by name; later ones (a list, or after commas)
    are stacked on the first as overlays."""
    from ..config import load_config, resolve_config_path

    names = gearbox_files([name] if isinstance(name, str) else list(name or ([default] if default else [])))
    if not names:
        raise UsageError("--gearbox: a gearbox config is needed")
    return load_config(resolve_config_path(names[0]), [resolve_config_path(n) for n in names[1:]])


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (a speed, a duration, a rate)."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0 (got {text})")
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (got {text})")
    return value


def _whole(text: str, least: int) -> int:
    """A whole number >= `least`, or argparse's error naming what was given."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be >= {least} (got {text})")
    return value


def positive_int(text: str) -> int:
    """A whole number >= 1."""
    return _whole(text, 1)


def non_negative_int(text: str) -> int:
    """A whole number >= 0 (a random seed: numpy's generators refuse a negative one)."""
    return _whole(text, 0)


def range_a_b(text: str) -> tuple[float, float]:
    """A constant ``A`` or a ramp ``A:B``."""
    parts = text.split(":", 1)
    try:
        values = [_number(p) for p in parts]
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number or A:B (for example 40:80)") from None
    return (values[0], values[-1])


def episode(text: str) -> Any:
    """``START:END:TORQUE``: a torque episode of ``simulate``."""
    from ..offline.simulate import Episode

    try:
        a, b, tq = (_number(p) for p in text.split(":"))
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"{text!r}: expected START:END:TORQUE, for example 20:60:100") from None
    if not (0 <= a < b and tq >= 0):
        raise argparse.ArgumentTypeError(f"{text!r}: needs 0 <= START < END and TORQUE >= 0")
    return Episode(a, b, tq)


def sweep_range(text: str, example: str = "0.5:3.0:400") -> tuple[float, float, int]:
    """``A:B:N``: N values from A to B (`example`: one in the flag's own unit, for the message)."""
    try:
        a, b, n = text.split(":")
        lo, hi, count = _number(a), _number(b), int(n)
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"{text!r}: expected A:B:N, for example {example}") from None
    if count < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: N must be >= 1")
    return lo, hi, count


def setting(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` for a model parameter."""
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE, for example omega=1.6")
    try:
        return name.strip(), _number(value)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r}: {value!r} is not a number") from None


def write_png(path: str, data: bytes) -> None:
    """Write a figure where the user asked (atomically), and say where."""
    from pathlib import Path

    from ingest import atomic_write

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, data)
    err(f"plot: {out}")


def cluster_options(p: argparse.ArgumentParser, what: str) -> None:
    """``--workers N`` / ``--scheduler tcp://HOST:PORT``: run `what` on Dask (monitor.offline.distributed)."""
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=positive_int, metavar="N", help=f"run {what} on a local Dask cluster of N worker processes"
    )
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help=f"run {what} on a running Dask cluster")
