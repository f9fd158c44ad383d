"""Data-quality alarm rules on logs shaped like the faults they watch for: an accelerometer that
clips during an overload, a temperature sensor that dies mid-run, an ISO 20816 zone rule.

Expected times follow from the rules (configs/scuffing-rig.toml) and the window grid: 1 s windows
every 0.5 s, a frame's time its window's end, the first window ending 1 s into the run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from monitor.cli import main
from monitor.config import builtin_configs, load_config
from monitor.offline.simulate import RUN_EPOCH_NS, Episode, rig_run_spec, simulate_episode, simulate_run, write_run

S = 1_000_000_000
RIG = Path(builtin_configs()["scuffing-rig"])


def _config(tmp_path: Path, edit) -> Path:
    text = RIG.read_text().replace('dbc = "gearwatch-rig.dbc"', f'dbc = "{RIG.parent / "gearwatch-rig.dbc"}"')
    new = edit(text)
    assert new != text
    path = tmp_path / "rig.toml"
    path.write_text(new)
    return path


def _events(capsys, log: Path, cfg: Path, out: Path) -> list[dict]:
    assert main(["analyze", str(log), "--gearbox", str(cfg), "--out", str(out), "--json", "--no-report"]) == 0
    return json.loads(capsys.readouterr().out)["alarms"]["events"]


def test_clipping_during_an_overload_raises_the_latched_clipping_alarm(tmp_path, capsys):
    # a 20 m/s^2 accelerometer range: the 100 N*m episode's peaks (about 4 x its RMS of 8.6) clip,
    # the 20 N*m running (RMS 3.6, peaks under 20) does not
    cfg_path = _config(tmp_path, lambda t: t.replace("full_scale = 327.67", "full_scale = 20.0"))
    config = load_config(cfg_path)
    spec = rig_run_spec(config, speed_rpm=1200.0, torque_nm=20.0, duration_s=60.0)
    run = simulate_episode(config, spec, Episode(15.0, 25.0, 100.0), model="twin")
    n_rate = spec.rate_hz
    quiet = np.abs(np.concatenate([run.accel[: int(15 * n_rate)], run.accel[int(25 * n_rate) :]]))
    assert quiet.max() < 20.0 <= np.abs(run.accel[int(15 * n_rate) : int(25 * n_rate)]).max()
    log = write_run(run, config, tmp_path / "clip.mcap")
    events = [e for e in _events(capsys, log, cfg_path, tmp_path / "o") if e["alarm"] == "accel_clipping"]
    kinds = [(e["kind"], e["state_after"]) for e in events]
    # raised in the episode (no on-delay, one clipped sample is enough), then latched after it:
    # a latched alarm stays annunciated until an operator resets it
    assert kinds == [("raise", "unacknowledged"), ("clear", "latched")]
    t_raise = (events[0]["time_ns"] - RUN_EPOCH_NS) / S
    assert 15.0 < t_raise <= 16.0
    # the 30 s off-delay after the first window with no clipped sample: that is the window ending
    # at 25.5 or 26.0 s (the last episode samples are in the windows ending up to 25.5 s; whether
    # its last 0.5 s holds a peak over 20 m/s^2 is the noise's)
    assert (events[1]["time_ns"] - RUN_EPOCH_NS) / S in (25.5 + 30.0, 26.0 + 30.0)


def test_a_temperature_sensor_that_dies_mid_run_raises_the_silent_sensor_alarm(tmp_path, capsys, rig_config):
    spec = rig_run_spec(rig_config, speed_rpm=1200.0, torque_nm=20.0, duration_s=40.0)
    run = simulate_run(rig_config, spec, model="twin")
    t, v = run.scalars["oil_temp_c"]
    run.scalars["oil_temp_c"] = (t[t < 20.0], v[t < 20.0])  # the last oil temperature at 19.9 s
    log = write_run(run, rig_config, tmp_path / "dead.mcap")
    events = [e for e in _events(capsys, log, RIG, tmp_path / "o") if e["alarm"] == "oil_temp_silent"]
    # the window [20.0, 21.0) is the first without a sample; silent for the 5 s on-delay: 26.0 s
    assert [(e["kind"], (e["time_ns"] - RUN_EPOCH_NS) / S) for e in events] == [("raise", 26.0)]


def test_an_iso_20816_zone_rule(tmp_path, capsys, rig_config):
    # zone C of ISO 20816-3 group 2 rigid starts at 2.8 mm/s (survey section 4); the simulated rig
    # runs at 0.6-0.8 mm/s (zone A) at 20 N*m and in zone B (1.4-2.8) at 100 N*m
    rules = '\n[alarms.zone]\nindicator = "iso20816_zone"\nchannel = "accel_pinion"\nalert_high = 2\ndanger_high = 3\n'
    cfg_path = _config(tmp_path, lambda t: t + rules)
    config = load_config(cfg_path)
    spec = rig_run_spec(config, speed_rpm=1200.0, torque_nm=20.0, duration_s=20.0)
    log = write_run(simulate_episode(config, spec, Episode(8.0, 14.0, 100.0), model="twin"), config, tmp_path / "z.mcap")
    assert main(["analyze", str(log), "--gearbox", str(cfg_path), "--out", str(tmp_path / "o"), "--json", "--no-report"]) == 0
    summary = json.loads(capsys.readouterr().out)
    events = [e for e in summary["alarms"]["events"] if e["alarm"] == "zone"]
    vel = summary["channels"]["accel_pinion"]["velocity_rms_mm_s_max"]
    assert 1.4 <= vel < 2.8  # zone B at the episode's worst window
    assert [(e["kind"], e["value"], e["limit"]) for e in events] == [("raise", 2.0, 2.0), ("clear", 1.0, 2.0)]
