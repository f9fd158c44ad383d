"""The pipeline core: pushed item by item, it gives what ``analyze`` gives (DESIGN: one code path)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ingest import McapSource, SampleBlock, ScalarSeries
from ingest.live import replay
from monitor.core.pipeline import Pipeline
from monitor.offline.analyze import analyze_log


def _rows(frames):
    return [f.to_row() for f in frames]


def _same(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert ra.keys() == rb.keys()
        for k in ra:
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and math.isnan(va):
                assert isinstance(vb, float) and math.isnan(vb), k
            else:
                assert va == vb, (k, va, vb)


def _pieces(item, parts):
    """A block cut in `parts` consecutive pieces on its sample grid (a live bus delivers small ones)."""
    if not isinstance(item, SampleBlock):
        yield item
        return
    n = len(item.samples)
    edges = np.linspace(0, n, parts + 1).astype(int)
    for k, (a, b) in enumerate(itertools.pairwise(edges)):
        start = item.start_ns + round(a * 1e9 / item.rate_hz)
        yield SampleBlock(item.channel, start, item.rate_hz, item.samples[a:b], item.sequence * parts + k, item.unit)


def test_replayed_log_fed_block_by_block_gives_the_frames_of_analyze(short_rig_log, rig_config):
    offline = analyze_log(short_rig_log, rig_config)
    assert len(offline.frames) == 23  # 12 s in 1 s windows at 50 % overlap

    with McapSource(short_rig_log) as source:
        pipeline = Pipeline(rig_config, quality=source.quality)
        frames = []
        for item in replay(source, speed=200.0):  # paced as a live source, 200x real time
            for piece in _pieces(item, 3):
                frames.extend(pipeline.feed(piece))
        frames.extend(pipeline.close())
    _same(_rows(offline.frames), _rows(frames))
    assert pipeline.report.silent_sensors == offline.report.silent_sensors
    assert source.quality.gaps_by_channel == {}  # the pieces continue each other on the sample grid


def test_pipeline_counts_what_it_cannot_use(rig_config):
    p = Pipeline(rig_config)
    accel = rig_config.sensors_of("accelerometer")[0]
    temp = rig_config.sensors_of("temperature")[0]
    assert p.feed(ScalarSeries("nobody/names/this", np.array([0]), np.array([1.0]), "")) == []
    # sample blocks on a temperature sensor's topic are skipped and counted, with the sensor named
    p.feed(SampleBlock(temp.topic, 0, 10.0, np.ones(10), 0, "degC"))
    block = SampleBlock(accel.topic, 0, 20000.0, np.zeros(2000), 0, "m/s^2")
    p.feed(block)
    p.feed(block)  # the same samples again: a duplicate, dropped
    p.close()
    assert p.report.unmapped_topics == {"nobody/names/this": 1}
    assert p.quality.skipped_by_reason == {
        "block on a slow sensor's topic": 1,
        "duplicate block (samples already seen)": 1,
    }
    assert f"[sensors.{temp.name}] is a temperature" in p.quality.errors[0]
    assert p.report.silent_sensors == [s for s in rig_config.sensors if s not in (accel.name, temp.name)]


def test_a_closed_pipeline_refuses_more_items(rig_config):
    p = Pipeline(rig_config)
    p.close()
    with pytest.raises(RuntimeError, match="after close"):
        p.feed(ScalarSeries("x", np.array([0]), np.array([1.0]), ""))
