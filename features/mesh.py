"""Gear-mesh frequency: the kinematic value from shaft speed and the measured line near it."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import FeaturesError
from .spectral import SpectralLine, interpolated_line

__all__ = ["expected_mesh_frequency_hz", "mesh_harmonics", "mesh_search_half_width_hz"]

MESH_SEARCH_REL = 0.02


def expected_mesh_frequency_hz(speed_rad_s: ArrayLike, *, teeth: int) -> np.ndarray:
    """Kinematic mesh frequency z * n / 60 (Hz) for shaft speed `speed_rad_s` (rad/s).

    Examples
    --------
    The scuffing rig's 16-tooth pinion at 1200 rpm meshes at 320 Hz:

    >>> float(expected_mesh_frequency_hz(1200 * 2 * np.pi / 60, teeth=16))
    320.0
    """
    if teeth < 1:
        raise FeaturesError(f"{teeth=} must be >= 1")
    return np.asarray(speed_rad_s, dtype=np.float64) * teeth / (2.0 * np.pi)


def mesh_search_half_width_hz(centre_hz: ArrayLike, df_hz: float, search_rel: float = MESH_SEARCH_REL) -> np.ndarray:
    """Half width of the band a mesh harmonic at `centre_hz` is searched in: ``search_rel`` of the
    centre, and at least 2 bins, so a speed reading a little off still finds its line."""
    return np.maximum(np.abs(np.asarray(centre_hz, dtype=np.float64)) * search_rel, 2.0 * df_hz)


def mesh_harmonics(
    freq_hz: np.ndarray,
    amplitude: np.ndarray,
    mesh_hz: ArrayLike,
    *,
    n_harmonics: int,
    search_rel: float = MESH_SEARCH_REL,
) -> list[SpectralLine]:
    """Measured lines at each of the first `n_harmonics` multiples of `mesh_hz`.

    Each harmonic h is searched within ``h * mesh_hz`` ± :func:`mesh_search_half_width_hz`.
    """
    df = float(freq_hz[1] - freq_hz[0])
    m = np.atleast_1d(np.asarray(mesh_hz, dtype=np.float64))
    centre = m[:, None] * np.arange(1, n_harmonics + 1)  # (rows, harmonics)
    half = mesh_search_half_width_hz(centre, df, search_rel)
    both = interpolated_line(freq_hz, amplitude, centre, half_width_hz=half)
    return [SpectralLine(both.frequency_hz[:, h], both.amplitude[:, h]) for h in range(n_harmonics)]
