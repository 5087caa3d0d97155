"""The persistent life log: an embedded SQLite database with one row per finished touchdown.

``<log_dir>/bearing_events.sqlite`` (node parameter ``event_db``). Rows are keyed by bearing (``hardware_id``) and a
per-bearing event number, and say which life of the bearing they belong to and which recording holds them.

Durability. Each :meth:`LifeLog.record` is its own transaction, committed before it returns, so a node killed at any
later moment loses no finished event. The journal is a write-ahead log (``journal_mode=WAL``) with
``synchronous=FULL``: the WAL is fsynced at every commit. ``NORMAL`` would already survive a killed process (the
committed frames are in the OS's page cache) but may lose the last commits on a power loss or OS crash, and a
touchdown is often caused by a power loss; at a few events a day the fsync (milliseconds) costs nothing.

Concurrency. WAL lets readers (``bearing-events list``) read while the node writes; writers take the write lock at
the start of their transaction (``BEGIN IMMEDIATE``) and wait up to ``busy_timeout_s`` for another writer. One
:class:`LifeLog` may be used from several threads (a lock serialises its connection).

Schema (version :data:`SCHEMA_VERSION`, in table ``schema_version``): ``lives (bearing, life, started_at,
replaced_at)`` with times in ns, primary key ``(bearing, life)``; ``events`` with one column per
:class:`~bearing_ros.monitor.touchdown.TouchdownEvent` field, primary key ``(bearing, event_id)``, ``(bearing, life)``
referencing ``lives``, and ``recording_deleted_ns``: when the disk budget (``max_log_bytes``) deleted a recorded
part that held the event (NULL while it is there, as far as the log knows). That column is an addition to version 1
that older readers ignore; a database made before it gets it when it is opened for writing. Version 2 adds the
model's validity per event (``outside_validity_time_s``, ``first_invalid_reason``): a version 1 database is migrated
in place when it is opened for writing (the columns added, NULL for the events recorded before: not known) and read
as it is (those columns NULL) when opened read-only. Version 3 adds the node's ``namespace`` per event (the bearing's
topics in a recording of several), version 4 the orbit's figures (``forward_whirl_time_s``, ``whirl_direction``,
``peak_penetration_m``), each migrated the same way. See docs/events.md.
"""
from __future__ import annotations

import contextlib
import os
import sqlite3
import threading
from pathlib import Path
from typing import NamedTuple

from bearing_ros.monitor.touchdown import FIELD_NAMES, OPTIONAL_FIELDS, SQL_TYPES, Totals, TouchdownEvent

from .errors import LifeLogBusy, LifeLogError

SCHEMA_VERSION = 4
#: The event columns each schema version added (a database of an older version gets them by migration).
ADDED_COLUMNS = {2: ('outside_validity_time_s', 'first_invalid_reason'), 3: ('namespace',),
                 4: ('forward_whirl_time_s', 'whirl_direction', 'peak_penetration_m')}
DEFAULT_FILENAME = 'bearing_events.sqlite'
#: the column (not a TouchdownEvent field) that says when the disk budget deleted a part of the event's recording
DELETED_COLUMN = 'recording_deleted_ns'


#: sqlite3 error codes of a database held by another connection
_BUSY_CODES = frozenset({sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED})


def _write_error(message: str, exc: sqlite3.Error) -> LifeLogError:
    """``message: exc`` as :class:`LifeLogBusy` when the database was locked by another connection, else as
    :class:`LifeLogError`."""
    busy = (getattr(exc, 'sqlite_errorcode', None) in _BUSY_CODES
            or getattr(exc, 'sqlite_errorcode', None) is None and 'locked' in str(exc))
    return (LifeLogBusy if busy else LifeLogError)(f'{message}: {exc}')


def default_path(log_dir: str | os.PathLike) -> Path:
    """``<log_dir>/bearing_events.sqlite``."""
    return Path(log_dir) / DEFAULT_FILENAME


class Life(NamedTuple):
    """One life of one bearing: times in ns, ``replaced_at`` None while it is the current life."""

    bearing: str
    life: int
    started_at: int | None
    replaced_at: int | None


def _schema() -> list[str]:
    columns = []
    for name in FIELD_NAMES:
        null = '' if name in OPTIONAL_FIELDS else ' NOT NULL'
        columns.append(f'    {name} {SQL_TYPES[name]}{null}')
    columns.append(f'    {DELETED_COLUMN} INTEGER')
    return [
        'CREATE TABLE schema_version (version INTEGER NOT NULL)',
        'CREATE TABLE lives (\n    bearing TEXT NOT NULL,\n    life INTEGER NOT NULL CHECK (life >= 1),\n'
        '    started_at INTEGER,\n    replaced_at INTEGER,\n    PRIMARY KEY (bearing, life)\n)',
        'CREATE TABLE events (\n' + ',\n'.join(columns) + ',\n    PRIMARY KEY (bearing, event_id),\n'
        '    FOREIGN KEY (bearing, life) REFERENCES lives (bearing, life)\n)',
        'CREATE INDEX events_by_life ON events (bearing, life, event_id)',
        'CREATE INDEX events_by_time ON events (start_time_ns)',
    ]


#: The CREATE statements of the schema (version :data:`SCHEMA_VERSION`; docs/events.md shows them).
SCHEMA_SQL: tuple[str, ...] = tuple(_schema())


def _select(columns) -> str:
    """SELECT of every event field from a table with ``columns``; a field it lacks (a version 1 database opened
    read-only) reads as NULL."""
    return 'SELECT ' + ', '.join(n if n in columns else f'NULL AS {n}' for n in FIELD_NAMES) + ' FROM events'


_INSERT_LIFE = 'INSERT INTO lives (bearing, life, started_at, replaced_at) VALUES (?, ?, ?, NULL)'
_INSERT = ('INSERT INTO events (' + ', '.join(FIELD_NAMES) + ') VALUES (' + ', '.join('?' * len(FIELD_NAMES)) + ')')


class LifeLog:
    """The life log at ``path``: created with its schema if absent (``create=True``), else opened and checked.

    ``create=False`` raises :class:`LifeLogError` when the file does not exist or is not a bearing events database,
    and never creates a file; ``readonly=True`` (readers such as the CLI) also opens the file read-only, so
    :meth:`record` and :meth:`bearing_replaced` raise :class:`LifeLogError`.
    """

    def __init__(self, path: str | os.PathLike, *, create: bool = True, readonly: bool = False,
                 busy_timeout_s: float = 5.0):
        self.path = Path(path)
        self.readonly = bool(readonly)
        self._busy_timeout_ms = int(busy_timeout_s * 1000)
        create = bool(create) and not self.readonly
        self._lock = threading.RLock()
        if not create and not self.path.is_file():
            raise LifeLogError(f'no events database at {self.path}')
        if create:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        mode = 'ro' if self.readonly else 'rwc' if create else 'rw'
        try:
            self._db = sqlite3.connect(f'{self.path.resolve().as_uri()}?mode={mode}', uri=True,
                                       timeout=busy_timeout_s, isolation_level=None, check_same_thread=False)
        except sqlite3.Error as exc:
            raise LifeLogError(f'cannot open {self.path}: {exc}') from None
        self._db.row_factory = sqlite3.Row
        try:
            self._db.execute(f'PRAGMA busy_timeout = {self._busy_timeout_ms}')
            tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if tables and 'schema_version' not in tables:      # another program's database: not touched
                raise LifeLogError(f'{self.path} is not a bearing events database (no schema_version table)')
            if not self.readonly:
                journal = self._db.execute('PRAGMA journal_mode = WAL').fetchone()[0]
                if str(journal).lower() != 'wal':
                    raise LifeLogError(f'{self.path}: cannot use WAL journal mode (got {journal!r})')
                self._db.execute('PRAGMA synchronous = FULL')
                self._db.execute('PRAGMA foreign_keys = ON')
            self._init_schema(create)
        except sqlite3.DatabaseError as exc:
            self._db.close()
            error = _write_error(f'{self.path}: cannot open', exc)
            if isinstance(error, LifeLogBusy):
                raise error from None
            raise LifeLogError(f'{self.path} is not a bearing events database: {exc}') from None
        except LifeLogError:
            self._db.close()
            raise

    # --- schema -------------------------------------------------------------------------------------------------
    def _schema_ready(self) -> bool:
        """The file already holds this schema version with every column (a read: it never waits for a writer
        of another process, so a node starts while another process holds the write lock)."""
        with self._lock:
            self._db.execute('BEGIN')
            try:
                tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
                if 'schema_version' not in tables:
                    return False
                version = self._db.execute('SELECT MAX(version) FROM schema_version').fetchone()[0]
                columns = {r[1] for r in self._db.execute('PRAGMA table_info(events)')}
            finally:
                self._db.execute('COMMIT')
        self._has_deleted_column = DELETED_COLUMN in columns
        self._select_events = _select(columns)
        return version == SCHEMA_VERSION and (self._has_deleted_column or self.readonly)

    def _init_schema(self, create: bool) -> None:
        if self._schema_ready():
            return
        with self._lock:
            self._db.execute('BEGIN IMMEDIATE' if create else 'BEGIN')
            try:
                tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
                if 'schema_version' not in tables:
                    if tables or not create:
                        raise LifeLogError(f'{self.path} is not a bearing events database (no schema_version table)')
                    for statement in SCHEMA_SQL:
                        self._db.execute(statement)
                    self._db.execute('INSERT INTO schema_version (version) VALUES (?)', (SCHEMA_VERSION,))
                row = self._db.execute('SELECT MAX(version) FROM schema_version').fetchone()
                version = row[0]
                if not isinstance(version, int) or not 1 <= version <= SCHEMA_VERSION:
                    raise LifeLogError(f'{self.path}: schema version {version}, this bearing_ros reads versions 1 to '
                                       f'{SCHEMA_VERSION}')
                if version < SCHEMA_VERSION and not self.readonly:
                    # migration in place: the columns of the later versions, NULL for the events already there
                    columns = {r[1] for r in self._db.execute('PRAGMA table_info(events)')}
                    for added in range(version + 1, SCHEMA_VERSION + 1):
                        for name in ADDED_COLUMNS.get(added, ()):
                            if name not in columns:
                                self._db.execute(f'ALTER TABLE events ADD COLUMN {name} {SQL_TYPES[name]}')
                    self._db.execute('UPDATE schema_version SET version = ?', (SCHEMA_VERSION,))
                columns = {r[1] for r in self._db.execute('PRAGMA table_info(events)')}
                self._select_events = _select(columns)
                self._has_deleted_column = DELETED_COLUMN in columns
                if not self._has_deleted_column and not self.readonly:
                    # a database made before the column: added in place (NULL for every row), still version 1
                    self._db.execute(f'ALTER TABLE events ADD COLUMN {DELETED_COLUMN} INTEGER')
                    self._has_deleted_column = True
                self._db.execute('COMMIT')
            except BaseException:
                self._db.execute('ROLLBACK')
                raise

    # --- writing ------------------------------------------------------------------------------------------------
    def _begin_write(self, wait_s: float | None = None) -> None:
        self._open_db()
        if self.readonly:
            raise LifeLogError(f'{self.path}: opened read-only')
        try:
            if wait_s is None:
                self._db.execute('BEGIN IMMEDIATE')
            else:                     # this write waits wait_s for another writer's lock, not busy_timeout_s
                self._db.execute(f'PRAGMA busy_timeout = {int(wait_s * 1000)}')
                try:
                    self._db.execute('BEGIN IMMEDIATE')
                finally:
                    self._db.execute(f'PRAGMA busy_timeout = {self._busy_timeout_ms}')
        except sqlite3.Error as exc:
            raise _write_error(f'{self.path}: cannot write', exc) from None

    @contextlib.contextmanager
    def _writing(self, what: str, wait_s: float | None = None):
        """A write transaction under the lock: committed when the block ends, rolled back when it raises; an
        sqlite3 error becomes one :class:`LifeLogError` line, ``<path>: <what> not written: <error>``."""
        with self._lock:
            self._begin_write(wait_s)
            try:
                yield
                self._db.execute('COMMIT')
            except sqlite3.Error as exc:
                self._rollback()
                raise _write_error(f'{self.path}: {what} not written', exc) from None
            except BaseException:
                self._rollback()
                raise

    def _rollback(self) -> None:
        """Roll back the open write transaction, if SQLite has not already (a failed COMMIT may have)."""
        if self._db.in_transaction:
            self._db.execute('ROLLBACK')

    def _current_life(self, bearing: str) -> int | None:
        row = self._db.execute('SELECT MAX(life) FROM lives WHERE bearing = ?', (bearing,)).fetchone()
        return row[0]

    def record(self, event: TouchdownEvent, wait_s: float | None = None) -> None:
        """Write one finished event, committed (durably) before this returns; waiting ``wait_s`` (default
        ``busy_timeout_s``) for another connection's lock (then :class:`LifeLogBusy`).

        The event must belong to the bearing's current life (:meth:`totals`); the first event of a bearing opens
        its life 1. A second event with the same ``(bearing, event_id)`` or one for a life that is no longer current
        (the bearing was replaced since) raises :class:`LifeLogError` and writes nothing.
        """
        if not isinstance(event, TouchdownEvent):
            raise TypeError(f'record() takes a TouchdownEvent, got {type(event).__name__}')
        with self._writing(f'event {event.event_id}', wait_s):
            current = self._current_life(event.bearing)
            if current is None:
                self._db.execute(_INSERT_LIFE, (event.bearing, 1, event.start_time_ns))
                current = 1
            if event.life != current:
                raise LifeLogError(f'event {event.event_id} of bearing {event.bearing!r} is for life {event.life}, '
                                   f'but its current life is {current}')
            try:
                self._db.execute(_INSERT, event.as_row())
            except sqlite3.IntegrityError as exc:
                raise LifeLogError(f'event {event.event_id} of bearing {event.bearing!r} not written: {exc}') from None

    def bearing_replaced(self, bearing: str, now_ns: int) -> int:
        """The bearing was replaced at ``now_ns``: close its current life and start the next; returns the new life.

        The old life's events stay, with their life number. A bearing with no row yet gets a life 1 (start
        unknown) that is closed at once, so the new bearing is life 2.
        """
        now_ns = int(now_ns)
        with self._writing(f'replacement of {bearing!r}'):
            current = self._current_life(bearing)
            if current is None:
                self._db.execute(_INSERT_LIFE, (bearing, 1, None))
                current = 1
            self._db.execute('UPDATE lives SET replaced_at = ? WHERE bearing = ? AND life = ?',
                             (now_ns, bearing, current))
            self._db.execute(_INSERT_LIFE, (bearing, current + 1, now_ns))
        return current + 1

    def recording_deleted(self, part: str | os.PathLike, start_ns: int, end_ns: int, deleted_at_ns: int) -> int:
        """The disk budget deleted the recorded ``part`` (``<bag>/<bag>_<k>.mcap``), which held log times
        [``start_ns``, ``end_ns``], at ``deleted_at_ns``: the events whose ``recording`` names its bag or that part
        (by name) and whose recording window overlaps it get ``recording_deleted_ns`` (the first deletion is kept).
        The rows stay. The number of rows marked."""
        part = Path(part)
        names = {part.parent.name, part.name}
        with self._writing('recording deletion'):
            rows = self._db.execute(
                f'SELECT bearing, event_id, recording FROM events WHERE {DELETED_COLUMN} IS NULL AND '
                'recording_start_ns <= ? AND recording_end_ns >= ?', (int(end_ns), int(start_ns))).fetchall()
            hits = [(r[0], r[1]) for r in rows if r[2] and Path(r[2]).name in names]
            for bearing, event_id in hits:
                self._db.execute(f'UPDATE events SET {DELETED_COLUMN} = ? WHERE bearing = ? AND event_id = ?',
                                 (int(deleted_at_ns), bearing, event_id))
        return len(hits)

    def recording_deleted_at(self, event_id: int, bearing: str) -> int | None:
        """When the disk budget deleted (a part of) the recording of an event, ns; None if it did not (or the
        database predates the column and is opened read-only)."""
        if not self._has_deleted_column:
            return None
        rows = self._query(f'SELECT {DELETED_COLUMN} FROM events WHERE event_id = ? AND bearing = ?',
                           (int(event_id), bearing))
        return rows[0][0] if rows else None

    # --- reading ------------------------------------------------------------------------------------------------
    def _open_db(self) -> sqlite3.Connection:
        if self._db is None:
            raise LifeLogError(f'{self.path}: the life log is closed')
        return self._db

    def _query(self, sql: str, params: tuple = ()) -> list[sqlite3.Row]:
        with self._lock:
            self._open_db()
            try:
                return self._db.execute(sql, params).fetchall()
            except sqlite3.Error as exc:
                raise LifeLogError(f'{self.path}: {exc}') from None

    def totals(self, bearing: str) -> Totals:
        """Where the bearing's current life stands: a restarted node continues from here (no write)."""
        with self._lock:
            self._open_db()
            try:
                self._db.execute('BEGIN')          # one snapshot for the three reads
                try:
                    life = self._current_life(bearing) or 1
                    last = self._db.execute(self._select_events + ' WHERE bearing = ? AND life = ? ORDER BY event_id '
                                            'DESC LIMIT 1', (bearing, life)).fetchone()
                    top = self._db.execute('SELECT MAX(event_id) FROM events WHERE bearing = ?', (bearing,)).fetchone()
                finally:
                    self._db.execute('COMMIT')
            except sqlite3.Error as exc:
                raise LifeLogError(f'{self.path}: {exc}') from None
        next_id = (top[0] or 0) + 1
        if last is None:
            return Totals(life, 0, 0.0, 0.0, next_id, None)
        event = TouchdownEvent.from_row(last)
        return Totals(life, event.cumulative_drops, event.cumulative_heat_energy_j, event.cumulative_damage, next_id,
                      event)

    def events(self, bearing: str | None = None, life: int | None = None) -> list[TouchdownEvent]:
        """Events in time order (start time, then bearing and event_id), optionally of one bearing and/or life."""
        where, params = [], []
        if bearing is not None:
            where.append('bearing = ?')
            params.append(bearing)
        if life is not None:
            where.append('life = ?')
            params.append(int(life))
        sql = (self._select_events + (' WHERE ' + ' AND '.join(where) if where else '')
               + ' ORDER BY start_time_ns, bearing, event_id')
        return [TouchdownEvent.from_row(r) for r in self._query(sql, tuple(params))]

    def event(self, event_id: int, bearing: str | None = None) -> TouchdownEvent | None:
        """One event, None if there is none; without ``bearing`` an id that several bearings have raises
        :class:`LifeLogError` naming them."""
        if bearing is None:
            rows = self._query(self._select_events + ' WHERE event_id = ? ORDER BY bearing', (int(event_id),))
        else:
            rows = self._query(self._select_events + ' WHERE event_id = ? AND bearing = ?',
                               (int(event_id), bearing))
        if not rows:
            return None
        if len(rows) > 1:
            names = ', '.join(repr(r['bearing']) for r in rows)
            raise LifeLogError(f'event {event_id} exists for bearings {names}: name the bearing')
        return TouchdownEvent.from_row(rows[0])

    def lives(self, bearing: str | None = None) -> list[Life]:
        """The lives of one bearing or of all, by bearing and life."""
        if bearing is None:
            rows = self._query('SELECT bearing, life, started_at, replaced_at FROM lives ORDER BY bearing, life')
        else:
            rows = self._query('SELECT bearing, life, started_at, replaced_at FROM lives WHERE bearing = ? '
                               'ORDER BY life', (bearing,))
        return [Life(*tuple(r)) for r in rows]

    def bearings(self) -> list[str]:
        """Every bearing with a life in the log, sorted."""
        return [r[0] for r in self._query('SELECT DISTINCT bearing FROM lives ORDER BY bearing')]

    # --- lifetime -----------------------------------------------------------------------------------------------
    def close(self) -> None:
        with self._lock:
            if self._db is not None:
                self._db.close()
                self._db = None

    def __enter__(self) -> 'LifeLog':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
