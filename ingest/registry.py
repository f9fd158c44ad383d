"""Which reader opens which file: a registry keyed by file suffix, imported only when chosen."""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

from .blocks import DataQuality, SampleBlock, ScalarSeries
from .errors import IngestError, UnsupportedLogError

__all__ = ["READERS", "Source", "open_log"]


class Source(Protocol):
    """What every reader offers: iteration over blocks and series, and a data-quality report."""

    path: str
    quality: DataQuality

    def __iter__(self) -> Iterator[SampleBlock | ScalarSeries]: ...


READERS: dict[str, tuple[str, str]] = {
    ".mcap": ("ingest.mcap_io", "McapSource"),
    # CAN logs, decoded through a DBC (open_log(path, dbc=...))
    ".blf": ("ingest.can_source", "CanSource"),
    ".asc": ("ingest.can_source", "CanSource"),
    ".log": ("ingest.can_source", "CanSource"),
    ".trc": ("ingest.can_source", "CanSource"),
    ".gz": ("ingest.can_source", "CanSource"),  # .asc.gz and friends
    ".mf4": ("ingest.can_source", "CanSource"),  # through asammdf (the mf4 extra)
    # plain arrays (rate, unit given by the caller); a CSV in python-can's CAN layout goes to CanSource
    ".csv": ("ingest.arrays", "open_csv"),
    ".wav": ("ingest.arrays", "ArraySource"),
    ".mat": ("ingest.arrays", "ArraySource"),
    ".npy": ("ingest.arrays", "ArraySource"),
}


def open_log(path: str | os.PathLike[str], **options: object) -> Source:
    """Open a rig log with the reader registered for its suffix.

    Raises
    ------
    UnsupportedLogError
        For a suffix no reader is registered for (the message lists the known ones).
    IngestError
        When the file does not exist.
    """
    p = Path(path)
    if not p.exists():
        raise IngestError(f"{p}: no such file")
    if p.is_dir():
        if any(p.glob("*.mcap")) or (p / "metadata.yaml").is_file():
            from .mcap_io import McapSource

            return McapSource(p, **options)  # type: ignore[arg-type]
        raise IngestError(f"{p}: is a folder without MCAP files, not a log")
    entry = READERS.get(p.suffix.lower())
    if entry is None:
        known = ", ".join(sorted(READERS))
        what = f"{p.suffix!r} files" if p.suffix else "files without a suffix"
        raise UnsupportedLogError(f"{p}: no reader for {what} (known: {known})")
    module, name = entry
    cls = getattr(importlib.import_module(module), name)
    source: Source = cls(p, **options)
    return source
