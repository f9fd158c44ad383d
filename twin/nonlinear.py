"""Nonlinear gear dynamics: backlash, multi-state meshing, Poincare sections, Lyapunov exponents.

Models (all dimensionless, time tau = omega_n t):

- :class:`MultistateBevel`: paper c's bending-torsional-axial bevel model (seven equations,
  ``x_n`` the relative displacement along the line of action) with backlash ``f(x_n)``,
  bearing clearance ``f_2``, time-varying mesh stiffness ``k(t)``, internal excitation
  ``F + eps w^2 cos(w t)`` and the meshing-state functions switching between driving-side
  contact, separation and back-side contact.
- :class:`BacklashOscillator`: the single-degree-of-freedom Kahraman-Singh gear pair (research
  notes section 1.1), the special case used to validate everything against closed forms.
- :class:`Lorenz` and :class:`DuffingOscillator`: smooth benchmarks with published Lyapunov
  spectra (research notes section 6.1).

All models run through one compiled kernel (:mod:`twin._pwl_core`): fixed RK4 steps per forcing
period with the switching points located inside the step, and the tangent dynamics integrated
alongside, mapped through the saltation matrix at each switch (paper c's mesh damping switches
off in separation, so the vector field jumps there).  :func:`reference_orbit` integrates the same
equations, written independently in numpy, with scipy's ``solve_ivp``; the tests hold the kernel
against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar, Literal, Protocol

import numpy as np

from . import _pwl_core as core
from .errors import TwinError
from .geometry import BevelGeometry

__all__ = [
    "BacklashOscillator",
    "Bifurcation",
    "DuffingOscillator",
    "Lorenz",
    "MotionClass",
    "MultistateBevel",
    "Orbit",
    "bifurcation_diagram",
    "contact_ratio_stiffness",
    "example_differential_bevel",
    "lyapunov_spectrum",
    "reference_orbit",
    "simulate",
]


class System(Protocol):
    """What the kernel needs from a model."""

    @property
    def model_id(self) -> int: ...
    @property
    def dimension(self) -> int: ...
    @property
    def period(self) -> float: ...
    @property
    def autonomous(self) -> bool: ...
    def param_array(self) -> np.ndarray: ...
    def switches(self) -> tuple[np.ndarray, np.ndarray]: ...
    def initial_state(self) -> np.ndarray: ...
    def reference_rhs(self, t: float, y: np.ndarray) -> np.ndarray: ...


def _f(x: np.ndarray | float, gap: float) -> Any:
    """Backlash function f(x) = x - g (x > g), 0 (|x| <= g), x + g (x < -g) (paper c; K&S 1990)."""
    return np.where(x > gap, x - gap, np.where(x < -gap, x + gap, 0.0))


def _harmonic_slots(harmonics: tuple[tuple[float, float], ...]) -> np.ndarray:
    if len(harmonics) > core.N_HARMONICS:
        raise TwinError(f"at most {core.N_HARMONICS} stiffness harmonics, got {len(harmonics)}")
    out = np.zeros(2 * core.N_HARMONICS)
    for i, (a, phi) in enumerate(harmonics):
        out[2 * i], out[2 * i + 1] = a, phi
    return out


def _stiffness(harmonics: tuple[tuple[float, float], ...], w: float, t: float) -> float:
    return 1.0 + sum(a * math.cos((i + 1) * w * t + phi) for i, (a, phi) in enumerate(harmonics))


def contact_ratio_stiffness(
    contact_ratio: float, *, double_to_single: float = 1.5, n_harmonics: int = 3
) -> tuple[tuple[float, float], ...]:
    """Harmonics (A_l, phi_l) of k(t) = 1 + sum A_l cos(l w t + phi_l) for a given contact ratio.

    The mesh stiffness is a rectangular wave: two pairs in contact for the fraction
    ``contact_ratio - 1`` of each mesh period (stiffness ``double_to_single`` times the single-pair
    value), one pair for the rest; normalised to mean 1 and truncated to ``n_harmonics``
    (a smooth k keeps the fixed-step integrator at full order).  Paper c computes k(t) with the
    micro-element method but does not print it; this is its standard square-wave stand-in.

    Examples
    --------
    Paper c's contact ratio 1.353:

    >>> [round(a, 4) for a, _ in contact_ratio_stiffness(1.353)]
    [0.2422, 0.1079, -0.0166]
    """
    d = contact_ratio - 1.0
    if not 0.0 < d < 1.0:
        raise TwinError(f"{contact_ratio=} must lie between 1 and 2")
    if double_to_single <= 1.0:
        raise TwinError(f"{double_to_single=} must be > 1 (two pairs are stiffer than one)")
    k_single = 1.0 / (1.0 + (double_to_single - 1.0) * d)
    jump = (double_to_single - 1.0) * k_single
    # rect(t) of duty d centred on t = 0: d + sum 2 sin(l pi d)/(l pi) cos(l w t)
    return tuple((2.0 * jump * math.sin(n * math.pi * d) / (n * math.pi), 0.0) for n in range(1, n_harmonics + 1))


# ----------------------------------------------------------------------------- benchmarks


class _Smooth:
    """Models with no switching coordinates."""

    __slots__ = ()

    def switches(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(0, np.int64), np.zeros(0)


class _Forced:
    """Models forced at `omega`: one forcing period is 2 pi / omega."""

    __slots__ = ()
    omega: float

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega


@dataclass(frozen=True, slots=True)
class Lorenz(_Smooth):
    """x' = s(y - x), y' = x(r - z) - y, z' = xy - b z; published spectrum (0.906, 0, -14.572)."""

    sigma: float = 10.0
    rho: float = 28.0
    beta: float = 8.0 / 3.0
    renormalisation_interval: float = 0.5

    model_id = core.LORENZ
    dimension = 3
    autonomous = True

    @property
    def period(self) -> float:
        return self.renormalisation_interval

    def param_array(self) -> np.ndarray:
        return np.array([self.sigma, self.rho, self.beta])

    def initial_state(self) -> np.ndarray:
        return np.array([1.0, 1.0, 1.0])

    def reference_rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        x, yy, z = y
        return np.array([self.sigma * (yy - x), x * (self.rho - z) - yy, x * yy - self.beta * z])


@dataclass(frozen=True, slots=True)
class DuffingOscillator(_Smooth, _Forced):
    """x'' + c x' + a x + b x^3 = A cos(w t); the defaults are Ueda's chaotic oscillator.

    Published spectrum (0.0999, 0, -0.1499) (research notes section 6.1, Sprott).
    """

    damping: float = 0.05
    linear: float = 0.0
    cubic: float = 1.0
    forcing: float = 7.5
    omega: float = 1.0

    model_id = core.DUFFING
    dimension = 2
    autonomous = False

    def param_array(self) -> np.ndarray:
        return np.array([self.damping, self.linear, self.cubic, self.forcing, self.omega])

    def initial_state(self) -> np.ndarray:
        return np.array([2.5, 0.0])

    def reference_rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        x, v = y
        return np.array([v, -self.damping * v - self.linear * x - self.cubic * x**3 + self.forcing * math.cos(self.omega * t)])


# ----------------------------------------------------------------------------- gear models


@dataclass(frozen=True, slots=True)
class BacklashOscillator(_Forced):
    """x'' + 2 zeta x' + k(t) f(x) = F_m + F_a cos(W t)  (times W^2 when ``internal``).

    Kahraman & Singh's gear pair (research notes section 1.1): x is the dynamic transmission error
    over half the backlash (so the gap is 1), time is scaled by the mesh natural frequency.
    """

    omega: float = 1.0
    zeta: float = 0.05
    mean_force: float = 0.1
    alt_force: float = 0.1
    internal: bool = False
    stiffness_harmonics: tuple[tuple[float, float], ...] = ()
    gap: float = 1.0

    model_id = core.SDOF
    dimension = 2
    autonomous = False
    mesh_coordinate = 0  # state index of the mesh displacement
    mesh_switch_index = 0  # index (in switches()) of the mesh backlash

    def __post_init__(self) -> None:
        _positive(omega=self.omega, gap=self.gap)
        if self.zeta < 0:
            raise TwinError(f"zeta={self.zeta} must be >= 0")
        _harmonic_slots(self.stiffness_harmonics)

    def param_array(self) -> np.ndarray:
        head = [self.zeta, self.mean_force, self.alt_force, float(self.internal), self.omega, self.gap]
        return np.concatenate([head, _harmonic_slots(self.stiffness_harmonics)])

    def switches(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0], np.int64), np.array([self.gap])

    def initial_state(self) -> np.ndarray:
        return np.array([self.gap + self.mean_force, 0.0])

    def linear_amplitude(self) -> float:
        """Closed-form amplitude of the no-impact response (k = 1): F_a / sqrt((1 - W^2)^2 + (2 zeta W)^2)."""
        fa = self.alt_force * (self.omega**2 if self.internal else 1.0)
        return fa / math.hypot(1.0 - self.omega**2, 2.0 * self.zeta * self.omega)

    def reference_rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        x, v = y
        force = self.alt_force * math.cos(self.omega * t) * (self.omega**2 if self.internal else 1.0)
        k = _stiffness(self.stiffness_harmonics, self.omega, t)
        return np.array([v, self.mean_force + force - 2.0 * self.zeta * v - k * float(_f(x, self.gap))])


BEARINGS = ("x_p", "y_p", "z_p", "x_g", "y_g", "z_g")
STATE_NAMES = (*BEARINGS, "x_n")


@dataclass(frozen=True, slots=True)
class MultistateBevel(_Forced):
    """Paper c's dimensionless bending-torsional-axial bevel model with multi-state meshing.

    State: q = (x_p, y_p, z_p, x_g, y_g, z_g, x_n) and q'.  With P = h (k(t) f(x_n) + 2 zeta x_n')
    the mesh force (h = 1 in driving-side or back-side contact, 0 in separation: paper c's
    L_c(t) with the pairs' shares summing to one),

        q_i'' + 2 zeta_i q_i' + k_i f_2(q_i) + mu_i c_i P = 0          (i = 1..6, bearings)
        x_n'' - sum_i c_i q_i'' + P = F + eps w^2 cos(w t)             (mesh)

    where x_n = sum_i c_i q_i + (torsional part) - e(t), so the c_i are paper c's a_1..a_6 with
    their signs (the mesh-direction cosines of pinion and gear) and mu_i = m_e / m_i.  Paper c
    prints separate r_l(t, x_n) in the bearing equations; here the force on each coordinate is
    -dx_n/dq_i P, the sign that keeps the mesh force restoring (as printed, the x and y equations
    would have opposite couplings).  f is the backlash function with half-gap D, f_2 the bearing
    clearance function with half-gap d (paper c: D = d = 1).

    Back-side contact uses the same line of action with the stiffness scaled by
    ``back_stiffness_ratio`` (symmetric straight-bevel teeth: 1).  Friction (paper c's lambda mu
    terms) is not modelled.
    """

    omega: float = 1.0
    epsilon: float = 0.18  # paper c
    mean_force: float = 0.14  # paper c: F
    zeta: float = 0.03  # paper c
    backlash: float = 1.0  # paper c: D
    bearing_clearance: float = 1.0  # paper c: d
    bearing_stiffness: tuple[float, ...] = (0.16, 0.16, 0.16, 0.2, 0.2, 0.2)  # paper c: k_1l, k_2l
    bearing_damping: tuple[float, ...] = (0.03,) * 6  # not in paper c: taken equal to zeta
    mesh_direction: tuple[float, ...] = (0.0,) * 6  # c_i; see example_differential_bevel()
    mass_ratio: tuple[float, ...] = (1.0,) * 6  # mu_i: paper c's equations carry none
    stiffness_harmonics: tuple[tuple[float, float], ...] = field(default_factory=lambda: contact_ratio_stiffness(1.353))
    back_stiffness_ratio: float = 1.0
    mesh_damping_in_separation: bool = False

    model_id = core.BEVEL
    dimension = 14
    autonomous = False
    mesh_coordinate = 6  # x_n

    @classmethod
    def from_geometry(
        cls, geometry: BevelGeometry, *, contact_ratio: float | None = None, flank_sign: int = 1, **overrides: Any
    ) -> MultistateBevel:
        """The model of a real pair: mesh-direction cosines from its geometry, k(t) from its contact ratio.

        The line of action (research notes section 2.2) is taken in one frame for both gears:
        X tangential, Y along the pinion radius (the gear axis for 90 deg shafts), Z along the
        pinion axis; the gear's displacements enter x_n with the opposite sign.
        """
        n_t, n_a, n_r = (float(v) for v in geometry.line_of_action(flank_sign))
        kw: dict[str, Any] = {"mesh_direction": (n_t, n_r, n_a, -n_t, -n_r, -n_a)}
        if contact_ratio is not None:
            kw["stiffness_harmonics"] = contact_ratio_stiffness(contact_ratio)
        kw.update(overrides)
        return cls(**kw)

    def __post_init__(self) -> None:
        _positive(omega=self.omega, backlash=self.backlash)
        if self.bearing_clearance < 0 or self.zeta < 0:
            raise TwinError(f"bearing_clearance={self.bearing_clearance} and zeta={self.zeta} must be >= 0")
        for name in ("bearing_stiffness", "bearing_damping", "mesh_direction", "mass_ratio"):
            if len(getattr(self, name)) != 6:
                raise TwinError(f"{name} needs 6 values ({', '.join(BEARINGS)}), got {getattr(self, name)!r}")
        _harmonic_slots(self.stiffness_harmonics)

    def param_array(self) -> np.ndarray:
        p = np.zeros(core.N_BEVEL)
        p[:8] = [
            self.zeta,
            self.mean_force,
            self.epsilon,
            self.omega,
            self.backlash,
            self.bearing_clearance,
            self.back_stiffness_ratio,
            float(self.mesh_damping_in_separation),
        ]
        p[core.B_KB : core.B_KB + 6] = self.bearing_stiffness
        p[core.B_ZB : core.B_ZB + 6] = self.bearing_damping
        p[core.B_C : core.B_C + 6] = self.mesh_direction
        p[core.B_MU : core.B_MU + 6] = self.mass_ratio
        p[core.B_HARM :] = _harmonic_slots(self.stiffness_harmonics)
        return p

    def switches(self) -> tuple[np.ndarray, np.ndarray]:
        """Switching coordinates: the six bearings (when there is clearance), then the mesh."""
        if self.bearing_clearance > 0:
            return np.arange(7, dtype=np.int64), np.array([self.bearing_clearance] * 6 + [self.backlash])
        return np.array([6], np.int64), np.array([self.backlash])

    @property
    def mesh_switch_index(self) -> int:
        """Index of the mesh backlash in switches(): after the bearings when they have clearance."""
        return 6 if self.bearing_clearance > 0 else 0

    def static_state(self) -> np.ndarray:
        """The static equilibrium under the mean load F (driving-side contact, bearings loaded)."""
        c = np.asarray(self.mesh_direction)
        mu = np.asarray(self.mass_ratio)
        kb = np.asarray(self.bearing_stiffness)
        # bearing i carries mu_i c_i P with P = F at rest; x_n = D + F
        p_static = self.mean_force
        f2 = -mu * c * p_static / kb
        q = np.where(f2 > 0, f2 + self.bearing_clearance, np.where(f2 < 0, f2 - self.bearing_clearance, 0.0))
        y = np.zeros(14)
        y[:6] = q
        y[6] = self.backlash + p_static
        return y

    def initial_state(self) -> np.ndarray:
        return self.static_state()

    def reference_rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        q, v = y[:7], y[7:]
        c = np.asarray(self.mesh_direction)
        xn, vn = q[6], v[6]
        k = _stiffness(self.stiffness_harmonics, self.omega, t)
        if xn > self.backlash:
            mesh = k * (xn - self.backlash) + 2.0 * self.zeta * vn
        elif xn < -self.backlash:
            mesh = self.back_stiffness_ratio * k * (xn + self.backlash) + 2.0 * self.zeta * vn
        else:
            mesh = 2.0 * self.zeta * vn if self.mesh_damping_in_separation else 0.0
        acc = (
            -2.0 * np.asarray(self.bearing_damping) * v[:6]
            - np.asarray(self.bearing_stiffness) * _f(q[:6], self.bearing_clearance)
            - np.asarray(self.mass_ratio) * c * mesh
        )
        acc_n = self.mean_force + self.epsilon * self.omega**2 * math.cos(self.omega * t) - mesh + float(c @ acc)
        return np.concatenate([v, acc, [acc_n]])


def example_differential_bevel(**overrides: Any) -> MultistateBevel:
    """Paper c's 10/16 straight bevel pair with its dimensionless parameters (F 0.14, eps 0.18, ...).

    Examples
    --------
    >>> m = example_differential_bevel()
    >>> [round(c, 4) for c in m.mesh_direction[:3]]
    [0.9063, 0.3584, 0.224]
    """
    g = BevelGeometry.from_values(
        pinion_teeth=10,
        gear_teeth=16,
        module_mm=4.0,
        face_width_mm=10.0,
        normal_pressure_angle_deg=25.0,
        mean_spiral_angle_deg=0.0,
        pitch_cone_pinion_deg=32.0054,
    )
    return MultistateBevel.from_geometry(g, contact_ratio=1.353, **overrides)


def _positive(**values: float) -> None:
    for name, value in values.items():
        if not (value > 0 and math.isfinite(value)):
            raise TwinError(f"{name}={value} must be > 0")


# ----------------------------------------------------------------------------- orbits


@dataclass(frozen=True, slots=True)
class MotionClass:
    """Paper c's N-P-Q: period N (in forcing periods), P tooth separations and Q back-side contacts per period.

    ``period`` is 0 for motion with no period up to the search limit: labelled "chaos" when the
    largest Lyapunov exponent is known and positive, else "aperiodic" (quasi-periodic, or a
    transient longer than the run).
    """

    period: int
    separations: int
    back_contacts: int
    separations_per_period: float
    back_contacts_per_period: float
    lyapunov_max: float = math.nan

    CHAOS_THRESHOLD: ClassVar[float] = 1e-3

    @property
    def periodic(self) -> bool:
        return self.period > 0

    @property
    def chaotic(self) -> bool:
        return not self.periodic and self.lyapunov_max > self.CHAOS_THRESHOLD

    @property
    def label(self) -> str:
        if self.periodic:
            return f"{self.period}-{self.separations}-{self.back_contacts}"
        return "chaos" if self.chaotic else "aperiodic"


@dataclass(frozen=True, slots=True)
class Orbit:
    """A simulated steady motion: Poincare sections, switches, optional trajectory and Lyapunov exponents.

    ``strobe`` (n_record, n): the time section Gamma_n, the state at t = k 2 pi / w.
    ``events`` (n_events, 4 + n): t, switch index, from region, to region, state at the switch.
    ``trajectory`` (n_samples, 1 + n): t and the state, every ``trajectory_stride`` steps.
    """

    system: Any
    strobe: np.ndarray
    events: np.ndarray
    trajectory: np.ndarray
    lyapunov: np.ndarray
    switches: int  # all switches, transient included
    grazing: int  # switches so tangential that the saltation map was skipped
    events_dropped: int  # recorded-period switches beyond the event buffer (counted, not stored)
    unresolved_steps: int = 0  # steps with more than MAX_EVENTS_PER_STEP switches (chattering)

    def mesh_events(self) -> np.ndarray:
        result: np.ndarray = self.events[self.events[:, 1] == self.system.mesh_switch_index]
        return result

    def mesh_transitions(self, from_region: int, to_region: int) -> np.ndarray:
        """Rows of :attr:`events` where the mesh went from one region to another (+1, 0, -1)."""
        e = self.mesh_events()
        result: np.ndarray = e[(e[:, 2] == from_region) & (e[:, 3] == to_region)]
        return result

    def section_drive(self) -> np.ndarray:
        """Gamma_p: states where the driving-side contact ends (x_n falls through +D)."""
        return self.mesh_transitions(1, 0)[:, 4:]

    def section_back(self) -> np.ndarray:
        """Gamma_k: states where back-side contact begins (x_n falls through -D)."""
        return self.mesh_transitions(0, -1)[:, 4:]

    @property
    def mesh_coordinate(self) -> int:
        return int(self.system.mesh_coordinate)

    def classify(self, *, max_period: int = 32, tol: float = 1e-4) -> MotionClass:
        """Paper c's N-P-Q classification from the time section and the mesh switches.

        Period N is the smallest shift that maps the time section onto itself within
        ``tol`` x (1 + its extent); P and Q count falls through +D and -D per N periods.
        """
        s = self.strobe
        n_rec = s.shape[0]
        scale = 1.0 + float(np.max(np.ptp(s, axis=0))) if n_rec else 1.0
        period = 0
        for n in range(1, min(max_period, n_rec // 2) + 1):
            if float(np.max(np.abs(s[n:] - s[:-n]))) <= tol * scale:
                period = n
                break
        sep = self.mesh_transitions(1, 0).shape[0]
        back = self.mesh_transitions(0, -1).shape[0]
        per_sep = sep / n_rec if n_rec else 0.0
        per_back = back / n_rec if n_rec else 0.0
        lmax = float(self.lyapunov[0]) if self.lyapunov.size else math.nan
        if period:
            return MotionClass(period, round(per_sep * period), round(per_back * period), per_sep, per_back, lmax)
        return MotionClass(0, 0, 0, per_sep, per_back, lmax)


def _regions(system: Any, y: np.ndarray) -> np.ndarray:
    """The region (+1, 0, -1) of each switching coordinate at state y."""
    sw_idx, sw_gap = system.switches()
    return np.array([core.region_of(float(y[i]), float(g)) for i, g in zip(sw_idx, sw_gap, strict=True)], np.int64)


def simulate(
    system: Any,
    *,
    n_transient: int = 300,
    n_record: int = 100,
    steps_per_period: int = 256,
    n_lyapunov: int = 0,
    trajectory_stride: int = 0,
    y0: np.ndarray | None = None,
    max_events: int = 200_000,
) -> Orbit:
    """Integrate `system` for n_transient + n_record forcing periods and record the last n_record.

    Parameters
    ----------
    steps_per_period : int
        Fixed RK4 steps per forcing period; switches inside a step are located exactly.
    n_lyapunov : int
        How many Lyapunov exponents to compute over the recorded periods (0 for none).
    trajectory_stride : int
        Keep every this many steps of the recorded periods (0: no trajectory).
    """
    if n_record < 1 or n_transient < 0 or steps_per_period < 4:
        raise TwinError(f"{n_record=} must be >= 1, {n_transient=} >= 0 and {steps_per_period=} >= 4")
    if not 0 <= n_lyapunov <= system.dimension:
        raise TwinError(f"{n_lyapunov=} must lie in 0..{system.dimension}")
    y = np.array(system.initial_state() if y0 is None else y0, dtype=float)
    sw_idx, sw_gap = system.switches()
    reg = _regions(system, y)
    strobe = np.zeros((n_record, system.dimension))
    events = np.zeros((max_events, 4 + system.dimension))
    n_traj = (n_record * steps_per_period) // trajectory_stride if trajectory_stride else 0
    traj = np.zeros((n_traj, 1 + system.dimension))
    _, _, lyap, n_ev, counts = core.integrate(
        system.model_id,
        y,
        reg,
        system.param_array(),
        sw_idx,
        sw_gap,
        system.period,
        steps_per_period,
        n_transient,
        n_record,
        n_lyapunov,
        strobe,
        events,
        traj,
        max(trajectory_stride, 1),
    )
    return Orbit(
        system, strobe, events[:n_ev], traj, np.sort(lyap)[::-1], int(counts[0]), int(counts[1]), int(counts[3]), int(counts[2])
    )


def lyapunov_spectrum(
    system: Any,
    *,
    n_exponents: int | None = None,
    n_transient: int = 200,
    n_record: int = 2000,
    steps_per_period: int = 256,
    include_time: bool = False,
) -> np.ndarray:
    """The Lyapunov exponents (largest first), tangent-space method with Gram-Schmidt each period.

    For a forced system ``include_time`` appends the zero exponent of the time direction, so the
    result reads like the spectrum of the autonomous extended system (Sprott's convention).
    """
    k = system.dimension if n_exponents is None else n_exponents
    orbit = simulate(system, n_transient=n_transient, n_record=n_record, steps_per_period=steps_per_period, n_lyapunov=k)
    lyap = orbit.lyapunov
    if include_time and not system.autonomous:
        lyap = np.sort(np.append(lyap, 0.0))[::-1]
    return lyap


# ----------------------------------------------------------------------------- reference path


def reference_orbit(
    system: Any, *, n_periods: int, y0: np.ndarray | None = None, rtol: float = 1e-11, atol: float = 1e-12
) -> np.ndarray:
    """The time section over n_periods from scipy ``solve_ivp`` (DOP853) on ``reference_rhs``.

    The equations are the numpy transcription in each model (independent of the compiled kernel);
    integration restarts at every switch found by ``solve_ivp``'s event location, so no step
    straddles a kink.  Slow; for tests and the benchmark baseline.  Returns (n_periods + 1, n).
    """
    from scipy.integrate import solve_ivp

    y = np.array(system.initial_state() if y0 is None else y0, dtype=float)
    sw_idx, sw_gap = system.switches()
    boundaries = [(int(i), s * float(g)) for i, g in zip(sw_idx, sw_gap, strict=True) for s in (1.0, -1.0)]

    def make_event(i: int, b: float) -> Any:
        def event(t: float, yy: np.ndarray) -> float:
            return float(yy[i] - b)

        event.terminal = True  # type: ignore[attr-defined]
        return event

    events = [make_event(i, b) for i, b in boundaries]
    out = [y.copy()]
    period = system.period
    for k in range(n_periods):
        t, t_end = k * period, (k + 1) * period
        while t < t_end:
            sol = solve_ivp(system.reference_rhs, (t, t_end), y, method="DOP853", rtol=rtol, atol=atol, events=events or None)
            y = sol.y[:, -1].copy()
            if sol.status == 1:  # a switch: restart just past it (the field is continuous up to damping)
                t_hit = float(sol.t[-1])
                if t_hit - t < 1e-12 * period:  # sitting on the boundary: step over it without events
                    nudge = solve_ivp(
                        system.reference_rhs, (t_hit, min(t_hit + 1e-6 * period, t_end)), y, method="DOP853", rtol=rtol, atol=atol
                    )
                    y, t_hit = nudge.y[:, -1].copy(), float(nudge.t[-1])
                t = t_hit
            else:
                t = t_end
        out.append(y.copy())
    return np.array(out)


# ----------------------------------------------------------------------------- bifurcation


@dataclass(frozen=True, slots=True)
class Bifurcation:
    """A bifurcation diagram: the time section of one coordinate against a swept parameter.

    ``points[d]`` (n_values, n_record): the coordinate at each recorded period, for direction
    ``directions[d]`` ("up" or "down"; values are always stored in ascending order).
    """

    param: str
    values: np.ndarray
    directions: tuple[str, ...]
    coordinate: int
    points: np.ndarray
    classes: tuple[tuple[MotionClass, ...], ...]
    lyapunov_max: np.ndarray  # (n_directions, n_values); NaN when not computed
    switches: np.ndarray  # (n_directions, n_values)

    def to_dict(self) -> dict[str, Any]:
        return {
            "param": self.param,
            "values": self.values.tolist(),
            "coordinate": self.coordinate,
            "directions": {
                d: {
                    "motion": [c.label for c in self.classes[i]],
                    "separations_per_period": [c.separations_per_period for c in self.classes[i]],
                    "back_contacts_per_period": [c.back_contacts_per_period for c in self.classes[i]],
                    "lyapunov_max": [None if not math.isfinite(x) else float(x) for x in self.lyapunov_max[i]],
                    "poincare": self.points[i].tolist(),
                }
                for i, d in enumerate(self.directions)
            },
        }


def bifurcation_diagram(
    system: Any,
    param: str,
    values: np.ndarray,
    *,
    n_transient: int = 300,
    n_record: int = 100,
    steps_per_period: int = 256,
    directions: tuple[Literal["up", "down"], ...] = ("up",),
    continuation: bool = True,
    lyapunov: bool = False,
    coordinate: int | None = None,
    max_events_per_point: int = 20_000,
) -> Bifurcation:
    """Sweep `param` of `system` over `values` and record the time section at each value.

    With ``continuation`` each value starts from the state the previous one ended in (so sweeping
    up and down shows hysteresis); the directions run in parallel.  Without it every value starts
    from the system's initial state and the values run in parallel.  Uses every core numba has.
    """
    names = {f.name for f in fields(system)}
    if param not in names:
        raise TwinError(f"{param=} is not a parameter of {type(system).__name__}: choose one of {sorted(names)}")
    vals = np.sort(np.asarray(values, dtype=float))
    if vals.ndim != 1 or vals.size < 1:
        raise TwinError("values must be a non-empty 1-D sequence")
    systems = [replace(system, **{param: float(v)}) for v in vals]
    params = np.array([s.param_array() for s in systems])
    periods = np.array([s.period for s in systems])
    coord = system.mesh_coordinate if coordinate is None else coordinate
    n = len(vals)
    sw_idx, sw_gap = system.switches()
    y0 = np.array(system.initial_state(), float)
    reg0 = _regions(system, y0)
    results = []
    for d in directions:
        if d not in ("up", "down"):
            raise TwinError(f"direction {d!r} must be 'up' or 'down'")
    if continuation:
        # direction i sweeps its own copy of the values, rows i n .. i n + n - 1
        chains = np.array(
            [[i * n, i * n + n - 1] if d == "up" else [i * n + n - 1, i * n] for i, d in enumerate(directions)], np.int64
        )
        big = np.tile(params, (len(directions), 1))
        strobes, lyaps, events, n_events, counts = core.sweep(
            system.model_id,
            y0,
            reg0,
            big,
            sw_idx,
            sw_gap,
            np.tile(periods, len(directions)),
            steps_per_period,
            n_transient,
            n_record,
            1 if lyapunov else 0,
            max_events_per_point,
            chains,
        )
        for i in range(len(directions)):
            sl = slice(i * n, (i + 1) * n)
            results.append((strobes[sl], lyaps[sl], events[sl], n_events[sl], counts[sl]))
    else:
        chains = np.array([[i, i] for i in range(n)], np.int64)
        out = core.sweep(
            system.model_id,
            y0,
            reg0,
            params,
            sw_idx,
            sw_gap,
            periods,
            steps_per_period,
            n_transient,
            n_record,
            1 if lyapunov else 0,
            max_events_per_point,
            chains,
        )
        results = [out] * len(directions)
    points, classes, lmax, sws = [], [], [], []
    for strobes, lyaps, events, n_events, counts in results:
        points.append(strobes[:, :, coord])
        cl = []
        for j in range(n):
            orbit = Orbit(
                systems[j],
                strobes[j],
                events[j, : n_events[j]],
                np.zeros((0, 1 + system.dimension)),
                lyaps[j] if lyapunov else np.zeros(0),
                int(counts[j, 0]),
                int(counts[j, 1]),
                int(counts[j, 3]),
                int(counts[j, 2]),
            )
            cl.append(orbit.classify())
        classes.append(tuple(cl))
        lmax.append(lyaps[:, 0] if lyapunov else np.full(n, np.nan))
        sws.append(counts[:, 0])
    return Bifurcation(param, vals, tuple(directions), coord, np.array(points), tuple(classes), np.array(lmax), np.array(sws))
