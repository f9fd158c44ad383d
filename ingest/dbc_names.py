"""The names a CAN database holds -- each message and its signals -- without importing cantools
where they were read before.

A config that maps sensors to CAN signals is checked against its DBC when it is loaded, by every
command and service; cantools' import alone took 0.7 s of each such process (measured 2026-12-21
on the 2-core machine), most of a ``gearwatch analyze`` of a short MCAP log. The names are kept in a
small JSON file per DBC content (its SHA-256 and cantools' version), so a changed DBC is read again
and an unreadable one is never kept: its error is cantools' own, every time.
"""

from __future__ import annotations

import hashlib
import json
import os
from importlib import metadata
from pathlib import Path

from ._files import atomic_write
from .can_io import load_dbc

__all__ = ["dbc_names"]


def dbc_names(path: str | os.PathLike[str], cache_dir: str | os.PathLike[str] | None = None) -> dict[str, tuple[str, ...]]:
    """Each message of the DBC at `path` with its signals' names, in the file's order: from
    `cache_dir` where this content was read before, else read with cantools (:func:`load_dbc`,
    whose :class:`IngestError` names the file and the reason) and kept there. A cache that cannot be
    read or written is passed by."""
    p = Path(path)
    try:
        data: bytes | None = p.read_bytes()
    except OSError:
        data = None  # load_dbc names the file and why
    kept = None
    if cache_dir is not None and data is not None:
        key = hashlib.sha256(data + b"\0cantools " + _cantools_version().encode()).hexdigest()[:32]
        kept = Path(cache_dir) / f"dbc-{key}.json"
        try:
            names = json.loads(kept.read_text(encoding="utf-8"))
            return {str(m): tuple(str(s) for s in signals) for m, signals in names.items()}
        except (OSError, ValueError, AttributeError, TypeError):
            pass  # not read before, or a damaged file: read the DBC
    db = load_dbc(p)
    names = {m.name: tuple(sg.name for sg in m.signals) for m in db.messages}
    if kept is not None:
        try:
            kept.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(kept, json.dumps(names))
        except OSError:
            pass
    return names


def _cantools_version() -> str:
    try:
        return metadata.version("cantools")
    except metadata.PackageNotFoundError:
        return "unknown"
