"""The alarm store's error (light: the command line catches it without importing the engine)."""

from __future__ import annotations

__all__ = ["StoreError"]


class StoreError(RuntimeError):
    """A store that cannot be used: not a gearwatch store, newer than this gearwatch, locked."""
