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
    g, oil = drawing.bevel_geometry(), Lubricant(fzg_load_stage=8)  # theta_S 224 degC: every level is reached
    torque = np.array([20.0, 0.0, 100.0, 60.0, 60.0, 100.0, 100.0, -5.0])
    speed = np.array([800.0, 1200.0, 1200.0, 400.0, 1200.0, 1200.0, 1200.0, 1200.0])
    temp = np.array([40.0, 60.0, 40.0, math.nan, 60.0, 80.0, 20.0, 60.0])
    bulk = np.array([50.0, math.nan, math.nan, 70.0, math.nan, math.nan, 30.0, math.nan])  # measured in 0, 6
    kw = {"factors": cfg.rating, "pitch_deviation_um": drawing.single_pitch_deviation_um}
    r = scuffing_ratings(
        g, material, oil, pinion_torque_nm=torque, pinion_speed_rpm=speed, oil_temp_c=temp, bulk_temp_c=bulk, **kw
    )
    rated = [0, 2, 4, 5, 6]
    assert np.isnan(r.safety[[1, 3, 7]]).all() and np.isnan(r.risk_index[[1, 3, 7]]).all()
    assert r.bulk_temp_c[0] == 50.0 and r.bulk_temp_c[6] == 30.0  # a measured bulk temperature is taken as it is
    for i in rated:
        one = scuffing_rating(g, material, oil, pinion_torque_nm=torque[i], pinion_speed_rpm=speed[i], oil_temp_c=temp[i],
                              bulk_temp_c=bulk[i], **kw)  # fmt: skip
        assert r.safety[i] == pytest.approx(one.safety, rel=1e-12)
        assert r.load_factor[i] == pytest.approx(one.load_factor, rel=1e-12)
        assert r.contact_temp_max_c[i] == pytest.approx(one.contact_temp_max_c, rel=1e-12)
        assert r.flash_max_k[i] == pytest.approx(one.flash_max_k, rel=1e-12)
        assert RISK_LEVELS[int(r.risk_index[i])] == risk_level(one.safety)
    assert {RISK_LEVELS[int(r.risk_index[i])] for i in rated} == set(RISK_LEVELS)  # the points span the levels
    # the boundaries themselves: S_B exactly 1, 1.5, 2 belong to the level above, as risk_level says
    from twin.scuffing import ScuffingRatings

    s = np.array([0.999, 1.0, 1.499, 1.5, 1.999, 2.0, math.inf, math.nan])
    idx = ScuffingRatings(s, s, s, s, s, s).risk_index
    assert [RISK_LEVELS[int(k)] for k in idx[:-1]] == [risk_level(float(v)) for v in s[:-1]]
    assert math.isnan(idx[-1])


def test_blok_flash_temperature_equals_the_heat_conduction_of_a_moving_hertzian_band():
    """An independent truth for Blok's formula: the surface temperature of two semi-infinite bodies
    sliding through a band of frictional heat, computed by numerical integration of 1-D conduction
    normal to the surface (the high-Peclet limit of Jaeger's moving heat source, J. C. Jaeger, Proc.
    R. Soc. NSW 76, 1942): a body moving at v under a flux q(xi) has T(x) = 1 / (B_M sqrt(pi v))
    * integral q(xi) / sqrt(x - xi) dxi. The flux mu p(x) |v1 - v2| with Hertz's semi-elliptic
    pressure p = 2 w / (pi b) sqrt(1 - x^2 / b^2), partitioned so both bodies reach the same maximum
    (Blok's postulate). The formula's 1.11 is that integral's constant, rounded."""
    from scipy.integrate import quad

    mu, w, b = 0.05, 5e5, 3e-4  # research notes §5.1's case: N/m, m
    b_m = math.sqrt(45 * 7850 * 460)
    for v1, v2 in ((10.0, 5.0), (3.0, 12.0), (20.0, 19.0)):
        q0 = mu * abs(v1 - v2) * 2 * w / (math.pi * b)  # the peak flux, W/m^2
        share = math.sqrt(v1) / (math.sqrt(v1) + math.sqrt(v2))  # equal maxima: share / sqrt(v1) = (1 - share) / sqrt(v2)

        def surface(x: float, v: float, part: float, q0: float = q0) -> float:  # s = sqrt(x - xi) removes the 1/sqrt
            val, _ = quad(
                lambda s: part * q0 * math.sqrt(max(1 - ((x - s * s) / b) ** 2, 0.0)) * 2.0, 0.0, math.sqrt(x + b), limit=200
            )
            return val / (b_m * math.sqrt(math.pi * v))

        xs = np.linspace(-b, b, 401)
        t1 = max(surface(x, v1, share) for x in xs)
        t2 = max(surface(x, v2, 1 - share) for x in xs)
        assert t1 == pytest.approx(t2, rel=1e-9)
        blok = blok_flash_temperature_k(friction=mu, line_load_n_m=w, half_width_m=b, speed_1_m_s=v1, speed_2_m_s=v2,
                                        thermal_coeff=b_m)  # fmt: skip
        assert blok == pytest.approx(t1, rel=0.005)


def test_the_rating_along_the_path_follows_hertz_blok_and_the_friction_law():
    """Paper b's pair: what the rating along the path must obey, from physics the rating's code does
    not restate. The flash temperature vanishes where the flanks roll without sliding, the pitch
    point, which the virtual radii alone place (rho_1 / rho_2 = r_v1 / r_v2); Hertz's half-width
    grows as sqrt(w) and Blok's theta as mu w / sqrt(b_H), and ISO/TR 13989-1's friction as
    (w / v)^0.2, so theta_fl,max / ((K w)^0.95 v^0.3) is one constant over loads, speeds and the
    load factors of each point."""
    cfg = load_config(RIG)
    drawing, material, _, _ = cfg.twin_parts()
    g = drawing.bevel_geometry()
    oil = Lubricant(fzg_load_stage=8)
    kw = {"factors": cfg.rating, "pitch_deviation_um": drawing.single_pitch_deviation_um}
    r = scuffing_rating(g, material, oil, pinion_torque_nm=100, pinion_speed_rpm=1200, oil_temp_c=80, points=401, **kw)
    rv1, rv2 = g.virtual_radii_m
    at = g.transverse_pressure_angle_rad
    rb2, ra2 = rv2 * math.cos(at), g.virtual_tip_radii_m[1]
    y_c = rv1 * math.sin(at) - ((rv1 + rv2) * math.sin(at) - math.sqrt(ra2**2 - rb2**2))  # C from A
    k_c = int(np.argmin(r.flash_k))
    assert r.flash_k[k_c] < 0.01 * r.flash_max_k and abs(r.path_m[k_c] - y_c) <= (r.path_m[1] - r.path_m[0])
    ratios = []
    for torque, speed in ((20.0, 400.0), (60.0, 800.0), (100.0, 1200.0), (100.0, 300.0), (40.0, 1500.0)):
        p = scuffing_rating(g, material, oil, pinion_torque_nm=torque, pinion_speed_rpm=speed, oil_temp_c=60, **kw)
        ratios.append(p.flash_max_k / ((p.load_factor * torque) ** 0.95 * speed**0.3))
    assert np.ptp(ratios) / np.mean(ratios) < 1e-9
    # the bulk temperature estimate and S_B as ISO/TR 13989-1 defines them (research notes §5.2)
    assert r.bulk_temp_c == pytest.approx(80 + 0.47 * 1.2 * float(np.mean(r.flash_k)), rel=1e-3)
    assert r.safety == pytest.approx((224 - 80) / (r.contact_temp_max_c - 80))


def test_the_load_factors_of_a_spiral_bevel_pair():
    """ISO 10300-1: K_Hbeta-be of Table 4 (1.00 with the pattern checked on each set under full load;
    1.10 and 1.25 under a light test load for one or neither member straddle-mounted, AGMA 2003's K_mb
    values too), K_Bbeta = 1.5 K_Hbeta-be (Eq. 28); K_v of Method B at 1200 rpm and 100 N m on paper
    b's pair is subcritical and small, and K_Balpha >= 1. With them the rig at 1200 rpm, 100 N m, oil
    80 degC (body 82 degC) is 'high' (S_B 1.0-1.5), where the rating without load factors gave 1.57,
    'elevated' (issue 31's review)."""
    from twin.scuffing import LoadFactors
    from twin.stiffness import iso10300_dynamic_factor

    assert LoadFactors(mounting="one", contact_pattern="each_set_full_load").face == pytest.approx(1.5)
    assert LoadFactors(mounting="one", contact_pattern="each_set_light_load").mounting_factor == pytest.approx(1.10)
    assert LoadFactors(mounting="neither", contact_pattern="each_set_light_load").mounting_factor == pytest.approx(1.25)
    assert LoadFactors().face == pytest.approx(2.25)  # the default: the standard's worst case
    cfg = load_config(RIG)
    drawing, material, _, _ = cfg.twin_parts()
    g = drawing.bevel_geometry()
    r = scuffing_rating(g, material, cfg.oil, pinion_torque_nm=100, pinion_speed_rpm=1200, oil_temp_c=80, bulk_temp_c=82,
                        factors=cfg.rating, pitch_deviation_um=drawing.single_pitch_deviation_um)  # fmt: skip
    kv = iso10300_dynamic_factor(g, pinion_torque_nm=100, pinion_speed_rpm=1200, single_pitch_deviation_um=10,
                                 density_kg_m3=material.density_kg_m3)  # fmt: skip
    assert r.k_v == pytest.approx(kv.kv, rel=1e-12) and kv.sector == "subcritical" and 1.0 < r.k_v < 1.1
    assert 1.0 <= r.k_b_alpha < 1.2
    assert r.load_factor == pytest.approx(1.0 * r.k_v * 1.5 * r.k_b_alpha)
    assert r.risk == "high" and 1.0 < r.safety < 1.5
    with pytest.raises(Exception, match="application factor"):
        LoadFactors(application=0.8)


def test_the_bulk_temperature_estimate_is_the_ratings_own():
    """The twin's thermal path takes the rating's bulk-temperature estimate where no sensor measures
    the body (twin.scuffing.bulk_temperatures): the same theta_M the rating computes, at every load,
    and the oil's temperature where a window has no load."""
    from twin.scuffing import bulk_temperatures

    cfg = load_config(RIG)
    drawing, material, _, _ = cfg.twin_parts()
    g = drawing.bevel_geometry()
    torque, speed = np.array([20.0, 60.0, 100.0, 0.0]), np.array([1200.0, 800.0, 1200.0, 1200.0])
    oil = np.array([40.0, 60.0, 80.0, 70.0])
    kw = {"factors": cfg.rating, "pitch_deviation_um": drawing.single_pitch_deviation_um}
    rated = scuffing_ratings(g, material, cfg.oil, pinion_torque_nm=torque, pinion_speed_rpm=speed, oil_temp_c=oil, **kw)
    got = bulk_temperatures(g, material, pinion_torque_nm=torque, pinion_speed_rpm=speed, oil_temp_c=oil, **kw)
    np.testing.assert_allclose(got[:3], rated.bulk_temp_c[:3], rtol=1e-12)
    assert got[3] == 70.0 and np.all(got[:3] > oil[:3])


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
    """The rig with an oil of FZG load stage 6 (theta_S = 161 degC) and its shipped S_B rule, and two
    40 s runs at 1200 rpm: at 60 N*m with the oil heating 60 -> 110 degC, at 20 N*m 60 -> 80 degC."""
    folder = tmp_path_factory.mktemp("scuffing")
    text = RIG.read_text().replace("fzg_load_stage = 8", "fzg_load_stage = 6")
    cfg_path = folder / "rig-fzg6.toml"
    cfg_path.write_text(text)
    cfg = load_config(cfg_path)
    logs, specs = {}, {}
    for torque, oil in ((60.0, (60.0, 110.0)), (20.0, (60.0, 80.0))):
        specs[torque] = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=torque, oil_temp_c=oil, duration_s=40.0)
        logs[torque] = folder / f"run-{torque:g}.mcap"
        simulate_to_log(cfg, specs[torque], logs[torque], model="twin")
    return cfg_path, cfg, logs, specs


def test_a_run_past_the_scuffing_limit_is_flagged_within_one_window_of_the_crossing(low_stage_rig, tmp_path, capsys):
    """The truth is the simulator's, not the rating's: the log's tooth-body temperature follows the
    oil ramp lagged (twin.rig.body_temperature_c, what the rig simulator wrote), the rig measures it,
    and S_B < 1 exactly where theta_body + theta_fl,max > theta_S; at a fixed load and speed the flash
    temperature is one number (its physics checked above), so the crossing is where the simulator's
    body temperature passes theta_S - theta_fl,max = 161 - 78.8 degC."""
    from twin.rig import body_temperature_c

    cfg_path, cfg, logs, specs = low_stage_rig
    assert (
        main(["analyze", str(logs[60.0]), "--gearbox", str(cfg_path), "--out", str(tmp_path / "o"), "--json", "--no-report"]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    drawing, material, _, _ = cfg.twin_parts()
    flash = scuffing_rating(drawing.bevel_geometry(), material, cfg.oil, pinion_torque_nm=60.0, pinion_speed_rpm=1200.0,
                            oil_temp_c=80.0, factors=cfg.rating, bulk_temp_c=82.0).flash_max_k  # fmt: skip
    ts = np.linspace(0.0, 40.0, 40001)
    body = body_temperature_c(specs[60.0], ts)
    t_cross = float(ts[np.argmax(body + flash > cfg.oil.scuffing_temp_c)])
    assert 10.0 < t_cross < 35.0
    import pandas as pd

    df = pd.read_parquet(tmp_path / "o" / "features.parquet")
    end_s = (df["end_ns"].to_numpy() - RUN_EPOCH_NS) / 1e9
    centre_s = end_s - cfg.analysis.window_s / 2  # a window rates its means: its centre's body temperature
    flagged = centre_s[df["twin.risk_level"].to_numpy() == 3]
    # the body sensor's 0.1 K jitter on a 1.25 K/s ramp moves the crossing by < 0.1 s
    assert len(flagged) and -0.1 <= flagged.min() - t_cross <= cfg.analysis.window_s
    assert (df["twin.risk_level"].to_numpy()[centre_s >= flagged.min()] == 3).all()  # critical from there on
    sc = summary["scuffing"]
    assert sc["rated"] and sc["min_safety"] < 1.0 and sc["windows_by_risk"]["critical"] > 0
    # the shipped S_B rule: alert below 1.5, then danger below 1.0 (ISA-18.2: one raise per level)
    raised = [(e["severity"], e["kind"]) for e in summary["alarms"]["events"] if e["alarm"] == "scuffing"]
    assert ("alert", "raise") in raised and ("danger", "escalate") in raised


def test_a_healthy_run_at_the_same_speed_is_never_flagged(low_stage_rig, tmp_path, capsys):
    cfg_path, _, logs, _ = low_stage_rig
    assert (
        main(["analyze", str(logs[20.0]), "--gearbox", str(cfg_path), "--out", str(tmp_path / "o"), "--json", "--no-report"]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    sc = summary["scuffing"]
    assert sc["rated"] and sc["windows_by_risk"]["critical"] == 0 and sc["windows_by_risk"]["high"] == 0
    assert sc["min_safety"] > 2.0
    assert not [e for e in summary["alarms"]["events"] if e["alarm"] == "scuffing"]


def test_an_uncalibrated_twin_never_raises_the_scuffing_risk(tmp_path, capsys):
    """Issue 31: the demo's healthy run (1200 rpm, 20 N*m, oil 40 -> 80 degC) simulated with the
    thermal coefficient E_t 0.10 and analyzed with the shipped 0.04 -- the normal first day on a
    rig, before `twin calibrate`. The twin reads the mismatch as a stiffness deviation well beyond
    2 sigma (the review measured -18.7 %), and the risk level once took it as a scuffing precursor
    ("high" in 64 windows at S_B >= 7.29). Here the risk is S_B's alone: low wherever S_B >= 2."""
    overlay = tmp_path / "truth.toml"
    overlay.write_text("[thermal]\ne_t = 0.10\n")
    truth = load_config(RIG, [overlay])
    spec = rig_run_spec(truth, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(40.0, 80.0), duration_s=40.0)
    log = tmp_path / "healthy-et010.mcap"
    simulate_to_log(truth, spec, log, model="twin")
    assert main(["analyze", str(log), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o"), "--json", "--no-report"]) == 0
    summary = json.loads(capsys.readouterr().out)
    import pandas as pd

    df = pd.read_parquet(tmp_path / "o" / "features.parquet")
    d, sd = df["twin.stiffness_dev_rel"].to_numpy(), df["twin.stiffness_dev_sd"].to_numpy()
    misread = (d < -0.10) & (d + 2 * sd < 0)  # what the old rule lifted to "high"
    assert misread.sum() >= 20
    s_b, risk = df["twin.s_b"].to_numpy(), df["twin.risk_level"].to_numpy()
    assert (s_b[misread] >= 2.0).all()
    assert (risk[s_b >= 2.0] == 0).all() and summary["scuffing"]["windows_by_risk"]["low"] == len(df)
    assert set(summary["scuffing"]["reasons"]) == {"low"}
    assert not [e for e in summary["alarms"]["events"] if e["alarm"] == "scuffing"]
