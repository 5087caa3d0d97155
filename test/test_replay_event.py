"""``bearing_replay --event EVENT_ID --db PATH``: one touchdown of the life log, replayed from wherever it is
recorded (the parts of a split bag that hold its window), offline and live.

The recording is synthetic (bearing_ros.recording.synthetic.make_recording: the scenario's inputs and the offline
re-simulation's outputs), split here into a bag of four 2 s parts as the recorder splits a run; the life log rows are
written with LifeLog and finish_event, as the node writes them.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from ros_helpers import wait_for

REPO = Path(__file__).resolve().parents[1]
S = 1_000_000_000
SCENARIO = dict(duration=8.0, drop_at=5.0, contact_s=1.0)


def _replay(*args, timeout=300):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p))
    return subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def _split_into_bag(src: Path, bag: Path, part_s: float = 2.0) -> list[Path]:
    """The recording as a bag of parts of ``part_s`` (each a complete MCAP with the bearing_ros record), with the
    metadata.yaml the recorder writes."""
    from bearing_ros.cli.bearing_replay import extract_window
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.mcap_writer import bag_metadata_file_text
    from bearing_ros.recording.qos import parse_qos_yaml

    rec = open_recording(src)
    first = min(int(rec.messages(n).log_ns.min()) for n in rec.topics if len(rec.messages(n)))
    last = max(int(rec.messages(n).log_ns.max()) for n in rec.topics if len(rec.messages(n)))
    bag.mkdir(parents=True)
    parts, stats = [], []
    k = 0
    while first + k * int(part_s * S) <= last:
        lo = first + k * int(part_s * S)
        path = bag / f'{bag.name}_{k}.mcap'
        extract_window([src], lo, lo + int(part_s * S) - 1, path)
        part = open_recording(path)
        logs = np.concatenate([part.messages(n).log_ns for n in part.topics])
        stats.append({'path': path.name, 'starting_time_ns': int(logs.min()),
                      'duration_ns': int(logs.max() - logs.min()), 'message_count': len(logs),
                      'topics': [{'name': n, 'type': i.type_name, 'serialization_format': 'cdr',
                                  'offered_qos_profiles': parse_qos_yaml(i.offered_qos_profiles),
                                  'type_description_hash': i.type_hash, 'message_count': i.message_count}
                                 for n, i in part.topics.items()]})
        parts.append(path)
        k += 1
    (bag / 'metadata.yaml').write_text(bag_metadata_file_text(stats))
    return parts


@pytest.fixture(scope='module')
def event_log(tmp_path_factory, model_maps):
    """(log_dir, db, bag, event, the source recording): a bag of 4 parts and a life log with its touchdown."""
    from bearing_ros.events import LifeLog, finish_event
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.scenario import Touchdown
    from bearing_ros.recording.synthetic import make_recording

    root = tmp_path_factory.mktemp('event')
    src = make_recording(root / 'src.mcap', 'A', Touchdown(**SCENARIO))
    log_dir = root / 'runs'
    bag = log_dir / 'bearing_20261216-120000'
    parts = _split_into_bag(src, bag)
    assert len(parts) == 4
    t0 = int(open_recording(src).messages('/touchdown/rotor/speed').log_ns[0])
    start = t0 + int(SCENARIO['drop_at'] * S)
    end = start + int((SCENARIO['contact_s'] + 0.05) * S)
    fields = dict(bearing='A', start_time_ns=start, end_time_ns=end, peak_contact_force_n=6000.0,
                  mean_contact_force_n=4000.0, impulse_n_s=4000.0, max_race_speed_rad_s=2900.0, reached_sync=True,
                  time_to_sync_s=0.1, stall_speed_rad_s=None, whirl_risk_time_s=0.0, backward_whirl_time_s=0.0,
                  heat_energy_j=1000.0, contact_heat_energy_j=500.0, peak_heat_rate_w=20000.0,
                  peak_ball_load_n=900.0, peak_contact_pressure_pa=3e9, recording=str(bag),
                  recording_start_ns=start - 2 * S, recording_end_ns=end)
    db = log_dir / 'bearing_events.sqlite'
    with LifeLog(db) as log:
        event = finish_event(fields, log.totals('A'))
        log.record(event)
        # a second one with no recording, and a third naming a part of the bag by a path that moved
        log.record(finish_event({**fields, 'recording': '', 'recording_start_ns': None, 'recording_end_ns': None,
                                 'start_time_ns': end + S, 'end_time_ns': end + 2 * S}, log.totals('A')))
        log.record(finish_event({**fields, 'recording': f'/gone/runs/{bag.name}/{bag.name}_2.mcap',
                                 'start_time_ns': t0 + int(6.5 * S), 'end_time_ns': t0 + 7 * S}, log.totals('A')))
    return log_dir, db, bag, event, src


def _inputs_between(src: Path, lo: int, hi: int) -> dict[str, int]:
    from bearing_ros.recording.mcap_reader import open_recording
    rec = open_recording(src)
    return {name: int(((m.log_ns >= lo) & (m.log_ns <= hi)).sum())
            for name in ('/touchdown/rotor/contact_force', '/touchdown/rotor/speed')
            for m in [rec.messages(name)]}


def test_offline_replay_of_one_event_reads_only_the_parts_of_its_window(event_log, tmp_path):
    log_dir, db, bag, event, src = event_log
    out = tmp_path / 'out'
    proc = _replay('--event', event.event_id, '--db', db, '--offline', '--out', out, '--no-plot')
    assert proc.returncode == 0, proc.stderr
    # window: 2 s before the touchdown (5 s into the run) to 1 s after it: parts _1 to _3 of the four
    note = [line for line in proc.stderr.splitlines() if line.startswith('bearing_replay: event 1')]
    assert note and f'{bag.name}_1.mcap, {bag.name}_2.mcap, {bag.name}_3.mcap of {bag}' in note[0], proc.stderr
    assert f'{bag.name}_0.mcap' not in note[0]
    summary = json.loads((out / 'summary.json').read_text())
    lo, hi = event.start_time_ns - 2 * S, event.end_time_ns + S
    expected = _inputs_between(src, lo, hi)
    assert summary['messages_replayed'] == sum(expected.values())
    assert summary['bearing'] == 'A' and summary['peak_heat_rate'] > 1000.0 and summary['duration'] < 4.1
    from bearing_ros.recording.mcap_reader import open_recording
    window = open_recording(out / f'event_A_{event.event_id}.mcap')
    log = window.messages('/touchdown/rotor/speed').log_ns
    assert lo <= log[0] and log[-1] <= hi and len(log) == expected['/touchdown/rotor/speed']
    assert 'bearing_ros' in window.metadata and len(window.messages('/diagnostics')) > 0


def test_a_part_named_by_a_path_that_moved_is_found_beside_the_log(event_log, tmp_path):
    """The event names ``/gone/runs/<bag>/<bag>_2.mcap``: the bag beside the life log, with all of its parts."""
    log_dir, db, bag, event, src = event_log
    proc = _replay('--event', 3, '--db', db, '--offline', '--out', tmp_path / 'o3', '--no-plot', '--pre', '0.5',
                   '--post', '0.5')
    assert proc.returncode == 0, proc.stderr
    assert f'messages from {bag.name}_3.mcap of {bag} (0.5 s before' in proc.stderr


def test_an_event_whose_recording_the_budget_deleted_says_so(event_log, tmp_path):
    """The disk budget deleted the parts of event 1 (the node marks its row): --event names the deletion."""
    import argparse
    import shutil
    import sqlite3
    from bearing_ros.cli.bearing_replay import event_recording
    from bearing_ros.events import LifeLog
    from bearing_ros.recording.mcap_reader import RecordingError

    log_dir, db, bag, event, src = event_log
    copy = tmp_path / 'runs'
    shutil.copytree(log_dir, copy)
    with sqlite3.connect(copy / db.name) as con:          # the rows name the copy's bag
        con.execute('UPDATE events SET recording = ? WHERE recording = ?', (str(copy / bag.name), str(bag)))
    con.close()
    with LifeLog(copy / db.name) as log:
        assert log.recording_deleted(copy / bag.name / f'{bag.name}_1.mcap', event.recording_start_ns,
                                     event.recording_end_ns, 1_797_000_000 * S) == 1
    shutil.rmtree(copy / bag.name)
    args = argparse.Namespace(db=str(copy / db.name), event=event.event_id, event_bearing=None, pre=2.0, post=1.0)
    with pytest.raises(RecordingError, match=r'its recording in .* was deleted by the disk budget \(max_log_bytes\)'):
        event_recording(args, tmp_path / 'out')


@pytest.mark.parametrize('args, words', [
    (['--event', 7], 'needs --db'),
    (['--event', 7, '--db', 'DB'], 'no such event'),
    (['--event', 2, '--db', 'DB'], 'has no recording'),
    (['--event', 1, '--db', 'DB', '--pre', '-1'], 'allowed [0, 600] s'),
    (['--event', 1, '--db', 'DB', '--start', '1'], 'no --start/--end'),
    (['--event', 1, '--db', 'DB', 'run.mcap'], 'give no recording'),
    ([], 'give a recording'),
])
def test_bad_event_requests_exit_2_with_one_line(event_log, args, words):
    log_dir, db, bag, event, src = event_log
    proc = _replay(*[db if a == 'DB' else a for a in args], '--offline', timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith('bearing_replay: ') \
        and words in lines[0], proc.stderr


@pytest.mark.ros
def test_live_replay_of_one_event_over_dds(event_log, ros_context):
    """Live: the window's inputs republished as recorded; a subscriber gets every one of them (reliable)."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    log_dir, db, bag, event, src = event_log
    node = rclpy.create_node('listener', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    got = {'force': 0, 'speed': 0}
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(WrenchStamped, '/touchdown/rotor/contact_force',
                             lambda m: got.__setitem__('force', got['force'] + 1), qos)
    node.create_subscription(Float64, '/touchdown/rotor/speed', lambda m: got.__setitem__('speed', got['speed'] + 1),
                             qos)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p))
    proc = subprocess.Popen([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', '--event', str(event.event_id),
                             '--db', str(db), '--wait', '30', '--rate', '2'], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    box = {}
    reader = threading.Thread(target=lambda: box.update(out=proc.communicate(timeout=120)), daemon=True)
    reader.start()
    try:
        expected = _inputs_between(src, event.start_time_ns - 2 * S, event.end_time_ns + S)
        wait_for(lambda: proc.poll() is not None, 120.0, executor=executor, what='the replay to finish')
        wait_for(lambda: got['force'] >= expected['/touchdown/rotor/contact_force']
                 and got['speed'] >= expected['/touchdown/rotor/speed'], 10.0, executor=executor,
                 what='every replayed input')
    finally:
        if proc.poll() is None:
            proc.kill()
        reader.join(timeout=10)
        node.destroy_node()
    assert proc.returncode == 0, box.get('out')
    assert got == {'force': expected['/touchdown/rotor/contact_force'], 'speed': expected['/touchdown/rotor/speed']}
    assert f'published {sum(expected.values())} messages' in box['out'][1]
