"""The alarm event store: alarm events, alarm states, learned baselines and feature frames.

:class:`AlarmStore` is the interface (``analyze --db``, ``gearwatch alarms`` and the service use
nothing else), so another store -- the fleet's PostgreSQL -- can stand in; :class:`SqliteStore`
is the one here. SQLite in WAL mode (readers never block the writer), one writer at a time (each
write is one ``BEGIN IMMEDIATE`` transaction; a second writer waits up to ``busy_timeout_s``), and
the schema versioned in ``PRAGMA user_version`` with forward migrations: opening an older file
migrates it, a newer one is refused with a clear error.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sqlite3
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from ..alarms.engine import AlarmEvent
from ..alarms.states import OPERATOR_ACTIONS
from .errors import StoreError
from .lease import RUNNING, Lease
from .sql import SQLITE, Dialect

__all__ = [
    "OPERATOR_KINDS",
    "SCHEMA_VERSION",
    "AlarmStore",
    "OutboxMessage",
    "SqliteStore",
    "StoreError",
    "event_id",
    "finite_or_none",
]

# each migration takes the schema from version i to i + 1
MIGRATIONS: tuple[str, ...] = (
    # 1: the tables
    """
    CREATE TABLE alarm_events (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        gearbox TEXT NOT NULL,
        alarm TEXT NOT NULL,
        time_ns INTEGER NOT NULL,
        kind TEXT NOT NULL,
        state_before TEXT NOT NULL,
        state_after TEXT NOT NULL,
        severity TEXT NOT NULL,
        direction TEXT NOT NULL,
        value REAL,
        limit_value REAL,
        op_class TEXT NOT NULL,
        frame TEXT NOT NULL,
        note TEXT NOT NULL
    );
    CREATE TABLE engine_states (
        gearbox TEXT PRIMARY KEY,
        data TEXT NOT NULL,
        updated_ns INTEGER
    );
    CREATE TABLE alarm_states (
        gearbox TEXT NOT NULL,
        alarm TEXT NOT NULL,
        state TEXT NOT NULL,
        severity TEXT NOT NULL,
        direction TEXT NOT NULL,
        since_ns INTEGER,
        last_value REAL,
        raised INTEGER NOT NULL,
        PRIMARY KEY (gearbox, alarm)
    );
    CREATE TABLE baselines (
        gearbox TEXT NOT NULL,
        alarm TEXT NOT NULL,
        op_class TEXT NOT NULL,
        median REAL NOT NULL,
        sigma REAL NOT NULL,
        learned_ns INTEGER NOT NULL,
        PRIMARY KEY (gearbox, alarm, op_class)
    );
    CREATE TABLE feature_frames (
        gearbox TEXT NOT NULL,
        frame TEXT NOT NULL,
        start_ns INTEGER NOT NULL,
        end_ns INTEGER NOT NULL,
        data TEXT NOT NULL,
        PRIMARY KEY (gearbox, frame)
    );
    """,
    # 2: the lookups `alarms show` and the service make
    """
    CREATE INDEX alarm_events_by_alarm ON alarm_events (gearbox, alarm, time_ns);
    CREATE INDEX feature_frames_by_time ON feature_frames (gearbox, end_ns);
    """,
    # 3: the service -- idempotent event ids (a replay after a crash writes no event twice), the
    # twin's filter state, and the outbox of messages for the broker (written in the same
    # transaction as the events, so no event is published that was not stored, or lost between)
    """
    ALTER TABLE alarm_events ADD COLUMN event_id TEXT;
    CREATE UNIQUE INDEX alarm_events_by_id ON alarm_events (event_id);
    CREATE TABLE service_states (
        gearbox TEXT NOT NULL,
        key TEXT NOT NULL,
        data TEXT NOT NULL,
        PRIMARY KEY (gearbox, key)
    );
    CREATE TABLE outbox (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        topic TEXT NOT NULL,
        payload TEXT NOT NULL,
        qos INTEGER NOT NULL,
        retain INTEGER NOT NULL
    );
    """,
    # 4: whose messages: several services (one per test cell) may share a fleet store, and each
    # delivers only its own gearboxes' messages
    """
    ALTER TABLE outbox ADD COLUMN gearbox TEXT NOT NULL DEFAULT '';
    """,
    # 5: one writer per gearbox (monitor.store.lease), and retention's lookups by time
    """
    CREATE TABLE writer_leases (
        gearbox TEXT PRIMARY KEY,
        holder TEXT NOT NULL,
        host TEXT NOT NULL,
        pid INTEGER NOT NULL,
        url TEXT NOT NULL,
        renewed_ns INTEGER NOT NULL,
        expires_ns INTEGER NOT NULL
    );
    CREATE INDEX alarm_events_by_time ON alarm_events (gearbox, time_ns);
    """,
)
SCHEMA_VERSION = len(MIGRATIONS)


@dataclass(frozen=True, slots=True)
class OutboxMessage:
    """A message for the broker, kept in the store until the broker has it (QoS 1 acknowledged)."""

    topic: str
    payload: str
    qos: int = 0
    retain: bool = False
    id: int = 0


class AlarmStore(Protocol):
    """What gearwatch needs of a store -- events, alarm states, baselines, frames, the service's
    state and the broker's outbox -- whatever holds it (:class:`SqliteStore`,
    :class:`~monitor.store.postgres.PostgresStore`)."""

    def engine_state(self, gearbox: str) -> dict[str, Any] | None: ...

    def save(
        self,
        gearbox: str,
        state: Mapping[str, Any],
        events: Sequence[AlarmEvent],
        states: Mapping[str, Mapping[str, Any]],
        *,
        frames: Iterable[Mapping[str, Any]] = (),
        service: Mapping[str, Any] | None = None,
        outbox: Sequence[tuple[OutboxMessage, AlarmEvent | None]] = (),
    ) -> list[AlarmEvent]: ...

    def add_frames(self, gearbox: str, rows: Iterable[Mapping[str, Any]]) -> int: ...

    def events(self, gearbox: str | None = None, alarm: str | None = None, limit: int | None = None) -> list[AlarmEvent]: ...

    def alarm_states(self, gearbox: str | None = None) -> list[dict[str, Any]]: ...

    def gearboxes(self) -> list[str]: ...

    def baselines(self, gearbox: str | None = None) -> list[dict[str, Any]]: ...

    def frame_count(self, gearbox: str | None = None) -> int: ...

    def frames(
        self, gearbox: str, *, from_ns: int | None = None, to_ns: int | None = None, limit: int = 1000
    ) -> list[dict[str, Any]]: ...

    # the service's state and the broker's outbox (written by save, in the events' transaction)
    def service_state(self, gearbox: str, key: str) -> Any: ...

    def outbox(self, limit: int = 100, gearboxes: Sequence[str] | None = None) -> list[OutboxMessage]: ...

    def outbox_done(self, ids: Sequence[int]) -> None: ...

    def outbox_size(self, gearboxes: Sequence[str] | None = None) -> int: ...

    def trim_outbox(self, max_messages: int, gearboxes: Sequence[str] | None = None) -> int: ...

    def drop_alarms(self, gearbox: str, alarms: Iterable[str]) -> int: ...

    def add_events(
        self, gearbox: str, events: Sequence[AlarmEvent], outbox: Sequence[tuple[OutboxMessage, AlarmEvent | None]] = ()
    ) -> list[AlarmEvent]: ...

    # one writer per gearbox (monitor.store.lease) and retention
    def take_lease(self, gearbox: str, lease: Lease) -> Lease | None: ...

    def release_lease(self, gearbox: str, holder: str) -> None: ...

    def lease(self, gearbox: str) -> Lease | None: ...

    def prune(
        self, gearbox: str, *, frames_before_ns: int | None = None, events_before_ns: int | None = None
    ) -> tuple[int, int]: ...

    def size_bytes(self) -> int: ...

    def close(self) -> None: ...


OPERATOR_KINDS = frozenset(OPERATOR_ACTIONS)
"""The events an operator's action makes (the rest come from frames)."""


def event_id(e: AlarmEvent) -> str:
    """An event's identity: the same state change of the same alarm at the same frame time has the
    same id, so a frame evaluated twice (a restart replaying its source) stores its event once. An
    operator's action is its own event however often it is repeated at one frame time (a quiet
    bus, a source that has ended): its note -- who, and the wall time to the microsecond
    (:func:`~monitor.store.actions.operator_note`) -- is part of its identity."""
    key = f"{e.gearbox}\x1f{e.alarm}\x1f{e.time_ns}\x1f{e.kind}\x1f{e.frame}"
    if e.kind in OPERATOR_KINDS:
        key += f"\x1f{e.note}"
    return hashlib.sha256(key.encode()).hexdigest()[:24]


def finite_or_none(x: Any) -> float | None:
    """`x` as a JSON-ready number: a float, or None for a missing, non-finite or non-numeric value."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


_PATH_LOCKS: dict[str, threading.RLock] = {}
_PATH_LOCKS_GUARD = threading.Lock()


def _path_lock(path: str) -> threading.RLock:
    """One lock per SQLite file in this process: writers of the same file (the service's gearbox
    threads) queue on it and are woken the moment it is free instead of polling in SQLite's busy
    handler, and two of them opening a new file cannot both try to set WAL ("database is locked").
    (Measured: the service's latency did not change with it; the WAL race was real.)"""
    key = os.path.realpath(path)
    with _PATH_LOCKS_GUARD:
        return _PATH_LOCKS.setdefault(key, threading.RLock())


class SqliteStore:
    """An :class:`AlarmStore` in one SQLite file (created on first use)."""

    _wlock: threading.RLock | None = None  # the file's in-process writer lock (none: PostgreSQL)
    _sql: Dialect = SQLITE  # how the statements are written (:mod:`.sql`)

    def __init__(self, path: str | os.PathLike[str], *, busy_timeout_s: float = 10.0, reader: bool = False) -> None:
        """`reader`: a connection for reading only, usable from any thread (one at a time), that
        neither creates nor migrates the file (the service's HTTP API, beside the writers)."""
        self.path = os.fspath(path)
        if Path(self.path).is_dir():
            raise StoreError(f"{self.path}: is a folder; --db takes a SQLite file (created if missing)")
        try:
            self._db = sqlite3.connect(self.path, timeout=busy_timeout_s, isolation_level=None, check_same_thread=not reader)
            if reader:
                return
            self._wlock = _path_lock(self.path)
            with self._wlock:  # two threads setting WAL at once: one gets "database is locked"
                self._db.execute("PRAGMA journal_mode=WAL")
                self._db.execute("PRAGMA foreign_keys=ON")
                self._migrate()
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: not a usable SQLite store ({exc})") from None

    def __enter__(self) -> SqliteStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    @property
    def version(self) -> int:
        return int(self._db.execute("PRAGMA user_version").fetchone()[0])

    def _migrate(self) -> None:
        with self._write():
            have = self.version
            if have > SCHEMA_VERSION:
                raise StoreError(
                    f"{self.path}: store schema version {have} is newer than this gearwatch's "
                    f"({SCHEMA_VERSION}); upgrade gearwatch"
                )
            if have == 0 and self._db.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]:
                raise StoreError(
                    f"{self.path}: a SQLite file that is not a gearwatch store (it has tables but no schema version)"
                )
            for version in range(have, SCHEMA_VERSION):
                for statement in MIGRATIONS[version].split(";"):
                    if statement.strip():
                        self._db.execute(statement)
                self._db.execute(f"PRAGMA user_version = {version + 1}")

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (BEGIN IMMEDIATE: the one writer; others wait for the lock, those
        of this process on :func:`_path_lock` first)."""
        if self._wlock is None:
            yield from self._transaction()
        else:
            with self._wlock:
                yield from self._transaction()

    def _transaction(self) -> Iterator[sqlite3.Connection]:
        try:
            self._db.execute(self._sql.begin)
        except sqlite3.OperationalError as exc:
            raise StoreError(f"{self.path}: cannot take the write lock ({exc}); is another gearwatch writing to it?") from None
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    # -- writing ----------------------------------------------------------------------------

    def save(
        self,
        gearbox: str,
        state: Mapping[str, Any],
        events: Sequence[AlarmEvent],
        states: Mapping[str, Mapping[str, Any]],
        *,
        frames: Iterable[Mapping[str, Any]] = (),
        service: Mapping[str, Any] | None = None,
        outbox: Sequence[tuple[OutboxMessage, AlarmEvent | None]] = (),
    ) -> list[AlarmEvent]:
        """The engine's state, its new events and each alarm's state -- with the service's frames,
        its state (``service``: key -> JSON-ready value) and its broker messages -- in one
        transaction: after a crash the store holds all of a batch or none of it. An event already
        stored (same :func:`event_id`) is not stored again, and a message whose event was already
        stored is not queued again. Returns the events stored now."""
        with self._write() as db:
            db.execute(
                self._sql.upsert("engine_states", ("gearbox", "data", "updated_ns")),
                (gearbox, json.dumps(state), state.get("last_time_ns")),
            )
            stored = [e for e in events if self._insert_event(db, e)]
            kept = {id(e) for e in stored}
            db.executemany(
                self._sql.insert("outbox", ("gearbox", "topic", "payload", "qos", "retain")),
                [(gearbox, m.topic, m.payload, m.qos, int(m.retain)) for m, e in outbox if e is None or id(e) in kept],
            )
            self._save_states(db, gearbox, states)
            self._insert_frames(db, gearbox, frames)
            for key, value in (service or {}).items():
                db.execute(
                    self._sql.upsert("service_states", ("gearbox", "key", "data")),
                    (gearbox, key, json.dumps(value)),
                )
        return stored

    _EVENT_COLUMNS = ("gearbox", "alarm", "time_ns", "kind", "state_before", "state_after", "severity", "direction", "value",
                      "limit_value", "op_class", "frame", "note", "event_id")  # fmt: skip

    def _insert_event(self, db: sqlite3.Connection, e: AlarmEvent) -> bool:
        cur = db.execute(
            self._sql.insert_new("alarm_events", self._EVENT_COLUMNS),
            (e.gearbox, e.alarm, e.time_ns, e.kind, e.state_before, e.state_after, e.severity, e.direction,
             finite_or_none(e.value), finite_or_none(e.limit), e.op_class, e.frame, e.note, event_id(e)),
        )  # fmt: skip
        return cur.rowcount == 1

    def _save_states(self, db: sqlite3.Connection, gearbox: str, states: Mapping[str, Mapping[str, Any]]) -> None:
        cols = ("gearbox", "alarm", "state", "severity", "direction", "since_ns", "last_value", "raised")
        for alarm, s in states.items():
            db.execute(
                self._sql.upsert("alarm_states", cols),
                (
                    gearbox,
                    alarm,
                    s["state"],
                    s["severity"],
                    s["direction"],
                    s["since_ns"],
                    finite_or_none(s["last_value"]),
                    s["raised"],
                ),
            )
            for op_class, b in s.get("baselines", {}).items():
                db.execute(
                    self._sql.upsert("baselines", ("gearbox", "alarm", "op_class", "median", "sigma", "learned_ns")),
                    (gearbox, alarm, op_class, b["median"], b["sigma"], b["learned_ns"]),
                )

    def _insert_frames(self, db: sqlite3.Connection, gearbox: str, rows: Iterable[Mapping[str, Any]]) -> int:
        data = [
            (gearbox, str(r["frame"]), int(r["start_ns"]), int(r["end_ns"]),
             json.dumps({k: finite_or_none(v) if isinstance(v, float) else v for k, v in r.items()}))
            for r in rows
        ]  # fmt: skip
        db.executemany(self._sql.upsert("feature_frames", ("gearbox", "frame", "start_ns", "end_ns", "data")), data)
        return len(data)

    def add_frames(self, gearbox: str, rows: Iterable[Mapping[str, Any]]) -> int:
        """Feature frames (one table row each: ``frame``, ``start_ns``, ``end_ns`` and values);
        a frame stored before is replaced. Returns how many were written."""
        with self._write() as db:
            return self._insert_frames(db, gearbox, rows)

    # -- the service's state and outbox -----------------------------------------------------

    def service_state(self, gearbox: str, key: str) -> Any:
        """A value the service saved with :meth:`save` (None when there is none)."""
        where, args = self._sql.where(gearbox=gearbox, key=key)
        row = self._db.execute(f"SELECT data FROM service_states{where}", args).fetchone()
        return None if row is None else json.loads(row[0])

    def outbox(self, limit: int = 100, gearboxes: Sequence[str] | None = None) -> list[OutboxMessage]:
        """The oldest messages not yet delivered (of `gearboxes`, default all), in the order they
        were queued."""
        where, args = self._sql.among("gearbox", gearboxes)
        rows = self._db.execute(
            f"SELECT id, topic, payload, qos, retain FROM outbox{where} ORDER BY id LIMIT {self._sql.p}", (*args, int(limit))
        )
        return [OutboxMessage(t, pl, int(q), bool(r), int(i)) for i, t, pl, q, r in rows]

    def outbox_done(self, ids: Sequence[int]) -> None:
        """Messages the broker has (QoS 1: acknowledged; QoS 0: handed to the socket)."""
        with self._write() as db:
            db.executemany(f"DELETE FROM outbox WHERE id = {self._sql.p}", [(int(i),) for i in ids])

    def outbox_size(self, gearboxes: Sequence[str] | None = None) -> int:
        where, args = self._sql.among("gearbox", gearboxes)
        return int(self._db.execute(f"SELECT count(*) FROM outbox{where}", args).fetchone()[0])

    def trim_outbox(self, max_messages: int, gearboxes: Sequence[str] | None = None) -> int:
        """Keep the outbox (of `gearboxes`) within `max_messages`: the oldest QoS 0 messages
        (feature updates, whose retained successors say the same) go first, alarm events (QoS 1)
        never. Returns how many were dropped."""
        excess = self.outbox_size(gearboxes) - max_messages
        if excess <= 0:
            return 0
        where, args = self._sql.among("gearbox", gearboxes)
        qos0 = f"{where} AND qos = 0" if where else " WHERE qos = 0"
        sql = f"DELETE FROM outbox WHERE id IN (SELECT id FROM outbox{qos0} ORDER BY id LIMIT {self._sql.p})"
        with self._write() as db:
            cur = db.execute(sql, (*args, excess))
        return int(cur.rowcount)

    def drop_alarms(self, gearbox: str, alarms: Iterable[str]) -> int:
        """Forget the states and learned baselines of `alarms` (rules a reload removed); their
        events stay, the audit trail. Returns how many alarm states were removed."""
        names = [(gearbox, a) for a in alarms]
        if not names:
            return 0
        p = self._sql.p
        with self._write() as db:
            before = self._count_states(db, gearbox)
            db.executemany(f"DELETE FROM alarm_states WHERE gearbox = {p} AND alarm = {p}", names)
            db.executemany(f"DELETE FROM baselines WHERE gearbox = {p} AND alarm = {p}", names)
            return before - self._count_states(db, gearbox)

    def add_events(
        self, gearbox: str, events: Sequence[AlarmEvent], outbox: Sequence[tuple[OutboxMessage, AlarmEvent | None]] = ()
    ) -> list[AlarmEvent]:
        """Events (with their broker messages) that change no engine or alarm state -- a gearbox's
        pipeline that stopped -- in one transaction, each once (:func:`event_id`). Returns those
        stored now."""
        with self._write() as db:
            stored = [e for e in events if self._insert_event(db, e)]
            kept = {id(e) for e in stored}
            db.executemany(
                self._sql.insert("outbox", ("gearbox", "topic", "payload", "qos", "retain")),
                [(gearbox, m.topic, m.payload, m.qos, int(m.retain)) for m, e in outbox if e is None or id(e) in kept],
            )
        return stored

    # -- one writer per gearbox (monitor.store.lease) ---------------------------------------

    _LEASE_COLUMNS = ("holder", "host", "pid", "url", "renewed_ns", "expires_ns")

    def take_lease(self, gearbox: str, lease: Lease) -> Lease | None:
        """Take or renew the writer lease of `gearbox` for `lease`'s holder. Returns None when it
        is ours now, or the live lease of another holder (and writes nothing)."""
        with self._write() as db:
            if self._sql.serialize:  # PostgreSQL: two services taking a lease not yet stored, one at a time
                db.execute(self._sql.serialize, (gearbox,))
            held = self._lease(db, gearbox)
            if held is not None and held.holder != lease.holder and held.live():
                return held
            db.execute(
                self._sql.upsert("writer_leases", ("gearbox", *self._LEASE_COLUMNS)),
                (gearbox, lease.holder, lease.host, lease.pid, lease.url, lease.renewed_ns, lease.expires_ns),
            )
            RUNNING.add(lease.holder)  # binds this process's other holders too
        return None

    def release_lease(self, gearbox: str, holder: str) -> None:
        """Give the lease of `gearbox` up, if `holder` holds it (a clean stop)."""
        p = self._sql.p
        RUNNING.discard(holder)
        with self._write() as db:
            db.execute(f"DELETE FROM writer_leases WHERE gearbox = {p} AND holder = {p}", (gearbox, holder))

    def lease(self, gearbox: str) -> Lease | None:
        """The stored lease of `gearbox` (live or not), or None."""
        return self._lease(self._db, gearbox)

    def _lease(self, db: Any, gearbox: str) -> Lease | None:
        where, args = self._sql.where(gearbox=gearbox)
        row = db.execute(f"SELECT {', '.join(self._LEASE_COLUMNS)} FROM writer_leases{where}", args).fetchone()
        return None if row is None else Lease(str(row[0]), str(row[1]), int(row[2]), str(row[3]), int(row[4]), int(row[5]))

    # -- retention --------------------------------------------------------------------------

    def prune(self, gearbox: str, *, frames_before_ns: int | None = None, events_before_ns: int | None = None) -> tuple[int, int]:
        """Delete the feature frames of `gearbox` that end before `frames_before_ns` and the alarm
        events before `events_before_ns` (None: keep them). Returns how many of each went. The
        space they held is reused by later rows (SQLite's free pages, PostgreSQL's vacuum), so a
        store pruned to a span stays at the size of that span."""
        p = self._sql.p
        with self._write() as db:
            counts = [0, 0]
            for i, (table, column, before) in enumerate(
                (("feature_frames", "end_ns", frames_before_ns), ("alarm_events", "time_ns", events_before_ns))
            ):
                if before is not None:
                    sql = f"DELETE FROM {table} WHERE gearbox = {p} AND {column} < {p}"
                    counts[i] = int(db.execute(sql, (gearbox, int(before))).rowcount)
        return counts[0], counts[1]

    def size_bytes(self) -> int:
        """The store's size on disk: the SQLite file with its write-ahead log."""
        return sum(os.path.getsize(f) for f in (self.path, self.path + "-wal") if os.path.exists(f))

    def _count_states(self, db: Any, gearbox: str) -> int:
        return int(db.execute(f"SELECT count(*) FROM alarm_states WHERE gearbox = {self._sql.p}", (gearbox,)).fetchone()[0])

    # -- reading ----------------------------------------------------------------------------

    def engine_state(self, gearbox: str) -> dict[str, Any] | None:
        where, args = self._sql.where(gearbox=gearbox)
        row = self._db.execute(f"SELECT data FROM engine_states{where}", args).fetchone()
        return None if row is None else dict(json.loads(row[0]))

    def events(self, gearbox: str | None = None, alarm: str | None = None, limit: int | None = None) -> list[AlarmEvent]:
        """Events in the order they happened (the last `limit` of them)."""
        where, args = self._sql.where(gearbox=gearbox, alarm=alarm)
        sql = (
            "SELECT gearbox, alarm, time_ns, kind, state_before, state_after, severity, direction, value, limit_value, "
            f"op_class, frame, note FROM alarm_events{where} ORDER BY time_ns DESC, id DESC"
        )
        if limit is not None:
            sql += f" LIMIT {int(limit)}"
        out = [
            AlarmEvent(g, a, t, k, sb, sa, sev, d, math.nan if v is None else v, math.nan if lim is None else lim, oc, fr, no)
            for g, a, t, k, sb, sa, sev, d, v, lim, oc, fr, no in self._db.execute(sql, args)
        ]
        return out[::-1]

    def alarm_states(self, gearbox: str | None = None) -> list[dict[str, Any]]:
        where, args = self._sql.where(gearbox=gearbox)
        cols = ("gearbox", "alarm", "state", "severity", "direction", "since_ns", "last_value", "raised")
        rows = self._db.execute(f"SELECT {', '.join(cols)} FROM alarm_states{where} ORDER BY gearbox, alarm", args)
        return [dict(zip(cols, r, strict=True)) for r in rows]

    def baselines(self, gearbox: str | None = None) -> list[dict[str, Any]]:
        where, args = self._sql.where(gearbox=gearbox)
        cols = ("gearbox", "alarm", "op_class", "median", "sigma", "learned_ns")
        rows = self._db.execute(f"SELECT {', '.join(cols)} FROM baselines{where} ORDER BY gearbox, alarm, op_class", args)
        return [dict(zip(cols, r, strict=True)) for r in rows]

    def frame_count(self, gearbox: str | None = None) -> int:
        where, args = self._sql.where(gearbox=gearbox)
        return int(self._db.execute(f"SELECT count(*) FROM feature_frames{where}", args).fetchone()[0])

    def frames(
        self, gearbox: str, *, from_ns: int | None = None, to_ns: int | None = None, limit: int = 1000
    ) -> list[dict[str, Any]]:
        """The stored frames of `gearbox` that end in [`from_ns`, `to_ns`] (None: unbounded), in
        time order: the last `limit` of them."""
        p = self._sql.p
        where, args = f" WHERE gearbox = {p}", list[Any]([gearbox])
        for op, bound in ((">=", from_ns), ("<=", to_ns)):
            if bound is not None:
                where += f" AND end_ns {op} {p}"
                args.append(int(bound))
        sql = f"SELECT data FROM feature_frames{where} ORDER BY end_ns DESC LIMIT {p}"
        rows = [json.loads(r[0]) for r in self._db.execute(sql, (*args, int(limit)))]
        return rows[::-1]

    def gearboxes(self) -> list[str]:
        rows = self._db.execute("SELECT gearbox FROM engine_states UNION SELECT gearbox FROM alarm_states ORDER BY 1")
        return [r[0] for r in rows]
