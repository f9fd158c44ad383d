"""The alarm engine's inputs from feature frames: the frames' own values plus the derived ones.

Derived columns: ``speed_rpm`` and ``<speed sensor>_rpm`` (rules and classes speak rpm), and each
accelerometer's ``<channel>.iso20816_zone`` -- the ISO 20816-3 zone of its broadband RMS velocity
for the config's machine group and support, A-D as 1-4. The frames carry the data-quality signals
(``quality.*``, stamped by the pipeline) and, once the twin runs, its outputs (``twin.*``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from features import FeatureFrame
from features.severity import ISO20816_3_ZONES, zone

from ..config import GearboxConfig
from ..pipeline import column_for
from .engine import AlarmInputs

__all__ = ["inputs_from_frames", "inputs_from_rows", "inputs_from_table"]

_ZONES = {"A": 1.0, "B": 2.0, "C": 3.0, "D": 4.0}


def _zones(velocity_mm_s: np.ndarray, boundaries: tuple[float, float, float]) -> np.ndarray:
    """Each window's zone (features.severity.zone, the summary's), A-D as 1-4, NaN without a value."""
    return np.array([_ZONES.get(zone(float(v), boundaries), math.nan) for v in velocity_mm_s])


def _derive(config: GearboxConfig, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    rpm = 30.0 / math.pi
    if "speed_rad_s" in columns:
        columns["speed_rpm"] = np.asarray(columns["speed_rad_s"], dtype=np.float64) * rpm
    for s in config.sensors_of("speed"):
        col = column_for(s)
        if col in columns:
            columns[s.name + "_rpm"] = np.asarray(columns[col], dtype=np.float64) * rpm
    an = config.analysis
    boundaries = ISO20816_3_ZONES[(an.iso_machine_group, an.iso_support)]
    for s in config.sensors_of("accelerometer"):
        vel = columns.get(f"{s.name}.velocity_rms_mm_s")
        if vel is not None:
            columns[f"{s.name}.iso20816_zone"] = _zones(vel, boundaries)
    return columns


def inputs_from_table(config: GearboxConfig, df: pd.DataFrame) -> AlarmInputs:
    """Inputs from ``analyze``'s frames table, ordered by window end (logs in time order)."""
    if not len(df):
        return AlarmInputs(np.zeros(0, dtype=np.int64), [], {})
    order = np.argsort(df["end_ns"].to_numpy(dtype=np.int64), kind="stable")
    d = df.iloc[order]
    logs = d["log"].astype(str).to_numpy() if "log" in d else np.full(len(d), "")
    ids = [f"{log}#{int(w)}" for log, w in zip(logs, d["window"].to_numpy(), strict=True)]
    numeric = {c: d[c].to_numpy(dtype=np.float64) for c in d.columns if c not in ("log",) and pd.api.types.is_numeric_dtype(d[c])}
    return AlarmInputs(d["end_ns"].to_numpy(dtype=np.int64), ids, _derive(config, numeric))


def inputs_from_rows(config: GearboxConfig, rows: Sequence[dict[str, object]]) -> AlarmInputs:
    """Inputs from table rows already in time order (the service's frames, one batch): the same
    values as :func:`inputs_from_table` of their table, without building one."""
    names = dict.fromkeys(k for r in rows for k, v in r.items() if isinstance(v, int | float) and not isinstance(v, bool))
    columns = {k: np.asarray([r.get(k, math.nan) for r in rows], dtype=np.float64) for k in names}
    t = np.asarray([r["end_ns"] for r in rows], dtype=np.int64)
    ids = [f"{r.get('log', '')}#{r['window']}" for r in rows]
    return AlarmInputs(t, ids, _derive(config, columns))


def inputs_from_frames(config: GearboxConfig, frames: Sequence[FeatureFrame], source: str = "") -> AlarmInputs:
    """Inputs from frames as the pipeline gives them (the streaming service)."""
    rows = [f.to_row() for f in frames]
    names = {k for r in rows for k in r}
    columns = {k: np.asarray([r.get(k, math.nan) for r in rows], dtype=np.float64) for k in names}
    t = np.asarray([f.end_ns for f in frames], dtype=np.int64)
    ids = [f"{source}#{f.index}" for f in frames]
    return AlarmInputs(t, ids, _derive(config, columns))
