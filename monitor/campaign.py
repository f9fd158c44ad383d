"""Paper b's test campaign on the twin: 400/800/1200 rpm x 20/60/100 N*m x 40/60/80 degC oil through
the rig simulator and the same analyze path as a real log, the thermal path calibrated on at most
two of the six cases paper b reports, the 40 -> 80 degC rises of all of them beside the paper's.

Each case is a ``seconds``-long run at constant oil temperature, simulated by the twin on its loaded
tooth contact (``model="contact"``, :mod:`twin.rig_twin`: the mesh whose engagement excites the mesh
mode, where the oil film's damping acts -- `twin thermal`'s mesh), written as MCAP
(:func:`monitor.simulate.simulate_to_log`) and analyzed (:func:`monitor.offline.analyze_log`); its
RMS and SD are the means over its windows after the first second (the body's settling).

The calibration fits two of the thermal path's parameters, E_t and the oil film's share of the mesh
damping (:data:`twin.thermal.THERMAL_RANGES`), to the RMS and SD rises of the calibration cases
(:func:`twin.studies.thermal_cases_fit`: the sum of the four squared differences, a grid refined by
Nelder-Mead) on the twin's steady states at those cases -- the simulator's twin, mesh and thermal
path without the runout and the sensor noise, whose simulated logs analyze to the same rises within
0.1 point (the calibration cases' differences in the output are the analyzed logs'). The set-up
temperature keeps the config's value.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from twin.rig import PAPER_B_RMS_RISE, PAPER_B_SD_RISE

from .config import GearboxConfig

__all__ = ["CALIBRATION_CASES", "SPEEDS", "TEMPS", "TORQUES", "run_campaign"]

SPEEDS = (400.0, 800.0, 1200.0)
TORQUES = (20.0, 60.0, 100.0)
TEMPS = (40.0, 60.0, 80.0)
CALIBRATION_CASES = ((1200.0, 20.0), (800.0, 20.0))  # two of paper b's six: the light-load ones
MODEL = "contact"  # the rig simulator's twin on its loaded tooth contact (module docstring)
FITTED = ("e_t", "film_damping_share")


Cases = Callable[[list[tuple[Any, ...]]], list[tuple[float, float]]]


def _case(config: GearboxConfig, speed: float, torque: float, oil: float, seconds: float) -> tuple[float, float]:
    """Mean RMS and SD of one simulated run through the analyze path (a task of its own: the log
    lives in a temporary folder of the process that runs it)."""
    from .offline import analyze_log, source_options
    from .simulate import rig_run_spec, simulate_to_log
    from .summary import frames_table

    with tempfile.TemporaryDirectory(prefix="gearwatch-case-") as tmp:
        log = Path(tmp) / f"case-{speed:g}-{torque:g}-{oil:g}.mcap"
        spec = rig_run_spec(config, speed_rpm=speed, torque_nm=torque, oil_temp_c=(oil, oil), duration_s=seconds)
        simulate_to_log(config, spec, log, model=MODEL)
        a = analyze_log(log, config, options=source_options(config), keep_spectra=False)
    df = frames_table([a])
    ch = config.sensors_of("accelerometer")[0].name
    d = df[df["time_s"] >= 1.0] if (df["time_s"] >= 1.0).any() else df
    return float(d[f"{ch}.rms"].mean()), float(d[f"{ch}.sd"].mean())


def run_campaign(
    config: GearboxConfig,
    *,
    seconds: float = 4.0,
    progress: Callable[[str], None] | None = None,
    run_cases: Cases | None = None,
) -> dict[str, Any]:
    """The campaign (module docstring): the calibrated path, every case's RMS and SD, the six
    reported cases' rises beside paper b's with the differences in percentage points, and the
    400 rpm rises the paper does not report. `run_cases` maps :func:`_case` over argument tuples,
    in order (``twin campaign --workers``: a Dask cluster's); by default they run here in turn."""
    from twin.studies import thermal_cases_fit

    say = progress or (lambda _m: None)
    cases: Cases = run_cases or (lambda calls: [_case(*c) for c in calls])
    drawing, material, _, dynamics = config.twin_parts()
    say(f"calibrating {' and '.join(FITTED)} on the twin's steady states at {len(CALIBRATION_CASES)} cases")
    path = thermal_cases_fit(drawing, dynamics, targets={k: (PAPER_B_RMS_RISE[k], PAPER_B_SD_RISE[k]) for k in CALIBRATION_CASES},
                             oil_temps_c=(TEMPS[0], TEMPS[-1]), path=config.thermal,
                             expansion_per_k=material.thermal_expansion_per_k)  # fmt: skip
    cfg = dataclasses.replace(config, thermal=path)
    say(f"the {len(SPEEDS) * len(TORQUES) * len(TEMPS)} cases")
    grid = [(sp, tq) for sp in SPEEDS for tq in TORQUES]
    stats = iter(cases([(cfg, sp, tq, t, seconds) for sp, tq in grid for t in TEMPS]))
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
        entry = {"speed_rpm": key[0], "torque_nm": key[1], "rms_rise_pct": 100 * rms_rise, "sd_rise_pct": 100 * sd_rise}
        if key in PAPER_B_RMS_RISE:
            p_rms, p_sd = 100 * PAPER_B_RMS_RISE[key], 100 * PAPER_B_SD_RISE[key]
            entry |= {"paper_rms_rise_pct": p_rms, "paper_sd_rise_pct": p_sd, "rms_diff_pp": 100 * rms_rise - p_rms,
                      "sd_diff_pp": 100 * sd_rise - p_sd, "calibration_case": key in CALIBRATION_CASES}  # fmt: skip
            reported.append(entry)
        else:
            predicted.append(entry)
    held_out = [r for r in reported if not r["calibration_case"]]
    worst = max((max(abs(r["rms_diff_pp"]), abs(r["sd_diff_pp"])) for r in held_out), default=math.nan)
    return {
        "gearbox": config.id,
        "calibrated_on": [{"speed_rpm": sp, "torque_nm": tq} for sp, tq in CALIBRATION_CASES],
        "fitted": list(FITTED),
        "thermal_path": dataclasses.asdict(cfg.thermal),
        "simulator": f"twin.rig_twin, {MODEL} mesh",
        "seconds_per_case": seconds,
        "reported": reported,
        "not_reported": predicted,
        "held_out_worst_diff_pp": worst,
        "within_3pp": bool(np.isfinite(worst) and worst <= 3.0),
        "cases": table,
    }
