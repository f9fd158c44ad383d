"""The alarm engine's inputs from feature frames: the frames' own values plus the derived ones.

Derived columns: ``speed_rpm`` and ``<speed sensor>_rpm`` (rules and classes speak rpm), and each
accelerometer's ``<channel>.iso20816_zone`` -- the ISO 20816-3 zone of its broadband RMS velocity
for the config's machine group and support, A-D as 1-4. The frames carry the data-quality signals
(``quality.*``, stamped by the pipeline) and, once the twin runs, its outputs (``twin.*``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from features.severity import ISO20816_3_ZONES, zone

from ..alarms.engine import AlarmInputs
from ..config import GearboxConfig
from .frames import frame_id, rpm
from .pipeline import column_for

__all__ = ["inputs_from_rows"]

_ZONES = {"A": 1.0, "B": 2.0, "C": 3.0, "D": 4.0}


def _zones(velocity_mm_s: np.ndarray, boundaries: tuple[float, float, float]) -> np.ndarray:
    """Each window's zone (features.severity.zone, the summary's), A-D as 1-4, NaN without a value."""
    return np.array([_ZONES.get(zone(float(v), boundaries), math.nan) for v in velocity_mm_s])


def _derive(config: GearboxConfig, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    if "speed_rad_s" in columns:
        columns["speed_rpm"] = rpm(np.asarray(columns["speed_rad_s"], dtype=np.float64))
    for s in config.sensors_of("speed"):
        col = column_for(s)
        if col in columns:
            columns[s.name + "_rpm"] = rpm(np.asarray(columns[col], dtype=np.float64))
    an = config.analysis
    boundaries = ISO20816_3_ZONES[(an.iso_machine_group, an.iso_support)]
    for s in config.sensors_of("accelerometer"):
        vel = columns.get(f"{s.name}.velocity_rms_mm_s")
        if vel is not None:
            columns[f"{s.name}.iso20816_zone"] = _zones(vel, boundaries)
    return columns


def inputs_from_rows(config: GearboxConfig, rows: Sequence[dict[str, Any]]) -> AlarmInputs:
    """Inputs from table rows (:func:`monitor.core.frames.frame_row`, with the twin's values) already in
    time order: every numeric value of them, the derived ones, the frame ids."""
    names = dict.fromkeys(k for r in rows for k, v in r.items() if isinstance(v, int | float) and not isinstance(v, bool))
    columns = {k: np.asarray([r.get(k, math.nan) for r in rows], dtype=np.float64) for k in names}
    t = np.asarray([r["end_ns"] for r in rows], dtype=np.int64)
    ids = [frame_id(str(r.get("log", "")), r["window"]) for r in rows]
    return AlarmInputs(t, ids, _derive(config, columns))
