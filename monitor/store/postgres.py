"""The fleet store: the alarm store of :mod:`.sqlite` in PostgreSQL (psycopg 3).

``--db postgresql://user@host:5432/gearwatch`` for ``analyze``, ``serve`` and ``alarms``: several
services (one per test cell) and analyses write one database at once. The store is
:class:`~.sqlite.SqliteStore`'s code over a PostgreSQL connection, its statements built in
PostgreSQL's dialect (:data:`.sql.POSTGRES`: ``%s`` placeholders, ``BEGIN``), each write is one
transaction, and every row belongs to one gearbox, so services of different gearboxes
never wait for each other; the event ids' unique index makes a repeated event a no-op across
processes too. The schema has its own versioned migrations (table ``gearwatch_schema``), run
under an advisory lock so two services starting together migrate once.
"""

from __future__ import annotations

import re
import threading
from typing import Any

from .errors import StoreError
from .sql import POSTGRES
from .sqlite import SqliteStore

__all__ = ["PG_MIGRATIONS", "PostgresStore"]

PG_MIGRATIONS: tuple[str, ...] = (
    # 1: the tables of SQLite schema version 4, in PostgreSQL's types
    """
    CREATE TABLE alarm_events (
        id BIGSERIAL PRIMARY KEY, gearbox TEXT NOT NULL, alarm TEXT NOT NULL, time_ns BIGINT NOT NULL,
        kind TEXT NOT NULL, state_before TEXT NOT NULL, state_after TEXT NOT NULL, severity TEXT NOT NULL,
        direction TEXT NOT NULL, value DOUBLE PRECISION, limit_value DOUBLE PRECISION, op_class TEXT NOT NULL,
        frame TEXT NOT NULL, note TEXT NOT NULL, event_id TEXT
    );
    CREATE UNIQUE INDEX alarm_events_by_id ON alarm_events (event_id);
    CREATE INDEX alarm_events_by_alarm ON alarm_events (gearbox, alarm, time_ns);
    CREATE TABLE engine_states (gearbox TEXT PRIMARY KEY, data TEXT NOT NULL, updated_ns BIGINT);
    CREATE TABLE alarm_states (
        gearbox TEXT NOT NULL, alarm TEXT NOT NULL, state TEXT NOT NULL, severity TEXT NOT NULL,
        direction TEXT NOT NULL, since_ns BIGINT, last_value DOUBLE PRECISION, raised INTEGER NOT NULL,
        PRIMARY KEY (gearbox, alarm)
    );
    CREATE TABLE baselines (
        gearbox TEXT NOT NULL, alarm TEXT NOT NULL, op_class TEXT NOT NULL, median DOUBLE PRECISION NOT NULL,
        sigma DOUBLE PRECISION NOT NULL, learned_ns BIGINT NOT NULL, PRIMARY KEY (gearbox, alarm, op_class)
    );
    CREATE TABLE feature_frames (
        gearbox TEXT NOT NULL, frame TEXT NOT NULL, start_ns BIGINT NOT NULL, end_ns BIGINT NOT NULL, data TEXT NOT NULL,
        PRIMARY KEY (gearbox, frame)
    );
    CREATE INDEX feature_frames_by_time ON feature_frames (gearbox, end_ns);
    CREATE TABLE service_states (gearbox TEXT NOT NULL, key TEXT NOT NULL, data TEXT NOT NULL, PRIMARY KEY (gearbox, key));
    CREATE TABLE outbox (
        id BIGSERIAL PRIMARY KEY, gearbox TEXT NOT NULL DEFAULT '', topic TEXT NOT NULL, payload TEXT NOT NULL,
        qos INTEGER NOT NULL, retain INTEGER NOT NULL
    );
    CREATE INDEX outbox_by_gearbox ON outbox (gearbox, id);
    """,
    # 2: SQLite's version 5: one writer per gearbox (monitor.store.lease), retention's lookups by time
    """
    CREATE TABLE writer_leases (
        gearbox TEXT PRIMARY KEY, holder TEXT NOT NULL, host TEXT NOT NULL, pid INTEGER NOT NULL, url TEXT NOT NULL,
        renewed_ns BIGINT NOT NULL, expires_ns BIGINT NOT NULL
    );
    CREATE INDEX alarm_events_by_time ON alarm_events (gearbox, time_ns);
    """,
)
PG_SCHEMA_VERSION = len(PG_MIGRATIONS)
_LOCK_KEY = 0x67656172  # "gear": the advisory lock the migrations take


class _Connection:
    """A psycopg connection used by one thread at a time (the service's HTTP readers share one)."""

    def __init__(self, conn: Any) -> None:
        self._conn = conn
        self._lock = threading.RLock()

    def execute(self, sql: str, args: Any = ()) -> Any:
        with self._lock:
            return self._conn.execute(sql, tuple(args))

    def executemany(self, sql: str, rows: Any) -> Any:
        rows = list(rows)
        with self._lock:
            cur = self._conn.cursor()
            if rows:
                cur.executemany(sql, rows)
            return cur

    def close(self) -> None:
        self._conn.close()


class PostgresStore(SqliteStore):
    """An :class:`~.sqlite.AlarmStore` in a PostgreSQL database (module docstring)."""

    _sql = POSTGRES

    def __init__(self, url: str, *, reader: bool = False, connect_timeout_s: float = 10.0) -> None:
        try:
            import psycopg
        except ImportError:  # pragma: no cover - a declared dependency
            raise StoreError("--db postgresql://...: psycopg is not installed (pip install 'psycopg[binary]')") from None
        self.path = _redacted(url)
        try:
            conn = psycopg.connect(url, autocommit=True, connect_timeout=int(connect_timeout_s))
        except psycopg.Error as exc:
            raise StoreError(f"{self.path}: cannot connect to PostgreSQL ({str(exc).strip()})") from None
        self._db = _Connection(conn)  # type: ignore[assignment]
        if not reader:
            self._migrate()

    @property
    def version(self) -> int:
        row = self._db.execute("SELECT count(*) FROM information_schema.tables WHERE table_name = 'gearwatch_schema'").fetchone()
        if not row[0]:
            return 0
        got = self._db.execute("SELECT max(version) FROM gearwatch_schema").fetchone()
        return int(got[0] or 0)

    def _migrate(self) -> None:
        import psycopg

        try:
            with self._write() as db:
                db.execute(f"SELECT pg_advisory_xact_lock({_LOCK_KEY})")
                db.execute("CREATE TABLE IF NOT EXISTS gearwatch_schema (version INTEGER NOT NULL)")
                have = self.version
                if have > PG_SCHEMA_VERSION:
                    raise StoreError(
                        f"{self.path}: store schema version {have} is newer than this gearwatch's "
                        f"({PG_SCHEMA_VERSION}); upgrade gearwatch"
                    )
                for version in range(have, PG_SCHEMA_VERSION):
                    for statement in PG_MIGRATIONS[version].split(";"):
                        if statement.strip():
                            db.execute(statement)
                    db.execute(self._sql.insert("gearwatch_schema", ("version",)), (version + 1,))
        except psycopg.Error as exc:
            raise StoreError(f"{self.path}: cannot set up the gearwatch schema ({str(exc).strip()})") from None

    def size_bytes(self) -> int:
        """The store's size on disk: its tables with their indexes and TOAST data."""
        tables = ("alarm_events", "engine_states", "alarm_states", "baselines", "feature_frames", "service_states",
                  "outbox", "writer_leases")  # fmt: skip
        row = self._db.execute(
            "SELECT coalesce(sum(pg_total_relation_size(c.oid)), 0) FROM pg_class c "
            "JOIN pg_namespace n ON n.oid = c.relnamespace WHERE n.nspname = current_schema() AND c.relname = ANY(%s)",
            (list(tables),),
        ).fetchone()
        return int(row[0])


def _redacted(url: str) -> str:
    """The URL without its password (for messages)."""
    return re.sub(r"(://[^:/@]+):[^@]*@", r"\1:***@", url)
