"""Gear diagnosis per shaft: the sidebands about each mesh harmonic as measured lines, and a verdict
(none / distributed wear / localized tooth fault) from the TSA indicators of that shaft.

A localized tooth fault (a crack, a spall, a broken tooth) changes the mesh once per revolution of
its shaft: in the TSA of that shaft it is a short event that the regular meshing does not explain,
so the difference signal ``d`` (the TSA less the shaft orders, the mesh harmonics and their first
sidebands, :mod:`features.gear`) turns impulsive -- its kurtosis FM4 rises from the 3 of Gaussian
noise (Zakrajsek, Townsend & Decker, NASA TM-105950, 1993; Decker, Handschuh & Zakrajsek 1994). In
the spectrum the once-per-revolution modulation spreads into a family of sidebands at that shaft's
frequency about every mesh harmonic. Distributed wear raises the energy of what the regular meshing
does not explain without making it impulsive: the residual grows against a healthy baseline while
FM4 stays near 3 (the energy ratio ER and NA4* follow the same growth).

Window rule (:func:`gear_verdict`, :data:`GEAR_VERDICTS`):

* ``localized tooth fault``: FM4 >= :data:`FM4_LOCALIZED` (4.0). The kurtosis of N = 1024 Gaussian
  samples has a standard error of sqrt(24 / N) = 0.15, so 4.0 is about 7 of them above 3;
* ``distributed wear``: not localized, and the residual's RMS at least :data:`RESIDUAL_GROWTH` (2)
  times its baseline's (four times the energy) -- the baseline being healthy runs given to
  ``analyze --baseline`` or, without them, the run's first ``baseline_records`` windows;
* ``none``: otherwise.

The detection limits (the damaged-tooth impulse's size over the noise down to which every window
names the fault) and the false-positive rates over 100 healthy seeds are measured in
tests/test_gear_diagnosis.py.

Sideband lines (:func:`sideband_evidence`): per mesh harmonic h and shaft, the strongest of the
sidebands ``h f_mesh ± n f_shaft`` (n = 1 .. orders) as a measured line -- its frequency and its
prominence in dB over the local floor (a line must be a local maximum of the spectrum, not the skirt
of a strong neighbour), the median of the spectrum within ``± (orders + 1) f_shaft``
of the harmonic (the lines are a minority of those bins) -- and how many of the 2 x orders
sidebands stand at least :data:`SIDEBAND_DB` (10 dB) over that floor (a bin of Gaussian noise
exceeds its median by 10 dB with probability 1e-3, :mod:`features.bearing`).
"""

from __future__ import annotations

import math

import numpy as np

from ._kernels import sideband_block
from .errors import FeaturesError

__all__ = [
    "FM4_LOCALIZED",
    "GEAR_VERDICTS",
    "RESIDUAL_GROWTH",
    "SIDEBAND_DB",
    "gear_verdict",
    "sideband_evidence",
    "sideband_evidence_reference",
]

GEAR_VERDICTS = ("none", "distributed wear", "localized tooth fault")
FM4_LOCALIZED = 4.0
RESIDUAL_GROWTH = 2.0
SIDEBAND_DB = 10.0


def gear_verdict(fm4: float, residual_rms_rel: float) -> int:
    """The module docstring's rule: an index into :data:`GEAR_VERDICTS` (NaN inputs count as no
    evidence).

    >>> [GEAR_VERDICTS[gear_verdict(*v)] for v in ((3.1, 1.1), (5.2, 1.0), (3.0, 2.5), (math.nan, math.nan))]
    ['none', 'localized tooth fault', 'distributed wear', 'none']
    """
    if fm4 >= FM4_LOCALIZED:
        return 2
    if residual_rms_rel >= RESIDUAL_GROWTH:
        return 1
    return 0


def sideband_evidence(
    amplitude: np.ndarray, df: float, block: np.ndarray, mesh_centres: np.ndarray, shaft_hz: float, orders: int
) -> np.ndarray:
    """Per mesh harmonic: (the strongest sideband's frequency Hz, its prominence dB, how many stand
    at least :data:`SIDEBAND_DB` over the floor), shape (harmonics, 3), NaN rows where no sideband
    is a line. `block` is one shaft's rows of :func:`features._kernels.spectral_lines` --
    (frequency, amplitude) of the lower sidebands of each harmonic (orders 1..`orders`), then the
    upper ones."""
    need = 2 * len(mesh_centres) * orders
    if block.shape != (need, 2):  # the compiled loop does not check its indices
        raise FeaturesError(
            f"{len(mesh_centres)} harmonics x {orders} orders need ({need}, 2) sideband rows, not {block.shape[0]} rows"
        )
    return sideband_block(amplitude, df, block, len(mesh_centres), orders, mesh_centres, shaft_hz, SIDEBAND_DB)


def sideband_evidence_reference(
    lines: np.ndarray, amplitude: np.ndarray, df: float, mesh_centres: np.ndarray, shaft_hz: float, orders: int
) -> np.ndarray:
    """:func:`sideband_evidence` in numpy, on `lines`, the (harmonics, 2 x orders, 2) measured
    (frequency, amplitude) of each harmonic's lower then upper sidebands: the slow form the tests
    hold the compiled one to."""
    half = (orders + 1) * shaft_hz
    out = np.full((len(mesh_centres), 3), math.nan)
    for h, c in enumerate(mesh_centres):
        if not math.isfinite(c):
            continue
        lo, hi = max(math.floor((c - half) / df), 1), min(math.ceil((c + half) / df), len(amplitude) - 1)
        if lo > hi:
            continue
        floor = float(np.median(amplitude[lo : hi + 1]))
        found = []
        for f, a in lines[h]:
            if not (math.isfinite(f) and a > 0 and floor > 0):
                continue
            k = min(max(round(f / df), 1), len(amplitude) - 2)
            if amplitude[k] >= amplitude[k - 1] and amplitude[k] >= amplitude[k + 1]:
                found.append((20.0 * math.log10(a / floor), f))
        if found:
            db, f = max(found, key=lambda p: p[0])
            out[h] = f, db, sum(1 for d, _ in found if d >= SIDEBAND_DB)
    return out
