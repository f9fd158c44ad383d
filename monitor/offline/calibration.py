"""``twin calibrate``'s fit on analyzed healthy runs, for the command and for ``twin validate``
(which calibrates on healthy truth runs first): the thermal path and the twin's measurement model."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from ..config import GearboxConfig

if TYPE_CHECKING:
    from twin.calibrate import Calibration

    from .summary import LogAnalysis

__all__ = ["calibrate_twin"]


def calibrate_twin(config: GearboxConfig, analyses: list[LogAnalysis], *, progress: bool = False) -> Calibration | str:
    """The thermal path, each indicator's offset and the matched noise fitted to the frames of
    `analyses` (twin.calibrate: calibrate_thermal_path, then matched_noise on the same frames, log by
    log), or why the twin cannot be calibrated on them."""
    from twin.calibrate import calibrate_thermal_path, matched_noise

    from ..core.twin_run import twin_frames
    from .summary import frames_table

    table = frames_table(analyses)
    tf = twin_frames(config, table, progress=progress)
    if isinstance(tf, str):
        return tf
    kw = {"speed_rpm": tf.speed_rpm, "pinion_torque_nm": tf.torque_nm, "body_temp_c": tf.body_temp_c,
          "measured": tf.measured, "expansion_per_k": tf.material.thermal_expansion_per_k}  # fmt: skip
    g = tf.drawing.bevel_geometry()
    cal = calibrate_thermal_path(tf.surface, g, start=config.thermal, indicators=config.filter.indicators, **kw)
    # the filter's noise from the fit's residuals, matched to its own innovations on these runs
    noise = matched_noise(tf.surface, g, cal, end_ns=table["end_ns"].to_numpy(), groups=table["log"].to_numpy(), **kw)
    return dataclasses.replace(cal, noise=noise)
