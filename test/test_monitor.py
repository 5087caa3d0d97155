"""Unit tests of the ROS-free monitor (bearing_ros/monitor/): settings, input gate, whirl rule, prediction cache,
model stepping, diagnostics. No rclpy, no DDS: the loop's functions are called on their records directly."""
import math

import pytest

from bearing_ros.model.parameters import ParameterError
from bearing_ros.model.transient import TRANSIENT_STATE
from bearing_ros.monitor import ERROR, OK, WARN, Monitor, NodeSettings, bearing_overrides, fault_text, finite, fmt
from bearing_ros.monitor import loop
from bearing_ros.monitor.diagnostics import diagnostic_message, fault_codes
from bearing_ros.monitor.loop import MONITOR_CONFIG, MONITOR_STATE


def test_monitor_and_map_loader_do_not_import_rclpy():
    import pathlib
    import bearing_ros.monitor as monitor
    import bearing_ros.nodes.map_loader as map_loader
    files = list(pathlib.Path(monitor.__file__).parent.glob('*.py')) + [pathlib.Path(map_loader.__file__)]
    for path in files:
        src = path.read_text()
        assert 'import rclpy' not in src and 'from rclpy' not in src, path


# --- settings --------------------------------------------------------------------------------------------------
def test_settings_validate_with_one_line_message():
    s = NodeSettings()
    assert s.replace(step_rate=10000).step_rate == 10000.0
    with pytest.raises(ParameterError, match=r"parameter 'step_rate' = -1 is invalid: allowed \[100, 100000\] Hz"):
        s.replace(step_rate=-1)
    with pytest.raises(ParameterError, match='rotor_radius'):
        s.replace(bore_radius_m=0.035, rotor_radius=0.036)
    with pytest.raises(ParameterError, match='node parameter'):
        s.replace(no_such=1)


def test_int_overrides_become_floats_for_double_fields():
    out = bearing_overrides({'idle_drag_torque_n_m': 0, 'ball_count': 30, 'publish_rate': 200, 'name': 'C',
                             'has_separator': True})
    assert out == {'idle_drag_torque_n_m': 0.0, 'ball_count': 30, 'publish_rate': 200.0, 'name': 'C',
                   'has_separator': True}
    assert isinstance(out['idle_drag_torque_n_m'], float) and isinstance(out['ball_count'], int)


# --- input gate ------------------------------------------------------------------------------------------------
class Gate:
    """The input gate's functions on a monitor record, with the accessors the tests read."""

    def __init__(self, settings):
        self.state = loop.new_monitor_state(293.15)
        self.config = loop.config_from_settings(settings)

    def offer_force(self, fx, fy, stamp_ns, now_s):
        return loop.gate_offer_force(self.state[0], self.config[0], fx, fy, stamp_ns, now_s)

    def offer_speed(self, speed, now_s):
        return loop.gate_offer_speed(self.state[0], self.config[0], speed, now_s)

    def faults(self, now_s):
        return fault_codes(loop.gate_faults(self.state[0], self.config[0], now_s))

    def __getattr__(self, name):
        aliases = {'force_n': 'contact_force_n', 'received': 'inputs_received', 'rejected': 'inputs_rejected'}
        return MONITOR_STATE.get(self.state, aliases.get(name, name))


def gate(**changes):
    return Gate(NodeSettings().replace(**changes))


def test_gate_accepts_and_holds_last_good_value():
    g = gate()
    assert g.offer_force(3000.0, -4000.0, 0, 0.1)      # negative components: a direction, W = 5000
    assert g.force_n == 5000.0
    for bad in (math.nan, math.inf, -math.inf):
        assert not g.offer_force(bad, 0.0, 0, 0.2)
        assert g.force_n == 5000.0
    assert g.faults(0.2) == ['contact_force:nonfinite']
    assert not g.offer_force(1e9, 0.0, 0, 0.3)
    assert not g.offer_force(1e308, 1e308, 0, 0.3)       # hypot overflows to inf
    assert g.force_n == 5000.0 and 'contact_force:absurd' in g.faults(0.3)
    assert g.rejected == 5 and g.received == 6


def test_gate_speed_faults():
    g = gate()
    assert g.offer_speed(3000.0, 0.1)
    for value, code in ((math.nan, 'nonfinite'), (-1.0, 'negative'), (1e7, 'absurd'), (math.inf, 'nonfinite')):
        assert not g.offer_speed(value, 0.2)
        assert f'rotor_speed:{code}' in g.faults(0.2)
        assert g.rotor_speed_rad_s == 3000.0


def test_gate_fault_hold_and_timeout():
    g = gate(fault_hold_time=0.5, input_timeout=0.2)
    g.offer_force(100.0, 0.0, 0, 0.0)
    g.offer_speed(10.0, 0.0)
    g.offer_force(math.nan, 0.0, 0, 0.1)
    assert g.faults(0.15) == ['contact_force:nonfinite']
    g.offer_force(100.0, 0.0, 0, 0.15)
    g.offer_speed(10.0, 0.15)
    assert g.faults(0.3) == ['contact_force:nonfinite']          # held 0.5 s after the bad sample
    g.offer_force(100.0, 0.0, 0, 0.59)
    g.offer_speed(10.0, 0.59)
    assert g.faults(0.61) == []
    assert g.faults(0.9) == ['contact_force:timeout', 'rotor_speed:timeout']
    assert g.force_n == 100.0                                   # held through the timeout
    g.offer_force(200.0, 0.0, 0, 0.95)
    assert g.faults(0.95) == ['rotor_speed:timeout']


def test_gate_timeout_before_first_sample():
    g = gate(input_timeout=0.5)
    assert g.faults(0.4) == []
    assert g.faults(0.6) == ['contact_force:timeout', 'rotor_speed:timeout']


def test_gate_stamp_order():
    g = gate(input_timeout=0.5, fault_hold_time=0.1)
    assert g.offer_force(100.0, 0.0, 2_000_000_000, 0.0)
    assert not g.offer_force(200.0, 0.0, 1_000_000_000, 0.01)     # older stamp: rejected
    assert g.force_n == 100.0 and g.faults(0.01) == ['contact_force:stamp_order']
    assert g.offer_force(300.0, 0.0, 2_000_000_000, 0.02)         # equal stamp is not out of order
    assert g.offer_force(400.0, 0.0, 0, 0.03)                     # unstamped: not ordered
    # a publisher restarted with an earlier clock: after input_timeout of only old stamps its sequence is taken
    t = 0.04
    while t < 0.6:
        g.offer_force(500.0, 0.0, 1_000_000_000 + int(t * 1e9), t)
        t += 0.05
    assert g.force_n == 500.0


# --- whirl rule and prediction cache ---------------------------------------------------------------------------
class Rule:
    """The monitor's evaluation (faults, whirl rule, level) at given inputs and race state, on a real map. With
    ``fixed`` = (stall or None, time to sync or None) the prediction cache is seeded with that prediction and never
    expires, so the rule sees exactly it."""

    def __init__(self, amap, settings, fixed=None):
        self.monitor = Monitor(amap, settings)
        self.fixed = fixed
        if fixed is not None:
            MONITOR_CONFIG.set(self.monitor.config, 'predictor_period_s', 1e9)
            MONITOR_CONFIG.set(self.monitor.config, 'predictor_force_tolerance', 1e9)
            MONITOR_CONFIG.set(self.monitor.config, 'predictor_sync_tolerance', 1e9)

    def update(self, t, force, speed, sync, locked=False):
        mon = self.monitor
        st = MONITOR_STATE
        st.set(mon.state, 'contact_force_n', float(force))
        st.set(mon.state, 'last_force_s', float(t))
        st.set(mon.state, 'last_speed_s', float(t))
        rotor = sync * mon.params.bore_radius_m / mon.settings.rotor_radius
        st.set(mon.state, 'rotor_speed_rad_s', float(rotor))
        TRANSIENT_STATE.set(mon.model, 'race_speed_rad_s', float(speed))
        TRANSIENT_STATE.set(mon.model, 'locked', bool(locked))
        if self.fixed is not None and not st.get(mon.state, 'cache_valid'):
            stall, tts = self.fixed
            for name, value in (('cache_valid', True), ('cache_time_s', float(t)), ('cache_force_n', float(force)),
                                ('cache_sync_rad_s', float(sync)), ('cache_stall_known', stall is not None),
                                ('cache_stall_speed_rad_s', float(stall or 0.0)),
                                ('cache_sync_time_known', tts is not None),
                                ('cache_time_to_sync_s', float(tts or 0.0))):
                st.set(mon.state, name, value)
        loop.evaluate(mon.model[0], mon.state[0], mon.tables, mon.constants, mon.thermal, mon.config[0],
                      int(round(t * 1e9)))
        return Status(st.as_dict(mon.state))


class Status(dict):
    __getattr__ = dict.__getitem__

    @property
    def risk(self):
        return self['whirl_risk']


def run(rule, t0, t1, dt, force, speed, sync, locked=False):
    t = t0
    status = None
    while t <= t1 + 1e-12:
        status = rule.update(t, force, speed, sync, locked)
        t += dt
    return status


def settings(**changes):
    base = dict(whirl_contact_force=100.0, whirl_min_contact_time=0.05, whirl_time_to_sync_threshold=0.15,
                whirl_clear_time=0.1, sync_tolerance=0.02, input_timeout=100.0)
    base.update(changes)
    return NodeSettings().replace(**base)


def level_and_message(status, problems=()):
    return status['level'], diagnostic_message(status, problems)


def test_prediction_is_cached_and_recomputed(bearing_maps):
    rule = Rule(bearing_maps['A'], settings())
    times = []
    for t, force in ((0.0, 4000.0), (0.001, 4010.0), (0.002, 4100.0), (0.010, 4100.0)):
        rule.update(t, force, 500.0, 3000.0)
        times.append(MONITOR_STATE.get(rule.monitor.state, 'cache_time_s'))
    # 4010 N within 1 % of 4000 N and 1 ms later: cached; 4100 N: recomputed; 10 ms: the 5 ms period elapsed
    assert times == [0.0, 0.0, 0.002, 0.010]
    s = rule.update(0.011, 4100.0, 500.0, 3000.0)
    assert s.stall_known and 1400.0 < s.stall_speed_rad_s < 1800.0     # bearing A stalls near 1574 rad/s


def test_whirl_stall_predicted_after_min_contact_time(bearing_maps):
    m = Rule(bearing_maps['A'], settings(), fixed=(1800.0, None))
    s = run(m, 0.0, 0.04, 0.001, 4000.0, 500.0, 3000.0)
    assert s.in_contact and not s.sustained and not s.risk and s.stall_predicted
    s = run(m, 0.041, 0.051, 0.001, 4000.0, 600.0, 3000.0)
    assert s.sustained and s.risk and s.stall_predicted and s.stall_speed_rad_s == 1800.0
    level, message = level_and_message(s)
    assert level == ERROR and 'stall predicted' in message


def test_whirl_slow_spinup_is_risk_and_fast_is_not(bearing_maps):
    slow = Rule(bearing_maps['A'], settings(), fixed=(None, 0.5))
    s = run(slow, 0.0, 0.06, 0.001, 1000.0, 100.0, 3000.0)
    assert s.risk and not s.stall_predicted
    assert s.level == WARN
    fast = Rule(bearing_maps['A'], settings(), fixed=(None, 0.05))
    s = run(fast, 0.0, 0.06, 0.001, 4000.0, 100.0, 3000.0)
    assert not s.risk
    assert level_and_message(s) == (OK, 'contact, race spinning up')


def test_whirl_latched_until_sync(bearing_maps):
    m = Rule(bearing_maps['A'], settings(), fixed=(None, 0.5))
    run(m, 0.0, 0.06, 0.001, 1000.0, 100.0, 3000.0)
    # the remaining time falls below the threshold as the race spins up: still latched
    MONITOR_STATE.set(m.monitor.state, 'cache_time_to_sync_s', 0.05)
    s = run(m, 0.061, 0.2, 0.001, 1000.0, 2500.0, 3000.0)
    assert s.risk
    s = m.update(0.201, 1000.0, 2950.0, 3000.0)          # within sync_tolerance
    assert s.synchronized and not s.risk
    s = m.update(0.202, 1000.0, 3000.0, 3000.0, locked=True)
    assert not s.risk and s.sync_time_known and s.time_to_sync_s == 0.0


def test_whirl_clears_after_contact_ends_with_hysteresis(bearing_maps):
    m = Rule(bearing_maps['A'], settings(), fixed=(350.0, None))
    s = run(m, 0.0, 0.1, 0.001, 200.0 + 1.0, 340.0, 3000.0)
    assert s.risk
    # a short bounce (gap shorter than the clear time) keeps the session and the risk
    s = run(m, 0.101, 0.15, 0.001, 0.0, 340.0, 3000.0)
    assert s.risk and s.in_contact and not s.touching
    s = run(m, 0.151, 0.16, 0.001, 201.0, 340.0, 3000.0)
    assert s.risk and s.contact_time_s > 0.15
    s = run(m, 0.161, 0.25, 0.001, 0.0, 339.0, 3000.0)
    assert s.risk                                   # 0.09 s without contact < clear time
    s = run(m, 0.251, 0.262, 0.001, 0.0, 339.0, 3000.0)
    assert not s.risk and not s.in_contact and s.contact_time_s == 0.0
    assert level_and_message(s) == (OK, 'no contact')


def test_whirl_no_risk_without_rotor_spin_or_prediction_when_not_touching(bearing_maps):
    m = Rule(bearing_maps['A'], settings())
    s = run(m, 0.0, 0.1, 0.001, 4000.0, 0.0, 0.0)
    assert s.synchronized and not s.risk and not MONITOR_STATE.get(m.monitor.state, 'cache_valid')
    s = run(m, 0.2, 0.3, 0.001, 50.0, 0.0, 3000.0)    # below the contact threshold: no prediction asked
    assert not s.touching and not s.risk and not MONITOR_STATE.get(m.monitor.state, 'cache_valid')


def test_diagnostic_level_faults_and_problems(bearing_maps):
    m = Rule(bearing_maps['A'], settings())
    s = m.update(0.0, 0.0, 0.0, 3000.0)
    assert level_and_message(s) == (OK, 'no contact')
    loop.gate_offer_speed(m.monitor.state[0], m.monitor.config[0], math.nan, 0.0)
    s = m.update(0.001, 0.0, 0.0, 3000.0)
    assert level_and_message(s) == (WARN, 'bad input: rotor_speed:nonfinite')
    m.monitor.set_external_level(WARN)
    s = m.update(1.5, 0.0, 0.0, 3000.0)            # the fault has expired; the problem keeps WARN
    assert level_and_message(s, ['map rebuild failed: x']) == (WARN, 'map rebuild failed: x')
    assert fault_text([]) == 'none' and fault_text(['a', 'b']) == 'a, b'


# --- model stepping ---------------------------------------------------------------------------------------------
def stepper(amap, step_rate=5000.0):
    monitor = Monitor(amap, NodeSettings().replace(step_rate=step_rate, rotor_radius=amap.params.rotor_radius_m))
    return monitor


def advance(monitor, t_ns, force, rotor_speed, max_steps=1000):
    MONITOR_STATE.set(monitor.state, 'contact_force_n', float(force))
    MONITOR_STATE.set(monitor.state, 'rotor_speed_rad_s', float(rotor_speed))
    return loop.advance_to(monitor.model[0], monitor.state[0], monitor.tables, monitor.constants, monitor.thermal,
                           monitor.config[0], t_ns, max_steps)


def test_runner_fixed_substeps_and_remainder(bearing_maps):
    m = stepper(bearing_maps['C'])
    assert m.step_ns == 200_000
    advance(m, 1_000_000_000, 0.0, 0.0)              # first call anchors
    assert advance(m, 1_001_000_000, 4000.0, 3000.0) == 5
    assert advance(m, 1_001_150_000, 4000.0, 3000.0) == 0      # less than a sub-step: waits
    assert advance(m, 1_001_250_000, 4000.0, 3000.0) == 1
    assert m.get('clock_ns') == 1_001_200_000 and m.get('steps') == 6
    # the same 6 sub-steps of the model, called directly
    from bearing_ros.model.transient import BearingTransient
    sim = BearingTransient(bearing_maps['C'])
    sync = 3000.0 * bearing_maps['C'].params.rotor_radius_m / bearing_maps['C'].params.bore_radius_m
    angle, omega = 0.0, 0.0
    for _ in range(6):
        state = sim.advance(2e-4, 4000.0, sync)
        angle += 0.5 * (omega + state.race_speed_rad_s) * 2e-4
        omega = state.race_speed_rad_s
    assert m.model_value('race_speed_rad_s') == state.race_speed_rad_s > 0.0
    assert m.get('race_angle_rad') == angle
    assert m.get('cage_angle_rad') == pytest.approx(angle * bearing_maps['C'].params.rolling_cage_ratio)


def test_runner_catch_up_is_one_exact_step(bearing_maps):
    m = stepper(bearing_maps['C'], step_rate=1000.0)
    advance(m, 0, 0.0, 0.0)
    taken = advance(m, 10_000_000_000, 4000.0, 3000.0, max_steps=100)    # 10 s due, 100 sub-steps allowed
    assert m.get('catchups') == 1 and taken == 101 and m.get('clock_ns') == 10_000_000_000
    assert m.model_value('locked')                                       # C synchronises within 0.1 s


def test_runner_with_the_real_model(bearing_maps):
    m = stepper(bearing_maps['C'])
    advance(m, 0, 0.0, 0.0)
    advance(m, 200_000_000, 4000.0, 3065.7)         # 0.2 s: C reaches sync in about 0.06 s
    assert m.get('steps') == 1000 and m.model_value('locked')
    sync = 3065.7 * bearing_maps['C'].params.rotor_radius_m / bearing_maps['C'].params.bore_radius_m
    assert abs(m.model_value('race_speed_rad_s') - sync) < 1.0


def test_finite_and_fmt():
    assert finite(float('nan'), 1.0) == 1.0 and finite(float('inf')) == 0.0 and finite('x') == 0.0
    assert finite(2) == 2.0
    assert fmt(None) == 'none' and fmt(True) == 'true' and fmt(3) == '3' and fmt(1.23456789) == '1.23457'
    assert fmt(float('nan')) == 'none'


def test_node_parameters_cover_every_bearing_field():
    from bearing_ros.model.parameters import BearingParameters
    from bearing_ros.monitor import NODE_PARAMETERS
    assert not set(NODE_PARAMETERS) & set(BearingParameters.field_specs())
    for name, (default, spec) in NODE_PARAMETERS.items():
        if default is not None:
            assert spec.check(name, default) == default


# --- map loader ------------------------------------------------------------------------------------------------
def test_map_loader_loads_in_the_background_newest_request_wins(bearing_maps):
    from ros_helpers import wait_for

    from bearing_ros.model.parameters import preset
    from bearing_ros.nodes.map_loader import MapLoader, is_cached, load_map
    bearing_maps['A'], bearing_maps['C']
    assert is_cached(preset('A')) and load_map(preset('C')).params.name == 'C'
    loader = MapLoader()
    try:
        assert loader.take() is None
        loader.request(preset('A'))
        loader.request(preset('C'))
        params, amap, error = wait_for(loader.take, 30.0, what='a map from the loader')
        assert error is None and amap is not None
        if params.name == 'A':          # the thread took A before C was requested: C follows
            params, amap, error = wait_for(loader.take, 30.0, what='the newer map')
        assert params.name == 'C' and amap.params.has_separator
        wait_for(lambda: not loader.busy, 5.0, what='the loader to go idle')
    finally:
        loader.close()


def test_the_heat_of_a_touchdown_is_stored_or_lost_in_the_thermal_network(bearing_maps):
    """Bearing A, 4 kN for 1 s then 1 s off, through the monitor's events: every joule the race model dissipated
    went into the network (1e-9), and heat in = heat stored + heat lost to ambient (1e-6 of the input)."""
    from bearing_ros.model.thermal import ThermalNetwork
    amap = bearing_maps['A']
    params = amap.params
    monitor = Monitor(amap, NodeSettings().replace(rotor_radius=params.rotor_radius_m))
    monitor.restart_clock(0, 0)
    rotor = 3000.0 * params.bore_radius_m / params.rotor_radius_m
    for t in range(0, 2_000_000_000, 1_000_000):
        monitor.on_force(t, 4000.0 if 100_000_000 <= t < 1_100_000_000 else 0.0, 0.0, 0)
        monitor.on_speed(t + 1000, rotor)
    heat_in = monitor.get('heat_into_network_j')
    made = monitor.model_value('heat_energy_j') + monitor.model_value('contact_heat_energy_j')
    assert heat_in > 20e3 and heat_in == pytest.approx(made, rel=1e-9)
    capacity = ThermalNetwork(params).capacity_j_k
    stored = sum(c * (t - params.ambient_temperature_k) for c, t in zip(capacity, monitor.get('temperature_k')))
    assert abs(stored + monitor.get('heat_to_ambient_j') - heat_in) <= 1e-6 * heat_in
    level, message, values = monitor.diagnostics()
    assert float(values['temperature_balls']) > float(values['temperature_inner_race']) > 330.0
    assert values['thermal_seizure_risk'] == 'true' and float(values['internal_clearance']) < 0.0


@pytest.mark.parametrize('whirl_speed, direction', [(-300.0, -1), (300.0, 1), (0.0, 0)])
def test_measured_whirl_is_detected_within_a_tenth_of_a_second(bearing_maps, whirl_speed, direction):
    """1 kHz force samples turning at `whirl_speed` (model time): the direction is known, and backward whirl
    detected, within 0.1 s of the contact; the measured speed is the turning rate."""
    monitor = Monitor(bearing_maps['A'], NodeSettings())
    monitor.restart_clock(0, 0)
    detected_at = None
    for k in range(300):
        t = k * 1_000_000
        angle = whirl_speed * t * 1e-9
        monitor.on_force(t, 3000.0 * math.cos(angle), 3000.0 * math.sin(angle), 0)
        if t == 100_000_000:
            assert monitor.get('whirl_direction') == direction
        if detected_at is None and monitor.get('whirl_detected'):
            detected_at = t
    assert monitor.get('whirl_speed_rad_s') == pytest.approx(whirl_speed, abs=1e-6)
    if direction < 0:
        assert detected_at is not None and detected_at <= 100_000_000
    else:
        assert detected_at is None


def test_monitor_publishes_the_locked_race_heat(bearing_maps):
    """Issue 11, heat after sync: bearing B at 4 kN reaches sync (3000 rad/s) in about 0.11 s and stays locked; while
    locked the monitor publishes heat_rate = the map's locked heat (the friction the bearing needs x the bore's
    surface speed, > 20 kW), no contact heat, splits it into the network with the locked split, and counts it in
    the heat energy and the touchdown's heat."""
    from bearing_ros.monitor.loop import OUTPUT_ROW
    amap = bearing_maps['B']
    params = amap.params
    monitor = Monitor(amap, NodeSettings().replace(rotor_radius=params.rotor_radius_m))
    monitor.restart_clock(0, 0)
    rotor = 3000.0 * params.bore_radius_m / params.rotor_radius_m           # Omega_sync = 3000 rad/s
    ratio, locked_heat, (inner, balls, outer) = amap.locked_point(3000.0, 4000.0)
    assert 0.5 < ratio < 1.0 and locked_heat > 20e3
    assert locked_heat == pytest.approx(ratio * params.rotor_race_friction * 4000.0 * params.bore_radius_m * 3000.0)
    published, energies = [], []
    for t in range(0, 600_000_000, 1_000_000):
        monitor.on_force(t, 4000.0 if t < 400_000_000 else 0.0, 0.0, 0)
        monitor.on_speed(t + 1000, rotor)
        row = dict(zip(OUTPUT_ROW.names, monitor.output()))
        if 150_000_000 <= t < 400_000_000:
            assert monitor.model_value('locked') and row['race_speed_rad_s'] == pytest.approx(3000.0)
            published.append(row['heat_rate_w'])
            assert row['contact_heat_rate_w'] == 0.0
            energies.append((t, monitor.model_value('heat_energy_j')))
            internal = monitor.get('heat_inner_w') + monitor.get('heat_balls_w') + monitor.get('heat_outer_w')
            assert monitor.get('heat_journal_w') == 0.0
            assert internal == pytest.approx(locked_heat, rel=1e-9)
            assert monitor.get('heat_balls_w') == pytest.approx(balls * locked_heat, rel=1e-9)
            assert monitor.get('heat_inner_w') == pytest.approx(inner * locked_heat, rel=1e-9)
    assert min(published) > 0.0
    assert published == pytest.approx([locked_heat] * len(published), rel=1e-9)
    (t0, e0), (t1, e1) = energies[0], energies[-1]
    assert e1 - e0 == pytest.approx(locked_heat * (t1 - t0) * 1e-9, rel=1e-6)
    assert monitor.get('touchdowns') == 1 and not monitor.get('touchdown_active')
    assert monitor.get('touchdown_heat_j') > locked_heat * 0.25              # 0.29 s locked of the 0.4 s contact


def test_loading_the_compiled_loop_changes_no_state(model_maps):
    """Monitor.load_compiled (replay_offline calls it before its timed pipeline) runs the offline loop on no events:
    the race and monitor records are what they were, and a replay after it gives the rows of one without it."""
    import numpy as np

    from bearing_ros.monitor.monitor import Events
    settings = NodeSettings()
    t = np.arange(1, 2001, dtype=np.int64) * 1_000_000
    events = Events.merge(t, t, np.full(2000, 4000.0), np.zeros(2000), t, np.full(2000, 3065.7))
    plain = Monitor(model_maps['A'], settings)
    loaded = Monitor(model_maps['A'], settings)
    before = repr((TRANSIENT_STATE.as_dict(loaded.model), MONITOR_STATE.as_dict(loaded.state)))   # NaN-aware
    loaded.load_compiled()
    assert repr((TRANSIENT_STATE.as_dict(loaded.model), MONITOR_STATE.as_dict(loaded.state))) == before
    a, b = plain.replay(events), loaded.replay(events)
    assert a.rows.keys() == b.rows.keys() and all(np.array_equal(a.rows[k], b.rows[k]) for k in a.rows)
    assert len(a.rows['time_ns']) > 100


# --- the model's validity (issue 25) ------------------------------------------------------------------------------
def _touchdown(monitor, bearing_params, scenario, rate_hz=1000.0):
    """Feed ``scenario`` (recording.scenario.Touchdown) at ``rate_hz``; the monitor record at every evaluation."""
    import numpy as np
    t = np.arange(0.0, scenario.duration, 1.0 / rate_hz)
    fx, fy = scenario.force_xy(t)
    rotor = 3000.0 * bearing_params.bore_radius_m / monitor.settings.rotor_radius
    monitor.restart_clock(0, 0)
    states = []
    for tk, x, y in zip(t, fx, fy):
        t_ns = int(round(tk * 1e9))
        actions = monitor.on_speed(t_ns, rotor) | monitor.on_force(t_ns + 1000, float(x), float(y), 0)
        if actions & loop.PUBLISH:
            states.append(dict(MONITOR_STATE.as_dict(monitor.state), locked=monitor.model_value('locked')))
    return states


def test_a_bearing_c_touchdown_that_reaches_sync_stays_valid(bearing_maps):
    """Bearing C, the 6 kN impact and 0.6 s at 4 kN: it reaches sync (locked) and every evaluation of the touchdown
    is valid (sliding and locked cells with solutions, clearance left, below the material limit); the touchdown's
    record says 0 s outside validity and no first reason."""
    from bearing_ros.monitor.touchdown import touchdown_fields
    from bearing_ros.recording.scenario import Touchdown
    amap = bearing_maps['C']
    monitor = Monitor(amap, settings(input_timeout=1.0))
    states = _touchdown(monitor, amap.params, Touchdown(duration=1.2, drop_at=0.2, contact_s=0.6))
    assert monitor.get('reached_sync') and sum(s['locked'] for s in states) > 100
    assert len(states) > 1000 and {s['validity'] for s in states} == {loop.VALID}
    assert monitor.get('invalid_ns') == 0 and not monitor.get('first_invalid_known')
    assert monitor.get('touchdowns') == 1
    fields = touchdown_fields(MONITOR_STATE.as_dict(monitor.state), amap.params)
    assert fields['outside_validity_time_s'] == 0.0 and fields['first_invalid_reason'] == ''
    level, message, values = monitor.diagnostics()
    assert values['model_validity'] == 'valid' and values['outside_validity'] == 'none'
    assert "outside the model's validity" not in message


def test_state_validity_outside_map_and_material_limit(bearing_maps):
    """Above the map's top force (20 kN) the state is outside_map; with a material limit of 310 K a touchdown's
    heat takes the balls past it (material_limit, which outranks the map). The level is not changed by validity:
    a stall under sustained contact is still ERROR, with the validity named in the message and a key."""
    amap = bearing_maps['A']
    monitor = Monitor(amap, settings(max_contact_force=1e5))
    monitor.restart_clock(0, 0)
    rotor = 3000.0 * amap.params.bore_radius_m / monitor.settings.rotor_radius
    for k in range(1, 4):                     # 3 ms: the heat has not yet taken a body past the material limit
        monitor.on_speed(k * 1_000_000, rotor)
        monitor.on_force(k * 1_000_000 + 1000, 25000.0, 0.0, 0)
    assert loop.VALIDITY_NAMES[monitor.get('validity')] == 'outside_map'
    assert monitor.validity()[1].startswith('W 25000 N')
    hot = amap.params.replace(material_limit_temperature_k=310.0)
    from bearing_ros.model.accel_map import AccelerationMap
    cool = AccelerationMap(hot, amap.speeds, amap.forces, amap.arrays())
    monitor = Monitor(cool, settings())
    monitor.restart_clock(0, 0)
    names = set()
    for k in range(1, 400):
        if (monitor.on_speed(k * 1_000_000, rotor) | monitor.on_force(k * 1_000_000 + 1000, 4000.0, 0.0, 0)) & \
                loop.VALIDITY:
            names.add(monitor.validity()[0])
    assert 'material_limit' in names and monitor.validity()[0] == 'material_limit'
    assert 'above the material limit 310 K' in monitor.validity()[1]
    level, message, values = monitor.diagnostics()
    assert level == ERROR and (monitor.get('stalled') or monitor.get('stall_predicted'))
    assert "outside the model's validity (material_limit)" in message
    assert values['model_validity'] == 'material_limit' and 'heat_rate' in values['outside_validity']
    assert monitor.get('invalid_ns') > 0 and monitor.get('first_invalid_known')
    monitor.reset_run()
    assert monitor.get('invalid_ns') == 0 and not monitor.get('first_invalid_known')


# --- the model clock: backwards (a looped replay), leaps forward, system time jumps -----------------------------
def _monitor_of_a(bearing_maps):
    """A monitor of bearing A with the default node settings, its parameters, and the rotor speed (rad/s) of
    Omega_sync = 3000 rad/s."""
    amap = bearing_maps['A']
    params = amap.params
    monitor = Monitor(amap, NodeSettings().replace(rotor_radius=params.rotor_radius_m))
    return monitor, params, 3000.0 * params.bore_radius_m / params.rotor_radius_m


def _drive(monitor, source, t_from_ns, t_to_ns, force_n=0.0, rotor_rad_s=0.0, offset_ns=0, step_ns=1_000_000):
    """1 kHz force and speed samples and a tick every 10 ms from ``t_from_ns`` to ``t_to_ns`` on clock ``source``;
    returns the OR of every action and the output rows (time, race speed, heat rate, thermal, temperatures)."""
    actions, rows = 0, []
    for k, t in enumerate(range(t_from_ns, t_to_ns, step_ns)):
        actions |= monitor.on_force(t, force_n, 0.0, 0, True, source, offset_ns)
        actions |= monitor.on_speed(t + 1000, rotor_rad_s, True, source, offset_ns)
        if k % 10 == 9:
            actions |= monitor.on_tick(t + 2000, source, offset_ns)
        row = monitor.output()
        rows.append(row)
    return actions, rows


def _finite_rows(rows):
    return all(math.isfinite(v) for row in rows for v in row if isinstance(v, float))


def test_clock_going_backwards_starts_a_new_run_once(bearing_maps):
    """ROS time at 1000 s with a touchdown in progress, then /clock back to 10 s (a looped replay): one NEW_RUN (and
    the touchdown ended with the old run, start <= end), the heat energies and counters cleared as by reset_run, the
    race and the temperatures kept; after it no negative step or duration (sub-steps and contact time only grow),
    every output finite, the thermal outputs due again at once, and the next touchdown timed on the new clock."""
    monitor, params, rotor = _monitor_of_a(bearing_maps)
    ros = loop.ROS_CLOCK
    actions, rows = _drive(monitor, ros, 1000_000_000_000, 1000_500_000_000, 4000.0, rotor)
    assert not actions & (loop.NEW_RUN | loop.CLOCK_RESTARTED)            # the first reading is no restart
    assert monitor.get('touchdown_active') and monitor.model_value('heat_energy_j') > 1000.0
    speed, temperatures = monitor.model_value('race_speed_rad_s'), list(monitor.get('temperature_k'))
    back = monitor.on_force(10_000_000_000, 4000.0, 0.0, 0, True, ros, 0)
    assert back & loop.NEW_RUN and back & loop.TOUCHDOWN
    assert 1000e9 <= monitor.get('touchdown_start_ns') <= monitor.get('touchdown_end_ns') <= 1000.5e9
    assert monitor.get('touchdowns') == 1 and monitor.get('heat_into_network_j') > 1000.0
    assert monitor.model_value('heat_energy_j') < 50.0 and monitor.get('inputs_received') == 1
    assert monitor.model_value('race_speed_rad_s') == pytest.approx(speed, rel=0.01)
    assert list(monitor.get('temperature_k')) == pytest.approx(temperatures, rel=1e-3)
    assert monitor.get('steps') <= 2 and monitor.get('clock_ns') <= 10_000_000_000 + monitor.step_ns
    assert monitor.get('catchups') == 0
    # the new run: force off for 0.3 s, then a touchdown of 0.2 s, on the new clock
    history, thermal_at = [], None
    for t in range(10_001_000_000, 11_000_000_000, 1_000_000):
        force = 4000.0 if 10_300_000_000 <= t < 10_500_000_000 else 0.0
        a = monitor.on_force(t, force, 0.0, 0, True, ros, 0) | monitor.on_speed(t + 1000, rotor, True, ros, 0)
        assert not a & loop.NEW_RUN, t
        if thermal_at is None and a & loop.THERMAL:
            thermal_at = t
        history.append((monitor.get('steps'), monitor.get('contact_ns'), monitor.get('whirl_risk_ns'),
                        monitor.get('clock_ns')))
        rows.append(monitor.output())
    for before, after in zip(history, history[1:]):
        assert all(b <= a for b, a in zip(before, after)), (before, after)
    assert thermal_at is not None and thermal_at < 10_000_000_000 + 2 * monitor.settings.publish_rate ** -1 * 1e9
    assert monitor.get('touchdowns') == 2 and monitor.get('catchups') == 0
    assert 10.3e9 <= monitor.get('touchdown_start_ns') <= monitor.get('touchdown_end_ns') < 10.5e9
    assert _finite_rows(rows)


def test_a_forward_leap_of_hours_is_one_bounded_catch_up(bearing_maps):
    """/clock leaps 3 h ahead while the race spins down: one catch-up (the excess in one exact step: at most
    max_steps + 2 sub-steps of work, whatever the leap), the clock at the new time, the race and the thermal
    network where 3 h take them (coasted to rest, at ambient within 1 K), every output finite, no new run."""
    monitor, params, rotor = _monitor_of_a(bearing_maps)
    ros = loop.ROS_CLOCK
    _, rows = _drive(monitor, ros, 100_000_000_000, 101_000_000_000, 4000.0, rotor)
    _, more = _drive(monitor, ros, 101_000_000_000, 101_200_000_000, 0.0, rotor)
    assert max(monitor.get('temperature_k')) > params.ambient_temperature_k + 20.0
    steps, leap = monitor.get('steps'), 3 * 3600 * 1_000_000_000
    actions = monitor.on_tick(101_200_000_000 + leap, ros, 0)
    assert not actions & loop.NEW_RUN and actions & loop.PUBLISH
    assert monitor.get('catchups') == 1
    assert monitor.get('steps') - steps <= MONITOR_CONFIG.get(monitor.config, 'max_steps') + 2
    assert monitor.get('clock_ns') == pytest.approx(101_200_000_000 + leap, abs=monitor.step_ns)
    assert abs(monitor.model_value('race_speed_rad_s')) < 1.0
    assert max(monitor.get('temperature_k')) - params.ambient_temperature_k < 1.0
    _, after = _drive(monitor, ros, 101_201_000_000 + leap, 101_300_000_000 + leap, 0.0, rotor)
    assert monitor.get('catchups') == 1 and _finite_rows(rows + more + after)


def test_system_time_jumps_do_not_move_the_steady_clock_stepping(bearing_maps):
    """On the steady clock the grid offset (system minus steady time) is the one read at start: a node whose
    system clock is stepped by NTP keeps passing it, and a changed offset later changes nothing either (it is read
    only when the clock restarts): the same sub-steps, outputs and grid as a run without the jump."""
    amap = bearing_maps['C']
    settings = NodeSettings().replace(rotor_radius=amap.params.rotor_radius_m)
    rotor = 3000.0 * amap.params.bore_radius_m / amap.params.rotor_radius_m
    steady, offset = loop.STEADY_CLOCK, 1_797_000_000_123_456_789
    runs = []
    for jump_ns in (0, 3600 * 1_000_000_000):
        monitor = Monitor(amap, settings)
        _, rows = _drive(monitor, steady, 5_000_000_000, 5_500_000_000, 4000.0, rotor, offset)
        _, more = _drive(monitor, steady, 5_500_000_000, 6_000_000_000, 0.0, rotor, offset + jump_ns)
        runs.append((monitor.get('steps'), monitor.get('clock_ns'), monitor.get('catchups'), rows + more))
    (steps0, clock0, catchups0, rows0), (steps1, clock1, catchups1, rows1) = runs
    assert (steps1, clock1, catchups1) == (steps0, clock0, 0) and rows1 == rows0
    assert (clock0 + offset) % monitor.step_ns == 0                  # the grid of the recordings' clock
