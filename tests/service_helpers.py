"""What the service tests share: a real Mosquitto on a loopback port, a ``gearwatch serve``
subprocess, a paho subscriber, and the scuffing-episode log."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pytest

MOSQUITTO = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if Path("/usr/sbin/mosquitto").exists() else None)

# The scuffing rig with an oil of FZG load stage 6 (theta_S = 161 degC) and an S_B rule: a 40 s run at
# 1200 rpm whose torque steps 20 -> 100 N*m at 12 s while the oil ramps 60 -> 110 degC falls to
# S_B 0.73 in the first window after the step. The rule's limits (alert below 1.0, danger below 0.8)
# and its every-window decision put that in one raise, at danger: with the shipped rule's 1.5 and
# its vote, the window straddling the step (S_B about 1.2) raised at alert one window before the
# escalation, which annunciates again -- a race for the dashboard's acknowledge.
SCUFFING_OVERLAY = """
[oil]
fzg_load_stage = 6

[alarms.scuffing]
twin = "s_b"
alert_low = 1.0
danger_low = 0.8
vote = [1, 1]
on_delay_s = 0.0
off_delay_s = 0.0
deadband = 0.0
"""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Broker:
    """A Mosquitto on 127.0.0.1:`port`, with persistence in `folder` (sessions survive a restart)."""

    def __init__(
        self, folder: Path, port: int | None = None, *, tls: tuple[Path, Path] | None = None, users: dict[str, str] | None = None
    ) -> None:
        """`tls`: the listener's certificate and key (TLS only); `users`: names and passwords (no
        anonymous clients), written with Mosquitto's own mosquitto_passwd."""
        if MOSQUITTO is None:
            pytest.skip("mosquitto is not installed (.ci/run installs Debian's mosquitto package)")
        self.folder = folder
        self.port = port or free_port()
        self.proc: subprocess.Popen[bytes] | None = None
        folder.mkdir(parents=True, exist_ok=True)
        conf = f"listener {self.port} 127.0.0.1\npersistence true\npersistence_location {folder}/\nautosave_interval 1\n"
        if tls is not None:
            conf += f"certfile {tls[0]}\nkeyfile {tls[1]}\n"
        if os.geteuid() == 0:  # started as root, Mosquitto becomes its own user, who may not read the test's files
            conf += "user root\n"
        if users:
            passwd = shutil.which("mosquitto_passwd")
            if passwd is None:
                pytest.skip("mosquitto_passwd is not installed (Debian's mosquitto package has it)")
            for i, (name, password) in enumerate(users.items()):
                flags = ["-b", "-c"] if i == 0 else ["-b"]
                subprocess.run([passwd, *flags, str(folder / "passwords"), name, password], check=True, capture_output=True)
            conf += f"allow_anonymous false\npassword_file {folder / 'passwords'}\n"
        else:
            conf += "allow_anonymous true\n"
        (folder / "mosquitto.conf").write_text(conf)

    def start(self) -> Broker:
        assert MOSQUITTO is not None
        self.proc = subprocess.Popen([MOSQUITTO, "-c", str(self.folder / "mosquitto.conf")], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)  # fmt: skip
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                return self
            time.sleep(0.05)
        raise RuntimeError(f"mosquitto did not listen on 127.0.0.1:{self.port}")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=10)
        self.proc = None


class Subscriber:
    """A paho client on ``gearwatch/#`` (QoS 1, a persistent session) collecting every message."""

    def __init__(self, port: int, client_id: str = "gearwatch-test-sub") -> None:
        import paho.mqtt.client as mqtt

        self.messages: list[tuple[str, bytes, bool]] = []
        self.lock = threading.Lock()
        self.subscribed = threading.Event()
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id, clean_session=False)
        self.client.on_connect = lambda c, u, f, rc, p: c.subscribe("gearwatch/#", qos=1)
        self.client.on_subscribe = lambda *a: self.subscribed.set()
        self.client.on_message = self._on_message
        self.client.reconnect_delay_set(min_delay=1, max_delay=1)
        self.client.connect_async("127.0.0.1", port, keepalive=5)
        self.client.loop_start()
        assert self.subscribed.wait(10), "the test subscriber could not subscribe"

    def _on_message(self, client: Any, userdata: Any, msg: Any) -> None:
        with self.lock:
            self.messages.append((msg.topic, bytes(msg.payload), bool(msg.retain)))

    def alarm_events(self) -> list[dict[str, Any]]:
        with self.lock:
            return [json.loads(p) for t, p, _ in self.messages if "/alarms/" in t]

    def close(self) -> None:
        self.client.loop_stop()
        self.client.disconnect()


def http(url: str, method: str = "GET", body: Any = None, token: str | None = None, raw: bytes | None = None) -> tuple[int, Any]:
    """(status, decoded JSON or text) of one request."""
    data = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
    req = urllib.request.Request(url, data=data, method=method)
    if data is not None:
        req.add_header("Content-Type", "application/json")
    if token is not None:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            status, text, ctype = r.status, r.read().decode(), r.headers.get("Content-Type", "")
    except urllib.error.HTTPError as e:
        status, text, ctype = e.code, e.read().decode(), e.headers.get("Content-Type", "")
    return status, json.loads(text) if "json" in ctype else text


class Serve:
    """``gearwatch serve`` as a subprocess (its stderr kept in a file)."""

    def __init__(self, args: list[str], folder: Path, *, token: str | None = "t0ken", http_port: int | None = None) -> None:
        self.port = http_port or free_port()
        self.log = folder / f"serve-{time.monotonic_ns()}.log"
        env = {k: v for k, v in os.environ.items() if k != "GEARWATCH_API_TOKEN"}
        if token is not None:
            env["GEARWATCH_API_TOKEN"] = token
        cmd = [sys.executable, "-m", "monitor.cli", "serve", "--http", f"127.0.0.1:{self.port}", *args]
        self._err = open(self.log, "wb")  # closed in stop()
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=self._err, env=env, cwd=folder)
        self.base = f"http://127.0.0.1:{self.port}"
        deadline = time.monotonic() + 120  # a first run may build the twin's response surface
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise AssertionError(f"serve exited with {self.proc.returncode}:\n{self.log.read_text()}")
            with contextlib.suppress(OSError):
                if http(self.base + "/api/health")[0] == 200:
                    return
            time.sleep(0.1)
        raise AssertionError(f"serve did not answer on {self.base}:\n{self.log.read_text()}")

    def get(self, path: str) -> Any:
        status, doc = http(self.base + path)
        assert status == 200, (path, status, doc)
        return doc

    def wait_for(self, predicate: Any, timeout_s: float = 120.0, what: str = "") -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = predicate()
            if got:
                return got
            if self.proc.poll() is not None:
                raise AssertionError(f"serve exited with {self.proc.returncode} waiting for {what}:\n{self.log.read_text()}")
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {what}:\n{self.log.read_text()[-3000:]}")

    def source_ended(self, gearbox: str) -> bool:
        return bool(self.get(f"/api/gearboxes/{gearbox}")["source_ended"])

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 60.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        code = self.proc.wait(timeout=timeout_s)
        self._err.close()
        return code

    def log_text(self) -> str:
        return self.log.read_text()


def _pg_bin(name: str) -> str | None:
    found = shutil.which(name)
    if found:
        return found
    for folder in sorted(Path("/usr/lib/postgresql").glob("*/bin"), reverse=True):
        if (folder / name).exists():
            return str(folder / name)
    return None


class Postgres:
    """A PostgreSQL server of its own in a temporary data directory, on 127.0.0.1:`port` (started
    as the ``postgres`` user when the tests run as root: the server refuses root)."""

    def __init__(self, folder: Path) -> None:
        self.initdb, self.pg_ctl = _pg_bin("initdb"), _pg_bin("pg_ctl")
        if self.initdb is None or self.pg_ctl is None:
            pytest.skip("PostgreSQL's server is not installed (.ci/run installs Debian's postgresql package)")
        self.folder = folder
        self.data = folder / "data"
        self.port = free_port()
        self.prefix: list[str] = []
        if os.geteuid() == 0:
            import pwd

            try:
                user = pwd.getpwnam("postgres")
            except KeyError:
                pytest.skip("running as root and there is no postgres user to run the server as")
            self.prefix = ["runuser", "-u", "postgres", "--"]
            # pytest's folders are root's alone (0700): the server's lives directly under /tmp
            import tempfile

            self.folder = folder = Path(tempfile.mkdtemp(prefix="gearwatch-pg-"))
            self.data = folder / "data"
            os.chown(folder, user.pw_uid, user.pw_gid)
        self.url = f"postgresql://postgres@127.0.0.1:{self.port}/postgres"

    def _run(self, *args: str) -> None:
        proc = subprocess.run([*self.prefix, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=120, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(args[:1])} failed ({proc.returncode}): {proc.stderr.strip()}")

    def start(self) -> Postgres:
        assert self.initdb is not None and self.pg_ctl is not None
        if not self.data.exists():
            self._run(self.initdb, "-D", str(self.data), "-U", "postgres", "--auth=trust", "-E", "UTF8")
        opts = f"-p {self.port} -c listen_addresses=127.0.0.1 -k {self.folder} -c fsync=off"
        self._run(self.pg_ctl, "-D", str(self.data), "-o", opts, "-l", str(self.folder / "server.log"), "-w", "start")
        return self

    def stop(self) -> None:
        assert self.pg_ctl is not None
        with contextlib.suppress(RuntimeError):
            self._run(self.pg_ctl, "-D", str(self.data), "-m", "fast", "-w", "stop")
        if self.prefix:
            shutil.rmtree(self.folder, ignore_errors=True)

    def query(self, sql: str, *args: Any, url: str | None = None) -> list[tuple[Any, ...]]:
        import psycopg

        with psycopg.connect(url or self.url, autocommit=True) as conn:
            cur = conn.execute(sql, args)
            return list(cur.fetchall()) if cur.description is not None else []


def worker_through_log(config: Any, db: Path | str, log_path: Path | str | None = None) -> Any:
    """A started ``GearboxWorker`` of `config` on the store `db` (paced=False), with every item of
    `log_path` offered (waiting for room, so nothing is shed) and the source ended, once the
    worker has taken them all; still running, for the caller to act on and stop."""
    from ingest import open_log
    from monitor.core.reading import source_options
    from monitor.service.gearbox import GearboxWorker

    w = GearboxWorker(config, str(db), "episode.mcap", paced=False, queue_items=64)
    w.start()
    assert w.ready.wait(120)
    if log_path is not None:
        with open_log(str(log_path), source_options(config)) as log:
            for item in log:
                w.offer(item, wait=True)
        w.end()
        deadline = time.monotonic() + 120
        while not w.state.source_ended and w.state.error is None and time.monotonic() < deadline:
            time.sleep(0.01)
    assert w.state.error is None, w.state.error
    return w


def wait_until(predicate: Any, timeout_s: float = 60.0, what: str = "") -> None:
    """Poll `predicate` every 50 ms until it is true (AssertionError naming `what` after `timeout_s`)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def health_of(service: Any) -> tuple[int, Any]:
    """``GET /api/health`` of an in-process service (no listening socket of its own): status, body."""
    import asyncio

    from aiohttp.test_utils import TestClient, TestServer

    from monitor.service.http import build_app

    async def probe() -> tuple[int, Any]:
        app, _ = build_app(service)
        async with TestClient(TestServer(app, host="127.0.0.1")) as client:
            r = await client.get("/api/health")
            return r.status, await r.json()

    return asyncio.run(probe())
