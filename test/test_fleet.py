"""bearing-fleet (issue 15): a fleet of recordings x bearing designs on Dask gives, pair by pair, exactly what
``bearing_replay --offline`` gives; faults (a corrupt recording, a worker killed mid-run, Ctrl-C) leave complete,
deduplicated, readable results.

The fleet: the shipped example recording and two synthetic ones (made by the recording module's scenarios), under
bearings A and C: 6 pairs. Every run goes through worker processes: the CLI's embedded LocalCluster (--workers 2),
a ``dask scheduler`` + ``dask worker`` started as separate processes (--scheduler), or a LocalCluster of 2
processes made here. No bare sleeps: every wait is on a condition with a deadline.
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bearing_ros.cli.bearing_fleet import main as fleet_main
from bearing_ros.fleet import read_journal, read_parquet_rows, run_fleet
from bearing_ros.fleet.results import PAIR_FIELDS, pair_key, rows_from_summary
from bearing_ros.fleet.summary import design_summary

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / 'examples' / 'touchdown_a.mcap'
BEARINGS = ['A', 'C']
#: 2 worker processes of 1 thread; everything (scheduler, workers, the scheduler's HTTP server) on 127.0.0.1
LOCAL_CLUSTER = dict(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                     dashboard_address='127.0.0.1:0')
LOOPBACK = ['--host', '127.0.0.1', '--no-dashboard', '--dashboard-address', '127.0.0.1:0']


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env['PYTHONPATH'] = str(ROOT) + (os.pathsep + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    return env


def _wait(condition, timeout: float, what: str, interval: float = 0.02):
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(interval)   # the poll interval of a wait with a deadline


@pytest.fixture(scope='module')
def recordings(tmp_path_factory) -> list[Path]:
    from bearing_ros.recording.scenario import EXAMPLE as SCENARIO, Touchdown
    from bearing_ros.recording.synthetic import make_recording

    d = tmp_path_factory.mktemp('fleet_recordings')
    synth_a = make_recording(d / 'synth_a.mcap', 'A', SCENARIO)
    short = Touchdown(duration=2.0, drop_at=0.3, contact_s=1.2, contact_force=2500.0)
    synth_c = make_recording(d / 'machines' / 'm2' / 'synth_c_short.mcap', 'C', short, inputs_only=True)
    return [EXAMPLE, synth_a, synth_c]


@pytest.fixture(scope='module')
def reference(recordings, tmp_path_factory) -> dict[tuple[str, str], dict]:
    """summary.json of ``python -m bearing_ros.cli.bearing_replay --offline REC --out D --bearing X`` per pair."""
    base = tmp_path_factory.mktemp('fleet_reference')
    out = {}
    for i, rec in enumerate(recordings):
        for b in BEARINGS:
            d = base / f'{i}_{b}'
            proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', '--offline', str(rec),
                                   '--out', str(d), '--bearing', b, '--no-plot', '--progress', 'never'],
                                  env=_env(), capture_output=True, text=True, timeout=120)
            assert proc.returncode == 0, proc.stderr
            summary = json.loads((d / 'summary.json').read_text())
            out[pair_key(rec, summary['namespace'], b)] = summary
    return out


@pytest.fixture(scope='module')
def cluster():
    """A LocalCluster of 2 worker processes (1 thread each) on 127.0.0.1."""
    from distributed import LocalCluster
    c = LocalCluster(**LOCAL_CLUSTER)
    try:
        yield c
    finally:
        c.close()


def assert_rows_equal_reference(rows: list[dict], reference: dict, pairs: set | None = None):
    """One row per pair, no pair twice, each equal field by field (==) to bearing_replay --offline's summary."""
    keys = [pair_key(r['recording'], r['namespace'], r['bearing']) for r in rows]
    assert len(keys) == len(set(keys)), 'a pair appears twice'
    assert set(keys) == (pairs if pairs is not None else set(reference))
    for row, key in zip(rows, keys):
        ref = reference[key]
        assert row['error'] in ('', None), row['error']
        for name in PAIR_FIELDS:
            assert row[name] == ref[name], (key, name, row[name], ref[name])
            assert type(row[name]) is type(ref[name]), (key, name)
        assert row['bearing_name'] == ref['bearing']


def _csv_rows(path: Path) -> list[dict]:
    """results.csv read back into Python values (floats from repr text, True/False, empty = None)."""
    def value(text, ref):
        if text == '':
            return None
        if isinstance(ref, bool):
            return text == 'True'
        if isinstance(ref, int):
            return int(text)
        if isinstance(ref, float):
            return float(text)
        return text
    with open(path, newline='') as fh:
        rows = list(csv.DictReader(fh))
    return [{k: (value(v, _CSV_TYPES.get(k, '')) if k in PAIR_FIELDS else v) for k, v in r.items()} for r in rows]


_CSV_TYPES = {'reached_sync': True, 'messages_replayed': 0, 'first_invalid_reason': ''}
for _name in PAIR_FIELDS:
    _CSV_TYPES.setdefault(_name, 0.0)


def _csv_equal(path: Path, reference: dict):
    for row in _csv_rows(path):
        ref = reference[pair_key(row['recording'], row['namespace'], row['bearing'])]
        for name in PAIR_FIELDS:
            assert row[name] == ref[name], (row['recording'], row['bearing'], name)


# --- rows and summary without a cluster -----------------------------------------------------------------------------
def test_rows_take_later_fields_and_events_without_code_changes():
    summary = {'reached_sync': True, 'time_to_sync': 0.1, 'stall_speed': None, 'whirl_risk_seconds': 0.0,
               'heat_energy': 10.0, 'contact_heat_energy': 20.0, 'peak_heat_rate': 5.0, 'duration': 3.0,
               'messages_replayed': 7, 'bearing': 'C', 'peak_temperature_journal': 80.0,
               'peak_temperature_balls': 95.5, 'min_internal_clearance': 1e-5, 'damage': 0.25,
               'simulation_wall_time_s': 0.2, 'outside_validity_seconds': 0.75, 'first_invalid_reason': 'near_fold'}
    (row,) = rows_from_summary('/r.mcap', 'C', summary)
    assert row['outside_validity_seconds'] == 0.75 and row['first_invalid_reason'] == 'near_fold'
    assert row['peak_temperature_balls'] == 95.5 and row['damage'] == 0.25 and row['min_internal_clearance'] == 1e-5
    assert 'simulation_wall_time_s' not in row and row['error'] == ''
    events = [{'t': 1.0, 'reached_sync': True, 'peak_temperature_balls': 90.0, 'damage': 0.1,
               'outside_validity_time_s': 0.5, 'first_invalid_reason': 'clearance_lost'},
              {'t': 5.0, 'reached_sync': False, 'stall_speed': 900.0, 'peak_temperature_balls': 99.0,
               'damage': 0.15}]
    rows = rows_from_summary('/r.mcap', 'C', {**summary, 'events': events})
    assert [r['event_index'] for r in rows] == [0, 1] and rows[1]['event_stall_speed'] == 900.0
    assert rows[0]['event_outside_validity_time_s'] == 0.5 and rows[0]['event_first_invalid_reason'] == 'clearance_lost'
    assert all(r['heat_energy'] == 10.0 for r in rows)
    d = design_summary('C', [{'recording': '/r.mcap', 'bearing': 'C', 'rows': rows}])
    assert d['touchdowns'] == 2 and d['reached_sync_fraction'] == 0.5
    assert d['worst_stall'] == {'stall_speed': 900.0, 'recording': '/r.mcap', 'namespace': ''}
    assert d['total_damage'] == 0.1 + 0.15 and d['total_heat_energy'] == 10.0   # pair total counted once
    assert d['worst_temperature']['temperature'] == 99.0


def test_task_uses_the_shared_map_and_keeps_no_output(monkeypatch, tmp_path):
    """run_pair replays with the map it is handed (build_map is not called in the task) into a temporary folder
    that it removes; with keep_dir the re-simulated recording stays there."""
    import tempfile
    import bearing_ros.model.accel_map as accel_map
    from bearing_ros.fleet.tasks import run_pair
    from bearing_ros.model.parameters import preset

    amap = accel_map.build_map(preset('C'))

    def no_build(*args, **kwargs):
        raise AssertionError('a task built a map')
    monkeypatch.setattr(accel_map, 'build_map', no_build)
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    record = run_pair(str(EXAMPLE), 'C', amap)
    assert record['rows'][0]['error'] == '' and record['rows'][0]['bearing_name'] == 'C'
    assert list(tmp_path.iterdir()) == []
    record = run_pair(str(EXAMPLE), 'C', amap, keep_dir=str(tmp_path / 'keep'))
    assert record['rows'][0]['error'] == '' and (tmp_path / 'keep' / 'touchdown_a.mcap').is_file()


# --- the fleet on worker processes ----------------------------------------------------------------------------------
def test_local_cluster_of_2_workers_equals_bearing_replay_offline(recordings, reference, tmp_path, capsys):
    out = tmp_path / 'fleet'
    # a directory (searched recursively) and a glob among the arguments
    args = [str(recordings[0]), str(recordings[1].parent / 'synth_*.mcap'), str(recordings[2].parent.parent)]
    rc = fleet_main(args + ['--bearing', 'A', '--bearing', 'c', '--workers', '2', '--out', str(out),
                            '--progress', 'never'])
    assert rc == 0, capsys.readouterr().err
    assert_rows_equal_reference(read_parquet_rows(out / 'results.parquet'), reference)
    _csv_equal(out / 'results.csv', reference)
    records = read_journal(out / 'results.jsonl')
    assert len(records) == 6 and len((out / 'results.jsonl').read_text().splitlines()) == 6
    summary = json.loads((out / 'summary.json').read_text())
    assert list(summary['designs']) == ['A', 'C'] and summary['failed_pairs'] == 0
    for spec, d in summary['designs'].items():
        refs = [v for (_, _, b), v in reference.items() if b == spec]
        assert d['touchdowns'] == 3
        assert d['reached_sync_fraction'] == sum(r['reached_sync'] for r in refs) / 3
        assert d['total_heat_energy'] == pytest.approx(sum(r['heat_energy'] for r in refs), rel=1e-12)
    assert (out / 'fleet.png').stat().st_size > 10_000
    assert not (out / 'pairs').exists()     # the re-simulated recordings are not kept by default


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_scheduler_and_workers_as_separate_processes(recordings, reference, tmp_path, capsys):
    from distributed import Client

    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    dask = [sys.executable, '-m', 'dask']
    logs = tmp_path / 'logs'
    logs.mkdir()
    procs = []
    try:
        procs.append(subprocess.Popen(dask + ['scheduler', '--port', str(port)] + LOOPBACK, env=_env(),
                                      stdin=subprocess.DEVNULL,
                                      stdout=open(logs / 'scheduler.log', 'w'), stderr=subprocess.STDOUT,
                                      start_new_session=True))
        client = _wait(lambda: _try_client(Client, address), 60, f'the scheduler at {address}', interval=0.2)
        try:
            procs.append(subprocess.Popen(dask + ['worker', address, '--nworkers', '2', '--nthreads', '1']
                                          + LOOPBACK, env=_env(),
                                          stdin=subprocess.DEVNULL, stdout=open(logs / 'worker.log', 'w'),
                                          stderr=subprocess.STDOUT, start_new_session=True))
            client.wait_for_workers(2, timeout=90)
        finally:
            client.close()
        out = tmp_path / 'fleet'
        rc = fleet_main([str(r) for r in recordings] + ['--bearing', 'A', '--bearing', 'C', '--scheduler', address,
                                                        '--out', str(out), '--progress', 'never'])
        assert rc == 0, capsys.readouterr().err
        assert_rows_equal_reference(read_parquet_rows(out / 'results.parquet'), reference)
        _csv_equal(out / 'results.csv', reference)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


def _try_client(Client, address):
    try:
        return Client(address, timeout='2s')
    except (OSError, TimeoutError):
        return None


def test_corrupt_recording_gives_one_error_row_and_exit_3(recordings, reference, cluster, tmp_path, capsys):
    corrupt = tmp_path / 'corrupt.mcap'
    corrupt.write_bytes(b'\x89MCAP0\r\n' + os.urandom(4000))
    out = tmp_path / 'fleet'
    rc = fleet_main([str(recordings[0]), str(corrupt), str(recordings[1]), '--bearing', 'A',
                     '--scheduler', cluster.scheduler_address, '--out', str(out), '--progress', 'never'])
    assert rc == 3, capsys.readouterr().err
    rows = read_parquet_rows(out / 'results.parquet')
    errors = [r for r in rows if r['error']]
    assert len(errors) == 1 and errors[0]['recording'] == str(corrupt) and errors[0]['reached_sync'] is None
    good = [r for r in rows if not r['error']]
    assert_rows_equal_reference(good, reference, {pair_key(r, '/touchdown', 'A') for r in recordings[:2]})
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['failed_pairs'] == 1 and summary['designs']['A']['touchdowns'] == 2
    # --resume tries the failed pair again and keeps the others (the file is fixed meanwhile)
    shutil.copy(recordings[2], corrupt)
    rc = fleet_main([str(recordings[0]), str(corrupt), str(recordings[1]), '--bearing', 'A', '--resume',
                     '--scheduler', cluster.scheduler_address, '--out', str(out), '--progress', 'never'])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert '1 of 1 pairs run now (2 already done)' in captured.out
    rows = read_parquet_rows(out / 'results.parquet')
    assert len(rows) == 3 and not any(r['error'] for r in rows)
    # bad arguments: exit 2
    assert fleet_main([str(tmp_path / 'missing.mcap'), '--bearing', 'A', '--out', str(out)]) == 2
    assert fleet_main([str(recordings[0]), '--bearing', 'Z', '--out', str(out)]) == 2
    assert fleet_main([str(recordings[0]), '--out', str(out)]) == 2


def test_interrupted_run_is_readable_and_resume_skips_done_pairs(recordings, cluster, tmp_path, capsys):
    many = tmp_path / 'many'
    many.mkdir()
    for i in range(30):                       # 60 pairs: the interrupt lands while most are still to run
        shutil.copy(recordings[0], many / f'machine{i}.mcap')
    out = tmp_path / 'fleet'
    cmd = [sys.executable, '-m', 'bearing_ros.cli.bearing_fleet', str(many), '--bearing', 'A', '--bearing', 'C',
           '--scheduler', cluster.scheduler_address, '--out', str(out), '--progress', 'never']
    # the default Ctrl-C disposition in the child whatever this process has (a child inherits an ignored SIGINT,
    # and Python then installs no KeyboardInterrupt)
    proc = subprocess.Popen(cmd, env=_env(), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        journal = out / 'results.jsonl'
        _wait(lambda: journal.is_file() and journal.read_text().count('\n') >= 1, 120, 'the first finished pair',
              interval=0.01)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stderr
    done = read_journal(out / 'results.jsonl')
    assert 1 <= len(done) < 60
    rows = read_parquet_rows(out / 'results.parquet')
    assert {pair_key(r['recording'], r['namespace'], r['bearing']) for r in rows} == set(done)
    assert len(rows) == len(done)
    with open(out / 'results.csv', newline='') as fh:
        assert len(list(csv.DictReader(fh))) == len(done)
    assert json.loads((out / 'summary.json').read_text())['pairs'] == len(done)
    rc = fleet_main(cmd[3:] + ['--resume'])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert f'{60 - len(done)} of {60 - len(done)} pairs run now ({len(done)} already done)' in captured.out
    rows = read_parquet_rows(out / 'results.parquet')
    keys = [pair_key(r['recording'], r['namespace'], r['bearing']) for r in rows]
    assert len(keys) == 60 == len(set(keys))


def test_worker_killed_mid_run_results_complete_no_duplicates(recordings, reference, tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(**LOCAL_CLUSTER) as lc, Client(lc) as client:
        client.wait_for_workers(2, timeout=60)
        pids = client.run(os.getpid)
        killed = {}

        def kill_a_busy_worker():
            def busy():
                processing = client.processing()
                return next((w for w, keys in processing.items()
                             if w in pids and any(str(k).startswith('pair-') for k in keys)), None)
            try:
                worker = _wait(busy, 120, 'a worker running a pair', interval=0.01)
            except AssertionError as exc:
                killed['error'] = str(exc)
                return
            os.kill(pids[worker], signal.SIGKILL)
            killed['worker'] = worker

        killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
        killer.start()
        out = tmp_path / 'fleet'
        run = run_fleet([str(r) for r in recordings], BEARINGS, out, client=client, progress='never')
        killer.join(timeout=30)
        assert 'worker' in killed, killed
        assert run.completed == 6 and run.failed == 0 and not run.interrupted
        rows = read_parquet_rows(out / 'results.parquet')
        assert_rows_equal_reference(rows, reference)
        assert len((out / 'results.jsonl').read_text().splitlines()) == 6

        # the nanny restarts the killed worker: the cluster is whole again
        def restarted():
            try:
                return len(client.scheduler_info()['workers']) == 2 and \
                    set(client.run(os.getpid).values()) != set(pids.values())
            except Exception:  # noqa: BLE001 - a worker still starting
                return False
        _wait(restarted, 90, 'the killed worker to be restarted', interval=0.2)


def test_a_recording_of_two_bearings_makes_a_row_per_namespace_and_design(cluster, tmp_path, model_maps):
    """One row per (recording, namespace, design), each equal to ``bearing_replay --offline --namespace NS``; the
    fleet chart's temperature panel says its unit."""
    from test_recording_sources import DRIVE_END, NON_DRIVE_END, bearing_messages, truth_messages, write_ours
    machine = write_ours(tmp_path / 'machine.mcap', bearing_messages('/drive_end', DRIVE_END)
                         + bearing_messages('/non_drive_end', NON_DRIVE_END) + truth_messages())
    out = tmp_path / 'fleet'
    run = run_fleet([machine, EXAMPLE], ['A', 'C'], out, scheduler=cluster.scheduler_address, progress='never')
    assert run.pairs == 6 and run.failed == 0
    rows = read_parquet_rows(out / 'results.parquet')
    firsts = [r for r in rows if r.get('event_index') in (0, None)]
    keys = {(Path(r['recording']).name, r['namespace'], r['bearing']) for r in firsts}
    assert keys == {(name, ns, b) for name, ns in (('machine.mcap', '/drive_end'), ('machine.mcap', '/non_drive_end'),
                                                   ('touchdown_a.mcap', '/touchdown')) for b in ('A', 'C')}
    for ns in ('/drive_end', '/non_drive_end'):
        d = tmp_path / ns.strip('/')
        proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', '--offline', str(machine),
                               '--namespace', ns, '--bearing', 'C', '--out', str(d), '--no-plot'], env=_env(),
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        ref = json.loads((d / 'summary.json').read_text())
        (row,) = [r for r in rows if r['namespace'] == ns and r['bearing'] == 'C' and r.get('event_index') in (0, None)]
        for name in PAIR_FIELDS:
            assert row[name] == ref[name], (ns, name)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['bearings'] == 3 and summary['recordings'] == 2
    from bearing_ros.fleet.summary import PANELS
    assert dict((key, title) for key, title, _ in PANELS)['worst_temperature'].endswith('[K]')


def test_the_embedded_clusters_worker_keeps_no_growing_state():
    """The worker bearing-fleet starts runs without Dask's statistical profiler, on one malloc arena, and with
    Dask's developer logs kept short (fleet.runner.worker_config: what the fleet worker's soak measures)."""
    from bearing_ros.fleet.runner import LOW_LEVEL_LOG_LENGTH, SYSTEM_MONITOR_LOG_LENGTH, open_client

    def settings():
        import os

        import dask
        return (dask.config.get('distributed.worker.profile.enabled'),
                dask.config.get('distributed.admin.low-level-log-length'),
                dask.config.get('distributed.admin.system-monitor.log-length'), os.environ.get('MALLOC_ARENA_MAX'))

    client, cluster = open_client(workers=1)
    with cluster, client:
        client.wait_for_workers(1, timeout=60)
        (got,) = client.run(settings).values()
    assert got == (False, LOW_LEVEL_LOG_LENGTH, SYSTEM_MONITOR_LOG_LENGTH, '1')
