"""Bearing diagnosis from the envelope spectrum: each defect's measured line, its harmonics, their
prominence over the local noise floor, and a verdict with its evidence.

A localized bearing defect strikes once per pass of a rolling element: a train of impulses at the
defect frequency (BPFO, BPFI, BSF, FTF of :func:`features.envelope.bearing_frequencies`), each
ringing a structural resonance. Demodulating the resonance's band gives an envelope whose spectrum
holds the defect frequency and its harmonics (Randall & Antoni, "Rolling element bearing
diagnostics -- a tutorial", MSSP 25, 2011, §2-3). The rolling elements slip: the impulses are not
exactly periodic (1-2 % random jitter of the spacing, the tutorial's §2.1), so a line is searched
within ``slip`` of each expected harmonic. An inner-race defect turns with the shaft and passes
through the load zone once per revolution: its lines carry sidebands at the shaft frequency.

The band must be wide enough to carry what is looked for: the envelope of a band of width W holds
frequencies below W only, so the third harmonic of the highest defect line and its shaft sideband
need ``W >= 3 f_defect + f_shaft`` (:func:`envelope_band_min_hz`, with 10 % margin).

Prominence is the line's amplitude over the local floor, the median of the envelope spectrum in
a band of +-15 % around it (the lines themselves are a few bins of it: the median ignores them),
in dB. For a line-free envelope of Gaussian noise the bins are Rayleigh distributed: a bin exceeds
its median by 10 dB with probability exp(-(3.16 * 1.177)^2 / 2) = 1e-3, by 6 dB with 0.014. The
verdict (:data:`VERDICTS`):

* ``likely``: the fundamental and at least one more harmonic at least :data:`LIKELY_DB` (10 dB)
  over the floor -- and for the inner race a shaft sideband at least :data:`POSSIBLE_DB` over it;
* ``possible``: the fundamental at least :data:`LIKELY_DB` over the floor, or two harmonics at least
  :data:`POSSIBLE_DB` (8 dB): one line alone at 6 dB is what noise gives in 2-17 % of the searches
  (the search spans a few bins per harmonic), measured as 35 % of healthy windows per defect;
* ``none``: otherwise.

The false-positive rates on healthy signals (no defect, 100 seeds: ``likely`` in at most 1 %,
``possible`` in 1-5 % of one-second windows per defect) and the detection SNRs (outer and inner
race ``likely`` in every window down to -12 dB of impulse-train RMS over the noise) are measured
in tests/test_bearing.py.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ._kernels import line_prominence

__all__ = [
    "LIKELY_DB",
    "POSSIBLE_DB",
    "VERDICTS",
    "DefectEvidence",
    "defect_evidence",
    "defect_evidences",
    "envelope_band_min_hz",
    "line_prominence_reference",
    "resolve_shared_lines",
]

VERDICTS = ("none", "possible", "likely")
LIKELY_DB = 10.0
POSSIBLE_DB = 8.0
FLOOR_SPAN = 0.15  # the floor's half-band, relative to the line's frequency


def envelope_band_min_hz(defect_hz: Iterable[float], shaft_hz: float, *, harmonics: int = 3) -> float:
    """The narrowest envelope band that carries the `harmonics`-th harmonic of every defect line and
    its upper shaft sideband (module docstring), with 10 % margin; 0 when no line is finite.

    >>> round(envelope_band_min_hz([107.4, 162.2], 20.0), 1)  # BPFI 162.2 Hz: 3 x 162.2 + 20 Hz, + 10 %
    557.3
    """
    top = max((f for f in defect_hz if math.isfinite(f) and f > 0), default=0.0)
    return 1.1 * (harmonics * top + (shaft_hz if math.isfinite(shaft_hz) else 0.0)) if top > 0 else 0.0


@dataclass(frozen=True, slots=True)
class DefectEvidence:
    """One defect's lines in an envelope spectrum, and the verdict they give."""

    name: str  # bpfo, bpfi, bsf, ftf
    expected_hz: float
    measured_hz: float  # the fundamental's peak within the slip tolerance (NaN: outside the spectrum)
    amplitudes: tuple[float, ...]  # per harmonic 1..n, the peak within the tolerance (m/s^2)
    prominence_db: tuple[float, ...]  # per harmonic, over the local floor
    sideband_db: float  # the strongest +-shaft sideband of the first harmonic over the floor (NaN: none sought)
    verdict: str
    shared: tuple[int, ...] = ()  # harmonics (0-based) that are another defect's line (resolve_shared_lines)

    @property
    def verdict_index(self) -> int:
        return VERDICTS.index(self.verdict)

    @property
    def harmonics_found(self) -> int:
        """How many harmonics stand at least :data:`POSSIBLE_DB` over the floor, those that are
        another defect's line (:attr:`shared`) not counted."""
        return sum(1 for h, p in enumerate(self.prominence_db) if p >= POSSIBLE_DB and h not in self.shared)


def line_prominence_reference(amp: np.ndarray, df: float, f: float, slip: float) -> tuple[float, float, float]:
    """(frequency, amplitude, prominence dB) of the largest bin within `slip` of `f`: the slow
    numpy form of the compiled :func:`features._kernels.line_prominence` that the tests hold it to."""
    n = len(amp)
    if not (math.isfinite(f) and f > 0):
        return math.nan, math.nan, math.nan
    lo, hi = max(math.floor(f * (1 - slip) / df), 1), min(math.ceil(f * (1 + slip) / df), n - 1)
    if lo > hi:
        return math.nan, math.nan, math.nan
    k = lo + int(np.argmax(amp[lo : hi + 1]))
    f_lo, f_hi = max(math.floor(f * (1 - FLOOR_SPAN) / df), 1), min(math.ceil(f * (1 + FLOOR_SPAN) / df), n - 1)
    floor = float(np.median(amp[f_lo : f_hi + 1]))
    prominence = 20.0 * math.log10(amp[k] / floor) if floor > 0 and amp[k] > 0 else math.nan
    return k * df, float(amp[k]), prominence


def _peaks(amp: np.ndarray, df: float, centres: list[float], slip: float) -> list[tuple[float, float, float]]:
    got = line_prominence(amp, df, np.asarray(centres, dtype=np.float64), np.full(len(centres), slip), FLOOR_SPAN)
    return [(float(f), float(a), float(p)) for f, a, p in got]


def defect_evidence(
    envelope_amp: np.ndarray,
    df_hz: float,
    name: str,
    expected_hz: float,
    *,
    shaft_hz: float = math.nan,
    harmonics: int = 3,
    slip: float = 0.02,
) -> DefectEvidence:
    """The evidence for one defect in the envelope amplitude spectrum `envelope_amp` (bins of
    `df_hz` from 0 Hz; module docstring). `shaft_hz` (the shaft carrying the rotating race) adds
    the first harmonic's sidebands at +-shaft_hz, sought for the inner race (``bpfi``)."""
    return defect_evidences(envelope_amp, df_hz, {name: expected_hz}, shaft_hz=shaft_hz, harmonics=harmonics, slip=slip)[name]


def defect_evidences(
    envelope_amp: np.ndarray,
    df_hz: float,
    expected_hz: dict[str, float],
    *,
    shaft_hz: float = math.nan,
    harmonics: int = 3,
    slip: float = 0.02,
) -> dict[str, DefectEvidence]:
    """:func:`defect_evidence` of several defects (name -> expected Hz) from one compiled search of
    all their harmonics (and a second for the inner race's sidebands)."""
    amp = np.asarray(envelope_amp, dtype=np.float64)
    names = list(expected_hz)
    centres = [h * expected_hz[k] for k in names for h in range(1, harmonics + 1)]
    found = _peaks(amp, df_hz, centres, slip)
    out = {}
    for i, name in enumerate(names):
        rows = found[i * harmonics : (i + 1) * harmonics]
        side = math.nan
        if name == "bpfi" and math.isfinite(shaft_hz) and shaft_hz > 0 and math.isfinite(rows[0][0]):
            sides = _peaks(amp, df_hz, [rows[0][0] - shaft_hz, rows[0][0] + shaft_hz], 0.5 * slip)
            side = max((p for _, _, p in sides if math.isfinite(p)), default=math.nan)
        prom = tuple(p for _, _, p in rows)
        out[name] = DefectEvidence(name, expected_hz[name], rows[0][0], tuple(a for _, a, _ in rows), prom, side,
                                   _verdict(name, prom, side, shaft_hz))  # fmt: skip
    return out


def _verdict(name: str, prom: tuple[float, ...], side: float, shaft_hz: float) -> str:
    """The module docstring's rule on the harmonics' prominences (NaN: a harmonic that does not count)."""
    strong = [math.isfinite(p) and p >= LIKELY_DB for p in prom]
    fair = [math.isfinite(p) and p >= POSSIBLE_DB for p in prom]
    inner_ok = name != "bpfi" or not math.isfinite(shaft_hz) or (math.isfinite(side) and side >= POSSIBLE_DB)
    if strong and strong[0] and sum(strong) >= 2 and inner_ok:
        return "likely"
    if (strong and strong[0]) or sum(fair) >= 2:
        return "possible"
    return "none"


def resolve_shared_lines(
    found: dict[str, DefectEvidence], *, shaft_hz: float = math.nan, slip: float = 0.02
) -> dict[str, DefectEvidence]:
    """The verdicts again, a harmonic of one defect not counting where it falls (within `slip`) on a
    harmonic -- or, for the inner race, a shaft sideband -- of a defect whose fundamental stands
    higher: the line is that defect's evidence, not both's. (At 9 balls on a 39 mm pitch circle,
    BPFO's third harmonic is BPFI's second: an inner-race defect would otherwise name the outer race
    too.) Which harmonics fall on which lines depends on the lines' ratios only, computed once per
    bearing (:func:`_coinciding`)."""
    scale = shaft_hz if math.isfinite(shaft_hz) and shaft_hz > 0 else 1.0
    key = tuple((ev.name, round(ev.expected_hz / scale, 9), len(ev.prominence_db)) for ev in found.values())
    pairs = _coinciding(key, math.isfinite(shaft_hz) and shaft_hz > 0, slip)
    out = {}
    for name, ev in found.items():
        p0 = ev.prominence_db[0] if ev.prominence_db else math.nan
        drop = set()
        for other_name, h in pairs.get(name, ()):
            q0 = found[other_name].prominence_db[0]
            if math.isfinite(q0) and not (math.isfinite(p0) and q0 <= p0):
                drop.add(h)
        shared = tuple(h for h in sorted(drop) if not math.isnan(ev.prominence_db[h]))
        if not shared:
            out[name] = ev
            continue
        prom = tuple(math.nan if h in drop else p for h, p in enumerate(ev.prominence_db))
        out[name] = dataclasses.replace(ev, verdict=_verdict(name, prom, ev.sideband_db, shaft_hz), shared=shared)
    return out


@lru_cache(maxsize=64)
def _coinciding(
    defects: tuple[tuple[str, float, int], ...], with_shaft: bool, slip: float
) -> dict[str, tuple[tuple[str, int], ...]]:
    """Per defect: the (other defect, harmonic index) pairs where its harmonic falls within `slip`
    on one of the other's harmonics or, for the inner race and `with_shaft`, its shaft sidebands
    (frequencies in units of the shaft's)."""
    out: dict[str, tuple[tuple[str, int], ...]] = {}
    for name, f1, n1 in defects:
        pairs = []
        for other, f2, n2 in defects:
            if other == name or not (math.isfinite(f1) and math.isfinite(f2)):
                continue
            lines = [m * f2 for m in range(1, n2 + 1)]
            if other == "bpfi" and with_shaft:
                lines += [f2 - 1.0, f2 + 1.0]
            for h in range(n1):
                f = (h + 1) * f1
                if any(abs(f - g) <= slip * f for g in lines):
                    pairs.append((other, h))
        out[name] = tuple(pairs)
    return out
