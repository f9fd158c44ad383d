"""The scuffing rating (twin.scuffing) against hand computations, and in ``analyze``: a run whose
oil heats past the scuffing limit is flagged within one window of the crossing, a healthy run at
the same speed never is."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from monitor.cli import main
from monitor.config import builtin_configs, load_config
from monitor.offline.simulate import RUN_EPOCH_NS, rig_run_spec, simulate_to_log
from twin.scuffing import RISK_LEVELS, Lubricant, blok_flash_temperature_k, risk_level, scuffing_rating, scuffing_ratings

RIG = builtin_configs()["scuffing-rig"]


def test_blok_flash_temperature_reproduces_the_worked_example():
    # research notes §5.1 worked example: mu 0.05, w_n 500 N/mm, v 10 and 5 m/s, b_H 0.30 mm,
    # lambda 45 W/(m K), rho 7850 kg/m^3, c 460 J/(kg K): B_M = 12 747 W s^0.5/(m^2 K), theta_fl = 82.3 K
    b_m = math.sqrt(45 * 7850 * 460)
    assert b_m == pytest.approx(12_747, rel=1e-4)
    theta = blok_flash_temperature_k(friction=0.05, line_load_n_m=5e5, half_width_m=3e-4, speed_1_m_s=10,
                                     speed_2_m_s=5, thermal_coeff=b_m)  # fmt: skip
    assert theta == pytest.approx(82.3, rel=0.01)
    # no sliding, no flash (the pitch point)
    assert blok_flash_temperature_k(friction=0.05, line_load_n_m=5e5, half_width_m=3e-4, speed_1_m_s=7,
                                    speed_2_m_s=7, thermal_coeff=b_m) == 0.0  # fmt: skip


def test_scuffing_temperature_and_risk_levels():
    # theta_S = 80 + (0.85 + 1.4 X_W) X_L S_FZG^2 (ISO/TR 13989-1; survey §4): FZG 8 -> 224, FZG 12 -> 404 degC
    assert Lubricant(fzg_load_stage=8).scuffing_temp_c == pytest.approx(224.0)
    assert Lubricant(fzg_load_stage=12).scuffing_temp_c == pytest.approx(404.0)
    assert [risk_level(s) for s in (0.9, 1.2, 1.7, 2.5, math.inf)] == ["critical", "high", "elevated", "low", "low"]


def test_the_array_rating_rates_each_point_alone_and_skips_the_unrated():
    """An analysis rates all its windows in one call: each row must be the point's own rating (no
    mixing between rows), points without load, speed or oil temperature NaN, the risk index
    risk_level's at and around its 1 / 1.5 / 2 boundaries."""
    cfg = load_config(RIG)
    drawing, material, _, _ = cfg.twin_parts()
    g, oil = drawing.bevel_geometry(), Lubricant(fzg_load_stage=6)  # theta_S 161 degC: every level is reached
    torque = np.array([20.0, 0.0, 100.0, 60.0, 60.0, 100.0, 100.0, -5.0])
    speed = np.array([800.0, 1200.0, 1200.0, 400.0, 1200.0, 1200.0, 1200.0, 1200.0])
    temp = np.array([40.0, 60.0, 40.0, math.nan, 60.0, 80.0, 20.0, 60.0])
    r = scuffing_ratings(g, material, oil, pinion_torque_nm=torque, pinion_speed_rpm=speed, oil_temp_c=temp)
    rated = [0, 2, 4, 5, 6]
    assert np.isnan(r.safety[[1, 3, 7]]).all() and np.isnan(r.risk_index[[1, 3, 7]]).all()
    for i in rated:
        one = scuffing_rating(g, material, oil, pinion_torque_nm=torque[i], pinion_speed_rpm=speed[i], oil_temp_c=temp[i])
        assert r.safety[i] == pytest.approx(one.safety, rel=1e-12)
        assert r.contact_temp_max_c[i] == pytest.approx(one.contact_temp_max_c, rel=1e-12)
        assert r.flash_max_k[i] == pytest.approx(one.flash_max_k, rel=1e-12)
        assert RISK_LEVELS[int(r.risk_index[i])] == risk_level(one.safety)
    assert {RISK_LEVELS[int(r.risk_index[i])] for i in rated} == set(RISK_LEVELS)  # the points span the levels
    # the boundaries themselves: S_B exactly 1, 1.5, 2 belong to the level above, as risk_level says
    from twin.scuffing import ScuffingRatings

    s = np.array([0.999, 1.0, 1.499, 1.5, 1.999, 2.0, math.inf, math.nan])
    idx = ScuffingRatings(s, s, s, s).risk_index
    assert [RISK_LEVELS[int(k)] for k in idx[:-1]] == [risk_level(float(v)) for v in s[:-1]]
    assert math.isnan(idx[-1])


def test_flash_temperature_along_the_path_matches_a_hand_computation():
    """Paper b's pair at 100 N*m, 1200 rpm: the flash temperature at the end of contact (the
    pinion's tip, E), computed step by step from the drawing (research notes §2.3 radii)."""
    cfg = load_config(RIG)
    drawing, material, _, _ = cfg.twin_parts()
    g = drawing.bevel_geometry()
    r = scuffing_rating(g, material, Lubricant(fzg_load_stage=8), pinion_torque_nm=100, pinion_speed_rpm=1200, oil_temp_c=80)
    # hand computation: r_m1 = 30.94, r_m2 = 52.21 mm, m_mn = 3.349 mm; delta_1 = atan(16/27)
    d1 = math.atan(16 / 27)
    rv1, rv2 = 30.94e-3 / math.cos(d1), 52.21e-3 / math.sin(d1)  # cos(delta_2) = sin(delta_1)
    mn = 3.349e-3
    at = math.atan(math.tan(math.radians(20)) / math.cos(math.radians(30)))
    bb = math.asin(math.sin(math.radians(30)) * math.cos(math.radians(20)))
    rb1, rb2 = rv1 * math.cos(at), rv2 * math.cos(at)
    t1t2 = (rv1 + rv2) * math.sin(at)
    rho1 = math.sqrt((rv1 + mn) ** 2 - rb1**2)  # at E: the pinion's tip circle
    rho2 = t1t2 - rho1
    v_t = 2 * math.pi * 1200 / 60 * 30.94e-3
    v1, v2 = v_t / rv1 * rho1, v_t / rv2 * rho2
    red = rho1 * rho2 / (rho1 + rho2) / math.cos(bb)
    eps_a, eps_b = g.transverse_contact_ratio, g.face_contact_ratio
    x_gamma = (1 - eps_b) * (1 / 3) + eps_b / eps_a  # E: the spur sharing's 1/3 blended with the helical 1/eps_a
    w_bt = 100 / 30.94e-3 / (0.85 * 12e-3)
    w_n = x_gamma * w_bt / (math.cos(at) * math.cos(bb))
    e_r = 204e9 / (1 - 0.29**2)
    b_h = math.sqrt(8 * w_n * red / (math.pi * e_r))
    rho_c = rv1 * math.sin(at) * rv2 * math.sin(at) / t1t2 / math.cos(bb)
    mu = 0.060 * ((w_bt * 1e-3) / (2 * v_t * math.sin(at) * rho_c * 1e3)) ** 0.2
    b_m = math.sqrt(29 * 7880 * 465)
    theta_e = 1.11 * mu * w_n * abs(math.sqrt(v1) - math.sqrt(v2)) / (b_m * math.sqrt(2 * b_h))
    assert r.friction == pytest.approx(mu, rel=0.01)
    assert r.flash_k[-1] == pytest.approx(theta_e, rel=0.01)
    # the flash temperature vanishes at the pitch point (rho_1 = r_v1 sin alpha_vt) and S_B follows its definition
    y_c = rv1 * math.sin(at) - (t1t2 - math.sqrt((rv2 + mn) ** 2 - rb2**2))
    assert r.flash_k[np.argmin(np.abs(r.path_m - y_c))] < 0.1 * r.flash_max_k
    bulk = 80 + 0.47 * 1.2 * float(np.mean(r.flash_k))
    assert r.bulk_temp_c == pytest.approx(bulk) and r.contact_temp_max_c == pytest.approx(bulk + r.flash_max_k)
    assert r.safety == pytest.approx((224 - 80) / (r.contact_temp_max_c - 80))


def test_the_safety_falls_with_load_and_with_oil_temperature():
    cfg = load_config(RIG)
    drawing, material, _, _ = cfg.twin_parts()
    g, oil = drawing.bevel_geometry(), Lubricant(fzg_load_stage=8)
    by_load = [
        scuffing_rating(g, material, oil, pinion_torque_nm=t, pinion_speed_rpm=1200, oil_temp_c=60).safety for t in (20, 60, 100)
    ]
    by_oil = [
        scuffing_rating(g, material, oil, pinion_torque_nm=60, pinion_speed_rpm=1200, oil_temp_c=t).safety for t in (40, 80, 120)
    ]
    assert by_load[0] > by_load[1] > by_load[2] and by_oil[0] > by_oil[1] > by_oil[2]


@pytest.fixture(scope="module")
def low_stage_rig(tmp_path_factory):
    """The rig with an oil of FZG load stage 6 (theta_S = 161 degC) and an S_B alarm, and two 40 s
    runs at 1200 rpm with the oil heating 60 -> 110 degC: at 100 N*m and at 20 N*m."""
    folder = tmp_path_factory.mktemp("scuffing")
    text = RIG.read_text().replace("fzg_load_stage = 8", "fzg_load_stage = 6")
    text += '\n[alarms.scuffing]\ntwin = "s_b"\nalert_low = 1.5\ndanger_low = 1.0\n'
    cfg_path = folder / "rig-fzg6.toml"
    cfg_path.write_text(text)
    cfg = load_config(cfg_path)
    logs = {}
    for torque in (100.0, 20.0):
        spec = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=torque, oil_temp_c=(60.0, 110.0), duration_s=40.0)
        logs[torque] = folder / f"run-{torque:g}.mcap"
        simulate_to_log(cfg, spec, logs[torque], model="twin")
    return cfg_path, cfg, logs


def test_a_run_past_the_scuffing_limit_is_flagged_within_one_window_of_the_crossing(low_stage_rig, tmp_path, capsys):
    cfg_path, cfg, logs = low_stage_rig
    assert (
        main(["analyze", str(logs[100.0]), "--gearbox", str(cfg_path), "--out", str(tmp_path / "o"), "--json", "--no-report"])
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    # the crossing from the run's own inputs: the oil ramps linearly 60 -> 110 degC over 40 s, and S_B
    # at 100 N*m, 1200 rpm falls below 1 where theta_oil passes theta_S - (theta_B - theta_oil)
    drawing, material, _, _ = cfg.twin_parts()
    g = drawing.bevel_geometry()
    ts = np.linspace(0.0, 40.0, 4001)
    s_b = np.array([scuffing_rating(g, material, cfg.oil, pinion_torque_nm=100.0, pinion_speed_rpm=1200.0,
                                    oil_temp_c=60.0 + 50.0 * t / 40.0).safety for t in ts[::40]])  # fmt: skip
    t_cross = float(np.interp(1.0, s_b[::-1], ts[::40][::-1]))
    assert 5.0 < t_cross < 35.0
    import pandas as pd

    df = pd.read_parquet(tmp_path / "o" / "features.parquet")
    end_s = (df["end_ns"].to_numpy() - RUN_EPOCH_NS) / 1e9
    flagged = end_s[df["twin.risk_level"].to_numpy() == 3]
    assert len(flagged) and 0.0 <= flagged.min() - t_cross <= cfg.analysis.window_s
    sc = summary["scuffing"]
    assert sc["rated"] and sc["min_safety"] < 1.0 and sc["windows_by_risk"]["critical"] > 0
    # the S_B rule: alert below 1.5, then danger below 1.0 (ISA-18.2: one raise per level)
    raised = [(e["severity"], e["kind"]) for e in summary["alarms"]["events"] if e["alarm"] == "scuffing"]
    assert ("alert", "raise") in raised and ("danger", "escalate") in raised


def test_a_healthy_run_at_the_same_speed_is_never_flagged(low_stage_rig, tmp_path, capsys):
    cfg_path, _, logs = low_stage_rig
    assert (
        main(["analyze", str(logs[20.0]), "--gearbox", str(cfg_path), "--out", str(tmp_path / "o"), "--json", "--no-report"]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    sc = summary["scuffing"]
    assert sc["rated"] and sc["windows_by_risk"]["critical"] == 0 and sc["windows_by_risk"]["high"] == 0
    assert sc["min_safety"] > 2.0
    assert not [e for e in summary["alarms"]["events"] if e["alarm"] == "scuffing"]
