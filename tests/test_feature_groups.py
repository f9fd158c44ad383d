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


def test_every_group_is_declared_once_and_computed_under_its_name():
    # issue 30: the names lived in settings.indicator_names, kept in order with window.py by hand
    from features.settings import INDICATOR_GROUPS
    from features.window import COMPUTED_BY

    assert list(INDICATOR_GROUPS) == ["time", "bands", "severity", "envelope", "mesh", "sidebands", "resonance", "tsa",
                                      "cepstrum"]  # fmt: skip
    assert set(INDICATOR_GROUPS) == set(ALL_GROUPS) == set(COMPUTED_BY)


def test_a_group_whose_declared_columns_drift_from_its_computation_is_an_error(monkeypatch):
    import dataclasses

    import numpy as np

    from features import settings, window
    from features.errors import FeaturesError

    s = settings.FeatureSettings(16, 27, groups=("time", "mesh"))
    x = np.sin(2 * np.pi * 320.0 * np.arange(20000) / 20000.0)
    w = window.spectrum_step(x, 20000.0, s)
    assert list(window.speed_step(w, 20000.0, 2 * np.pi * 20.0, s, window.WindowHistory())) == settings.indicator_names(s)
    time_group = settings.INDICATOR_GROUPS["time"]
    short = dataclasses.replace(time_group, columns=lambda fs: time_group.columns(fs)[:-1])  # kurtosis left out
    monkeypatch.setitem(settings.INDICATOR_GROUPS, "time", short)
    s2 = dataclasses.replace(s, n_harmonics=4)  # settings not yet checked
    with pytest.raises(FeaturesError, match=r"computed, not declared \['kurtosis'\]; declared, not computed \[\]"):
        window.speed_step(window.spectrum_step(x, 20000.0, s2), 20000.0, 2 * np.pi * 20.0, s2, window.WindowHistory())


def test_each_indicator_has_its_si_unit():
    # DESIGN: SI inside, accelerations in m/s^2; ISO 20816 velocity in mm/s; ratios, moments,
    # counts and verdict codes dimensionless
    from features.settings import BearingSpec, FeatureSettings, indicator_units

    bearing = BearingSpec("input", "pinion", 9, 7.9, 34.5)
    u = indicator_units(FeatureSettings(16, 27, groups=ALL_GROUPS, bearings=(bearing,), resonance_band_hz=(800.0, 1200.0)))
    want = {"rms": "m/s^2", "crest_factor": "1", "kurtosis": "1", "band_800_1200_rms": "m/s^2",
            "velocity_rms_mm_s": "mm/s", "kurtogram_fc_hz": "Hz", "envelope_rms": "m/s^2", "input_bpfo_amp": "m/s^2",
            "input_bpfi_prominence_db": "dB", "input_bsf_verdict": "1", "mesh_measured_hz": "Hz", "mesh_shift_rel": "1",
            "mesh_h2_amp": "m/s^2", "sb_gear_h1_m2_amp": "m/s^2", "ser_pinion": "1", "sb_pinion_h3_peak_hz": "Hz",
            "hunting_tooth_hz": "Hz", "resonance_prominence": "1", "pinion_tsa_rms": "m/s^2", "gear_fm4": "1",
            "gear_residual_rms_rel": "1", "cepstrum_gear_rahmonic": "1"}  # fmt: skip
    assert {k: u[k] for k in want} == want
    assert set(u.values()) == {"m/s^2", "1", "Hz", "dB", "mm/s"}
