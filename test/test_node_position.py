"""bearing_node with ``contact_source:=position`` over real DDS (issue 23): the contact force from the journal's
position, and bad position samples rejected, held and named, the node alive. Each test on its own domain; every
wait a condition with a deadline."""
from __future__ import annotations

import math

import pytest

from test_node_topics import (ROTOR_FOR_SYNC, SYNC, Probe, first_diag, inject_bad_input,  # noqa: F401
                              start_node)                          # (a fixture)

pytestmark = pytest.mark.ros


class PositionProbe(Probe):
    """The probe of test_node_topics feeding rotor/position (PointStamped, m) instead of rotor/contact_force."""

    def __init__(self, context):
        from geometry_msgs.msg import PointStamped
        super().__init__(context)
        self.feed_force = False                    # no contact_force: the position is the contact
        self._PointStamped = PointStamped
        self.pub_position = self.node.create_publisher(PointStamped, 'rotor/position', 10)
        self.position = (0.0, 0.0)
        self.feed_position = True
        self.bad_position: tuple | None = None     # (x, y, stamp offset s) published instead of the good value
        self.bad_position_bytes: bytes | None = None
        self.node.create_timer(self.FEED_PERIOD, self._feed_position)

    def _feed_position(self):
        if not self.feed_position:
            return
        bad = self.bad_left > 0
        msg = self._PointStamped()
        x, y = self.position
        offset = 0.0
        if bad and self.bad_position is not None:
            x, y, offset = self.bad_position
        stamp = self.node.get_clock().now().nanoseconds + int(offset * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        msg.header.frame_id = 'bearing'
        msg.point.x, msg.point.y = x, y
        self.pub_position.publish(self.bad_position_bytes if bad and self.bad_position_bytes is not None else msg)

    def connect(self):
        self.wait(lambda: self.pub_position.get_subscription_count() >= 1
                  and self.pub_speed.get_subscription_count() >= 1, 15.0, 'the node to subscribe to the inputs')
        self.wait(lambda: self.outputs['state'] and self.outputs['diagnostics'], 15.0, 'first outputs')
        self.wait(lambda: int(self.diag()[3].get('inputs_received', '0')) >= 2
                  and self.diag()[3].get('input_fault') == 'none', 10.0, 'inputs to reach the node')


@pytest.fixture
def position_probe(ros_context):
    p = PositionProbe(ros_context)
    yield p
    p.close()


def resting_position_m(bearing: str, force_n: float) -> float:
    """|r| of a journal pressed into bearing ``bearing``'s bore by ``force_n`` (the static contact chain)."""
    from bearing_ros.model.parameters import preset
    from bearing_ros.model.rotor_contact import penetration_m
    params = preset(bearing)
    return params.rotor_race_clearance_m + penetration_m(params, force_n)


def test_a_position_node_takes_its_contact_force_from_the_orbit(start_node, position_probe):  # noqa: F811
    """The journal held 4 kN deep into C's bore, at the bottom: the node's contact force is 4 kN (the contact law;
    within the thermal growth of the clearance over the test), C reaches sync, no fault; rotor/contact_force is not
    subscribed."""
    node = start_node('C', contact_source='position')
    position_probe.speed = ROTOR_FOR_SYNC
    position_probe.position = (0.0, -resting_position_m('C', 4000.0))
    position_probe.connect()
    assert position_probe.pub_force.get_subscription_count() == 0
    state = position_probe.wait(lambda: first_diag(position_probe, lambda d: d[3].get('synchronized') == 'true'),
                                10.0, 'C to reach sync on the estimated force')
    assert float(state[3]['contact_force']) == pytest.approx(4000.0, rel=0.05)
    assert state[3]['input_fault'] == 'none'
    assert node.context.ok()


BAD_POSITIONS = {
    'position_nan': (dict(bad_position=(math.nan, 0.0, 0.0)), 'rotor_position:nonfinite'),
    'position_inf': (dict(bad_position=(0.0, -math.inf, 0.0)), 'rotor_position:nonfinite'),
    'position_one_metre': (dict(bad_position=(0.0, -1.0, 0.0)), 'rotor_position:absurd'),
    'position_stamp_out_of_order': (dict(bad_position=(0.0, -0.0008, -10.0)), 'rotor_position:stamp_order'),
    'position_stops': (dict(feed_position=False), 'rotor_position:timeout'),
    # bytes that do not decode as a PointStamped
    'position_malformed': (dict(bad_position_bytes=b'\x00\x01\x00\x00\x07\x00'), 'rotor_position:malformed'),
}


@pytest.mark.parametrize('kind', sorted(BAD_POSITIONS))
def test_bad_position_is_rejected_held_and_reported(start_node, position_probe, kind):  # noqa: F811
    changes, code = BAD_POSITIONS[kind]
    probe = position_probe
    node = start_node('C', contact_source='position', input_timeout=0.3, fault_hold_time=0.5)
    probe.speed = ROTOR_FOR_SYNC
    probe.position = (0.0, -resting_position_m('C', 4000.0))
    probe.connect()
    probe.wait(lambda: probe.diag()[0] == 0 and probe.diag_value('synchronized') == 'true', 10.0,
               'a healthy synchronised baseline')
    held = float(probe.diag_value('contact_force'))
    t_bad, values = inject_bad_input(probe, changes, code)
    # held: the model kept the last good contact (the estimate drifts only with the clearance's thermal growth)
    assert float(values['contact_force']) == pytest.approx(held, rel=0.02)
    assert abs(float(values['sync_speed']) - SYNC) < 1e-6 * SYNC
    n = probe.count('state')
    probe.wait(lambda: probe.count('state') >= n + 20, 5.0, 'outputs after the bad input')
    probe.feed_position = True
    probe.wait(lambda: probe.diag()[0] == 0 and probe.diag_value('input_fault') == 'none', 5.0,
               'the fault to clear once good input resumes')
    assert all(math.isfinite(v) for v in probe.since('race_speed', t_bad))
    probe.assert_outputs_finite()
    assert node.context.ok()
