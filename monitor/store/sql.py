"""The SQL the stores speak, per dialect: one statement builder, no rewriting of another
dialect's text.

SQLite (3.24 and later) and PostgreSQL share the standard upsert, ``INSERT ... ON CONFLICT (key)
DO UPDATE SET c = excluded.c`` and ``ON CONFLICT DO NOTHING``, so the two dialects differ only in
the driver's placeholder (``?`` for sqlite3, ``%s`` for psycopg) and in how a write transaction
starts (SQLite's ``BEGIN IMMEDIATE`` takes the write lock at once). Every statement the stores run
is built here from the table's columns and its key (:data:`KEYS`, the tables' primary keys).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["KEYS", "POSTGRES", "SQLITE", "Dialect"]

# each table's primary key: what an upsert conflicts on
KEYS: dict[str, tuple[str, ...]] = {
    "engine_states": ("gearbox",),
    "alarm_states": ("gearbox", "alarm"),
    "baselines": ("gearbox", "alarm", "op_class"),
    "feature_frames": ("gearbox", "frame"),
    "service_states": ("gearbox", "key"),
    "writer_leases": ("gearbox",),
}


@dataclass(frozen=True, slots=True)
class Dialect:
    """How one database's driver takes statements.

    >>> SQLITE.upsert("service_states", ("gearbox", "key", "data")).split(" ON ")[1]
    'CONFLICT (gearbox, key) DO UPDATE SET data = excluded.data'
    >>> POSTGRES.insert_new("alarm_events", ("gearbox", "alarm"))
    'INSERT INTO alarm_events (gearbox, alarm) VALUES (%s, %s) ON CONFLICT DO NOTHING'
    >>> POSTGRES.where(gearbox="a", alarm=None)
    (' WHERE gearbox = %s', ('a',))
    """

    name: str
    p: str  # the driver's placeholder for one value
    begin: str  # the statement that starts a write transaction
    # a statement that makes the transactions on one key (its one argument) run one at a time, where
    # `begin` does not already (a read then a write of a row that may not exist yet: the writer lease)
    serialize: str = ""

    def params(self, n: int) -> str:
        return ", ".join([self.p] * n)

    def insert(self, table: str, cols: Sequence[str]) -> str:
        return f"INSERT INTO {table} ({', '.join(cols)}) VALUES ({self.params(len(cols))})"

    def insert_new(self, table: str, cols: Sequence[str]) -> str:
        """An insert that does nothing where the row's unique key is already stored."""
        return self.insert(table, cols) + " ON CONFLICT DO NOTHING"

    def upsert(self, table: str, cols: Sequence[str]) -> str:
        """An insert that updates the other columns of the row stored under the same key."""
        keys = KEYS[table]
        missing = [k for k in keys if k not in cols]
        if missing:
            raise ValueError(f"an upsert of {table} needs its key columns {missing}")
        sets = ", ".join(f"{c} = excluded.{c}" for c in cols if c not in keys)
        return self.insert(table, cols) + f" ON CONFLICT ({', '.join(keys)}) DO UPDATE SET {sets}"

    def where(self, **equal: str | None) -> tuple[str, tuple[str, ...]]:
        """``WHERE a = ? AND b = ?`` over the arguments given (None: any value), and its values."""
        used = {k: v for k, v in equal.items() if v is not None}
        if not used:
            return "", ()
        return " WHERE " + " AND ".join(f"{k} = {self.p}" for k in used), tuple(used.values())

    def among(self, column: str, values: Sequence[str] | None) -> tuple[str, tuple[str, ...]]:
        """``WHERE column IN (...)`` (None: all rows), and its values."""
        if values is None:
            return "", ()
        if not values:  # "IN ()" is not SQL everywhere
            return " WHERE 0 = 1", ()
        return f" WHERE {column} IN ({self.params(len(values))})", tuple(values)


SQLITE = Dialect("sqlite", "?", "BEGIN IMMEDIATE")
POSTGRES = Dialect("postgresql", "%s", "BEGIN", "SELECT pg_advisory_xact_lock(hashtext(%s))")
