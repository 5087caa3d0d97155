"""Unit tests of the ROS-free core of bearing_node (bearing_ros/nodes/monitor.py): no rclpy, no DDS."""
import math

import pytest

from bearing_ros.model.parameters import ParameterError
from bearing_ros.nodes.monitor import (ERROR, OK, WARN, InputGate, ModelRunner, NodeSettings, PredictionResult,
                                       Predictor, WhirlMonitor, bearing_overrides, diagnostic_level, fault_text,
                                       finite, fmt)


def test_monitor_and_map_loader_do_not_import_rclpy():
    import bearing_ros.nodes.map_loader as map_loader
    import bearing_ros.nodes.monitor as monitor
    for module in (monitor, map_loader):
        src = open(module.__file__).read()
        assert 'import rclpy' not in src and 'from rclpy' not in src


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
def gate(**changes):
    return InputGate(NodeSettings().replace(**changes), 0.0)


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


# --- prediction cache ------------------------------------------------------------------------------------------
def test_predictor_caches_and_recomputes():
    calls = []

    def fake(force, speed, sync):
        calls.append((force, speed, sync))
        from types import SimpleNamespace
        return SimpleNamespace(stall_speed_rad_s=None, time_to_sync_s=float('nan') if force > 5000 else 0.1)

    p = Predictor(fake, period_s=0.005)
    assert p(0.0, 4000.0, 0.0, 3000.0) == PredictionResult(None, 0.1)
    p(0.001, 4010.0, 10.0, 3000.0)
    assert len(calls) == 1
    p(0.001, 4100.0, 10.0, 3000.0)        # W changed by more than 1 %
    p(0.010, 4100.0, 10.0, 3000.0)        # period elapsed
    assert len(calls) == 3
    assert p(0.02, 6000.0, 10.0, 3000.0) == PredictionResult(None, None)   # non-finite -> None


# --- whirl rule ------------------------------------------------------------------------------------------------
class FixedPredictor:
    def __init__(self, stall=None, tts=None):
        self.result = PredictionResult(stall, tts)
        self.calls = 0

    def __call__(self, now, force, speed, sync):
        self.calls += 1
        return self.result


def run(monitor, t0, t1, dt, force, speed, sync, locked=False, predictor=None):
    t = t0
    status = None
    while t <= t1 + 1e-12:
        status = monitor.update(t, force, speed, sync, locked, predictor)
        t += dt
    return status


def settings(**changes):
    base = dict(whirl_contact_force=100.0, whirl_min_contact_time=0.05, whirl_time_to_sync_threshold=0.15,
                whirl_clear_time=0.1, sync_tolerance=0.02)
    base.update(changes)
    return NodeSettings().replace(**base)


def test_whirl_stall_predicted_after_min_contact_time():
    m = WhirlMonitor(settings())
    stall = FixedPredictor(stall=1800.0)
    s = run(m, 0.0, 0.04, 0.001, 4000.0, 500.0, 3000.0, predictor=stall)
    assert s.in_contact and not s.sustained and not s.risk and s.stall_predicted
    s = run(m, 0.041, 0.051, 0.001, 4000.0, 600.0, 3000.0, predictor=stall)
    assert s.sustained and s.risk and s.stall_predicted and s.stall_speed_rad_s == 1800.0
    level, message = diagnostic_level(s, [])
    assert level == ERROR and 'stall predicted' in message


def test_whirl_slow_spinup_is_risk_and_fast_is_not():
    slow = WhirlMonitor(settings())
    s = run(slow, 0.0, 0.06, 0.001, 1000.0, 100.0, 3000.0, predictor=FixedPredictor(tts=0.5))
    assert s.risk and not s.stall_predicted
    assert diagnostic_level(s, [])[0] == WARN
    fast = WhirlMonitor(settings())
    s = run(fast, 0.0, 0.06, 0.001, 4000.0, 100.0, 3000.0, predictor=FixedPredictor(tts=0.05))
    assert not s.risk
    assert diagnostic_level(s, []) == (OK, 'contact, race spinning up')


def test_whirl_latched_until_sync():
    m = WhirlMonitor(settings())
    run(m, 0.0, 0.06, 0.001, 1000.0, 100.0, 3000.0, predictor=FixedPredictor(tts=0.5))
    # the remaining time falls below the threshold as the race spins up: still latched
    s = run(m, 0.061, 0.2, 0.001, 1000.0, 2500.0, 3000.0, predictor=FixedPredictor(tts=0.05))
    assert s.risk
    s = m.update(0.201, 1000.0, 2950.0, 3000.0, False, FixedPredictor(tts=0.01))   # within sync_tolerance
    assert s.synchronized and not s.risk
    s = m.update(0.202, 1000.0, 3000.0, 3000.0, True, None)
    assert not s.risk and s.time_to_sync_s == 0.0


def test_whirl_clears_after_contact_ends_with_hysteresis():
    m = WhirlMonitor(settings())
    stall = FixedPredictor(stall=350.0)
    run(m, 0.0, 0.1, 0.001, 200.0 + 1.0, 340.0, 3000.0, predictor=stall)
    assert m.risk
    # a short bounce (gap shorter than the clear time) keeps the session and the risk
    s = run(m, 0.101, 0.15, 0.001, 0.0, 340.0, 3000.0)
    assert s.risk and s.in_contact and not s.touching
    s = run(m, 0.151, 0.16, 0.001, 201.0, 340.0, 3000.0, predictor=stall)
    assert s.risk and s.contact_time_s > 0.15
    s = run(m, 0.161, 0.25, 0.001, 0.0, 339.0, 3000.0)
    assert s.risk                                   # 0.09 s without contact < clear time
    s = run(m, 0.251, 0.262, 0.001, 0.0, 339.0, 3000.0)
    assert not s.risk and not s.in_contact and s.contact_time_s == 0.0
    assert diagnostic_level(s, []) == (OK, 'no contact')


def test_whirl_no_risk_without_rotor_spin_or_prediction_when_not_touching():
    m = WhirlMonitor(settings())
    p = FixedPredictor(stall=10.0)
    s = run(m, 0.0, 0.1, 0.001, 4000.0, 0.0, 0.0, predictor=p)
    assert s.synchronized and not s.risk and p.calls == 0
    s = run(m, 0.2, 0.3, 0.001, 50.0, 0.0, 3000.0, predictor=p)    # below the contact threshold
    assert not s.touching and p.calls == 0 and not s.risk


def test_diagnostic_level_faults_and_problems():
    m = WhirlMonitor(settings())
    s = m.update(0.0, 0.0, 0.0, 3000.0, False, None)
    assert diagnostic_level(s, ['rotor_speed:nan']) == (WARN, 'bad input: rotor_speed:nan')
    assert diagnostic_level(s, [], ['map rebuild failed: x'])[0] == WARN
    assert fault_text([]) == 'none' and fault_text(['a', 'b']) == 'a, b'


# --- model runner ----------------------------------------------------------------------------------------------
class LinearSim:
    """A stand-in transient: dOmega/dt = force (so the sub-step count and input timing are easy to check)."""

    class P:
        rolling_cage_ratio = 0.5

    def __init__(self):
        from types import SimpleNamespace
        self.params = self.P()
        self.state = SimpleNamespace(race_speed_rad_s=0.0)
        self.calls = []

    def advance(self, dt, force, sync):
        from types import SimpleNamespace
        self.calls.append(dt)
        self.state = SimpleNamespace(race_speed_rad_s=self.state.race_speed_rad_s + force * dt)
        return self.state


def test_runner_fixed_substeps_and_remainder():
    sim = LinearSim()
    r = ModelRunner(sim, 5000.0)
    assert r.step_ns == 200_000
    r.advance_to(1_000_000_000, 0.0, 0.0)       # first call anchors
    assert r.advance_to(1_001_000_000, 10.0, 0.0) == 5
    assert r.advance_to(1_001_150_000, 10.0, 0.0) == 0      # less than a sub-step: waits
    assert r.advance_to(1_001_250_000, 10.0, 0.0) == 1
    assert r.time_ns == 1_001_200_000 and r.steps == 6
    assert all(abs(dt - 2e-4) < 1e-15 for dt in sim.calls)
    assert math.isclose(sim.state.race_speed_rad_s, 10.0 * 6 * 2e-4)
    assert math.isclose(r.race_angle, 0.5 * 10.0 * (6 * 2e-4) ** 2) and math.isclose(r.cage_angle,
                                                                                     0.5 * r.race_angle)


def test_runner_catch_up_is_one_exact_step():
    sim = LinearSim()
    r = ModelRunner(sim, 1000.0)
    r.anchor(0)
    taken = r.advance_to(10_000_000_000, 1.0, 0.0, max_steps=100)    # 10 s due, 100 sub-steps allowed
    assert r.catchups == 1 and taken == 101 and len(sim.calls) == 101
    assert math.isclose(sim.calls[0], 9.9) and r.time_ns == 10_000_000_000
    assert math.isclose(sim.state.race_speed_rad_s, 10.0)


def test_runner_with_the_real_model(bearing_maps):
    from bearing_ros.model.transient import BearingTransient
    r = ModelRunner(BearingTransient(bearing_maps['C']), 5000.0)
    r.anchor(0)
    r.advance_to(200_000_000, 4000.0, 3000.0)       # 0.2 s: C reaches sync in about 0.06 s
    assert r.steps == 1000 and r.state.locked
    assert abs(r.state.race_speed_rad_s - 3000.0) < 1.0


def test_finite_and_fmt():
    assert finite(float('nan'), 1.0) == 1.0 and finite(float('inf')) == 0.0 and finite('x') == 0.0
    assert finite(2) == 2.0
    assert fmt(None) == 'none' and fmt(True) == 'true' and fmt(3) == '3' and fmt(1.23456789) == '1.23457'
    assert fmt(float('nan')) == 'none'


def test_node_parameters_cover_every_bearing_field():
    from bearing_ros.model.parameters import BearingParameters
    from bearing_ros.nodes.monitor import NODE_PARAMETERS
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
