"""``gearwatch twin validate``: how far to trust the Kalman twin on a gearbox, against a truth it does
not share (twin.validation: the loaded tooth contact, perturbed bearings and housing, a drifting
sensor, real-rig scatter), each case written as a rig log and analyzed as any log is.

First, as on a real rig, the twin is calibrated (``twin calibrate``'s fit: the thermal path, each
indicator's offset and noise) on two healthy runs of the truth as configured, at two torques and
other noise draws. Then per case: the true stiffness deviation d_true (the truth's mesh stiffness
factor over what the calibrated thermal path predicts at the true body temperature) against the
filter's estimate and its 2 sigma, the 2 sigma
coverage and the mean NEES of d over the frames after the first :data:`BURN_IN` (the state's
error squared over its variance: 1 when the stated uncertainty is right), the mean NIS against its
95 % chi-square band (twin.kalman), the frames flagged inconsistent, and pass or fail:

* a ``fit`` case (the twin's model is meant to explain it) passes when the final estimate is within
  2 sigma of d_true and the mean NIS inside its band;
* a ``structural`` case (bearings, the housing's path: no state of the twin's) passes when it is
  flagged as a model mismatch (``twin.model_mismatch``: the sliding NIS above its 99.9 % quantile) within
  :data:`FLAG_WITHIN` windows and no stiffness the twin tells is more than 2 sigma from d_true --
  read as stiffness it is not. (The twin tells no stiffness while it is mismatched, nor before its
  first consistency judgement.)
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..config import GearboxConfig

__all__ = ["BURN_IN", "FLAG_WITHIN", "twin_sensors_missing", "validate_twin"]

BURN_IN = 10  # frames the filter takes from its prior before coverage and NEES count
FLAG_WITHIN = 30  # windows within which a structural change must be flagged


def twin_sensors_missing(config: GearboxConfig) -> list[str]:
    """What the Kalman twin needs of a config's sensors and it lacks: an accelerometer, a speed (or a
    tachometer), a torque and an oil temperature (a temperature sensor not on the tooth body)."""
    from ..core.frames import is_body_temperature

    oil = [s for s in config.sensors_of("temperature") if not is_body_temperature(s)]
    need = {"accelerometer": config.sensors_of("accelerometer"), "speed": config.sensors_of("speed") + config.sensors_of("tach"),
            "torque": config.sensors_of("torque"), "oil temperature": oil}  # fmt: skip
    return [name for name, got in need.items() if not got]


def _case_result(case: Any, truth: Any, table: Any, twin: dict[str, Any], path: Any) -> dict[str, Any]:
    from .simulate import RUN_EPOCH_NS

    if "twin.stiffness_dev_rel" not in table:
        raise ValueError(f"the twin did not run on case {case.name}: {twin.get('why') or 'no twin columns in its frames'}")

    d = table["twin.stiffness_dev_rel"].to_numpy(dtype=np.float64)
    sd = table["twin.stiffness_dev_sd"].to_numpy(dtype=np.float64)
    gated = table["twin.gated"].to_numpy(dtype=np.float64) == 1.0
    mismatch = table["twin.model_mismatch"].to_numpy(dtype=np.float64) == 1.0
    told = np.isfinite(d) & np.isfinite(sd) & (sd > 0)  # the frames whose stiffness the twin tells
    centre_s = ((table["start_ns"].to_numpy() + table["end_ns"].to_numpy()) / 2 - RUN_EPOCH_NS) / 1e9
    d_true = truth.dev_at(centre_s, path)
    idx = np.flatnonzero(told)
    flagged = np.flatnonzero(mismatch)
    c = twin.get("consistency", {})
    out: dict[str, Any] = {
        "case": case.name, "what": case.what, "kind": case.kind, "frames": len(table), "frames_told": int(told.sum()),
        "gated": int(np.count_nonzero(gated)), "frames_flagged": len(flagged),
        "first_flag_window": int(table["window"].iloc[flagged[0]]) if len(flagged) else None,
        "nis_mean": c.get("nis_mean"), "nis_band": c.get("band"), "bias_final": twin.get("bias_final"),
        "d_true_final": float(d_true[-1]),
    }  # fmt: skip
    why: list[str] = []
    if len(idx) > BURN_IN:
        err = (d - d_true)[idx] / sd[idx]
        after = err[BURN_IN:]
        last = idx[-1]
        out |= {
            "d_true_final": float(d_true[last]),
            "d_final": float(d[last]),
            "d_sd_final": float(sd[last]),
            "error_sigma_final": float(err[-1]),
            "error_sigma_max": float(np.max(np.abs(after))),
            "coverage_2sigma": float(np.mean(np.abs(after) <= 2.0)),
            "nees_mean": float(np.mean(after**2)),
        }
    if case.kind == "fit":
        nis = c.get("nis_mean")
        if "d_final" not in out:
            why.append(f"the stiffness was told in {len(idx)} frames")
        elif abs(out["error_sigma_final"]) > 2.0:
            why.append(f"the final estimate is {out['error_sigma_final']:+.1f} sigma off")
        if nis is None or not c["band"][0] <= nis <= c["band"][1]:
            why.append("no NIS (every frame gated)" if nis is None else f"mean NIS {nis:.2f} outside its band")
    else:
        if out["first_flag_window"] is None or out["first_flag_window"] > FLAG_WITHIN:
            why.append(f"not flagged within {FLAG_WITHIN} windows")
        if out.get("error_sigma_max", 0.0) > 2.0:
            why.append(f"read as stiffness up to {out['error_sigma_max']:.1f} sigma")
    return out | {"pass": not why, "why": "; ".join(why)}


def _calibrated(
    config: GearboxConfig, spec: Any, tmp: Path, progress: Callable[[str], None] | None
) -> tuple[GearboxConfig, dict[str, Any]]:
    """`config` with the thermal path and measurement model `twin calibrate` fits to two healthy runs
    of the truth as configured (the run's torque and another test torque, other noise draws)."""
    from twin.validation import TruthCase, truth_run

    from .analyze import analyze_log, source_options
    from .calibration import calibrate_twin
    from .simulate import write_run

    drawing, material, operating, dynamics = config.twin_parts()
    tests = [operating.pinion_torque_nm(t, drawing.ratio) for t in operating.test_torques_nm]
    others = [t for t in tests if abs(t - spec.torque_nm) > 1e-9]
    second = max(others, key=lambda t: abs(t - spec.torque_nm)) if others else 0.5 * spec.torque_nm
    accels = config.sensors_of("accelerometer")
    chain = accels[0].chain() if accels else None
    healthy = TruthCase("healthy", "the truth as configured")
    analyses = []
    for k, torque in enumerate((spec.torque_nm, second)):
        if progress is not None:
            progress(f"calibrating on a healthy run at {torque:g} N·m")
        s = dataclasses.replace(spec, torque_nm=torque, seed=spec.seed + 1000 + k)
        truth = truth_run(
            drawing, dynamics, config.thermal, s, healthy, chain=chain, expansion_per_k=material.thermal_expansion_per_k
        )
        log = write_run(truth.run, config, tmp / f"healthy-{k}.mcap")
        analyses.append(analyze_log(str(log), config, options=source_options(config), keep_spectra=False))
    cal = calibrate_twin(config, analyses)
    if isinstance(cal, str):
        raise ValueError(f"the twin cannot be calibrated on {config.id}: {cal}")
    settings = dataclasses.replace(config.filter, offsets=cal.offsets, noise_by_indicator=cal.noise)
    doc = {"torques_nm": [spec.torque_nm, second], **cal.to_dict()}
    return dataclasses.replace(config, thermal=cal.path, filter=settings), doc


def validate_twin(
    config: GearboxConfig,
    *,
    speed_rpm: float | None = None,
    torque_nm: float | None = None,
    oil_temp_c: tuple[float, float] | None = None,
    duration_s: float = 40.0,
    cases: list[str] | None = None,
    seed: int = 0,
    calibrate: bool = True,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the harness of the module docstring on `config` at one operating point (default: the
    rated speed, the middle test torque or half the rated one, the oil over the config's test
    temperatures or 40 -> 80 degC); `cases` by name (default all of
    :func:`twin.validation.default_cases`); `calibrate` False runs the config's twin as it is. The
    result is JSON-ready."""
    from twin.validation import SCATTER_LOG_SD, default_cases, truth_run

    from ..core.twin_run import surface_grid
    from .analyze import run_analysis
    from .simulate import rig_run_spec, write_run

    drawing, material, operating, dynamics = config.twin_parts()
    lacks = twin_sensors_missing(config)
    if lacks:
        raise ValueError(f"{config.id} cannot run the Kalman twin: its config maps no {', no '.join(lacks)} sensor "
                         "(the twin takes every window's pinion speed and torque, the oil temperature and an "
                         "accelerometer's lines)")  # fmt: skip
    window_s, hop_s = config.analysis.window_s, config.analysis.window_s * (1.0 - config.analysis.overlap)
    need = config.filter.nis_window + BURN_IN + 1  # the first judgement, then the frames coverage counts
    windows = max(math.floor((duration_s - window_s) / hop_s + 1e-9) + 1, 0)
    if windows < need:
        raise ValueError(f"{duration_s:g} s per case gives {windows} windows; the "
                         f"harness needs at least {need} (the NIS window of {config.filter.nis_window}, then "
                         f"{BURN_IN + 1} to judge): --duration-s {window_s + (need - 1) * hop_s:g} or more")  # fmt: skip
    tests = sorted(operating.test_torques_nm)
    middle = tests[len(tests) // 2] if tests else 0.5 * operating.rated_torque_nm
    speed = speed_rpm if speed_rpm is not None else operating.rated_speed_rpm
    torque = torque_nm if torque_nm is not None else operating.pinion_torque_nm(middle, drawing.ratio)
    grid = surface_grid(operating, drawing.ratio)
    for what, value, nodes, unit in (("speed", speed, grid.speeds_rpm, "rpm"), ("torque", torque, grid.torques_nm, "N·m")):
        if not nodes[0] <= value <= nodes[-1]:
            raise ValueError(f"the pinion {what} {value:g} {unit} is outside the twin's response surface for {config.id}, "
                             f"{nodes[0]:g}-{nodes[-1]:g} {unit} (from its [operating] ranges): the surface clamps a "
                             "point beyond it, so the twin would be validated at another point")  # fmt: skip
    temps = sorted(operating.test_oil_temps_c)
    oil = oil_temp_c if oil_temp_c is not None else ((temps[0], temps[-1]) if len(temps) >= 2 else (40.0, 80.0))
    known = default_cases(config.thermal)
    chosen = known if not cases else [c for c in known if c.name in cases]
    unknown = sorted(set(cases or []) - {c.name for c in known})
    if unknown:
        raise ValueError(f"no validation case {', '.join(map(repr, unknown))} (known: {', '.join(c.name for c in known)})")
    spec = rig_run_spec(config, speed_rpm=speed, torque_nm=torque, oil_temp_c=oil, duration_s=duration_s, seed=seed)
    accels = config.sensors_of("accelerometer")
    chain = accels[0].chain() if accels else None
    results = []
    with tempfile.TemporaryDirectory(prefix="gearwatch-validate-") as name:
        tmp = Path(name)
        twin_config, calibration = _calibrated(config, spec, tmp, progress) if calibrate else (config, None)
        quiet = dataclasses.replace(twin_config, alarms={})
        for case in chosen:
            if progress is not None:
                progress(f"{case.name}: {case.what}")
            truth = truth_run(drawing, dynamics, config.thermal, spec, case, chain=chain,
                              expansion_per_k=material.thermal_expansion_per_k)  # fmt: skip
            log = write_run(truth.run, config, tmp / f"{case.name}.mcap")
            res = run_analysis([str(log)], quiet, tmp / case.name, progress=False, report=False)
            twin = res.summary.get("twin", {})
            results.append(_case_result(case, truth, res.table, twin if isinstance(twin, dict) else {}, twin_config.thermal))
    point = {"pinion_speed_rpm": speed, "pinion_torque_nm": torque, "oil_temp_c": list(oil), "duration_s": duration_s}
    return {
        "gearbox": config.id,
        "operating_point": point,
        "truth": "loaded tooth contact (twin.contact), perturbed per case (twin.validation)",
        "scatter_log_sd": SCATTER_LOG_SD,
        "seed": seed,
        "calibration": calibration,
        "burn_in_frames": BURN_IN,
        "cases": results,
        "passed": sum(bool(r["pass"]) for r in results),
        "failed": [r["case"] for r in results if not r["pass"]],
    }
