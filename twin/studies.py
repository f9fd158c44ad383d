"""Studies of a gear pair's 8-DOF twin, as the command line and reports show them: modes with their
critical speeds, the steady response at one operating point, Kv over speed, a run-up and the
thermal rise beside paper b. Each returns plain numbers (a JSON-ready dict) and the arrays to plot.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from features.spectral import amplitude_spectrum, power_spectrum

from .dynamics import DOF_NAMES, DynamicsSpec, eight_dof
from .errors import TwinError
from .geometry import GearDrawing
from .response import GearPairModel, Response

__all__ = [
    "ResponseStudy",
    "critical_speeds_rpm",
    "iso_dynamic_factors",
    "loaded_pair",
    "meshing_shocks",
    "modes_study",
    "response_study",
    "runup_study",
    "sweep_study",
    "thermal_study",
]


def critical_speeds_rpm(
    frequency_hz: float, pinion_teeth: int, harmonics: range, speed_range_rpm: tuple[float, float]
) -> list[dict[str, float]]:
    """Pinion speeds in `speed_range_rpm` where mesh harmonic k meets a mode at `frequency_hz`:
    k z1 n / 60 = f, so n = 60 f / (k z1).

    >>> critical_speeds_rpm(1000.0, 20, range(1, 4), (0.0, 3000.0))
    [{'harmonic': 1, 'pinion_rpm': 3000.0}, {'harmonic': 2, 'pinion_rpm': 1500.0}, {'harmonic': 3, 'pinion_rpm': 1000.0}]
    """
    lo, hi = speed_range_rpm
    out = []
    for k in harmonics:
        rpm = 60.0 * frequency_hz / (k * pinion_teeth)
        if frequency_hz > 0 and lo <= rpm <= hi:
            out.append({"harmonic": k, "pinion_rpm": rpm})
    return out


def modes_study(
    drawing: GearDrawing,
    dynamics: DynamicsSpec,
    *,
    torque_nm: float,
    speed_range_rpm: tuple[float, float],
    n_harmonics: int,
    density_kg_m3: float,
) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
    """Undamped modes at the ISO 10300 stiffness under `torque_nm` on the pinion: each mode's
    frequency, mesh strain-energy share, dominant coordinate and critical speeds; the ISO 10300
    resonance speed. Returns (report, frequencies Hz, mesh energy fractions)."""
    from .stiffness import iso10300_resonance_rpm

    model, stiffness = eight_dof(drawing, dynamics, torque_nm=torque_nm)
    md = model.modes()
    energy = model.mesh_energy_fractions(md)
    mass = np.sqrt(np.diag(model.mass_matrix()))
    rows = []
    for i, f in enumerate(md.frequency_hz.tolist()):
        dominant = DOF_NAMES[int(np.argmax(np.abs(md.shapes[:, i]) * mass))]
        crit = critical_speeds_rpm(f, drawing.pinion_teeth, range(1, n_harmonics + 1), speed_range_rpm)
        rows.append(
            {
                "mode": i,
                "frequency_hz": f,
                "mesh_energy_fraction": float(energy[i]),
                "dominant_dof": dominant,
                "critical_speeds": crit,
            }
        )
    mesh_mode = int(np.argmax(energy))
    report = {
        "mesh_stiffness_n_m": model.mesh_stiffness_n_m,
        "c_gamma_n_mm_um": stiffness.c_gamma_n_mm_um,
        "torsional_two_dof_hz": model.torsional_frequency_hz,
        "mesh_mode": mesh_mode,
        "mesh_mode_hz": float(md.frequency_hz[mesh_mode]),
        "iso10300_resonance_rpm": iso10300_resonance_rpm(model.geometry, density_kg_m3=density_kg_m3),
        "modes": rows,
    }
    return report, md.frequency_hz, energy


BODY_OVER_OIL_K = 2.0  # the rig's body runs this far above the oil spray (twin.rig.RigRunSpec.body_excess_c)


def loaded_pair(
    drawing: GearDrawing,
    dynamics: DynamicsSpec,
    *,
    gear_torque_nm: float,
    te_um: float = 2.0,
    backlash_um: float = 100.0,
    slices: int = 64,
) -> GearPairModel:
    """The pair under `gear_torque_nm` on the gear with its loaded tooth contact (:mod:`twin.contact`:
    ISO 10300's single-pair stiffness c' b across `slices` slices of the face, the drawing's tip relief
    and lead crowning, extended contact), a once-per-mesh manufacturing transmission error of `te_um`
    and the backlash. The ISO load factor comes from the pinion's share (z1/z2) of the torque."""
    from .contact import ToothContact

    if not gear_torque_nm > 0:
        raise TwinError(f"the gear torque must be > 0 N*m (got {gear_torque_nm:g})")
    if te_um < 0 or backlash_um < 0:
        raise TwinError(f"the transmission error ({te_um:g} um) and backlash ({backlash_um:g} um) must be >= 0")
    linear, stiffness = eight_dof(drawing, dynamics, torque_nm=gear_torque_nm / drawing.ratio)
    contact = ToothContact.of_pair(
        linear.geometry,
        stiffness.single_stiffness_n_m,
        tip_relief_m=drawing.tip_relief_um * 1e-6,
        relief_fraction=drawing.relief_fraction,
        lead_crowning_m=drawing.lead_crowning_um * 1e-6,
        slices=slices,
    )
    return GearPairModel.with_contact(
        linear, contact, load_torque_nm=gear_torque_nm, backlash_m=backlash_um * 1e-6, te_amplitude_m=te_um * 1e-6
    )


@dataclass(frozen=True, slots=True)
class ResponseStudy:
    """A simulated motion with what the report and plot need."""

    report: dict[str, Any]
    response: Response
    housing_m_s2: np.ndarray  # housing acceleration at the response's times
    mesh_hz: float | None


def _positive(name: str, value: float) -> None:
    if not value > 0:
        raise TwinError(f"{name} must be > 0 (got {value:g})")


def response_study(model: GearPairModel, *, speed_rpm: float, periods: int = 32, steps_per_mesh: int = 64) -> ResponseStudy:
    """The steady state at `speed_rpm` (transient detected): mesh force range and harmonics, Kv, DTE,
    tooth separation and the housing acceleration RMS."""
    from features.time_domain import rms

    from .response import steady_state

    _positive("the pinion speed (rpm)", speed_rpm)
    _positive("the recorded mesh periods", periods)
    _positive("the steps per mesh period", steps_per_mesh)
    r = steady_state(model, speed_rpm=speed_rpm, record_periods=periods, steps_per_mesh=steps_per_mesh)
    a = r.housing_acceleration(model)
    mesh_hz = float(r.mesh_hz[0])
    force = r.mesh_force_n[:-1]  # whole mesh periods: the last sample repeats the first
    dt = float(r.time_s[1] - r.time_s[0])
    # a whole number of mesh periods: each line sits on a bin of the rectangular-window spectrum
    freq, mean_square = power_spectrum(force - np.mean(force), fs_hz=1.0 / dt)
    amp = np.sqrt(2.0 * mean_square)
    lines = [float(amp[np.argmin(np.abs(freq - k * mesh_hz))]) for k in range(1, 6) if k * mesh_hz < freq[-1]]
    report = {
        "speed_rpm": speed_rpm,
        "mesh_hz": mesh_hz,
        "converged": r.converged,
        "transient_mesh_periods": r.transient_periods,
        "static_mesh_force_n": model.static_mesh_force_n,
        "mesh_force_min_n": float(np.min(r.mesh_force_n)),
        "mesh_force_max_n": float(np.max(r.mesh_force_n)),
        "mesh_force_sd_n": float(np.std(force)),  # about the mean, over whole mesh periods
        "kv": float(np.max(r.mesh_force_n)) / model.static_mesh_force_n,
        "tooth_separation": bool(r.separated_steps),
        "dte_pp_um": float(np.ptp(r.dte_m)) * 1e6,
        "mesh_force_harmonics_n": lines,
        "mesh_force_largest_harmonic": 1 + int(np.argmax(lines)) if lines else None,
        "displacement_amplitude_um": displacement_amplitudes(r),
        "housing_accel_rms_m_s2": float(rms(a)),
    }
    if model.contact is not None:
        report["meshing_shocks"] = meshing_shocks(model.contact, r)
    return ResponseStudy(report, r, a, mesh_hz)


def meshing_shocks(contact: Any, r: Response, *, window: float = 0.02) -> dict[str, Any]:
    """Where in the mesh period the mesh force changes fastest (paper a §4.2: "the vibration shock
    is relatively large at the beginning and end of the meshing cycle").

    A tooth pair's zone of action is a parallelogram: in the slice at face position zeta it enters
    at mesh phase u = eps_b zeta and leaves at eps_a + eps_b zeta (mesh periods), so its contact
    starts at the toe (u = 0) and the heel (u = eps_b), and ends at the toe (eps_a) and the heel
    (eps_a + eps_b), all modulo one mesh period. The steady force, folded on the mesh phase
    u = f_mesh t (one bin per recorded step of the period), gives |dF/du|; each event gets its largest |dF/du| within
    `window` periods over the period's RMS (a smooth harmonic force reaches at most sqrt 2)."""
    bins = max(8, round(1.0 / (float(r.mesh_hz[0]) * float(r.time_s[1] - r.time_s[0]))))
    u = np.mod(np.asarray(r.mesh_hz) * r.time_s, 1.0)
    idx = np.rint(u * bins).astype(np.int64) % bins  # the record steps on the bins: round, not floor
    counts = np.bincount(idx, minlength=bins)
    if np.any(counts == 0):
        raise TwinError(f"the record does not cover all {bins} phase bins of the mesh period: record more steps")
    folded = np.bincount(idx, weights=r.mesh_force_n, minlength=bins) / counts
    jerk = (np.roll(folded, -1) - np.roll(folded, 1)) * bins / 2.0  # N per mesh period
    rms_jerk = float(np.sqrt(np.mean(jerk * jerk)))
    ea, eb = contact.profile_ratio, contact.face_ratio
    named = (("entry at the toe", 0.0), ("entry at the heel", eb), ("exit at the toe", ea), ("exit at the heel", ea + eb))
    half = max(1, round(window * bins))
    events: list[dict[str, Any]] = []
    for name, phase in named:
        centre = round((phase % 1.0) * bins)
        near = np.abs(jerk[np.arange(centre - half, centre + half + 1) % bins])
        events.append({"event": name, "phase": phase % 1.0, "jerk_ratio": float(np.max(near)) / rms_jerk if rms_jerk else 0.0})
    top = int(np.argmax(np.abs(jerk)))
    gap = [min(abs(top / bins - p % 1.0), 1.0 - abs(top / bins - p % 1.0)) for _, p in named]
    nearest = int(np.argmin(gap))
    return {
        "events": events,
        "largest_jerk_phase": top / bins,
        "largest_jerk_n_per_period": float(abs(jerk[top])),
        "largest_near": events[nearest]["event"] if gap[nearest] <= window else None,
    }


def displacement_amplitudes(r: Response) -> dict[str, dict[str, float]]:
    """Each gear body's vibration amplitude (half its peak-to-peak, um) along the mesh point's axes
    -- tangential t, axial a, radial r of the pinion -- and in paper a's labels, whose printed line
    of action (-(sin a cos d + cos a sin b sin d), sin a sin d - cos a sin b cos d, cos a cos b) puts
    x on -r, y on a and z on t."""
    half = 0.5 * np.ptp(r.q, axis=0) * 1e6
    out: dict[str, dict[str, float]] = {}
    for body, base in (("pinion", 0), ("gear", 4)):
        t, a, rad = (float(half[base + i]) for i in range(3))
        out[body] = {"t": t, "a": a, "r": rad, "paper_a_x": rad, "paper_a_y": a, "paper_a_z": t}
    return out


def housing_spectrum(study: ResponseStudy) -> tuple[np.ndarray, np.ndarray]:
    """Hann amplitude spectrum of the housing acceleration (the same function as measured data)."""
    dt = float(study.response.time_s[1] - study.response.time_s[0])
    return amplitude_spectrum(study.housing_m_s2, fs_hz=1.0 / dt)


def sweep_study(model: GearPairModel, *, speeds_rpm: np.ndarray, steps_per_mesh: int = 32) -> dict[str, Any]:
    """Kv at each speed (steady state) against the mesh mode's critical speeds k x mesh = mode."""
    from .response import kv_sweep

    if len(speeds_rpm) == 0 or not np.all(speeds_rpm > 0):
        raise TwinError("the sweep's speeds must all be > 0 rpm")
    t0 = time.perf_counter()
    kv, periods = kv_sweep(model, speeds_rpm, steps_per_mesh=steps_per_mesh)
    elapsed = time.perf_counter() - t0
    md = model.linear.modes()
    f_mode = float(md.frequency_hz[int(np.argmax(model.linear.mesh_energy_fractions(md)))])
    z1 = model.linear.geometry.pinion_teeth
    peaks = kv_peaks(model, speeds_rpm, kv)
    return {
        "speeds_rpm": speeds_rpm.tolist(),
        "kv": kv.tolist(),
        "transient_periods": periods.tolist(),
        "mesh_mode_hz": f_mode,
        "critical_rpm": {k: 60 * f_mode / (k * z1) for k in range(1, 6)},
        "peaks": peaks,
        "explained_against_chance": kv_chance(model, speeds_rpm, peaks),
        "seconds": elapsed,
    }


def kv_peaks(
    model: GearPairModel, speeds_rpm: np.ndarray, kv: np.ndarray, *, max_harmonic: int = 10, min_energy: float = 0.01
) -> list[dict[str, Any]]:
    """The Kv curve's peaks, each with the crossing that explains it: the mode (of those holding at
    least `min_energy` of their strain energy in the mesh) and mesh harmonic h <= `max_harmonic`
    whose h x mesh frequency at the peak's speed is nearest the mode's frequency. A peak needs a
    prominence of 5 % of the curve's range (and at least 1e-4) to count. It is ``explained`` when
    the crossing lies within 3 % (damping and the mesh coupling move a resonance a little from the
    undamped crossing) or within the sweep's own speed step there; a peak no single crossing
    explains (a combination or parametric resonance) is listed with ``explained`` false."""
    from scipy.signal import find_peaks

    kv = np.asarray(kv, dtype=np.float64)
    if len(kv) < 3:
        return []
    prominence = max(0.05 * float(np.ptp(kv)), 1e-4)
    found, props = find_peaks(kv, prominence=prominence)
    match = _crossing_rule(model, speeds_rpm, max_harmonic=max_harmonic, min_energy=min_energy)
    out: list[dict[str, Any]] = []
    for i, prom in zip(found.tolist(), props["prominences"].tolist(), strict=True):
        entry: dict[str, Any] = {"speed_rpm": float(speeds_rpm[i]), "kv": float(kv[i]), "prominence": float(prom)}
        entry |= match(i)
        out.append(entry)
    return out


def _crossing_rule(
    model: GearPairModel, speeds_rpm: np.ndarray, *, max_harmonic: int, min_energy: float
) -> Callable[[int], dict[str, Any]]:
    """The rule :func:`kv_peaks` explains a peak by, for the speed at index i of the sweep."""
    modes = _mesh_modes(model, min_energy)
    z1 = model.linear.geometry.pinion_teeth
    n = len(speeds_rpm)

    def match(i: int) -> dict[str, Any]:
        mesh_hz = z1 * float(speeds_rpm[i]) / 60.0
        best = min(
            ((abs(h * mesh_hz - f) / f, h, f, e) for f, e in modes for h in range(1, max_harmonic + 1)),
            default=None,
        )
        if best is None:
            return {}
        step = 0.5 * float(speeds_rpm[min(i + 1, n - 1)] - speeds_rpm[max(i - 1, 0)])
        mismatch, h, f, e = best
        explained = mismatch <= max(0.03, step / float(speeds_rpm[i]))
        return {"mode_hz": f, "harmonic": h, "mode_mesh_energy": e, "mismatch_rel": mismatch, "explained": explained}

    return match


def _mesh_modes(model: GearPairModel, min_energy: float) -> list[tuple[float, float]]:
    """(frequency Hz, mesh strain energy share) of the modes holding at least `min_energy` of their
    strain energy in the mesh."""
    md = model.linear.modes()
    energy = model.linear.mesh_energy_fractions(md)
    return [(float(f), float(e)) for f, e in zip(md.frequency_hz, energy, strict=True) if f > 0 and e >= min_energy]


def kv_chance(model: GearPairModel, speeds_rpm: np.ndarray, peaks: list[dict[str, Any]]) -> dict[str, Any]:
    """How much the peaks' explanations say: the share of all the sweep's speeds that
    :func:`kv_peaks`'s rule would explain were they peaks (its chance level), and the chance that at
    least as many of the peaks as were explained would be under that level alone (a binomial tail:
    a small value means the crossings explain the peaks, a large one that most speeds lie near some
    crossing anyway)."""
    match = _crossing_rule(model, speeds_rpm, max_harmonic=10, min_energy=0.01)
    chance = sum(bool(match(i).get("explained")) for i in range(len(speeds_rpm))) / max(len(speeds_rpm), 1)
    n, k = len(peaks), sum(1 for p in peaks if p.get("explained"))
    tail = sum(math.comb(n, j) * chance**j * (1.0 - chance) ** (n - j) for j in range(k, n + 1))
    return {"peaks_explained": k, "peaks_found": n, "chance_explained_fraction": chance, "p_value": tail}


def iso_dynamic_factors(
    drawing: GearDrawing, *, density_kg_m3: float, gear_torque_nm: float, speeds_rpm: list[float]
) -> list[dict[str, Any]]:
    """ISO 10300-1 Method B's K_v at each speed under `gear_torque_nm` (the pinion's share z1/z2),
    with the drawing's single pitch deviation: the standard's estimate beside the twin's Kv."""
    from .stiffness import iso10300_dynamic_factor

    g = drawing.bevel_geometry()
    out = []
    for n in speeds_rpm:
        kv = iso10300_dynamic_factor(g, pinion_torque_nm=gear_torque_nm / drawing.ratio, pinion_speed_rpm=n,
                                     single_pitch_deviation_um=drawing.single_pitch_deviation_um,
                                     density_kg_m3=density_kg_m3)  # fmt: skip
        out.append({"speed_rpm": n, "kv": kv.kv, "reference_speed_n": kv.reference_speed, "sector": kv.sector,
                    "resonance_rpm": kv.resonance_rpm, "pitch_deviation_eff_um": kv.effective_pitch_deviation_um})  # fmt: skip
    return out


def runup_study(
    model: GearPairModel, *, from_rpm: float, to_rpm: float, duration_s: float, steps_per_mesh: int = 32
) -> ResponseStudy:
    """A linear run-up of the pinion (paper a §4.3): mesh force range and tooth separation."""
    from .response import run_up

    _positive("the run-up time (s)", duration_s)
    if from_rpm < 0 or not to_rpm > 0:
        raise TwinError(f"the run-up speeds must be >= 0 and end above 0 rpm (got {from_rpm:g} -> {to_rpm:g})")
    r = run_up(model, start_rpm=from_rpm, end_rpm=to_rpm, duration_s=duration_s, steps_per_mesh=steps_per_mesh)
    lin = model.linear
    arm_p, arm_g = lin.rotation_radii_m
    alpha = (to_rpm - from_rpm) * math.pi / 30.0 / duration_s  # the pinion's angular acceleration, rad/s^2
    report = {
        "from_rpm": from_rpm,
        "to_rpm": to_rpm,
        "duration_s": duration_s,
        "mesh_force_max_n": float(np.max(r.mesh_force_n)),
        "mesh_force_min_n": float(np.min(r.mesh_force_n)),
        "tooth_separation": bool(r.separated_steps),
        "samples": len(r.time_s),
        "static_mesh_force_n": model.static_mesh_force_n,
        # the gear's inertia torque J_g alpha_g (alpha_g = alpha_p l_p / l_g) over its arm l_g: what the
        # mesh force's mean rises by while the pinion accelerates (rigid-body dynamics)
        "inertia_force_n": lin.gear_inertia_kg_m2 * alpha * arm_p / arm_g**2,
        **runup_fluctuation(model, r, from_rpm=from_rpm),
    }
    return ResponseStudy(report, r, r.housing_acceleration(model), None)


def runup_fluctuation(model: GearPairModel, r: Response, *, from_rpm: float, bin_rpm: float = 100.0) -> dict[str, Any]:
    """The run-up's mesh force about its running mean (a centred mean over one mesh cycle at the
    speed of the moment), as paper a §4.3 compares it with the steady state's: the running mean's
    rise over the static force (the inertia torque's share, not a fluctuation), and the standard
    deviation about it in `bin_rpm` speed bins (bins of fewer than four mesh cycles left out), the
    largest with the mode x mesh harmonic crossing nearest its speed."""
    z1 = model.linear.geometry.pinion_teeth
    force = r.mesh_force_n
    # mesh cycles since the start: the integral of the run's own mesh frequency (trapezoids, exact
    # for its linear ramp)
    cycles = np.concatenate([[0.0], np.cumsum(0.5 * (r.mesh_hz[1:] + r.mesh_hz[:-1]) * np.diff(r.time_s))])
    lo = np.searchsorted(cycles, cycles - 0.5)
    hi = np.searchsorted(cycles, cycles + 0.5, side="right")
    whole = (cycles - 0.5 >= cycles[0]) & (cycles + 0.5 <= cycles[-1])
    total = np.concatenate([[0.0], np.cumsum(force)])
    running = (total[hi] - total[lo]) / (hi - lo)
    about = force - running
    speed = r.mesh_hz * 60.0 / z1
    centres, sds = [], []
    for a in np.arange(math.floor(from_rpm / bin_rpm) * bin_rpm, float(speed[-1]), bin_rpm):
        sel = whole & (speed >= a) & (speed < a + bin_rpm)
        if np.any(sel) and cycles[sel][-1] - cycles[sel][0] >= 4.0:
            centres.append(float(a + 0.5 * bin_rpm))
            sds.append(float(np.std(about[sel])))
    out: dict[str, Any] = {
        "mean_force_rise_n": float(np.median(running[whole])) - model.static_mesh_force_n,
        "fluctuation_bin_rpm": bin_rpm,
        "fluctuation_speeds_rpm": centres,
        "fluctuation_sd_n": sds,
        "median_fluctuation_sd_n": float(np.median(sds)) if sds else None,
        "largest_fluctuation": None,
    }
    if sds:
        i = int(np.argmax(sds))
        largest: dict[str, Any] = {"speed_rpm": centres[i], "sd_n": sds[i]}
        crossing = _nearest_crossing(model, centres[i])
        if crossing is not None:
            largest["nearest_crossing"] = crossing
        out["largest_fluctuation"] = largest
    return out


def _nearest_crossing(
    model: GearPairModel, speed_rpm: float, *, max_harmonic: int = 10, min_energy: float = 0.01
) -> dict[str, Any] | None:
    """The mode (holding at least `min_energy` of its strain energy in the mesh) and mesh harmonic
    h <= `max_harmonic` whose crossing speed (h x mesh = mode) is nearest `speed_rpm`."""
    z1 = model.linear.geometry.pinion_teeth
    best = min(
        ((abs(60.0 * f / (h * z1) - speed_rpm), h, f) for f, _ in _mesh_modes(model, min_energy)
         for h in range(1, max_harmonic + 1)),
        default=None,
    )  # fmt: skip
    if best is None:
        return None
    _, h, f = best
    rpm = 60.0 * f / (h * z1)
    return {"harmonic": h, "mode_hz": f, "crossing_rpm": rpm, "off_rel": abs(speed_rpm - rpm) / rpm}


@lru_cache(maxsize=32)
def _linearized_contact(drawing: GearDrawing, dynamics: DynamicsSpec, pinion_torque_nm: float) -> GearPairModel:
    # the fits and the ordering checks ask for the same few torques many times
    return loaded_pair(drawing, dynamics, gear_torque_nm=pinion_torque_nm * drawing.ratio, te_um=0.0).linearized()


def _thermal_pairs(drawing: GearDrawing, dynamics: DynamicsSpec) -> tuple[Any, float]:
    """What the thermal studies run: the pair's loaded tooth contact at a pinion torque, without a
    manufacturing error, linearized at its static load (:meth:`GearPairModel.linearized`), and the
    thermal path's reference stiffness k_e."""
    from .stiffness import iso10300_stiffness

    def pair_at(pinion_torque_nm: float) -> GearPairModel:
        return _linearized_contact(drawing, dynamics, float(pinion_torque_nm))

    return pair_at, iso10300_stiffness(drawing.bevel_geometry()).mesh_stiffness_n_m


def thermal_study(
    drawing: GearDrawing,
    dynamics: DynamicsSpec,
    *,
    speed_rpm: float,
    torques_nm: tuple[float, ...],
    oil_temps_c: tuple[float, float],
    path: Any = None,
    chain: Any = None,
    expansion_per_k: float = 11.6e-6,
    record_periods: int = 32,
) -> list[dict[str, Any]]:
    """The twin's housing RMS and SD rise from the cold to the hot oil temperature per pinion torque
    (:mod:`twin.thermal`: the thermal path `path` on the pair's loaded tooth contact, its mesh damping
    at the oil's temperature; the rig's body runs 2 K above the spray, the housing accelerometer at the
    oil's temperature through `chain`, a :class:`twin.sensor.AccelerometerChain`), beside paper b's
    measured rises (§4) where it has them."""
    from .rig import PAPER_B_RMS_RISE, PAPER_B_SD_RISE
    from .thermal import thermal_vibration_table

    _positive("the pinion speed (rpm)", speed_rpm)
    for tq in torques_nm:
        _positive("each torque (N*m)", tq)
    pair_at, k_ref = _thermal_pairs(drawing, dynamics)
    rows: list[dict[str, Any]] = thermal_vibration_table(
        pair_at,
        reference_stiffness_n_m=k_ref,
        speed_rpm=speed_rpm,
        pinion_torques_nm=torques_nm,
        body_temps_c=(oil_temps_c[0] + BODY_OVER_OIL_K, oil_temps_c[1] + BODY_OVER_OIL_K),
        oil_temps_c=oil_temps_c,
        path=path,
        measure=None if chain is None else chain.measure,
        sensor_temps_c=oil_temps_c,
        expansion_per_k=expansion_per_k,
        record_periods=record_periods,
    )
    for r in rows:
        key = (float(speed_rpm), r["pinion_torque_nm"])
        r["paper_b_rms_rise"] = PAPER_B_RMS_RISE.get(key)
        r["paper_b_sd_rise"] = PAPER_B_SD_RISE.get(key)
    return rows


def thermal_fit(
    drawing: GearDrawing,
    dynamics: DynamicsSpec,
    *,
    speed_rpm: float,
    torques_nm: tuple[float, float],
    oil_temps_c: tuple[float, float],
    target_ratio: float,
    path: Any = None,
    expansion_per_k: float = 11.6e-6,
) -> tuple[Any, float]:
    """E_t and the oil film's damping share fitted (:func:`twin.thermal.fit_rise_ratio`) so that the
    RMS rise at the light pinion torque over the one at the heavy comes nearest `target_ratio`, on
    :func:`thermal_study`'s pair; the fitted path and its ratio."""
    from .thermal import fit_rise_ratio

    _positive("the target ratio", target_ratio)
    pair_at, k_ref = _thermal_pairs(drawing, dynamics)
    return fit_rise_ratio(pair_at, reference_stiffness_n_m=k_ref, speed_rpm=speed_rpm, target_ratio=target_ratio,
                          torques_nm=torques_nm, oil_temps_c=oil_temps_c, body_over_oil_k=BODY_OVER_OIL_K, path=path,
                          expansion_per_k=expansion_per_k)  # fmt: skip


def speeds_rpm(lo: float, hi: float, n: int) -> np.ndarray:
    """`n` pinion speeds evenly from `lo` to `hi` rpm."""
    return np.linspace(lo, hi, n)
