"""Units a log or config may use, and their conversion to SI (temperatures in degC)."""

from __future__ import annotations

import math

__all__ = ["TACH_DEFAULT_THRESHOLD", "UNITS", "to_si", "units_for"]

# unit as written in a log or config -> (quantity, factor, offset) so that SI = value * factor + offset
UNITS: dict[str, tuple[str, float, float]] = {
    "m/s^2": ("accelerometer", 1.0, 0.0),
    "m/s2": ("accelerometer", 1.0, 0.0),
    "g": ("accelerometer", 9.80665, 0.0),
    "degC": ("temperature", 1.0, 0.0),
    "C": ("temperature", 1.0, 0.0),
    "K": ("temperature", 1.0, -273.15),
    "rpm": ("speed", 2.0 * math.pi / 60.0, 0.0),
    "rad/s": ("speed", 1.0, 0.0),
    "Hz": ("speed", 2.0 * math.pi, 0.0),
    "N*m": ("torque", 1.0, 0.0),
    "N.m": ("torque", 1.0, 0.0),
    "Nm": ("torque", 1.0, 0.0),
    "kN*m": ("torque", 1000.0, 0.0),
    "V": ("tach", 1.0, 0.0),
    "1": ("tach", 1.0, 0.0),  # a logic level, 0 or 1
}
# The pulse threshold of a tach when its config gives none: half of TTL's 5 V, half of a logic 1.
TACH_DEFAULT_THRESHOLD = {"V": 2.5, "1": 0.5}


def units_for(kind: str) -> tuple[str, ...]:
    """The units a sensor of `kind` may be given in (every known unit for an unknown kind)."""
    return tuple(u for u, (q, _, _) in UNITS.items() if q == kind) or tuple(UNITS)


def to_si(unit: str, fallback: str = "") -> tuple[float, float]:
    """(factor, offset) with SI = value * factor + offset for `unit` (else `fallback`; else identity).

    >>> to_si("g")
    (9.80665, 0.0)
    >>> to_si("K")
    (1.0, -273.15)
    """
    entry = UNITS.get(unit) or UNITS.get(fallback)
    return (entry[1], entry[2]) if entry else (1.0, 0.0)
