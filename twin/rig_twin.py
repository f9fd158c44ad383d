"""The rig run simulated by the 8-DOF twin: what the housing accelerometer sees as the oil heats.

For each ``segment_s`` of the run the gear body temperature (the rig's first-order lag behind the
oil ramp, :mod:`twin.rig`) sets the thermal mesh stiffness (:mod:`twin.thermal`); the twin's steady
state at the run's speed and load gives one mesh period of AC-coupled housing acceleration
(:meth:`twin.response.Response.housing_acceleration`), whose Fourier coefficients are interpolated
linearly between segment centres and summed at the output samples on a continuous mesh phase. On
top of the twin's response, as a measurement chain sees it:

* shaft runout: amplitude modulation at the pinion and gear rates (6 % and 4 %, as in the signal
  model), so the mesh lines carry their sidebands (the 8-DOF model's mesh is periodic in the mesh
  period only);
* sensor noise of ``noise_rms`` (white).

The slow channels are the signal model's (:func:`twin.rig.rig_scalars`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .dynamics import EightDof
from .response import GearPairModel, steady_state
from .rig import RigRun, RigRunSpec, body_temperature_c, rig_scalars
from .thermal import thermal_mesh_stiffness

__all__ = ["simulate_twin_rig"]


def _period_coefficients(model: GearPairModel, speed_rpm: float, harmonics: int) -> np.ndarray:
    """Complex Fourier coefficients c_1..c_H of one steady mesh period of housing acceleration,
    referred to mesh phase 0."""
    r = steady_state(model, speed_rpm=speed_rpm, record_periods=1)
    a = r.housing_acceleration(model)[:-1]  # one whole period, endpoint left out
    n = len(a)
    spec = np.fft.rfft(a) / n
    mesh_hz = float(r.mesh_hz[0])
    phase0 = 2.0 * math.pi * mesh_hz * float(r.time_s[0])  # mesh phase at the record's start
    h = np.arange(1, min(harmonics, n // 2 - 1) + 1)
    result: np.ndarray = 2.0 * spec[h] * np.exp(-1j * h * phase0)
    return result


def simulate_twin_rig(
    spec: RigRunSpec,
    linear: EightDof,
    *,
    single_stiffness_n_m: float | None = None,
    segment_s: float = 1.0,
    harmonics: int = 30,
    te_amplitude_m: float = 2e-6,
    backlash_m: float = 1e-4,
) -> RigRun:
    """Simulate `spec` with the twin (module docstring); `linear` is the pair's 8-DOF model at the
    reference temperature, its mesh stiffness the elastic one."""
    rng = np.random.default_rng(spec.seed)
    n = round(spec.duration_s * spec.rate_hz)
    g = linear.geometry
    gear_load = spec.torque_nm * g.gear_teeth / g.pinion_teeth
    centres = np.arange(0.5 * segment_s, max(spec.duration_s, segment_s), segment_s)
    coefs = []
    for tc in centres:
        body = float(body_temperature_c(spec, np.array([tc]))[0])
        th = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=linear.mesh_stiffness_n_m,
                                    pinion_torque_nm=spec.torque_nm, pinion_temp_c=body)  # fmt: skip
        hot = dataclasses.replace(linear, mesh_stiffness_n_m=th.thermal_n_m)
        model = GearPairModel.loaded(hot, load_torque_nm=gear_load, single_stiffness_n_m=single_stiffness_n_m,
                                     te_amplitude_m=te_amplitude_m, backlash_m=backlash_m)  # fmt: skip
        coefs.append(_period_coefficients(model, spec.speed_rpm, harmonics))
    c = np.array(coefs)  # (segments, harmonics)
    h = np.arange(1, c.shape[1] + 1)
    mesh_hz = spec.pinion_teeth * spec.speed_rpm / 60.0
    f_pinion = spec.speed_rpm / 60.0
    f_gear = f_pinion * spec.pinion_teeth / spec.gear_teeth
    accel = np.empty(n)
    block = max(1, round(0.1 * spec.rate_hz))
    for a0 in range(0, n, block):
        t = np.arange(a0, min(a0 + block, n)) / spec.rate_hz
        ct = np.stack(
            [np.interp(t, centres, c[:, k].real) + 1j * np.interp(t, centres, c[:, k].imag) for k in range(len(h))], axis=1
        )
        phase = 2.0 * math.pi * mesh_hz * t
        twin = np.real(np.sum(ct * np.exp(1j * np.outer(phase, h)), axis=1))
        runout = (1.0 + 0.06 * np.cos(2 * np.pi * f_pinion * t + 0.3)) * (1.0 + 0.04 * np.cos(2 * np.pi * f_gear * t + 1.1))
        accel[a0 : a0 + len(t)] = twin * runout
    accel += spec.noise_rms * rng.standard_normal(n)
    return RigRun(spec, accel, rig_scalars(spec, rng), "twin.rig_twin 8-DOF twin, thermal stiffness")
