"""The gear oil's viscosity against temperature: the Ubbelohde-Walther relation of ASTM D341.

ASTM D341 (and DIN 51563) draw a mineral oil's kinematic viscosity nu (mm^2/s) against the absolute
temperature T (K) as a straight line in

    log10(log10(nu + 0.7)) = A - B log10(T)

so two datasheet points -- the ISO 3448 grade's nu at 40 degC and the nu at 100 degC that sets the
viscosity index -- fix an oil between and somewhat beyond them. The twin needs it for the film's share
of the mesh damping (:mod:`twin.thermal`): paper b's oil goes from 40 to 80 degC, a fall in viscosity
of about 4.6x for an ISO VG 68 mineral oil.
"""

from __future__ import annotations

import math

from .errors import TwinError

__all__ = ["ISO_VG68_NU100_MM2_S", "walther_viscosity_mm2_s"]

# An ISO VG 68 mineral gear oil (ISO 3448: 61.2-74.8 mm^2/s at 40 degC) of viscosity index about
# 100 has about 8.7 mm^2/s at 100 degC (ISO 2909's VI table); paper b does not name its oil.
ISO_VG68_NU100_MM2_S = 8.7


def walther_viscosity_mm2_s(temp_c: float, *, nu40_mm2_s: float, nu100_mm2_s: float) -> float:
    """Kinematic viscosity (mm^2/s) at `temp_c` from the oil's values at 40 and 100 degC (module
    docstring; ASTM D341).

    Examples
    --------
    >>> round(walther_viscosity_mm2_s(40.0, nu40_mm2_s=68.0, nu100_mm2_s=8.7), 6)
    68.0
    >>> round(walther_viscosity_mm2_s(80.0, nu40_mm2_s=68.0, nu100_mm2_s=8.7), 1)
    14.7
    """
    if not nu40_mm2_s > nu100_mm2_s > 0:
        raise TwinError(f"the oil's viscosity must fall from 40 to 100 degC (got {nu40_mm2_s:g} and {nu100_mm2_s:g} mm^2/s)")
    if not temp_c > -273.15:
        raise TwinError(f"temperature {temp_c:g} degC is below absolute zero")
    y40, y100 = (math.log10(math.log10(nu + 0.7)) for nu in (nu40_mm2_s, nu100_mm2_s))
    x40, x100 = math.log10(313.15), math.log10(373.15)
    slope = (y40 - y100) / (x100 - x40)
    w = y40 - slope * (math.log10(temp_c + 273.15) - x40)
    return float(10.0 ** (10.0**w) - 0.7)
