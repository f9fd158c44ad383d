"""Feature frames as table rows: the one module that owns the table's derived names, their units
and the frame id.

Every place that writes a table -- the Parquet file, the store, MQTT, an MCAP recording -- and every
stage that reads one (the scuffing rating, the twin, the alarm inputs) takes its names from here:
:func:`frame_id` (``log#window``), :func:`frame_row` (a frame as one flat row, with ``speed_rpm``),
:data:`SCUFFING_UNITS` and :data:`TWIN_UNITS` (the ``twin.*`` columns), and
:func:`operating_points` (a window's pinion torque, speed, oil and body temperatures).

Light on purpose: numpy only, so the streaming service can import it without pandas.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

from .pipeline import column_for

if TYPE_CHECKING:
    import pandas as pd

    from features import FeatureFrame

    from ..config import GearboxConfig

__all__ = [
    "RISK_LEVEL",
    "SCUFFING_COLUMNS",
    "SCUFFING_UNITS",
    "TWIN_COLUMNS",
    "TWIN_UNITS",
    "Columns",
    "OperatingPoints",
    "ScuffingRatings",
    "TwinEstimates",
    "column",
    "frame_id",
    "frame_row",
    "is_body_temperature",
    "operating_points",
    "rpm",
    "temperature_column",
]


def rpm(speed_rad_s: Any) -> Any:
    """A speed (or an array of them) in rad/s as rpm: the one conversion every output uses."""
    return speed_rad_s * 30.0 / math.pi


SCUFFING_UNITS = {
    "twin.s_b": "1",  # the scuffing safety factor (flash temperature method)
    "twin.contact_temp_c": "degC",
    "twin.flash_temp_max_k": "K",
    "twin.bulk_temp_c": "degC",  # theta_M: the measured body temperature, else the rating's estimate
    "twin.load_factor": "1",  # K_A K_v K_Bbeta K_Balpha of the unit load
    "twin.k_v": "1",  # ISO 10300-1 Method B's dynamic factor at the window's operating point
}
"""The scuffing rating's columns (twin.scuffing), with their units."""

TWIN_UNITS = {
    "twin.stiffness_dev_rel": "1",  # the mesh stiffness's deviation from the thermal path, relative
    "twin.stiffness_dev_sd": "1",
    "twin.stiffness_dev_smoothed": "1",  # RTS-smoothed (analyze only)
    "twin.stiffness_factor": "1",
    "twin.thermal_factor": "1",
    "twin.stiffness_n_m": "N/m",
    "twin.predicted_rms": "m/s^2",
    "twin.residual_rms": "sigma",
    "twin.residual_sd": "sigma",
    "twin.gated": "1",
    "twin.nis": "1",  # the frame's normalised innovation squared (chi-square, m dof)
    "twin.nis_mean": "1",  # over the filter's last nis_window updated frames
    "twin.consistency": "1",  # -1 NIS below its 95 % band (noise overstated), 0 inside, +1 above (model mismatch)
    "twin.model_mismatch": "1",  # 1 where the sliding NIS is above its 99.9 % quantile (the stiffness is then withheld)
}
"""The Kalman twin's columns (twin.kalman), with their units."""

RISK_LEVEL = "twin.risk_level"
"""The frame's scuffing risk level, 0 low .. 3 critical, from S_B alone (:func:`twin.scuffing.risk_level`):
the twin's stiffness estimate and its model-mismatch flag never change it."""

SCUFFING_COLUMNS = (*SCUFFING_UNITS, RISK_LEVEL)
TWIN_COLUMNS = (*TWIN_UNITS, RISK_LEVEL)


@dataclass(frozen=True, slots=True)
class ScuffingRatings:
    """Each frame's scuffing rating (twin.scuffing, the flash temperature method; NaN where a
    window is not rated: no load or no speed). Its table columns are :data:`SCUFFING_UNITS`'
    (:meth:`columns`)."""

    s_b: np.ndarray
    contact_temp_c: np.ndarray
    flash_temp_max_k: np.ndarray
    bulk_temp_c: np.ndarray
    load_factor: np.ndarray
    k_v: np.ndarray
    risk_level: np.ndarray  # 0 low .. 3 critical, from S_B alone

    def columns(self) -> dict[str, np.ndarray]:
        return {f"twin.{name}": getattr(self, name) for name in self.__slots__ if name != "risk_level"}


@dataclass(frozen=True, slots=True)
class TwinEstimates:
    """Each frame's twin estimate (DESIGN's TwinEstimate; NaN where the filter did not step): the
    mesh stiffness's deviation from the thermal path and its SD, the stiffness it estimates, the
    predicted RMS and the normalised residuals. Its table columns are :data:`TWIN_UNITS`', less
    the RTS-smoothed one that only ``analyze`` adds (:meth:`columns`)."""

    stiffness_dev_rel: np.ndarray
    stiffness_dev_sd: np.ndarray
    stiffness_factor: np.ndarray
    thermal_factor: np.ndarray
    stiffness_n_m: np.ndarray
    predicted_rms: np.ndarray
    residual_rms: np.ndarray
    residual_sd: np.ndarray
    gated: np.ndarray  # 1.0 where the chi-square gate refused the frame
    nis: np.ndarray
    nis_mean: np.ndarray
    consistency: np.ndarray
    model_mismatch: np.ndarray  # 1 mismatch, 0 the model fits, NaN not judged yet (the first nis_window frames)

    @classmethod
    def empty(cls, n: int) -> TwinEstimates:
        return cls(*(np.full(n, math.nan) for _ in cls.__slots__))

    def columns(self) -> dict[str, np.ndarray]:
        return {f"twin.{name}": getattr(self, name) for name in self.__slots__}


Columns: TypeAlias = "pd.DataFrame | Mapping[str, Any]"
"""A frames table as the twin and the scuffing rating read it: a DataFrame, or (the service, where
pandas would cost more than both) column name -> 1-D array of the same length."""


def frame_id(log: str, window: int) -> str:
    """A frame's id in every output: ``<log>#<window>`` (the log's file name, the window's index)."""
    return f"{log}#{int(window)}"


def frame_row(frame: FeatureFrame, log: str) -> dict[str, Any]:
    """`frame` as one flat table row: ``log``, ``window``, ``start_ns``, ``end_ns``, the operating
    values, ``<channel>.<indicator>`` and, where the speed is known, ``speed_rpm``."""
    row: dict[str, Any] = {"log": log}
    row.update(frame.to_row())
    if "speed_rad_s" in row:
        row["speed_rpm"] = rpm(row["speed_rad_s"])
    return row


def column(df: Columns, name: str, dtype: type = np.float64) -> np.ndarray:
    """Column `name` of `df` as an array of `dtype`."""
    return np.asarray(df[name], dtype=dtype)


def temperature_column(config: GearboxConfig, df: Columns) -> str | None:
    """The temperature the summary's steps use: an ``oil``-named sensor's, else the first one's."""
    temps = [s for s in config.sensors_of("temperature") if column_for(s) in df]
    if not temps:
        return None
    oil = [s for s in temps if "oil" in s.name]
    return column_for((oil or temps)[0])


@dataclass(frozen=True)
class OperatingPoints:
    """Each window's operating point as the twin and the scuffing rating take it (SI but rpm)."""

    pinion_torque_nm: np.ndarray
    pinion_speed_rpm: np.ndarray
    oil_temp_c: np.ndarray
    body_temp_c: np.ndarray  # a "body"-named temperature sensor's; NaN without one (the rating's estimate then)


def is_body_temperature(sensor: Any) -> bool:
    """Whether a temperature sensor measures the gear's tooth body (its name holds ``body``): the
    twin's thermal path and the scuffing rating's bulk temperature take it, the rest are the oil's."""
    return sensor.kind == "temperature" and "body" in sensor.name


def operating_points(config: GearboxConfig, df: Columns, ratio: float) -> OperatingPoints | list[str]:
    """The windows' pinion torque and speed (from the sensors' shafts, `ratio` = z2/z1), oil and body
    temperatures; or what the frames lack. The oil's is the ``[oil]`` section's sensor where the
    config names one, else the temperature the summary's steps use."""
    torque = next((s for s in config.sensors_of("torque") if column_for(s) in df), None)
    oil_sensor = config.sensors.get(config.oil_temperature_sensor or "")
    oil_col = column_for(oil_sensor) if oil_sensor is not None else temperature_column(config, df)
    need = {"speed": "speed_rad_s" in df, "torque": torque is not None, "oil temperature": oil_col is not None and oil_col in df}
    missing = [k for k, ok in need.items() if not ok]
    if missing:
        return missing
    assert torque is not None and oil_col is not None
    t = column(df, column_for(torque)) / (ratio if torque.shaft == "gear" else 1.0)
    n = rpm(column(df, "speed_rad_s")) * (ratio if config.measured_shaft == "gear" else 1.0)
    oil = column(df, oil_col)
    body = next((column_for(s) for s in config.sensors_of("temperature") if is_body_temperature(s) and column_for(s) in df), None)
    return OperatingPoints(t, n, oil, column(df, body) if body else np.full(len(oil), math.nan))
