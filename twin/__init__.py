"""The digital twin of a spiral bevel gear pair (for now: the rig signal model)."""

from .geometry import BevelGeometry, example_scuffing_rig, line_of_action
from .rig import PAPER_B_RMS_RISE, PAPER_B_SD_RISE, RigRun, RigRunSpec, paper_b_rms_rise, simulate_rig_signal

__all__ = [
    "PAPER_B_RMS_RISE",
    "PAPER_B_SD_RISE",
    "BevelGeometry",
    "RigRun",
    "RigRunSpec",
    "example_scuffing_rig",
    "line_of_action",
    "paper_b_rms_rise",
    "simulate_rig_signal",
]
