"""``gearwatch serve`` end to end: a real Mosquitto on loopback, the service as a subprocess on a
replayed simulated log with a scuffing episode, its SQLite store and HTTP API; kill -9 and restart;
the HTTP API's refusals; config reload; shedding when it cannot keep up."""

from __future__ import annotations

import json
import signal
import sqlite3
import time

import pytest

from tests.service_helpers import SCUFFING_OVERLAY, Broker, Serve, Subscriber, http, wait_until

# paced live sources (a replay at a speed, a bus, a growing file) shed what a starved worker cannot
# take: these run on their own after the parallel part of the suite (pyproject's serial marker)
pytestmark = pytest.mark.serial

GEARBOX = "scuffing-rig"
TOKEN = "t0ken"


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """The 40 s scuffing-episode run (service_helpers.SCUFFING_OVERLAY) as MCAP, and its overlay."""
    from monitor.config import builtin_configs, load_config
    from monitor.offline.simulate import Episode, rig_run_spec, simulate_to_log

    folder = tmp_path_factory.mktemp("serve")
    overlay = folder / "scuffing-oil.toml"
    overlay.write_text(SCUFFING_OVERLAY)
    cfg = load_config(builtin_configs()[GEARBOX], [overlay])
    spec = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(60.0, 110.0), duration_s=40.0)
    log = folder / "episode.mcap"
    simulate_to_log(cfg, spec, log, model="twin", episode=Episode(12.0, 40.0, 100.0))
    return log, overlay


def _store_events(db, alarm=None):
    con = sqlite3.connect(db)
    sql = "SELECT alarm, kind, time_ns, event_id FROM alarm_events"
    rows = con.execute(sql + (" WHERE alarm = ?" if alarm else "") + " ORDER BY id", (alarm,) if alarm else ()).fetchall()
    con.close()
    return rows


@pytest.fixture(scope="module")
def reference(episode, tmp_path_factory):
    """The same log and config through ``analyze`` (the offline path), once for the module's tests:
    the service must reach its events, and its frames bit for bit."""
    from monitor.config import builtin_configs, load_config
    from monitor.offline.analyze import run_analysis

    log, overlay = episode
    cfg = load_config(builtin_configs()[GEARBOX], [overlay])
    return run_analysis([str(log)], cfg, tmp_path_factory.mktemp("ref"), progress=False, report=False)


def _reference_events(reference):
    return [(e.alarm, e.kind, e.time_ns) for e in reference.alarms.events]


def test_scuffing_alarm_once_on_mqtt_in_sqlite_and_on_http(episode, reference, tmp_path):
    log, overlay = episode
    broker = Broker(tmp_path / "broker").start()
    sub = Subscriber(broker.port)
    db = tmp_path / "store.sqlite"
    serve = Serve([f"--gearbox={GEARBOX},{overlay}", f"--source=replay://{log}?speed=8", f"--db={db}",
                   f"--mqtt=mqtt://127.0.0.1:{broker.port}", "--log-format=json"], tmp_path)  # fmt: skip
    try:
        serve.wait_for(lambda: serve.source_ended(GEARBOX), what="the end of the replay")
        # the scuffing rule (S_B below 0.8 in the first window after the torque step at 12 s) raises once, at danger
        raises = [r for r in _store_events(db, "scuffing") if r[1] == "raise"]
        assert len(raises) == 1 and 12e9 < raises[0][2] - 1739404800e9 < 16e9, raises
        api = [e for e in serve.get(f"/api/gearboxes/{GEARBOX}/events?limit=1000") if e["alarm"] == "scuffing"]
        assert [e["event_id"] for e in api if e["kind"] == "raise"] == [raises[0][3]]
        serve.wait_for(lambda: any(e["kind"] == "raise" and e["alarm"] == "scuffing" for e in sub.alarm_events()), 30, "MQTT")
        time.sleep(0.5)
        mqtt_raises = [e for e in sub.alarm_events() if e["alarm"] == "scuffing" and e["kind"] == "raise"]
        assert [e["event_id"] for e in mqtt_raises] == [raises[0][3]]
        # every stored event was published once, in the store's order
        assert [e["event_id"] for e in sub.alarm_events()] == [r[3] for r in _store_events(db)]
        # the same events as the offline analysis of the same log (one code path)
        assert [(a, k, t) for a, k, t, _ in _store_events(db)] == _reference_events(reference)
        topics = {t for t, _, _ in sub.messages}
        assert {f"gearwatch/{GEARBOX}/state", f"gearwatch/{GEARBOX}/twin", f"gearwatch/{GEARBOX}/features/accel_pinion",
                f"gearwatch/status/{GEARBOX}"} <= topics  # fmt: skip
        state = json.loads(next(p for t, p, _ in reversed(sub.messages) if t.endswith("/state")))
        assert state["alarms"]["scuffing"]["raised"] == 1
    finally:
        code = serve.stop()
        sub.close()
        broker.stop()
    assert code == 0
    lines = [json.loads(line) for line in serve.log_text().splitlines() if line.strip()]  # --log-format json
    assert {"listening", "stopped"} <= {d["message"] for d in lines} and all("level" in d and "time" in d for d in lines)
    con = sqlite3.connect(db)
    assert con.execute("SELECT count(*) FROM outbox").fetchone()[0] == 0  # all delivered before it stopped
    assert con.execute("SELECT count(*) FROM feature_frames").fetchone()[0] == 79  # 40 s, 1 s windows at 0.5 s hops


def test_broker_stopped_mid_run_loses_no_alarm_message(episode, tmp_path):
    """The broker goes away before the torque step and comes back after the run: every alarm event
    reaches the subscriber (its persistent session on the restarted broker), in order."""
    log, overlay = episode
    broker = Broker(tmp_path / "broker").start()
    sub = Subscriber(broker.port, client_id="gearwatch-outage-sub")
    db = tmp_path / "store.sqlite"
    serve = Serve([f"--gearbox={GEARBOX},{overlay}", f"--source=replay://{log}?speed=4", f"--db={db}",
                   f"--mqtt=mqtt://127.0.0.1:{broker.port}"], tmp_path)  # fmt: skip
    try:
        serve.wait_for(lambda: serve.get(f"/api/gearboxes/{GEARBOX}")["frames"] >= 4, 60, "first frames")
        broker.stop()
        serve.wait_for(lambda: serve.source_ended(GEARBOX), what="the end of the replay")
        stored = _store_events(db)
        assert any(a == "scuffing" and k == "raise" for a, k, _, _ in stored)
        pending = sqlite3.connect(db).execute("SELECT count(*) FROM outbox WHERE qos = 1").fetchone()[0]
        assert pending > 0  # the events waited on disk while the broker was away
        assert serve.get("/api/health")["mqtt"]["connected"] is False
        broker.start()
        serve.wait_for(lambda: sqlite3.connect(db).execute("SELECT count(*) FROM outbox").fetchone()[0] == 0, 60, "the outbox")
        serve.wait_for(lambda: len({e["event_id"] for e in sub.alarm_events()}) >= len(stored), 30, "the events on MQTT")
        ids = [e["event_id"] for e in sub.alarm_events()]
        unique = list(dict.fromkeys(ids))  # delivery is at least once: a repeat carries the same id
        assert unique == [r[3] for r in stored]
    finally:
        serve.stop()
        sub.close()
        broker.stop()


def test_kill_9_then_restart_loses_and_duplicates_nothing(episode, reference, tmp_path):
    log, overlay = episode
    db = tmp_path / "store.sqlite"
    args = [f"--gearbox={GEARBOX},{overlay}", f"--source=replay://{log}?speed=4", f"--db={db}"]
    first = Serve(args, tmp_path)
    first.wait_for(lambda: any(r[1] == "raise" for r in _store_events(db, "scuffing")), 60, "the scuffing raise")
    first.wait_for(lambda: first.get(f"/api/gearboxes/{GEARBOX}")["frames"] >= 40, 60, "frames after the raise")
    assert first.stop(signal.SIGKILL) == -signal.SIGKILL
    con = sqlite3.connect(db)
    frames_before = con.execute("SELECT count(*) FROM feature_frames").fetchone()[0]
    assert 30 < frames_before < 79  # killed mid-stream
    second = Serve(args, tmp_path)
    try:
        second.wait_for(lambda: second.source_ended(GEARBOX), what="the end of the replay")
        snap = second.get(f"/api/gearboxes/{GEARBOX}")
        assert snap["resumed_frames"] >= frames_before  # recognised as evaluated, not evaluated again
    finally:
        assert second.stop() == 0
    events = _store_events(db)
    assert len({r[3] for r in events}) == len(events)  # no event twice
    # the event log and the final states are those of one uninterrupted pass (the offline analysis)
    assert [(a, k, t) for a, k, t, _ in events] == _reference_events(reference)
    assert con.execute("SELECT count(*) FROM feature_frames").fetchone()[0] == 79
    states = dict(con.execute("SELECT alarm, raised FROM alarm_states").fetchall())
    assert states["scuffing"] == 1


def test_kill_9_twice_in_a_paced_replay_gives_analyzes_frames_and_twin_bit_for_bit(episode, reference, tmp_path):
    """Issue 34 item 4: a paced replay killed twice shed after every restart (the pace started beside
    the catch-up's backlog), the shed count landed on a frame that was then thrown away, and every
    twin column differed from analyze's for the rest of the run. Now the pace starts once the
    catch-up is evaluated, so nothing is shed, and every stored frame -- features, scuffing rating and
    twin alike -- equals analyze's of the same log, bit for bit."""
    from monitor.core.frames import frame_id

    log, overlay = episode
    db = tmp_path / "store.sqlite"
    args = [f"--gearbox={GEARBOX},{overlay}", f"--source=replay://{log}?speed=4", f"--db={db}", "--log-format=json"]
    logs = []
    for frames in (25, 50):
        run = Serve(args, tmp_path)
        run.wait_for(lambda n=frames: sqlite3.connect(db).execute("SELECT count(*) FROM feature_frames").fetchone()[0] >= n,
                     90, f"{frames} stored frames")  # fmt: skip
        assert run.stop(signal.SIGKILL) == -signal.SIGKILL
        logs.append(run.log_text())
    last = Serve(args, tmp_path)
    try:
        last.wait_for(lambda: last.source_ended(GEARBOX), what="the end of the replay")
        snap = last.get(f"/api/gearboxes/{GEARBOX}")
        assert snap["shed_samples"] == 0 and snap["resumed_frames"] >= 50
    finally:
        assert last.stop() == 0
    logs.append(last.log_text())
    assert not any("falling behind" in text for text in logs)
    table = reference.table
    con = sqlite3.connect(db)
    stored = {f: json.loads(d) for f, d in con.execute("SELECT frame, data FROM feature_frames")}
    assert len(stored) == len(table) == 79
    differ, compared = [], 0
    for row in table.to_dict("records"):
        got = stored[frame_id(log.name, row["window"])]
        for column, value in got.items():
            if column in ("frame", "log") or isinstance(value, str) or column not in row:
                continue
            want = row[column]
            same = (value is None and (want is None or want != want)) or value == want
            compared += 1
            if not same:
                differ.append((row["frame"], column, value, want))
    assert compared > 79 * 100 and differ == [], differ[:5]
    assert sum(got.get("quality.shed", 0.0) for got in stored.values()) == 0.0
    assert any(k.startswith("twin.") for k in got)


def test_http_api_refuses_without_the_token_and_answers_4xx_to_bad_requests(episode, tmp_path):
    log, overlay = episode
    db = tmp_path / "store.sqlite"
    serve = Serve([f"--gearbox={GEARBOX},{overlay}", f"--source=replay://{log}?speed=0", f"--db={db}"], tmp_path)
    try:
        serve.wait_for(lambda: serve.source_ended(GEARBOX), what="the end of the replay")
        base = serve.base + f"/api/gearboxes/{GEARBOX}/alarms/scuffing"
        assert http(base + "/acknowledge", "POST")[0] == 401
        assert http(base + "/acknowledge", "POST", token="wrong")[0] == 403
        assert http(base + "/acknowledge", "POST", token=TOKEN, raw=b"{not json")[0] == 400
        assert http(base + "/shelve", "POST", {"duration_s": -5}, token=TOKEN)[0] == 400
        # issue 34: true was a 1 s shelf, and 1e300 s a 500 (an int64 overflow of frame time)
        assert http(base + "/shelve", "POST", {"duration_s": True}, token=TOKEN)[0] == 400
        assert http(base + "/shelve", "POST", {"duration_s": 1e300}, token=TOKEN)[0] == 400
        assert http(base + "/shelve", "POST", ["a list"], token=TOKEN)[0] == 400
        assert http(base + "/explode", "POST", token=TOKEN)[0] == 404
        assert http(serve.base + f"/api/gearboxes/{GEARBOX}/alarms/nope/acknowledge", "POST", token=TOKEN)[0] == 404
        assert http(serve.base + "/api/gearboxes/other")[0] == 404
        assert http(serve.base + f"/api/gearboxes/{GEARBOX}/events?limit=abc")[0] == 400
        assert http(serve.base + f"/api/gearboxes/{GEARBOX}/features?limit=0")[0] == 400
        assert http(serve.base + "/api/health", "DELETE")[0] == 405
        status, doc = http(serve.base + "/no/such/page")
        assert status == 404 and "error" in doc
        assert http(serve.base + "/api/reload", "POST")[0] == 401
        # unacknowledged before; the token acknowledges it, in the store too
        assert serve.get(f"/api/gearboxes/{GEARBOX}/alarms")["scuffing"]["state"] == "unacknowledged"
        status, doc = http(base + "/acknowledge", "POST", {"note": "seen on the rig"}, token=TOKEN)
        assert status == 200 and doc["state"]["state"] == "acknowledged" and doc["events"][0]["kind"] == "acknowledge"
        row = sqlite3.connect(db).execute("SELECT state FROM alarm_states WHERE alarm = 'scuffing'").fetchone()
        assert row == ("acknowledged",)
        metrics = http(serve.base + "/metrics")[1]
        assert 'gearwatch_frames_processed_total{gearbox="scuffing-rig"} 79.0' in metrics
        assert "gearwatch_processing_latency_seconds_bucket" in metrics and "gearwatch_scuffing_safety_factor_ratio" in metrics
    finally:
        serve.stop()
    # with no token configured, writes are off
    serve = Serve([f"--gearbox={GEARBOX},{overlay}", f"--source=replay://{log}?speed=0", f"--db={tmp_path / 'b.sqlite'}"],
                  tmp_path, token=None)  # fmt: skip
    try:
        status, doc = http(serve.base + f"/api/gearboxes/{GEARBOX}/alarms/scuffing/acknowledge", "POST", token="anything")
        assert status == 403 and "writes are off" in doc["error"]
    finally:
        serve.stop()


def test_the_server_binds_to_loopback_by_default():
    from monitor.cli import build_parser
    from monitor.service.runtime import parse_http_address

    args = build_parser().parse_args(["serve", "--gearbox", GEARBOX, "--source", "replay://x.mcap"])
    assert parse_http_address(args.http) == ("127.0.0.1", 8765)
    assert parse_http_address("[::1]:9000") == ("::1", 9000)
    with pytest.raises(ValueError, match="port"):
        parse_http_address("127.0.0.1:http")


def test_config_reload_validates_first_and_keeps_the_running_config(episode, tmp_path):
    log, overlay = episode
    cfg = tmp_path / "reloadable.toml"
    cfg.write_text(overlay.read_text())
    serve = Serve([f"--gearbox={GEARBOX},{cfg}", f"--source=replay://{log}?speed=2", f"--db={tmp_path / 's.sqlite'}"],
                  tmp_path)  # fmt: skip
    try:
        cfg.write_text(overlay.read_text() + '\n[alarms.scuffing_2]\ntwin = "s_b"\nalert_low = "one"\n')
        status, doc = http(serve.base + "/api/reload", "POST", token=TOKEN)
        assert status == 422 and not doc["reloaded"] and any("alert_low" in e for e in doc["errors"])
        assert "scuffing_2" not in serve.get(f"/api/gearboxes/{GEARBOX}/alarms")  # the running config kept
        cfg.write_text(overlay.read_text() + '\n[alarms.scuffing_2]\ntwin = "s_b"\nalert_low = 2.5\n')
        status, doc = http(serve.base + "/api/reload", "POST", token=TOKEN)
        assert status == 200 and "scuffing_2" in doc["alarm_rules"][GEARBOX]
        assert "scuffing_2" in serve.get(f"/api/gearboxes/{GEARBOX}/alarms")
        cfg.write_text(overlay.read_text() + '\n[alarms.scuffing_3]\ntwin = "s_b"\nalert_low = 3.0\n')
        serve.proc.send_signal(signal.SIGHUP)
        serve.wait_for(lambda: "scuffing_3" in serve.get(f"/api/gearboxes/{GEARBOX}/alarms"), 20, "the SIGHUP reload")
        assert "scuffing_2" not in serve.get(f"/api/gearboxes/{GEARBOX}/alarms")
    finally:
        assert serve.stop() == 0


def test_a_service_that_cannot_keep_up_sheds_counts_and_alarms(episode, tmp_path):
    log, overlay = episode
    db = tmp_path / "store.sqlite"
    # a one-item queue sheds whatever arrives while a frame is computed (about 1600 items at any replay
    # speed from 25x up); at 200x so little is left that 0-2 windows formed and in 1 run of 5 none, so
    # the shed alarm had no frame to fire on. At 25x 28-54 windows form (measured over 5 runs each).
    serve = Serve([f"--gearbox={GEARBOX},{overlay}", f"--source=replay://{log}?speed=25", "--queue-items=1", f"--db={db}"],
                  tmp_path)  # fmt: skip
    try:
        serve.wait_for(lambda: serve.source_ended(GEARBOX), what="the end of the replay")
        snap = serve.get(f"/api/gearboxes/{GEARBOX}")
        assert snap["shed_samples"] > 0 and snap["shed_items"] > 0
        shed_total = [
            line for line in http(serve.base + "/metrics")[1].splitlines() if line.startswith("gearwatch_shed_samples_total{")
        ]
        assert shed_total and float(shed_total[0].split()[-1]) == snap["shed_samples"]
        # the data-quality alarm (configs/scuffing-rig.toml); the message says how many frames formed
        assert snap["alarms"]["stream_shed"]["raised"] >= 1, {k: v for k, v in snap.items() if k != "alarms"}
        assert "falling behind" in serve.log_text()
    finally:
        serve.stop()


def _run_in_thread(service):
    import threading

    t = threading.Thread(target=service.run, daemon=True)
    t.start()
    return t


def _wait(predicate, timeout_s=60.0, what=""):
    wait_until(predicate, timeout_s, what)


def test_serve_on_a_python_can_bus_gives_the_frames_of_the_logged_run(tmp_path):
    """A CAN log of the simulated rig put on a python-can virtual bus (in this process: the virtual
    interface does not cross processes, and the tests send nothing to multicast) gives the service
    the same windows as ``analyze`` of the log."""
    import can

    from ingest.live import send_log
    from monitor.config import builtin_configs, load_config
    from monitor.offline.analyze import run_analysis
    from monitor.offline.simulate import rig_run_spec, simulate_to_log
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import parse_source

    cfg = load_config(builtin_configs()[GEARBOX])
    log = tmp_path / "run.blf"
    simulate_to_log(cfg, rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=60.0, duration_s=6.0), log, model="signal")
    reference = run_analysis([str(log)], cfg, tmp_path / "ref", progress=False, report=False).table
    service = Service([GearboxSpec((GEARBOX,), cfg)], [parse_source("can://virtual/gearwatch-test-bus")],
                      db_path=str(tmp_path / "s.sqlite"), http=None)  # fmt: skip
    thread = _run_in_thread(service)
    worker = service.workers[GEARBOX]
    from can.interfaces import virtual

    # the service's source thread has its bus open (frames sent before would reach no one)
    _wait(lambda: virtual.channels.get("gearwatch-test-bus"), 60, "the service's bus")
    # one accelerometer frame lost on the way (the 1000th): a jump of its counter
    frames = list(can.BLFReader(str(log)))
    accel_id = next(m.arbitration_id for m in frames if len(m.data) == 64)
    lost = [i for i, m in enumerate(frames) if m.arbitration_id == accel_id][1000]
    damaged = tmp_path / "lost-frame.blf"
    with can.BLFWriter(str(damaged)) as w:
        for i, m in enumerate(frames):
            if i != lost:
                w.on_message_received(m)
    with can.Bus(interface="virtual", channel="gearwatch-test-bus") as bus:
        # at the recorded pace: a live bus stamps the slow signals as they arrive
        send_log(damaged, bus, speed=1.0)
    _wait(lambda: worker.state.frames >= len(reference) - 3, 60, "the frames")
    service.stopping.set()
    thread.join(60)
    assert not thread.is_alive()
    got = list(worker.state.recent)
    # a bus stream has no end: the last windows wait for samples after them (the slow channels'
    # next value), where the log's end closes them
    assert len(reference) - 3 <= len(got) < len(reference)
    for row in got:
        ref = reference[reference["window"] == row["window"]].iloc[0]
        if row["quality.dropped_frames"] or row["quality.gaps"]:
            continue  # the windows around the lost frame hold fewer samples than the log's
        assert row["accel_pinion.rms"] == pytest.approx(ref["accel_pinion.rms"], rel=1e-9)
        # a live bus stamps frames as they arrive: the windows sit on the counter clock from there
        assert row["start_ns"] - got[0]["start_ns"] == ref["start_ns"] - reference["start_ns"].iloc[0]
    # the source's counter jump reached the frames and raised the data-quality alarm (the rig config's)
    assert sum(r["quality.dropped_frames"] for r in got) == 1
    assert worker.alarm_states()["can_dropped_frames"]["raised"] == 1


def test_serve_follows_a_growing_mcap_file(tmp_path):
    """A recorder's file, written in two halves while the service follows it: every window of the
    whole run, and the stream ends when the file stops growing."""
    from monitor.config import builtin_configs, load_config
    from monitor.offline.simulate import rig_run_spec, simulate_to_log
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import parse_source

    cfg = load_config(builtin_configs()[GEARBOX])
    whole = tmp_path / "whole.mcap"
    simulate_to_log(cfg, rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=60.0, duration_s=10.0), whole, model="signal")
    data = whole.read_bytes()  # several 256 KiB chunks: the first half holds whole ones
    path = tmp_path / "growing.mcap"
    path.write_bytes(data[: len(data) // 2])
    service = Service([GearboxSpec((GEARBOX,), cfg)], [parse_source(f"follow://{path}?idle_s=3")],
                      db_path=str(tmp_path / "s.sqlite"), http=None, exit_when_done=True)  # fmt: skip
    thread = _run_in_thread(service)
    worker = service.workers[GEARBOX]
    _wait(lambda: worker.state.frames >= 1, 60, "frames from the first half")
    half = worker.state.frames
    with open(path, "ab") as fh:
        fh.write(data[len(data) // 2 :])
    thread.join(60)
    assert not thread.is_alive() and worker.state.source_ended
    assert half < worker.state.frames == 19  # 10 s: 1 s windows at 0.5 s hops


def test_a_source_that_cannot_be_read_is_a_failed_run_not_a_success(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "monitor.cli", "serve", "--gearbox", GEARBOX, "--source",
                           f"replay://{tmp_path / 'gone.mcap'}", "--db", str(tmp_path / "s.sqlite"), "--http", "off",
                           "--exit-when-done"], capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 1
    assert "the source failed" in proc.stderr and "gone.mcap: no such file" in proc.stderr
    for bad, flag in (("bogus://x", "scheme"), ("replay://x.mcap?speed=fast", "speed='fast'"), ("can://virtual", "CHANNEL")):
        proc = subprocess.run([sys.executable, "-m", "monitor.cli", "serve", "--gearbox", GEARBOX, "--source", bad, "--http", "off"],
                              capture_output=True, text=True, timeout=60)  # fmt: skip
        assert proc.returncode == 2 and flag in proc.stderr and "Traceback" not in proc.stderr
