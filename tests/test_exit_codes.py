"""Exit codes as the README promises: a bad flag value exits 2 naming the flag, in the user's terms,
never a traceback; a programming error is not dressed up as a user error; ``--help`` is light."""

from __future__ import annotations

import subprocess
import sys

import pytest

from monitor.cli import main

BAD_VALUES = [
    # (argv, the flag the message must name)
    (["twin", "response", "--gearbox", "helicopter-stage1", "--speed-rpm", "0", "--torque-nm", "300"], "--speed-rpm"),
    (["twin", "response", "--gearbox", "helicopter-stage1", "--speed-rpm", "-5", "--torque-nm", "300"], "--speed-rpm"),
    (["twin", "response", "--gearbox", "helicopter-stage1", "--speed-rpm", "5000", "--torque-nm", "0"], "--torque-nm"),
    (["twin", "response", "--gearbox", "helicopter-stage1", "--speed-rpm", "nan", "--torque-nm", "300"], "--speed-rpm"),
    (
        [
            "simulate",
            "--gearbox",
            "scuffing-rig",
            "--speed-rpm",
            "1200",
            "--torque-nm",
            "20",
            "--duration-s",
            "0",
            "--out",
            "x.mcap",
        ],
        "--duration-s",
    ),
    (["simulate", "--gearbox", "scuffing-rig", "--speed-rpm", "0", "--torque-nm", "20", "--out", "x.mcap"], "--speed-rpm"),
    (["demo", "--duration-s", "0"], "--duration-s"),
    (["twin", "runup", "--gearbox", "helicopter-stage1", "--torque-nm", "300", "--duration-s", "0"], "--duration-s"),
    (
        ["twin", "runup", "--gearbox", "helicopter-stage1", "--torque-nm", "300", "--from-rpm", "900", "--to-rpm", "100"],
        "--to-rpm",
    ),
    (["twin", "lyapunov", "--model", "lorenz", "--exponents", "5"], "--exponents"),  # Lorenz has 3 states
    (["twin", "lyapunov", "--model", "lorenz", "--exponents", "0"], "--exponents"),
    (["twin", "bifurcation", "--range", "0:1:3"], "--range"),  # omega = 0 has no forcing period
    (["twin", "bifurcation", "--range", "1:2:0"], "--range"),
    (["twin", "sweep", "--gearbox", "helicopter-stage1", "--torque-nm", "300", "--range", "0:5000:10"], "--range"),
    (["twin", "orbit", "--set", "omega=-1"], "--set omega"),
    (["twin", "modes", "--gearbox", "helicopter-stage1", "--torque-nm", "-1"], "--torque-nm"),
    (["analyze", "x.mcap", "--gearbox", "scuffing-rig", "--rate-hz", "0"], "--rate-hz"),
    # no abbreviations: --fail is not taken as --fail-on, nor --sca as --scale
    (["analyze", "x.mcap", "--gearbox", "scuffing-rig", "--fail", "alert"], "--fail"),
    (["analyze", "x.mcap", "--gearbox", "scuffing-rig", "--sca", "2"], "--sca"),
    (["analyze", "x.mcap", "--gearbox", "scuffing-rig", "--fail-on", "warn"], "--fail-on"),
    (["alarms", "shelve", "rms_high", "--db", "x.db", "--for-s", "0"], "--for-s"),
    # a negative seed: numpy's generators refuse it with a traceback, deep in the run
    (
        ["simulate", "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--torque-nm", "20", "--seed", "-1", "--out", "x.mcap"],
        "--seed",
    ),
    (["twin", "validate", "--gearbox", "scuffing-rig", "--seed", "-1"], "--seed"),
    (["alarms", "show", "rms_high", "--db", "x.db", "--limit", "0"], "--limit"),  # "the last 0 events"
    # the robustness measure is the fidelity's leave-one-out run again: without the fidelity, nothing
    (["twin", "campaign", "--robustness", "--no-fidelity"], "--no-fidelity"),
]


@pytest.mark.parametrize(("argv", "flag"), BAD_VALUES, ids=[" ".join(a[:2]) + " " + f for a, f in BAD_VALUES])
def test_a_bad_flag_value_exits_2_and_names_the_flag(argv, flag, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:  # argparse's own exit for a value its type refuses
        code = main(argv)
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert flag in err
    assert "Traceback" not in err
    assert "mesh_stiffness_n_m" not in err  # the flag, not an internal field name
    assert not list(tmp_path.iterdir()), "a refused command wrote something"


def test_a_programming_error_is_not_reported_as_a_user_error(monkeypatch):
    from monitor.cli import config as config_cli

    def broken(args):
        raise ValueError("a bug, not a bad input")

    monkeypatch.setattr(config_cli, "check", broken)
    with pytest.raises(ValueError, match="a bug"):
        main(["config", "check", "scuffing-rig"])


def test_an_unwritable_output_exits_1_naming_the_file(capsys):
    assert main(["twin", "modes", "--gearbox", "helicopter-stage1", "--plot", "/proc/no-such-dir/modes.png"]) == 1
    assert "/proc/no-such-dir" in capsys.readouterr().err


def test_help_and_config_check_load_no_numerical_stack():
    # DESIGN: the CLI starts fast; numba, scipy and matplotlib load only for commands that compute
    probe = (
        "import sys, contextlib, io\n"
        "from monitor.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "    main(['config', 'check', 'scuffing-rig', 'helicopter-stage1'])\n"
        "print(sorted(m for m in ('numba', 'scipy', 'matplotlib') if m in sys.modules))\n"
    )
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
