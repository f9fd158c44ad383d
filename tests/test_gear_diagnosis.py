"""Gear diagnosis (features.gear_diagnosis through the window steps) on simulated gears: a 16-tooth
pinion at 20 Hz meshing with a 27-tooth gear (mesh 320 Hz, three harmonics, 5 % amplitude
modulation by each shaft for the healthy sidebands) under unit Gaussian noise.

* A localized tooth fault is one damaged pinion tooth: once per pinion revolution its impact rings
  a 3.5 kHz resonance (damping 0.04, the impulse-response model of a tooth impact in Randall,
  "Vibration-based Condition Monitoring", Wiley 2011, §5.2). Its size is the burst's RMS over the
  noise's RMS, in dB.
* Distributed wear is a pattern locked to the pinion that the regular meshing does not explain:
  one Gaussian profile repeated every revolution (so FM4 stays at the Gaussian 3), of RMS 0.6 m/s^2.

The verdicts at stated sizes, the gear shaft (whose TSA averages the pinion's event away, 16/27
not being whole) kept at "none", the false-positive rates of healthy windows over 100 seeds, and
``analyze --baseline``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from features.errors import FeaturesError
from features.gear_diagnosis import FM4_LOCALIZED, GEAR_VERDICTS
from features.settings import FeatureSettings
from features.window import WindowHistory, spectrum_step, speed_step

FS = 20000.0
SHAFT_HZ = 20.0
SETTINGS = FeatureSettings(measured_teeth=16, mate_teeth=27, groups=("mesh", "sidebands", "tsa"))


def _healthy(rng, n):
    t = np.arange(n) / FS
    fg = SHAFT_HZ * 16 / 27
    am = (1 + 0.05 * np.cos(2 * np.pi * SHAFT_HZ * t + rng.uniform(0, 2 * np.pi))) * (
        1 + 0.05 * np.cos(2 * np.pi * fg * t + rng.uniform(0, 2 * np.pi))
    )
    tones = sum(1.0 / h * np.sin(2 * np.pi * h * 16 * SHAFT_HZ * t + rng.uniform(0, 2 * np.pi)) for h in range(1, 4))
    return am * tones + rng.standard_normal(n)


def _tooth_impacts(rng, n, res_hz=3500.0, zeta=0.04):
    """One impact per pinion revolution (at a random first angle), ringing the resonance."""
    h_t = np.arange(int(0.005 * FS)) / FS
    w = 2 * np.pi * res_hz
    ring = np.exp(-zeta * w * h_t) * np.sin(w * math.sqrt(1 - zeta**2) * h_t)
    x = np.zeros(n)
    at = ((rng.uniform(0, 1 / SHAFT_HZ) + np.arange(int(n / FS * SHAFT_HZ) + 1) / SHAFT_HZ) * FS).astype(int)
    x[at[at < n]] = 1.0
    return np.convolve(x, ring)[:n]


def _damaged(rng, size_db, n):
    f = _tooth_impacts(rng, n)
    return _healthy(rng, n) + f * (10 ** (size_db / 20) / np.sqrt(np.mean(f**2)))


def _worn(rng, n, rms=0.6):
    profile = rng.standard_normal(1000) * rms  # one revolution at 20 Hz: 1000 samples
    return _healthy(rng, n) + np.resize(profile, n)


def _windows(x, history=None):
    h = history if history is not None else WindowHistory()
    return [speed_step(spectrum_step(x[i : i + 20000], FS, SETTINGS), FS, 2 * math.pi * SHAFT_HZ, SETTINGS, h)
            for i in range(0, len(x) - 20000 + 1, 10000)]  # fmt: skip


def _windows_at(x, torque_nm, history):
    return [speed_step(spectrum_step(x[i : i + 20000], FS, SETTINGS), FS, 2 * math.pi * SHAFT_HZ, SETTINGS, history,
                       torque_nm=torque_nm) for i in range(0, len(x) - 20000 + 1, 10000)]  # fmt: skip


def _verdicts(windows, shaft):
    return [GEAR_VERDICTS[int(w[f"{shaft}_verdict"])] for w in windows]


@pytest.mark.parametrize("size_db", [-15.0, -10.0])
def test_a_damaged_tooth_is_named_on_its_shaft_down_to_minus_15_db(size_db):
    # every window of 5 seeds (5 windows of 1 s each) names the pinion; the gear's TSA stays clean
    for seed in range(5):
        w = _windows(_damaged(np.random.default_rng(seed), size_db, int(3 * FS)))
        assert _verdicts(w, "pinion") == ["localized tooth fault"] * len(w), [x["pinion_fm4"] for x in w]
        assert _verdicts(w, "gear") == ["none"] * len(w), [x["gear_fm4"] for x in w]


def test_sidebands_are_measured_lines_with_their_prominence():
    # 320 Hz mesh, 20 % AM at the pinion's 20 Hz: sidebands of 0.1 at 300 and 340 Hz over noise of
    # SD 0.01. The Hann amplitude bins of white noise are Rayleigh with E[A^2] = 6 sigma^2 / N
    # (N = 20000 samples, window sums N/2 and 3N/8), median sqrt(ln 2 * 6 / N) sigma = 1.442e-4:
    # prominence 20 log10(0.1 / 1.442e-4) = 56.8 dB (the lines lift the floor's median by ~0.3 dB)
    rng = np.random.default_rng(0)
    t = np.arange(20000) / FS
    x = (1 + 0.2 * np.cos(2 * np.pi * SHAFT_HZ * t)) * np.sin(2 * np.pi * 320 * t) + 0.01 * rng.standard_normal(20000)
    (w,) = _windows(x)
    assert w["sb_pinion_h1_peak_hz"] in (pytest.approx(300.0, abs=0.05), pytest.approx(340.0, abs=0.05))
    assert w["sb_pinion_h1_peak_db"] == pytest.approx(56.8, abs=1.5)
    assert w["sb_pinion_h1_lines"] == 2  # +-1 order; +-2, +-3 hold only noise
    assert w["sb_gear_h1_lines"] == 0  # no modulation at the gear's 11.85 Hz


def test_the_compiled_sideband_search_equals_its_numpy_form():
    from features.gear_diagnosis import sideband_evidence, sideband_evidence_reference

    rng = np.random.default_rng(9)
    amp = np.abs(rng.standard_normal(2001)) * 0.01
    amp[[600, 640, 680, 1260]] = [1.0, 0.2, 0.15, 0.3]
    amp[641] = 0.25  # 640.5 Hz: a line between bins, 641 its largest bin
    lines = np.array([[[640.0, 0.2], [680.0, 0.15], [560.0, 0.01], [np.nan, np.nan]],
                      [[1240.0, 0.02], [1260.0, 0.3], [1300.0, 0.0], [1221.3, 0.05]],
                      [[np.nan, np.nan]] * 4])  # fmt: skip
    centres = np.array([620.0, 1250.0, np.nan])
    # two orders: per harmonic the lower sidebands (1, 2), then the upper ones, in spectral_lines' layout
    block = np.concatenate((lines[:, :2].reshape(-1, 2), lines[:, 2:].reshape(-1, 2)))
    got = sideband_evidence(amp, 0.5, block, centres, 20.0, 2)
    np.testing.assert_allclose(got, sideband_evidence_reference(lines, amp, 0.5, centres, 20.0, 2), rtol=1e-12)
    assert np.isnan(got[2]).all() and got[0, 2] >= 1
    with pytest.raises(FeaturesError, match="12 rows"):
        sideband_evidence(amp, 0.5, block, centres, 20.0, 3)


@pytest.mark.parametrize(
    ("groups", "mate", "n_h", "orders"),
    [(("mesh", "sidebands"), 27, 5, 3), (("mesh",), 27, 1, 1), (("sidebands",), None, 3, 4), (("mesh", "sidebands"), 40, 6, 2)],
)
def test_the_compiled_mesh_and_sideband_values_equal_their_numpy_form(groups, mate, n_h, orders):
    # features._kernels.mesh_sideband_values against features.window.mesh_sideband_values_reference
    # (the numpy path it replaced): a pinion with modulated mesh lines in noise, at a shaft speed,
    # at a speed a little off, and with no speed (NaN everywhere)
    from features import window

    fs, n = 20000.0, 20000
    rng = np.random.default_rng(11)
    t = np.arange(n) / fs
    x = 0.3 * rng.standard_normal(n)
    for h in range(1, 4):
        x += (1.0 / h) * (1 + 0.3 * np.cos(2 * np.pi * 20.0 * t)) * np.sin(2 * np.pi * 320.0 * h * t + h)
    s = FeatureSettings(16, mate, groups=groups, n_harmonics=n_h, sideband_orders=orders)
    w = spectrum_step(x, fs, s)
    df = float(w.freq_hz[1] - w.freq_hz[0])
    for f_shaft in (20.0, 20.07, math.nan):
        mesh_hz = 16 * f_shaft
        got: dict[str, float] = {}
        window._lines(got, w.amplitude, df, f_shaft, mesh_hz, s)
        ref: dict[str, float] = {}
        window.mesh_sideband_values_reference(ref, w.amplitude, df, f_shaft, mesh_hz, s)
        assert list(got) == list(ref)
        np.testing.assert_allclose(np.array(list(got.values())), np.array(list(ref.values())), rtol=1e-12, atol=0.0)
    assert all(math.isnan(v) for v in got.values())  # the NaN speed, last


def test_a_tooth_fault_too_small_to_see_is_not_named():
    # at -30 dB the impacts are lost in the averaged noise: FM4 stays near 3 (measured 3.04)
    w = _windows(_damaged(np.random.default_rng(7), -30.0, int(3 * FS)))
    assert set(_verdicts(w, "pinion")) == {"none"}


def test_healthy_gears_false_positive_rate_over_100_seeds():
    # 100 seeds x 5 windows x 2 shafts: measured no window other than "none" and FM4 at most 3.61
    # (99th percentile 3.38) against the 4.0 of a localized fault
    fm4, named = [], 0
    for seed in range(100):
        w = _windows(_healthy(np.random.default_rng(seed), int(3 * FS)))
        named += sum(v != "none" for shaft in ("pinion", "gear") for v in _verdicts(w, shaft))
        fm4 += [x[f"{shaft}_fm4"] for x in w for shaft in ("pinion", "gear")]
    assert named == 0
    assert 2.9 < float(np.median(fm4)) < 3.1  # Gaussian difference signal: kurtosis 3
    assert max(fm4) < FM4_LOCALIZED


def test_distributed_wear_needs_a_healthy_baseline():
    from features.gear import GearEnsemble

    healthy = _windows(_healthy(np.random.default_rng(1), int(6 * FS)))
    h = WindowHistory()
    _windows(_healthy(np.random.default_rng(2), int(6 * FS)), h)
    baseline = h.ensembles["pinion"][0].as_baseline()  # one load (no torque channel: one class)
    worn = _worn(np.random.default_rng(3), int(6 * FS))
    # judged against its own first windows, a run worn from its start shows no growth ...
    alone = _windows(worn)
    assert set(_verdicts(alone, "pinion")) == {"none"}
    # ... judged against the healthy run, its residual has grown (0.6 m/s^2 over the averaged noise)
    against = _windows(worn, WindowHistory(baselines={"pinion": (baseline,)}))
    assert set(_verdicts(against, "pinion")) == {"distributed wear"}
    assert all(x["pinion_fm4"] < FM4_LOCALIZED and x["pinion_residual_rms_rel"] > 2 for x in against)
    assert set(_verdicts(healthy, "pinion")) == {"none"}
    assert GearEnsemble(baseline=baseline).baseline_residual_var == baseline.residual_var


def test_a_heavier_load_is_judged_against_a_baseline_at_its_own_load():
    """Issue 35: a 100 N*m episode judged against a 20 N*m baseline read as "distributed wear" in 39
    pinion windows. Vibration rises with the load, not only with wear: here the whole signal 2.5
    times (a residual growth of 2.5, over RESIDUAL_GROWTH). Each load is its own operating class
    (features.gear.same_load: within 15 % or 2 N*m)."""
    n = int(6 * FS)
    h = WindowHistory()
    _windows_at(_healthy(np.random.default_rng(1), n), 20.0, h)
    (baseline,) = (e.as_baseline() for e in h.ensembles["pinion"])
    assert baseline.torque_nm == 20.0 and baseline.records == 11  # 11 one-second windows at 50 % overlap

    def run(history):
        light = _windows_at(_healthy(np.random.default_rng(2), n), 20.5, history)
        return light, _windows_at(2.5 * _healthy(np.random.default_rng(3), n), 100.0, history)

    # one class for both loads (no torque: what gearwatch did before): the heavy windows read as wear
    one = WindowHistory()
    _windows_at(_healthy(np.random.default_rng(2), n), math.nan, one)
    assert set(_verdicts(_windows_at(2.5 * _healthy(np.random.default_rng(3), n), math.nan, one), "pinion")) == {
        "distributed wear"
    }
    # each load learns its own baseline from its first windows: nothing is named
    light, heavy = run(WindowHistory())
    assert set(_verdicts(light + heavy, "pinion")) == {"none"}
    hist = WindowHistory()
    run(hist)
    assert [e.torque_nm for e in hist.ensembles["pinion"]] == [20.5, 100.0]  # 20.5 is 20's class
    # against the 20 N*m healthy run: the light windows are judged, the heavy ones are not (no
    # healthy run at 100 N*m) -- NaN growth, no verdict from it
    light, heavy = run(WindowHistory(baselines={"pinion": (baseline,)}))
    assert set(_verdicts(light, "pinion")) == {"none"}
    assert all(0.7 < x["pinion_residual_rms_rel"] < 1.4 for x in light)
    assert all(math.isnan(x["pinion_residual_rms_rel"]) and math.isnan(x["pinion_na4_star"]) for x in heavy)
    assert set(_verdicts(heavy, "pinion")) == {"none"}


GEAR_RIG = """
[gearbox]
id = "gear-rig"

[geometry]
pinion_teeth = 16
gear_teeth = 27

[sensors.de]
kind = "accelerometer"
topic = "de"
unit = "m/s^2"
rate_hz = 20000

[analysis]
features = ["time", "mesh", "sidebands", "tsa"]
"""


def _analyze(tmp_path, capsys, log, *baseline):
    from monitor.cli import main

    (tmp_path / "rig.toml").write_text(GEAR_RIG)
    args = ["analyze", str(log), "--gearbox", str(tmp_path / "rig.toml"), "--speed-rpm", "1200", "--out",
            str(tmp_path / "o"), "--json", "--no-report"]  # fmt: skip
    if baseline:
        args += ["--baseline", *map(str, baseline)]
    assert main(args) == 0
    return json.loads(capsys.readouterr().out)


def test_analyze_baseline_changes_na4_star_and_fm4_star(tmp_path, capsys):
    """A log with a damaged pinion tooth (-15 dB), analyzed alone and against two healthy logs:
    alone, NA4* and FM4* are relative to its own first windows (the damage already in them); against
    the healthy runs, they carry the residual's growth -- NA4* scales with the inverse square of
    the baseline variance, (own / healthy)^2 -- and the summary names the baseline."""
    for i, x in enumerate((_healthy(np.random.default_rng(10), int(8 * FS)), _healthy(np.random.default_rng(11), int(8 * FS)))):
        np.save(tmp_path / f"healthy{i}.npy", x.astype(np.float32))
    np.save(tmp_path / "damaged.npy", _damaged(np.random.default_rng(12), -15.0, int(8 * FS)).astype(np.float32))
    alone = _analyze(tmp_path, capsys, tmp_path / "damaged.npy")
    against = _analyze(tmp_path, capsys, tmp_path / "damaged.npy", tmp_path / "healthy0.npy", tmp_path / "healthy1.npy")
    assert alone["gear_baseline"]["source"] == "each log's first windows"
    base = against["gear_baseline"]
    assert base["source"] == "baseline logs" and len(base["logs"]) == 2
    assert base["channels"]["de"]["pinion"]["records"] == 2 * 15  # 15 one-second windows per 8 s log
    g_alone, g_against = (d["channels"]["de"]["gears"]["pinion"] for d in (alone, against))
    assert g_alone["verdict"] == g_against["verdict"] == "localized tooth fault"
    assert g_alone["tsa_on"] == "the pinion shaft (16 teeth)"
    assert g_alone["medians"]["residual_rms_rel"] == pytest.approx(1.0, abs=0.1)
    growth = g_against["medians"]["residual_rms_rel"]
    assert growth > 1.2  # the impacts raise the residual over the healthy runs' (measured 1.30)
    na4_alone, na4_against = g_alone["medians"]["na4_star"], g_against["medians"]["na4_star"]
    assert na4_against == pytest.approx(na4_alone * growth**4, rel=0.15)
    assert g_against["medians"]["fm4_star"] > 1.5 * g_alone["medians"]["fm4_star"]
    # a healthy log against the other healthy log: NA4* moves by little, nothing is named
    same = _analyze(tmp_path, capsys, tmp_path / "healthy0.npy", tmp_path / "healthy1.npy")
    g = same["channels"]["de"]["gears"]["pinion"]
    assert g["verdict"] == "none" and g["medians"]["residual_rms_rel"] == pytest.approx(1.0, abs=0.1)


def test_a_baseline_without_tsa_records_is_a_clear_error(tmp_path, capsys):
    from monitor.cli import main

    (tmp_path / "rig.toml").write_text(GEAR_RIG.replace('"tsa"]', '"mesh"]').replace('"mesh", "sidebands", "mesh"]', '"mesh"]'))
    np.save(tmp_path / "a.npy", _healthy(np.random.default_rng(0), int(3 * FS)).astype(np.float32))
    args = ["analyze", str(tmp_path / "a.npy"), "--gearbox", str(tmp_path / "rig.toml"), "--speed-rpm", "1200",
            "--out", str(tmp_path / "o"), "--baseline", str(tmp_path / "a.npy")]  # fmt: skip
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "the baseline logs give no TSA record (the tsa group is off)" in err and "a.npy" in err


def test_the_mesh_line_refines_a_speed_channel_to_what_the_tsa_needs():
    """Grandke's Hann interpolation is exact for one tone (Grandke 1983): mesh harmonics at
    320.3137 Hz (between bins) come back to 1e-9 with the channel 1e-4 off either way (the other
    harmonics' leakage is all that is left), and to 1e-5 -- what the TSA needs -- under noise; a
    channel beyond the 2e-3 guard, or a spectrum without the line, leaves the channel's value."""
    from features.gear import refined_mesh_hz

    rng = np.random.default_rng(4)
    t = np.arange(20000) / FS
    true = 320.3137
    x = sum(1.0 / h * np.sin(2 * np.pi * h * true * t + rng.uniform(0, 2 * np.pi)) for h in range(1, 6))
    clean = spectrum_step(x, FS, SETTINGS)
    df = float(clean.freq_hz[1] - clean.freq_hz[0])
    for off in (1e-4, -1e-4):
        assert refined_mesh_hz(clean.amplitude, df, true * (1 + off), 5) == pytest.approx(true, rel=1e-9)
    w = spectrum_step(x + 0.05 * rng.standard_normal(len(t)), FS, SETTINGS)
    assert refined_mesh_hz(w.amplitude, df, true * (1 + 1e-4), 5) == pytest.approx(true, rel=1e-5)
    assert refined_mesh_hz(w.amplitude, df, 1.01 * true, 5) == 1.01 * true  # 1 % off: not this line
    noise = spectrum_step(rng.standard_normal(len(t)), FS, SETTINGS)
    assert refined_mesh_hz(noise.amplitude, df, true, 5) == true


def test_the_compiled_mesh_refinement_equals_its_numpy_form():
    """200 random windows: lines at random frequencies and levels (some under the prominence, some
    beyond the guard), noise, and the channel off by up to 3e-3."""
    from features.gear import refined_mesh_hz, refined_mesh_hz_reference

    rng = np.random.default_rng(5)
    t = np.arange(20000) / FS
    for _ in range(200):
        mesh = rng.uniform(100.0, 600.0)
        x = sum(rng.uniform(0.0, 1.0) * np.sin(2 * np.pi * h * mesh * t + rng.uniform(0, 6.3)) for h in range(1, 6))
        amp = spectrum_step(x + rng.uniform(0.01, 1.0) * rng.standard_normal(len(t)), FS, SETTINGS).amplitude
        guess = mesh * (1 + rng.uniform(-3e-3, 3e-3))
        assert refined_mesh_hz(amp, 1.0, guess, 5) == refined_mesh_hz_reference(amp, 1.0, guess, 5)


def test_a_noisy_steady_speed_channel_does_not_make_a_healthy_gear_look_faulty(tmp_path):
    """The simulated rig (healthy, 1200 rpm, 20 N*m, oil 40 -> 80 degC) logs its speed at 10 Hz with
    2e-4 of noise. Integrated into the TSA's angle, that noise smeared the high mesh harmonics and
    lifted FM4 of the healthy gears to 4 and over (6 and 14 of 119 windows in the 60 s demo); at a
    steady speed the TSA now takes a uniform angle at the speed its mesh line gives, and every
    window stays under FM4's localized-fault level."""
    from features.gear import fm4, gear_signals, time_synchronous_average
    from features.orders import shaft_phase
    from monitor.config import builtin_configs, load_config
    from monitor.offline.analyze import analyze_log, source_options
    from monitor.offline.simulate import rig_run_spec, simulate_run, write_run
    from monitor.offline.summary import frames_table

    cfg = load_config(builtin_configs()["scuffing-rig"])
    spec = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(40.0, 80.0), duration_s=30.0)
    log = tmp_path / "rig.mcap"
    run = simulate_run(cfg, spec, model="twin")
    write_run(run, cfg, log)
    df = frames_table([analyze_log(log, cfg, options=source_options(cfg), keep_spectra=False)])
    for shaft in ("pinion", "gear"):
        values = df[f"accel_pinion.{shaft}_fm4"]
        assert len(values) == 59 and values.max() < FM4_LOCALIZED - 0.3, (shaft, values.max())
        assert (df[f"accel_pinion.{shaft}_verdict"] == 0).all()
    # the cause, shown on the same samples: the pinion's TSA at the angle integrated from the channel
    t_speed, rpm = run.scalars["speed_rpm"]
    fs = spec.rate_hz
    lifted = 0
    for start in np.arange(0, 29, 0.5):
        i0 = int(start * fs)
        t = np.arange(int(fs)) / fs
        phase = shaft_phase(t, t_speed - start, rpm * np.pi / 30.0)
        tsa = time_synchronous_average(run.accel[i0 : i0 + int(fs)], fs, phase_rad=phase)
        lifted += fm4(gear_signals(tsa.signal, 16, n_harmonics=5).difference) >= FM4_LOCALIZED - 0.3
    assert lifted >= 2
