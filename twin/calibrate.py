"""Calibration of the thermal path to healthy runs: bounded least squares of the measured indicators
against the twin's response surface.

For each frame i (speed n_i, pinion torque T_i, body temperature theta_i) and indicator k, the model
is log y_ik = S_k(n_i, T_i, s_th(theta_i, T_i; p)) + o_k, with S the response surface
(:mod:`twin.surface`), s_th the thermal path's stiffness factor (:mod:`twin.thermal`) at the
parameters p (E_t and the set-up temperature, each inside :data:`twin.thermal.THERMAL_RANGES`) and
o_k each indicator's log offset: what of the rig the surface does not hold (the sensor's gain, the
transfer path to the housing at that harmonic, a mesh the surface's model draws differently). Their
mean is the sensor gain the fit reports. After the fit each indicator's residual SD is its noise,
the scatter the twin cannot explain; :func:`matched_noise` scales them to what the Kalman filter
needs to meet its own consistency test on these runs, and the filter takes them as its measurement
noise (the ``[twin]`` section of the overlay) -- so a filter after a calibration states the
uncertainty the runs show, not an assumed one. The path's third parameter, the oil film's share of the mesh damping, is not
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
from .filter_settings import TWIN_INDICATORS
from .geometry import BevelGeometry
from .stiffness import iso10300_stiffness
from .surface import ResponseSurface, piecewise_cubic
from .thermal import THERMAL_RANGES, ThermalPath, thermal_mesh_stiffness

__all__ = ["CALIBRATED", "Calibration", "calibrate_thermal_path", "matched_noise", "overlay_toml"]

CALIBRATED = ("e_t", "setup_temp_c")
OFFSET_BOUNDS = (-3.0, 3.0)  # log: an indicator within a factor of 20 of the surface's
QUIET_NOISE = 0.01  # a calibration whose every noise is under it has runs quieter than any real machine (a third of 3.1 %)
NOISE_FLOOR = 0.002  # the least noise a calibration sets (0.2 %: a window's RMS estimate at 20 kHz)


@dataclass(frozen=True, slots=True)
class Calibration:
    """The fitted thermal path with what the fit says about it."""

    path: ThermalPath
    gain: float  # the sensor gain exp(mean o_k)
    sd: dict[str, float]  # each parameter's standard deviation (gain: of exp(mean o_k))
    residual_rms: float  # of the log residuals: the relative misfit
    frames: int
    cost_start: float
    cost_end: float
    at_bounds: tuple[str, ...]
    indicators: tuple[str, ...] = ()
    offsets: tuple[float, ...] = ()  # o_k, log
    noise: tuple[float, ...] = ()  # each indicator's residual SD (log), at least NOISE_FLOOR

    def warnings(self) -> list[str]:
        """What the runs could not tell, in words (empty where the fit told everything it fits): a
        parameter whose SD is over half its range (E_t: over half its value too), and every
        indicator's noise under :data:`QUIET_NOISE` (runs without a real machine's scatter)."""
        out, untold = [], []
        for name in CALIBRATED:
            lo, hi, _ = THERMAL_RANGES[name]
            value, sd = getattr(self.path, name), self.sd.get(name, 0.0)
            if sd > 0.5 * (hi - lo) or (name == "e_t" and sd > 0.5 * value):
                untold.append(f"{name} {value:.3g} ± {sd:.2g} (range {lo:g}-{hi:g})")
        if untold:
            out.append(f"{' and '.join(untold)}: not told by these runs. E_t and the set-up temperature both set how the "
                       "stiffness falls as the pair warms; runs at two or more torques, each warming through its run, "
                       "tell them apart where the response surface follows the rig closely enough")  # fmt: skip
        if self.noise and max(self.noise) < QUIET_NOISE:
            out.append(f"every indicator's noise is under {100 * QUIET_NOISE:g} % (at most {100 * max(self.noise):.2g} %): "
                       "the runs scatter far less than a real machine's windows do (3.1 % on a real recording, "
                       "twin.validation.SCATTER_LOG_SD); simulated runs without that scatter? On a real rig the "
                       "filter would take its scatter for a model mismatch")  # fmt: skip
        return out

    def to_dict(self) -> dict[str, object]:
        return {"thermal_path": asdict(self.path), "gain": self.gain, "sd": self.sd, "residual_rms": self.residual_rms,
                "frames": self.frames, "cost_start": self.cost_start, "cost_end": self.cost_end,
                "at_bounds": list(self.at_bounds), "indicators": list(self.indicators), "offsets": list(self.offsets),
                "noise": list(self.noise), "warnings": self.warnings()}  # fmt: skip


def calibrate_thermal_path(
    surface: ResponseSurface,
    g: BevelGeometry,
    *,
    speed_rpm: ArrayLike,
    pinion_torque_nm: ArrayLike,
    body_temp_c: ArrayLike,
    measured: np.ndarray,
    indicators: Sequence[str] = TWIN_INDICATORS,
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
    n_p, m = len(CALIBRATED), len(cols)
    lo = [THERMAL_RANGES[p][0] for p in CALIBRATED] + [OFFSET_BOUNDS[0]] * m
    hi = [THERMAL_RANGES[p][1] for p in CALIBRATED] + [OFFSET_BOUNDS[1]] * m

    def model(x: np.ndarray) -> np.ndarray:
        path = base.with_values(**dict(zip(CALIBRATED, map(float, x[:n_p]), strict=True)))
        out: np.ndarray = np.empty_like(z)
        for i, ((c, nodes), torque, temp) in enumerate(zip(slices, tq, th, strict=True)):
            k_t = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=k_ref, pinion_torque_nm=float(torque),
                                         pinion_temp_c=float(temp), expansion_per_k=expansion_per_k, path=path)  # fmt: skip
            out[i] = piecewise_cubic(c, nodes, k_t.thermal_n_m / k_ref)[0]
        result: np.ndarray = out + x[n_p:]
        return result

    def residuals(x: np.ndarray) -> np.ndarray:
        r: np.ndarray = ((z - model(x)) / noise_rel).ravel()
        return r

    x0 = np.array([getattr(base, p) for p in CALIBRATED] + [0.0] * m)
    x0 = np.clip(x0, lo, hi)
    scale = np.array([hi[i] - lo[i] for i in range(n_p + m)])
    res = least_squares(residuals, x0, bounds=(lo, hi), x_scale=scale, diff_step=1e-4)
    dof = max(res.fun.size - n_p - m, 1)
    var = float(np.sum(res.fun**2)) / dof
    try:
        cov = np.linalg.pinv(res.jac.T @ res.jac) * var
    except np.linalg.LinAlgError:
        cov = np.full((n_p + m, n_p + m), math.nan)
    sd = {p: float(math.sqrt(max(cov[i, i], 0.0))) for i, p in enumerate(CALIBRATED)}
    gain_log = float(np.mean(res.x[n_p:]))
    mean_var = float(np.sum(cov[n_p:, n_p:])) / (m * m)  # var of the offsets' mean
    sd["gain"] = float(math.exp(gain_log) * math.sqrt(max(mean_var, 0.0)))
    names = [*CALIBRATED, *(f"offset:{k}" for k in indicators)]
    at = tuple(p for i, p in enumerate(names) if min(abs(res.x[i] - lo[i]), abs(res.x[i] - hi[i])) < 1e-6 * scale[i])
    path = base.with_values(**dict(zip(CALIBRATED, map(float, res.x[:n_p]), strict=True)))
    resid = z - model(res.x)
    misfit = float(np.sqrt(np.mean(resid**2)))
    frames = int(np.count_nonzero(ok))
    # each indicator's noise: its residual SD (matched_noise scales it to what the filter needs)
    per = np.sqrt(np.sum(resid**2, axis=0) / max(frames - (n_p + m) / m, 1.0))
    noise = tuple(float(max(v, NOISE_FLOOR)) for v in per)
    return Calibration(path, float(math.exp(gain_log)), sd, misfit, frames, float(0.5 * np.sum(residuals(x0) ** 2)),
                       float(res.cost), at, tuple(indicators), tuple(float(v) for v in res.x[n_p:]), noise)  # fmt: skip


def overlay_toml(cal: Calibration, *, source: str) -> str:
    """A config overlay with the fitted ``[thermal]`` section and the twin's measurement model
    (``[twin]``: each indicator's offset and noise) for ``--gearbox cfg --gearbox overlay``."""
    p = cal.path
    sd = cal.sd
    text = (
        f"# gearwatch twin calibrate: the thermal path fitted to {source}\n"
        f"# {cal.frames} frames, relative misfit {100 * cal.residual_rms:.2f} %, sensor gain {cal.gain:.4f} "
        f"(sd {sd['gain']:.4f})" + (f"; at the bounds: {', '.join(cal.at_bounds)}" if cal.at_bounds else "") + "\n"
        "[thermal]\n"
        f"e_t = {p.e_t:.6g}  # sd {sd['e_t']:.3g}\n"
        f"setup_temp_c = {p.setup_temp_c:.6g}  # sd {sd['setup_temp_c']:.3g}\n"
    )
    if cal.offsets:
        names = ", ".join(cal.indicators)
        text += (
            f"\n# the Kalman twin's measurement model: each indicator's ({names}) log offset from the response\n"
            "# surface and its noise, the residuals' SD after the fit\n"
            "[twin]\n"
            f"indicator_offsets = [{', '.join(f'{v:.6g}' for v in cal.offsets)}]\n"
            f"indicator_noise = [{', '.join(f'{v:.4g}' for v in cal.noise)}]\n"
        )
    return text


def matched_noise(
    surface: ResponseSurface,
    g: BevelGeometry,
    cal: Calibration,
    *,
    speed_rpm: ArrayLike,
    pinion_torque_nm: ArrayLike,
    body_temp_c: ArrayLike,
    measured: np.ndarray,
    end_ns: ArrayLike,
    groups: ArrayLike,
    expansion_per_k: float = 11.6e-6,
    iterations: int = 3,
) -> tuple[float, ...]:
    """The calibration's noise (each indicator's residual SD) scaled by one factor so that the
    Kalman filter, with the calibrated thermal path and offsets, meets its own consistency test on
    the calibration's frames: mean NIS = m (the number of indicators). The residual SDs hold model
    error the filter's states follow, so the filter's innovations are smaller than the residuals;
    the factor is the square root of mean NIS / m, found by a few fixed-point steps (NIS scales as
    1 / factor^2 where the noise dominates). One factor, not one per indicator: matching each
    indicator's innovations alone (covariance matching) drove two of three noises to the floor on the
    harness's truth, the states taking up what their noise gave away. The filter runs over each log
    (`groups`: one label per frame) from its prior. Bounded below by :data:`NOISE_FLOOR`."""
    from .kalman import FilterSettings, StiffnessFilter

    y = np.asarray(measured, dtype=np.float64)
    speed, torque, body = (np.asarray(a, dtype=np.float64) for a in (speed_rpm, pinion_torque_nm, body_temp_c))
    ends, labels = np.asarray(end_ns, dtype=np.int64), np.asarray(groups)
    ok = np.all(np.isfinite(y) & (y > 0), axis=1) & (torque > 0) & (speed > 0) & np.isfinite(body)
    k_ref = iso10300_stiffness(g).mesh_stiffness_n_m
    thermal = np.array([thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=k_ref, pinion_torque_nm=float(t),
                                               pinion_temp_c=float(b), expansion_per_k=expansion_per_k,
                                               path=cal.path).thermal_n_m / k_ref if o else math.nan
                        for t, b, o in zip(torque, body, ok, strict=True)])  # fmt: skip
    base = np.asarray(cal.noise, dtype=np.float64)
    m = len(base)
    factor = 1.0
    for _ in range(iterations):
        noise = np.maximum(base * factor, NOISE_FLOOR)
        settings = FilterSettings(indicators=cal.indicators, offsets=cal.offsets, noise_by_indicator=tuple(noise.tolist()))
        nis = []
        for label in dict.fromkeys(labels.tolist()):
            f = StiffnessFilter(surface, settings)
            rows = np.flatnonzero((labels == label) & ok)
            for i in rows[np.argsort(ends[rows], kind="stable")]:
                e = f.step(int(ends[i]), y[i], speed_rpm=float(speed[i]), torque_nm=float(torque[i]),
                           thermal_factor=float(thermal[i]))  # fmt: skip
                if not e.gated:
                    nis.append(e.mahalanobis_sq)
        if len(nis) < 3:
            break
        factor *= math.sqrt(float(np.mean(nis)) / m)
    return tuple(float(v) for v in np.maximum(base * factor, NOISE_FLOOR))
