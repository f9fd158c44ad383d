"""Errors raised by the ingest package.

Every message names the file, and where known the byte offset, the channel and the value that was
wrong, so a user can find the damage without a debugger.
"""

from __future__ import annotations

__all__ = ["CorruptLogError", "IngestError", "UnsupportedLogError"]


class IngestError(Exception):
    """Base class of every error the ingest package raises on purpose."""


class UnsupportedLogError(IngestError):
    """The file is not a log format gearwatch can read (wrong extension, wrong magic)."""


class CorruptLogError(IngestError):
    """The log is damaged at a known place; what came before that place is still usable.

    Parameters
    ----------
    path : str
        The file.
    offset : int or None
        Byte offset of the damage, when known.
    detail : str
        What is wrong there.
    """

    def __init__(self, path: str, offset: int | None, detail: str) -> None:
        self.path = path
        self.offset = offset
        self.detail = detail
        where = f" at byte {offset}" if offset is not None else ""
        super().__init__(f"{path}{where}: {detail}")
