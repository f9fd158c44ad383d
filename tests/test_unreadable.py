"""Nothing readable means failure: a file with no readable data exits 1 for analyze and inspect,
and a failed analyze leaves no output behind; Ctrl-C exits 130 with one line."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from monitor.cli import main

RANDOM = bytes((i * 7919 + 13) % 251 for i in range(3000))  # fixed "random" bytes, no seed needed
SHAPES = {
    "empty": b"",
    "text": b"hello, this is not a log\nsecond line\n",
    "random": RANDOM,
}
SUFFIXES = (".mcap", ".asc", ".trc", ".log", ".blf", ".MF4", ".csv", ".wav", ".npy")
CASES = [(shape, suffix) for shape in SHAPES for suffix in SUFFIXES]


@pytest.mark.parametrize(("shape", "suffix"), CASES, ids=[f"{s}{x}" for s, x in CASES])
def test_a_file_with_nothing_readable_exits_1(shape, suffix, tmp_path, capsys):
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(SHAPES[shape])
    out = tmp_path / "out"
    assert main(["analyze", str(path), "--gearbox", "scuffing-rig", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert str(path) in err and "Traceback" not in err
    assert not out.exists(), "a failed analyze left an output folder"
    assert [p.name for p in tmp_path.iterdir()] == [path.name], "a failed analyze left a partial folder"
    assert main(["inspect", str(path)]) == 1
    assert "Traceback" not in capsys.readouterr().err


def test_a_folder_without_logs_exits_1(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("no logs here")
    assert main(["analyze", str(tmp_path), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "out")]) == 1
    assert main(["inspect", str(tmp_path)]) == 1
    assert "folder without MCAP files" in capsys.readouterr().err


def test_an_unreadable_log_beside_a_good_one_is_named_and_fails_the_run(tmp_path, short_rig_log, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"")
    out = tmp_path / "out"
    assert main(["analyze", str(short_rig_log), str(bad), "--gearbox", "scuffing-rig", "--out", str(out)]) == 1
    assert f"{bad}: nothing readable" in capsys.readouterr().err
    assert (out / "features.parquet").is_file()  # the readable log is analyzed and written


# The command as a shell starts it: SIGINT unblocked and at its default action, then exec. A blocked
# or ignored SIGINT survives exec, so whatever an earlier test left in this process would reach the
# command (in 2 of 6 full runs the interrupt waited until the demo had finished: exit 0, not 130).
_AS_FROM_A_SHELL = (
    "import os, signal, sys; signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT}); "
    "signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.executable, [sys.executable, *sys.argv[1:]])"
)


@pytest.mark.serial  # the interrupt is timed against the first run's work
def test_ctrl_c_exits_130_with_one_line(tmp_path):
    # a fresh kernel cache, so the interrupt lands while the first run simulates and compiles; the
    # signal is sent once the command has said it started (not after a guessed delay)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    cmd = [
        sys.executable,
        "-c",
        _AS_FROM_A_SHELL,
        "-m",
        "monitor.cli",
        "demo",
        "--duration-s",
        "30",
        "--out",
        str(tmp_path / "demo"),
    ]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    first = proc.stderr.readline()
    assert first.startswith("simulating the scuffing rig"), first
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == 130, rest
    assert "Traceback" not in rest and rest.strip().splitlines()[-1] == "interrupted"
    assert not (tmp_path / "demo" / "report.html").exists()


def test_an_interrupt_anywhere_in_a_command_exits_130(monkeypatch, capsys):
    from monitor.cli import config as config_cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(config_cli, "check", interrupted)
    assert main(["config", "check", "scuffing-rig"]) == 130
    assert capsys.readouterr().err == "interrupted\n"
