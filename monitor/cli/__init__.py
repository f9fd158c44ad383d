"""The ``gearwatch`` command line: one module per command group, each a thin handler.

Every command has ``--help``. With ``--json`` a command prints one JSON document on stdout and
everything else on stderr. Exit codes: 0 done; 1 the work failed (nothing readable, a damaged log
under ``--strict``, an output or store that cannot be written); 2 a usage or config error (the flag
or key named); 3 ``analyze --fail-on`` saw an alarm of that severity raised (and nothing failed).
A programming error is not dressed up as a user error: it shows its traceback.

Compiled kernels are cached per user (``$XDG_CACHE_HOME/gearwatch/numba``, or ``NUMBA_CACHE_DIR``
when set), never beside the installed code, so a second process does not recompile and an install
leaves nothing behind in site-packages.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import alarms, analyze, config, demo, inspect, serve, simulate, twin
from ._common import UsageError, err

__all__ = ["build_parser", "kernel_cache_dir", "main"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_ALARM = 0, 1, 2, 3


def build_parser() -> argparse.ArgumentParser:
    from ..config.loader import builtin_configs

    p = argparse.ArgumentParser(
        prog="gearwatch",
        description="Condition monitoring of gearbox vibration with a physics twin of a spiral bevel gear pair.",
        epilog=f"shipped gearbox configs (use the name or a path): {', '.join(sorted(builtin_configs()))}. "
        "Exit codes: 0 done, 1 the work failed, 2 a usage or config error, "
        "3 an alarm of the --fail-on severity was raised (analyze).",
        allow_abbrev=False,
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for group in (demo, analyze, simulate, inspect, config, twin, alarms, serve):
        group.register(sub)
    _no_abbreviations(p)
    return p


def _no_abbreviations(parser: argparse.ArgumentParser) -> None:
    """No command takes a prefix of an option (``--db`` must not be read as ``--dbc``)."""
    parser.allow_abbrev = False
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _no_abbreviations(child)


def _unrecognized(parser: argparse.ArgumentParser, args: argparse.Namespace, extra: list[str]) -> None:
    """Exit 2 through the deepest command parser `args` chose (its usage, not the top level's),
    naming each unknown option's nearest known one (``--fail`` -> ``--fail-on``)."""
    import difflib

    chosen = parser
    while True:
        sub = next((a for a in chosen._actions if isinstance(a, argparse._SubParsersAction)), None)
        name = getattr(args, sub.dest, None) if sub is not None and sub.dest != argparse.SUPPRESS else None
        if sub is None or name not in sub.choices:
            break
        chosen = sub.choices[name]
    known = [o for a in chosen._actions for o in a.option_strings]
    hints = []
    for token in extra:
        flag = token.split("=", 1)[0]
        near = difflib.get_close_matches(flag, known, n=1, cutoff=0.6) if flag.startswith("-") else []
        if near:
            hints.append(f"{flag}: did you mean {near[0]}?")
    chosen.error(f"unrecognized arguments: {' '.join(extra)}" + (f" ({'; '.join(hints)})" if hints else ""))


def kernel_cache_dir() -> Path:
    """Where compiled numerical kernels are cached: ``NUMBA_CACHE_DIR``, else the user's cache."""
    from ..core.cache import user_cache_dir

    return user_cache_dir("numba", "NUMBA_CACHE_DIR")


_announcing: list[object] = []  # the one listener of this process, once registered


def _announce_compilation(cache: Path) -> None:
    """Say so, once, when a numerical kernel is compiled rather than loaded from the cache (numba
    reports a compilation as its ``numba:compile`` event; a cache hit is no compilation)."""
    if _announcing:
        return
    from numba.core import event

    class Announce(event.Listener):
        said = False

        def on_start(self, ev: object) -> None:
            if not self.said:
                self.said = True
                err(f"compiling numerical kernels not compiled before (cached in {cache}) ...")

        def on_end(self, ev: object) -> None:
            pass

    listener = Announce()
    event.register("numba:compile", listener)
    _announcing.append(listener)


def _gets_to_its_kernels(args: argparse.Namespace) -> bool:
    """Whether the command will get as far as its kernels: the logs it names exist and its
    ``--gearbox`` loads. Otherwise it fails at once with its own message, not after a first-run
    compilation (``analyze missing.mcap`` compiled for 30 s before saying "no such file")."""
    from ..config import ConfigError
    from ._common import gearbox

    if any(not os.path.exists(p) for p in getattr(args, "logs", None) or []):
        return False
    if getattr(args, "gearbox", None):
        try:
            gearbox(args.gearbox)
        except (UsageError, ConfigError, OSError):
            return False
    return True


def _compile_ahead(cache: Path, kernel_set: str, args: argparse.Namespace) -> None:
    """Compile the command's kernel set at once, the first time (:mod:`monitor.core.kernels`),
    saying what and how long; then a stamp in the cache. ``GEARWATCH_COMPILE_AHEAD=0`` leaves
    each kernel to compile on its first call (the test suite: each worker calls a few)."""
    if os.environ.get("GEARWATCH_COMPILE_AHEAD", "1") == "0":
        return
    from ..core.kernels import KERNEL_SETS, compile_set, compiled_stamp

    stamp = compiled_stamp(cache, kernel_set)
    if stamp.exists() or not _gets_to_its_kernels(args):  # the config is loaded only on a first run
        return
    what, about_s, _ = KERNEL_SETS[kernel_set]
    err(f"compiling {what}, once for this and later runs (about {about_s:.0f} s on a 2-core machine; cached in {cache}) ...")
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(desc="compiling", unit="kernel", file=sys.stderr, leave=False)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        n, seconds = compile_set(kernel_set, progress)
    finally:
        if bar is not None:
            bar.close()
    err(f"compiled {n} kernels in {seconds:.0f} s")
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(f"{kernel_set}: {n} kernels compiled in {seconds:.1f} s\n")
    except OSError:
        pass  # a cache that cannot be written: numba compiled in memory, and will again next time


def main(argv: list[str] | None = None) -> int:
    """Run one command; Ctrl-C at any moment (imports and kernel compilation included) exits 130."""
    try:
        return _run(argv)
    except KeyboardInterrupt:
        err("interrupted")
        return 130


def _run(argv: list[str] | None) -> int:
    cache = kernel_cache_dir()
    os.environ.setdefault("NUMBA_CACHE_DIR", str(cache))  # read by numba when it is first imported
    from ..core.cache import NUMBA_LOCATORS

    os.environ.setdefault("NUMBA_CACHE_LOCATOR_CLASSES", NUMBA_LOCATORS)  # one cache wherever gearwatch is installed
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # said by the command's own parser, with the option the user likely meant
        _unrecognized(parser, args, extra)
    if not hasattr(args, "func"):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    from ingest.errors import IngestError
    from twin.errors import TwinError

    from ..config import ConfigError
    from ..offline.distributed import ClusterError
    from ..store.errors import StoreError

    kernel_set = getattr(args, "compiles", False)
    if kernel_set:
        _compile_ahead(cache, "analysis" if kernel_set is True else str(kernel_set), args)
        _announce_compilation(cache)
    try:
        code: int = args.func(args)
    except (UsageError, ConfigError) as exc:
        err(f"error: {exc}")
        return EXIT_USAGE
    except (IngestError, StoreError, TwinError) as exc:  # the twin's own checks: the work failed, said so
        err(f"error: {exc}")
        return EXIT_FAILED
    except ClusterError as exc:  # --workers/--scheduler: a bad start method is usage, no scheduler a failure
        err(f"error: {exc}")
        return EXIT_USAGE if isinstance(exc, ValueError) else EXIT_FAILED
    except OSError as exc:
        if exc.filename is None:  # not about a file the user named: a real fault
            raise
        err(f"error: {exc.strerror or exc}: {exc.filename}")
        return EXIT_FAILED
    return code
