"""``twin thermal --model geometry`` (twin.thermal_geometry): the bodies' growth as geometry in the
loaded contact -- what it takes from the drawing and the temperatures, checked against hand values
and paper b's projection, and its errors."""

from __future__ import annotations

import json
import math

import pytest

from monitor.cli import main
from monitor.config import builtin_configs, load_config
from twin.errors import TwinError
from twin.thermal import thermal_mesh_stiffness
from twin.thermal_geometry import geometric_thermal_study

RIG = builtin_configs()["scuffing-rig"]


def test_the_growth_takes_up_paper_bs_projection_and_the_bodies_difference_is_a_pitch_mismatch():
    cfg = load_config(RIG)
    drawing, material, _, dynamics = cfg.twin_parts()
    alpha = material.thermal_expansion_per_k  # 11.6e-6 /K, paper b Table 1
    rows = geometric_thermal_study(drawing, dynamics, speed_rpm=1200.0, torques_nm=(20.0,), oil_temps_c=(40.0, 80.0),
                                   path=cfg.thermal, expansion_per_k=alpha, record_periods=8)  # fmt: skip
    r = rows[0]
    # the pinion 2 K over the oil (the rig simulator's), the gear 16/27 of that: 82 and 81.19 degC hot
    assert r["pinion_body_c"] == pytest.approx((42.0, 82.0)) and r["gear_body_c"][1] == pytest.approx(80.0 + 2 * 16 / 27)
    # the base-pitch mismatch p_b alpha (T1 - T2): ISO 10300's transverse base pitch of the rig's
    # virtual gears, 11.20 mm, x 11.6e-6 x 0.815 K = 0.106 um, the same cold and hot (the bodies
    # follow the oil together)
    p_b = drawing.bevel_geometry().transverse_base_pitch_m
    assert p_b == pytest.approx(11.20e-3, abs=0.01e-3)
    assert r["pitch_mismatch_hot_um"] == pytest.approx(1e6 * p_b * alpha * 2 * (1 - 16 / 27), rel=1e-9)
    assert r["pitch_mismatch_cold_um"] == pytest.approx(r["pitch_mismatch_hot_um"], rel=1e-12)
    # the backlash taken up is paper b's Delta t of the same bodies (twin.thermal's secant law
    # computes it on its own): 100 um less Delta t_1 + Delta t_2
    th = thermal_mesh_stiffness(drawing.bevel_geometry(), elastic_stiffness_ref_n_m=2e8, pinion_torque_nm=20.0,
                                pinion_temp_c=82.0, gear_temp_c=80.0 + 2 * 16 / 27, expansion_per_k=alpha,
                                path=cfg.thermal)  # fmt: skip
    assert r["backlash_hot_um"] == pytest.approx(100.0 - 1e6 * th.normal_expansion_m, rel=1e-9)
    assert 79.0 < r["backlash_hot_um"] < 81.0  # paper b's Delta t is about 20 um at 82 degC
    assert math.isfinite(r["rms_rise"]) and r["rms_cold_m_s2"] > 0


def test_a_growth_that_closes_the_backlash_is_refused():
    cfg = load_config(RIG)
    drawing, material, _, dynamics = cfg.twin_parts()
    with pytest.raises(TwinError, match="closes the 10 um backlash"):
        geometric_thermal_study(drawing, dynamics, speed_rpm=1200.0, torques_nm=(20.0,), oil_temps_c=(40.0, 80.0),
                                path=cfg.thermal, expansion_per_k=material.thermal_expansion_per_k, backlash_um=10.0)  # fmt: skip


def test_the_command_prints_the_geometry_and_refuses_what_belongs_to_the_secant(capsys):
    assert main(["twin", "thermal", "--model", "geometry", "--torques", "33.75", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["model"] == "geometry" and len(report["rows"]) == 1
    assert report["rows"][0]["pinion_torque_nm"] == pytest.approx(20.0)
    assert main(["twin", "thermal", "--model", "geometry", "--e-t", "0.05"]) == 2
    assert "no E_t" in capsys.readouterr().err
    assert main(["twin", "thermal", "--gear-excess-share", "0.5"]) == 2
    assert "--model geometry" in capsys.readouterr().err
