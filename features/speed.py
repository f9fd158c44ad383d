"""Shaft speed: from a tachometer pulse train, or from the vibration itself (tacholess).

Tacholess estimation follows the mesh-frequency ridge through a short-time spectrum: the
strongest line in the band the speed range allows, then frame by frame the strongest line within
a few bins of the last one (the ridge cannot jump), each refined to a fraction of a bin. The
confidence of a frame (and of a window's tacholess speed in the extractor) is
:func:`line_confidence`: ``1 - median / peak`` of the amplitudes within three search half-widths of
the line, near 1 for a clean line far above the floor, near 0 when the "line" is noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from ._kernels import spectral_lines
from .errors import FeaturesError
from .spectral import amplitude_spectrum

__all__ = [
    "SpeedEstimate",
    "interval_confidence",
    "line_confidence",
    "phase_from_edges",
    "rising_edges",
    "speed_from_tach",
    "tach_phase",
    "tacholess_speed",
    "window_speed_from_spectrum",
]


@dataclass(frozen=True, slots=True)
class SpeedEstimate:
    """Shaft speed against time, with a confidence per value (0..1)."""

    time_s: np.ndarray
    speed_rad_s: npt.NDArray[np.float64]
    confidence: np.ndarray

    @property
    def rpm(self) -> np.ndarray:
        return self.speed_rad_s * 30.0 / math.pi


def rising_edges(x: np.ndarray, threshold: float, first_index: int = 0, previous: float | None = None) -> npt.NDArray[np.float64]:
    """Fractional sample indices of the rising crossings of `threshold` in `x`.

    ``x[0]`` has absolute index `first_index`; `previous` is the sample before it (a crossing between
    the two is found too), so a signal cut into blocks gives the same edges as the whole signal.
    An edge between samples i and i + 1 lies at ``i + (threshold - x[i]) / (x[i+1] - x[i])``.
    """
    a = np.asarray(x, dtype=np.float64)
    if previous is not None:
        a = np.concatenate([[previous], a])
        first_index -= 1
    above = a >= threshold
    idx = np.flatnonzero(~above[:-1] & above[1:])
    lo, hi = a[idx], a[idx + 1]
    frac = (threshold - lo) / np.where(hi != lo, hi - lo, 1.0)
    return (idx + first_index) + frac


def _pulse_times(pulses: np.ndarray, fs_hz: float, threshold: float | None) -> np.ndarray:
    level = 0.5 * (float(np.max(pulses)) + float(np.min(pulses))) if threshold is None else threshold
    return rising_edges(pulses, level) / fs_hz


def speed_from_tach(pulses: ArrayLike, fs_hz: float, *, pulses_per_rev: int = 1, threshold: float | None = None) -> SpeedEstimate:
    """Speed from a tachometer pulse train: rising edges located to a fraction of a sample (linear
    interpolation at the threshold, by default half-way between the signal's extremes); the speed of
    each pulse interval is placed at its midpoint. Confidence is 1 where the interval is within 20 %
    of its neighbours' median (a missed or extra pulse gives a lower value)."""
    x = np.asarray(pulses, dtype=np.float64)
    if pulses_per_rev < 1:
        raise FeaturesError(f"{pulses_per_rev=} must be >= 1")
    edges = _pulse_times(x, fs_hz, threshold)
    if len(edges) < 2:
        raise FeaturesError(f"the tach signal has {len(edges)} rising edge(s); at least 2 are needed for a speed")
    dt = np.diff(edges)
    speed = 2.0 * math.pi / (pulses_per_rev * dt)
    return SpeedEstimate(0.5 * (edges[1:] + edges[:-1]), speed, interval_confidence(dt))


def interval_confidence(dt: np.ndarray) -> np.ndarray:
    """Confidence of each tach pulse interval: 1 within 20 % of the median of it and its four
    neighbours, falling linearly to 0 at 40 % off (a missed or an extra pulse)."""
    d: npt.NDArray[np.float64] = np.asarray(dt, dtype=np.float64)
    med: npt.NDArray[np.float64] = np.median(np.lib.stride_tricks.sliding_window_view(np.pad(d, 2, mode="edge"), 5), axis=1)
    return np.clip(1.0 - np.maximum(np.abs(d / med - 1.0) - 0.2, 0.0) / 0.2, 0.0, 1.0)


def tach_phase(pulses: ArrayLike, fs_hz: float, *, pulses_per_rev: int = 1, threshold: float | None = None) -> np.ndarray:
    """Shaft angle (rad) at every sample from the tach pulses (see :func:`phase_from_edges`), zero at
    the first pulse."""
    x = np.asarray(pulses, dtype=np.float64)
    return phase_from_edges(_pulse_times(x, fs_hz, threshold), np.arange(len(x)) / fs_hz, pulses_per_rev=pulses_per_rev)


def phase_from_edges(edges_s: ArrayLike, time_s: ArrayLike, *, pulses_per_rev: int = 1) -> np.ndarray:
    """Shaft angle (rad) at `time_s` from tach pulse times `edges_s`: 2 pi / pulses_per_rev per pulse,
    zero at the first, monotone cubic (PCHIP) in between and for one interval beyond the first and
    last pulse, linear farther out.

    Examples
    --------
    Pulses every 0.1 s, one per revolution: half-way between two pulses the shaft is half a turn on.

    >>> float(phase_from_edges([0.0, 0.1, 0.2, 0.3], [0.15])[0] / (2 * np.pi))
    1.5
    """
    from scipy.interpolate import PchipInterpolator

    edges = np.asarray(edges_s, dtype=np.float64)
    t = np.asarray(time_s, dtype=np.float64)
    if len(edges) < 3:
        raise FeaturesError(f"{len(edges)} tach pulse(s); at least 3 are needed for a shaft angle")
    if pulses_per_rev < 1:
        raise FeaturesError(f"{pulses_per_rev=} must be >= 1")
    angle = np.arange(len(edges)) * 2.0 * math.pi / pulses_per_rev
    pchip = PchipInterpolator(edges, angle, extrapolate=True)
    # The end pieces extend up to one pulse interval (a window's first and last pulse are at most
    # that far from its ends): their cubic carries the acceleration, where a straight line at the
    # end interval's mean speed would be off by a * dt**2 / 2. Farther out, straight lines.
    h0, h1 = edges[1] - edges[0], edges[-1] - edges[-2]
    lo, hi = edges[0] - h0, edges[-1] + h1
    inside = pchip(np.clip(t, lo, hi))
    d = pchip.derivative()
    inside = np.where(t < lo, inside + (t - lo) * d(lo), inside)
    inside = np.where(t > hi, inside + (t - hi) * d(hi), inside)
    result: np.ndarray = inside
    return result


def window_speed_from_spectrum(
    freq_hz: np.ndarray, amplitude: np.ndarray, *, teeth: int, speed_range_rpm: tuple[float, float], harmonic: int = 1
) -> tuple[float, float]:
    """(speed rad/s, confidence) of one window from the strongest line in the band where mesh
    harmonic `harmonic` of a shaft with `teeth` teeth can lie for `speed_range_rpm`."""
    lo_hz = harmonic * teeth * speed_range_rpm[0] / 60.0
    hi_hz = harmonic * teeth * speed_range_rpm[1] / 60.0
    df = float(freq_hz[1] - freq_hz[0])
    got = spectral_lines(amplitude, df, np.array([0.5 * (lo_hz + hi_hz)]), np.array([0.5 * (hi_hz - lo_hz)]))
    f = float(got[0, 0])
    if not math.isfinite(f):
        return math.nan, 0.0
    return f / (harmonic * teeth) * 2.0 * math.pi, line_confidence(amplitude, f / df, max(int(0.5 * (hi_hz - lo_hz) / df), 2))


def line_confidence(amplitude: np.ndarray, bin_position: float, half_bins: int) -> float:
    """How clearly a spectral line stands out: ``1 - median / peak`` of the amplitudes within three
    search half-widths (`half_bins`) of the line at fractional bin `bin_position`. Near 1 for a clean
    line far above the floor, near 0 when the "line" is noise."""
    k = round(bin_position)
    reach = 3 * max(half_bins, 2)
    local = amplitude[max(k - reach, 1) : k + reach + 1]
    peak = float(amplitude[k]) if 0 <= k < len(amplitude) else 0.0
    return 1.0 - float(np.median(local)) / peak if peak > 0 and len(local) else 0.0


def tacholess_speed(
    x: ArrayLike,
    fs_hz: float,
    *,
    teeth: int,
    speed_range_rpm: tuple[float, float],
    frame_s: float = 0.2,
    hop_s: float | None = None,
    harmonic: int = 1,
    max_jump_rel: float = 0.05,
) -> SpeedEstimate:
    """Speed of the shaft carrying `teeth` teeth from the ridge of mesh harmonic `harmonic`.

    Frames of `frame_s` (Hann, hop `hop_s`, default half a frame); the ridge starts at the frame
    with the strongest line in the allowed band and is followed both ways, each step searching
    within ``max_jump_rel`` of the last frequency (at least 2 bins).
    """
    a = np.asarray(x, dtype=np.float64)
    lo, hi = speed_range_rpm
    if not 0 <= lo < hi:
        raise FeaturesError(f"speed_range_rpm={speed_range_rpm} must be 0 <= low < high")
    n = max(16, round(frame_s * fs_hz))
    hop = max(1, round((hop_s if hop_s is not None else frame_s / 2) * fs_hz))
    if len(a) < n:
        raise FeaturesError(f"{len(a)} samples are fewer than one frame of {n}")
    count = (len(a) - n) // hop + 1
    frames = np.lib.stride_tricks.sliding_window_view(a, n)[::hop][:count]
    _, amp = amplitude_spectrum(frames - frames.mean(axis=1, keepdims=True), fs_hz=fs_hz)
    df = fs_hz / n
    band_lo = harmonic * teeth * lo / 60.0
    band_hi = min(harmonic * teeth * hi / 60.0, fs_hz / 2 - 2 * df)
    b0, b1 = max(int(band_lo / df), 1), int(band_hi / df) + 1
    start = int(np.argmax(np.max(amp[:, b0:b1], axis=1)))
    freq = np.full(count, np.nan)
    conf = np.zeros(count)

    def measure(i: int, centre: float, half: float) -> None:
        got = spectral_lines(amp[i], df, np.array([centre]), np.array([half]))
        freq[i] = got[0, 0]
        conf[i] = line_confidence(amp[i], freq[i] / df, int(half / df))

    measure(start, 0.5 * (band_lo + band_hi), 0.5 * (band_hi - band_lo))
    for order in (range(start + 1, count), range(start - 1, -1, -1)):
        last = freq[start]
        for i in order:
            half = max(max_jump_rel * last, 2 * df)
            measure(i, last, half)
            last = freq[i]
    t = (np.arange(count) * hop + 0.5 * n) / fs_hz
    return SpeedEstimate(t, freq / (harmonic * teeth) * 2.0 * math.pi, conf)
