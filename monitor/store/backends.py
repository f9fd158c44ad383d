"""Which store a ``--db`` names: a SQLite file, or a PostgreSQL database (the fleet store)."""

from __future__ import annotations

import os

from .sqlite import AlarmStore, SqliteStore

__all__ = ["open_store"]


def open_store(path: str | os.PathLike[str], *, reader: bool = False) -> AlarmStore:
    """The store at `path`: a SQLite file (created with the current schema if missing), or a
    PostgreSQL database given as ``postgresql://...`` (:class:`~monitor.store.postgres.PostgresStore`,
    the fleet store: several services and analyses at once)."""
    text = os.fspath(path)
    if text.startswith(("postgresql://", "postgres://")):
        from .postgres import PostgresStore

        return PostgresStore(text, reader=reader)
    return SqliteStore(path, reader=reader)
