"""The 8-DOF dynamic response (paper a): steady state at 5000 rpm / 300 N*m, the Kv sweep against the
modes, the compiled RK4 against solve_ivp and its order, and the run-up."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.response import GearPairModel, kv_sweep, reference_response, run_up, simulate, steady_state


@pytest.fixture(scope="module")
def heli():
    """Paper a's pair with the shipped helicopter config's masses and bearings; ISO 10300 k_m at the
    300 N*m gear load; stiffness harmonics from the contact-line model with the contact extended by
    the load (paper a §2); 2 um STE; 0.1 mm backlash."""
    from monitor.config import builtin_configs, load_config

    cfg = load_config(builtin_configs()["helicopter-stage1"])
    lin, stiffness = cfg.eight_dof(torque_nm=300 * 23 / 75)
    return GearPairModel.loaded(lin, load_torque_nm=300.0, single_stiffness_n_m=stiffness.single_stiffness_n_m)


def test_steady_state_at_5000_rpm_is_periodic_with_mesh_lines_and_no_separation(heli):
    r = steady_state(heli, speed_rpm=5000.0, record_periods=32)
    # paper a §4.2.3: mesh 23 x 5000 / 60 = 1916.7 Hz; periodic; no tooth separation
    assert r.mesh_hz[0] == pytest.approx(1916.6667, abs=1e-3)
    assert r.converged and r.transient_periods < 400
    assert r.separated_steps == 0 and float(np.min(r.mesh_force_n)) > 0.5 * heli.static_mesh_force_n
    # 32 whole mesh periods: every line of the force spectrum sits on a mesh harmonic's bin
    f = r.mesh_force_n[:-1] - np.mean(r.mesh_force_n[:-1])
    power = np.abs(np.fft.rfft(f)) ** 2
    on_harmonics = power[::32].sum()
    assert on_harmonics / power.sum() > 0.999
    # the mean force carries the load: T_g / lambda_g
    assert float(np.mean(r.mesh_force_n[:-1])) == pytest.approx(heli.static_mesh_force_n, rel=1e-3)


def test_kv_sweep_peaks_where_a_mode_meets_a_mesh_harmonic(heli):
    """The Kv curve's largest peak sits at a critical speed of the modes: h z1 n / 60 = f_mode. The
    modes and their mesh energy shares come from the eigenproblem alone, the peak from the dynamics;
    with the series model's 1x transmission error, the 1x crossing of the lowest mode that holds mesh
    energy (about 1 % of its strain energy in the mesh) is the one in 0-5000 rpm. The peak sits within
    3 % of the undamped crossing (the damping and the mesh coupling move a resonance a little)."""
    from twin.studies import kv_peaks

    speeds = np.linspace(50.0, 5000.0, 100)
    kv, periods = kv_sweep(heli, speeds, steps_per_mesh=32)
    assert int(periods.max()) < 4000  # every speed reached its steady state
    md = heli.linear.modes()
    energy = heli.linear.mesh_energy_fractions(md)
    lowest = next(float(f) for f, e in zip(md.frequency_hz, energy, strict=True) if f > 0 and e > 0.01)
    critical = 60.0 * lowest / 23  # its 1x critical speed
    peaks = kv_peaks(heli, speeds, kv)
    top = max(peaks, key=lambda p: p["kv"])
    assert top["speed_rpm"] == pytest.approx(critical, rel=0.03)
    assert (top["mode_hz"], top["harmonic"]) == (lowest, 1)
    assert kv.max() > 1.05  # a resonance, well above the quasi-static value


def _smooth(heli: GearPairModel) -> GearPairModel:
    """A linear, smooth case (no backlash, spring in tension too) for the order and reference checks."""
    return GearPairModel(heli.linear, heli.excitation, load_torque_nm=300.0, allow_separation=False)


def test_rk4_is_fourth_order(heli):
    m = _smooth(heli)
    period = 60.0 / (23 * 3000.0)
    # steps per mesh period fine enough that the cap at 16 per highest-mode period never applies
    fine = simulate(m, speed_rpm=3000.0, duration_s=4 * period, steps_per_mesh=2048, record_every=2048 // 16)
    errors = []
    for steps in (128, 256, 512):
        r = simulate(m, speed_rpm=3000.0, duration_s=4 * period, steps_per_mesh=steps, record_every=steps // 16)
        errors.append(float(np.max(np.abs(r.dte_m - fine.dte_m))))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert orders == pytest.approx([4.0, 4.0], abs=0.35)


def test_compiled_path_matches_solve_ivp(heli):
    m = _smooth(heli)
    period = 60.0 / (23 * 5000.0)
    r = simulate(m, speed_rpm=5000.0, duration_s=10 * period, steps_per_mesh=384)
    _, dte = reference_response(m, speed_rpm=5000.0, duration_s=float(r.time_s[-1]), t_eval=r.time_s, rtol=1e-11, atol=1e-16)
    scale = float(np.max(np.abs(dte)))
    assert float(np.max(np.abs(r.dte_m - dte))) / scale < 1e-6


def test_run_up_mean_speed_rises_linearly_and_resamples_in_angle(heli):
    r = run_up(heli, start_rpm=0.0, end_rpm=5000.0, duration_s=0.5, steps_per_mesh=32)
    # the pinion's total speed: the kinematic linear law plus its vibration; 10 ms means follow 10000 rpm/s
    w = r.mesh_hz / 23 * 2 * math.pi + r.dq[:, 3]
    t = r.time_s
    edges = np.arange(0.0, 0.5, 0.01)
    means = [float(np.mean(w[(t >= a) & (t < a + 0.01)])) for a in edges]
    law = [(a + 0.005) * 10000 * math.pi / 30 for a in edges]
    assert np.allclose(means, law, rtol=0.01, atol=0.5)
    assert r.separated_steps == 0
    # angle-domain sampling works on it: the mesh force resampled per pinion revolution carries order 23
    from features.orders import order_spectrum

    fs = 1.0 / (t[1] - t[0])
    phase = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
    late = t > 0.25  # 2500 -> 5000 rpm: mesh 958 -> 1917 Hz, swept through the samples
    spec = order_spectrum(r.mesh_force_n[late], fs, phase[late], samples_per_rev=256)
    order, amplitude = spec.line(23.0)
    # within half an order bin (1 / revolutions; the force swells through the 3800 rpm resonance)
    assert order == pytest.approx(23.0, abs=0.5 / spec.revolutions) and amplitude > 10 * spec.line(11.5)[1]


def test_twin_response_sweep_runup_commands(tmp_path, capsys):
    import json

    from monitor.cli import main

    base = ["--gearbox", "helicopter-stage1", "--torque-nm", "300", "--json"]
    assert main(["twin", "response", "--speed-rpm", "5000", *base, "--plot", str(tmp_path / "r.png")]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["mesh_hz"] == pytest.approx(1916.6667, abs=1e-3) and not r["tooth_separation"] and r["converged"]
    assert len(r["mesh_force_harmonics_n"]) >= 5 and all(a >= 0 for a in r["mesh_force_harmonics_n"])
    assert main(["twin", "sweep", "--range", "1000:5000:21", *base, "--plot", str(tmp_path / "kv.png")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert len(s["kv"]) == 21
    # the JSON names the crossing behind each peak (the matching itself: tests/test_contact.py)
    assert s["peaks"] and all({"speed_rpm", "mode_hz", "harmonic", "mismatch_rel"} <= set(p) for p in s["peaks"])
    assert main(["twin", "runup", "--duration-s", "0.1", "--to-rpm", "2000", *base]) == 0
    u = json.loads(capsys.readouterr().out)
    assert not u["tooth_separation"] and u["mesh_force_min_n"] > 0
    for name in ("r.png", "kv.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
