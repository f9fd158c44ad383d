"""Order domain: shaft angle, computed order tracking, order spectra, order-rpm maps, order tracks.

Computed order tracking resamples the signal at equal increments of shaft angle, so a component
locked to the shaft (a mesh harmonic, a once-per-rev fault) stays at one *order* however the speed
varies. Resampling at ``samples_per_rev`` per revolution can alias any content above order
``samples_per_rev / 2``; before resampling, each stretch of the signal is low-passed below that
order at the stretch's slowest speed (a bank of zero-phase Butterworth filters at cut-offs a
quarter-octave apart, the bank member chosen sample by sample), the standard anti-alias step of
computed order tracking (Fyfe & Munck 1997).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from ._kernels import cubic_interpolate
from .errors import FeaturesError
from .spectral import amplitude_spectrum, interpolated_line

__all__ = [
    "OrderMap",
    "OrderSpectrum",
    "angular_resample",
    "order_spectrum",
    "order_tracks",
    "rpm_order_map",
    "shaft_phase",
    "spectra_on_orders",
]


def shaft_phase(time_s: ArrayLike, speed_time_s: ArrayLike, speed_rad_s: ArrayLike) -> np.ndarray:
    """Shaft angle (rad) at `time_s`: the integral of the speed, linearly interpolated between its
    samples (trapezoid rule, exact for piecewise-linear speed), zero at ``time_s[0]``.

    Examples
    --------
    A linear run-up from 0 to 2 pi rad/s over 1 s turns the shaft half a revolution:

    >>> t = np.linspace(0.0, 1.0, 5)
    >>> float(shaft_phase(t, [0.0, 1.0], [0.0, 2 * np.pi])[-1] / (2 * np.pi))
    0.5
    """
    t = np.asarray(time_s, dtype=np.float64)
    st = np.asarray(speed_time_s, dtype=np.float64)
    sv = np.asarray(speed_rad_s, dtype=np.float64)
    if st.shape != sv.shape or st.ndim != 1 or len(st) == 0:
        raise FeaturesError(f"speed times {st.shape} and values {sv.shape} must be equal 1-d arrays, not empty")
    w = np.interp(t, st, sv)
    return np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])


@lru_cache(maxsize=64)
def _lowpass(cutoff_rel: float) -> np.ndarray:
    """8th-order Butterworth low-pass SOS at `cutoff_rel` of Nyquist."""
    from scipy import signal  # here, not at import: scipy.signal costs about 1 s to import

    result: np.ndarray = signal.butter(8, cutoff_rel, output="sos")
    return result


def angular_resample(
    x: ArrayLike,
    fs_hz: float,
    phase_rad: ArrayLike,
    *,
    samples_per_rev: int,
    anti_alias: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Resample `x` at ``samples_per_rev`` equal steps of shaft angle (computed order tracking).

    Parameters
    ----------
    x : array_like, shape (n,)
        Signal sampled at `fs_hz`.
    phase_rad : array_like, shape (n,)
        Shaft angle at each sample (rad), non-decreasing (see :func:`shaft_phase`).
    samples_per_rev : int
        Angular sampling: orders up to ``samples_per_rev / 2`` are represented.
    anti_alias : bool
        Low-pass, per stretch of signal, below order ``0.8 * samples_per_rev / 2`` at the local
        speed where the angular rate would be under the time rate (see the module docstring).

    Returns
    -------
    angle_rev : ndarray
        Angles of the new samples (revolutions from the first sample's angle).
    y : ndarray
        The resampled signal (unit of x).
    """
    a = np.asarray(x, dtype=np.float64)
    ph = np.asarray(phase_rad, dtype=np.float64)
    if a.shape != ph.shape or a.ndim != 1:
        raise FeaturesError(f"x {a.shape} and phase_rad {ph.shape} must be equal 1-d arrays")
    if samples_per_rev < 4:
        raise FeaturesError(f"{samples_per_rev=} must be >= 4")
    if len(a) < 4:
        raise FeaturesError(f"{len(a)} samples are too few to resample")
    dph = np.diff(ph)
    if np.any(dph < 0):
        raise FeaturesError(f"phase_rad decreases at sample {int(np.argmax(dph < 0)) + 1}: the shaft must not turn backwards")
    rev = (ph - ph[0]) / (2.0 * math.pi)
    n_new = math.floor(rev[-1] * samples_per_rev) + 1
    angle = np.arange(n_new) / samples_per_rev
    positions = np.interp(angle, rev, np.arange(len(a), dtype=np.float64))
    src = a
    if anti_alias:
        # shaft frequency per sample (Hz); angular sample rate samples_per_rev * f_shaft
        f_shaft = np.gradient(rev) * fs_hz
        src = _anti_alias(a, fs_hz, f_shaft, samples_per_rev)
    return angle, cubic_interpolate(src, positions)


def _anti_alias(x: np.ndarray, fs_hz: float, f_shaft_hz: np.ndarray, samples_per_rev: int) -> np.ndarray:
    """`x` with each sample taken from the bank member whose cut-off is just under 0.8 x the local
    angular Nyquist ``samples_per_rev * f_shaft / 2`` (the minimum over a 32-sample neighbourhood)."""
    from scipy.ndimage import minimum_filter1d  # here, not at import (see _lowpass)

    f_min = minimum_filter1d(f_shaft_hz, size=33, mode="nearest")
    cutoff_rel = 0.8 * samples_per_rev * f_min / fs_hz  # of Nyquist: (0.8 * spr * f / 2) / (fs / 2)
    need = cutoff_rel < 0.95
    if not np.any(need):
        return x
    step = 2.0**0.25
    lowest = max(float(np.min(cutoff_rel[need])), 1e-4)
    # cut-offs c_k = 0.95 / step**k down to the lowest needed
    k_max = math.ceil(math.log(0.95 / lowest) / math.log(step))
    out = x.copy()
    # member index per sample: the largest cut-off not above the allowed one
    member = np.where(need, np.ceil(np.log(0.95 / np.maximum(cutoff_rel, 1e-12)) / math.log(step)), -1).astype(int)
    member = np.minimum(member, k_max)
    from scipy import signal  # here, not at import (see _lowpass)

    for k in np.unique(member[member >= 0]):
        sel = member == k
        cut = 0.95 / step ** int(k)
        filtered = signal.sosfiltfilt(_lowpass(round(cut, 12)), x)
        out[sel] = filtered[sel]
    return out


@dataclass(frozen=True, slots=True)
class OrderSpectrum:
    """Hann amplitude spectrum over shaft orders (orders of the reference shaft)."""

    order: np.ndarray
    amplitude: np.ndarray  # unit of the signal, peak
    revolutions: float

    def line(self, order: float, *, half_width: float = 0.25) -> tuple[float, float]:
        """(order, amplitude) of the largest line within ``order ± half_width``, interpolated."""
        got = interpolated_line(self.order, self.amplitude[None, :], order, half_width_hz=half_width)
        return float(got.frequency_hz[0]), float(got.amplitude[0])


def order_spectrum(
    x: ArrayLike, fs_hz: float, phase_rad: ArrayLike, *, samples_per_rev: int = 256, anti_alias: bool = True
) -> OrderSpectrum:
    """Order spectrum of `x` over whole revolutions: angular resampling, then a Hann amplitude spectrum.

    The order resolution is one over the number of revolutions.
    """
    _, y = angular_resample(x, fs_hz, phase_rad, samples_per_rev=samples_per_rev, anti_alias=anti_alias)
    n_rev = len(y) // samples_per_rev
    if n_rev < 1:
        raise FeaturesError("the signal covers less than one revolution")
    y = y[: n_rev * samples_per_rev]
    n = len(y)
    _, amp = amplitude_spectrum(y - y.mean(), fs_hz=float(samples_per_rev))
    order = np.arange(n // 2 + 1) / n_rev
    return OrderSpectrum(order, amp, float(n_rev))


@dataclass(frozen=True, slots=True)
class OrderMap:
    """Order spectra of consecutive stretches of a run, against the stretch's mean speed."""

    rpm: np.ndarray  # (frames,)
    time_s: np.ndarray  # (frames,) centre of each stretch
    order: np.ndarray  # (orders,)
    amplitude: np.ndarray  # (frames, orders)


def rpm_order_map(
    x: ArrayLike,
    fs_hz: float,
    phase_rad: ArrayLike,
    *,
    samples_per_rev: int = 128,
    revs_per_frame: int = 8,
    overlap: float = 0.5,
    anti_alias: bool = True,
) -> OrderMap:
    """Order-rpm map: angularly resampled signal cut into frames of `revs_per_frame` revolutions,
    a Hann amplitude spectrum of each (order resolution ``1 / revs_per_frame``)."""
    ph = np.asarray(phase_rad, dtype=np.float64)
    angle, y = angular_resample(x, fs_hz, ph, samples_per_rev=samples_per_rev, anti_alias=anti_alias)
    n = samples_per_rev * revs_per_frame
    hop = max(1, round(n * (1.0 - overlap)))
    if len(y) < n:
        covered = len(y) / samples_per_rev
        raise FeaturesError(f"the signal covers {covered:.2f} revolutions, less than one frame ({revs_per_frame})")
    count = (len(y) - n) // hop + 1
    frames = np.lib.stride_tricks.sliding_window_view(y, n)[::hop][:count]
    frames = frames - frames.mean(axis=1, keepdims=True)
    _, amp = amplitude_spectrum(frames, fs_hz=float(samples_per_rev))
    # time of each resampled point from the phase, then each frame's mean speed
    t = np.arange(len(ph)) / fs_hz
    rev = (ph - ph[0]) / (2.0 * math.pi)
    t_new = np.interp(angle, rev, t)
    starts = np.arange(count) * hop
    t0, t1 = t_new[starts], t_new[starts + n - 1]
    rpm = 60.0 * (n - 1) / samples_per_rev / np.maximum(t1 - t0, 1e-300)
    return OrderMap(rpm, 0.5 * (t0 + t1), np.arange(n // 2 + 1) / revs_per_frame, amp)


def order_tracks(order_map: OrderMap, orders: ArrayLike, *, half_width: float = 0.5) -> dict[float, np.ndarray]:
    """Amplitude of each of `orders` through the map (one value per frame), from its interpolated line."""
    out: dict[float, np.ndarray] = {}
    for o in np.atleast_1d(np.asarray(orders, dtype=np.float64)):
        got = interpolated_line(order_map.order, order_map.amplitude, np.full(len(order_map.rpm), o), half_width_hz=half_width)
        out[float(o)] = got.amplitude
    return out


def spectra_on_orders(freq_hz: ArrayLike, spectra: ArrayLike, shaft_hz: ArrayLike, orders: ArrayLike) -> np.ndarray:
    """Windowed spectra re-read on an order axis: row i at ``orders * shaft_hz[i]`` (linear
    interpolation; NaN where that is beyond the spectrum or the speed is unknown).

    The order-rpm map of a log from its analysis windows, without resampling the signal: each
    window's spectrum is taken at its own mean speed, exact where the speed is steady over a window
    and smeared by the speed change inside it otherwise (:func:`rpm_order_map` resamples instead).

    Examples
    --------
    A line at 16 x the shaft frequency stays at order 16 while the shaft speeds up:

    >>> f = np.arange(0.0, 1001.0)
    >>> rows = np.array([np.exp(-0.5 * (f - 16 * fs) ** 2) for fs in (20.0, 25.0, 30.0)])
    >>> orders = np.arange(10.0, 20.5, 0.5)
    >>> [float(orders[i]) for i in np.argmax(spectra_on_orders(f, rows, [20.0, 25.0, 30.0], orders), axis=1)]
    [16.0, 16.0, 16.0]
    """
    f = np.asarray(freq_hz, dtype=np.float64)
    a = np.atleast_2d(np.asarray(spectra, dtype=np.float64))
    fr = np.asarray(shaft_hz, dtype=np.float64)
    o = np.asarray(orders, dtype=np.float64)
    if a.shape[0] != len(fr) or a.shape[1] != len(f):
        raise FeaturesError(f"spectra {a.shape} must be (len(shaft_hz) = {len(fr)}, len(freq_hz) = {len(f)})")
    out = np.full((len(fr), len(o)), np.nan)
    for i, (row, speed) in enumerate(zip(a, fr, strict=True)):
        if math.isfinite(speed) and speed > 0:
            out[i] = np.interp(o * speed, f, row, left=np.nan, right=np.nan)
    return out
