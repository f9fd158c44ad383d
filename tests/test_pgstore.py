"""The fleet store on a real PostgreSQL (Debian's package, started by the tests in a temporary data
directory on a loopback port): the store's behaviour as on SQLite, analyze --db into it, and two
``serve`` processes writing one database with a kill -9 of one in the middle."""

from __future__ import annotations

import signal

import pytest

from tests.service_helpers import SCUFFING_OVERLAY, Postgres, Serve

# paced live sources (a replay at a speed, a bus, a growing file) shed what a starved worker cannot
# take: these run on their own after the parallel part of the suite (pyproject's serial marker)
pytestmark = pytest.mark.serial

pytest.importorskip("psycopg")


@pytest.fixture(scope="module")
def pg(tmp_path_factory):
    server = Postgres(tmp_path_factory.mktemp("pg")).start()
    yield server
    server.stop()


def _fresh(pg, name):
    pg.query(f"DROP DATABASE IF EXISTS {name}")
    pg.query(f"CREATE DATABASE {name}")
    return pg.url.rsplit("/", 1)[0] + f"/{name}"


def test_the_store_migrates_once_and_stores_an_event_once(pg):
    from monitor.alarms.engine import AlarmEvent
    from monitor.store.backends import open_store
    from monitor.store.postgres import PG_SCHEMA_VERSION
    from monitor.store.sqlite import OutboxMessage

    url = _fresh(pg, "unit")
    with open_store(url) as a, open_store(url) as b:  # the second finds the schema there
        assert a.version == b.version == PG_SCHEMA_VERSION
        e = AlarmEvent(
            "g1", "rms_high", 5_000_000_000, "raise", "normal", "unacknowledged", "alert", "high", 7.0, 6.0, "", "log#9"
        )
        msg = OutboxMessage("gearwatch/g1/alarms/rms_high", "{}", 1, False)
        state = {"last_time_ns": 5_000_000_000, "rules": {}}
        assert a.save("g1", state, [e], {}, outbox=[(msg, e)]) == [e]
        assert b.save("g1", state, [e], {}, outbox=[(msg, e)]) == []  # the same event from another process: a no-op
        assert len(a.events("g1")) == 1 and a.outbox_size(["g1"]) == 1 and a.outbox_size(["g2"]) == 0
        assert a.engine_state("g1") == state and a.gearboxes() == ["g1"]
        a.save("g1", {"last_time_ns": 6_000_000_000, "rules": {}}, [], {})  # the upsert replaces the state
        assert b.engine_state("g1")["last_time_ns"] == 6_000_000_000
    import psycopg

    with psycopg.connect(url) as conn:  # migrated once, though two stores opened it
        assert conn.execute("SELECT count(*), max(version) FROM gearwatch_schema").fetchone() == (
            PG_SCHEMA_VERSION,
            PG_SCHEMA_VERSION,
        )


def test_one_writer_per_gearbox_on_postgres_even_when_two_take_the_lease_at_once(pg, tmp_path):
    """The writer lease (monitor.store.lease) on PostgreSQL: of 8 threads that each take the same
    gearbox's lease at once (one store connection each), exactly one gets it -- the advisory lock
    orders them; without it, two that both found no lease stored would both upsert theirs. Retention
    and the store's size read the same as on SQLite."""
    import threading

    from monitor.alarms.engine import AlarmEvent
    from monitor.store.backends import open_store
    from monitor.store.lease import new_lease

    url = _fresh(pg, "lease")
    stores = [open_store(url) for _ in range(8)]
    leases = [new_lease(f"http://127.0.0.1:{9000 + i}/") for i in range(8)]
    got: list[object] = [None] * 8
    go = threading.Barrier(8)

    def take(i: int) -> None:
        go.wait()
        got[i] = stores[i].take_lease("g1", leases[i])

    threads = [threading.Thread(target=take, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    winners = [i for i in range(8) if got[i] is None]
    assert len(winners) == 1
    holder = stores[0].lease("g1")
    assert holder is not None and holder.holder == leases[winners[0]].holder
    assert all(got[i].holder == holder.holder for i in range(8) if i != winners[0])  # each refused names the winner
    a = stores[0]
    ev = [AlarmEvent("g1", "rms_high", t * 10**9, "raise", "normal", "unacknowledged", "alert", "high", frame=f"x#{t}")
          for t in (1, 50, 100)]  # fmt: skip
    a.save("g1", {"last_time_ns": 100 * 10**9, "rules": {}}, ev, {})
    a.add_frames("g1", [{"frame": f"x#{t}", "window": t, "start_ns": t * 10**9, "end_ns": (t + 1) * 10**9} for t in range(100)])
    assert a.prune("g1", frames_before_ns=91 * 10**9, events_before_ns=50 * 10**9) == (90, 1)
    assert a.frame_count("g1") == 10 and [e.time_ns for e in a.events("g1")] == [50 * 10**9, 100 * 10**9]
    assert a.size_bytes() > 0
    for s in stores:
        s.close()


def test_analyze_into_postgres_matches_sqlite(pg, short_rig_log, rig_config, tmp_path):
    from monitor.offline.analyze import run_analysis
    from monitor.store.backends import open_store

    url = _fresh(pg, "analysis")
    run_analysis([str(short_rig_log)], rig_config, tmp_path / "pg", progress=False, db=url, report=False)
    run_analysis([str(short_rig_log)], rig_config, tmp_path / "lite", progress=False, db=tmp_path / "s.sqlite", report=False)
    with open_store(url) as p, open_store(tmp_path / "s.sqlite") as s:
        assert p.events() == s.events() and p.alarm_states() == s.alarm_states()
        assert p.frame_count() == s.frame_count() == 23
        # analyzing the same log again raises nothing twice (the engine's stored time, the event ids)
        run_analysis([str(short_rig_log)], rig_config, tmp_path / "pg2", progress=False, db=url, report=False)
        assert p.events() == s.events()


def test_two_services_on_one_database_with_a_kill_9(pg, tmp_path):
    from monitor.config import builtin_configs, load_config
    from monitor.offline.analyze import run_analysis
    from monitor.offline.simulate import Episode, rig_run_spec, simulate_to_log

    url = _fresh(pg, "fleet")
    overlays, logs, reference = {}, {}, {}
    for cell in ("cell-1", "cell-2"):
        overlays[cell] = tmp_path / f"{cell}.toml"
        overlays[cell].write_text(f'[gearbox]\nid = "{cell}"\n' + SCUFFING_OVERLAY)
        cfg = load_config(builtin_configs()["scuffing-rig"], [overlays[cell]])
        logs[cell] = tmp_path / f"{cell}.mcap"
        spec = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(60.0, 110.0), duration_s=30.0,
                            seed=1 if cell == "cell-1" else 2)  # fmt: skip
        simulate_to_log(cfg, spec, logs[cell], model="twin", episode=Episode(8.0, 30.0, 100.0))
        out = run_analysis([str(logs[cell])], cfg, tmp_path / f"ref-{cell}", progress=False, report=False)
        reference[cell] = [(e.alarm, e.kind, e.time_ns) for e in out.alarms.events]

    def args(cell):
        return [f"--gearbox=scuffing-rig,{overlays[cell]}", f"--source=replay://{logs[cell]}?speed=3", f"--db={url}"]

    def events(cell):
        return pg.query("SELECT alarm, kind, time_ns, event_id FROM alarm_events WHERE gearbox = %s ORDER BY time_ns, id", cell,
                        url=url)  # fmt: skip

    one, two = Serve(args("cell-1"), tmp_path), Serve(args("cell-2"), tmp_path)
    one.wait_for(lambda: one.get("/api/gearboxes/cell-1")["frames"] >= 25, 60, "cell-1 past the torque step")
    assert one.stop(signal.SIGKILL) == -signal.SIGKILL
    killed_at = pg.query("SELECT count(*) FROM feature_frames WHERE gearbox = 'cell-1'", url=url)[0][0]
    assert 20 <= killed_at < 59
    again = Serve(args("cell-1"), tmp_path)
    try:
        again.wait_for(lambda: again.source_ended("cell-1"), what="cell-1's restart to finish")
        two.wait_for(lambda: two.source_ended("cell-2"), what="cell-2 to finish")
    finally:
        assert again.stop() == 0 and two.stop() == 0
    for cell in ("cell-1", "cell-2"):
        got = events(cell)
        assert len({r[3] for r in got}) == len(got)  # none twice
        assert sorted((a, k, t) for a, k, t, _ in got) == sorted(reference[cell])  # none lost: one uninterrupted pass's
        assert pg.query("SELECT count(*) FROM feature_frames WHERE gearbox = %s", cell, url=url) == [(59,)]  # 30 s of windows
