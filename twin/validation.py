"""A truth the Kalman twin does not share: rig runs simulated with the loaded tooth contact, perturbed
bearings and housing, a drifting sensor and real-rig scatter, for ``gearwatch twin validate``.

The twin's response surface and the rig simulator both run the contact-ratio stiffness series of
:func:`twin.rig_twin.rig_pair`; a filter tested on that simulator is tested against itself. The
truth here differs in structure:

* the mesh is the loaded tooth contact (:mod:`twin.contact`, :func:`twin.studies.loaded_pair`):
  ISO 10300's single-pair stiffness across 64 slices of the face, state-dependent engagement (the
  pairs outside the theoretical path engage when the loaded pair's deflection closes their gap),
  solved as it stands in the 8-DOF integrator; its mean loaded stiffness and its harmonics are its
  own, not ISO's c_gamma and the contact-ratio series;
* the thermal path may be off (E_t, the set-up temperature: the truth's, not the config's), the
  bearings stiffer or softer than the config says, the housing's transfer path may carry a
  resonance the twin lacks, the sensor's sensitivity may drift with temperature, and the mesh may
  truly lose stiffness (a ramp over the run's second half);
* every mesh harmonic scatters from segment to segment by :data:`SCATTER_LOG_SD`, log-normal, the
  window-to-window scatter measured on a real healthy recording.

:func:`truth_run` gives the run and, per segment, the true body temperature and mesh stiffness
factor, so the true stiffness deviation d_true of every window is known against whatever thermal
path the twin predicts with (:meth:`TruthRun.dev_at`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .dynamics import DynamicsSpec, eight_dof
from .errors import TwinError
from .geometry import GearDrawing
from .response import GearPairModel
from .rig import RigRun, RigRunSpec, _oil_temp, body_temperature_c, rig_scalars
from .rig_twin import _through_chain, period_coefficients, synthesize
from .sensor import AccelerometerChain
from .stiffness import iso10300_stiffness
from .thermal import THERMAL_RANGES, ThermalPath, thermal_mesh_stiffness

__all__ = ["CASE_KINDS", "SCATTER_LOG_SD", "TruthCase", "TruthRun", "default_cases", "housing_transfer", "truth_run"]

SCATTER_LOG_SD = 0.031
"""Window-to-window scatter of a healthy machine's vibration level, as a log SD: PRONOSTIA
(FEMTO-ST, IEEE PHM 2012) Learning_set Bearing3_1, ``../shared/testdata/run-to-failure``, the
vertical accelerometer's RMS over the first half of life (257 snapshots of 0.1 s, 10 s apart), from
successive differences (SD of the difference of log RMS / sqrt 2 = 0.0307; the horizontal one's is
0.075). A bearing rig, not a gear rig: the only real healthy recording of vibration level over time
in the test data."""

CASE_KINDS = ("fit", "structural")
"""``fit``: the twin's model is meant to explain the case (its thermal path off, a sensor drift the
common gain follows, a true mesh stiffness loss); ``structural``: a change the twin has no state for
(bearings, the housing's transfer path), which must be flagged as a model mismatch, never read as
stiffness."""


@dataclass(frozen=True, slots=True)
class TruthCase:
    """What the truth has that the config does not say (module docstring)."""

    name: str
    what: str
    kind: str = "fit"
    e_t: float | None = None  # the truth's thermal coefficient (None: the config's)
    setup_temp_offset_k: float = 0.0  # the truth's set-up temperature minus the config's
    bearing_factor: float = 1.0  # the truth's bearing stiffness over the config's
    housing_mode_hz: float | None = None  # a housing resonance in the transfer path the twin lacks
    housing_mode_gain: float = 1.0  # its peak gain over the path's, at the mode
    sensor_drift_per_k: float = 0.0  # the accelerometer's sensitivity drift (1/K)
    stiffness_loss: float = 0.0  # a true mesh stiffness loss, ramped in over the run's second half

    def __post_init__(self) -> None:
        if self.kind not in CASE_KINDS:
            raise TwinError(f"a validation case's kind must be one of {CASE_KINDS} (got {self.kind!r})")
        if not (self.bearing_factor > 0 and 0 <= self.stiffness_loss < 1):
            raise TwinError("the bearing factor must be > 0 and the stiffness loss in [0, 1)")

    def loss_at(self, t_s: np.ndarray, duration_s: float) -> np.ndarray:
        """The true stiffness loss at times `t_s`: 0 over the first half, then a linear ramp to
        :attr:`stiffness_loss` at the end."""
        half = 0.5 * duration_s
        return self.stiffness_loss * np.clip((np.asarray(t_s, dtype=np.float64) - half) / half, 0.0, 1.0)


def default_cases(path: ThermalPath) -> list[TruthCase]:
    """The harness's cases for a gearbox whose config has the thermal path `path`: the truth as
    configured (but the loaded contact), its thermal parameters off, bearings at x0.67 and x1.5 of
    the config's (the research notes' 1e8-1e9 N/m range spans more), a housing resonance in the
    transfer path at 1 kHz (paper b's 800-1200 Hz band), a sensor drift of 1e-3/K, a true 10 % mesh
    stiffness loss."""
    e_t = min(2.5 * path.e_t, THERMAL_RANGES["e_t"][1])
    setup = min(path.setup_temp_c + 8.0, THERMAL_RANGES["setup_temp_c"][1])
    return [
        TruthCase("as_configured", "the config's thermal path and parts, the loaded tooth contact"),
        TruthCase("e_t_off", f"E_t {e_t:g} in the truth, {path.e_t:g} in the config", e_t=e_t),
        TruthCase(
            "setup_temp_off",
            f"the set-up temperature {setup:g} degC in the truth, {path.setup_temp_c:g} in the config",
            setup_temp_offset_k=setup - path.setup_temp_c,
        ),
        TruthCase("bearings_soft", "bearings 0.67 x the config's stiffness", kind="structural", bearing_factor=0.67),
        TruthCase("bearings_stiff", "bearings 1.5 x the config's stiffness", kind="structural", bearing_factor=1.5),
        TruthCase(
            "housing_mode",
            "a housing resonance the config does not have: 1000 Hz (Q 5, gain 2) in the transfer path",
            kind="structural",
            housing_mode_hz=1000.0,
            housing_mode_gain=2.0,
        ),
        TruthCase("sensor_drift", "the accelerometer's sensitivity drifting +1e-3/K", sensor_drift_per_k=1e-3),
        TruthCase("stiffness_loss", "a true 10 % mesh stiffness loss over the second half", stiffness_loss=0.10),
    ]


@dataclass(frozen=True, slots=True)
class TruthRun:
    """A truth run and what the twin should find in it: per segment centre (s), the true body
    temperature and the truth's mesh stiffness factor s_truth (1 - loss) over the thermal path's
    reference stiffness, from which :meth:`dev_at` gives d_true against any thermal path the twin
    predicts with (its calibrated one). ``contact_over_series`` is the loaded contact's mean loaded
    stiffness over the stiffness the twin's surface takes for d = 0 (a constant offset a
    calibration's indicator offsets absorb: vibration cannot tell it from the transfer path)."""

    run: RigRun
    centres_s: np.ndarray
    body_temp_c: np.ndarray
    truth_factor: np.ndarray
    contact_over_series: float
    torque_nm: float
    drawing: GearDrawing
    expansion_per_k: float

    def dev_at(self, t_s: np.ndarray, path: ThermalPath) -> np.ndarray:
        """d_true at times `t_s` (s from the run's start) for a twin predicting with `path`:
        s_truth (1 - loss) / s_path - 1 at the true body temperature, interpolated between segments."""
        g = self.drawing.bevel_geometry()
        k_ref = iso10300_stiffness(g).mesh_stiffness_n_m
        predicted = np.array([thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=k_ref, pinion_torque_nm=self.torque_nm,
                                                     pinion_temp_c=float(b), expansion_per_k=self.expansion_per_k,
                                                     path=path).thermal_n_m / k_ref for b in self.body_temp_c])  # fmt: skip
        result: np.ndarray = np.interp(np.asarray(t_s, dtype=np.float64), self.centres_s, self.truth_factor / predicted - 1.0)
        return result


def housing_transfer(freq_hz: np.ndarray, mode_hz: float, gain: float, q: float = 5.0) -> np.ndarray:
    """A housing resonance in parallel with the transfer path: H = 1 + (gain - 1) (i r / Q) /
    (1 - r^2 + i r / Q), r = f / f_n: `gain` at the mode, 1 far below and far above it (a band-pass
    of half-power width f_n / Q added to the path)."""
    r = np.asarray(freq_hz, dtype=np.float64) / mode_hz
    band = (1j * r / q) / (1.0 - r * r + 1j * r / q)
    result: np.ndarray = 1.0 + (gain - 1.0) * band
    return result


def truth_run(
    drawing: GearDrawing,
    dynamics: DynamicsSpec,
    path: ThermalPath,
    spec: RigRunSpec,
    case: TruthCase,
    *,
    chain: AccelerometerChain | None = None,
    expansion_per_k: float = 11.6e-6,
    segment_s: float = 1.0,
    harmonics: int = 30,
    scatter_log_sd: float = SCATTER_LOG_SD,
) -> TruthRun:
    """`spec` simulated with the truth of `case` (module docstring) on the pair `drawing` whose config
    says `dynamics` and `path`; the sensor `chain` of the config with the case's drift."""
    from .studies import loaded_pair

    rng = np.random.default_rng(spec.seed)
    g = drawing.bevel_geometry()
    truth_dyn = dataclasses.replace(dynamics, bearing_stiffness_n_m=dynamics.bearing_stiffness_n_m * case.bearing_factor)
    truth_path = dataclasses.replace(
        path,
        e_t=path.e_t if case.e_t is None else case.e_t,
        setup_temp_c=path.setup_temp_c + case.setup_temp_offset_k,
    )
    gear_torque = spec.torque_nm * drawing.ratio
    base = loaded_pair(drawing, truth_dyn, gear_torque_nm=gear_torque)
    assert base.contact is not None
    k_ref = iso10300_stiffness(g).mesh_stiffness_n_m  # the thermal path's reference (both models)
    twin_linear, _ = eight_dof(drawing, dynamics, torque_nm=spec.torque_nm)  # what the twin's d = 0 is
    centres = np.arange(0.5 * segment_s, max(spec.duration_s, segment_s), segment_s)
    losses = case.loss_at(centres, spec.duration_s)
    mesh_hz = spec.pinion_teeth * spec.speed_rpm / 60.0
    coefs, factors, bodies, k_first = [], [], [], 0.0
    for tc, loss in zip(centres, losses, strict=True):
        body = float(body_temperature_c(spec, np.array([tc]))[0])
        oil = float(_oil_temp(spec, np.array([tc]))[0])
        s_truth = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=k_ref, pinion_torque_nm=spec.torque_nm, pinion_temp_c=body,
                                         expansion_per_k=expansion_per_k, path=truth_path).thermal_n_m / k_ref  # fmt: skip
        k_single = base.contact.single_stiffness_n_m * s_truth * (1.0 - loss)
        contact = dataclasses.replace(base.contact, single_stiffness_n_m=k_single)
        damping = base.linear.mesh_damping_ratio * truth_path.mesh_damping_factor(oil)
        linear = dataclasses.replace(base.linear, mesh_damping_ratio=damping)
        pair = GearPairModel.with_contact(linear, contact, load_torque_nm=gear_torque, backlash_m=base.backlash_m,
                                          te_amplitude_m=base.excitation.te_amplitude_m)  # fmt: skip
        c = period_coefficients(pair, spec.speed_rpm, harmonics)
        if case.housing_mode_hz is not None:
            c = c * housing_transfer(mesh_hz * np.arange(1, len(c) + 1), case.housing_mode_hz, case.housing_mode_gain)
        c = c * np.exp(scatter_log_sd * rng.standard_normal(len(c)))
        coefs.append(c)
        factors.append(s_truth * (1.0 - loss))
        bodies.append(body)
        if not k_first:
            k_first = pair.linear.mesh_stiffness_n_m / (s_truth * (1.0 - loss))
    accel = synthesize(spec, centres, np.array(coefs), rng)
    sensor = dataclasses.replace(chain or AccelerometerChain(), sensitivity_drift_per_k=case.sensor_drift_per_k)
    accel = _through_chain(sensor, accel, spec)
    run = RigRun(spec, accel, rig_scalars(spec, rng), f"twin.validation loaded-contact truth, case {case.name}")
    return TruthRun(run, centres, np.array(bodies), np.array(factors), k_first / twin_linear.mesh_stiffness_n_m, spec.torque_nm,
                    drawing, expansion_per_k)  # fmt: skip
