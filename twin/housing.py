"""The housing's structural response: a mode of the gearbox housing between the bearings and the
accelerometer, part of the measurement chain (:class:`twin.sensor.AccelerometerChain`).

Paper b (section 4.2, Figures 11 and 13) finds the rig's vibration most severe in the 800-1200 Hz
band at every oil temperature -- above the mesh harmonics there, not on them: a structure that
resonates. The 8-DOF twin has no housing (its housing acceleration is that of the bearing
supports), so the rig simulator passes its signal through one housing mode in parallel with the
direct path:

    H(f) = 1 + (G - 1) B(f),   B(f) = 1 / (1 + i Q (r - 1/r)),   r = f / f_n,  Q = 1 / (2 zeta)

B is a second-order band-pass, 1 at f_n; so |H|^2 = 1 + (G^2 - 1) / (1 + x^2), x = Q (r - 1/r): a
Lorentzian of peak G^2 over the direct path's floor of 1, at f_n exactly. The band-pass runs as
its bilinear-transform digital form (scipy's ``iirpeak``, prewarped at f_n), for the mesh lines
(:meth:`HousingMode.response`) and the broadband floor (:meth:`HousingMode.apply`) alike.

The mode's frequency follows the housing's temperature -- the oil's, which fills it -- as a plate's
or a beam's does, with the square root of Young's modulus: f_n(T) = f_n(T_ref) sqrt(1 + (dE/dT / E)
(T - T_ref)), dE/dT / E = -3.3e-4 /K (Roark's tables for steels; cast irons are alike, research
notes section 4.3). Over paper b's 40 -> 80 degC oil the mode falls 0.66 %: the direction paper b
reports ("as the temperature increases, the meshing frequency tends to decrease"), and as large as
the housing's own elasticity makes it (the housing's thermal growth, alpha dT = 0.05 %, is left out).

The Kalman twin's response surface takes the mode at one housing temperature
(:data:`twin.surface.HOUSING_SURFACE_TEMP_C`); :meth:`HousingMode.refer` brings each frame's
measured mesh lines and RMS from the frame's oil temperature to that one before the filter sees
them, so that a mode moving past a mesh harmonic (a line 35 Hz below a Q = 50 mode changes by 10 %
over 40 K) is not read as stiffness.

The ranges (:data:`HOUSING_RANGES`): the frequency is the configured gearbox's own (paper b's band
for the scuffing rig); the damping ratio 0.005-0.10 and the peak gain 1-20 are wide bounds, not a
measured value -- paper b gives neither, and bolted cast or welded housings span them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import TwinError

__all__ = ["HOUSING_DEFAULT_DAMPING_RATIO", "HOUSING_DEFAULT_GAIN", "HOUSING_MODULUS_SLOPE_PER_K", "HOUSING_RANGES",
           "HOUSING_REF_TEMP_C", "HousingMode"]  # fmt: skip

HOUSING_REF_TEMP_C = 20.0
"""The temperature at which a housing mode's frequency is stated (an impact test in the workshop)."""
HOUSING_MODULUS_SLOPE_PER_K = -3.3e-4
"""(dE/dT) / E of the housing's material (Roark's tables, research notes section 4.3)."""
HOUSING_DEFAULT_DAMPING_RATIO = 0.01
"""A lightly damped bolted housing (Q 50): chosen inside the range, not measured."""
HOUSING_DEFAULT_GAIN = 4.0
"""The mode's peak |H| over the direct path: chosen inside the range, not measured."""
HOUSING_RANGES: dict[str, tuple[float, float]] = {
    "frequency_hz": (10.0, 20000.0),
    "damping_ratio": (0.005, 0.10),
    "gain": (1.0, 20.0),
}


@dataclass(frozen=True, slots=True)
class HousingMode:
    """One housing mode (module docstring): `frequency_hz` at :data:`HOUSING_REF_TEMP_C`, its
    damping ratio, and `gain`, the peak of |H| at the mode."""

    frequency_hz: float
    damping_ratio: float = HOUSING_DEFAULT_DAMPING_RATIO
    gain: float = HOUSING_DEFAULT_GAIN

    def __post_init__(self) -> None:
        for name, (lo, hi) in HOUSING_RANGES.items():
            v = getattr(self, name)
            if not (math.isfinite(v) and lo <= v <= hi):
                raise TwinError(f"the housing mode's {name} = {v} must be in [{lo:g}, {hi:g}]")

    @property
    def q(self) -> float:
        return 1.0 / (2.0 * self.damping_ratio)

    def frequency_at(self, temp_c: float | np.ndarray) -> np.ndarray:
        """The mode's frequency (Hz) with the housing at `temp_c` (module docstring)."""
        dt = np.asarray(temp_c, dtype=np.float64) - HOUSING_REF_TEMP_C
        result: np.ndarray = self.frequency_hz * np.sqrt(np.maximum(1.0 + HOUSING_MODULUS_SLOPE_PER_K * dt, 0.25))
        return result

    def _coefficients(self, temp_c: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The band-pass's b0, a1, a2 at each temperature: Orfanidis' second-order peak filter (the
        coefficients of scipy's ``iirpeak``; the tests hold them equal), b = b0 [1, 0, -1],
        a = [1, a1, a2] with w0 = 2 pi f_n / f_s, beta = tan(w0 / (2 Q)), g = 1 / (1 + beta):
        b0 = 1 - g, a1 = -2 g cos w0, a2 = 2 g - 1."""
        f_n = self.frequency_at(temp_c)
        if not np.all((f_n > 0.0) & (f_n < 0.5 * rate_hz)):
            raise TwinError(f"the housing mode at {float(np.max(f_n)):g} Hz is not below Nyquist at {rate_hz:g} Hz")
        w0 = 2.0 * np.pi * f_n / rate_hz
        g = 1.0 / (1.0 + np.tan(0.5 * w0 / self.q))
        return 1.0 - g, -2.0 * g * np.cos(w0), 2.0 * g - 1.0

    def response(self, freq_hz: np.ndarray, temp_c: float | np.ndarray, rate_hz: float) -> np.ndarray:
        """H at `freq_hz` (complex) with the housing at `temp_c`, as the digital filter at `rate_hz`
        has it: 1 + (G - 1) b0 (1 - z^2) / (1 + a1 z + a2 z^2), z = exp(-i 2 pi f / f_s). A
        temperature per row of `freq_hz` (frames x lines) gives one H per row."""
        f = np.asarray(freq_hz, dtype=np.float64)
        t = np.asarray(temp_c, dtype=np.float64)
        b0, a1, a2 = (c[..., None] if t.ndim else c for c in self._coefficients(t, rate_hz))
        z = np.exp(-2j * np.pi * f / rate_hz)
        result: np.ndarray = 1.0 + (self.gain - 1.0) * b0 * (1.0 - z * z) / (1.0 + a1 * z + a2 * z * z)
        return result

    def apply(self, x: np.ndarray, temp_c: np.ndarray, rate_hz: float, *, block_s: float = 0.05) -> np.ndarray:
        """`x` (sampled at `rate_hz`) through the housing, whose temperature at each sample is
        `temp_c`: the band-pass retuned every `block_s` to the block's middle temperature, its state
        carried across (a slowly moving mode, as :func:`twin.rig.simulate_rig_signal` moves one)."""
        from scipy import signal

        x = np.asarray(x, dtype=np.float64)
        temps = np.broadcast_to(np.asarray(temp_c, dtype=np.float64), x.shape)
        n = len(x)
        block = max(1, round(block_s * rate_hz))
        out = np.empty(n)
        zi = np.zeros(2)
        for i in range(0, n, block):
            b0, a1, a2 = (float(c) for c in self._coefficients(np.asarray(temps[min(i + block // 2, n - 1)]), rate_hz))
            seg, zi = signal.lfilter([b0, 0.0, -b0], [1.0, a1, a2], x[i : i + block], zi=zi)
            out[i : i + block] = x[i : i + block] + (self.gain - 1.0) * seg
        return out

    def refer(
        self,
        names: Sequence[str],
        values: np.ndarray,
        line_amps: np.ndarray,
        mesh_hz: np.ndarray,
        temp_c: np.ndarray,
        ref_temp_c: float,
        rate_hz: float,
    ) -> np.ndarray:
        """Measured indicators `values` (frames x `names`: ``rms`` and ``mesh_h{k}_amp``, others left
        as they are) as they would be with the housing at `ref_temp_c` instead of each frame's
        `temp_c`: a mesh line k divided by g_k = |H(k f_m, T)| / |H(k f_m, T_ref)|; the RMS with its
        lines' power changed so, RMS_ref^2 = RMS^2 - sum_k A_k^2 (1 - 1 / g_k^2) / 2 over the frame's
        measured line amplitudes `line_amps` (frames x K, harmonics 1..K). A frame without a finite
        mesh frequency or temperature is left as it is."""
        out = np.array(values, dtype=np.float64, copy=True)
        amps = np.nan_to_num(np.asarray(line_amps, dtype=np.float64))
        k = np.arange(1, amps.shape[1] + 1)
        f_m = np.asarray(mesh_hz, dtype=np.float64)
        temps = np.asarray(temp_c, dtype=np.float64)
        ok = np.isfinite(f_m) & (f_m > 0) & np.isfinite(temps) & (k[-1] * np.nan_to_num(f_m) < 0.5 * rate_hz)
        if not ok.any():
            return out
        f = np.outer(f_m[ok], k)
        g = np.abs(self.response(f, temps[ok], rate_hz)) / np.abs(self.response(f, np.full(int(ok.sum()), ref_temp_c), rate_hz))
        cols = {n: j for j, n in enumerate(names)}
        for kk in k:
            j = cols.get(f"mesh_h{kk}_amp")
            if j is not None:
                out[ok, j] = out[ok, j] / g[:, kk - 1]
        j = cols.get("rms")
        if j is not None:
            v = out[ok, j]
            p = v * v - 0.5 * np.sum(amps[ok] ** 2 * (1.0 - 1.0 / (g * g)), axis=1)
            out[ok, j] = np.sqrt(np.maximum(p, 0.01 * v * v))
        return out
