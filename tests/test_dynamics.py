"""The 8-DOF model's matrices and modes, and the ISO mesh stiffness, against closed forms and the
research notes' computed values (research-notes §2.3, §3.1, §4.1-4.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.dynamics import EightDof
from twin.geometry import BevelGeometry, example_scuffing_rig
from twin.stiffness import iso6336_single_stiffness, iso10300_resonance_rpm, iso10300_stiffness


def _heli() -> BevelGeometry:
    # paper a, Table 1 (face width 38 mm = 0.3 R_e, as the shipped config explains)
    return BevelGeometry.from_values(
        pinion_teeth=23,
        gear_teeth=75,
        module_mm=3.25,
        face_width_mm=38.0,
        normal_pressure_angle_deg=20.0,
        mean_spiral_angle_deg=35.0,
        pitch_cone_pinion_deg=17.05,
    )


def test_iso_stiffness_reproduces_the_research_notes():
    rig = example_scuffing_rig()
    # research notes §3.1, paper b: z_vn 27.56 / 78.48, c' = 12.03 N/(mm um), c' b = 1.44e8 N/m
    zn1, zn2 = rig.virtual_normal_teeth
    assert (zn1, zn2) == pytest.approx((27.56, 78.48), abs=0.01)
    c = iso6336_single_stiffness(rig)
    assert c == pytest.approx(12.03, abs=0.01)
    assert c * 12.0 * 1e6 == pytest.approx(1.44e8, rel=0.005)
    # ISO 10300 Method B defaults, b_eff = 0.85 b: c_gamma = 20 -> 2.04e8 N/m, c' = 14 -> 1.43e8 N/m
    s = iso10300_stiffness(rig)
    assert s.mesh_stiffness_n_m == pytest.approx(2.04e8, rel=1e-9)
    assert s.single_stiffness_n_m == pytest.approx(1.428e8, rel=1e-9)
    # resonance speeds (ISO 10300 Eq. 14, solid discs, rho 7.86e-6 kg/mm^3): 26,800 and 16,330 rpm
    assert iso10300_resonance_rpm(rig) == pytest.approx(26_800, rel=0.002)
    heli = _heli()
    assert iso10300_resonance_rpm(heli) == pytest.approx(16_330, rel=0.002)
    assert iso6336_single_stiffness(heli) == pytest.approx(12.4, abs=0.05)
    assert iso10300_stiffness(heli).mesh_stiffness_n_m == pytest.approx(6.5e8, rel=0.01)
    # a light load scales C_F below 100 N/mm: 10 N*m on the rig pinion is 10 / 0.03094 / 10.2 = 31.7 N/mm
    light = iso10300_stiffness(rig, torque_nm=10.0)
    assert light.c_gamma_n_mm_um == pytest.approx(20 * 10 / 0.030943 / 10.2 / 100, rel=1e-3)


def _model(kb: float = 3e8, **kw) -> EightDof:
    args = dict(
        geometry=example_scuffing_rig(),
        pinion_mass_kg=1.0,
        gear_mass_kg=2.0,
        pinion_inertia_kg_m2=2e-4,
        gear_inertia_kg_m2=1.5e-3,
        bearing_stiffness_n_m=kb,
        mesh_stiffness_n_m=2.04e8,
    )
    args.update(kw)
    return EightDof(**args)


def test_free_system_has_exactly_one_zero_mode_and_real_nonnegative_eigenvalues():
    md = _model().modes()
    assert np.all(np.isreal(md.eigenvalues)) and np.all(md.eigenvalues >= 0)
    assert int(np.count_nonzero(md.eigenvalues == 0.0)) == 1
    # the zero mode is the rigid kinematic rotation theta_g = -(z1/z2) theta_p, no translation
    zero = md.shapes[:, 0]
    assert np.allclose(zero[[0, 1, 2, 4, 5, 6]], 0.0, atol=1e-9 * np.max(np.abs(zero)))
    assert zero[7] / zero[3] == pytest.approx(-16 / 27, rel=1e-9)


def test_rigid_bearings_collapse_to_the_torsional_two_dof():
    m = _model(kb=1e16)
    # f = sqrt(k_m / m_e) / 2 pi with m_e = J1 J2 / (J1 lambda_2^2 + J2 lambda_1^2) (research notes §3.1)
    lp, lg = m.rotation_radii_m
    me = 2e-4 * 1.5e-3 / (2e-4 * lg**2 + 1.5e-3 * lp**2)
    f = math.sqrt(2.04e8 / me) / (2 * math.pi)
    assert m.torsional_frequency_hz == pytest.approx(f, rel=1e-12)
    assert m.mesh_mode_hz() == pytest.approx(f, rel=1e-6)
    # the other finite modes are the bearing modes, far above
    md = m.modes()
    assert md.frequency_hz[1] == pytest.approx(f, rel=1e-6) and md.frequency_hz[2] > 50 * f


def test_line_of_action_and_mesh_vector():
    m = _model()
    n = m.normal
    assert float(np.linalg.norm(n)) == pytest.approx(1.0, abs=1e-15)
    # research notes §2.2 table, paper b: (0.8138, 0.5786, 0.0547) for s = +1
    assert n.tolist() == pytest.approx([0.8138, 0.5786, 0.0547], abs=1e-4)
    g = example_scuffing_rig()
    straight = BevelGeometry.from_values(
        pinion_teeth=16,
        gear_teeth=27,
        module_mm=4.25,
        face_width_mm=12.0,
        normal_pressure_angle_deg=20.0,
        mean_spiral_angle_deg=0.0,
    )
    a, d = g.normal_pressure_angle_rad, g.pitch_cone_pinion_rad
    # beta = 0: the straight-bevel force ratios W_a/W_t = tan a sin d, W_r/W_t = tan a cos d (§2.1)
    ns = straight.line_of_action(1)
    assert (ns[1] / ns[0], ns[2] / ns[0]) == pytest.approx((math.tan(a) * math.sin(d), math.tan(a) * math.cos(d)), rel=1e-12)
    # delta -> 0: the helical limit n_r = sin a, n_a = s cos a sin b (research notes §2.2)
    from twin.geometry import line_of_action

    b = g.mean_spiral_angle_rad
    helical = line_of_action(a, b, 1e-12, 1)
    assert (helical[2], helical[1]) == pytest.approx((math.sin(a), math.cos(a) * math.sin(b)), abs=1e-11)
    # symmetric positive semi-definite mesh matrix of rank one
    km = m.mesh_stiffness_matrix()
    assert np.allclose(km, km.T) and np.linalg.matrix_rank(km) == 1


def test_mesh_mode_falls_with_mesh_stiffness():
    # thermal softening (paper b) lowers the mesh mode: f ~ sqrt(k) in the torsional limit
    soft = _model(kb=1e16, mesh_stiffness_n_m=2.04e8 * 0.98)
    assert soft.mesh_mode_hz() / _model(kb=1e16).mesh_mode_hz() == pytest.approx(math.sqrt(0.98), rel=1e-6)
    # softer bearings lower every eigenvalue, index by index (Courant-Fischer: K_soft <= K_rigid); the
    # mesh-dominated mode itself may move up, repelled by bearing modes below it
    soft_w, rigid_w = _model().modes().eigenvalues, _model(kb=1e16).modes().eigenvalues
    assert np.all(soft_w <= rigid_w * (1 + 1e-12))
    fractions = _model().mesh_energy_fractions()
    assert fractions.max() > 0.9 and fractions[0] == 0.0


def test_twin_modes_command(tmp_path, capsys):
    import json

    from monitor.cli import main

    plot = tmp_path / "campbell.png"
    assert main(["twin", "modes", "--gearbox", "helicopter-stage1", "--json", "--plot", str(plot)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert plot.read_bytes()[:4] == b"\x89PNG"
    # ISO 10300-1 Method B by hand: the rated 300 N*m on the gear is 92 N*m on the pinion; F_mt = 92 /
    # r_m1 (31.8 mm) = 2893 N over b_eff = 0.85 x 38 = 32.3 mm is 89.6 N/mm < 100: C_F = 0.896,
    # c_gamma = 20 C_F = 17.9 N/(mm um), k = 17.9 x 32.3 mm = 5.79e8 N/m
    assert (report["gear_torque_nm"], report["pinion_torque_nm"]) == (300.0, pytest.approx(92.0))
    assert report["mesh_stiffness_n_m"] == pytest.approx(5.79e8, rel=2e-3)
    assert report["iso10300_resonance_rpm"] == pytest.approx(16_330, rel=0.01)  # research notes §3.1
    modes = report["modes"]
    assert modes[0]["frequency_hz"] == 0.0 and len(modes) == 8
    mesh = modes[report["mesh_mode"]]
    assert mesh["mesh_energy_fraction"] > 0.5  # a mode the mesh dominates (the largest share of all)
    # the critical speeds' values: critical_speeds_rpm's doctest (60 f / (h z1), arithmetic)


def test_mesh_sign_and_loaded_contact_ratio():
    from twin.geometry import loaded_contact_ratio, mesh_sign

    # every single swap of hand, rotation or flank flips the sign; two swaps restore it
    assert mesh_sign("left", "cw", "drive") == 1
    assert {mesh_sign("right", "cw"), mesh_sign("left", "ccw"), mesh_sign("left", "cw", "coast")} == {-1}
    assert mesh_sign("right", "ccw") == 1
    with pytest.raises(ValueError, match="hand left"):
        mesh_sign("up", "cw")
    # paper a §2: the extension of contact grows with the load
    rig = example_scuffing_rig()
    k1 = iso6336_single_stiffness(rig) * 12.0 * 1e6
    p_b = rig.transverse_base_pitch_m
    eps = rig.transverse_contact_ratio
    light, heavy = (loaded_contact_ratio(eps, f, k1, p_b) for f in (500.0, 5000.0))
    assert eps < light < heavy
