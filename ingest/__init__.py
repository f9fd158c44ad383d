"""Readers and writers of rig logs: sample blocks, scalar series and an honest data-quality report."""

from . import can_io
from .blocks import DataQuality, SampleBlock, ScalarSeries, sample_times_ns
from .errors import CorruptLogError, IngestError, UnsupportedLogError
from .mcap_io import (
    BLOCK_SCHEMA_NAME,
    SCALAR_SCHEMA_NAME,
    McapLogWriter,
    McapSource,
    RawMessage,
    decode_block_cdr,
    encode_block_cdr,
    iter_raw_messages,
)
from .registry import READERS, SourceOptions, log_kind, open_log

__all__ = [
    "BLOCK_SCHEMA_NAME",
    "READERS",
    "SCALAR_SCHEMA_NAME",
    "CorruptLogError",
    "DataQuality",
    "IngestError",
    "McapLogWriter",
    "McapSource",
    "RawMessage",
    "SampleBlock",
    "ScalarSeries",
    "SourceOptions",
    "UnsupportedLogError",
    "can_io",
    "decode_block_cdr",
    "encode_block_cdr",
    "iter_raw_messages",
    "log_kind",
    "open_log",
    "sample_times_ns",
]
