"""Feature oracles (analytic values) and the streaming extractor against the batch path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from features import (
    ExtractorConfig,
    StreamingExtractor,
    amplitude_spectrum,
    crest_factor,
    expected_mesh_frequency_hz,
    extract_features,
    interpolated_line,
    kurtosis,
    peak,
    power_spectrum,
    rms,
    standard_deviation,
)
from features.settings import FeatureSettings

FS = 20000.0


@pytest.mark.parametrize("amplitude", [1e-3, 1.0, 37.5])
@pytest.mark.parametrize("freq", [320.0, 1234.5])
def test_sine_rms_is_a_over_root_two(amplitude, freq):
    # Analytic: RMS of A sin(wt) over whole periods is A / sqrt(2). 1234.5 Hz x 2 s is whole.
    t = np.arange(int(2 * FS)) / FS
    x = amplitude * np.sin(2 * np.pi * freq * t + 0.3)
    assert rms(x) == pytest.approx(amplitude / math.sqrt(2), rel=1e-6)
    assert standard_deviation(x) == pytest.approx(amplitude / math.sqrt(2), rel=1e-6)
    assert crest_factor(x) == pytest.approx(math.sqrt(2), rel=1e-4)
    assert kurtosis(x) == pytest.approx(1.5, rel=1e-6)  # sine: m4/m2^2 = (3/8)/(1/4)
    assert peak(x) == pytest.approx(amplitude, rel=1e-4)


def test_gaussian_noise_kurtosis_is_three():
    # Normal distribution: m4 / m2^2 = 3; with 2e6 samples the standard error is sqrt(24/n) ~ 0.0035.
    x = np.random.default_rng(7).standard_normal(2_000_000) * 2.5 + 1.0
    assert kurtosis(x) == pytest.approx(3.0, abs=0.02)
    assert standard_deviation(x) == pytest.approx(2.5, rel=5e-3)
    assert rms(x) == pytest.approx(math.sqrt(2.5**2 + 1.0), rel=5e-3)


def test_rms_scales_with_gain():
    x = np.random.default_rng(1).standard_normal(5000)
    for k in (-3.0, 0.5, 10.0):
        assert rms(k * x) == pytest.approx(abs(k) * rms(x), rel=1e-12)


def test_parseval_power_spectrum_sums_to_mean_square():
    rng = np.random.default_rng(3)
    for n in (20000, 20001):
        x = rng.standard_normal(n) + 0.4 * np.sin(np.arange(n) * 0.1) + 0.7
        _, p = power_spectrum(x, fs_hz=FS)
        assert np.sum(p) == pytest.approx(np.mean(x * x), rel=1e-10)


def test_amplitude_spectrum_reads_a_tone_on_a_bin():
    t = np.arange(20000) / FS
    f, a = amplitude_spectrum(3.0 * np.cos(2 * np.pi * 500.0 * t), fs_hz=FS)
    assert f[np.argmax(a)] == 500.0
    assert a.max() == pytest.approx(3.0, rel=1e-9)


@pytest.mark.parametrize("offset_bins", [0.0, 0.13, 0.5, 0.77])
def test_interpolated_line_between_bins(offset_bins):
    # A tone between bins: Grandke's Hann interpolation recovers frequency and amplitude.
    n = 20000
    f0 = 320.0 + offset_bins * FS / n
    t = np.arange(n) / FS
    f, a = amplitude_spectrum(2.0 * np.sin(2 * np.pi * f0 * t), fs_hz=FS)
    line = interpolated_line(f, a, 320.0, half_width_hz=5.0)
    assert float(line.frequency_hz[0]) == pytest.approx(f0, abs=2e-3)
    assert float(line.amplitude[0]) == pytest.approx(2.0, rel=2e-3)


def test_mesh_frequency_is_z_n_over_60():
    # z n / 60: 16 teeth at 1200 rpm -> 320 Hz (paper b rig); 23 teeth at 5000 rpm -> 1916.67 Hz (paper a)
    assert expected_mesh_frequency_hz(1200 * math.pi / 30, teeth=16) == pytest.approx(320.0, rel=1e-12)
    assert expected_mesh_frequency_hz(5000 * math.pi / 30, teeth=23) == pytest.approx(1916.6667, rel=1e-7)


def _signal(duration_s: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * FS)) / FS
    return np.sin(2 * np.pi * 320.0 * t) + 0.4 * np.sin(2 * np.pi * 640.0 * t + 1.0) + 0.1 * rng.standard_normal(len(t))


def _scalars(duration_s: float):
    t = np.arange(0, int(duration_s * 1e9), 100_000_000, dtype=np.int64)
    speed = np.full(len(t), 1200 * math.pi / 30) * (1 + 1e-3 * np.sin(t / 1e9))
    temp = 40.0 + t / 1e9
    return {"speed_rad_s": (t, speed), "oil_c": (t, temp)}


CFG = ExtractorConfig(
    accel_channels=("a",),
    settings=FeatureSettings(measured_teeth=16),
    scalar_channels=("speed_rad_s", "oil_c"),
    speed_channel="speed_rad_s",
)


def test_batch_frames_measure_the_mesh_line():
    frames = extract_features(CFG, {"a": (0, FS, _signal(10.0))}, _scalars(10.0))
    assert len(frames) == 19  # (10 s - 1 s) / 0.5 s + 1
    for fr in frames:
        ch = fr.channels["a"]
        assert ch["mesh_measured_hz"] == pytest.approx(320.0, rel=1e-4)
        assert ch["mesh_h1_amp"] == pytest.approx(1.0, rel=5e-3)
        assert ch["mesh_h2_amp"] == pytest.approx(0.4, rel=1e-2)
        assert abs(ch["mesh_expected_hz"] / 320.0 - 1) <= 1.1e-3
    assert frames[0].operating["oil_c"] == pytest.approx(40.45, abs=1e-9)  # mean of 40.0 ... 40.9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_streaming_equals_batch(seed):
    duration = 8.0
    x = _signal(duration, seed)
    scalars = _scalars(duration)
    batch = extract_features(CFG, {"a": (1000, FS, x)}, {k: (t + 1000, v) for k, (t, v) in scalars.items()})
    rng = np.random.default_rng(seed)
    ex = StreamingExtractor(CFG)
    got = []
    i = 0
    cursor = dict.fromkeys(scalars, 0)
    while i < len(x):
        n = int(rng.integers(1, 7000))
        start_ns = 1000 + round(i * 1e9 / FS)
        for k, (t, v) in scalars.items():  # slow values up to this block's start, in pieces
            j = cursor[k]
            stop = int(np.searchsorted(t + 1000, start_ns, side="right"))
            if stop > j:
                ex.add_scalars(k, t[j:stop] + 1000, v[j:stop])
                cursor[k] = stop
        ex.add_samples("a", start_ns, FS, x[i : i + n])
        got.extend(ex.frames())
        i += n
    for k, (t, v) in scalars.items():
        ex.add_scalars(k, t[cursor[k] :] + 1000, v[cursor[k] :])
    got.extend(ex.flush())
    assert [f.index for f in got] == [f.index for f in batch]
    for a, b in zip(batch, got, strict=True):
        assert (a.start_ns, a.end_ns) == (b.start_ns, b.end_ns)
        assert a.operating == b.operating
        assert a.channels == b.channels  # identical numbers, not merely close


def test_streaming_gap_restarts_on_the_grid():
    x = _signal(6.0)
    ex = StreamingExtractor(
        ExtractorConfig(accel_channels=("a",), settings=FeatureSettings(measured_teeth=16), constant_speed_rad_s=40 * math.pi)
    )
    ex.add_samples("a", 0, FS, x[: int(2.2 * FS)])
    # 0.3 s missing, then the rest
    ex.add_samples("a", round(2.5e9), FS, x[int(2.5 * FS) :])
    frames = ex.flush()
    assert ex.gaps == {"a": 1}
    starts = [f.start_ns / 1e9 for f in frames]
    assert starts[:3] == [0.0, 0.5, 1.0]
    assert 1.5 not in starts and 2.0 not in starts  # would span the gap
    assert starts[3] == 2.5


def test_fused_time_indicators_equal_the_pure_functions():
    from features import time_indicators

    x = np.random.default_rng(4).standard_normal((6, 4096)) * 3 + 0.5
    got = time_indicators(x)
    np.testing.assert_allclose(got["rms"], rms(x), rtol=1e-12)
    np.testing.assert_allclose(got["sd"], standard_deviation(x), rtol=1e-12)
    np.testing.assert_array_equal(got["peak"], peak(x))
    np.testing.assert_allclose(got["crest_factor"], crest_factor(x), rtol=1e-12)
    np.testing.assert_allclose(got["kurtosis"], kurtosis(x), rtol=1e-12)


def test_interpolated_line_several_lines_per_row():
    t = np.arange(20000) / FS
    x = np.stack([np.sin(2 * np.pi * 320.3 * t) + 0.5 * np.sin(2 * np.pi * 640.6 * t), np.sin(2 * np.pi * 100.0 * t)])
    f, a = amplitude_spectrum(x, fs_hz=FS)
    line = interpolated_line(f, a, np.array([[320.0, 640.0], [100.0, np.nan]]), half_width_hz=3.0)
    np.testing.assert_allclose(line.frequency_hz[0], [320.3, 640.6], atol=2e-3)
    np.testing.assert_allclose(line.amplitude[0], [1.0, 0.5], rtol=3e-3)
    assert line.frequency_hz[1, 0] == pytest.approx(100.0, abs=1e-6)
    assert np.isnan(line.frequency_hz[1, 1]) and np.isnan(line.amplitude[1, 1])
