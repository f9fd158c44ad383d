"""``gearwatch serve``: the streaming monitor service (monitor.service)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ._common import UsageError, err, positive_int

__all__ = ["gearbox_specs", "register"]


def register(sub: Any) -> None:
    s = sub.add_parser(
        "serve",
        help="the streaming monitor service: live sources -> features, twin, alarms -> SQLite, MQTT, HTTP",
        description="Run one pipeline per gearbox on a live source, store frames, alarm events and the twin's "
        "state in SQLite (a restart continues from them), publish to an MQTT broker, and serve the HTTP API, "
        "Prometheus /metrics and the live dashboard. SIGTERM/SIGINT stop it cleanly; SIGHUP reloads the configs.",
        epilog="sources: replay://LOG?speed=4 (any log, at 4x real time; speed=0: as fast as possible; &loop=N: "
        "N passes end to end, a soak test), "
        "follow://RUN.mcap (a file being written), can://INTERFACE/CHANNEL[?dbc=FILE] (a python-can bus). "
        "Writes over HTTP (acknowledge, shelve, reload) need the token of GEARWATCH_API_TOKEN or --token-file.",
    )
    s.add_argument("--gearbox", action="append", required=True, metavar="CFG[,OVERLAY...]",
                   help="the gearbox config (path or shipped name); overlays after commas or in a repeated --gearbox, "
                        "as in every command")  # fmt: skip
    s.add_argument("--add-gearbox", action="append", default=[], metavar="CFG[,OVERLAY...]",
                   help="another gearbox in the same service (repeat it per gearbox), overlays after commas")  # fmt: skip
    s.add_argument("--source", action="append", required=True, metavar="URI",
                   help="one source for all gearboxes, or one per gearbox (--gearbox, then each --add-gearbox)")  # fmt: skip
    s.add_argument("--http", default="127.0.0.1:8765", metavar="HOST:PORT",
                   help="where the HTTP API and dashboard listen (default: %(default)s, loopback; 'off': none)")  # fmt: skip
    s.add_argument(
        "--db",
        default="gearwatch-serve.sqlite",
        metavar="PATH",
        help="the store: a SQLite file or postgresql://... (default: %(default)s)",
    )
    s.add_argument("--mqtt", metavar="URI",
                   help="an MQTT broker: mqtt://[USER@]HOST[:PORT][/ROOT] (topics under ROOT; default gearwatch), or "
                        "over TLS mqtts://...[?ca=CA.pem][&cert=C.pem&key=K.pem] (port 8883 unless given)")  # fmt: skip
    s.add_argument("--mqtt-password-file", metavar="FILE",
                   help="the broker password, the file's first line (else GEARWATCH_MQTT_PASSWORD; a password in the "
                        "URI shows in ps); the user name from the URI or GEARWATCH_MQTT_USERNAME")  # fmt: skip
    s.add_argument("--token-file", metavar="FILE", help="a file whose first line is the API token (else GEARWATCH_API_TOKEN)")
    s.add_argument("--read-token-file", metavar="FILE",
                   help="a file whose first line is the read token (else GEARWATCH_READ_TOKEN): every read but "
                        "/api/health then needs it (or the API token), as a Bearer header or the dashboard's cookie "
                        "(open /?token=READ_TOKEN once)")  # fmt: skip
    s.add_argument("--open-reads", action="store_true",
                   help="serve reads without a token on a non-loopback --http address (refused without it or a read "
                        "token: the events, trends and /metrics would be open to anyone who reaches the port)")  # fmt: skip
    s.add_argument("--allowed-host", action="append", default=[], metavar="NAME",
                   help="a host name clients may call the service by (the Host header; repeat it). IP addresses, "
                        "localhost and this machine's names are always allowed; any other name is refused (421), "
                        "which stops DNS rebinding")  # fmt: skip
    s.add_argument("--tls-cert", metavar="PEM", help="serve HTTPS with this certificate chain (with --tls-key)")
    s.add_argument("--tls-key", metavar="PEM", help="the certificate's private key")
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
    from ..service.runtime import Service, ServiceStartError, configure_logging, parse_http_address, tls_context
    from ..service.tokens import READ_TOKEN_ENV, is_loopback, token_from

    configure_logging(args.log_format)
    specs = gearbox_specs(args.gearbox, args.add_gearbox)
    try:
        http = None if args.http == "off" else parse_http_address(args.http)
        read_token = token_from(READ_TOKEN_ENV, path=args.read_token_file)
        if http is not None and not is_loopback(http[0]) and read_token is None and not args.open_reads:
            raise ValueError(
                f"--http {args.http}: beyond this machine, reads (events, trends, /metrics) need a read token "
                "(--read-token-file or GEARWATCH_READ_TOKEN), or --open-reads to serve them to anyone who reaches the port"
            )
        if (args.tls_cert is None) != (args.tls_key is None):
            raise ValueError("--tls-cert and --tls-key go together (the certificate chain and its private key)")
        tls = tls_context(args.tls_cert, args.tls_key) if args.tls_cert else None
        service = Service(specs, sources, db_path=args.db, http=http, mqtt_uri=args.mqtt,
                          token=token_from(path=args.token_file), queue_items=args.queue_items,
                          exit_when_done=args.exit_when_done, record_dir=args.record, read_token=read_token,
                          allowed_hosts=tuple(args.allowed_host), tls=tls,
                          mqtt_password_file=args.mqtt_password_file)  # fmt: skip
    except (SourceError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    if http is not None and not is_loopback(http[0]):
        err(f"warning: the HTTP API listens on {http[0]}, beyond this machine"
            + ("" if tls else " (plain HTTP: give --tls-cert/--tls-key, or put a TLS proxy before it)"))  # fmt: skip
    try:
        return int(service.run())
    except ServiceStartError as exc:
        err(f"error: {exc}")
        return 1


def gearbox_specs(first: list[str], more: list[str]) -> list[Any]:
    """The service's gearboxes: ``--gearbox`` (its files, repeated or after commas, the first a
    config and the rest overlays: the one meaning ``--gearbox`` has in every command), then each
    ``--add-gearbox``. A repeated ``--gearbox`` naming a whole config of another gearbox -- what
    it meant to ``serve`` before -- is refused, with the flag that does it."""
    from ..config import ConfigError, load_config, resolve_config_path
    from ..service.runtime import GearboxSpec
    from ._common import gearbox, gearbox_files

    files = gearbox_files(first)
    base = gearbox(files[:1])
    for f in files[1:]:
        try:
            other = load_config(resolve_config_path(f))
        except ConfigError:
            continue  # not a whole config: an overlay
        if other.id != base.id:
            raise UsageError(
                f"--gearbox {f}: a whole config of gearbox {other.id!r}, stacked as an overlay on {base.id!r} "
                f"(a repeated --gearbox stacks overlays, as in every command); another gearbox is --add-gearbox {f}"
            )
    specs = [GearboxSpec(tuple(files), gearbox(files) if len(files) > 1 else base)]
    for text in more:
        extra = gearbox_files([text])
        specs.append(GearboxSpec(tuple(extra), gearbox(extra)))
    for spec in specs:  # a share of a life is known only when the life is over (analyze)
        shared = [n for n, r in spec.config.alarms.items() if r.learn is not None and math.isfinite(r.learn.share)]
        if shared:
            raise UsageError(
                f"--gearbox {','.join(spec.files)}: [alarms.{shared[0]}] baseline_share is a share of a whole life, "
                "which a live service does not know; give baseline_s (a time span) or baseline_windows"
            )
    return specs
