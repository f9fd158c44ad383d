"""The 8-DOF lumped model of a spiral bevel pair (paper a, §2; research notes §2.3 and §3): its
matrices and its modes.

Coordinates ``q = [x_p, y_p, z_p, theta_p, x_g, y_g, z_g, theta_g]``: translations of each gear body in
the mesh point's frame (t, a, r of the pinion, research notes §2.2) and each gear's rotation about
its own axis. The mesh is a spring-damper along the line of action n:

    delta = (u_p - u_g) . n + lambda_p theta_p + lambda_g theta_g - e(t)
    lambda_i = r_mi n_t   (directional rotation radius, research notes §2.3)

so the rigid kinematic rotation theta_g = -(z1/z2) theta_p gives delta = 0 (r_m2 / r_m1 = z2 / z1).
Mesh stiffness contributes k_m V V^T with V = [n, lambda_p, -n, lambda_g]; bearings hold each gear's
translations (``k_b`` per axis, isotropic); rotations are free (the rigid-rotation zero mode).
Damping: bearings c_b = 2 zeta_b sqrt(k_b m_i) per axis, and the mesh c_h = 2 zeta_h sqrt(k_m m_e)
with the equivalent mass m_e = J_p J_g / (J_p lambda_g**2 + J_g lambda_p**2) (research notes §3.2:
the form paper b prints has the wrong dimension).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .errors import TwinError
from .geometry import BevelGeometry, GearDrawing, mesh_sign
from .stiffness import IsoStiffness, iso10300_stiffness

__all__ = ["DOF_NAMES", "DynamicsSpec", "EightDof", "Modes", "eight_dof"]

DOF_NAMES = ("x_p", "y_p", "z_p", "theta_p", "x_g", "y_g", "z_g", "theta_g")


@dataclass(frozen=True, slots=True)
class Modes:
    """Undamped modes: frequencies (Hz, ascending) and mass-normalised shapes (columns)."""

    frequency_hz: np.ndarray
    shapes: np.ndarray
    eigenvalues: np.ndarray  # omega**2 (rad**2/s**2)

    def mesh_participation(self, v: np.ndarray) -> np.ndarray:
        """|V . phi| per mode: how much each mode stretches the mesh (1/sqrt(kg) for mass-normalised shapes)."""
        result: np.ndarray = np.abs(v @ self.shapes)
        return result


@dataclass(frozen=True, slots=True)
class DynamicsSpec:
    """Lumped parameters of the 8-DOF twin: the ``[dynamics]`` section of a gearbox config
    (masses kg, inertias kg*m**2, bearing stiffness N/m per axis, damping ratios)."""

    pinion_mass_kg: float
    gear_mass_kg: float
    pinion_inertia_kg_m2: float
    gear_inertia_kg_m2: float
    bearing_stiffness_n_m: float
    bearing_damping_ratio: float
    mesh_damping_ratio: float
    pinion_rotation: str = "cw"  # seen from the pinion's back (large end)
    loaded_flank: str = "drive"


@dataclass(frozen=True, slots=True)
class EightDof:
    """The linear 8-DOF model at a mean mesh stiffness (SI units)."""

    geometry: BevelGeometry
    pinion_mass_kg: float
    gear_mass_kg: float
    pinion_inertia_kg_m2: float
    gear_inertia_kg_m2: float
    bearing_stiffness_n_m: float
    mesh_stiffness_n_m: float
    bearing_damping_ratio: float = 0.05
    mesh_damping_ratio: float = 0.05
    sign: int = 1  # hand x rotation x flank (research notes §2.2)

    def __post_init__(self) -> None:
        for name in ("pinion_mass_kg", "gear_mass_kg", "pinion_inertia_kg_m2", "gear_inertia_kg_m2", "mesh_stiffness_n_m"):
            if not getattr(self, name) > 0:
                raise TwinError(f"{name}={getattr(self, name)} must be > 0")
        if self.bearing_stiffness_n_m < 0:
            raise TwinError(f"bearing_stiffness_n_m={self.bearing_stiffness_n_m} must be >= 0")

    @property
    def normal(self) -> np.ndarray:
        """Line-of-action unit vector n (t, a, r) of the pinion."""
        return self.geometry.line_of_action(self.sign)

    @property
    def rotation_radii_m(self) -> tuple[float, float]:
        """(lambda_p, lambda_g) = r_mi n_t."""
        r1, r2 = self.geometry.mean_pitch_radii_m
        nt = float(self.normal[0])
        return r1 * nt, r2 * nt

    @property
    def mesh_vector(self) -> npt.NDArray[np.float64]:
        """V with delta = V . q (the static transmission error left out)."""
        n = self.normal
        lp, lg = self.rotation_radii_m
        return np.concatenate([n, [lp], -n, [lg]], dtype=np.float64)

    @property
    def equivalent_mass_kg(self) -> float:
        """m_e = J_p J_g / (J_p lambda_g**2 + J_g lambda_p**2)."""
        lp, lg = self.rotation_radii_m
        jp, jg = self.pinion_inertia_kg_m2, self.gear_inertia_kg_m2
        return jp * jg / (jp * lg * lg + jg * lp * lp)

    @property
    def torsional_frequency_hz(self) -> float:
        """The torsional 2-DOF's mesh mode sqrt(k_m / m_e) / 2 pi (rigid bearings)."""
        return math.sqrt(self.mesh_stiffness_n_m / self.equivalent_mass_kg) / (2.0 * math.pi)

    def mass_matrix(self) -> np.ndarray:
        mp, mg = self.pinion_mass_kg, self.gear_mass_kg
        return np.diag([mp, mp, mp, self.pinion_inertia_kg_m2, mg, mg, mg, self.gear_inertia_kg_m2])

    def bearing_stiffness_matrix(self) -> np.ndarray:
        kb = self.bearing_stiffness_n_m
        return np.diag([kb, kb, kb, 0.0, kb, kb, kb, 0.0])

    def mesh_stiffness_matrix(self, k_mesh_n_m: float | None = None) -> np.ndarray:
        v = self.mesh_vector
        return (self.mesh_stiffness_n_m if k_mesh_n_m is None else k_mesh_n_m) * np.outer(v, v)

    def stiffness_matrix(self, k_mesh_n_m: float | None = None) -> np.ndarray:
        """Bearings plus the mesh at `k_mesh_n_m` (default the mean)."""
        result: np.ndarray = self.bearing_stiffness_matrix() + self.mesh_stiffness_matrix(k_mesh_n_m)
        return result

    def damping_matrix(self) -> np.ndarray:
        """Bearing dampers per translation and the mesh damper along V."""
        zb, zh = self.bearing_damping_ratio, self.mesh_damping_ratio
        kb = self.bearing_stiffness_n_m
        cb_p = 2.0 * zb * math.sqrt(kb * self.pinion_mass_kg)
        cb_g = 2.0 * zb * math.sqrt(kb * self.gear_mass_kg)
        ch = 2.0 * zh * math.sqrt(self.mesh_stiffness_n_m * self.equivalent_mass_kg)
        v = self.mesh_vector
        return np.diag([cb_p, cb_p, cb_p, 0.0, cb_g, cb_g, cb_g, 0.0]) + ch * np.outer(v, v)

    def modes(self, k_mesh_n_m: float | None = None) -> Modes:
        """Undamped modes of K phi = omega**2 M phi (symmetric-definite: real, non-negative)."""
        m = self.mass_matrix()
        k = self.stiffness_matrix(k_mesh_n_m)
        import scipy.linalg  # here, so a config check does not load scipy

        w2, phi = scipy.linalg.eigh(k, m)
        w2 = np.where(np.abs(w2) < 1e-9 * max(float(np.max(np.abs(w2))), 1.0), 0.0, w2)
        return Modes(np.sqrt(np.maximum(w2, 0.0)) / (2.0 * math.pi), phi, w2)

    def mesh_energy_fractions(self, modes: Modes | None = None) -> np.ndarray:
        """Share of each mode's strain energy held by the mesh spring, k_m (V . phi)**2 / omega**2
        (0 for the rigid-rotation mode)."""
        md = modes or self.modes()
        stretch = md.mesh_participation(self.mesh_vector)
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = self.mesh_stiffness_n_m * stretch**2 / md.eigenvalues
        return np.where(md.eigenvalues > 0, frac, 0.0)

    def mesh_mode_hz(self) -> float:
        """The mesh mode: the mode whose strain energy is most in the mesh."""
        md = self.modes()
        return float(md.frequency_hz[int(np.argmax(self.mesh_energy_fractions(md)))])


def eight_dof(drawing: GearDrawing, spec: DynamicsSpec, *, torque_nm: float) -> tuple[EightDof, IsoStiffness]:
    """The linear 8-DOF model of a gear pair with its lumped parameters, at the ISO 10300-1 Method B
    mesh stiffness under `torque_nm` on the pinion (the light-load factor depends on the load); the
    line of action's sign from the pinion's hand, its rotation and the loaded flank."""
    geometry = drawing.bevel_geometry()
    stiffness = iso10300_stiffness(geometry, torque_nm=torque_nm)
    # the line of action's sign from hand x rotation x flank (a straight pair has no spiral term)
    sign = 1 if drawing.pinion_hand == "straight" else mesh_sign(drawing.pinion_hand, spec.pinion_rotation, spec.loaded_flank)
    model = EightDof(
        geometry,
        spec.pinion_mass_kg,
        spec.gear_mass_kg,
        spec.pinion_inertia_kg_m2,
        spec.gear_inertia_kg_m2,
        spec.bearing_stiffness_n_m,
        stiffness.mesh_stiffness_n_m,
        spec.bearing_damping_ratio,
        spec.mesh_damping_ratio,
        sign,
    )
    return model, stiffness
