"""Thermal mesh stiffness (paper b §3) and what it does to the twin's vibration (paper b §4):
direction and ordering, as the issue asks; the magnitudes are the calibration issue's."""

from __future__ import annotations

import json

import pytest

from twin.geometry import example_scuffing_rig
from twin.thermal import thermal_mesh_stiffness


def test_thermal_expansion_and_modulus_follow_the_research_notes():
    g = example_scuffing_rig()
    # research notes §4.3: the paper b pinion's mean pitch radius is 30.94 mm (from Table 2's drawing
    # values through the cone geometry), the radius its 11.6e-6 /K expansion acts on
    assert g.mean_pitch_radii_m[0] == pytest.approx(30.94e-3, rel=1e-3)
    # E falls 3.3e-4 per K: with no load-sensitive thermal term (E_t = 0), k scales with E alone
    k = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=2e8, pinion_torque_nm=50, pinion_temp_c=70, e_t=0.0)
    assert k.thermal_n_m == pytest.approx(2e8 * (1 - 3.3e-4 * 50), rel=1e-12)


def test_stiffness_falls_with_temperature_and_less_under_load():
    # paper b §3-4: hotter bodies, lower mesh stiffness; the effect shrinks as the load grows
    g = example_scuffing_rig()
    drops = []
    for torque in (20.0, 60.0, 100.0):
        cold = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=2e8, pinion_torque_nm=torque, pinion_temp_c=42)
        hot = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=2e8, pinion_torque_nm=torque, pinion_temp_c=82)
        assert hot.thermal_n_m < cold.thermal_n_m < cold.elastic_n_m
        drops.append(1 - hot.thermal_n_m / cold.thermal_n_m)
    assert drops[0] > drops[1] > drops[2] > 3.3e-4 * 40  # more than E(T) alone, less with load


def test_twin_vibration_rises_with_temperature_less_at_higher_torque(capsys):
    # paper b §4 at 1200 rpm, 40 -> 80 degC: RMS +24.3 % (20 N*m), +8.99 % (60), +4.33 % (100).
    # The twin (uncalibrated E_t) must agree in direction and ordering; its table is printed beside
    from monitor.cli import main

    assert main(["twin", "thermal", "--gearbox", "scuffing-rig", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    rises = [r["rms_rise"] for r in rows]
    assert [r["pinion_torque_nm"] for r in rows] == [20.0, 60.0, 100.0]  # the rig's test torques (pinion)
    assert [r["gear_torque_nm"] for r in rows] == pytest.approx([20 * 27 / 16, 60 * 27 / 16, 100 * 27 / 16])
    assert all(x > 0 for x in rises) and rises[0] > rises[1] > rises[2]
    assert all(r["mesh_mode_hot_hz"] < r["mesh_mode_cold_hz"] for r in rows)  # the mesh mode falls with heat


def test_simulated_rig_rms_and_sd_rise_with_oil_temperature_less_at_higher_torque():
    # the rig simulator on the twin (what `gearwatch simulate` writes): 3 s runs at 40 and at 80 degC oil
    # for each of paper b's torques at 1200 rpm; paper b §4 ordering: 24.3 % > 8.99 % > 4.33 % (RMS)
    import numpy as np

    from monitor.config import builtin_configs, load_config
    from monitor.simulate import simulate_run
    from twin import RigRunSpec

    config = load_config(builtin_configs()["scuffing-rig"])
    rises = {}
    for torque in (20.0, 60.0, 100.0):
        stats = []
        for oil in (40.0, 80.0):
            spec = RigRunSpec(speed_rpm=1200.0, torque_nm=torque, oil_temp_start_c=oil, oil_temp_end_c=oil, duration_s=3.0)
            a = simulate_run(config, spec, model="twin").accel[20000:]  # the first second dropped
            stats.append((float(np.sqrt(np.mean(a * a))), float(np.std(a))))
        rises[torque] = (stats[1][0] / stats[0][0] - 1, stats[1][1] / stats[0][1] - 1)
    for k in (0, 1):  # RMS and SD
        assert rises[20.0][k] > rises[60.0][k] > rises[100.0][k] > 0


def test_direction_and_ordering_hold_over_the_whole_e_t_range():
    """Paper b §4: at 1200 and 800 rpm, 40 -> 80 degC oil, the RMS rises and rises less at a larger
    torque (20 > 60 > 100 N*m) -- for E_t anywhere in its calibration range, not at one value."""
    from monitor.config import builtin_configs, load_config
    from twin.thermal import E_T_RANGE, thermal_vibration_table

    cfg = load_config(builtin_configs()["scuffing-rig"])
    lo, hi = E_T_RANGE
    for e_t in (lo, (lo * hi) ** 0.5, hi):
        for speed in (1200.0, 800.0):
            rises = []
            for torque in (20.0, 60.0, 100.0):
                (row,) = thermal_vibration_table(
                    cfg.eight_dof(torque_nm=torque)[0], speed_rpm=speed, torques_nm=(torque,), body_temps_c=(42.0, 82.0),
                    record_periods=16, e_t=e_t,
                )  # fmt: skip
                rises.append(row["rms_rise"])
            assert 0 < rises[2] < rises[1] < rises[0], (e_t, speed, rises)
