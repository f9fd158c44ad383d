"""Which of paper a's findings each parameter the paper does not give moves (the twin issue's
sensitivity table): one parameter at a time from the config's values to each end of its range.

Paper a (§4.2-4.3) reports, for its helicopter first stage at 5000 rpm / 300 N*m: the dynamic mesh
force's largest line at 5x the mesh frequency, no tooth separation, the z displacement (its printed
line of action's cos a cos b component: the tangential one) the largest, a Kv curve over 0-5000 rpm
with several peaks and valleys, and larger force fluctuations in a run-up than at steady speed. It
gives no masses, inertias, bearing stiffness or flank modifications; :data:`RANGES` holds the
physical range of each for such a stage, with its source.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from .dynamics import DynamicsSpec
from .geometry import GearDrawing

__all__ = ["RANGES", "findings", "markdown", "sensitivity_table"]

# parameter -> (low, high, where the range comes from)
RANGES: dict[str, tuple[float, float, str]] = {
    "pinion_mass_kg": (0.5, 3.0, "hollow pinion body alone .. solid pinion with its shaft share (solid disc at r_m: 0.95 kg)"),
    "pinion_inertia_kg_m2": (2e-4, 1e-3, "radius of gyration 20-45 mm on those masses"),
    "gear_mass_kg": (2.0, 10.0, "webbed blank .. solid disc at r_m (10.1 kg)"),
    "gear_inertia_kg_m2": (1e-2, 5e-2, "0.5 m r^2 of those masses at r_m = 104 mm"),
    "bearing_stiffness_n_m": (1e8, 1e9, "rolling-element bearings (research notes section 3.1)"),
    "tip_relief_um": (0.0, 20.0, "unmodified .. about the deflection under 300 N*m (12 um) and more"),
    "lead_crowning_um": (0.0, 20.0, "unmodified .. typical aerospace crowning"),
    "effective_face_width_mm": (32.3, 38.0, "ISO 10300-1's 0.85 b without a known pattern .. a full-load pattern over b"),
}
_GEOMETRY = ("tip_relief_um", "lead_crowning_um", "effective_face_width_mm")
# the values a designer takes without paper a's drawing, together: ISO 10300-1's effective face
# width with no loaded pattern known, and typical aerospace lead crowning
REALISTIC: dict[str, float] = {"effective_face_width_mm": 32.3, "lead_crowning_um": 20.0}


def findings(
    drawing: GearDrawing,
    dynamics: DynamicsSpec,
    *,
    gear_torque_nm: float = 300.0,
    speed_rpm: float = 5000.0,
    sweep_points: int = 60,
) -> dict[str, Any]:
    """Paper a's findings for one parameter set: the largest force harmonic, tooth separation,
    whether z (tangential) is the largest displacement of both bodies, the number of Kv peaks over
    0-`speed_rpm` that a mode x harmonic crossing explains beside the rule's chance level, and the
    run-up's fluctuation about its running mean over the steady state's about its mean (the largest,
    at its speed, and the median over the run-up's speed bins)."""
    from .studies import loaded_pair, response_study, runup_study, speeds_rpm, sweep_study

    model = loaded_pair(drawing, dynamics, gear_torque_nm=gear_torque_nm, te_um=0.0)
    st = response_study(model, speed_rpm=speed_rpm, periods=16)
    amp = st.report["displacement_amplitude_um"]
    z_largest = all(a["paper_a_z"] >= max(a["paper_a_x"], a["paper_a_y"]) for a in amp.values())
    sw = sweep_study(model, speeds_rpm=speeds_rpm(50.0, speed_rpm, sweep_points))
    ru = runup_study(model, from_rpm=0.0, to_rpm=speed_rpm, duration_s=0.5)
    steady_sd = st.report["mesh_force_sd_n"]
    largest = ru.report["largest_fluctuation"]
    md = model.linear.modes()
    energy = model.linear.mesh_energy_fractions(md)
    return {
        "largest_harmonic": st.report["mesh_force_largest_harmonic"],
        "tooth_separation": st.report["tooth_separation"] or ru.report["tooth_separation"],
        "z_largest": z_largest,
        "kv_peaks_explained": sw["explained_against_chance"]["peaks_explained"],
        "kv_peaks": sw["explained_against_chance"]["peaks_found"],
        "kv_chance": sw["explained_against_chance"]["chance_explained_fraction"],
        "kv_p_value": sw["explained_against_chance"]["p_value"],
        # the run-up's fluctuation about its running mean over the steady state's about its mean
        "runup_largest_over_steady": largest["sd_n"] / steady_sd if largest else float("nan"),
        "runup_largest_at_rpm": largest["speed_rpm"] if largest else float("nan"),
        "runup_median_over_steady": ru.report["median_fluctuation_sd_n"] / steady_sd if largest else float("nan"),
        "mesh_mode_hz": float(md.frequency_hz[int(np.argmax(energy))]),
    }


def sensitivity_table(
    drawing: GearDrawing, dynamics: DynamicsSpec, *, progress: Callable[[str], None] | None = None, **kwargs: Any
) -> list[dict[str, Any]]:
    """The findings at the config's values (``parameter`` "base") and with each parameter of
    :data:`RANGES` at the low and the high end of its range, the others at the config's values; last,
    the :data:`REALISTIC` defaults together."""
    rows = [{"parameter": "base", "value": None, **findings(drawing, dynamics, **kwargs)}]
    for name, (lo, hi, _) in RANGES.items():
        for value in (lo, hi):
            if progress is not None:
                progress(f"{name} = {value:g}")
            rows.append({"parameter": name, "value": value, **findings(*_changed(drawing, dynamics, {name: value}), **kwargs)})
    if progress is not None:
        progress("the realistic defaults together")
    label = ", ".join(f"{k} {v:g}" for k, v in REALISTIC.items())
    rows.append(
        {"parameter": "realistic defaults", "value": label, **findings(*_changed(drawing, dynamics, REALISTIC), **kwargs)}
    )
    return rows


def _changed(drawing: GearDrawing, dynamics: DynamicsSpec, change: dict[str, float]) -> tuple[GearDrawing, DynamicsSpec]:
    """The drawing and the dynamics with `change` applied, each parameter to the one that holds it."""
    geometry: dict[str, Any] = {k: v for k, v in change.items() if k in _GEOMETRY}
    spec: dict[str, Any] = {k: v for k, v in change.items() if k not in _GEOMETRY}
    return dataclasses.replace(drawing, **geometry), dataclasses.replace(dynamics, **spec)


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table as Markdown, a row per parameter setting."""
    head = (
        "| parameter | value | largest force line | z largest | separation | Kv peaks explained / found "
        "| chance level (p) | run-up / steady fluctuation: largest (at rpm), median | mesh mode (Hz) |"
    )
    lines = [head, "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        value = "config" if r["value"] is None else r["value"] if isinstance(r["value"], str) else f"{r['value']:g}"
        lines.append(
            f"| {r['parameter']} | {value} | {r['largest_harmonic']}x | {'yes' if r['z_largest'] else 'no'} | "
            f"{'yes' if r['tooth_separation'] else 'no'} | {r['kv_peaks_explained']} / {r['kv_peaks']} | "
            f"{100 * r['kv_chance']:.0f} % ({r['kv_p_value']:.2f}) | "
            f"{r['runup_largest_over_steady']:.2f} ({r['runup_largest_at_rpm']:.0f}), {r['runup_median_over_steady']:.2f} | "
            f"{r['mesh_mode_hz']:.0f} |"
        )
    return "\n".join(lines) + "\n"
