"""``gearwatch twin calibrate``: the thermal path and the twin's measurement model fitted to healthy
runs of a truth the twin does not share, as a config overlay that stacks on the config; and config
overlays in general."""

from __future__ import annotations

import json

import numpy as np
import pytest

from monitor.cli import main
from monitor.config import ConfigError, builtin_configs, load_config
from monitor.offline.simulate import rig_run_spec, simulate_to_log

RIG = builtin_configs()["scuffing-rig"]


def test_overlays_merge_tables_and_replace_values(tmp_path):
    over = tmp_path / "over.toml"
    over.write_text("[thermal]\ne_t = 0.08\n[alarms.rms_high]\nalert_high = 7.0\n[oil]\nfzg_load_stage = 10\n")
    base, stacked = load_config(RIG), load_config(RIG, [over])
    assert stacked.thermal.e_t == 0.08 and base.thermal.e_t == 0.04
    # a table merges key by key: the rule keeps its other keys, the oil its spray and sensor
    assert stacked.alarms["rms_high"].limits.alert_high == 7.0 and stacked.alarms["rms_high"].limits.danger_high == 12.0
    assert stacked.oil is not None and stacked.oil.fzg_load_stage == 10 and stacked.oil.spray
    assert stacked.oil_temperature_sensor == "oil_temp"
    bad = tmp_path / "bad.toml"
    bad.write_text("[thermal]\ne_t = 5.0\n")
    with pytest.raises(ConfigError) as exc:
        load_config(RIG, [bad])
    assert "bad.toml" in str(exc.value) and "e_t" in str(exc.value)


@pytest.fixture(scope="module")
def healthy_runs(tmp_path_factory):
    """Two healthy 20 s runs of the rig, oil 40 -> 80 degC at 20 and 100 N*m, simulated with
    E_t = 0.08 (the shipped config says 0.04)."""
    folder = tmp_path_factory.mktemp("cal")
    truth = folder / "truth.toml"
    truth.write_text("[thermal]\ne_t = 0.08\n")
    cfg = load_config(RIG, [truth])
    logs = []
    for torque in (20.0, 100.0):
        log = folder / f"run{torque:g}.mcap"
        simulate_to_log(cfg, rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=torque, oil_temp_c=(40.0, 80.0), duration_s=20.0),
                        log, model="twin")  # fmt: skip
        logs.append(log)
    return folder, logs


@pytest.fixture(scope="module")
def contact_runs(tmp_path_factory):
    """Healthy runs of a truth the twin does not share (twin.validation: the loaded tooth contact with
    a real recording's scatter), 20 s at 20 and 60 N*m, oil 40 -> 80 degC; and the same runs through
    a sensor 1.2 x as sensitive (its samples x 1.2 before they are written)."""
    import dataclasses

    from monitor.offline.simulate import write_run
    from twin.validation import TruthCase, truth_run

    folder = tmp_path_factory.mktemp("contact")
    cfg = load_config(RIG)
    drawing, material, _, dynamics = cfg.twin_parts()
    logs: dict[float, list] = {1.0: [], 1.2: []}
    for k, torque in enumerate((20.0, 60.0)):
        spec = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=torque, oil_temp_c=(40.0, 80.0), duration_s=20.0, seed=7 + k)
        truth = truth_run(drawing, dynamics, cfg.thermal, spec, TruthCase("healthy", "as configured"),
                          chain=cfg.sensors_of("accelerometer")[0].chain(), expansion_per_k=material.thermal_expansion_per_k)  # fmt: skip
        for gain in logs:
            run = dataclasses.replace(truth.run, accel=truth.run.accel * gain)
            logs[gain].append(write_run(run, cfg, folder / f"run{torque:g}-x{gain:g}.mcap"))
    return folder, logs


def test_calibrate_reads_a_sensor_gain_as_a_common_offset_and_writes_an_overlay(contact_runs, capsys):
    """A sensor 1.2 x as sensitive scales every indicator by 1.2 (they are amplitudes): calibrated on
    the loaded-contact truth, every indicator's offset moves by log 1.2 and the thermal path and the
    noise (a log scatter) stay -- the physics of a linear gain, not the fit's formula. The overlay
    stacks on the config with its [thermal] and [twin] sections."""
    import math

    folder, logs = contact_runs
    fits = {}
    for gain, runs in logs.items():
        overlay = folder / f"fitted-x{gain:g}.toml"
        assert main(["twin", "calibrate", *map(str, runs), "--gearbox", "scuffing-rig", "--out", str(overlay), "--json"]) == 0
        fits[gain] = json.loads(capsys.readouterr().out)
    a, b = fits[1.0], fits[1.2]
    assert not any("noise is under" in w for w in a["warnings"])  # a real recording's scatter: noise 2-15 %
    assert a["frames"] == b["frames"] == 2 * 39
    assert a["indicators"] == ["rms", "mesh_h1_amp", "mesh_h2_amp", "mesh_h3_amp", "mesh_h4_amp"]
    for oa, ob in zip(a["offsets"], b["offsets"], strict=True):
        assert ob - oa == pytest.approx(math.log(1.2), abs=0.005)
    assert b["gain"] / a["gain"] == pytest.approx(1.2, rel=0.005)
    assert b["thermal_path"]["e_t"] == pytest.approx(a["thermal_path"]["e_t"], rel=0.01)
    assert b["thermal_path"]["setup_temp_c"] == pytest.approx(a["thermal_path"]["setup_temp_c"], abs=0.1)
    np.testing.assert_allclose(b["noise"], a["noise"], rtol=0.05)
    stacked = load_config(RIG, [folder / "fitted-x1.2.toml"])
    assert stacked.thermal.e_t == pytest.approx(b["thermal_path"]["e_t"], rel=1e-5)
    np.testing.assert_allclose(stacked.filter.offsets, b["offsets"], rtol=1e-5)
    np.testing.assert_allclose(stacked.filter.noise_by_indicator, b["noise"], rtol=1e-3)


def test_calibrate_says_what_its_runs_cannot_tell(healthy_runs, tmp_path, capsys):
    """A run at one torque and a steady oil temperature holds nothing of how the stiffness falls as
    the pair warms: E_t's SD is then over half its value and the set-up temperature's over half its
    15-30 degC range, and calibrate says so (on stderr and in the JSON). Two torques, each warming
    40 -> 80 degC, tell them (the set-up temperature's SD under 1 K) and get no such warning.
    Runs of the twin simulator carry no window-to-window scatter: every noise under 1 %, said too;
    the loaded-contact runs with a real recording's scatter do not get that warning (test above)."""
    _, logs = healthy_runs
    steady = tmp_path / "steady.mcap"
    cfg = load_config(RIG)
    simulate_to_log(cfg, rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=60.0, oil_temp_c=(40.0, 40.0), duration_s=20.0),
                    steady, model="twin")  # fmt: skip
    out = {}
    for name, runs in (("steady", [steady]), ("two", logs)):
        argv = ["twin", "calibrate", *map(str, runs), "--gearbox", "scuffing-rig", "--out", str(tmp_path / f"{name}.toml")]
        assert main([*argv, "--json"]) == 0
        out[name] = json.loads(capsys.readouterr().out)
    one, two = out["steady"], out["two"]
    assert one["sd"]["e_t"] > 0.5 * one["thermal_path"]["e_t"] and one["sd"]["setup_temp_c"] > 7.5
    assert any(w.startswith("e_t ") and "setup_temp_c" in w and "not told" in w for w in one["warnings"])
    assert not any("not told" in w for w in two["warnings"]) and two["sd"]["setup_temp_c"] < 1.0
    assert all(any("noise is under 1 %" in w for w in o["warnings"]) for o in (one, two))
    assert main([*argv[:-2], "--out", str(tmp_path / "text.toml")]) == 0
    assert "warning: every indicator's noise is under 1 %" in capsys.readouterr().err


def test_the_calibrated_overlay_makes_the_twin_agree_with_the_runs(healthy_runs, capsys):
    folder, logs = healthy_runs
    overlay = folder / "fitted.toml"
    if not overlay.exists():
        assert main(["twin", "calibrate", *map(str, logs), "--gearbox", "scuffing-rig", "--out", str(overlay), "--json"]) == 0
        capsys.readouterr()
    devs = {}
    for name, extra in (("shipped", []), ("calibrated", ["--gearbox", str(overlay)])):
        argv = [
            "analyze",
            str(logs[0]),
            "--gearbox",
            "scuffing-rig",
            *extra,
            "--out",
            str(folder / name),
            "--json",
            "--no-report",
        ]
        assert main(argv) == 0
        tw = json.loads(capsys.readouterr().out)["twin"]
        devs[name] = (tw["stiffness_dev_rel_final"], tw["stiffness_dev_sd_final"])
    # the shipped E_t (0.04) under-predicts the softening at 20 N*m: the filter sees a softer mesh
    # than the thermal path says, beyond its 2 sigma; calibrated, the deviation is within 2 sigma
    assert devs["shipped"][0] < -2 * devs["shipped"][1]
    assert abs(devs["calibrated"][0]) < 2 * devs["calibrated"][1]


def test_paper_b_campaign_on_the_twin(capsys):
    """``twin campaign``: E_t calibrated on paper b's two light-load cases (named in the JSON) brings
    those within 2.5 points; the other four are reported with their differences (worst 4.5 points,
    SD at 800 rpm / 60 N*m), and the fidelity measures of issue 33 beside them (_check_fidelity)."""
    assert main(["twin", "campaign", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    _check_fidelity(r["fidelity"])
    assert r["calibrated_on"] == [{"speed_rpm": 1200.0, "torque_nm": 20.0}, {"speed_rpm": 800.0, "torque_nm": 20.0}]
    # 27 runs: 9 operating points at 40, 60 and 80 degC each
    assert len(r["cases"]) == 9 and all({"rms_40c", "rms_60c", "rms_80c", "sd_60c"} <= set(c) for c in r["cases"])
    assert len(r["reported"]) == 6 and len(r["not_reported"]) == 3
    for case in r["reported"]:
        if case["calibration_case"]:
            assert abs(case["rms_diff_pp"]) < 2.5
    # paper b's direction and ordering at every speed, the 400 rpm predictions included
    for speed in (400.0, 800.0, 1200.0):
        rises = [c["rms_rise_pct"] for c in r["reported"] + r["not_reported"] if c["speed_rpm"] == speed]
        assert rises[0] > rises[1] > rises[2] > 0
    # issue 35: both shafts named; paper b's torques are the pinion's, the gear's is z2/z1 = 27/16 of it
    for case in r["reported"] + r["not_reported"]:
        assert case["pinion_torque_nm"] == case["torque_nm"]
        assert case["gear_torque_nm"] == pytest.approx(case["torque_nm"] * 27 / 16, rel=1e-12)


def _check_fidelity(f):
    """Issue 33's measures on the campaign (monitor.offline.fidelity)."""
    import numpy as np

    from monitor.offline.fidelity import band_error_pp, inverse_load_loo

    # paper b's findings: every rise positive, 20 > 60 > 100 N*m at each speed, 1200 > 800 rpm at 20 N*m
    assert f["direction"] and all(f["ordering_by_torque"].values()) and f["ordering_1200_over_800_at_20nm"]
    loo = f["leave_one_out"]
    # the E_t grid's interpolant against the campaign's exact run at its calibrated E_t (measured 0.09)
    assert loo["interpolation_error_pp"] < 0.3
    # issue 33's goals for the left-out predictions (measured: mean 1.69, worst 3.34 points)
    assert loo["twin_mean_error_pp"] <= 2.5 and loo["twin_worst_error_pp"] <= 4.0
    lo, hi = loo["grid_e_t"][0], loo["grid_e_t"][-1]
    assert len(loo["folds"]) == 6 and all(lo <= fold["e_t"] <= hi for fold in loo["folds"])
    # the 1/F rule, left out per speed: numpy's least squares on paper b's RMS rises (Table: 1200 rpm
    # 24.3 / 8.99 / 4.33 %, 800 rpm 17.54 / 3.52 / 3.04 % at 20 / 60 / 100 N*m), not the module's sums
    paper = {(1200.0, 20.0): 24.3, (1200.0, 60.0): 8.99, (1200.0, 100.0): 4.33,
             (800.0, 20.0): 17.54, (800.0, 60.0): 3.52, (800.0, 100.0): 3.04}  # fmt: skip
    baseline = inverse_load_loo()
    for speed, torque in paper:
        others = [(t, r) for (s, t), r in paper.items() if s == speed and t != torque]
        (a,), *_ = np.linalg.lstsq(np.array([[1.0 / t] for t, _ in others]), np.array([r for _, r in others]), rcond=None)
        assert baseline[speed, torque] == pytest.approx(a / torque, rel=1e-12)
    # a case's error: the points outside paper b's [SD, RMS] band (1200 rpm / 60 N*m: 5.45 .. 8.99 %)
    assert band_error_pp(7.0, (1200.0, 60.0)) == 0.0
    assert band_error_pp(10.0, (1200.0, 60.0)) == pytest.approx(1.01)
    assert band_error_pp(5.0, (1200.0, 60.0)) == pytest.approx(0.45)


def test_bad_inputs_give_clear_errors_not_tracebacks(tmp_path, capsys):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert main(["twin", "calibrate", str(empty), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o.toml")]) == 1
    assert "no analysis window" in capsys.readouterr().err
    assert not (tmp_path / "o.toml").exists()
    assert main(["twin", "thermal", "--e-t", "5"]) == 2  # outside E_t's range [0.01, 0.15]
    assert "calibration range" in capsys.readouterr().err


def test_a_twin_section_of_the_wrong_shape_is_refused_by_name(tmp_path):
    """The [twin] measurement model names its indicators: a list of another length, or a noise of 0,
    is a problem naming the file, the key, the value and what it needs."""
    for text, needs in (("indicator_offsets = [0.1, 0.2]", "one value per indicator ['rms', 'mesh_h1_amp', 'mesh_h2_amp', "
                         "'mesh_h3_amp', 'mesh_h4_amp'] (got 2)"),
                        ("indicator_noise = [0.1, 0.2, 0.3, 0.1, 0]", "every value > 0")):  # fmt: skip
        over = tmp_path / "twin.toml"
        over.write_text(f"[twin]\n{text}\n")
        with pytest.raises(ConfigError) as exc:
            load_config(RIG, [over])
        msg = str(exc.value)
        assert "twin.toml" in msg and f"[twin] {text.split(' =')[0]}" in msg and needs in msg, msg


def test_the_robustness_measure_finds_the_parameter_that_moves_one_case():
    """The campaign's robustness bookkeeping on a stand-in for the runs whose answer is known: every
    rise is paper b's RMS rise times E_t / 0.05, so each left-out fit finds E_t 0.05 and predicts
    paper b's rise (error 0); a +-10 % change of the mesh damping ratio alone doubles the 800 rpm /
    60 N*m rise (3.52 -> 7.04 %), which its left-out fold cannot follow (E_t fitted to the other five
    stays 0.05): 3.52 points over the band's top -- a knife edge; every other change moves nothing."""
    from monitor.config import builtin_configs, load_config
    from monitor.offline.campaign import run_campaign
    from monitor.offline.fidelity import ROBUSTNESS
    from twin.rig import PAPER_B_RMS_RISE

    config = load_config(builtin_configs()["scuffing-rig"])
    damping = config.dynamics.mesh_damping_ratio

    def runs(calls):
        out = []
        for cfg, speed, torque, oil, _ in calls:
            rise = PAPER_B_RMS_RISE.get((speed, torque), 0.05) * cfg.thermal.e_t / 0.05
            if (speed, torque) == (800.0, 60.0) and abs(cfg.dynamics.mesh_damping_ratio - damping) > 1e-12:
                rise *= 2.0
            rms = 1.0 + rise * (oil - 40.0) / 40.0  # 1 at 40 degC, 1 + rise at 80 degC
            out.append((rms, rms))
        return out

    r = run_campaign(config, run_cases=runs, measure_robustness=True)
    loo = r["fidelity"]["leave_one_out"]
    assert loo["twin_worst_error_pp"] == pytest.approx(0.0, abs=1e-3)
    rob = r["fidelity"]["robustness"]
    assert set(rob["parameters"]) == set(ROBUSTNESS) and rob["knife_edges"] == ["mesh_damping_ratio"]
    assert rob["parameters"]["mesh_damping_ratio"]["move_pp"] == pytest.approx(7.04 - 3.52, abs=1e-3)
    # the knife edge names the case it moves, at both changes: the doubled 800 rpm / 60 N*m
    for case in rob["parameters"]["mesh_damping_ratio"]["worst_case"].values():
        assert (case["speed_rpm"], case["torque_nm"]) == (800.0, 60.0)
        assert case["twin_rise_pct"] == pytest.approx(7.04, abs=1e-3) and case["e_t"] == pytest.approx(0.05, rel=1e-3)
    assert all(p["move_pp"] < 1e-3 for n, p in rob["parameters"].items() if n != "mesh_damping_ratio")
    # 3e8 N/m x 0.9 / x 1.1 stays inside the bearings' 1e8-1e9; 20 degC x 1.1 inside T_0's 15-30
    assert rob["parameters"]["bearing_stiffness_n_m"]["inside_range"] is True
    assert rob["parameters"]["pinion_mass_kg"]["inside_range"] is None  # no documented range
    # dE/dT -3.3e-4/K x 1.1 would leave Roark's -3.5e-4 .. -2.5e-4: run at the range's end instead
    slope = rob["parameters"]["youngs_modulus_slope_per_k"]
    assert slope["inside_range"] is False and slope["values"] == pytest.approx([-2.97e-4, -3.5e-4])
