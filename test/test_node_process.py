"""bearing_node as a process, the way users run it: params files, start-up validation, Ctrl-C and SIGTERM.

Each test has its own ROS domain (``ros_domain``, inherited by the subprocess); waits are conditions with deadlines.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ros_helpers import wait_for

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]


def node_command(*ros_args: str) -> list[str]:
    cmd = [sys.executable, '-m', 'bearing_ros.nodes.bearing_node']
    return cmd + (['--ros-args', *ros_args] if ros_args else [])


def node_env() -> dict[str, str]:
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH', '')) if p)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def params_file_c(tmp_path) -> Path:
    """config/bearing_c.yaml when it exists, else an equivalent file written from preset C."""
    real = REPO / 'config' / 'bearing_c.yaml'
    if real.is_file():
        return real
    from bearing_ros.model.parameters import preset
    path = tmp_path / 'bearing_c.yaml'
    path.write_text(yaml.safe_dump({'bearing_node': {'ros__parameters': preset('C').to_mapping()}}))
    return path


@pytest.fixture
def diagnostics_listener(ros_context):
    """(latest-status getter, executor) on /diagnostics of the test's domain."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node('diag_listener', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    seen = []
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen.extend(m.status), 10)
    yield seen, executor
    executor.shutdown(timeout_sec=2.0)
    node.destroy_node()


@pytest.fixture
def run_node(bearing_maps):
    procs = []

    def start(*ros_args, bearing='A'):
        bearing_maps[bearing]
        proc = subprocess.Popen(node_command(*ros_args), env=node_env(), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)


def stop(proc, sig) -> tuple[int, str]:
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f'bearing_node did not exit on {sig!r}:\n{err}')
    return proc.returncode, err


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT], ids=['SIGTERM', 'SIGINT'])
def test_params_file_and_clean_shutdown(run_node, diagnostics_listener, tmp_path, sig):
    seen, executor = diagnostics_listener
    # publish_rate 1000 Hz: the signal is likely to land while a tick is publishing
    proc = run_node('--params-file', str(params_file_c(tmp_path)), '-p', 'publish_rate:=1000.0', bearing='C')
    status = wait_for(lambda: next((s for s in seen if s.name == 'bearing_node: auxiliary bearing'), None), 30.0,
                      executor, what='diagnostics of the node started with bearing_c.yaml')
    assert proc.poll() is None
    assert status.hardware_id == 'C'
    values = {kv.key: kv.value for kv in status.values}
    assert values['bearing'] == 'C'
    code, err = stop(proc, sig)
    assert code == 0, f'exit code {code} on {sig!r}:\n{err}'
    assert 'Traceback' not in err and 'Exception' not in err and 'FATAL' not in err, err


def test_no_params_file_runs_bearing_a(run_node, diagnostics_listener):
    seen, executor = diagnostics_listener
    proc = run_node()
    status = wait_for(lambda: next((s for s in seen if s.name == 'bearing_node: auxiliary bearing'), None), 30.0,
                      executor, what='diagnostics of the node')
    assert status.hardware_id == 'A'
    code, err = stop(proc, signal.SIGTERM)
    assert code == 0, err


@pytest.mark.parametrize('args, words', [
    (('-p', 'ball_count:=2'), "parameter 'ball_count' = 2 is invalid: allowed [3, 200]"),
    (('-p', 'step_rate:=-1.0'), "parameter 'step_rate' = -1.0 is invalid"),
    (('-p', 'bearing:=Q'), "parameter 'bearing' = 'Q' is invalid"),
    (('-p', 'rotor_radius:=0.036'), "parameter 'rotor_radius' = 0.036 is invalid"),
])
def test_invalid_parameter_at_start_exits_nonzero_with_one_line(ros_domain, args, words):
    proc = subprocess.run(node_command(*args), env=node_env(), capture_output=True, text=True, timeout=60,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines and lines[-1].startswith('bearing_node: error: '), proc.stderr
    assert words in lines[-1], proc.stderr
    assert 'Traceback' not in proc.stderr


def test_invalid_value_in_params_file_is_refused(ros_domain, tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({'bearing_node': {'ros__parameters': {'name': 'A', 'ball_race_friction': 3.0}}}))
    proc = subprocess.run(node_command('--params-file', str(path)), env=node_env(), capture_output=True, text=True,
                          timeout=60, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2, proc.stderr
    assert "parameter 'ball_race_friction' = 3.0 is invalid" in proc.stderr


def test_namespaced_node_takes_the_params_file(run_node, diagnostics_listener):
    """config/bearing_*.yaml are keyed /**: a node in a namespace (two bearings of one machine) takes them."""
    seen, executor = diagnostics_listener
    assert (REPO / 'config' / 'bearing_c.yaml').read_text().count('/**:') == 1
    proc = run_node('-r', '__ns:=/ns1', '--params-file', str(REPO / 'config' / 'bearing_c.yaml'), bearing='C')
    status = wait_for(lambda: next((s for s in seen if s.name == 'bearing_node: auxiliary bearing'), None), 30.0,
                      executor, what='diagnostics of the namespaced node')
    assert status.hardware_id == 'C'
    assert {kv.key: kv.value for kv in status.values}['bearing'] == 'C'
    code, err = stop(proc, signal.SIGTERM)
    assert code == 0, err


@pytest.mark.parametrize('parameters, words', [
    ({'name': 'C', 'bal_count': 30}, "parameter 'bal_count' = 30 is not a parameter of bearing_node"),
    ({'name': 'C', 'ball_count': 'thirty'}, "parameter 'ball_count' = 'thirty' is invalid"),
    ({'name': 'C', 'publish_rate': 'fast'}, "parameter 'publish_rate' = 'fast' is invalid"),
])
def test_params_file_with_unknown_parameter_or_wrong_type_exits_2(ros_domain, tmp_path, parameters, words):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': parameters}}))
    proc = subprocess.run(node_command('--params-file', str(path)), env=node_env(), capture_output=True, text=True,
                          timeout=60, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith('bearing_node: error: '), proc.stderr
    assert words in lines[0], proc.stderr


def test_help_and_parameter_table():
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.nodes.bearing_node', '--list-parameters'],
                          env=node_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    from bearing_ros.model.parameters import BearingParameters
    from bearing_ros.monitor import NODE_PARAMETERS
    for name in (*BearingParameters.field_specs(), *NODE_PARAMETERS, 'bearing', 'use_sim_time'):
        assert f'`{name}`' in proc.stdout
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.nodes.bearing_node', '--help'], env=node_env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and 'params-file' in proc.stdout


def test_events_survive_a_sigkill_and_the_counts_continue(run_node, ros_context, tmp_path):
    """Two touchdowns, SIGKILL, a restart with the same log_dir, a third touchdown: it is drop 3, and the life log
    read with plain sqlite3 holds the three rows (each committed when its touchdown ended). The restarted node
    makes the killed node's bag readable (summary, footer, metadata.yaml): rosbags opens it and reads every
    message, mcap with the CRCs validated too."""
    import sqlite3
    import time as _time

    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
    from std_msgs.msg import Float64

    node = rclpy.create_node('touchdown_driver', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    pub_force = node.create_publisher(WrenchStamped, '/rotor/contact_force', 10)
    pub_speed = node.create_publisher(Float64, '/rotor/speed', 10)
    events = []
    node.create_subscription(DiagnosticStatus, '/bearing/touchdown_events',
                             lambda m: events.append({kv.key: kv.value for kv in m.values}),
                             QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                                        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL))
    from diagnostic_msgs.msg import DiagnosticArray
    diagnostics = []
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diagnostics.append(
        (_time.monotonic(), {kv.key: kv.value for s in m.status for kv in s.values})), 10)
    force = [0.0]

    def feed():
        msg = WrenchStamped()
        msg.wrench.force.x = force[0]
        pub_force.publish(msg)
        pub_speed.publish(Float64(data=3000.0 * 0.035 / 0.03425))

    node.create_timer(0.005, feed)

    def touchdown(count):
        force[0] = 4000.0
        t0 = _time.monotonic()
        wait_for(lambda: _time.monotonic() - t0 > 0.2, 5.0, executor, what='the contact')
        force[0] = 0.0
        wait_for(lambda: len(events) >= count, 30.0, executor, what=f'touchdown event {count}')

    args = ('-p', f'log_dir:={tmp_path}', '-p', 'bearing:=C')
    try:
        proc = run_node(*args, bearing='C')
        wait_for(lambda: any(int(v.get('inputs_received', '0')) > 0 for _t, v in diagnostics), 30.0, executor,
                 what='the node to take inputs')
        touchdown(1)
        touchdown(2)
        killed_bag, = (p for p in tmp_path.glob('bearing_*') if p.is_dir())
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert not (killed_bag / 'metadata.yaml').exists()
        restarted = _time.monotonic()
        proc = run_node(*args, bearing='C')
        # the killed node's subscription lingers in discovery: wait until the new node reports inputs
        wait_for(lambda: any(t > restarted and int(v.get('inputs_received', '0')) > 0 for t, v in diagnostics), 30.0,
                 executor, what='the restarted node to take inputs')
        touchdown(3)
        assert [e['cumulative_drops'] for e in events] == ['1', '2', '3']
        assert [e['event_id'] for e in events] == ['1', '2', '3']
        wait_for(lambda: (killed_bag / 'metadata.yaml').is_file(), 30.0, executor,
                 what='the killed bag reindexed by the restarted node')
        _, err = stop(proc, signal.SIGTERM)
    finally:
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
    with sqlite3.connect(tmp_path / 'bearing_events.sqlite') as con:
        rows = con.execute('SELECT event_id, bearing, cumulative_drops FROM events ORDER BY event_id').fetchall()
    assert rows == [(1, 'C', 1), (2, 'C', 2), (3, 'C', 3)]
    from rosbags.rosbag2 import Reader
    from test_recording_split import _check_part
    assert f'{killed_bag} of a killed recorder reindexed' in err, err
    files = sorted(killed_bag.glob('*.mcap'))
    counts = [_check_part(f) for f in files]                   # CRCs of the chunks and of the data section
    with Reader(killed_bag) as reader:
        assert reader.message_count == sum(counts) > 0
        assert sum(1 for _ in reader.messages()) == sum(counts)
        assert {c.topic for c in reader.connections} >= {'/rotor/contact_force', '/bearing/race_speed'}
