"""The life log's writer (bearing_ros.events.EventJournal) under faults: a lock held by another process for longer
than a write waits, a corrupt or unusable file at start, a shutdown while the lock is still held. Each wait is a
condition with a deadline."""
from __future__ import annotations

import json
import sqlite3
import threading
import time

import pytest

from bearing_ros.events import EventJournal, LifeLog, LifeLogBusy, TouchdownEvent, finish_event
from bearing_ros.events.log import DEFAULT_FILENAME
from bearing_ros.monitor.touchdown import Totals
from ros_helpers import LockHolder


def wait_until(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')


class Lines:
    """A ``log(level, message)`` that keeps the lines (thread-safe)."""

    def __init__(self):
        self.lines: list[tuple[str, str]] = []
        self._lock = threading.Lock()

    def __call__(self, level: str, message: str) -> None:
        with self._lock:
            self.lines.append((level, message))

    def of(self, level: str) -> list[str]:
        with self._lock:
            return [m for lv, m in self.lines if lv == level]


def events(n: int, bearing: str = 'A', start_id: int = 1) -> list[TouchdownEvent]:
    """``n`` finished events of ``bearing`` in order (1 s apart)."""
    totals = Totals(1, 0, 0.0, 0.0, start_id, None)
    out = []
    for k in range(n):
        t0 = (k + 1) * 1_000_000_000
        event = finish_event({'bearing': bearing, 'start_time_ns': t0, 'end_time_ns': t0 + 300_000_000,
                              'peak_contact_force_n': 4000.0 + k, 'mean_contact_force_n': 3900.0,
                              'impulse_n_s': 1200.0, 'max_race_speed_rad_s': 3000.0, 'reached_sync': True,
                              'whirl_risk_time_s': 0.0, 'backward_whirl_time_s': 0.0, 'heat_energy_j': 10.0,
                              'contact_heat_energy_j': 5.0, 'peak_heat_rate_w': 2000.0, 'peak_ball_load_n': 900.0,
                              'peak_contact_pressure_pa': 3.0e9}, totals)
        totals = Totals(event.life, event.cumulative_drops, event.cumulative_heat_energy_j, event.cumulative_damage,
                        event.event_id + 1, event)
        out.append(event)
    return out


def committed(path) -> list[tuple]:
    with sqlite3.connect(path) as con:
        return con.execute('SELECT event_id, peak_contact_force_n FROM events ORDER BY rowid').fetchall()


def test_a_lock_held_longer_than_a_write_waits_loses_and_reorders_nothing(tmp_path):
    """Another process holds an exclusive lock for many write attempts (each waits 0.2 s): append() returns at
    once, the journal WARNs while it waits and says so in problem(); nothing is committed while the lock is held;
    after the release both events are committed, in order, and the problem is gone."""
    path = tmp_path / DEFAULT_FILENAME
    LifeLog(path).close()                                     # the file exists, as a node's would
    lines = Lines()
    journal = EventJournal(path, log=lines, attempt_timeout_s=0.2, retry_period_s=0.1)
    holder = LockHolder(path)
    try:
        first, second = events(2)
        t0 = time.monotonic()
        journal.append(first)
        journal.append(second)
        assert time.monotonic() - t0 < 0.1                    # never waits for the lock
        wait_until(lambda: lines.of('warn'), 5.0, 'a WARN while the lock is held')
        assert 'locked by another connection' in lines.of('warn')[0]
        wait_until(lambda: journal.waiting_s() > 1.0, 5.0, 'the lock to outlast several attempts')
        assert journal.pending == 2 and 'locked by another connection' in journal.problem()
        assert len(lines.of('warn')) == 1                     # once per wait, not once per attempt
        holder.release()
        assert journal.flush(10.0)
    finally:
        holder.close()
    assert committed(path) == [(1, 4000.0), (2, 4001.0)]
    assert journal.problem() is None and journal.pending == 0 and journal.committed == 2
    assert any('released' in m for m in lines.of('info'))
    journal.close()


def test_bearing_replaced_refused_while_the_lock_is_held(tmp_path):
    """~/bearing_replaced needs its write now: while events wait for a lock it is refused (nothing written), and
    accepted after them once the lock is gone."""
    path = tmp_path / DEFAULT_FILENAME
    LifeLog(path).close()
    journal = EventJournal(path, attempt_timeout_s=0.2, retry_period_s=0.1)
    holder = LockHolder(path)
    try:
        journal.append(events(1)[0])
        wait_until(lambda: journal.waiting_s() > 0, 5.0, 'the write to find the lock')
        with pytest.raises(LifeLogBusy):
            journal.bearing_replaced('A', 5_000_000_000, timeout_s=0.5)
        holder.release()
        assert journal.bearing_replaced('A', 5_000_000_000) == 2
    finally:
        holder.close()
    journal.close()
    with LifeLog(path, readonly=True) as log:
        assert [life.life for life in log.lives('A')] == [1, 2] and len(log.events('A')) == 1


def test_close_while_locked_writes_the_events_to_an_unsaved_file(tmp_path):
    """A shutdown while the lock is never released: close() gives up after its timeout and writes the waiting events
    as JSON lines next to the log, and logs ERROR naming the file."""
    path = tmp_path / DEFAULT_FILENAME
    LifeLog(path).close()
    lines = Lines()
    journal = EventJournal(path, log=lines, attempt_timeout_s=0.1, retry_period_s=0.05)
    holder = LockHolder(path)
    try:
        for event in events(2):
            journal.append(event)
        wait_until(lambda: journal.waiting_s() > 0, 5.0, 'the writes to find the lock')
        journal.close(timeout_s=0.5)
    finally:
        holder.close()
    assert journal.unsaved_path is not None and journal.unsaved_path.parent == tmp_path
    rows = [json.loads(line) for line in journal.unsaved_path.read_text().splitlines()]
    assert [(r['event_id'], r['peak_contact_force_n']) for r in rows] == [(1, 4000.0), (2, 4001.0)]
    assert any(str(journal.unsaved_path) in m for m in lines.of('error'))
    assert committed(path) == []


@pytest.mark.parametrize('damage', ['garbage', 'directory', 'schema'])
def test_an_unusable_life_log_at_start_is_kept_and_another_written(tmp_path, damage):
    """Not a SQLite file, a directory in its place, or another program's database: the journal WARNs, leaves it as
    it is, writes to a new log beside it and says where (problem()); the events are committed there."""
    path = tmp_path / DEFAULT_FILENAME
    if damage == 'garbage':
        path.write_bytes(b'not a database, a torn copy ' * 100)
    elif damage == 'directory':
        path.mkdir()
    else:
        with sqlite3.connect(path) as con:
            con.execute('CREATE TABLE something_else (x INTEGER)')
    before = path.read_bytes() if path.is_file() else None
    lines = Lines()
    journal = EventJournal(path, log=lines)
    assert journal.log_path is not None and journal.log_path != path and journal.log_path.parent == tmp_path
    assert journal.open_error and str(journal.log_path) in lines.of('warn')[0]
    problem = journal.problem()
    assert str(path) in problem and str(journal.log_path) in problem
    assert journal.totals('A').cumulative_drops == 0
    for event in events(2):
        journal.append(event)
    assert journal.flush(5.0)
    journal.close()
    assert committed(journal.log_path) == [(1, 4000.0), (2, 4001.0)]
    assert (path.read_bytes() if path.is_file() else None) == before      # the damaged file is left as it was


def test_no_life_log_at_all_keeps_the_events_in_memory(tmp_path, monkeypatch):
    """Neither the file, nor a log beside it, nor one in the temporary directory can be opened (their parent is a
    file): the events are kept in memory, problem() says so, and close() writes them out where it can."""
    blocker = tmp_path / 'not_a_directory'
    blocker.write_text('x')
    monkeypatch.setattr('tempfile.gettempdir', lambda: str(blocker))
    lines = Lines()
    journal = EventJournal(blocker / DEFAULT_FILENAME, log=lines)
    assert journal.log_path is None and 'kept in memory only' in lines.of('warn')[0]
    for event in events(2):
        journal.append(event)
    assert journal.flush(5.0)
    assert [e.event_id for e in journal.kept] == [1, 2] and '2 event(s) kept in memory only' in journal.problem()
    journal.close()
    assert any('1' in m for m in lines.of('error'))          # not writable either: the rows go to the log itself


def test_a_free_log_commits_in_the_callers_thread(tmp_path):
    """Nothing waits and the log is free: append() commits there and then (an event published after it is in the
    log, as a process killed right after the publish finds), without the writer thread."""
    path = tmp_path / DEFAULT_FILENAME
    journal = EventJournal(path)
    first, second = events(2)
    assert journal.append(first) is True and committed(path) == [(1, 4000.0)]
    assert journal.append(second) is True and committed(path) == [(1, 4000.0), (2, 4001.0)]
    assert journal.pending == 0 and journal.committed == 2
    journal.close()
