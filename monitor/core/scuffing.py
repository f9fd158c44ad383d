"""The scuffing rating of each analysis window (twin.scuffing): from the window's mean torque, speed
and oil temperature, the flash and contact temperatures, the safety factor S_B and the risk level,
as the frames' ``twin.*`` columns (the alarm engine's twin inputs) and a summary."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from twin.scuffing import RISK_LEVELS, scuffing_ratings

from ..config import ConfigError, GearboxConfig
from .frames import SCUFFING_COLUMNS, Columns, ScuffingRatings, frame_id, operating_points

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SCUFFING_COLUMNS", "rate_scuffing", "scuffing_summary"]


def rate_scuffing(config: GearboxConfig, df: Columns) -> tuple[ScuffingRatings | None, str | None]:
    """The scuffing rating of each frame of the table `df` (NaN where a window is not rated: no load
    or no speed), or why nothing was rated."""
    if config.oil is None:
        return None, "no [oil] section in the config"
    try:
        geometry, material, _, _ = config.twin_parts()
    except ConfigError as exc:
        return None, f"the twin's sections are incomplete ({exc.problems[0].key})"
    got = operating_points(config, df, geometry.ratio)
    if isinstance(got, list):
        return None, "the frames lack " + ", ".join(got)
    r = scuffing_ratings(geometry.bevel_geometry(), material, config.oil, pinion_torque_nm=got.pinion_torque_nm,
                         pinion_speed_rpm=got.pinion_speed_rpm, oil_temp_c=got.oil_temp_c)  # fmt: skip
    return ScuffingRatings(r.safety, r.contact_temp_max_c, r.flash_max_k, r.bulk_temp_c, r.risk_index), None


def scuffing_summary(config: GearboxConfig, df: pd.DataFrame, why_not: str | None) -> dict[str, Any]:
    """The summary's ``scuffing`` section: the oil's scuffing temperature, the lowest S_B (when
    and at what), the windows per risk level."""
    if why_not is not None or "twin.s_b" not in df:
        return {"rated": False, "why": why_not}
    assert config.oil is not None
    s_b = df["twin.s_b"].to_numpy(dtype=np.float64)
    rated = np.isfinite(s_b)
    levels = df["twin.risk_level"].to_numpy(dtype=np.float64)
    out: dict[str, Any] = {
        "rated": True,
        "scuffing_temp_c": config.oil.scuffing_temp_c,
        "fzg_load_stage": config.oil.fzg_load_stage,
        "windows_rated": int(np.count_nonzero(rated)),
        "windows_by_risk": {name: int(np.count_nonzero(levels == k)) for k, name in enumerate(RISK_LEVELS)},
    }
    if rated.any():
        i = int(np.nanargmin(s_b))
        out |= {
            "min_safety": float(s_b[i]),
            "min_safety_frame": frame_id(str(df["log"].iloc[i]), int(df["window"].iloc[i])),
            "min_safety_time_s": float(df["time_s"].iloc[i]),
            "max_contact_temp_c": float(np.nanmax(df["twin.contact_temp_c"].to_numpy(dtype=np.float64))),
        }
    return out
