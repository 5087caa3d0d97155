"""Any rosbag2 recording, any number of bearings (issue 24, items 1-3).

- A machine's bag holds two bearings (``/drive_end``, ``/non_drive_end``, each with its own ``bearing_ros`` record)
  beside a simulator's truth topics under ``/drop``: the reader lists the two, ``bearing_replay`` without a choice
  exits 2 naming them, ``--namespace NS`` re-simulates one exactly as a recording of that bearing alone is
  re-simulated, ``--namespace all`` each into ``OUT/<ns>/`` with an index, ``--event`` the event's bearing.
- A bearing with a rotor position (geometry_msgs/PointStamped, m) instead of a contact force is listed and its
  samples are read.
- The same inputs written by the ``mcap`` library (lz4, zstd, uncompressed, unchunked, without indexes, summary
  offsets or statistics), by rosbags' MCAP writer, by rosbags' sqlite3 writer and by bearing_ros's writer give
  summaries equal with ``==`` (but for the fields that describe the run: wall times, paths); a file of each MCAP
  writer cut in the middle replays the messages that were complete (counted by the mcap library's own stream
  reader) and says it was truncated. Every file written is first read back by the mcap library with its CRCs
  checked, or by rosbags.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bearing_ros.recording import cdr, msgdefs, qos, topics as T
from bearing_ros.recording.mcap_reader import open_recording
from bearing_ros.recording.mcap_writer import McapWriter
from bearing_ros.recording.offline import replay_offline
from bearing_ros.recording.scenario import Touchdown

REPO = Path(__file__).resolve().parents[1]
T0 = 1_797_000_000_000_000_000
RATE_HZ = 500.0
DRIVE_END = Touchdown(duration=1.5, drop_at=0.2, contact_s=0.8, contact_force=4000.0)
NON_DRIVE_END = Touchdown(duration=1.5, drop_at=0.4, contact_s=0.6, contact_force=1500.0)
#: summary fields that describe the run (its wall times and where it wrote), not what the recording holds
RUN_FIELDS = ('source', 'output_mcap', 'plot', 'wall_time_s', 'realtime_factor', 'map_source', 'compiled_loop')


def replay_cli(*args, timeout=180):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p))
    return subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def model_fields(summary: dict) -> dict:
    """A summary without what describes the run; its events without the path of the recording."""
    out = {k: v for k, v in summary.items() if k not in RUN_FIELDS and not k.endswith('_wall_time_s')}
    out['events'] = [{k: v for k, v in e.items() if k != 'recording'} for e in summary['events']]
    return out


def bearing_messages(ns: str, scenario: Touchdown, position: bool = False) -> list[tuple]:
    """(topic, type, log ns, publish ns, CDR) of one bearing's inputs at RATE_HZ: the contact force (or, with
    ``position``, a rotor position in m) and the rotor speed, received 150/170 us after their stamps."""
    t = np.arange(0.0, scenario.duration, 1.0 / RATE_HZ)
    fx, fy = scenario.force_xy(t)
    rotor = scenario.rotor(t)
    stamps = T0 + np.round(t * 1e9).astype(np.int64)
    out = []
    for s, x, y, w in zip(stamps.tolist(), fx.tolist(), fy.tolist(), rotor.tolist()):
        if position:
            out.append((T.resolve(ns, T.ROTOR_POSITION), T.POINT_STAMPED, s + 150_000, s,
                        cdr.point_stamped(s, x * 1e-8, y * 1e-8)))
        else:
            out.append((T.resolve(ns, T.CONTACT_FORCE), T.WRENCH_STAMPED, s + 150_000, s, cdr.wrench_stamped(s, x, y)))
        out.append((T.resolve(ns, T.ROTOR_SPEED), T.FLOAT64, s + 170_000, s + 170_000, cdr.float64(w)))
    return out


def truth_messages() -> list[tuple]:
    """What a rotor-drop simulator may publish beside the bearings: truth topics of other names and types under
    /drop (a speed alone, a force under another name, a race speed)."""
    out = []
    for k in range(200):
        t = T0 + k * 5_000_000
        out.append(('/drop/rotor/speed', T.FLOAT64, t, t, cdr.float64(3000.0)))
        out.append(('/drop/truth/contact_force', T.WRENCH_STAMPED, t, t, cdr.wrench_stamped(t, 10.0, 0.0)))
        out.append(('/drop/bearing/race_speed', T.FLOAT64, t, t, cdr.float64(1.0)))
    return out


def bearing_ros_record(ns: str, bearing: str) -> dict:
    """The ``bearing_ros`` metadata record a node in ``ns`` running ``bearing`` writes (namespace, bearing)."""
    from bearing_ros.model.parameters import preset
    return {'format': 'bearing_ros recording 1', 'node': T.resolve(ns, 'bearing_node'), 'namespace': ns,
            'bearing': json.dumps(preset(bearing).to_mapping(), sort_keys=True)}


def write_ours(path: Path, messages: list[tuple], metadata=()) -> Path:
    """``messages`` in log-time order through bearing_ros's writer, a chunk every 16 KiB."""
    w = McapWriter(path, exclusive=False, background=False, chunk_size=1 << 14, metadata=list(metadata))
    topics = {}
    for topic, type_name, log, pub, data in sorted(messages, key=lambda m: m[2]):
        if topic not in topics:
            topics[topic] = w.add_topic(topic, type_name, [qos.profile()])
        w.write(topics[topic], data, log, pub)
    assert w.close() is None
    return path


# --- several bearings in one recording ------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def machine(tmp_path_factory, model_maps):
    """A machine's recording: /drive_end (bearing A, 4 kN) and /non_drive_end (bearing C, 1.5 kN), each with its
    bearing_ros record, beside /drop truth topics; and a recording of each bearing alone (its record only)."""
    root = tmp_path_factory.mktemp('machine')
    both = write_ours(root / 'machine.mcap',
                      bearing_messages('/drive_end', DRIVE_END) + bearing_messages('/non_drive_end', NON_DRIVE_END)
                      + truth_messages(),
                      [('bearing_ros', bearing_ros_record('/drive_end', 'A')),
                       ('bearing_ros', bearing_ros_record('/non_drive_end', 'C'))])
    alone = {'/drive_end': write_ours(root / 'drive_end.mcap', bearing_messages('/drive_end', DRIVE_END),
                                      [('bearing_ros', bearing_ros_record('/drive_end', 'A'))]),
             '/non_drive_end': write_ours(root / 'non_drive_end.mcap', bearing_messages('/non_drive_end',
                                                                                        NON_DRIVE_END),
                                          [('bearing_ros', bearing_ros_record('/non_drive_end', 'C'))])}
    return both, alone


def test_the_bearings_of_a_recording_are_its_namespaces_with_inputs(machine):
    both, _ = machine
    rec = open_recording(both)
    found = rec.bearings()
    assert [b.namespace for b in found] == ['/drive_end', '/non_drive_end']          # not /drop
    assert found[0].input_topics == ['/drive_end/rotor/contact_force', '/drive_end/rotor/speed']
    assert json.loads(rec.bearing_metadata('/non_drive_end')['bearing'])['name'] == 'C'
    assert json.loads(rec.bearing_metadata('/drive_end')['bearing'])['name'] == 'A'
    assert rec.bearing('drive_end') == found[0]


def test_several_bearings_and_no_choice_exit_2_naming_them(machine, tmp_path):
    both, _ = machine
    for args in (['--offline', both, '--out', tmp_path / 'x'], [both]):
        proc = replay_cli(*args)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert '2 bearings (/drive_end, /non_drive_end)' in lines[0] and '--namespace' in lines[0]
    proc = replay_cli('--offline', both, '--namespace', '/nowhere', '--out', tmp_path / 'y')
    assert proc.returncode == 2 and 'no bearing in namespace /nowhere' in proc.stderr


def test_one_bearing_of_several_replays_as_that_bearing_alone(machine, tmp_path):
    """--namespace NS: the bearing's own parameters (its record), its inputs only; the same summary as a recording
    that holds that bearing alone."""
    both, alone = machine
    for ns, bearing in (('/drive_end', 'A'), ('/non_drive_end', 'C')):
        out = tmp_path / ns.strip('/')
        proc = replay_cli('--offline', both, '--namespace', ns, '--out', out, '--no-plot')
        assert proc.returncode == 0, proc.stderr
        summary = json.loads((out / 'summary.json').read_text())
        assert summary['namespace'] == ns and summary['bearing'] == bearing == summary['recorded_bearing']
        assert summary['messages_replayed'] == 1500
        single = replay_offline(alone[ns], tmp_path / f'alone_{bearing}', plot_png=False)
        assert model_fields(summary) == model_fields(single)
        written = open_recording(out / 'machine.mcap')
        assert {n for n in written.topics if n.endswith(('rotor/speed', 'rotor/contact_force'))} == {
            f'{ns}/rotor/contact_force', f'{ns}/rotor/speed'}
    d, n = (json.loads((tmp_path / k / 'summary.json').read_text()) for k in ('drive_end', 'non_drive_end'))
    assert d['peak_heat_rate'] != n['peak_heat_rate']          # two bearings, two answers


def test_namespace_all_re_simulates_each_into_its_folder_with_an_index(machine, tmp_path):
    both, _ = machine
    out = tmp_path / 'all'
    proc = replay_cli('--offline', both, '--namespace', 'all', '--out', out, '--no-plot')
    assert proc.returncode == 0, proc.stderr
    index = json.loads((out / 'index.json').read_text())
    assert [e['namespace'] for e in index['bearings']] == ['/drive_end', '/non_drive_end']
    for entry in index['bearings']:
        summary = json.loads((out / entry['summary']).read_text())
        assert entry['dir'] == entry['namespace'].strip('/') and summary['namespace'] == entry['namespace']
        assert entry['heat_energy'] == summary['heat_energy'] and entry['bearing'] == summary['bearing']
        single = replay_offline(both, tmp_path / f'one_{entry["dir"]}', plot_png=False, namespace=entry['namespace'])
        assert model_fields(summary) == model_fields(single)
        assert (out / entry['dir'] / 'machine.mcap').is_file()


def test_an_event_is_replayed_from_its_namespace_of_the_life_log(machine, tmp_path):
    """The life log row names its namespace: ``--event`` re-simulates that bearing of a recording of several."""
    from bearing_ros.events import LifeLog, finish_event
    both, _ = machine
    ref = replay_offline(both, tmp_path / 'ref', plot_png=False, namespace='/non_drive_end')
    fields = {k: v for k, v in ref['events'][0].items()
              if k not in ('event_id', 'life', 'damage', 'pressure_limit_exceeded', 'cumulative_drops',
                           'cumulative_heat_energy_j', 'cumulative_damage')}
    assert fields['namespace'] == '/non_drive_end'
    fields.update(recording=str(both), recording_start_ns=T0, recording_end_ns=T0 + int(1.5e9))
    db = tmp_path / 'life.sqlite'
    with LifeLog(db) as log:
        log.record(finish_event(fields, log.totals(fields['bearing'])))
    proc = replay_cli('--event', 1, '--db', db, '--offline', '--out', tmp_path / 'event', '--no-plot', '--pre', 5,
                      '--post', 5)
    assert proc.returncode == 0, proc.stderr
    assert 'in /non_drive_end' in proc.stderr
    summary = json.loads((tmp_path / 'event' / 'summary.json').read_text())
    assert summary['namespace'] == '/non_drive_end' and summary['bearing'] == 'C'
    assert summary['heat_energy'] == ref['heat_energy']


def test_a_bearing_with_a_rotor_position_is_listed_and_its_samples_read(tmp_path, model_maps):
    from bearing_ros.recording.offline import recorded_inputs
    from rosbags.typesys import Stores, get_typestore

    messages = bearing_messages('/rig', DRIVE_END, position=True)
    path = write_ours(tmp_path / 'position.mcap', messages + [m for m in truth_messages() if 'speed' not in m[0]])
    rec = open_recording(path)
    (b,) = rec.bearings()
    assert (b.namespace, b.position_topic, b.force_topic) == ('/rig', '/rig/rotor/position', None)
    inputs, ns = recorded_inputs(rec)
    sent = [m for m in messages if m[1] == T.POINT_STAMPED]
    store = get_typestore(Stores.ROS2_JAZZY)
    first = store.deserialize_cdr(sent[10][4], T.POINT_STAMPED)            # our encoder, read by rosbags
    assert len(inputs.position_t) == len(sent) == len(inputs.speed_t) and len(inputs.force_t) == 0
    assert inputs.px[10] == first.point.x and inputs.py[10] == first.point.y
    assert inputs.position_stamp[10] == first.header.stamp.sec * 10**9 + first.header.stamp.nanosec
    # re-simulated from the positions (the node's contact_source 'position'), as a recording without settings
    summary = replay_offline(path, tmp_path / 'out', plot_png=False)
    assert summary['namespace'] == '/rig' and summary['messages_replayed'] == len(messages)
    assert summary['inputs_rejected'] == 0


# --- the same inputs from every writer ------------------------------------------------------------------------------
def _mcap_lib(path: Path, messages, **options) -> Path:
    """``messages`` through the mcap library's writer (ros2 profile, ros2msg schemas) with ``options``."""
    from mcap.writer import Writer
    with open(path, 'wb') as f:
        w = Writer(f, **options)
        w.start(profile='ros2', library='mcap-python')
        channels, schemas = {}, {}
        for topic, type_name, log, pub, data in messages:
            if topic not in channels:
                if type_name not in schemas:
                    d = msgdefs.definition(type_name)
                    schemas[type_name] = w.register_schema(type_name, 'ros2msg', d.text.encode())
                channels[topic] = w.register_channel(topic, 'cdr', schemas[type_name])
            w.add_message(channels[topic], log, data, pub)
        w.finish()
    return path


def _rosbags(path: Path, messages, storage: str) -> Path:
    """``messages`` through rosbags' rosbag2 writer (a bag directory, MCAP or sqlite3 storage)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        for topic, type_name, log, _, data in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, type_name, typestore=store)
            w.write(conns[topic], log, data)
    return path


def _writers():
    from mcap.writer import CompressionType, IndexType
    chunked = dict(chunk_size=1 << 13)
    return {
        'mcap-zstd': lambda p, m: _mcap_lib(p, m, compression=CompressionType.ZSTD, **chunked),
        'mcap-lz4': lambda p, m: _mcap_lib(p, m, compression=CompressionType.LZ4, **chunked),
        'mcap-uncompressed': lambda p, m: _mcap_lib(p, m, compression=CompressionType.NONE, **chunked),
        'mcap-unchunked': lambda p, m: _mcap_lib(p, m, use_chunking=False),
        'mcap-no-indexes': lambda p, m: _mcap_lib(p, m, index_types=IndexType.NONE, **chunked),
        'mcap-chunk-indexes-only': lambda p, m: _mcap_lib(p, m, index_types=IndexType.CHUNK, **chunked),
        'mcap-no-summary-offsets-no-statistics': lambda p, m: _mcap_lib(
            p, m, use_summary_offsets=False, use_statistics=False, **chunked),
        'mcap-bare': lambda p, m: _mcap_lib(p, m, index_types=IndexType.NONE, use_summary_offsets=False,
                                            use_statistics=False, repeat_channels=False, repeat_schemas=False,
                                            **chunked),
        'bearing_ros': lambda p, m: write_ours(p, m),
    }


def _validate(path: Path, count: int) -> None:
    """The mcap library reads every message back with its CRCs checked (a bag directory: rosbags)."""
    if path.is_dir():
        from rosbags.rosbag2 import Reader
        with Reader(path) as reader:
            assert sum(1 for _ in reader.messages()) == count == reader.message_count
        return
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    with open(path, 'rb') as f:
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) == count
    with open(path, 'rb') as f:
        assert sum(1 for r in StreamReader(f, validate_crcs=True).records if type(r).__name__ == 'Message') == count


def _complete_inputs(cut: Path) -> int:
    """Input messages of a cut file that the mcap library's stream reader reads before it fails."""
    from mcap.stream_reader import StreamReader
    channels, n = {}, 0
    with open(cut, 'rb') as f:
        try:
            for r in StreamReader(f, validate_crcs=True).records:
                kind = type(r).__name__
                if kind == 'Channel':
                    channels[r.id] = r.topic
                elif kind == 'Message' and channels.get(r.channel_id, '').endswith(('contact_force', 'rotor/speed')):
                    n += 1
        except Exception:  # noqa: BLE001 - the cut: what came before it is what was complete
            pass
    return n


def test_the_same_inputs_from_every_writer_give_equal_summaries(tmp_path, model_maps):
    messages = sorted(bearing_messages('/rig', DRIVE_END), key=lambda m: m[2])
    files = {name: write(tmp_path / f'{name}.mcap', messages) for name, write in _writers().items()}
    files['rosbags-mcap'] = _rosbags(tmp_path / 'rosbags_mcap', messages, 'mcap')
    files['rosbags-sqlite3'] = _rosbags(tmp_path / 'rosbags_sqlite3', messages, 'sqlite3')
    for path in files.values():
        if not path.is_dir() or (path / 'metadata.yaml').read_text().count('mcap'):
            _validate(path, len(messages))
    assert open_recording(files['rosbags-sqlite3']).storage == 'sqlite3'
    summaries = {name: replay_offline(path, tmp_path / f'out_{name}', plot_png=False, amap=model_maps['A'])
                 for name, path in files.items()}
    reference = model_fields(summaries['bearing_ros'])
    assert reference['messages_replayed'] == len(messages) and not reference['truncated']
    for name, summary in summaries.items():
        assert model_fields(summary) == reference, name
        _validate(Path(summary['output_mcap']), summary['output_messages'])       # the outputs, CRCs checked
    # one .db3 file on its own, and the sqlite3 bag through the CLI (and the fleet's discovery: test_fleet)
    db3 = next(files['rosbags-sqlite3'].glob('*.db3'))
    assert model_fields(replay_offline(db3, tmp_path / 'db3', plot_png=False)) == reference
    proc = replay_cli('--offline', files['rosbags-sqlite3'], '--out', tmp_path / 'cli_sqlite', '--no-plot')
    assert proc.returncode == 0, proc.stderr
    assert model_fields(json.loads((tmp_path / 'cli_sqlite' / 'summary.json').read_text())) == reference


def test_a_file_of_every_writer_cut_in_the_middle_replays_what_was_complete(tmp_path, model_maps):
    messages = sorted(bearing_messages('/rig', DRIVE_END), key=lambda m: m[2])
    for name, write in _writers().items():
        whole = write(tmp_path / f'{name}.mcap', messages)
        data = whole.read_bytes()
        cut = tmp_path / f'{name}_cut.mcap'
        cut.write_bytes(data[:len(data) // 2])
        expected = _complete_inputs(cut)
        assert 0 < expected < len(messages), name
        lines = []
        summary = replay_offline(cut, tmp_path / f'out_{name}', plot_png=False, amap=model_maps['A'],
                                 log=lines.append)
        assert summary['truncated'] is True and summary['messages_replayed'] == expected, name
        assert len(lines) == 1 and 'is truncated' in lines[0] and f'{expected} of them inputs' in lines[0], name


@pytest.mark.ros
def test_the_live_replay_plays_the_chosen_bearing_or_all(machine, tmp_path, ros_context):
    """``bearing_replay REC --namespace NS`` publishes that bearing's inputs only; ``--namespace all`` every
    bearing's; the same from a sqlite3 bag (rosbags' writer)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import Float64
    from ros_helpers import wait_for

    both, _ = machine
    sqlite = _rosbags(tmp_path / 'machine_sqlite', sorted(
        bearing_messages('/drive_end', DRIVE_END) + bearing_messages('/non_drive_end', NON_DRIVE_END),
        key=lambda m: m[2]), 'sqlite3')
    node = rclpy.create_node('listener', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    got = {'/drive_end': 0, '/non_drive_end': 0}
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    for ns in got:
        node.create_subscription(Float64, f'{ns}/rotor/speed', lambda m, ns=ns: got.__setitem__(ns, got[ns] + 1), qos)
        # a subscriber on every input topic, so that the replay's --wait ends at discovery, not after 20 s
        node.create_subscription(WrenchStamped, f'{ns}/rotor/contact_force', lambda m: None, qos)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p))
    try:
        for source, choice, expected in ((both, '/non_drive_end', {'/non_drive_end'}),
                                         (sqlite, 'all', {'/drive_end', '/non_drive_end'})):
            for ns in got:
                got[ns] = 0
            proc = subprocess.Popen([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', str(source),
                                     '--namespace', choice, '--rate', '2', '--wait', '20'], env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    stdin=subprocess.DEVNULL)
            try:
                wait_for(lambda: proc.poll() is not None, 120.0, executor=executor, what='the replay to end')
            finally:
                if proc.poll() is None:
                    proc.kill()
            err = proc.stderr.read()
            assert proc.returncode == 0, err
            sent = len(expected) * 750 * 2
            assert f'published {sent} messages' in err
            wait_for(lambda: all(got[ns] > 0 for ns in expected), 10.0, executor=executor, what='speeds received')
            assert {ns for ns, n in got.items() if n} == expected, got
    finally:
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
