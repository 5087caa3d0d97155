"""``bearing_replay --offline`` without DDS: outputs, summary, figure; agreement with a direct call of the model;
rosbag2 bag directories written by someone else (rosbags); bad files exit with status 2 and one line."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bearing_ros.recording import cdr, qos, topics as T
from bearing_ros.recording.mcap_reader import open_recording
from bearing_ros.recording.mcap_writer import McapWriter
from bearing_ros.recording.offline import replay_offline
from bearing_ros.recording.scenario import Touchdown
from bearing_ros.recording.synthetic import make_recording

REPO = Path(__file__).resolve().parents[1]
SHORT = Touchdown(duration=1.5, drop_at=0.2, contact_s=0.8)


def replay_cli(*args, timeout=120):
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH', '')) if p)
    return subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.fixture(scope='module')
def recording(tmp_path_factory, model_maps):
    path = tmp_path_factory.mktemp('rec') / 'touchdown_a.mcap'
    make_recording(path, 'A', SHORT, rate_hz=1000.0)
    return path


def test_offline_replay_writes_mcap_summary_and_figure(recording, tmp_path):
    out = tmp_path / 'out'
    proc = replay_cli('--offline', recording, '--bearing', 'D', '--out', out, '--progress', 'always')
    assert proc.returncode == 0, proc.stderr
    assert '100%' in proc.stderr                                   # the progress bar
    summary = json.loads((out / 'summary.json').read_text())
    for key in ('messages_replayed', 'duration', 'final_race_speed', 'reached_sync', 'stall_speed',
                'whirl_risk_seconds', 'peak_heat_rate', 'heat_energy'):
        assert key in summary
    assert summary['messages_replayed'] == 3000 and abs(summary['duration'] - 1.5) < 0.01
    assert summary['bearing'] == 'D' and summary['recorded_bearing'] == 'A'
    # D spins up; the scripted contact point whirls backwards at 15 Hz (94 rad/s) for the whole contact, a measured
    # backward whirl that keeps the risk up on the synchronised race (decision 0035): about the 0.8 s of contact
    assert summary['reached_sync'] is True and 0.7 < summary['whirl_risk_seconds'] < 0.85
    assert summary['recorded_whirl_risk_seconds'] > 0.3                                  # A did not
    png = out / 'touchdown_a.png'
    assert png.is_file() and png.stat().st_size > 20_000 and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    rec = open_recording(out / 'touchdown_a.mcap')
    assert not rec.truncated
    assert set(rec.topics) == {T.resolve('/touchdown', k) for k in list(T.INPUTS) + list(T.OUTPUTS)} | {T.DIAGNOSTICS}
    speed = rec.messages('/touchdown/bearing/race_speed').float64()
    assert len(speed) == summary['output_samples'] and speed[-1] == pytest.approx(summary['final_race_speed'])
    assert len(rec.messages('/touchdown/rotor/contact_force')) == 1500          # the inputs, copied as recorded
    meta = rec.metadata['bearing_ros']
    assert json.loads(meta['bearing'])['name'] == 'D' and meta['source'] == 'bearing_replay --offline'
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(out / 'touchdown_a.mcap') as reader:            # the offline output is a rosbag2 MCAP too
        for c, _, raw in reader.messages():
            store.deserialize_cdr(raw, c.msgtype)
        js = [c for c in reader.connections if c.msgtype == T.JOINT_STATE][0]
        last = None
        for c, _, raw in reader.messages(connections=[js]):
            last = store.deserialize_cdr(raw, c.msgtype)
    assert last.velocity[0] == pytest.approx(summary['final_race_speed'])
    assert 0.0 <= last.position[0] < 2 * math.pi


def _recorded_inputs(path):
    rec = open_recording(path)
    force = rec.messages('/touchdown/rotor/contact_force')
    _, fx, fy = force.wrench_force()
    speed = rec.messages('/touchdown/rotor/speed')
    events = sorted([(int(t), 0, math.hypot(x, y)) for t, x, y in zip(force.log_ns, fx, fy)]
                    + [(int(t), 1, float(v)) for t, v in zip(speed.log_ns, speed.float64())])
    return events, force.log_ns


def test_offline_replay_agrees_with_a_direct_call_of_the_model(recording, tmp_path, model_maps):
    """The re-simulation is the model stepped as the node steps it: inputs on the 1/step_rate sub-step grid (whole
    multiples of the sub-step in the recorded time), one sub-step ahead after each accepted input. Here the model is
    stepped that way by hand, through BearingTransient alone."""
    from bearing_ros.model.transient import BearingTransient

    amap = model_maps['A']
    params = amap.params
    events, force_t = _recorded_inputs(recording)
    result = replay_offline(recording, tmp_path / 'o', plot_png=False)
    out = open_recording(tmp_path / 'o' / 'touchdown_a.mcap').messages('/touchdown/bearing/race_speed')
    published = dict(zip(out.log_ns.tolist(), out.float64().tolist()))

    step_ns = 200_000
    sim = BearingTransient(amap)
    clock = events[0][0] - events[0][0] % step_ns
    w = rotor = 0.0
    at_force = {}

    def step_to(t):
        nonlocal clock
        while clock + step_ns <= t:
            sim.advance(step_ns * 1e-9, w, rotor * params.rotor_radius_m / params.bore_radius_m)
            clock += step_ns

    for t, kind, value in events:
        step_to(t)
        if kind == 0:
            w = value
        else:
            rotor = value
        if clock <= t:
            step_to(clock + step_ns)
        if kind == 0:
            at_force[t] = sim.state.race_speed_rad_s
    common = [t for t in at_force if t in published]
    assert len(common) > 0.9 * len(force_t)
    # the same sub-steps; W here is math.hypot, in the monitor sqrt(fx^2 + fy^2) (equal to 1 ulp), which the
    # race's neutral stability near its stall carries along
    np.testing.assert_allclose([published[t] for t in common], [at_force[t] for t in common], rtol=1e-4)
    assert result['final_race_speed'] == pytest.approx(sim.state.race_speed_rad_s, rel=1e-4)
    assert result['heat_energy'] == pytest.approx(sim.state.heat_energy_j, rel=1e-4)


def test_offline_replay_agrees_with_the_recording_it_was_made_from(recording, tmp_path):
    """Replaying the synthetic recording with its own bearing gives back the recorded outputs."""
    from bearing_ros.recording.offline import replay_offline
    result = replay_offline(recording, tmp_path / 'same', plot_png=False)
    assert result['bearing'] == 'A'
    assert result['max_race_speed_difference'] < 1e-6 * max(result['recorded_final_race_speed'], 1.0)
    assert result['whirl_risk_seconds'] == pytest.approx(result['recorded_whirl_risk_seconds'], abs=0.002)


def _rosbags_bag(path: Path, storage: str = 'mcap', topics=('rotor/contact_force', 'rotor/speed')):
    """A rosbag2 bag written by rosbags (version 9 metadata.yaml), with the scenario's inputs."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    Wrench = store.types['geometry_msgs/msg/WrenchStamped']
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    Vector3 = store.types['geometry_msgs/msg/Vector3']
    Wr = store.types['geometry_msgs/msg/Wrench']
    Float64 = store.types['std_msgs/msg/Float64']
    String = store.types['std_msgs/msg/String']
    t = np.arange(0.0, SHORT.duration, 0.002)
    fx, fy = SHORT.force_xy(t)
    t0 = 1_700_000_000_000_000_000
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        if 'rotor/contact_force' in topics:
            conns['f'] = w.add_connection('/rig/rotor/contact_force', Wrench.__msgtype__, typestore=store)
        if 'rotor/speed' in topics:
            conns['s'] = w.add_connection('/rig/rotor/speed', Float64.__msgtype__, typestore=store)
        if 'chatter' in topics:
            conns['c'] = w.add_connection('/chatter', String.__msgtype__, typestore=store)
        for k, tk in enumerate(t):
            ns = t0 + int(tk * 1e9)
            if 'f' in conns:
                msg = Wrench(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id='rig'),
                             wrench=Wr(force=Vector3(x=float(fx[k]), y=float(fy[k]), z=0.0),
                                       torque=Vector3(x=0.0, y=0.0, z=0.0)))
                w.write(conns['f'], ns, store.serialize_cdr(msg, Wrench.__msgtype__))
            if 's' in conns:
                w.write(conns['s'], ns + 1000, store.serialize_cdr(Float64(data=3065.0), Float64.__msgtype__))
            if 'c' in conns:
                w.write(conns['c'], ns, store.serialize_cdr(String(data='hello'), String.__msgtype__))
    return path


def test_a_rosbag2_bag_directory_from_another_writer(tmp_path, model_maps):
    bag = _rosbags_bag(tmp_path / 'bag')
    assert (bag / 'metadata.yaml').is_file()
    proc = replay_cli('--offline', bag, '--out', tmp_path / 'out', '--no-plot')
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['messages_replayed'] == 2 * 750 and summary['bearing'] == 'A'      # no bearing_ros metadata
    rec = open_recording(tmp_path / 'out' / 'bag.mcap')
    assert '/rig/bearing/race_speed' in rec.topics                  # outputs under the recorded namespace


def test_bad_recordings_exit_2_with_one_line(tmp_path, recording):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    text = tmp_path / 'notes.mcap'
    text.write_text('not a recording\n')
    wrong = tmp_path / 'wrong.mcap'
    w = McapWriter(wrong)
    topic = w.add_topic('/chatter', 'std_msgs/msg/String', [qos.profile()])
    w.write(topic, cdr.LE + b'\x06\x00\x00\x00hello\x00', 1)
    w.close()
    other_storage = tmp_path / 'other_bag'            # a storage plugin bearing_ros does not read
    other_storage.mkdir()
    (other_storage / 'metadata.yaml').write_text('rosbag2_bagfile_information:\n  version: 9\n'
                                                 '  storage_identifier: fancy\n')
    cut = tmp_path / 'header_only.mcap'
    cut.write_bytes(recording.read_bytes()[:300])
    cases = [(empty, 'is empty'), (text, 'is not an MCAP file'), (wrong, 'has none of the input topics'),
             (other_storage, "storage 'fancy'; bearing_ros reads mcap and sqlite3 bags"),
             (tmp_path / 'nothing_here.mcap', 'does not exist'),
             (cut, 'truncated before its first complete chunk')]
    for path, words in cases:
        live_too = path in (text, wrong)          # the live mode reads the same way: two cases are enough
        for mode in (['--offline', path, '--out', tmp_path / 'x'],) + (([path],) if live_too else ()):
            proc = replay_cli(*mode)
            assert proc.returncode == 2, (path, proc.stdout, proc.stderr)
            lines = proc.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith('bearing_replay: ') and words in lines[0], proc.stderr


def _like_a_live_recorder(src: Path, dst: Path) -> None:
    """``src`` rewritten the way the live recorder writes: a chunk per 0.5 s of recording."""
    rec = open_recording(src)
    w = McapWriter(dst, background=False, metadata={'bearing_ros': rec.metadata['bearing_ros']})
    events = []
    for name, info in rec.topics.items():
        topic = w.add_topic(name, info.type_name)
        m = rec.messages(name)
        events += [(t, p, topic, d) for t, p, d in zip(m.log_ns.tolist(), m.publish_ns.tolist(), m.payloads())]
    events.sort(key=lambda e: e[0])
    next_flush = events[0][0] + 500_000_000
    for t, p, topic, d in events:
        if t >= next_flush:
            w.flush()
            next_flush += 500_000_000
        w.write(topic, d, t, p)
    w.close()


def test_a_truncated_recording_is_replayed_up_to_its_last_complete_message(tmp_path, recording):
    live = tmp_path / 'live.mcap'
    _like_a_live_recorder(recording, live)
    data = live.read_bytes()
    cut = tmp_path / 'killed.mcap'
    cut.write_bytes(data[:int(len(data) * 0.6)])
    full = open_recording(recording)
    part = open_recording(cut)
    assert part.truncated and 0 < part.message_count < full.message_count
    proc = replay_cli('--offline', cut, '--out', tmp_path / 'out', '--no-plot')
    assert proc.returncode == 0, proc.stderr
    assert f'recovered {part.total_messages} complete messages' in proc.stderr
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['truncated'] is True and summary['recovered_messages'] == part.total_messages
    assert summary['messages_replayed'] == summary['recovered_inputs'] < 3000


def test_offline_events_to_a_life_log_of_their_own(tmp_path):
    """`bearing_replay --offline REC --events-db DB`: the touchdowns of the re-simulation listed in summary.json and
    committed to DB; a second re-simulation continues the counts there."""
    import json
    import sqlite3

    from bearing_ros.cli.bearing_replay import main

    db = tmp_path / 'life.sqlite'
    example = Path(__file__).resolve().parents[1] / 'examples' / 'touchdown_a.mcap'
    for run in ('a', 'b'):
        assert main(['--offline', str(example), '--out', str(tmp_path / run), '--no-plot', '--events-db',
                     str(db)]) == 0
        summary = json.loads((tmp_path / run / 'summary.json').read_text())
        assert len(summary['events']) == 1 and summary['events'][0]['cumulative_drops'] == 1
    with sqlite3.connect(db) as con:
        rows = con.execute('SELECT event_id, bearing, cumulative_drops, damage FROM events').fetchall()
    assert [r[:3] for r in rows] == [(1, 'A', 1), (2, 'A', 2)]
    assert rows[0][3] == pytest.approx(summary['events'][0]['damage'])


def test_the_streamed_output_file_holds_what_one_batch_would_write(recording, tmp_path, model_maps, monkeypatch):
    """replay_offline writes each slice of rows while the loop runs the next (ROWS_SLICE_EVENTS set to 2000 of the
    recording's 3000 events, so two slices here): per topic the same messages, in the same order, as writing the
    whole re-simulation at once (offline.write_outputs), read back by the mcap library with CRCs checked."""
    from mcap.reader import make_reader

    from bearing_ros.monitor import monitor
    from bearing_ros.recording import offline
    from bearing_ros.recording.offline import recorded_inputs, recorded_setup, write_outputs
    from bearing_ros.recording.resim import Resimulator

    slices = []
    write_rows = offline._write_output_rows
    monkeypatch.setattr(monitor, 'ROWS_SLICE_EVENTS', 2000)
    monkeypatch.setattr(offline, '_write_output_rows', lambda w, h, o: (slices.append(len(o.t)), write_rows(w, h, o)))
    result = replay_offline(recording, tmp_path / 'streamed', plot_png=False, amap=model_maps['A'])
    monkeypatch.undo()
    assert len(slices) == 2 and sum(slices) == result['output_samples']
    rec = open_recording(recording)
    inputs, ns = recorded_inputs(rec)
    params, settings, _ = recorded_setup(rec)
    outputs, _ = Resimulator(model_maps['A'], settings, recording=str(recording), namespace=ns).run(inputs)
    batch = tmp_path / 'batch.mcap'
    write_outputs(batch, rec, ns, outputs, params, settings, {})

    def by_topic(path):
        topics: dict[str, list] = {}
        with open(path, 'rb') as f:
            reader = make_reader(f, validate_crcs=True)
            for _, channel, message in reader.iter_messages(log_time_order=True):
                topics.setdefault(channel.topic, []).append((message.log_time, message.publish_time, message.data))
        return topics

    streamed = by_topic(tmp_path / 'streamed' / 'touchdown_a.mcap')
    assert streamed == by_topic(batch)
    assert len(streamed[T.resolve(ns, T.RACE_SPEED)]) == result['output_samples']


def test_a_failing_writer_fails_the_replay_and_leaves_no_file(recording, tmp_path, model_maps, monkeypatch):
    """An error while the output rows are written (a full disk, say) reaches the caller once the simulation
    ends, and the half-written file is removed."""
    from bearing_ros.recording import offline

    def broken(*_):
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(offline, '_write_output_rows', broken)
    with pytest.raises(OSError, match='No space left'):
        replay_offline(recording, tmp_path / 'out', plot_png=False, amap=model_maps['A'])
    assert not (tmp_path / 'out' / 'touchdown_a.mcap').exists()


def test_the_example_recording_says_where_the_model_stops_holding(tmp_path):
    """examples/touchdown_a.mcap (a real recording of the 4 kN step through the node, bearing A): the re-simulation
    leaves validity near A's fold (near_fold, then no_solution), goes to clearance_lost dated to the sub-step the
    internal clearance went through zero (between the last output row with clearance left and the first without)
    and then to material_limit; summary.json and the touchdown event carry the time outside validity and the first
    reason, and the output file has bearing/model_valid at each change."""
    result = replay_offline(REPO / 'examples' / 'touchdown_a.mcap', tmp_path, plot_png=False)
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['first_invalid_reason'] == 'near_fold' and summary['final_validity'] == 'material_limit'
    assert 0.9 < summary['outside_validity_seconds'] < summary['duration']
    event = result['events'][0]
    assert event['first_invalid_reason'] == 'near_fold' and 0.5 < event['outside_validity_time_s'] < 0.7
    rec = open_recording(tmp_path / 'touchdown_a.mcap')
    valid = rec.messages(T.resolve('/touchdown', T.MODEL_VALID))
    assert valid.bool_().tolist() == [True, False]
    clearance = rec.messages(T.resolve('/touchdown', T.INTERNAL_CLEARANCE))
    t, c = clearance.log_ns, clearance.float64()
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    diagnostics = rec.messages(T.DIAGNOSTICS)
    lost = []
    for payload in diagnostics.payloads():
        values = {kv.key: kv.value for kv in deserialize_message(payload, DiagnosticArray).status[0].values}
        if values['model_validity'] == 'clearance_lost':
            lost.append(int(values['model_validity_since_ns']))
    assert lost
    first_without = int(t[np.flatnonzero(c <= 0.0)[0]])
    last_with = int(t[t < first_without][-1])
    assert last_with < lost[0] <= first_without
