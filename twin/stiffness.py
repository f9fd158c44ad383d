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

from .geometry import BevelGeometry

__all__ = ["IsoStiffness", "iso6336_single_stiffness", "iso10300_resonance_rpm", "iso10300_stiffness"]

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


def iso10300_stiffness(
    g: BevelGeometry, *, torque_nm: float | None = None, effective_width_fraction: float = 0.85, application_factor: float = 1.0
) -> IsoStiffness:
    """c_gamma = 20 C_F and c' = 14 C_F (ISO 10300-1:2023 Method B, Eqs. 11 and 18), with the load
    factor C_F from the mean tangential force of `torque_nm` on the pinion (1 without a torque)."""
    b_eff = effective_width_fraction * g.face_width_m
    c_f = 1.0
    if torque_nm is not None:
        r1 = g.mean_pitch_radii_m[0]
        line_load = torque_nm / r1 * application_factor / (b_eff * 1e3)  # N/mm
        c_f = min(1.0, line_load / 100.0)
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
