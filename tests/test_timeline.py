"""Blocks on their channel's clock (gaps, duplicates, overlaps, reordering) and samples no sensor
gives (NaN, infinities) or gives at its limit (clipping): counted, never silently used."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ingest import DataQuality, McapLogWriter, SampleBlock
from ingest.timeline import BlockTimeline, clean_samples
from monitor.cli import main

FS = 20000.0
T0 = 1_000_000_000_000


def _b(start_index: int, n: int, value: float = 1.0) -> SampleBlock:
    return SampleBlock("a", T0 + round(start_index * 1e9 / FS), FS, np.full(n, value), start_index, "m/s^2")


def test_timeline_sorts_blocks():
    q = DataQuality("x")
    tl = BlockTimeline(q)
    assert tl.accept(_b(0, 100)) is not None
    assert tl.accept(_b(100, 100)) is not None  # continuation
    assert tl.accept(_b(100, 100)) is None  # the same block again
    trimmed = tl.accept(_b(150, 100))  # 50 samples already seen
    assert trimmed is not None and len(trimmed.samples) == 50 and trimmed.start_ns == _b(200, 1).start_ns
    assert tl.accept(_b(0, 60)) is None  # from the past
    assert tl.accept(_b(400, 100)) is not None  # 150 samples missing: a gap
    assert q.gaps_by_channel == {"a": 1}
    assert q.skipped_by_reason == {
        "duplicate block (samples already seen)": 1,
        "overlapping block (the part already seen cut off)": 1,
        "block out of order (earlier than the channel's last)": 1,
    }
    # a block a fraction of a sample late is on the clock (tolerance half a period)
    assert tl.accept(SampleBlock("a", _b(500, 1).start_ns + 20_000, FS, np.ones(10))) is not None
    assert q.gaps_by_channel == {"a": 1}


def test_nan_splits_the_block_and_clipping_is_counted():
    q = DataQuality("x")
    x = np.arange(10, dtype=float)
    x[[3, 4, 8]] = [np.nan, np.inf, -np.inf]
    x[0] = 400.0
    pieces = clean_samples(SampleBlock("a", T0, FS, x, 0, "m/s^2"), q, full_scale=327.67)
    assert [p.samples.tolist() for p in pieces] == [[400.0, 1.0, 2.0], [5.0, 6.0, 7.0], [9.0]]
    assert [p.start_ns for p in pieces] == [T0, T0 + 250_000, T0 + 450_000]  # sample 5 at 5 / 20 kHz
    assert q.skipped_by_reason == {
        "NaN or infinite sample (dropped; block split)": 3,
        "clipped sample (at full scale 327.67 m/s^2)": 1,
    }
    assert "first at index 3" in q.errors[0]


@pytest.mark.parametrize("full_scale", [None, 327.67])
@pytest.mark.parametrize(
    "case",
    ["clean", "nan", "inf", "-inf", "at +full scale", "at -full scale", "near float32's largest", "empty"],
)
def test_the_fast_path_counts_what_the_counting_path_counts(case, full_scale):
    """A block with nothing to count takes a shortcut (two reductions): every sample a sensor cannot
    give, or gives at its limit, must still reach the counting path, and a block of huge finite samples
    must not be mistaken for a bad one. Expected: the pieces and counts
    written out by hand for each case."""
    x = np.linspace(-300.0, 300.0, 2000).astype(np.float32)
    bad: dict[str, float] = {"nan": np.nan, "inf": np.inf, "-inf": -np.inf, "at +full scale": 327.67, "at -full scale": -327.67}
    if case in bad:
        x[700] = bad[case]
    elif case == "near float32's largest":  # every sample finite, their sum or squares past float32's range
        x[:] = np.float32(3e38)
    elif case == "empty":
        x = x[:0]
    q = DataQuality("x")
    pieces = clean_samples(SampleBlock("a", T0, FS, x, 0, "m/s^2"), q, full_scale=full_scale)
    dropped = case in ("nan", "inf", "-inf")
    clipped = full_scale is not None and case in ("at +full scale", "at -full scale", "near float32's largest")
    want_counts = {}
    if clipped:
        want_counts["clipped sample (at full scale 327.67 m/s^2)"] = 2000 if case == "near float32's largest" else 1
    if dropped:
        want_counts["NaN or infinite sample (dropped; block split)"] = 1
    assert q.skipped_by_reason == want_counts
    assert [len(p.samples) for p in pieces] == ([700, 1299] if dropped else [len(x)])


def test_analyze_reports_bad_blocks_and_samples(tmp_path, capsys):
    # a 3 s MCAP in 0.1 s blocks: one repeated, one NaN sample, two clipped ones
    t = np.arange(int(3 * FS)) / FS
    x = np.sin(2 * math.pi * 320 * t).astype(np.float32)
    x[30_000] = np.nan
    x[40_000:40_002] = 327.67
    path = tmp_path / "bad.mcap"
    with McapLogWriter(path) as w:
        for seq, i in enumerate(range(0, len(x), 2000)):
            block = SampleBlock("/rig/accel/pinion_housing", T0 + round(i * 1e9 / FS), FS, x[i : i + 2000], seq, "m/s^2")
            w.write_block(block)
            if seq == 5:
                w.write_block(block)
    assert (
        main(["analyze", str(path), "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--out", str(tmp_path / "o"), "--json"])
        == 0
    )
    q = json.loads(capsys.readouterr().out)["logs"][0]["quality"]
    assert q["skipped_by_reason"] == {
        "NaN or infinite sample (dropped; block split)": 1,
        "clipped sample (at full scale 327.67 m/s^2)": 2,
        "duplicate block (samples already seen)": 1,
    }
    assert not q["clean"]


@pytest.mark.parametrize("n", [0])
def test_empty_block_is_passed_over(n):
    assert BlockTimeline(DataQuality("x")).accept(_b(0, n)) is None


def test_the_feature_parquet_carries_the_quality_report(tmp_path, capsys):
    import pyarrow.parquet as pq

    path = tmp_path / "one.mcap"
    x = np.sin(2 * math.pi * 320 * np.arange(int(2 * FS)) / FS).astype(np.float32)
    x[100] = np.inf
    with McapLogWriter(path) as w:
        for seq, i in enumerate(range(0, len(x), 2000)):
            w.write_block(SampleBlock("/rig/accel/pinion_housing", T0 + round(i * 1e9 / FS), FS, x[i : i + 2000], seq, "m/s^2"))
    assert (
        main(["analyze", str(path), "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--out", str(tmp_path / "o"), "--json"])
        == 0
    )
    capsys.readouterr()
    meta = json.loads(pq.read_schema(tmp_path / "o" / "features.parquet").metadata[b"gearwatch"])
    assert meta["gearbox"] == "scuffing-rig"
    assert meta["logs"][0]["quality"]["skipped_by_reason"] == {"NaN or infinite sample (dropped; block split)": 1}
