"""Envelope analysis: the kurtogram to choose the band, the envelope spectrum, bearing frequencies.

The kurtogram follows the structure of Antoni's fast kurtogram (Antoni, "Fast computation of the
kurtogram for the detection of transient faults", MSSP 21, 2007): level L splits 0..fs/2 into
2**L bands of width fs / 2**(L+1); for each band the complex envelope c of the band-passed signal
gives the spectral kurtosis ``SK = <|c|^4> / <|c|^2>^2 - 2``. Here the band-pass filters are ideal
(a slice of the signal's spectrum, inverse-transformed at the band's own rate) instead of the
quasi-analytic FIR tree, and the 1/3-octave intermediate levels are left out. SK is 0 for
stationary Gaussian noise, -1 for a pure tone, and large for repetitive impacts (a bearing
defect): the band with the largest SK is the one to demodulate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.fft as sfft
from numpy.typing import ArrayLike

from ._kernels import band_kurtosis, nan_argmax, scaled_magnitude
from .errors import FeaturesError
from .spectral import hann_scale, hann_window

__all__ = ["BearingFrequencies", "Kurtogram", "bearing_frequencies", "envelope_spectrum", "kurtogram"]


@dataclass(frozen=True, slots=True)
class Kurtogram:
    """Spectral kurtosis per level and band, and the best band."""

    levels: np.ndarray  # (n_levels,)
    kurtosis: list[np.ndarray]  # per level L: SK of its 2**L bands, from 0 Hz up
    band_hz: tuple[float, float]  # the band with the largest SK
    best_level: int
    best_kurtosis: float
    bins: int = 0  # positive-frequency bins the bands were cut from
    bin_hz: float = math.nan

    @property
    def centre_hz(self) -> float:
        return 0.5 * (self.band_hz[0] + self.band_hz[1])

    def best_band(self, min_width_hz: float) -> tuple[tuple[float, float], int, float] | None:
        """(band, level, SK) of the most impulsive band at least `min_width_hz` wide (the levels whose
        bands are that wide), or None when even level 1's is narrower."""
        best: tuple[tuple[float, float], int, float] | None = None
        for level, sk in zip(self.levels.tolist(), self.kurtosis, strict=True):
            m = self.bins // 2**level
            k = nan_argmax(sk)
            if m * self.bin_hz < min_width_hz or k < 0:
                continue
            if best is None or sk[k] > best[2]:
                best = ((k * m * self.bin_hz, (k + 1) * m * self.bin_hz), int(level), float(sk[k]))
        return best


UNTAPERED_MIN_SAMPLES = 512


def kurtogram(
    x: ArrayLike, fs_hz: float, *, max_level: int = 7, min_level: int = 1, spectrum: np.ndarray | None = None
) -> Kurtogram:
    """Spectral kurtosis of every band of levels `min_level` .. `max_level` (see the module docstring).

    One real FFT of the whole signal; per level, the positive-frequency bins are cut into the
    level's bands and each band is inverse-transformed at its own width: the complex envelope at
    the band's critical rate, as in Antoni's decimated filter bank (a complex signal of bandwidth B
    needs B samples per second), in single precision (SK to about 1e-6, half the time).

    The FFT sees the record as periodic: a tone that does not fit it whole jumps at the seam, and a
    band-pass turns the jump into a transient whose envelope decays as J / (pi k) at k samples from
    the seam -- an impulse that the narrow bands beside a strong tone would report as impulsive.
    The record is tapered (Tukey, 10 % each end) and the first and last 10 % of each envelope are
    left out of SK. Where every band keeps at least :data:`UNTAPERED_MIN_SAMPLES` (512) envelope
    samples, the jump's transient is under J / (pi 51) = 0.6 % of the jump past the left-out 10 %,
    and `spectrum`, the caller's ``rfft(x)`` without taper, is used instead of a second FFT
    (tests/test_diagnostics.py holds the two to the same band choice and SK within 0.05 or 1 %).
    """
    a = np.asarray(x, dtype=np.float64)
    if not 1 <= min_level <= max_level:
        raise FeaturesError(f"levels {min_level}..{max_level}: need 1 <= min_level <= max_level")
    if len(a) < 2 ** (max_level + 4):
        raise FeaturesError(f"{len(a)} samples are too few for kurtogram level {max_level}")
    n_pos = len(a) // 2  # bins 0 .. n_pos - 1 (the Nyquist bin left out)
    if spectrum is not None and n_pos // 2**max_level >= UNTAPERED_MIN_SAMPLES:
        spec = spectrum[:n_pos].astype(np.complex64)
        spec[0] = 0.0  # the mean
    else:
        spec = sfft.rfft((a - a.mean()) * _tukey(len(a))).astype(np.complex64)
    df = fs_hz / len(a)
    levels = np.arange(min_level, max_level + 1)
    sks: list[np.ndarray] = []
    best = (-math.inf, min_level, (0.0, fs_hz / 2))
    for level in levels:
        bands = 2 ** int(level)
        m = n_pos // bands
        cut = spec[: m * bands].reshape(bands, m)
        c = sfft.ifft(cut, axis=1)
        sk = band_kurtosis(c, max(1, m // 10))
        sks.append(sk)
        k = nan_argmax(sk)
        if k >= 0:
            if sk[k] > best[0]:
                best = (float(sk[k]), int(level), (k * m * df, (k + 1) * m * df))
    return Kurtogram(levels, sks, best[2], best[1], best[0], n_pos, df)


def band_kurtosis_reference(c: np.ndarray, edge: int) -> np.ndarray:
    """The spectral kurtosis of each row of complex envelopes `c` without its first and last `edge`
    samples: the numpy form of the compiled :func:`features._kernels.band_kurtosis`."""
    c = c[:, edge:-edge]
    p = c.real**2 + c.imag**2
    m2 = p.mean(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        result: np.ndarray = np.where(m2 > 0, (p * p).mean(axis=1) / (m2 * m2) - 2.0, np.nan)
    return result


@lru_cache(maxsize=8)
def _tukey(n: int) -> np.ndarray:
    """Tukey window tapering 10 % at each end (read-only)."""
    from scipy.signal.windows import tukey

    w = tukey(n, 0.2)
    w.setflags(write=False)
    result: np.ndarray = w
    return result


def envelope_spectrum(
    x: ArrayLike, fs_hz: float, *, band_hz: tuple[float, float] | None = None, spectrum: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Hann amplitude spectrum of the envelope of `x` band-passed to `band_hz` (all of it by default).

    The band-pass and the analytic signal are one step: the band's slice of the real spectrum,
    doubled and shifted to 0 Hz, is inverse-transformed at twice its width (the complex envelope,
    sampled above the envelope's Nyquist rate). The envelope's mean is removed before its Hann
    spectrum, whose bins have the spacing of the input's (1 / duration) and reach at least the band width.
    `spectrum`, ``rfft(x)`` when the caller has it, saves computing it again.
    """
    a = np.asarray(x, dtype=np.float64)
    n = len(a)
    lo, hi = band_hz if band_hz is not None else (0.0, fs_hz / 2)
    if not 0 <= lo < hi:
        raise FeaturesError(f"{band_hz=} must be 0 <= low < high")
    spec = sfft.rfft(a) if spectrum is None else spectrum  # bin 0 (the mean) is not used
    df = fs_hz / n
    k0 = max(math.ceil(lo / df), 1)
    k1 = min(math.floor(hi / df), len(spec) - 1) + 1
    if k1 - k0 < 2:
        raise FeaturesError(f"band {lo:g}-{hi:g} Hz holds fewer than 2 bins of {df:g} Hz")
    # at least twice the band's bins (above the envelope's Nyquist rate), rounded up to a length
    # whose FFT is fast (2 x 2501 = 5002 = 2 x 41 x 61 took 4x the time of 5040); the bins keep
    # the input's spacing whatever the length
    length = sfft.next_fast_len(2 * (k1 - k0), real=True)
    env = np.abs(sfft.ifft(2.0 * spec[k0:k1], n=length)) * (length / n)
    env -= env.mean()
    amp = scaled_magnitude(sfft.rfft(env * hann_window(length), overwrite_x=True), hann_scale(length))  # amplitude_spectrum
    return np.arange(len(amp)) * df, amp


@dataclass(frozen=True, slots=True)
class BearingFrequencies:
    """Rolling-element bearing defect frequencies (Hz) at one shaft frequency (outer race fixed)."""

    bpfo: float  # ball pass, outer race
    bpfi: float  # ball pass, inner race
    bsf: float  # ball spin (one impact per spin; 2 x for both races)
    ftf: float  # fundamental train (cage)

    def as_dict(self) -> dict[str, float]:
        return {"bpfo": self.bpfo, "bpfi": self.bpfi, "bsf": self.bsf, "ftf": self.ftf}


def bearing_frequencies(
    shaft_hz: float, *, rolling_elements: int, ball_diameter_mm: float, pitch_diameter_mm: float, contact_angle_deg: float = 0.0
) -> BearingFrequencies:
    """Kinematic defect frequencies (Harris, Rolling Bearing Analysis; stationary outer race):

    BPFO = n/2 f (1 − d/D cos α), BPFI = n/2 f (1 + d/D cos α), BSF = D/(2d) f (1 − (d/D cos α)²),
    FTF = f/2 (1 − d/D cos α).

    Examples
    --------
    The SKF 6205 of the Case Western Reserve bearing data (9 balls, d = 7.94 mm, D = 39.04 mm;
    CWRU's table: 3.5848, 5.4152, 2.357, 0.3983 x shaft speed):

    >>> b = bearing_frequencies(1.0, rolling_elements=9, ball_diameter_mm=7.94, pitch_diameter_mm=39.04)
    >>> round(b.bpfo, 4), round(b.bpfi, 4), round(b.bsf, 4), round(b.ftf, 4)
    (3.5848, 5.4152, 2.3567, 0.3983)
    """
    if rolling_elements < 1 or not 0 < ball_diameter_mm < pitch_diameter_mm:
        raise FeaturesError(
            f"bearing with {rolling_elements} elements, d={ball_diameter_mm} mm, D={pitch_diameter_mm} mm: "
            "need >= 1 element and 0 < d < D"
        )
    r = ball_diameter_mm / pitch_diameter_mm * math.cos(math.radians(contact_angle_deg))
    n = rolling_elements
    return BearingFrequencies(
        bpfo=0.5 * n * shaft_hz * (1 - r),
        bpfi=0.5 * n * shaft_hz * (1 + r),
        bsf=pitch_diameter_mm / (2 * ball_diameter_mm) * shaft_hz * (1 - r * r),
        ftf=0.5 * shaft_hz * (1 - r),
    )
