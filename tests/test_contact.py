"""The loaded tooth contact (twin.contact): the slice model against geometry it must reproduce, and
the compiled integrator with it against scipy's solve_ivp on the same equations.

Oracles: the load sharing of a spur pair
(one pair carries F / k1, two pairs F / (2 k1)), and a helical-type mesh with a whole face contact
ratio, whose total contact length is constant (ISO 6336-1's reason c_gamma has no mesh-frequency
ripple there)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twin.contact import ToothContact, contact_gaps


def _spur(**kw):
    base = {"profile_ratio": 1.6, "face_ratio": 0.0, "base_pitch_m": 0.01, "single_stiffness_n_m": 2e8}
    base |= {"approach_radius_m": 0.01, "recess_radius_m": 0.03, "slices": 1}
    return ToothContact(**(base | kw))


def test_compiled_gaps_equal_the_numpy_reference():
    rng = np.random.default_rng(5)
    for _ in range(20):
        tc = ToothContact(
            profile_ratio=1.0 + rng.random(), face_ratio=3 * rng.random(), base_pitch_m=0.005 + 0.01 * rng.random(),
            single_stiffness_n_m=1e8 + 1e9 * rng.random(), approach_radius_m=0.005 + 0.05 * rng.random(),
            recess_radius_m=0.005 + 0.05 * rng.random(), tip_relief_m=2e-5 * rng.random(),
            relief_fraction=0.5 * rng.random(), lead_crowning_m=2e-5 * rng.random(), slices=int(rng.integers(1, 40)),
            pitch_mismatch_m=2e-6 * rng.standard_normal(),
        )  # fmt: skip
        u = float(rng.uniform(-3, 3))
        k, g = tc.gaps(u)
        kc, gc = np.empty(tc.size), np.empty(tc.size)
        contact_gaps(u, tc.params(), kc, gc)
        assert np.allclose(k, kc, rtol=1e-15) and np.allclose(g, gc, rtol=1e-12, atol=1e-18)


def test_the_exact_stiffness_series_is_the_rectangles_transform_and_the_limit_of_the_samples():
    """ToothContact.stiffness_series against an analytic oracle: without relief, crowning or pitch
    error and under a vanishing load only the slice-pairs on the path of contact carry, so each
    slice (phase offset phi = eps_beta z) contributes a periodic rectangle of width eps_alpha, whose
    transform is k_s e^{-2 pi i h phi} (1 - e^{-2 pi i h eps_alpha}) / (2 pi i h) (c_0 = k_s
    eps_alpha). Under a real load (the helical type at 2 kN, extended contact engaged) the FFT of
    `loaded`'s samples converges to the series as 1/samples: 256, 2048 and 16384 samples miss it by
    8e-4, 1.3e-4 and 1.2e-5 of c_0 at worst over 40 harmonics."""
    tc = ToothContact(profile_ratio=1.37, face_ratio=1.21, base_pitch_m=0.0118, single_stiffness_n_m=1.4e9,
                      approach_radius_m=0.012, recess_radius_m=0.02, slices=24)  # fmt: skip
    h = np.arange(1, 41)
    k_s = tc.single_stiffness_n_m / tc.slices
    phi = tc.face_ratio * (np.arange(tc.slices) + 0.5) / tc.slices
    oracle = (
        k_s
        * np.exp(-2j * np.pi * np.outer(h, phi)).sum(axis=1)
        * (1 - np.exp(-2j * np.pi * h * tc.profile_ratio))
        / (2j * np.pi * h)
    )
    c = tc.stiffness_series(1e-6, 40)
    # the vanishing load still engages a sliver (~1e-7 of a pitch) of extended contact at each end
    assert c[0].real == pytest.approx(k_s * tc.slices * tc.profile_ratio, rel=1e-5)
    assert np.max(np.abs(c[1:] - oracle)) < 1e-6 * abs(c[0])
    loaded = dataclasses.replace(tc, tip_relief_m=1e-5, lead_crowning_m=5e-6)
    c = loaded.stiffness_series(2000.0, 40)
    errors = []
    for points in (256, 2048, 16384):
        _, stiffness, _ = loaded.loaded(2000.0, points=points)
        errors.append(float(np.max(np.abs(np.fft.rfft(stiffness)[:41] / points - c))))
    # measured 8.1e-4, 1.3e-4, 1.2e-5 of c_0: as 1/samples, the engagement's steps
    assert errors[0] > 4 * errors[1] > 16 * errors[2] and errors[2] < 3e-5 * abs(c[0])


def test_spur_load_sharing_one_pair_then_two():
    tc = _spur()
    f = 1000.0
    # eps 1.6: two pairs for u in [0, 0.6) (a second pair at s = u + 1 in [1, 1.6]), one for [0.6, 1)
    assert tc.deflection(f, 0.3) == pytest.approx(f / (2 * 2e8), rel=1e-12)
    assert tc.deflection(f, 0.8) == pytest.approx(f / 2e8, rel=1e-12)


def test_a_whole_face_contact_ratio_gives_a_constant_contact_length():
    # eps_b = 2 exactly: at every phase the slices hold eps_a pairs in total (to one slice in N)
    n = 400
    tc = _spur(face_ratio=2.0, slices=n)
    for u in np.linspace(0, 1, 7):
        _, g = tc.gaps(float(u))
        engaged = np.count_nonzero(g <= 0.0) / n
        assert engaged == pytest.approx(1.6, abs=1.0 / n)


def test_load_extends_the_contact_beyond_the_path():
    tc = _spur()
    k1 = 2e8
    light, heavy = 10.0, 20000.0  # N: 0.05 um and 100 um of deflection
    _, _, pairs_light = tc.loaded(light, points=2000)
    _, _, pairs_heavy = tc.loaded(heavy, points=2000)
    assert np.mean(pairs_light) == pytest.approx(1.6, abs=0.01)  # the theoretical contact ratio
    assert np.mean(pairs_heavy) > 1.6 + 0.05  # pairs engage early and leave late under load
    assert tc.deflection(heavy, 0.8) < heavy / k1  # the neighbour carries part of the load


def test_compiled_integrator_with_the_contact_matches_solve_ivp():
    from monitor.config import builtin_configs, load_config
    from twin.response import GearPairModel, reference_response, simulate

    c = load_config(builtin_configs()["helicopter-stage1"])
    lin, st = c.eight_dof(torque_nm=300 * 23 / 75)
    tc = ToothContact.of_pair(lin.geometry, st.single_stiffness_n_m, slices=24, tip_relief_m=10e-6, lead_crowning_m=10e-6)
    model = GearPairModel.with_contact(lin, tc, load_torque_nm=300.0, te_amplitude_m=2e-6)
    speed = 5000.0
    period = 60.0 / (23 * speed)
    r = simulate(model, speed_rpm=speed, duration_s=1.5 * period, steps_per_mesh=1024, record_every=16)
    _, dte = reference_response(
        model, speed_rpm=speed, duration_s=float(r.time_s[-1]), t_eval=r.time_s, rtol=1e-12, atol=1e-16, method="DOP853"
    )
    assert np.max(np.abs(dte - r.dte_m)) / np.max(np.abs(dte)) < 1e-6
    assert r.separated_steps == 0


def test_a_run_up_with_the_contact_matches_solve_ivp_at_its_start():
    """The stage-by-stage path (the gaps computed at each stage, not tabulated) on a short run-up."""
    from monitor.config import builtin_configs, load_config
    from twin.response import GearPairModel, simulate

    c = load_config(builtin_configs()["helicopter-stage1"])
    lin, st = c.eight_dof(torque_nm=300 * 23 / 75)
    tc = ToothContact.of_pair(lin.geometry, st.single_stiffness_n_m, slices=24, tip_relief_m=10e-6)
    model = GearPairModel.with_contact(lin, tc, load_torque_nm=300.0)
    speed = 3000.0
    period = 60.0 / (23 * speed)
    steady = simulate(model, speed_rpm=speed, duration_s=period, steps_per_mesh=512)
    # accelerating at 1e-9 rpm/s: the stage-by-stage path, the same motion as the tabulated one
    creeping = simulate(
        model, speed_rpm=speed, duration_s=period, steps_per_mesh=512, accel_rpm_s=1e-9, max_speed_rpm=speed + 1e-9
    )
    assert np.max(np.abs(creeping.dte_m - steady.dte_m)) / np.max(np.abs(steady.dte_m)) < 1e-9


def test_kv_peaks_are_matched_to_the_mode_and_harmonic_that_cross_there():
    """A Kv curve with resonance peaks placed at critical speeds n = 60 f_mode / (h z1) (the crossing
    condition h x mesh = mode): each peak comes back with its mode and harmonic."""
    from monitor.config import builtin_configs, load_config
    from twin.response import GearPairModel
    from twin.studies import kv_peaks

    c = load_config(builtin_configs()["helicopter-stage1"])
    lin, _ = c.eight_dof(torque_nm=92.0)
    model = GearPairModel.loaded(lin, load_torque_nm=300.0)
    md = lin.modes()
    energy = lin.mesh_energy_fractions(md)
    mesh_mode = float(md.frequency_hz[int(np.argmax(energy))])
    bearing_mode = float(md.frequency_hz[1])  # the lowest mode, with about 1 % of its strain energy in the mesh
    z1 = lin.geometry.pinion_teeth
    # the mesh mode's two lowest harmonics that cross inside the sweep, and the bearing mode's 1x
    inside = [h for h in range(1, 11) if 60.0 * mesh_mode / (h * z1) < 4800.0][:2]
    crossings = [(bearing_mode, 1), *((mesh_mode, h) for h in inside)]
    speeds = np.linspace(50, 5000, 991)
    kv = np.ones_like(speeds)
    for f, h in crossings:
        n_c = 60.0 * f / (h * z1)
        kv += 0.05 / (1.0 + ((speeds - n_c) / 15.0) ** 2)
    peaks = kv_peaks(model, speeds, kv)
    assert [(p["mode_hz"], p["harmonic"]) for p in peaks] == sorted(crossings, key=lambda x: 60 * x[0] / (x[1] * z1))
    assert all(p["mismatch_rel"] < 0.005 for p in peaks)


def test_the_kv_rules_chance_level_is_the_share_of_speeds_near_some_crossing():
    """The chance level of the peak rule (issue 33: it "explained" 59 % of randomly chosen speeds):
    on a dense sweep it is the measure of the union of the speed intervals within 3 % of a crossing
    n_c = 60 f / (h z1) (each mode with >= 1 % mesh strain energy, h <= 10), over the sweep's
    span, computed here by merging intervals, not by the code's nearest-crossing search; and the
    p value is the binomial tail scipy.stats gives."""
    from scipy.stats import binom

    from monitor.config import builtin_configs, load_config
    from twin.response import GearPairModel
    from twin.studies import kv_chance

    c = load_config(builtin_configs()["helicopter-stage1"])
    lin, _ = c.eight_dof(torque_nm=92.0)
    model = GearPairModel.loaded(lin, load_torque_nm=300.0)
    md = lin.modes()
    energy = lin.mesh_energy_fractions(md)
    z1 = lin.geometry.pinion_teeth
    lo_rpm, hi_rpm = 50.0, 5000.0
    speeds = np.linspace(lo_rpm, hi_rpm, 99_001)  # a 0.05 rpm step: far below 3 % of any speed here
    # |h z1 n / 60 - f| / f <= 0.03  <=>  n in [0.97, 1.03] x 60 f / (h z1)
    intervals = sorted(
        (0.97 * 60 * f / (h * z1), 1.03 * 60 * f / (h * z1))
        for f, e in zip(md.frequency_hz, energy, strict=True) if f > 0 and e >= 0.01 for h in range(1, 11)
    )  # fmt: skip
    covered, end = 0.0, lo_rpm
    for a, b in intervals:
        a, b = max(a, end), min(b, hi_rpm)
        if b > a:
            covered += b - a
            end = b
    expected = covered / (hi_rpm - lo_rpm)
    peaks = [{"explained": True}] * 4 + [{"explained": False}]
    got = kv_chance(model, speeds, peaks)
    assert abs(got["chance_explained_fraction"] - expected) < 1e-3, (got, expected)
    assert 0.3 < expected < 0.9  # most speeds of this pair lie near some crossing (measured 0.62)
    assert (got["peaks_explained"], got["peaks_found"]) == (4, 5)
    assert abs(got["p_value"] - binom.sf(3, 5, got["chance_explained_fraction"])) < 1e-12
