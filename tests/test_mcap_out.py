"""``analyze --mcap-out``: the raw channels and the results in one MCAP file, read back by
gearwatch's own reader (``inspect``), by the official Python mcap reader and by the independent
TypeScript reader (@mcap/core from npm, installed by .ci/run into tests/js)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

JS = Path(__file__).parent / "js"


@pytest.fixture(scope="module")
def results(tmp_path_factory, short_rig_log):
    from monitor.cli import main

    out = tmp_path_factory.mktemp("mcapout")
    mcap = out / "results.mcap"
    code = main(["analyze", str(short_rig_log), "--gearbox", "scuffing-rig", "--out", str(out / "a"), "--mcap-out", str(mcap)])
    assert code == 0
    summary = json.loads((out / "a" / "summary.json").read_text())
    return mcap, summary


def test_the_results_file_holds_the_raw_channels_and_every_result(results, short_rig_log, capsys):
    from monitor.cli import main

    mcap, summary = results
    counts = summary["mcap_out"]["messages_by_topic"]
    assert summary["outputs"]["mcap"] == str(mcap)
    assert main(["inspect", str(short_rig_log), "--json"]) == 0
    raw = {c["topic"]: c["messages"] for c in json.loads(capsys.readouterr().out)["channels"]}
    assert main(["inspect", str(mcap), "--json"]) == 0
    written = {c["topic"]: c["messages"] for c in json.loads(capsys.readouterr().out)["channels"]}
    assert written == counts  # what gearwatch reads back is what it says it wrote
    assert {t: counts[t] for t in raw} == raw  # every raw message copied
    windows = 23  # the 12 s run (conftest.short_rig_log): 1 s windows at 0.5 s hops
    assert counts["/gearwatch/features/accel_pinion"] == counts["/gearwatch/twin"] == counts["/gearwatch/operating"] == windows
    assert counts["/gearwatch/limits/rms_high"] == windows
    assert counts.get("/gearwatch/alarms", 0) == len(summary["alarms"]["events"])


def test_the_typescript_reader_decodes_every_channel(results):
    node = shutil.which("node")
    if node is None or not (JS / "node_modules" / "@mcap" / "core").is_dir():
        pytest.skip("node or tests/js/node_modules is missing (.ci/run runs npm ci in tests/js)")
    mcap, summary = results
    proc = subprocess.run([node, str(JS / "read_mcap.mjs"), str(mcap)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    counts = summary["mcap_out"]["messages_by_topic"]
    assert {t: c["count"] for t, c in doc["channels"].items()} == counts
    assert doc["decodeErrors"] == 0
    feat = doc["channels"]["/gearwatch/features/accel_pinion"]
    assert feat["schemaEncoding"] == "jsonschema" and feat["messageEncoding"] == "json"
    assert {"rms", "sd", "kurtosis", "mesh_h1_amp"} <= set(feat["schema"]["properties"])
    limits = doc["channels"]["/gearwatch/limits/rms_high"]["first"]
    assert limits["alert_high"] == 6.0 and limits["danger_high"] == 12.0  # configs/scuffing-rig.toml
    raw = doc["channels"]["/rig/accel/pinion_housing"]
    assert raw["schemaName"] == "gearwatch_msgs/msg/SampleBlock" and raw["schemaEncoding"] == "ros2msg"


def test_serve_record_writes_the_stream_and_its_results_as_mcap(short_rig_log, tmp_path, capsys):
    """``serve --record DIR``: one file per run holding every raw message the service took from its
    source and, per window, the same result channels as ``analyze --mcap-out`` of the same log --
    counts read back by gearwatch and by the TypeScript reader; a second run writes a second file."""
    import sqlite3

    from monitor.cli import main

    args = ["serve", "--gearbox", "scuffing-rig", "--source", f"replay://{short_rig_log}?speed=0",
            "--db", str(tmp_path / "s.sqlite"), "--http", "off", "--exit-when-done", "--record", str(tmp_path / "rec")]  # fmt: skip
    assert main(args) == 0
    files = sorted((tmp_path / "rec").glob("scuffing-rig-*.mcap"))
    assert len(files) == 1
    assert main(["inspect", str(short_rig_log), "--json"]) == 0
    raw = {c["topic"]: c["messages"] for c in json.loads(capsys.readouterr().out)["channels"]}
    assert main(["inspect", str(files[0]), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    got = {c["topic"]: c["messages"] for c in doc["channels"]}
    assert {t: got[t] for t in raw} == raw  # every raw message the service took
    windows = 23  # 12 s (conftest.short_rig_log), 1 s windows at 0.5 s hops: as analyze --mcap-out
    assert got["/gearwatch/features/accel_pinion"] == got["/gearwatch/twin"] == got["/gearwatch/operating"] == windows
    assert got["/gearwatch/limits/rms_high"] == windows
    con = sqlite3.connect(tmp_path / "s.sqlite")
    stored = con.execute("SELECT count(*) FROM alarm_events").fetchone()[0]
    con.close()
    assert got.get("/gearwatch/alarms", 0) == stored
    node = shutil.which("node")
    if node is not None and (JS / "node_modules" / "@mcap" / "core").is_dir():
        proc = subprocess.run([node, str(JS / "read_mcap.mjs"), str(files[0])], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        js = json.loads(proc.stdout)
        assert {t: c["count"] for t, c in js["channels"].items()} == got and js["decodeErrors"] == 0
    # a restart on the same folder: a new file, the first one kept
    assert main(args) == 0
    assert len(list((tmp_path / "rec").glob("scuffing-rig-*.mcap"))) == 2 and files[0].exists()
