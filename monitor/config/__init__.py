"""Gearbox configs: one TOML file per gearbox, validated completely before anything runs.

``schema`` declares each section's keys once and the types they parse into (the packages' own spec
types); ``validation`` reads values against those declarations, collecting every problem; ``units``
converts log and config units to SI; ``loader`` puts a file together into a :class:`Gearbox`.
"""

from __future__ import annotations

from twin.geometry import pitch_cone_angles_deg

from .loader import builtin_configs, builtin_dbcs, load_config, resolve_config_path
from .schema import SENSOR_KINDS, Gearbox, OperatingConfig, Retention, SensorConfig
from .units import UNITS, to_si
from .validation import ConfigError, ConfigProblem

GearboxConfig = Gearbox  # the name before the config types moved into the packages

__all__ = [
    "SENSOR_KINDS",
    "UNITS",
    "ConfigError",
    "ConfigProblem",
    "Gearbox",
    "GearboxConfig",
    "OperatingConfig",
    "Retention",
    "SensorConfig",
    "builtin_configs",
    "builtin_dbcs",
    "load_config",
    "pitch_cone_angles_deg",
    "resolve_config_path",
    "to_si",
]
