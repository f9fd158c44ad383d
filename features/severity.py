"""ISO 20816 vibration severity: broadband RMS velocity from acceleration, and its zone.

Velocity is the acceleration spectrum divided by 2 pi f (frequency-domain integration, no drift),
its RMS taken over 10-1000 Hz (ISO 20816-1 / 10816-3: 2-1000 Hz for machines under 600 r/min).
Zone boundaries (mm/s, research notes "condition-monitoring survey" section 4):

- ISO 10816-3 / 20816-3 machine groups: group 1 (> 300 kW) and group 2 (15-300 kW), rigid or
  flexible support: A/B, B/C, C/D as tabulated in :data:`ISO20816_3_ZONES`.
- ISO 20816-9 gear units, class II (spiral bevel units among them), velocity rating VR 5.0:
  3.15 / 5.0 / 8.0 mm/s. Other classes of 20816-9 are not held here.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft as sfft
from numpy.typing import ArrayLike

__all__ = ["ISO20816_3_ZONES", "ISO20816_9_CLASS_II", "velocity_rms_mm_s", "zone"]

ISO20816_3_ZONES: dict[tuple[int, str], tuple[float, float, float]] = {
    (1, "rigid"): (2.3, 4.5, 7.1),
    (1, "flexible"): (3.5, 7.1, 11.0),
    (2, "rigid"): (1.4, 2.8, 4.5),
    (2, "flexible"): (2.3, 4.5, 7.1),
}
ISO20816_9_CLASS_II = (3.15, 5.0, 8.0)


def velocity_rms_mm_s(accel_m_s2: ArrayLike, *, fs_hz: float, band_hz: tuple[float, float] = (10.0, 1000.0)) -> float:
    """RMS velocity (mm/s) in `band_hz` of an acceleration record (m/s**2), by Parseval over the
    rectangular-window spectrum of the whole record.

    Examples
    --------
    10 m/s**2 at 100 Hz is a velocity amplitude of 10 / (2 pi 100) m/s, RMS 11.25 mm/s:

    >>> t = np.arange(20000) / 20000.0
    >>> round(velocity_rms_mm_s(10 * np.sin(2 * np.pi * 100 * t), fs_hz=20000.0), 2)
    11.25
    """
    a = np.asarray(accel_m_s2, dtype=np.float64)
    n = len(a)
    spec = sfft.rfft(a)
    f = sfft.rfftfreq(n, 1.0 / fs_hz)
    sel = (f >= band_hz[0]) & (f <= band_hz[1]) & (f > 0)
    v = np.abs(spec[sel]) / (2.0 * math.pi * f[sel])
    weight = np.where(f[sel] == fs_hz / 2, 1.0, 2.0)
    return 1e3 * math.sqrt(float(np.sum(weight * v * v)) / (n * n))


def zone(velocity_mm_s: float, boundaries: tuple[float, float, float]) -> str:
    """ "A", "B", "C" or "D" for an RMS velocity against (A/B, B/C, C/D) boundaries; "" for NaN."""
    if not math.isfinite(velocity_mm_s):
        return ""
    ab, bc, cd = boundaries
    return "A" if velocity_mm_s < ab else "B" if velocity_mm_s < bc else "C" if velocity_mm_s < cd else "D"
