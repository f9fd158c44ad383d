"""The remaining useful life (monitor.alarms.life): against analytic paths, a crack-growth truth
the models do not share, the PHM 2012 challenge's score, and across batches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from monitor.alarms.life import DegradationFit, LifeSettings, LifeTracker, phm2012_score, residual_life_h

H_NS = 3.6e12


def _times_h(hours: float, step_s: float) -> np.ndarray:
    return np.arange(0.0, hours * 3600.0, step_s) / 3600.0


def _track(settings: LifeSettings, t_h: np.ndarray, s: np.ndarray, batches: int = 1) -> tuple[LifeTracker, dict[str, np.ndarray]]:
    tracker = LifeTracker(settings)
    parts = []
    for chunk_t, chunk_s in zip(np.array_split(t_h, batches), np.array_split(s, batches), strict=True):
        tracker = LifeTracker(settings, tracker.state_dict())  # a restart between batches (--db)
        parts.append(tracker.step((chunk_t * H_NS).astype(np.int64), chunk_s))
    return tracker, {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def test_a_noise_free_exponential_path_gives_its_exact_crossing_time():
    # S(t) = phi + theta exp(beta (t - t0)) after t0 (MATLAB's exponential degradation model, eps = 0):
    # the threshold is reached at t0 + ln((thr - phi) / theta) / beta -- the analytic answer
    phi, theta, beta, t0, thr = 2.0, 0.05, 0.8, 10.0, 12.0
    t = _times_h(18.0, 300.0)
    s = phi + np.where(t > t0, theta * np.exp(beta * (t - t0)), 0.0)  # a steady healthy baseline (sigma: 1 % floor)
    settings = LifeSettings("x", thr, baseline_windows=60, onset_k=4.0, forget=1.0)
    tracker, out = _track(settings, t, s)
    t_fail = t0 + math.log((thr - phi) / theta) / beta
    late = np.flatnonzero(np.isfinite(out["life.rul_h"]) & (t < t_fail - 0.5) & (t > tracker.onset_ns / H_NS))
    assert len(late) > 20
    np.testing.assert_allclose(out["life.rul_h"][late], t_fail - t[late], rtol=0, atol=2e-3)  # 7 s
    # no scatter about the path: the interval closes on the estimate as the points add up (its
    # width left only by the weak prior, 0.13 h after five points)
    width = out["life.rul_high_h"][late] - out["life.rul_low_h"][late]
    assert width[0] > 10 * width[-1] and np.all(width[-20:] < 0.01)


def test_a_noise_free_linear_path_gives_its_exact_crossing_time():
    phi, k, t0, thr = 1.0, 0.4, 5.0, 5.0  # S = phi + k (t - t0): reaches thr at t0 + (thr - phi) / k = 15 h
    t = _times_h(14.0, 300.0)
    s = phi + np.maximum(t - t0, 0.0) * k
    settings = LifeSettings("x", thr, model="linear", baseline_windows=40, forget=1.0)
    _, out = _track(settings, t, s)
    ok = np.flatnonzero(np.isfinite(out["life.rul_h"]))
    assert len(ok) > 20
    np.testing.assert_allclose(out["life.rul_h"][ok], 15.0 - t[ok], rtol=0, atol=2e-3)


def _paris_life(seed: int, m: float = 3.0, step_s: float = 600.0) -> tuple[np.ndarray, np.ndarray, float, float]:
    """A bearing life whose indicator follows a Paris-law crack, da/dt = C a^(m/2) (m = 3, a
    steel's exponent), not an exponential: a(t) = (a0^(1 - m/2) - (m/2 - 1) C t)^(1 / (1 - m/2)),
    with 10 % lognormal scatter on the excess and additive sensor noise. Failure where the
    noise-free indicator reaches the threshold: known in closed form."""
    rng = np.random.default_rng(seed)
    phi, c, a0 = 1.0, 0.5, 1.0
    t0, rate = rng.uniform(20.0, 40.0), rng.uniform(0.05, 0.12)
    p, thr = 1.0 - m / 2.0, phi + 3.0
    a_fail = a0 + (thr - phi) / c
    t_fail = t0 + (a0**p - a_fail**p) / ((m / 2.0 - 1.0) * rate)
    t = _times_h(t_fail, step_s)
    grown = np.maximum(a0**p - (m / 2.0 - 1.0) * rate * np.maximum(t - t0, 0.0), 1e-9) ** (1.0 / p)
    s = phi + c * (grown - a0) * np.exp(rng.normal(0.0, 0.1, len(t))) + rng.normal(0.0, 0.03, len(t))
    return t, s, t_fail, thr


def test_the_exponential_model_forecasts_a_crack_growth_life_it_does_not_share():
    # 30 Paris-law lives; the RUL at 50, 70 and 90 % of each life's degradation (onset to failure).
    # Measured on this code: 90 % interval coverage 0.82, mean PHM 2012 score 0.52, median error
    # +5 % (early, the safe side); without forgetting (forget = 1, every point alike) the coverage
    # was 0.44: the exponential's curvature is not Paris's, and old points pin it
    covered, scores, errors = [], [], []
    for seed in range(30):
        t, s, t_fail, thr = _paris_life(seed)
        tracker, out = _track(LifeSettings("x", thr, baseline_windows=60, forget=0.95), t, s)
        assert tracker.onset_ns is not None
        t_on = tracker.onset_ns / H_NS
        for share in (0.5, 0.7, 0.9):
            i = int(np.searchsorted(t, t_on + share * (t_fail - t_on)))
            actual = t_fail - t[i]
            covered.append(out["life.rul_low_h"][i] <= actual <= out["life.rul_high_h"][i])
            scores.append(phm2012_score(actual, out["life.rul_h"][i]))
            errors.append(100.0 * (actual - out["life.rul_h"][i]) / actual)
    assert np.mean(covered) >= 0.75
    assert np.mean(scores) >= 0.45
    assert abs(np.median(errors)) <= 10.0


def test_before_the_onset_there_is_no_trend_and_a_fleet_prior_gives_the_survival_estimate():
    rng = np.random.default_rng(3)
    t = _times_h(3.0, 60.0)
    s = 1.0 + rng.normal(0.0, 0.02, len(t))
    _, out = _track(LifeSettings("x", 5.0, baseline_windows=30), t, s)
    assert np.all(out["life.onset"][np.isfinite(out["life.onset"])] == 0.0)
    assert np.all(np.isnan(out["life.rul_h"]))  # no degradation, no fleet: nothing to say
    _, out = _track(LifeSettings("x", 5.0, baseline_windows=30, prior_life_h=(2.0, 8.0)), t, s)
    # lives 2 h and 8 h: a lognormal of median sqrt(2 * 8) = 4 h; at age 0 the median residual life is it
    assert out["life.rul_h"][0] == pytest.approx(4.0, rel=1e-3)
    assert residual_life_h(0.0, (2.0, 8.0))[0] == pytest.approx(4.0, rel=1e-9)
    # it shrinks by less than the time that passed: surviving to 3 h says the life is longer
    assert 1.0 < out["life.rul_h"][-1] < 4.0


def test_the_phm_2012_score_is_the_challenges():
    # IEEE PHM 2012 challenge: Er = 100 (ActRUL - RUL^) / ActRUL; A = exp(-ln(0.5) Er / 5) for
    # Er <= 0 and exp(+ln(0.5) Er / 20) for Er > 0: half marks at 5 % late or 20 % early
    assert phm2012_score(100.0, 100.0) == 1.0
    assert phm2012_score(100.0, 105.0) == pytest.approx(0.5)
    assert phm2012_score(100.0, 80.0) == pytest.approx(0.5)
    assert phm2012_score(100.0, 110.0) == pytest.approx(0.25)
    assert phm2012_score(100.0, math.inf) == 0.0


def test_two_batches_continue_the_fit_as_one():
    t, s, _, thr = _paris_life(7)
    settings = LifeSettings("x", thr, baseline_windows=60, forget=0.95)
    _, one = _track(settings, t, s, batches=1)
    _, three = _track(settings, t, s, batches=3)
    for key in one:
        np.testing.assert_allclose(three[key], one[key], rtol=1e-9, equal_nan=True)


def test_the_posterior_is_the_least_squares_line_under_the_weak_prior():
    # the conjugate update against numpy's least squares on the same points (the slow reference)
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 4.0, 50)
    y = 0.3 + 1.7 * t + rng.normal(0.0, 0.1, 50)
    fit = DegradationFit("linear", 0.0)
    fit.update(t[:20], y[:20])
    fit.update(t[20:], y[20:])
    mean, _, a, b = fit.posterior()
    w, res, *_ = np.linalg.lstsq(np.stack([np.ones_like(t), t], axis=1), y, rcond=None)
    np.testing.assert_allclose(mean, w, rtol=1e-5)
    assert b / (a - 1.0) == pytest.approx(float(res[0]) / 48.0, rel=0.05)  # the residual variance


def test_a_straight_trend_forecast_crosses_where_the_line_does():
    from monitor.alarms.life import trend_forecast

    t_h = np.linspace(0.0, 2.0, 41)
    s_b = 2.5 - 0.5 * t_h  # S_B falling 0.5 per hour from 2.5: 1.0 at 3 h, one hour after the last window
    fc = trend_forecast((t_h * H_NS).astype(np.int64), s_b, 1.0, falling=True)
    assert fc is not None
    assert fc["slope_per_h"] == pytest.approx(-0.5, rel=1e-6)
    assert fc["hours"] == pytest.approx(1.0, abs=1e-3)
    rising = trend_forecast((t_h * H_NS).astype(np.int64), 2.0 + 0.1 * t_h, 1.0, falling=True)
    assert rising is not None and math.isinf(rising["hours"])  # heading away: never
    assert trend_forecast(np.array([0, 1]), np.array([1.0, 2.0]), 3.0) is None


def test_the_scuffing_forecast_says_when_s_b_reaches_1():
    from monitor.core.scuffing import scuffing_forecast

    t_h = np.linspace(0.0, 1.0, 61)
    s_b = 3.0 - 1.2 * t_h  # 1.8 at the last window, falling 1.2 per hour: 1 in 40 min
    oil = 60.0 + 12.0 * t_h
    fc = scuffing_forecast((t_h * H_NS).astype(np.int64), s_b, oil)
    assert fc["hours_to_s_b_below_1"] == pytest.approx(0.8 / 1.2, abs=1e-3)
    assert fc["oil_temp_slope_c_per_h"] == pytest.approx(12.0, rel=1e-4)  # the weak prior pulls 2e-5
    assert fc["windows"] == 15  # the last quarter of 61
    assert fc["words"].startswith("S_B falls below 1 in 0.67 h") and "the oil at +12 °C per hour" in fc["words"]
    # inside the config's oil range by then (72 + 12 x 0.67 = 80 degC): the forecast stands as it is
    inside = scuffing_forecast((t_h * H_NS).astype(np.int64), s_b, oil, (20.0, 100.0))
    assert inside["oil_temp_at_forecast_c"] == pytest.approx(72.0 + 12.0 * 0.8 / 1.2, abs=0.05)
    assert not inside["beyond_oil_range"] and inside["words"] == fc["words"]


def test_a_scuffing_forecast_past_the_oil_range_says_the_trend_does_not_hold():
    """The demo's run: oil 40 -> 80 degC in 60 s (2400 degC per hour), S_B falling with it. Its
    straight line reaches S_B = 1 in minutes, with the oil far past the config's 20-100 degC range
    by then: the forecast says so rather than standing as a scuffing warning."""
    from monitor.core.scuffing import scuffing_forecast

    t_s = np.linspace(0.0, 60.0, 121)
    oil = 40.0 + 40.0 * t_s / 60.0
    s_b = 6.0 - 1.5 * t_s / 60.0  # 4.5 at the end, falling 90 per hour: 1 in 2.3 min
    fc = scuffing_forecast((t_s * 1e9).astype(np.int64), s_b, oil, (20.0, 100.0))
    hours = 3.5 / 90.0  # the straight line's; the trend's weak prior on the slope pulls a one-minute span 2-3 %
    assert fc["hours_to_s_b_below_1"] == pytest.approx(hours, rel=0.05)
    assert fc["oil_temp_at_forecast_c"] == pytest.approx(80.0 + 2400.0 * hours, rel=0.05)  # about 173 degC
    assert fc["beyond_oil_range"]
    at = f"{fc['oil_temp_at_forecast_c']:.0f}"
    assert f"by then the oil would be at {at} °C, past the config's 20-100 °C range: the trend does not hold" in fc["words"]
