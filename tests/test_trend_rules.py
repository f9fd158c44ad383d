"""Rules for a life's trend: smoothing (rolling median, EWMA), persistence (sustained_windows), a
baseline over a time span or a share of the life. References: pandas' rolling median and
span-EWMA (the slow reference implementations), the rules' own definitions (docs/alarms.md)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from monitor.alarms.engine import AlarmEngine, AlarmInputs
from monitor.alarms.measures import Ewma, LearnedLimits, RollingMedian
from monitor.alarms.rules import AlarmRule, Limits, life_span_rules
from monitor.config import ConfigError, load_config

S = 1_000_000_000


def _inputs(values, t0_s=0.0, hop_s=10.0):
    t = np.round((t0_s + hop_s * np.arange(len(values))) * S).astype(np.int64)
    return AlarmInputs(t, [f"f#{i}" for i in range(len(values))], {"x": np.asarray(values, dtype=float)})


@pytest.mark.parametrize("n", [1, 3, 7])
def test_the_rolling_median_is_pandas_over_batches(n):
    rng = np.random.default_rng(n)
    x = rng.normal(1.0, 0.3, 200)
    x[[5, 50, 51]] = np.nan  # a window without a value is left out, not counted
    m, memory = RollingMedian(n), {}
    got = np.concatenate([m.evaluate(memory, np.zeros(len(p), dtype=np.int64), p) for p in np.array_split(x, 7)])
    finite = pd.Series(x[np.isfinite(x)])
    ref = finite.rolling(n, min_periods=1).median().to_numpy()
    np.testing.assert_allclose(got[np.isfinite(x)], ref, rtol=1e-12)
    assert np.all(np.isnan(got[~np.isfinite(x)]))


@pytest.mark.parametrize("n", [2, 10])
def test_the_ewma_is_pandas_span_ewm_over_batches(n):
    x = np.random.default_rng(0).normal(0.0, 1.0, 150)
    m, memory = Ewma(n), {}
    got = np.concatenate([m.evaluate(memory, np.zeros(len(p), dtype=np.int64), p) for p in np.array_split(x, 4)])
    ref = pd.Series(x).ewm(span=n, adjust=False).mean().to_numpy()  # alpha = 2 / (span + 1)
    np.testing.assert_allclose(got, ref, rtol=1e-12)


def test_a_median_rule_does_not_raise_on_one_spike_and_raises_on_a_step():
    values = np.r_[np.ones(20), 9.0, np.ones(20), np.full(10, 9.0)]
    r = AlarmRule("r", "indicator", "x", limits=Limits(alert_high=5.0), measure=RollingMedian(5))
    events = AlarmEngine("gb", {"r": r}).process(_inputs(values))
    raises = [e for e in events if e.kind == "raise"]
    # the median of 5 passes 5 at the third window of the step: index 41 + 2
    assert [e.frame for e in raises] == ["f#43"]


def test_sustained_windows_is_a_vote_of_n_in_n(tmp_path):
    base = '[gearbox]\nid = "g"\n[sensors.a]\nkind = "accelerometer"\ntopic = "a"\nunit = "g"\nrate_hz = 25600\n'
    base += '[analysis]\nfeatures = ["time"]\n[alarms.r]\nindicator = "rms"\nchannel = "a"\nalert_high = 5.0\n'
    p = tmp_path / "c.toml"
    p.write_text(base + "sustained_windows = 4\n")
    assert load_config(p).alarms["r"].vote == (4, 4)
    p.write_text(base + "sustained_windows = 4\nvote = [2, 3]\n")
    with pytest.raises(ConfigError, match=r"\[alarms.r\] sustained_windows = 4: expected either sustained_windows or vote"):
        load_config(p)
    p.write_text(base + "smooth_windows = 3\n")
    with pytest.raises(ConfigError, match=r'no smooth_windows without measure = "median" or "ewma"'):
        load_config(p)
    p.write_text(base.replace("alert_high = 5.0", "alert_k = 3\nbaseline_s = 60\nbaseline_windows = 5"))
    with pytest.raises(ConfigError, match=r"one learning period"):
        load_config(p)


def test_a_baseline_over_a_time_span_learns_the_windows_in_it():
    # windows every 10 s; baseline_s = 300: the windows at 0 .. 290 s (30 of them) are the baseline
    rng = np.random.default_rng(4)
    x = np.r_[rng.normal(2.0, 0.1, 60), np.full(5, 4.0)]
    r = AlarmRule("r", "indicator", "x", learn=LearnedLimits(0, alert_k=6.0, span_s=300.0))
    engine = AlarmEngine("gb", {"r": r})
    half = _inputs(x)
    engine.process(half.slice(0, 17))  # the span ends in a later batch
    events = engine.process(half.slice(17))
    base = x[:30]
    med = float(np.median(base))
    sigma = 1.4826 * float(np.median(np.abs(base - med)))
    st = engine.states()["r"]
    assert st["baselines"]["all"]["median"] == pytest.approx(med, rel=1e-12)
    assert st["baselines"]["all"]["sigma"] == pytest.approx(sigma, rel=2e-6)  # the engine: 1 / Phi^-1(3/4) = 1.482602
    assert st["not_evaluated"]["learning baseline"] == 30
    assert [e.frame for e in events if e.kind == "raise"] == ["f#60"]
    assert math.isclose(events[0].limit, med + 6.0 * sigma, rel_tol=2e-6)


def test_a_share_of_life_is_a_span_offline_and_refused_live():
    r = AlarmRule("r", "indicator", "x", learn=LearnedLimits(0, alert_k=6.0, share=0.2))
    with pytest.raises(ValueError, match=r"baseline_share = 0\.2 is a share of a whole life, which only analyze knows"):
        AlarmEngine("gb", {"r": r})
    (fixed,) = life_span_rules({"r": r}, 5000.0).values()
    assert fixed.learn is not None and fixed.learn.span_s == pytest.approx(1000.0)
    AlarmEngine("gb", {"r": fixed})


def test_serve_refuses_a_share_of_life_at_start(tmp_path, capsys):
    from monitor.cli import main

    overlay = tmp_path / "share.toml"
    overlay.write_text('[alarms.share]\nindicator = "rms"\nchannel = "accel_horizontal"\nalert_k = 5\nbaseline_share = 0.1\n')
    assert main(["serve", "--gearbox", f"pronostia,{overlay}", "--source", f"replay://{tmp_path / 'none.mcap'}"]) == 2
    assert (
        "[alarms.share] baseline_share is a share of a whole life, which a live service does not know" in capsys.readouterr().err
    )


def test_a_restored_engine_tells_the_learned_levels_its_next_window_meets():
    # the dashboard's limits after a restart, before a new frame: a learned rule's levels come from
    # the stored baseline (median + k * 1.4826 * MAD of the first 20 windows), the fixed rule's from
    # its config, the rule still learning and the rule with classes have none yet
    from monitor.alarms.rules import OperatingClass

    rng = np.random.default_rng(7)
    x = rng.normal(2.0, 0.1, 40)
    learned = AlarmRule("learned", "indicator", "x", learn=LearnedLimits(20, alert_k=4.0, danger_k=6.0))
    slow = AlarmRule("slow", "indicator", "x", learn=LearnedLimits(100, alert_k=4.0))
    fixed = AlarmRule("fixed", "indicator", "x", limits=Limits(alert_high=5.0, danger_low=0.5))
    classes = AlarmRule("classes", "indicator", "x", limits=Limits(alert_high=5.0),
                        classes=(OperatingClass("fast", speed_rpm=(1000.0, 2000.0), limits=Limits(alert_high=6.0)),))  # fmt: skip
    rules = {r.name: r for r in (learned, slow, fixed, classes)}
    engine = AlarmEngine("gb", rules)
    engine.process(_inputs(x))
    restored = AlarmEngine("gb", rules, state=engine.state_dict())
    med = float(np.median(x[:20]))
    sigma = 1.4826 * float(np.median(np.abs(x[:20] - med)))
    got = restored.standing_levels("learned")
    assert got is not None
    np.testing.assert_allclose(got[:2], [med + 4.0 * sigma, med + 6.0 * sigma], rtol=2e-6)
    np.testing.assert_equal(restored.standing_levels("fixed"), (5.0, math.nan, math.nan, 0.5))  # NaN: not set
    assert restored.standing_levels("slow") is None and restored.standing_levels("classes") is None
    # and they are the levels the next window is evaluated against
    restored.process(_inputs([2.0], t0_s=400.0))
    np.testing.assert_allclose(restored.trace["learned"][2][-1], got, rtol=1e-12)
