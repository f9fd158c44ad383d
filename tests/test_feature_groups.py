"""Any subset of indicator groups analyzes (issue: a config check passed ["time", "envelope",
"severity"] and analyze then failed in the summary)."""

from __future__ import annotations

import json
import re

import pandas as pd
import pytest

from features.settings import ALL_GROUPS, indicator_names
from monitor.cli import main
from monitor.config import builtin_configs, load_config

SUBSETS = [(g,) for g in ALL_GROUPS] + [
    ("time", "envelope", "severity"),
    ("mesh", "tsa"),
    ("bands", "cepstrum"),
    ("sidebands", "resonance", "time"),
]


def _config_with(tmp_path, groups):
    text = builtin_configs()["scuffing-rig"].read_text()
    text = re.sub(r"^features = .*$", "features = [" + ", ".join(f'"{g}"' for g in groups) + "]", text, flags=re.M)
    text = text.split("[alarms.")[0]  # its alarms name time indicators, which a subset may not compute
    path = tmp_path / "subset.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("groups", SUBSETS, ids=["+".join(g) for g in SUBSETS])
def test_every_group_subset_analyzes(groups, tmp_path, short_rig_log, capsys):
    cfg = _config_with(tmp_path, groups)
    out = tmp_path / "out"
    assert main(["analyze", str(short_rig_log), "--gearbox", str(cfg), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 23  # 12 s in 1 s windows at 50 % overlap
    expected = indicator_names(load_config(cfg).feature_settings)
    table = pd.read_parquet(out / "features.parquet")
    assert sorted(c.split(".", 1)[1] for c in table.columns if c.startswith("accel_pinion.")) == sorted(expected)
    channel = summary["channels"]["accel_pinion"]
    assert sorted(channel["indicators"]) == sorted(expected)
    assert ("rms_mean" in channel) == ("time" in groups)
    assert ("mesh_measured_hz" in channel) == ("mesh" in groups)
    if "mesh" in groups:  # 16 teeth at 1200 rpm: 320 Hz (z n / 60)
        assert channel["mesh_measured_hz"] == pytest.approx(320.0, abs=0.05)
    assert (out / "report.html").is_file()
