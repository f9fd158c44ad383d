"""``--gearbox`` has one meaning in every command (issue 30): the gearbox's config, the files after
it -- in a repeated ``--gearbox`` or after commas -- overlays stacked on it. ``serve`` takes more
gearboxes with ``--add-gearbox``; its old spelling (a repeated ``--gearbox`` per gearbox) is refused
with the flag to use, not silently merged."""

from __future__ import annotations

import json

import pytest

from monitor.cli import main
from monitor.cli._common import UsageError
from monitor.cli.serve import gearbox_specs

OVERLAY = "[alarms.rms_high]\nalert_high = 7.5\n"


@pytest.fixture
def overlay(tmp_path):
    path = tmp_path / "limits.toml"
    path.write_text(OVERLAY)
    return str(path)


def test_serve_stacks_a_repeated_gearbox_as_overlays_like_every_command(overlay):
    (spec,) = gearbox_specs(["scuffing-rig", overlay], [])
    assert spec.files == ("scuffing-rig", overlay)
    assert spec.config.id == "scuffing-rig" and spec.config.alarms["rms_high"].limits.alert_high == 7.5
    (same,) = gearbox_specs([f"scuffing-rig,{overlay}"], [])
    assert same.files == spec.files and same.config.alarms == spec.config.alarms


def test_serve_takes_more_gearboxes_with_add_gearbox(overlay):
    specs = gearbox_specs(["scuffing-rig"], [f"helicopter-stage1,{overlay}"])
    assert [s.config.id for s in specs] == ["scuffing-rig", "helicopter-stage1"]
    assert specs[1].files == ("helicopter-stage1", overlay)
    assert specs[0].config.alarms["rms_high"].limits.alert_high == 6.0  # the shipped config's, no overlay


def test_a_repeated_gearbox_naming_another_whole_config_is_refused_with_the_flag_to_use():
    with pytest.raises(UsageError, match=r"--gearbox helicopter-stage1: a whole config of gearbox 'helicopter-stage1'.*"
                                         r"another gearbox is --add-gearbox helicopter-stage1"):  # fmt: skip
        gearbox_specs(["scuffing-rig", "helicopter-stage1"], [])


def test_analyze_reads_a_comma_overlay_as_a_repeated_one(short_rig_log, tmp_path, capsys):
    # the overlay puts rms_high's alert at 1 m/s^2 with no start-up suppression or delay: on the
    # healthy 12 s run (RMS about 4.4 m/s^2) it raises at once; the shipped limit (6.0) never does
    overlay = tmp_path / "low.toml"
    overlay.write_text("[alarms.rms_high]\nalert_high = 1.0\nstartup_s = 0.0\non_delay_s = 0.0\n")
    raised = []
    for gearbox in (["scuffing-rig"], ["scuffing-rig", str(overlay)], [f"scuffing-rig,{overlay}"]):
        out = tmp_path / f"out{len(raised)}"
        flags = [x for g in gearbox for x in ("--gearbox", g)]
        assert main(["analyze", str(short_rig_log), *flags, "--out", str(out), "--json", "--no-report"]) == 0
        doc = json.loads(capsys.readouterr().out)
        raised.append([(e["alarm"], e["time_ns"]) for e in doc["alarms"]["events"] if e["kind"] == "raise"])
    assert raised[0] == [] and raised[1] and raised[1] == raised[2]
    assert {a for a, _ in raised[1]} == {"rms_high"}
