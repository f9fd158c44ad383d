"""Bevel geometry against the research notes' computed values (research/physics-formulas.md §2-3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin import BevelGeometry, example_scuffing_rig, line_of_action

# research notes section 2.2 table: (alpha_n, beta_m, delta_1, s) -> (n_t, n_a, n_r)
CASES = [
    ((20.0, 35.0, 17.05, +1), (0.7698, 0.6156, 0.1690)),
    ((20.0, 35.0, 17.05, -1), (0.7698, -0.4150, 0.4850)),
    ((20.0, 30.0, math.degrees(math.atan(16 / 27)), +1), (0.8138, 0.5786, 0.0547)),
    ((20.0, 30.0, math.degrees(math.atan(16 / 27)), -1), (0.8138, -0.2298, 0.5338)),
]


@pytest.mark.parametrize("args,expected", CASES)
def test_line_of_action_matches_research_notes(args, expected):
    a, b, d, s = args
    n = line_of_action(math.radians(a), math.radians(b), math.radians(d), s)
    np.testing.assert_allclose(n, expected, atol=1e-4)
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)


def test_line_of_action_limits():
    a = math.radians(20)
    # straight bevel (beta = 0): no hand dependence, n = (cos a, sin a sin d, sin a cos d)
    d = math.radians(30)
    for s in (-1, 1):
        np.testing.assert_allclose(
            line_of_action(a, 0.0, d, s), [math.cos(a), math.sin(a) * math.sin(d), math.sin(a) * math.cos(d)]
        )
    # helical limit (delta -> 0): n_r = sin a, n_a = +-cos a sin b
    b = math.radians(30)
    n = line_of_action(a, b, 0.0, +1)
    assert n[2] == pytest.approx(math.sin(a)) and n[1] == pytest.approx(math.cos(a) * math.sin(b))
    # force ratio of paper a: F_n / F_t = 1 / (cos a cos b) = 1.299 (research notes section 2.2)
    assert 1 / line_of_action(a, math.radians(35), math.radians(17.05), 1)[0] == pytest.approx(1.299, abs=5e-4)


def test_scuffing_rig_geometry():
    # research notes section 2.3: R_e = 66.69, R_m = 60.69, r_m1 = 30.94, r_m2 = 52.21 mm, m_mn = 3.349 mm;
    # section 3.1: z_v = 18.60 / 52.96, beta_vb = 28.02 deg, z_vn = 27.56 / 78.48
    g = example_scuffing_rig()
    assert g.outer_cone_distance_m * 1e3 == pytest.approx(66.69, abs=0.01)
    assert g.mean_cone_distance_m * 1e3 == pytest.approx(60.69, abs=0.01)
    r1, r2 = g.mean_pitch_radii_m
    assert (r1 * 1e3, r2 * 1e3) == (pytest.approx(30.94, abs=0.01), pytest.approx(52.21, abs=0.01))
    assert g.mean_normal_module_m * 1e3 == pytest.approx(3.349, abs=0.001)
    zv1, zv2 = g.virtual_teeth
    assert (zv1, zv2) == (pytest.approx(18.60, abs=0.01), pytest.approx(52.96, abs=0.01))
    assert math.degrees(g.virtual_base_helix_rad) == pytest.approx(28.02, abs=0.01)
    zn1, zn2 = g.virtual_normal_teeth
    assert (zn1, zn2) == (pytest.approx(27.56, abs=0.01), pytest.approx(78.48, abs=0.02))


def test_helicopter_geometry():
    # research notes section 2.3: R_e = 127.48 mm; with b = 38 mm r_m1 = 31.80, r_m2 = 103.71 mm
    g = BevelGeometry.from_values(
        pinion_teeth=23,
        gear_teeth=75,
        module_mm=3.25,
        face_width_mm=38.0,
        normal_pressure_angle_deg=20.0,
        mean_spiral_angle_deg=35.0,
        pitch_cone_pinion_deg=17.05,
    )
    assert g.outer_cone_distance_m * 1e3 == pytest.approx(127.48, abs=0.01)
    r1, r2 = g.mean_pitch_radii_m
    assert (r1 * 1e3, r2 * 1e3) == (pytest.approx(31.80, abs=0.01), pytest.approx(103.71, abs=0.01))


def test_bad_values():
    with pytest.raises(ValueError, match="module_mm"):
        BevelGeometry.from_values(
            pinion_teeth=16, gear_teeth=27, module_mm=0, face_width_mm=12, normal_pressure_angle_deg=20, mean_spiral_angle_deg=30
        )
    with pytest.raises(ValueError, match="sign"):
        line_of_action(0.3, 0.5, 0.5, 0)
