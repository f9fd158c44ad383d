"""Operator actions in the service's audit trail (issue 34): every action is its own event -- its
own id, who, the wall time and the data time -- stored and queued for the broker exactly once,
whatever the stream's clock does; an action after a restart, before a new frame, takes the time
the store holds. In process on a real SQLite store, through the same worker ``serve`` runs."""

from __future__ import annotations

import json
import time

import pytest

from ingest import open_log
from monitor.core.reading import source_options
from monitor.offline.simulate import Episode, rig_run_spec, simulate_to_log
from monitor.store.backends import open_store
from tests.service_helpers import health_of
from tests.service_helpers import worker_through_log as _worker

# a 100 N*m episode from 12 to 22 s of a 36 s run at 20 N*m: rms_high raises and clears (tests/test_core.py)
EPISODE = Episode(12.0, 22.0, 100.0)
NINE = ["acknowledge", "shelve", "unshelve", "shelve", "unshelve", "remove_from_service", "return_to_service",
        "remove_from_service", "return_to_service"]  # fmt: skip


@pytest.fixture(scope="module")
def episode_log(tmp_path_factory, rig_config):
    path = tmp_path_factory.mktemp("ops") / "episode.mcap"
    spec = rig_run_spec(rig_config, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(40.0, 80.0), duration_s=36.0)
    simulate_to_log(rig_config, spec, path, model="twin", episode=EPISODE)
    return path


def test_nine_actions_at_one_data_time_are_nine_events_stored_and_published_once(rig_config, episode_log, tmp_path):
    # before: the event id was (gearbox, alarm, time, kind, frame), so repeats at the data time the
    # ended source stands at were the same event: nine 200 answers, five rows stored
    db = tmp_path / "s.db"
    w = _worker(rig_config, db, episode_log)
    ids = []
    for i, action in enumerate(NINE):
        got = w.act(action, "rms_high", note=f"step {i}", duration_s=None, operator="alice")
        assert len(got) == 1, (action, got)
        ids.append(got[0]["event_id"])
    w.stop()
    w.wait(30)
    assert len(set(ids)) == 9
    store = open_store(str(db))
    try:
        ops = [e for e in store.events("scuffing-rig", "rms_high") if e.kind in set(NINE)]
        assert [e.kind for e in ops] == NINE
        assert len({e.time_ns for e in ops}) == 1  # one data time: the ended source's last frame
        assert all(e.note.startswith("by alice at 20") and f"step {i}" in e.note for i, e in enumerate(ops))
        published = [json.loads(m.payload) for m in store.outbox(limit=100_000) if m.topic.endswith("/alarms/rms_high")]
        assert [p["event_id"] for p in published if p["kind"] in NINE] == ids
    finally:
        store.close()


def test_an_action_after_a_restart_takes_the_stores_last_time_not_1970(rig_config, episode_log, tmp_path):
    db = tmp_path / "s.db"
    first = _worker(rig_config, db, episode_log)
    last_ns = first.state.last_end_ns
    first.stop()
    first.wait(30)
    assert last_ns and last_ns > 1_700_000_000 * 10**9  # the simulated run's 2025 clock
    again = _worker(rig_config, db)  # restarted, no new frame yet
    got = again.act("acknowledge", "rms_high", operator="bob")
    again.stop()
    again.wait(30)
    assert [e["time_ns"] for e in got] == [last_ns]
    store = open_store(str(db))
    try:
        (state,) = [s for s in store.alarm_states("scuffing-rig") if s["alarm"] == "rms_high"]
        assert state["since_ns"] == last_ns
    finally:
        store.close()


def test_a_dead_worker_makes_health_503_and_takes_no_more_items(rig_config, episode_log, tmp_path, monkeypatch):
    # issue 34 item 3: a worker that stopped left /api/health at 200 ("degraded"), so a supervisor
    # never restarted the service, and a source that waits for queue room waited on it for ever
    from monitor.core.gearbox import GearboxCore
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import parse_source

    def broken(self, item):
        raise RuntimeError("the pipeline stopped")

    monkeypatch.setattr(GearboxCore, "feed", broken)
    service = Service([GearboxSpec(("scuffing-rig",), rig_config)], [parse_source(f"replay://{episode_log}?speed=0")],
                      db_path=str(tmp_path / "s.db"), http=None)  # fmt: skip
    w = service.workers["scuffing-rig"]
    w.start()
    assert w.ready.wait(120)
    with open_log(str(episode_log), source_options(rig_config)) as log:
        items = iter(log)
        assert w.offer(next(items), wait=True)
        deadline = time.monotonic() + 30
        while w.state.error is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert w.state.error == "RuntimeError: the pipeline stopped"
        t0 = time.monotonic()
        taken = [w.offer(next(items), wait=True) for _ in range(400)]  # more than the queue holds
    assert not any(taken[-100:]) and time.monotonic() - t0 < 30  # refused, not blocked for ever

    status, doc = health_of(service)
    assert status == 503 and doc["status"] == "degraded"
    assert doc["gearboxes"]["scuffing-rig"]["error"] == "RuntimeError: the pipeline stopped"
    w.stop()
    w.wait(30)


def test_a_rule_removed_by_a_reload_leaves_the_state_table_and_keeps_its_events(rig_config, episode_log, tmp_path):
    # issue 34: "a removed rule stays in alarm_states" after a live reload
    import dataclasses

    db = tmp_path / "s.db"
    w = _worker(rig_config, db, episode_log)
    store = open_store(str(db))
    try:
        assert "kurtosis_high" in {s["alarm"] for s in store.alarm_states("scuffing-rig")}
        before = [e.kind for e in store.events("scuffing-rig", "kurtosis_high")]
        fewer = dataclasses.replace(rig_config, alarms={k: v for k, v in rig_config.alarms.items() if k != "kurtosis_high"})
        w.reload(fewer)
        w.stop()
        w.wait(30)
        states = {s["alarm"] for s in store.alarm_states("scuffing-rig")}
        assert states == set(rig_config.alarms) - {"kurtosis_high"}
        assert before and [e.kind for e in store.events("scuffing-rig", "kurtosis_high")] == before
        assert "kurtosis_high" not in (store.engine_state("scuffing-rig") or {})["rules"]
    finally:
        store.close()
