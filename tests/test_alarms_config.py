"""Alarm rules in the gearbox config: the shipped rules parse as written, and `config check`
names each mistake (file, [section] key, value, what was expected) in one pass."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from monitor.alarms.rules import Limits
from monitor.config import ConfigError, builtin_configs, load_config

RIG = Path(builtin_configs()["scuffing-rig"])
HEAD = RIG.read_text().split("[alarms.")[0]  # the rig's config without its alarm rules


def _write(tmp_path: Path, rules: str) -> Path:
    path = tmp_path / "rig.toml"
    path.write_text(HEAD.replace('dbc = "gearwatch-rig.dbc"', f'dbc = "{RIG.parent / "gearwatch-rig.dbc"}"') + rules)
    return path


def _problems(tmp_path: Path, rules: str) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_config(_write(tmp_path, rules))
    return [str(p) for p in info.value.problems]


def _one(tmp_path: Path, rules: str, *needles: str) -> None:
    msgs = _problems(tmp_path, rules)
    assert any(all(n in m for n in needles) for m in msgs), f"no problem mentions {needles}: {msgs}"


def test_the_shipped_rig_rules_parse_as_written():
    rules = load_config(RIG).alarms
    assert list(rules) == ["rms_high", "kurtosis_high", "resonance_shift", "scuffing", "accel_clipping",
                           "can_dropped_frames", "accel_silent", "stream_shed", "oil_temp_silent"]  # fmt: skip
    rms = rules["rms_high"]
    assert (rms.input, rms.unit, rms.limits) == ("accel_pinion.rms", "m/s^2", Limits(alert_high=6.0, danger_high=12.0))
    assert (rms.deadband, rms.on_delay_s, rms.off_delay_s, rms.vote, rms.startup_s) == (0.3, 3.0, 10.0, (2, 3), 10.0)
    res = rules["resonance_shift"]
    assert res.learn is not None and res.learn.side == "low" and (res.learn.alert_k, res.learn.danger_k) == (4.0, 8.0)
    assert [(c.name, c.torque_nm) for c in res.classes] == [
        ("light", (0.0, 40.0)),
        ("medium", (40.0, 80.0)),
        ("heavy", (80.0, 130.0)),
    ]
    assert res.steady_pct == 5.0  # classes evaluate steady windows only (docs/alarms.md)
    assert (res.torque_column, res.temperature_column) == ("torque_nm", "oil_temp_c")
    assert rules["accel_clipping"].input == "quality.clipped" and rules["accel_clipping"].latch
    assert rules["oil_temp_silent"].input == "quality.oil_temp.silent"
    assert math.isnan(rules["oil_temp_silent"].limits.danger_high)
    sc = rules["scuffing"]  # issue 31: S_B below 1.5 alert, below 1 danger, 3 of 4 windows
    assert (sc.input, sc.limits, sc.vote) == ("twin.s_b", Limits(alert_low=1.5, danger_low=1.0), (3, 4))


def test_unknown_indicator_and_channel(tmp_path):
    rules = '[alarms.a]\nindicator = "rmss"\nchannel = "accel_gear"\nalert_high = 1\n'
    msgs = _problems(tmp_path, rules)
    assert any("[alarms.a] indicator = 'rmss'" in m and "'rms'" in m for m in msgs), msgs
    assert any("[alarms.a] channel = 'accel_gear'" in m and "accel_pinion" in m for m in msgs), msgs
    assert all(str(tmp_path / "rig.toml") in m for m in msgs)


def test_limits_out_of_order_on_each_side(tmp_path):
    _one(
        tmp_path,
        '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_high = 5\ndanger_high = 4\n',
        "danger_high = 4 above alert_high = 5",
    )
    _one(
        tmp_path,
        '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_low = 1\ndanger_low = 2\n',
        "alert_low = 1 above danger_low = 2",
    )
    _one(
        tmp_path,
        '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_low = 7\nalert_high = 6\n',
        "alert_high = 6 above alert_low = 7",
    )


def test_overlapping_classes_are_named(tmp_path):
    rules = (
        '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_high = 6\n'
        '[[alarms.a.classes]]\nname = "low"\ntorque_nm = [0, 50]\n'
        '[[alarms.a.classes]]\nname = "high"\ntorque_nm = [40, 120]\n'
    )
    _one(tmp_path, rules, "[alarms.a.classes[1]]", "do not overlap class 'low'")


def test_classes_that_only_touch_do_not_overlap_and_a_band_needs_its_sensor(tmp_path):
    ok = (
        '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_high = 6\n'
        '[[alarms.a.classes]]\nname = "low"\ntorque_nm = [0, 50]\n'
        '[[alarms.a.classes]]\nname = "high"\ntorque_nm = [50, 120]\n'
    )
    assert len(load_config(_write(tmp_path, ok)).alarms["a"].classes) == 2
    no_speed = HEAD.split("[sensors.speed]")[0] + "[sensors.torque]" + HEAD.split("[sensors.torque]")[1]
    path = tmp_path / "nospeed.toml"
    path.write_text(
        no_speed.replace('dbc = "gearwatch-rig.dbc"', f'dbc = "{RIG.parent / "gearwatch-rig.dbc"}"')
        + '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_high = 6\n[[alarms.a.classes]]\nname = "x"\nspeed_rpm = [0, 900]\n'
    )
    with pytest.raises(ConfigError, match=r"\[alarms.a.classes\[0\]\] speed_rpm .*\(it has no speed sensor\)"):
        load_config(path)


def test_input_must_be_exactly_one(tmp_path):
    _one(
        tmp_path,
        '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nquality = "clipped"\nalert_high = 1\n',
        "exactly one input",
    )
    _one(tmp_path, "[alarms.a]\nalert_high = 1\n", "exactly one input")


def test_rule_needs_a_limit_and_a_learned_limit_needs_its_period(tmp_path):
    _one(tmp_path, '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\n', "at least one limit")
    _one(tmp_path, '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_k = 3\n', "[alarms.a] baseline_windows = 0")
    _one(
        tmp_path,
        '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nbaseline_windows = 10\nalert_k = 5\ndanger_k = 4\n',
        "more than alert_k = 5",
    )


def test_vote_deadband_and_types(tmp_path):
    base = '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_high = 6\n'
    _one(tmp_path, base + "vote = [3, 2]\n", "[alarms.a] vote", "1 <= M <= N")
    _one(tmp_path, base + "deadband = -1\n", "[alarms.a] deadband = -1", ">= 0")
    _one(tmp_path, base + 'latch = "yes"\n', "[alarms.a] latch = 'yes'", "true or false")
    _one(tmp_path, base + "on_delay = 3\n", "[alarms.a] on_delay", "did you mean 'on_delay_s'")


def test_the_old_warn_and_alarm_keys_are_named_with_their_new_names(tmp_path):
    rules = '[alarms.a]\nindicator = "rms"\nchannel = "accel_pinion"\nwarn = 6\nalarm = 10\n'
    _one(tmp_path, rules, "[alarms.a] warn = 6", "'alert_high'")
    _one(tmp_path, rules, "[alarms.a] alarm = 10", "'danger_high'")


def test_quality_signal_and_twin_inputs(tmp_path):
    rules = (
        '[alarms.q]\nquality = "silent"\nchannel = "body_temp"\nalert_high = 1\n'
        '[alarms.s]\nsignal = "oil_temp"\nalert_high = 95\n'
        '[alarms.v]\nsignal = "speed"\nalert_high = 1400\n'
        '[alarms.z]\nindicator = "iso20816_zone"\nchannel = "accel_pinion"\nalert_high = 3\ndanger_high = 4\n'
        '[alarms.t]\ntwin = "s_b"\nalert_low = 1.5\ndanger_low = 1.0\n'
    )
    got = load_config(_write(tmp_path, rules)).alarms
    assert {k: (r.kind, r.input) for k, r in got.items()} == {
        "q": ("quality", "quality.body_temp.silent"),
        "s": ("signal", "oil_temp_c"),
        "v": ("signal", "speed_rpm"),
        "z": ("zone", "accel_pinion.iso20816_zone"),
        "t": ("twin", "twin.s_b"),
    }
    _one(tmp_path, '[alarms.q]\nquality = "silent"\nalert_high = 1\n', "[alarms.q] channel", "the sensor to watch")
    _one(tmp_path, '[alarms.q]\nquality = "clipped"\nchannel = "oil_temp"\nalert_high = 1\n', "[alarms.q] channel = 'oil_temp'")
    _one(tmp_path, '[alarms.s]\nsignal = "accel_pinion"\nalert_high = 1\n', "[alarms.s] signal", "slow sensors")


def test_config_check_exits_2_naming_every_rule_problem(tmp_path):
    rules = '[alarms.a]\nindicator = "rmss"\nchannel = "accel_pinion"\nalert_high = 6\n[alarms.b]\nquality = "clipped"\nvote = [4, 2]\nalert_high = 1\n'
    path = _write(tmp_path, rules)
    r = subprocess.run([sys.executable, "-m", "monitor.cli", "config", "check", str(path)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "[alarms.a] indicator = 'rmss'" in r.stdout and "[alarms.b] vote = [4.0, 2.0]" in r.stdout
