"""Alarms in ``analyze``: a simulated overload episode raises the RMS alarm once and clears it after
the episode with the off-delay; the same events are in summary.json and in the SQLite store; a
healthy run raises nothing; ``alarms ack`` changes the stored state; a second ``analyze --db``
continues from the stored states and baselines; ``--fail-on`` sets exit code 3.

Expected times follow from the scuffing rig's rule (configs/scuffing-rig.toml: alert 6 m/s^2,
vote 2 of 3, on-delay 3 s, off-delay 10 s, start-up 10 s) and the window grid (1 s windows every
0.5 s, a frame's time is its window's end): the simulated rig's RMS is 4.4 m/s^2 at 20 N*m and 10.1
at 100 N*m (40 degC oil), so a window half in the episode (RMS sqrt((10.1^2 + 4.4^2) / 2) = 7.8) is
over the alert and one wholly outside is not.
"""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys

import pytest

from monitor.cli import main
from monitor.offline.simulate import RUN_EPOCH_NS, Episode, rig_run_spec, simulate_to_log
from monitor.store.sqlite import SCHEMA_VERSION, SqliteStore, StoreError

S = 1_000_000_000
EPISODE = (20.0, 35.0, 100.0)  # 100 N*m from 20 to 35 s of a 50 s run at 20 N*m


@pytest.fixture(scope="module")
def logs(tmp_path_factory, rig_config):
    folder = tmp_path_factory.mktemp("alarm-logs")
    spec = rig_run_spec(rig_config, speed_rpm=1200.0, torque_nm=20.0, duration_s=50.0)
    out = {"fault": folder / "fault.mcap", "healthy": folder / "healthy.mcap", "later": folder / "later.mcap"}
    simulate_to_log(rig_config, spec, out["fault"], model="twin", episode=Episode(*EPISODE))
    simulate_to_log(rig_config, spec, out["healthy"], model="twin")
    simulate_to_log(
        rig_config,
        rig_run_spec(rig_config, speed_rpm=1200.0, torque_nm=20.0, duration_s=45.0),
        out["later"],
        model="twin",
        start_s=50.0,
    )
    return out


def _analyze(capsys, *args):
    code = main(["analyze", *map(str, args), "--gearbox", "scuffing-rig", "--json", "--no-report"])  # alarms only
    return code, json.loads(capsys.readouterr().out)


def _t(e):
    return (e["time_ns"] - RUN_EPOCH_NS) / S


def test_an_overload_episode_raises_the_rms_alarm_once_and_clears_it_after_the_off_delay(logs, tmp_path, capsys):
    db = tmp_path / "alarms.db"
    code, summary = _analyze(capsys, logs["fault"], "--out", tmp_path / "out", "--db", db)
    assert code == 0
    events = summary["alarms"]["events"]
    rms = [e for e in events if e["alarm"] == "rms_high" and e["kind"] in ("raise", "clear")]
    start, end, _ = EPISODE
    # raise: the window ending at start + 0.5 s is half in the episode, the one at start + 1.0 s
    # makes two of three, confirmed after the 3 s on-delay. Clear: the window ending at
    # end + 0.5 s is the last over the alert; at end + 1.5 s only one of the last three is, and
    # the clear is confirmed 10 s later.
    assert [(e["kind"], _t(e), e["severity"]) for e in rms] == [
        ("raise", start + 1.0 + 3.0, "alert"),
        ("clear", end + 1.5 + 10.0, "alert"),
    ]
    assert rms[0]["value"] > 6.0 and rms[0]["limit"] == 6.0 and rms[0]["frame"] == "fault.mcap#46"  # window k ends at 1 + 0.5 k s
    assert summary["alarms"]["states"]["rms_high"]["state"] == "rtn_unacknowledged"
    assert summary["alarms"]["raised"] == {"alert": 1, "danger": 0}
    # the other rules saw nothing: no kurtosis, clipping or silent-sensor alarm
    assert {e["alarm"] for e in events if e["kind"] == "raise"} == {"rms_high"}
    # the same events in the store, in the same order
    with SqliteStore(db) as store:
        stored = [e.to_dict() for e in store.events("scuffing-rig")]
        assert store.frame_count("scuffing-rig") == summary["frames"]
    assert stored == events
    # and in summary.json on disk
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["alarms"]["events"] == events


def test_a_healthy_run_raises_no_alarm(logs, tmp_path, capsys):
    code, summary = _analyze(capsys, logs["healthy"], "--out", tmp_path / "out", "--fail-on", "alert")
    assert code == 0
    kinds = {e["kind"] for e in summary["alarms"]["events"]}
    assert kinds == {"suppress", "unsuppress"}  # the start-up suppression of each rule that has one
    assert summary["alarms"]["raised"] == {"alert": 0, "danger": 0}
    assert all(s["state"] == "normal" for s in summary["alarms"]["states"].values())
    # at a constant 40 degC the oil temperature spans its sensor's noise only: no slope per 40 K
    steps = summary["temperature_steps"]["channels"]["accel_pinion"]
    assert steps["fit"] == {} and "under one 10 K step" in steps["fit_note"]


def test_fail_on_exits_3_on_a_raised_alarm_of_that_severity(logs, tmp_path):
    def run(*extra):
        cmd = [sys.executable, "-m", "monitor.cli", "analyze", str(logs["fault"]), "--gearbox", "scuffing-rig", "--no-report"]
        return subprocess.run([*cmd, "--out", str(tmp_path / "o"), *extra], capture_output=True, text=True)

    r = run("--fail-on", "alert")
    assert r.returncode == 3, r.stderr
    assert "fail-on alert: 1 alarm(s) raised (rms_high)" in r.stderr
    assert "rms_high" in r.stdout and "rtn_unacknowledged" in r.stdout  # the alarm table
    assert run("--fail-on", "danger").returncode == 0  # only an alert was raised
    assert run().returncode == 0


def test_ack_in_the_store_and_a_second_analyze_continues_from_states_and_baselines(logs, tmp_path, capsys):
    db = tmp_path / "alarms.db"
    _, first = _analyze(capsys, logs["fault"], "--out", tmp_path / "a", "--db", db)
    assert first["alarms"]["continued_from_store"] is False
    # the resonance baseline of the light class learns from 60 evaluated windows: the fault log
    # has 38 (after the 10 s start-up and outside the episode), so it is still learning
    assert "light" not in first["alarms"]["states"]["resonance_shift"]["baselines"]
    assert main(["alarms", "ack", "rms_high", "--db", str(db), "--note", "overload test, expected"]) == 0
    out = capsys.readouterr().out
    assert "acknowledge: rtn_unacknowledged -> normal" in out
    with SqliteStore(db) as store:
        state = {r["alarm"]: r["state"] for r in store.alarm_states("scuffing-rig")}
        assert state["rms_high"] == "normal"
        ack = store.events("scuffing-rig", "rms_high")[-1]
        assert ack.kind == "acknowledge" and "overload test, expected" in ack.note
        # an action's time is the gearbox's clock: the end of the last window evaluated (50 s)
        assert ack.time_ns == store.engine_state("scuffing-rig")["last_time_ns"] == RUN_EPOCH_NS + 50 * S
    # the later run starts where the first ended: no start-up suppression again, the baseline
    # finishes learning on its windows, and nothing is raised
    _, second = _analyze(capsys, logs["later"], "--out", tmp_path / "b", "--db", db)
    alarms = second["alarms"]
    assert alarms["continued_from_store"] is True
    assert [e["kind"] for e in alarms["events"]] == []
    learned = alarms["states"]["resonance_shift"]["baselines"]["light"]
    assert RUN_EPOCH_NS + 50 * S < learned["learned_ns"] < RUN_EPOCH_NS + 95 * S
    with SqliteStore(db) as store:
        assert [(b["alarm"], b["op_class"]) for b in store.baselines("scuffing-rig")] == [("resonance_shift", "light")]
    # the same log again adds nothing: its windows were evaluated already
    _, third = _analyze(capsys, logs["later"], "--out", tmp_path / "c", "--db", db)
    assert third["alarms"]["windows_already_in_store"] == third["frames"] and third["alarms"]["events"] == []


def test_shelve_list_and_show_through_the_command_line(logs, tmp_path, capsys):
    db = tmp_path / "alarms.db"
    _analyze(capsys, logs["fault"], "--out", tmp_path / "a", "--db", db)
    assert main(["alarms", "shelve", "kurtosis_high", "--db", str(db), "--for-s", "60"]) == 0
    capsys.readouterr()
    assert main(["alarms", "list", "--db", str(db), "--active", "--json"]) == 0
    active = {r["alarm"]: r["state"] for r in json.loads(capsys.readouterr().out)["alarms"]}
    assert active == {"kurtosis_high": "shelved", "rms_high": "rtn_unacknowledged"}
    assert main(["alarms", "show", "rms_high", "--db", str(db), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert [e["kind"] for e in shown["events"]] == ["suppress", "unsuppress", "raise", "clear"]
    assert main(["alarms", "ack", "nosuch", "--db", str(db)]) == 2  # a usage error (README's exit codes; issue 35)
    assert "no stored alarm 'nosuch'" in capsys.readouterr().err
    assert main(["alarms", "list", "--db", str(tmp_path / "missing.db")]) == 2
    assert main(["alarms", "unshelve", "kurtosis_high", "--db", str(db)]) == 0
    assert main(["alarms", "disable", "rms_high", "--db", str(db), "--json"]) == 0
    capsys.readouterr()
    assert main(["alarms", "list", "--db", str(db), "--json"]) == 0
    states = {r["alarm"]: r["state"] for r in json.loads(capsys.readouterr().out)["alarms"]}
    assert (states["kurtosis_high"], states["rms_high"]) == ("normal", "out_of_service")
    assert main(["alarms", "enable", "rms_high", "--db", str(db)]) == 0
    assert "return_to_service: out_of_service -> normal" in capsys.readouterr().out  # it had cleared
    assert (
        main(["analyze", str(logs["fault"]), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "x"), "--db", str(tmp_path)])
        == 1
    )
    assert "is a folder; --db takes a SQLite file" in capsys.readouterr().err


def test_store_schema_migrates_forward_and_refuses_newer_or_foreign_files(tmp_path):
    from monitor.store.sqlite import MIGRATIONS

    old = tmp_path / "v1.db"
    con = sqlite3.connect(old)
    for statement in MIGRATIONS[0].split(";"):
        if statement.strip():
            con.execute(statement)
    con.execute("INSERT INTO engine_states (gearbox, data, updated_ns) VALUES ('g', '{\"rules\": {}}', 5)")
    con.execute("PRAGMA user_version = 1")
    con.commit()
    con.close()
    with SqliteStore(old) as store:
        assert store.version == SCHEMA_VERSION == 5
        assert store.engine_state("g") == {"rules": {}}  # data kept
    indexes = {r[0] for r in sqlite3.connect(old).execute("SELECT name FROM sqlite_master WHERE type = 'index'")}
    assert {"alarm_events_by_alarm", "feature_frames_by_time", "alarm_events_by_id"} <= indexes
    assert sqlite3.connect(old).execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    newer = tmp_path / "v9.db"
    con = sqlite3.connect(newer)
    con.execute("PRAGMA user_version = 9")
    con.commit()
    con.close()
    with pytest.raises(StoreError, match="schema version 9 is newer"):
        SqliteStore(newer)
    foreign = tmp_path / "other.db"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    with pytest.raises(StoreError, match="not a gearwatch store"):
        SqliteStore(foreign)
    text = tmp_path / "text.db"
    text.write_text("this is not a database\n" * 100)
    with pytest.raises(StoreError, match="not a usable SQLite store"):
        SqliteStore(text)


def test_a_second_writer_waits_for_the_first(tmp_path):
    db = tmp_path / "a.db"
    SqliteStore(db).close()
    store = SqliteStore(db, busy_timeout_s=0.2)
    holder = sqlite3.connect(db, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")  # another process holding the write lock
    with pytest.raises(StoreError, match="cannot take the write lock"):
        store.save("g", {"rules": {}}, [], {})
    holder.execute("ROLLBACK")
    store.save("g", {"rules": {}, "last_time_ns": 1}, [], {})
    assert store.engine_state("g") == {"rules": {}, "last_time_ns": 1}
    store.close()
