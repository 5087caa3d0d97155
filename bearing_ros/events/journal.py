"""The writing side of a life log for a running monitor: finished events committed in order, never lost (no ROS).

:class:`EventJournal` owns one :class:`~bearing_ros.events.log.LifeLog` and a writer thread of its own. The node
hands it each finished event before publishing it (:meth:`EventJournal.append`, which never waits for a lock): when
nothing waits and the log is free the event is committed there and then, so a published event is a committed one;
otherwise it is queued, and the writer commits the queue in order, one transaction an event. What can go wrong:

- **The database is locked** by another process (a writer of its own, ``sqlite3`` with ``BEGIN EXCLUSIVE``, a backup
  tool): an attempt waits ``attempt_timeout_s`` for the lock, then the writer logs one WARN (how many events wait),
  retries every ``retry_period_s`` for as long as the lock is held, and logs when the queue is committed. Nothing is
  dropped and nothing overtakes: the events wait in memory in their order, the recording deletions
  (:meth:`EventJournal.recording_deleted`) behind the events that ended before them.
- **The life log cannot be opened** at start (not a SQLite file, a schema this version does not read, a directory in
  its place, no permission): the file is left as it is (it is evidence), the journal WARNs and writes to a new log
  beside it, ``<stem>.<UTC time>.sqlite`` (or, if that directory is not writable, in the temporary directory); if
  no log can be opened at all the events are kept in memory only. The bearing's totals then start from zero in the
  new log (the old file's could not be read). :meth:`EventJournal.problem` says so, with both paths.
- **Another error** on a write (disk I/O, an event refused by the log): logged as ERROR; that event goes to the
  unsaved file (below) and the queue goes on.
- **Shutdown with events still waiting** (the lock was never released): :meth:`EventJournal.close` tries until its
  timeout, then writes what is left as JSON lines (one :meth:`~bearing_ros.monitor.touchdown.TouchdownEvent.as_dict`
  a line) to ``<log path>.unsaved-<UTC time>.jsonl`` and logs ERROR naming it.

``log(level, message)`` receives 'info', 'warn' and 'error' lines (the node passes its ROS logger).
"""
from __future__ import annotations

import json
import tempfile
import threading
import time
from collections import deque
from pathlib import Path
from typing import Callable

from bearing_ros.monitor.touchdown import Totals, TouchdownEvent

from .errors import LifeLogBusy, LifeLogError
from .log import LifeLog

#: how long one write attempt waits for another connection's lock, s
ATTEMPT_TIMEOUT_S = 0.5
#: how often a locked log is tried again, s
RETRY_PERIOD_S = 0.5
#: how long :meth:`EventJournal.close` keeps trying to commit what waits, s
CLOSE_TIMEOUT_S = 5.0


def _utc_stamp(now_ns: int) -> str:
    return time.strftime('%Y%m%dT%H%M%SZ', time.gmtime(now_ns / 1e9))


def _no_log(level: str, message: str) -> None:
    pass


class EventJournal:
    """The life log at ``path`` as a queue of writes with a writer thread (module docstring)."""

    def __init__(self, path: str | Path, log: Callable[[str, str], None] | None = None,
                 attempt_timeout_s: float = ATTEMPT_TIMEOUT_S, retry_period_s: float = RETRY_PERIOD_S,
                 now_ns: Callable[[], int] = time.time_ns):
        self.requested_path = Path(path)
        self._log_to = log or _no_log
        self._attempt_timeout_s = float(attempt_timeout_s)
        self._retry_period_s = float(retry_period_s)
        self._now_ns = now_ns
        self.open_error: str | None = None     # why the requested file could not be used
        self.log_path: Path | None = None      # the file written to (None: memory only)
        self._db: LifeLog | None = self._open()
        self._queue: deque = deque()           # ('event', TouchdownEvent) | ('deleted', (part, start, end, at))
        self._cond = threading.Condition()
        self._closing = False
        self._working = False                  # the writer is at the queue's head
        self._busy_since: float | None = None  # monotonic s of the first locked attempt of the current wait
        self._busy_error: str | None = None
        self._committed = 0
        self._unsaved: list[TouchdownEvent] = []   # events that could not be committed (written out at close)
        self.unsaved_path: Path | None = None
        self.kept: list[TouchdownEvent] = []   # memory only: every event of the run
        self._thread = threading.Thread(target=self._run, name='life-log-writer', daemon=True)
        self._thread.start()

    def _log(self, level: str, message: str) -> None:
        try:
            self._log_to(level, message)
        except Exception:  # noqa: BLE001 - a failing log line must not stop the writer
            pass

    # --- opening --------------------------------------------------------------------------------------------
    def _open(self) -> LifeLog | None:
        path = self.requested_path
        try:
            db = LifeLog(path, busy_timeout_s=self._attempt_timeout_s)
            self.log_path = path
            return db
        except (LifeLogError, OSError) as exc:
            self.open_error = str(exc)
        stamp = _utc_stamp(self._now_ns())
        candidates = [path.with_name(f'{path.stem}.{stamp}.sqlite'),
                      Path(tempfile.gettempdir()) / 'bearing_ros' / f'{path.stem}.{stamp}.sqlite']
        for candidate in candidates:
            try:
                db = LifeLog(candidate, busy_timeout_s=self._attempt_timeout_s)
            except (LifeLogError, OSError):
                continue
            self.log_path = candidate
            self._log('warn', f'life log {path} cannot be used ({self.open_error}); it is left as it is and the '
                              f'events of this run are written to {candidate} (totals start from zero there)')
            return db
        self._log('warn', f'life log {path} cannot be used ({self.open_error}) and no other life log could be '
                          f'opened: the events of this run are kept in memory only')
        return None

    def totals(self, bearing: str) -> Totals:
        """Where the bearing's current life stands in the log written to (a fresh life when it is new or there is
        none)."""
        if self._db is None:
            return Totals(1, 0, 0.0, 0.0, 1, None)
        return self._db.totals(bearing)

    # --- writing --------------------------------------------------------------------------------------------
    def append(self, event: TouchdownEvent) -> bool:
        """A finished event: committed here and now when nothing waits and the log is free (an attempt that does
        not wait for a lock, so an event the caller publishes next is a committed one), else queued behind what
        waits for the writer. Never waits for another connection. True when it was committed here."""
        if not isinstance(event, TouchdownEvent):
            raise TypeError(f'append() takes a TouchdownEvent, got {type(event).__name__}')
        with self._cond:
            if self._closing:
                raise LifeLogError('the life log is closed')
            if not self._queue and not self._working and self._busy_since is None and self._db is not None:
                self._working = True                # the writer stays off the log meanwhile
            else:
                self._queue.append(('event', event))
                self._cond.notify()
                return False
        try:
            self._db.record(event, wait_s=0.0)
            self._committed += 1
            return True
        except Exception:  # noqa: BLE001 - locked, or another failure: the writer takes it (and reports it)
            with self._cond:
                self._queue.appendleft(('event', event))
            return False
        finally:
            with self._cond:
                self._working = False
                self._cond.notify_all()

    def recording_deleted(self, part: str, start_ns: int, end_ns: int, deleted_at_ns: int) -> None:
        """Queue :meth:`LifeLog.recording_deleted` behind the events queued before (never waits)."""
        self._put(('deleted', (str(part), int(start_ns), int(end_ns), int(deleted_at_ns))))

    def _put(self, item) -> None:
        with self._cond:
            if self._closing:
                raise LifeLogError('the life log is closed')
            self._queue.append(item)
            self._cond.notify()

    def bearing_replaced(self, bearing: str, now_ns: int, timeout_s: float = 5.0) -> int:
        """:meth:`LifeLog.bearing_replaced` by the writer, after every write queued before (waited for up to
        ``timeout_s``); returns the new life. Tried once: raises :class:`LifeLogError` (and nothing is written) when
        writes still wait for a locked log, the attempt failed, or there is no log."""
        if self._db is None:
            raise LifeLogError(f'no life log open ({self.open_error})')
        if not self.flush(timeout_s):
            raise LifeLogBusy(f'{self.log_path}: {self.pending} write(s) still wait for the lock of another '
                              f'connection after {timeout_s:g} s ({self._busy_error})')
        result: dict = {}
        done = threading.Event()
        self._put(('replace', (bearing, int(now_ns), result, done)))
        if not done.wait(timeout_s):
            with self._cond:
                if not result.get('started'):
                    result['cancelled'] = True      # the writer skips it: nothing is written later
            if result.get('cancelled'):
                raise LifeLogBusy(f'{self.log_path}: the writes queued before the replacement did not finish '
                                  f'within {timeout_s:g} s')
            done.wait()                             # begun: it ends within one attempt
        if 'error' in result:
            raise result['error']
        return result['life']

    def flush(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the queue to be committed; True if it was."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._queue or self._working:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.05))
        return True

    def _run(self) -> None:
        while True:
            with self._cond:
                while (not self._queue or self._working) and not self._closing:
                    self._cond.wait()           # (working: append() is committing an event in its caller's thread)
                while self._working:
                    self._cond.wait()
                if not self._queue:
                    return
                item = self._queue[0]
                if item[0] == 'replace':
                    if item[1][2].get('cancelled'):
                        self._queue.popleft()
                        continue
                    item[1][2]['started'] = True
                self._working = True
            done = self._write(item)
            with self._cond:
                self._working = False
                if done:
                    self._queue.popleft()
                self._cond.notify_all()
                if not done:
                    if self._closing and time.monotonic() >= self._close_deadline:
                        return
                    self._cond.wait(self._retry_period_s)

    def _write(self, item) -> bool:
        """One attempt at the queue's head: True when it is done with (committed, or given up as unsaved)."""
        kind, value = item
        if kind == 'replace':                   # tried once, whatever happens
            bearing, now_ns, result, done = value
            try:
                result['life'] = self._db.bearing_replaced(bearing, now_ns)
            except Exception as exc:  # noqa: BLE001 - the caller gets it
                result['error'] = exc if isinstance(exc, LifeLogError) else LifeLogError(str(exc))
            done.set()
            return True
        if self._db is None:
            if kind == 'event':
                self.kept.append(value)
            return True
        try:
            if kind == 'event':
                self._db.record(value)
            else:
                self._db.recording_deleted(*value)
        except LifeLogBusy as exc:
            if self._busy_since is None:
                self._busy_since = time.monotonic()
                self._busy_error = str(exc)
                self._log('warn', f'life log {self.log_path} is locked by another connection: {self.pending} '
                                  f'write(s) wait in memory, in order, and are retried every '
                                  f'{self._retry_period_s:g} s')
            return False
        except Exception as exc:  # noqa: BLE001 - a write that cannot succeed: kept for the unsaved file
            what = f'event {value.event_id}' if kind == 'event' else f'the deletion of {value[0]}'
            self._log('error', f'life log {self.log_path}: {what} not written: {exc}')
            if kind == 'event':
                self._unsaved.append(value)
            return True
        if self._busy_since is not None:
            waited = time.monotonic() - self._busy_since
            self._busy_since = self._busy_error = None
            self._log('info', f'life log {self.log_path}: the lock was released after {waited:.1f} s; the '
                              f'waiting writes are committed')
        if kind == 'event':
            self._committed += 1
        return True

    # --- state ----------------------------------------------------------------------------------------------
    @property
    def pending(self) -> int:
        """Events (and deletions) not yet committed."""
        return len(self._queue)

    @property
    def committed(self) -> int:
        """Events committed by this journal."""
        return self._committed

    def waiting_s(self) -> float:
        """How long the queue has waited for another connection's lock, s (0 when it does not)."""
        since = self._busy_since
        return 0.0 if since is None else time.monotonic() - since

    def problem(self) -> str | None:
        """One line for /diagnostics while something is wrong, else None."""
        words = []
        if self.open_error is not None:
            where = (f'events written to {self.log_path}' if self.log_path is not None
                     else f'{len(self.kept)} event(s) kept in memory only')
            words.append(f'life log {self.requested_path} cannot be used ({self.open_error}): {where}')
        if self._busy_since is not None:
            words.append(f'life log {self.log_path} locked by another connection for {self.waiting_s():.0f} s: '
                         f'{self.pending} write(s) wait in memory')
        if self._unsaved:
            words.append(f'life log {self.log_path}: {len(self._unsaved)} event(s) could not be written')
        return '; '.join(words) or None

    # --- lifetime -------------------------------------------------------------------------------------------
    def close(self, timeout_s: float = CLOSE_TIMEOUT_S) -> None:
        """Commit what waits (trying up to ``timeout_s``), write what could not be committed to the unsaved file,
        close the log."""
        with self._cond:
            if self._closing:
                return
            self._close_deadline = time.monotonic() + timeout_s
            self._closing = True
            self._cond.notify_all()
        self._thread.join(timeout_s + 2 * self._attempt_timeout_s + 1.0)
        with self._cond:
            left = [v for k, v in self._queue if k == 'event']
            for kind, value in self._queue:
                if kind == 'replace':
                    value[2]['error'] = LifeLogError('the life log closed first')
                    value[3].set()
            self._queue.clear()
        unsaved = self._unsaved + left + (self.kept if self._db is None else [])
        if unsaved:
            self._write_unsaved(unsaved)
        if self._db is not None:
            self._db.close()

    def _write_unsaved(self, events: list[TouchdownEvent]) -> None:
        base = self.log_path or self.requested_path
        path = base.with_name(f'{base.name}.unsaved-{_utc_stamp(self._now_ns())}.jsonl')
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, 'w') as f:
                for event in events:
                    f.write(json.dumps(event.as_dict()) + '\n')
        except OSError as exc:
            lines = '\n'.join(json.dumps(event.as_dict()) for event in events)
            self._log('error', f'life log: {len(events)} event(s) not committed and {path} not writable ({exc}):\n'
                               f'{lines}')
            return
        self.unsaved_path = path
        self._log('error', f'life log {base}: {len(events)} event(s) not committed; written to {path}')
