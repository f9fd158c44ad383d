"""The Kalman twin's filter mechanics (twin.kalman): measurements drawn from the response surface
itself (twin.surface) with a known noise, so what is tested is the estimator -- the chi-square
distribution of its NIS where its noise is right (a theorem of the linear-Gaussian filter), coverage
of a known drift, glitch gating, a 10x noisier sensor, restart through JSON, the RTS smoother and
properties held by hypothesis. Whether the twin's model fits a gearbox it does not share is
tests/test_validation.py's (the loaded-contact truth of ``twin validate``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from monitor.config import builtin_configs, load_config
from twin.kalman import FilterSettings, StiffnessFilter, rts_smooth
from twin.surface import ResponseSurface, SurfaceGrid, build_surface


@pytest.fixture(scope="module")
def surface() -> ResponseSurface:
    cfg = load_config(builtin_configs()["scuffing-rig"])
    drawing, _, _, dynamics = cfg.twin_parts()
    grid = SurfaceGrid((400.0, 800.0, 1200.0, 1500.0), (20.0, 60.0, 100.0, 120.0), (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1))
    return build_surface(drawing, dynamics, grid, rate_hz=20000.0)


def _run(surf, truth, *, noise, settings_=None, seed=0, speed=1200.0, torque=60.0, thermal=0.9, gain=0.1, glitch=None,
         glitch_factor=3.0):  # fmt: skip
    """Frames every 0.5 s whose indicators the surface gives at the true stiffness factor, times a
    sensor gain, with log-normal noise; optionally one glitch frame (indicators x `glitch_factor`;
    NaN: the frame has no values)."""
    rng = np.random.default_rng(seed)
    f = StiffnessFilter(surf, settings_ or FilterSettings())
    cols = [surf.index(n) for n in f.settings.indicators]
    out = []
    for k, d in enumerate(truth):
        v, _ = surf.evaluate(speed, torque, thermal * (1 + d))
        z = np.exp(v[cols] + gain + noise * rng.standard_normal(len(cols)))
        if glitch is not None and k == glitch:
            z = z * glitch_factor
        e = f.step(int(k * 5e8), z, speed_rpm=speed, torque_nm=torque, thermal_factor=thermal)
        out.append((e.stiffness_dev_rel, e.stiffness_dev_sd, e.gated))
    return f, np.array(out)


def test_the_compiled_surface_evaluation_equals_the_reference(surface):
    """twin._surface_kernel.value_and_slope (the filter's every update) against the slow reference,
    ResponseSurface.slice_at + piecewise_cubic: inside the grid, on its nodes, clamped beyond its
    speeds and torques, extrapolated beyond its stiffness factors."""
    from twin._surface_kernel import value_and_slope
    from twin.surface import piecewise_cubic

    cols = np.array([surface.index(n) for n in FilterSettings().indicators])
    coef = surface.coefficients(cols)
    speeds, torques = (np.asarray(v, dtype=np.float64) for v in (surface.grid.speeds_rpm, surface.grid.torques_nm))
    nodes = np.asarray(surface.slice_at(speeds[0], torques[0])[1])
    points = [(sp, tq, x) for sp in (0.0, 400.0, 777.0, 1200.0, 1500.0, 1800.0) for tq in (-5.0, 20.0, 61.3, 120.0, 200.0)
              for x in (0.2, 0.5, 0.63, 0.9, 1.0, 1.1, 1.4)]  # fmt: skip
    for sp, tq, x in points:
        want = piecewise_cubic(*surface.slice_at(sp, tq, coef), x)
        got = value_and_slope(coef, speeds, torques, nodes, sp, tq, x)
        np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-12)


def test_a_saved_surface_loads_with_scipys_spline_coefficients_and_an_older_file_still_loads(surface, tmp_path):
    """The cache file keeps the CubicSpline coefficients beside the values (loading them skips
    scipy.interpolate's 0.5 s import); they are scipy's own, bit for bit, and a file written before
    (values only) computes them again."""
    from scipy.interpolate import CubicSpline

    surface.save(tmp_path / "s.npz")
    loaded = ResponseSurface.load(tmp_path / "s.npz")
    spline = CubicSpline(np.asarray(surface.grid.stiffness_factors), surface.values, axis=2)
    assert np.array_equal(loaded.coefficients(), np.transpose(spline.c, (2, 3, 1, 0, 4)))
    with np.load(tmp_path / "s.npz") as data:
        np.savez(tmp_path / "old.npz", values=data["values"], meta=data["meta"])
    old = ResponseSurface.load(tmp_path / "old.npz")
    assert np.array_equal(old.coefficients(), loaded.coefficients())
    assert old.evaluate(1000.0, 50.0, 0.83)[0].tolist() == surface.evaluate(1000.0, 50.0, 0.83)[0].tolist()


def test_the_written_out_update_equals_filterpys_extended_kalman_filter(surface):
    """twin.kalman writes the EKF's predict and Joseph-form update out over numpy (filterpy's update
    cost 40 of its 110 us in input checks and copies); filterpy's ExtendedKalmanFilter, the reference,
    takes the same frames -- a run of steady hops, an uneven one, a glitch the gate rejects and a
    frame without values -- and must hold the same state and NIS after every one."""
    from filterpy.kalman import ExtendedKalmanFilter

    from twin.kalman import _chi2_quantile

    settings = FilterSettings(noise_by_indicator=(0.05, 0.02, 0.03, 0.03, 0.08))
    ours = StiffnessFilter(surface, settings)
    ref = ExtendedKalmanFilter(dim_x=3, dim_z=5)
    ref.x = np.zeros((3, 1))
    ref.P = np.diag([settings.dev_sd**2, settings.rate_sd**2, settings.bias_sd**2])
    ref.R = np.diag(np.asarray(settings.noise_by_indicator) ** 2)
    gate = _chi2_quantile(settings.gate_probability, 5)
    cols = [surface.index(n) for n in settings.indicators]
    rng = np.random.default_rng(3)
    t_ns, last, gated_seen = 0, None, 0
    for k in range(60):
        t_ns += int(5e8 if k % 7 else 1.3e9)
        speed, torque, thermal = 1200.0 - 3 * k, 60.0 + k, 0.92 - 0.001 * k
        v, _ = surface.evaluate(speed, torque, thermal * 0.97)
        z = np.exp(v[cols] + 0.05 + 0.03 * rng.standard_normal(5))
        if k == 40:
            z = z * 4.0  # a knock: gated
        if k == 50:
            z[2] = math.nan  # a frame without a line: no update
        e = ours.step(t_ns, z, speed_rpm=speed, torque_nm=torque, thermal_factor=thermal)
        if last is not None:
            dt = (t_ns - last) * 1e-9
            ref.F, ref.Q = ours.transition(dt)
            ref.predict()
        last = t_ns
        d, b = float(ref.x[0, 0]), float(ref.x[2, 0])
        val, slope = surface.evaluate(speed, torque, thermal * (1 + d))
        hx = (val[cols] + b).reshape(-1, 1)
        h = np.zeros((5, 3))
        h[:, 0], h[:, 2] = slope[cols] * thermal, 1.0
        if np.isfinite(z).all():
            x0, p0 = ref.x, ref.P
            ref.update(np.log(z).reshape(-1, 1), lambda _x, h=h: h, lambda _x, hx=hx: hx)
            nis = float(ref.y.ravel() @ ref.SI @ ref.y.ravel())
            assert e.mahalanobis_sq == pytest.approx(nis, rel=1e-9)
            if nis > gate:
                ref.x, ref.P = x0, p0
                gated_seen += 1
            assert e.gated == (nis > gate)
        else:
            assert math.isnan(e.mahalanobis_sq)
        np.testing.assert_allclose(ours.x, ref.x.ravel(), rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(ours.P, ref.P, rtol=1e-9, atol=1e-18)
    assert gated_seen == 1 and ours.gated == 1 and ours.updates == 58


def test_the_surface_follows_the_twin_it_was_built_from(surface):
    # a softer mesh raises the housing RMS below the mesh mode (the loaded TE grows as 1/k): d log rms / d s < 0
    _, slope = surface.evaluate(1200.0, 60.0, 0.9)
    assert slope[surface.index("rms")] < 0
    # the mesh mode follows sqrt(k): d log f / d log s = 1/2 for a mesh-dominated mode, within 20 %
    _, dv = surface.evaluate(1200.0, 60.0, 1.0)
    assert 0.4 < dv[surface.index("mesh_mode_hz")] < 0.6


def test_a_known_stiffness_drift_stays_inside_the_2_sigma_band(surface):
    """A 15 % stiffness loss over 1000 s: the estimate is inside its 2-sigma band in at least 95 % of
    the frames (over five noise draws; each at least 90 %, a coverage being a statistic)."""
    truth = -0.15 * np.arange(2000) / 2000
    coverage = []
    for seed in range(5):
        f, est = _run(surface, truth, noise=0.03, seed=seed)
        coverage.append(float(np.mean(np.abs(est[:, 0] - truth) <= 2 * est[:, 1])))
        assert abs(f.x[2] - 0.1) < 0.02  # the sensor's gain is learned as the common bias
        assert f.gated == 0
    assert np.mean(coverage) >= 0.95 and min(coverage) >= 0.9, coverage


def test_the_nis_is_chi_square_where_the_noise_is_right_and_flags_it_where_not(surface):
    """NIS = y' S^-1 y of a filter whose model and noise are right is chi-square with m = 3 degrees of
    freedom per indicator (m = 5 here; Bar-Shalom, Li & Kirubarajan 2001, §5.4): over 1000 frames its
    mean lies in the 95 % band of chi2(5000) / 1000 = [4.80, 5.20]. With the noise 10x overstated
    (R = 100 x the truth's) the mean falls to about 0.05 and every full window says so (consistency -1)."""
    from twin.kalman import chi2_band

    def nis_of(noise_true: float, noise_model: float) -> tuple[float, list[float]]:
        rng = np.random.default_rng(3)
        f = StiffnessFilter(surface, FilterSettings(noise_rel=noise_model))
        cols = [surface.index(n) for n in f.settings.indicators]
        nis, flags = [], []
        for k in range(1000):
            v, _ = surface.evaluate(1200.0, 60.0, 0.9 * (1 - 0.03))
            z = np.exp(v[cols] + 0.1 + noise_true * rng.standard_normal(len(cols)))
            e = f.step(int(k * 5e8), z, speed_rpm=1200.0, torque_nm=60.0, thermal_factor=0.9)
            nis.append(e.mahalanobis_sq)
            flags.append(e.consistency)
        return float(np.mean(nis)), flags

    m = len(FilterSettings().indicators)
    lo, hi = chi2_band(1000, m)
    assert m == 5 and (lo, hi) == pytest.approx((4.80, 5.20), abs=0.01)
    mean, flags = nis_of(0.03, 0.03)
    assert lo <= mean <= hi
    assert np.nanmean(np.abs(flags)) < 0.1  # a 95 % band: about 5 % of the windows outside it
    mean, flags = nis_of(0.003, 0.03)
    assert mean < 0.1 and all(f == -1.0 for f in flags[25:])


def test_one_glitch_frame_does_not_move_the_estimate(surface):
    truth = np.full(400, -0.05)
    f, glitched = _run(surface, truth, noise=0.03, glitch=300)
    assert glitched[300, 2] and f.gated == 1
    moved = abs(glitched[300, 0] - glitched[299, 0])
    assert moved < 0.1 * glitched[299, 1]
    # the glitch left no trace: the run is the one where that frame had no values at all
    _, missing = _run(surface, truth, noise=0.03, glitch=300, glitch_factor=math.nan)
    assert np.array_equal(glitched[:, :2], missing[:, :2])


def test_a_ten_times_noisier_sensor_still_converges(surface):
    truth = -0.1 + 0.0 * np.arange(3000)
    noisy = FilterSettings(noise_rel=0.3)  # the sensor model says so: R grows with it
    _, est = _run(surface, truth, noise=0.3, settings_=noisy, seed=4)
    assert est[-1, 1] < 0.5 * noisy.dev_sd  # the uncertainty shrank
    assert abs(est[-1, 0] - truth[-1]) < 2 * est[-1, 1]
    assert np.mean(np.abs(est[-500:, 0] - truth[-500:]) <= 2 * est[-500:, 1]) >= 0.9


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.lists(
        st.tuples(
            st.floats(300.0, 1600.0), st.floats(10.0, 130.0), st.floats(0.5, 1.1), st.floats(-2.0, 2.0), st.floats(0.01, 5.0)
        ),
        min_size=1,
        max_size=40,
    )
)
def test_the_covariance_stays_symmetric_positive_definite(surface, frames):
    """Any sequence of operating points, thermal factors, measurement offsets (glitches included)
    and frame gaps keeps P symmetric positive definite."""
    f = StiffnessFilter(surface)
    t = 0
    cols = [surface.index(n) for n in f.settings.indicators]
    for speed, torque, thermal, offset, gap in frames:
        t += int(gap * 1e9)
        v, _ = surface.evaluate(speed, torque, thermal)
        f.step(t, np.exp(v[cols] + offset), speed_rpm=speed, torque_nm=torque, thermal_factor=thermal)
        p = f.P
        assert np.allclose(p, p.T, atol=1e-15 * max(1.0, float(np.abs(p).max())))
        assert np.all(np.linalg.eigvalsh(0.5 * (p + p.T)) > 0)


def test_the_filter_continues_exactly_after_a_restart_through_json(surface):
    truth = -0.1 * np.arange(300) / 300
    whole, est = _run(surface, truth, noise=0.03, seed=2)
    rng = np.random.default_rng(2)
    cols = [surface.index(n) for n in FilterSettings().indicators]
    f = StiffnessFilter(surface)
    got = []
    for k, d in enumerate(truth):
        if k == 137:  # a restart: the state through JSON, a new filter
            f = StiffnessFilter(surface, FilterSettings(), state=json.loads(json.dumps(f.to_dict())))
        v, _ = surface.evaluate(1200.0, 60.0, 0.9 * (1 + d))
        z = np.exp(v[cols] + 0.1 + 0.03 * rng.standard_normal(len(cols)))
        got.append(f.step(int(k * 5e8), z, speed_rpm=1200.0, torque_nm=60.0, thermal_factor=0.9).stiffness_dev_rel)
    assert got == pytest.approx(est[:, 0].tolist(), abs=1e-15)
    assert f.to_dict()["updates"] == whole.updates


def test_the_written_out_smoother_equals_filterpys_rts_smoother():
    """twin.kalman.rts_smooth writes the RTS backward pass out (importing filterpy loads scipy.stats,
    about 1 s of every analysis's start); filterpy's KalmanFilter.rts_smoother, the reference, takes
    the same filtered run -- uneven steps, so each transition differs -- and gives the same states
    and covariances, bit for bit."""
    from filterpy.kalman import KalmanFilter

    rng = np.random.default_rng(11)
    n = 40
    xs = rng.normal(0.0, 0.05, (n, 3))
    a = rng.normal(0.0, 0.02, (n, 3, 3))
    ps = a @ a.transpose(0, 2, 1) + np.eye(3) * 1e-4  # symmetric positive definite
    fs, qs = np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
    for k in range(n):
        dt = 0.5 if k % 5 else 1.7
        fs[k] = [[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        qs[k] = np.diag([1e-6 * dt, 1e-8 * dt, 1e-7 * dt])
    ours_x, ours_p = rts_smooth(xs, ps, fs, qs)
    ref_x, ref_p, _, _ = KalmanFilter(dim_x=3, dim_z=1).rts_smoother(xs.reshape(n, 3, 1), ps, Fs=list(fs), Qs=list(qs))
    assert np.array_equal(ours_x, np.asarray(ref_x).reshape(n, 3))
    assert np.array_equal(ours_p, np.asarray(ref_p))
    assert not np.array_equal(ours_x, xs)  # the smoother moved the states


def test_the_rts_smoother_beats_the_filter_offline(surface):
    truth = -0.1 * (1 - np.cos(np.linspace(0, math.pi, 1500))) / 2
    rng = np.random.default_rng(5)
    f = StiffnessFilter(surface, FilterSettings(q_dev=1e-5))
    cols = [surface.index(n) for n in f.settings.indicators]
    xs, ps, fs, qs = [], [], [], []
    for k, d in enumerate(truth):
        v, _ = surface.evaluate(1200.0, 60.0, 0.9 * (1 + d))
        z = np.exp(v[cols] + 0.1 + 0.05 * rng.standard_normal(len(cols)))
        f.step(int(k * 5e8), z, speed_rpm=1200.0, torque_nm=60.0, thermal_factor=0.9)
        fm, qm = f.transition(0.5)
        xs.append(f.x)
        ps.append(f.P)
        fs.append(fm)
        qs.append(qm)
    filtered = np.array(xs)
    smoothed, sp = rts_smooth(filtered, np.array(ps), np.array(fs), np.array(qs))
    err_f = np.sqrt(np.mean((filtered[100:, 0] - truth[100:]) ** 2))
    err_s = np.sqrt(np.mean((smoothed[100:, 0] - truth[100:]) ** 2))
    assert err_s < 0.7 * err_f
    assert np.all(sp[:, 0, 0] <= np.array(ps)[:, 0, 0] + 1e-15)  # smoothing never adds uncertainty
