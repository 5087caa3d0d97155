"""bearing_node: a real-time touchdown monitor of one auxiliary bearing on ROS 2 topics.

Run it with ``ros2 run bearing_ros bearing_node [--ros-args --params-file config/bearing_c.yaml]`` (bearing A without
a file), or from the source tree with ``python -m bearing_ros.nodes.bearing_node``. Topics are relative to the node
namespace (``--ros-args -r __ns:=/rotor1``) so several bearings can run side by side:

- subscribes ``rotor/contact_force`` (geometry_msgs/WrenchStamped, W = sqrt(force.x^2 + force.y^2), N) or, with
  ``contact_source:=position``, ``rotor/position`` (geometry_msgs/PointStamped, the journal centre in the bearing
  plane from the bearing centre, m; W from the contact law), and ``rotor/speed`` (std_msgs/Float64, rad/s),
  best-effort QoS depth 100 (takes reliable and best-effort publishers);
- publishes ``bearing/race_speed``, ``bearing/heat_rate``, ``bearing/contact_heat_rate`` (std_msgs/Float64),
  ``bearing/whirl_risk`` (std_msgs/Bool), ``bearing/state`` (sensor_msgs/JointState: joints inner_race and cage,
  position (rad, wrapped to [0, 2 pi)), velocity (rad/s), effort (N m: net torque on the race; 0 for the cage,
  whose torque is not modelled)); at most ``publish_rate`` a second ``bearing/temperature/{journal, inner_race,
  balls, outer_race}`` (sensor_msgs/Temperature, degrees Celsius), ``bearing/internal_clearance`` (Float64, m) and
  ``bearing/whirl_detected`` (Bool); ``bearing/touchdown_events`` (diagnostic_msgs/DiagnosticStatus, reliable,
  transient local) at the end of each touchdown; ``bearing/model_valid`` (Bool, reliable, transient local depth 1:
  latched) at start and whenever the model's validity changes (``model_validity`` in /diagnostics says which and
  why); and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray);
- serves ``~/reset`` (a new run: heat energies, whirl latch, counters) and ``~/bearing_replaced`` (a new life of the
  bearing in its life log), both std_srvs/Trigger.

Timing: a timer on the steady clock at ``publish_rate`` (the output clock) advances the model to "now" in sub-steps
of 1/``step_rate`` (exact integration of the transient over each sub-step, inputs held) and publishes. Each accepted
input sample also advances the model to its arrival (plus one sub-step, so the state published in response already
reflects it) and, with ``publish_on_input``, publishes at once (at most ``max_output_rate`` times a second) and
restarts the output clock, so the outputs come at least every 1/``publish_rate`` and the timer only fires when no
input has made the node publish for a period. A second steady timer every ``diagnostic_period`` publishes
/diagnostics (which also go out at once on every change of level) and hands over a map rebuilt in the background.
With ``use_sim_time`` the model clock is ROS time (/clock): the steady timer keeps polling and the model advances by
the simulated time that has passed; a clock that jumps back starts a new run as ``~/reset`` does (the monitor
decides: :func:`bearing_ros.monitor.loop.take_clock`), a leap ahead is one catch-up. The
sub-step grid is whole multiples of the sub-step in ROS time, or in system time on the steady clock, and inputs
are recorded with the time the model took them at, so a replay and the offline re-simulation step like this node.

An *overrun* is a tick (or input callback) whose own work, measured as CPU time of the executor thread, took
longer than one tick period 1/``publish_rate`` and longer than the model time it integrated: the node cannot keep
real time at its rates on this CPU. Time taken from the node by other processes is not the node's overrun; it
shows as *late ticks* (a tick that came more than two periods after the previous output) and in
``max_callback_ms`` (the longest callback in wall time). A *catch-up* is a
call that found more sub-steps due than 0.1 s (or two ticks) worth and integrated the excess in one exact step
(the process was stopped, or a sim clock leapt). All are counted in the diagnostics.

Every decision (input gate, whirl rule, prediction, publish slots, timer restarts, model stepping, diagnostics
values) is taken by the ROS-free :class:`bearing_ros.monitor.Monitor`; this node decodes, calls it and publishes
what it returns.
"""
from __future__ import annotations

import argparse
import functools
import gc
import signal
import sys
import time
from pathlib import Path
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, WrenchStamped
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Trigger

from bearing_ros.model.parameters import PRESET_VALUES, BearingParameters, ParameterError, preset
from bearing_ros.monitor import (CLOCK_RESTARTED, DIAGNOSTICS, NEW_RUN, NODE_PARAMETERS, PUBLISH, ROS_CLOCK,
                                 STEADY_CLOCK, THERMAL, TOUCHDOWN, Monitor, NodeSettings, bearing_overrides, fmt,
                                 status_name)
from bearing_ros.events import EventJournal, LifeLogError, default_path
from bearing_ros.monitor.damage import LIFE_PARAMETERS, LifeSettings, damage_level
from bearing_ros.monitor.loop import MONITOR_STATE, OUTPUT_ROW, VALID, VALIDITY
from bearing_ros.monitor.touchdown import (Totals, event_status, finish_event, prepare_touchdown_record,
                                           touchdown_fields)
from bearing_ros.nodes.malloc import limit_malloc_arenas
from bearing_ros.nodes.map_loader import LoadCancelled, MapLoader, load_map
from bearing_ros.nodes.recorder import (PARAMETERS as RECORDER_PARAMETERS, NodeRecorder, RecorderParameterError,
                                        coerce_parameter)
from bearing_ros.recording import cdr
from bearing_ros.recording.topics import TEMPERATURES as TEMPERATURE_TOPICS

NODE_NAME = 'bearing_node'
#: deletions of recorded parts remembered to mark the touchdowns committed after them (a few seconds' worth at most)
DELETIONS_KEPT = 1000
#: Best effort takes reliable and best-effort publishers. Depth 100 rides out 0.1 s of the executor being
#: held up (another process on the CPU) at 1 kHz input without dropping samples.
INPUT_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=100, reliability=QoSReliabilityPolicy.BEST_EFFORT,
                       durability=QoSDurabilityPolicy.VOLATILE)
EVENT_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                       durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
OUTPUT_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                        durability=QoSDurabilityPolicy.VOLATILE)
#: bearing/model_valid: latched (the last value for a dashboard that starts later)
LATCHED_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
BEARING_CHOICES = ('',) + tuple(PRESET_VALUES)
#: the fields of the monitor's output row that are published, from the start up to ``whirl_detected`` (the row's
#: later fields are for the offline re-simulation and the scoring)
OUTPUT_PUBLISHED = OUTPUT_ROW.names.index('whirl_detected') + 1
#: node parameters fixed at start (``ros2 param set`` refuses them)
READ_ONLY_PARAMETERS = frozenset(('contact_source',))
BEARING_SPECS = BearingParameters.field_specs()


def _quiet_on_shutdown(callback):
    """A callback that ends silently when Ctrl-C/SIGTERM shut the context down while it ran: rclpy's RCLError
    "publisher's context is invalid", or the KeyboardInterrupt that Ctrl-C raises inside the callback (which the
    EventsExecutor would log as FATAL instead of passing it on to ``main``). Keeps the callback's signature."""
    @functools.wraps(callback)
    def wrapper(self, *args):
        try:
            return callback(self, *args)
        except BaseException:  # noqa: BLE001
            if self.context.ok():
                raise
    return wrapper


class StartupError(Exception):
    """A one-line reason why the node cannot start (invalid parameter, map build failure)."""


def _descriptor(name: str, spec, read_only: bool = False) -> ParameterDescriptor:
    """A ParameterDescriptor from a model FieldSpec: type, description with unit and range, numeric range."""
    unit = f' [{spec.unit}]' if spec.unit and spec.unit not in ('count', 'bool') else ''
    d = ParameterDescriptor(name=name, description=f'{spec.description}{unit}', read_only=read_only)
    if spec.choices is not None:
        d.type = ParameterType.PARAMETER_STRING
        d.additional_constraints = spec.allowed()
    elif spec.unit == 'bool':
        d.type = ParameterType.PARAMETER_BOOL
    elif spec.unit == 'count':
        d.type = ParameterType.PARAMETER_INTEGER
        d.additional_constraints = 'allowed ' + spec.allowed()
        if spec.low is not None and spec.high is not None:
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    else:
        d.type = ParameterType.PARAMETER_DOUBLE
        d.additional_constraints = 'allowed ' + spec.allowed()
        if spec.low is not None and spec.high is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high),
                                                         step=0.0)]
    return d


class BearingNode(Node):
    """The bearing monitor node (module docstring). Construct after rclpy.init; raises StartupError."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs: Any):
        super().__init__(node_name, **kwargs)
        self._declaring = True
        self._candidate: tuple[BearingParameters, NodeSettings] | None = None
        self._coerce_overrides()
        self.add_pre_set_parameters_callback(self._pre_set_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._params, self._settings = self._declare_all()
        self._life = self._declare_life()
        self._declaring = False
        self._refuse_unknown_overrides()

        self._map_params = self._params
        try:
            amap = load_map(self._params, log=self.get_logger().info, should_stop=lambda: not self.context.ok())
        except LoadCancelled:
            raise
        except Exception as exc:  # noqa: BLE001
            raise StartupError(f'cannot load the acceleration map of bearing {self._params.name}: {exc}') from exc
        self._loader = MapLoader(log=self.get_logger().info)
        self._map_status = 'ok'
        self._monitor = Monitor(amap, self._settings)
        self._monitor.warm_up()
        # the fields the callbacks read every time (bound views: a plain get() costs some microseconds)
        self._model_clock_ns = self._monitor.reader('clock_ns')
        self._contact_open = self._monitor.reader('contact_open')
        self._model_resets_now = self._monitor.reader('model_resets')
        prepare_touchdown_record(self._params)       # the load model, built now, not in the first touchdown's record
        self._ros_time_active = self.get_clock().ros_time_is_active
        self._time_source = STEADY_CLOCK
        self._steady_to_system_ns = time.time_ns() - time.monotonic_ns()   # once: the recordings' clock offset
        self._grid_offset_ns = 0

        self._overruns = 0
        self._cpu_mark_s = time.thread_time()     # the executor thread's CPU time at the end of its last callback
        self._max_work_s = 0.0
        self._max_cpu_s = 0.0
        self._late_ticks = 0
        self._model_resets = 0
        self._last_output_steady_ns: int | None = None   # the last publish of the outputs (tick or input)
        self._diag_steps = 0
        self._diag_model_ns: int | None = None
        self._step_rate_measured = 0.0

        # recording (parameters `record`, `log_dir`): every output is recorded after it is published, every input
        # after its callback ran (bearing_ros.nodes.recorder)
        self._deleted_parts: deque = deque()   # recorded parts with touchdowns the disk budget deleted, to mark
        #: the deletions marked so far (the last DELETIONS_KEPT): a touchdown committed after the budget deleted a
        #: part of its window (its end is known seconds after the part closed) is marked when it is committed
        self._deletions: deque = deque(maxlen=DELETIONS_KEPT)
        try:
            self._recorder = rec = NodeRecorder(self, clock_ns=self._recording_clock_ns,
                                                on_part_deleted=self._recording_part_deleted)
        except RecorderParameterError as exc:
            raise StartupError(str(exc)) from None
        self._pub_state = rec.publisher(self.create_publisher(JointState, 'bearing/state', OUTPUT_QOS))
        self._pub_speed = rec.publisher(self.create_publisher(Float64, 'bearing/race_speed', OUTPUT_QOS))
        self._pub_heat = rec.publisher(self.create_publisher(Float64, 'bearing/heat_rate', OUTPUT_QOS))
        self._pub_contact_heat = rec.publisher(self.create_publisher(Float64, 'bearing/contact_heat_rate', OUTPUT_QOS))
        self._pub_whirl = rec.publisher(self.create_publisher(Bool, 'bearing/whirl_risk', OUTPUT_QOS))
        # the thermal network: degrees Celsius as sensor_msgs/Temperature defines; the clearance in m
        self._pub_temperatures = [rec.publisher(self.create_publisher(Temperature, topic, OUTPUT_QOS))
                                  for topic in TEMPERATURE_TOPICS]
        self._pub_clearance = rec.publisher(self.create_publisher(Float64, 'bearing/internal_clearance', OUTPUT_QOS))
        self._pub_diag = rec.publisher(self.create_publisher(DiagnosticArray, '/diagnostics', OUTPUT_QOS))
        self._pub_whirl_detected = rec.publisher(self.create_publisher(Bool, 'bearing/whirl_detected', OUTPUT_QOS))
        # touchdown events: a late subscriber gets the last ones (reliable, transient local)
        self._pub_touchdowns = rec.publisher(self.create_publisher(DiagnosticStatus, 'bearing/touchdown_events',
                                                                   EVENT_QOS))
        # the model's validity (valid or not), latched; published at start and on every change
        self._pub_model_valid = rec.publisher(self.create_publisher(Bool, 'bearing/model_valid', LATCHED_QOS))
        self._open_life_log()
        self._event_thread = ThreadPoolExecutor(1, thread_name_prefix='touchdown_events')
        self._event_thread.submit(self._mark_deleted_recordings)     # parts deleted while the life log opened
        self.create_service(Trigger, '~/bearing_replaced', self._on_bearing_replaced)
        self._monitor_clock_running = False
        self._diag_name = status_name(self.get_name())
        self.create_service(Trigger, '~/reset', self._on_reset)

        # raw: the inputs arrive as CDR bytes and are decoded here (bearing_ros.recording.cdr: a few struct reads
        # instead of building WrenchStamped/Header/Time/Vector3 objects). The callbacks record those bytes
        # themselves, with the time the model took them at as the log time (see _log_ns).
        # the contact comes from rotor/contact_force or, with contact_source = position, from rotor/position
        if self._settings.contact_source == 'position':
            self._record_position = rec.input(PointStamped, 'rotor/position')
            self.create_subscription(PointStamped, 'rotor/position', self._on_position, INPUT_QOS, raw=True)
        else:
            self._record_force = rec.input(WrenchStamped, 'rotor/contact_force')
            self.create_subscription(WrenchStamped, 'rotor/contact_force', self._on_force, INPUT_QOS, raw=True)
        self._record_speed = rec.input(Float64, 'rotor/speed')
        self.create_subscription(Float64, 'rotor/speed', self._on_speed, INPUT_QOS, raw=True)
        self._timer = None
        self._housekeeping_timer = None
        self._start_timer()
        self._start_housekeeping_timer()
        self._pub_model_valid.publish(cdr.bool_(self._monitor.get('validity') == VALID))
        self.get_logger().info(
            f'bearing {self._params.name} ({self._params.ball_count} balls, '
            f'{"separator" if self._params.has_separator else "full complement"}, {self._params.traction_model}), '
            f'step_rate {self._settings.step_rate:g} Hz, publish_rate {self._settings.publish_rate:g} Hz, '
            f'rotor_radius {self._settings.rotor_radius:g} m')

    # --- parameters ------------------------------------------------------------------------------------------
    def _coerce_overrides(self) -> None:
        """Let a params file give ``0`` for a double parameter (rclpy would refuse the INTEGER type)."""
        overrides = getattr(self, '_parameter_overrides', None)
        if not isinstance(overrides, dict):
            return
        values = {name: p.value for name, p in overrides.items()}
        for name, value in bearing_overrides(values).items():
            if value is not values[name]:
                overrides[name] = Parameter(name, value=value)

    def _refuse_unknown_overrides(self) -> None:
        """A params file (or -p) that names a parameter this node does not have is an error, not silently ignored
        (a typo would otherwise run the default)."""
        overrides = getattr(self, '_parameter_overrides', None) or {}
        known = set(self._parameters) | set(RECORDER_PARAMETERS)
        unknown = sorted(set(overrides) - known)
        if unknown:
            name = unknown[0]
            raise StartupError(f"parameter '{name}' = {overrides[name].value!r} is not a parameter of {NODE_NAME} "
                               f'(bearing_node --list-parameters lists them)')

    def _override(self, name: str):
        overrides = getattr(self, '_parameter_overrides', None) or {}
        p = overrides.get(name)
        return None if p is None else p.value

    def _declare(self, name: str, default: Any, descriptor: ParameterDescriptor, spec=None) -> Any:
        value = self._override(name)
        if spec is not None and value is not None:
            try:
                spec.check(name, value)
            except ParameterError as exc:
                raise StartupError(str(exc)) from None
        try:
            return self.declare_parameter(name, default, descriptor).value
        except Exception as exc:  # noqa: BLE001 - rclpy's InvalidParameter*Exception: make it one line
            reason = getattr(exc, 'reason', None) or str(exc).replace('\n', ' ')
            raise StartupError(f"parameter '{name}' = {value!r} is invalid: {reason}") from None

    def _declare_all(self) -> tuple[BearingParameters, NodeSettings]:
        choice = self._declare('bearing', '', ParameterDescriptor(
            name='bearing', type=ParameterType.PARAMETER_STRING,
            description='preset bearing A-D of the paper; setting it (also at run time) sets every bearing '
                        "parameter to the preset's values, except those given explicitly. Empty: the preset named by "
                        "'name' if that is A-D, else A",
            additional_constraints="one of '', 'A', 'B', 'C', 'D'"))
        if str(choice).upper() not in BEARING_CHOICES:
            raise StartupError(f"parameter 'bearing' = {choice!r} is invalid: allowed one of '', 'A', 'B', 'C', 'D'")
        name_override = self._override('name')
        if choice:
            base = preset(choice)
        elif isinstance(name_override, str) and name_override.upper() in PRESET_VALUES:
            base = preset(name_override)
        else:
            base = preset('A')
        values: dict[str, Any] = {'name': self._declare('name', base.name, ParameterDescriptor(
            name='name', type=ParameterType.PARAMETER_STRING,
            description='bearing name (the hardware_id of its diagnostics status)'))}
        if not values['name']:
            raise StartupError("parameter 'name' = '' is invalid: allowed a non-empty string")
        for field, spec in BEARING_SPECS.items():
            values[field] = self._declare(field, getattr(base, field), _descriptor(field, spec), spec)
        try:
            params = BearingParameters.from_mapping(values, base=base)
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        node_values = {}
        for field, (default, spec) in NODE_PARAMETERS.items():
            if field == 'rotor_radius':
                default = params.rotor_radius_m
            # the contact source picks the input subscription, made once at start
            node_values[field] = self._declare(field, default, _descriptor(field, spec, read_only=field in
                                                                           READ_ONLY_PARAMETERS), spec)
        try:
            settings = NodeSettings().replace(bore_radius_m=params.bore_radius_m, **node_values)
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        return params, settings

    def _declare_life(self) -> LifeSettings:
        """The life parameters (damage rule) and ``event_db``, validated at start (one line, exit 2)."""
        values = {name: self._declare(name, default, _descriptor(name, spec), spec)
                  for name, (default, spec) in LIFE_PARAMETERS.items()}
        self._declare('event_db', '', ParameterDescriptor(
            name='event_db', type=ParameterType.PARAMETER_STRING,
            description="the bearing's life log (SQLite): one row per touchdown, kept across restarts; "
                        "'' = <log_dir>/bearing_events.sqlite"))
        try:
            return LifeSettings.from_mapping(values)
        except (ParameterError, ValueError) as exc:
            raise StartupError(str(exc)) from None

    def _pre_set_parameters(self, parameters: list[Parameter]) -> list[Parameter]:
        """ros2/demos style: coerce ``ros2 param set x 5`` to 5.0 for doubles; expand ``bearing`` to its preset."""
        out = []
        names = {p.name for p in parameters}
        for p in parameters:
            coerced = (coerce_parameter(p.name, p.value) if p.name in RECORDER_PARAMETERS
                       else bearing_overrides({p.name: p.value})[p.name])
            out.append(Parameter(p.name, value=coerced) if coerced is not p.value else p)
            if p.name == 'bearing' and isinstance(p.value, str) and p.value.upper() in PRESET_VALUES:
                base = preset(p.value)
                for field in ('name', *BEARING_SPECS):
                    if field not in names:
                        out.append(Parameter(field, value=getattr(base, field)))
        return out

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        bearing_changes, node_changes = {}, {}
        try:
            for p in parameters:
                if p.name == 'bearing':
                    if not isinstance(p.value, str) or p.value.upper() not in BEARING_CHOICES:
                        raise ParameterError('bearing', p.value, "one of '', 'A', 'B', 'C', 'D'")
                elif p.name == 'name':
                    if not isinstance(p.value, str) or not p.value:
                        raise ParameterError('name', p.value, 'a non-empty string')
                    bearing_changes['name'] = p.value
                elif p.name in BEARING_SPECS:
                    bearing_changes[p.name] = BEARING_SPECS[p.name].check(p.name, p.value)
                elif p.name in NODE_PARAMETERS:
                    node_changes[p.name] = NODE_PARAMETERS[p.name][1].check(p.name, p.value)
                elif p.name in LIFE_PARAMETERS:
                    LIFE_PARAMETERS[p.name][1].check(p.name, p.value)
                elif p.name == 'event_db' and not self._declaring:
                    raise ParameterError('event_db', p.value, 'set at start only (the life log stays open)')
            if self._declaring:   # one at a time while declaring: the cross-field checks come after
                return SetParametersResult(successful=True)
            params = self._params.replace(**bearing_changes) if bearing_changes else self._params
            settings = self._settings.replace(bore_radius_m=params.bore_radius_m, **node_changes)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._candidate = (params, settings)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        if self._declaring or self._candidate is None:
            return
        self._life = LifeSettings.from_mapping({name: self.get_parameter(name).value for name in LIFE_PARAMETERS})
        params, settings = self._candidate
        self._candidate = None
        old_settings = self._settings
        self._params, self._settings = params, settings
        self._monitor.configure(settings)
        if params.digest() != self._map_params.digest():
            self._map_status = 'rebuilding'
            self.get_logger().info(f'bearing parameters changed: loading the map of bearing {params.name} '
                                   f'in the background (the old map runs until it is ready)')
            self._loader.request(params)
        elif params.name != self._map_params.name:
            self._map_params = params
        if settings.publish_rate != old_settings.publish_rate:
            self._start_timer()
        if settings.diagnostic_period != old_settings.diagnostic_period:
            self._start_housekeeping_timer()

    def _start_timer(self) -> None:
        """The output clock: a steady timer at publish_rate, reset by every publish on input (so it fires only when
        no input has made the node publish for a whole period)."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._period_s = 1.0 / self._settings.publish_rate
        self._timer = self.create_timer(self._period_s, self._on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _start_housekeeping_timer(self) -> None:
        """Periodic diagnostics (every diagnostic_period) and the hand-over of a map rebuilt in the background."""
        if self._housekeeping_timer is not None:
            self.destroy_timer(self._housekeeping_timer)
        self._housekeeping_timer = self.create_timer(self._settings.diagnostic_period, self._on_housekeeping,
                                                     clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _poll_map(self) -> None:
        result = self._loader.take()
        if result is None:
            return
        params, amap, error = result
        if amap is None:
            self._map_status = f'rebuild failed: {error}'
            self.get_logger().error(f'map of bearing {params.name} failed, keeping the old map: {error}')
            return
        self._monitor.use_map(amap)
        self._map_params = params
        self._map_status = 'ok'
        self.get_logger().info(f'now running the map of bearing {params.name}')

    # --- time ------------------------------------------------------------------------------------------------
    def _model_now_ns(self) -> int | None:
        """The model clock's reading: steady time, or ROS time under use_sim_time (None before the first /clock),
        with its source and grid offset in ``_time_source`` / ``_grid_offset_ns`` for the monitor, which decides
        on restarts and new runs (:func:`bearing_ros.monitor.loop.take_clock`). The steady clock's grid is whole
        sub-steps of system time through the offset between the two clocks at start, so that the recordings (which
        log steady time plus that offset) rebuild it, and a system clock that jumps (NTP) moves nothing."""
        if self._ros_time_active:
            now = self.get_clock().now().nanoseconds
            if now == 0:
                return None
            self._time_source, self._grid_offset_ns = ROS_CLOCK, 0
            return now
        self._time_source, self._grid_offset_ns = STEADY_CLOCK, self._steady_to_system_ns
        return time.monotonic_ns()                     # CLOCK_MONOTONIC, rclpy's STEADY_TIME

    def _clock_changed(self, actions: int) -> None:
        """The monitor restarted its clock on another source, or began a new run because the clock went backwards
        (a looped replay): said once, and this node's run counters start again as with ``~/reset``."""
        self._diag_model_ns = None
        if actions & NEW_RUN:
            self._overruns = self._late_ticks = 0
            self._max_work_s = self._max_cpu_s = 0.0
            self.get_logger().warning(
                f'model clock went backwards (to {self._monitor.get("clock_ns") * 1e-9:.3f} s of '
                f'{"ROS" if self._time_source == ROS_CLOCK else "steady"} time): a new run, as ~/reset starts one '
                f'(heat energies, whirl latch, faults and counters cleared; the race and temperatures kept)')
        else:
            self.get_logger().warning(f'model clock restarted on '
                                      f'{"ROS time" if self._time_source == ROS_CLOCK else "the steady clock"}')

    def _log_ns(self, now_ns: int | None) -> int | None:
        """The log time of an input taken at model time ``now_ns``: that time itself under use_sim_time, else the
        steady time in system time (the offset of the last anchor), so that a recording's input times are exactly
        the node's, on the grid the replay and the re-simulation rebuild. None: the recording clock
        (``_recording_clock_ns``)."""
        if now_ns is None:
            return None
        return now_ns + self._grid_offset_ns

    def _recording_clock_ns(self) -> int:
        """The log time of the outputs and diagnostics: ROS time under use_sim_time (once /clock runs), else the
        steady clock in system time with the same offset as the inputs' log times (``_log_ns``), so that a long run
        keeps its inputs and outputs in order whatever the system clock does meanwhile."""
        if self._ros_time_active:
            ns = self.get_clock().now().nanoseconds
            if ns > 0:
                return ns
        return time.monotonic_ns() + self._steady_to_system_ns

    # --- callbacks ---------------------------------------------------------------------------------------------
    @_quiet_on_shutdown
    def _on_tick(self) -> None:
        """No publish for one period: the monitor's tick (advance to now, evaluate) and publish."""
        t0 = (time.perf_counter(), self._model_clock_ns())
        steady_ns = time.monotonic_ns()
        self._ros_time_active = self.get_clock().ros_time_is_active
        if (self._last_output_steady_ns is not None
                and steady_ns - self._last_output_steady_ns > 2e9 * self._period_s):
            self._late_ticks += 1
        self._last_output_steady_ns = steady_ns
        now = self._model_now_ns()
        if now is not None:
            self._act(self._monitor.on_tick(now, self._time_source, self._grid_offset_ns))
        self._account(t0)

    @_quiet_on_shutdown
    def _on_housekeeping(self) -> None:
        """Every diagnostic_period: the periodic /diagnostics (a change of level also publishes them at once) and a
        map rebuilt in the background."""
        self._poll_map()
        self._publish_diagnostics()
        self._cpu_mark_s = time.thread_time()      # its CPU time is not the next callback's

    def _account(self, t0: tuple[float, int]) -> tuple[float, float]:
        """Overrun: the callback's own work (CPU time of this thread) exceeded one tick period and the model time
        it covered (catching up after the process was held up is not an overrun unless it is slower than real time).
        The thread's CPU clock is a system call (microseconds, and a point where the kernel may switch to another
        process), so it is read once a callback, at its end: the callback's CPU time is taken as the thread's CPU
        time since the end of the previous callback (the executor's own work between callbacks included: an upper
        bound by tens of microseconds) and at most its wall time ``t0`` = (perf_counter, model clock ns) at its
        start. Returns (wall s, CPU s)."""
        end = time.thread_time()
        wall = time.perf_counter() - t0[0]
        cpu = end - self._cpu_mark_s
        self._cpu_mark_s = end
        if cpu > wall:
            cpu = wall
        if cpu > self._period_s and cpu > (self._model_clock_ns() - t0[1]) * 1e-9:
            self._overruns += 1
        if cpu > self._max_cpu_s:
            self._max_cpu_s = cpu
        if wall > self._max_work_s:
            self._max_work_s = wall
        return wall, cpu

    @_quiet_on_shutdown
    def _on_force(self, data: bytes) -> None:
        """A serialised geometry_msgs/WrenchStamped on rotor/contact_force."""
        t0 = (time.perf_counter(), self._model_clock_ns())
        now = self._model_now_ns()
        t_ns, running = (now, True) if now is not None else (t0[1], False)
        try:
            try:
                stamp_ns, fx, fy = cdr.read_wrench_stamped(data)
            except cdr.CdrError:
                actions = self._monitor.on_malformed(t_ns, True, running, self._time_source, self._grid_offset_ns)
            else:
                actions = self._monitor.on_force(t_ns, fx, fy, stamp_ns, running, self._time_source,
                                                 self._grid_offset_ns)
            self._act(actions, input_triggered=True)
            self._account(t0)
        finally:
            self._record_force(data, self._log_ns(now))

    @_quiet_on_shutdown
    def _on_position(self, data: bytes) -> None:
        """A serialised geometry_msgs/PointStamped on rotor/position (contact_source = position)."""
        t0 = (time.perf_counter(), self._model_clock_ns())
        now = self._model_now_ns()
        t_ns, running = (now, True) if now is not None else (t0[1], False)
        try:
            try:
                stamp_ns, x, y = cdr.read_point_stamped(data)
            except cdr.CdrError:
                actions = self._monitor.on_malformed_position(t_ns, running, self._time_source, self._grid_offset_ns)
            else:
                actions = self._monitor.on_position(t_ns, x, y, stamp_ns, running, self._time_source,
                                                    self._grid_offset_ns)
            self._act(actions, input_triggered=True)
            self._account(t0)
        finally:
            self._record_position(data, self._log_ns(now))

    @_quiet_on_shutdown
    def _on_speed(self, data: bytes) -> None:
        """A serialised std_msgs/Float64 on rotor/speed."""
        t0 = (time.perf_counter(), self._model_clock_ns())
        now = self._model_now_ns()
        t_ns, running = (now, True) if now is not None else (t0[1], False)
        try:
            try:
                speed = cdr.read_float64(data)
            except cdr.CdrError:
                actions = self._monitor.on_malformed(t_ns, False, running, self._time_source, self._grid_offset_ns)
            else:
                actions = self._monitor.on_speed(t_ns, speed, running, self._time_source, self._grid_offset_ns)
            self._act(actions, input_triggered=True)
            self._account(t0)
        finally:
            self._record_speed(data, self._log_ns(now))

    def _on_reset(self, request, response):
        """``~/reset`` (std_srvs/Trigger): a new run without a restart: heat energies, whirl latch, faults, the
        monitor's counters and this node's overrun and timing counters back to zero; /diagnostics at once."""
        self._monitor.reset_run()
        self._overruns = self._late_ticks = 0
        self._max_work_s = self._max_cpu_s = 0.0
        self._diag_model_ns = None
        self._publish_diagnostics()
        response.success = True
        response.message = 'heat energy, whirl latch and counters cleared'
        self.get_logger().info('reset: ' + response.message)
        return response

    def _act(self, actions: int, input_triggered: bool = False) -> None:
        """Carry out what the monitor returned: publish the outputs (an input-triggered publish restarts the
        output timer), publish /diagnostics on a change of level."""
        if actions & PUBLISH:
            if input_triggered:
                self._last_output_steady_ns = time.monotonic_ns()
                self._timer.reset()
            self._publish(actions & THERMAL)
        if actions & (NEW_RUN | CLOCK_RESTARTED):
            self._clock_changed(actions)
        if actions & TOUCHDOWN:
            self._finish_touchdown()
        if actions & VALIDITY:
            self._validity_changed()
        if actions & DIAGNOSTICS:
            self._publish_diagnostics()
        self._recorder.note_contact(self._contact_open())
        resets = self._model_resets_now()
        if resets != self._model_resets:
            self._model_resets = resets
            self.get_logger().error('model state became non-finite; restarting the race from rest')

    def _validity_changed(self) -> None:
        """The model's validity changed at this evaluation: bearing/model_valid, and one log line."""
        name, reason = self._monitor.validity()
        valid = self._monitor.get('validity') == VALID
        self._pub_model_valid.publish(cdr.bool_(valid))
        since = self._log_ns(int(self._monitor.get('validity_since_ns')))
        text = f'model validity: {name} at {since * 1e-9:.6f} s ({reason})'
        if valid:           # one call site per severity (rclpy)
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)

    # --- outputs -----------------------------------------------------------------------------------------------
    def _publish(self, thermal: bool) -> None:
        """The output row as CDR bytes (rclpy publishes them as they are, with no conversion of a Python message; a
        recording stores the same bytes): bearing/state and the rates, and the temperatures, the clearance and
        whirl_detected when ``thermal``."""
        (_, race_speed, cage_speed, race_angle, cage_angle, torque, heat, contact_heat, risk, _, _, *temperatures_k,
         clearance, whirl_detected) = self._monitor.output()[:OUTPUT_PUBLISHED]
        # the node's ROS time: /clock under use_sim_time, else the system clock (read directly: no rclpy Time object)
        stamp_ns = self.get_clock().now().nanoseconds if self._ros_time_active else time.time_ns()
        self._pub_state.publish(cdr.STATE_TEMPLATE.pack(stamp_ns, (race_angle, cage_angle), (race_speed, cage_speed),
                                                        (torque, 0.0)))
        self._pub_speed.publish(cdr.float64(race_speed))
        self._pub_heat.publish(cdr.float64(heat))
        self._pub_contact_heat.publish(cdr.float64(contact_heat))
        self._pub_whirl.publish(cdr.bool_(risk))
        if thermal:
            for pub, kelvin in zip(self._pub_temperatures, temperatures_k):
                pub.publish(cdr.TEMPERATURE_TEMPLATE.pack(stamp_ns, kelvin - 273.15))
            self._pub_clearance.publish(cdr.float64(clearance))
            self._pub_whirl_detected.publish(cdr.bool_(whirl_detected))

    # --- touchdowns and the life log ---------------------------------------------------------------------------
    def _open_life_log(self) -> None:
        """The life log at ``event_db`` (default ``<log_dir>/bearing_events.sqlite``) behind its writer
        (:class:`bearing_ros.events.EventJournal`) and the bearing's totals in it, so that a restarted node continues
        the counts. A log that cannot be opened is a problem (WARN), never a crash: the journal writes to a new log
        beside it (or keeps the events in memory) and says where."""
        path = str(self.get_parameter('event_db').value) or str(default_path(self.get_parameter('log_dir').value))
        self._life_log_error = None
        self._journal = EventJournal(path, log=self._log_line)
        try:
            self._totals = self._journal.totals(self._params.name)
        except LifeLogError as exc:  # the monitor runs on, counting from zero
            self._totals = Totals(1, 0, 0.0, 0.0, 1, None)
            self._life_log_error = f'life log {path}: totals not read: {exc}'
            self.get_logger().warning(self._life_log_error)
        self._pressure_exceeded = bool(self._totals.last_event and self._totals.last_event.pressure_limit_exceeded)

    def _log_line(self, level: str, message: str) -> None:
        """A line of the life log's writer into this node's log (any thread)."""
        logger = self.get_logger()          # one call site per severity (rclpy's logger requires it)
        if level == 'error':
            logger.error(message)
        elif level == 'warn':
            logger.warning(message)
        else:
            logger.info(message)

    def _finish_touchdown(self) -> None:
        """A touchdown ended: its record is finished (peak ball load and pressure from the load model, the damage
        rule, the life totals), committed to the life log (an fsync) and published on bearing/touchdown_events by
        the node's event thread, in order, so that the callback that saw it end takes no longer than any other.
        While another process holds the log's lock the event is published at once all the same and waits in memory
        for the journal's writer (:class:`~bearing_ros.events.EventJournal`)."""
        state = MONITOR_STATE.as_dict(self._monitor.state)
        recorder = self._recorder
        bag = str(recorder.path.parent) if recorder.path is not None and recorder.recording else ''
        # the event's times on the recordings' clock (system time, or ROS time under use_sim_time)
        state['touchdown_start_ns'] += self._grid_offset_ns
        state['touchdown_end_ns'] += self._grid_offset_ns
        self._event_thread.submit(self._record_touchdown, state, bag)

    def _record_touchdown(self, state: dict, bag: str) -> None:
        """The event thread's part of :meth:`_finish_touchdown`."""
        try:
            partial = touchdown_fields(state, self._map_params, bag,
                                       int(state['touchdown_start_ns']) if bag else None,
                                       int(state['touchdown_end_ns']) if bag else None, self.get_namespace())
            event = finish_event(partial, self._totals, self._life)
        except Exception as exc:  # noqa: BLE001 - never into the callback
            self._life_log_error = f'touchdown record failed: {exc}'
            self.get_logger().error(self._life_log_error)
            return
        self._totals = Totals(event.life, event.cumulative_drops, event.cumulative_heat_energy_j,
                              event.cumulative_damage, event.event_id + 1, event)
        self._pressure_exceeded = self._pressure_exceeded or event.pressure_limit_exceeded
        level, name, message, hardware_id, values = event_status(event, self._life)
        status = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=hardware_id)
        status.values = [KeyValue(key=k, value=v) for k, v in values]
        # committed now when the log is free (a published event is a committed one), else queued for the journal's
        # writer: the publish never waits for another process's lock
        self._journal.append(event)
        self._mark_if_deleted(event)
        try:
            self._pub_touchdowns.publish(status)
        except Exception:  # noqa: BLE001 - shut down meanwhile
            if self.context.ok():
                raise
        if self.context.ok():
            self.get_logger().info(f'touchdown {event.event_id}: {status.message}')

    def _recording_part_deleted(self, part) -> None:
        """The recording's disk budget deleted ``part`` (a LogPart that held touchdowns, or a killed one), from the
        budget's thread: its events are marked in the life log by the event thread, after the touchdowns that ended
        before."""
        self._deleted_parts.append((str(part.path), part.start_ns, part.end_ns, time.time_ns()))
        events = getattr(self, '_event_thread', None)
        if events is not None:
            events.submit(self._mark_deleted_recordings)

    def _mark_deleted_recordings(self) -> None:
        """The event thread's part of :meth:`_recording_part_deleted`: ``recording_deleted_ns`` of the events whose
        recording window the deleted parts held (the rows stay)."""
        while self._deleted_parts:
            deletion = self._deleted_parts.popleft()
            self._deletions.append(deletion)
            self._journal.recording_deleted(*deletion)

    def _mark_if_deleted(self, event) -> None:
        """On the event thread, after ``event`` was queued: the deletions of parts of its bag that held its window,
        marked before its row existed (its end is known after the part closed), are queued for it too (the journal
        writes in order: the row first; ``recording_deleted_ns`` keeps the first deletion)."""
        if not event.recording:
            return
        for path, start_ns, end_ns, deleted_ns in sorted(self._deletions, key=lambda d: d[3]):
            if (Path(path).parent.name == Path(event.recording).name and start_ns <= event.recording_end_ns
                    and end_ns >= event.recording_start_ns):
                self._journal.recording_deleted(path, start_ns, end_ns, deleted_ns)
                return

    def _on_bearing_replaced(self, request, response):
        """``~/bearing_replaced`` (std_srvs/Trigger): a new life for the bearing; its old events stay in the log. On
        the event thread, after the touchdowns that ended before it."""
        return self._event_thread.submit(self._replace_bearing, response).result()

    def _replace_bearing(self, response):
        try:
            # bounded: the service holds the executor (a locked log refuses it rather than stall the monitor)
            life = self._journal.bearing_replaced(self._params.name, time.time_ns(), timeout_s=0.5)
            self._totals = self._journal.totals(self._params.name)
        except Exception as exc:  # noqa: BLE001
            response.success = False
            response.message = f'bearing {self._params.name} not replaced: {exc}'
            return response
        self._pressure_exceeded = False
        self._publish_diagnostics()
        response.success = True
        response.message = f'bearing {self._params.name}: life {life} started'
        self.get_logger().info(response.message)
        return response

    def _problem_level(self, problems: list[str]) -> int:
        """ERROR once the bearing's life is used up (cumulative damage >= 1), WARN on any other problem."""
        if damage_level(self._totals.cumulative_damage, self._life) == 'error':
            return 2
        return 1 if problems else 0

    def _problems(self) -> list[str]:
        problems = [f'map {self._map_status}'] if self._map_status.startswith('rebuild failed') else []
        if self._life_log_error:
            problems.append(self._life_log_error)
        journal_problem = self._journal.problem()
        if journal_problem:
            problems.append(journal_problem)
        life_level = damage_level(self._totals.cumulative_damage, self._life)
        if life_level == 'error':
            problems.append(f'life used up: cumulative damage {self._totals.cumulative_damage:.3g} (replace the '
                            f'bearing, then call ~/bearing_replaced)')
        elif life_level == 'warn':
            problems.append(f'life: cumulative damage {self._totals.cumulative_damage:.3g} at or above damage_warn '
                            f'{self._life.damage_warn:g} (inspect or replace the bearing)')
        if self._pressure_exceeded:
            problems.append(f'a touchdown exceeded the contact pressure limit of '
                            f'{self._life.pressure_limit_pa / 1e6:.0f} MPa (ISO 76)')
        return problems + self._recorder.problems()

    def diagnostic_values(self, values: dict[str, str] | None = None) -> dict[str, str]:
        """The key/value pairs of the bearing's DiagnosticStatus: the monitor's, and this node's timing and
        recording (strings, never 'nan')."""
        if values is None:
            values = self._monitor.diagnostics(self._problems())[2]
        monitor = self._monitor
        steps, model_ns = monitor.get('steps'), monitor.get('clock_ns')
        if self._diag_model_ns is not None and model_ns > self._diag_model_ns:
            self._step_rate_measured = (steps - self._diag_steps) / ((model_ns - self._diag_model_ns) * 1e-9)
        self._diag_steps, self._diag_model_ns = steps, model_ns
        values.update({
            'overruns': fmt(self._overruns),
            'late_ticks': fmt(self._late_ticks),
            'max_callback_ms': fmt(self._max_work_s * 1e3),
            'max_callback_cpu_ms': fmt(self._max_cpu_s * 1e3),
            'step_rate': fmt(float(self._settings.step_rate)),
            'step_rate_measured': fmt(float(self._step_rate_measured)),
            'publish_rate': fmt(float(self._settings.publish_rate)),
            'map_status': self._map_status,
            'cumulative_drops': fmt(int(self._totals.cumulative_drops)),
            'cumulative_damage': fmt(float(self._totals.cumulative_damage)),
            'cumulative_heat_energy': fmt(float(self._totals.cumulative_heat_energy_j)),
            'life': fmt(int(self._totals.life)),
            'last_touchdown': (fmt(int(self._totals.last_event.event_id)) if self._totals.last_event else 'none'),
            'bearing': self._map_params.name,
            # on the recordings' clock, as the inputs' log times: the offline replay of the recording says the same
            'model_validity_since_ns': fmt(self._log_ns(int(monitor.get('validity_since_ns')))),
            'life_log': str(self._journal.log_path or 'memory'),
            'life_log_pending': fmt(int(self._journal.pending)),
            **self._recorder.diagnostic_values(),
        })
        return values

    def _publish_diagnostics(self) -> None:
        problems = self._problems()
        self._monitor.set_external_level(self._problem_level(problems))
        level, message, values = self._monitor.diagnostics(problems)
        # serialised here (struct packing: a tenth of building ~80 KeyValue messages for rclpy to convert)
        self._pub_diag.publish(cdr.diagnostic_array(
            self.get_clock().now().nanoseconds,
            [(level, self._diag_name, message, self._params.name, self.diagnostic_values(values).items())]))

    # --- introspection (tests, the scenario driver) ------------------------------------------------------------
    @property
    def settings(self) -> NodeSettings:
        return self._settings

    @property
    def bearing(self) -> BearingParameters:
        return self._params

    @property
    def level(self) -> int:
        return self._monitor.level

    @property
    def monitor(self) -> Monitor:
        """The ROS-free monitor this node drives (its records: inputs received, level, ...)."""
        return self._monitor

    def destroy_node(self) -> None:
        monitor, events = getattr(self, '_monitor', None), getattr(self, '_event_thread', None)
        if monitor is not None and events is not None and monitor.end_input():
            self._finish_touchdown()   # a touchdown in progress at shutdown ends at its last touch, as in the replay
        recorder = getattr(self, '_recorder', None)
        if recorder is not None:
            recorder.close()       # finalises the recording (Ctrl-C, SIGTERM and normal shutdown all end here)
        loader = getattr(self, '_loader', None)
        if loader is not None:
            loader.close()
        events = getattr(self, '_event_thread', None)
        if events is not None:
            events.shutdown(wait=True)          # every finished touchdown is committed before the log closes
        journal = getattr(self, '_journal', None)
        if journal is not None:
            journal.close()             # commits what waits (or writes it to an unsaved file, and says so)
        super().destroy_node()


# --- command line ---------------------------------------------------------------------------------------------
def parameter_table() -> str:
    """Markdown table of every parameter (for the README and --help)."""
    rows = ['| parameter | default | unit | allowed | description |', '|---|---|---|---|---|']
    a = preset('A')
    rows.append("| `bearing` | '' | | '', A, B, C, D | preset A-D; sets every bearing parameter (explicit ones win) |")
    rows.append('| `name` | A | | non-empty | bearing name, hardware_id of the diagnostics |')

    def allowed(spec):
        return 'true, false' if spec.unit == 'bool' else spec.allowed()

    for field, spec in BEARING_SPECS.items():
        rows.append(f'| `{field}` | {getattr(a, field)!r} | {spec.unit} | {allowed(spec)} | {spec.description} |')
    for field, (default, spec) in NODE_PARAMETERS.items():
        default = f'{a.rotor_radius_m:g} (R - d - c)' if field == 'rotor_radius' else repr(default)
        rows.append(f'| `{field}` | {default} | {spec.unit} | {allowed(spec)} | {spec.description} |')
    for field, (default, spec) in LIFE_PARAMETERS.items():
        rows.append(f'| `{field}` | {default!r} | {spec.unit} | {allowed(spec)} | {spec.description} |')
    rows.append("| `event_db` | '' | | | the life log (SQLite); '' = <log_dir>/bearing_events.sqlite |")
    for field, (default, unit, description) in RECORDER_PARAMETERS.items():
        rows.append(f'| `{field}` | {default!r} | {unit} | | {description} |')
    rows.append('| `use_sim_time` | False | bool | | advance the model by ROS time from /clock |')
    return '\n'.join(rows)


def _parse_cli(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='bearing_node', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Real-time touchdown monitor of an auxiliary ball bearing (race speed, heat, backward-whirl '
                    'risk, diagnostics).',
        epilog='Parameters go after --ros-args, e.g.\n'
               '  bearing_node --ros-args --params-file config/bearing_c.yaml -p publish_rate:=200.0\n'
               '  bearing_node --ros-args -p bearing:=B -r __ns:=/rotor1\n'
               'Without a params file the node runs bearing A. --list-parameters prints them all.')
    parser.add_argument('--list-parameters', action='store_true', help='print the parameter table and exit')
    parser.add_argument('--executor', choices=('events', 'single'), default='events',
                        help="rclpy executor: 'events' (rclpy.experimental.EventsExecutor, about a third of the CPU "
                             "per callback; the default when available) or 'single' (SingleThreadedExecutor)")
    return parser.parse_args(argv)


def make_executor(kind: str = 'events'):
    """The executor for ``main``: the EventsExecutor when asked for and available, else SingleThreadedExecutor."""
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
        except ImportError:
            pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def spin(node: Node, executor) -> None:
    """Spin node on executor (rclpy.spin) with a bounded wait per spin_once: the EventsExecutor of rclpy 7.1 never runs
    timers from ``spin()`` or ``spin_once()`` without a timeout, but does with one."""
    executor.add_node(node)
    stopped = []
    executor.context.on_shutdown(lambda: stopped.append(True))   # cheaper than Context.ok() per callback
    try:
        if executor.context.ok():
            while not stopped:
                executor.spin_once(timeout_sec=0.1)
    finally:
        try:
            executor.remove_node(node)
        except Exception:  # noqa: BLE001 - already shut down
            pass


def main(args: list[str] | None = None) -> int:
    limit_malloc_arenas(1)            # before any thread: freed C memory is reused, not left in other arenas
    argv = list(sys.argv if args is None else args)
    cli = _parse_cli(remove_ros_args(argv)[1:])
    if cli.list_parameters:
        print(parameter_table())
        return 0
    # Ctrl-C: rclpy's signal handler shuts the context down, which ends spin() cleanly. Python's own SIGINT handler
    # (set before rclpy.init, which chains to it) must then not raise KeyboardInterrupt in the middle of a callback.
    signal.signal(signal.SIGINT, lambda signum, frame: None)
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = BearingNode()
        # Everything built at start (maps, tables, rclpy entities) is long-lived: move it out of the collector's
        # reach so that a full collection has less to scan during a 1 ms tick.
        gc.collect()
        gc.freeze()
        spin(node, make_executor(cli.executor))
    except (KeyboardInterrupt, ExternalShutdownException, LoadCancelled):
        pass
    except StartupError as exc:
        print(f'bearing_node: error: {exc}', file=sys.stderr)
        code = 2
    except Exception:  # noqa: BLE001
        # SIGTERM/SIGINT shut the context down while a callback was publishing: that is a clean shutdown too
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
