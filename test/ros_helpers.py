"""Helpers shared by the ROS tests: an isolated DDS domain per test and deadline-based waits.

Usage in a test (see test/test_dds_smoke.py)::

    def test_x(ros_context):                 # fixture from conftest.py: own domain, rclpy inited
        node = rclpy.create_node('x', context=ros_context)
        ex = SingleThreadedExecutor(context=ros_context); ex.add_node(node)
        ...
        wait_for(lambda: got, 5.0, executor=ex, what='first message on /topic')

Subprocesses (a node started with ``python -m ...``) get the same domain through
``ros_env(domain_id)`` (a copy of os.environ) or simply by inheriting os.environ while the ``ros_domain`` fixture is
active.
"""
from __future__ import annotations

import itertools
import os
import subprocess
import sys
import time
from typing import Callable, Mapping, MutableMapping

# ROS 2 Jazzy: ROS_LOCALHOST_ONLY is deprecated (librcl warns "Use ROS_AUTOMATIC_DISCOVERY_RANGE and
# ROS_STATIC_PEERS instead"). LOCALHOST keeps discovery on this machine only.
DISCOVERY_RANGE_VAR = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
DISCOVERY_RANGE = 'LOCALHOST'

# DDS maps a domain id to UDP ports 7400 + 250 * id + ...; above 101 they reach Linux's ephemeral
# port range (32768+), and 0 is everybody's default, so tests use 1..101.
DOMAIN_ID_MIN = 1
DOMAIN_ID_MAX = 101

_counter = itertools.count()


def allocate_domain_id() -> int:
    """Return a ROS_DOMAIN_ID in [1, 101] distinct from the previous 100 calls in this process.

    The start point depends on the pid so that two pytest runs at once rarely share a domain.
    """
    span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
    return DOMAIN_ID_MIN + (os.getpid() * 37 + next(_counter)) % span


def ros_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A copy of ``base`` (default os.environ) set up for an isolated, localhost-only DDS domain."""
    env = dict(os.environ if base is None else base)
    apply_ros_env(env, domain_id)
    return env


# Variables that would take a test out of its isolated domain: ROS_LOCALHOST_ONLY is deprecated
# (only adds a warning), static peers / a Fast DDS discovery server would bypass the domain.
UNSET_VARS = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER')


def ros_env_overrides(domain_id: int) -> dict[str, str]:
    """The variables to set for an isolated, localhost-only domain (and UNSET_VARS to remove)."""
    return {'ROS_DOMAIN_ID': str(domain_id), DISCOVERY_RANGE_VAR: DISCOVERY_RANGE}


def apply_ros_env(env: MutableMapping[str, str], domain_id: int) -> None:
    env.update(ros_env_overrides(domain_id))
    for name in UNSET_VARS:
        env.pop(name, None)


def wait_for(predicate: Callable[[], object], timeout_s: float, executor=None, *,
             what: str | None = None, poll_s: float = 0.01):
    """Poll ``predicate`` until it returns something truthy; return that value.

    With an rclpy ``executor`` the waiting is done by ``executor.spin_once`` (so callbacks run while
    we wait); without one, by short sleeps. Raises AssertionError naming ``what`` (or the
    predicate) when ``timeout_s`` elapses first. The predicate is evaluated once more at the
    deadline, so a condition that becomes true during the last spin is not missed.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        step = min(poll_s, remaining)
        if executor is not None:
            executor.spin_once(timeout_sec=step)
        else:
            time.sleep(step)
    value = predicate()
    if value:
        return value
    label = what or getattr(predicate, '__name__', repr(predicate))
    raise AssertionError(f'timed out after {timeout_s:g} s waiting for {label}')


_HOLD_LOCK = ('import sqlite3, sys\n'
              'con = sqlite3.connect(sys.argv[1], isolation_level=None)\n'
              'con.execute("BEGIN EXCLUSIVE")\n'
              'print("locked", flush=True)\n'
              'sys.stdin.readline()\n'
              'con.execute("ROLLBACK")\n'
              'print("released", flush=True)\n')


class LockHolder:
    """Another process holding an exclusive lock (``BEGIN EXCLUSIVE``) on a SQLite file until :meth:`release`."""

    def __init__(self, path):
        self.proc = subprocess.Popen([sys.executable, '-c', _HOLD_LOCK, str(path)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == 'locked'

    def release(self) -> None:
        self.proc.stdin.write('\n')
        self.proc.stdin.flush()
        assert self.proc.stdout.readline().strip() == 'released'
        self.proc.wait(timeout=10)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
