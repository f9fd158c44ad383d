"""The housing's mode in the measurement chain (twin.housing) and the resonance the features fit to it
(features._resonance.resonance_peak): the digital mode against the analytic second-order band, the
fit against a general optimiser of the same likelihood, and the scuffing rig's simulated logs, whose
housing resonance ``resonance_hz`` must track as the oil heats."""

from __future__ import annotations

import math

import numpy as np
import pytest

from features._resonance import resonance_fit_bins, resonance_mask, resonance_peak, resonance_start, whittle_lorentzian
from features.extractor import extract_features
from monitor.config import ConfigError, builtin_configs, load_config
from monitor.core.pipeline import extractor_config
from monitor.offline.simulate import rig_run_spec, simulate_run
from twin.errors import TwinError
from twin.housing import HOUSING_REF_TEMP_C, HousingMode
from twin.validation import housing_transfer

RIG = builtin_configs()["scuffing-rig"]
FS = 20000.0


def test_the_digital_mode_is_the_analytic_band():
    # the bilinear band-pass, prewarped at f_n, against the s-domain H = 1 + (G - 1) (i r / Q) /
    # (1 - r^2 + i r / Q) of twin.validation.housing_transfer: equal at f_n, and within 1 % over
    # 0-3 kHz (the bilinear map compresses frequency only near Nyquist)
    mode = HousingMode(1000.0, damping_ratio=0.02, gain=4.0)
    f = np.linspace(10.0, 3000.0, 3000)
    digital = mode.response(f, HOUSING_REF_TEMP_C, FS)
    analytic = housing_transfer(f, 1000.0, 4.0, q=1.0 / (2 * 0.02))
    assert abs(mode.response(np.array([1000.0]), HOUSING_REF_TEMP_C, FS)[0]) == pytest.approx(4.0, rel=1e-9)
    assert np.max(np.abs(digital / analytic - 1.0)) < 0.01
    # its closed form is scipy's iirpeak filter as freqz evaluates it, at any temperature, and one
    # temperature per row gives each row its own mode
    from scipy import signal

    for temp in (20.0, 63.0):
        b, a = signal.iirpeak(float(mode.frequency_at(temp)), 1.0 / (2 * 0.02), fs=FS)
        _, band = signal.freqz(b, a, worN=f, fs=FS)
        np.testing.assert_allclose(mode.response(f, temp, FS), 1.0 + 3.0 * band, rtol=1e-10, atol=1e-12)
    rows = mode.response(np.vstack([f, f]), np.array([20.0, 63.0]), FS)
    np.testing.assert_allclose(rows[1], mode.response(f, 63.0, FS), rtol=1e-12)


def test_the_mode_through_the_time_domain_filter_has_its_gain_and_falls_with_temperature():
    # a steady sine through apply() comes out at |H(f)| of response() (two code paths: lfilter in
    # blocks, the closed form); Roark's dE/dT / E = -3.3e-4 /K (research notes section 4.3) with f ~ sqrt(E):
    # the mode at 80 degC lies sqrt(1 - 3.3e-4 * 60) = 0.99005 of its 20 degC frequency
    mode = HousingMode(1000.0, damping_ratio=0.02, gain=4.0)
    assert float(mode.frequency_at(80.0)) == pytest.approx(1000.0 * 0.99005, rel=1e-5)
    t = np.arange(int(2 * FS)) / FS
    for f, temp in ((990.0, 60.0), (700.0, 40.0), (1300.0, 80.0)):
        y = mode.apply(np.sin(2 * np.pi * f * t), np.full(len(t), temp), FS)
        tail = y[len(y) // 2 :]
        assert math.sqrt(2.0) * np.std(tail) == pytest.approx(abs(mode.response(np.array([f]), temp, FS)[0]), rel=2e-3)


def test_a_mode_outside_its_ranges_is_refused_by_the_twin_and_the_config(tmp_path):
    with pytest.raises(TwinError, match="damping_ratio"):
        HousingMode(1000.0, damping_ratio=0.5)
    text = RIG.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("housing_mode_gain = 4.0", "housing_mode_gain = 40.0"))
    with pytest.raises(ConfigError, match="housing_mode_gain"):
        load_config(bad)
    slow = tmp_path / "slow.toml"
    slow.write_text(text.replace("rate_hz = 20000 ", "rate_hz = 2000 "))
    with pytest.raises(ConfigError, match="housing_mode_hz"):
        load_config(slow)  # a 1 kHz mode on a 2 kHz sensor: at its Nyquist
    orphan = tmp_path / "orphan.toml"
    orphan.write_text(text.replace("housing_mode_hz = 1000.0\n", ""))
    with pytest.raises(ConfigError, match="housing_damping_ratio"):
        load_config(orphan)
    assert load_config(RIG).sensors_of("accelerometer")[0].chain().housing == HousingMode(1000.0, 0.01, 4.0)


def _whittle_reference(k: np.ndarray, p: np.ndarray, n: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Whittle's fit of a Lorentzian over a floor to bin groups (centres `k`, mean powers `p`, `n`
    bins each) by scipy's Nelder-Mead on sum n (log m + p / m): another optimiser of the same
    objective than the kernel's Newton steps."""
    from scipy.optimize import minimize

    def cost(theta: np.ndarray) -> float:
        m = math.exp(theta[3]) + math.exp(theta[2]) / (1.0 + ((k - theta[0]) / math.exp(theta[1])) ** 2)
        return float(np.sum(n * (np.log(m) + p / m)))

    got = minimize(cost, start, method="Nelder-Mead", options={"xatol": 1e-8, "fatol": 1e-11, "maxiter": 40000})
    return np.asarray(got.x)


def test_the_resonance_fit_equals_a_general_optimiser_and_finds_a_lorentzian_between_lines():
    # a periodogram of a Lorentzian (centre 1003.7 Hz, half-width 20 Hz, 15x the floor) over a flat
    # floor -- each bin the model times an exponential variable -- with a mesh line and its sidebands
    # 100x-10^5x the floor laid on it
    rng = np.random.default_rng(4)
    df, lo, hi = 1.0, 700.0, 1300.0
    f = np.arange(0.0, 2001.0) * df
    model = 1.0 + 14.0 / (1.0 + ((f - 1003.7) / 20.0) ** 2)
    power = model * rng.exponential(1.0, len(f))
    lines = np.array([960.0, 940.0, 980.0, 1280.0])
    for line, ratio in zip(lines, (1e5, 1e2, 1e2, 1e4), strict=True):
        i = int(line)
        power[i - 1 : i + 2] += ratio * np.array([0.25, 1.0, 0.25])
        d = np.arange(2, 12)
        power[i - d] += ratio / (np.pi**2 * d**6)
        power[i + d] += ratio / (np.pi**2 * d**6)
    got = resonance_peak(np.sqrt(power), df, lo, hi, lines, 3, 31)
    a = math.ceil(lo / df)
    band = power[a : int(hi / df) + 1]
    keep = ~resonance_mask(band, a, lines, 3, df)
    # 1. the kernel's Newton steps reach scipy's minimum of the same objective on the same groups
    centre, width, peak, floor = resonance_start(np.where(keep, band, np.median(band)), 31)
    k, p, n = resonance_fit_bins(band, keep, centre, width)
    start = np.array([centre, math.log(0.5 * width), math.log(peak / floor - 1.0), 0.0])
    newton = whittle_lorentzian(k, p / floor, n, start)
    ref = _whittle_reference(k, p / floor, n, start + np.array([0.7, 0.2, -0.1, 0.1]))
    assert newton[4] == 1.0
    np.testing.assert_allclose(newton[:4], ref, atol=2e-3)
    # 2. fitting near the start, in runs of bins, costs the estimate nothing measurable: over 40
    # periodograms of the Lorentzian alone, the kernel's centre scatters as the same likelihood's fit
    # to every bin of the band does (within 10 %), and neither is biased
    errs: dict[str, list[float]] = {"kernel": [], "every bin": []}
    for seed in range(40):
        pw = (1.0 + 14.0 / (1.0 + ((f - 1003.7) / 20.0) ** 2)) * np.random.default_rng(100 + seed).exponential(1.0, len(f))
        errs["kernel"].append(resonance_peak(np.sqrt(pw), df, lo, hi, np.zeros(0), 3, 31)[0] - 1003.7)
        b = pw[a : int(hi / df) + 1]
        c0_, w0_, p0_, f0_ = resonance_start(b, 31)
        every = whittle_lorentzian(np.arange(len(b), dtype=float), b / f0_, np.ones(len(b)),
                                   np.array([c0_, math.log(0.5 * w0_), math.log(p0_ / f0_ - 1.0), 0.0]))  # fmt: skip
        errs["every bin"].append(a + every[0] - 1003.7)
    sd = {k: float(np.std(v)) for k, v in errs.items()}
    assert sd["kernel"] < 1.1 * sd["every bin"] and sd["every bin"] < 4.0
    for v in errs.values():
        assert abs(np.mean(v)) < 3.0 * np.std(v) / math.sqrt(len(v))
    # 3. and the whole kernel finds the Lorentzian: centre within 3 Hz, width and height near 40 Hz and 15
    assert got[0] == pytest.approx(1003.7, abs=3.0)
    assert got[1] == pytest.approx(40.0, rel=0.25)
    assert got[2] == pytest.approx(15.0, rel=0.3)
    # the 10^5 line's leakage (laid on as 1e5 / (pi^2 d^6)) lies above the spectrum's level there
    # (the Lorentzian's 3.4) out to d = 3; the mask covers that and stops within d = 7
    c = 960 - a
    level = 1.0 + 14.0 / (1.0 + ((960.0 - 1003.7) / 20.0) ** 2)
    reach = max(d for d in range(2, 12) if 1e5 / (np.pi**2 * d**6) > level)
    assert reach == 3
    assert not keep[c - reach : c + reach + 1].any() and keep[c - 8] and keep[c + 8]


def _rig_windows(speed_rpm: float, torque_nm: float, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The shipped scuffing rig simulated at one operating point, oil 40 -> 80 degC: each window's
    resonance_hz and the housing's oil temperature at its centre."""
    cfg = load_config(RIG)
    spec = rig_run_spec(cfg, speed_rpm=speed_rpm, torque_nm=torque_nm, oil_temp_c=(40.0, 80.0), duration_s=duration_s)
    run = simulate_run(cfg, spec)
    accel = cfg.sensors_of("accelerometer")[0].name
    frames = extract_features(extractor_config(cfg, constant_speed_rpm=speed_rpm), {accel: (0, spec.rate_hz, run.accel)})
    t = np.array([(f.start_ns + f.end_ns) / 2e9 for f in frames])
    oil = 40.0 + 40.0 * t / duration_s
    return np.array([f.channels[accel]["resonance_hz"] for f in frames]), oil


POINTS = ((1200.0, 20.0), (800.0, 100.0))


@pytest.fixture(scope="module")
def rig_tracks() -> dict[tuple[float, float], tuple[np.ndarray, np.ndarray]]:
    """resonance_hz and the oil temperature per window of 60 s simulated at each of :data:`POINTS`."""
    return {point: _rig_windows(*point, 60.0) for point in POINTS}


@pytest.mark.parametrize(("speed_rpm", "torque_nm"), POINTS)
def test_simulated_rig_logs_have_a_housing_resonance_that_resonance_hz_tracks_as_the_oil_heats(rig_tracks, speed_rpm, torque_nm):
    """Issue 33's point: the model's mode is the config's housing at the oil's temperature
    (twin.housing); ``resonance_hz`` is fitted by the features from the spectrum alone. Over 60 s
    of oil 40 -> 80 degC the mode falls from 996.7 to 990.0 Hz (-0.166 Hz/K)."""
    mode = load_config(RIG).sensors_of("accelerometer")[0].chain().housing
    assert mode is not None
    got, oil = rig_tracks[(speed_rpm, torque_nm)]
    true = mode.frequency_at(oil)
    err = got / true - 1.0
    assert np.all(np.isfinite(got)) and len(got) >= 115
    assert abs(np.median(err)) < 0.005  # the track is centred on the mode
    assert np.mean(np.abs(err) < 0.01) >= 0.95  # and 95 % of the windows lie within 1 % of it
    # it falls with temperature, as paper b reports: the least-squares slope over the run, its
    # standard error from the residuals inflated x sqrt 2 for the 50 % overlap of the windows
    slope, icpt = np.polyfit(oil, got, 1)
    resid = got - (slope * oil + icpt)
    se = math.sqrt(2.0) * np.std(resid, ddof=2) / (np.std(oil) * math.sqrt(len(oil)))
    true_slope = float(np.polyfit(oil, true, 1)[0])
    assert true_slope == pytest.approx(-0.166, abs=0.002)
    assert slope + 2.0 * se < 0.0  # negative at 2 sigma
    assert abs(slope - true_slope) < 3.0 * se


def test_the_tracking_figure_draws_the_mode_and_both_tracks(rig_tracks):
    """docs/figures/housing-resonance.png: each window's resonance_hz against the oil temperature,
    with the configured mode and its +-1 % (rewritten with GEARWATCH_DOC_FIGURES=docs/figures)."""
    import os

    from twin.plots import figure, fixed_layout, png

    mode = load_config(RIG).sensors_of("accelerometer")[0].chain().housing
    assert mode is not None
    fig, axes = figure(1, 1, (8.0, 4.2))
    ax = axes[0, 0]
    temps = np.linspace(40.0, 80.0, 50)
    ax.fill_between(temps, 0.99 * mode.frequency_at(temps), 1.01 * mode.frequency_at(temps), color="0.85", label="±1 %")
    ax.plot(temps, mode.frequency_at(temps), color="k", linewidth=1.5, label="configured housing mode at the oil temperature")
    for (speed, torque), colour in zip(POINTS, ("C0", "C1"), strict=True):
        got, oil = rig_tracks[(speed, torque)]
        ax.plot(oil, got, ".", color=colour, markersize=4, label=f"resonance_hz per window, {speed:.0f} rpm / {torque:.0f} N·m")
    ax.set_xlabel("oil temperature (°C)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title("scuffing rig, simulated 40 → 80 °C: the housing mode as resonance_hz finds it", fontsize=10)
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    fixed_layout(fig, top=0.35)
    data = png(fig, tight=False)
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20000
    target = os.environ.get("GEARWATCH_DOC_FIGURES")
    if target:
        (__import__("pathlib").Path(target) / "housing-resonance.png").write_bytes(data)
