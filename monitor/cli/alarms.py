"""``gearwatch alarms``: the alarms an alarm store holds, and an operator's actions on them."""

from __future__ import annotations

import argparse
from typing import Any

from ..store.errors import StoreError
from ._common import UsageError, err, positive_float, positive_int, print_json, utc_time

__all__ = ["register"]

_ACTIONS = {
    "ack": ("acknowledge", "acknowledge an alarm (resets a latched one)"),
    "shelve": ("shelve", "shelve an alarm: not annunciated until unshelved or the shelf expires"),
    "unshelve": ("unshelve", "unshelve an alarm"),
    "disable": ("remove_from_service", "take an alarm out of service"),
    "enable": ("return_to_service", "return an alarm to service"),
}


def _common(p: Any, *, alarm: bool) -> None:
    p.add_argument("--db", required=True, metavar="FILE", help="the alarm store (SQLite) that analyze --db wrote")
    p.add_argument("--gearbox", metavar="ID", default=None, help="the gearbox id (default: the store's only gearbox)")
    if alarm:
        p.add_argument("alarm", metavar="ALARM", help="the alarm's name (its [alarms.NAME] section)")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")


def register(sub: Any) -> None:
    a = sub.add_parser(
        "alarms",
        help="list, show, acknowledge and shelve stored alarms",
        description="The alarms of an alarm store (analyze --db FILE) and operator actions on them. "
        "States follow ISA-18.2: normal, unacknowledged, acknowledged, rtn_unacknowledged, latched, shelved, "
        "suppressed_by_design, out_of_service. An action's time is the gearbox's last evaluated window.",
    )
    s = a.add_subparsers(dest="alarms_command", metavar="ACTION", required=True)
    p = s.add_parser("list", help="each alarm's state", description="Each stored alarm's state, severity and raise count.")
    _common(p, alarm=False)
    p.add_argument("--active", action="store_true", help="only alarms not in the normal state")
    p.set_defaults(func=run_list)
    p = s.add_parser("show", help="one alarm's state and events", description="One alarm's state and its events.")
    _common(p, alarm=True)
    p.add_argument("--limit", type=positive_int, default=50, help="the last N events (default: %(default)s)")
    p.set_defaults(func=run_show)
    for name, (action, what) in _ACTIONS.items():
        p = s.add_parser(name, help=what, description=what[0].upper() + what[1:] + ".")
        _common(p, alarm=True)
        p.add_argument("--note", default="", help="a note for the event (why)")
        p.add_argument("--operator", default=None, metavar="NAME", help="who acts (default: the login name)")
        p.add_argument("--token-file", metavar="FILE", default=None,
                       help="the API token of the service that writes the gearbox, when one runs: the action goes "
                            "through its HTTP API (else GEARWATCH_API_TOKEN)")  # fmt: skip
        p.add_argument("--cafile", metavar="FILE", default=None,
                       help="the certificate (PEM) that signed the service's HTTPS certificate, a self-signed one "
                            "itself, when the system's do not (else SSL_CERT_FILE)")  # fmt: skip
        if name == "shelve":
            group = p.add_mutually_exclusive_group(required=True)
            group.add_argument("--for-s", type=shelf_seconds, metavar="SECONDS", help="shelve for this long (frame time)")
            group.add_argument("--until-unshelved", action="store_true", help="a one-shot shelve, until unshelve")
        p.set_defaults(func=run_action, action=action)


def _login() -> str:
    import getpass

    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no login name (a container without a passwd entry)
        return "operator"


def shelf_seconds(text: str) -> float:
    """``--for-s``: a shelf's length, > 0 and at most the engine's longest duration."""
    from ..alarms.rules import MAX_DURATION_S

    value = positive_float(text)
    if value > MAX_DURATION_S:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_DURATION_S:g} s (got {text})")
    return value


def _open(args: argparse.Namespace) -> Any:
    from pathlib import Path

    from ..store.backends import is_database_url, open_store

    if not is_database_url(args.db) and not Path(args.db).is_file():  # a PostgreSQL URL is opened as it is
        raise UsageError(f"--db {args.db}: no such alarm store (analyze --db {args.db} writes one)")
    return open_store(args.db)


def run_list(args: argparse.Namespace) -> int:
    from ..store.actions import resolve_gearbox

    with _open(args) as store:
        gearbox = resolve_gearbox(store, args.gearbox) if args.gearbox else None
        rows = [r for r in store.alarm_states(gearbox) if not args.active or r["state"] != "normal"]
    if args.json:
        print_json({"alarms": rows})
        return 0
    print(f"{'gearbox':<18} {'alarm':<20} {'state':<20} {'severity':<8} {'raised':>6}  last value")
    for r in rows:
        last = "" if r["last_value"] is None else f"{r['last_value']:.4g}"
        print(f"{r['gearbox']:<18} {r['alarm']:<20} {r['state']:<20} {r['severity'] or '-':<8} {r['raised']:>6}  {last}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from ..store.actions import resolve_gearbox, unknown_alarm

    with _open(args) as store:
        gearbox = resolve_gearbox(store, args.gearbox)
        states = store.alarm_states(gearbox)
        state = next((r for r in states if r["alarm"] == args.alarm), None)
        if state is None:
            raise UsageError(unknown_alarm(gearbox, args.alarm, [r["alarm"] for r in states]))
        events = store.events(gearbox, args.alarm, limit=args.limit)
    if args.json:
        print_json({"state": state, "events": [e.to_dict() for e in events]})
        return 0
    print(f"{gearbox} / {args.alarm}: {state['state']} {state['severity']} (raised {state['raised']} times)")
    for e in events:
        value = "" if e.value != e.value else f" value {e.value:.4g}"
        limit = "" if e.limit != e.limit else f" limit {e.limit:.4g}"
        line = f"  {utc_time(e.time_ns)}  {e.kind:<20} -> {e.state_after:<20} {e.severity}{value}{limit}"
        print(f"{line} {e.frame} {e.note}".rstrip())
    return 0


def run_action(args: argparse.Namespace) -> int:
    """An operator's action: on the store, or -- while a service writes the gearbox (it holds the
    writer lease, :mod:`monitor.store.lease`) -- through that service's HTTP API, so that its next
    write does not put the old state back."""
    from ..store.actions import UnknownAlarmError, apply_action, resolve_gearbox

    duration = getattr(args, "for_s", None)
    operator = args.operator or _login()
    with _open(args) as store:
        gearbox = resolve_gearbox(store, args.gearbox)
        lease = store.lease(gearbox)
        via = lease.url if lease is not None and lease.live() else None
        if via is None:
            if lease is not None and lease.live():
                raise StoreError(
                    f"gearbox {gearbox!r} is written by a running gearwatch serve without an HTTP API "
                    f"({lease.describe()}): act through its API (serve --http), or stop it first"
                )
            try:
                event = apply_action(store, gearbox, args.alarm, args.action, note=args.note, duration_s=duration,
                                     operator=operator)  # fmt: skip
            except UnknownAlarmError as exc:  # a name the user mistyped: usage, exit 2
                raise UsageError(str(exc)) from None
            events = [] if event is None else [event.to_dict()]
    if via is not None:
        events = _act_through(via, gearbox, args, operator=operator, duration_s=duration)
    if not events:
        err(f"{gearbox} / {args.alarm}: nothing to {args.alarms_command} (its state did not change)")
    elif not args.json:
        through = f" (through the running service at {via})" if via else ""
        for e in events:
            print(f"{gearbox} / {args.alarm}: {e['kind']}: {e['state_before']} -> {e['state_after']}{through}")
    if args.json:
        print_json({"event": events[-1] if events else None, "events": events, "through": via})
    return 0


def _act_through(url: str, gearbox: str, args: argparse.Namespace, *, operator: str, duration_s: float | None) -> list[Any]:
    """The action posted to the running service's API at `url`; the events it answers with."""
    import json
    import ssl
    import urllib.error
    import urllib.parse
    import urllib.request

    from ..service.tokens import TOKEN_ENV, token_from

    context = None
    if args.cafile is not None:
        try:
            context = ssl.create_default_context(cafile=args.cafile)
        except (OSError, ssl.SSLError) as exc:
            raise UsageError(f"--cafile {args.cafile}: not a readable PEM certificate ({exc})") from None

    try:
        token = token_from(path=args.token_file)
    except (OSError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    if token is None:
        raise StoreError(
            f"gearbox {gearbox!r} is written by the running service at {url}: the action goes through its HTTP API, "
            f"which needs its token (--token-file FILE, or {TOKEN_ENV})"
        )
    quote = urllib.parse.quote
    endpoint = f"{url.rstrip('/')}/api/gearboxes/{quote(gearbox)}/alarms/{quote(args.alarm)}/{quote(args.action)}"
    body = {"note": args.note, "operator": operator} | ({"duration_s": duration_s} if duration_s is not None else {})
    headers = {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}
    request = urllib.request.Request(endpoint, data=json.dumps(body).encode(), method="POST", headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=15, context=context) as resp:
            answer = json.loads(resp.read())
    except urllib.error.HTTPError as exc:
        try:
            why = json.loads(exc.read()).get("error", exc.reason)
        except ValueError:
            why = exc.reason
        if exc.code == 404:  # an alarm or action the service does not know: usage, as on the store
            raise UsageError(f"the service at {url}: {why}") from None
        raise StoreError(f"the service at {url} refused the action ({exc.code}: {why})") from None
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)  # a URLError wraps the socket's error
        if isinstance(reason, ssl.SSLCertVerificationError):
            raise StoreError(
                f"gearbox {gearbox!r} is written by the service at {url}, whose certificate this machine does not "
                f"trust ({reason}): give the certificate that signed it with --cafile FILE (or "
                "SSL_CERT_FILE); the action is not applied"
            ) from None
        raise StoreError(
            f"gearbox {gearbox!r} is written by a service at {url} that does not answer ({exc}); "
            "the action is not applied (it would be undone by that service's next write)"
        ) from None
    events: list[Any] = answer.get("events", [])
    return events
