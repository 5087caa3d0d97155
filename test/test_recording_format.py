"""The recorder's MCAP files, checked with independent readers: rosbags (rosbag2's format, its own MCAP reader and
CDR deserialiser) and mcap (the reference reader, CRCs checked). No DDS here: the writer is fed directly."""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from bearing_ros.recording import cdr, msgdefs, qos, topics as T
from bearing_ros.recording.mcap_reader import RecordingError, open_recording
from bearing_ros.recording.mcap_writer import McapWriter

from ros_helpers import wait_for

NS = '/touchdown'
TYPES = {T.resolve(NS, k): v for k, v in T.ALL.items()}


def _write_sample(path, n=300, flush_period_s=0.5, background=True):
    """A recording of every node topic: n samples of each input and output, 3 diagnostics."""
    w = McapWriter(path, flush_period_s=flush_period_s, background=background,
                   metadata={'bearing_ros': {'node': f'{NS}/bearing_node'}})
    handles = {name: w.add_topic(name, t, [qos.profile(reliability='best_effort' if 'rotor' in name else
                                                       'reliable')]) for name, t in TYPES.items()}
    t0 = 1_797_000_000_000_000_000
    for k in range(n):
        t = t0 + k * 1_000_000
        force = cdr.wrench_stamped(t - 5000, 100.0 * k, -50.0, frame_id='rotor')
        w.write(handles[T.resolve(NS, T.CONTACT_FORCE)], force, t, t - 5000)
        w.write(handles[T.resolve(NS, T.ROTOR_SPEED)], cdr.float64(3000.0 - k), t + 10)
        w.write(handles[T.resolve(NS, T.STATE)], cdr.joint_state(t + 20, T.JOINT_NAMES, [0.1, 0.2], [k, k * 0.4],
                                                                 [1.5, 0.0]), t + 20, t + 20)
        for rel in (T.RACE_SPEED, T.HEAT_RATE, T.CONTACT_HEAT_RATE):
            w.write(handles[T.resolve(NS, rel)], cdr.float64(float(k)), t + 30)
        w.write(handles[T.resolve(NS, T.WHIRL_RISK)], cdr.bool_(k % 2 == 1), t + 40)
        for rel in T.TEMPERATURES:
            w.write(handles[T.resolve(NS, rel)], cdr.temperature(t + 50, 20.0 + k * 0.1), t + 50, t + 50)
        w.write(handles[T.resolve(NS, T.INTERNAL_CLEARANCE)], cdr.float64(20e-6 - k * 1e-9), t + 50)
        w.write(handles[T.resolve(NS, T.WHIRL_DETECTED)], cdr.bool_(k % 3 == 0), t + 50)
        w.write(handles[T.resolve(NS, T.MODEL_VALID)], cdr.bool_(k < 200), t + 55)
        w.write(handles[T.resolve(NS, T.TOUCHDOWN_EVENTS)], cdr.diagnostic_status(
            0, f'touchdown {k + 1}', 'm', 'A', [('event_id', str(k + 1))]), t + 60, t + 60)
    for k in range(3):
        t = t0 + k * 100_000_000
        w.write(handles[T.DIAGNOSTICS], cdr.diagnostic_array(t, [(1, 'bearing_node: auxiliary bearing', 'm',
                                                                  'A', [('race_speed', str(k))])]), t + 50, t)
    return w


@pytest.fixture(scope='module')
def sample(tmp_path_factory):
    path = tmp_path_factory.mktemp('rec') / 'bearing_20261213-171500.mcap'
    w = _write_sample(path)
    assert w.close() is None
    return path


def test_rosbags_reads_every_topic_type_and_count(sample):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(sample) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == set(TYPES)
        for name, c in conns.items():
            assert c.msgtype == TYPES[name]
            assert c.msgcount == (3 if name == T.DIAGNOSTICS else 300)
            assert c.ext.serialization_format == 'cdr'
            (q,) = c.ext.offered_qos_profiles
            assert q.reliability.name == ('BEST_EFFORT' if 'rotor' in name else 'RELIABLE')
            assert q.deadline.sec == 9223372036 and q.deadline.nsec == 854775807
        assert reader.message_count == 300 * 15 + 3
        seen = {}
        for c, timestamp, raw in reader.messages():
            msg = store.deserialize_cdr(raw, c.msgtype)
            seen.setdefault(c.topic, []).append((timestamp, msg))
    force = seen[T.resolve(NS, T.CONTACT_FORCE)]
    assert [m.wrench.force.x for _, m in force[:3]] == [0.0, 100.0, 200.0]
    assert force[0][1].header.frame_id == 'rotor'
    js = seen[T.resolve(NS, T.STATE)][7][1]
    assert list(js.name) == list(T.JOINT_NAMES) and list(js.velocity) == [7.0, 2.8000000000000003]
    diag = seen[T.DIAGNOSTICS][2][1]
    assert diag.status[0].values[0].key == 'race_speed' and diag.status[0].values[0].value == '2'
    assert [m.data for _, m in seen[T.resolve(NS, T.WHIRL_RISK)][:4]] == [False, True, False, True]


def test_rosbags_parses_the_schemas_it_finds(sample):
    """The schema texts alone (not rosbags' built-in types) define the messages: an empty type store learns them."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    with Reader(sample) as reader:
        for c in reader.connections:
            assert c.msgdef.format.name == 'MSG'
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        for c, _, raw in reader.messages():
            store.deserialize_cdr(raw, c.msgtype)
    assert 'geometry_msgs/msg/Wrench' in store.fielddefs


def test_mcap_reader_sees_the_rosbag2_layout(sample):
    from mcap.reader import make_reader

    with open(sample, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == 'ros2'
        stats = summary.statistics
        assert stats.message_count == 300 * 15 + 3 and stats.channel_count == len(TYPES) == 16
        assert stats.chunk_count >= 1
        assert {s.name for s in summary.schemas.values()} == set(TYPES.values())
        for s in summary.schemas.values():
            assert s.encoding == 'ros2msg'
            assert s.data.decode() == msgdefs.full_text(s.name)
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert ch.metadata['topic_type_hash'] == msgdefs.type_hash(TYPES[ch.topic])
            assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', ch.metadata['topic_type_hash'])
            profiles = yaml.safe_load(ch.metadata['offered_qos_profiles'])
            assert profiles[0]['history'] == 'unknown' and profiles[0]['durability'] == 'volatile'
            assert set(profiles[0]) == {'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                                        'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}
        for idx in summary.chunk_indexes:
            assert idx.compression == 'zstd'
        n = 0
        for schema, channel, message in reader.iter_messages():   # decompresses and checks every chunk's CRC
            if channel.topic.endswith(T.CONTACT_FORCE):
                assert message.publish_time == cdr.read_header_stamp(message.data) == message.log_time - 5000
            elif not TYPES[channel.topic].startswith(('sensor_msgs', 'diagnostic_msgs')):
                assert message.publish_time == message.log_time
            n += 1
        assert n == 300 * 15 + 3
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert set(meta) == {'bearing_ros', 'rosbag2'}
    assert meta['rosbag2']['ROS_DISTRO'] == 'jazzy'
    bag = yaml.safe_load(meta['rosbag2']['serialized_metadata'])
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap' and bag['ros_distro'] == 'jazzy'
    assert bag['message_count'] == 300 * 15 + 3
    assert bag['relative_file_paths'] == [sample.name]
    counts = {t['topic_metadata']['name']: t['message_count'] for t in bag['topics_with_message_count']}
    assert counts[T.resolve(NS, T.CONTACT_FORCE)] == 300 and counts[T.DIAGNOSTICS] == 3
    tm = bag['topics_with_message_count'][0]['topic_metadata']
    assert tm['serialization_format'] == 'cdr' and tm['type_description_hash'].startswith('RIHS01_')
    assert tm['offered_qos_profiles'][0]['reliability'] in ('reliable', 'best_effort')


def test_schema_text_is_rosbag2s_concatenation():
    text = msgdefs.full_text('geometry_msgs/msg/WrenchStamped')
    sep = '\n' + '=' * 80 + '\n'
    parts = text.split(sep)
    assert [p.splitlines()[0] for p in parts[1:]] == ['MSG: geometry_msgs/Wrench', 'MSG: geometry_msgs/Vector3',
                                                      'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert parts[0] == msgdefs.msg_text('geometry_msgs/msg/WrenchStamped')
    assert 'MSG: diagnostic_msgs/KeyValue' in msgdefs.full_text('diagnostic_msgs/msg/DiagnosticArray')
    assert msgdefs.full_text('std_msgs/msg/Float64') == msgdefs.msg_text('std_msgs/msg/Float64')


@pytest.mark.ros
def test_type_hashes_are_the_graphs(ros_context):
    """The hash read from share/<pkg>/msg/<Type>.json is the one rmw reports for a publisher of the type."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64

    node = rclpy.create_node('hashes', context=ros_context)
    try:
        for k, (msg_type, name) in enumerate(((WrenchStamped, T.WRENCH_STAMPED), (Float64, T.FLOAT64), (Bool, T.BOOL),
                                              (JointState, T.JOINT_STATE), (DiagnosticArray, T.DIAGNOSTIC_ARRAY))):
            node.create_publisher(msg_type, f'/hash_{k}', 10)
            (info,) = node.get_publishers_info_by_topic(f'/hash_{k}')
            assert msgdefs.type_hash(name) == str(info.topic_type_hash) and info.topic_type == name
    finally:
        node.destroy_node()


def test_cdr_encoders_match_rclpy():
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64

    w = deserialize_message(cdr.wrench_stamped(5_000_000_007, 1.5, -2.5, 3.0, frame_id='abc'), WrenchStamped)
    assert (w.header.stamp.sec, w.header.stamp.nanosec, w.header.frame_id) == (5, 7, 'abc')
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == (1.5, -2.5, 3.0)
    js = deserialize_message(cdr.joint_state(1, T.JOINT_NAMES, [0.5, 1.0], [2.0, 3.0], [4.0, 0.0]), JointState)
    assert list(js.name) == list(T.JOINT_NAMES) and list(js.velocity) == [2.0, 3.0] and list(js.effort) == [4.0, 0.0]
    assert deserialize_message(cdr.float64(2.25), Float64).data == 2.25
    assert deserialize_message(cdr.bool_(True), Bool).data is True
    d = deserialize_message(cdr.diagnostic_array(3, [(2, 'n', 'msg', 'hw', [('k', 'v'), ('kk', 'vvv')])]),
                            DiagnosticArray)
    assert d.status[0].level == b'\x02' and d.status[0].values[1].value == 'vvv'
    # same sizes as rclpy (the bytes differ only in padding, which rmw_fastrtps leaves uninitialised)
    ref = JointState(name=list(T.JOINT_NAMES), position=[0.5, 1.0], velocity=[2.0, 3.0], effort=[4.0, 0.0])
    assert len(serialize_message(ref)) == len(cdr.joint_state(0, T.JOINT_NAMES, [0.5, 1.0], [2.0, 3.0], [4.0, 0.0]))
    assert len(serialize_message(Bool(data=True))) == len(cdr.bool_(True))
    ref_w = WrenchStamped()
    ref_w.header.frame_id = 'abc'
    assert len(serialize_message(ref_w)) == len(cdr.wrench_stamped(0, 0.0, 0.0, frame_id='abc'))
    st, fx, fy = cdr.read_wrench_stamped(serialize_message(w))
    assert (st, fx, fy) == (5_000_000_007, 1.5, -2.5)


def test_qos_yaml_is_yaml_cpp_block_style():
    text = qos.qos_yaml([qos.profile(), qos.profile(history='keep_last', depth=10, reliability='best_effort',
                                                    deadline=(0, 0))])
    assert text.startswith('- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: volatile\n'
                           '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n')
    assert '\n- history: keep_last\n  depth: 10\n' in text and not text.endswith('\n')
    back = qos.parse_qos_yaml(text)
    assert back[1]['deadline'] == (0, 0) and back[0]['liveliness'] == 'automatic'
    assert qos.qos_yaml([]) == '[]'
    from rosbags.rosbag2.metadata import parse_qos
    parsed = parse_qos(text)
    assert parsed[1].depth == 10 and parsed[1].reliability.name == 'BEST_EFFORT'


def test_own_reader_reads_it_all(sample):
    rec = open_recording(sample)
    assert not rec.truncated and rec.message_count == 300 * 15 + 3
    assert {n: t.type_name for n, t in rec.topics.items()} == TYPES
    stamps, fx, fy = rec.messages(T.resolve(NS, T.CONTACT_FORCE)).wrench_force()
    assert fx[:3].tolist() == [0.0, 100.0, 200.0] and np.all(fy == -50.0)
    assert rec.messages(T.resolve(NS, T.ROTOR_SPEED)).float64()[-1] == 3000.0 - 299
    assert rec.messages(T.resolve(NS, T.WHIRL_RISK)).bool_()[:2].tolist() == [False, True]
    assert rec.metadata['bearing_ros']['node'] == '/touchdown/bearing_node'


def test_truncated_file_recovers_every_complete_chunk(tmp_path):
    """A file cut anywhere (the recorder killed) is read up to its last complete chunk, never an exception."""
    path = tmp_path / 'full.mcap'
    w = _write_sample(path, n=2000, background=False)
    w.chunk_size = 1 << 14                  # many small chunks
    for _ in range(3):
        w.flush()
    assert w.close() is None
    data = path.read_bytes()
    full = open_recording(path).message_count
    cut_path = tmp_path / 'cut.mcap'
    previous = -1
    for cut in sorted({9, 40, 200, 5000, len(data) // 3, len(data) // 2, len(data) - 100, len(data) - 1}):
        cut_path.write_bytes(data[:cut])
        rec = open_recording(cut_path)
        assert rec.truncated
        assert previous <= rec.message_count <= full
        previous = rec.message_count
    assert previous == full                  # only the summary was lost


def test_writer_flushes_while_running(tmp_path):
    """Within about flush_period_s of a write the messages are in the file (what SIGKILL cannot take back)."""
    path = tmp_path / 'live.mcap'
    w = McapWriter(path, flush_period_s=0.2)
    topic = w.add_topic('/rotor/speed', T.FLOAT64)
    for k in range(50):
        w.write(topic, cdr.float64(float(k)), 1_000 + k)
    wait_for(lambda: open_recording(path).message_count == 50, 3.0, what='the first flush')
    assert open_recording(path).truncated
    w.queue_metadata('bearing_ros_parameters', {'changes': '{"bearing": "C"}'})    # written by the flusher
    wait_for(lambda: 'bearing_ros_parameters' in open_recording(path).metadata, 3.0, what='the queued metadata')
    w.close()
    rec = open_recording(path)
    assert not rec.truncated and rec.metadata['bearing_ros_parameters']['changes'] == '{"bearing": "C"}'


def test_write_failure_is_reported_not_raised(tmp_path):
    errors = []
    w = McapWriter('/dev/full', exclusive=False, flush_period_s=0.05, on_error=errors.append)
    topic = w.add_topic('/rotor/speed', T.FLOAT64)
    for k in range(20000):                  # enough to spill past any buffering into the device
        w.write(topic, cdr.float64(1.0), k)
    wait_for(lambda: w.error is not None, 5.0, what='the write error')
    assert 'No space left on device' in w.error and errors == [w.error]
    assert w.write(topic, cdr.float64(1.0), 1) is False and w.dropped >= 1
    assert w.close() == w.error


def test_unusable_log_dir_and_deleted_file_are_reported(tmp_path):
    blocker = tmp_path / 'not_a_dir'
    blocker.write_text('x')
    w = McapWriter(blocker / 'runs' / 'x.mcap')
    assert w.error and 'cannot write' in w.error
    assert w.write(w.add_topic('/a', T.FLOAT64), cdr.float64(1.0), 1) is False
    w.close()

    path = tmp_path / 'gone' / 'x.mcap'
    w = McapWriter(path, flush_period_s=0.05)
    topic = w.add_topic('/a', T.FLOAT64)
    os.remove(path)
    os.rmdir(path.parent)
    w.write(topic, cdr.float64(1.0), 1)
    wait_for(lambda: w.error is not None, 3.0, what='the deleted-file error')
    assert 'deleted' in w.error
    w.close()


def test_bad_files_are_recording_errors(tmp_path):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    text = tmp_path / 'text.mcap'
    text.write_text('this is not a recording\n' * 10)
    nothing = tmp_path / 'no_bag'
    nothing.mkdir()
    for path, words in ((empty, 'is empty'), (text, 'not an MCAP file'), (tmp_path / 'missing.mcap', 'does not exist'),
                        (nothing, 'not a rosbag2 bag')):
        with pytest.raises(RecordingError, match=words):
            open_recording(path)


def test_message_index_lets_the_reader_skip_other_topics(sample):
    rec = open_recording(sample, topic_suffixes=[T.ROTOR_SPEED])
    assert rec.message_count == 300 and len(rec.messages(T.resolve(NS, T.ROTOR_SPEED))) == 300
    assert rec.topics[T.resolve(NS, T.STATE)].message_count == 0      # known from the channel, not read


def test_disk_full_during_a_run_is_reported_not_raised(tmp_path):
    """A file-size limit stands in for a full disk: writes start failing mid-run (EFBIG, as ENOSPC would)."""
    import subprocess
    import sys
    import textwrap
    script = textwrap.dedent(f'''
        import resource, signal, time
        from bearing_ros.recording.mcap_writer import McapWriter
        from bearing_ros.recording import cdr
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
        errors = []
        w = McapWriter({str(tmp_path / "full.mcap")!r}, flush_period_s=0.05, compression='', on_error=errors.append)
        t = w.add_topic('/rotor/speed', 'std_msgs/msg/Float64')
        deadline = time.monotonic() + 20
        k = 0
        while w.error is None and time.monotonic() < deadline:
            w.write(t, cdr.float64(float(k)), k)
            k += 1
            if k % 1000 == 0:
                time.sleep(0.01)
        assert w.error is not None, 'no error reported'
        assert w.write(t, cdr.float64(1.0), 1) is False
        assert w.close() == w.error and errors == [w.error]
        print(w.error)
    ''')
    repo = str(Path(__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([repo, os.environ.get('PYTHONPATH', '')]))
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert 'File too large' in out.stdout


def _batch_file(path, compress_workers, chunk_size=1 << 16):
    """Two topics written in batches (as bearing_replay --offline does), a chunk every 64 KiB."""
    w = McapWriter(path, exclusive=False, background=False, chunk_size=chunk_size, compress_workers=compress_workers,
                   metadata={'bearing_ros': {'node': '(offline)'}})
    speed = w.add_topic(T.resolve(NS, T.RACE_SPEED), T.FLOAT64, [qos.profile()])
    risk = w.add_topic(T.resolve(NS, T.WHIRL_RISK), T.BOOL, [qos.profile()])
    t = 1_797_000_000_000_000_000 + np.arange(20_000, dtype=np.int64) * 1_000_000
    block = np.empty((len(t), 12), np.uint8)
    block[:, :4] = np.frombuffer(cdr.LE, np.uint8)
    block[:, 4:] = np.arange(len(t), dtype='<f8').view(np.uint8).reshape(-1, 8)
    w.write_batch(speed, t, None, block)
    w.add_metadata('between', {'k': 'v'})
    w.write_batch(risk, t, None, np.tile(np.frombuffer(cdr.bool_(True), np.uint8), (len(t), 1)))
    w.write(speed, cdr.float64(-1.0), int(t[-1]) + 1)
    assert w.close() is None
    return w, t


def test_batches_are_cut_into_chunks_and_compressed_in_workers_to_the_same_file(tmp_path):
    """write_batch fills chunks up to chunk_size; compress_workers changes where zstd runs, not one byte."""
    from mcap.reader import make_reader

    (tmp_path / 'serial').mkdir()
    (tmp_path / 'workers').mkdir()
    w0, t = _batch_file(tmp_path / 'serial' / 'f.mcap', 0)             # the same name: it is in the metadata
    w2, _ = _batch_file(tmp_path / 'workers' / 'f.mcap', 2)
    data = (tmp_path / 'serial' / 'f.mcap').read_bytes()
    assert data == (tmp_path / 'workers' / 'f.mcap').read_bytes()
    assert w0.chunks_written == w2.chunks_written >= 10
    with open(tmp_path / 'workers' / 'f.mcap', 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert len(summary.chunk_indexes) == w2.chunks_written
        assert all(c.uncompressed_size <= (1 << 16) + 64 for c in summary.chunk_indexes)
        got = {}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            got.setdefault(channel.topic, []).append(message.log_time)
    assert got[T.resolve(NS, T.WHIRL_RISK)] == t.tolist()
    assert got[T.resolve(NS, T.RACE_SPEED)] == t.tolist() + [int(t[-1]) + 1]
    with pytest.raises(ValueError, match='compress_workers'):
        McapWriter(tmp_path / 'x.mcap', compress_workers=2)          # only without the background flusher


def test_reader_decompressing_ahead_reads_what_a_serial_reader_reads(tmp_path, monkeypatch):
    from bearing_ros.recording import mcap_reader

    _batch_file(tmp_path / 'f.mcap', 0, chunk_size=1 << 14)
    ahead = open_recording(tmp_path / 'f.mcap')
    monkeypatch.setattr(mcap_reader, 'DECOMPRESS_WORKERS', 0)
    serial = open_recording(tmp_path / 'f.mcap')
    assert ahead.metadata == serial.metadata and set(ahead.topics) == set(serial.topics)
    for name in serial.topics:
        a, b = ahead.messages(name), serial.messages(name)
        assert np.array_equal(a.log_ns, b.log_ns) and a.payloads() == b.payloads()
    speed = ahead.messages(T.resolve(NS, T.RACE_SPEED)).float64()
    assert np.array_equal(speed, np.r_[np.arange(20_000.0), -1.0])


def test_the_templates_pack_what_rclpy_reads_back():
    """The node publishes bearing/state and the temperatures as CDR bytes packed from cdr.STATE_TEMPLATE and
    cdr.TEMPERATURE_TEMPLATE (the offline writer fills the same offsets with numpy): rclpy reads every field
    back, the bytes are those of the general encoders, the sizes rclpy's."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState, Temperature

    data = cdr.STATE_TEMPLATE.pack(12_000_000_345, (0.5, 1.25), (300.0, 120.0), (-2.5, 0.0))
    assert data == cdr.joint_state(12_000_000_345, T.JOINT_NAMES, [0.5, 1.25], [300.0, 120.0], [-2.5, 0.0])
    js = deserialize_message(data, JointState)
    assert (js.header.stamp.sec, js.header.stamp.nanosec) == (12, 345) and list(js.name) == list(T.JOINT_NAMES)
    assert (list(js.position), list(js.velocity), list(js.effort)) == ([0.5, 1.25], [300.0, 120.0], [-2.5, 0.0])
    data = cdr.TEMPERATURE_TEMPLATE.pack(7_000_000_001, 81.5)
    assert data == cdr.temperature(7_000_000_001, 81.5)
    t = deserialize_message(data, Temperature)
    assert (t.header.stamp.sec, t.header.stamp.nanosec, t.temperature, t.variance) == (7, 1, 81.5, 0.0)
    assert len(serialize_message(Temperature(temperature=81.5))) == len(data)
