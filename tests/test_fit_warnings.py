"""When the config does not fit the log, gearwatch says so in words: a rate other than the sensor's,
a mesh line away from z n / 60, no shaft speed, a misspelt shipped config name."""

from __future__ import annotations

import json

import numpy as np
import pytest

from monitor.cli import main

FS = 20000.0
T = np.arange(int(3 * FS)) / FS


def _analyze(path, tmp_path, capsys, *extra, report=False):
    # the warnings are the summary's and stderr's; the report is drawn for the log without a speed
    # (its figures then have no mesh frequency)
    args = ["analyze", str(path), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o"), "--json", *extra]
    assert main(args + ([] if report else ["--no-report"])) == 0
    captured = capsys.readouterr()
    return json.loads(captured.out), captured.err


def test_a_log_of_another_gearbox_is_flagged(tmp_path, capsys):
    # a 23-tooth pinion's mesh at 1200 rpm (460 Hz) analyzed as the scuffing rig's 16 teeth (320 Hz)
    path = tmp_path / "other.npy"
    np.save(path, np.sin(2 * np.pi * 23 * 20.0 * T))
    summary, err = _analyze(path, tmp_path, capsys, "--speed-rpm", "1200")
    (warning,) = summary["warnings"]
    assert "mesh line expected at 320.00 Hz" in warning and "do not fit this log" in warning
    assert f"warning: {warning}" in err


def test_the_right_gearbox_gives_no_warning(tmp_path, capsys):
    path = tmp_path / "own.npy"
    np.save(path, np.sin(2 * np.pi * 16 * 20.0 * T))
    summary, _ = _analyze(path, tmp_path, capsys, "--speed-rpm", "1200")
    assert summary["warnings"] == []


def test_a_rate_other_than_the_sensors_is_flagged(tmp_path, capsys):
    path = tmp_path / "slow.npy"
    np.save(path, np.sin(2 * np.pi * 320.0 * np.arange(36000) / 12000.0))
    summary, _ = _analyze(path, tmp_path, capsys, "--speed-rpm", "1200", "--rate-hz", "12000")
    assert any("sampled at 12000 Hz, not the 20000 Hz of [sensors.accel_pinion] rate_hz" in w for w in summary["warnings"])


def test_no_speed_is_said_in_words(tmp_path, capsys):
    path = tmp_path / "nospeed.npy"
    np.save(path, np.sin(2 * np.pi * 320.0 * T))
    summary, err = _analyze(path, tmp_path, capsys, report=True)  # the report too: no figure may warn without a speed
    assert any("no shaft speed in any window" in w and "--speed-rpm" in w for w in summary["warnings"])
    assert "All-NaN slice" not in err and "RuntimeWarning" not in err


@pytest.mark.parametrize("name", ["helicoptr-stage1", "scufing-rig"])
def test_a_misspelt_shipped_config_is_named(name, capsys):
    assert main(["config", "check", name]) == 2
    out = capsys.readouterr().out
    assert "did you mean" in out and "differential-bevel, helicopter-stage1, pronostia, scuffing-rig" in out
