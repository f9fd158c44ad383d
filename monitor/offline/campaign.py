"""Paper b's test campaign on the twin: 400/800/1200 rpm x 20/60/100 N*m x 40/60/80 degC oil through
the rig simulator and the same analyze path as a real log, the thermal path calibrated on at most
two of the six cases paper b reports, the 40 -> 80 degC rises of all of them beside the paper's.

Each case is a ``seconds``-long run at constant oil temperature written as MCAP
(:func:`monitor.offline.simulate.simulate_to_log`) and analyzed (:func:`monitor.offline.analyze.analyze_log`); its
RMS and SD are the means over its windows after the first second (the body's settling). The
calibration fits E_t alone (bounded Brent in log E_t, scipy) to the RMS rises of the calibration
cases; the other two parameters keep the config's values.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from twin.rig import PAPER_B_RMS_RISE, PAPER_B_SD_RISE
from twin.thermal import THERMAL_RANGES, ThermalPath

from ..config import GearboxConfig
from .fidelity import GRID_POINTS, REPORTED, ROBUSTNESS, ROBUSTNESS_FACTORS, fidelity, leave_one_out, perturbed, robustness

__all__ = ["CALIBRATION_CASES", "SPEEDS", "TEMPS", "TORQUES", "run_campaign"]

SPEEDS = (400.0, 800.0, 1200.0)
TORQUES = (20.0, 60.0, 100.0)
TEMPS = (40.0, 60.0, 80.0)
CALIBRATION_CASES = ((1200.0, 20.0), (800.0, 20.0))  # two of paper b's six: the light-load ones


Cases = Callable[[list[tuple[Any, ...]]], list[tuple[float, float]]]


def _case(config: GearboxConfig, speed: float, torque: float, oil: float, seconds: float) -> tuple[float, float]:
    """Mean RMS and SD of one simulated run through the analyze path (a task of its own: the log
    lives in a temporary folder of the process that runs it)."""
    from .analyze import analyze_log, source_options
    from .simulate import rig_run_spec, simulate_to_log
    from .summary import frames_table

    with tempfile.TemporaryDirectory(prefix="gearwatch-case-") as tmp:
        log = Path(tmp) / f"case-{speed:g}-{torque:g}-{oil:g}.mcap"
        spec = rig_run_spec(config, speed_rpm=speed, torque_nm=torque, oil_temp_c=(oil, oil), duration_s=seconds)
        simulate_to_log(config, spec, log, model="twin")
        a = analyze_log(log, config, options=source_options(config), keep_spectra=False)
    df = frames_table([a])
    ch = config.sensors_of("accelerometer")[0].name
    d = df[df["time_s"] >= 1.0] if (df["time_s"] >= 1.0).any() else df
    return float(d[f"{ch}.rms"].mean()), float(d[f"{ch}.sd"].mean())


def _grid_rises(stats: Iterator[tuple[float, float]]) -> dict[tuple[float, float], tuple[np.ndarray, np.ndarray]]:
    """The next E_t grid's (RMS, SD) rises in % of each reported case, from its (cold, hot) runs."""
    runs = {(i, key): (next(stats), next(stats)) for i in range(GRID_POINTS) for key in REPORTED}

    def rises(key: tuple[float, float], m: int) -> np.ndarray:  # m: 0 the RMS, 1 the SD
        return np.array([100 * (runs[i, key][1][m] / runs[i, key][0][m] - 1.0) for i in range(GRID_POINTS)])

    return {key: (rises(key, 0), rises(key, 1)) for key in REPORTED}


def _with_e_t(config: GearboxConfig, e_t: float) -> GearboxConfig:
    return dataclasses.replace(config, thermal=config.thermal.with_values(e_t=e_t))


def run_campaign(
    config: GearboxConfig,
    *,
    seconds: float = 4.0,
    progress: Callable[[str], None] | None = None,
    run_cases: Cases | None = None,
    measure_fidelity: bool = True,
    measure_robustness: bool = False,
) -> dict[str, Any]:
    """The campaign (module docstring): the calibrated path, every case's RMS and SD, the six
    reported cases' rises beside paper b's with the differences in percentage points, and the
    400 rpm rises the paper does not report; with `measure_fidelity`, the measures of
    :mod:`monitor.offline.fidelity` (the six reported cases run again at each of its E_t values), and
    with `measure_robustness` its robustness measure (that grid again per parameter change).
    `run_cases` maps :func:`_case` over argument tuples,
    in order (``twin campaign --workers``: a Dask cluster's); by default they run here in turn."""
    from scipy.optimize import minimize_scalar

    say = progress or (lambda _m: None)

    def in_turn(calls: list[tuple[Any, ...]]) -> list[tuple[float, float]]:
        out = []
        for i, c in enumerate(calls):
            if len(calls) > 100 and i % 100 == 0:
                say(f"run {i + 1} of {len(calls)}")
            out.append(_case(*c))
        return out

    cases: Cases = run_cases or in_turn
    ends = (TEMPS[0], TEMPS[-1])

    def cost(log_e_t: float) -> float:
        cfg = _with_e_t(config, math.exp(log_e_t))
        say(f"calibrating: E_t = {math.exp(log_e_t):.4g}")
        got = iter(cases([(cfg, sp, tq, t, seconds) for sp, tq in CALIBRATION_CASES for t in ends]))
        rms = {key: (next(got)[0], next(got)[0]) for key in CALIBRATION_CASES}  # (cold, hot), the calls' order
        return sum((hot / cold - 1.0 - PAPER_B_RMS_RISE[key]) ** 2 for key, (cold, hot) in rms.items())

    lo, hi, _ = THERMAL_RANGES["e_t"]
    res = minimize_scalar(cost, bounds=(math.log(lo), math.log(hi)), method="bounded", options={"xatol": 0.03})
    e_t = float(min(max(math.exp(res.x), lo), hi))
    cfg = _with_e_t(config, e_t)
    say(f"the {len(SPEEDS) * len(TORQUES) * len(TEMPS)} cases")
    ratio = config.geometry.ratio if config.geometry is not None else math.nan  # z2 / z1
    grid = [(sp, tq) for sp in SPEEDS for tq in TORQUES]
    calls = [(cfg, sp, tq, t, seconds) for sp, tq in grid for t in TEMPS]
    grid_e_t = np.geomspace(lo, hi, GRID_POINTS)
    changes = list(itertools.product(ROBUSTNESS, ROBUSTNESS_FACTORS)) if measure_robustness else []
    if measure_fidelity or changes:  # the reported cases across E_t's range, for the leave-one-out
        say(f"and the six reported cases at {GRID_POINTS} values of E_t" + (f", as configured and with {len(changes)} "
            "parameter changes" if changes else ""))  # fmt: skip
        for base in [config, *(perturbed(config, name, f) for name, f in changes)]:
            calls += [(_with_e_t(base, float(e)), sp, tq, t, seconds) for e in grid_e_t for sp, tq in REPORTED for t in ends]
    results = cases(calls)
    stats = iter(results[: len(grid) * len(TEMPS)])
    table = []
    for sp, tq in grid:
        by_temp = {t: next(stats) for t in TEMPS}
        row: dict[str, float] = {"speed_rpm": sp, "torque_nm": tq}
        row |= {f"rms_{t:g}c": by_temp[t][0] for t in TEMPS} | {f"sd_{t:g}c": by_temp[t][1] for t in TEMPS}
        table.append(row)
    reported, predicted = [], []
    for row in table:
        key = (row["speed_rpm"], row["torque_nm"])
        rms_rise = row[f"rms_{TEMPS[-1]:g}c"] / row[f"rms_{TEMPS[0]:g}c"] - 1.0
        sd_rise = row[f"sd_{TEMPS[-1]:g}c"] / row[f"sd_{TEMPS[0]:g}c"] - 1.0
        # the cases' torque is the pinion's (paper b's, and rig_run_spec's): both shafts named
        entry = {"speed_rpm": key[0], "torque_nm": key[1], "pinion_torque_nm": key[1], "gear_torque_nm": key[1] * ratio,
                 "rms_rise_pct": 100 * rms_rise, "sd_rise_pct": 100 * sd_rise}  # fmt: skip
        if key in PAPER_B_RMS_RISE:
            p_rms, p_sd = 100 * PAPER_B_RMS_RISE[key], 100 * PAPER_B_SD_RISE[key]
            entry |= {"paper_rms_rise_pct": p_rms, "paper_sd_rise_pct": p_sd, "rms_diff_pp": 100 * rms_rise - p_rms,
                      "sd_diff_pp": 100 * sd_rise - p_sd, "calibration_case": key in CALIBRATION_CASES}  # fmt: skip
            reported.append(entry)
        else:
            predicted.append(entry)
    held_out = [r for r in reported if not r["calibration_case"]]
    worst = max((max(abs(r["rms_diff_pp"]), abs(r["sd_diff_pp"])) for r in held_out), default=math.nan)
    extra: dict[str, Any] = {}
    if measure_fidelity or changes:
        on_grid = iter(results[len(grid) * len(TEMPS) :])
        rises = _grid_rises(on_grid)
        extra["fidelity"] = fidelity(reported, predicted, grid_e_t, rises, e_t)
        if changes:
            moved = {change: leave_one_out(grid_e_t, _grid_rises(on_grid)) for change in changes}
            extra["fidelity"]["robustness"] = robustness(extra["fidelity"]["leave_one_out"], moved, config)
    return {
        "gearbox": config.id,
        "calibrated_on": [{"speed_rpm": sp, "torque_nm": tq} for sp, tq in CALIBRATION_CASES],
        "thermal_path": dataclasses.asdict(ThermalPath(**{**dataclasses.asdict(config.thermal), "e_t": e_t})),
        "seconds_per_case": seconds,
        "reported": reported,
        "not_reported": predicted,
        "held_out_worst_diff_pp": worst,
        "cases": table,
        **extra,
    }
