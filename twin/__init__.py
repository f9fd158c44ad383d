"""The digital twin of a spiral bevel gear pair: geometry, ISO mesh stiffness, thermal stiffness,
the 8-DOF dynamics, paper c's nonlinear model and the rig simulator.

Names are imported on first use (PEP 562), so the spec types (``twin.geometry``, ``twin.material``,
``twin.dynamics``) load without scipy or the compiled kernels.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names as type checkers and IDEs should see them
    from .dynamics import DynamicsSpec, EightDof, eight_dof
    from .errors import TwinError
    from .geometry import BevelGeometry, GearDrawing, example_scuffing_rig, line_of_action
    from .material import GearMaterial
    from .rig import PAPER_B_RMS_RISE, PAPER_B_SD_RISE, RigRun, RigRunSpec, paper_b_rms_rise, simulate_rig_signal

_WHERE = {
    "DynamicsSpec": "dynamics",
    "EightDof": "dynamics",
    "eight_dof": "dynamics",
    "TwinError": "errors",
    "BevelGeometry": "geometry",
    "GearDrawing": "geometry",
    "example_scuffing_rig": "geometry",
    "line_of_action": "geometry",
    "GearMaterial": "material",
    "PAPER_B_RMS_RISE": "rig",
    "PAPER_B_SD_RISE": "rig",
    "RigRun": "rig",
    "RigRunSpec": "rig",
    "paper_b_rms_rise": "rig",
    "simulate_rig_signal": "rig",
}
__all__ = [
    "PAPER_B_RMS_RISE",
    "PAPER_B_SD_RISE",
    "BevelGeometry",
    "DynamicsSpec",
    "EightDof",
    "GearDrawing",
    "GearMaterial",
    "RigRun",
    "RigRunSpec",
    "TwinError",
    "eight_dof",
    "example_scuffing_rig",
    "line_of_action",
    "paper_b_rms_rise",
    "simulate_rig_signal",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'twin' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"twin.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
