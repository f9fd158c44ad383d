"""The gear-diagnostics chain against analytic oracles (research notes §7, standards, bearing tables).

Each expected number names its source: a closed form, a standard's table, or a public data set.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from features import ExtractorConfig, StreamingExtractor, extract_features
from features._kernels import central_moments, cubic_interpolate, spectral_lines, window_moments
from features.envelope import bearing_frequencies, envelope_spectrum, kurtogram
from features.gear import (
    GearEnsemble,
    energy_ratio,
    fm0,
    fm4,
    gear_indicators,
    gear_signals,
    m6a,
    m8a,
    na4,
    time_synchronous_average,
)
from features.orders import angular_resample, order_spectrum, order_tracks, rpm_order_map, shaft_phase
from features.settings import ALL_GROUPS, BearingSpec, FeatureSettings, indicator_names
from features.severity import ISO20816_3_ZONES, ISO20816_9_CLASS_II, velocity_rms_mm_s, zone
from features.spectral import (
    band_rms,
    cepstrum,
    hunting_tooth_frequency_hz,
    interpolated_line,
    power_spectrum,
    sideband_energy_ratio,
    welch_psd,
)
from features.speed import speed_from_tach, tach_phase, tacholess_speed

FS = 20000.0


# -- compiled kernels against slow references -------------------------------------------------
def test_window_moments_kernel_equals_numpy():
    x = np.random.default_rng(0).standard_normal((5, 3001)) * 3 + 100.0  # large offset: central moments
    got = window_moments(x)
    d = x - x.mean(axis=1, keepdims=True)
    np.testing.assert_allclose(got[:, 0], x.mean(axis=1), rtol=1e-14)
    np.testing.assert_allclose(got[:, 1], np.mean(d**2, axis=1), rtol=1e-10)
    np.testing.assert_allclose(got[:, 2], np.mean(d**4, axis=1), rtol=1e-10)
    np.testing.assert_allclose(got[:, 3], np.max(np.abs(x), axis=1), rtol=0)


@pytest.mark.parametrize("n", [20000, 4001, 4, 3, 2])
def test_hann_magnitude_kernel_equals_the_windowed_fft(n):
    # the periodic Hann window's DFT is three taps (1/2, -1/4, -1/4): windowing in time == convolving X
    from features._kernels import hann_magnitude
    from features.spectral import amplitude_spectrum, hann_scale

    x = np.random.default_rng(3).standard_normal(n) + 2.5
    _, want = amplitude_spectrum(x, fs_hz=FS)
    got = hann_magnitude(np.fft.rfft(x), n, hann_scale(n))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * want.max())


def test_band_kurtosis_and_nan_argmax_kernels_equal_numpy():
    from features._kernels import band_kurtosis, nan_argmax
    from features.envelope import band_kurtosis_reference

    rng = np.random.default_rng(4)
    c = rng.standard_normal((6, 300)) + 1j * rng.standard_normal((6, 300))
    c[2] = 0.0  # a silent band: NaN
    c[4, 150] = 40.0  # an impulse: large SK
    np.testing.assert_allclose(band_kurtosis(c, 30), band_kurtosis_reference(c, 30), rtol=1e-12)
    for a in (np.array([np.nan, 1.0, 3.0, 3.0, np.nan]), rng.standard_normal(50), band_kurtosis(c, 30)):
        assert nan_argmax(a) == np.nanargmax(a)
    assert nan_argmax(np.full(3, np.nan)) == -1


def test_line_prominence_kernel_equals_the_numpy_search():
    from features._kernels import line_prominence
    from features.bearing import FLOOR_SPAN, line_prominence_reference

    amp = np.abs(np.random.default_rng(5).standard_normal(2001))
    amp[[300, 601, 899]] = [5.0, 3.0, 2.0]
    centres = np.array([300.0, 600.0, 900.0, 0.0, np.nan, 5000.0, 1999.5, 10.3])
    got = line_prominence(amp, 0.5, centres, np.full(len(centres), 0.02), FLOOR_SPAN)
    want = np.array([line_prominence_reference(amp, 0.5, f, 0.02) for f in centres])
    np.testing.assert_array_equal(got, want)


def test_synchronous_average_kernel_equals_resample_then_mean():
    from features._kernels import synchronous_average, synchronous_average_uniform

    x = np.random.default_rng(6).standard_normal(5000)
    positions = np.arange(7 * 512) * (4999.0 / (7 * 512))
    want = cubic_interpolate(x, positions).reshape(7, 512).mean(axis=0)
    np.testing.assert_allclose(synchronous_average(x, positions, 7, 512), want, rtol=1e-13, atol=1e-15)
    step = 4999.0 / (7 * 512)
    uniform = np.arange(7 * 512) * step
    want = cubic_interpolate(x, uniform).reshape(7, 512).mean(axis=0)
    np.testing.assert_allclose(synchronous_average_uniform(x, step, 7, 512), want, rtol=1e-12, atol=1e-14)


def test_even_moments_kernel_equals_central_moments():
    from features._kernels import even_moments

    rows = np.random.default_rng(8).standard_normal((5, 1024)) * [[1.0], [2.0], [0.5], [3.0], [1.5]] + 4.0
    got = even_moments(rows)
    np.testing.assert_allclose(got[:, :4], central_moments(rows, 8)[:, [0, 2, 4, 6]], rtol=1e-10)
    d = rows - rows.mean(axis=1, keepdims=True)
    np.testing.assert_allclose(got[:, 4], np.abs(d).max(axis=1), rtol=1e-13)
    np.testing.assert_array_equal(got[:, 5], rows.max(axis=1))
    np.testing.assert_array_equal(got[:, 6], rows.min(axis=1))


def test_central_moments_kernel_equals_numpy():
    x = np.random.default_rng(1).standard_normal((3, 2000))
    got = central_moments(x, 8)
    d = x - x.mean(axis=1, keepdims=True)
    for k in range(2, 9):
        np.testing.assert_allclose(got[:, k - 2], np.mean(d**k, axis=1), rtol=1e-10, atol=1e-14)


def _keys_reference(x, p):
    # Keys (1981) cubic convolution kernel, a = -1/2, written out per tap.
    def kern(s):
        s = abs(s)
        if s < 1:
            return 1.5 * s**3 - 2.5 * s**2 + 1
        if s < 2:
            return -0.5 * s**3 + 2.5 * s**2 - 4 * s + 2
        return 0.0

    out = []
    for q in p:
        i = math.floor(q)
        out.append(sum(x[i + m] * kern(q - (i + m)) for m in (-1, 0, 1, 2)))
    return np.array(out)


def test_cubic_interpolation_kernel_equals_keys_formula_and_is_third_order():
    rng = np.random.default_rng(2)
    x = rng.standard_normal(50)
    p = rng.uniform(1.0, 47.0, 200)
    np.testing.assert_allclose(cubic_interpolate(x, p), _keys_reference(x, p), rtol=1e-12, atol=1e-12)
    # error of a smooth signal falls as h**3 (Keys 1981): halve h, error / 8
    errs = []
    for n in (200, 400, 800):
        t = np.arange(n) / n
        q = np.linspace(2, n - 3, 997)
        errs.append(np.max(np.abs(cubic_interpolate(np.sin(2 * np.pi * 3 * t), q) - np.sin(2 * np.pi * 3 * q / n))))
    assert math.log2(errs[0] / errs[1]) == pytest.approx(3.0, abs=0.3)
    assert math.log2(errs[1] / errs[2]) == pytest.approx(3.0, abs=0.3)


def _grandke_reference(freq, amp, centres, halves):
    """Grandke's Hann interpolation (delta = (2a - 1)/(a + 1)) written plainly, for each band."""
    df = freq[1] - freq[0]
    out = []
    for c, h in zip(centres, halves, strict=True):
        lo = min(max(math.floor((c - h) / df), 1), len(amp) - 2)
        hi = min(max(math.ceil((c + h) / df), 1), len(amp) - 2)
        k = lo + int(np.argmax(amp[lo : hi + 1]))
        ratio = max(amp[k - 1], amp[k + 1]) / amp[k]
        delta = (2 * ratio - 1) / (ratio + 1) * (1 if amp[k + 1] >= amp[k - 1] else -1)
        kernel = np.sinc(delta) / (1 - delta**2)
        out.append(((k + delta) * df, amp[k] / abs(kernel)))
    return np.array(out)


def test_spectral_line_kernel_equals_the_python_reference():
    t = np.arange(20000) / FS
    x = 0.7 * np.sin(2 * np.pi * 321.37 * t) + 0.2 * np.sin(2 * np.pi * 1000.5 * t)
    from features import amplitude_spectrum

    f, a = amplitude_spectrum(x, fs_hz=FS)
    centres = np.array([321.0, 1000.0, np.nan])
    half = np.array([5.0, 5.0, 5.0])
    got = spectral_lines(a[0] if a.ndim > 1 else a, float(f[1]), centres, half)
    ref = _grandke_reference(f, a, centres[:2], half[:2])
    np.testing.assert_allclose(got[:2], ref, rtol=1e-14)
    via = interpolated_line(f, a, centres[None, :], half_width_hz=half[None, :])
    np.testing.assert_allclose(via.frequency_hz[0, :2], ref[:, 0], rtol=1e-14)
    assert np.isnan(got[2]).all()
    assert got[0, 0] == pytest.approx(321.37, abs=1e-3) and got[0, 1] == pytest.approx(0.7, rel=1e-3)


# -- the gear-indicator oracles (research notes §7.2) ----------------------------------------
def test_gaussian_difference_signal_fm4_m6a_m8a():
    # Normal moments: E d^4 / s^4 = 3, E d^6 / s^6 = 15, E d^8 / s^8 = 105 (double factorials).
    d = np.random.default_rng(3).standard_normal(4_000_000)
    assert fm4(d) == pytest.approx(3.0, abs=0.02)
    assert m6a(d) == pytest.approx(15.0, rel=0.02)
    assert m8a(d) == pytest.approx(105.0, rel=0.05)


def test_sinusoid_fm4_m6a_m8a():
    # sin over whole periods: <sin^4>/<sin^2>^2 = 3/2, <sin^6>/<sin^2>^3 = 5/2, <sin^8>/<sin^2>^4 = 35/8.
    t = np.arange(4096) / 4096
    d = np.sin(2 * np.pi * 7 * t + 0.2)
    assert fm4(d) == pytest.approx(1.5, rel=1e-12)
    assert m6a(d) == pytest.approx(2.5, rel=1e-12)
    assert m8a(d) == pytest.approx(4.375, rel=1e-12)


def test_single_mesh_tone_fm0_is_two():
    # FM0 = PP / sum of mesh amplitudes = 2A / A for a TSA that is one mesh tone.
    t = np.arange(1024) / 1024
    z = 23
    tsa = 3.0 * np.cos(2 * np.pi * z * t)
    sig = gear_signals(tsa, z)
    assert sig.mesh_amplitudes[0] == pytest.approx(3.0, rel=1e-12)
    assert fm0(sig.tsa, sig.mesh_amplitudes) == pytest.approx(2.0, rel=1e-12)


def test_regular_difference_residual_are_the_named_orders():
    # Build a TSA from known orders; each derived signal must keep exactly its orders.
    m, z = 1024, 16
    t = np.arange(m) / m
    parts = {
        "shaft": np.cos(2 * np.pi * 1 * t),
        "mesh": 2 * np.cos(2 * np.pi * z * t) + 0.5 * np.cos(2 * np.pi * 2 * z * t),
        "side": 0.3 * np.cos(2 * np.pi * (z + 1) * t) + 0.2 * np.cos(2 * np.pi * (2 * z - 1) * t),
        "other": 0.1 * np.cos(2 * np.pi * 5 * t) + 0.05 * np.cos(2 * np.pi * (z + 3) * t),
    }
    sig = gear_signals(sum(parts.values()), z, shaft_orders=2)
    np.testing.assert_allclose(sig.regular, parts["shaft"] + parts["mesh"] + parts["side"], atol=1e-12)
    np.testing.assert_allclose(sig.difference, parts["other"], atol=1e-12)
    np.testing.assert_allclose(sig.residual, parts["side"] + parts["other"], atol=1e-12)
    # ER = RMS(d) / RMS(y)
    assert energy_ratio(sig.difference, sig.regular) == pytest.approx(
        np.sqrt(np.mean(parts["other"] ** 2)) / np.sqrt(np.mean(sig.regular**2)), rel=1e-12
    )


def test_na4_uses_the_run_mean_variance():
    # NA4(M) = N sum r^4 / [(1/M) sum_j sum_i r_ij^2]^2: a record at twice the amplitude of the
    # earlier ones gets 16x its own kurtosis divided by ((1 + ... + 4) / M)^2 of the variances.
    rng = np.random.default_rng(4)
    ens = GearEnsemble(baseline_records=2)
    base = rng.standard_normal(4096)
    var1 = float(np.var(base))
    r_vals = []
    for scale in (1.0, 1.0, 2.0):
        r = base * scale
        out = ens.update(float(np.var(r)), 1.0, float(np.var(r)))
        r_vals.append(na4(r, out[0]))
    k = float(np.mean((base - base.mean()) ** 4) / var1**2)
    assert r_vals[0] == pytest.approx(k, rel=1e-10)
    assert r_vals[2] == pytest.approx(16 * k / ((1 + 1 + 4) / 3) ** 2, rel=1e-10)
    # the baseline (2 records) is held: NA4* of the third = 16 k
    assert ens.baseline_residual_var == pytest.approx(var1, rel=1e-12)


def _gear_signal(fault: bool, *, seconds: float = 1.0, f1: float = 20.0, z: int = 16, seed: int = 0):
    """Healthy mesh (two harmonics, a shaft line, noise), or with a once-per-revolution impulse
    train (a localized tooth fault: a 3 kHz ring for 0.4 % of a revolution); scaled to equal RMS."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * FS)) / FS
    x = np.cos(2 * np.pi * z * f1 * t) + 0.4 * np.cos(2 * np.pi * 2 * z * f1 * t + 0.5) + 0.2 * np.cos(2 * np.pi * f1 * t)
    x = x + 0.05 * rng.standard_normal(len(t))
    if fault:
        ph = (f1 * t) % 1.0
        x = x + 0.8 * np.exp(-(((ph - 0.3) / 0.004) ** 2)) * np.cos(2 * np.pi * 3000 * t)
    return x / np.sqrt(np.mean(x * x))


def test_localized_fault_raises_fm4_na4_m6a_at_equal_rms():
    out = {}
    for fault in (False, True):
        tsa = time_synchronous_average(_gear_signal(fault), FS, shaft_hz=20.0)
        out[fault] = gear_indicators(gear_signals(tsa.signal, 16))
    healthy, faulty = out[False], out[True]
    assert healthy["fm4"] == pytest.approx(3.0, abs=0.5)  # Gaussian-like difference signal
    assert faulty["fm4"] > 5 * healthy["fm4"]
    assert faulty["na4"] > 5 * healthy["na4"]
    assert faulty["m6a"] > 20 * healthy["m6a"]
    assert faulty["tsa_rms"] == pytest.approx(healthy["tsa_rms"], rel=0.05)


def test_tsa_averages_out_what_is_not_locked_to_the_shaft():
    # A tone at 1234.5 Hz (not a multiple of 20 Hz) averages down as 1/R over R revolutions.
    t = np.arange(int(5 * FS)) / FS
    x = np.cos(2 * np.pi * 320.0 * t) + np.cos(2 * np.pi * 1234.5 * t)
    tsa = time_synchronous_average(x, FS, shaft_hz=20.0)
    assert tsa.revolutions == 99
    sig = gear_signals(tsa.signal, 16)
    assert sig.mesh_amplitudes[0] == pytest.approx(1.0, rel=1e-4)
    assert np.max(np.abs(sig.residual)) < 0.05


# -- order domain -----------------------------------------------------------------------------
def test_run_up_orders_come_back_within_a_hundredth():
    # 0 -> 5000 rpm linear over 10 s (paper a §4.3's run-up shape, slower); orders 1, 7.5, 23, 46.
    duration = 10.0
    t = np.arange(int(duration * FS)) / FS
    ph = shaft_phase(t, [0.0, duration], [0.0, 5000 * math.pi / 30])
    rng = np.random.default_rng(5)
    x = (
        np.cos(23 * ph)
        + 0.5 * np.cos(46 * ph + 0.3)
        + 0.3 * np.cos(ph)
        + 0.2 * np.cos(7.5 * ph)
        + 0.1 * rng.standard_normal(len(t))
    )
    spec = order_spectrum(x, FS, ph, samples_per_rev=256)
    for order, amp in ((1.0, 0.3), (7.5, 0.2), (23.0, 1.0), (46.0, 0.5)):
        got_order, got_amp = spec.line(order)
        assert got_order == pytest.approx(order, abs=0.01)
        assert got_amp == pytest.approx(amp, rel=0.03)


def test_order_map_tracks_the_mesh_order_through_the_run_up():
    duration = 6.0
    t = np.arange(int(duration * FS)) / FS
    ph = shaft_phase(t, [0.0, duration], [0.0, 5000 * math.pi / 30])
    x = 2.0 * np.cos(23 * ph)
    m = rpm_order_map(x, FS, ph, samples_per_rev=128, revs_per_frame=16)
    # each frame's mean speed is the run-up's speed at the frame's centre (linear run-up)
    np.testing.assert_allclose(m.rpm[1:], 5000 * m.time_s[1:] / duration, rtol=0.01)
    track = order_tracks(m, [23.0])[23.0]
    np.testing.assert_allclose(track[2:], 2.0, rtol=0.01)


def test_anti_alias_filter_keeps_out_of_band_tones_out_of_the_order_spectrum():
    # A fixed 6 kHz tone: at 64 samples/rev the order Nyquist (32) is below 6 kHz over most of a
    # 0 -> 3000 rpm run-up, so without the filter it folds into the orders.
    duration = 8.0
    t = np.arange(int(duration * FS)) / FS
    ph = shaft_phase(t, [0.0, duration], [60.0 * math.pi / 30, 3000 * math.pi / 30])
    x = np.cos(10 * ph) + np.cos(2 * np.pi * 6000.0 * t)
    clean = order_spectrum(x, FS, ph, samples_per_rev=64, anti_alias=True)
    raw = order_spectrum(x, FS, ph, samples_per_rev=64, anti_alias=False)
    away = np.abs(clean.order - 10) > 1
    assert np.max(clean.amplitude[away]) < 0.01
    assert np.max(raw.amplitude[away]) > 0.02
    assert clean.line(10.0)[1] == pytest.approx(1.0, rel=0.02)


def test_angular_resample_rejects_a_shaft_turning_backwards():
    with pytest.raises(ValueError, match="backwards"):
        angular_resample(np.zeros(100), FS, np.r_[np.linspace(0, 10, 50), np.linspace(9, 20, 50)], samples_per_rev=16)


# -- speed ------------------------------------------------------------------------------------
def test_speed_from_tach_pulses():
    # One pulse per rev at 1200 rpm: edges every 50 ms; speed 40 pi rad/s.
    t = np.arange(int(2 * FS)) / FS
    pulses = ((20.0 * t) % 1.0 < 0.1).astype(float) * 5.0
    est = speed_from_tach(pulses, FS)
    np.testing.assert_allclose(est.rpm, 1200.0, rtol=2e-3)
    assert np.all(est.confidence > 0.99)
    ph = tach_phase(pulses, FS)
    assert (ph[-1] - ph[0]) / (2 * math.pi) == pytest.approx(len(t) / FS * 20.0, rel=2e-3)


def test_tacholess_speed_follows_a_run_up_with_confidence():
    # Mesh of a 16-tooth pinion, 600 -> 1500 rpm over 4 s, with noise at 20 dB SNR.
    duration = 4.0
    t = np.arange(int(duration * FS)) / FS
    rpm = 600 + 900 * t / duration
    ph = shaft_phase(t, t, rpm * math.pi / 30)
    x = np.cos(16 * ph) + 0.07 * np.random.default_rng(6).standard_normal(len(t))
    est = tacholess_speed(x, FS, teeth=16, speed_range_rpm=(300, 2000), frame_s=0.2)
    truth = np.interp(est.time_s, t, rpm)
    np.testing.assert_allclose(est.rpm, truth, rtol=0.005)
    assert np.median(est.confidence) > 0.9
    noise = tacholess_speed(np.random.default_rng(7).standard_normal(len(t)), FS, teeth=16, speed_range_rpm=(300, 2000))
    assert np.median(noise.confidence) < np.median(est.confidence) - 0.2


# -- spectral ---------------------------------------------------------------------------------
def test_parseval_between_welch_psd_and_rms():
    # The PSD integrates to the variance: exactly for the periodogram, within 1 % for Welch.
    rng = np.random.default_rng(8)
    t = np.arange(int(10 * FS)) / FS
    x = rng.standard_normal(len(t)) + 2 * np.sin(2 * np.pi * 320 * t) + 0.5
    f, p = welch_psd(x, fs_hz=FS)
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(np.var(x), rel=0.01)
    _, pp = power_spectrum(x - x.mean(), fs_hz=FS)
    assert np.sum(pp) == pytest.approx(np.var(x), rel=1e-10)


def test_band_rms_of_tone_and_noise():
    t = np.arange(20000) / FS
    x = 3.0 * np.sin(2 * np.pi * 1000.0 * t)
    from features import amplitude_spectrum

    f, a = amplitude_spectrum(x, fs_hz=FS)
    got = band_rms(f, a, [[800, 1200], [2000, 3000], [0, 10001]])[0]
    assert got[0] == pytest.approx(3.0 / math.sqrt(2), rel=1e-9)  # tone inside: A / sqrt 2
    assert got[1] < 1e-9
    n = np.random.default_rng(9).standard_normal((50, 20000))
    f, a = amplitude_spectrum(n, fs_hz=FS)
    assert np.mean(band_rms(f, a, [[0, 10001]])[:, 0] ** 2) == pytest.approx(1.0, rel=0.01)  # unit variance


def test_sidebands_and_ser():
    # mesh 320 Hz, amplitude-modulated by the 20 Hz shaft with index 0.2: sidebands 0.1 each.
    t = np.arange(20000) / FS
    x = (1 + 0.2 * np.cos(2 * np.pi * 20 * t)) * np.cos(2 * np.pi * 320 * t)
    from features import amplitude_spectrum

    f, a = amplitude_spectrum(x, fs_hz=FS)
    assert sideband_energy_ratio(f, a[0] if a.ndim > 1 else a, 320.0, 20.0, orders=6) == pytest.approx(0.2, rel=1e-6)


def test_window_sidebands_equal_the_pure_functions():
    # the extractor's one merged line search gives what sideband_lines, sideband_energy_ratio and
    # interpolated_line give on their own (AM mesh at 320 Hz by both shafts: 20 Hz and 20*16/27 Hz)
    from features import amplitude_spectrum
    from features.spectral import sideband_lines
    from features.window import WindowHistory, spectrum_step, speed_step

    t = np.arange(20000) / FS
    fg = 20.0 * 16 / 27
    x = (1 + 0.2 * np.cos(2 * np.pi * 20 * t)) * (1 + 0.1 * np.cos(2 * np.pi * fg * t)) * np.cos(2 * np.pi * 320.4 * t)
    s = FeatureSettings(measured_teeth=16, mate_teeth=27, groups=("mesh", "sidebands"), sideband_orders=2)
    w = spectrum_step(x, FS, s)
    out = speed_step(w, FS, 20.0 * 2 * np.pi, s, WindowHistory())
    f, a = amplitude_spectrum(x, fs_hz=FS)
    # the window's Hann spectrum comes from its plain FFT by three taps: the time-domain window's to rounding
    np.testing.assert_allclose(w.amplitude, a, rtol=0, atol=1e-14 * a.max())
    a = w.amplitude
    for shaft, fr in (("pinion", 20.0), ("gear", fg)):
        lower, upper, _ = sideband_lines(a, 1.0, 320.0, fr, harmonics=np.arange(1, 6), orders=2)
        assert [out[f"sb_{shaft}_h1_m{n}_amp"] for n in (1, 2)] == lower[0].tolist()
        assert [out[f"sb_{shaft}_h1_p{n}_amp"] for n in (1, 2)] == upper[0].tolist()
        assert [out[f"sb_{shaft}_h{h}_amp"] for h in range(1, 6)] == pytest.approx((lower + upper).sum(axis=1), rel=1e-15)
        assert out[f"ser_{shaft}"] == pytest.approx(sideband_energy_ratio(f, a, 320.0, fr, orders=2), rel=1e-15)
    from features.mesh import mesh_search_half_width_hz

    line = interpolated_line(f, a, 320.0, half_width_hz=mesh_search_half_width_hz(320.0, 1.0))
    assert out["mesh_measured_hz"] == np.ravel(line.frequency_hz)[0] and out["mesh_h1_amp"] == np.ravel(line.amplitude)[0]
    assert out["mesh_measured_hz"] == pytest.approx(320.4, abs=0.01)


def test_hunting_tooth_frequency_paper_a():
    # research notes §7.1: paper a's pair 23/75 at 1916.67 Hz mesh -> 1.111 Hz (1725 mesh cycles).
    assert hunting_tooth_frequency_hz(1916.67, 23, 75) == pytest.approx(1916.67 / 1725, rel=1e-12)
    assert hunting_tooth_frequency_hz(1916.67, 23, 75) == pytest.approx(1.111, abs=1e-3)


def test_cepstrum_shows_the_sideband_spacing_as_a_rahmonic():
    t = np.arange(20000) / FS
    x = sum(np.cos(2 * np.pi * (1000 + 25 * k) * t) for k in range(-10, 11))
    q, c = cepstrum(x, fs_hz=FS)
    lo = int(0.002 * FS)
    peak_q = q[lo + int(np.argmax(c[lo : len(c) // 2]))]
    assert peak_q == pytest.approx(1 / 25.0, abs=2 / FS)


# -- envelope and bearings --------------------------------------------------------------------
def test_bearing_frequencies_cwru_6205():
    # Case Western Reserve University bearing data centre, SKF 6205-2RS drive-end bearing:
    # defect frequencies (multiples of shaft speed) BPFI 5.4152, BPFO 3.5848, FTF 0.39828, BSF 2.3570.
    b = bearing_frequencies(1.0, rolling_elements=9, ball_diameter_mm=7.94, pitch_diameter_mm=39.04)
    assert b.bpfi == pytest.approx(5.4152, abs=5e-4)
    assert b.bpfo == pytest.approx(3.5848, abs=5e-4)
    assert b.ftf == pytest.approx(0.39828, abs=5e-4)
    assert b.bsf == pytest.approx(2.3570, abs=5e-4)


def _outer_race_signal(seconds: float = 2.0, seed: int = 10):
    """Impacts at BPFO ringing a 4 kHz resonance, buried under a mesh tone and noise."""
    rng = np.random.default_rng(seed)
    shaft = 1797 / 60
    bpfo = bearing_frequencies(shaft, rolling_elements=9, ball_diameter_mm=7.94, pitch_diameter_mm=39.04).bpfo
    n = int(seconds * FS)
    t = np.arange(n) / FS
    impulses = np.zeros(n)
    times = np.arange(0.01, seconds, 1 / bpfo) + 1e-4 * rng.standard_normal(len(np.arange(0.01, seconds, 1 / bpfo)))
    impulses[(times * FS).astype(int)] = 1.0
    ring = np.exp(-np.arange(200) / FS * 800) * np.sin(2 * np.pi * 4000 * np.arange(200) / FS)
    x = np.convolve(impulses, ring)[:n] * 3.0 + 2.0 * np.cos(2 * np.pi * 28 * shaft * t) + 0.3 * rng.standard_normal(n)
    return x, shaft, bpfo


def test_kurtogram_finds_the_impact_band_and_envelope_shows_bpfo():
    x, _, bpfo = _outer_race_signal()
    kg = kurtogram(x, FS, max_level=6)
    assert kg.band_hz[0] <= 4000 <= kg.band_hz[1]  # the ring's resonance, not the mesh tone at 838 Hz
    assert kg.best_kurtosis > 1.0
    f, a = envelope_spectrum(x, FS, band_hz=kg.band_hz)
    k = int(np.argmax(a[(f > 20) & (f < 500)])) + int(np.searchsorted(f, 20, side="right"))
    assert f[k] == pytest.approx(bpfo, abs=1.0)  # 0.5 Hz bins over 2 s
    # Without demodulation the mesh tone dominates and BPFO is not the strongest low line.
    f2, a2 = envelope_spectrum(np.cos(2 * np.pi * 838 * np.arange(len(x)) / FS) + 0.01 * x, FS)
    assert abs(f2[np.argmax(a2[1:]) + 1] - bpfo) > 5


def test_kurtogram_of_gaussian_noise_is_near_zero():
    # SK of stationary Gaussian noise is 0 (Antoni 2006).
    x = np.random.default_rng(11).standard_normal(200000)
    kg = kurtogram(x, FS, max_level=5)
    for sk in kg.kurtosis:
        assert np.nanmax(np.abs(sk)) < 0.25
    # and -1 for a pure tone (constant envelope) in the band that holds it
    t = np.arange(200000) / FS
    kg = kurtogram(np.sin(2 * np.pi * 1234.5 * t), FS, max_level=3)
    assert kg.kurtosis[0][0] == pytest.approx(-1.0, abs=1e-3)  # level 1, band 0-5 kHz


# -- ISO 20816 --------------------------------------------------------------------------------
def test_velocity_from_acceleration_and_band_limits():
    t = np.arange(int(2 * FS)) / FS
    a = 10 * np.sin(2 * np.pi * 100 * t) + 50 * np.sin(2 * np.pi * 3000 * t)  # 3 kHz is out of band
    v = 10 / (2 * math.pi * 100) / math.sqrt(2) * 1e3  # analytic: A / (2 pi f) / sqrt 2, in mm/s
    assert velocity_rms_mm_s(a, fs_hz=FS) == pytest.approx(v, rel=1e-9)


def test_iso_zones_from_the_tables():
    # ISO 10816-3 group 2 rigid: A/B 1.4, B/C 2.8, C/D 4.5 mm/s; ISO 20816-9 class II: 3.15/5.0/8.0.
    g2 = ISO20816_3_ZONES[(2, "rigid")]
    assert [zone(v, g2) for v in (1.0, 1.4, 2.0, 3.0, 4.6)] == ["A", "B", "B", "C", "D"]
    assert [zone(v, ISO20816_9_CLASS_II) for v in (3.0, 3.2, 5.1, 9.0)] == ["A", "B", "C", "D"]
    assert ISO20816_3_ZONES[(1, "flexible")] == (3.5, 7.1, 11.0)
    assert zone(math.nan, g2) == ""


# -- tracking a 0.5 % shift ---------------------------------------------------------------------
def _resonant_noise(f_r: float, zeta: float, seconds: float, seed: int) -> np.ndarray:
    """White noise through a 2nd-order resonance at f_r (bilinear, prewarped), unit variance, plus
    white noise at 20 dB below it (SNR 20 dB)."""
    from scipy import signal

    rng = np.random.default_rng(seed)
    w = 2 * FS * math.tan(math.pi * f_r / FS)  # prewarped so the digital resonance is at f_r
    b, a = signal.bilinear([2 * zeta * w, 0], [1, 2 * zeta * w, w * w], fs=FS)
    y = signal.lfilter(b, a, rng.standard_normal(int(seconds * FS) + 4000))[4000:]
    y /= np.std(y)
    return y + 0.1 * rng.standard_normal(len(y))


def test_mesh_line_and_resonance_resolve_a_half_percent_shift_in_one_second_windows():
    # Mesh 320 Hz and a housing mode at 3000 Hz (zeta 0.01), 20 dB SNR; then both 0.5 % lower.
    cfg = dict(
        accel_channels=("a",), settings=FeatureSettings(measured_teeth=16, resonance_band_hz=(2500.0, 3500.0)), overlap=0.0
    )
    est = {}
    for shift in (1.0, 0.995):
        t = np.arange(int(10 * FS)) / FS
        mesh = np.cos(2 * np.pi * 320.0 * shift * t)
        x = mesh + 0.1 * np.random.default_rng(12).standard_normal(len(t)) + 0.3 * _resonant_noise(3000.0 * shift, 0.01, 10, 13)
        frames = extract_features(ExtractorConfig(**cfg, constant_speed_rad_s=1200 * math.pi / 30), {"a": (0, FS, x)})
        est[shift] = (
            np.array([f.channels["a"]["mesh_shift_rel"] for f in frames]),
            np.array([f.channels["a"]["resonance_hz"] for f in frames]),
        )
    mesh_hi, res_hi = est[1.0]
    mesh_lo, res_lo = est[0.995]
    assert np.max(np.abs(mesh_hi)) < 2e-4 and np.max(np.abs(mesh_lo + 0.005)) < 2e-4
    # every window on its own tells the two apart: the spreads are far below the 15 Hz shift
    assert np.mean(res_hi) == pytest.approx(3000.0, rel=2e-3)
    assert np.mean(res_lo) / np.mean(res_hi) == pytest.approx(0.995, abs=1e-3)
    assert np.max(res_lo) < np.min(res_hi)
    # one window against one window: the 15 Hz shift is over 3 standard deviations of their difference
    assert np.mean(res_hi) - np.mean(res_lo) > 3 * math.hypot(np.std(res_hi), np.std(res_lo))


# -- the extractor ------------------------------------------------------------------------------
FULL = dict(
    accel_channels=("a",),
    settings=FeatureSettings(
        measured_teeth=16,
        mate_teeth=27,
        groups=ALL_GROUPS,
        resonance_band_hz=(2500.0, 3500.0),
        bearings=(BearingSpec("input", "pinion", 9, 7.94, 39.04),),
        kurtogram_levels=5,
        baseline_records=3,
    ),
)


def _same(a: dict[str, float], b: dict[str, float]) -> bool:
    """Equal keys in equal order, and bit-equal values (NaN equal to NaN)."""
    return list(a) == list(b) and all(a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])) for k in a)


def test_every_group_streams_identically_to_batch():
    x = np.concatenate([_gear_signal(False, seconds=4, seed=1), _gear_signal(True, seconds=4, seed=2)])
    speed_t = np.arange(0, 8.5, 0.1) * 1e9
    speed_v = np.full(len(speed_t), 1200 * math.pi / 30)
    cfg = ExtractorConfig(**FULL, scalar_channels=("speed",), speed_channel="speed")
    batch = extract_features(cfg, {"a": (0, FS, x)}, {"speed": (speed_t.astype(np.int64), speed_v)})
    ex = StreamingExtractor(cfg)
    got = []
    sent = 0
    for i in range(0, len(x), 1777):
        ex.add_samples("a", round(i * 1e9 / FS), FS, x[i : i + 1777])
        k = int(np.searchsorted(speed_t, i * 1e9 / FS + 0.3e9))  # speed arrives a little ahead
        if k > sent:
            ex.add_scalars("speed", speed_t[sent:k].astype(np.int64), speed_v[sent:k])
            sent = k
        got += list(ex.frames())
    ex.add_scalars("speed", speed_t[sent:].astype(np.int64), speed_v[sent:])
    got += ex.flush()
    assert len(got) == len(batch) == 15
    names = indicator_names(cfg.settings)
    for a, b in zip(batch, got, strict=True):
        assert list(a.channels["a"]) == names
        assert _same(a.channels["a"], b.channels["a"])  # bit for bit
        assert _same(a.operating, b.operating)
    # the fault in the second half shows in the gear indicators of the pinion
    fm4_series = [f.channels["a"]["pinion_fm4"] for f in batch]
    assert min(fm4_series[9:]) > 3 * max(fm4_series[:6])
    # NA4 against the run history grows while NA4* holds the healthy baseline
    assert batch[-1].channels["a"]["pinion_na4_star"] > batch[-1].channels["a"]["pinion_na4"]


def test_tacholess_speed_source_in_the_extractor():
    t = np.arange(int(3 * FS)) / FS
    x = np.cos(2 * np.pi * 16 * 20.5 * t) + 0.05 * np.random.default_rng(14).standard_normal(len(t))
    sixteen = FeatureSettings(measured_teeth=16)
    cfg = ExtractorConfig(accel_channels=("a",), settings=sixteen, speed_source="vibration", tacholess_range_rpm=(600, 1800))
    frames = extract_features(cfg, {"a": (0, FS, x)})
    for f in frames:
        assert f.operating["speed_rad_s"] * 30 / math.pi == pytest.approx(20.5 * 60, rel=1e-4)
        assert f.operating["speed_confidence"] > 0.9
    with pytest.raises(ValueError, match="tacholess_range_rpm"):
        ExtractorConfig(accel_channels=("a",), settings=sixteen, speed_source="vibration")


def _run_up(seconds: float, rpm0: float, rpm1: float, *, missing_pulse_at_s: float | None = None):
    """A shaft-locked signal through a linear run-up, with its 1-pulse/rev TTL tach (0/5 V, high
    for the first tenth of each revolution) and 10 Hz speed samples.

    The vibration is cos(23 theta) + 0.5 cos(46 theta) + a once-per-rev ring, theta the exact
    shaft angle (the integral of the linear speed), so its TSA is known in closed form."""
    t = np.arange(int(seconds * FS)) / FS
    w0, w1 = rpm0 * math.pi / 30, rpm1 * math.pi / 30
    theta = w0 * t + 0.5 * (w1 - w0) / seconds * t * t
    x = np.cos(23 * theta) + 0.5 * np.cos(46 * theta)
    rev_frac = np.mod(theta / (2 * np.pi), 1.0)
    tach = np.where(rev_frac < 0.1, 5.0, 0.0)
    if missing_pulse_at_s is not None:
        k = int(missing_pulse_at_s * FS)
        rev = np.floor(theta / (2 * np.pi))
        tach[rev == rev[k]] = 0.0
    speed_t = np.arange(0.0, seconds + 0.1, 0.1)
    speed_v = w0 + (w1 - w0) * np.minimum(speed_t, seconds) / seconds
    return x, tach, (np.round(speed_t * 1e9).astype(np.int64), speed_v)


TSA_ONLY = FeatureSettings(measured_teeth=23, groups=("time", "tsa"), tsa_harmonics=1, baseline_records=2)


def test_tach_channel_gives_the_speed_and_streams_identically_to_batch():
    # 1200 -> 1500 rpm over 6 s: each 1 s window's mean speed is the speed at its centre
    x, tach, _ = _run_up(6.0, 1200.0, 1500.0)
    cfg = ExtractorConfig(accel_channels=("a",), settings=TSA_ONLY, speed_source="tach", tach_channel="tach")
    batch = extract_features(cfg, {"a": (0, FS, x), "tach": (0, FS, tach)})
    assert len(batch) == 11
    for f in batch:
        centre_s = (f.start_ns + f.end_ns) / 2e9
        rpm = f.operating["speed_rad_s"] * 30 / math.pi
        # the mean over whole pulse intervals: within 0.1 % of the linear law at the window centre
        assert rpm == pytest.approx(1200 + 300 * centre_s / 6, rel=1e-3)
        assert f.operating["speed_confidence"] == 1.0
    ex = StreamingExtractor(cfg)
    got = []
    for i in range(0, len(x), 1531):
        ex.add_samples("a", round(i * 1e9 / FS), FS, x[i : i + 1531])
        ex.add_samples("tach", round(i * 1e9 / FS), FS, tach[i : i + 1531])
        got += list(ex.frames())
    got += ex.flush()
    assert len(got) == len(batch)
    for a, b in zip(batch, got, strict=True):
        assert _same(a.channels["a"], b.channels["a"])  # bit for bit
        assert _same(a.operating, b.operating)


def test_a_missed_tach_pulse_lowers_the_confidence():
    x, tach, _ = _run_up(3.0, 1200.0, 1200.0, missing_pulse_at_s=1.7)
    cfg = ExtractorConfig(accel_channels=("a",), settings=TSA_ONLY, speed_source="tach", tach_channel="tach")
    conf = [f.operating["speed_confidence"] for f in extract_features(cfg, {"a": (0, FS, x), "tach": (0, FS, tach)})]
    # windows [0,1], [0.5,1.5], [1,2], [1.5,2.5], [2,3]: the 2-rev interval around 1.7 s is 100 % off
    assert conf == [1.0, 1.0, 0.0, 0.0, 1.0]


@pytest.mark.parametrize("source", ["tach", "channel"])
def test_tsa_follows_the_shaft_angle_through_a_run_up(source):
    # 600 -> 1500 rpm in 4 s: +/-10 % speed change inside a 1 s window. Following the angle, the TSA
    # holds the whole shaft-locked signal: rms sqrt((1 + 0.25) / 2) = 0.7906 (closed form); the
    # uniform angle of the window's mean speed smears the 23rd and 46th orders out of it.
    x, tach, (st, sv) = _run_up(4.0, 600.0, 1500.0)
    follow = ExtractorConfig(
        accel_channels=("a",),
        settings=TSA_ONLY,
        scalar_channels=("speed",),
        speed_channel="speed",
        speed_source=source,
        tach_channel="tach",
    )
    high = {"a": (0, FS, x), "tach": (0, FS, tach)}
    frames = extract_features(follow, high, {"speed": (st, sv)})
    rms = [f.channels["a"]["pinion_tsa_rms"] for f in frames]
    assert rms == pytest.approx([math.sqrt(0.625)] * len(frames), rel=0.005)  # measured: tach 0.2 %, channel 4e-5
    # the same run-up with only the window's mean speed (the speed treated as constant):
    mean_only = [
        time_synchronous_average(x[k * 10000 : k * 10000 + 20000], FS, shaft_hz=f.operating["speed_rad_s"] / (2 * np.pi))
        for k, f in enumerate(frames)
    ]
    assert max(float(np.sqrt(np.mean(m.signal**2))) for m in mean_only) < 0.3  # measured 0.16-0.25


def test_feature_settings_reject_unknown_groups_and_bad_bands():
    with pytest.raises(ValueError, match="unknown feature group"):
        FeatureSettings(measured_teeth=16, groups=("time", "wavelets"))
    with pytest.raises(ValueError, match="low < high"):
        FeatureSettings(measured_teeth=16, bands_hz=((1200.0, 800.0),))


def test_the_kurtogram_without_taper_where_its_bands_are_wide():
    # strong mesh tones that do not fit the record whole (a jump at the seam) over noise: with
    # bands of >= 512 envelope samples (levels 1-4 of a 20000-sample window), the untapered
    # spectrum gives the tapered kurtogram's band and its SK within 0.05 or 1 % (features.envelope)
    from features.envelope import UNTAPERED_MIN_SAMPLES

    rng = np.random.default_rng(11)
    t = np.arange(20000) / FS
    x = sum(3.0 / h * np.sin(2 * np.pi * h * 323.7 * t + h) for h in range(1, 6)) + 0.3 * rng.standard_normal(20000)
    x[7000:7040] += 4.0 * np.sin(2 * np.pi * 6000 * t[:40])  # one burst: a band to find
    spec = np.fft.rfft(x)
    tapered, plain = kurtogram(x, FS, max_level=4), kurtogram(x, FS, max_level=4, spectrum=spec)
    assert 10000 // 2**4 >= UNTAPERED_MIN_SAMPLES
    assert plain.band_hz == tapered.band_hz and plain.best_level == tapered.best_level
    for a, b in zip(plain.kurtosis, tapered.kurtosis, strict=True):
        np.testing.assert_allclose(a, b, atol=0.05, rtol=0.01)
    # narrower bands keep the taper: the spectrum given is not used
    deep = kurtogram(x, FS, max_level=7, spectrum=spec)
    for a, b in zip(deep.kurtosis, kurtogram(x, FS, max_level=7).kurtosis, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("n", [20000, 19999])
def test_the_cepstrum_at_a_few_quefrencies_equals_the_inverse_fft(n):
    from features._kernels import cepstrum_at
    from features.spectral import cepstrum_of_spectrum, log_magnitude

    mag = np.abs(np.fft.rfft(np.random.default_rng(12).standard_normal(n)))
    q = np.array([3.0, 998, 999, 1000, 1001, 1002, 1688, n // 2 - 1])
    want = cepstrum_of_spectrum(mag, n)[q.astype(int)]
    np.testing.assert_allclose(cepstrum_at(log_magnitude(mag), n, q), want, rtol=0, atol=1e-12)


def test_gear_indicators_come_in_the_names_order():
    from features.settings import GEAR_INDICATORS

    t = np.arange(2048) / 2048
    sig = gear_signals(np.sin(2 * np.pi * 16 * t) + 0.1 * np.sin(2 * np.pi * 5 * t), 16)
    assert tuple(gear_indicators(sig)) == GEAR_INDICATORS
