"""The Kalman twin's settings (twin.kalman): its noise model, gate and consistency window, and the
measurement model a calibration gives. Light on purpose (numpy only): a gearbox config holds one,
and the service must load a config without the filter's machinery."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import TwinError

__all__ = ["TWIN_INDICATORS", "FilterSettings"]

TWIN_INDICATORS = ("rms", "mesh_h1_amp", "mesh_h2_amp", "mesh_h3_amp", "mesh_h4_amp")
"""What the filter measures by default: the RMS and the first four mesh lines. With three (the RMS
and two lines) the thermal path's error and a sensor drift ended 2.4-2.7 sigma off on the
validation harness's loaded-contact truth; with five every fit case was within 2 sigma."""


@dataclass(frozen=True, slots=True)
class FilterSettings:
    """The filter's noise model, gate and consistency window, and its measurement model (twin.kalman's docstring)."""

    indicators: tuple[str, ...] = TWIN_INDICATORS
    noise_rel: float = 0.03  # sd of each indicator's log per frame
    q_rate: float = 1e-8  # 1/s^3: white jerk of the stiffness deviation's rate
    q_dev: float = 1e-5  # 1/s: random walk of d (0.3 % in a second, 10 % in 1000 s)
    q_bias: float = 1e-7  # 1/s: random walk of the common log-gain
    dev_sd: float = 0.1  # prior sd of d (the thermal path's uncertainty)
    rate_sd: float = 1e-4  # prior sd of r (1/s)
    bias_sd: float = 0.3  # prior sd of b (a gain within +-35 %)
    gate_probability: float = 0.9999
    nis_window: int = 20  # frames in the sliding mean NIS
    nis_probability: float = 0.95  # of its two-sided chi-square band
    # the sliding NIS above this one-sided quantile is a model mismatch (stricter than the band: the
    # band's 2.5 % upper tail, on correlated windows, flagged 6-8 frames of true thermal and
    # stiffness changes on the validation harness)
    mismatch_probability: float = 0.999
    # the measurement model from a calibration on healthy runs (twin.calibrate): each indicator's
    # log offset from the surface (what of the rig the surface does not hold: its transfer path
    # per harmonic, its gain) and its own noise (the residuals' SD); empty: 0 and noise_rel
    offsets: tuple[float, ...] = ()
    noise_by_indicator: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not self.indicators or self.noise_rel <= 0 or not 0 < self.gate_probability < 1:
            raise TwinError("the filter needs indicators, a noise > 0 and a gate probability in (0, 1)")
        if self.nis_window < 1 or not 0 < self.nis_probability < 1 or not 0 < self.mismatch_probability < 1:
            raise TwinError("the NIS window must be >= 1 frame and its probabilities in (0, 1)")
        for name in ("offsets", "noise_by_indicator"):
            values = getattr(self, name)
            if values and len(values) != len(self.indicators):
                raise TwinError(f"{name} needs one value per indicator {self.indicators} (got {len(values)})")
        if any(not v > 0 for v in self.noise_by_indicator):
            raise TwinError("each indicator's noise must be > 0")

    @property
    def noise(self) -> np.ndarray:
        """Each indicator's noise SD (of its log per frame)."""
        return np.asarray(self.noise_by_indicator or [self.noise_rel] * len(self.indicators), dtype=np.float64)

    @property
    def offset(self) -> np.ndarray:
        return np.asarray(self.offsets or [0.0] * len(self.indicators), dtype=np.float64)
