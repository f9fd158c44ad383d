"""Time-domain indicators: RMS, standard deviation, peak, crest factor, kurtosis.

Pure functions over arrays; time runs along the last axis; results keep the unit of the input
(kurtosis and crest factor are dimensionless).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["crest_factor", "kurtosis", "peak", "rms", "standard_deviation"]


def rms(x: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """Root mean square of `x` along `axis` (unit of x).

    Examples
    --------
    A sine of amplitude 2 m/s**2 over whole periods has an RMS of 2/sqrt(2):

    >>> t = np.arange(20000) / 20000.0
    >>> round(float(rms(2.0 * np.sin(2 * np.pi * 320.0 * t))), 6)
    1.414214
    """
    a = np.asarray(x, dtype=np.float64)
    result: np.ndarray = np.sqrt(np.mean(a * a, axis=axis))
    return result


def standard_deviation(x: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """Population standard deviation of `x` along `axis` (unit of x): RMS about the mean."""
    result: np.ndarray = np.std(np.asarray(x, dtype=np.float64), axis=axis)
    return result


def peak(x: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """Largest absolute value of `x` along `axis` (unit of x)."""
    result: np.ndarray = np.max(np.abs(np.asarray(x, dtype=np.float64)), axis=axis)
    return result


def crest_factor(x: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """Peak over RMS (dimensionless); sqrt(2) for a sine, NaN for an all-zero signal."""
    r = rms(x, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(r > 0, peak(x, axis=axis) / np.where(r > 0, r, 1.0), np.nan)


def kurtosis(x: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """Pearson kurtosis m4 / m2**2 of `x` along `axis` (dimensionless).

    3 for Gaussian noise, 1.5 for a sine; not the excess kurtosis.
    """
    a = np.asarray(x, dtype=np.float64)
    d = a - np.mean(a, axis=axis, keepdims=True)
    d2 = d * d
    m2 = np.mean(d2, axis=axis)
    m4 = np.mean(d2 * d2, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(m2 > 0, m4 / np.where(m2 > 0, m2 * m2, 1.0), np.nan)
