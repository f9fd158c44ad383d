"""Validation is the contract (issue 34): every alarm rule, retention and rating that `config check`
accepts runs in `serve` -- a replay of a 12 s rig log through the real service, its store and its
alarm engine -- without a stopped pipeline. Before, ``on_delay_s = 1e10`` passed the check and then
stopped monitoring with ``OverflowError: int too big to convert`` on the next frame.

The rules are drawn from the schema itself (monitor.config.schema.ALARM_KEYS, RETENTION_KEYS,
RATING_KEYS): each number at its bounds, just inside them, or anywhere between; the input of every
kind (indicator, slow signal, data quality, twin, ...). Overlays the check refuses are not run (and
are counted: most drawn ones must pass, or the test would prove nothing)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from monitor.alarms.rules import QUALITY_INPUTS, TWIN_INPUTS
from monitor.config import ConfigError, builtin_configs, load_config
from monitor.config.schema import ALARM_KEYS, RATING_KEYS, RETENTION_KEYS

GEARBOX = "scuffing-rig"
BIG = 1e300  # a number with no bound of its own: the largest the TOML writer is asked for
TRIED = {"drawn": 0, "accepted": 0}


def _number(key, integer=False):
    """A value the key's bounds allow: an edge (the bound itself where it is inclusive, just inside
    where it is not), a round or a huge number inside them, or anywhere between."""
    lo = key.ge if key.ge is not None else key.gt
    hi = key.le if key.le is not None else key.lt
    lo = -BIG if lo is None else lo
    hi = BIG if hi is None else hi
    open_lo, open_hi = key.gt is not None, key.lt is not None

    def inside(v):
        return (lo < v if open_lo else lo <= v) and (v < hi if open_hi else v <= hi)

    edges = [
        v for v in (lo, hi, lo + 1e-9 * max(1.0, abs(lo)), hi - 1e-9 * max(1.0, abs(hi)), 0.0, 1.0, 1e10, 1e308) if inside(v)
    ]
    if integer:
        lo_i, hi_i = int(max(lo, -(2**62))) + open_lo, int(min(hi, 2**62)) - open_hi
        return st.one_of(st.sampled_from(sorted({int(v) for v in edges if abs(v) < 2**62 and inside(int(v))} | {lo_i, hi_i})),
                         st.integers(lo_i, hi_i))  # fmt: skip
    return st.one_of(st.sampled_from(edges), st.floats(lo, hi, exclude_min=open_lo, exclude_max=open_hi, allow_nan=False,
                                                       allow_infinity=False))  # fmt: skip


def _value(key):
    if key.choices:
        return st.sampled_from(key.choices)
    if key.kind == "boolean":
        return st.booleans()
    if key.kind == "integer":
        return _number(key, integer=True)
    if key.kind == "numbers" and key.length == 2:
        return st.lists(st.integers(1, 20), min_size=2, max_size=2)
    return _number(key)


_INDICATORS = st.sampled_from(["rms", "kurtosis", "crest_factor", "mesh_h1_amp"])
_INPUTS = st.one_of(
    st.fixed_dictionaries({"indicator": _INDICATORS, "channel": st.just("accel_pinion")}),
    st.fixed_dictionaries({"signal": st.sampled_from(["speed", "oil_temp"])}),
    st.fixed_dictionaries({"quality": st.sampled_from([q for q in QUALITY_INPUTS if q != "silent"])}),
    st.fixed_dictionaries({"quality": st.just("silent"), "channel": st.just("accel_pinion")}),
    st.fixed_dictionaries({"twin": st.sampled_from(TWIN_INPUTS)}),
)


def _key(name):
    return next(k for k in ALARM_KEYS if k.name == name)


@st.composite
def overlays(draw):
    """A rule as a user writes one -- its input, fixed levels in order or a learned baseline, a
    vote or a run, a measure, delays -- each number anywhere in its schema bounds, edges included."""
    rule = dict(draw(_INPUTS))
    number = lambda name: draw(_number(_key(name)))  # noqa: E731
    if draw(st.booleans()):  # fixed levels, in their order (the check's rule: danger_low < alert_low < alert_high < danger_high)
        names = draw(st.lists(st.sampled_from(["danger_low", "alert_low", "alert_high", "danger_high"]), min_size=1,
                              max_size=4, unique=True))  # fmt: skip
        order = [n for n in ("danger_low", "alert_low", "alert_high", "danger_high") if n in names]
        values = sorted(draw(st.lists(st.sampled_from([-1e300, -1e10, -1.0, 0.0, 0.5, 1.0, 3.0, 1e10, 1e300])
                                      | st.floats(-1e300, 1e300), min_size=len(order), max_size=len(order), unique=True)))  # fmt: skip
        rule |= dict(zip(order, values, strict=True))
    else:  # a learned baseline
        if draw(st.booleans()):
            rule["baseline_windows"] = draw(st.integers(2, 10**6))
        else:
            rule["baseline_s"] = number("baseline_s")
        k = sorted(draw(st.lists(st.floats(1e-6, 1e6), min_size=2, max_size=2, unique=True)))
        rule |= {"alert_k": k[0], "danger_k": k[1], "baseline_side": draw(st.sampled_from(["high", "low", "both"]))}
    if draw(st.booleans()):
        m = draw(st.integers(1, 20))
        rule["vote"] = [m, draw(st.integers(m, 20))]
    elif draw(st.booleans()):
        rule["sustained_windows"] = draw(st.integers(1, 100))
    measure = draw(st.sampled_from(["value", "rate", "median", "ewma"]))
    rule["measure"] = measure
    if measure in ("median", "ewma"):
        rule["smooth_windows"] = draw(st.integers(1, 1000))
    if measure == "rate":
        rule["rate_window_s"] = number("rate_window_s")
    for name in ("on_delay_s", "off_delay_s", "startup_s", "deadband", "running_above_rpm", "steady_pct"):
        if draw(st.booleans()):
            rule[name] = number(name)
    if draw(st.booleans()):
        rule["latch"] = draw(st.booleans())
    sections = {"alarms.drawn": rule}
    for name, keys in (("retention", RETENTION_KEYS), ("rating", RATING_KEYS)):
        picked = {k.name: draw(_value(k)) for k in keys if draw(st.booleans())}
        if picked:
            sections[name] = picked
    return sections


def _toml(sections):
    def v(x):
        if isinstance(x, bool):
            return str(x).lower()
        if isinstance(x, str):
            return f'"{x}"'
        if isinstance(x, list):
            return "[" + ", ".join(v(i) for i in x) + "]"
        return repr(x)

    return "\n".join(f"[{name}]\n" + "".join(f"{k} = {v(x)}\n" for k, x in body.items()) for name, body in sections.items())


@pytest.fixture(scope="module")
def shared(tmp_path_factory, short_rig_log):
    return tmp_path_factory.mktemp("schema"), short_rig_log


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
          derandomize=True)  # fmt: skip
@given(sections=overlays())
def test_every_config_the_check_accepts_runs_in_serve_without_a_stopped_pipeline(shared, sections):
    from monitor.service.runtime import GearboxSpec, Service
    from monitor.service.sources import parse_source

    folder, log = shared
    TRIED["drawn"] += 1
    n = TRIED["drawn"]
    overlay = folder / f"overlay-{n}.toml"
    overlay.write_text(_toml(sections))
    try:
        config = load_config(builtin_configs()[GEARBOX], [overlay])
    except ConfigError:
        assume(False)
        return
    TRIED["accepted"] += 1
    service = Service([GearboxSpec((GEARBOX, str(overlay)), config)], [parse_source(f"replay://{log}?speed=0")],
                      db_path=str(folder / f"store-{n}.db"), http=None, exit_when_done=True)  # fmt: skip
    code = service.run()
    w = service.workers[GEARBOX]
    assert w.state.error is None and code == 0, (overlay.read_text(), w.state.error, service.source_errors)
    assert w.state.frames == 23  # 12 s of 1 s windows at 0.5 s hops: every frame evaluated
    assert "drawn" in w.engine.rules and all(math.isfinite(t) for t in [w.state.last_end_ns or 0])


def test_the_property_ran_on_configs_the_check_accepts():
    """The property above proves something only where the check passed most drawn configs (run
    after it: the file's order)."""
    if TRIED["drawn"] == 0:
        pytest.skip("the property test did not run in this process (a -k or a worker split)")
    assert TRIED["accepted"] >= 6, TRIED
