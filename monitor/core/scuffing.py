"""The scuffing rating of each analysis window (twin.scuffing): from the window's mean torque, speed
and oil temperature, the flash and contact temperatures, the safety factor S_B and the risk level,
as the frames' ``twin.*`` columns (the alarm engine's twin inputs) and a summary."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from twin.scuffing import RISK_LEVELS, bulk_temperatures, scuffing_ratings

from ..alarms.life import trend_forecast
from ..config import ConfigError, GearboxConfig
from .frames import SCUFFING_COLUMNS, Columns, OperatingPoints, ScuffingRatings, frame_id, is_body_temperature, operating_points

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SCUFFING_COLUMNS", "body_temperatures", "rate_scuffing", "scuffing_summary"]


def rate_scuffing(config: GearboxConfig, df: Columns) -> tuple[ScuffingRatings | None, str | None]:
    """The scuffing rating of each frame of the table `df` (NaN where a window is not rated: no load
    or no speed), or why nothing was rated. The bulk temperature is the body sensor's where the
    config has one, else the rating's estimate; the risk level comes from S_B alone."""
    if config.oil is None:
        return None, "no [oil] section in the config"
    try:
        drawing, material, _, _ = config.twin_parts()
    except ConfigError as exc:
        return None, f"the twin's sections are incomplete ({exc.problems[0].key})"
    got = operating_points(config, df, drawing.ratio)
    if isinstance(got, list):
        return None, "the frames lack " + ", ".join(got)
    r = scuffing_ratings(drawing.bevel_geometry(), material, config.oil, pinion_torque_nm=got.pinion_torque_nm,
                         pinion_speed_rpm=got.pinion_speed_rpm, oil_temp_c=got.oil_temp_c, factors=config.rating,
                         pitch_deviation_um=drawing.single_pitch_deviation_um, bulk_temp_c=got.body_temp_c)  # fmt: skip
    return ScuffingRatings(r.safety, r.contact_temp_max_c, r.flash_max_k, r.bulk_temp_c, r.load_factor, r.k_v,
                           r.risk_index), None  # fmt: skip


def body_temperatures(config: GearboxConfig, points: OperatingPoints, drawing: Any, material: Any) -> np.ndarray:
    """Each window's tooth-body temperature for the twin's thermal path: the body sensor's where the
    config has one, else the scuffing rating's bulk-temperature estimate (one model for both,
    :func:`twin.scuffing.bulk_temperatures`, with the ``[oil]`` section's factors where there is one)."""
    measured = points.body_temp_c
    if np.isfinite(measured).all():
        return measured
    oil = config.oil
    estimate = bulk_temperatures(drawing.bevel_geometry(), material, pinion_torque_nm=points.pinion_torque_nm,
                                 pinion_speed_rpm=points.pinion_speed_rpm, oil_temp_c=points.oil_temp_c,
                                 lubricant_factor=oil.lubricant_factor if oil else 1.0, spray=oil.spray if oil else True,
                                 factors=config.rating, pitch_deviation_um=drawing.single_pitch_deviation_um)  # fmt: skip
    return np.where(np.isfinite(measured), measured, estimate)


def _span(values: np.ndarray, fmt: str) -> str:
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    a, b = format(lo, fmt), format(hi, fmt)
    return a if a == b else f"{a}-{b}"


def scuffing_summary(config: GearboxConfig, df: pd.DataFrame, why_not: str | None) -> dict[str, Any]:
    """The summary's ``scuffing`` section: the oil's scuffing temperature, the load factors and where
    the bulk temperature came from, the lowest S_B (when and at what), the windows per risk level and,
    for each level reached, why in words (``reasons``)."""
    if why_not is not None or "twin.s_b" not in df:
        return {"rated": False, "why": why_not}
    assert config.oil is not None
    s_b = df["twin.s_b"].to_numpy(dtype=np.float64)
    rated = np.isfinite(s_b)
    levels = df["twin.risk_level"].to_numpy(dtype=np.float64)
    body = next((s.name for s in config.sensors_of("temperature") if is_body_temperature(s)), None)
    f = config.rating
    out: dict[str, Any] = {
        "rated": True,
        "scuffing_temp_c": config.oil.scuffing_temp_c,
        "fzg_load_stage": config.oil.fzg_load_stage,
        "windows_rated": int(np.count_nonzero(rated)),
        "windows_by_risk": {name: int(np.count_nonzero(levels == k)) for k, name in enumerate(RISK_LEVELS)},
        "risk_bands": "S_B below 1 critical, below 1.5 high, below 2 elevated, else low (from S_B alone)",
        "bulk_temperature": f"measured ({body})" if body else "estimated (theta_oil + 0.47 X_S theta_fl,m)",
        "load_factors": {
            "application": f.application,
            "face": f.face,
            "mounting": f.mounting,
            "contact_pattern": f.contact_pattern,
        },
    }
    if rated.any():
        i = int(np.nanargmin(s_b))
        load, k_v = (df[c].to_numpy(dtype=np.float64) for c in ("twin.load_factor", "twin.k_v"))
        contact = df["twin.contact_temp_c"].to_numpy(dtype=np.float64)
        out["load_factors"] |= {"k_v_range": [float(np.nanmin(k_v)), float(np.nanmax(k_v))],
                                "total_range": [float(np.nanmin(load)), float(np.nanmax(load))]}  # fmt: skip
        out |= {
            "min_safety": float(s_b[i]),
            "min_safety_frame": frame_id(str(df["log"].iloc[i]), int(df["window"].iloc[i])),
            "min_safety_time_s": float(df["time_s"].iloc[i]),
            "max_contact_temp_c": float(np.nanmax(contact)),
        }
        points = operating_points(config, df, config.twin_parts()[0].ratio)
        oil = points.oil_temp_c if not isinstance(points, list) else np.full(len(df), math.nan)
        reasons = {}
        for k, name in enumerate(RISK_LEVELS):
            at = levels == k
            if not at.any():
                continue
            reasons[name] = (
                f"{int(at.sum())} windows at S_B {_span(s_b[at], '.2f')}: contact temperature {_span(contact[at], '.0f')} °C "
                f"against the oil's scuffing temperature {config.oil.scuffing_temp_c:.0f} °C (FZG {config.oil.fzg_load_stage}) "
                f"at oil {_span(oil[at], '.0f')} °C; load factor {_span(load[at], '.2f')} (K_A {f.application:g}, "
                f"K_v {_span(k_v[at], '.3f')}, K_Bbeta {f.face:g}, K_Balpha the rest)"
            )
        out["reasons"] = reasons
        oil_range = config.operating.oil_temp_range_c if config.operating is not None else None
        out["forecast"] = scuffing_forecast(df["end_ns"].to_numpy(np.int64), s_b, oil, oil_range)
    return out


FORECAST_SHARE = 0.25  # the scuffing forecast's trend: the last quarter of the rated windows (at least 10)


def scuffing_forecast(
    time_ns: np.ndarray, s_b: np.ndarray, oil_c: np.ndarray, oil_range_c: tuple[float, float] | None = None
) -> dict[str, Any]:
    """When S_B falls below 1 (scuffing is likely, ISO/TR 13989-1) on the straight-line trend of its
    last quarter of rated windows, with a 90 % interval, beside the oil temperature's trend that
    drives it (:func:`monitor.alarms.life.trend_forecast`). With the config's `oil_range_c`, a
    forecast whose oil trend would carry the oil past the range's top by then says so: the trend of
    a warm-up does not hold that far (a 60 s run warming 40 K extrapolates to 2400 °C per hour)."""
    rated = np.flatnonzero(np.isfinite(s_b))
    take = rated[-max(10, int(FORECAST_SHARE * len(rated))) :]
    fc = trend_forecast(time_ns[take], s_b[take], 1.0, falling=True)
    if fc is None:
        return {"forecast": False, "why": "fewer than 3 rated windows"}
    oil = trend_forecast(time_ns[take], oil_c[take], math.inf)
    out: dict[str, Any] = {
        "forecast": True,
        "windows": len(take),
        "s_b_slope_per_h": fc["slope_per_h"],
        "oil_temp_slope_c_per_h": oil["slope_per_h"] if oil else None,
        "hours_to_s_b_below_1": _finite(fc["hours"]),
        "interval_h": [_finite(fc["low_h"]), _finite(fc["high_h"])],
    }
    if fc["hours"] == 0.0:
        words = "S_B is below 1 now"
    elif math.isinf(fc["hours"]):
        words = f"S_B does not fall towards 1 on the trend of the last {len(take)} windows ({fc['slope_per_h']:+.3g} per hour)"
    else:
        hi = "never" if math.isinf(fc["high_h"]) else f"{fc['high_h']:.2g} h"
        words = (f"S_B falls below 1 in {fc['hours']:.2g} h (90 %: {fc['low_h']:.2g} h to {hi}) on the trend of the last "
                 f"{len(take)} windows, {fc['slope_per_h']:+.3g} per hour")  # fmt: skip
    if oil is not None:
        words += f", the oil at {oil['slope_per_h']:+.3g} °C per hour"
        taken = oil_c[take]
        last = taken[np.isfinite(taken)]
        if oil_range_c is not None and len(last) and 0.0 < fc["hours"] < math.inf:
            at = float(last[-1]) + oil["slope_per_h"] * fc["hours"]
            out["oil_temp_at_forecast_c"] = at
            out["beyond_oil_range"] = at > oil_range_c[1]
            if at > oil_range_c[1]:
                words += (f"; by then the oil would be at {at:.0f} °C, past the config's {oil_range_c[0]:g}-"
                          f"{oil_range_c[1]:g} °C range: the trend does not hold that far")  # fmt: skip
    out["words"] = words
    return out


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None
