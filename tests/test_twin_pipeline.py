"""The Kalman twin in ``analyze``: every frame of the demo's simulated rig run goes through the
filter, into the table, the summary, the alarm inputs and the report. The run is simulated with the
twin's own model, so nothing here says the twin is right -- that is tests/test_validation.py's,
against a truth it does not share; what the same-model run does show is the consistency test at
work: the simulator has no window-to-window scatter, the filter's uncalibrated 3 % noise overstates
it, and the summary says so."""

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


def test_every_frame_goes_through_the_filter_into_every_output(analyzed, capsys):
    folder, log, rig = analyzed
    assert main(["analyze", str(log), "--gearbox", str(rig), "--out", str(folder / "out"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    tw = summary["twin"]
    df = pd.read_parquet(folder / "out" / "features.parquet")
    assert tw["ran"] and tw["frames"] == len(df) == tw["updates"] and tw["gated"] == 0
    # NIS per frame and its summary: the mean over the updates against chi2(5 n) / n's 95 % band (5 indicators)
    from twin.kalman import chi2_band

    nis = df["twin.nis"].to_numpy()
    c = tw["consistency"]
    assert c["nis_mean"] == pytest.approx(float(np.mean(nis)), rel=1e-12)
    assert c["band"] == pytest.approx(list(chi2_band(len(df), 5)), rel=1e-12)
    assert c["nis_mean"] < c["band"][0] and c["verdict"] == "noise overstated"
    full = df["twin.nis_mean"].notna().to_numpy()
    assert full.sum() == len(df) - 19 and (df["twin.consistency"].to_numpy()[full] == -1).all()
    np.testing.assert_allclose(df["twin.nis_mean"].to_numpy()[19], np.mean(nis[:20]), rtol=1e-12)
    # the predicted RMS against the measured, in the summary as the table has them
    rms, pred = df["accel_pinion.rms"].to_numpy(), df["twin.predicted_rms"].to_numpy()
    p = tw["predicted_rms"]
    assert p["frames"] == len(df) and p["median_abs_rel_error"] == pytest.approx(float(np.median(np.abs(rms / pred - 1))))
    # the thermal path's stiffness falls as the body heats; the estimate's band shrinks; it is told
    # from the first consistency judgement on (the model explains these frames: no mismatch)
    th = df["twin.thermal_factor"].to_numpy()
    told = df["twin.stiffness_dev_sd"].dropna()
    assert len(told) == len(df) - 19 and (df["twin.model_mismatch"].dropna() == 0).all()
    assert th[-1] < th[0] and told.iloc[-1] < told.iloc[0]
    assert np.isfinite(df["twin.stiffness_dev_smoothed"]).all()
    # the alarm on the twin's stiffness estimate is evaluated, and stays normal
    assert "stiffness_loss" not in summary["alarms"]["missing_inputs"]
    assert summary["alarms"]["states"]["stiffness_loss"]["state"] == "normal"
    html = (folder / "out" / "report.html").read_text()
    assert "alt='twin-stiffness-scuffing'" in html


def test_frames_beyond_the_surface_are_left_out_and_said(tmp_path, capsys):
    """The rig's surface spans 12-120 N·m. A 24 s run at 60 N·m with 8 s of overload at 140 N·m:
    the surface would clamp those windows to 120 N·m, so the twin leaves them out (no estimate, no
    NIS), counts them, and the summary's line says so; the windows before and after the overload
    are stepped as any."""
    from monitor.offline.simulate import Episode

    cfg = load_config(builtin_configs()["scuffing-rig"])
    log = tmp_path / "overload.mcap"
    simulate_to_log(cfg, rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=60.0, duration_s=24.0), log, model="twin",
                    episode=Episode(8.0, 16.0, 140.0))  # fmt: skip
    assert main(["analyze", str(log), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "out"), "--no-report"]) == 0
    words = capsys.readouterr().out
    df = pd.read_parquet(tmp_path / "out" / "features.parquet")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    tw = summary["twin"]
    over = df["torque_nm"].to_numpy() > 120.0
    assert 10 <= over.sum() <= 16  # about 8 s of 0.5 s hops, less the windows that straddle an edge
    assert tw["frames_outside_surface"] == over.sum() and tw["frames"] == len(df) - over.sum()
    assert df.loc[over, "twin.nis"].isna().all() and df.loc[~over, "twin.nis"].notna().all()
    assert f"{over.sum()} frames beyond its surface's 150-1500 rpm and 12-120 N·m left out" in words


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
