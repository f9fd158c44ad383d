"""Which store a ``--db`` names: a SQLite file, or a PostgreSQL database (the fleet store)."""

from __future__ import annotations

import os

from .sqlite import AlarmStore, SqliteStore

__all__ = ["is_database_url", "open_store"]


def is_database_url(path: str | os.PathLike[str]) -> bool:
    """Whether a ``--db`` names a PostgreSQL database (else a SQLite file)."""
    return os.fspath(path).startswith(("postgresql://", "postgres://"))


def open_store(path: str | os.PathLike[str], *, reader: bool = False) -> AlarmStore:
    """The store at `path`: a SQLite file (created with the current schema if missing), or a
    PostgreSQL database given as ``postgresql://...`` (:class:`~monitor.store.postgres.PostgresStore`,
    the fleet store: several services and analyses at once)."""
    if is_database_url(path):
        from .postgres import PostgresStore

        return PostgresStore(os.fspath(path), reader=reader)
    return SqliteStore(path, reader=reader)
