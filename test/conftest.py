"""Shared pytest fixtures. rclpy is imported lazily so that the ROS-free tests never need it.

Helpers (wait_for, ros_env, allocate_domain_id) live in test/ros_helpers.py: ``from ros_helpers import
wait_for`` (test/ is on sys.path through pytest.ini).
"""
from __future__ import annotations

import pytest

from ros_helpers import UNSET_VARS, allocate_domain_id, ros_env_overrides


@pytest.fixture(autouse=True)
def own_log_dir(tmp_path, monkeypatch):
    """Every test's nodes record (and keep their life log) in a directory of the test's own: a bearing's life,
    counts and flags never leak from one test into another, or into the checkout's runs/."""
    monkeypatch.setenv('BEARING_ROS_LOG_DIR', str(tmp_path / 'runs'))


@pytest.fixture
def ros_domain(monkeypatch) -> int:
    """Give this test its own ROS_DOMAIN_ID (1..101) with localhost-only discovery, in os.environ.

    Must be set before rclpy.init: rcl reads both variables when a context is initialised.
    Subprocesses started by the test inherit them. Restored after the test. Returns the id.
    """
    domain_id = allocate_domain_id()
    for name, value in ros_env_overrides(domain_id).items():
        monkeypatch.setenv(name, value)
    for name in UNSET_VARS:
        monkeypatch.delenv(name, raising=False)
    return domain_id


@pytest.fixture
def ros_context(ros_domain):
    """An initialised rclpy Context of its own on the test's domain; shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


@pytest.fixture(scope="session", autouse=True)
def _recordings_in_a_temporary_directory(tmp_path_factory):
    """Nodes started by the tests record into a session temp dir, not the checkout's runs/ (tests that check
    recording set log_dir themselves)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("BEARING_ROS_LOG_DIR", str(tmp_path_factory.mktemp("runs")))
    yield
    mp.undo()


class _MapCache(dict):
    """bearing letter -> AccelerationMap, built on first use (build_map's disk cache, $BEARING_ROS_CACHE_DIR, makes
    later sessions fast). One per session, behind both map fixtures."""

    def __missing__(self, letter):
        from bearing_ros.model.accel_map import build_map
        from bearing_ros.model.parameters import preset
        amap = build_map(preset(letter))
        self[letter] = amap
        return amap

    def build(self, letters):
        for letter in letters:
            self[letter]
        return self


@pytest.fixture(scope='session')
def bearing_maps():
    """Acceleration maps of the preset bearings, ``bearing_maps['A']``; each built once per session on first use (and
    cached on disk, in $BEARING_ROS_CACHE_DIR), so nodes started by the tests load them in well under a second."""
    return _MapCache()


@pytest.fixture(scope='session')
def model_maps(bearing_maps):
    """The same maps as ``bearing_maps`` (the same object), with A-D built up front: some tests only need the disk
    cache filled for the processes they start."""
    return bearing_maps.build('ABCD')
