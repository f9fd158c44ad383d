"""The service in operation (issue 34): a restart that continues exactly where the store stands,
samples shed during a restart counted on a kept frame, one writer per gearbox (a lease in the
store) with the CLI's actions going through the running service, a pipeline that stops raising an
alarm and ending the process non-zero, no outbox without a broker, and retention. In process, on
real SQLite stores and the real worker, HTTP API and CLI; unpaced sources only (the paced kill -9
runs are in tests/test_serve.py, serial)."""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import threading
import time

import pytest

from ingest import open_log
from ingest.live import item_time_ns
from monitor.core.reading import source_options
from monitor.offline.simulate import Episode, rig_run_spec, simulate_to_log
from monitor.store.backends import open_store
from monitor.store.lease import Lease, LeaseHeldError, new_lease
from tests.service_helpers import health_of, wait_until, worker_through_log

GEARBOX = "scuffing-rig"
TOKEN = "t0ken"


@pytest.fixture(scope="module")
def episode_log(tmp_path_factory, rig_config):
    """36 s at 1200 rpm / 20 N*m with a 100 N*m episode from 12 to 22 s (rms_high raises and clears)."""
    path = tmp_path_factory.mktemp("operation") / "episode.mcap"
    spec = rig_run_spec(rig_config, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(40.0, 80.0), duration_s=36.0)
    simulate_to_log(rig_config, spec, path, model="twin", episode=Episode(12.0, 22.0, 100.0))
    return path


def _items(config, log):
    with open_log(str(log), source_options(config)) as source:
        return list(source)


def _same(a, b):
    """Two frame values equal: bit for bit, NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def test_a_restart_continues_bit_for_bit_and_shed_samples_reach_a_kept_frame(rig_config, episode_log):
    """Stopped after 14 s and restarted from what a store would hold (the engine's and the filter's
    state through JSON, the resume time): every frame after the restart, features and twin alike,
    equals the uninterrupted run's. Samples shed while the restarted service re-reads what it had
    evaluated land on frames it leaves out: their count moves to the first frame it keeps (issue 34
    item 4: "the shed count lands on a frame that is then thrown away, quality.shed sums to 0")."""
    from monitor.core.gearbox import GearboxCore

    items = _items(rig_config, episode_log)
    whole = GearboxCore(rig_config, source="episode.mcap")
    reference = [r for item in items for r in whole.feed(item).rows] + whole.close().rows

    first = GearboxCore(rig_config, source="episode.mcap")
    before = []
    for item in items:
        before += first.feed(item).rows
        if before and before[-1]["end_ns"] - reference[0]["start_ns"] >= 14e9:
            break
    saved = json.loads(json.dumps(first.state_dict()))  # what the store keeps, as it keeps it
    resume_ns = int(before[-1]["end_ns"])

    second = GearboxCore(rig_config, source="episode.mcap", engine_state=saved["engine"], twin_state=saved["twin"],
                         resume_ns=resume_ns)  # fmt: skip
    after, resumed, shed = [], 0, 0
    for k, item in enumerate(items):
        if k in (5, 40) and item_time_ns(item) < resume_ns:  # a paced source shedding during the catch-up
            second.pipeline.shed_samples += 1000
            shed += 1000
        step = second.feed(item)
        after += step.rows
        resumed += step.resumed
    last = second.close()
    after += last.rows
    resumed += last.resumed

    assert shed == 2000 and resumed == len(before)  # re-formed from the re-read data and left out
    kept = {r["frame"]: r for r in reference}
    assert [r["frame"] for r in after] == [r["frame"] for r in reference[len(before) :]]
    assert after[0]["quality.shed"] == 2000.0 and sum(r["quality.shed"] for r in after[1:]) == 0.0
    columns = [c for c in reference[-1] if c != "quality.shed"]
    twin = [c for c in columns if c.startswith("twin.")]
    assert len(twin) >= 10 and any(math.isfinite(after[-1][c]) for c in twin)
    differ = [(r["frame"], c) for r in after for c in columns if not _same(r[c], kept[r["frame"]][c])]
    assert differ == []


def test_a_second_writer_of_a_gearbox_is_refused_and_a_dead_ones_lease_is_taken(tmp_path):
    db = str(tmp_path / "s.db")
    with open_store(db) as store:
        ours = new_lease("http://127.0.0.1:1/")
        assert store.take_lease("g", ours) is None
        assert store.take_lease("g", new_lease(holder=ours.holder)) is None  # a renewal
        # another process of this host that runs (the test's parent) holds it: refused, named
        parent = Lease(
            "other", socket.gethostname(), os.getppid(), "http://127.0.0.1:2/", time.time_ns(), time.time_ns() + 10**10
        )
        store.release_lease("g", ours.holder)
        assert store.lease("g") is None
        assert store.take_lease("g", parent) is None
        held = store.take_lease("g", new_lease())
        assert held is not None and held.holder == "other" and held.url == "http://127.0.0.1:2/"
        message = str(LeaseHeldError("g", held, db))
        assert f"pid {os.getppid()} on {socket.gethostname()} at http://127.0.0.1:2/" in message and "expires in" in message
        # a process of this host that no longer runs (a kill -9): its lease is free at once
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        store.release_lease("g", "other")
        stale = Lease("killed", socket.gethostname(), dead.pid, "", time.time_ns(), time.time_ns() + 10**10)
        assert store.take_lease("g", stale) is None and not stale.live()
        assert store.take_lease("g", new_lease()) is None
        # another host's lease binds until it expires (no process table to ask)
        far = Lease("far", "another-host", 1, "", time.time_ns(), time.time_ns() + 10**10)
        store.release_lease("g", store.lease("g").holder)
        assert store.take_lease("g", far) is None
        assert store.take_lease("g", new_lease()) is not None
        assert not Lease("far", "another-host", 1, "", 0, time.time_ns() - 1).live()
        # leases are per gearbox
        assert store.take_lease("h", new_lease()) is None


def _run_in_thread(service):
    result = {}
    t = threading.Thread(target=lambda: result.setdefault("code", service.run()), daemon=True)
    t.start()
    return t, result


def _wait(predicate, timeout_s=120.0, what=""):
    wait_until(predicate, timeout_s, what)


def _service(config, log, db, **kw):
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import parse_source

    return Service([GearboxSpec((GEARBOX,), config)], [parse_source(f"replay://{log}?speed=0")], db_path=str(db),
                   http=("127.0.0.1", 0), token=TOKEN, **kw)  # fmt: skip


def _cli(*args, token=None, extra=None):
    env = {k: v for k, v in os.environ.items() if k != "GEARWATCH_API_TOKEN"} | (extra or {})
    if token is not None:
        env["GEARWATCH_API_TOKEN"] = token
    return subprocess.run([sys.executable, "-m", "monitor.cli", *args], capture_output=True, text=True, env=env, timeout=120)


def test_the_clis_actions_go_through_the_running_service_and_a_second_service_is_refused(rig_config, episode_log, tmp_path):
    """Issue 34 item 5: `gearwatch alarms unshelve` on a running service's store printed "shelved ->
    normal", and the service's next write put the state back to shelved. Item 7: two services
    could write one gearbox (the alarm raised twice)."""
    db = tmp_path / "s.db"
    service = _service(rig_config, episode_log, db)
    thread, result = _run_in_thread(service)
    try:
        _wait(lambda: service.url is not None and service.done(), what="the replay's end")
        assert service.workers[GEARBOX].act("shelve", "rms_high", operator="alice")[0]["state_after"] == "shelved"
        with open_store(str(db)) as store:
            lease = store.lease(GEARBOX)
        assert lease is not None and lease.live() and lease.url == service.url

        refused = _cli("alarms", "unshelve", "--db", str(db), "rms_high")  # no token: not applied
        assert refused.returncode == 1 and f"written by the running service at {service.url}" in refused.stderr
        assert "GEARWATCH_API_TOKEN" in refused.stderr
        done = _cli("alarms", "unshelve", "--db", str(db), "rms_high", "--operator", "bob", "--json", token=TOKEN)
        assert done.returncode == 0, done.stderr
        doc = json.loads(done.stdout)
        assert doc["through"] == service.url and doc["event"]["kind"] == "unshelve"
        assert doc["event"]["state_after"] == "normal" and doc["event"]["note"].startswith("by bob at ")
        assert service.workers[GEARBOX].alarm_states()["rms_high"]["state"] == "normal"
        mistyped = _cli("alarms", "ack", "--db", str(db), "rms_hgh", token=TOKEN)
        assert mistyped.returncode == 2 and "no alarm 'rms_hgh'" in mistyped.stderr

        # a second service of the same gearbox on the same store: refused at start, naming the first
        from monitor.service.runtime import ServiceStartError

        second = _service(rig_config, episode_log, db)
        with pytest.raises(
            ServiceStartError, match=rf"gearbox 'scuffing-rig' in .* is written by another gearwatch serve \(pid {os.getpid()}"
        ):
            second.run()
        # nor may an analysis write into it while it runs
        analyzed = _cli("analyze", str(episode_log), "--gearbox", GEARBOX, "--db", str(db), "--out", str(tmp_path / "a"),
                        "--no-report")  # fmt: skip
        assert analyzed.returncode == 1 and "is written by a running gearwatch serve" in analyzed.stderr
    finally:
        service.stopping.set()
        thread.join(60)
    assert result["code"] == 0
    with open_store(str(db)) as store:
        assert store.lease(GEARBOX) is None  # given up at the stop
        state = next(s for s in store.alarm_states(GEARBOX) if s["alarm"] == "rms_high")
        assert state["state"] == "normal"  # not written back to shelved
        kinds = [e.kind for e in store.events(GEARBOX, "rms_high")]
        assert kinds[-2:] == ["shelve", "unshelve"]
        assert store.outbox_size() == 0  # no --mqtt: no broker messages queued (item 6: 725 rows per 2 minutes)
    # with the service gone the CLI acts on the store itself
    again = _cli("alarms", "shelve", "--db", str(db), "rms_high", "--for-s", "60")
    assert again.returncode == 0 and "through" not in again.stdout, again.stderr


def test_a_pipeline_that_stops_raises_its_alarm_and_the_service_exits_1(rig_config, episode_log, tmp_path, monkeypatch):
    """Issue 34: "a gearbox whose pipeline stops raises an alarm, makes /api/health answer 503, and
    ... on a fatal error the process exits non-zero so a supervisor restarts it" (before: it stayed
    up, degraded, for ever)."""
    from monitor.core.gearbox import GearboxCore
    from monitor.service.gearbox import PIPELINE_ALARM

    calls = {"n": 0}
    feed = GearboxCore.feed

    def breaks_after_a_while(self, item):
        calls["n"] += 1
        if calls["n"] == 300:
            raise RuntimeError("a fault in the features")
        return feed(self, item)

    monkeypatch.setattr(GearboxCore, "feed", breaks_after_a_while)
    db = tmp_path / "s.db"
    service = _service(rig_config, episode_log, db, mqtt_uri="mqtt://127.0.0.1:1")  # a broker that is not there
    thread, result = _run_in_thread(service)
    thread.join(180)
    assert not thread.is_alive() and result["code"] == 1  # without --exit-when-done
    with open_store(str(db)) as store:
        stopped = store.events(GEARBOX, PIPELINE_ALARM)
        frames = store.frame_count(GEARBOX)
        queued = [json.loads(m.payload) for m in store.outbox(limit=100_000) if m.topic.endswith(f"/alarms/{PIPELINE_ALARM}")]
    assert [(e.kind, e.severity) for e in stopped] == [("raise", "danger")]
    assert "RuntimeError: a fault in the features" in stopped[0].note
    assert frames > 0 and stopped[0].time_ns > 0  # at the data time it stopped, not 1970
    assert [q["kind"] for q in queued] == ["raise"]  # for the broker, once it is back


def test_retention_keeps_the_configured_span_in_serve_and_analyze(rig_config, episode_log, tmp_path):
    """[retention] frames_s = 10, events_s = 20: after a 36 s run the store holds the frames of the
    last 10 s (+ one pruning step) and the events of the last 20 s, through serve and analyze --db
    alike; the engine's states are not pruned."""
    import dataclasses

    from monitor.config import Retention
    from monitor.offline.analyze import run_analysis

    config = dataclasses.replace(rig_config, retention=Retention(frames_s=10.0, events_s=20.0))
    every = _events_without_retention(rig_config, episode_log, tmp_path)
    last_ns = max(e.time_ns for e in every)
    for how in ("serve", "analyze"):
        db = tmp_path / f"{how}.db"
        if how == "serve":
            service = _service(config, episode_log, db, exit_when_done=True)
            service.http = None
            assert service.run() == 0
        else:
            run_analysis([str(episode_log)], config, tmp_path / "out", progress=False, report=False, db=str(db))
        with open_store(str(db)) as store:
            ends = [json.loads(r[0])["end_ns"] for r in store._db.execute("SELECT data FROM feature_frames")]
            events = store.events(GEARBOX)
            states = store.alarm_states(GEARBOX)
            size = store.size_bytes()
        span_s = (max(ends) - min(ends)) / 1e9
        assert 9.5 <= span_s <= 11.5, (how, span_s)  # 10 s, plus at most one pruning step (1 s of data)
        newest = max(ends)
        assert events and all(e.time_ns >= newest - 21e9 for e in events), how
        assert len(events) < len(every) and {e.alarm for e in events} <= {e.alarm for e in every}
        recent, got = [e.time_ns for e in every if e.time_ns >= newest - 20e9], [e.time_ns for e in events]
        assert recent and got[-len(recent) :] == recent  # every event of the last 20 s, as analyze raised them
        assert {s["alarm"] for s in states} == set(config.alarms) and size > 0
    assert last_ns > 0


def _events_without_retention(config, log, tmp_path):
    from monitor.offline.analyze import run_analysis

    out = run_analysis([str(log)], config, tmp_path / "whole", progress=False, report=False)
    return out.alarms.events


@pytest.mark.serial  # a paced source: it runs after the parallel part (pyproject's serial marker)
def test_a_restarted_replay_paces_only_once_it_has_caught_up(rig_config, episode_log, tmp_path, monkeypatch):
    """Issue 34 item 4: after a restart a paced replay started its pace while the catch-up (what the
    store had evaluated, re-read to re-form the windows) still filled the queue, and shed what did
    not fit behind it. Here the catch-up is made slow (20 ms an item, a loaded machine) and the queue
    short (64 items): the replay at 4x waits for it, then nothing is shed and every frame is kept."""
    from monitor.core.gearbox import GearboxCore
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import parse_source

    db = tmp_path / "s.db"
    items = _items(rig_config, episode_log)
    first = _service(rig_config, episode_log, db, exit_when_done=True)
    first.http = None
    worker = first.workers[GEARBOX]
    worker.start()
    assert worker.ready.wait(120)
    for item in items[: len(items) // 2]:  # the first half evaluated and committed, then the process "dies"
        worker.offer(item, wait=True)
    worker.drain()
    worker.stop()
    worker.wait(60)
    with open_store(str(db)) as store:
        resume_ns = store.engine_state(GEARBOX)["last_time_ns"]
        before = store.frame_count(GEARBOX)
    feed = GearboxCore.feed

    def slow_catch_up(self, item):
        if self.resume_ns is not None and item_time_ns(item) <= self.resume_ns:
            time.sleep(0.02)
        return feed(self, item)

    monkeypatch.setattr(GearboxCore, "feed", slow_catch_up)
    second = Service([GearboxSpec((GEARBOX,), rig_config)], [parse_source(f"replay://{episode_log}?speed=4")],
                     db_path=str(db), http=None, queue_items=64, exit_when_done=True)  # fmt: skip
    assert second.run() == 0
    w = second.workers[GEARBOX]
    assert w.state.resumed_frames == before > 20 and w.state.shed_samples == 0
    with open_store(str(db)) as store:
        assert store.frame_count(GEARBOX) == 71 and store.engine_state(GEARBOX)["last_time_ns"] > resume_ns


def test_a_reload_applies_the_live_sections_and_names_what_needs_a_restart(rig_config, episode_log, tmp_path):
    """Issue 34: "only alarm rules reload live". Now the scuffing rating's load factors and oil,
    retention and the rules apply at once; a changed analysis window is named as needing a restart
    and the running one is kept (the pipeline is built for it)."""
    from monitor.config import builtin_configs
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import parse_source

    overlay = tmp_path / "live.toml"
    overlay.write_text("[retention]\nframes_s = 3600\n")
    spec = GearboxSpec((str(builtin_configs()[GEARBOX]), str(overlay)), rig_config)
    service = Service([GearboxSpec(spec.files, spec.reloaded().config)], [parse_source(f"replay://{episode_log}?speed=0")],
                      db_path=str(tmp_path / "s.db"), http=None)  # fmt: skip
    thread, result = _run_in_thread(service)
    try:
        _wait(service.done, what="the replay's end")
        w = service.workers[GEARBOX]
        window = w.config.analysis.window_s
        overlay.write_text("[retention]\nframes_s = 60\n[rating]\napplication_factor = 1.5\n[analysis]\nwindow_s = 2.0\n")
        answer = service.reload()
        assert answer["reloaded"] and answer["applied"] == {GEARBOX: ["rating", "retention"]}
        assert answer["restart_needed"] == {GEARBOX: ["analysis"]}
        assert w.config.retention.frames_s == 60 and w.core.config.rating.application == 1.5
        assert w.config.analysis.window_s == w.core.config.analysis.window_s == window != 2.0  # kept as it runs
        again = service.reload()  # the file still differs from what runs: still named
        assert again["applied"] == {} and again["restart_needed"] == {GEARBOX: ["analysis"]}
    finally:
        service.stopping.set()
        thread.join(60)
    assert result["code"] == 0


def test_each_service_has_its_own_status_topic(tmp_path):
    """Issue 34 item 7: "gearwatch/status is shared, so one service going offline marks the other
    offline". Two publishers (two services' gearboxes) on one Mosquitto: stopping one leaves the
    other's retained status online."""
    from monitor.publish.mqtt import MqttPublisher
    from tests.service_helpers import Broker, Subscriber

    broker = Broker(tmp_path / "broker").start()
    db = tmp_path / "fleet.db"
    open_store(str(db)).close()
    uri = f"mqtt://127.0.0.1:{broker.port}"
    a = MqttPublisher(uri, str(db), gearboxes=["rig-a"])
    b = MqttPublisher(uri, str(db), gearboxes=["rig-b", "rig-c"])
    try:
        a.start()
        b.start()
        _wait(lambda: a.connected and b.connected, 20, "both publishers on the broker")
        a.stop()
        sub = Subscriber(broker.port, client_id="gearwatch-status-sub")  # a newcomer sees the retained statuses
        _wait(lambda: len({t for t, _, _ in sub.messages if "/status/" in t}) == 2, 10, "two retained statuses")
        latest = {t: p.decode() for t, p, _ in sub.messages}
        assert latest == {"gearwatch/status/rig-a": "offline", "gearwatch/status/rig-b,rig-c": "online"}
        sub.close()
    finally:
        b.stop()
        broker.stop()


def test_a_stalled_recording_and_a_failed_source_are_faults_not_a_quiet_end(rig_config, episode_log, tmp_path):
    """Issue 34 item 7: "a stalled follow:// recorder ends on an info line with health 'ok'", and a
    missing source file left the service degraded for ever. A followed file that stops growing
    before its footer is a warning, its source 'stalled' on /api/health (503) and exit 1; a source
    that fails ends the service with exit 1 once what it gave is committed, --exit-when-done or not."""
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import parse_source

    data = episode_log.read_bytes()
    cut = tmp_path / "recorder-stopped.mcap"
    cut.write_bytes(data[: len(data) // 2])  # whole chunks, no footer: the recorder stopped writing
    service = Service([GearboxSpec((GEARBOX,), rig_config)], [parse_source(f"follow://{cut}?idle_s=0.5")],
                      db_path=str(tmp_path / "s.db"), http=None, exit_when_done=True)  # fmt: skip
    assert service.run() == 1
    assert service.workers[GEARBOX].state.frames > 5  # what it had was analyzed
    why = service.source_errors[f"follow://{cut}?idle_s=0.5"]
    assert why == "stalled: the recording stopped growing for 0.5 s before its end (no MCAP footer)"

    status, doc = health_of(service)
    assert status == 503 and doc["sources"][f"follow://{cut}?idle_s=0.5"].startswith("stalled")

    gone = Service(
        [GearboxSpec((GEARBOX,), rig_config)],
        [parse_source(f"replay://{tmp_path / 'gone.mcap'}?speed=0")],
        db_path=str(tmp_path / "t.db"),
        http=None,
    )  # fmt: skip (no --exit-when-done)
    thread, result = _run_in_thread(gone)
    thread.join(60)
    assert not thread.is_alive() and result["code"] == 1


def _self_signed(folder):
    """A certificate for 127.0.0.1 and localhost, made with the openssl command (.ci/run installs it)."""
    import shutil

    if shutil.which("openssl") is None:
        pytest.skip("the openssl command is not installed (.ci/run installs Debian's openssl)")
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(cert),
                    "-days", "2", "-subj", "/CN=localhost", "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost"],
                   check=True, capture_output=True, timeout=60)  # fmt: skip
    return cert, key


def test_reads_behind_a_token_the_host_header_checked_and_https(rig_config, episode_log, tmp_path):
    """Issue 34: "every read (events, features, trend, the SSE stream, /metrics) is open to anyone
    who reaches the port, and the Host header is not checked (DNS rebinding); no TLS for HTTP"."""
    import http.client
    import ssl

    from monitor.service.runtime import tls_context

    cert, key = _self_signed(tmp_path)
    client_tls = ssl.create_default_context(cafile=str(cert))
    db = tmp_path / "s.db"
    service = _service(rig_config, episode_log, db, read_token="r3ad", tls=tls_context(str(cert), str(key)))
    thread, result = _run_in_thread(service)

    def get(path, host=None, token=None, cookie=None):
        port = int(service.url.rsplit(":", 1)[1].strip("/"))
        conn = http.client.HTTPSConnection("127.0.0.1", port, context=client_tls, timeout=30)
        headers = {"Host": host or f"127.0.0.1:{port}"}
        if token:
            headers["Authorization"] = f"Bearer {token}"
        if cookie:
            headers["Cookie"] = cookie
        conn.request("GET", path, headers=headers)
        r = conn.getresponse()
        body = r.read().decode()
        conn.close()
        return r.status, dict(r.getheaders()), body

    try:
        _wait(lambda: service.url is not None and service.done(), what="the replay's end")
        assert service.url.startswith("https://127.0.0.1:")
        assert get("/api/health")[0] == 200  # a supervisor's probe needs no token
        for path in ("/api/gearboxes", f"/api/gearboxes/{GEARBOX}/events?limit=5", f"/api/gearboxes/{GEARBOX}/trend",
                     "/metrics", "/api/stream"):  # fmt: skip
            assert get(path)[0] == 401, path
            assert get(path, token="wrong")[0] == 401, path
        assert get("/api/gearboxes", token="r3ad")[0] == 200 and get("/api/gearboxes", token=TOKEN)[0] == 200
        status, _, metrics = get("/metrics", token="r3ad")
        assert status == 200 and f'gearwatch_pipeline_up{{gearbox="{GEARBOX}"}} 1.0' in metrics
        size = float(next(line.split()[-1] for line in metrics.splitlines() if line.startswith("gearwatch_store_bytes ")))
        on_disk = os.path.getsize(db) + os.path.getsize(f"{db}-wal")
        assert abs(size - on_disk) <= 64 * 1024 < on_disk  # the lease's renewals may add a page or two between
        # DNS rebinding: a page of evil.example (resolving here) calls the API by that name
        assert get("/api/gearboxes", host="evil.example:8765", token="r3ad")[0] == 421
        assert get("/api/health", host="evil.example")[0] == 421
        assert get("/api/health", host="localhost")[0] == 200
        # the dashboard: the token once in the address, then a cookie only this site's pages send
        assert get("/")[0] == 401 and "read token" in get("/")[2]
        status, headers, _ = get("/?token=r3ad")
        cookie = headers["Set-Cookie"]
        assert status == 303 and headers["Location"] == "/" and "HttpOnly" in cookie and "SameSite=Strict" in cookie
        assert "Secure" in cookie and get("/?token=nope")[0] == 401
        jar = cookie.split(";", 1)[0]
        assert get("/", cookie=jar)[0] == 200 and get(f"/api/gearboxes/{GEARBOX}/alarms", cookie=jar)[0] == 200
        # the CLI acts through the HTTPS service, trusting its certificate through SSL_CERT_FILE or
        # --cafile; without either it says which certificate it does not trust and applies nothing
        untrusted = _cli("alarms", "shelve", "--db", str(db), "rms_high", "--until-unshelved", token=TOKEN)
        assert untrusted.returncode == 1 and "whose certificate this machine does not trust" in untrusted.stderr
        assert "--cafile FILE" in untrusted.stderr and service.url in untrusted.stderr
        assert service.workers[GEARBOX].alarm_states()["rms_high"]["state"] != "shelved"
        done = _cli("alarms", "ack", "--db", str(db), "rms_high", "--json", token=TOKEN, extra={"SSL_CERT_FILE": str(cert)})
        assert done.returncode in (0,) and json.loads(done.stdout)["through"] == service.url, done.stderr
        shelved = _cli("alarms", "shelve", "--db", str(db), "rms_high", "--until-unshelved", "--cafile", str(cert), "--json",
                       token=TOKEN)  # fmt: skip
        assert shelved.returncode == 0 and json.loads(shelved.stdout)["event"]["state_after"] == "shelved", shelved.stderr
        not_pem = _cli("alarms", "unshelve", "--db", str(db), "rms_high", "--cafile", str(tmp_path / "none.pem"), token=TOKEN)
        assert not_pem.returncode == 2 and "--cafile" in not_pem.stderr and "none.pem" in not_pem.stderr
    finally:
        service.stopping.set()
        thread.join(60)
    assert result["code"] == 0


def test_serve_refuses_open_reads_beyond_loopback_and_half_a_tls_pair(tmp_path):
    for args, says in (
        (["--http", "0.0.0.0:0"], "reads (events, trends, /metrics) need a read token"),
        (["--tls-cert", str(tmp_path / "c.pem")], "--tls-cert and --tls-key go together"),
        (["--tls-cert", str(tmp_path / "c.pem"), "--tls-key", str(tmp_path / "k.pem")], "no such file"),
    ):
        r = _cli("serve", "--gearbox", GEARBOX, "--source", "replay://x.mcap", "--db", str(tmp_path / "s.db"), *args)
        assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_mqtts_with_the_password_from_a_file_on_a_tls_broker_that_wants_one(tmp_path, monkeypatch):
    """Issue 34: "no TLS for MQTT (mqtts:// refused) and MQTT credentials only in the URI, visible in
    ps". A Mosquitto with a TLS-only listener and a password file: the publisher connects over
    mqtts:// checking the broker's certificate against ?ca=, with the password from a file (or
    GEARWATCH_MQTT_PASSWORD); a wrong password is refused by the broker, a plain client gets nothing."""
    import ssl

    import paho.mqtt.client as mqtt

    from monitor.publish.mqtt import MqttPublisher, MqttUriError, parse_mqtt_uri
    from tests.service_helpers import Broker

    cert, key = _self_signed(tmp_path)
    broker = Broker(tmp_path / "broker", tls=(cert, key), users={"gw": "s3cret", "viewer": "v1ew"}).start()
    db = tmp_path / "s.db"
    open_store(str(db)).close()
    secret = tmp_path / "mqtt-password"
    secret.write_text("s3cret\n")
    uri = f"mqtts://gw@127.0.0.1:{broker.port}?ca={cert}"
    good = MqttPublisher(uri, str(db), gearboxes=["rig-a"], password_file=str(secret))
    monkeypatch.setenv("GEARWATCH_MQTT_PASSWORD", "wrong")
    bad = MqttPublisher(uri, str(db), gearboxes=["rig-b"])  # the environment's password: refused
    seen: list[tuple[str, str]] = []
    viewer = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id="viewer")
    viewer.username_pw_set("viewer", "v1ew")
    viewer.tls_set(ca_certs=str(cert), tls_version=ssl.PROTOCOL_TLS_CLIENT)
    viewer.on_connect = lambda c, u, f, rc, p: c.subscribe("gearwatch/#", qos=1)
    viewer.on_message = lambda c, u, m: seen.append((m.topic, m.payload.decode()))
    try:
        good.start()
        bad.start()
        _wait(lambda: good.connected, 20, "the TLS connection with the file's password")
        viewer.connect("127.0.0.1", broker.port)
        viewer.loop_start()
        _wait(lambda: ("gearwatch/status/rig-a", "online") in seen, 10, "the status over TLS")
        time.sleep(1.0)
        assert not bad.connected and ("gearwatch/status/rig-b", "online") not in seen
        assert parse_mqtt_uri(uri, password_file=str(secret))["tls"] == {"ca": str(cert), "cert": None, "key": None}
        assert parse_mqtt_uri(f"mqtts://127.0.0.1?ca={cert}")["port"] == 8883
        for wrong, says in ((f"mqtt://127.0.0.1?ca={cert}", "TLS options"), ("mqtts://h?ca=/no/such.pem", "no such file"),
                            (f"mqtts://h?cert={cert}", "go together"), ("mqtts://h?verify=0", "unknown option")):  # fmt: skip
            with pytest.raises(MqttUriError, match=says):
                parse_mqtt_uri(wrong)
    finally:
        viewer.loop_stop()
        good.stop()
        bad.stop(drain_s=0)
        broker.stop()


def test_a_looped_replay_is_one_longer_recording_and_retention_bounds_its_store(rig_config, short_rig_log, tmp_path):
    """``replay://LOG?loop=N`` (a soak test from one recording): three passes of the 12 s rig log
    join end to end -- 71 windows of 1 s at 0.5 s hops over 36 s, no gap counted at the joins --
    and [retention] frames_s = 15 keeps the last 15 s of them (plus one pruning step)."""
    import dataclasses

    from monitor.config import Retention
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import SourceError, parse_source

    config = dataclasses.replace(rig_config, retention=Retention(frames_s=15.0))
    db = tmp_path / "soak.db"
    service = Service([GearboxSpec((GEARBOX,), config)], [parse_source(f"replay://{short_rig_log}?speed=0&loop=3")],
                      db_path=str(db), http=None, exit_when_done=True)  # fmt: skip
    assert service.run() == 0
    w = service.workers[GEARBOX]
    assert w.state.frames == 71
    with open_store(str(db)) as store:
        rows = store.frames(GEARBOX, limit=1000)
    ends = [r["end_ns"] for r in rows]
    assert 15e9 <= ends[-1] - ends[0] <= 16.5e9 and ends == sorted(ends)
    assert all(r["quality.gaps"] == 0.0 for r in rows)  # the passes join without a hole
    for bad in ("loop=0", "loop=-1", "loop=two", "loop=1000001"):
        with pytest.raises(SourceError, match="loop="):
            parse_source(f"replay://{short_rig_log}?{bad}")


def test_no_rule_may_take_the_pipeline_alarms_name(tmp_path):
    from monitor.config import ConfigError, builtin_configs, load_config

    overlay = tmp_path / "clash.toml"
    overlay.write_text('[alarms.pipeline]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_high = 6.0\n')
    with pytest.raises(ConfigError, match="'pipeline' is the alarm serve raises when a gearbox's pipeline stops"):
        load_config(builtin_configs()[GEARBOX], [overlay])


def test_after_a_restart_the_limits_api_has_the_learned_limits_before_a_new_frame(rig_config, short_rig_log, tmp_path):
    """Last stop's noticed gap: after a restart, a rule with a learned baseline had no limit line on
    the dashboard (its /limits API, GearboxWorker.limits) until a new frame came: it has no fixed
    levels. The restarted worker, whose frames were all evaluated before, now tells the levels
    from the stored baseline: those the first run's last frame was evaluated against."""
    import dataclasses

    from monitor.alarms.measures import LearnedLimits
    from monitor.alarms.rules import AlarmRule

    learned = AlarmRule("rms_learned", "indicator", "accel_pinion.rms", learn=LearnedLimits(5, alert_k=4.0, danger_k=8.0))
    config = dataclasses.replace(rig_config, alarms={**rig_config.alarms, learned.name: learned})
    db = tmp_path / "s.db"

    first = worker_through_log(config, db, short_rig_log)
    try:
        before = {r["alarm"]: r for r in first.limits()}["rms_learned"]
        assert before["alert_high"] is not None and before["danger_high"] > before["alert_high"]
    finally:
        first.stop()
        first.wait(30)
    again = worker_through_log(config, db, short_rig_log)
    try:
        assert again.state.frames == 0 and again.state.resumed_frames > 0  # nothing new this run
        after = {r["alarm"]: r for r in again.limits()}
        assert after["rms_learned"] == before
        assert after["rms_high"]["alert_high"] == rig_config.alarms["rms_high"].limits.alert_high
    finally:
        again.stop()
        again.wait(30)
