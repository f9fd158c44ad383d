"""The measurement chain of a housing accelerometer: what the twin's acceleration becomes on the
way to the logged signal.

* ``coupling = "ac"``: an IEPE/piezoelectric accelerometer (and any AC-coupled input) has no
  response at 0 Hz -- the logged signal has no mean, so its RMS is its standard deviation;
* ``coupling = "dc"``: a capacitive/MEMS accelerometer or a DC-coupled input passes the static
  acceleration along its axis (gravity's component, g cos theta) and the sensor's zero-g offset,
  both in ``bias_m_s2``, and the offset's temperature drift ``bias_drift_m_s2_per_k`` (MEMS
  datasheets give 0.1-1 mg/K, i.e. 1e-3-1e-2 m/s^2/K): RMS^2 = SD^2 + mean^2, so RMS and SD rise
  differently when the bias moves with temperature or the vibration grows;
* either way the sensitivity drifts with the sensor's temperature, ``sensitivity_drift_per_k``
  (IEPE datasheets: within +-5 % over -50..+120 degC, a few 1e-4 /K);
* before the sensor, the housing: ``housing``, a structural mode between the bearings and the
  accelerometer (:class:`twin.housing.HousingMode`; None: a rigid housing), at the oil's temperature.

The chain's reference temperature is 25 degC, where datasheets state sensitivity and offset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import TwinError
from .housing import HousingMode

__all__ = ["AccelerometerChain"]


@dataclass(frozen=True, slots=True)
class AccelerometerChain:
    """A housing accelerometer as it reaches the log (module docstring). SI units."""

    coupling: str = "ac"
    bias_m_s2: float = 0.0  # dc: static acceleration on the axis plus the zero-g offset at 25 degC
    bias_drift_m_s2_per_k: float = 0.0  # dc: the offset's drift
    sensitivity_drift_per_k: float = 0.0  # relative sensitivity change per K
    ref_temp_c: float = 25.0
    housing: HousingMode | None = None  # the housing's mode on the way to the sensor (module docstring)

    def __post_init__(self) -> None:
        if self.coupling not in ("ac", "dc"):
            raise TwinError(f"the accelerometer coupling must be 'ac' or 'dc' (got {self.coupling!r})")
        if self.coupling == "ac" and (self.bias_m_s2 or self.bias_drift_m_s2_per_k):
            raise TwinError("an AC-coupled accelerometer passes no bias: bias_m_s2 and its drift need coupling = 'dc'")

    def apply(self, accel_m_s2: np.ndarray, sensor_temp_c: float | np.ndarray) -> np.ndarray:
        """The logged signal of the housing's acceleration `accel_m_s2` (a vibration: no mean of
        its own) with the sensor at `sensor_temp_c` (one value, or one per sample): the drifting
        sensitivity, and for a DC-coupled chain its drifting bias."""
        dt = np.asarray(sensor_temp_c, dtype=np.float64) - self.ref_temp_c
        out: np.ndarray = (1.0 + self.sensitivity_drift_per_k * dt) * np.asarray(accel_m_s2, dtype=np.float64)
        if self.coupling == "dc":
            out = out + self.bias_m_s2 + self.bias_drift_m_s2_per_k * dt
        return out

    def measure(self, accel_m_s2: np.ndarray, sensor_temp_c: float) -> np.ndarray:
        """:meth:`apply` at one temperature, an AC-coupled chain's output without a mean."""
        out = self.apply(accel_m_s2, sensor_temp_c)
        if self.coupling == "ac":
            out = out - float(np.mean(out))
        return out
