"""MCAP in and out: round trips, the official decoders, other people's conformance files, damage."""

from __future__ import annotations

import json
import os
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from ingest import (
    CorruptLogError,
    DataQuality,
    McapLogWriter,
    McapSource,
    SampleBlock,
    ScalarSeries,
    iter_raw_messages,
    open_log,
)
from ingest.errors import UnsupportedLogError

from .conftest import shared_data


def _write_mixed(path: Path, n_blocks: int = 30, compression: str = "zstd") -> dict[str, list]:
    rng = np.random.default_rng(5)
    truth: dict[str, list] = {"/accel/a": [], "/accel/b": [], "/temp": [], "/speed": [], "/torque": []}
    with McapLogWriter(path, compression=compression, chunk_size=64 << 10, metadata={"gearbox": "t"}) as w:
        for i in range(n_blocks):
            t0 = 1_700_000_000_000_000_000 + i * 100_000_000
            for topic, unit in (("/accel/a", "m/s^2"), ("/accel/b", "g")):
                x = rng.standard_normal(2000).astype(np.float32)
                w.write_block(SampleBlock(topic, t0, 20000.0, x, i, unit))
                truth[topic].append((t0, x))
            for topic, unit, value in (("/temp", "degC", 40 + i), ("/speed", "rpm", 1200.5), ("/torque", "N*m", 20.25)):
                w.write_scalar(topic, t0, value, unit)
                truth[topic].append((t0, value, unit))
    return truth


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_round_trip_every_channel_kind(tmp_path, compression):
    path = tmp_path / "mixed.mcap"
    truth = _write_mixed(path, compression=compression)
    src = McapSource(path)
    got: dict[str, list] = {k: [] for k in truth}
    for item in src:
        if isinstance(item, SampleBlock):
            assert item.rate_hz == 20000.0
            assert item.unit == ("m/s^2" if item.channel == "/accel/a" else "g")
            got[item.channel].append((item.start_ns, item.samples))
        else:
            assert isinstance(item, ScalarSeries)
            got[item.channel].append((int(item.time_ns[0]), float(item.values[0]), item.unit))
    for topic in ("/accel/a", "/accel/b"):
        assert [t for t, _ in got[topic]] == [t for t, _ in truth[topic]]
        for (_, a), (_, b) in zip(got[topic], truth[topic], strict=True):
            np.testing.assert_array_equal(a, b)
    for topic in ("/temp", "/speed", "/torque"):
        assert got[topic] == truth[topic]
    assert src.quality.clean
    assert src.quality.messages == 30 * 5


def test_official_reader_and_ros2_decoder_read_our_blocks(tmp_path):
    # The mcap library's own reader and mcap-ros2-support's CDR decoder (what Foxglove-style tools
    # use) must see the same blocks: our schema is a standard, self-describing ros2msg.
    from mcap_ros2.decoder import DecoderFactory

    path = tmp_path / "mixed.mcap"
    truth = _write_mixed(path, n_blocks=5)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 25
        blocks = [(m.log_time, d) for _, ch, m, d in reader.iter_decoded_messages(topics=["/accel/a"])]
    assert len(blocks) == 5
    for (log_time, msg), (t0, x) in zip(blocks, truth["/accel/a"], strict=True):
        assert log_time == t0 == msg.start_ns
        assert msg.rate_hz == 20000.0 and msg.unit == "m/s^2"
        np.testing.assert_array_equal(np.asarray(msg.samples, dtype=np.float32), x)
    with open(path, "rb") as f:
        scal = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/temp"])]
    assert scal[0] == {"value": 40.0, "unit": "degC"}


def _conformance_files() -> list[Path]:
    root = shared_data("mcap", "conformance")
    return sorted(root.rglob("*.mcap"))


def _expected(path: Path) -> list[dict]:
    records = json.loads(path.with_suffix(".json").read_text())["records"]
    return [dict(r["fields"]) for r in records if r["type"] == "Message"]


def test_conformance_files_present():
    files = _conformance_files()
    assert len(files) == 77, "testdata/README.md says 77 conformance files are kept"


@pytest.mark.parametrize(
    "path",
    _conformance_files() if Path(__file__).resolve().parents[2].joinpath("shared", "testdata").is_dir() else [],
    ids=lambda p: p.name,
)
def test_conformance_messages(path):
    # foxglove/mcap's conformance data: every message, with its fields, as the expected JSON lists.
    q = DataQuality(str(path))
    got = list(iter_raw_messages(path, q))
    want = _expected(path)
    assert q.clean, q.errors
    assert len(got) == len(want)
    for m, w in zip(got, want, strict=True):
        assert m.channel_id == int(w["channel_id"])
        assert m.sequence == int(w["sequence"])
        assert m.log_time == int(w["log_time"])
        assert m.publish_time == int(w["publish_time"])
        assert list(bytes(m.data)) == [int(b) for b in w["data"]]


@pytest.mark.parametrize("name,count", [("uncompressed.mcap", 826), ("compressed.mcap", 826)])
def test_rust_test_files(name, count):
    # testdata/README.md: both hold the same 826 messages on /diagnostics and /tf (zstd in one).
    q = DataQuality(name)
    msgs = list(iter_raw_messages(shared_data("mcap", "rust-tests", name), q))
    assert len(msgs) == count and q.clean
    assert set(q.messages_by_channel) == {"/diagnostics", "/tf"}


def test_chunk_not_closed_fails_cleanly_without_huge_allocation():
    # A chunk claiming 2**64 - 1 bytes in a 92-byte file: a clear error naming the file and offset,
    # and no attempt to allocate (peak memory stays put).
    path = shared_data("mcap", "rust-tests", "chunk_not_closed.mcap")
    tracemalloc.start()
    src = McapSource(path)
    assert list(src) == []
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert src.quality.truncated
    assert "chunk_not_closed.mcap at byte" in src.quality.errors[0]
    assert "18446744073709551615" in src.quality.errors[0]
    assert peak < 16 << 20  # bytes: the reader's own 1 MiB buffer and bookkeeping, nothing like 2**64


def test_truncated_file_yields_the_readable_part(tmp_path):
    path = tmp_path / "full.mcap"
    _write_mixed(path, n_blocks=40)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    src = McapSource(cut)
    items = list(src)
    blocks = [i for i in items if isinstance(i, SampleBlock)]
    assert 0 < len(blocks) < 80
    assert src.quality.truncated
    assert str(cut) in src.quality.errors[0] and "byte" in src.quality.errors[0]
    # what was read is exactly the start of the full file
    full = [i for i in McapSource(path) if isinstance(i, SampleBlock)]
    for a, b in zip(blocks, full, strict=False):
        assert a.start_ns == b.start_ns
        np.testing.assert_array_equal(a.samples, b.samples)


def test_flipped_byte_in_a_chunk_is_counted_and_reading_goes_on(tmp_path):
    path = tmp_path / "f.mcap"
    _write_mixed(path, n_blocks=40, compression="none")
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    src = McapSource(bad)
    n = sum(1 for _ in src)
    assert src.quality.skipped_by_reason.get("damaged chunk") == 1
    assert "CRC" in src.quality.errors[0]
    assert 0 < n < 200


def test_unknown_schema_is_counted_not_fatal():
    src = McapSource(shared_data("mcap", "rust-tests", "uncompressed.mcap"))
    assert list(src) == []
    assert sum(src.quality.skipped_by_reason.values()) == 826
    assert all(k.startswith("unknown schema") for k in src.quality.skipped_by_reason)


def test_open_log_errors(tmp_path):
    with pytest.raises(UnsupportedLogError, match=r"no reader for '\.xyz' files.*\.mcap"):
        (tmp_path / "a.xyz").write_text("x")
        open_log(tmp_path / "a.xyz")
    with pytest.raises(Exception, match="no such file"):
        open_log(tmp_path / "missing.mcap")


def test_empty_and_garbage_files(tmp_path):
    for name, content in (("empty.mcap", b""), ("garbage.mcap", os.urandom(1000))):
        p = tmp_path / name
        p.write_bytes(content)
        src = McapSource(p)
        assert list(src) == []
        assert src.quality.truncated and str(p) in src.quality.errors[0]


def test_reader_memory_is_bounded_by_chunks(tmp_path):
    # 300 s of 20 kHz in 256 KiB chunks: iterating without keeping blocks must not grow like the file.
    path = tmp_path / "long.mcap"
    block = np.random.default_rng(0).standard_normal(2000).astype(np.float32)
    with McapLogWriter(path, compression="none") as w:
        for i in range(3000):  # 24 MB of samples
            w.write_block(SampleBlock("/a", i * 100_000_000, 20000.0, block, i, "m/s^2"))
    tracemalloc.start()
    total = sum(len(b.samples) for b in McapSource(path) if isinstance(b, SampleBlock))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert total == 6_000_000
    assert peak < 12 << 20  # bytes: a few chunks and buffers, not the 24 MB file


def test_corrupt_error_type_names_file_and_offset():
    e = CorruptLogError("/x/run.mcap", 1234, "chunk CRC mismatch")
    assert str(e) == "/x/run.mcap at byte 1234: chunk CRC mismatch"


_SAMPLE_LOG: dict[str, bytes] = {}


def _sample_bytes(tmp_path_factory) -> bytes:
    if "data" not in _SAMPLE_LOG:
        path = tmp_path_factory.mktemp("h") / "s.mcap"
        _write_mixed(path, n_blocks=6)
        _SAMPLE_LOG["data"] = path.read_bytes()
    return _SAMPLE_LOG["data"]


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=3))
def test_any_truncation_or_flip_never_crashes(tmp_path_factory, cut, flips):
    # Property: whatever is cut off or flipped, reading yields items or records damage; it never
    # raises, and every message it yields decodes to a sane block or scalar.
    original = _sample_bytes(tmp_path_factory)
    data = bytearray(original)
    for where, mask in flips:
        data[min(int(where * len(data)), len(data) - 1)] ^= mask
    data = data[: int(cut * len(data))]
    path = tmp_path_factory.mktemp("c") / "x.mcap"
    path.write_bytes(bytes(data))
    src = McapSource(path)
    items = list(src)
    for item in items:
        assert item.channel
        if isinstance(item, SampleBlock):
            assert item.rate_hz > 0 and len(item.samples) <= 2000
    if len(data) < len(original) and not flips:
        # any cut loses at least the closing magic: the reader must say the file is incomplete
        assert src.quality.truncated
        assert len(items) <= 150
