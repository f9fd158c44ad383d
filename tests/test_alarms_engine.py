"""The alarm engine: ISA-18.2 states and transitions, and each piece of rule logic.

Expected values come from the definitions the rules state (docs/alarms.md): ISA-18.2 / IEC 62682
state names and transitions (survey section 4), an alert at ``value >= limit`` left only below
``limit - deadband``, delays in frame time, M of the last N windows, ISA-18.2's flood (more than
10 raised in 10 minutes, over when fewer than 5), the robust baseline median + k * 1.4826 * MAD.
Each test builds the frames so the expected time of each event is known in advance by hand.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from monitor.alarms.engine import AlarmEngine, AlarmInputs
from monitor.alarms.kernel import condition_levels, condition_levels_ref, new_state
from monitor.alarms.measures import LearnedLimits, Rate
from monitor.alarms.rules import AlarmRule, Limits, OperatingClass
from monitor.alarms.states import AlarmState, AlarmStatus

S = 1_000_000_000
HOP_S = 0.5  # frames every 0.5 s, like 1 s windows at 50 % overlap


def frames(values, *, t0_s=100.0, hop_s=HOP_S, **columns):
    n = len(values)
    t = (np.round((t0_s + hop_s * np.arange(n)) * S)).astype(np.int64)
    cols = {"x": np.asarray(values, dtype=float)}
    cols.update({k: np.asarray(v, dtype=float) for k, v in columns.items()})
    return AlarmInputs(t, [f"f#{i}" for i in range(n)], cols)


def rule(**kw):
    base = {"name": "r", "kind": "indicator", "input": "x", "limits": Limits(alert_high=6.0, danger_high=10.0)}
    base.update(kw)
    return AlarmRule(**base)


def run(r, inputs, state=None):
    engine = AlarmEngine("gb", {r.name: r}, state)
    return engine, engine.process(inputs)


def kinds(events):
    return [(round(e.time_ns / S - 100.0, 3), e.kind, e.state_after) for e in events]


# -- ISA-18.2 states ---------------------------------------------------------------------------


def test_every_isa_transition_of_the_state_machine():
    s = AlarmStatus()
    assert s.state() is AlarmState.NORMAL  # A
    assert s.condition_to(1)[1:] == (AlarmState.NORMAL, AlarmState.UNACKNOWLEDGED)  # A -> B
    assert s.acknowledge()[1:] == (AlarmState.UNACKNOWLEDGED, AlarmState.ACKNOWLEDGED)  # B -> C
    assert s.condition_to(0)[1:] == (AlarmState.ACKNOWLEDGED, AlarmState.NORMAL)  # C -> A
    s.condition_to(1)
    assert s.condition_to(0)[1:] == (AlarmState.UNACKNOWLEDGED, AlarmState.RTN_UNACKNOWLEDGED)  # B -> D
    assert s.condition_to(2)[0:3] == ("raise", AlarmState.RTN_UNACKNOWLEDGED, AlarmState.UNACKNOWLEDGED)  # D -> B
    s.condition_to(0)
    assert s.acknowledge()[1:] == (AlarmState.RTN_UNACKNOWLEDGED, AlarmState.NORMAL)  # D -> A
    # latching: B -> E on return to normal, E -> A on reset (acknowledge), E -> B on a new raise
    s = AlarmStatus(latching=True)
    s.condition_to(1)
    assert s.condition_to(0)[1:] == (AlarmState.UNACKNOWLEDGED, AlarmState.LATCHED)
    assert s.condition_to(1)[1:] == (AlarmState.LATCHED, AlarmState.UNACKNOWLEDGED)
    s.acknowledge()
    assert s.condition_to(0)[1:] == (AlarmState.ACKNOWLEDGED, AlarmState.LATCHED)  # C -> E
    assert s.acknowledge() == ("reset", AlarmState.LATCHED, AlarmState.NORMAL)
    # shelved (F), suppressed by design (G), out of service (H): each hides the condition and,
    # when left, the state follows the condition then
    for enter, leave, state in (
        (lambda a: a.shelve(None), lambda a: a.unshelve(), AlarmState.SHELVED),
        (lambda a: a.suppress(), lambda a: a.unsuppress(), AlarmState.SUPPRESSED),
        (lambda a: a.remove_from_service(), lambda a: a.return_to_service(), AlarmState.OUT_OF_SERVICE),
    ):
        a = AlarmStatus()
        a.condition_to(1)
        assert enter(a)[1:] == (AlarmState.UNACKNOWLEDGED, state)
        assert a.condition_to(2) is None  # hidden: no event
        assert a.condition_to(0) is None
        assert leave(a)[1:] == (state, AlarmState.NORMAL)  # the condition cleared while hidden
        enter(a)
        a.condition_to(2)
        assert leave(a)[1:] == (state, AlarmState.UNACKNOWLEDGED)  # active when it came back
        assert a.level == 2


def test_acknowledging_twice_and_unshelving_an_unshelved_alarm_change_nothing():
    s = AlarmStatus()
    assert s.acknowledge() is None
    assert s.unshelve() is None
    assert s.return_to_service() is None


def test_escalation_annunciates_again_and_deescalation_does_not():
    s = AlarmStatus()
    s.condition_to(1)
    s.acknowledge()
    assert s.condition_to(2) == ("escalate", AlarmState.ACKNOWLEDGED, AlarmState.UNACKNOWLEDGED)
    s.acknowledge()
    assert s.condition_to(1) == ("deescalate", AlarmState.ACKNOWLEDGED, AlarmState.ACKNOWLEDGED)


# -- rule logic through the engine -------------------------------------------------------------


def test_alert_then_danger_then_clear_at_the_window_that_crosses():
    v = [4.0] * 10 + [7.0] * 10 + [12.0] * 10 + [4.0] * 10
    _, ev = run(rule(), frames(v))
    assert kinds(ev) == [
        (5.0, "raise", "unacknowledged"),
        (10.0, "escalate", "unacknowledged"),
        (15.0, "clear", "rtn_unacknowledged"),
    ]
    assert (ev[0].value, ev[0].limit, ev[0].severity) == (7.0, 6.0, "alert")
    assert (ev[1].value, ev[1].limit, ev[1].severity) == (12.0, 10.0, "danger")
    assert ev[0].frame == "f#10"


def test_deadband_holds_the_alarm_until_the_value_is_below_limit_minus_deadband():
    # 6.0 raises; 5.8 is inside the 0.5 deadband (stays); 5.4 is below 5.5 (clears)
    v = [5.0, 6.0, 5.8, 5.9, 5.6, 5.4, 5.0]
    _, ev = run(rule(deadband=0.5), frames(v))
    assert kinds(ev) == [(0.5, "raise", "unacknowledged"), (2.5, "clear", "rtn_unacknowledged")]
    _, ev = run(rule(), frames(v))  # without a deadband, 5.8 clears at once
    assert kinds(ev)[:2] == [(0.5, "raise", "unacknowledged"), (1.0, "clear", "rtn_unacknowledged")]


def test_on_delay_needs_the_level_held_that_long_and_off_delay_likewise():
    v = [4.0] * 4 + [7.0] * 4 + [4.0] + [7.0] * 12 + [4.0] * 30
    _, ev = run(rule(on_delay_s=2.0, off_delay_s=5.0), frames(v))
    # 7.0 from t = 2.0 s for 2.0 s only (4 windows, the 4th at 3.5 s < 2.0 s on-delay); again
    # from 4.5 s: raised at 6.5 s; 4.0 from 10.5 s: cleared 5 s later
    assert kinds(ev) == [(6.5, "raise", "unacknowledged"), (15.5, "clear", "rtn_unacknowledged")]


def test_m_of_n_voting_ignores_single_spikes_and_raises_on_m_of_n():
    spikes = [4.0, 7.0, 4.0, 4.0, 7.0, 4.0, 4.0, 7.0, 4.0]
    _, ev = run(rule(vote=(2, 3)), frames(spikes))
    assert ev == []  # never two of three
    pairs = [4.0, 7.0, 4.0, 7.0, 4.0, 4.0, 4.0]
    _, ev = run(rule(vote=(2, 3)), frames(pairs))
    # the windows at 1.0 and 1.5 s make two of three; at 2.0 s only one of the last three is over
    assert kinds(ev) == [(1.5, "raise", "unacknowledged"), (2.0, "clear", "rtn_unacknowledged")]


def test_rate_of_change_limit_on_the_least_squares_slope():
    # a value rising 0.5 per hour, then 3 per hour; alert at 1 per hour over 60 s windows
    t_h = np.arange(400) * HOP_S / 3600
    v = np.where(t_h < 100 * HOP_S / 3600, 0.5 * t_h, 0.5 * t_h[100] + 3.0 * (t_h - t_h[100]))
    r = rule(measure=Rate(60.0), limits=Limits(alert_high=1.0))
    engine, ev = run(r, frames(v))
    # The least-squares slope over a window W of a ramp whose last s seconds steepen from a to b
    # is a + (b - a)(3 r^2 - 2 r^3), r = s / W (the integral of (x - W/2)(x - k)+ over the
    # window, times 12 / W^3). It passes 1 per hour at 3 r^2 - 2 r^3 = 0.2: r = 0.2871, 17.2 s
    # after the knee at t = 50 s.
    from scipy.optimize import brentq

    r_cross = brentq(lambda r: 3 * r**2 - 2 * r**3 - (1.0 - 0.5) / (3.0 - 0.5), 0.0, 1.0)
    assert [e.kind for e in ev] == ["raise"]
    assert ev[0].time_ns / S - 100.0 == pytest.approx(50.0 + 60.0 * r_cross, abs=HOP_S)
    assert engine.trace["r"][1][-1] == pytest.approx(3.0, rel=1e-9)  # the slope, per hour


def test_a_rate_rule_resumes_across_batches_and_from_a_state_saved_before_the_measure_kinds():
    # the slope's history is the measure kind's memory; a state saved by the engine before the
    # measure kinds were objects kept it as rate_t / rate_v. Resuming from either, cut where the
    # slope is rising through the limit, raises at the same window as one uninterrupted run.
    t_h = np.arange(400) * HOP_S / 3600
    v = np.where(t_h < 100 * HOP_S / 3600, 0.5 * t_h, 0.5 * t_h[100] + 3.0 * (t_h - t_h[100]))
    r = rule(measure=Rate(60.0), limits=Limits(alert_high=1.0))
    _, whole = run(r, frames(v))
    x = frames(v)
    engine, first = run(r, x.slice(0, 120))
    assert first == [] and len(engine.state_dict()["rules"]["r"]["memory"]["t"]) > 3
    saved = json.loads(json.dumps(engine.state_dict()))
    old = json.loads(json.dumps(saved))
    mem = old["rules"]["r"].pop("memory")
    old["rules"]["r"]["rate_t"], old["rules"]["r"]["rate_v"] = mem["t"], mem["v"]
    for state in (saved, old):
        _, rest = run(r, x.slice(120), state)
        assert [(e.kind, e.time_ns) for e in rest] == [(e.kind, e.time_ns) for e in whole]


def test_baseline_limits_are_median_plus_k_robust_sigma_and_ignore_outliers():
    rng = np.random.default_rng(3)
    base = 5.0 + 0.1 * rng.standard_normal(100)
    base[::10] = 50.0  # 10 % wild outliers in the learning period
    v = np.concatenate([base, np.full(20, 5.2), np.full(20, 6.0)])
    r = rule(limits=Limits(), learn=LearnedLimits(100, alert_k=4.0, danger_k=8.0))
    engine, ev = run(r, frames(v))
    clean = np.delete(base, np.s_[::10])
    b = engine.states()["r"]["baselines"]["all"]
    # outliers move the median by one rank and the MAD a little: the limit stays within 0.1 of
    # the clean sample's median + 4 sigma (5.4); the mean + 4 SD of the same data is 24.7
    mad_sigma = 1.482602218505602 * np.median(np.abs(base - np.median(base)))
    assert b["median"] == pytest.approx(np.median(base))
    assert b["sigma"] == pytest.approx(mad_sigma)
    assert b["median"] + 4 * b["sigma"] == pytest.approx(np.median(clean) + 4 * 0.1, abs=0.1)
    assert np.mean(base) + 4 * np.std(base) > 20
    assert [e.kind for e in ev] == ["raise"]
    assert ev[0].frame == "f#120"  # 6.0 raises, 5.2 does not
    assert engine.states()["r"]["not_evaluated"] == {"learning baseline": 100}


def test_operating_classes_have_their_own_limits_and_nothing_outside_them_is_evaluated():
    classes = (
        OperatingClass("slow", speed_rpm=(300, 900), limits=Limits(alert_high=3.0)),
        OperatingClass("fast", speed_rpm=(900, 1500), limits=Limits(alert_high=8.0)),
    )
    speed = [600] * 6 + [1200] * 6 + [1800] * 6 + [600] * 4
    v = [4.0] * 6 + [7.0] * 6 + [99.0] * 6 + [2.0] * 4
    r = rule(classes=classes, speed_column="speed_rpm", steady_pct=None)
    engine, ev = run(r, frames(v, speed_rpm=speed))
    # 4.0 is over the slow class's 3.0 (raised in the first window), 7.0 under the fast class's
    # 8.0 (cleared), 99.0 at 1800 rpm is outside every class (not evaluated: no event), 2.0 slow
    assert [(e.kind, e.op_class, e.frame) for e in ev] == [("raise", "slow", "f#0"), ("clear", "fast", "f#6")]
    assert engine.states()["r"]["not_evaluated"] == {"outside every class": 6}


def test_no_evaluation_while_the_speed_is_not_steady():
    speed = [1000, 1000, 1200, 1400, 1400, 1400]
    v = [7.0] * 6
    engine, ev = run(rule(speed_column="speed_rpm", steady_pct=5.0), frames(v, speed_rpm=speed))
    assert engine.states()["r"]["not_evaluated"] == {"not steady": 2}
    assert [e.frame for e in ev] == ["f#0"]


def test_startup_suppression_from_the_speed_rising_and_no_evaluation_while_stopped():
    speed = [0.0] * 4 + [1200.0] * 20
    v = [99.0] * 4 + [12.0] * 20  # stopped: the value means nothing; running: danger throughout
    r = rule(startup_s=3.0, speed_column="speed_rpm")
    engine, ev = run(r, frames(v, speed_rpm=speed))
    # started at t = 2.0 s: suppressed by design until 5.0 s, then the danger is annunciated
    assert kinds(ev) == [
        (2.0, "suppress", "suppressed_by_design"),
        (5.0, "unsuppress", "unacknowledged"),
    ]
    assert engine.status("r").level == 2
    assert engine.states()["r"]["not_evaluated"] == {"stopped": 4, "start-up": 6}


def test_shelving_expires_in_frame_time():
    v = [7.0] * 40
    engine = AlarmEngine("gb", {"r": rule()})
    first = engine.process(frames(v[:10]))
    assert [e.kind for e in first] == ["raise"]
    at = int(engine.last_time_ns)
    assert engine.shelve("r", at, 5.0)[0].state_after == "shelved"
    later = engine.process(frames(v[10:], t0_s=105.0))
    # shelved at 104.5 s for 5 s: expires with the first window at or after 109.5 s, and the
    # still-active alarm is annunciated again
    assert kinds(later) == [(9.5, "shelve_expired", "unacknowledged")]


def test_latched_alarm_stays_until_reset():
    v = [7.0] * 4 + [4.0] * 10
    engine, ev = run(rule(latch=True), frames(v))
    assert kinds(ev) == [(0.0, "raise", "unacknowledged"), (2.0, "clear", "latched")]
    assert engine.acknowledge("r", engine.last_time_ns)[0].kind == "reset"
    assert engine.status("r").state() is AlarmState.NORMAL


def test_out_of_service_alarm_raises_nothing():
    engine = AlarmEngine("gb", {"r": rule()})
    engine.remove_from_service("r", 0)
    assert engine.process(frames([12.0] * 10)) == []
    assert engine.return_to_service("r", engine.last_time_ns)[0].state_after == "unacknowledged"


def test_low_limits_raise_on_falling_values():
    v = [5.0] * 4 + [1.5] * 4 + [0.5] * 4 + [5.0] * 4
    r = rule(limits=Limits(alert_low=2.0, danger_low=1.0))
    _, ev = run(r, frames(v))
    assert [(e.kind, e.severity, e.direction, e.limit) for e in ev] == [
        ("raise", "alert", "low", 2.0),
        ("escalate", "danger", "low", 1.0),
        ("clear", "danger", "low", 1.0),
    ]


def test_flood_starts_above_ten_raises_in_ten_minutes_and_ends_below_five():
    # 12 rules each raised once, 10 s apart, then quiet for 15 minutes
    rules = {f"r{i}": rule(name=f"r{i}", input=f"x{i}") for i in range(12)}
    n = 2000
    cols = {}
    for i in range(12):
        x = np.full(n, 4.0)
        x[20 * (i + 1) :] = 7.0
        cols[f"x{i}"] = x
    t = (np.arange(n) * HOP_S * S).astype(np.int64)
    engine = AlarmEngine("gb", rules)
    ev = engine.process(AlarmInputs(t, [str(i) for i in range(n)], cols))
    flood = [(e.kind, e.time_ns / S, e.value) for e in ev if e.alarm == ""]
    # rule i is raised at window 20 (i + 1), i.e. at 10 (i + 1) s: the 11th raise (110 s) starts
    # the flood; it ends when fewer than 5 were raised in the last 600 s, when the 8th raise
    # (80 s) leaves the window at 680 s
    assert flood == [("flood_start", 110.0, 11.0), ("flood_end", 680.0, 4.0)]
    assert engine.floods == 1
    bad = engine.bad_actors()
    assert bad["total_raised"] == 12 and bad["top_share"] == pytest.approx(10 / 12)


def test_twice_analyzed_windows_are_not_evaluated_again():
    engine = AlarmEngine("gb", {"r": rule()})
    assert [e.kind for e in engine.process(frames([7.0] * 10))] == ["raise"]
    assert engine.process(frames([7.0] * 10)) == []
    assert engine.already_evaluated == 10


def test_frames_out_of_time_order_are_refused():
    x = frames([1.0, 2.0])
    with pytest.raises(ValueError, match="time order"):
        AlarmEngine("gb", {"r": rule()}).process(AlarmInputs(x.time_ns[::-1].copy(), x.frame_ids, x.columns))


def test_a_missing_input_is_counted_and_raises_nothing():
    engine, ev = run(rule(input="twin.s_b"), frames([7.0] * 5))
    assert ev == [] and engine.states()["r"]["not_evaluated"] == {"no value": 5}


# -- properties --------------------------------------------------------------------------------

_values = st.lists(st.floats(0.0, 15.0, allow_nan=False), min_size=1, max_size=120)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_values, st.just(0.0) | st.floats(0.01, 2.0))  # a deadband far above float rounding
def test_values_inside_the_deadband_never_toggle_the_state(tail, deadband):
    # once raised at 7.0, values in (alert - deadband, alert] never clear; values in the deadband
    # above from normal never raise
    r = rule(deadband=deadband)
    inside = [6.0 - deadband * 0.999 + (deadband * 0.998) * (x / 15.0) for x in tail]
    _, ev = run(r, frames([7.0, *inside]))
    assert [e.kind for e in ev] == ["raise"]
    _, ev = run(r, frames([4.0, *[min(v, 5.999) for v in inside]]))
    assert ev == []


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_values, st.integers(1, 119), st.integers(1, 3), st.floats(0.0, 3.0), st.floats(0.0, 3.0))
def test_a_stream_cut_anywhere_and_restarted_from_its_saved_state_gives_the_same_events(v, cut, m, on, off):
    r = rule(vote=(m, 3), on_delay_s=on, off_delay_s=off, deadband=0.3, latch=bool(m % 2))
    whole = frames(v)
    _, expected = run(r, whole)
    cut = min(cut, len(v))
    engine = AlarmEngine("gb", {"r": r})
    got = engine.process(whole.slice(0, cut))
    saved = json.loads(json.dumps(engine.state_dict()))  # through JSON, as the store keeps it
    again = AlarmEngine("gb", {"r": r}, saved)
    got += again.process(whole.slice(cut))
    assert got == expected


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_values, st.integers(1, 3))
def test_replaying_the_events_gives_the_engines_final_state(v, m):
    engine, ev = run(rule(vote=(m, 3), latch=m == 2), frames(v))
    state = AlarmState.NORMAL
    for e in ev:
        assert e.state_before == state  # each event starts where the one before ended
        state = AlarmState(e.state_after)
    assert state is engine.status("r").state()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.floats(-12.0, 12.0, allow_nan=False) | st.just(math.nan), min_size=1, max_size=80),
    st.integers(1, 4),
    st.integers(0, 3),
    st.integers(0, 3),
    st.floats(0.0, 1.0),
)
def test_compiled_condition_kernel_equals_the_python_reference(v, n, on, off, deadband):
    x = np.asarray(v)
    t = np.arange(len(x), dtype=np.int64) * (S // 2)
    ok = np.isfinite(x)
    limits = np.tile([3.0, 6.0, -3.0, -6.0], (len(x), 1))
    limits[::7, 1] = math.nan  # some windows without a danger level
    m = max(1, n - 1)
    kw = {"deadband": deadband, "vote_m": m, "on_delay_ns": on * S // 2, "off_delay_ns": off * S // 2}
    s1, r1 = new_state(n)
    s2, r2 = new_state(n)
    fast = condition_levels(x, t, ok, limits, state=s1, ring=r1, **kw)
    slow = condition_levels_ref(x, t, ok, limits, state=s2, ring=r2, **kw)
    assert fast.tolist() == slow.tolist()
    assert s1.tolist() == s2.tolist() and r1.tolist() == r2.tolist()
