"""Time-synchronous averaging and the classic gear condition indicators.

The TSA of one shaft averages whole revolutions of the angularly resampled signal, so everything
not locked to that shaft averages away. Its spectrum has one bin per shaft order, which makes the
derived signals exact bin selections (orders of the TSA's shaft; z teeth on it):

- regular y   = shaft orders 1..S + mesh harmonics h z + their first-order sidebands h z ± 1
- difference d = TSA − y
- residual r  = TSA − shaft orders 1..S − mesh harmonics  (so d = r − first-order sidebands)

Indicators (research notes §7.2; Zakrajsek, Townsend & Decker, NASA TM-105950, 1993; Decker,
Handschuh & Zakrajsek 1994 for NA4*, FM4*; Lebold et al., MFPT 2000 for NB4):

- FM0 = peak-to-peak(TSA) / Σ_{h=1..H} amplitude of mesh harmonic h
- FM4 = N Σ(d − d̄)⁴ / [Σ(d − d̄)²]², M6A = N² Σ(d − d̄)⁶ / [Σ(d − d̄)²]³, M8A = N³ Σ(d − d̄)⁸ / [Σ(d − d̄)²]⁴
- NA4 = N Σ(r − r̄)⁴ / [(1/M) Σ_j Σ_i (r_ij − r̄_j)²]², the variance averaged over the run's M records
- NB4: the NA4 form on the envelope of the TSA band-passed about the first mesh harmonic
- NA4*, FM4*: the fourth moment over the square of a *baseline* variance, the mean over the
  run's first ``baseline_records`` records (taken as the healthy state), then held
- ER = RMS(d) / RMS(y)
- residual_rms_rel = RMS(r) / baseline RMS(r): the residual's growth over the healthy state
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.fft as sfft
from numpy.typing import ArrayLike

from ._kernels import central_moments, even_moments, refined_line_hz, synchronous_average, synchronous_average_uniform
from .errors import FeaturesError

__all__ = [
    "LOAD_GAP_MIN_NM",
    "LOAD_GAP_REL",
    "GearBaseline",
    "GearEnsemble",
    "GearSignals",
    "TsaResult",
    "energy_ratio",
    "fm0",
    "fm4",
    "gear_indicators",
    "gear_signals",
    "m6a",
    "m8a",
    "na4",
    "refined_mesh_hz",
    "refined_mesh_hz_reference",
    "same_load",
    "time_synchronous_average",
]


@dataclass(frozen=True, slots=True)
class TsaResult:
    """One averaged revolution of a shaft."""

    signal: np.ndarray  # (samples_per_rev,), unit of the input
    revolutions: int  # revolutions averaged
    shaft_hz: float  # mean shaft frequency over the averaged revolutions


def refined_mesh_hz(
    amplitude: np.ndarray,
    df_hz: float,
    mesh_hz: float,
    harmonics: int,
    *,
    max_rel: float = 2e-3,
    min_prominence: float = 10.0,
) -> float:
    """The mesh frequency of a window from its Hann amplitude spectrum, near `mesh_hz` (a speed
    channel's): the TSA averages up to the highest mesh harmonic in phase over the window, so it
    needs the mean speed to ~1e-5 -- at 1200 rpm a speed 1e-4 off turns the 30th mesh harmonic by
    6 rad over 20 revolutions, and the smeared mesh lines lift FM4 of a healthy gear over 4.

    Each mesh harmonic h <= `harmonics` whose peak bin (within 3 bins of the expected one, a local
    maximum) stands `min_prominence` times over the median of the 16 bins beside it (3 to 10 bins
    away) gives a frequency by Grandke's interpolation for the periodic Hann
    window (exact for one tone: a tone at bin k + d, 0 <= d < 1, has |X[k+1]| / |X[k]| = a =
    (1 + d) / (2 - d), so d = (2a - 1) / (a + 1); Grandke 1983, IEEE Trans. Instrum. Meas. 32(2));
    the harmonic with the most prominence times order (the smallest relative error) sets the result.
    A result more than `max_rel` from `mesh_hz`, or no line, leaves `mesh_hz`."""
    return float(refined_line_hz(np.ascontiguousarray(amplitude, dtype=np.float64), df_hz, mesh_hz, harmonics, max_rel,
                                 min_prominence))  # fmt: skip


def refined_mesh_hz_reference(
    amplitude: np.ndarray,
    df_hz: float,
    mesh_hz: float,
    harmonics: int,
    *,
    max_rel: float = 2e-3,
    min_prominence: float = 10.0,
) -> float:
    """:func:`refined_mesh_hz` in numpy: the reference the compiled kernel is held to."""
    best_score, best_hz = 0.0, mesh_hz
    n = len(amplitude)
    for h in range(1, harmonics + 1):
        k = round(h * mesh_hz / df_hz)
        if k < 14 or k + 14 >= n:
            continue
        m = k - 3 + int(np.argmax(amplitude[k - 3 : k + 4]))  # +-3 bins: the guard's 2e-3 at 5 x 320 Hz
        peak = float(amplitude[m])
        floor = float(np.median(np.concatenate([amplitude[m - 10 : m - 2], amplitude[m + 3 : m + 11]])))
        left, right = float(amplitude[m - 1]), float(amplitude[m + 1])
        if not (peak > min_prominence * floor and peak > 0 and peak >= left and peak >= right):
            continue  # no line here, or the search window's edge is not the line's peak
        a = max(left, right) / peak
        d = (2.0 * a - 1.0) / (a + 1.0)
        f = (m + (d if right >= left else -d)) * df_hz / h
        score = h * peak / max(floor, 1e-300)
        if abs(f / mesh_hz - 1.0) <= max_rel and score > best_score:
            best_score, best_hz = score, f
    return best_hz


def time_synchronous_average(
    x: ArrayLike,
    fs_hz: float,
    *,
    shaft_hz: float | None = None,
    phase_rad: ArrayLike | None = None,
    samples_per_rev: int | None = None,
    min_revolutions: int = 2,
) -> TsaResult:
    """TSA of `x` for one shaft: angular resampling, then the mean of whole revolutions.

    Give the shaft's constant frequency `shaft_hz` (from a speed channel over the window) or its
    angle per sample `phase_rad` (from a tach or :func:`features.orders.shaft_phase`). With no
    `samples_per_rev`, the next power of two at or above the samples per revolution is used, so the
    angular resampling never decimates and needs no anti-alias filter.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1 or len(a) < 4:
        raise FeaturesError(f"x must be a 1-d signal of at least 4 samples, not shape {a.shape}")
    if phase_rad is None:
        if shaft_hz is None or not (math.isfinite(shaft_hz) and shaft_hz > 0):
            raise FeaturesError(f"{shaft_hz=}: a positive shaft frequency or a phase is needed for the TSA")
        rev_per_sample = shaft_hz / fs_hz
        total_rev = (len(a) - 1) * rev_per_sample
    else:
        ph = np.asarray(phase_rad, dtype=np.float64)
        if ph.shape != a.shape:
            raise FeaturesError(f"phase_rad {ph.shape} must match x {a.shape}")
        rev = (ph - ph[0]) / (2.0 * math.pi)
        total_rev = float(rev[-1])
    revs = math.floor(total_rev + 1e-9)
    if revs < min_revolutions:
        raise FeaturesError(f"the signal covers {total_rev:.2f} revolutions; the TSA needs at least {min_revolutions}")
    mean_hz = total_rev / ((len(a) - 1) / fs_hz)
    if samples_per_rev is None:
        samples_per_rev = max(16, 1 << math.ceil(math.log2(fs_hz / mean_hz)))
    if phase_rad is None:  # sample k of the average: revolution k / samples_per_rev
        step = 1.0 / (samples_per_rev * rev_per_sample)
        return TsaResult(synchronous_average_uniform(a, step, revs, samples_per_rev), revs, mean_hz)
    angle = np.arange(revs * samples_per_rev) / samples_per_rev
    positions = np.interp(angle, rev, np.arange(len(a), dtype=np.float64))
    return TsaResult(synchronous_average(a, positions, revs, samples_per_rev), revs, mean_hz)


@dataclass(frozen=True, slots=True)
class GearSignals:
    """The TSA of one shaft and the signals derived from it (all one revolution long)."""

    tsa: np.ndarray
    regular: np.ndarray
    difference: np.ndarray
    residual: np.ndarray
    envelope: np.ndarray  # of the TSA band-passed about the first mesh harmonic
    mesh_amplitudes: np.ndarray  # amplitude of mesh harmonics 1..H (unit of the signal, peak)


def gear_signals(
    tsa: ArrayLike, teeth: int, *, n_harmonics: int = 3, shaft_orders: int = 2, band_orders: int | None = None
) -> GearSignals:
    """Regular, difference and residual signals, and the mesh-band envelope, of a one-revolution TSA.

    `teeth` is the tooth count of the gear on the TSA's shaft; `shaft_orders` the shaft harmonics
    removed in the residual; `band_orders` the half width (orders) of the band about the first mesh
    harmonic whose envelope NB4 uses (default: half the tooth count, at least 1).
    """
    x = np.asarray(tsa, dtype=np.float64)
    m = len(x)
    n_ord = m // 2  # highest order represented
    if teeth < 1 or teeth + 1 > n_ord:
        raise FeaturesError(f"{teeth} teeth need more than {2 * (teeth + 1)} samples per revolution, not {m}")
    spec = sfft.rfft(x)
    half = max(1, teeth // 2) if band_orders is None else band_orders
    masks, (b0, b1), harmonics, scale = _order_masks(m, teeth, shaft_orders, half, n_harmonics)
    regular, residual = sfft.irfft(spec * masks, n=m, axis=1)
    difference = x - x.mean() - regular
    # envelope: analytic signal of the band teeth ± band_orders (positive orders only, doubled),
    # shifted down to order 0 (a shift is a phase ramp: the magnitude is the same)
    envelope = np.abs(sfft.ifft(2.0 * spec[b0:b1], n=m))
    return GearSignals(x, regular, difference, residual, envelope, np.abs(spec[harmonics]) * scale)


@lru_cache(maxsize=64)
def _order_masks(
    m: int, teeth: int, shaft_orders: int, half: int, n_harmonics: int
) -> tuple[np.ndarray, tuple[int, int], np.ndarray, np.ndarray]:
    """For a TSA of `m` samples: the regular and residual 0/1 masks (rows) over its spectrum, the
    envelope band ``teeth ± half`` as a slice, and the mesh harmonics' orders with the factor that
    makes their bins peak amplitudes (module docstring)."""
    bins = m // 2 + 1
    orders = np.arange(bins)
    mesh = orders % teeth == 0
    mesh[0] = False
    side = ((orders % teeth == 1) | (orders % teeth == teeth - 1)) & (orders > 1)
    if teeth <= 2:
        side[:] = False
    shaft = (orders >= 1) & (orders <= shaft_orders)
    res_mask = ~(mesh | shaft)
    res_mask[0] = False
    masks = np.stack((mesh | side | shaft, res_mask)).astype(np.float64)
    harmonics = np.arange(1, n_harmonics + 1) * teeth
    harmonics = harmonics[harmonics < bins]
    scale = np.where((harmonics == 0) | (2 * harmonics == m), 1.0, 2.0) / m
    for a in (masks, harmonics, scale):
        a.setflags(write=False)
    return masks, (max(1, teeth - half), min(teeth + half, bins - 1) + 1), harmonics, scale


def _moments(x: np.ndarray) -> np.ndarray:
    """m2, m4, m6, m8 (central) of a 1-d signal."""
    return central_moments(np.ascontiguousarray(x, dtype=np.float64)[None, :], 8)[0, [0, 2, 4, 6]]


def fm4(d: ArrayLike) -> float:
    """FM4 = N Σ(d − d̄)⁴ / [Σ(d − d̄)²]²: 3 for Gaussian d, 1.5 for a sine."""
    m2, m4, _, _ = _moments(np.asarray(d))
    return float(m4 / (m2 * m2)) if m2 > 0 else math.nan


def m6a(d: ArrayLike) -> float:
    """M6A = N² Σ(d − d̄)⁶ / [Σ(d − d̄)²]³: 15 for Gaussian d, 2.5 for a sine."""
    m2, _, m6, _ = _moments(np.asarray(d))
    return float(m6 / m2**3) if m2 > 0 else math.nan


def m8a(d: ArrayLike) -> float:
    """M8A = N³ Σ(d − d̄)⁸ / [Σ(d − d̄)²]⁴: 105 for Gaussian d, 4.375 for a sine."""
    m2, _, _, m8 = _moments(np.asarray(d))
    return float(m8 / m2**4) if m2 > 0 else math.nan


def na4(r: ArrayLike, mean_variance: float) -> float:
    """NA4 of the residual `r` given the run's mean residual variance (the kurtosis when that is r's own)."""
    _, m4, _, _ = _moments(np.asarray(r))
    return float(m4 / mean_variance**2) if mean_variance > 0 else math.nan


def fm0(tsa: ArrayLike, mesh_amplitudes: ArrayLike) -> float:
    """FM0 = peak-to-peak of the TSA over the sum of the mesh-harmonic amplitudes (2 for a pure mesh tone)."""
    x = np.asarray(tsa)
    s = float(np.sum(mesh_amplitudes))
    return float((x.max() - x.min()) / s) if s > 0 else math.nan


def energy_ratio(d: ArrayLike, y: ArrayLike) -> float:
    """ER = RMS(d) / RMS(y)."""
    dy = np.asarray(d, dtype=np.float64)
    ry = np.asarray(y, dtype=np.float64)
    den = math.sqrt(float(np.mean(ry * ry)))
    return math.sqrt(float(np.mean((dy - dy.mean()) ** 2))) / den if den > 0 else math.nan


# Two loads are one operating class where they differ by at most this share of the larger and
# LOAD_GAP_MIN_NM (monitor.offline.summary.torque_classes splits a table's windows by the same
# rule): the residual's energy rises
# with the load far more than with wear, so a 100 N*m window judged against a 20 N*m baseline read as
# "distributed wear" (issue 35)
LOAD_GAP_REL, LOAD_GAP_MIN_NM = 0.15, 2.0


def same_load(a_nm: float, b_nm: float) -> bool:
    """Whether two mean torques are one operating class (NaN, no torque channel: one class).

    >>> same_load(20.0, 21.5), same_load(20.0, 100.0), same_load(math.nan, math.nan), same_load(math.nan, 20.0)
    (True, False, True, False)
    """
    if math.isnan(a_nm) or math.isnan(b_nm):
        return math.isnan(a_nm) and math.isnan(b_nm)
    return abs(a_nm - b_nm) <= max(LOAD_GAP_MIN_NM, LOAD_GAP_REL * max(abs(a_nm), abs(b_nm)))


@dataclass(frozen=True, slots=True)
class GearBaseline:
    """A shaft's healthy state at one load for NA4*, FM4* and the residual's growth: the mean
    residual and difference-signal variances over the `records` TSA records of healthy runs
    (``analyze --baseline``) at the mean torque `torque_nm` (NaN without a torque channel), held for
    every record at that load of the runs judged against it."""

    residual_var: float
    difference_var: float
    records: int
    torque_nm: float = math.nan

    @staticmethod
    def pooled(parts: list[GearBaseline]) -> GearBaseline | None:
        """The baseline of several runs at one load: their variances and torques weighted by their
        records (None: no records)."""
        n = sum(p.records for p in parts)
        if n == 0:
            return None
        res = sum(p.residual_var * p.records for p in parts) / n
        torque = sum(p.torque_nm * p.records for p in parts) / n
        return GearBaseline(res, sum(p.difference_var * p.records for p in parts) / n, n, torque)

    @staticmethod
    def pooled_by_load(parts: list[GearBaseline]) -> tuple[GearBaseline, ...]:
        """The baselines of several runs, one per operating class (:func:`same_load`), lightest first."""
        groups: list[list[GearBaseline]] = []
        for p in sorted(parts, key=lambda b: (math.isnan(b.torque_nm), b.torque_nm)):
            if groups and same_load(groups[-1][0].torque_nm, p.torque_nm):
                groups[-1].append(p)
            else:
                groups.append([p])
        return tuple(b for g in groups if (b := GearBaseline.pooled(g)) is not None)


@dataclass(slots=True)
class GearEnsemble:
    """A run's history at one load for NA4 and NB4 (mean variance over all records so far) and for
    NA4*/FM4* (a baseline variance from the first `baseline_records` records, then held -- or, given
    `baseline`, that of healthy runs from the start; with `unjudged`, healthy runs were given but
    none at this load, and NA4*, FM4* and the residual's growth are NaN rather than judged against
    another load). `torque_nm` is the load it was opened at (NaN: no torque channel)."""

    baseline_records: int = 10
    torque_nm: float = math.nan
    unjudged: bool = False
    records: int = 0
    sum_residual_var: float = 0.0
    sum_envelope_var: float = 0.0
    sum_difference_var: float = 0.0
    baseline_residual_var: float = 0.0
    baseline_difference_var: float = 0.0
    baseline: GearBaseline | None = None
    _base_res: list[float] = field(default_factory=list)
    _base_diff: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.unjudged:
            self.baseline_residual_var = self.baseline_difference_var = math.nan
        elif self.baseline is not None:
            self.baseline_residual_var = self.baseline.residual_var
            self.baseline_difference_var = self.baseline.difference_var

    def update(self, residual_var: float, envelope_var: float, difference_var: float) -> tuple[float, float, float, float]:
        """Add one record; (mean residual var, mean envelope var, baseline residual var, baseline difference var)."""
        self.records += 1
        self.sum_residual_var += residual_var
        self.sum_envelope_var += envelope_var
        self.sum_difference_var += difference_var
        if self.baseline is None and not self.unjudged and len(self._base_res) < self.baseline_records:
            self._base_res.append(residual_var)
            self._base_diff.append(difference_var)
            self.baseline_residual_var = float(np.mean(self._base_res))
            self.baseline_difference_var = float(np.mean(self._base_diff))
        return (
            self.sum_residual_var / self.records,
            self.sum_envelope_var / self.records,
            self.baseline_residual_var,
            self.baseline_difference_var,
        )

    def as_baseline(self) -> GearBaseline:
        """This run at this load as a healthy baseline for others (its mean variances over all its records)."""
        n = max(self.records, 1)
        return GearBaseline(self.sum_residual_var / n, self.sum_difference_var / n, self.records, self.torque_nm)


def gear_indicators(signals: GearSignals, ensemble: GearEnsemble | None = None) -> dict[str, float]:
    """Every indicator of one record (see the module docstring); `ensemble` carries the run's
    history for NA4, NB4, NA4* and FM4* and is updated (without one, the record is its own run)."""
    # m2, m4, m6, m8 of the TSA, difference, residual, envelope and regular signal in one compiled
    # call, with the TSA's peak |x - mean|, max and min
    rows = np.stack((signals.tsa, signals.difference, signals.residual, signals.envelope, signals.regular))
    got = even_moments(rows)
    m_tsa, m_d, m_r, m_e, m_y = got[:, :4]
    peak, tsa_max, tsa_min = float(got[0, 4]), float(got[0, 5]), float(got[0, 6])
    ens = ensemble if ensemble is not None else GearEnsemble()
    var_r, var_e, base_r, base_d = ens.update(float(m_r[0]), float(m_e[0]), float(m_d[0]))
    rms_tsa = math.sqrt(float(m_tsa[0]))
    mesh_sum = float(np.sum(signals.mesh_amplitudes))

    def ratio(num: float, den: float) -> float:
        return num / den if den > 0 else math.nan  # a NaN baseline (unjudged) gives NaN too

    return {
        "tsa_rms": rms_tsa,
        "tsa_kurtosis": ratio(float(m_tsa[1]), float(m_tsa[0]) ** 2),
        "tsa_crest_factor": ratio(peak, rms_tsa),
        "fm0": ratio(tsa_max - tsa_min, mesh_sum),  # fm0()
        "fm4": ratio(float(m_d[1]), float(m_d[0]) ** 2),
        "m6a": ratio(float(m_d[2]), float(m_d[0]) ** 3),
        "m8a": ratio(float(m_d[3]), float(m_d[0]) ** 4),
        "na4": ratio(float(m_r[1]), var_r**2),
        "na4_star": ratio(float(m_r[1]), base_r**2),
        "fm4_star": ratio(float(m_d[1]), base_d**2),
        "nb4": ratio(float(m_e[1]), var_e**2),
        "er": ratio(math.sqrt(float(m_d[0])), math.sqrt(float(m_y[0]))),  # energy_ratio: y has no order 0
        "residual_rms_rel": math.sqrt(ratio(float(m_r[0]), base_r)),
    }
