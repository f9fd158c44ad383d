"""Spectra of analysis windows and sub-bin spectral-line estimates.

The amplitude spectrum uses a periodic Hann window normalised so a tone of amplitude A shows a line
of height A at its bin. A line between bins is located with Grandke's Hann interpolation and its
height corrected with the Hann kernel, so amplitudes come back unbiased wherever the tone falls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.fft as sfft
from numpy.typing import ArrayLike

from ._kernels import scaled_magnitude
from .errors import FeaturesError

__all__ = [
    "SpectralLine",
    "amplitude_spectrum",
    "hann_window",
    "interpolated_line",
    "power_spectrum",
]


@lru_cache(maxsize=16)
def hann_window(n: int) -> np.ndarray:
    """Periodic (DFT-even) Hann window of length `n`, read-only."""
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    w.setflags(write=False)
    return w


def amplitude_spectrum(x: ArrayLike, *, fs_hz: float, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Hann amplitude spectrum of `x` (unit of x, peak amplitude).

    Parameters
    ----------
    x : array_like, shape (..., n_samples)
        Signal, time along the last axis.
    fs_hz : float
        Sampling rate (Hz).

    Returns
    -------
    freq_hz : ndarray, shape (n_samples // 2 + 1,)
    amplitude : ndarray, shape (..., n_samples // 2 + 1)
        A tone of amplitude A exactly on a bin shows as A.
    """
    if fs_hz <= 0:
        raise FeaturesError(f"{fs_hz=} must be > 0")
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:  # one window: magnitude and scale in one compiled pass
        n = len(a)
        return rfft_frequencies(n, float(fs_hz)), scaled_magnitude(sfft.rfft(a * hann_window(n), overwrite_x=True), hann_scale(n))
    a = np.moveaxis(a, axis, -1)
    n = a.shape[-1]
    spec = np.abs(sfft.rfft(a * hann_window(n), axis=-1))
    spec *= hann_scale(n)
    return rfft_frequencies(n, float(fs_hz)), spec


@lru_cache(maxsize=16)
def hann_scale(n: int) -> np.ndarray:
    """Per-bin factor turning |rfft(x * hann)| into peak amplitude (DC and Nyquist not doubled)."""
    scale = np.full(n // 2 + 1, 2.0 / hann_window(n).sum())
    scale[0] *= 0.5
    if n % 2 == 0:
        scale[-1] *= 0.5
    scale.setflags(write=False)
    return scale


@lru_cache(maxsize=16)
def rfft_frequencies(n: int, fs_hz: float) -> np.ndarray:
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    f.setflags(write=False)
    return f


def power_spectrum(x: ArrayLike, *, fs_hz: float, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """One-sided mean-square spectrum (rectangular window; unit of x squared per bin).

    Its sum over bins equals the mean square of `x` (Parseval), so ``sqrt(sum)`` is the RMS.
    """
    if fs_hz <= 0:
        raise FeaturesError(f"{fs_hz=} must be > 0")
    a = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    n = a.shape[-1]
    p = np.abs(np.fft.rfft(a, axis=-1)) ** 2 / (n * n)
    p[..., 1 : (n + 1) // 2] *= 2.0  # fold negative frequencies (not DC, not Nyquist)
    return np.fft.rfftfreq(n, 1.0 / fs_hz), p


@dataclass(frozen=True, slots=True)
class SpectralLine:
    """Interpolated spectral lines, one per row of the input spectrum."""

    frequency_hz: np.ndarray  # shape (...,)
    amplitude: np.ndarray  # shape (...,), unit of the signal (peak)


def interpolated_line(
    freq_hz: np.ndarray,
    amplitude: np.ndarray,
    center_hz: ArrayLike,
    *,
    half_width_hz: ArrayLike,
) -> SpectralLine:
    """Locate the largest line within ``center_hz ± half_width_hz`` to a fraction of a bin.

    Parameters
    ----------
    freq_hz : ndarray, shape (n_bins,)
        Bin frequencies of an :func:`amplitude_spectrum` (uniform spacing).
    amplitude : ndarray, shape (n_rows, n_bins)
        Hann amplitude spectra, one per row.
    center_hz, half_width_hz : array_like, shape (n_rows,) or (n_rows, n_lines), or scalar
        Search bands, per row and optionally several per row; a NaN centre gives NaN results.

    Returns
    -------
    SpectralLine
        Arrays of the shape of `center_hz` broadcast against the rows. Frequency by Grandke's Hann
        interpolation, ``delta = (2a - 1)/(a + 1)`` with ``a`` the ratio of the larger neighbour to the
        peak bin; amplitude corrected by the Hann kernel ``|sinc(delta)| / (1 - delta**2)``. Exact for
        an isolated tone.
    """
    spec = np.atleast_2d(amplitude)
    rows = spec.shape[0]
    df = float(freq_hz[1] - freq_hz[0])
    c_in = np.asarray(center_hz, dtype=np.float64)
    shape = (rows,) if c_in.ndim <= 1 else (rows, c_in.shape[-1])
    center = np.broadcast_to(c_in, shape).reshape(rows, -1)
    half = np.broadcast_to(np.asarray(half_width_hz, dtype=np.float64), shape).reshape(rows, -1)
    freq = np.full(center.shape, np.nan)
    amp = np.full(center.shape, np.nan)
    from ._kernels import spectral_lines  # the compiled loop (tests hold it to a Python transcription)

    for i in range(rows):
        got = spectral_lines(np.ascontiguousarray(spec[i], dtype=np.float64), df, center[i].copy(), half[i].copy())
        freq[i], amp[i] = got[:, 0], got[:, 1]
    return SpectralLine(freq.reshape(shape), amp.reshape(shape))


HANN_ENBW_BINS = 1.5  # equivalent noise bandwidth of the Hann window, in bins


def welch_psd(x: ArrayLike, *, fs_hz: float, segment_s: float = 0.1, overlap: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density (unit of x squared per Hz): Hann segments of `segment_s`,
    `overlap`, mean removed per segment; its integral over frequency is the variance of `x`."""
    from scipy.signal import welch

    a = np.asarray(x, dtype=np.float64)
    nper = min(len(a), max(16, round(segment_s * fs_hz)))
    result: tuple[np.ndarray, np.ndarray] = welch(
        a, fs=fs_hz, window="hann", nperseg=nper, noverlap=round(nper * overlap), detrend="constant"
    )
    return result


def band_rms(freq_hz: np.ndarray, amplitude: np.ndarray, bands_hz: ArrayLike) -> np.ndarray:
    """RMS in each band ``[lo, hi)`` from Hann amplitude spectra (rows): sqrt(sum(A**2 / 2) / ENBW).

    Summed over every bin this is the signal's RMS about its mean (exactly for tones on bins, in
    expectation for noise).
    """
    from ._kernels import band_mean_square

    b = np.atleast_2d(np.asarray(bands_hz, dtype=np.float64))
    spec = np.atleast_2d(amplitude)
    df = float(freq_hz[1] - freq_hz[0])
    out = np.array([band_mean_square(row, df, b[:, 0], b[:, 1], HANN_ENBW_BINS) for row in spec])
    result: np.ndarray = np.sqrt(out)
    return result


def sideband_frequencies_hz(
    mesh_hz: float, shaft_hz: float, *, harmonics: ArrayLike, orders: int
) -> tuple[np.ndarray, np.ndarray]:
    """``h * mesh - n * shaft`` and ``h * mesh + n * shaft`` for each of `harmonics` (rows) and
    n = 1..orders (columns): (lower, upper), each of shape (len(harmonics), orders)."""
    h = np.asarray(harmonics, dtype=np.float64).reshape(-1, 1) * mesh_hz
    n = np.arange(1.0, orders + 1.0) * shaft_hz
    return h - n, h + n


def sideband_lines(
    amplitude: np.ndarray, df_hz: float, mesh_hz: float, shaft_hz: float, *, harmonics: ArrayLike, orders: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplitudes of the lower and upper sidebands (each (len(harmonics), orders)) and of the mesh
    harmonics themselves, from one Hann amplitude spectrum. A sideband is a line at a known place,
    so each is searched within a quarter of the shaft frequency, at most one bin."""
    from ._kernels import spectral_lines

    h = np.atleast_1d(np.asarray(harmonics, dtype=np.float64))
    lower, upper = sideband_frequencies_hz(mesh_hz, shaft_hz, harmonics=h, orders=orders)
    centres = np.concatenate([lower.ravel(), upper.ravel(), h * mesh_hz])
    half = np.full(len(centres), min(0.25 * shaft_hz, df_hz))
    got = spectral_lines(np.asarray(amplitude, dtype=np.float64), df_hz, centres, half)[:, 1]
    k = lower.size
    return got[:k].reshape(lower.shape), got[k : 2 * k].reshape(upper.shape), got[2 * k :]


def sideband_energy_ratio(
    freq_hz: np.ndarray, amplitude: np.ndarray, mesh_hz: float, shaft_hz: float, *, harmonic: int = 1, orders: int = 6
) -> float:
    """SER: the sum of the sideband amplitudes ``h f_m ± n f_shaft`` (n = 1..orders) over the mesh
    harmonic's amplitude (Hanson et al., Gear Solutions 2007, 6 sidebands a side). 0 for a clean mesh."""
    df = float(freq_hz[1] - freq_hz[0])
    lower, upper, mesh = sideband_lines(amplitude, df, mesh_hz, shaft_hz, harmonics=[harmonic], orders=orders)
    return float(np.sum(lower) + np.sum(upper)) / float(mesh[0]) if mesh[0] > 0 else math.nan


def hunting_tooth_frequency_hz(mesh_hz: float, pinion_teeth: int, gear_teeth: int) -> float:
    """The rate at which the same pinion and gear teeth meet again: f_m gcd(z1, z2) / (z1 z2).

    Examples
    --------
    Paper a's pair (23/75 at 5000 rpm, mesh 1916.67 Hz) repeats every 1725 meshes:

    >>> round(hunting_tooth_frequency_hz(5000 / 60 * 23, 23, 75), 3)
    1.111
    """
    return mesh_hz * math.gcd(pinion_teeth, gear_teeth) / (pinion_teeth * gear_teeth)


def log_magnitude(magnitude: np.ndarray) -> np.ndarray:
    """``log |X|`` with a floor of 1e-12 of the largest bin, so empty bins stay finite."""
    result: np.ndarray = np.log(magnitude + 1e-12 * (float(magnitude.max()) + 1e-300))
    return result


def cepstrum_of_spectrum(magnitude: np.ndarray, n: int) -> np.ndarray:
    """Real cepstrum ``irfft(log |X|)`` (length `n`) of a one-sided magnitude spectrum
    (:func:`log_magnitude`). A scale on `magnitude` only moves quefrency 0."""
    result: np.ndarray = sfft.irfft(log_magnitude(magnitude), n=n)
    return result


def cepstrum(x: ArrayLike, *, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Real cepstrum ``irfft(log |rfft(x)|)`` (Hann window, mean removed) against quefrency (s). A
    family of lines spaced ``f`` apart (sidebands of one shaft) shows as a rahmonic at quefrency ``1/f``."""
    a = np.asarray(x, dtype=np.float64)
    spec = np.abs(sfft.rfft((a - a.mean()) * hann_window(len(a))))
    return np.arange(len(a)) / fs_hz, cepstrum_of_spectrum(spec, len(a))
