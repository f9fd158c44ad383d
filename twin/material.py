"""Gear material: the ``[material]`` section of a gearbox config (SI)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GearMaterial"]


@dataclass(frozen=True, slots=True)
class GearMaterial:
    """Density, elasticity and thermal properties of the gear steel (SI; paper b Table 2 for 9310)."""

    name: str
    density_kg_m3: float
    youngs_modulus_pa: float
    poisson_ratio: float
    thermal_expansion_per_k: float
    thermal_conductivity_w_m_k: float
    specific_heat_j_kg_k: float
