"""Smoke test of the ROS plumbing: a real rclpy publisher/subscriber round trip over Fast DDS.

Runs on the test's own ROS_DOMAIN_ID with localhost-only discovery (``ros_context`` fixture) and waits
on conditions with deadlines, never on fixed sleeps.
"""
import os

import pytest

from ros_helpers import DISCOVERY_RANGE, DISCOVERY_RANGE_VAR, wait_for

pytestmark = pytest.mark.ros


def test_float64_round_trip(ros_context, ros_domain):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
    from std_msgs.msg import Float64

    assert os.environ['ROS_DOMAIN_ID'] == str(ros_domain)
    assert os.environ[DISCOVERY_RANGE_VAR] == DISCOVERY_RANGE
    assert ros_context.get_domain_id() == ros_domain

    qos = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.VOLATILE)
    pub_node = rclpy.create_node('smoke_pub', context=ros_context)
    sub_node = rclpy.create_node('smoke_sub', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    try:
        received = []
        sub_node.create_subscription(Float64, 'smoke/value', lambda m: received.append(m.data), qos)
        pub = pub_node.create_publisher(Float64, 'smoke/value', qos)
        executor.add_node(pub_node)
        executor.add_node(sub_node)

        wait_for(lambda: pub.get_subscription_count() >= 1, 10.0, executor,
                 what='the subscriber to be matched with the publisher')

        # Discovery can lag matching on the subscriber side: republish until something arrives.
        value = 4000.25

        def arrived():
            if not received:
                pub.publish(Float64(data=value))
            return received

        wait_for(arrived, 10.0, executor, what='a Float64 on smoke/value', poll_s=0.05)
        assert received[0] == value
    finally:
        executor.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()


def test_wait_for_times_out_with_message():
    with pytest.raises(AssertionError, match='timed out after 0.05 s waiting for the impossible'):
        wait_for(lambda: False, 0.05, what='the impossible')


def test_wait_for_returns_value():
    assert wait_for(lambda: 42, 0.01) == 42
