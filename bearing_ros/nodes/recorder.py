"""The rclpy side of recording: takes a node's inputs and outputs to the ROS-free MCAP writer.

Integration into a node::

    self._recorder = rec = NodeRecorder(self)      # declares `record` (default true) and `log_dir` ('runs/')
    self._pub_speed = rec.publisher(self.create_publisher(Float64, 'bearing/race_speed', OUTPUT_QOS))
    self._record_speed = rec.input(Float64, 'rotor/speed')   # record(data, log_time_ns), from the callback
    ...
    values.update(rec.diagnostic_values()); problems += rec.problems()    # diagnostics
    rec.close()                                                            # in destroy_node

A wrapped publisher publishes first and records after, and the node records each input at the end of its callback
(with the time its model took the input at as the log time), so recording adds nothing to the latency from an input
to the outputs it causes. An input from a ``raw=True`` subscription is recorded as the CDR bytes that arrived; a
recorded output is serialised once (``rclpy.serialization.serialize_message``) and those bytes are both published
and recorded. Either way the cost is an append to the in-memory chunk; the writer's thread compresses and writes
once per ``flush_period_s``. ``log_time`` is the node's recording clock (``clock_ns``: by default the system clock,
or the ROS clock under ``use_sim_time`` once /clock runs); ``publish_time`` is ``header.stamp`` for types with a
header.

The channel QoS (``offered_qos_profiles``) is what rosbag2 records: the publishers' QoS as the ROS graph reports
it, read when the topic's first message is recorded (the publisher is known then); the node's own QoS when the
graph has none. One bag per run, ``<log_dir>/bearing_<YYYYmmdd-HHMMSS>/`` with ``metadata.yaml`` and the file
``bearing_<YYYYmmdd-HHMMSS>_0.mcap``, as rosbag2 lays it out (local time of the start; ``-2``,
``-3``... if taken; ``$BEARING_ROS_LOG_DIR`` replaces the default ``runs/``, as ROS_LOG_DIR does for ROS
logs), with a ``bearing_ros`` metadata record (node, bearing parameters, node settings) that the
offline replay uses. ``record`` and ``log_dir`` can be changed at run time: ``record:=false`` closes the file,
``true`` starts a new one, a new ``log_dir`` starts a new file there.

Failures (the directory cannot be created, disk full, the file deleted) never raise into the node: the recorder
stops, ``problems()`` names the failure (the node turns it into a WARN in /diagnostics) and monitoring goes on.

When a run starts, the bags of killed recorders in log_dir (no metadata.yaml, no writer holding their files) are
made readable (:func:`recover_killed_bags`), then the ``max_log_bytes`` budget is applied
(:func:`enforce_log_budget`).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import threading
from collections import deque
import socket
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any, Callable

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from bearing_ros.recording import qos as qos_mod
from bearing_ros.recording.cdr import read_header_stamp
from bearing_ros.recording.mcap_reader import RecordingError, bag_files
from bearing_ros.recording.mcap_recover import file_in_use, file_stats, finish_file
from bearing_ros.recording.mcap_writer import McapWriter, bag_metadata_file_text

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


def _parameter_type(unit: str) -> int:
    return {'bool': ParameterType.PARAMETER_BOOL, 's': ParameterType.PARAMETER_DOUBLE,
            'bytes': ParameterType.PARAMETER_INTEGER, 'count': ParameterType.PARAMETER_INTEGER}.get(
        unit, ParameterType.PARAMETER_STRING)


def coerce_parameter(name: str, value: Any) -> Any:
    """``max_file_duration:=10`` (an integer) for a double parameter, 1e6 for an integer one: the value of the
    declared type (the recorder applies it to the node's start-up overrides; a node's pre-set callback may apply it
    to run-time sets: rclpy concatenates what several pre-set callbacks return, so the recorder adds none)."""
    unit = PARAMETERS[name][1]
    if unit == 's' and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if unit in ('bytes', 'count') and isinstance(value, float) and value.is_integer():
        return int(value)
    return value


LOG_DIR_ENV = 'BEARING_ROS_LOG_DIR'
FILE_PREFIX = 'bearing_'


def type_name_of(msg_type) -> str:
    """'pkg/msg/Type' of an rclpy message class."""
    parts = msg_type.__module__.split('.')
    return f'{parts[0]}/{parts[1]}/{msg_type.__name__}'


def _has_header(msg_type) -> bool:
    fields = msg_type.get_fields_and_field_types() if hasattr(msg_type, 'get_fields_and_field_types') else {}
    first = next(iter(fields.items()), None)
    return first is not None and first[0] == 'header' and first[1] == 'std_msgs/Header'


def qos_dict(profile) -> dict:
    """An rclpy QoSProfile as the profile dict of :mod:`bearing_ros.recording.qos`."""
    def dur(d):
        return qos_mod.duration(getattr(d, 'nanoseconds', None))
    return qos_mod.profile(
        history=qos_mod.HISTORY.get(int(profile.history), 'unknown'), depth=int(profile.depth),
        reliability=qos_mod.RELIABILITY.get(int(profile.reliability), 'unknown'),
        durability=qos_mod.DURABILITY.get(int(profile.durability), 'unknown'),
        deadline=dur(profile.deadline), lifespan=dur(profile.lifespan),
        liveliness=qos_mod.LIVELINESS.get(int(profile.liveliness), 'unknown'),
        liveliness_lease_duration=dur(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def run_path(log_dir: str | os.PathLike, start: datetime | None = None) -> Path:
    """The first file of a new bag directory, as rosbag2 lays a bag out: ``<log_dir>/bearing_<YYYYmmdd-HHMMSS>/
    bearing_<YYYYmmdd-HHMMSS>_0.mcap`` (the first free name; ``-2``, ``-3``... when taken). The directory gets its
    ``metadata.yaml`` when the recording closes."""
    stamp = (start or datetime.now()).strftime('%Y%m%d-%H%M%S')
    name = f'{FILE_PREFIX}{stamp}'
    k = 2
    while (Path(log_dir) / name).exists():
        name = f'{FILE_PREFIX}{stamp}-{k}'
        k += 1
    return Path(log_dir) / name / f'{name}_0.mcap'


@dataclasses.dataclass
class _Entry:
    name: str                 # resolved topic name
    msg_type: Any
    type_name: str
    has_header: bool
    qos: Any                  # the node's own QoS profile of the endpoint (fallback for the channel metadata)
    handle: Any = None        # the writer's Topic of the current file
    always: bool = False      # recorded whatever record_idle says (/diagnostics)
    idle_count: int = 0       # messages of this topic since the last one kept while idle (decimated)


class RecordingPublisher:
    """A Publisher that records what it publishes (after publishing). Everything else is the Publisher's."""

    __slots__ = ('_pub', '_record', '_entry')

    def __init__(self, pub, recorder: 'NodeRecorder', entry: _Entry):
        self._pub = pub
        self._record = recorder._record
        self._entry = entry

    def publish(self, msg) -> None:
        """Publish ``msg`` (a message, or its CDR bytes) and record what was sent."""
        if self._entry.handle is None:          # not recording: rclpy converts and serialises in C
            self._pub.publish(msg)
            return
        if isinstance(msg, bytes):
            data, typed = msg, None
        else:
            data, typed = serialize_message(msg), msg    # serialised once: the bytes sent are the bytes recorded
        self._pub.publish(data)
        self._record(self._entry, data, None, typed)

    def __getattr__(self, name):
        return getattr(self._pub, name)


class NodeRecorder:
    """Records a node's inputs and outputs (module docstring). Create it after the node's own state, before its
    publishers and subscriptions; it declares the parameters of :data:`PARAMETERS` (``record``, ``log_dir``, the
    split, budget and idle settings) and raises RecorderParameterError (one line) for a value out of range."""

    def __init__(self, node, info: Callable[[], dict] | None = None, flush_period_s: float = 0.5,
                 clock_ns: Callable[[], int] | None = None, on_part_deleted: Callable[[LogPart], None] | None = None):
        """``clock_ns``: the log time of what is recorded without one (outputs, tapped inputs), ns; default the
        system clock, or the ROS clock under use_sim_time once it runs. ``on_part_deleted(part)``: called (from the
        budget's thread) for each part the budget deletes that held a touchdown or whose contents were not known."""
        self._node = node
        self._on_part_deleted = on_part_deleted
        self._info = info
        self._clock_ns = clock_ns
        self._flush_period_s = flush_period_s
        self._entries: list[_Entry] = []
        self._writer: McapWriter | None = None
        self._error: str | None = None
        self.path: Path | None = None          # the part being written (the last one once closed)
        self.files: list[Path] = []            # every part written, in order
        self.deleted: list[Path] = []          # parts the max_log_bytes budget deleted
        self._clock = node.get_clock()
        self._pending_change = None
        self._sim_time = False
        self._contact = False
        # parts of the current bag
        self._lock = threading.Lock()          # _parts, _closers
        self._parts: list[dict] = []           # closed parts: McapWriter.part_stats() + index, contact, touchdowns
        self._closers: list[threading.Thread] = []
        self._bag: Path | None = None
        self._part = 0
        self._part_t0: int | None = None
        self._part_contact = False
        self._part_touchdowns = 0
        # idle recording
        self._ring: deque = deque()            # (log ns, entry, data, publish ns) of the last pre_trigger_time
        self.idle_skipped = 0                  # idle messages not recorded (decimated away, or out of the ring)
        # budget
        self._budget_lock = threading.Lock()
        self._budget_problem: str | None = None
        self._budget_over = 0                  # bytes over max_log_bytes after the last pass
        self.touchdown_parts_deleted = 0       # parts with touchdowns (or not known) the budget deleted, this run
        self._touchdown_part_last: Path | None = None
        self._budget_next_ns = 0
        self._cfg: dict[str, Any] = {}
        overrides = getattr(node, '_parameter_overrides', None)
        overrides = overrides if isinstance(overrides, dict) else {}
        for name, (default, unit, description) in PARAMETERS.items():
            if name == 'log_dir':
                default = os.environ.get(LOG_DIR_ENV) or default
            if name in overrides:
                given = overrides[name].value
                value = coerce_parameter(name, given)
                check_parameter(name, value)
                if value is not given:
                    overrides[name] = Parameter(name, value=value)
            if not node.has_parameter(name):
                try:
                    node.declare_parameter(name, default, ParameterDescriptor(
                        name=name, description=description, type=_parameter_type(unit)))
                except Exception as exc:  # noqa: BLE001 - rclpy's InvalidParameter*Exception: one line
                    reason = getattr(exc, 'reason', None) or str(exc).replace('\n', ' ')
                    raise RecorderParameterError(f"parameter '{name}' is invalid: {reason}") from None
            self._cfg[name] = check_parameter(name, coerce_parameter(name, node.get_parameter(name).value))
        self._record_on = bool(self._cfg['record'])
        self._log_dir = str(self._cfg['log_dir'])
        self._apply_cfg()
        self._update_sim_time()
        node.add_on_set_parameters_callback(self._validate_parameters)
        node.add_post_set_parameters_callback(self._on_parameters)
        if self._record_on:
            self.start()

    def _apply_cfg(self) -> None:
        """The settings as the hot path reads them."""
        cfg = self._cfg
        self._idle_mode = None if cfg['record_idle'] == 'full' else cfg['record_idle']
        self._decimation = int(cfg['idle_decimation'])
        self._pre_ns = int(round(cfg['pre_trigger_time'] * 1e9))
        self._split_ns = int(round(cfg['max_file_duration'] * 1e9))
        self._split_bytes = int(cfg['max_file_size'])
        self._budget_bytes = int(cfg['max_log_bytes'])

    def _flush_period_now(self) -> float:
        """The writer's flush period, s: the node's while a touchdown is open or everything is recorded, at least
        :data:`IDLE_FLUSH_PERIOD_S` while idle with record_idle 'decimated' or 'none'."""
        if self._idle_mode is not None and not self._contact:
            return max(self._flush_period_s, IDLE_FLUSH_PERIOD_S)
        return self._flush_period_s

    def _apply_flush_period(self) -> None:
        writer = self._writer
        if writer is not None and writer.flush_period_s != self._flush_period_now():
            writer.set_flush_period(self._flush_period_now())

    # --- wiring ------------------------------------------------------------------------------------------------
    def _add_entry(self, name: str, msg_type, qos) -> _Entry:
        entry = _Entry(name, msg_type, type_name_of(msg_type), _has_header(msg_type), qos)
        entry.always = entry.type_name == 'diagnostic_msgs/msg/DiagnosticArray'
        self._entries.append(entry)
        if self._writer is not None:
            self._register(self._writer, entry)
        return entry

    def publisher(self, pub) -> RecordingPublisher:
        """Wrap a publisher of the node: its messages are recorded on its (resolved) topic."""
        return RecordingPublisher(pub, self, self._add_entry(pub.topic_name, pub.msg_type, pub.qos_profile))

    def input(self, msg_type, topic: str, qos=None) -> Callable[[Any, int | None], None]:
        """For a node that records its inputs itself: ``record(msg_or_bytes, log_time_ns)`` (None: now), called
        after the sample was processed, with the time the node took it at. The publish time recorded is that log
        time too: the sender's header stamp may be zero (``ros2 topic pub``) or on another clock, and the
        EventsExecutor passes no message info with its source timestamp."""
        entry = self._add_entry(self._node.resolve_topic_name(topic), msg_type, qos)
        record = self._record

        def record_input(msg, t_ns: int | None) -> None:
            if entry.handle is not None:
                record(entry, msg, t_ns, as_input=True)
        return record_input

    # --- files -------------------------------------------------------------------------------------------------
    def _metadata(self) -> dict[str, str]:
        node = self._node
        meta = {'format': 'bearing_ros recording 1', 'node': node.get_fully_qualified_name(),
                'namespace': node.get_namespace(), 'start_time': datetime.now().astimezone().isoformat(),
                'host': socket.gethostname(), 'ros_distro': os.environ.get('ROS_DISTRO', 'jazzy')}
        params = getattr(node, 'bearing', None)
        settings = getattr(node, 'settings', None)
        if params is not None:
            meta['bearing'] = json.dumps(params.to_mapping(), sort_keys=True)
        if settings is not None and dataclasses.is_dataclass(settings):
            meta['settings'] = json.dumps(dataclasses.asdict(settings), sort_keys=True)
        if self._info is not None:
            meta.update({k: v if isinstance(v, str) else json.dumps(v) for k, v in self._info().items()})
        meta['part'] = str(self._part)
        meta['record_idle'] = self._cfg['record_idle']
        return meta

    def _register(self, writer: McapWriter, entry: _Entry) -> None:
        previous = entry.handle
        entry.handle = writer.add_topic(entry.name, entry.type_name,
                                        previous.offered_qos_profiles if previous is not None else None)

    def _open(self, path: Path) -> McapWriter | None:
        """A new part's writer (None, with the error set, if it cannot be opened)."""
        try:
            writer = McapWriter(path, flush_period_s=self._flush_period_now(),
                                metadata={'bearing_ros': self._metadata()}, on_error=self._writer_failed)
        except Exception as exc:  # noqa: BLE001 - the recorder must never stop the node
            self._set_error(f'cannot record to {path.parent}: {exc}')
            return None
        if writer.error is not None:
            self._set_error(writer.error)
            writer.close()
            return None
        return writer

    def start(self) -> Path | None:
        """Open a new bag in log_dir (closing the current one). None (and ``problems()``) if it cannot."""
        self.stop()
        self._error = None
        self._budget_problem = None
        self._budget_over = 0
        self.touchdown_parts_deleted = 0
        self._touchdown_part_last = None
        self._part = 0
        try:
            path = run_path(self._log_dir)
        except Exception as exc:  # noqa: BLE001
            self._set_error(f'cannot record to {self._log_dir}: {exc}')
            return None
        writer = self._open(path)
        if writer is None:
            return None
        for entry in self._entries:
            entry.handle = None
            self._register(writer, entry)
            entry.idle_count = 0
        with self._lock:
            self._parts = []
        self._bag = path.parent
        self._part_t0 = None
        self._part_contact = self._contact
        self._part_touchdowns = 0
        self._ring.clear()
        self._writer = writer
        self.path = path
        self.files.append(path)
        self._log(f'recording to {path}')
        self._budget_next_ns = 0
        threading.Thread(target=self._start_pass, args=(self._log_dir, path.parent), name='recording-recover',
                         daemon=True).start()
        return path

    def _start_pass(self, log_dir: str, bag: Path) -> None:
        """When a run starts: the bags of killed recorders in log_dir made readable (:func:`recover_killed_bags`),
        then the budget."""
        with self._budget_lock:
            try:
                recover_killed_bags(log_dir, current_bag=bag, log=self._log)
            except Exception as exc:  # noqa: BLE001 - never into the node
                self._log(f'recording: recovering the bags of killed recorders in {log_dir} failed: {exc}', 'error')
        if self._budget_bytes:
            self.enforce_budget()

    def _part_info(self) -> dict:
        return {'index': self._part, 'contact': bool(self._part_contact), 'touchdowns': self._part_touchdowns}

    @staticmethod
    def _part_custom_data(info: dict) -> dict[str, str]:
        return {'bearing_ros.contact': 'true' if info['contact'] else 'false',
                'bearing_ros.touchdowns': str(info['touchdowns'])}

    def _finish_part(self, writer: McapWriter, info: dict) -> tuple[dict, str | None]:
        """Close a part: its ``bearing_ros_part`` record and rosbag2 custom data say whether it holds a touchdown."""
        writer.custom_data = self._part_custom_data(info)
        writer.queue_metadata('bearing_ros_part', {'part': str(info['index']), **{
            k.split('.', 1)[1]: v for k, v in writer.custom_data.items()}, 'record_idle': self._cfg['record_idle']})
        error = writer.close()
        stats = writer.part_stats()
        stats.update(info)
        return stats, error

    def _split(self) -> bool:
        """Close the part being written (in a thread: the node's callback only opens the next one) and go on in
        ``<bag>_<k+1>.mcap``."""
        old = self._writer
        info = self._part_info()
        self._part += 1
        path = self._bag / f'{self._bag.name}_{self._part}.mcap'
        writer = self._open(path)
        if writer is None:
            self._part -= 1
            self.stop()
            return False
        for entry in self._entries:
            self._register(writer, entry)
        self._writer = writer
        self.path = path
        self.files.append(path)
        self._part_t0 = None
        self._part_contact = self._contact
        self._part_touchdowns = 0
        thread = threading.Thread(target=self._close_part, args=(old, info), name=f'close:{old.path.name}',
                                  daemon=True)
        with self._lock:
            self._closers = [t for t in self._closers if t.is_alive()] + [thread]
        thread.start()
        return True

    def _close_part(self, writer: McapWriter, info: dict) -> None:
        try:
            stats, error = self._finish_part(writer, info)
            with self._lock:
                self._parts.append(stats)
                self._parts.sort(key=lambda p: p['index'])
            if error:
                self._set_error(error)
            if self._budget_bytes:
                self.enforce_budget()
        except Exception as exc:  # noqa: BLE001 - a closing thread must not die silently
            self._set_error(f'closing {writer.path} failed: {exc}')

    def _join_closers(self) -> None:
        with self._lock:
            closers, self._closers = self._closers, []
        for t in closers:
            if t is not threading.current_thread():
                t.join(timeout=30.0)

    def stop(self) -> None:
        if self._pending_change is not None and self._writer is not None:
            self._note_change()
        writer, self._writer = self._writer, None
        for entry in self._entries:
            entry.handle = None
        self._ring.clear()
        if writer is None:
            self._join_closers()
            return
        stats, error = self._finish_part(writer, self._part_info())
        self._join_closers()
        with self._lock:
            parts = sorted(self._parts + [stats], key=lambda p: p['index'])
            self._parts = []
        bag = writer.path.parent
        if error is None:
            try:
                (bag / 'metadata.yaml').write_text(bag_metadata_file_text(
                    [_public(p) for p in parts], writer.ros_distro, _bag_custom_data(parts)))
            except OSError as exc:
                error = f'cannot write {bag / "metadata.yaml"}: {exc.strerror or exc}'
        if error:
            self._set_error(error)
        else:
            count = sum(p['message_count'] for p in parts)
            self._log(f'recorded {count} messages to {bag}' + (f' in {len(parts)} parts' if len(parts) > 1 else ''))
        if self._budget_bytes:
            self.enforce_budget()

    def close(self) -> None:
        """Finalise the file (node shutdown: destroy_node, Ctrl-C, SIGTERM)."""
        self.stop()

    @property
    def bag_dir(self) -> Path | None:
        """The bag directory of the run (being) recorded."""
        return self._bag

    # --- budget ------------------------------------------------------------------------------------------------
    def _budget_async(self) -> None:
        threading.Thread(target=self.enforce_budget, name='recording-budget', daemon=True).start()

    def enforce_budget(self) -> list[Path]:
        """Apply ``max_log_bytes`` to log_dir now (see :func:`enforce_log_budget`); the parts deleted."""
        limit = self._budget_bytes
        if not limit:
            self._budget_problem = None
            return []
        with self._budget_lock:
            writer = self._writer
            bag = self._bag if writer is not None else None       # a closed bag is one of log_dir's like any
            with self._lock:
                live = [LogPart(bag / p['path'], p['size'], p['starting_time_ns'], bool(p['contact']), live=True,
                                duration_ns=p['duration_ns'], touchdowns=p['touchdowns'])
                        for p in self._parts] if bag is not None else []
            open_bytes = writer.file_size if writer is not None else 0
            try:
                deleted, over = enforce_log_budget(self._log_dir, limit, current_bag=bag, current_parts=live,
                                                   open_bytes=open_bytes, log=self._log, on_delete=self._part_deleted)
            except Exception as exc:  # noqa: BLE001 - never into the node
                self._budget_problem = f'recording budget: {exc}'
                return []
            if deleted:
                gone = {p.name for p in deleted if bag is not None and p.parent == bag}
                with self._lock:
                    self._parts = [p for p in self._parts if p['path'] not in gone]
                self.deleted.extend(deleted)
            self._budget_over = over
            self._budget_problem = self._budget_message(limit)
            return deleted

    def _part_deleted(self, part: LogPart) -> None:
        """The budget deleted ``part``: counted (and told to ``on_part_deleted``) if it held a touchdown."""
        if part.contact is False:
            return
        self.touchdown_parts_deleted += 1
        self._touchdown_part_last = part.path
        if self._on_part_deleted is not None:
            try:
                self._on_part_deleted(part)
            except Exception as exc:  # noqa: BLE001 - a reporting callback must not stop the budget
                self._log(f'recording budget: on_part_deleted failed: {exc}', 'error')

    def _budget_message(self, limit: int) -> str | None:
        """The budget's problem for /diagnostics: parts holding touchdowns deleted in this run, and log_dir still
        over ``limit`` bytes (in what is never deleted); None if neither."""
        words = []
        if self.touchdown_parts_deleted:
            n = self.touchdown_parts_deleted
            words.append(f'recording budget: {n} recorded part{"s" if n != 1 else ""} holding touchdowns deleted to '
                         f'keep log_dir within max_log_bytes {limit} (last {self._touchdown_part_last}); their '
                         f'events stay in the life log')
        if self._budget_over:
            words.append(f'recording budget: log_dir is {self._budget_over} bytes over max_log_bytes {limit} in '
                         f'the part being written or bags without metadata.yaml (kept)')
        return '; '.join(words) or None

    # --- recording ---------------------------------------------------------------------------------------------
    def _now(self) -> int:
        if self._clock_ns is not None:
            return self._clock_ns()
        if self._sim_time:
            ns = self._clock.now().nanoseconds
            if ns > 0:
                return ns
        return time.time_ns()

    def _offered_qos(self, entry: _Entry) -> list[dict]:
        try:
            infos = self._node.get_publishers_info_by_topic(entry.name)
            profiles = [qos_dict(i.qos_profile) for i in infos]
        except Exception:  # noqa: BLE001
            profiles = []
        if not profiles and entry.qos is not None:
            profiles = [qos_dict(entry.qos)]
        return profiles

    def _record(self, entry: _Entry, msg, t_ns: int | None, original=None, as_input: bool = False) -> None:
        """Record ``msg`` (a message, or its CDR bytes; ``original`` = the message the bytes came from, if any).

        The publish time: for an input its log time; for the node's own outputs their header stamp (the node's
        clock) or the log time. Never an input's header stamp, which the sender may leave at zero.

        While no touchdown is open and record_idle is not 'full': the idle_decimation-th message of each topic is
        written ('decimated'), the others go to the pre-trigger ring buffer (written when a contact starts)."""
        if entry.handle is None:
            return
        try:
            if t_ns is None:
                t_ns = self._now()
            if isinstance(msg, bytes):
                data, typed = msg, original
            else:
                data, typed = serialize_message(msg), msg
            stamp = None
            if entry.has_header and not as_input:
                if typed is not None:
                    s = typed.header.stamp
                    stamp = s.sec * 1_000_000_000 + s.nanosec or None
                else:
                    stamp = read_header_stamp(data) or None
            if self._idle_mode is not None and not self._contact and not entry.always:
                if self._idle_mode == 'decimated':
                    entry.idle_count += 1
                    if entry.idle_count >= self._decimation:
                        entry.idle_count = 0
                        self._write(entry, data, t_ns, stamp)
                        return
                if self._pre_ns:
                    ring = self._ring
                    ring.append((t_ns, entry, data, stamp))
                    cutoff = t_ns - self._pre_ns
                    while ring[0][0] < cutoff:
                        ring.popleft()
                        self.idle_skipped += 1
                else:
                    self.idle_skipped += 1
                return
            self._write(entry, data, t_ns, stamp)
        except Exception as exc:  # noqa: BLE001 - never into the node's callback
            self._set_error(f'recording {entry.name} failed: {exc}')
            self.stop()

    def _write(self, entry: _Entry, data: bytes, t_ns: int, stamp: int | None) -> None:
        writer = self._writer
        if self._part_t0 is None:
            self._part_t0 = t_ns
        elif ((self._split_ns and t_ns - self._part_t0 >= self._split_ns)
              or (self._split_bytes and writer.file_size >= self._split_bytes)):
            if not self._split():
                return
            writer = self._writer
            self._part_t0 = t_ns
        topic = entry.handle
        if not topic.emitted and not topic.offered_qos_profiles:
            topic.offered_qos_profiles = self._offered_qos(entry)
        writer.write(topic, data, t_ns, stamp)
        if self._pending_change is not None:
            self._note_change()
        if self._budget_bytes and t_ns >= self._budget_next_ns:
            if self._budget_next_ns:
                self._budget_async()
            self._budget_next_ns = t_ns + BUDGET_PERIOD_NS

    def _flush_ring(self) -> None:
        """The pre-trigger messages, in log-time order, into the part being written."""
        ring = sorted(self._ring, key=lambda e: e[0])
        self._ring.clear()
        writer = self._writer
        if writer is None:
            return
        try:
            for t_ns, entry, data, stamp in ring:
                topic = entry.handle
                if topic is None:
                    continue
                if not topic.emitted and not topic.offered_qos_profiles:
                    topic.offered_qos_profiles = self._offered_qos(entry)
                writer.write(topic, data, t_ns, stamp)
            if self._part_t0 is None and ring:
                self._part_t0 = ring[0][0]
        except Exception as exc:  # noqa: BLE001
            self._set_error(f'recording the pre-trigger buffer failed: {exc}')
            self.stop()

    def note_contact(self, active: bool) -> None:
        """The node's touchdown state (a contact session open, the monitor's touchdown rule), told after every
        input and tick: what the recording keeps at full rate and which parts hold a touchdown. A contact that
        starts writes the pre-trigger ring buffer first."""
        if active:
            if not self._contact:
                self._contact = True
                if self._writer is not None:
                    self._part_contact = True
                    self._part_touchdowns += 1
                    if self._ring:
                        self._flush_ring()
                    self._apply_flush_period()        # the touchdown at the node's flush period, from now
        elif self._contact:
            self._contact = False
            self._apply_flush_period()

    # --- status ------------------------------------------------------------------------------------------------
    def _writer_failed(self, message: str) -> None:
        self._set_error(message)

    def _log(self, message: str, level: str = 'info') -> None:
        """``message`` to the node's logger at ``level`` ('info', 'warn' or 'error'); stderr once the context is shut
        down (the logger would also try /rosout)."""
        try:
            if self._node.context.ok():
                logger = self._node.get_logger()
                {'info': logger.info, 'warn': logger.warning, 'error': logger.error}[level](message)
                return
        except Exception:  # noqa: BLE001
            pass
        print(f'[{level.upper()}] [{self._node.get_name()}]: {message}', file=sys.stderr, flush=True)

    def _set_error(self, message: str) -> None:
        if self._error is None:
            self._error = message
            self._log(f'recording stopped: {message}', 'error')

    @property
    def error(self) -> str | None:
        w = self._writer
        return self._error or (w.error if w is not None else None)

    @property
    def recording(self) -> bool:
        return self._writer is not None and self._writer.error is None

    def problems(self) -> list[str]:
        """['recording failed: <reason>'] while recording was asked for and does not work; the budget's problem
        (parts holding touchdowns deleted in this run, log_dir over max_log_bytes in what is kept); else []."""
        err = self.error
        out = [f'recording failed: {err}'] if err and self._record_on else []
        if self._budget_problem and self._record_on:
            out.append(self._budget_problem)
        return out

    def diagnostic_values(self) -> dict[str, str]:
        w = self._writer
        err = self.error
        if w is not None and err is None:
            state = 'on'
        elif err:
            state = 'failed'
        else:
            state = 'off'
        return {'recording': state, 'recording_file': str(self.path) if (self.path and state != 'off') else 'none',
                'recorded_messages': str(w.message_count if w is not None else 0),
                'recording_dropped': str(w.dropped if w is not None else 0),
                'recording_error': err or 'none',
                'recording_part': str(self._part if w is not None else 0),
                'recording_idle': self._cfg['record_idle'],
                'recording_idle_skipped': str(self.idle_skipped),
                'recording_touchdown_parts_deleted': str(self.touchdown_parts_deleted)}

    # --- parameters --------------------------------------------------------------------------------------------
    def _update_sim_time(self) -> None:
        try:
            self._sim_time = bool(self._node.get_parameter('use_sim_time').value)
        except Exception:  # noqa: BLE001
            self._sim_time = False

    def _validate_parameters(self, parameters: list) -> SetParametersResult:
        for p in parameters:
            if p.name in PARAMETERS:
                try:
                    check_parameter(p.name, p.value)
                except RecorderParameterError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _on_parameters(self, parameters) -> None:
        restart = False
        budget = False
        for p in parameters:
            if p.name == 'record':
                self._record_on = bool(p.value)
                restart = True
            elif p.name == 'log_dir':
                if str(p.value) != self._log_dir:
                    self._log_dir = str(p.value)
                    restart = True
            elif p.name in PARAMETERS:
                value = check_parameter(p.name, p.value)
                if p.name == 'record_idle' and value == 'full' and self._ring:
                    self._flush_ring()
                if p.name == 'max_log_bytes':
                    budget = True
                    self.touchdown_parts_deleted = 0          # a new budget: its own count
                    self._touchdown_part_last = None
                self._cfg[p.name] = value
                self._apply_cfg()
                self._apply_flush_period()
                if not self._pre_ns:
                    self.idle_skipped += len(self._ring)
                    self._ring.clear()
            elif p.name == 'use_sim_time':
                self._update_sim_time()
        self._cfg['record'], self._cfg['log_dir'] = self._record_on, self._log_dir
        if restart:
            if self._record_on:
                self.start()
            else:
                self.stop()
                self._error = None
        elif budget and self._writer is not None:
            self._budget_async()
        others = [p for p in parameters if p.name not in PARAMETERS and p.name != 'use_sim_time']
        if others and self._writer is not None:
            # noted with the next recorded message: rclpy runs this callback before the node's own (which applies
            # the change), and the note carries the bearing and settings as they are after it
            self._pending_change = (self._now(), json.dumps({p.name: p.value for p in others}, default=str,
                                                            sort_keys=True))

    def _note_change(self) -> None:
        (t_ns, changes), self._pending_change = self._pending_change, None
        meta = self._metadata()
        self._writer.queue_metadata('bearing_ros_parameters', {
            'time_ns': str(t_ns), 'changes': changes, **{k: meta[k] for k in ('bearing', 'settings') if k in meta}})


# --- metadata of a split bag, the log_dir budget ----------------------------------------------------------------
def _public(part: dict) -> dict:
    return {k: part[k] for k in ('path', 'starting_time_ns', 'duration_ns', 'message_count', 'topics')}


def _contact_word(contacts) -> str:
    """'true' if one of ``contacts`` (True, False, or None: not known) is True, else 'unknown' if one is None, else
    'false': what ``bearing_ros.contact`` says of a bag or a part."""
    contacts = list(contacts)
    if any(c for c in contacts):
        return 'true'
    return 'unknown' if any(c is None for c in contacts) else 'false'


def _parse_contact(value) -> bool | None:
    """True / False of a ``contact`` as metadata.yaml holds it ('true', 'false', a bool), None for anything else
    ('unknown': a killed part)."""
    text = str(value).lower() if value is not None else ''
    return True if text == 'true' else False if text == 'false' else None


def _bag_custom_data(parts: list[dict]) -> dict[str, str]:
    """rosbag2 ``custom_data`` of a bag: whether it holds a touchdown ('true', 'false', or 'unknown' for a killed
    part recovered without its ``bearing_ros_part`` record), and for a bag of several parts each part's
    (``bearing_ros.parts``: path, contact, touchdowns, message counts by topic: what the budget needs to delete a
    part and keep metadata.yaml right). For one part it is the part's own 'rosbag2' record's."""
    data = {'bearing_ros.contact': _contact_word(p['contact'] for p in parts),
            'bearing_ros.touchdowns': str(sum(p['touchdowns'] or 0 for p in parts))}
    if len(parts) > 1:
        data['bearing_ros.parts'] = json.dumps([
            {'path': p['path'], 'contact': None if p['contact'] is None else bool(p['contact']),
             'touchdowns': p['touchdowns'], 'topics': {t['name']: t['message_count'] for t in p['topics']}}
            for p in parts], sort_keys=True)
    return data


@dataclasses.dataclass
class LogPart:
    """One recorded file in log_dir, as the budget sees it (sizes in bytes, times in ns of log time)."""

    path: Path
    size: int
    start_ns: int                 # its first message (the file's mtime when metadata.yaml does not say)
    contact: bool | None          # holds a touchdown; None: not known (a killed part, recovered)
    live: bool = False            # a closed part of the bag this recorder is writing
    deletable: bool = True        # False: its bag has no metadata.yaml (killed and not recovered, or being recorded)
    duration_ns: int = 0
    touchdowns: int | None = None

    @property
    def end_ns(self) -> int:
        """Its last message's log time."""
        return self.start_ns + self.duration_ns


def _load_bag_metadata(bag: Path) -> dict | None:
    import yaml
    try:
        doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
        return doc['rosbag2_bagfile_information']
    except Exception:  # noqa: BLE001 - absent or unreadable: the bag's parts are kept
        return None


def _bag_contacts(info: dict) -> dict[str, tuple[bool | None, int | None]]:
    """Whether each file of a bag holds a touchdown and how many (file name -> (True / False / None, count or
    None)), from its custom_data (bearing_ros writes it); {} if not known."""
    custom = info.get('custom_data') or {}
    files = [Path(p).name for p in info.get('relative_file_paths') or []]
    if 'bearing_ros.parts' in custom:
        try:
            return {Path(p['path']).name: (_parse_contact(p.get('contact')), p.get('touchdowns'))
                    for p in json.loads(custom['bearing_ros.parts'])}
        except (ValueError, KeyError, TypeError, AttributeError):
            return {}
    if 'bearing_ros.contact' in custom and len(files) == 1:
        try:
            touchdowns = int(custom.get('bearing_ros.touchdowns'))
        except (TypeError, ValueError):
            touchdowns = None
        return {files[0]: (_parse_contact(custom['bearing_ros.contact']), touchdowns)}
    return {}


def log_parts(log_dir: str | os.PathLike, current_bag: Path | None = None) -> list[LogPart]:
    """Every ``.mcap`` of the bag directories ``bearing_*`` in log_dir, except ``current_bag``'s."""
    out = []
    root = Path(log_dir)
    if not root.is_dir():
        return out
    for bag in root.glob(f'{FILE_PREFIX}*'):
        if not bag.is_dir() or (current_bag is not None and bag.resolve() == Path(current_bag).resolve()):
            continue
        info = _load_bag_metadata(bag)
        contacts = _bag_contacts(info) if info else {}
        times = {}
        for f in (info or {}).get('files') or []:
            try:
                times[Path(f['path']).name] = (int(f['starting_time']['nanoseconds_since_epoch']),
                                               int(f['duration']['nanoseconds']))
            except (KeyError, TypeError, ValueError):
                pass
        for f in bag.glob('*.mcap'):
            try:
                st = f.stat()
            except OSError:
                continue
            start, duration = times.get(f.name) or (0, 0)
            contact, touchdowns = contacts.get(f.name, (None, None))
            out.append(LogPart(f, st.st_size, start or st.st_mtime_ns, contact, deletable=info is not None,
                               duration_ns=duration, touchdowns=touchdowns))
    return out


def _remove_from_bag(part: Path) -> None:
    """Delete a closed part of a closed bag and rewrite the bag's metadata.yaml without it (the bag directory goes
    when its last part does)."""
    bag = part.parent
    part.unlink()
    info = _load_bag_metadata(bag)
    remaining = sorted(bag.glob('*.mcap'))
    if not remaining:
        for f in (bag / 'metadata.yaml',):
            try:
                f.unlink()
            except OSError:
                pass
        try:
            bag.rmdir()
        except OSError:
            pass
        return
    if info is None:
        return
    import yaml
    name = part.name
    info['relative_file_paths'] = [p for p in info.get('relative_file_paths') or [] if Path(p).name != name]
    files = [f for f in info.get('files') or [] if Path(f['path']).name != name]
    info['files'] = files
    custom = info.get('custom_data') or {}
    parts = []
    if 'bearing_ros.parts' in custom:
        parts = json.loads(custom['bearing_ros.parts'])
        gone = [p for p in parts if Path(p['path']).name == name]
        parts = [p for p in parts if Path(p['path']).name != name]
        for p in gone:
            for t in info.get('topics_with_message_count') or []:
                removed = int(p['topics'].get(t['topic_metadata']['name'], 0))
                t['message_count'] = max(0, int(t['message_count']) - removed)
        custom['bearing_ros.parts'] = json.dumps(parts, sort_keys=True)
        custom['bearing_ros.contact'] = _contact_word(_parse_contact(p.get('contact')) for p in parts)
        custom['bearing_ros.touchdowns'] = str(sum(p.get('touchdowns') or 0 for p in parts))
    info['message_count'] = sum(int(f['message_count']) for f in files)
    timed = [f for f in files if int(f['message_count'])]
    if timed:
        start = min(int(f['starting_time']['nanoseconds_since_epoch']) for f in timed)
        end = max(int(f['starting_time']['nanoseconds_since_epoch']) + int(f['duration']['nanoseconds'])
                  for f in timed)
        info['starting_time'] = {'nanoseconds_since_epoch': start}
        info['duration'] = {'nanoseconds': end - start}
    tmp = bag / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))
    os.replace(tmp, bag / 'metadata.yaml')


def recover_killed_bags(log_dir: str | os.PathLike, current_bag: Path | None = None,
                        log: Callable[[str, str], None] | None = None) -> list[Path]:
    """Make the bags of killed recorders in log_dir readable, as ``ros2 bag reindex`` does: each bag directory
    ``bearing_*`` without metadata.yaml (other than ``current_bag``) whose files no writer holds gets its files
    finished (:func:`~bearing_ros.recording.mcap_recover.finish_file`: a killed part keeps every complete chunk
    and gets its summary and footer; a tail the kill cut off is logged as a warning) and a metadata.yaml listing
    them. A killed part's touchdowns are not known (``bearing_ros.contact: unknown``): the budget counts it among
    the parts that hold one. A file that cannot be read is left out of metadata.yaml (and logged). Returns the bags
    given a metadata.yaml."""
    def say(message: str, level: str = 'info') -> None:
        if log is not None:
            log(message, level)

    out = []
    root = Path(log_dir)
    if not root.is_dir():
        return out
    for bag in sorted(root.glob(f'{FILE_PREFIX}*')):
        if not bag.is_dir() or (bag / 'metadata.yaml').exists() or (
                current_bag is not None and bag.resolve() == Path(current_bag).resolve()):
            continue
        try:
            files = bag_files(bag)
        except RecordingError:
            continue                                       # no .mcap (yet)
        if any(file_in_use(f) for f in files):
            continue                                       # being recorded by another node
        parts = []
        for f in files:
            try:
                done = finish_file(f, custom_data={'bearing_ros.contact': 'unknown'})
                stats = file_stats(f)
            except (RecordingError, OSError, ValueError, KeyError, TypeError) as exc:
                say(f'recording: {f} of a killed recording cannot be read, left out of {bag.name}/metadata.yaml: '
                    f'{exc}', 'warn')
                continue
            custom = stats.pop('custom_data')
            try:
                touchdowns = int(custom.get('bearing_ros.touchdowns'))
            except (TypeError, ValueError):
                touchdowns = None
            stats.update(contact=None if done is not None else _parse_contact(custom.get('bearing_ros.contact')),
                         touchdowns=None if done is not None else touchdowns)
            parts.append(stats)
            if done is None:
                continue
            if done.dropped_bytes:
                say(f'recording: {f} was killed mid-write: its tail was truncated ({done.dropped_bytes} bytes of an '
                    f'unfinished record dropped); {done.messages} messages in {done.chunks} complete chunks kept'
                    + (', their last message indexes rebuilt' if done.indexes_rebuilt else '')
                    + ', summary and footer written', 'warn')
            else:
                say(f'recording: {f} was killed: {done.messages} messages in {done.chunks} chunks kept, summary and '
                    f'footer written')
        if not parts:
            continue
        tmp = bag / 'metadata.yaml.tmp'
        tmp.write_text(bag_metadata_file_text([_public(p) for p in parts], custom_data=_bag_custom_data(parts)))
        os.replace(tmp, bag / 'metadata.yaml')
        say(f'recording: {bag} of a killed recorder reindexed: metadata.yaml lists {len(parts)} part'
            f'{"s" if len(parts) != 1 else ""}, {sum(p["message_count"] for p in parts)} messages')
        out.append(bag)
    return out


def _what_it_held(part: LogPart) -> str:
    if part.contact is None:
        return 'a killed recording whose touchdowns are not known'
    n = part.touchdowns
    return 'touchdowns' if n is None else f'{n} touchdown' + ('s' if n != 1 else '')


def enforce_log_budget(log_dir: str | os.PathLike, max_bytes: int, current_bag: Path | None = None,
                       current_parts: list[LogPart] = (), open_bytes: int = 0,
                       log: Callable[[str, str], None] | None = None,
                       on_delete: Callable[[LogPart], None] | None = None) -> tuple[list[Path], int]:
    """Keep the recordings in log_dir within ``max_bytes``: while over it, delete the oldest closed part (by start
    time, across the bags of log_dir and the closed parts of the bag being recorded, ``current_parts``) that holds
    no touchdown; when none is left, the oldest closed part that holds one (or whose contents are not known: a
    killed part), logged as a warning (``log(message, level)``). Never deleted: the part being written (counted as
    ``open_bytes``) and the parts of a bag without metadata.yaml (killed and not recovered yet, or being recorded
    by another node). ``on_delete(part)`` is called for every part deleted. Returns (parts deleted, bytes still
    over the budget)."""
    parts = log_parts(log_dir, current_bag) + list(current_parts)
    total = sum(p.size for p in parts) + int(open_bytes)
    deleted: list[Path] = []
    if total <= max_bytes:
        return deleted, 0

    def oldest(candidates):
        return sorted(candidates, key=lambda p: (p.start_ns, str(p.path)))

    idle = oldest(p for p in parts if p.deletable and p.contact is False)
    touchdown = oldest(p for p in parts if p.deletable and p.contact is not False)
    for part in idle + touchdown:
        if total <= max_bytes:
            break
        try:
            if part.live:
                part.path.unlink()
            else:
                _remove_from_bag(part.path)
        except FileNotFoundError:
            pass
        except OSError as exc:
            if log is not None:
                log(f'recording budget: cannot delete {part.path}: {exc.strerror or exc}', 'error')
            continue
        total -= part.size
        deleted.append(part.path)
        if log is not None:
            if part.contact is False:
                log(f'recording budget: deleted {part.path} ({part.size} bytes, no touchdown)', 'info')
            else:
                log(f'recording budget: deleted {part.path} ({part.size} bytes), which held {_what_it_held(part)}: '
                    f'no part without a touchdown was left and log_dir was {total + part.size - max_bytes} bytes '
                    f'over max_log_bytes {max_bytes}; the touchdown events stay in the life log', 'warn')
        if on_delete is not None:
            on_delete(part)
    return deleted, max(total - max_bytes, 0)
