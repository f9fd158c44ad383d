"""Thermal mesh stiffness of a spiral bevel pair (paper b §3; research notes §4.3).

* Young's modulus falls with temperature: E(T) = E_ref (1 + dE/dT (T - T_ref)), dE/dT / E = -3.3e-4 /K
  (Roark's table for carbon and nickel steels, research notes §4.3), so the elastic mesh stiffness
  k_e(T) = k_e(T_ref) E(T) / E(T_ref).
* Each gear body expands: Delta r_i = alpha r_mi (T_i - T_ref) (alpha = 11.6e-6 /K for 9310, paper b
  Table 1). Projected on the tooth normal at the pitch point, paper b's
  Delta t = (Delta x cos w - Delta y sin w) cos beta_m becomes Delta t_i = Delta r_i sin alpha_t cos beta_m
  (alpha_t the transverse pressure angle of the virtual gear).
* The thermal-elastic stiffness (paper b, Eq. for k_T):

      k_T = F_n k_e / (F_n + E_t k_e (Delta t_1 + Delta t_2))

  with F_n the normal mesh force and E_t paper b's thermal-elastic contact coefficient. The paper
  gives no value; ``E_T_DEFAULT`` = 0.1 is a placeholder that the calibration issue will fit. Whatever
  its value, k_T falls as the bodies heat and falls less under a larger load (the thermal part is
  measured against the elastic deflection F_n / k_e): paper b's direction and ordering.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .geometry import BevelGeometry

__all__ = ["E_T_DEFAULT", "E_T_RANGE", "ThermalStiffness", "thermal_mesh_stiffness", "thermal_vibration_table"]

E_T_DEFAULT = 0.1
E_T_RANGE = (0.02, 0.3)  # the calibration's range for E_t (paper b gives no value; the twin issue's sweep)
DE_DT_REL = -3.3e-4  # 1/K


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
    ref_temp_c: float = 20.0,
    expansion_per_k: float = 11.6e-6,
    e_t: float = E_T_DEFAULT,
    de_dt_rel: float = DE_DT_REL,
) -> ThermalStiffness:
    """k_T of the pair at body temperatures (degC) under `pinion_torque_nm` (module docstring).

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
    gear_temp = pinion_temp_c if gear_temp_c is None else gear_temp_c
    k_e = elastic_stiffness_ref_n_m * (1.0 + de_dt_rel * (0.5 * (pinion_temp_c + gear_temp) - ref_temp_c))
    r1, r2 = g.mean_pitch_radii_m
    at = math.atan(math.tan(g.normal_pressure_angle_rad) / math.cos(g.mean_spiral_angle_rad))
    proj = math.sin(at) * math.cos(g.mean_spiral_angle_rad)
    dt = expansion_per_k * (r1 * (pinion_temp_c - ref_temp_c) + r2 * (gear_temp - ref_temp_c)) * proj
    f_t = pinion_torque_nm / r1
    f_n = f_t / (math.cos(g.normal_pressure_angle_rad) * math.cos(g.mean_spiral_angle_rad))
    if f_n <= 0:
        return ThermalStiffness(k_e, k_e, f_n, dt)
    k_t = f_n * k_e / (f_n + e_t * k_e * max(dt, 0.0))
    return ThermalStiffness(k_e, k_t, f_n, dt)


def thermal_vibration_table(
    linear: object,
    *,
    speed_rpm: float,
    torques_nm: tuple[float, ...],
    body_temps_c: tuple[float, float],
    te_amplitude_m: float = 2e-6,
    backlash_m: float = 1e-4,
    record_periods: int = 64,
    e_t: float = E_T_DEFAULT,
) -> list[dict[str, float]]:
    """Housing acceleration RMS and SD of the 8-DOF twin at two body temperatures per torque, and their
    relative rise (paper b §4's comparison). `linear` is the :class:`twin.dynamics.EightDof` at the
    reference temperature with its elastic stiffness; each row re-derives k_T from it."""
    import dataclasses

    from features.time_domain import rms, standard_deviation

    from .dynamics import EightDof
    from .response import GearPairModel, MeshExcitation, steady_state

    if not isinstance(linear, EightDof):
        raise TypeError(f"linear must be an EightDof, not {type(linear).__name__}")
    g = linear.geometry
    ratio = g.gear_teeth / g.pinion_teeth
    rows = []
    for torque in torques_nm:
        stats = []
        for temp in body_temps_c:
            th = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=linear.mesh_stiffness_n_m, pinion_torque_nm=torque,
                                        pinion_temp_c=temp, e_t=e_t)  # fmt: skip
            lin = dataclasses.replace(linear, mesh_stiffness_n_m=th.thermal_n_m)
            ex = MeshExcitation.from_contact_ratios(
                g.transverse_contact_ratio, g.face_contact_ratio, te_amplitude_m=te_amplitude_m
            )
            model = GearPairModel(lin, ex, load_torque_nm=torque * ratio, backlash_m=backlash_m)
            r = steady_state(model, speed_rpm=speed_rpm, record_periods=record_periods)
            a = r.housing_acceleration(model)
            stats.append((th.thermal_n_m, lin.mesh_mode_hz(), float(rms(a)), float(standard_deviation(a))))
        (k0, f0, rms0, sd0), (k1, f1, rms1, sd1) = stats
        rows.append({
            "pinion_torque_nm": float(torque), "gear_torque_nm": float(torque) * ratio,
            "k_mesh_cold_n_m": k0, "k_mesh_hot_n_m": k1, "mesh_mode_cold_hz": f0,
            "mesh_mode_hot_hz": f1, "rms_rise": rms1 / rms0 - 1.0, "sd_rise": sd1 / sd0 - 1.0,
        })  # fmt: skip
    return rows
