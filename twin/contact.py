"""The loaded tooth contact of the pair: a slice model of the contact lines, with extended contact.

The mesh of the virtual cylindrical gears (ISO 10300-1 geometry: profile contact ratio eps_a, face
contact ratio eps_b, transverse base pitch p_b) is cut into ``slices`` thin gears across the face
width. In slice j (face position zeta_j in (0, 1)) the tooth pairs sit at roll positions

    s_ij = frac(u - eps_b zeta_j) + i - 1         (in base pitches; u = mesh phase / 2 pi)

along the path of contact, the theoretical contact running from s = 0 (the gear's tip meets the
pinion's flank) to s = eps_a. Each slice-pair is a spring of c' b / slices (ISO's single-pair
stiffness c' times the face width, shared by the slices) with an initial gap g_ij along the line of
action, and carries force only once the mesh deflection delta closes it:

    F(u, delta) = sum_ij k_j max(delta - g_ij(u), 0)

* inside the theoretical contact, g is the flank modification: tip relief C_a (parabolic over the
  first and last ``relief_fraction`` of eps_a) plus lead crowning C_b (2 zeta - 1)^2;
* a base-pitch mismatch Delta (the pinion's base pitch longer than the gear's by Delta: a pitch
  error, or the bodies expanding by different amounts as they heat) shifts each pair by Delta per
  base pitch along the path: g += Delta (eps_a - s), the pairs coming in a little late;
* outside it -- paper a's off-line-of-action contact (§2.2-2.3: "tooth pair I enters meshing before
  the theoretical meshing-in point, tooth pair III exits after the meshing-out point") -- the gap is
  paper a's GTSD, the separation of the pair about to mesh (or just out of mesh): the tip corner
  leaves the mating involute by d^2 / (2 rho) at a distance d along the line of action beyond the
  end of the path, rho the mating flank's radius of curvature there (the involute taken as its
  osculating circle; for small d), plus the relief at the tip. A pair outside engages when the
  loaded pair's deflection closes that gap: the contact is state-dependent, and the more load, the
  earlier the engagement and the later the release.

The time-varying mesh stiffness is dF/d delta (the engaged springs) and the loaded transmission
error the deflection that carries the static load at each phase; both come out of the contact with
all their harmonics. :func:`contact_gaps` is compiled (the integrator calls it at every stage of a
run-up); :meth:`ToothContact.gaps` is the same computation in numpy, which the tests hold it to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from .errors import TwinError
from .geometry import BevelGeometry

__all__ = ["ToothContact", "contact_force", "contact_gaps", "sorted_force"]

# the compiled function's parameter vector
(C_EPS_A, C_EPS_B, C_PITCH, C_K_SLICE, C_RELIEF, C_RELIEF_LEN, C_CROWN, C_RHO_IN, C_RHO_OUT, C_SLICES,
 C_PAIRS, C_PITCH_ERR) = range(12)  # fmt: skip
N_CONTACT_PARAMS = 12


@nb.njit(cache=True, nogil=True)
def contact_gaps(u: float, cp: np.ndarray, k_out: np.ndarray, g_out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Each slice-pair's stiffness and gap (m) at mesh phase ``u`` (in mesh periods), into the
    outputs (length slices x pairs); module docstring."""
    eps_a, eps_b, pb = cp[C_EPS_A], cp[C_EPS_B], cp[C_PITCH]
    k_slice, ca, rl, cb = cp[C_K_SLICE], cp[C_RELIEF], cp[C_RELIEF_LEN], cp[C_CROWN]
    rho_in, rho_out, dp = cp[C_RHO_IN], cp[C_RHO_OUT], cp[C_PITCH_ERR]
    n_slices, n_pairs = int(cp[C_SLICES]), int(cp[C_PAIRS])
    c = 0
    for j in range(n_slices):
        z = (j + 0.5) / n_slices
        crown = cb * (2.0 * z - 1.0) ** 2
        x = u - eps_b * z
        base = x - math.floor(x)
        for i in range(n_pairs):
            s = base + i - 1.0
            if s < 0.0:
                d = -s * pb
                g = ca + d * d / (2.0 * rho_in)
            elif s > eps_a:
                d = (s - eps_a) * pb
                g = ca + d * d / (2.0 * rho_out)
            elif rl > 0.0 and s < rl:
                g = ca * ((rl - s) / rl) ** 2
            elif rl > 0.0 and s > eps_a - rl:
                g = ca * ((s - eps_a + rl) / rl) ** 2
            else:
                g = 0.0
            k_out[c] = k_slice
            g_out[c] = g + crown + dp * (eps_a - s)
            c += 1


@nb.njit(cache=True, nogil=True)
def _contact_table(u: np.ndarray, cp: np.ndarray, k: np.ndarray, g: np.ndarray) -> None:  # pragma: no cover - compiled
    for row in range(len(u)):
        contact_gaps(u[row], cp, k[row], g[row])


@nb.njit(cache=True, nogil=True, inline="always")
def contact_force(delta: float, k: np.ndarray, g: np.ndarray, row: int) -> tuple[float, float]:  # pragma: no cover - compiled
    """(elastic force, engaged stiffness) of the slice-pairs in row `row` of `k` and `g` (2-D) at
    deflection ``delta`` (rows, not views: no reference counting in the integrator's loop)."""
    f = 0.0
    kk = 0.0
    for c in range(k.shape[1]):
        if delta > g[row, c]:
            f += k[row, c] * (delta - g[row, c])
            kk += k[row, c]
    return f, kk


@nb.njit(cache=True, nogil=True, inline="always")
def sorted_force(delta: float, gs: np.ndarray, cs: np.ndarray, row: int, k_slice: float) -> float:  # pragma: no cover - compiled
    """The elastic force of a row of gaps sorted ascending (`gs`) with their running sums (`cs`,
    cs[n] = the sum of the first n gaps): all slice-pairs have the stiffness `k_slice`, so
    F = k (n delta - cs[n]) with n the gaps below delta, found by bisection -- O(log slices x pairs)
    instead of a pass over all of them."""
    lo = 0
    hi = gs.shape[1]
    while lo < hi:
        mid = (lo + hi) // 2
        if gs[row, mid] < delta:
            lo = mid + 1
        else:
            hi = mid
    force: float = k_slice * (lo * delta - cs[row, lo])
    return force


@dataclass(frozen=True, slots=True)
class ToothContact:
    """The slice model of one pair's loaded contact (module docstring). SI units."""

    profile_ratio: float  # eps_a of the virtual cylindrical gears
    face_ratio: float  # eps_b
    base_pitch_m: float  # transverse base pitch p_b
    single_stiffness_n_m: float  # c' b: one tooth pair over the whole face width
    approach_radius_m: float  # rho of the pinion flank where the path of contact starts (GTSD before it)
    recess_radius_m: float  # rho of the gear flank where it ends (GTSD after it)
    tip_relief_m: float = 0.0
    relief_fraction: float = 0.25  # the share of eps_a each relief covers, from either end of the path
    lead_crowning_m: float = 0.0
    slices: int = 16
    pitch_mismatch_m: float = 0.0  # pinion base pitch minus gear base pitch (differential expansion)

    def __post_init__(self) -> None:
        if not (self.profile_ratio >= 1.0 and self.face_ratio >= 0 and self.base_pitch_m > 0 and self.single_stiffness_n_m > 0):
            raise TwinError(f"contact: eps_a {self.profile_ratio} (>= 1), eps_b {self.face_ratio} (>= 0), pitch, stiffness (> 0)")
        if not (self.approach_radius_m > 0 and self.recess_radius_m > 0):
            raise TwinError("contact: the flank radii of curvature at the ends of the path must be > 0")
        if self.tip_relief_m < 0 or self.lead_crowning_m < 0 or not 0 <= self.relief_fraction <= 0.5 or self.slices < 1:
            raise TwinError("contact: relief and crowning >= 0, relief_fraction in [0, 0.5], slices >= 1")

    @classmethod
    def of_pair(
        cls,
        g: BevelGeometry,
        single_stiffness_n_m: float,
        *,
        tip_relief_m: float = 0.0,
        relief_fraction: float = 0.25,
        lead_crowning_m: float = 0.0,
        slices: int = 16,
        pitch_mismatch_m: float = 0.0,
    ) -> ToothContact:
        """The contact of `g`'s virtual cylindrical gears (ISO 10300-1: r_v = r_m / cos d, the mean
        addenda with the addendum modification, the face contact ratio over b_eff); the flank radii of
        curvature at the ends of the path from the involute: rho = sqrt(r^2 - r_b^2) at the mating
        tip circle's intersection with the line of action."""
        rv1, rv2 = g.virtual_radii_m
        ra1, ra2 = g.virtual_tip_radii_m
        at = g.transverse_pressure_angle_rad
        rb1, rb2 = rv1 * math.cos(at), rv2 * math.cos(at)
        line = (rv1 + rv2) * math.sin(at)  # the tangent length between the base circles
        rho_in = line - math.sqrt(ra2 * ra2 - rb2 * rb2)  # pinion flank where the gear's tip enters
        rho_out = line - math.sqrt(ra1 * ra1 - rb1 * rb1)  # gear flank where the pinion's tip leaves
        return cls(
            g.transverse_contact_ratio, g.face_contact_ratio, g.transverse_base_pitch_m, single_stiffness_n_m,
            rho_in, rho_out, tip_relief_m, relief_fraction, lead_crowning_m, slices, pitch_mismatch_m,
        )  # fmt: skip

    @property
    def pairs(self) -> int:
        """Tooth pairs per slice followed: every pair within one base pitch of the path's ends."""
        return math.ceil(self.profile_ratio) + 3

    @property
    def size(self) -> int:
        return self.slices * self.pairs

    def params(self) -> np.ndarray:
        cp = np.empty(N_CONTACT_PARAMS)
        cp[C_EPS_A], cp[C_EPS_B], cp[C_PITCH] = self.profile_ratio, self.face_ratio, self.base_pitch_m
        cp[C_K_SLICE] = self.single_stiffness_n_m / self.slices
        cp[C_RELIEF], cp[C_RELIEF_LEN], cp[C_CROWN] = (
            self.tip_relief_m,
            self.relief_fraction * self.profile_ratio,
            self.lead_crowning_m,
        )
        cp[C_RHO_IN], cp[C_RHO_OUT] = self.approach_radius_m, self.recess_radius_m
        cp[C_SLICES], cp[C_PAIRS] = self.slices, self.pairs
        cp[C_PITCH_ERR] = self.pitch_mismatch_m
        return cp

    def gaps(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        """(stiffness, gap) of each slice-pair at mesh phase `u` (in mesh periods), in numpy: the
        reference of :func:`contact_gaps`."""
        z = (np.arange(self.slices) + 0.5) / self.slices
        base = np.mod(u - self.face_ratio * z, 1.0)
        s = base[:, None] + np.arange(self.pairs)[None, :] - 1.0
        ea, pb, ca = self.profile_ratio, self.base_pitch_m, self.tip_relief_m
        rl = self.relief_fraction * ea
        g = np.zeros_like(s)
        before, after = s < 0, s > ea
        g[before] = ca + (s[before] * pb) ** 2 / (2 * self.approach_radius_m)
        g[after] = ca + ((s[after] - ea) * pb) ** 2 / (2 * self.recess_radius_m)
        if rl > 0:
            near_in = ~before & ~after & (s < rl)
            near_out = ~before & ~after & ~near_in & (s > ea - rl)
            g[near_in] = ca * ((rl - s[near_in]) / rl) ** 2
            g[near_out] = ca * ((s[near_out] - ea + rl) / rl) ** 2
        g += self.lead_crowning_m * ((2 * z - 1) ** 2)[:, None] + self.pitch_mismatch_m * (ea - s)
        return np.full(s.size, self.single_stiffness_n_m / self.slices), g.ravel()

    def table(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stiffness and gap rows at each phase of `u` (compiled), shape (len(u), size)."""
        u = np.ascontiguousarray(u, dtype=np.float64)
        k = np.empty((len(u), self.size))
        g = np.empty((len(u), self.size))
        _contact_table(u, self.params(), k, g)
        return k, g

    def sorted_table(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`table`'s gaps sorted per row, and their running sums (one more column, from 0):
        what :func:`sorted_force` reads."""
        _, g = self.table(u)
        gs = np.sort(g, axis=1)
        cs = np.concatenate([np.zeros((len(gs), 1)), np.cumsum(gs, axis=1)], axis=1)
        return gs, cs

    def deflection(self, force_n: float, u: float) -> float:
        """The mesh deflection delta that carries `force_n` at phase `u` (F is piecewise linear and
        increasing in delta: solved exactly between its breakpoints)."""
        return float(self._carried(force_n, np.array([float(u)]))[0][0])

    def loaded(self, force_n: float, points: int = 256) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Over one mesh period (`points` phases u): the loaded deflection delta(u) (its variation is
        the loaded transmission error), the mesh stiffness dF/d delta there, and the number of
        tooth pairs in contact (slice-pairs engaged / slices)."""
        delta, counts = self._carried(force_n, np.arange(points) / points)
        return delta, counts * (self.single_stiffness_n_m / self.slices), counts / self.slices

    def engaged(self, force_n: float, u: np.ndarray) -> np.ndarray:
        """How many slice-pairs carry `force_n` at each phase of `u` (:meth:`loaded`'s count times
        ``slices``)."""
        return self._carried(force_n, np.asarray(u, dtype=np.float64))[1]

    def _carried(self, force_n: float, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(deflection, slice-pairs carrying) at each phase of `u`, all rows at once. Every slice
        spring is k_s = c'/slices, so with the gaps sorted the first n carry `force_n` at
        delta_n = (F / k_s + the sum of those n gaps) / n, the first n whose delta_n does not reach
        the next gap (the force is piecewise linear and increasing in delta)."""
        _, g = self.table(u)
        gs = np.sort(g, axis=1)
        n = np.arange(1, gs.shape[1] + 1)
        delta = (force_n * self.slices / self.single_stiffness_n_m + np.cumsum(gs, axis=1)) / n
        nxt = np.concatenate([gs[:, 1:], np.full((len(gs), 1), np.inf)], axis=1)
        first = np.argmax(delta <= nxt, axis=1)
        return delta[np.arange(len(gs)), first], first + 1

    def stiffness_series(self, force_n: float, harmonics: int, *, samples: int = 1024, tol: float = 1e-11) -> np.ndarray:
        """The exact complex Fourier coefficients c_0..c_harmonics of the loaded mesh stiffness over
        one mesh period (c_h = integral of k(u) e^{-2 pi i h u} du, u in periods; the convention of
        ``rfft / points`` of :meth:`loaded`'s samples, which it is the limit of). k(u) is
        piecewise constant: c'/slices times :meth:`engaged`, which steps when a slice-pair engages or
        leaves. The steps are found on `samples` phases and each located by bisection to `tol`;
        then c_0 = k_s (n(0) + sum_e dn_e (1 - u_e)) and c_h = k_s sum_e dn_e e^{-2 pi i h u_e} /
        (2 pi i h) exactly. Two steps closer than 1/samples that cancel are not seen."""
        k_s = self.single_stiffness_n_m / self.slices
        u = np.arange(samples) / samples
        n = self.engaged(force_n, u)
        after = np.roll(n, -1)
        idx = np.nonzero(n != after)[0]
        lo, hi = u[idx], u[idx] + 1.0 / samples  # value(lo) == n_lo, value(hi) == end
        n_lo, end = n[idx], after[idx]
        events_u, events_dn = [], []
        while len(lo):
            a, b = lo.copy(), hi.copy()
            while float(np.max(b - a)) > tol:  # value(a) == n_lo, value(b) != n_lo
                mid = 0.5 * (a + b)
                same = self.engaged(force_n, np.mod(mid, 1.0)) == n_lo
                a, b = np.where(same, mid, a), np.where(same, b, mid)
            n_b = self.engaged(force_n, np.mod(b, 1.0))
            events_u.append(np.mod(b, 1.0))
            events_dn.append(n_b - n_lo)
            more = n_b != end  # a second step inside the same sample interval
            lo, hi, n_lo, end = b[more], hi[more], n_b[more], end[more]
        ue = np.concatenate(events_u) if events_u else np.zeros(0)
        dn = np.concatenate(events_dn).astype(np.float64) if events_dn else np.zeros(0)
        c = np.empty(harmonics + 1, dtype=np.complex128)
        c[0] = k_s * (float(n[0]) + float(np.sum(dn * (1.0 - ue))))
        h = np.arange(1, harmonics + 1)
        c[1:] = k_s * np.exp(-2j * np.pi * np.outer(h, ue)) @ dn / (2j * np.pi * h)
        return c
