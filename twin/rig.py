"""A physically grounded signal model of the scuffing rig, used until the 8-DOF twin drives the demo.

What an accelerometer on the housing sees, built from the mechanisms paper b names:

* mesh harmonics at k * z1 * n / 60 whose amplitude grows with gear body temperature (thermal
  stiffness, paper b sections 3-4), calibrated so the vibration RMS rises between 40 and 80 degC oil
  by the amount paper b measured at that speed and torque (its Figure 15 / section 4 numbers);
* amplitude modulation at both shaft rates (eccentricity), i.e. sidebands at k f_m +- n f_shaft;
* a housing resonance in the 800-1200 Hz band paper b singles out, excited by broadband mesh noise,
  whose frequency falls as stiffness drops with temperature (E falls about 3.3e-4 per K, research
  notes section 4.3, and f ~ sqrt(k));
* gear body temperature lagging the oil-spray temperature (first order), and sensor noise.

Everything is deterministic for a given seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .errors import TwinError

__all__ = [
    "PAPER_B_RMS_RISE",
    "PAPER_B_SD_RISE",
    "RigRun",
    "RigRunSpec",
    "body_temperature_c",
    "paper_b_rms_rise",
    "rig_scalars",
    "simulate_rig_signal",
    "tach_pulses",
]

# Relative rise of vibration RMS from 40 to 80 degC oil, paper b section 4 (and its conclusions):
# (pinion speed rpm, torque N*m) -> rise. At 400 rpm the paper gives no numbers.
PAPER_B_RMS_RISE: dict[tuple[float, float], float] = {
    (1200.0, 20.0): 0.243,
    (1200.0, 60.0): 0.0899,
    (1200.0, 100.0): 0.0433,
    (800.0, 20.0): 0.1754,
    (800.0, 60.0): 0.0352,
    (800.0, 100.0): 0.0304,
}
# Same for the standard deviation.
PAPER_B_SD_RISE: dict[tuple[float, float], float] = {
    (1200.0, 20.0): 0.2203,
    (1200.0, 60.0): 0.0545,
    (1200.0, 100.0): 0.0355,
    (800.0, 20.0): 0.1693,
    (800.0, 60.0): 0.0237,
    (800.0, 100.0): 0.0218,
}


def paper_b_rms_rise(speed_rpm: float, torque_nm: float) -> float:
    """Paper b's 40->80 degC RMS rise, bilinear in speed and torque, held constant outside its grid."""
    speeds = np.array([800.0, 1200.0])
    torques = np.array([20.0, 60.0, 100.0])
    s = float(np.clip(speed_rpm, speeds[0], speeds[-1]))
    t = float(np.clip(torque_nm, torques[0], torques[-1]))
    at_speed = [np.interp(t, torques, [PAPER_B_RMS_RISE[(sp, tq)] for tq in torques]) for sp in speeds]
    return float(np.interp(s, speeds, at_speed))


@dataclass(frozen=True, slots=True)
class RigRunSpec:
    """One simulated rig run at constant speed and torque with an oil temperature ramp."""

    pinion_teeth: int = 16
    gear_teeth: int = 27
    speed_rpm: float = 1200.0
    torque_nm: float = 20.0
    oil_temp_start_c: float = 40.0
    oil_temp_end_c: float = 80.0
    duration_s: float = 60.0
    rate_hz: float = 20000.0
    scalar_rate_hz: float = 10.0
    body_lag_s: float = 6.0  # gear body follows the oil spray with this time constant
    body_excess_c: float = 2.0  # frictional heating of the tooth body above the oil
    resonance_hz: float = 1000.0  # housing mode at the reference temperature
    resonance_q: float = 12.0
    noise_rms: float = 0.25  # sensor + broadband floor, m/s^2
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("speed_rpm", "duration_s", "rate_hz", "scalar_rate_hz", "body_lag_s"):
            if not getattr(self, name) > 0:
                raise TwinError(f"{name}={getattr(self, name)} must be > 0")
        if self.torque_nm < 0:
            raise TwinError(f"torque_nm={self.torque_nm} must be >= 0")
        mesh = self.pinion_teeth * self.speed_rpm / 60.0
        if 5 * mesh >= self.rate_hz / 2:
            raise TwinError(f"5 mesh harmonics of {mesh:g} Hz do not fit below Nyquist at {self.rate_hz:g} Hz")

    @property
    def mesh_hz(self) -> float:
        return self.pinion_teeth * self.speed_rpm / 60.0


@dataclass(slots=True)
class RigRun:
    """A simulated run: the accelerometer signal and the slow channels."""

    spec: RigRunSpec
    accel: np.ndarray  # (n,), m/s^2, from t = 0
    scalars: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    # name -> (time_s, value); names: oil_temp_c, body_temp_c, speed_rpm, torque_nm
    model: str = "twin.rig signal model"


def _oil_temp(spec: RigRunSpec, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    frac = np.clip(t / spec.duration_s, 0.0, 1.0)
    return spec.oil_temp_start_c + (spec.oil_temp_end_c - spec.oil_temp_start_c) * frac


def _body_temp(spec: RigRunSpec, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    # First-order lag of a ramp, starting in equilibrium: T_b = T_oil + excess - r*tau*(1 - e^{-t/tau})
    rate = (spec.oil_temp_end_c - spec.oil_temp_start_c) / spec.duration_s
    tau = spec.body_lag_s
    return _oil_temp(spec, t) + spec.body_excess_c - rate * tau * (1.0 - np.exp(-t / tau))


def simulate_rig_signal(spec: RigRunSpec) -> RigRun:
    """Simulate `spec` (see the module docstring for the model)."""
    rng = np.random.default_rng(spec.seed)
    n = round(spec.duration_s * spec.rate_hz)
    t = np.arange(n) / spec.rate_hz
    f_pinion = spec.speed_rpm / 60.0
    f_gear = f_pinion * spec.pinion_teeth / spec.gear_teeth
    f_mesh = spec.mesh_hz
    body = _body_temp(spec, t)
    t_ref = spec.oil_temp_start_c + spec.body_excess_c

    # Load scaling: mesh excitation grows with torque (stiffness-variation force ~ sqrt(T) at light load).
    load = math.sqrt(max(spec.torque_nm, 1.0) / 20.0)
    harmonics = np.array([1.6, 0.9, 1.2, 0.35, 0.2]) * load  # m/s^2; the 3rd sits near the housing mode

    # Thermal gain on the mesh components, calibrated below so the total RMS rises as paper b measured.
    rise = paper_b_rms_rise(spec.speed_rpm, spec.torque_nm)
    mod = (1.0 + 0.06 * np.cos(2 * np.pi * f_pinion * t + 0.3)) * (1.0 + 0.04 * np.cos(2 * np.pi * f_gear * t + 1.1))
    mesh_phase = 2 * np.pi * f_mesh * t
    tones = np.zeros(n)
    for k, a in enumerate(harmonics, start=1):
        tones += a * np.cos(k * mesh_phase + 0.7 * k)
    tones *= mod

    from scipy import signal  # here, not at import: scipy.signal costs about 1 s to import

    # Housing resonance, its frequency following stiffness: f = f0 sqrt(E(T)/E(T_ref)).
    drive = rng.standard_normal(n) * 0.8 * load
    resonance = np.empty(n)
    block = max(1, round(0.05 * spec.rate_hz))
    zi: np.ndarray | None = None
    for i in range(0, n, block):
        temp = float(body[min(i + block // 2, n - 1)])
        f_r = spec.resonance_hz * math.sqrt(max(1.0 - 3.3e-4 * (temp - t_ref), 0.5))
        b, a = signal.iirpeak(f_r, spec.resonance_q, fs=spec.rate_hz)
        if zi is None:
            zi = signal.lfilter_zi(b, a) * 0.0
        resonance[i : i + block], zi = signal.lfilter(b, a, drive[i : i + block], zi=zi)
    noise = spec.noise_rms * rng.standard_normal(n)

    p_mesh = float(np.mean((tones + resonance) ** 2))
    p_noise = spec.noise_rms**2
    # Gain G(T) = 1 + g (T - T_ref)/40 with G at +40 K chosen so sqrt((G^2 Pm + Pn)/(Pm + Pn)) = 1 + rise.
    target = (1.0 + rise) ** 2 * (p_mesh + p_noise) - p_noise
    g = math.sqrt(max(target, p_mesh) / p_mesh) - 1.0
    gain = 1.0 + g * (body - t_ref) / 40.0
    accel = gain * (tones + resonance) + noise

    return RigRun(spec, accel, rig_scalars(spec, rng))


def rig_scalars(spec: RigRunSpec, rng: np.random.Generator) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The rig's slow channels at ``scalar_rate_hz``: oil and body temperature (the body lagging the
    oil, see the module docstring), speed and torque, each with its sensor's small noise."""
    ts = np.arange(0.0, spec.duration_s, 1.0 / spec.scalar_rate_hz)
    jitter = rng.standard_normal((4, len(ts)))
    return {
        "oil_temp_c": (ts, _oil_temp(spec, ts) + 0.05 * jitter[0]),
        "body_temp_c": (ts, _body_temp(spec, ts) + 0.1 * jitter[1]),
        "speed_rpm": (ts, spec.speed_rpm * (1.0 + 2e-4 * jitter[2])),
        "torque_nm": (ts, spec.torque_nm * (1.0 + 2e-3 * jitter[3])),
    }


def body_temperature_c(spec: RigRunSpec, t: np.ndarray) -> np.ndarray:
    """The gear body temperature (degC) of the run at times `t` (s): the oil ramp, lagged."""
    return _body_temp(spec, np.asarray(t, dtype=np.float64))


def tach_pulses(spec: RigRunSpec, *, shaft: str = "pinion", pulses_per_rev: int = 1, high_v: float = 5.0) -> np.ndarray:
    """The TTL pulse train (0 / `high_v` V) of a tach on `shaft` at the accelerometer's rate: high
    for the first tenth of each of the `pulses_per_rev` marks per revolution, the shaft angle that
    of :func:`simulate_rig_signal` (zero at t = 0)."""
    if shaft not in ("pinion", "gear"):
        raise TwinError(f"{shaft=} must be 'pinion' or 'gear'")
    n = round(spec.duration_s * spec.rate_hz)
    f = spec.speed_rpm / 60.0 * (1.0 if shaft == "pinion" else spec.pinion_teeth / spec.gear_teeth)
    marks = np.mod(np.arange(n) * (f * pulses_per_rev / spec.rate_hz), 1.0)
    return np.where(marks < 0.1, high_v, 0.0)
