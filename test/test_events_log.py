"""Touchdown damage rule, the SQLite life log and the ``bearing-events`` CLI (issue 13 items 3-5; no ROS).

- the damage rule against a hand calculation (docs/validation.md, "Touchdown events and life") and monotone on a grid;
- the log: counts continue over a reopen and over a SIGKILLed writer, plain-SQL rows, bearing_replaced starts life 2
  with the old rows kept, two bearings independent, WAL with synchronous FULL;
- the CLI: list (table, --json, --csv), show, plot (a real PNG), bad arguments exit 2 with one line.
"""
from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from bearing_ros.cli import bearing_events as cli
from bearing_ros.events import (FIELD_NAMES, SCHEMA_VERSION, LifeLog, LifeLogError, Totals, TouchdownEvent,
                                default_path, finish_event)
from bearing_ros.model.parameters import ParameterError
from bearing_ros.monitor.damage import (LIFE_PARAMETERS, LifeSettings, damage_level, event_damage, pressure_factor,
                                        pressure_limit_exceeded)

REPO = Path(__file__).resolve().parent.parent


def partial(bearing='AMB-1 NDE', start_s=100.0, duration_s=0.5, heat=1200.0, contact_heat=800.0,
            pressure=3.1e9, **extra):
    start = int(round(start_s * 1e9))
    fields = dict(
        bearing=bearing, start_time_ns=start, end_time_ns=start + int(round(duration_s * 1e9)),
        peak_contact_force_n=4200.0, mean_contact_force_n=3900.5, impulse_n_s=1950.25,
        max_race_speed_rad_s=2890.0, reached_sync=True, time_to_sync_s=0.1163, stall_speed_rad_s=None,
        whirl_risk_time_s=0.0, backward_whirl_time_s=0.0, heat_energy_j=heat, contact_heat_energy_j=contact_heat,
        peak_heat_rate_w=21000.0, peak_ball_load_n=950.0, peak_contact_pressure_pa=pressure,
        recording='runs/run_0001.mcap', recording_start_ns=start - 10**9, recording_end_ns=start + 2 * 10**9)
    fields.update(extra)
    return fields


def add_event(log, bearing='AMB-1 NDE', **kw):
    event = finish_event(partial(bearing=bearing, **kw), log.totals(bearing))
    log.record(event)
    return event


# --- the damage rule --------------------------------------------------------------------------------------------
def test_life_parameters_have_units_ranges_sources_and_valid_defaults():
    assert {'rated_drops', 'rated_energy_j', 'pressure_limit_pa', 'pressure_exponent', 'damage_warn'} <= set(
        LIFE_PARAMETERS)
    for name, (default, spec) in LIFE_PARAMETERS.items():
        assert spec.description and spec.source, name
        assert spec.low is not None and spec.high is not None, name
        spec.check(name, default)
    assert LIFE_PARAMETERS['pressure_limit_pa'][0] == 4200e6
    assert LifeSettings() == LifeSettings.from_mapping({})
    assert LifeSettings.from_mapping({'rated_drops': 50.0}).rated_drops == 50
    with pytest.raises(ParameterError, match='rated_drops'):
        LifeSettings.from_mapping({'rated_drops': 0})
    with pytest.raises(ParameterError, match='rated_energy_j'):
        LifeSettings.from_mapping({'rated_energy_j': -1.0})
    with pytest.raises(ValueError, match='unknown life parameter'):
        LifeSettings.from_mapping({'rated_drop': 3})


def test_damage_rule_against_hand_calculation():
    """The worked example of docs/validation.md, "Touchdown events and life" (rated_drops 100, 1 MJ, 4200 MPa, 9)."""
    life = LifeSettings()
    # 1. a light drop: E = 300 + 200 = 500 J -> 5e-4 < 1/100: the count term, 0.01
    assert event_damage(300.0, 200.0, 2.5e9, 0.2, life) == pytest.approx(0.01, rel=1e-12)
    # 2. a stall: 3 kW inside + 22 kW at the contact for 0.8 s = 20 kJ -> 0.02 > 0.01: the energy term
    assert event_damage(2400.0, 17600.0, 3.0e9, 0.8, life) == pytest.approx(0.02, rel=1e-12)
    # 3. an overloaded light drop: p = 4620 MPa = 1.1 x 4200 MPa -> 0.01 * 1.1^9 = 0.01 * 2.357947691 = 0.02357947691
    assert pressure_factor(4620e6, life) == pytest.approx(2.357947691, rel=1e-9)
    assert event_damage(300.0, 200.0, 4620e6, 0.2, life) == pytest.approx(0.02357947691, rel=1e-9)
    assert pressure_limit_exceeded(4620e6, life) and not pressure_limit_exceeded(4200e6, life)
    # 4. other parameters: rated_drops 20, rated_energy_j 5e4 J, exponent 3; E = 4 kJ -> max(0.05, 0.08) = 0.08;
    #    p = 5250 MPa = 1.25 x 4200 -> 1.25^3 = 1.953125 -> 0.15625
    other = {'rated_drops': 20, 'rated_energy_j': 5e4, 'pressure_exponent': 3.0}
    assert event_damage(1000.0, 3000.0, 5250e6, 1.0, other) == pytest.approx(0.15625, rel=1e-12)
    # unknown pressure: no overload term; a mapping or None works as the settings
    assert event_damage(300.0, 200.0, None, 0.2) == pytest.approx(0.01, rel=1e-12)
    # exponent 0 disables the overload term
    assert event_damage(0.0, 0.0, 9e9, 0.0, {'pressure_exponent': 0.0}) == pytest.approx(0.01)
    # the life totals of the first three examples in that order
    totals, cumulative = Totals(1, 0, 0.0, 0.0, 1, None), []
    for heat, contact, p in ((300.0, 200.0, 2.5e9), (2400.0, 17600.0, 3.0e9), (300.0, 200.0, 4620e6)):
        e = finish_event(partial(heat=heat, contact_heat=contact, pressure=p), totals)
        totals = Totals(e.life, e.cumulative_drops, e.cumulative_heat_energy_j, e.cumulative_damage,
                        e.event_id + 1, e)
        cumulative.append((e.cumulative_drops, e.cumulative_heat_energy_j, e.cumulative_damage))
    assert cumulative == [(1, 500.0, pytest.approx(0.01)), (2, 20500.0, pytest.approx(0.03)),
                          (3, 21000.0, pytest.approx(0.05357947691, rel=1e-9))]


def test_damage_rule_rejects_bad_inputs():
    for bad in (-1.0, math.nan, 'x'):
        with pytest.raises(ValueError):
            event_damage(bad, 0.0, 1e9, 0.1)
        with pytest.raises(ValueError):
            event_damage(0.0, bad, 1e9, 0.1)
        with pytest.raises(ValueError):
            event_damage(0.0, 0.0, bad, 0.1)
        with pytest.raises(ValueError):
            event_damage(0.0, 0.0, 1e9, bad)


ENERGIES = [0.0, 1.0, 100.0, 5e3, 1e4, 2e4, 1e5, 1e6, 3e7]
PRESSURES = [None, 0.0, 1e9, 4.0e9, 4.2e9, 4.2001e9, 4.5e9, 6e9, 1e10]
DURATIONS = [0.0, 0.01, 1.0, 30.0]


def test_damage_rule_is_monotone_on_a_grid():
    grid = list(itertools.product(ENERGIES, ENERGIES, PRESSURES[1:], DURATIONS))
    life = LifeSettings()
    for heat, contact, p, t in grid:
        d = event_damage(heat, contact, p, t, life)
        assert d >= 1.0 / life.rated_drops and math.isfinite(d)
    # non-decreasing in each input, others fixed
    for contact, p, t in itertools.product(ENERGIES, PRESSURES, DURATIONS):
        ds = [event_damage(h, contact, p, t, life) for h in ENERGIES]
        assert all(a <= b for a, b in zip(ds, ds[1:]))
    for heat, p, t in itertools.product(ENERGIES, PRESSURES, DURATIONS):
        ds = [event_damage(heat, c, p, t, life) for c in ENERGIES]
        assert all(a <= b for a, b in zip(ds, ds[1:]))
    for heat, contact, t in itertools.product(ENERGIES, ENERGIES, DURATIONS):
        ds = [event_damage(heat, contact, p, t, life) for p in PRESSURES[1:]]
        assert all(a <= b for a, b in zip(ds, ds[1:]))
        assert event_damage(heat, contact, None, t, life) == event_damage(heat, contact, 0.0, t, life)
    # duration does not enter (a stall enters through its energy)
    for heat, contact, p in itertools.product(ENERGIES, ENERGIES, PRESSURES):
        assert len({event_damage(heat, contact, p, t, life) for t in DURATIONS}) == 1
    # non-increasing in the ratings and the pressure limit
    for heat, contact, p in itertools.product(ENERGIES, ENERGIES, PRESSURES):
        for name, values in (('rated_drops', [1, 10, 100, 1000]), ('rated_energy_j', [1e3, 1e5, 1e6, 1e8]),
                             ('pressure_limit_pa', [1e9, 3e9, 4.2e9, 8e9])):
            ds = [event_damage(heat, contact, p, 1.0, {name: v}) for v in values]
            assert all(a >= b for a, b in zip(ds, ds[1:])), (name, heat, contact, p)
    # the sum over events is never below either rating's fraction
    events = [(h, c) for h, c in itertools.product(ENERGIES, ENERGIES)]
    total = sum(event_damage(h, c, None, 1.0, life) for h, c in events)
    assert total >= len(events) / life.rated_drops
    assert total >= sum(h + c for h, c in events) / life.rated_energy_j


def test_damage_level():
    assert damage_level(0.0) == 'ok' and damage_level(0.79) == 'ok'
    assert damage_level(0.8) == 'warn' and damage_level(0.999) == 'warn'
    assert damage_level(1.0) == 'error' and damage_level(0.5, {'damage_warn': 0.5}) == 'warn'


# --- the event record -------------------------------------------------------------------------------------------
def test_finish_event_applies_rule_and_totals():
    t0 = Totals(life=2, cumulative_drops=4, cumulative_heat_energy_j=1e4, cumulative_damage=0.3, next_event_id=9,
                last_event=None)
    e = finish_event(partial(heat=2400.0, contact_heat=17600.0, pressure=4620e6, duration_s=0.8), t0)
    assert (e.event_id, e.life, e.cumulative_drops) == (9, 2, 5)
    assert e.damage == pytest.approx(0.02 * 1.1 ** 9)
    assert e.cumulative_damage == pytest.approx(0.3 + 0.02 * 1.1 ** 9)
    assert e.cumulative_heat_energy_j == pytest.approx(1e4 + 2e4)
    assert e.pressure_limit_exceeded is True
    assert e.duration_s == pytest.approx(0.8)
    assert e.peak_temperature_balls_k is None and e.min_internal_clearance_m is None
    with pytest.raises(ValueError, match='derives'):
        finish_event({**partial(), 'damage': 0.1}, t0)
    with pytest.raises(ValueError, match='unknown'):
        finish_event({**partial(), 'peak_force': 1.0}, t0)
    bad = partial()
    del bad['impulse_n_s']
    with pytest.raises(ValueError, match='missing.*impulse_n_s'):
        finish_event(bad, t0)


def test_key_values_and_rows():
    import numpy as np
    e = finish_event(partial(start_s=np.float64(3.0), impulse_n_s=np.float64(1.0 / 3.0)),
                     Totals(1, 0, 0.0, 0.0, 1, None))
    kv = dict(e.as_key_values())
    assert list(kv) == list(FIELD_NAMES)
    assert all(isinstance(v, str) for v in kv.values())
    assert kv['impulse_n_s'] == '0.333333333'                 # 9 significant digits
    assert kv['reached_sync'] == 'true' and kv['pressure_limit_exceeded'] == 'false'
    assert kv['stall_speed_rad_s'] == 'none' and kv['peak_temperature_journal_k'] == 'none'
    assert kv['start_time_ns'] == '3000000000' and kv['event_id'] == '1'
    assert kv['recording'] == 'runs/run_0001.mcap'
    assert TouchdownEvent.from_row(e.as_row()) == e
    assert type(e.start_time_ns) is int
    with pytest.raises(TypeError):
        TouchdownEvent(**{**e.as_dict(), 'reached_sync': 1})
    with pytest.raises(TypeError):
        TouchdownEvent(**{**e.as_dict(), 'damage': None})


# --- the log ----------------------------------------------------------------------------------------------------
def test_log_counts_continue_over_reopen_and_sigkill(tmp_path):
    db = default_path(tmp_path)
    assert db.name == 'bearing_events.sqlite'
    log = LifeLog(db)
    assert log.totals('AMB-1 NDE') == (1, 0, 0.0, 0.0, 1, None)
    e1 = add_event(log, start_s=10.0)
    e2 = add_event(log, start_s=20.0, heat=3000.0, contact_heat=17000.0)
    assert (e1.event_id, e1.cumulative_drops, e2.event_id, e2.cumulative_drops) == (1, 1, 2, 2)
    assert e2.cumulative_damage == pytest.approx(0.01 + 0.02)
    log.close()

    # a new LifeLog object continues the counts
    log = LifeLog(db)
    t = log.totals('AMB-1 NDE')
    assert (t.life, t.cumulative_drops, t.next_event_id) == (1, 2, 3)
    assert t.cumulative_heat_energy_j == pytest.approx(2000.0 + 20000.0)
    assert t.cumulative_damage == pytest.approx(0.03) and t.last_event == e2
    assert log.events() == [e1, e2]

    # a child process writes event 3 and is SIGKILLed the moment record() returns
    child = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {str(REPO)!r})
        sys.path.insert(0, {str(REPO / 'test')!r})
        from test_events_log import partial
        from bearing_ros.events import LifeLog, finish_event
        log = LifeLog({str(db)!r})
        event = finish_event(partial(start_s=30.0), log.totals('AMB-1 NDE'))
        log.record(event)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, '-c', child], capture_output=True, text=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    t = log.totals('AMB-1 NDE')
    assert (t.cumulative_drops, t.next_event_id) == (3, 4)
    assert t.last_event.start_time_ns == 30 * 10**9
    e4 = add_event(log, start_s=40.0)
    assert (e4.event_id, e4.cumulative_drops) == (4, 4)
    log.close()

    # plain SQL, no LifeLog
    with sqlite3.connect(db) as con:
        assert con.execute('PRAGMA journal_mode').fetchone()[0] == 'wal'
        assert con.execute('SELECT version FROM schema_version').fetchall() == [(SCHEMA_VERSION,)]
        rows = con.execute('SELECT bearing, life, event_id, cumulative_drops, start_time_ns, recording '
                           'FROM events ORDER BY event_id').fetchall()
        assert rows == [('AMB-1 NDE', 1, i, i, i * 10 * 10**9, 'runs/run_0001.mcap') for i in (1, 2, 3, 4)]
        assert con.execute('SELECT bearing, life, started_at, replaced_at FROM lives').fetchall() == [
            ('AMB-1 NDE', 1, 10 * 10**9, None)]
    con.close()


def test_a_deleted_recording_is_marked_and_the_rows_stay(tmp_path):
    """The disk budget deleted a part of a bag: the events whose recording window it held (bag matched by name,
    times overlapping) get recording_deleted_ns, the others not; every row stays. A database made before the
    column gets it when opened for writing, and a read-only open of such a database reads None."""
    db = tmp_path / 'old.sqlite'
    log = LifeLog(db)
    for start in (10.0, 20.0, 30.0):          # recording windows [start - 1, start + 2] s of 'runs/bearing_x'
        add_event(log, start_s=start, recording='runs/bearing_x')
    add_event(log, start_s=21.0, bearing='other', recording='runs/bearing_y')
    log.close()
    with sqlite3.connect(db) as con:           # as a database of before the column
        con.execute('ALTER TABLE events DROP COLUMN recording_deleted_ns')
    con.close()
    with LifeLog(db, readonly=True) as reader:
        assert reader.recording_deleted_at(1, 'AMB-1 NDE') is None
    log = LifeLog(db)                          # opened for writing: the column is added, the rows kept
    assert log.recording_deleted('/elsewhere/runs/bearing_x/bearing_x_3.mcap', 18 * 10**9, 25 * 10**9, 777) == 1
    assert log.recording_deleted('runs/bearing_x/bearing_x_4.mcap', 18 * 10**9, 25 * 10**9, 888) == 0   # marked
    assert [log.recording_deleted_at(i, 'AMB-1 NDE') for i in (1, 2, 3)] == [None, 777, None]
    assert log.recording_deleted_at(1, 'other') is None
    assert len(log.events()) == 4 and log.totals('AMB-1 NDE').cumulative_drops == 3
    log.close()
    with sqlite3.connect(db) as con:
        assert con.execute('SELECT event_id FROM events WHERE recording_deleted_ns IS NOT NULL').fetchall() == [(2,)]
        assert con.execute('SELECT version FROM schema_version').fetchall() == [(SCHEMA_VERSION,)]
    con.close()


def test_a_version_1_log_is_migrated_to_the_validity_columns(tmp_path):
    """A life log of schema version 1 (before the model's validity): read-only it reads as it is, the validity
    fields None (not known); opened for writing it is migrated in place to the current version (2: validity, 3: the
    namespace, 4: the orbit's figures), the old rows kept with None, and new events carry their time outside validity
    and first reason."""
    db = tmp_path / 'v1.sqlite'
    log = LifeLog(db)
    add_event(log, start_s=10.0)
    add_event(log, start_s=20.0, outside_validity_time_s=0.25, first_invalid_reason='clearance_lost')
    log.close()
    with sqlite3.connect(db) as con:           # as a version 1 database
        for name in ('outside_validity_time_s', 'first_invalid_reason', 'namespace', 'forward_whirl_time_s',
                     'whirl_direction', 'peak_penetration_m'):
            con.execute(f'ALTER TABLE events DROP COLUMN {name}')
        con.execute('UPDATE schema_version SET version = 1')
    con.close()
    with LifeLog(db, readonly=True) as reader:
        old = reader.events()
        assert [(e.outside_validity_time_s, e.first_invalid_reason) for e in old] == [(None, None), (None, None)]
        assert [e.namespace for e in old] == [None, None]             # version 3's column, not known either
        assert {(e.forward_whirl_time_s, e.whirl_direction, e.peak_penetration_m) for e in old} == {(None,) * 3}
    log = LifeLog(db)
    e = add_event(log, start_s=30.0, outside_validity_time_s=1.5, first_invalid_reason='near_fold')
    assert e.event_id == 3
    assert [(x.outside_validity_time_s, x.first_invalid_reason) for x in log.events()] == [
        (None, None), (None, None), (1.5, 'near_fold')]
    log.close()
    with sqlite3.connect(db) as con:
        assert con.execute('SELECT version FROM schema_version').fetchall() == [(SCHEMA_VERSION,)] == [(4,)]
        assert con.execute('SELECT namespace FROM events ORDER BY event_id').fetchall() == [(None,)] * 3
        assert con.execute('SELECT whirl_direction, peak_penetration_m FROM events').fetchall() == [(None, None)] * 3
    con.close()
    db.with_name('v9.sqlite').write_bytes(db.read_bytes())
    with sqlite3.connect(db.with_name('v9.sqlite')) as con:
        con.execute('UPDATE schema_version SET version = 9')
    con.close()
    with pytest.raises(LifeLogError, match='schema version 9'):
        LifeLog(db.with_name('v9.sqlite'))


def test_synchronous_full_and_busy_timeout(tmp_path):
    log = LifeLog(tmp_path / 'x.sqlite', busy_timeout_s=2.5)
    assert log._db.execute('PRAGMA synchronous').fetchone()[0] == 2      # FULL
    assert log._db.execute('PRAGMA busy_timeout').fetchone()[0] == 2500
    log.close()


def test_bearing_replaced_starts_a_new_life(tmp_path):
    log = LifeLog(tmp_path / 'bearing_events.sqlite')
    for s in (1.0, 2.0, 3.0):
        add_event(log, start_s=s)
    assert log.bearing_replaced('AMB-1 NDE', 5 * 10**9) == 2
    t = log.totals('AMB-1 NDE')
    assert (t.life, t.cumulative_drops, t.cumulative_damage, t.cumulative_heat_energy_j, t.next_event_id,
            t.last_event) == (2, 0, 0.0, 0.0, 4, None)
    e = add_event(log, start_s=6.0)
    assert (e.life, e.cumulative_drops, e.event_id) == (2, 1, 4)
    assert e.cumulative_damage == pytest.approx(e.damage)
    assert [x.life for x in log.events()] == [1, 1, 1, 2]
    assert [x.event_id for x in log.events(life=1)] == [1, 2, 3]
    assert [tuple(x) for x in log.lives('AMB-1 NDE')] == [('AMB-1 NDE', 1, 10**9, 5 * 10**9),
                                                          ('AMB-1 NDE', 2, 5 * 10**9, None)]
    # an event finished against the old life's totals is refused, nothing written
    stale = finish_event(partial(start_s=7.0), Totals(1, 3, 0.0, 0.0, 5, None))
    with pytest.raises(LifeLogError, match='current life is 2'):
        log.record(stale)
    # the same event twice is refused
    with pytest.raises(LifeLogError, match='event 4'):
        log.record(e)
    assert len(log.events()) == 4
    # replacing a bearing never seen: its life 1 closes at once, the new bearing is life 2
    assert log.bearing_replaced('new one', 8 * 10**9) == 2
    assert log.totals('new one') == (2, 0, 0.0, 0.0, 1, None)
    log.close()


def test_two_bearings_are_independent(tmp_path):
    log = LifeLog(tmp_path / 'bearing_events.sqlite')
    a1 = add_event(log, 'DE', start_s=1.0)
    b1 = add_event(log, 'NDE', start_s=1.5, heat=40000.0)
    a2 = add_event(log, 'DE', start_s=2.0)
    assert (a1.event_id, a2.event_id, b1.event_id) == (1, 2, 1)
    assert (a2.cumulative_drops, b1.cumulative_drops) == (2, 1)
    assert b1.cumulative_damage == pytest.approx(0.0408)
    log.bearing_replaced('NDE', 3 * 10**9)
    assert log.totals('DE').life == 1 and log.totals('DE').cumulative_drops == 2
    assert log.totals('NDE').life == 2
    assert log.bearings() == ['DE', 'NDE']
    assert [e.event_id for e in log.events(bearing='DE')] == [1, 2]
    assert log.event(2) == a2
    assert log.event(1, bearing='NDE') == b1
    assert log.event(7) is None
    with pytest.raises(LifeLogError, match="bearings 'DE', 'NDE'"):
        log.event(1)
    log.close()


def test_reader_open_does_not_create(tmp_path):
    with pytest.raises(LifeLogError, match='no events database'):
        LifeLog(tmp_path / 'missing.sqlite', create=False)
    assert not (tmp_path / 'missing.sqlite').exists()
    (tmp_path / 'other.sqlite').write_text('not a database at all, just text' * 10)
    with pytest.raises(LifeLogError, match='not a bearing events database'):
        LifeLog(tmp_path / 'other.sqlite', create=False)
    con = sqlite3.connect(tmp_path / 'foreign.sqlite')
    con.execute('CREATE TABLE t (x)')
    con.commit()
    con.close()
    with pytest.raises(LifeLogError, match='not a bearing events database'):
        LifeLog(tmp_path / 'foreign.sqlite')


def test_reader_reads_while_writer_holds_the_db(tmp_path):
    db = tmp_path / 'bearing_events.sqlite'
    writer = LifeLog(db)
    add_event(writer, start_s=1.0)
    reader = LifeLog(db, readonly=True)
    with pytest.raises(LifeLogError, match='read-only'):
        reader.bearing_replaced('AMB-1 NDE', 0)
    writer._db.execute('BEGIN IMMEDIATE')          # the node in the middle of a write
    assert len(reader.events()) == 1               # WAL: the reader is not blocked
    writer._db.execute('ROLLBACK')
    add_event(writer, start_s=2.0)
    assert reader.totals('AMB-1 NDE').cumulative_drops == 2
    reader.close()
    writer.close()
    with pytest.raises(LifeLogError, match='closed'):
        writer.totals('AMB-1 NDE')


# --- the CLI ----------------------------------------------------------------------------------------------------
@pytest.fixture
def filled_db(tmp_path):
    db = tmp_path / 'bearing_events.sqlite'
    log = LifeLog(db)
    t0 = 1_760_000_000.0        # UNIX time, s
    add_event(log, 'DE', start_s=t0, peak_temperature_inner_race_k=330.0, peak_temperature_balls_k=335.5)
    add_event(log, 'DE', start_s=t0 + 3600, heat=3000.0, contact_heat=17000.0, pressure=4.5e9,
              peak_temperature_inner_race_k=390.0)
    add_event(log, 'NDE', start_s=t0 + 5400)
    log.bearing_replaced('DE', int((t0 + 7200) * 1e9))
    add_event(log, 'DE', start_s=t0 + 9000, heat=50.0, contact_heat=25.0)
    log.close()
    return db


def run_cli(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_list_table_json_csv(filled_db, capsys):
    code, out, err = run_cli(['list', '--db', filled_db], capsys)
    assert code == 0 and err == ''
    lines = out.splitlines()
    assert lines[0].split()[:3] == ['bearing', 'life', 'event']
    assert len([ln for ln in lines if ln.startswith(('DE ', 'NDE '))]) == 4
    assert '2025-10-09 08:53:20.000' in out                  # UTC start of the first event
    assert '! peak contact pressure above pressure_limit_pa' in out

    code, out, _ = run_cli(['list', '--db', filled_db, '--bearing', 'DE', '--json'], capsys)
    assert code == 0
    data = json.loads(out)
    assert [(d['event_id'], d['life'], d['cumulative_drops']) for d in data] == [(1, 1, 1), (2, 1, 2), (3, 2, 1)]
    assert data[0]['stall_speed_rad_s'] is None and data[1]['pressure_limit_exceeded'] is True
    assert set(data[0]) == set(FIELD_NAMES)

    code, out, _ = run_cli(['list', '--db', filled_db, '--csv', '--life', '1'], capsys)
    assert code == 0
    rows = list(csv.DictReader(io.StringIO(out)))
    assert [r['bearing'] for r in rows] == ['DE', 'DE', 'NDE']
    assert list(rows[0]) == list(FIELD_NAMES)
    assert rows[0]['stall_speed_rad_s'] == '' and rows[0]['reached_sync'] == 'true'
    assert float(rows[1]['damage']) == pytest.approx(0.02 * (4.5 / 4.2) ** 9)


def test_cli_default_db_from_environment(filled_db, capsys, monkeypatch):
    monkeypatch.setenv('BEARING_ROS_LOG_DIR', str(filled_db.parent))
    code, out, _ = run_cli(['list', '--json'], capsys)
    assert code == 0 and len(json.loads(out)) == 4
    monkeypatch.delenv('BEARING_ROS_LOG_DIR')
    monkeypatch.chdir(filled_db.parent)
    assert cli.default_db() == Path('runs/bearing_events.sqlite')
    code, _, err = run_cli(['list'], capsys)
    assert code == 2 and err.startswith('bearing-events: error: no events database at runs/bearing_events.sqlite')


def test_cli_show(filled_db, capsys):
    code, out, err = run_cli(['show', '2', '--db', filled_db, '--bearing', 'DE'], capsys)
    assert code == 0 and err == ''
    values = dict(line.split(None, 1) if len(line.split(None, 1)) == 2 else (line.strip(), '')
                  for line in out.splitlines())
    assert values['event_id'] == '2' and values['cumulative_drops'] == '2'
    assert values['pressure_limit_exceeded'] == 'true' and values['peak_temperature_journal_k'] == 'none'
    code, out, _ = run_cli(['show', '3', '--db', filled_db, '--json'], capsys)    # only DE has an event 3
    assert code == 0 and json.loads(out)['life'] == 2
    code, out, err = run_cli(['show', '1', '--db', filled_db], capsys)            # DE and NDE have an event 1
    assert code == 2 and out == '' and err.count('\n') == 1 and 'name the bearing' in err


def test_cli_plot_writes_png(filled_db, tmp_path, capsys):
    png = tmp_path / 'life.png'
    code, out, err = run_cli(['plot', '--db', filled_db, '--out', png], capsys)
    assert code == 0, err
    data = png.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and data[12:16] == b'IHDR'
    assert len(data) > 10_000
    assert b'matplotlib' in data[:200]                   # written by matplotlib (tEXt Software chunk)
    # an empty database still plots (an empty figure saying so)
    empty = LifeLog(tmp_path / 'empty.sqlite')
    empty.close()
    code, _, _ = run_cli(['plot', '--db', tmp_path / 'empty.sqlite', '--out', tmp_path / 'empty.png'], capsys)
    assert code == 0 and (tmp_path / 'empty.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


@pytest.mark.parametrize('argv', [
    [],
    ['frobnicate'],
    ['list', '--json', '--csv'],
    ['list', '--life', '0'],
    ['show'],
    ['show', 'abc'],
    ['show', '0'],
    ['show', '99'],
    ['plot'],
    ['plot', '--out', '{tmp}/no/such/dir/x.png'],
    ['list', '--db', '{tmp}/missing.sqlite'],
    ['list', '--db', '{tmp}/garbage.sqlite'],
])
def test_cli_bad_arguments_exit_2_with_one_line(argv, filled_db, tmp_path, capsys):
    (tmp_path / 'garbage.sqlite').write_text('garbage' * 100)
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    if '--db' not in argv and argv and argv[0] in ('list', 'show', 'plot'):
        argv += ['--db', str(filled_db)]
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ''
    assert err.count('\n') == 1 and err.startswith('bearing-events: error: '), err
    assert not (tmp_path / 'missing.sqlite').exists()


def test_cli_console_script_and_help():
    setup = (REPO / 'setup.py').read_text()
    assert "'bearing-events = bearing_ros.cli.bearing_events:main'," in setup
    env = {**os.environ, 'PYTHONPATH': str(REPO)}
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_events', '--help'], capture_output=True,
                          text=True, env=env, timeout=60)
    assert proc.returncode == 0 and 'list' in proc.stdout and 'plot' in proc.stdout


def test_events_package_imports_no_ros():
    import ast
    paths = list((REPO / 'bearing_ros' / 'events').rglob('*.py'))
    paths += [REPO / 'bearing_ros/monitor/damage.py', REPO / 'bearing_ros/cli/bearing_events.py']
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                top = name.split('.')[0]
                assert top not in ('rclpy', 'diagnostic_msgs', 'std_srvs'), (path, name)
                assert not name.startswith(('bearing_ros.nodes', 'bearing_ros.recording')), (path, name)
