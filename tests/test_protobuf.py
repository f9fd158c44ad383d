"""Protobuf MCAP channels (written by mcap-protobuf-support, the MCAP protobuf profile): types with
gearwatch's fields become blocks and scalars; any other type is counted and passed over."""

from __future__ import annotations

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap_protobuf.writer import Writer

from ingest import McapSource, SampleBlock, ScalarSeries

F = descriptor_pb2.FieldDescriptorProto


def _types():
    fd = descriptor_pb2.FileDescriptorProto(name="rig.proto", package="rig", syntax="proto3")
    block = fd.message_type.add(name="AccelBlock")
    block.field.add(name="start_ns", number=1, type=F.TYPE_INT64, label=F.LABEL_OPTIONAL)
    block.field.add(name="rate_hz", number=2, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    block.field.add(name="samples", number=3, type=F.TYPE_FLOAT, label=F.LABEL_REPEATED)
    block.field.add(name="unit", number=4, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    temp = fd.message_type.add(name="Temperature")
    temp.field.add(name="value", number=1, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    temp.field.add(name="unit", number=2, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    other = fd.message_type.add(name="Note")
    other.field.add(name="text", number=1, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fd)
    return [
        message_factory.GetMessageClass(pool.FindMessageTypeByName(f"rig.{n}")) for n in ("AccelBlock", "Temperature", "Note")
    ]


def test_protobuf_blocks_and_scalars(tmp_path):
    block_type, temperature_type, note_type = _types()
    path = tmp_path / "pb.mcap"
    rng = np.random.default_rng(0)
    blocks = [rng.standard_normal(2000).astype(np.float32) for _ in range(5)]
    with open(path, "wb") as f:
        w = Writer(f)
        for i, x in enumerate(blocks):
            t = 1_000_000_000 + i * 100_000_000
            w.write_message("/rig/accel", block_type(start_ns=t, rate_hz=20000.0, samples=x.tolist(), unit="m/s^2"), log_time=t)
            w.write_message("/rig/oil", temperature_type(value=40.0 + i, unit="degC"), log_time=t)
            w.write_message("/rig/note", note_type(text="hello"), log_time=t)
        w.finish()
    src = McapSource(path)
    items = list(src)
    got = [b for b in items if isinstance(b, SampleBlock)]
    assert [b.start_ns for b in got] == [1_000_000_000 + i * 100_000_000 for i in range(5)]
    assert all(
        np.array_equal(b.samples, x.astype(np.float64)) and b.rate_hz == 20000.0 and b.unit == "m/s^2"
        for b, x in zip(got, blocks, strict=True)
    )
    oil = [s for s in items if isinstance(s, ScalarSeries)]
    assert [float(s.values[0]) for s in oil] == pytest.approx([40.0, 41.0, 42.0, 43.0, 44.0]) and oil[0].unit == "degC"
    assert src.quality.skipped_by_reason == {"unknown schema 'rig.Note'": 5}
