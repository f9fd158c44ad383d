"""Mean mesh stiffness of a bevel pair from ISO 6336-1 and ISO 10300-1 Method B (research notes §4).

ISO 6336-1 Method B on the virtual spur gears of the bevel pair (z_vn of :class:`twin.geometry.BevelGeometry`):

    q' = 0.04723 + 0.15551/z_n1 + 0.25791/z_n2 - 0.00635 x1 - 0.11654 x1/z_n1 - 0.00193 x2
         - 0.24188 x2/z_n2 + 0.00529 x1**2 + 0.00182 x2**2            [mm um / N]
    c'_th = 1/q';  c' = c'_th C_M C_R C_B cos(beta) E/E_st              [N / (mm um)]
    c_gamma_alpha = c' (0.75 eps_alpha + 0.25)  (x 0.9 when eps_alpha < 1.2)

with C_M = 0.8 (solid disc), C_R = 1, C_B = [1 + 0.5 (1.2 - h_fP/m_n)][1 - 0.02 (20 - alpha_Pn)]
(0.975 for h_fP = 1.25 m_n), E_st = 206 GPa; below 100 N/mm of line load c' is scaled by
(F_t K_A / b / 100)**0.25. ISO 10300-1:2023 Method B sets c_gamma = 20 C_F and c' = 14 C_F (Eqs. 11,
18), C_F = min(1, F_vmt K_A / b_v,eff / 100). A mesh stiffness is c [N/(mm um)] x b [mm] x 1e6 N/m.

The resonance speed of ISO 10300 (Eq. 14): m_i* = (pi/8) rho d_mi**2 / cos**2 alpha_n per unit face
width, m_red = m1* m2* / (m1* + m2*), n_E1 = 30000 / (pi z1) sqrt(c_gamma / m_red) [rpm].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .geometry import BevelGeometry

__all__ = [
    "IsoDynamicFactor",
    "IsoStiffness",
    "effective_pitch_deviation_um",
    "iso6336_single_stiffness",
    "iso10300_dynamic_factor",
    "iso10300_dynamic_factors",
    "iso10300_load_factor",
    "iso10300_resonance_rpm",
    "iso10300_stiffness",
]

E_ST_PA = 206e9


def iso6336_q_prime(zn1: float, zn2: float, x1: float = 0.0, x2: float = 0.0) -> float:
    """Tooth flexibility q' (mm um / N) of ISO 6336-1 Method B, Eq. (99)."""
    return (
        0.04723 + 0.15551 / zn1 + 0.25791 / zn2 - 0.00635 * x1 - 0.11654 * x1 / zn1 - 0.00193 * x2
        - 0.24188 * x2 / zn2 + 0.00529 * x1 * x1 + 0.00182 * x2 * x2
    )  # fmt: skip


def iso6336_single_stiffness(
    g: BevelGeometry,
    *,
    youngs_modulus_pa: float = E_ST_PA,
    line_load_n_mm: float | None = None,
    dedendum_factor: float = 1.25,
    x1: float = 0.0,
    x2: float = 0.0,
) -> float:
    """Single-pair stiffness c' (N/(mm um)) of the pair's virtual spur gears (ISO 6336-1 Method B)."""
    zn1, zn2 = g.virtual_normal_teeth
    c_th = 1.0 / iso6336_q_prime(zn1, zn2, x1, x2)
    alpha_deg = math.degrees(g.normal_pressure_angle_rad)
    c_b = (1.0 + 0.5 * (1.2 - dedendum_factor)) * (1.0 - 0.02 * (20.0 - alpha_deg))
    c = c_th * 0.8 * 1.0 * c_b * math.cos(g.mean_spiral_angle_rad) * youngs_modulus_pa / E_ST_PA
    if line_load_n_mm is not None and line_load_n_mm < 100.0:
        c *= (max(line_load_n_mm, 0.0) / 100.0) ** 0.25
    return c


@dataclass(frozen=True, slots=True)
class IsoStiffness:
    """ISO 10300-1 Method B mesh stiffness of a pair (and its inputs)."""

    c_gamma_n_mm_um: float  # mesh stiffness per unit face width
    c_single_n_mm_um: float  # single-pair stiffness per unit face width
    effective_face_width_m: float
    mesh_stiffness_n_m: float  # c_gamma x b_eff
    single_stiffness_n_m: float  # c' x b_eff


def iso10300_load_factor(g: BevelGeometry, pinion_torque_nm: Any, application_factor: float = 1.0) -> Any:
    """C_F = min(1, F_vmt K_A / b_eff / 100 N/mm) (ISO 10300-1:2023 Eq. 13), F_vmt = T1 / r_m1, at a
    pinion torque (a number or an array of them)."""
    line_load = np.asarray(pinion_torque_nm, dtype=np.float64) / g.mean_pitch_radii_m[0] * application_factor
    return np.minimum(1.0, line_load / (g.effective_face_width_m * 1e3) / 100.0)


def effective_pitch_deviation_um(single_pitch_deviation_um: float) -> float:
    """f_p,eff = f_pt - y_alpha, the running-in allowance y_alpha = min(0.075 f_pt, 3 um) of a
    case-hardened pair (ISO 10300-1:2023 Eqs. 17, 51)."""
    return single_pitch_deviation_um - min(0.075 * single_pitch_deviation_um, 3.0)


def iso10300_stiffness(g: BevelGeometry, *, torque_nm: float | None = None, application_factor: float = 1.0) -> IsoStiffness:
    """c_gamma = 20 C_F and c' = 14 C_F (ISO 10300-1:2023 Method B, Eqs. 11 and 18) over the effective
    face width b_eff of `g`, with the load factor C_F from the mean tangential force of `torque_nm`
    on the pinion (1 without a torque)."""
    b_eff = g.effective_face_width_m
    c_f = 1.0 if torque_nm is None else float(iso10300_load_factor(g, torque_nm, application_factor))
    c_gamma, c_single = 20.0 * c_f, 14.0 * c_f
    width_mm = b_eff * 1e3
    return IsoStiffness(c_gamma, c_single, b_eff, c_gamma * width_mm * 1e6, c_single * width_mm * 1e6)


def iso10300_resonance_rpm(g: BevelGeometry, *, density_kg_m3: float = 7860.0, c_gamma_n_mm_um: float = 20.0) -> float:
    """Pinion resonance speed n_E1 (rpm) of ISO 10300-1 Method B (Eq. 14, solid-disc masses)."""
    rho = density_kg_m3 * 1e-9  # kg/mm^3
    d1, d2 = (2e3 * r for r in g.mean_pitch_radii_m)  # mm
    cos2 = math.cos(g.normal_pressure_angle_rad) ** 2
    m1 = math.pi / 8.0 * rho * d1 * d1 / cos2
    m2 = math.pi / 8.0 * rho * d2 * d2 / cos2
    m_red = m1 * m2 / (m1 + m2)  # kg/mm
    # the standard's units: c_gamma in N/(mm um), m_red in kg/mm, and its 30000 carries the 1e3
    return 30000.0 / (math.pi * g.pinion_teeth) * math.sqrt(c_gamma_n_mm_um / m_red)


@dataclass(frozen=True, slots=True)
class IsoDynamicFactor:
    """ISO 10300-1:2023 Method B dynamic factor K_v of a pair at one operating point."""

    kv: float
    reference_speed: float  # N = n1 / n_E1
    resonance_rpm: float  # n_E1
    sector: str  # subcritical | main resonance | intermediate | supercritical
    effective_pitch_deviation_um: float  # f_p,eff = f_pt - y_alpha


def _kv_coefficients(eps_g: float) -> tuple[float, float, float, float, float]:
    """(c_v1 + c_v2, c_v3, c_v4, c_v5 + c_v6, c_v7) of ISO 10300-1 Table 3 for eps_vg."""
    if eps_g <= 2.0:
        cv1, cv2, cv3, cv4, cv5, cv6 = 0.32, 0.34, 0.23, 0.90, 0.47, 0.47
    else:
        cv1, cv2, cv3 = 0.32, 0.57 / (eps_g - 0.3), 0.096
        cv4, cv5, cv6 = (eps_g - 1.56) / (0.57 - 0.05 * eps_g), 0.47, 0.12 / (eps_g - 1.74)
    cv7 = 0.75 if eps_g <= 1.5 else (0.125 * math.sin(math.pi * (eps_g - 2.0)) + 0.875 if eps_g <= 2.5 else 1.0)
    return cv1 + cv2, cv3, cv4, cv5 + cv6, cv7


def iso10300_dynamic_factor(
    g: BevelGeometry,
    *,
    pinion_torque_nm: float,
    pinion_speed_rpm: float,
    single_pitch_deviation_um: float,
    density_kg_m3: float = 7860.0,
    application_factor: float = 1.0,
) -> IsoDynamicFactor:
    """K_v of ISO 10300-1:2023 Method B (clause 7), for a pair without offset (b_v,eff = b_eff,
    F_vmt = F_mt1 = T1 / r_m1):

    * C_F = min(1, F_vmt K_A / b_v,eff / 100), c' = 14 C_F, c_gamma = 20 C_F (Eqs. 11-13, 18);
    * n_E1 of Eq. 9 (:func:`iso10300_resonance_rpm`), N = n1 / n_E1 (Eq. 8);
    * y_alpha = min(0.075 f_pt, 3 um) (Eq. 51, case-hardened), f_p,eff = f_pt - y_alpha (Eq. 17);
    * B = b_v,eff f_p,eff c' / (F_vmt K_A), with Table 3's c_v of eps_vg:
      N <= 0.75: K_v = N (B c_v12 + c_v3) + 1 (Eqs. 15, 16); N <= 1.25: K_v = B c_v12 + c_v4 + 1
      (Eq. 19); N >= 1.5: K_v = B c_v56 + c_v7 + 1 (Eq. 21); in between, linear (Eq. 20).

    Examples
    --------
    ISO/TR 10300-30:2024 Sample 1 (z 14/39, m_et2 4.536 mm, b 25.4 mm, b_eff 21.59 mm, beta 35 deg,
    x_hm1 0.505, T1 300 N*m at 1200 rpm, K_A 1.1, f_pt2 26 um) publishes K_v = 1.020:

    >>> from twin.geometry import BevelGeometry
    >>> g = BevelGeometry.from_values(pinion_teeth=14, gear_teeth=39, module_mm=4.536, face_width_mm=25.4,
    ...     normal_pressure_angle_deg=20, mean_spiral_angle_deg=35, addendum_modification=0.505)
    >>> kv = iso10300_dynamic_factor(g, pinion_torque_nm=300, pinion_speed_rpm=1200,
    ...     single_pitch_deviation_um=26, application_factor=1.1)
    >>> round(kv.kv, 3), kv.sector
    (1.017, 'subcritical')
    """
    if not (pinion_torque_nm > 0 and pinion_speed_rpm >= 0 and single_pitch_deviation_um >= 0 and application_factor > 0):
        raise ValueError("K_v needs a torque > 0, a speed >= 0, a pitch deviation >= 0 and K_A > 0")
    kv, n, n_e1, sector = _dynamic_factors(g, np.array([pinion_torque_nm]), np.array([pinion_speed_rpm]),
                                           single_pitch_deviation_um, density_kg_m3, application_factor)  # fmt: skip
    f_p_eff = effective_pitch_deviation_um(single_pitch_deviation_um)
    return IsoDynamicFactor(float(kv[0]), float(n[0]), float(n_e1[0]), SECTORS[int(sector[0])], f_p_eff)


SECTORS = ("subcritical", "main resonance", "intermediate", "supercritical")


def iso10300_dynamic_factors(
    g: BevelGeometry,
    *,
    pinion_torque_nm: np.ndarray,
    pinion_speed_rpm: np.ndarray,
    single_pitch_deviation_um: float,
    density_kg_m3: float = 7860.0,
    application_factor: float = 1.0,
) -> np.ndarray:
    """:func:`iso10300_dynamic_factor`'s K_v at many operating points at once (an analysis's windows,
    the scuffing rating's unit load); NaN where a point has no torque > 0 or a speed < 0."""
    torque = np.asarray(pinion_torque_nm, dtype=np.float64)
    speed = np.asarray(pinion_speed_rpm, dtype=np.float64)
    ok = (torque > 0) & (speed >= 0)
    kv = np.full(torque.shape, math.nan)
    if ok.any():
        kv[ok] = _dynamic_factors(g, torque[ok], speed[ok], single_pitch_deviation_um, density_kg_m3, application_factor)[0]
    return kv


def _dynamic_factors(
    g: BevelGeometry, torque: np.ndarray, speed: np.ndarray, fpt_um: float, density: float, ka: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """K_v, N, n_E1 and the sector's index in :data:`SECTORS` at each point (the formulas of
    :func:`iso10300_dynamic_factor`'s docstring)."""
    force = torque / g.mean_pitch_radii_m[0] * ka  # F_vmt K_A, N
    c_f = iso10300_load_factor(g, torque, ka)
    # n_E1 grows with sqrt(c_gamma) (Eq. 9): the pair's value at c_gamma = 1 scaled
    n_e1 = iso10300_resonance_rpm(g, density_kg_m3=density, c_gamma_n_mm_um=1.0) * np.sqrt(20.0 * c_f)
    n = speed / n_e1
    b = g.effective_face_width_m * 1e3 * effective_pitch_deviation_um(fpt_um) * 14.0 * c_f / force
    cv12, cv3, cv4, cv56, cv7 = _kv_coefficients(g.virtual_contact_ratio)
    main, supercritical = b * cv12 + cv4 + 1.0, b * cv56 + cv7 + 1.0
    sector = np.select([n <= 0.75, n <= 1.25, n < 1.5], [0, 1, 2], default=3)
    kv = np.select(
        [sector == 0, sector == 1, sector == 2],
        [n * (b * cv12 + cv3) + 1.0, main, supercritical + (main - supercritical) * (1.5 - n) / 0.25],
        default=supercritical,
    )
    return kv, n, n_e1, sector
