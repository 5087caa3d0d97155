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
"""
from __future__ import annotations

import dataclasses
import json
import os
import socket
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any, Callable

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.serialization import serialize_message

from bearing_ros.recording import qos as qos_mod
from bearing_ros.recording.mcap_writer import McapWriter

PARAMETERS = {
    'record': (True, 'bool', 'record every input and output topic and /diagnostics to an MCAP file per run'),
    'log_dir': ('runs/', '', "directory of the recordings (relative to the working directory), one file per run "
                "named bearing_<YYYYmmdd-HHMMSS>.mcap; the environment variable BEARING_ROS_LOG_DIR, when set, "
                "replaces the default"),
}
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


class RecordingPublisher:
    """A Publisher that records what it publishes (after publishing). Everything else is the Publisher's."""

    __slots__ = ('_pub', '_record', '_entry')

    def __init__(self, pub, recorder: 'NodeRecorder', entry: _Entry):
        self._pub = pub
        self._record = recorder._record
        self._entry = entry

    def publish(self, msg) -> None:
        if self._entry.handle is None:          # not recording: rclpy converts and serialises in C
            self._pub.publish(msg)
            return
        data = serialize_message(msg)           # serialised once: the bytes sent are the bytes recorded
        self._pub.publish(data)
        self._record(self._entry, data, None, msg)

    def __getattr__(self, name):
        return getattr(self._pub, name)


class NodeRecorder:
    """Records a node's inputs and outputs (module docstring). Create it after the node's own state, before its
    publishers and subscriptions; it declares the parameters ``record`` and ``log_dir``."""

    def __init__(self, node, info: Callable[[], dict] | None = None, flush_period_s: float = 0.5,
                 clock_ns: Callable[[], int] | None = None):
        """``clock_ns``: the log time of what is recorded without one (outputs, tapped inputs), ns; default the
        system clock, or the ROS clock under use_sim_time once it runs."""
        self._node = node
        self._info = info
        self._clock_ns = clock_ns
        self._flush_period_s = flush_period_s
        self._entries: list[_Entry] = []
        self._writer: McapWriter | None = None
        self._error: str | None = None
        self.path: Path | None = None
        self.files: list[Path] = []
        self._clock = node.get_clock()
        self._pending_change = None
        self._sim_time = False
        self._contact = False
        for name, (default, unit, description) in PARAMETERS.items():
            if name == 'log_dir':
                default = os.environ.get(LOG_DIR_ENV) or default
            if not node.has_parameter(name):
                node.declare_parameter(name, default, ParameterDescriptor(
                    name=name, description=description,
                    type=ParameterType.PARAMETER_BOOL if unit == 'bool' else ParameterType.PARAMETER_STRING))
        self._record_on = bool(node.get_parameter('record').value)
        self._log_dir = str(node.get_parameter('log_dir').value)
        self._update_sim_time()
        node.add_post_set_parameters_callback(self._on_parameters)
        if self._record_on:
            self.start()

    # --- wiring ------------------------------------------------------------------------------------------------
    def _add_entry(self, name: str, msg_type, qos) -> _Entry:
        entry = _Entry(name, msg_type, type_name_of(msg_type), _has_header(msg_type), qos)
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
        return meta

    def _register(self, writer: McapWriter, entry: _Entry) -> None:
        entry.handle = writer.add_topic(entry.name, entry.type_name)

    def start(self) -> Path | None:
        """Open a new file in log_dir (closing the current one). None (and ``problems()``) if it cannot."""
        self.stop()
        self._error = None
        try:
            path = run_path(self._log_dir)
            writer = McapWriter(path, flush_period_s=self._flush_period_s, metadata={'bearing_ros': self._metadata()},
                                on_error=self._writer_failed)
        except Exception as exc:  # noqa: BLE001 - the recorder must never stop the node
            self._set_error(f'cannot record to {self._log_dir}: {exc}')
            return None
        if writer.error is not None:
            self._set_error(writer.error)
            writer.close()
            return None
        for entry in self._entries:
            self._register(writer, entry)
        self._writer = writer
        self.path = path
        self.files.append(path)
        self._log(f'recording to {path}')
        return path

    def stop(self) -> None:
        if self._pending_change is not None and self._writer is not None:
            self._note_change()
        writer, self._writer = self._writer, None
        for entry in self._entries:
            entry.handle = None
        if writer is not None:
            error = writer.close()
            if error is None:
                try:
                    (writer.path.parent / 'metadata.yaml').write_text(writer.bag_metadata_file_text())
                except OSError as exc:
                    error = f'cannot write {writer.path.parent / "metadata.yaml"}: {exc.strerror or exc}'
            if error:
                self._set_error(error)
            else:
                self._log(f'recorded {writer.message_count} messages to {writer.path.parent}')

    def close(self) -> None:
        """Finalise the file (node shutdown: destroy_node, Ctrl-C, SIGTERM)."""
        self.stop()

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
        clock) or the log time. Never an input's header stamp, which the sender may leave at zero."""
        topic = entry.handle
        if topic is None:
            return
        try:
            if t_ns is None:
                t_ns = self._now()
            if not topic.emitted and not topic.offered_qos_profiles:
                topic.offered_qos_profiles = self._offered_qos(entry)
            if isinstance(msg, bytes):
                data, typed = msg, original
            else:
                data, typed = serialize_message(msg), msg
            stamp = None
            if entry.has_header and typed is not None and not as_input:
                s = typed.header.stamp
                stamp = s.sec * 1_000_000_000 + s.nanosec or None
            self._writer.write(topic, data, t_ns, stamp)
            if self._pending_change is not None:
                self._note_change()
        except Exception as exc:  # noqa: BLE001 - never into the node's callback
            self._set_error(f'recording {entry.name} failed: {exc}')
            self.stop()

    def note_contact(self, active: bool) -> None:
        """The node's touchdown state (a contact session open, the monitor's touchdown rule), told after every
        input and tick: what the recording keeps at full rate and which parts hold a touchdown."""
        self._contact = bool(active)

    # --- status ------------------------------------------------------------------------------------------------
    def _writer_failed(self, message: str) -> None:
        self._set_error(message)

    def _log(self, message: str, error: bool = False) -> None:
        """The node's logger; stderr once the context is shut down (the logger would also try /rosout)."""
        try:
            if self._node.context.ok():
                logger = self._node.get_logger()
                (logger.error if error else logger.info)(message)
                return
        except Exception:  # noqa: BLE001
            pass
        print(f'[{"ERROR" if error else "INFO"}] [{self._node.get_name()}]: {message}', file=sys.stderr, flush=True)

    def _set_error(self, message: str) -> None:
        if self._error is None:
            self._error = message
            self._log(f'recording stopped: {message}', error=True)

    @property
    def error(self) -> str | None:
        w = self._writer
        return self._error or (w.error if w is not None else None)

    @property
    def recording(self) -> bool:
        return self._writer is not None and self._writer.error is None

    def problems(self) -> list[str]:
        """['recording failed: <reason>'] while recording was asked for and does not work, else []."""
        err = self.error
        return [f'recording failed: {err}'] if err and self._record_on else []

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
                'recording_error': err or 'none'}

    # --- parameters --------------------------------------------------------------------------------------------
    def _update_sim_time(self) -> None:
        try:
            self._sim_time = bool(self._node.get_parameter('use_sim_time').value)
        except Exception:  # noqa: BLE001
            self._sim_time = False

    def _on_parameters(self, parameters) -> None:
        restart = False
        for p in parameters:
            if p.name == 'record':
                self._record_on = bool(p.value)
                restart = True
            elif p.name == 'log_dir':
                if str(p.value) != self._log_dir:
                    self._log_dir = str(p.value)
                    restart = True
            elif p.name == 'use_sim_time':
                self._update_sim_time()
        if restart:
            if self._record_on:
                self.start()
            else:
                self.stop()
                self._error = None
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
