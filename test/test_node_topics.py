"""bearing_node over real DDS topics: each test on its own domain (``ros_context``), the node in-process on its own
executor thread, a probe node on the test's thread feeding the inputs and recording the outputs. Every wait is a
condition with a deadline (``wait_for``); the only time limits asserted are in model time (diagnostics values).
"""
from __future__ import annotations

import math
import threading
import time

import pytest

from ros_helpers import wait_for

pytestmark = pytest.mark.ros

R_BORE = 0.035
ROTOR_RADIUS = 0.03425
SYNC = 3000.0
ROTOR_FOR_SYNC = SYNC * R_BORE / ROTOR_RADIUS     # rotor speed giving Omega_sync = 3000 rad/s
NODE_FQN = '/bearing_node'
THERMAL_BODIES = ('journal', 'inner_race', 'balls', 'outer_race')


# --- fixtures --------------------------------------------------------------------------------------------------
@pytest.fixture
def start_node(ros_context, bearing_maps):
    """A factory: called with (bearing='A', **parameters), it returns the BearingNode, spinning on its own executor
    thread."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bearing_ros.nodes.bearing_node import BearingNode

    started = []

    def start(bearing: str = 'A', **parameters):
        bearing_maps[bearing]            # built once per session; the node then loads it from the disk cache
        overrides = [Parameter('bearing', value=bearing)] + [Parameter(k, value=v) for k, v in parameters.items()]
        node = BearingNode(context=ros_context, parameter_overrides=overrides)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        thread = threading.Thread(target=executor.spin, name='bearing_node_executor', daemon=True)
        thread.start()
        started.append((node, executor, thread))
        return node

    def stop(node):
        """Stops a node started here (its recording closed), before the test ends."""
        for entry in [e for e in started if e[0] is node]:
            started.remove(entry)
            _stop(*entry)

    def _stop(node, executor, thread):
        executor.shutdown(timeout_sec=5.0)
        thread.join(timeout=5.0)
        node.destroy_node()

    start.stop = stop
    yield start
    for entry in started:
        _stop(*entry)


class Probe:
    """Feeds rotor/contact_force and rotor/speed at 200 Hz (while the test waits) and records every output."""

    FEED_PERIOD = 0.005

    def __init__(self, context):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool, Float64

        self._WrenchStamped, self._Float64, self._Clock = WrenchStamped, Float64, Clock
        self.node = rclpy.create_node('probe', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.outputs: dict[str, list] = {k: [] for k in ('state', 'race_speed', 'heat_rate', 'contact_heat_rate',
                                                         'whirl_risk', 'diagnostics', 'internal_clearance',
                                                         *THERMAL_BODIES)}
        from sensor_msgs.msg import Temperature
        for body in THERMAL_BODIES:
            self.node.create_subscription(Temperature, f'bearing/temperature/{body}',
                                          self._recorder(body, lambda m: m.temperature), 100)
        self.node.create_subscription(Float64, 'bearing/internal_clearance',
                                      self._recorder('internal_clearance', lambda m: m.data), 100)
        for key, msg_type in (('race_speed', Float64), ('heat_rate', Float64), ('contact_heat_rate', Float64),
                              ('whirl_risk', Bool)):
            self.node.create_subscription(msg_type, f'bearing/{key}', self._recorder(key, lambda m: m.data), 100)
        self.node.create_subscription(JointState, 'bearing/state', self._recorder('state', lambda m: m), 100)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.pub_force = self.node.create_publisher(WrenchStamped, 'rotor/contact_force', 10)
        self.pub_speed = self.node.create_publisher(Float64, 'rotor/speed', 10)
        self.pub_clock = None
        self.force = (0.0, 0.0)
        self.speed = 0.0
        self.feed_force = True
        self.feed_speed = True
        self.bad_force: tuple | None = None        # (fx, fy, stamp_offset_s) published instead of the good value
        self.bad_speed: float | None = None
        self.bad_force_bytes: bytes | None = None   # serialised bytes published instead (a malformed message)
        self.bad_speed_bytes: bytes | None = None
        self.bad_left = 0
        self.sim_time: float | None = None          # published on /clock when set
        self.sim_step = 0.0
        self.force_feeds: int | None = None         # feeds left with self.force before it goes to 0 (None: held)
        self.node.create_timer(self.FEED_PERIOD, self._feed)

    def _recorder(self, key, extract):
        def record(msg):
            self.outputs[key].append((time.monotonic(), extract(msg)))
        return record

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name == 'bearing_node: auxiliary bearing':
                values = {kv.key: kv.value for kv in status.values}
                self.outputs['diagnostics'].append((time.monotonic(), (status.level[0] if isinstance(
                    status.level, bytes) else int(status.level), status.message, status.hardware_id, values)))

    def _feed(self):
        if self.sim_time is not None:
            from builtin_interfaces.msg import Time
            if self.pub_clock is None:
                self.pub_clock = self.node.create_publisher(self._Clock, '/clock', 10)
            self.sim_time += self.sim_step
            sec = int(self.sim_time)
            self.pub_clock.publish(self._Clock(clock=Time(sec=sec, nanosec=int((self.sim_time - sec) * 1e9))))
        bad = self.bad_left > 0
        if self.force_feeds is not None:
            if self.force_feeds <= 0:
                self.force, self.force_feeds = (0.0, 0.0), None
            else:
                self.force_feeds -= 1
        if self.feed_force:
            msg = self._WrenchStamped()
            fx, fy = self.force
            offset = 0.0
            if bad and self.bad_force is not None:
                fx, fy, offset = self.bad_force
            stamp = self.node.get_clock().now().nanoseconds + int(offset * 1e9)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            msg.wrench.force.x, msg.wrench.force.y = fx, fy
            self.pub_force.publish(self.bad_force_bytes if bad and self.bad_force_bytes is not None else msg)
        if self.feed_speed:
            value = self.bad_speed if bad and self.bad_speed is not None else self.speed
            self.pub_speed.publish(self.bad_speed_bytes if bad and self.bad_speed_bytes is not None
                                   else self._Float64(data=value))
        if bad:
            self.bad_left -= 1

    # --- waiting and reading ---------------------------------------------------------------------------------
    def wait(self, predicate, timeout_s, what):
        return wait_for(predicate, timeout_s, self.executor, what=what, poll_s=0.002)

    def connect(self):
        self.wait(lambda: self.pub_force.get_subscription_count() >= 1 and self.pub_speed.get_subscription_count()
                  >= 1, 15.0, 'the node to subscribe to the inputs')
        self.wait(lambda: self.outputs['state'] and self.outputs['diagnostics'], 15.0, 'first outputs')
        self.wait(lambda: int(self.diag()[3].get('inputs_received', '0')) >= 2
                  and self.diag()[3].get('input_fault') == 'none', 10.0, 'inputs to reach the node')

    def last(self, key):
        return self.outputs[key][-1][1]

    def diag(self):
        return self.outputs['diagnostics'][-1][1] if self.outputs['diagnostics'] else (None, '', '', {})

    def diag_value(self, key, default=None):
        return self.diag()[3].get(key, default)

    def count(self, key):
        return len(self.outputs[key])

    def since(self, key, t):
        return [v for (tr, v) in self.outputs[key] if tr > t]

    def assert_outputs_finite(self):
        for key in ('race_speed', 'heat_rate', 'contact_heat_rate'):
            bad = [v for _, v in self.outputs[key] if not math.isfinite(v)]
            assert not bad, f'non-finite bearing/{key}: {bad[:5]}'
        for _, js in self.outputs['state']:
            for v in (*js.position, *js.velocity, *js.effort):
                assert math.isfinite(v), f'non-finite bearing/state {js}'
            assert list(js.name) == ['inner_race', 'cage']
        for _, (_, _, _, values) in self.outputs['diagnostics']:
            for k, v in values.items():
                assert v.lower() not in ('nan', 'inf', '-inf'), f'diagnostics {k} = {v}'

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context)
    yield p
    p.close()


def settled(probe, since_t, window_s=0.1, tolerance=1.0):
    """The race speed has changed by less than ``tolerance`` rad/s over the last ``window_s`` (after since_t)."""
    samples = [(t, v) for t, v in probe.outputs['race_speed'] if t > since_t]
    if len(samples) < 10 or samples[-1][0] - samples[0][0] < 3 * window_s:
        return False
    recent = [v for t, v in samples if t >= samples[-1][0] - window_s]
    return len(recent) >= 5 and max(recent) - min(recent) < tolerance


def first_diag(probe, predicate, since_t=-math.inf):
    for t, d in probe.outputs['diagnostics']:
        if t > since_t and predicate(d):
            return d
    return None


# --- the spin-up cases ---------------------------------------------------------------------------------
def test_bearing_a_stalls_below_sync_and_whirl_risk_comes_early(start_node, probe):
    """A at W = 4000 N, Omega_sync = 3000 rad/s: settles at 1500-2100 rad/s, risk within 200 ms and stays."""
    start_node('A')
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    assert abs(float(probe.diag_value('sync_speed')) - SYNC) < 1e-6 * SYNC
    t_contact = time.monotonic()
    probe.force = (4000.0, 0.0)
    probe.wait(lambda: settled(probe, t_contact) and time.monotonic() - t_contact > 0.6, 10.0,
               'the race speed to settle')
    speed = probe.last('race_speed')
    onset = first_diag(probe, lambda d: d[3].get('whirl_risk') == 'true')
    assert 1500.0 <= speed <= 2100.0, (
        f'bearing A at 4000 N settled at {speed:.0f} rad/s, expected a stall in 1500-2100 rad/s below sync '
        f'(whirl onset diagnostics: {onset and onset[3]})')
    assert onset is not None, 'whirl_risk never became true'
    assert float(onset[3]['contact_time']) <= 0.2, f'whirl risk came {onset[3]["contact_time"]} s after contact'
    risks = [v for t, v in probe.outputs['whirl_risk'] if t > t_contact]
    first_true = risks.index(True)
    assert all(risks[first_true:]), 'whirl_risk did not stay true under sustained contact'
    assert probe.diag()[0] == 2 and probe.diag_value('stall_predicted') == 'true'
    probe.assert_outputs_finite()


def test_bearing_c_reaches_sync_and_has_no_whirl_risk(start_node, probe):
    start_node('C')
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    probe.force = (4000.0, 0.0)
    probe.wait(lambda: probe.outputs['race_speed'] and probe.last('race_speed') >= 0.98 * SYNC, 10.0,
               'bearing C to reach sync')
    t_sync = time.monotonic()
    probe.wait(lambda: len(probe.since('whirl_risk', t_sync)) >= 20 and settled(probe, t_sync), 10.0,
               'outputs after sync')
    assert abs(probe.last('race_speed') - SYNC) <= 0.02 * SYNC
    assert not any(probe.since('whirl_risk', t_sync + 0.02)), 'whirl_risk true after bearing C synchronised'
    probe.wait(lambda: probe.diag_value('synchronized') == 'true', 5.0, 'diagnostics to report sync')
    assert probe.diag()[0] == 0, probe.diag()
    probe.assert_outputs_finite()


def test_lift_off_coasts_down_and_clears_the_risk(start_node, probe):
    """A at 200 N stalls low (or spins up slowly): risk; W back to 0: the race coasts down and the risk clears."""
    start_node('A')
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    probe.force = (200.0, 0.0)
    probe.wait(lambda: probe.outputs['whirl_risk'] and probe.last('whirl_risk'), 5.0, 'whirl risk at 200 N')
    probe.wait(lambda: probe.last('race_speed') > 150.0, 10.0, 'the race to spin up')
    t_lift = time.monotonic()
    probe.force = (0.0, 0.0)
    probe.wait(lambda: probe.since('whirl_risk', t_lift) and not probe.last('whirl_risk'), 5.0,
               'the risk to clear after lift-off')
    probe.wait(lambda: probe.diag_value('contact') == 'false', 5.0, 'diagnostics: contact ended')
    # the node reports the contact closed once W stayed at 0 for whirl_clear_time, so what it publishes from here
    # on is coast-down (a margin in wall time after lift-off was too short on a loaded machine: samples with the
    # 200 N still in them arrived after it)
    t_clear = time.monotonic()
    probe.wait(lambda: len(probe.since('race_speed', t_clear)) >= 30, 5.0, 'coast-down samples')
    coast = probe.since('race_speed', t_clear)
    assert all(b <= a + 1e-9 for a, b in zip(coast, coast[1:])), 'race speed rose without contact'
    assert 0.0 < coast[-1] < coast[0], f'race did not coast down: {coast[0]} -> {coast[-1]}'
    assert probe.diag()[0] == 0
    probe.assert_outputs_finite()


# --- bad input -------------------------------------------------------------------------------------------------
BAD_INPUTS = {
    'force_nan': (dict(bad_force=(math.nan, 0.0, 0.0)), 'contact_force:nonfinite'),
    'force_inf': (dict(bad_force=(0.0, math.inf, 0.0)), 'contact_force:nonfinite'),
    'force_absurd': (dict(bad_force=(1e9, 0.0, 0.0)), 'contact_force:absurd'),
    'force_stamp_out_of_order': (dict(bad_force=(2000.0, 0.0, -10.0)), 'contact_force:stamp_order'),
    'force_stops': (dict(feed_force=False), 'contact_force:timeout'),
    'speed_nan': (dict(bad_speed=math.nan), 'rotor_speed:nonfinite'),
    'speed_inf': (dict(bad_speed=-math.inf), 'rotor_speed:nonfinite'),
    'speed_negative': (dict(bad_speed=-100.0), 'rotor_speed:negative'),
    'speed_absurd': (dict(bad_speed=1e7), 'rotor_speed:absurd'),
    'speed_stops': (dict(feed_speed=False), 'rotor_speed:timeout'),
    # bytes that are not the topic's type (a publisher with another definition): the node decodes its inputs itself
    'force_malformed': (dict(bad_force_bytes=b'\x00\x01\x00\x00\x07\x00'), 'contact_force:malformed'),
    'speed_malformed': (dict(bad_speed_bytes=b'\x00\x01\x00\x00\x01'), 'rotor_speed:malformed'),
}


def inject_bad_input(probe, changes, code, hardware_id='C'):
    """Five bad samples (the probe's attributes in ``changes``) after a healthy baseline: the first /diagnostics
    after them names ``code`` in ``input_fault`` and its message, at WARN, from ``hardware_id``; returns the time
    (monotonic s) the bad samples began and that status's values."""
    t_bad = time.monotonic()
    for attr, value in changes.items():
        setattr(probe, attr, value)
    probe.bad_left = 5
    fault = probe.wait(lambda: first_diag(probe, lambda d: code in d[3].get('input_fault', ''), t_bad), 5.0,
                       f'diagnostics to report {code}')
    level, message, hardware, values = fault
    assert level == 1, f'expected WARN, got {level}: {message}'
    assert code in message and hardware == hardware_id
    return t_bad, values


@pytest.mark.parametrize('kind', sorted(BAD_INPUTS))
def test_bad_input_is_rejected_held_and_reported(start_node, probe, kind):
    changes, code = BAD_INPUTS[kind]
    node = start_node('C', input_timeout=0.3, fault_hold_time=0.5)
    probe.speed = ROTOR_FOR_SYNC
    probe.force = (4000.0, 0.0)
    probe.connect()
    probe.wait(lambda: probe.diag()[0] == 0 and probe.diag_value('synchronized') == 'true', 5.0,
               'a healthy synchronised baseline')
    t_bad, values = inject_bad_input(probe, changes, code)
    # held: the model kept the last good values
    assert float(values['contact_force']) == 4000.0
    assert abs(float(values['sync_speed']) - SYNC) < 1e-6 * SYNC
    # the node stays up: outputs keep coming, finite
    n = probe.count('state')
    probe.wait(lambda: probe.count('state') >= n + 20, 5.0, 'outputs after the bad input')
    probe.feed_force = probe.feed_speed = True
    probe.wait(lambda: probe.diag()[0] == 0 and probe.diag_value('input_fault') == 'none', 5.0,
               'the fault to clear once good input resumes')
    assert abs(probe.last('race_speed') - SYNC) <= 0.02 * SYNC
    assert all(math.isfinite(v) for v in probe.since('race_speed', t_bad))
    probe.assert_outputs_finite()
    assert node.context.ok()


def test_negative_force_components_are_a_direction_not_a_fault(start_node, probe):
    start_node('C')
    probe.speed = ROTOR_FOR_SYNC
    probe.force = (-2400.0, -3200.0)         # W = 4000 N
    probe.connect()
    probe.wait(lambda: probe.diag_value('synchronized') == 'true', 5.0, 'sync')
    assert float(probe.diag_value('contact_force')) == pytest.approx(4000.0)
    assert probe.diag_value('input_fault') == 'none'


# --- parameters at run time ------------------------------------------------------------------------------------
def set_parameters(probe, parameters, service=f'{NODE_FQN}/set_parameters'):
    from rcl_interfaces.srv import SetParameters
    client = getattr(probe, '_set_client', None)
    if client is None:
        client = probe._set_client = probe.node.create_client(SetParameters, service)
    probe.wait(client.service_is_ready, 10.0, 'the set_parameters service')
    future = client.call_async(SetParameters.Request(parameters=[p.to_parameter_msg() for p in parameters]))
    probe.wait(future.done, 10.0, 'the set_parameters response')
    return future.result().results


def test_runtime_parameters_refused_when_invalid_and_applied_when_valid(start_node, probe):
    from rclpy.parameter import Parameter
    node = start_node('A')
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    for name, value, words in (('ball_count', 2, 'ball_count'), ('publish_rate', 0.0, 'publish_rate'),
                               ('rotor_radius', 0.05, 'rotor_radius'), ('bearing', 'Z', 'bearing'),
                               ('traction_model', 'wet', 'traction_model'), ('step_rate', 'fast', 'type'),
                               ('inner_race_thickness_m', 0.045, 'inner_race_thickness_m')):
        [result] = set_parameters(probe, [Parameter(name, value=value)])
        assert not result.successful, f'{name} = {value!r} was accepted'
        assert words in result.reason, result.reason
    assert node.get_parameter('ball_count').value == 40
    assert node.get_parameter('rotor_radius').value == pytest.approx(ROTOR_RADIUS)
    assert node.bearing.ball_count == 40

    # valid: a new rotor radius changes Omega_sync at once
    [result] = set_parameters(probe, [Parameter('rotor_radius', value=0.030)])
    assert result.successful, result.reason
    expected = ROTOR_FOR_SYNC * 0.030 / R_BORE
    probe.wait(lambda: abs(float(probe.diag_value('sync_speed')) - expected) < 1e-5 * expected, 5.0,
               'the new sync speed')
    # an integer for a double parameter is taken (ros2 param set x 50)
    [result] = set_parameters(probe, [Parameter('publish_rate', value=50)])
    assert result.successful, result.reason
    assert node.get_parameter('publish_rate').value == 50.0
    probe.wait(lambda: probe.diag_value('publish_rate') == '50', 5.0, 'the new publish rate')
    # a bearing change reloads the map in the background; the preset sets every bearing parameter
    [result] = set_parameters(probe, [Parameter('bearing', value='C')])
    assert result.successful, result.reason
    assert node.get_parameter('ball_count').value == 30 and node.get_parameter('has_separator').value is True
    probe.wait(lambda: probe.diag()[2] == 'C' and probe.diag_value('bearing') == 'C'
               and probe.diag_value('map_status') == 'ok', 60.0, 'the node to run bearing C')
    probe.assert_outputs_finite()


# --- simulated time --------------------------------------------------------------------------------------------
def test_use_sim_time_advances_the_model_by_clock(start_node, probe):
    start_node('A', use_sim_time=True)
    probe.speed = ROTOR_FOR_SYNC
    probe.sim_time = 100.0
    probe.sim_step = 0.0005                       # 0.5 ms of sim time per 5 ms feed: 10x slower than real time
    probe.connect()
    model_t0 = float(probe.diag_value('model_time'))
    assert 99.0 < model_t0 < 200.0, model_t0
    probe.force = (4000.0, 0.0)
    t_contact = probe.sim_time
    probe.wait(lambda: probe.sim_time >= t_contact + 0.02, 5.0, '20 ms of sim time')
    probe.sim_step = 0.0                          # the clock stops: so does the model
    t_stop = time.monotonic()
    probe.wait(lambda: len(probe.since('race_speed', t_stop + 0.05)) >= 20, 5.0, 'outputs with the clock stopped')
    frozen = probe.since('race_speed', t_stop + 0.05)
    assert max(frozen) - min(frozen) < 1e-9, 'the model advanced without /clock'
    # about 20 ms of spin-up: far below what the wall time since contact would give
    max_accel = 0.1 * 4000.0 * R_BORE / 2.871e-4
    assert 0.0 < frozen[-1] <= max_accel * 0.03, frozen[-1]
    stamp = probe.last('state').header.stamp
    assert 100.0 <= stamp.sec + stamp.nanosec * 1e-9 < 101.0
    probe.assert_outputs_finite()


def _node_log(probe, level=30):
    """The /rosout lines of bearing_node at ``level`` (30 = WARN) or above, as they arrive."""
    from rcl_interfaces.msg import Log
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
    lines = []
    qos = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    probe.node.create_subscription(Log, '/rosout', lambda m: lines.append(m.msg) if (
        m.name == 'bearing_node' and m.level >= level) else None, qos)
    return lines


def test_sim_clock_going_backwards_starts_a_new_run_and_a_leap_is_one_catch_up(start_node, probe):
    """use_sim_time, /clock at 1000 s and a stall of bearing A heating it; then /clock back to 10 s (a looped
    replay): one WARN, a new run as ~/reset starts one (heat energies and counters cleared, model time on the new
    clock, the race kept turning); then /clock 3 h ahead: one catch-up, no new run; every output finite."""
    warnings = _node_log(probe)
    start_node('A', use_sim_time=True)
    probe.speed = ROTOR_FOR_SYNC
    probe.sim_time = 1000.0
    probe.sim_step = 0.0005                       # 0.5 ms of sim time per 5 ms feed: a catch-up of its own would
    probe.connect()                               # need the node held up for 1 s
    probe.force = (4000.0, 0.0)
    probe.wait(lambda: float(probe.diag_value('heat_energy')) > 500.0 and probe.diag_value('whirl_risk') == 'true',
               10.0, 'the stall to heat the bearing')
    probe.force = (0.0, 0.0)
    t_lift = time.monotonic()
    probe.wait(lambda: first_diag(probe, lambda d: d[3]['contact'] == 'false', t_lift), 10.0, 'the lift-off')
    catchups = int(probe.diag_value('catchups'))
    probe.sim_time = 10.0                          # the replay loops
    probe.wait(lambda: any('went backwards' in w for w in warnings), 5.0, 'the WARN of the clock going back')
    probe.wait(lambda: 10.0 <= float(probe.diag_value('model_time')) < 100.0, 5.0, 'model time on the new clock')
    values = probe.diag()[3]
    assert float(values['heat_energy']) < 50.0 and float(values['contact_heat_energy']) < 50.0
    assert values['whirl_risk'] == 'false' and values['catchups'] == '0'     # counters cleared too
    assert float(values['race_speed']) > 100.0                        # kept turning: no restart from rest
    n = probe.count('race_speed')
    probe.wait(lambda: probe.count('race_speed') > n + 100, 5.0, 'outputs of the new run')
    assert sum('went backwards' in w for w in warnings) == 1           # logged once
    probe.sim_time += 3 * 3600.0                  # a leap of hours
    probe.wait(lambda: float(probe.diag_value('model_time')) > 10000.0, 5.0, 'model time after the leap')
    probe.wait(lambda: probe.diag_value('catchups') == '1', 5.0, 'one catch-up')
    n = probe.count('race_speed')
    probe.wait(lambda: probe.count('race_speed') > n + 100, 5.0, 'outputs after the leap')
    assert probe.diag_value('catchups') == '1' and sum('went backwards' in w for w in warnings) == 1
    assert catchups == 0
    assert abs(probe.last('race_speed')) < 1.0              # 3 h idle: coasted to rest in one exact step
    probe.assert_outputs_finite()


def test_system_clock_jump_does_not_move_the_steady_stepping(start_node, probe, monkeypatch):
    """The system clock of the node's process jumps an hour ahead (NTP) mid-run: the model, on the steady clock,
    goes on as it was (its time, no restart or new run: the heat of the contact keeps adding up), and says nothing
    about it."""
    import types

    from bearing_ros.nodes import bearing_node

    warnings = _node_log(probe)
    start_node('C')
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    probe.force = (4000.0, 0.0)
    probe.wait(lambda: probe.diag_value('contact') == 'true', 5.0, 'the contact')
    model_time, heat = float(probe.diag_value('model_time')), float(probe.diag_value('heat_energy'))
    shim = types.SimpleNamespace(**{name: getattr(time, name) for name in dir(time) if not name.startswith('_')})
    shim.time_ns = lambda: time.time_ns() + 3600 * 1_000_000_000
    shim.time = lambda: time.time() + 3600.0
    monkeypatch.setattr(bearing_node, 'time', shim)
    t_jump = time.monotonic()
    probe.wait(lambda: first_diag(probe, lambda d: float(d[3]['model_time']) > model_time + 2.5, t_jump), 10.0,
               'model time to go on')
    values = probe.diag()[3]
    assert values['model_resets'] == '0' and float(values['heat_energy']) > heat
    assert float(values['model_time']) < model_time + 60.0            # not an hour ahead
    assert not [w for w in warnings if 'clock' in w]
    probe.assert_outputs_finite()


def test_reset_service_clears_heat_whirl_latch_and_counters(start_node, probe):
    """~/reset (std_srvs/Trigger) after a stall of bearing A: heat energy, whirl latch and counters start again,
    without a restart (the node keeps its race speed and keeps publishing)."""
    from std_srvs.srv import Trigger

    start_node('A')
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    t_contact = time.monotonic()
    probe.force = (4000.0, 0.0)
    probe.wait(lambda: probe.diag_value('whirl_risk') == 'true' and float(probe.diag_value('heat_energy')) > 500.0
               and time.monotonic() - t_contact > 0.3, 10.0, 'the stall to heat the bearing')
    probe.force = (0.0, 0.0)                       # lift-off: the latch would clear only after whirl_clear_time
    t_lift = time.monotonic()
    probe.wait(lambda: any(v < 100.0 for v in probe.since('heat_rate', t_lift)), 5.0, 'the lift-off at the node')
    client = probe.node.create_client(Trigger, '/bearing_node/reset')
    probe.wait(lambda: client.service_is_ready(), 10.0, 'the ~/reset service')
    received_before = int(probe.diag_value('inputs_received'))
    future = client.call_async(Trigger.Request())
    probe.wait(lambda: future.done(), 10.0, 'the ~/reset answer')
    assert future.result().success and 'cleared' in future.result().message
    t_reset = time.monotonic()
    after = probe.wait(lambda: first_diag(probe, lambda d: True, since_t=t_reset), 5.0, 'diagnostics after reset')
    values = after[3]
    assert float(values['heat_energy']) < 50.0 and float(values['contact_heat_energy']) < 50.0
    assert values['whirl_risk'] == 'false' and values['contact'] == 'false'
    assert int(values['inputs_received']) < received_before and values['overruns'] == '0'
    assert float(values['race_speed']) > 1000.0                       # the race kept turning: no restart
    n = probe.count('race_speed')
    probe.wait(lambda: probe.count('race_speed') > n + 20, 5.0, 'outputs after the reset')


@pytest.mark.parametrize('bearing', ['A', 'C'])
def test_temperatures_of_a_one_second_touchdown(start_node, probe, bearing):
    """4 kN held for 1 s at Omega_sync 3000 rad/s: bearing A (stalled, ~22 kW inside) heats its inner race by
    30-500 K and goes to WARN or ERROR on temperature; bearing C (synchronised in ~60 ms) by less than 15 K. After
    lift-off the hottest body and the journal cool down (the inner race of A is still fed by its hotter balls)."""
    start_node(bearing)
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    start = {body: probe.last(body) for body in THERMAL_BODIES}           # degrees Celsius
    clearance0 = probe.last('internal_clearance')
    assert 10.0 <= start['inner_race'] <= 30.0 and clearance0 > 1e-6       # ambient 20 C, cold clearance 20 um
    probe.force = (4000.0, 0.0)
    t_contact = time.monotonic()
    probe.wait(lambda: float(probe.diag_value('contact_time', '0')) >= 1.0, 10.0, 'one second of contact')
    probe.force = (0.0, 0.0)
    t_lift = time.monotonic()
    at_lift = {body: probe.last(body) for body in THERMAL_BODIES}
    rise = at_lift['inner_race'] - start['inner_race']
    if bearing == 'A':
        assert 30.0 <= rise <= 500.0, at_lift
        hot = [d for t, d in probe.outputs['diagnostics'] if t > t_contact and d[0] >= 1
               and ('K' in d[1] and 'hottest' in d[1])]
        assert hot, 'no WARN or ERROR on temperature'
        assert min(v for t, v in probe.outputs['internal_clearance'] if t > t_contact) < clearance0
    else:
        assert 0.0 < rise < 15.0, at_lift
    hottest = max(THERMAL_BODIES, key=lambda body: at_lift[body] - start[body])
    probe.wait(lambda: len(probe.since(hottest, t_lift)) > 50, 10.0, 'temperatures after lift-off')
    # the last samples of the contact arrive after t_lift: compare with the highest value since then
    for body in (hottest, 'journal'):
        after = probe.since(body, t_lift)
        assert after[-1] < max(after), (body, after[:3], after[-3:])
    probe.assert_outputs_finite()


def _touchdown_events(probe):
    return [d for _t, d in probe.outputs['touchdowns']]


@pytest.fixture
def event_probe(probe):
    """The probe, also listening on bearing/touchdown_events (reliable, transient local: a late subscriber gets the
    last events)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
    probe.outputs['touchdowns'] = []
    qos = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    probe.node.create_subscription(DiagnosticStatus, 'bearing/touchdown_events', probe._recorder(
        'touchdowns', lambda m: (m.name, m.hardware_id, {kv.key: kv.value for kv in m.values})), qos)
    return probe


def test_two_touchdowns_give_two_events_in_the_life_log(start_node, event_probe, tmp_path):
    """Two contacts (4 kN for 60 feeds, then 6 kN for 30) of bearing C on a simulated clock that the probe steps by 5
    ms a feed (use_sim_time): two events on bearing/touchdown_events with their durations (0.3 s and 0.15 s of
    model time, within a feed of the input timing) and peak forces and cumulative_drops 1 and 2, committed to the
    SQLite life log (read here with plain sqlite3); ~/bearing_replaced starts a new life with the old rows kept."""
    import sqlite3
    from std_srvs.srv import Trigger

    probe = event_probe
    db = tmp_path / 'life.sqlite'
    node = start_node('C', event_db=str(db), log_dir=str(tmp_path / 'runs'), use_sim_time=True)
    probe.speed = ROTOR_FOR_SYNC
    probe.sim_time = 50.0
    probe.sim_step = probe.FEED_PERIOD                # the model time of a feed, whatever the wall clock does
    probe.connect()
    for force, feeds in ((4000.0, 60), (6000.0, 30)):
        n = len(_touchdown_events(probe))
        probe.force = (force, 0.0)
        probe.force_feeds = feeds                     # the force for that many feeds, then 0
        probe.wait(lambda: len(_touchdown_events(probe)) > n, 10.0, 'the touchdown event')
    events = _touchdown_events(probe)
    assert [e[0] for e in events] == ['touchdown 1', 'touchdown 2'] and {e[1] for e in events} == {'C'}
    first, second = (e[2] for e in events)
    assert (first['cumulative_drops'], second['cumulative_drops']) == ('1', '2')
    assert float(first['peak_contact_force_n']) == pytest.approx(4000.0)
    assert float(second['peak_contact_force_n']) == pytest.approx(6000.0)
    assert first['reached_sync'] == 'true' and float(second['cumulative_damage']) > float(first['damage']) > 0.0
    probe.wait(lambda: probe.diag_value('cumulative_drops') == '2', 5.0, 'the totals in the diagnostics')
    assert probe.diag_value('last_touchdown') == '2'
    with sqlite3.connect(db) as con:
        rows = con.execute('SELECT event_id, bearing, life FROM events ORDER BY event_id').fetchall()
    assert rows == [(1, 'C', 1), (2, 'C', 1)]
    client = probe.node.create_client(Trigger, '/bearing_node/bearing_replaced')
    probe.wait(lambda: client.service_is_ready(), 10.0, 'the ~/bearing_replaced service')
    future = client.call_async(Trigger.Request())
    probe.wait(lambda: future.done(), 10.0, 'the answer')
    assert future.result().success and 'life 2' in future.result().message
    probe.wait(lambda: probe.diag_value('cumulative_drops') == '0' and probe.diag_value('life') == '2', 5.0,
               'the new life in the diagnostics')
    with sqlite3.connect(db) as con:
        assert con.execute('SELECT COUNT(*) FROM events').fetchone()[0] == 2        # the old rows stay
    # each duration is model time from the first to the last sample above the contact threshold, as the node timed
    # them: at the last /clock it had (its queue holds one), which is what it recorded as the samples' log times
    # (a loaded machine may deliver a few feeds late, so the input's 59 and 29 feeds are only the order of it)
    start_node.stop(node)
    from bearing_ros.recording.mcap_reader import open_recording
    bags = sorted((tmp_path / 'runs').glob('bearing_*/'))
    force = open_recording(bags[0]).messages('/rotor/contact_force')
    t_s, fx = force.log_ns * 1e-9, force.wrench_force()[1]
    spans = []
    for low, high in ((3000.0, 5000.0), (5000.0, 7000.0)):
        above = t_s[(fx > low) & (fx < high)]
        spans.append(above[-1] - above[0])
    for event, span, feeds in zip((first, second), spans, (59, 29)):
        assert float(event['duration_s']) == pytest.approx(span, abs=1e-6)
        assert 0.5 * feeds * probe.FEED_PERIOD <= span <= 2.0 * feeds * probe.FEED_PERIOD


def _touch_down(probe, force_n=4000.0):
    """One contact of bearing C: the force until the node reports the contact, then lift-off; returns the number
    of touchdown events received before it ended."""
    n = len(_touchdown_events(probe))
    probe.force = (force_n, 0.0)
    t_on = time.monotonic()
    probe.wait(lambda: first_diag(probe, lambda d: d[3].get('contact') == 'true', t_on), 5.0,
               'the contact at the node')
    probe.force = (0.0, 0.0)
    return n


def _rows(db):
    import sqlite3
    with sqlite3.connect(db) as con:
        return con.execute('SELECT event_id, peak_contact_force_n FROM events ORDER BY rowid').fetchall()


def test_life_log_locked_by_another_process_while_two_touchdowns_end(start_node, event_probe, tmp_path):
    """Another process holds an exclusive lock on the life log while two touchdowns end, for longer than a write
    waits for it: each event is published on bearing/touchdown_events at once (while the lock is still held), the
    node WARNs (log and /diagnostics, 2 writes waiting); after the release both rows are committed, in order."""
    from ros_helpers import LockHolder

    probe = event_probe
    db = tmp_path / 'runs' / 'bearing_events.sqlite'
    start_node('C', log_dir=str(tmp_path / 'runs'))
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    holder = LockHolder(db)
    try:
        for k, force in enumerate((4000.0, 6000.0)):
            n = _touch_down(probe, force)
            # well within the 5 s another writer was once waited for (the event came only after that, or never)
            probe.wait(lambda: len(_touchdown_events(probe)) > n, 3.0, f'touchdown event {k + 1} on the topic')
        probe.wait(lambda: probe.diag()[0] >= 1 and 'locked by another connection' in probe.diag()[1]
                   and probe.diag_value('life_log_pending') == '2', 10.0, 'the WARN while the lock is held')
        assert _rows(db) == []                       # nothing committed behind the lock (a reader still reads)
    finally:
        holder.release()
        holder.close()
    probe.wait(lambda: len(_rows(db)) == 2, 10.0, 'both rows committed after the release')
    assert _rows(db) == [(1, 4000.0), (2, 6000.0)]
    assert [e[0] for e in _touchdown_events(probe)] == ['touchdown 1', 'touchdown 2']
    probe.wait(lambda: probe.diag_value('life_log_pending') == '0' and 'locked' not in probe.diag()[1], 10.0,
               'the WARN to clear')


@pytest.mark.parametrize('damage', ['corrupt', 'unreadable'])
def test_unusable_life_log_at_start(start_node, event_probe, tmp_path, damage):
    """A corrupt life log (bytes that are no SQLite file) or an unreadable one (a directory in its place) at start:
    the node starts, WARNs, leaves the file as it is, writes the events to a new log beside it and says where
    (/diagnostics ``life_log``, the problem message); the event is published and committed there."""
    probe = event_probe
    db = tmp_path / 'bearing_events.sqlite'
    if damage == 'corrupt':
        db.write_bytes(b'SQLite format 3\x00' + b'\xff' * 4000)
    else:
        db.mkdir()
    start_node('C', event_db=str(db), log_dir=str(tmp_path / 'runs'))
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    probe.wait(lambda: probe.diag()[0] >= 1 and 'cannot be used' in probe.diag()[1], 5.0, 'the WARN at start')
    written = probe.diag_value('life_log')
    assert written != str(db) and written.startswith(str(tmp_path / 'bearing_events.')) and written in probe.diag()[1]
    n = _touch_down(probe)
    probe.wait(lambda: len(_touchdown_events(probe)) > n, 5.0, 'the touchdown event')
    probe.wait(lambda: _rows(written) and probe.diag_value('life_log_pending') == '0', 5.0,
               'the event committed to the new log')
    assert _rows(written) == [(1, 4000.0)]
    assert db.is_dir() if damage == 'unreadable' else db.read_bytes()[16:] == b'\xff' * 4000


@pytest.mark.parametrize('whirl_speed, direction', [(-300.0, 'backward'), (300.0, 'forward'), (0.0, 'none')])
def test_measured_whirl_direction(start_node, probe, whirl_speed, direction):
    """A contact force turning at -300 rad/s (against the rotor's spin) is detected as backward whirl
    (bearing/whirl_detected true), at +300 rad/s as forward, a fixed direction as none (the 0.1 s of model time it
    takes is tested in test_monitor.py)."""
    from std_msgs.msg import Bool
    detected = []
    probe.node.create_subscription(Bool, 'bearing/whirl_detected', lambda m: detected.append(
        (time.monotonic(), m.data)), 100)
    start_node('A')
    probe.speed = ROTOR_FOR_SYNC
    probe.connect()
    t0 = time.monotonic()

    def turning():
        angle = whirl_speed * (time.monotonic() - t0)
        probe.force = (3000.0 * math.cos(angle), 3000.0 * math.sin(angle))
        return False

    probe.node.create_timer(0.001, turning)
    probe.wait(lambda: time.monotonic() - t0 > 0.1 and probe.diag_value('contact') == 'true'
               and probe.diag_value('whirl_direction') == direction, 5.0, f'whirl_direction {direction}')
    if direction == 'backward':
        probe.wait(lambda: any(value for t, value in detected if t > t0), 5.0, 'bearing/whirl_detected true')
        # the rate of the direction as the node took the samples: its sign and scale, waited for over the periodic
        # diagnostics (a single reading fails when the probe's timer stalled > pi / 300 s just before it: the step
        # between two samples then aliases, as the measurement's docstring says)
        probe.wait(lambda: -600.0 < float(probe.diag_value('whirl_speed')) < -100.0, 5.0,
                   'whirl_speed about -300 rad/s')
    else:
        probe.wait(lambda: len([v for t, v in detected if t > t0 + 0.1]) >= 5, 5.0, 'whirl_detected samples')
        assert not any(v for t, v in detected if t > t0 + 0.1)
