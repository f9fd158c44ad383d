"""``analyze --workers N`` / ``--scheduler``: one log per task on a real Dask cluster (scheduler and
worker processes on 127.0.0.1), the same output files as the serial path, and one bad log reported
while the others finish."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def logs(tmp_path_factory, rig_config):
    from monitor.offline.simulate import rig_run_spec, simulate_to_log

    folder = tmp_path_factory.mktemp("campaign")
    out = []
    for i, (torque, oil) in enumerate(((20.0, (40.0, 60.0)), (60.0, (50.0, 70.0)), (100.0, (60.0, 80.0)))):
        path = folder / f"run-{i}.mcap"
        spec = rig_run_spec(rig_config, speed_rpm=1200.0, torque_nm=torque, oil_temp_c=oil, duration_s=6.0)
        simulate_to_log(rig_config, spec, path, model="signal", start_s=10.0 * i)
        out.append(str(path))
    return out


def _outputs(folder):
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("outputs")
    return (folder / "features.parquet").read_bytes(), summary


@pytest.fixture(scope="module")
def serial(logs, rig_config, tmp_path_factory):
    """The three logs analyzed in this process: the files both start methods' runs must equal."""
    from monitor.core.twin_run import twin_setup
    from monitor.offline.analyze import run_analysis

    # the response surface built (or loaded) before the runs: with a cold cache the first run
    # would build it and say so in its summary ("surface_built_now"), the next load it
    assert not isinstance(twin_setup(rig_config), str)
    folder = tmp_path_factory.mktemp("serial")
    out = run_analysis(logs, rig_config, folder, progress=False)
    return len(out.table), *_outputs(folder), _figures(folder / "report.html")


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_dask_gives_the_serial_files_bit_for_bit(serial, logs, rig_config, tmp_path, monkeypatch, method):
    from monitor.offline.analyze import run_analysis
    from monitor.offline.distributed import START_METHOD_VARIABLE

    monkeypatch.setenv(START_METHOD_VARIABLE, method)  # forked workers (Linux's default) and spawned ones
    rows, parquet_a, summary_a, figures_a = serial
    dask = run_analysis(logs, rig_config, tmp_path / "dask", progress=False, workers=2)
    assert rows == len(dask.table) == 3 * 11  # three 6 s runs, 1 s windows at 0.5 s hops
    parquet_b, summary_b = _outputs(tmp_path / "dask")
    assert parquet_a == parquet_b
    assert summary_a == summary_b
    # the report's figures were drawn on the workers, the serial ones here: the same PNG bytes (the
    # two reports differ only in the paths of the outputs in their embedded summary)
    assert len(figures_a) >= 6 and figures_a == _figures(tmp_path / "dask" / "report.html")


def _figures(report):
    import re

    return re.findall(r"<img alt='([^']+)' src='data:image/png;base64,([^']+)'", report.read_text())


def test_the_workers_start_method_is_checked(monkeypatch):
    from monitor.offline.distributed import START_METHOD_VARIABLE, start_method

    monkeypatch.setenv(START_METHOD_VARIABLE, "Spawn ")
    assert start_method() == "spawn"
    monkeypatch.setenv(START_METHOD_VARIABLE, "threads")
    with pytest.raises(ValueError, match=r"fork, forkserver or spawn.*'threads'"):
        start_method()


def test_cluster_errors_exit_with_a_message_not_a_traceback(logs, monkeypatch, capsys, tmp_path):
    """A start method that does not exist is a usage error (2); a scheduler nobody answers at is a
    failed run (1); each names what was wrong."""
    import dask

    from monitor.cli import main
    from monitor.offline.distributed import START_METHOD_VARIABLE

    monkeypatch.setenv(START_METHOD_VARIABLE, "threads")
    assert main(["twin", "bifurcation", "--range", "0.5:1.6:4", "--workers", "2"]) == 2
    assert "GEARWATCH_DASK_START_METHOD must be fork, forkserver or spawn (got 'threads')" in capsys.readouterr().err
    monkeypatch.delenv(START_METHOD_VARIABLE)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = main(
            ["analyze", logs[0], "--gearbox", "scuffing-rig", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")]
        )
    assert code == 1
    assert "no Dask scheduler answers at tcp://127.0.0.1:9" in capsys.readouterr().err


def test_mcap_out_and_workers_together_is_a_usage_error(logs, capsys):
    from monitor.cli import main

    assert main(["analyze", logs[0], "--gearbox", "scuffing-rig", "--workers", "2", "--mcap-out", "x.mcap"]) == 2
    assert "--mcap-out" in capsys.readouterr().err


@pytest.mark.parametrize("continuation", [True, False])
def test_twin_bifurcation_on_dask_is_the_serial_diagram(capsys, continuation):
    """``twin bifurcation --workers 2``: each direction a task (continuation) or runs of values
    (none), joined: the same JSON as one process, value for value (paper c's bevel pair, its
    1-0-0 -> 1-1-0 transition in the range, tests/test_nonlinear.py)."""
    from monitor.cli import main

    argv = ["twin", "bifurcation", "--range", "0.5:1.6:8", "--directions", "up,down", "--transient", "300",
            "--record", "30", "--lyapunov", "--json"] + ([] if continuation else ["--no-continuation"])  # fmt: skip
    docs = []
    for extra in ([], ["--workers", "2"]):
        assert main(argv + extra) == 0
        doc = json.loads(capsys.readouterr().out)
        doc.pop("elapsed_s")
        docs.append(doc)
    assert docs[0] == docs[1]
    motions = docs[0]["directions"]["up"]["motion"]
    assert motions[0] == "1-0-0" and "1-1-0" in motions  # the diagram has its transition, not a trivial one


def test_twin_campaign_on_dask_is_the_serial_campaign(capsys):
    """``twin campaign --workers 2``: the calibration's four cases per step and then the 27 as tasks;
    the same calibrated E_t and every case's RMS and SD as in one process (2 s per case here; the
    fidelity measures' 72 runs, the same tasks again, left out)."""
    from monitor.cli import main

    docs = []
    for extra in ([], ["--workers", "2"]):
        assert main(["twin", "campaign", "--seconds", "2", "--no-fidelity", "--json", *extra]) == 0
        docs.append(json.loads(capsys.readouterr().out))
    assert docs[0] == docs[1] and "fidelity" not in docs[0]
    assert len(docs[0]["cases"]) == 9 and 0.01 <= docs[0]["thermal_path"]["e_t"] <= 0.15  # THERMAL_RANGES' E_t


# The tests on one running cluster last: it holds its ports until the module ends, and the clusters
# the tests above start would find them taken.
@pytest.fixture(scope="module")
def cluster():
    """A running cluster (scheduler and two worker processes on 127.0.0.1) that the next tests
    send their tasks to, as a user's ``--scheduler`` would."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None) as c:
        assert c.scheduler_address.startswith("tcp://127.0.0.1:")
        yield c


def test_one_bad_log_is_reported_and_the_others_finish_on_a_running_cluster(cluster, logs, rig_config, tmp_path, capsys):
    from monitor.cli import main

    text = tmp_path / "notes.mcap"
    text.write_text("this is not an MCAP file\n")
    code = main(["analyze", logs[0], str(tmp_path / "gone.mcap"), logs[2], str(text), "--gearbox", "scuffing-rig",
                 "--out", str(tmp_path / "out"), "--scheduler", cluster.scheduler_address, "--json"])  # fmt: skip
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert code == 1  # a log could not be analyzed
    assert "gone.mcap: IngestError" in captured.err and "no such file" in captured.err
    assert "notes.mcap" in captured.err  # read, nothing readable in it: named as the serial path names it
    assert sorted(log["path"].rsplit("/", 1)[-1] for log in summary["logs"]) == ["notes.mcap", "run-0.mcap", "run-2.mcap"]
    assert summary["frames"] == 2 * 11  # the two good 6 s runs
    assert any("gone.mcap" in u for u in summary["unreadable_logs"])


def _dies_once(log, config, **kwargs):
    """analyze_log, except that the first task of run-1 kills its worker process (os._exit, as a
    worker lost to the OOM killer or a node going away): the marker file says it already died."""
    import os
    from pathlib import Path

    from monitor.offline.analyze import analyze_log

    marker = Path(log + ".died")
    if log.endswith("run-1.mcap") and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(1)
    return analyze_log(log, config, **kwargs)


def test_a_task_whose_worker_dies_runs_again_elsewhere(cluster, logs, rig_config, tmp_path):
    import sys
    from pathlib import Path

    import cloudpickle

    from monitor.offline.analyze import analyze_log, source_options
    from monitor.offline.distributed import analyze_distributed

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests/
    options = source_options(rig_config)
    run = analyze_distributed(_dies_once, logs, rig_config, options, scheduler=cluster.scheduler_address)
    died = Path(logs[1] + ".died")
    assert died.exists()  # the worker did die ...
    died.unlink()
    assert run.failures == []  # ... and its log was analyzed all the same, on another worker
    serial = [analyze_log(log, rig_config, options=options) for log in logs]
    assert [a.path for a in run.analyses] == logs
    for a, b in zip(run.analyses, serial, strict=True):
        assert [f.to_row() for f in a.frames] == [f.to_row() for f in b.frames]
