"""The Kalman twin in ``analyze``: every frame of the demo's simulated rig run goes through the
filter on the twin's response surface, and the estimate agrees with the simulation (which has no
stiffness deviation from the thermal path and no sensor gain error)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from monitor.cli import main
from monitor.config import builtin_configs, load_config
from monitor.offline.simulate import rig_run_spec, simulate_to_log


@pytest.fixture(scope="module")
def analyzed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("twin")
    cfg = load_config(builtin_configs()["scuffing-rig"])
    log = folder / "run.mcap"
    simulate_to_log(cfg, rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(40.0, 80.0), duration_s=40.0), log,
                    model="twin")  # fmt: skip
    text = builtin_configs()["scuffing-rig"].read_text()
    text += '\n[alarms.stiffness_loss]\ntwin = "stiffness_dev_rel"\nalert_low = -0.05\ndanger_low = -0.1\n'
    rig = folder / "rig.toml"
    rig.write_text(text)
    return folder, log, rig


def test_every_frame_goes_through_the_filter_and_finds_what_the_simulation_holds(analyzed, capsys):
    folder, log, rig = analyzed
    assert main(["analyze", str(log), "--gearbox", str(rig), "--out", str(folder / "out"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    tw = summary["twin"]
    df = pd.read_parquet(folder / "out" / "features.parquet")
    assert tw["ran"] and tw["frames"] == len(df) == tw["updates"] and tw["gated"] == 0
    # the simulation's stiffness is the thermal path's and its sensor has no gain error: both
    # estimates are zero within their 2 sigma
    assert abs(tw["stiffness_dev_rel_final"]) < 2 * tw["stiffness_dev_sd_final"] < 0.03
    assert abs(tw["bias_final"]) < 0.02
    # the prediction before each frame follows the measured RMS, which rises with the oil by 10 %
    rms, pred = df["accel_pinion.rms"].to_numpy(), df["twin.predicted_rms"].to_numpy()
    assert rms[-1] / rms[0] > 1.08
    assert np.median(np.abs(pred / rms - 1)) < 0.01
    # the thermal path's stiffness falls as the body heats; the estimate's band shrinks
    th = df["twin.thermal_factor"].to_numpy()
    assert th[-1] < th[0] and df["twin.stiffness_dev_sd"].iloc[-1] < df["twin.stiffness_dev_sd"].iloc[0]
    assert np.isfinite(df["twin.stiffness_dev_smoothed"]).all()
    # the alarm on the twin's stiffness estimate is evaluated, and stays normal
    assert "stiffness_loss" not in summary["alarms"]["missing_inputs"]
    assert summary["alarms"]["states"]["stiffness_loss"]["state"] == "normal"
    html = (folder / "out" / "report.html").read_text()
    assert "alt='twin-stiffness-scuffing'" in html


def test_the_filter_state_is_in_the_summary_for_a_restart(analyzed, capsys):
    folder, log, rig = analyzed
    assert main(["analyze", str(log), "--gearbox", str(rig), "--out", str(folder / "o2"), "--json", "--no-report"]) == 0
    twin = json.loads(capsys.readouterr().out)["twin"]
    state = twin["state"]
    assert len(state["x"]) == 3 and len(state["P"]) == 3 and state["updates"] == twin["frames"]
    assert state["surface"] == twin["surface"]["key"]  # the surface it belongs to, by its cache key
    p = np.asarray(state["P"])
    assert np.allclose(p, p.T) and np.all(np.linalg.eigvalsh(p) > 0)
    assert not twin["surface_built_now"]  # the first analyze of this config built it; this one read it
