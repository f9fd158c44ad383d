"""``gearwatch twin validate`` (monitor.offline.validation, twin.validation): the Kalman twin against a
truth it does not share -- the loaded tooth contact, perturbed per case -- and what the harness's
truth is built of, checked against analytic facts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from monitor.cli import main
from monitor.config import builtin_configs, load_config
from monitor.offline.simulate import rig_run_spec
from twin.validation import SCATTER_LOG_SD, TruthCase, default_cases, housing_transfer, truth_run

RIG = builtin_configs()["scuffing-rig"]


def test_the_housing_resonance_is_a_band_at_its_mode():
    # H = 1 + (g - 1) (i r / Q) / (1 - r^2 + i r / Q): exactly g at r = 1, -> 1 far below and above,
    # and its half-power band (|H - 1| = (g - 1) / sqrt 2) is f_n / Q wide (a second-order band-pass)
    f_n, gain, q = 1000.0, 2.0, 5.0
    assert abs(housing_transfer(np.array([f_n]), f_n, gain, q)[0]) == pytest.approx(gain, rel=1e-12)
    assert abs(housing_transfer(np.array([10.0, 1e5]), f_n, gain, q) - 1.0).max() < 0.01
    f = np.linspace(500.0, 1500.0, 200001)
    band = np.abs(housing_transfer(f, f_n, gain, q) - 1.0) >= (gain - 1.0) / np.sqrt(2.0)
    assert f[band][-1] - f[band][0] == pytest.approx(f_n / q, rel=1e-3)


def test_the_truth_is_not_the_twin_model():
    """The truth's mesh is the loaded tooth contact: its housing lines differ from the contact-ratio
    series the twin's surface is built from (by more than the scatter), and a true loss is the
    truth's stiffness factor x (1 - loss) over the second half, nothing else."""
    from twin.rig_twin import period_coefficients, rig_pair
    from twin.studies import loaded_pair

    cfg = load_config(RIG)
    drawing, material, _, dynamics = cfg.twin_parts()
    series, _ = rig_pair(drawing, dynamics, pinion_torque_nm=60.0)
    contact = loaded_pair(drawing, dynamics, gear_torque_nm=60.0 * drawing.ratio)
    a, b = (np.abs(period_coefficients(m, 1200.0, 5)) for m in (series, contact))
    assert np.max(np.abs(np.log(b / a))) > 10 * SCATTER_LOG_SD  # a line differs by > 30 %
    spec = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=60.0, oil_temp_c=(40.0, 80.0), duration_s=10.0)
    kw = {"chain": cfg.sensors_of("accelerometer")[0].chain(), "expansion_per_k": material.thermal_expansion_per_k}
    base = truth_run(drawing, dynamics, cfg.thermal, spec, TruthCase("a", "healthy"), **kw)
    lost = truth_run(drawing, dynamics, cfg.thermal, spec, TruthCase("b", "loss", stiffness_loss=0.2), **kw)
    t = np.array([1.0, 4.9, 7.5, 9.5])
    ratio = (1.0 + lost.dev_at(t, cfg.thermal)) / (1.0 + base.dev_at(t, cfg.thermal))
    expected = 1.0 - 0.2 * np.clip((t - 5.0) / 5.0, 0.0, 1.0)  # the ramp over the second half, interpolated at 1 s segments
    np.testing.assert_allclose(ratio, np.interp(t, base.centres_s, 1.0 - 0.2 * np.clip((base.centres_s - 5) / 5, 0, 1)))
    assert ratio[0] == 1.0 and ratio[-1] == pytest.approx(expected[-1], abs=0.011)
    assert base.contact_over_series != pytest.approx(1.0, abs=1e-3)


def test_the_default_cases_cover_the_issue():
    names = [c.name for c in default_cases(load_config(RIG).thermal)]
    assert names == ["as_configured", "e_t_off", "setup_temp_off", "bearings_soft", "bearings_stiff", "housing_mode",
                     "sensor_drift", "stiffness_loss"]  # fmt: skip
    with pytest.raises(Exception, match="kind"):
        TruthCase("x", "y", kind="bogus")


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    """Four cases of `twin validate` on the shipped rig (the calibration's two healthy runs first)."""
    import contextlib
    import io

    out = io.StringIO()
    argv = ["twin", "validate", "--gearbox", "scuffing-rig", "--json"]
    for name in ("as_configured", "stiffness_loss", "bearings_soft", "housing_mode"):
        argv += ["--case", name]
    with contextlib.redirect_stdout(out):
        assert main(argv) == 0
    return json.loads(out.getvalue())


def test_a_calibrated_twin_finds_the_truth_it_does_not_share(validated):
    """Against the loaded-contact truth, calibrated on two healthy truth runs (other noise draws, two
    torques): the healthy case's stiffness within its 2 sigma of the truth and its mean NIS inside the
    95 % band; a true 10 % stiffness loss (d_true -3.9 % at the run's end against +6.5 % healthy:
    the ramp's last segment centre stands at 97.5 % of it) read within 2 sigma."""
    cases = {c["case"]: c for c in validated["cases"]}
    cal = validated["calibration"]
    assert len(cal["offsets"]) == 5 and all(v > 0.002 for v in cal["noise"])
    for name in ("as_configured", "stiffness_loss"):
        c = cases[name]
        assert c["pass"], c
        assert abs(c["d_final"] - c["d_true_final"]) <= 2 * c["d_sd_final"]
        lo, hi = c["nis_band"]
        assert lo <= c["nis_mean"] <= hi
        assert c["coverage_2sigma"] >= 0.9
    loss = cases["stiffness_loss"]
    assert loss["d_true_final"] - cases["as_configured"]["d_true_final"] < -0.09  # the truth's loss shows in d_true
    assert loss["d_final"] < cases["as_configured"]["d_final"] - 0.05  # and in the estimate


def test_softer_bearings_are_a_model_mismatch_never_a_stiffness(validated):
    """A bearing 0.67 x as stiff as the config says has no state in the twin: the innovations grow
    (most frames beyond the gate), the sliding mean NIS leaves its band upward within 30 windows
    (twin.model_mismatch), and the twin tells no stiffness while it does not explain the frames."""
    soft = next(c for c in validated["cases"] if c["case"] == "bearings_soft")
    assert soft["pass"], soft
    assert soft["first_flag_window"] is not None and soft["first_flag_window"] <= 30
    assert soft["frames_flagged"] >= soft["frames"] - 20 and soft["frames_told"] == 0


def test_a_housing_resonance_is_a_model_mismatch_never_a_stiffness(validated):
    """A housing mode at 1 kHz (gain 2: the third mesh line, 960 Hz, doubled) is a transfer path the
    twin has no state for: every frame beyond the gate, the mismatch flagged at the first judgement
    (the 20th frame), no stiffness told."""
    house = next(c for c in validated["cases"] if c["case"] == "housing_mode")
    assert house["pass"], house
    assert house["gated"] == house["frames"] and house["first_flag_window"] == 19 and house["frames_told"] == 0


def test_a_model_mismatch_rule_parses(tmp_path):
    rules = '[alarms.twin_mismatch]\ntwin = "model_mismatch"\nalert_high = 1\non_delay_s = 10.0\n'
    cfg = tmp_path / "rig.toml"
    cfg.write_text(RIG.read_text() + rules)
    rule = load_config(cfg).alarms["twin_mismatch"]
    assert rule.input == "twin.model_mismatch" and rule.on_delay_s == 10.0


def test_another_seed_is_another_draw_and_the_same_seed_the_same_result(validated, capsys):
    """``--seed`` sets the noise draws of the truth and of the calibration's healthy runs: seed 3's
    calibration is not seed 0's (the fixture's), and seed 3 twice gives the same JSON."""
    argv = ["twin", "validate", "--gearbox", "scuffing-rig", "--case", "as_configured", "--seed", "3", "--json"]
    runs = []
    for _ in range(2):
        assert main(argv) == 0
        runs.append(json.loads(capsys.readouterr().out))
    assert runs[0] == runs[1] and runs[0]["seed"] == 3 and validated["seed"] == 0
    assert runs[0]["calibration"]["offsets"] != validated["calibration"]["offsets"]
    assert runs[0]["cases"][0]["d_final"] != next(c for c in validated["cases"] if c["case"] == "as_configured")["d_final"]


def test_validate_says_what_it_cannot_run(capsys):
    assert main(["twin", "validate", "--gearbox", "scuffing-rig", "--case", "bogus"]) == 2
    assert "no validation case 'bogus'" in capsys.readouterr().err


def test_validate_refuses_a_point_outside_the_twins_surface(capsys):
    """The rig's surface spans 150-1500 rpm and 12-120 N·m (its [operating] ranges, from a tenth of
    the top). At 5000 rpm the surface clamped the point to 1500 rpm and the one case read -16.4 %
    against a truth of +17.6 % at 20 sigma: validate now refuses the point and names the span."""
    for flag, value, span in (("--speed-rpm", "5000", "150-1500 rpm"), ("--speed-rpm", "50", "150-1500 rpm"),
                              ("--torque-nm", "500", "12-120 N·m")):  # fmt: skip
        assert main(["twin", "validate", "--gearbox", "scuffing-rig", flag, value]) == 2
        assert f"outside the twin's response surface for scuffing-rig, {span}" in capsys.readouterr().err


def test_validate_refuses_runs_too_short_to_judge(capsys):
    """5 s at the rig's 1 s windows and 0.5 s hop is 9 windows: fewer than the 20 of the NIS window
    plus the 11 after it that coverage counts, so every case would fail for want of frames. It
    exits 2 with the least duration that works (16 s: 31 windows)."""
    assert main(["twin", "validate", "--gearbox", "scuffing-rig", "--duration-s", "5"]) == 2
    err = capsys.readouterr().err
    assert "5 s per case gives 9 windows; the harness needs at least 31" in err and "--duration-s 16 or more" in err


def test_validate_refuses_a_gearbox_whose_sensors_cannot_feed_the_twin(capsys):
    """The shipped differential-bevel config has an accelerometer and a speed but no torque or oil
    temperature: validate says so before it simulates anything (with --no-calibrate it crashed on
    a KeyError after analyzing the first case)."""
    for extra in ([], ["--no-calibrate"]):
        assert main(["twin", "validate", "--gearbox", "differential-bevel", *extra]) == 2
        assert "differential-bevel cannot run the Kalman twin: its config maps no torque, no oil temperature sensor" in (
            capsys.readouterr().err
        )


def test_a_mismatched_run_still_shows_the_twin_and_says_why(tmp_path, capsys):
    """A run the twin's model cannot explain (the housing resonance, uncalibrated): the report still
    draws the twin's figure (its consistency panel is what there is to see), and the summary's twin
    line says the stiffness is not told."""
    from monitor.offline.simulate import write_run

    cfg = load_config(RIG)
    drawing, material, _, dynamics = cfg.twin_parts()
    spec = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=60.0, oil_temp_c=(40.0, 60.0), duration_s=15.0)
    case = TruthCase("housing", "a housing mode", kind="structural", housing_mode_hz=1000.0, housing_mode_gain=2.0)
    truth = truth_run(drawing, dynamics, cfg.thermal, spec, case, chain=cfg.sensors_of("accelerometer")[0].chain(),
                      expansion_per_k=material.thermal_expansion_per_k)  # fmt: skip
    log = write_run(truth.run, cfg, tmp_path / "housing.mcap")
    assert main(["analyze", str(log), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "model mismatch in" in out and "the stiffness is not told there" in out
    html = (tmp_path / "o" / "report.html").read_text()
    assert "alt='twin-stiffness-scuffing'" in html and "model mismatch in" in html
