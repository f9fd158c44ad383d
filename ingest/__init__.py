"""Readers and writers of rig logs: sample blocks, scalar series and an honest data-quality report.

Names are imported on first use (PEP 562), so code that needs only the data contracts or a DBC does
not load the compiled readers.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names as type checkers and IDEs should see them
    from . import can_io
    from ._files import atomic_write, publish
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

_WHERE = {
    "atomic_write": "_files",
    "publish": "_files",
    "DataQuality": "blocks",
    "SampleBlock": "blocks",
    "ScalarSeries": "blocks",
    "sample_times_ns": "blocks",
    "CorruptLogError": "errors",
    "IngestError": "errors",
    "UnsupportedLogError": "errors",
    "BLOCK_SCHEMA_NAME": "mcap_io",
    "SCALAR_SCHEMA_NAME": "mcap_io",
    "McapLogWriter": "mcap_io",
    "McapSource": "mcap_io",
    "RawMessage": "mcap_io",
    "decode_block_cdr": "mcap_io",
    "encode_block_cdr": "mcap_io",
    "iter_raw_messages": "mcap_io",
    "READERS": "registry",
    "SourceOptions": "registry",
    "log_kind": "registry",
    "open_log": "registry",
}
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
    "atomic_write",
    "can_io",
    "decode_block_cdr",
    "encode_block_cdr",
    "iter_raw_messages",
    "log_kind",
    "open_log",
    "publish",
    "sample_times_ns",
]


def __getattr__(name: str) -> Any:
    if name == "can_io":
        return importlib.import_module("ingest.can_io")
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'ingest' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"ingest.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
