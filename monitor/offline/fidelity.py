"""How far the twin's campaign reproduces paper b, measured without knife edges (issue 33).

Paper b reports six 40 -> 80 degC rises (800 and 1200 rpm x 20, 60, 100 N*m), each as an RMS and an
SD rise that differ by up to 3.5 points; an AC-coupled accelerometer makes the twin's RMS its SD, so
half their difference is the data's own uncertainty here: a case's error is how far the twin's rise
lies outside the band [SD, RMS] of the paper's two (:func:`band_error_pp`).

* **Direction and ordering** on the campaign at its calibrated E_t: every rise positive, 20 > 60 >
  100 N*m at each speed, 1200 > 800 rpm at 20 N*m.
* **The 20/100 N*m rise ratio** at each speed against paper b's (RMS), within +-25 %.
* **Leave-one-out**: E_t fitted (least squares on the RMS rises) to five of the six cases, the sixth
  predicted, all six ways. The rises are computed once on a grid of E_t across its range through the
  campaign's own path (simulator and analyze) and interpolated in log E_t; the interpolation's error
  is reported against the campaign's exact run at its calibrated E_t.
* **The 1/F baseline** beside it, left out the same way: a rise a_s / F per speed (two numbers), a_s
  fitted by least squares to the speed's other cases -- what the physics adds over a rule of thumb.
* **Robustness** (``twin campaign --robustness``): each parameter the campaign does not calibrate
  (:data:`ROBUSTNESS`) at -10 % and +10 %, the E_t grid run again and the leave-one-out redone; a
  move of the worst error by a point or more is a knife edge.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from twin.rig import PAPER_B_RMS_RISE, PAPER_B_SD_RISE
from twin.thermal import THERMAL_RANGES, YOUNGS_SLOPE_RANGE_PER_K

from ..config import GearboxConfig

__all__ = ["GRID_POINTS", "RATIO_TOLERANCE", "ROBUSTNESS", "ROBUSTNESS_FACTORS", "band_error_pp", "fidelity", "inverse_load_loo",
           "leave_one_out", "perturbed", "robustness"]  # fmt: skip

GRID_POINTS = 6  # E_t values across its range, log-spaced, for the leave-one-out
RATIO_TOLERANCE = 0.25  # the 20/100 N*m ratio's allowed relative difference from paper b's
REPORTED = tuple(sorted(PAPER_B_RMS_RISE))  # (speed, pinion torque) of paper b's six cases
# the parameters the campaign does not calibrate: (config section, documented range or None, its source).
# The oil's viscosities are left out: with the config's film damping share of 0 they act on nothing.
ROBUSTNESS: dict[str, tuple[str, tuple[float, float] | None, str]] = {
    "pinion_mass_kg": ("dynamics", None, "configs/scuffing-rig.toml: solid-disc estimate x3 for shaft and hub"),
    "gear_mass_kg": ("dynamics", None, "the same"),
    "pinion_inertia_kg_m2": ("dynamics", None, "solid-disc estimate x1.5"),
    "gear_inertia_kg_m2": ("dynamics", None, "the same"),
    "bearing_stiffness_n_m": ("dynamics", (1e8, 1e9), "rolling-element bearings, research notes section 3.1"),
    "bearing_damping_ratio": ("dynamics", None, "a lumped 5 %"),
    "mesh_damping_ratio": ("dynamics", None, "research notes section 3.2"),
    "setup_temp_c": ("thermal", THERMAL_RANGES["setup_temp_c"][:2], THERMAL_RANGES["setup_temp_c"][2]),
    "youngs_modulus_slope_per_k": ("thermal", YOUNGS_SLOPE_RANGE_PER_K, "Roark's tables: carbon and nickel steels"),
}
ROBUSTNESS_FACTORS = (0.9, 1.1)
KNIFE_EDGE_PP = 1.0  # a +-10 % change moving the worst left-out error this much is a knife edge


def band_error_pp(rise_pct: float, key: tuple[float, float]) -> float:
    """Points by which `rise_pct` lies outside paper b's [SD, RMS] rise band of case `key`."""
    lo, hi = sorted((100 * PAPER_B_RMS_RISE[key], 100 * PAPER_B_SD_RISE[key]))
    return max(lo - rise_pct, rise_pct - hi, 0.0)


def inverse_load_loo() -> dict[tuple[float, float], float]:
    """The 1/F rule's left-out prediction of each reported case's rise (%): a_s / F with a_s the least
    squares fit sum(r F^-1) / sum(F^-2) to the paper's RMS rises at that speed without the case."""
    out = {}
    for speed, torque in REPORTED:
        others = [(f, PAPER_B_RMS_RISE[s, f]) for s, f in REPORTED if s == speed and f != torque]
        a = sum(r / f for f, r in others) / sum(1.0 / f**2 for f, _ in others)
        out[speed, torque] = 100 * a / torque
    return out


def _fit_log_e_t(curves: Mapping[tuple[float, float], Callable[[float], Any]], keys: Sequence[tuple[float, float]],
                 bounds: tuple[float, float]) -> float:  # fmt: skip
    """log E_t minimizing the squared RMS-rise misses of `keys` on the interpolated `curves`."""
    from scipy.optimize import minimize_scalar

    def cost(x: float) -> float:
        return sum((float(curves[k](x)) - 100 * PAPER_B_RMS_RISE[k]) ** 2 for k in keys)

    res = minimize_scalar(cost, bounds=bounds, method="bounded", options={"xatol": 1e-4})
    return float(res.x)


def leave_one_out(grid_e_t: np.ndarray, grid_rises: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    """E_t fitted to five of the reported cases on the interpolated rises (`grid_rises[key]`: RMS and
    SD rises in % at `grid_e_t`), the sixth predicted, six ways; the 1/F rule beside it."""
    from scipy.interpolate import CubicSpline

    x = np.log(grid_e_t)
    rms_curve = {k: CubicSpline(x, grid_rises[k][0]) for k in REPORTED}
    sd_curve = {k: CubicSpline(x, grid_rises[k][1]) for k in REPORTED}
    bounds = (float(x[0]), float(x[-1]))
    baseline = inverse_load_loo()
    folds = []
    for k in REPORTED:
        log_e_t = _fit_log_e_t(rms_curve, [j for j in REPORTED if j != k], bounds)
        rms, sd = float(rms_curve[k](log_e_t)), float(sd_curve[k](log_e_t))
        twin_rise = 0.5 * (rms + sd)
        folds.append({"speed_rpm": k[0], "torque_nm": k[1], "e_t": math.exp(log_e_t),
                      "twin_rise_pct": twin_rise, "twin_error_pp": band_error_pp(twin_rise, k),
                      "baseline_rise_pct": baseline[k], "baseline_error_pp": band_error_pp(baseline[k], k),
                      "paper_rms_rise_pct": 100 * PAPER_B_RMS_RISE[k],
                      "paper_sd_rise_pct": 100 * PAPER_B_SD_RISE[k]})  # fmt: skip
    twin_err = [f["twin_error_pp"] for f in folds]
    base_err = [f["baseline_error_pp"] for f in folds]
    return {
        "folds": folds,
        "twin_mean_error_pp": float(np.mean(twin_err)),
        "twin_worst_error_pp": float(np.max(twin_err)),
        "baseline_mean_error_pp": float(np.mean(base_err)),
        "baseline_worst_error_pp": float(np.max(base_err)),
    }


def _value(config: GearboxConfig, name: str) -> float:
    """The config's value of the parameter `name` of :data:`ROBUSTNESS`."""
    return float(getattr(config.dynamics if ROBUSTNESS[name][0] == "dynamics" else config.thermal, name))


def changed_value(config: GearboxConfig, name: str, factor: float) -> float:
    """The parameter `name` of :data:`ROBUSTNESS` times `factor`, kept inside its documented range
    (where one is documented: a change that would leave it stops at the range's end)."""
    value, rng = _value(config, name) * factor, ROBUSTNESS[name][1]
    return value if rng is None else min(max(value, min(rng)), max(rng))


def perturbed(config: GearboxConfig, name: str, factor: float) -> GearboxConfig:
    """`config` with the parameter `name` of :data:`ROBUSTNESS` changed (:func:`changed_value`)."""
    change: dict[str, Any] = {name: changed_value(config, name, factor)}
    if ROBUSTNESS[name][0] == "dynamics":
        assert config.dynamics is not None
        return dataclasses.replace(config, dynamics=dataclasses.replace(config.dynamics, **change))
    return dataclasses.replace(config, thermal=config.thermal.with_values(**change))


def _worst_fold(loo: Mapping[str, Any]) -> dict[str, Any]:
    """The leave-one-out fold with the largest error: its case, fitted E_t, rise and error."""
    f = max(loo["folds"], key=lambda fold: fold["twin_error_pp"])
    return {k: f[k] for k in ("speed_rpm", "torque_nm", "e_t", "twin_rise_pct", "twin_error_pp")}


def robustness(nominal: Mapping[str, Any], by_change: Mapping[tuple[str, float], Mapping[str, Any]],
               config: GearboxConfig) -> dict[str, Any]:  # fmt: skip
    """Per parameter of :data:`ROBUSTNESS`, from the leave-one-out as configured (`nominal`) and with
    the parameter at -10 % and +10 % (`by_change`, :func:`leave_one_out`'s results): the worst error
    at each, the largest move from the nominal worst, a knife edge where that is 1 point or more, the
    fold that is worst at each change (so a knife edge names the case it moves), and whether both
    +-10 % values lay inside the parameter's documented range (where one is documented; a value
    beyond it is taken at the range's end, and `values` says what was run)."""
    nominal_worst_pp = float(nominal["twin_worst_error_pp"])
    out: dict[str, Any] = {}
    for name, (_, rng, source) in ROBUSTNESS.items():
        base = _value(config, name)
        worst = {f"{f:g}": float(by_change[name, f]["twin_worst_error_pp"]) for f in ROBUSTNESS_FACTORS}
        worst_case = {f"{f:g}": _worst_fold(by_change[name, f]) for f in ROBUSTNESS_FACTORS}
        move = max(abs(w - nominal_worst_pp) for w in worst.values())
        inside = None if rng is None else all(min(rng) <= base * f <= max(rng) for f in ROBUSTNESS_FACTORS)
        out[name] = {"value": base, "values": [changed_value(config, name, f) for f in ROBUSTNESS_FACTORS],
                     "worst_error_pp": worst, "worst_case": worst_case, "move_pp": move, "knife_edge": move >= KNIFE_EDGE_PP,
                     "documented_range": rng, "range_source": source, "inside_range": inside}  # fmt: skip
    return {"factors": list(ROBUSTNESS_FACTORS), "knife_edge_pp": KNIFE_EDGE_PP, "nominal_worst_error_pp": nominal_worst_pp,
            "nominal_worst_case": _worst_fold(nominal),
            "parameters": out, "knife_edges": sorted(n for n, r in out.items() if r["knife_edge"])}  # fmt: skip


def fidelity(
    reported: list[dict[str, Any]],
    not_reported: list[dict[str, Any]],
    grid_e_t: np.ndarray,
    grid_rises: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]],
    e_t_calibrated: float,
) -> dict[str, Any]:
    """The measures of the module docstring. `reported` / `not_reported`: the campaign's cases at
    its calibrated E_t; `grid_rises[key]`: (RMS, SD) rises in % of each reported case at `grid_e_t`."""
    from scipy.interpolate import CubicSpline

    rows = {(r["speed_rpm"], r["torque_nm"]): r for r in reported + not_reported}
    speeds = sorted({k[0] for k in rows})
    # direction and ordering at the calibrated E_t
    ordered = {}
    for s in speeds:
        rises = [rows[k]["rms_rise_pct"] for k in sorted(rows) if k[0] == s]
        ordered[f"{s:g}"] = all(a > b for a, b in itertools.pairwise(rises))
    direction = all(r["rms_rise_pct"] > 0 and r["sd_rise_pct"] > 0 for r in rows.values())
    fast_over_slow = rows[1200.0, 20.0]["rms_rise_pct"] > rows[800.0, 20.0]["rms_rise_pct"]
    ratios = {}
    for s in (800.0, 1200.0):
        twin = rows[s, 20.0]["rms_rise_pct"] / rows[s, 100.0]["rms_rise_pct"]
        paper = PAPER_B_RMS_RISE[s, 20.0] / PAPER_B_RMS_RISE[s, 100.0]
        ratios[f"{s:g}"] = {"twin": twin, "paper": paper, "relative_difference": twin / paper - 1.0,
                            "within": abs(twin / paper - 1.0) <= RATIO_TOLERANCE}  # fmt: skip
    loo = leave_one_out(grid_e_t, grid_rises)
    x = np.log(grid_e_t)
    interpolation = max(abs(float(CubicSpline(x, grid_rises[k][0])(math.log(e_t_calibrated))) - rows[k]["rms_rise_pct"])
                        for k in REPORTED)  # fmt: skip
    return {
        "direction": direction,
        "ordering_by_torque": ordered,
        "ordering_1200_over_800_at_20nm": fast_over_slow,
        "ratio_20_over_100": ratios,
        "ratio_tolerance": RATIO_TOLERANCE,
        "leave_one_out": {"grid_e_t": grid_e_t.tolist(), "interpolation_error_pp": interpolation, **loo},
        "error_definition": "points outside paper b's [SD, RMS] rise band (the twin's RMS equals its SD)",
    }
