"""Paper a's findings with the shipped helicopter-stage1 config, through the commands a user runs
(the sensitivity of each to the parameters paper a does not give: docs/twin-sensitivity.md).

Paper a §4.2.2-4.2.3 at 5000 rpm / 300 N*m on the gear: the dynamic mesh force's largest line at 5x
the mesh frequency, no tooth separation, the z displacement the largest; §4.2.3 Fig. 7: Kv over
0-5000 rpm with several peaks; §4.2.2: vibration shocks at the beginning and end of the meshing
cycle; §4.3: larger force fluctuations in the run-up than at steady speed (about the running mean)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from monitor.cli import main

BASE = ["--gearbox", "helicopter-stage1", "--torque-nm", "300", "--json"]


def _json(capsys, *argv):
    assert main([*argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_largest_force_line_is_5x_mesh_without_separation_and_z_moves_most(capsys):
    r = _json(capsys, "twin", "response", "--speed-rpm", "5000", *BASE)
    lines = r["mesh_force_harmonics_n"]
    assert abs(r["mesh_hz"] - 23 * 5000 / 60) < 1e-9
    assert r["mesh_force_largest_harmonic"] == 5 and lines[4] == max(lines)
    assert not r["tooth_separation"] and r["mesh_force_min_n"] > 0
    for body in ("pinion", "gear"):
        amp = r["displacement_amplitude_um"][body]
        assert amp["paper_a_z"] > max(amp["paper_a_x"], amp["paper_a_y"])


def test_the_kv_curve_has_several_peaks_and_says_what_a_crossing_explains_by_chance(capsys):
    # paper a §4.2.3: Kv "rises rapidly ... then fluctuates, forming multiple obvious peak-valley
    # structures". Which crossing lies near each peak is reported with the rule's chance level: most
    # speeds of this pair lie within 3 % of some crossing (56 % of this 100-speed sweep's), so five
    # explained peaks of six have a binomial p of 0.18 -- an observation, not a proof (issue 33)
    s = _json(capsys, "twin", "sweep", *BASE)
    assert s["speeds_rpm"][0] == 50.0 and s["speeds_rpm"][-1] == 5000.0
    assert len(s["peaks"]) >= 3
    chance = s["explained_against_chance"]
    explained = [p for p in s["peaks"] if p["explained"]]
    assert chance["peaks_found"] == len(s["peaks"]) and chance["peaks_explained"] == len(explained)
    for p in explained:  # the crossing h x mesh = mode, within 3 % (or the sweep's step there)
        crossing = abs(p["harmonic"] * 23 * p["speed_rpm"] / 60 - p["mode_hz"]) / p["mode_hz"]
        assert abs(crossing - p["mismatch_rel"]) < 1e-12
        assert crossing <= max(0.03, 50.0 / p["speed_rpm"])  # the sweep's step is 50 rpm
        assert p["mode_mesh_energy"] >= 0.01


def test_the_force_jerks_hardest_where_a_tooth_pair_enters_and_leaves(capsys):
    # paper a §4.2.2: "the vibration shock is relatively large at the beginning and end of the
    # meshing cycle". The zone of action's corners (entry at toe and heel, exit at toe and heel)
    # follow from eps_a and eps_b alone; a smooth harmonic force's |dF/du| peaks at sqrt(2) its RMS.
    r = _json(capsys, "twin", "response", "--speed-rpm", "5000", "--steps-per-mesh", "256", *BASE)
    shocks = r["meshing_shocks"]
    phases = {e["event"]: e["phase"] for e in shocks["events"]}
    assert phases["entry at the toe"] == 0.0
    assert abs(phases["exit at the heel"] - phases["exit at the toe"] - phases["entry at the heel"]) < 1e-12
    assert shocks["largest_near"] is not None and shocks["largest_near"].startswith("entry")
    ratio = {e["event"]: e["jerk_ratio"] for e in shocks["events"]}
    assert max(ratio["entry at the toe"], ratio["entry at the heel"]) > 1.5
    assert max(ratio["exit at the toe"], ratio["exit at the heel"]) > 1.5
    # the standard's dynamic factor beside the twin's: ISO 10300-1 Method B at f_pt 10 um, subcritical
    iso = r["iso10300_kv"]
    assert iso["sector"] == "subcritical" and 1.0 < iso["kv"] < 1.5


def test_a_run_up_fluctuates_more_than_the_steady_state_at_its_resonance_passage(capsys):
    """Paper a §4.3 (0 -> 5000 rpm in 0.5 s, 300 N*m): "compared with the steady-state condition, the
    amplitude of the dynamic meshing force ... fluctuates significantly, but no tooth-disengaging
    phenomenon occurs". Measured as paper a means it: about the force's running mean, since the
    mean itself rises by the gear's inertia torque (issue 33: the old force-range test was passed by
    that offset alone)."""
    from twin.studies import loaded_pair

    steady = _json(capsys, "twin", "response", "--speed-rpm", "5000", *BASE)
    runup = _json(capsys, "twin", "runup", "--from-rpm", "0", "--to-rpm", "5000", "--duration-s", "0.5", *BASE)
    assert not runup["tooth_separation"]
    # rigid-body dynamics: the pinion's alpha = 5000 rpm / 0.5 s drives the gear at alpha l_p / l_g,
    # whose inertia torque J_g alpha_g adds J_g alpha_g / l_g to the mean mesh force
    geometry, _, _, dynamics = _helicopter().twin_parts()
    lin = loaded_pair(geometry, dynamics, gear_torque_nm=300.0, te_um=0.0).linear
    arm_p, arm_g = lin.rotation_radii_m
    alpha = 5000.0 * math.pi / 30.0 / 0.5
    inertia_n = lin.gear_inertia_kg_m2 * alpha * arm_p / arm_g**2
    assert abs(runup["mean_force_rise_n"] - inertia_n) < 0.005 * inertia_n  # measured 120.69 against 120.69 N
    sd_steady = steady["mesh_force_sd_n"]
    largest = runup["largest_fluctuation"]
    # "fluctuates significantly": the largest fluctuation (2.97x, at 1150 rpm) is a resonance passage,
    # within 5 % of a mode x mesh harmonic crossing (7 x mesh = the 3179 Hz mode at 1185 rpm)
    assert largest["sd_n"] > 2.0 * sd_steady
    assert largest["nearest_crossing"]["off_rel"] < 0.05
    # away from the passages the run-up fluctuates as the steady state does (median 1.08x), and where
    # it ends, at 5000 rpm, within 15 % of the steady state there (measured 5 %): two simulations, one
    # transient and one periodic, agree where they should
    assert 0.8 < runup["median_fluctuation_sd_n"] / sd_steady < 1.3
    assert runup["fluctuation_speeds_rpm"][-1] == 4950.0
    assert abs(runup["fluctuation_sd_n"][-1] / sd_steady - 1.0) < 0.15


def test_the_sensitivity_table_in_the_docs_is_current(capsys):
    assert main(["twin", "sensitivity", "--gearbox", "helicopter-stage1"]) == 0
    table = capsys.readouterr().out
    doc = (Path(__file__).resolve().parents[1] / "docs" / "twin-sensitivity.md").read_text()
    assert table in doc, "regenerate: gearwatch twin sensitivity > the table in docs/twin-sensitivity.md"


def _helicopter():
    from monitor.config import builtin_configs, load_config

    return load_config(builtin_configs()["helicopter-stage1"])
