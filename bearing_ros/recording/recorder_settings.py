"""The recorder's settings: its parameters (default, unit, description), their allowed ranges and the values the
recorder works with (ROS-free; :mod:`bearing_ros.nodes.recorder` declares them as node parameters).
"""
from __future__ import annotations

import math
import os
from typing import Any

PARAMETERS = {
    'record': (True, 'bool', 'record every input and output topic and /diagnostics, one rosbag2 bag (MCAP parts) per '
               'run'),
    'log_dir': ('runs/', '', "directory of the recordings (relative to the working directory), one rosbag2 bag "
                "directory per run named bearing_<YYYYmmdd-HHMMSS>/; the environment variable BEARING_ROS_LOG_DIR, "
                "when set, replaces the default"),
    'max_file_duration': (0.0, 's', 'split the run into parts bearing_<stamp>_0.mcap, _1, ... of at most this '
                          'recorded duration, as rosbag2 does (0: no split); allowed 0 or [1, 604800]'),
    'max_file_size': (0, 'bytes', 'split the run into a new part once the file has this many bytes (0: no '
                      'split); allowed 0 or [65536, 2^62]'),
    'max_log_bytes': (0, 'bytes', 'budget of the recordings in log_dir: over it, the oldest closed parts that hold '
                      'no touchdown are deleted first, then, if still over, the oldest closed parts that hold one '
                      '(a WARN; their events stay in the life log); never the part being written; 0: unlimited; '
                      'allowed [0, 2^62]'),
    'record_idle': ('full', '', "what is recorded while no touchdown is open: 'full' (everything), 'decimated' "
                    "(every idle_decimation-th message of each topic) or 'none'; /diagnostics always, and "
                    'pre_trigger_time before each touchdown at full rate'),
    'idle_decimation': (50, 'count', "record_idle 'decimated': one message of each topic in this many while "
                        'idle; allowed [1, 1000000]'),
    'pre_trigger_time': (2.0, 's', "record_idle 'decimated' or 'none': the seconds before each touchdown kept "
                         'at full rate (a ring buffer written when the contact starts); allowed [0, 60]'),
}
IDLE_MODES = ('full', 'decimated', 'none')
MAX_BYTES = 2 ** 62
#: how often (recorded time) the budget of log_dir is checked while recording, besides each closed part, ns
BUDGET_PERIOD_NS = 10_000_000_000
#: the writer's flush period while idle with record_idle 'decimated' or 'none', s. A chunk of a few dozen idle
#: messages every 0.5 s pays a chunk record, a message index record per topic and a chunk index each, and compresses
#: worse: a quarter of a decimated file (docs/recording.md). A kill then loses up to this much of the idle recording
#: (the pre-trigger ring buffer is in memory whatever the period).
IDLE_FLUSH_PERIOD_S = 5.0


class RecorderParameterError(ValueError):
    """A recorder parameter out of range: one line naming the parameter, the value and what is allowed."""


def check_parameter(name: str, value: Any) -> Any:
    """The value of recorder parameter ``name`` as the recorder uses it; RecorderParameterError if out of range."""
    def bad(allowed: str):
        return RecorderParameterError(f"parameter '{name}' = {value!r} is invalid: allowed {allowed}")
    unit = PARAMETERS[name][1]
    if unit == 'bool':
        if not isinstance(value, bool):
            raise bad('true or false')
        return value
    if name == 'log_dir':
        if not isinstance(value, str):
            raise bad('a directory path')
        return value
    if name == 'record_idle':
        if value not in IDLE_MODES:
            raise bad("one of 'full', 'decimated', 'none'")
        return value
    if unit == 's':
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise bad({'max_file_duration': '0 or [1, 604800] s', 'pre_trigger_time': '[0, 60] s'}[name])
        value = float(value)
        if name == 'max_file_duration' and not (value == 0 or 1 <= value <= 604800):
            raise bad('0 (no split) or [1, 604800] s')
        if name == 'pre_trigger_time' and not 0 <= value <= 60:
            raise bad('[0, 60] s')
        return value
    # integers: bytes, counts
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            isinstance(value, float) and not value.is_integer()):
        raise bad({'max_file_size': '0 or [65536, 2^62] bytes', 'max_log_bytes': '[0, 2^62] bytes (0: unlimited)',
                   'idle_decimation': 'an integer in [1, 1000000]'}[name])
    value = int(value)
    if name == 'max_file_size' and not (value == 0 or 65536 <= value <= MAX_BYTES):
        raise bad('0 (no split) or [65536, 2^62] bytes')
    if name == 'max_log_bytes' and not 0 <= value <= MAX_BYTES:
        raise bad('[0, 2^62] bytes (0: unlimited)')
    if name == 'idle_decimation' and not 1 <= value <= 1_000_000:
        raise bad('an integer in [1, 1000000]')
    return value


def coerce_parameter(name: str, value: Any) -> Any:
    """``max_file_duration:=10`` (an integer) for a double parameter, 1e6 for an integer one: the value of the
    declared type (the node's recorder applies it to the start-up overrides; a node's pre-set callback may apply it
    to run-time sets: rclpy concatenates what several pre-set callbacks return, so the recorder adds none)."""
    unit = PARAMETERS[name][1]
    if unit == 's' and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if unit in ('bytes', 'count') and isinstance(value, float) and value.is_integer():
        return int(value)
    return value


#: the environment variable that, when set, replaces the default log_dir ('runs/'), as ROS_LOG_DIR does for ROS logs
LOG_DIR_ENV = 'BEARING_ROS_LOG_DIR'


def default_value(name: str) -> Any:
    """The default of recorder parameter ``name`` (log_dir: ``$BEARING_ROS_LOG_DIR`` when set)."""
    default = PARAMETERS[name][0]
    if name == 'log_dir':
        return os.environ.get(LOG_DIR_ENV) or default
    return default


def default_settings() -> dict[str, Any]:
    """Every recorder parameter at its default."""
    return {name: default_value(name) for name in PARAMETERS}
