"""The thermal path of a spiral bevel pair: how the gear body and oil temperatures reach the
vibration (paper b §3-4; research notes §4.3).

Paper b §3: "heat significantly impacts the time-varying meshing stiffness and damping". Two
physical effects change the mesh stiffness as the bodies heat, and one its damping as the oil does:

* Young's modulus falls with temperature, E(T) = E_ref (1 + dE/dT (T - T_ref)) with
  dE/dT / E = -3.3e-4 /K (Roark's tables for carbon and nickel steels, research notes §4.3), so the
  elastic stiffness k_e(T) = k_e(T_ref) E(T) / E(T_ref): a load-independent softening, 1.3 % over
  paper b's 40 K.
* Each body expands, Delta r_i = alpha r_mi (T_i - T_0) from the temperature T_0 the pair was set
  up at (alpha = 11.6e-6 /K for 9310, paper b Table 1). Projected on the tooth normal at the pitch
  point, paper b's Delta t = (Delta x cos w - Delta y sin w) cos beta_m becomes
  Delta t_i = Delta r_i sin alpha_t cos beta_m (alpha_t the transverse pressure angle of the
  virtual gear). Paper b turns the "thermal load" k_e Delta t into a thermal-elastic coupling load
  E_t k_e Delta t and measures it against the mechanical load F_n (its Eq. for k_T):

      k_T = F_n k_e / (F_n + E_t k_e (Delta t_1 + Delta t_2))

  so the softening is x / (1 + x) with x = E_t k_e Delta t / F_n: inversely proportional to the
  load. k_e here is the *reference* elastic stiffness -- ISO 10300-1's c_gamma b_eff at full load
  (C_F = 1) and T_ref --, the same at every torque, so that the load enters only through F_n
  (ISO's light-load factor describes an incomplete contact pattern, not a thermal effect).
* The oil film between the flanks damps the mesh as a viscous layer does, in proportion to the
  oil's viscosity, while the rest of the mesh damping -- the teeth's and bodies' material
  hysteresis -- does not change with the oil. Linear in nu is an assumption, a first-order law: a
  Newtonian layer of fixed thickness damps in proportion to its viscosity, but an EHL film also thins
  as the oil does, which a tribo-dynamic model would take in (Li & Kahraman 2011 give the mesh
  interface damping from the EHL contacts alone; Liu et al. 2015 characterise the lubricant's
  damping of lightly loaded pairs against the oil temperature). With s the film's share of the mesh
  damping ratio zeta_ref at 40 degC oil (the config's ``mesh_damping_ratio``),
  zeta(T_oil) = zeta_ref ((1 - s) + s nu(T_oil) / nu(40 degC)), nu from ASTM D341 through the
  oil's datasheet values (:mod:`twin.oil`). Nothing in this law depends on the load: the load
  dependence of the vibration's rise comes from the dynamics -- at light load the pair's excitation
  sits in the mesh harmonics near its mesh mode, whose response the damping controls, at heavy load
  in the lower harmonics, whose response it hardly touches (docs/twin-thermal.md shows both).

:class:`ThermalPath` holds the three parameters a calibration may fit, each inside
:data:`THERMAL_RANGES`: E_t (paper b gives no value), the film's damping share s and T_0; and, not
calibrated, the modulus slope dE/dT (a material constant) and the oil's viscosities.

The twin meets the stiffness as paper b does (§3: the time-varying stiffness at each temperature
"incorporated into the dynamic model"): the loaded tooth contact's time-varying stiffness at the
static load, with all its harmonics (:meth:`twin.response.GearPairModel.linearized`), scaled by
k_T(T) / k_e(T_ref). The contact's state-dependent engagement itself is not re-solved at each
temperature: inside the contact a uniformly softer flank engages its extended contact earlier and
runs smoother at heavy load, which would contradict the rise paper b measures at 100 N*m
(docs/twin-thermal.md shows the two side by side).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import TwinError
from .geometry import BevelGeometry
from .oil import ISO_VG68_NU100_MM2_S, walther_viscosity_mm2_s

if TYPE_CHECKING:  # the config loader imports this module: no numerical stack at import
    from .response import GearPairModel

__all__ = [
    "DAMPING_REF_OIL_C",
    "DE_DT_REL",
    "E_T_DEFAULT",
    "THERMAL_RANGES",
    "YOUNGS_SLOPE_RANGE_PER_K",
    "ThermalPath",
    "ThermalStiffness",
    "fit_rise_ratio",
    "thermal_mesh_stiffness",
    "thermal_vibration_table",
]

E_T_DEFAULT = 0.04  # uncalibrated: the geometric middle of its range (THERMAL_RANGES)
DE_DT_REL = -3.3e-4  # 1/K
YOUNGS_SLOPE_RANGE_PER_K = (-3.5e-4, -2.5e-4)  # Roark's tables: carbon and nickel steels, 21-260 degC
DAMPING_REF_OIL_C = 40.0  # the config's mesh damping ratio is the one at this oil temperature (ISO 3448's)
# parameter -> (low, high, where the range comes from)
THERMAL_RANGES: dict[str, tuple[float, float, str]] = {
    # paper b gives no value. 0.15 makes the coupling load 0.8x the mechanical load at its lightest
    # point (20 N*m, 82 degC body): a 45 % stiffness loss, already far more than E(T)'s 1.3 %
    "e_t": (0.01, 0.15, "paper b gives none: a weak coupling .. a 45 % stiffness loss at 20 N*m, 82 degC"),
    # no source gives the split for this rig: from none of the mesh damping in the film to the film
    # carrying nearly all of it (Li & Kahraman 2011's mesh interface damping is the EHL contacts' alone)
    "film_damping_share": (0.0, 0.9, "the oil film's share of the mesh damping at 40 degC: none .. nearly all"),
    "setup_temp_c": (15.0, 30.0, "a workshop's temperature when the pair's backlash and pattern were set"),
}


@dataclass(frozen=True, slots=True)
class ThermalPath:
    """The thermal path: its calibration parameters (ranges: :data:`THERMAL_RANGES`), then what is
    not calibrated (module docstring)."""

    e_t: float = E_T_DEFAULT  # paper b's thermal-elastic contact coefficient
    film_damping_share: float = 0.0  # s: the oil film's share of the mesh damping at 40 degC oil
    setup_temp_c: float = 20.0  # T_0: no thermal deformation at this body temperature
    # not calibrated: a material constant and the oil's datasheet
    youngs_modulus_slope_per_k: float = DE_DT_REL  # (dE/dT) / E
    oil_viscosity_40c_mm2_s: float = 68.0  # ISO VG 68
    oil_viscosity_100c_mm2_s: float = ISO_VG68_NU100_MM2_S
    ref_temp_c: float = 20.0  # T_ref of the reference elastic stiffness

    def __post_init__(self) -> None:
        lo_e, hi_e = YOUNGS_SLOPE_RANGE_PER_K
        ranges = {**THERMAL_RANGES, "youngs_modulus_slope_per_k": (lo_e, hi_e, "")}
        for name, (lo, hi, _) in ranges.items():
            value = getattr(self, name)
            if not lo <= value <= hi:
                raise TwinError(f"the thermal path's {name} = {value:g} is outside its range [{lo:g}, {hi:g}]")
        # the oil's two viscosities must make a line (falling from 40 to 100 degC)
        walther_viscosity_mm2_s(DAMPING_REF_OIL_C, nu40_mm2_s=self.oil_viscosity_40c_mm2_s,
                                nu100_mm2_s=self.oil_viscosity_100c_mm2_s)  # fmt: skip

    def with_values(self, **values: float) -> ThermalPath:
        return dataclasses.replace(self, **values)

    def mesh_damping_factor(self, oil_temp_c: float) -> float:
        """zeta(T_oil) / zeta_ref = (1 - s) + s nu(T_oil) / nu(40 degC) (module docstring)."""
        if self.film_damping_share == 0.0:
            return 1.0
        nu40 = self.oil_viscosity_40c_mm2_s  # nu(DAMPING_REF_OIL_C): the Walther line's own anchor
        ratio = walther_viscosity_mm2_s(oil_temp_c, nu40_mm2_s=nu40, nu100_mm2_s=self.oil_viscosity_100c_mm2_s) / nu40
        return (1.0 - self.film_damping_share) + self.film_damping_share * ratio


@dataclass(frozen=True, slots=True)
class ThermalStiffness:
    """The mesh stiffness at a body temperature and load, and how it got there (SI)."""

    elastic_n_m: float  # k_e at the temperature (E(T) scaling only)
    thermal_n_m: float  # k_T
    normal_force_n: float
    normal_expansion_m: float  # Delta t_1 + Delta t_2

    @property
    def ratio(self) -> float:
        """k_T / k_e."""
        return self.thermal_n_m / self.elastic_n_m


def thermal_mesh_stiffness(
    g: BevelGeometry,
    *,
    elastic_stiffness_ref_n_m: float,
    pinion_torque_nm: float,
    pinion_temp_c: float,
    gear_temp_c: float | None = None,
    expansion_per_k: float = 11.6e-6,
    path: ThermalPath | None = None,
) -> ThermalStiffness:
    """k_T of the pair at body temperatures (degC) under `pinion_torque_nm` (module docstring);
    `elastic_stiffness_ref_n_m` is k_e at the path's reference temperature.

    Examples
    --------
    Paper b's pair, 40 -> 80 degC bodies at 20 N*m: the stiffness falls.

    >>> from twin.geometry import example_scuffing_rig
    >>> g = example_scuffing_rig()
    >>> cold = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=2e8, pinion_torque_nm=20, pinion_temp_c=40)
    >>> hot = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=2e8, pinion_torque_nm=20, pinion_temp_c=80)
    >>> hot.thermal_n_m < cold.thermal_n_m
    True
    """
    p = path or ThermalPath()
    gear_temp = pinion_temp_c if gear_temp_c is None else gear_temp_c
    mean_temp = 0.5 * (pinion_temp_c + gear_temp)
    k_e = elastic_stiffness_ref_n_m * (1.0 + p.youngs_modulus_slope_per_k * (mean_temp - p.ref_temp_c))
    r1, r2 = g.mean_pitch_radii_m
    proj = math.sin(g.transverse_pressure_angle_rad) * math.cos(g.mean_spiral_angle_rad)
    dt = expansion_per_k * (r1 * (pinion_temp_c - p.setup_temp_c) + r2 * (gear_temp - p.setup_temp_c)) * proj
    f_t = pinion_torque_nm / r1
    f_n = f_t / (math.cos(g.normal_pressure_angle_rad) * math.cos(g.mean_spiral_angle_rad))
    if f_n <= 0:
        return ThermalStiffness(k_e, k_e, f_n, dt)
    k_t = f_n * k_e / (f_n + p.e_t * k_e * max(dt, 0.0))
    return ThermalStiffness(k_e, k_t, f_n, dt)


def thermal_vibration_table(
    pair_at: Callable[[float], GearPairModel],
    *,
    reference_stiffness_n_m: float,
    speed_rpm: float,
    pinion_torques_nm: tuple[float, ...],
    body_temps_c: tuple[float, float],
    oil_temps_c: tuple[float, float] | None = None,
    path: ThermalPath | None = None,
    measure: Callable[[Any, float], Any] | None = None,
    sensor_temps_c: tuple[float, float] | None = None,
    expansion_per_k: float = 11.6e-6,
    record_periods: int = 32,
) -> list[dict[str, Any]]:
    """Housing acceleration RMS and SD of the twin at two body (and oil) temperatures per pinion
    torque, and their relative rise (paper b §4's comparison). `pair_at(gear_torque)` gives the pair
    with its loaded tooth contact; `reference_stiffness_n_m` is k_e of the module docstring; the oil
    temperatures (default: the body's) set the mesh damping. `measure(a, sensor_temp_c)` is the
    measurement chain (:meth:`twin.sensor.AccelerometerChain.measure`; none: the acceleration
    itself), at `sensor_temps_c` (default: the oil temperatures)."""
    from features.time_domain import rms, standard_deviation

    from .response import steady_state

    p = path or ThermalPath()
    oil_temps = oil_temps_c or body_temps_c
    sensor_temps = sensor_temps_c or oil_temps
    rows = []
    for torque in pinion_torques_nm:
        pair = pair_at(torque)
        g = pair.linear.geometry
        linear = pair.linearized()
        stats = []
        for temp, oil_temp, sensor_temp in zip(body_temps_c, oil_temps, sensor_temps, strict=True):
            th = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=reference_stiffness_n_m, pinion_torque_nm=torque,
                                        pinion_temp_c=temp, expansion_per_k=expansion_per_k, path=p)  # fmt: skip
            factor = th.thermal_n_m / reference_stiffness_n_m
            lin = linear.linear
            zeta = lin.mesh_damping_ratio * p.mesh_damping_factor(oil_temp)
            hot = dataclasses.replace(linear, linear=dataclasses.replace(
                lin, mesh_stiffness_n_m=lin.mesh_stiffness_n_m * factor, mesh_damping_ratio=zeta))  # fmt: skip
            r = steady_state(hot, speed_rpm=speed_rpm, record_periods=record_periods)
            a = r.housing_acceleration(hot)
            if measure is not None:
                a = measure(a, sensor_temp)
            stats.append((hot.linear.mesh_stiffness_n_m, hot.linear.mesh_mode_hz(), zeta, float(rms(a)),
                          float(standard_deviation(a))))  # fmt: skip
        (k0, f0, z0, rms0, sd0), (k1, f1, z1, rms1, sd1) = stats
        rows.append({
            "pinion_torque_nm": float(torque), "gear_torque_nm": float(torque) * g.gear_teeth / g.pinion_teeth,
            "k_mesh_cold_n_m": k0, "k_mesh_hot_n_m": k1, "mesh_mode_cold_hz": f0, "mesh_mode_hot_hz": f1,
            "mesh_damping_cold": z0, "mesh_damping_hot": z1,
            "rms_cold_m_s2": rms0, "rms_hot_m_s2": rms1, "sd_cold_m_s2": sd0, "sd_hot_m_s2": sd1,
            "rms_rise": rms1 / rms0 - 1.0, "sd_rise": sd1 / sd0 - 1.0,
        })  # fmt: skip
    return rows


def fit_rise_ratio(
    pair_at: Callable[[float], GearPairModel],
    *,
    reference_stiffness_n_m: float,
    speed_rpm: float,
    target_ratio: float,
    torques_nm: tuple[float, float] = (20.0, 100.0),
    oil_temps_c: tuple[float, float] = (40.0, 80.0),
    body_over_oil_k: float = 2.0,
    path: ThermalPath | None = None,
    expansion_per_k: float = 11.6e-6,
    record_periods: int = 16,
    grid_points: int = 5,
) -> tuple[ThermalPath, float]:
    """E_t and the film's damping share (inside their ranges, the set-up temperature as in `path`)
    whose light-over-heavy RMS rise ratio (paper b's 20 over 100 N*m, oil 40 -> 80 degC, the bodies
    `body_over_oil_k` above the oil) comes nearest `target_ratio`: log(ratio / target)^2 on a grid
    (E_t logarithmic, the share linear), refined by scipy's bounded Nelder-Mead from the grid's best.
    Returns the fitted path and its ratio."""
    import numpy as np
    from scipy.optimize import minimize

    base = path or ThermalPath()
    (lo_e, hi_e, _), (lo_s, hi_s, _) = THERMAL_RANGES["e_t"], THERMAL_RANGES["film_damping_share"]
    bodies = (oil_temps_c[0] + body_over_oil_k, oil_temps_c[1] + body_over_oil_k)

    def at(x: Any) -> ThermalPath:
        e_t, share = float(np.clip(math.exp(x[0]), lo_e, hi_e)), float(np.clip(x[1], lo_s, hi_s))
        return base.with_values(e_t=e_t, film_damping_share=share)

    def ratio(p: ThermalPath) -> float:
        rows = thermal_vibration_table(pair_at, reference_stiffness_n_m=reference_stiffness_n_m, speed_rpm=speed_rpm,
                                       pinion_torques_nm=torques_nm, body_temps_c=bodies, oil_temps_c=oil_temps_c,
                                       path=p, expansion_per_k=expansion_per_k, record_periods=record_periods)  # fmt: skip
        light, heavy = rows[0]["rms_rise"], rows[1]["rms_rise"]
        return light / heavy if heavy > 0 else math.inf

    def cost(x: Any) -> float:
        r = ratio(at(x))
        return math.log(r / target_ratio) ** 2 if 0 < r < math.inf else 1e6

    # the ratio is not monotone in E_t (the mesh mode moves past mesh harmonics as the stiffness
    # falls): a coarse grid first, then Nelder-Mead inside the box from its best point
    grid = [np.array([le, sh]) for le in np.linspace(math.log(lo_e), math.log(hi_e), grid_points)
            for sh in np.linspace(lo_s, hi_s, grid_points)]  # fmt: skip
    costs = [cost(x) for x in grid]
    best = grid[int(np.argmin(costs))]
    res = minimize(cost, best, method="Nelder-Mead", bounds=[(math.log(lo_e), math.log(hi_e)), (lo_s, hi_s)],
                   options={"xatol": 0.01, "fatol": 1e-4, "maxfev": 40})  # fmt: skip
    fitted = at(res.x if float(res.fun) <= min(costs) else best)
    return fitted, ratio(fitted)
