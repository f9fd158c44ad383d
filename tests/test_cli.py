"""The command line end to end: demo, analyze (and --json), simulate, inspect, a damaged log."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pandas as pd
import pytest

from monitor.cli import main
from twin import PAPER_B_RMS_RISE


def _json_out(capsys) -> dict:
    out = capsys.readouterr().out
    return json.loads(out)  # exactly one JSON document on stdout


def test_demo_runs_and_writes_its_report(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "per 10 °C step of oil_temp_c" in text
    assert "mesh frequency: expected 320.0" in text
    assert (out / "report.html").exists() and (out / "features.parquet").exists()
    html = (out / "report.html").read_text()
    # rms-time, rms-temperature, spectrum, spectrogram, diagnostics, the three diagnosis figures
    # (envelope, order spectrum, TSA residual), the twin and the alarm timeline
    assert html.count("data:image/png;base64,") == 10
    assert "alt='alarm timeline'" in html
    for diagnosis in ("envelope", "order-spectrum", "tsa-residual"):
        assert f"alt='accel_pinion-{diagnosis}'" in html
    assert "ISO 20816-3 (group 2 rigid) zone A" in html  # 1.3-1.4 mm/s: below group 2 rigid A/B = 1.4 mm/s
    df = pd.read_parquet(out / "features.parquet")
    assert len(df) == 119  # 60 s in 1 s windows, 50 % overlap
    summary = json.loads((out / "summary.json").read_text())
    fit = summary["temperature_steps"]["channels"]["accel_pinion"]["fit"]
    # The demo runs the 8-DOF twin with thermal stiffness (E_t uncalibrated): the RMS must rise with the
    # oil temperature as paper b measured (+24.3 % at 1200 rpm / 20 N*m, 40->80 degC), the magnitude
    # within a factor of two until the calibration issue fits E_t (measured: +14.9 %).
    assert 0.5 * 100 * PAPER_B_RMS_RISE[(1200.0, 20.0)] < fit["rms_rise_per_40k_pct"] < 1.1 * 100 * 0.243
    steps = summary["temperature_steps"]["channels"]["accel_pinion"]["steps"]
    rms = [s["rms"] for s in steps]
    assert rms == sorted(rms) and len(rms) == 4
    # gearwatch analyze --json on the demo's own log: the mesh line within 0.1 % of z n / 60 = 320 Hz
    log = out / "scuffing-rig-1200rpm-20Nm-40to80C.mcap"
    assert main(["analyze", str(log), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "again"), "--json"]) == 0
    again = _json_out(capsys)["channels"]["accel_pinion"]
    assert abs(again["mesh_measured_hz"] / (16 * 1200 / 60) - 1) < 1e-3
    assert again["mesh_error_rel_max"] < 1e-3


def test_analyze_json_finds_the_mesh_frequency(short_rig_log, tmp_path, capsys):
    assert main(["analyze", str(short_rig_log), "--gearbox", "scuffing-rig", "--out", str(tmp_path), "--json"]) == 0
    summary = _json_out(capsys)
    ch = summary["channels"]["accel_pinion"]
    # z n / 60 = 16 x 1200 / 60 = 320 Hz; the issue asks for 0.1 %
    assert ch["mesh_expected_hz"] == pytest.approx(320.0, rel=1e-3)
    assert abs(ch["mesh_measured_hz"] / 320.0 - 1) < 1e-3
    assert ch["mesh_error_rel_max"] < 1e-3
    assert summary["frames"] == 23
    assert summary["logs"][0]["quality"]["clean"]


def test_analyze_damaged_log_reports_and_analyzes_the_rest(short_rig_log, tmp_path, capsys):
    data = short_rig_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    code = main(["analyze", str(cut), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o"), "--json"])
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert code == 0
    log = summary["logs"][0]
    assert log["quality"]["truncated"]
    assert str(cut) in captured.err and "damaged" in captured.err
    assert 5 <= summary["frames"] < 23
    assert 4.0 < log["duration_s"] < 9.0
    assert main(["analyze", str(cut), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o2"), "--strict"]) == 1
    # issue 35: the exit 1 said nothing; now one line names the damaged log and why it is 1
    err = capsys.readouterr().err
    assert f"error: --strict: 1 damaged log(s) ({cut}); exit 1" in err


def test_analyze_with_wrong_config_fails_clearly(short_rig_log, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[gearbox]\nid = 'x'\n")
    assert main(["analyze", str(short_rig_log), "--gearbox", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: [sensors] = (missing)" in err and "Traceback" not in err


def test_analyze_missing_log(tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "nope.mcap"), "--gearbox", "scuffing-rig", "--out", str(tmp_path)]) == 1
    assert "nope.mcap: no such file" in capsys.readouterr().err


def test_simulate_then_inspect(tmp_path, capsys):
    log = tmp_path / "s.mcap"
    assert (
        main(
            [
                "simulate",
                "--gearbox",
                "scuffing-rig",
                "--speed-rpm",
                "800",
                "--torque-nm",
                "60",
                "--oil-temp-c",
                "60",
                "--duration-s",
                "3",
                "--out",
                str(log),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["inspect", str(log), "--json"]) == 0
    report = _json_out(capsys)
    chans = {c["topic"]: c for c in report["channels"]}
    accel = chans["/rig/accel/pinion_housing"]
    assert accel["samples"] == 60000 and accel["rate_hz"] == 20000.0 and accel["messages"] == 30
    assert chans["/rig/speed/pinion"]["messages"] == 30 and chans["/rig/speed/pinion"]["unit"] == "rpm"
    assert report["quality"]["clean"]
    assert math.isclose(report["duration_s"], 3.0, rel_tol=1e-6)


def test_speed_override_without_speed_channel(tmp_path, short_rig_log, capsys):
    # a config without a speed sensor needs --speed-rpm for the mesh lines
    from monitor.config import builtin_configs

    text = builtin_configs()["scuffing-rig"].read_text()
    cfg = tmp_path / "nospeed.toml"
    cfg.write_text(
        text.replace(
            '[sensors.speed]\nkind = "speed"\ntopic = "/rig/speed/pinion"\ncan_signal = "RigShaft.PinionSpeed"\nunit = "rpm"\nshaft = "pinion"\n',
            "",
        )
    )
    assert (
        main(
            [
                "analyze",
                str(short_rig_log),
                "--gearbox",
                str(cfg),
                "--out",
                str(tmp_path / "o"),
                "--speed-rpm",
                "1200",
                "--json",
            ]
        )
        == 0
    )
    summary = _json_out(capsys)
    assert summary["channels"]["accel_pinion"]["mesh_expected_hz"] == pytest.approx(320.0, rel=1e-12)
    assert summary["logs"][0]["unmapped_topics"] == {"/rig/speed/pinion": 120}


TACH_SENSOR = """
[sensors.tach]
kind = "tach"
topic = "/rig/tach/gear"
unit = "V"
rate_hz = 20000
shaft = "gear"
pulses_per_rev = 2
"""


def test_tach_on_the_gear_shaft_gives_the_speed(tmp_path, capsys):
    # speed from a 2-pulse/rev TTL tach on the gear shaft alone (no speed sensor): the mesh stays
    # z1 * n1 / 60 = 16 * 1200 / 60 = 320 Hz = z2 * n2 / 60 (kinematics), and the measured shaft is the gear
    from monitor.config import builtin_configs

    text = builtin_configs()["scuffing-rig"].read_text()
    text = text.replace(
        '[sensors.speed]\nkind = "speed"\ntopic = "/rig/speed/pinion"\ncan_signal = "RigShaft.PinionSpeed"\nunit = "rpm"\nshaft = "pinion"\n',
        "",
    )
    text = text.replace("[operating]", TACH_SENSOR + "\n[operating]")
    text = text.replace("[analysis]\n", '[analysis]\nspeed_source = "tach"\n')
    cfg = tmp_path / "tach.toml"
    cfg.write_text(text)
    log = tmp_path / "t.mcap"
    args = ["--speed-rpm", "1200", "--torque-nm", "20", "--oil-temp-c", "60", "--duration-s", "3", "--out", str(log)]
    assert main(["simulate", "--gearbox", str(cfg), *args]) == 0
    capsys.readouterr()
    assert main(["inspect", str(log), "--json"]) == 0
    chans = {c["topic"]: c for c in _json_out(capsys)["channels"]}
    assert chans["/rig/tach/gear"]["samples"] == 60000 and chans["/rig/tach/gear"]["unit"] == "V"
    assert main(["analyze", str(log), "--gearbox", str(cfg), "--out", str(tmp_path / "o"), "--json"]) == 0
    summary = _json_out(capsys)
    accel = summary["channels"]["accel_pinion"]
    # pulse edges sit within half a sample (25 us) of the true mark: 1e-4 over 1 s windows
    assert accel["mesh_expected_hz"] == pytest.approx(320.0, rel=1e-4)
    assert accel["mesh_measured_hz"] == pytest.approx(320.0, rel=1e-3)
    table = pd.read_parquet(tmp_path / "o" / "features.parquet")
    assert (table["speed_confidence"] == 1.0).all()
    assert table["speed_rpm"].to_numpy() == pytest.approx(1200 * 16 / 27, rel=1e-4)  # the gear's speed
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(TACH_SENSOR, ""))
    assert main(["config", "check", str(bad)]) == 2
    assert "[analysis] speed_source" in capsys.readouterr().out


def test_run_up_log_gets_an_order_map(tmp_path, rig_config):
    # a 10 s run-up 600 -> 1500 rpm of a 16-tooth mesh line (order 16) with its speed channel: the
    # report adds an order-rpm map, and the ridge sits at order 16 in every window (kinematics)
    import numpy as np

    from features.orders import spectra_on_orders
    from ingest import McapLogWriter, SampleBlock
    from monitor.offline.analyze import analyze_log
    from monitor.offline.summary import frames_table
    from monitor.report.html import render_plots

    fs, seconds = 20000.0, 10.0
    t = np.arange(int(fs * seconds)) / fs
    w = (600 + 90 * t) * np.pi / 30
    theta = np.cumsum(w) / fs
    x = 2.0 * np.cos(16 * theta) + 0.1 * np.random.default_rng(3).standard_normal(len(t))
    log = tmp_path / "runup.mcap"
    with McapLogWriter(log) as wr:
        for seq, i in enumerate(range(0, len(x), 2000)):
            t_ns = round(i * 1e9 / fs)
            wr.write_scalar("/rig/speed/pinion", t_ns, 600 + 90 * i / fs, "rpm")
            wr.write_block(SampleBlock("/rig/accel/pinion_housing", t_ns, fs, x[i : i + 2000], seq, "m/s^2"))
        wr.write_scalar("/rig/speed/pinion", round(seconds * 1e9), 1500.0, "rpm")
    a = analyze_log(log, rig_config)
    df = frames_table([a])
    plots = render_plots(rig_config, [a], df)
    assert "accel_pinion-order-map" in plots and plots["accel_pinion-order-map"][:4] == b"\x89PNG"
    sp = a.spectra["accel_pinion"]
    orders = np.arange(0.0, 40.0, 0.25)
    z = spectra_on_orders(sp.spectrogram_freq_hz, np.array(sp.spectrogram_db), df["speed_rad_s"] / (2 * np.pi), orders)
    # 10 Hz spectrogram bins at 10-25 Hz shaft speed: order resolution 1 to 0.4, so within 1 order
    assert np.all(np.abs(orders[np.nanargmax(z, axis=1)] - 16) <= 1.0)
    assert "accel_pinion-order-map" not in render_plots(rig_config, [a], df.assign(speed_rad_s=125.0))


def test_every_command_has_help():
    for args in (
        ["--help"],
        ["demo", "--help"],
        ["analyze", "--help"],
        ["simulate", "--help"],
        ["inspect", "--help"],
        ["config", "check", "--help"],
        ["twin", "--help"],
        ["twin", "bifurcation", "--help"],
        ["twin", "lyapunov", "--help"],
        ["twin", "orbit", "--help"],
        ["twin", "paper-c", "--help"],
    ):
        r = subprocess.run([sys.executable, "-m", "monitor.cli", *args], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert "usage: gearwatch" in r.stdout


def _subparsers(parser, path=()):
    """Every (command path, parser) under `parser`, walking its subcommands."""
    import argparse

    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _subparsers(sub, (*path, name))


def test_no_help_shows_a_doubled_percent_sign():
    """argparse %-formats an argument's help but not a parser's description or epilog: a "%%" written
    there reaches the user as "%%" (twin validate's description did, twice)."""
    from monitor.cli import build_parser

    seen = 0
    for path, parser in _subparsers(build_parser()):
        text = parser.format_help()
        seen += 1
        assert "%%" not in text, f"gearwatch {' '.join(path)} --help shows '%%': " + next(
            line for line in text.splitlines() if "%%" in line
        )
    assert seen > 20  # every command and subcommand was walked, not only the top level


# ------------------------------------------------------------------ gearwatch twin (nonlinear)


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_twin_bifurcation_json_and_plot(tmp_path, capsys):
    # paper c, eps = 0.18: 1-0-0 at low omega, separation (1-1-0) at 1.6 (tests/test_nonlinear.py)
    plot = tmp_path / "bif.png"
    code = main(
        [
            "twin",
            "bifurcation",
            "--param",
            "omega",
            "--range",
            "0.5:1.6:3",
            "--directions",
            "up,down",
            "--lyapunov",
            "--json",
            "--plot",
            str(plot),
        ]
    )
    assert code == 0
    doc = _json_out(capsys)
    assert doc["values"] == pytest.approx([0.5, 1.05, 1.6])
    up = doc["directions"]["up"]
    assert up["motion"][0] == "1-0-0" and up["motion"][2] == "1-1-0"
    assert len(up["poincare"][0]) == 100
    assert all(lam < 0 for lam in up["lyapunov_max"])
    assert _png_size(plot)[0] > 500


def test_twin_bifurcation_epsilon_text_table(capsys):
    assert main(["twin", "bifurcation", "--param", "epsilon", "--range", "0.05:0.2:2", "--set", "omega=1.6"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["epsilon", "up"]
    assert lines[1].split()[1] == "1-0-0" and lines[2].split()[1] == "1-1-0"


def test_twin_lyapunov_duffing_matches_sprott(capsys):
    # Ueda/Duffing (research notes 6.1): (0.0999, 0, -0.1499)
    assert main(["twin", "lyapunov", "--model", "duffing", "--record", "20000", "--steps", "200", "--json"]) == 0
    doc = _json_out(capsys)
    assert doc["exponents"] == pytest.approx([0.0999, -0.1499], abs=0.01)
    assert doc["sum"] == pytest.approx(-0.05, abs=1e-6)


def test_twin_orbit_chaos_with_plot(tmp_path, capsys):
    plot = tmp_path / "orbit.png"
    assert (
        main(["twin", "orbit", "--set", "omega=2.4", "--set", "epsilon=0.4", "--record", "300", "--json", "--plot", str(plot)])
        == 0
    )
    doc = _json_out(capsys)
    assert doc["motion"] == "chaos" and doc["lyapunov_max"] > 0.05
    assert doc["back_contacts_per_period"] > 0 and doc["separations_per_period"] > 0.3
    assert _png_size(plot)[1] > 500


def test_twin_orbit_with_a_gearbox_config(capsys):
    # helicopter-stage1 is a spiral pair (paper a): its line of action has a large axial part
    assert main(["twin", "orbit", "--gearbox", "helicopter-stage1", "--set", "omega=0.5", "--json"]) == 0
    doc = _json_out(capsys)
    assert doc["motion"] == "1-0-0"
    assert doc["settings"]["mesh_direction"][2] == pytest.approx(0.6156, abs=1e-3)  # notes 2.2 table, n_a


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["twin", "bifurcation", "--range", "1:2:3", "--set", "omgea=1"], "no numeric parameter 'omgea'"),
        (["twin", "bifurcation", "--range", "1:2:3", "--param", "zeta2"], "--param zeta2"),
        (["twin", "bifurcation", "--range", "1:2:3", "--directions", "sideways"], "'sideways' is not up or down"),
        (["twin", "lyapunov", "--model", "lorenz", "--gearbox", "scuffing-rig"], "--gearbox applies to --model bevel"),
    ],
)
def test_twin_usage_errors_exit_2_and_name_the_problem(argv, needle, capsys):
    assert main(argv) == 2
    assert needle in capsys.readouterr().err
