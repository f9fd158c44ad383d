"""Calibration of the thermal path to healthy runs: bounded least squares of the measured indicators
against the twin's response surface.

For each frame i (speed n_i, pinion torque T_i, body temperature theta_i) and indicator k, the model
is log y_ik = S_k(n_i, T_i, s_th(theta_i, T_i; p)) + g, with S the response surface
(:mod:`twin.surface`), s_th the thermal path's stiffness factor (:mod:`twin.thermal`) at the
parameters p (E_t and the set-up temperature, each inside :data:`twin.thermal.THERMAL_RANGES`) and g
a log sensor gain. The path's third parameter, the oil film's share of the mesh damping, is not
fitted here: the response surface has the mesh stiffness as its axis, not the damping, so the runs
cannot tell it; it stays at the config's value. scipy's ``least_squares`` (trust
region reflective, bounded) minimises the residuals over ``noise_rel``; the parameters' covariance
is (J'J)^-1 scaled by the residuals' variance at the optimum, so each comes with a standard
deviation -- large where the runs cannot tell two parameters apart (E_t and the set-up temperature
both set the stiffness's fall with temperature; runs at several torques separate them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import TwinError
from .geometry import BevelGeometry
from .stiffness import iso10300_stiffness
from .surface import ResponseSurface, piecewise_cubic
from .thermal import THERMAL_RANGES, ThermalPath, thermal_mesh_stiffness

__all__ = ["CALIBRATED", "Calibration", "calibrate_thermal_path", "overlay_toml"]

CALIBRATED = ("e_t", "setup_temp_c")
GAIN_BOUNDS = (-0.7, 0.7)  # log gain: a sensor sensitivity within a factor of 2


@dataclass(frozen=True, slots=True)
class Calibration:
    """The fitted thermal path with what the fit says about it."""

    path: ThermalPath
    gain: float  # the sensor gain exp(g)
    sd: dict[str, float]  # each parameter's standard deviation (gain: of exp(g))
    residual_rms: float  # of the log residuals: the relative misfit
    frames: int
    cost_start: float
    cost_end: float
    at_bounds: tuple[str, ...]

    def to_dict(self) -> dict[str, object]:
        return {"thermal_path": asdict(self.path), "gain": self.gain, "sd": self.sd, "residual_rms": self.residual_rms,
                "frames": self.frames, "cost_start": self.cost_start, "cost_end": self.cost_end,
                "at_bounds": list(self.at_bounds)}  # fmt: skip


def calibrate_thermal_path(
    surface: ResponseSurface,
    g: BevelGeometry,
    *,
    speed_rpm: ArrayLike,
    pinion_torque_nm: ArrayLike,
    body_temp_c: ArrayLike,
    measured: np.ndarray,
    indicators: Sequence[str] = ("rms", "mesh_h1_amp", "mesh_h2_amp"),
    start: ThermalPath | None = None,
    expansion_per_k: float = 11.6e-6,
    noise_rel: float = 0.03,
) -> Calibration:
    """Fit the thermal path's stiffness parameters and a sensor gain to frames (module docstring);
    `measured` is (frames, indicators) in the indicators' units."""
    from scipy.optimize import least_squares

    y = np.asarray(measured, dtype=np.float64)
    ok = np.all(np.isfinite(y) & (y > 0), axis=1) & (np.asarray(pinion_torque_nm) > 0) & (np.asarray(speed_rpm) > 0)
    if np.count_nonzero(ok) < 3:
        raise TwinError(f"calibration needs frames with a torque, a speed and positive indicators (got {np.count_nonzero(ok)})")
    n, tq, th = (np.asarray(a, dtype=np.float64)[ok] for a in (speed_rpm, pinion_torque_nm, body_temp_c))
    z = np.log(y[ok])
    cols = np.array([surface.index(k) for k in indicators])
    coef = surface.coefficients(cols)
    slices = [surface.slice_at(float(a), float(b), coef) for a, b in zip(n, tq, strict=True)]
    k_ref = iso10300_stiffness(g).mesh_stiffness_n_m
    base = start or ThermalPath()
    n_p = len(CALIBRATED)
    lo = [THERMAL_RANGES[p][0] for p in CALIBRATED] + [GAIN_BOUNDS[0]]
    hi = [THERMAL_RANGES[p][1] for p in CALIBRATED] + [GAIN_BOUNDS[1]]

    def model(x: np.ndarray) -> np.ndarray:
        path = base.with_values(**dict(zip(CALIBRATED, map(float, x[:n_p]), strict=True)))
        out: np.ndarray = np.empty_like(z)
        for i, ((c, nodes), torque, temp) in enumerate(zip(slices, tq, th, strict=True)):
            k_t = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=k_ref, pinion_torque_nm=float(torque),
                                         pinion_temp_c=float(temp), expansion_per_k=expansion_per_k, path=path)  # fmt: skip
            out[i] = piecewise_cubic(c, nodes, k_t.thermal_n_m / k_ref)[0]
        result: np.ndarray = out + x[n_p]
        return result

    def residuals(x: np.ndarray) -> np.ndarray:
        r: np.ndarray = ((z - model(x)) / noise_rel).ravel()
        return r

    x0 = np.array([getattr(base, p) for p in CALIBRATED] + [0.0])
    x0 = np.clip(x0, lo, hi)
    scale = np.array([hi[i] - lo[i] for i in range(n_p + 1)])
    res = least_squares(residuals, x0, bounds=(lo, hi), x_scale=scale, diff_step=1e-4)
    dof = max(res.fun.size - n_p - 1, 1)
    var = float(np.sum(res.fun**2)) / dof
    try:
        cov = np.linalg.pinv(res.jac.T @ res.jac) * var
    except np.linalg.LinAlgError:
        cov = np.full((n_p + 1, n_p + 1), math.nan)
    sd = {p: float(math.sqrt(max(cov[i, i], 0.0))) for i, p in enumerate(CALIBRATED)}
    sd["gain"] = float(math.exp(res.x[n_p]) * math.sqrt(max(cov[n_p, n_p], 0.0)))
    names = [*CALIBRATED, "gain"]
    at = tuple(p for i, p in enumerate(names) if min(abs(res.x[i] - lo[i]), abs(res.x[i] - hi[i])) < 1e-6 * scale[i])
    path = base.with_values(**dict(zip(CALIBRATED, map(float, res.x[:n_p]), strict=True)))
    misfit = float(np.sqrt(np.mean((z - model(res.x)) ** 2)))
    return Calibration(path, float(math.exp(res.x[n_p])), sd, misfit, int(np.count_nonzero(ok)),
                       float(0.5 * np.sum(residuals(x0) ** 2)), float(res.cost), at)  # fmt: skip


def overlay_toml(cal: Calibration, *, source: str) -> str:
    """A config overlay with the fitted ``[thermal]`` section (``--gearbox cfg --gearbox overlay``)."""
    p = cal.path
    sd = cal.sd
    return (
        f"# gearwatch twin calibrate: the thermal path fitted to {source}\n"
        f"# {cal.frames} frames, relative misfit {100 * cal.residual_rms:.2f} %, sensor gain {cal.gain:.4f} "
        f"(sd {sd['gain']:.4f})" + (f"; at the bounds: {', '.join(cal.at_bounds)}" if cal.at_bounds else "") + "\n"
        "[thermal]\n"
        f"e_t = {p.e_t:.6g}  # sd {sd['e_t']:.3g}\n"
        f"setup_temp_c = {p.setup_temp_c:.6g}  # sd {sd['setup_temp_c']:.3g}\n"
    )
