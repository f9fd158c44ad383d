"""Spectra of analysis windows and sub-bin spectral-line estimates.

The amplitude spectrum uses a periodic Hann window normalised so a tone of amplitude A shows a line
of height A at its bin. A line between bins is located with Grandke's Hann interpolation and its
height corrected with the Hann kernel, so amplitudes come back unbiased wherever the tone falls.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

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
        raise ValueError(f"{fs_hz=} must be > 0")
    a = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    n = a.shape[-1]
    w = hann_window(n)
    spec = np.abs(np.fft.rfft(a * w, axis=-1)) * (2.0 / w.sum())
    spec[..., 0] *= 0.5
    if n % 2 == 0:
        spec[..., -1] *= 0.5
    return np.fft.rfftfreq(n, 1.0 / fs_hz), spec


def power_spectrum(x: ArrayLike, *, fs_hz: float, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """One-sided mean-square spectrum (rectangular window; unit of x squared per bin).

    Its sum over bins equals the mean square of `x` (Parseval), so ``sqrt(sum)`` is the RMS.
    """
    if fs_hz <= 0:
        raise ValueError(f"{fs_hz=} must be > 0")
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
    center_hz, half_width_hz : array_like, shape (n_rows,) or scalar
        Search band per row; NaN centre gives NaN results.

    Returns
    -------
    SpectralLine
        Frequency by Grandke's Hann interpolation, ``delta = (2a - 1)/(a + 1)`` with ``a`` the
        ratio of the larger neighbour to the peak bin; amplitude corrected by the Hann kernel
        ``|sinc(delta)| / (1 - delta**2)``. Exact for an isolated tone.
    """
    spec = np.atleast_2d(amplitude)
    rows, n_bins = spec.shape
    df = float(freq_hz[1] - freq_hz[0])
    center = np.broadcast_to(np.asarray(center_hz, dtype=np.float64), (rows,))
    half = np.broadcast_to(np.asarray(half_width_hz, dtype=np.float64), (rows,))
    valid = np.isfinite(center) & (center > 0)
    c = np.where(valid, center, 0.0)
    lo = np.clip(np.floor((c - half) / df).astype(np.int64), 1, n_bins - 2)
    hi = np.clip(np.ceil((c + half) / df).astype(np.int64), 1, n_bins - 2)
    width = int(np.max(hi - lo)) + 1 if rows else 1
    idx = lo[:, None] + np.arange(width)[None, :]
    inside = idx <= hi[:, None]
    idx = np.minimum(idx, n_bins - 2)
    r = np.arange(rows)
    band = np.where(inside, spec[r[:, None], idx], -np.inf)
    k = idx[r, np.argmax(band, axis=1)]
    a0 = spec[r, k]
    left = spec[r, k - 1]
    right = spec[r, k + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        use_right = right >= left
        ratio = np.where(use_right, right, left) / a0
        delta = (2.0 * ratio - 1.0) / (ratio + 1.0)
        delta = np.clip(np.where(a0 > 0, delta, 0.0), 0.0, 1.0)
        delta = np.where(use_right, delta, -delta)
        kernel = np.abs(np.sinc(delta)) / (1.0 - delta * delta)
        kernel = np.where(np.abs(delta) < 1.0 - 1e-9, kernel, 0.5)
        freq = (k + delta) * df
        amp = a0 / kernel
    return SpectralLine(np.where(valid, freq, np.nan), np.where(valid, amp, np.nan))
