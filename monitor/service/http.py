"""The service's HTTP side (aiohttp): the JSON API, Prometheus ``/metrics``, the live dashboard and
its server-sent event stream.

Why aiohttp: one maintained dependency is the HTTP server, the router and the streaming response
the dashboard's server-sent events need, on the asyncio loop, with no separate ASGI server to run
and configure (Starlette or FastAPI would need uvicorn beside them).

=========================================================  ======================================
``GET /``                                                  the dashboard
``GET /api/health``                                        ``ok``, or ``degraded`` with 503 (a worker died)
``GET /api/gearboxes``                                     each gearbox's summary
``GET /api/gearboxes/{id}``                                its current state and indicators
``GET /api/gearboxes/{id}/features?limit=N``               the last N frames (default 20)
``GET /api/gearboxes/{id}/trend?points=N``                 trend points (RMS, SD, shifts, S_B)
``GET /api/gearboxes/{id}/alarms``                         each alarm's ISA-18.2 state
``GET /api/gearboxes/{id}/events?limit=N``                 the last N alarm events, from the store
``GET /api/gearboxes/{id}/history?from_ns=&to_ns=&limit=``  stored frames in a data-time range
``GET /api/gearboxes/{id}/limits``                         each rule's input and limits now
``POST /api/gearboxes/{id}/alarms/{alarm}/{action}``       acknowledge, shelve (``{"duration_s":
                                                           600}``), unshelve, remove_from_service,
                                                           return_to_service -- token needed
``POST /api/reload``                                       re-read the configs -- token needed
``GET /api/stream``                                        server-sent events: ``frame``, ``alarm``
``GET /metrics``                                           Prometheus text format
=========================================================  ======================================

Writes need ``Authorization: Bearer <token>`` (compared in constant time); with no token configured
they are refused (403: writes are off). With a read token (``serve --read-token-file``) every read
but ``/api/health`` needs it too -- or the API token -- as a Bearer header or the dashboard's cookie
(``/?token=READ_TOKEN`` once); without one reads are open, which ``serve`` allows on a loopback
address only unless ``--open-reads``. Every request's Host header must be an IP address, localhost,
this machine's name or an ``--allowed-host`` (421 otherwise: DNS rebinding). Every error is a JSON
``{"error": ...}`` with a 4xx status; an unexpected fault is logged and answered 500 without a
traceback.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import math
from collections.abc import Awaitable, Callable
from importlib import resources
from typing import Any

from aiohttp import web

from ..alarms.rules import MAX_DURATION_S

__all__ = ["build_app"]

log = logging.getLogger("gearwatch.serve")

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


def _json(data: Any, status: int = 200) -> web.Response:
    return web.Response(text=json.dumps(data, allow_nan=False, default=str), status=status, content_type="application/json")


def _error(status: int, message: str) -> web.Response:
    return _json({"error": message}, status)


def _clean(x: Any) -> Any:
    """JSON without NaN/inf (null instead): a browser's JSON.parse refuses them."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


@web.middleware
async def _errors(request: web.Request, handler: Handler) -> web.StreamResponse:
    try:
        return await handler(request)
    except web.HTTPException as exc:
        if exc.status < 400:
            raise
        return _error(exc.status, exc.reason)
    except Exception:
        log.exception("an HTTP request failed", extra={"path": request.path})
        return _error(500, "internal error (logged)")


OPEN_PATHS = ("/api/health", "/static/")  # no data in them: a supervisor's probe, the dashboard's code
READ_COOKIE = "gearwatch_read"


def host_name(header: str) -> str:
    """The name in a Host header, without its port, in lower case.

    >>> [host_name(h) for h in ("Rig-PC:8765", "[::1]:8765", "127.0.0.1", "example.org.")]
    ['rig-pc', '::1', '127.0.0.1', 'example.org']
    """
    if header.startswith("["):
        return header[1 : header.find("]")].lower()
    name = header.rsplit(":", 1)[0] if header.count(":") == 1 else header
    return name.rstrip(".").lower()


def host_allowed(name: str, allowed: frozenset[str]) -> bool:
    """Whether a client may call the service by `name`: an IP address, localhost, this machine's
    names or one of `allowed`. A page served from any other name that resolves here (DNS
    rebinding: evil.example -> 127.0.0.1) would otherwise read the API with the browser's help."""
    import ipaddress
    import socket

    if not name or name == "localhost" or name in allowed:
        return True
    try:
        ipaddress.ip_address(name)
        return True
    except ValueError:
        pass
    return name in {socket.gethostname().lower(), socket.getfqdn().lower()}


def _guard(service: Any) -> Any:
    """The middleware that checks every request's Host header and, where the service has a read
    token, that a read carries it (a Bearer header with the read or the API token, or the
    dashboard's cookie, set by opening ``/?token=READ_TOKEN`` once)."""
    allowed = frozenset(h.lower().rstrip(".") for h in getattr(service, "allowed_hosts", ()))

    def may_read(request: web.Request) -> bool:
        read = getattr(service, "read_token", None)
        if not read or request.method not in ("GET", "HEAD") or request.path.startswith(OPEN_PATHS):
            return True
        scheme, _, given = request.headers.get("Authorization", "").partition(" ")
        tokens = [t.encode() for t in (read, service.token) if t]
        if scheme.lower() == "bearer" and any(hmac.compare_digest(given.strip().encode(), t) for t in tokens):
            return True
        cookie = request.cookies.get(READ_COOKIE, "")
        return bool(cookie) and hmac.compare_digest(cookie.encode(), read.encode())

    @web.middleware
    async def guard(request: web.Request, handler: Handler) -> web.StreamResponse:
        name = host_name(request.headers.get("Host", ""))
        if not host_allowed(name, allowed):
            return _error(421, f"Host {name!r} is not a name of this service (serve --allowed-host {name} to allow it)")
        if may_read(request):
            return await handler(request)
        given = request.query.get("token", "")
        read = service.read_token
        if request.path == "/" and given and hmac.compare_digest(given.encode(), read.encode()):
            # the dashboard: the token once in the address, then a cookie only this site's pages send
            resp = web.Response(status=303, headers={"Location": "/"})
            resp.set_cookie(READ_COOKIE, given, httponly=True, samesite="Strict", secure=request.secure, path="/")
            return resp
        if request.path == "/":
            return web.Response(status=401, content_type="text/html",
                                text="<!doctype html><title>gearwatch</title><p>This dashboard needs the service's read "
                                     "token: open <code>/?token=READ_TOKEN</code> once.</p>")  # fmt: skip
        return _error(401, "reads need the read token (Authorization: Bearer <token>, or the dashboard's cookie)")

    return guard


def _int_query(request: web.Request, name: str, default: int, upper: int) -> int:
    raw = request.query.get(name)
    if raw is None:
        return default
    try:
        value = int(raw)
    except ValueError:
        raise web.HTTPBadRequest(reason=f"{name}={raw!r} is not a whole number") from None
    if not 1 <= value <= upper:
        raise web.HTTPBadRequest(reason=f"{name}={value} must be 1..{upper}")
    return value


class Api:
    """The handlers over a running :class:`~monitor.service.runtime.Service`."""

    def __init__(self, service: Any) -> None:
        self.service = service
        self.clients: set[asyncio.Queue[str | None]] = set()
        self.loop: asyncio.AbstractEventLoop | None = None

    # -- helpers ----------------------------------------------------------------------------

    def _worker(self, request: web.Request) -> Any:
        gid = request.match_info["gearbox"]
        worker = self.service.workers.get(gid)
        if worker is None:
            raise web.HTTPNotFound(reason=f"no gearbox {gid!r} (this service runs {', '.join(self.service.workers)})")
        return worker

    def _authorize(self, request: web.Request) -> None:
        token = self.service.token
        if not token:
            raise web.HTTPForbidden(reason="writes are off: no API token is configured (GEARWATCH_API_TOKEN or --token-file)")
        got = request.headers.get("Authorization", "")
        scheme, _, given = got.partition(" ")
        if scheme.lower() != "bearer" or not given:
            raise web.HTTPUnauthorized(
                reason="this request needs Authorization: Bearer <token>", headers={"WWW-Authenticate": "Bearer"}
            )
        if not hmac.compare_digest(given.strip().encode(), token.encode()):
            raise web.HTTPForbidden(reason="the token is not this service's")

    async def _body(self, request: web.Request) -> dict[str, Any]:
        if not request.can_read_body:
            return {}
        raw = await request.read()
        try:  # JSON is UTF-8 (RFC 8259), whatever charset the request declares ("klingon" was a 500)
            body = json.loads(raw.decode("utf-8"))
        except (ValueError, UnicodeDecodeError):
            raise web.HTTPBadRequest(reason="the request body is not JSON (UTF-8)") from None
        except RecursionError:  # nesting deeper than the parser goes: a 500 before
            raise web.HTTPBadRequest(reason="the request body nests too deep") from None
        if not isinstance(body, dict):
            raise web.HTTPBadRequest(reason="the request body must be a JSON object")
        return body

    # -- reading ----------------------------------------------------------------------------

    async def index(self, request: web.Request) -> web.StreamResponse:
        page = resources.files("monitor.service").joinpath("static/dashboard.html").read_text(encoding="utf-8")
        return web.Response(text=page, content_type="text/html")

    async def static(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        types = {"dashboard.js": "application/javascript", "dashboard.css": "text/css"}
        if name not in types:
            raise web.HTTPNotFound(reason=f"no file {name!r}")
        text = resources.files("monitor.service").joinpath(f"static/{name}").read_text(encoding="utf-8")
        return web.Response(text=text, content_type=types[name])

    async def health(self, request: web.Request) -> web.StreamResponse:
        # 503 when degraded (a worker died, a source failed): a supervisor's probe restarts it
        doc = self.service.health()
        return _json(doc, 200 if doc["status"] == "ok" else 503)

    async def gearboxes(self, request: web.Request) -> web.StreamResponse:
        out = []
        for w in self.service.workers.values():
            snap = w.snapshot(trend_points=1)
            snap.pop("trend")
            snap.pop("latest")
            out.append(snap)
        return _json(_clean(out))

    async def gearbox(self, request: web.Request) -> web.StreamResponse:
        snap = self._worker(request).snapshot(trend_points=1)
        snap.pop("trend")
        return _json(_clean(snap))

    async def features(self, request: web.Request) -> web.StreamResponse:
        w = self._worker(request)
        limit = _int_query(request, "limit", 20, 1000)
        with w.lock:
            rows = list(w.state.recent)[-limit:]
        return _json(_clean(rows))

    async def trend(self, request: web.Request) -> web.StreamResponse:
        w = self._worker(request)
        points = _int_query(request, "points", 7200, 7200)
        return _json(_clean(w.snapshot(trend_points=points)["trend"]))

    async def limits(self, request: web.Request) -> web.StreamResponse:
        return _json(_clean(self._worker(request).limits()))

    async def history(self, request: web.Request) -> web.StreamResponse:
        """Stored frames in a time range (``from_ns``, ``to_ns``: data time, ns; each optional), the
        last ``limit`` (default 1000, at most 20000) of them."""
        w = self._worker(request)
        bounds = {}
        for name in ("from_ns", "to_ns"):
            raw = request.query.get(name)
            if raw is not None:
                try:
                    bounds[name] = int(raw)
                except ValueError:
                    raise web.HTTPBadRequest(reason=f"{name}={raw!r} is not a whole number of nanoseconds") from None
        if bounds.get("from_ns", -(2**63)) > bounds.get("to_ns", 2**63):
            raise web.HTTPBadRequest(reason="from_ns is after to_ns")
        limit = _int_query(request, "limit", 1000, 20000)
        read = self.service.read_frames
        rows = await asyncio.get_running_loop().run_in_executor(None, lambda: read(w.id, limit=limit, **bounds))
        return _json(_clean(rows))

    async def alarms(self, request: web.Request) -> web.StreamResponse:
        return _json(_clean(self._worker(request).alarm_states()))

    async def events(self, request: web.Request) -> web.StreamResponse:
        w = self._worker(request)
        limit = _int_query(request, "limit", 100, 10000)
        rows = await asyncio.get_running_loop().run_in_executor(None, self.service.read_events, w.id, limit)
        return _json(_clean(rows))

    async def metrics(self, request: web.Request) -> web.StreamResponse:
        body, ctype = self.service.metrics.exposition()
        return web.Response(body=body, headers={"Content-Type": ctype})

    # -- writing ----------------------------------------------------------------------------

    async def action(self, request: web.Request) -> web.StreamResponse:
        from .gearbox import ACTIONS

        self._authorize(request)
        w = self._worker(request)
        action, alarm = request.match_info["action"], request.match_info["alarm"]
        if action not in ACTIONS:
            raise web.HTTPNotFound(reason=f"no action {action!r} (one of {', '.join(ACTIONS)})")
        if alarm not in w.config.alarms:
            raise web.HTTPNotFound(reason=f"gearbox {w.id!r} has no alarm {alarm!r}")
        if not w.ready.is_set() or w.state.error is not None:
            raise web.HTTPServiceUnavailable(reason=f"gearbox {w.id!r} is {'starting' if w.state.error is None else 'stopped'}")
        body = await self._body(request)
        note = body.get("note", "")
        duration = body.get("duration_s")
        if not isinstance(note, str):
            raise web.HTTPBadRequest(reason="note must be a string")
        number = isinstance(duration, int | float) and not isinstance(duration, bool)  # true is not 1 s
        if duration is not None and not (number and math.isfinite(duration) and 0 < duration <= MAX_DURATION_S):
            raise web.HTTPBadRequest(reason=f"duration_s={duration!r} must be a number of seconds > 0 and <= {MAX_DURATION_S:g}")
        operator = body.get("operator") or request.headers.get("X-Gearwatch-Operator") or "api"
        if not isinstance(operator, str) or len(operator) > 120:
            raise web.HTTPBadRequest(reason="operator must be a name (a string of at most 120 characters)")
        events = await asyncio.get_running_loop().run_in_executor(
            None,
            lambda: w.act(action, alarm, note=note, duration_s=None if duration is None else float(duration), operator=operator),
        )
        state = w.alarm_states().get(alarm, {})
        return _json(_clean({"alarm": alarm, "action": action, "events": events, "state": state}))

    async def reload(self, request: web.Request) -> web.StreamResponse:
        self._authorize(request)
        result = await asyncio.get_running_loop().run_in_executor(None, self.service.reload)
        return _json(result, 200 if result["reloaded"] else 422)

    # -- the live stream --------------------------------------------------------------------

    def close(self) -> None:
        """End every stream (on the loop's thread): the service is stopping."""
        for q in list(self.clients):
            q.put_nowait(None)

    def broadcast(self, gearbox: str, points: list[dict[str, Any]], events: list[dict[str, Any]]) -> None:
        """From a worker's thread: the new points and events to every stream client."""
        if self.loop is None or not self.clients:
            return
        messages = [f"event: frame\ndata: {json.dumps(_clean({'gearbox': gearbox, **p}))}\n\n" for p in points]
        messages += [f"event: alarm\ndata: {json.dumps(_clean(e))}\n\n" for e in events]

        def put() -> None:
            for q in list(self.clients):
                for m in messages:
                    if q.qsize() < 1000:  # a stalled client loses its oldest-first backlog, not the service
                        q.put_nowait(m)

        self.loop.call_soon_threadsafe(put)

    async def stream(self, request: web.Request) -> web.StreamResponse:
        resp = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache"})
        await resp.prepare(request)
        q: asyncio.Queue[str | None] = asyncio.Queue()
        self.clients.add(q)
        try:
            await resp.write(b": connected\n\n")
            while True:
                try:
                    msg = await asyncio.wait_for(q.get(), timeout=15.0)
                except TimeoutError:
                    msg = ": keep-alive\n\n"
                if msg is None:  # the service is stopping
                    break
                await resp.write(msg.encode())
        except (ConnectionResetError, asyncio.CancelledError):
            pass
        finally:
            self.clients.discard(q)
        return resp


def build_app(service: Any) -> tuple[web.Application, Api]:
    """The aiohttp application over `service`, and its :class:`Api` (whose ``broadcast`` the
    workers call)."""
    api = Api(service)
    app = web.Application(middlewares=[_errors, _guard(service)], client_max_size=64 * 1024)
    r = app.router
    r.add_get("/", api.index)
    r.add_get("/static/{name}", api.static)
    r.add_get("/api/health", api.health)
    r.add_get("/api/gearboxes", api.gearboxes)
    r.add_get("/api/gearboxes/{gearbox}", api.gearbox)
    r.add_get("/api/gearboxes/{gearbox}/features", api.features)
    r.add_get("/api/gearboxes/{gearbox}/trend", api.trend)
    r.add_get("/api/gearboxes/{gearbox}/alarms", api.alarms)
    r.add_get("/api/gearboxes/{gearbox}/events", api.events)
    r.add_get("/api/gearboxes/{gearbox}/limits", api.limits)
    r.add_get("/api/gearboxes/{gearbox}/history", api.history)
    r.add_post("/api/gearboxes/{gearbox}/alarms/{alarm}/{action}", api.action)
    r.add_post("/api/reload", api.reload)
    r.add_get("/api/stream", api.stream)
    r.add_get("/metrics", api.metrics)
    return app, api
