"""``gearwatch serve``: the streaming monitor service (monitor.service)."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import UsageError, err, positive_int

__all__ = ["register"]


def register(sub: Any) -> None:
    s = sub.add_parser(
        "serve",
        help="the streaming monitor service: live sources -> features, twin, alarms -> SQLite, MQTT, HTTP",
        description="Run one pipeline per gearbox on a live source, store frames, alarm events and the twin's "
        "state in SQLite (a restart continues from them), publish to an MQTT broker, and serve the HTTP API, "
        "Prometheus /metrics and the live dashboard. SIGTERM/SIGINT stop it cleanly; SIGHUP reloads the configs.",
        epilog="sources: replay://LOG?speed=4 (any log, at 4x real time; speed=0: as fast as possible), "
        "follow://RUN.mcap (a file being written), can://INTERFACE/CHANNEL[?dbc=FILE] (a python-can bus). "
        "Writes over HTTP (acknowledge, shelve, reload) need the token of GEARWATCH_API_TOKEN or --token-file.",
    )
    s.add_argument("--gearbox", action="append", required=True, metavar="CFG[,OVERLAY...]",
                   help="a gearbox config (path or shipped name), with overlays after commas; repeat it per gearbox")  # fmt: skip
    s.add_argument("--source", action="append", required=True, metavar="URI",
                   help="one source for all gearboxes, or one per --gearbox in the same order")  # fmt: skip
    s.add_argument("--http", default="127.0.0.1:8765", metavar="HOST:PORT",
                   help="where the HTTP API and dashboard listen (default: %(default)s, loopback; 'off': none)")  # fmt: skip
    s.add_argument(
        "--db",
        default="gearwatch-serve.sqlite",
        metavar="PATH",
        help="the store: a SQLite file or postgresql://... (default: %(default)s)",
    )
    s.add_argument("--mqtt", metavar="URI",
                   help="an MQTT broker: mqtt://HOST[:PORT][/ROOT] (topics under ROOT; default gearwatch)")  # fmt: skip
    s.add_argument("--token-file", metavar="FILE", help="a file whose first line is the API token (else GEARWATCH_API_TOKEN)")
    s.add_argument("--record", metavar="DIR",
                   help="record each gearbox's raw channels and results (features, twin, alarm limits, events) as "
                        "MCAP in DIR, one GEARBOX-START.mcap per run, for Foxglove")  # fmt: skip
    s.add_argument("--queue-items", type=positive_int, default=256, help="each gearbox's input queue (default: %(default)s)")
    s.add_argument("--log-format", choices=("text", "json"), default="text", help="log lines on stderr (default: %(default)s)")
    s.add_argument("--exit-when-done", action="store_true", help="stop when every source has ended (replays, tests)")
    s.set_defaults(func=run, compiles=True)


def run(args: argparse.Namespace) -> int:
    from ..service.sources import SourceError, parse_source

    # the arguments first, before the service's imports (the features, the twin): a usage error
    # answers at once
    try:
        sources = [parse_source(uri) for uri in args.source]
    except (SourceError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    from ..service.runtime import GearboxSpec, Service, configure_logging, parse_http_address, token_from
    from ._common import gearbox

    configure_logging(args.log_format)
    specs = []
    for text in args.gearbox:
        files = tuple(f.strip() for f in text.split(",") if f.strip())
        specs.append(GearboxSpec(files, gearbox(list(files))))
    try:
        http = None if args.http == "off" else parse_http_address(args.http)
        service = Service(specs, sources, db_path=args.db, http=http, mqtt_uri=args.mqtt,
                          token=token_from(path=args.token_file), queue_items=args.queue_items,
                          exit_when_done=args.exit_when_done, record_dir=args.record)  # fmt: skip
    except (SourceError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    if http is not None and http[0] not in ("127.0.0.1", "::1", "localhost"):
        err(f"warning: the HTTP API listens on {http[0]}, beyond this machine")
    return int(service.run())
