"""Recording a run of bearing_node over real DDS topics, then reading the file with rosbags and mcap.

The node runs in-process on its own executor thread, a driver node on the test's thread publishes a short
touchdown on its inputs; waits are conditions with deadlines. ``recorded_node`` gives a BearingNode that records:
the node itself once it has its NodeRecorder wired in, else the same wiring done from outside (what the node's
integration does: publishers wrapped, input callbacks tapped, the recorder closed in destroy_node).
"""
from __future__ import annotations

import math
import re
import threading
import time

import numpy as np
import pytest

from ros_helpers import wait_for

pytestmark = pytest.mark.ros

R_BORE, ROTOR_RADIUS = 0.035, 0.03425


def make_recorded_node(context, bearing='A', namespace=None, **parameters):
    from rclpy.parameter import Parameter
    from bearing_ros.nodes.bearing_node import BearingNode
    overrides = [Parameter('bearing', value=bearing)] + [Parameter(k, value=v) for k, v in parameters.items()]
    where = {'namespace': namespace} if namespace else {}
    node = BearingNode(context=context, parameter_overrides=overrides, **where)
    if parameters.get('use_sim_time'):
        node.set_parameters([Parameter('use_sim_time', value=True)])     # rclpy reads it at init; make sure
    return node


@pytest.fixture
def recorded_node(ros_context, bearing_maps):
    """A factory: called with (bearing='A', **parameters), it returns a node spinning on its own thread; destroyed
    (file closed) after."""
    from rclpy.executors import SingleThreadedExecutor
    started = []

    def start(bearing='A', namespace=None, **parameters):
        bearing_maps[bearing]
        node = make_recorded_node(ros_context, bearing, namespace, **parameters)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        started.append([node, executor, thread, False])
        return node

    def stop(node):
        for entry in started:
            if entry[0] is node and not entry[3]:
                entry[1].shutdown(timeout_sec=5.0)
                entry[2].join(timeout=5.0)
                node.destroy_node()
                entry[3] = True

    start.stop = stop
    yield start
    for node, *_ in list(started):
        stop(node)


class Driver:
    """Publishes the touchdown on the inputs (reliable, like a typical driver) and counts the node's outputs."""

    def __init__(self, context, ns='', rate=200.0):
        import rclpy
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64
        from bearing_ros.recording.scenario import Touchdown

        self.node = rclpy.create_node('driver', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.pub_force = self.node.create_publisher(WrenchStamped, f'{ns}/rotor/contact_force', 100)
        self.pub_speed = self.node.create_publisher(Float64, f'{ns}/rotor/speed', 100)
        self.race_speed = []
        self.node.create_subscription(Float64, f'{ns}/bearing/race_speed',
                                      lambda m: self.race_speed.append(m.data), 1000)
        self.WrenchStamped, self.Float64 = WrenchStamped, Float64
        self.scenario = Touchdown(duration=1.2, drop_at=0.2, contact_s=0.6)
        self.rate = rate
        self.sent = 0
        self.sent_stamps = []
        self.zero_stamps = False
        self.t0 = None
        self.done = False
        self.running = False
        self.timer = self.node.create_timer(1.0 / rate, self._feed)

    def start(self):
        self.t0 = time.monotonic()
        self.running = True

    def _feed(self):
        if not self.running or self.done:
            return
        t = time.monotonic() - self.t0
        if t > self.scenario.duration:
            self.done = True
            return
        fx, fy = self.scenario.force_xy(np.array([t]))
        rotor = 3000.0 * R_BORE / ROTOR_RADIUS
        msg = self.WrenchStamped()
        now = self.node.get_clock().now()
        if not self.zero_stamps:
            msg.header.stamp = now.to_msg()
        msg.wrench.force.x, msg.wrench.force.y = float(fx[0]), float(fy[0])
        self.pub_force.publish(msg)
        self.pub_speed.publish(self.Float64(data=rotor))
        self.sent += 1
        self.sent_stamps.append(now.nanoseconds)

    def run(self, timeout=30.0):
        self.start()
        wait_for(lambda: self.done, timeout, executor=self.executor, what='the touchdown to be published')

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()


def _inputs_connected(driver, node):
    return driver.pub_force.get_subscription_count() and driver.pub_speed.get_subscription_count() and \
        driver.node.count_publishers(node.resolve_topic_name('bearing/race_speed'))


def test_record_a_run_and_read_it_with_rosbags_and_mcap(ros_context, recorded_node, tmp_path):
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from bearing_ros.recording import msgdefs, topics as T

    log_dir = tmp_path / 'runs'
    node = recorded_node('A', log_dir=str(log_dir) + '/', input_timeout=5.0)
    rec = node._recorder
    # a rosbag2 bag directory: <log_dir>/bearing_<stamp>/bearing_<stamp>_0.mcap, metadata.yaml at close
    assert rec.path is not None and rec.path.parent.parent == log_dir
    assert re.fullmatch(r'bearing_\d{8}-\d{6}(-\d+)?', rec.path.parent.name)
    assert rec.path.name == rec.path.parent.name + '_0.mcap'
    driver = Driver(ros_context)
    try:
        wait_for(lambda: _inputs_connected(driver, node), 20.0, executor=driver.executor, what='discovery')
        driver.run()
        wait_for(lambda: node.monitor.get('inputs_received') >= 2 * driver.sent, 10.0, executor=driver.executor,
                 what='the node to take every input')
        graph_hashes = {i.topic_type: str(i.topic_type_hash) for name in
                        ('/rotor/contact_force', '/bearing/state', '/diagnostics')
                        for i in driver.node.get_publishers_info_by_topic(name)}
        values = rec.diagnostic_values()
        assert values['recording'] == 'on' and int(values['recorded_messages']) > 0
    finally:
        recorded_node.stop(node)
        driver.close()
    received = node.monitor.get('inputs_received')
    path = rec.path
    bag = path.parent
    assert rec.error is None and (bag / 'metadata.yaml').is_file()

    # --- rosbags: the independent rosbag2 reader (and CDR deserialiser) --------------------------------------
    store = get_typestore(Stores.EMPTY)
    with Reader(bag) as reader:                                        # the bag directory, through metadata.yaml
        conns = {c.topic: c for c in reader.connections}
        assert {name: c.msgtype for name, c in conns.items()} == {T.resolve('/', k): v for k, v in T.ALL.items()}
        for c in reader.connections:
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))     # the schema alone defines the type
            assert c.ext.serialization_format == 'cdr'
            assert c.ext.offered_qos_profiles, c.topic
        counts = {name: c.msgcount for name, c in conns.items()}
        assert counts['/rotor/contact_force'] + counts['/rotor/speed'] == received
        assert counts['/rotor/contact_force'] == counts['/rotor/speed'] == driver.sent
        n_out = counts['/bearing/race_speed']
        assert n_out > driver.sent // 2
        assert all(counts[f'/bearing/{k}'] == n_out for k in ('state', 'heat_rate', 'contact_heat_rate',
                                                              'whirl_risk'))
        assert counts['/diagnostics'] >= 1
        assert conns['/rotor/contact_force'].ext.offered_qos_profiles[0].reliability.name == 'RELIABLE'
        decoded = {}
        for c, timestamp, raw in reader.messages():
            decoded.setdefault(c.topic, []).append((timestamp, store.deserialize_cdr(raw, c.msgtype)))
    forces = [m.wrench.force for _, m in decoded['/rotor/contact_force']]
    assert max(math.hypot(f.x, f.y) for f in forces) > 3000.0
    assert decoded['/bearing/state'][-1][1].name == list(T.JOINT_NAMES)
    speeds = [m.data for _, m in decoded['/bearing/race_speed']]
    assert max(speeds) > 500.0 and all(math.isfinite(s) for s in speeds)
    diag = decoded['/diagnostics'][-1][1].status[0]
    assert diag.name == 'bearing_node: auxiliary bearing' and diag.hardware_id == 'A'

    # --- mcap: the reference reader (CRCs checked), channel metadata, the rosbag2 record ----------------------
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        assert summary.statistics.message_count == sum(counts.values())
        assert all(ci.compression == 'zstd' for ci in summary.chunk_indexes)
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            assert schema.encoding == 'ros2msg' and schema.data.decode() == msgdefs.full_text(schema.name)
            assert ch.metadata['topic_type_hash'] == msgdefs.type_hash(schema.name)
            if schema.name in graph_hashes:
                assert ch.metadata['topic_type_hash'] == graph_hashes[schema.name]
        stamps = []
        for schema, channel, message in reader.iter_messages(topics=['/rotor/contact_force']):
            stamps.append(int.from_bytes(message.data[4:8], 'little') * 1_000_000_000
                          + int.from_bytes(message.data[8:12], 'little'))            # header.stamp
            assert message.publish_time == message.log_time              # an input's publish time: its log time
        assert stamps == driver.sent_stamps
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        # rosbag2's metadata record at open (nothing written yet) and at close (everything)
        opened, closed = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    assert meta['rosbag2']['ROS_DISTRO'] == 'jazzy'
    import json
    import yaml
    at_close = yaml.safe_load(closed.metadata['serialized_metadata'])
    assert at_close['message_count'] == sum(counts.values()) and at_close['ros_distro'] == 'jazzy'
    assert yaml.safe_load(opened.metadata['serialized_metadata'])['message_count'] == 0
    assert yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information'] == at_close
    assert json.loads(meta['bearing_ros']['bearing'])['name'] == 'A'
    assert json.loads(meta['bearing_ros']['settings'])['step_rate'] == 5000.0


def test_an_unstamped_input_is_recorded_at_its_log_time(ros_context, recorded_node, tmp_path):
    """`ros2 topic pub` leaves header.stamp at 0: the recorded publish time (what PlotJuggler plots by) is the
    time the node took the input at, never 1970."""
    from mcap.reader import make_reader

    node = recorded_node('A', log_dir=str(tmp_path / 'runs'))
    driver = Driver(ros_context)
    driver.zero_stamps = True
    driver.scenario = type(driver.scenario)(duration=0.3, drop_at=0.05, contact_s=0.2)
    try:
        wait_for(lambda: _inputs_connected(driver, node), 20.0, executor=driver.executor, what='discovery')
        t_start = time.time_ns()
        driver.run()
        wait_for(lambda: node.monitor.get('inputs_received') >= 2 * driver.sent, 10.0, executor=driver.executor,
                 what='the node to take every input')
        t_end = time.time_ns()
    finally:
        recorded_node.stop(node)
        driver.close()
    with open(node._recorder.path, 'rb') as f:
        messages = [m for _s, _c, m in
                    make_reader(f, validate_crcs=True).iter_messages(topics=['/rotor/contact_force'])]
    assert len(messages) == driver.sent > 10
    assert all(m.data[4:12] == bytes(8) for m in messages)                  # header.stamp 0 as sent
    assert all(t_start <= m.publish_time == m.log_time <= t_end for m in messages)


def test_record_false_and_an_unusable_log_dir(ros_context, recorded_node, tmp_path):
    """record:=false writes nothing; a log_dir that cannot be made is reported and the node keeps monitoring."""
    from bearing_ros.nodes.recorder import NodeRecorder
    off = recorded_node('A', record=False, log_dir=str(tmp_path / 'off'))
    # no recording: no bag in log_dir (the bearing's life log is kept there all the same)
    assert off._recorder.path is None and not list((tmp_path / 'off').glob('bearing_*/'))
    assert off._recorder.diagnostic_values()['recording'] == 'off' and off._recorder.problems() == []
    recorded_node.stop(off)

    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    node = recorded_node('A', log_dir=str(blocker / 'runs'))
    rec: NodeRecorder = node._recorder
    assert rec.path is None and rec.problems() and 'recording failed' in rec.problems()[0]
    assert rec.diagnostic_values()['recording'] == 'failed'
    driver = Driver(ros_context)
    seen = []
    from diagnostic_msgs.msg import DiagnosticArray
    driver.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen.extend(m.status), 50)
    try:
        wait_for(lambda: _inputs_connected(driver, node), 20.0, executor=driver.executor, what='discovery')
        driver.scenario = type(driver.scenario)(duration=0.3, drop_at=0.05, contact_s=0.2)
        driver.run()
        wait_for(lambda: len(driver.race_speed) > 10, 10.0, executor=driver.executor, what='outputs')
        # the node turns the recorder's problem into a WARN
        wait_for(lambda: any('recording failed' in s.message and s.level == b'\x01' for s in seen), 10.0,
                 executor=driver.executor, what='the WARN in /diagnostics')
        values = {kv.key: kv.value for kv in seen[-1].values}
        assert values['recording'] == 'failed'
    finally:
        recorded_node.stop(node)
        driver.close()


def test_record_can_be_switched_at_run_time(ros_context, recorded_node, tmp_path):
    from rclpy.parameter import Parameter
    node = recorded_node('A', log_dir=str(tmp_path / 'a'))
    rec = node._recorder
    first = rec.path
    assert first is not None and first.exists()
    assert node.set_parameters([Parameter('record', value=False)])[0].successful
    assert rec.path == first and rec.diagnostic_values()['recording'] == 'off'
    from bearing_ros.recording.mcap_reader import open_recording
    assert not open_recording(first).truncated                     # closed properly
    assert node.set_parameters([Parameter('log_dir', value=str(tmp_path / 'b')),
                                Parameter('record', value=True)])[0].successful
    assert rec.path is not None and rec.path.parent.parent == tmp_path / 'b' and rec.recording
    assert node.set_parameters([Parameter('publish_rate', value=200.0)])[0].successful
    recorded_node.stop(node)
    second = open_recording(rec.path)
    assert not second.truncated
    import json
    change = second.metadata['bearing_ros_parameters']                  # run-time changes are noted
    assert json.loads(change['changes']) == {'publish_rate': 200.0}
    assert json.loads(change['settings'])['publish_rate'] == 200.0


def test_offline_replay_gives_the_live_nodes_touchdown_events(ros_context, recorded_node, tmp_path):
    """The touchdown of a recorded run, re-simulated offline from the recording: the same event (start and end
    in the recorded time, peak force, impulse, energies) as the live node committed to its life log."""
    from bearing_ros.events import LifeLog
    from bearing_ros.recording.offline import replay_offline

    log_dir = tmp_path / 'runs'
    node = recorded_node('A', log_dir=str(log_dir), input_timeout=5.0)
    driver = Driver(ros_context)
    try:
        wait_for(lambda: _inputs_connected(driver, node), 20.0, executor=driver.executor, what='discovery')
        driver.run()
        wait_for(lambda: node.monitor.get('touchdowns') >= 1, 10.0, executor=driver.executor,
                 what='the touchdown to end at the node')
    finally:
        recorded_node.stop(node)
        driver.close()
    with LifeLog(log_dir / 'bearing_events.sqlite', readonly=True) as log:
        live = log.events('A')
    result = replay_offline(node._recorder.path.parent, tmp_path / 'offline', plot_png=False)
    offline = result['events']
    assert len(live) == len(offline) == 1
    a, b = live[0], offline[0]
    assert (a.start_time_ns, a.end_time_ns) == (b['start_time_ns'], b['end_time_ns'])
    for key in ('peak_contact_force_n', 'impulse_n_s', 'heat_energy_j', 'contact_heat_energy_j', 'damage',
                'max_race_speed_rad_s', 'peak_temperature_inner_race_k'):
        assert getattr(a, key) == pytest.approx(b[key], rel=1e-9), key
    assert a.recording == str(node._recorder.path.parent)
