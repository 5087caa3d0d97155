"""bearing_node as a recording process: killed with SIGKILL it loses at most the last second; stopped with SIGTERM
or Ctrl-C its file is complete. The inputs come from a driver in the test process over DDS (own domain).

Run as a script (``python test/test_recording_process.py --ros-args ...``) this file is bearing_node with the
recorder wired in (bearing_node itself once it records, else the wiring of test_recording_topics).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent


def _node_main() -> int:
    sys.path[:0] = [str(REPO), str(HERE)]
    from bearing_ros.nodes import bearing_node
    return bearing_node.main(sys.argv)


if __name__ == '__main__':
    sys.exit(_node_main())


from ros_helpers import wait_for  # noqa: E402

pytestmark = pytest.mark.ros


def _start(log_dir: Path, bearing_maps) -> subprocess.Popen:
    bearing_maps['A']
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH', '')) if p)
    cmd = [sys.executable, str(Path(__file__).resolve()), '--ros-args', '-p', f'log_dir:={log_dir}',
           '-p', 'input_timeout:=60.0']
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            stdin=subprocess.DEVNULL)


def _one_file(log_dir: Path, timeout: float = 30.0) -> Path:
    return wait_for(lambda: (sorted(log_dir.glob('bearing_*/bearing_*_0.mcap')) or [None])[0], timeout,
                    what='the recording')


@pytest.fixture
def driver(ros_context):
    from test_recording_topics import Driver
    d = Driver(ros_context, rate=200.0)
    yield d
    d.close()


def _drive_for(driver, seconds: float, proc) -> None:
    """Publish the touchdown (looping it) for ``seconds`` after the node's subscriptions are matched."""
    wait_for(lambda: (proc.poll() is not None) or (driver.pub_force.get_subscription_count()
                                                   and driver.pub_speed.get_subscription_count()), 60.0,
             executor=driver.executor, what='the node process')
    assert proc.poll() is None, proc.stdout.read()
    driver.scenario = type(driver.scenario)(duration=seconds, drop_at=0.3, contact_s=min(seconds - 0.5, 1.5))
    driver.run(timeout=seconds + 30.0)


def test_sigkill_loses_at_most_the_last_second(tmp_path, driver, bearing_maps):
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.offline import replay_offline

    log_dir = tmp_path / 'runs'
    proc = _start(log_dir, bearing_maps)
    try:
        path = _one_file(log_dir)
        _drive_for(driver, 2.5, proc)
        last_sent = driver.sent_stamps[-1]
        proc.kill()
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    rec = open_recording(path)
    assert rec.truncated                                           # no summary: it was killed
    force = rec.messages('/rotor/contact_force')
    stamps = force.wrench_force()[0]                             # header stamps
    assert len(stamps) > 0, 'nothing was flushed before the kill'
    lost_s = (last_sent - int(stamps[-1])) * 1e-9
    assert lost_s <= 1.0, f'lost the last {lost_s:.2f} s'
    # nothing missing between the first sample the node got (DDS may drop the first ones while the best-effort
    # subscription matches) and the last flushed one
    sent_between = [s for s in driver.sent_stamps if stamps[0] <= s <= stamps[-1]]
    assert stamps.tolist() == sent_between
    assert len(rec.messages('/bearing/race_speed')) > 0
    messages = []
    result = replay_offline(path, tmp_path / 'replay', plot_png=False, log=messages.append)
    assert result['truncated'] and result['recovered_messages'] == rec.total_messages == rec.message_count
    assert messages and 'recovered' in messages[0]


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_ctrl_c_finalise_the_file(tmp_path, driver, bearing_maps, signum):
    from rosbags.rosbag2 import Reader
    from bearing_ros.recording.mcap_reader import open_recording

    from diagnostic_msgs.msg import DiagnosticArray

    taken = []          # the node's inputs_received, from its /diagnostics
    driver.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: taken.extend(
        int(kv.value) for st in m.status for kv in st.values if kv.key == 'inputs_received'), 10)
    log_dir = tmp_path / 'runs'
    proc = _start(log_dir, bearing_maps)
    try:
        path = _one_file(log_dir)
        _drive_for(driver, 1.0, proc)
        # nothing in transit at the signal: the node's input count the same in two /diagnostics after the last
        # sample (a sample still on its way at the signal would never have been the node's)
        after = len(taken)
        wait_for(lambda: len(taken) >= after + 2 and taken[-1] == taken[-2], 30.0, executor=driver.executor,
                 what="the node's input count to settle")
        proc.send_signal(signum)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 0, out
    rec = open_recording(path)
    assert not rec.truncated
    stamps = rec.messages('/rotor/contact_force').wrench_force()[0].tolist()          # header stamps
    assert stamps == [s for s in driver.sent_stamps if s >= stamps[0]]     # all of them from the first one on
    with Reader(path) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert reader.message_count == sum(counts.values()) == rec.message_count
    assert counts['/rotor/speed'] >= len(stamps) - 1 and counts['/bearing/race_speed'] > 0
    assert 'recorded' in out and str(path.name) in out
    _ = time
