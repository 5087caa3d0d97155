"""The rclpy side of recording: a node's inputs and outputs to the ROS-free recorder (:mod:`bearing_ros.recording.
recorder`, which holds the policy: bag layout, parts, idle modes, budget, killed bags, a full disk).

Integration into a node::

    self._recorder = rec = NodeRecorder(self)      # declares `record` (default true), `log_dir` ('runs/'), ...
    self._pub_speed = rec.publisher(self.create_publisher(Float64, 'bearing/race_speed', OUTPUT_QOS))
    self._record_speed = rec.input(Float64, 'rotor/speed')   # record(data, log_time_ns), from the callback
    ...
    values.update(rec.diagnostic_values()); problems += rec.problems()    # diagnostics
    rec.close()                                                            # in destroy_node

A wrapped publisher publishes first and records after, and the node records each input at the end of its callback
(with the time its model took the input at as the log time), so recording adds nothing to the latency from an input
to the outputs it causes. An input from a ``raw=True`` subscription is recorded as the CDR bytes that arrived; a
recorded output is serialised once (``rclpy.serialization.serialize_message``) and those bytes are both published
and recorded. ``log_time`` is the node's recording clock (``clock_ns``: by default the system clock, or the ROS clock
under ``use_sim_time`` once /clock runs); ``publish_time`` is ``header.stamp`` for types with a header.

This adapter declares the recorder's parameters (:data:`~bearing_ros.recording.recorder_settings.PARAMETERS`) and
hands their changes on, reads the channel QoS rosbag2 records (the publishers' QoS as the ROS graph reports it, read
when the topic's first message is recorded; the node's own QoS when the graph has none), builds the ``bearing_ros``
metadata record (node, namespace, bearing parameters, node settings) and logs through the node's logger.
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

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from bearing_ros.recording import qos as qos_mod
from bearing_ros.recording.cdr import read_header_stamp
from bearing_ros.recording.recorder import Recorder, RecordedTopic
from bearing_ros.recording.recorder_settings import (PARAMETERS, RecorderParameterError, check_parameter,
                                                     coerce_parameter, default_value)
from bearing_ros.recording.retention import LogPart

__all__ = ['NodeRecorder', 'PARAMETERS', 'RecorderParameterError', 'RecordingPublisher', 'coerce_parameter']


def _parameter_type(unit: str) -> int:
    return {'bool': ParameterType.PARAMETER_BOOL, 's': ParameterType.PARAMETER_DOUBLE,
            'bytes': ParameterType.PARAMETER_INTEGER, 'count': ParameterType.PARAMETER_INTEGER}.get(
        unit, ParameterType.PARAMETER_STRING)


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


class RecordingPublisher:
    """A Publisher that records what it publishes (after publishing). Everything else is the Publisher's."""

    __slots__ = ('_pub', '_record', '_topic')

    def __init__(self, pub, record: Callable, topic: RecordedTopic):
        self._pub = pub
        self._record = record
        self._topic = topic

    def publish(self, msg) -> None:
        """Publish ``msg`` (a message, or its CDR bytes) and record what was sent."""
        if self._topic.handle is None:          # not recording: rclpy converts and serialises in C
            self._pub.publish(msg)
            return
        if isinstance(msg, bytes):
            data, typed = msg, None
        else:
            data, typed = serialize_message(msg), msg    # serialised once: the bytes sent are the bytes recorded
        self._pub.publish(data)
        self._record(self._topic, data, typed)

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
        self._info = info
        self._clock = node.get_clock()
        self._sim_time = False
        settings = {}
        overrides = getattr(node, '_parameter_overrides', None)
        overrides = overrides if isinstance(overrides, dict) else {}
        for name, (_, unit, description) in PARAMETERS.items():
            if name in overrides:
                given = overrides[name].value
                value = coerce_parameter(name, given)
                check_parameter(name, value)
                if value is not given:
                    overrides[name] = Parameter(name, value=value)
            if not node.has_parameter(name):
                try:
                    node.declare_parameter(name, default_value(name), ParameterDescriptor(
                        name=name, description=description, type=_parameter_type(unit)))
                except Exception as exc:  # noqa: BLE001 - rclpy's InvalidParameter*Exception: one line
                    reason = getattr(exc, 'reason', None) or str(exc).replace('\n', ' ')
                    raise RecorderParameterError(f"parameter '{name}' is invalid: {reason}") from None
            settings[name] = check_parameter(name, coerce_parameter(name, node.get_parameter(name).value))
        self.recorder = Recorder(settings, metadata=self._metadata, clock_ns=clock_ns or self._now, log=self._log,
                                 on_part_deleted=on_part_deleted, flush_period_s=flush_period_s,
                                 offered_qos=self._offered_qos)
        self._update_sim_time()
        node.add_on_set_parameters_callback(self._validate_parameters)
        node.add_post_set_parameters_callback(self._on_parameters)
        if settings['record']:
            self.recorder.start()

    # --- wiring ------------------------------------------------------------------------------------------------
    def _add_topic(self, name: str, msg_type, qos) -> RecordedTopic:
        return self.recorder.add_topic(name, type_name_of(msg_type), _has_header(msg_type),
                                       [qos_dict(qos)] if qos is not None else None)

    def publisher(self, pub) -> RecordingPublisher:
        """Wrap a publisher of the node: its messages are recorded on its (resolved) topic."""
        return RecordingPublisher(pub, self._record_output, self._add_topic(pub.topic_name, pub.msg_type,
                                                                            pub.qos_profile))

    def input(self, msg_type, topic: str, qos=None) -> Callable[[Any, int | None], None]:
        """For a node that records its inputs itself: ``record(msg_or_bytes, log_time_ns)`` (None: now), called
        after the sample was processed, with the time the node took it at. The publish time recorded is that log
        time too: the sender's header stamp may be zero (``ros2 topic pub``) or on another clock, and the
        EventsExecutor passes no message info with its source timestamp."""
        entry = self._add_topic(self._node.resolve_topic_name(topic), msg_type, qos)
        record = self.recorder.record

        def record_input(msg, t_ns: int | None) -> None:
            if entry.handle is not None:
                record(entry, msg if isinstance(msg, bytes) else serialize_message(msg), t_ns, t_ns)
        return record_input

    def _record_output(self, topic: RecordedTopic, data: bytes, typed) -> None:
        """An output the node published: its header stamp (the node's clock) as the publish time."""
        stamp = None
        if topic.has_header:
            try:
                if typed is not None:
                    s = typed.header.stamp
                    stamp = s.sec * 1_000_000_000 + s.nanosec or None
                else:
                    stamp = read_header_stamp(data) or None
            except Exception:  # noqa: BLE001 - a stamp that cannot be read: the log time
                stamp = None
        self.recorder.record(topic, data, None, stamp)

    def note_contact(self, active: bool) -> None:
        """The node's touchdown state, after every input and tick (:meth:`Recorder.note_contact`)."""
        self.recorder.note_contact(active)

    # --- what the recording carries ----------------------------------------------------------------------------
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

    def _now(self) -> int:
        if self._sim_time:
            ns = self._clock.now().nanoseconds
            if ns > 0:
                return ns
        return time.time_ns()

    def _offered_qos(self, topic: RecordedTopic) -> list[dict]:
        return [qos_dict(i.qos_profile) for i in self._node.get_publishers_info_by_topic(topic.name)]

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

    # --- the recorder's state, as the node reports it ----------------------------------------------------------
    @property
    def path(self) -> Path | None:
        return self.recorder.path

    @property
    def files(self) -> list[Path]:
        return self.recorder.files

    @property
    def deleted(self) -> list[Path]:
        return self.recorder.deleted

    @property
    def bag_dir(self) -> Path | None:
        return self.recorder.bag_dir

    @property
    def recording(self) -> bool:
        return self.recorder.recording

    @property
    def error(self) -> str | None:
        return self.recorder.error

    def problems(self) -> list[str]:
        return self.recorder.problems()

    def diagnostic_values(self) -> dict[str, str]:
        return self.recorder.diagnostic_values()

    def enforce_budget(self) -> list[Path]:
        return self.recorder.enforce_budget()

    def close(self) -> None:
        """Finalise the file (node shutdown: destroy_node, Ctrl-C, SIGTERM)."""
        self.recorder.close()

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
        if any(p.name == 'use_sim_time' for p in parameters):
            self._update_sim_time()
        mine = {p.name: p.value for p in parameters if p.name in PARAMETERS}
        if mine:
            self.recorder.apply(mine)
        others = [p for p in parameters if p.name not in PARAMETERS and p.name != 'use_sim_time']
        if others:
            # noted with the next recorded message: rclpy runs this callback before the node's own (which applies
            # the change), and the note carries the bearing and settings as they are after it
            self.recorder.note_parameter_change(self.recorder.clock_ns(), {p.name: p.value for p in others})
