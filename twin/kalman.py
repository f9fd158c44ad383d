"""The Kalman-filtered thermal-stiffness twin: from each feature frame's indicators, the mesh
stiffness's deviation from what the thermal path predicts, with its uncertainty.

State x = [d, r, b]:

* d, the relative deviation of the mesh stiffness from the thermal path's prediction: the stiffness
  factor is s = s_th(T_body, T) (1 + d), s_th = k_T / k_e of :func:`twin.thermal.thermal_mesh_stiffness`;
* r = dd/dt (1/s), so a drifting stiffness is followed without lag;
* b, a slow bias common to every indicator's logarithm: the sensor's gain and whatever else
  scales the whole signal (a degradation of the transfer path, a gain calibration error).

Process model (between frames dt apart): d += r dt, a white-noise jerk on r of spectral density
``q_rate`` and random walks on d (``q_dev``) and b (``q_bias``). Measurement model: each
indicator's logarithm z_k = h_k(x) + v_k, h_k = log y_k(n, T, s) + b + o_k from the response
surface (:class:`twin.surface.ResponseSurface`), with o_k the indicator's offset and v_k ~ N(0,
sigma_k^2) its noise, both from a calibration on healthy runs (:mod:`twin.calibrate`: what the
surface does not hold of the rig, and the scatter the surface does not explain; without one 0 and
``noise_rel``, 3 %: the window-to-window scatter of a real healthy machine,
:data:`twin.validation.SCATTER_LOG_SD`).

Filter: the extended Kalman filter, predict x = F x, P = F P F' + Q and the update in the Joseph form
P = (I - KH) P (I - KH)' + K R K', written out over numpy here and checked step for step against
filterpy's :class:`~filterpy.kalman.ExtendedKalmanFilter`, the same equations (tests/test_kalman.py).
Through filterpy an update took about 110 us, 40 of them its scipy inverse's input checks and its
copies of z and the state; written out, 70 us (``python -m bench twin_filter``). Why the EKF and not
the unscented filter: the measurement model is a smooth piecewise cubic whose derivative the surface
gives exactly, the state has three components, and the filter must run at least 10 000 updates per
second per core so it never limits a fleet -- the UKF would evaluate the surface at seven sigma
points per update for no gain in accuracy on a model this close to linear over one frame's
uncertainty.

Gating: a frame whose innovation's squared Mahalanobis distance y' S^-1 y exceeds the chi-square
quantile ``gate_probability`` for its dimension does not update the state (a glitch frame: a
dropout, a knock); it is counted.

Consistency: that distance is the frame's normalised innovation squared (NIS), chi-square with m
degrees of freedom (m indicators) when the model and its noise are right. The mean over the last
``nis_window`` frames (a gated frame counting as the gate's quantile: a model that explains no frame
is not consistent) is reported with each estimate, and its two-sided ``nis_probability``
band: N times the mean of N independent NIS values is chi-square with N m degrees of freedom
(Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and Navigation*, 2001,
§5.4). Below the band the noise model overstates the scatter (the uncertainty is wider than it
needs to be); above it the model does not explain the data (a mismatch, or noise understated). A
model mismatch is the sliding mean above the one-sided ``mismatch_probability`` quantile (99.9 %).
:func:`rts_smooth` runs the Rauch-Tung-Striebel smoother over a whole log (the process model is
linear, so the standard RTS recursion applies). The filter's state serialises to JSON and continues
exactly (:meth:`StiffnessFilter.to_dict`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ._surface_kernel import value_and_slope
from .filter_settings import TWIN_INDICATORS, FilterSettings
from .surface import ResponseSurface

__all__ = [
    "TWIN_INDICATORS",
    "FilterSettings",
    "StiffnessFilter",
    "TwinEstimate",
    "chi2_band",
    "consistency_limits",
    "rts_smooth",
]


@dataclass(slots=True)
class TwinEstimate:
    """What the twin believes after one frame (DESIGN's TwinEstimate). The per-indicator values are
    arrays in the order of ``names``; the dict properties name them."""

    stiffness_dev_rel: float  # d
    stiffness_dev_sd: float
    stiffness_factor: float  # s = s_th (1 + d)
    thermal_factor: float  # s_th, the thermal path's prediction
    bias: float  # b
    names: tuple[str, ...]
    log_predicted: np.ndarray  # each indicator's log before the update
    measured_values: np.ndarray  # in the indicators' units
    norm: np.ndarray  # (log measured - log predicted) / its predicted sd
    log_sd: np.ndarray  # that sd: of each indicator's log, the state's and the noise's
    mahalanobis_sq: float  # the frame's NIS
    gated: bool
    nis_mean: float = math.nan  # over the last nis_window frames (NaN until there are that many)
    nis_band: tuple[float, float] = (math.nan, math.nan)  # its chi-square band
    mismatch_limit: float = math.nan  # the sliding NIS above which the model does not explain the frames

    @property
    def mismatch(self) -> float:
        """1 where the sliding mean NIS is above :attr:`mismatch_limit`, 0 where not, NaN before the
        window is full."""
        return math.nan if math.isnan(self.nis_mean) else float(self.nis_mean > self.mismatch_limit)

    @property
    def consistency(self) -> float:
        """-1 where the sliding mean NIS is below its band, +1 above, 0 inside, NaN before the window is full."""
        if math.isnan(self.nis_mean):
            return math.nan
        lo, hi = self.nis_band
        return -1.0 if self.nis_mean < lo else (1.0 if self.nis_mean > hi else 0.0)

    @property
    def predicted(self) -> dict[str, float]:
        """Each indicator before the update, in its unit."""
        return dict(zip(self.names, np.exp(self.log_predicted).tolist(), strict=True))

    @property
    def residual(self) -> dict[str, float]:
        """Measured - predicted, in the indicators' units."""
        return dict(zip(self.names, (self.measured_values - np.exp(self.log_predicted)).tolist(), strict=True))

    @property
    def residual_norm(self) -> dict[str, float]:
        return dict(zip(self.names, self.norm.tolist(), strict=True))

    @property
    def predicted_log_sd(self) -> dict[str, float]:
        return dict(zip(self.names, self.log_sd.tolist(), strict=True))


def _chi2_quantile(p: float, dof: int) -> float:
    """``scipy.stats.chi2.ppf(p, dof)``, which is this expression, without importing scipy.stats
    (about 1 s of every process's start)."""
    from scipy.special import gammaincinv

    return float(2.0 * gammaincinv(dof / 2.0, p))


def chi2_band(n: int, dof: int, probability: float = 0.95) -> tuple[float, float]:
    """The two-sided `probability` band of the mean of `n` independent chi-square(`dof`) values
    (n times the mean is chi-square with n dof degrees of freedom).

    >>> [round(v, 3) for v in chi2_band(20, 3)]
    [2.024, 4.165]
    """
    tail = (1.0 - probability) / 2.0
    return _chi2_quantile(tail, n * dof) / n, _chi2_quantile(1.0 - tail, n * dof) / n


def consistency_limits(settings: FilterSettings) -> tuple[tuple[float, float], float]:
    """The sliding mean NIS's two-sided ``nis_probability`` band and the model-mismatch limit (its
    one-sided ``mismatch_probability`` quantile) for `settings`' window and indicators."""
    m, n = len(settings.indicators), settings.nis_window
    return chi2_band(n, m, settings.nis_probability), _chi2_quantile(settings.mismatch_probability, n * m) / n


@dataclass
class StiffnessFilter:
    """The EKF of the module docstring over one gearbox's response surface."""

    surface: ResponseSurface
    settings: FilterSettings = field(default_factory=FilterSettings)
    state: dict[str, Any] | None = None  # a :meth:`to_dict` to continue from

    def __post_init__(self) -> None:
        s = self.settings
        self._cols = np.array([self.surface.index(n) for n in s.indicators])
        self._coef = self.surface.coefficients(self._cols)
        grid = self.surface.grid
        self._speeds, self._torques = (np.asarray(v, dtype=np.float64) for v in (grid.speeds_rpm, grid.torques_nm))
        self._nodes = np.asarray(grid.stiffness_factors, dtype=np.float64)
        m = len(self._cols)
        self._r = np.diag(s.noise**2)
        self._eye = np.eye(3)
        self._offset = s.offset
        self._gate = _chi2_quantile(s.gate_probability, m)
        self.nis_band, self.mismatch_limit = consistency_limits(s)
        self._nis: deque[float] = deque(maxlen=s.nis_window)
        self._transitions: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._h = np.zeros((m, 3))
        self._h[:, 2] = 1.0
        self.t_ns: int | None = None
        self.updates = 0
        self.gated = 0
        if self.state is None:
            self._x = np.zeros(3)
            self._p = np.diag([s.dev_sd**2, s.rate_sd**2, s.bias_sd**2])
        else:
            self._x = np.asarray(self.state["x"], dtype=np.float64).reshape(3).copy()
            self._p = np.asarray(self.state["P"], dtype=np.float64).reshape(3, 3).copy()
            self.t_ns = self.state["t_ns"]
            self.updates, self.gated = int(self.state["updates"]), int(self.state["gated"])
            self._nis.extend(float(v) for v in self.state.get("nis", []))

    # ------------------------------------------------------------------ state
    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    @property
    def P(self) -> np.ndarray:  # noqa: N802 - the filter's own name
        return self._p.copy()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready state: the filter continues exactly from it (``StiffnessFilter(surface,
        settings, state=...)``)."""
        return {"x": self._x.tolist(), "P": self._p.tolist(), "t_ns": self.t_ns, "updates": self.updates,
                "gated": self.gated, "settings": asdict(self.settings), "surface": self.surface.key,
                "nis": list(self._nis)}  # fmt: skip

    # ------------------------------------------------------------------ one frame
    def transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(F, Q) over `dt` seconds (the last few kept: frames come at a steady hop)."""
        cached = self._transitions.get(dt)
        if cached is not None:
            return cached
        s = self.settings
        f = np.array([[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        q = s.q_rate * np.array([[dt**3 / 3, dt**2 / 2, 0.0], [dt**2 / 2, dt, 0.0], [0.0, 0.0, 0.0]])
        q[0, 0] += s.q_dev * dt
        q[2, 2] += s.q_bias * dt
        if len(self._transitions) > 8:
            self._transitions.clear()
        self._transitions[dt] = (f, q)
        return f, q

    def predict(self, t_ns: int) -> None:
        """Propagate the state to `t_ns` (the first frame only sets the clock): x = F x, P = F P F' + Q."""
        if self.t_ns is not None:
            dt = max((t_ns - self.t_ns) * 1e-9, 0.0)
            f, q = self.transition(dt)
            self._x = f @ self._x
            self._p = f @ self._p @ f.T + q
        self.t_ns = t_ns

    def step(
        self, t_ns: int, measured: Sequence[float], *, speed_rpm: float, torque_nm: float, thermal_factor: float
    ) -> TwinEstimate:
        """Predict to `t_ns`, then update with the frame's `measured` indicators (in the order of
        ``settings.indicators``; a NaN or non-positive value leaves that frame out) at its operating
        point and the thermal path's stiffness factor."""
        self.predict(t_ns)
        x, p, r = self._x, self._p, self._r
        d, b = float(x[0]), float(x[2])
        value, slope = value_and_slope(self._coef, self._speeds, self._torques, self._nodes, float(speed_rpm),
                                       float(torque_nm), thermal_factor * (1.0 + d))  # fmt: skip
        hx = value + b + self._offset
        h = self._h.copy()
        h[:, 0] = slope * thermal_factor
        y_lin = np.asarray(measured, dtype=np.float64)
        pht = p @ h.T
        s_mat = h @ pht + r
        if not (np.isfinite(y_lin).all() and (y_lin > 0).all()):
            return self._estimate(thermal_factor, y_lin, hx, np.full(len(y_lin), math.nan), s_mat.diagonal(), math.nan, False)
        # the EKF update in the Joseph form, P = (I - KH) P (I - KH)' + K R K' (module docstring)
        si = np.linalg.inv(s_mat)
        k = pht @ si
        innov = np.log(y_lin) - hx
        d2 = float(innov @ si @ innov)
        s_diag = s_mat.diagonal()
        norm = innov / np.sqrt(s_diag)
        gated = d2 > self._gate
        if gated:  # the glitch frame leaves the state as it was; its NIS counts, capped at the gate
            self.gated += 1
            self._nis.append(self._gate)
        else:
            ikh = self._eye - k @ h
            self._x = x + k @ innov
            self._p = ikh @ p @ ikh.T + k @ r @ k.T
            self.updates += 1
            self._nis.append(d2)
        return self._estimate(thermal_factor, y_lin, hx, norm, s_diag, d2, gated)

    def _estimate(self, thermal: float, y: np.ndarray, hx: np.ndarray, norm: np.ndarray, s_diag: np.ndarray,
                  d2: float, gated: bool) -> TwinEstimate:  # fmt: skip
        x, p = self._x, self._p
        d, b = float(x[0]), float(x[2])
        nis = self._nis
        mean = sum(nis) / len(nis) if len(nis) == nis.maxlen else math.nan
        return TwinEstimate(d, math.sqrt(max(float(p[0, 0]), 0.0)), thermal * (1.0 + d), thermal, b,
                            self.settings.indicators, hx, y, norm, np.sqrt(s_diag), d2, gated, mean, self.nis_band,
                            self.mismatch_limit)  # fmt: skip


def rts_smooth(xs: np.ndarray, ps: np.ndarray, fs: np.ndarray, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rauch-Tung-Striebel smoothing of a filtered run: the posterior states `xs` (n, 3) and
    covariances `ps` (n, 3, 3), with `fs`, `qs` the transition from step k to k + 1 (index k + 1
    holds it, as filterpy's :meth:`KalmanFilter.rts_smoother` reads it; index 0 is unused).

    The backward pass (Rauch, Tung and Striebel, AIAA J. 3(8), 1965; Simon, Optimal State
    Estimation, 2006, eq. 9.94): with the prior ``P⁻ = F P_k Fᵀ + Q`` of step k + 1, the gain
    ``K = P_k Fᵀ (P⁻)⁻¹``, then ``x_k += K (x_{k+1} − F x_k)`` and ``P_k += K (P_{k+1} − P⁻) Kᵀ``.
    Written out, in filterpy's order of operations (tests/test_kalman.py holds the two equal bit for
    bit): importing filterpy loads scipy.stats, about 1 s of every analysis's start."""
    x = np.array(xs, dtype=np.float64).reshape(len(xs), 3, 1)
    p = np.array(ps, dtype=np.float64)
    for k in range(len(x) - 2, -1, -1):
        f = fs[k + 1]
        prior = np.dot(np.dot(f, p[k]), f.T) + qs[k + 1]
        gain = np.dot(np.dot(p[k], f.T), np.linalg.inv(prior))
        x[k] += np.dot(gain, x[k + 1] - np.dot(f, x[k]))
        p[k] += np.dot(np.dot(gain, p[k + 1] - prior), gain.T)
    return x.reshape(len(xs), 3), p
