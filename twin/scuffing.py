"""Scuffing risk of a bevel pair by the flash-temperature method, from live torque, speed and oil
temperature.

The structure is ISO/TS 6336-20's (ex ISO/TR 13989-1), applied as ISO/TS 10300-20 does to the
bevel pair's virtual cylindrical gears (ISO 10300-1 Annex A, :class:`twin.geometry.BevelGeometry`).
Sources: research notes §5 (the Blok formula with its worked example, the bulk/scuffing temperature
and S_B, all marked [M] there) and, as the second source they ask for, the condition-monitoring
survey §4's table from an open-source implementation of ISO/TR 13989-1 (P12): the same
theta_M = theta_oil + 0.47 X_S X_mp theta_fl,m, theta_S = 80 + (0.85 + 1.4 X_W) X_L S_FZG^2 and
S_B = (theta_S - theta_oil) / (theta_B,max - theta_oil), and its mean friction coefficient.

Along the path of contact of the virtual gears (transverse section; y from the start of contact A to
its end E), at each point:

* radii of curvature rho_1 = rho_1A + y, rho_2 = T1T2 - rho_1 (T1T2 = a_v sin alpha_vt, the tangent
  between the base circles); in the normal section divided by cos beta_vb; rho_red = rho_1 rho_2 /
  (rho_1 + rho_2);
* rolling speeds v_i = omega_vi rho_i with omega_vi = v_t / r_vi (v_t the mean pitch-line speed);
* the unit load w_Bt = K_A K_v K_Bbeta K_Balpha F_mt / b_eff (survey §4, P12's table: ISO/TR 13989-1
  takes K_Bbeta = K_Hbeta and K_Balpha = K_Halpha), with the factors of :class:`LoadFactors`;
* the load sharing factor X_Gamma: ISO/TR 13989-1's for unmodified spur profiles (1/3 at A rising to
  2/3 at B, 1 in single contact, 2/3 at D to 1/3 at E) blended with the helical 1/eps_a in
  proportion to the face contact ratio (eps_b >= 1: helical); the normal line load
  w_n = X_Gamma w_Bt / (cos alpha_vt cos beta_vb), w_Bt = F_vmt / b_eff;
* the Hertzian half-width b_H = sqrt(8 w_n rho_red / (pi E_r)), E_r = E / (1 - nu^2);
* Blok's flash temperature theta_fl = 1.11 mu w_n |sqrt v_1 - sqrt v_2| / (B_M sqrt(2 b_H)),
  B_M = sqrt(lambda rho c) (research notes §5.1: 82.3 K for their worked example);
* the mean friction coefficient mu_m = 0.060 (w_Bt / (v_SigmaC rho_redC))^0.2 X_L X_R (w_Bt in N/mm,
  v in m/s, rho in mm; X_R = 1: smooth ground flanks).

The bulk temperature theta_M is the measured tooth-body temperature where a sensor gives one
(``bulk_temp_c``), else the estimate theta_M = theta_oil + 0.47 X_S X_mp theta_fl,m of the same
formulas (:func:`bulk_temperatures`: the twin's thermal path takes it too, so the two never disagree).
theta_B = theta_M + theta_fl, its maximum on the path against the oil's scuffing temperature from its
FZG load stage gives S_B. :func:`risk_level` turns S_B into a level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import TwinError
from .geometry import BevelGeometry
from .material import GearMaterial
from .stiffness import effective_pitch_deviation_um, iso10300_dynamic_factors, iso10300_load_factor

__all__ = [
    "CONTACT_PATTERNS",
    "MOUNTINGS",
    "RISK_BOUNDS",
    "RISK_LEVELS",
    "LoadFactors",
    "Lubricant",
    "ScuffingRating",
    "ScuffingRatings",
    "blok_flash_temperature_k",
    "bulk_temperatures",
    "risk_level",
    "scuffing_rating",
    "scuffing_ratings",
]

RISK_LEVELS = ("low", "elevated", "high", "critical")


@dataclass(frozen=True, slots=True)
class Lubricant:
    """The gear oil as the scuffing rating needs it (the ``[oil]`` section of a gearbox config)."""

    fzg_load_stage: int  # the failure load stage of the FZG A/8.3/90 test (DIN ISO 14635-1)
    lubricant_factor: float = 1.0  # X_L: 1.0 for mineral oils (ISO/TR 13989-1)
    structure_factor: float = 1.0  # X_W of the gear material
    spray: bool = True  # X_S = 1.2 for spray lubrication, 1.0 for dip

    def __post_init__(self) -> None:
        if not 1 <= self.fzg_load_stage <= 14:
            raise TwinError(f"the oil's FZG load stage must be 1-14 (got {self.fzg_load_stage})")
        if not (self.lubricant_factor > 0 and self.structure_factor > 0):
            raise TwinError("the lubricant and structure factors must be > 0")

    @property
    def scuffing_temp_c(self) -> float:
        """theta_S = 80 + (0.85 + 1.4 X_W) X_L S_FZG^2 (ISO/TR 13989-1; survey §4, P12)."""
        return 80.0 + (0.85 + 1.4 * self.structure_factor) * self.lubricant_factor * self.fzg_load_stage**2


MOUNTINGS = ("both", "one", "neither")
"""How many of the pair's members are straddle-mounted (ISO 10300-1 Table 4's columns)."""

CONTACT_PATTERNS = ("each_set_full_load", "each_set_light_load", "sample_set")
"""How the contact pattern was checked (ISO 10300-1 Table 4's rows): on each gear set in its housing
under full load, on each set under a light test load, or on a sample set and estimated for full load."""

# ISO 10300-1 Table 4, the mounting factor K_Hbeta-be by contact-pattern check (rows) and mounting
# (columns, MOUNTINGS); as an open-source implementation of the standard reads it (afuentesaz/
# AGMAStandards, ISO10300Calc), the standard's text not being available; the middle row's 1.00 /
# 1.10 / 1.25 are AGMA 2003's mounting factors K_mb too.
_MOUNTING_FACTORS = {
    "each_set_full_load": (1.00, 1.00, 1.00),
    "each_set_light_load": (1.05, 1.10, 1.25),
    "sample_set": (1.20, 1.32, 1.50),
}


@dataclass(frozen=True, slots=True)
class LoadFactors:
    """The load factors of the scuffing rating's unit load (the ``[rating]`` section of a gearbox config).

    * K_A, the application factor: the driving and driven machines' overloads (ISO 10300-1 Annex B:
      1.0 for a uniform motor on a uniform load, up to 2.25 for heavy shocks on both sides);
    * K_v from ISO 10300-1:2023 Method B at each operating point
      (:func:`twin.stiffness.iso10300_dynamic_factors`, the drawing's single pitch deviation f_pt);
    * K_Bbeta = K_Hbeta = 1.5 K_Hbeta-be (ISO 10300-1 Eq. 28; K_Hbeta-be of Table 4 by ``mounting``
      and ``contact_pattern``);
    * K_Balpha = K_Halpha of Method B (ISO 10300-1 Eqs. 46-48): 0.9 + 0.4 F c_gamma (f_pt - y_alpha)
      / (F_mtH / b), F = eps_vg / 2 (eps_vg <= 2) or sqrt(2 (eps_vg - 1) / eps_vg), with
      F_mtH = F_vmt K_A K_v K_Hbeta; at least 1, at most eps_vg (ISO 6336-1's limit
      eps_g / (eps_a Z_eps^2) with Z_eps^2 = 1 / eps_a, a face contact ratio >= 1).

    The defaults are the standard's when nothing is known: a uniform load (K_A 1.0), neither member
    straddle-mounted and the pattern checked on a sample set (K_Hbeta-be 1.5, K_Bbeta 2.25).
    """

    application: float = 1.0  # K_A
    mounting: str = "neither"
    contact_pattern: str = "sample_set"

    def __post_init__(self) -> None:
        if not 1.0 <= self.application <= 3.0:
            raise TwinError(f"the application factor K_A must be 1-3 (got {self.application})")
        if self.mounting not in MOUNTINGS or self.contact_pattern not in CONTACT_PATTERNS:
            raise TwinError(f"mounting must be one of {MOUNTINGS} and contact_pattern one of {CONTACT_PATTERNS}")

    @property
    def mounting_factor(self) -> float:
        """K_Hbeta-be (ISO 10300-1 Table 4)."""
        return _MOUNTING_FACTORS[self.contact_pattern][MOUNTINGS.index(self.mounting)]

    @property
    def face(self) -> float:
        """K_Bbeta = K_Hbeta = 1.5 K_Hbeta-be."""
        return 1.5 * self.mounting_factor

    def dynamic_and_transverse(
        self, g: BevelGeometry, torque: np.ndarray, speed: np.ndarray, *, pitch_deviation_um: float, density_kg_m3: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """K_v and K_Balpha at each operating point (pinion torque N m, speed rpm > 0)."""
        k_v = iso10300_dynamic_factors(g, pinion_torque_nm=torque, pinion_speed_rpm=speed, density_kg_m3=density_kg_m3,
                                       single_pitch_deviation_um=pitch_deviation_um,
                                       application_factor=self.application)  # fmt: skip
        c_f = iso10300_load_factor(g, torque, self.application)
        f_mth = torque / g.mean_pitch_radii_m[0] * self.application * k_v * self.face
        eps = g.virtual_contact_ratio
        share = eps / 2.0 if eps <= 2.0 else math.sqrt(2.0 * (eps - 1.0) / eps)
        f_p_eff = effective_pitch_deviation_um(pitch_deviation_um)
        k_alpha = 0.9 + 0.4 * share * 20.0 * c_f * f_p_eff / (f_mth / (g.face_width_m * 1e3))
        return k_v, np.clip(k_alpha, 1.0, max(eps, 1.0))


def blok_flash_temperature_k(
    *, friction: float, line_load_n_m: float, half_width_m: float, speed_1_m_s: float, speed_2_m_s: float, thermal_coeff: float
) -> float:
    """Blok's flash temperature (K) of a band contact: 1.11 mu w |sqrt v1 - sqrt v2| / (B_M sqrt(2 b_H)).

    Examples
    --------
    Research notes §5.1: mu 0.05, w 500 N/mm, v 10 and 5 m/s, b_H 0.30 mm, steel of lambda 45 W/(m K),
    rho 7850 kg/m^3, c 460 J/(kg K) (B_M = 12 747) give 82.3 K.

    >>> b_m = math.sqrt(45 * 7850 * 460)
    >>> round(blok_flash_temperature_k(friction=0.05, line_load_n_m=5e5, half_width_m=3e-4,
    ...                                speed_1_m_s=10, speed_2_m_s=5, thermal_coeff=b_m), 1)
    82.3
    """
    if half_width_m <= 0 or thermal_coeff <= 0:
        raise TwinError("the Hertzian half-width and the thermal contact coefficient must be > 0")
    slip = abs(math.sqrt(max(speed_1_m_s, 0.0)) - math.sqrt(max(speed_2_m_s, 0.0)))
    return 1.11 * friction * line_load_n_m * slip / (thermal_coeff * math.sqrt(2.0 * half_width_m))


@dataclass(frozen=True, slots=True)
class ScuffingRating:
    """The flash-temperature rating at one operating point (temperatures in degC, flash in K)."""

    path_m: np.ndarray  # y along the path of contact from A
    flash_k: np.ndarray  # theta_fl(y)
    friction: float  # mu_m
    bulk_temp_c: float  # theta_M
    contact_temp_max_c: float  # theta_B,max
    scuffing_temp_c: float  # theta_S
    oil_temp_c: float
    safety: float  # S_B
    load_factor: float  # K_A K_v K_Bbeta K_Balpha
    k_v: float
    k_b_alpha: float

    @property
    def flash_max_k(self) -> float:
        return float(np.max(self.flash_k))

    @property
    def risk(self) -> str:
        return risk_level(self.safety)


# S_B below each bound: critical, high, elevated (RISK_LEVELS[3], [2], [1]); at or above the last, low
RISK_BOUNDS = (1.0, 1.5, 2.0)


def risk_level(safety: float) -> str:
    """The scuffing risk of a safety factor S_B: ``critical`` below 1 (the contact reaches the oil's
    scuffing temperature), ``high`` below 1.5, ``elevated`` below 2, else ``low`` (the integral
    method's reading of 1-2 as the band to watch, survey §4; :data:`RISK_BOUNDS`)."""
    if not math.isfinite(safety):
        return "low" if safety > 0 else "critical"
    below = [safety < bound for bound in RISK_BOUNDS]
    return RISK_LEVELS[len(RISK_BOUNDS) - below.index(True)] if any(below) else "low"


def _load_sharing(y: np.ndarray, eps_a: float, eps_b: float, pitch: float) -> np.ndarray:
    """X_Gamma along the path (module docstring)."""
    total = eps_a * pitch
    double = max(eps_a - 1.0, 0.0) * pitch  # the double-contact length at each end
    spur = np.ones_like(y)
    if double > 0:
        start, end = y < double, y > total - double
        spur[start] = 1.0 / 3.0 + (y[start] / double) / 3.0
        spur[end] = 1.0 / 3.0 + ((total - y[end]) / double) / 3.0
    blend = min(max(eps_b, 0.0), 1.0)
    result: np.ndarray = (1.0 - blend) * spur + blend / eps_a
    return result


def scuffing_rating(
    g: BevelGeometry,
    material: GearMaterial,
    oil: Lubricant,
    *,
    pinion_torque_nm: float,
    pinion_speed_rpm: float,
    oil_temp_c: float,
    factors: LoadFactors = LoadFactors(),
    pitch_deviation_um: float = 10.0,
    bulk_temp_c: float = math.nan,
    points: int = 41,
) -> ScuffingRating:
    """The flash-temperature rating of the pair at one operating point (module docstring); the
    measured bulk temperature `bulk_temp_c` where there is one (NaN: the estimate)."""
    if not (pinion_torque_nm > 0 and pinion_speed_rpm > 0):
        raise TwinError("the scuffing rating needs a torque > 0 and a speed > 0")
    values = (pinion_torque_nm, pinion_speed_rpm, oil_temp_c, bulk_temp_c)
    torque, speed, oil_temp, bulk = (np.array([v], dtype=float) for v in values)
    r = _rate(g, material, oil.lubricant_factor, oil.spray, oil.scuffing_temp_c, factors, pitch_deviation_um, torque, speed,
              oil_temp, bulk, points)  # fmt: skip
    return ScuffingRating(r.path, r.flash[0], float(r.friction[0]), float(r.bulk[0]), float(r.contact[0]),
                          oil.scuffing_temp_c, oil_temp_c, float(r.safety[0]), float(r.load[0]), float(r.k_v[0]),
                          float(r.k_alpha[0]))  # fmt: skip


@dataclass(frozen=True, slots=True)
class ScuffingRatings:
    """:func:`scuffing_ratings` of many operating points: one value per point, NaN where a point has
    no torque or no speed (not rated)."""

    safety: np.ndarray  # S_B
    contact_temp_max_c: np.ndarray  # theta_B,max
    flash_max_k: np.ndarray
    bulk_temp_c: np.ndarray  # theta_M
    load_factor: np.ndarray  # K_A K_v K_Bbeta K_Balpha
    k_v: np.ndarray

    @property
    def risk_index(self) -> np.ndarray:
        """Each point's index in :data:`RISK_LEVELS` (:func:`risk_level`, NaN where not rated)."""
        s = self.safety
        n = len(RISK_BOUNDS)
        index = np.select([s < bound for bound in RISK_BOUNDS], [float(n - i) for i in range(n)], default=0.0)
        return np.where(np.isnan(s), math.nan, index)


def scuffing_ratings(
    g: BevelGeometry,
    material: GearMaterial,
    oil: Lubricant,
    *,
    pinion_torque_nm: np.ndarray,
    pinion_speed_rpm: np.ndarray,
    oil_temp_c: np.ndarray,
    factors: LoadFactors = LoadFactors(),
    pitch_deviation_um: float = 10.0,
    bulk_temp_c: np.ndarray | None = None,
    points: int = 41,
) -> ScuffingRatings:
    """:func:`scuffing_rating` of each operating point at once (the same formulas on arrays: an
    analysis's thousands of windows in milliseconds); points without a torque > 0, a speed > 0 and
    a finite oil temperature are NaN. `bulk_temp_c`: the measured bulk temperature of each point
    (NaN where there is none: the estimate)."""
    torque, speed, temp = (np.asarray(a, dtype=float).ravel() for a in (pinion_torque_nm, pinion_speed_rpm, oil_temp_c))
    bulk_in = np.full(len(torque), math.nan) if bulk_temp_c is None else np.asarray(bulk_temp_c, dtype=float).ravel()
    out = [np.full(len(torque), math.nan) for _ in range(6)]
    rated = (torque > 0) & (speed > 0) & np.isfinite(temp)
    if rated.any():
        r = _rate(g, material, oil.lubricant_factor, oil.spray, oil.scuffing_temp_c, factors, pitch_deviation_um,
                  torque[rated], speed[rated], temp[rated], bulk_in[rated], points)  # fmt: skip
        for column, values in zip(out, (r.safety, r.contact, np.max(r.flash, axis=1), r.bulk, r.load, r.k_v), strict=True):
            column[rated] = values
    return ScuffingRatings(*out)


def bulk_temperatures(
    g: BevelGeometry,
    material: GearMaterial,
    *,
    pinion_torque_nm: np.ndarray,
    pinion_speed_rpm: np.ndarray,
    oil_temp_c: np.ndarray,
    lubricant_factor: float = 1.0,
    spray: bool = True,
    factors: LoadFactors = LoadFactors(),
    pitch_deviation_um: float = 10.0,
    points: int = 41,
) -> np.ndarray:
    """The estimated bulk (tooth-body) temperature theta_M = theta_oil + 0.47 X_S X_mp theta_fl,m at
    each operating point, degC: the scuffing rating's own (module docstring), for the twin's thermal
    path where no sensor measures the body. The oil's temperature where a point has no load or speed."""
    torque, speed, temp = (np.asarray(a, dtype=float).ravel() for a in (pinion_torque_nm, pinion_speed_rpm, oil_temp_c))
    out = temp.copy()
    loaded = (torque > 0) & (speed > 0) & np.isfinite(temp)
    if loaded.any():
        out[loaded] = _rate(g, material, lubricant_factor, spray, math.nan, factors, pitch_deviation_um, torque[loaded],
                            speed[loaded], temp[loaded], np.full(int(loaded.sum()), math.nan), points).bulk  # fmt: skip
    return out


@dataclass(frozen=True, slots=True)
class _Rated:
    path: np.ndarray
    flash: np.ndarray  # (points, path)
    friction: np.ndarray
    bulk: np.ndarray
    contact: np.ndarray
    safety: np.ndarray
    load: np.ndarray  # K_A K_v K_Bbeta K_Balpha
    k_v: np.ndarray
    k_alpha: np.ndarray


def _rate(
    g: BevelGeometry,
    material: GearMaterial,
    lubricant_factor: float,
    spray: bool,
    theta_s: float,
    factors: LoadFactors,
    pitch_deviation_um: float,
    torque: np.ndarray,
    speed: np.ndarray,
    oil_temp: np.ndarray,
    bulk_measured: np.ndarray,
    points: int,
) -> _Rated:
    """The module docstring's formulas at each operating point (one row of `flash` per point)."""
    rv1, rv2 = g.virtual_radii_m
    ra1, ra2 = g.virtual_tip_radii_m
    at, bb = g.transverse_pressure_angle_rad, g.virtual_base_helix_rad
    rb1, rb2 = rv1 * math.cos(at), rv2 * math.cos(at)
    t1t2 = (rv1 + rv2) * math.sin(at)
    rho_1a = t1t2 - math.sqrt(ra2 * ra2 - rb2 * rb2)
    rho_1e = math.sqrt(ra1 * ra1 - rb1 * rb1)
    y = np.linspace(0.0, rho_1e - rho_1a, points)
    rho1, rho2 = rho_1a + y, t1t2 - rho_1a - y
    v_t = (2.0 * math.pi / 60.0 * g.mean_pitch_radii_m[0]) * speed[:, None]
    v1, v2 = v_t / rv1 * rho1, v_t / rv2 * rho2
    red = rho1 * rho2 / (rho1 + rho2) / math.cos(bb)  # normal section
    k_v, k_alpha = factors.dynamic_and_transverse(g, torque, speed, pitch_deviation_um=pitch_deviation_um,
                                                  density_kg_m3=material.density_kg_m3)  # fmt: skip
    load = factors.application * k_v * factors.face * k_alpha
    w_bt = (load * torque)[:, None] / g.mean_pitch_radii_m[0] / g.effective_face_width_m  # N/m
    w_n = _load_sharing(y, g.transverse_contact_ratio, g.face_contact_ratio, g.transverse_base_pitch_m)
    w_n = w_n * w_bt / (math.cos(at) * math.cos(bb))
    e_r = material.youngs_modulus_pa / (1.0 - material.poisson_ratio**2)
    b_h = np.sqrt(8.0 * w_n * red / (math.pi * e_r))
    rho_c = rv1 * math.sin(at) * rv2 * math.sin(at) / t1t2 / math.cos(bb)
    v_sum_c = 2.0 * v_t * math.sin(at)
    friction = 0.060 * ((w_bt * 1e-3) / (v_sum_c * rho_c * 1e3)) ** 0.2 * lubricant_factor
    b_m = math.sqrt(material.thermal_conductivity_w_m_k * material.density_kg_m3 * material.specific_heat_j_kg_k)
    slip = np.abs(np.sqrt(v1) - np.sqrt(v2))
    flash = 1.11 * friction * w_n * slip / (b_m * np.sqrt(2.0 * b_h))
    x_s = 1.2 if spray else 1.0
    estimate = oil_temp + 0.47 * x_s * 1.0 * np.mean(flash, axis=1)  # X_mp = 1: one mesh per gear
    bulk = np.where(np.isfinite(bulk_measured), bulk_measured, estimate)
    contact = bulk + np.max(flash, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        safety = np.where(contact > oil_temp, (theta_s - oil_temp) / (contact - oil_temp), math.inf)
    return _Rated(y, flash, friction[:, 0], bulk, contact, safety, load, k_v, k_alpha)
