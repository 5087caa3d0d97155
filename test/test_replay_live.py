"""Live replay over DDS: a recorded touchdown played back by ``bearing_replay`` (a separate process) into a fresh
bearing_node reproduces the recorded outputs; the offline re-simulation of the same recording agrees with both.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ros_helpers import wait_for
from test_recording_topics import Driver, _inputs_connected, recorded_node  # noqa: F401 (fixture)

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]


def _series(path, topic='/bearing/race_speed'):
    """(t s since the first input, values) of a recorded output, and the time of the first input (ns)."""
    from bearing_ros.recording.mcap_reader import open_recording
    rec = open_recording(path)
    t_in = min(int(rec.messages(n).log_ns[0]) for n in ('/rotor/contact_force', '/rotor/speed'))
    m = rec.messages(topic)
    values = m.bool_().astype(float) if topic.endswith('whirl_risk') else m.float64()
    return (m.log_ns - t_in) * 1e-9, values


def _per_input(path):
    """Race speed published in response to each contact-force input: {input header stamp: race speed}. The first
    output at or after an input answers it (whatever the node's processing delay, or a clock that stood still)."""
    from bearing_ros.recording.mcap_reader import open_recording
    rec = open_recording(path)
    force = rec.messages('/rotor/contact_force')
    t_in, stamps = force.log_ns, force.wrench_force()[0]           # header stamps
    m = rec.messages('/bearing/race_speed')
    idx = np.searchsorted(t_in, m.log_ns, side='right') - 1
    out = {}
    for k, v in zip(idx.tolist(), m.float64().tolist()):
        if k >= 0 and int(stamps[k]) not in out:
            out[int(stamps[k])] = v
    return out


def _max_difference_per_input(a, b):
    common = sorted(set(a) & set(b))
    assert len(common) > 0.9 * max(len(a), len(b))
    return max(abs(a[k] - b[k]) for k in common)


def _max_difference(a, b):
    """Largest |a - b| over a's samples (b interpolated), inside the time span both cover."""
    ta, va = a
    tb, vb = b
    inside = (ta >= max(ta[0], tb[0])) & (ta <= min(ta[-1], tb[-1]))
    return float(np.max(np.abs(np.interp(ta[inside], tb, vb) - va[inside])))


def _replay(*args, timeout=120):
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH', '')) if p)
    return subprocess.Popen([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)


def _play_into(nodes, node, player, last_stamp: int, timeout_s: float) -> str:
    """Waits for the replay process ``player`` to end (exit 0) and for ``node`` to take its last input (header
    stamp ``last_stamp``), then stops the node through ``nodes`` (the recorded_node factory: its recording closed);
    returns the replay's stderr."""
    try:
        _out, err = player.communicate(timeout=timeout_s)
        assert player.returncode == 0, err
        wait_for(lambda: node.monitor.get('newest_stamp_ns') == last_stamp, 10.0,
                 what='the last replayed input at the node')
    finally:
        if player.poll() is None:
            player.kill()
        nodes.stop(node)
    return err


def test_live_replay_reproduces_the_recorded_outputs_and_offline_agrees(ros_context,
                                                                        recorded_node,  # noqa: F811 (the fixture)
                                                                        tmp_path):
    """The replay publishes /clock with the recorded time and the node runs on it (use_sim_time), at a quarter of
    the recorded speed: the node then takes every input at its recorded time (on a loaded two-core machine a
    wall-clock replay is late by a few ms here and there, which at the impact, 40 000 rad/s^2, is several
    percent), and must give the recorded outputs."""
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.offline import replay_offline

    # 1. a recorded run: the touchdown through the node
    node = recorded_node('A', log_dir=str(tmp_path / 'live'), input_timeout=30.0)
    driver = Driver(ros_context, rate=200.0)
    try:
        wait_for(lambda: _inputs_connected(driver, node), 20.0, executor=driver.executor, what='discovery')
        driver.run()
        wait_for(lambda: node.monitor.get('inputs_received') >= 2 * driver.sent, 10.0, executor=driver.executor,
                 what='inputs')
    finally:
        recorded_node.stop(node)
        driver.close()
    first = node._recorder.path
    recorded_inputs = sum(len(open_recording(first).messages(n)) for n in ('/rotor/contact_force', '/rotor/speed'))

    # 2. played back live into a fresh node on the replayed clock (which records too, on that clock)
    node2 = recorded_node('A', log_dir=str(tmp_path / 'replayed'), input_timeout=30.0, use_sim_time=True)
    # --clock-step 3 ms: each speed sample (0.2-1.5 ms after its force sample in this 200 Hz recording) shares the
    # force sample's time on /clock, so the clock next moves at the next force sample, 20 ms of wall time later at
    # this rate, not 1-6 ms later (a loaded machine that took a force sample that late took it at the speed
    # sample's time: 1.45 ms late at the impact, 36 rad/s). The speed samples are taken up to 1.5 ms early instead,
    # which only moves the sync speed by about 0.1 rad/s; a force sample always gets its own time (one the live
    # node took 1.2-2.6 ms after a speed sample, when both were waiting, used to share the speed sample's time and
    # was taken that much early: 30-94 rad/s at the impact). --clock-lead 8 ms: the new time goes out 8 ms before
    # its force sample, not 2 (a force sample that overtook its /clock was taken 2.9 ms early at the impact, 63
    # rad/s).
    proc = _replay(first, '--clock', '--rate', '0.25', '--clock-step', '0.003', '--clock-lead', '0.008',
                   '--wait', '30')
    last_stamp = int(open_recording(first).messages('/rotor/contact_force').wrench_force()[0][-1])
    err = _play_into(recorded_node, node2, proc, last_stamp, 120)
    assert f'published {recorded_inputs} messages' in err
    second = node2._recorder.path

    live, replayed = _series(first), _series(second)
    peak = float(np.max(live[1]))
    assert peak > 1000.0                                     # a real spin-up (bearing A stalls below sync)
    # output by output: the answer to each input (the live node answers ~1 ms after the input, the replayed one
    # on the replayed clock at the input's recorded time, so a comparison on time alone would compare the
    # node's processing delay on the steep spin-up)
    assert _max_difference_per_input(_per_input(first), _per_input(second)) <= 0.01 * peak
    assert abs(live[1][-1] - replayed[1][-1]) <= 0.01 * peak
    forces = [open_recording(p).messages('/rotor/contact_force') for p in (first, second)]
    got = {int(s): (x, y) for s, x, y in zip(*forces[1].wrench_force())}
    sent = {int(s): (x, y) for s, x, y in zip(*forces[0].wrench_force())}
    assert len(got) >= len(sent) - 5 and all(sent[s] == v for s, v in got.items())    # the recorded inputs
    # taken at its recorded time, apart from a few the node was too busy to take before the clock moved on
    at = dict(zip(forces[0].wrench_force()[0].tolist(), forces[0].log_ns.tolist()))
    assert np.mean([at[s] == t for s, t in zip(forces[1].wrench_force()[0].tolist(),
                                               forces[1].log_ns.tolist())]) > 0.5

    # 3. the offline re-simulation of the same recording: no DDS, the recorded receive times as the clock
    result = replay_offline(first, tmp_path / 'offline', plot_png=False)
    offline_path = tmp_path / 'offline' / f'{first.stem}.mcap'
    # the re-simulation steps like the node (ModelRunner on the node's grid, inputs at their recorded times, which
    # are the times the node took them at): the same numbers, not just close ones
    assert _max_difference_per_input(_per_input(first), _per_input(offline_path)) <= 1e-9 * peak
    assert _max_difference_per_input(_per_input(second), _per_input(offline_path)) <= 0.01 * peak
    assert result['final_race_speed'] == pytest.approx(live[1][-1], rel=0.01)
    risk_live = _series(first, '/bearing/whirl_risk')
    risk_offline = _series(tmp_path / 'offline' / f'{first.stem}.mcap', '/bearing/whirl_risk')
    assert (risk_live[1].max() > 0) == (risk_offline[1].max() > 0)


def test_live_replay_timing_window_rate_loop_and_remap(ros_context, tmp_path, model_maps):
    """--start/--end pick the window, --rate scales the recorded timing, --remap renames, --loop repeats."""
    import signal
    import time
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64
    from geometry_msgs.msg import WrenchStamped
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.scenario import Touchdown
    from bearing_ros.recording.synthetic import make_recording

    path = make_recording(tmp_path / 'short.mcap', 'A', Touchdown(duration=1.0, drop_at=0.2, contact_s=0.5),
                          rate_hz=200.0, inputs_only=True)
    rec = open_recording(path)
    speed_t = rec.messages('/touchdown/rotor/speed').log_ns
    t_first = min(int(speed_t[0]), int(rec.messages('/touchdown/rotor/contact_force').log_ns[0]))
    in_window = int(np.sum((speed_t >= t_first + 0.2e9) & (speed_t <= t_first + 0.8e9)))
    node = rclpy.create_node('listener', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    got, stamps = [], []
    node.create_subscription(Float64, '/rig/rotor/speed', lambda m: got.append(time.monotonic()), 100)
    node.create_subscription(WrenchStamped, '/touchdown/rotor/contact_force',
                             lambda m: stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), 100)
    node.create_subscription(Float64, '/touchdown/rotor/speed', lambda m: None, 100)
    try:
        proc = _replay(path, '--start', '0.2', '--end', '0.8', '--rate', '2', '--wait', '30',
                       '--remap', '/touchdown/rotor/speed:=/rig/rotor/speed')
        wait_for(lambda: proc.poll() is not None, 60.0, executor=executor, what='the replay to finish')
        err = proc.stderr.read()
        assert proc.returncode == 0, err
        wait_for(lambda: len(got) >= in_window, 5.0, executor=executor, what='the replayed window')
        assert len(got) == in_window
        # paced at half the recorded time: the arrival period (a least-squares slope, so that one callback held up
        # by the listener's own executor does not decide it) is the recorded period over the rate, within 10 %
        recorded_period_s = 0.6 / in_window
        arrival_period_s = np.polyfit(np.arange(len(got)), np.asarray(got), 1)[0]
        assert arrival_period_s == pytest.approx(recorded_period_s / 2, rel=0.1)
        got.clear()
        stamps.clear()
        proc = _replay(path, '--loop', '--rate', '4', '--wait', '30')
        wait_for(lambda: len(stamps) > len(speed_t) + 20, 60.0, executor=executor, what='a second pass')
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0 and 'passes' in err, err
        assert all(b > a for a, b in zip(stamps, stamps[1:]))     # looped stamps keep increasing
    finally:
        if proc.poll() is None:
            proc.kill()
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()


def _diagnostics(path):
    """(log time ns, {key: value}) of the bearing's status in each recorded /diagnostics message."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from bearing_ros.recording.mcap_reader import open_recording
    m = open_recording(path).messages('/diagnostics')
    out = []
    for t, payload in zip(m.log_ns.tolist(), m.payloads()):
        status = deserialize_message(payload, DiagnosticArray).status[0]
        out.append((t, {kv.key: kv.value for kv in status.values}))
    return out


def _first(diagnostics, validity):
    """model_validity_since_ns of the first /diagnostics saying ``validity``."""
    return next(int(v['model_validity_since_ns']) for _, v in diagnostics if v['model_validity'] == validity)


def test_model_validity_goes_to_clearance_lost_at_the_same_model_time_live_and_offline(
        ros_context, recorded_node, tmp_path):  # noqa: F811 (the fixture)
    """Bearing A under the 4 kN step (the driver's touchdown: 6 kN impact, 0.6 s of contact at 4 kN) loses its
    internal clearance: the node's /diagnostics say ``model_validity`` clearance_lost from the evaluation at which the
    clearance is first at or below zero, and the offline replay of the node's own recording says so at the same model
    time, to the nanosecond. bearing/model_valid is latched: a subscriber that joins after the run gets False; each
    change of validity is one /diagnostics message at once and the node's record of it."""
    import rclpy
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
    from std_msgs.msg import Bool

    from bearing_ros.monitor.loop import VALIDITY_NAMES
    from bearing_ros.recording.offline import replay_offline

    node = recorded_node('A', log_dir=str(tmp_path / 'live'), input_timeout=30.0)
    driver = Driver(ros_context, rate=200.0)
    try:
        wait_for(lambda: _inputs_connected(driver, node), 20.0, executor=driver.executor, what='discovery')
        driver.run()
        wait_for(lambda: node.monitor.get('inputs_received') >= 2 * driver.sent, 10.0, executor=driver.executor,
                 what='inputs')
        late = rclpy.create_node('dashboard', context=ros_context)
        got = []
        latched = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                             durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
        late.create_subscription(Bool, node.resolve_topic_name('bearing/model_valid'), lambda m: got.append(m.data),
                                 latched)
        driver.executor.add_node(late)
        wait_for(lambda: got, 10.0, executor=driver.executor, what='the latched bearing/model_valid')
        assert got == [False]
        assert node.monitor.get('validity_changes') >= 2
        first_reason = VALIDITY_NAMES[node.monitor.get('first_invalid_code')]
        wait_for(lambda: node.monitor.get('touchdowns') == 1, 10.0, executor=driver.executor, what='the touchdown')
        touchdown_invalid_s = node.monitor.get('touchdown_invalid_ns') * 1e-9
        touchdown_reason = VALIDITY_NAMES[node.monitor.get('touchdown_first_invalid_code')]
    finally:
        recorded_node.stop(node)
        driver.close()
    recording = node._recorder.path
    live = _diagnostics(recording)
    t_lost = _first(live, 'clearance_lost')
    # the first evaluation with no internal clearance left: the clearance in the /diagnostics of that evaluation
    lost = [v for _, v in live if v['model_validity'] == 'clearance_lost']
    assert float(lost[0]['internal_clearance']) <= 0.0 and 'loads are no longer' in lost[0]['model_validity_reason']
    # dated to the sub-step the clearance went in: after the last status with clearance left, not after the first
    # without
    before = [(t, v) for t, v in live if v['model_validity'] != 'clearance_lost' and t <= t_lost]
    seen = next(t for t, v in live if v['model_validity'] == 'clearance_lost')
    assert all(float(v['internal_clearance']) > 0.0 for _, v in before) and before[-1][0] < t_lost <= seen
    assert lost[0]['outside_validity'] != 'none' and 'heat_rate' in lost[0]['outside_validity']
    result = replay_offline(recording, tmp_path / 'offline', plot_png=False)
    offline = _diagnostics(tmp_path / 'offline' / f'{recording.stem}.mcap')
    assert _first(offline, 'clearance_lost') == t_lost
    assert result['first_invalid_reason'] == first_reason
    # the touchdown's time outside validity: the same evaluations but for the ticks (live: when the timer fired)
    event = result['events'][0]
    assert event['outside_validity_time_s'] == pytest.approx(touchdown_invalid_s, abs=0.02)
    assert event['outside_validity_time_s'] > 0.3 and event['first_invalid_reason'] == touchdown_reason


def _outputs_by_time(path, ns, output='bearing/race_speed'):
    """{log time ns: value} of an output of namespace ``ns``: a node on the replayed clock and a re-simulation
    publish each input's answer at the input's time, so their outputs pair by time (the inputs of a drop recording
    share their times, which makes pairing an output with "its" input ambiguous)."""
    from bearing_ros.recording.mcap_reader import open_recording
    m = open_recording(path).messages(f'{ns}/{output}')
    values = m.bool_().astype(float) if output.endswith('whirl_risk') else m.float64()
    return dict(zip(m.log_ns.tolist(), values.tolist()))


def _common(a, b):
    common = sorted(set(a) & set(b))
    assert len(common) >= 0.9 * max(len(a), len(b)), (len(common), len(a), len(b))
    return common


def test_a_position_fed_node_in_its_namespace_gives_the_offline_replay_of_a_drop(ros_context,
                                                                                 recorded_node,  # noqa: F811
                                                                                 tmp_path):
    """A drop recording (``bearing-model drop``, the example rotor at mu 0.3, 0.4 s at 1 kHz) played live on /clock
    (at a tenth of its speed: 10 ms of wall time between two samples, the clock 4 ms ahead of each; the drive end's
    inputs) into a bearing_node in /drive_end with contact_source position, use_sim_time and the drop's friction:
    the race speed it answers each position with is within 1 % of the peak of the offline re-simulation of the same
    recording from the same positions, its whirl risk the same at 99 % of the inputs. (Its own recording
    re-simulates to its numbers exactly on a quiet machine, not always on a loaded one: docs/recording.md, "Ties".)"""
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.offline import replay_offline

    ns = '/drive_end'
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_model', 'drop', '--rotor',
                           str(REPO / 'config' / 'rotor_example.yaml'), '--bearing', 'A', '--nde-bearing', 'C',
                           '--speed', '3065.7', '--friction', '0.3', '--duration', '0.4', '--rate', '1000',
                           '--out', str(tmp_path / 'drop'), '--no-plot'], cwd=REPO, capture_output=True, text=True,
                          timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    drop = tmp_path / 'drop' / 'drop'
    offline = replay_offline(drop, tmp_path / 'offline', namespace=ns, contact_source='position', plot_png=False)
    offline_path = tmp_path / 'offline' / 'drop.mcap'
    assert offline['whirl_risk_seconds'] > 0.0                 # the drive end whirls backward in this drop

    node = recorded_node('A', namespace=ns, log_dir=str(tmp_path / 'live'), input_timeout=30.0,
                         use_sim_time=True, contact_source='position', rotor_race_friction=0.3)   # the drop's mu
    player = _replay(drop, '--namespace', ns, '--clock', '--rate', '0.1', '--clock-lead', '0.004', '--wait', '30')
    last_stamp = int(open_recording(drop).messages(f'{ns}/rotor/position').point_xy()[0][-1])
    err = _play_into(recorded_node, node, player, last_stamp, 180)
    assert 'no subscriber yet' not in err          # the node's position stands for the force it does not take
    live_path = node._recorder.path
    assert open_recording(live_path).topics.get(f'{ns}/rotor/contact_force') is None   # it took the positions

    live, off = _outputs_by_time(live_path, ns), _outputs_by_time(offline_path, ns)
    peak = max(off.values())
    assert peak > 1000.0
    assert max(abs(live[t] - off[t]) for t in _common(live, off)) <= 0.01 * peak
    risk_live = _outputs_by_time(live_path, ns, 'bearing/whirl_risk')
    risk_off = _outputs_by_time(offline_path, ns, 'bearing/whirl_risk')
    assert np.mean([risk_live[t] == risk_off[t] for t in _common(risk_live, risk_off)]) >= 0.99
    assert max(risk_live.values()) == 1.0
