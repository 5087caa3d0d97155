"""Offline re-simulation of recorded inputs (no DDS, no rclpy): what the node would have published.

The recorded inputs are fed in log-time order (their log times are the model times at which the live node took
them) through the node's own monitor loop (:class:`bearing_ros.monitor.Monitor`), with the node's timers: the
output ticks when no input published for a period and /diagnostics every ``diagnostic_period`` and on a change of
level. The loop is the node's, so the re-simulation of a recording made by the node repeats its arithmetic.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from bearing_ros.monitor import Events, Monitor, NodeSettings
from bearing_ros.monitor.damage import LifeSettings
from bearing_ros.monitor.diagnostics import THERMAL_KEYS
from bearing_ros.monitor.loop import VALIDITY_NAMES
from bearing_ros.monitor.touchdown import Totals, finish_event, touchdown_fields


def _empty(dtype=float) -> np.ndarray:
    return np.zeros(0, dtype)


@dataclass
class Inputs:
    """Recorded inputs: contact force samples (receive time ns, header stamp ns, fx, fy in N), rotor speed samples
    (receive time ns, rad/s) and rotor position samples (receive time ns, header stamp ns, x, y in m: the node's
    input with contact_source 'position')."""

    force_t: np.ndarray
    force_stamp: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    speed_t: np.ndarray
    speed: np.ndarray
    position_t: np.ndarray = field(default_factory=lambda: _empty(np.int64))
    position_stamp: np.ndarray = field(default_factory=lambda: _empty(np.int64))
    px: np.ndarray = field(default_factory=_empty)
    py: np.ndarray = field(default_factory=_empty)

    @property
    def count(self) -> int:
        return len(self.force_t) + len(self.speed_t) + len(self.position_t)

    def span_ns(self) -> tuple[int, int] | None:
        ts = [a for a in (self.force_t, self.speed_t, self.position_t) if len(a)]
        if not ts:
            return None
        return int(min(a[0] for a in ts)), int(max(a[-1] for a in ts))

    def window(self, start_ns: int | None, end_ns: int | None) -> 'Inputs':
        def sel(t):
            m = np.ones(len(t), bool)
            if start_ns is not None:
                m &= t >= start_ns
            if end_ns is not None:
                m &= t <= end_ns
            return m
        a, b, c = sel(self.force_t), sel(self.speed_t), sel(self.position_t)
        return Inputs(self.force_t[a], self.force_stamp[a], self.fx[a], self.fy[a], self.speed_t[b], self.speed[b],
                      self.position_t[c], self.position_stamp[c], self.px[c], self.py[c])

    def for_contact_source(self, contact_source: str) -> 'Inputs':
        """The inputs a node with ``contact_source`` ('force' or 'position') takes: that contact input and the
        speed (a recording of a rotor drop holds both contact inputs)."""
        empty_t, empty = np.zeros(0, np.int64), np.zeros(0)
        if contact_source == 'position':
            return Inputs(empty_t, empty_t, empty, empty, self.speed_t, self.speed, self.position_t,
                          self.position_stamp, self.px, self.py)
        return Inputs(self.force_t, self.force_stamp, self.fx, self.fy, self.speed_t, self.speed)

    def events(self) -> Events:
        """The samples as the loop's events, in time order."""
        return Events.merge(self.force_t, self.force_stamp, self.fx, self.fy, self.speed_t, self.speed,
                            self.position_t, self.position_stamp, self.px, self.py)


@dataclass
class Outputs:
    """What the node would have published: per output sample (time ns) the JointState/Float64/Bool values; the
    diagnostics as (time ns, level, message, {key: value})."""

    t: np.ndarray
    race_speed: np.ndarray
    cage_speed: np.ndarray
    race_angle: np.ndarray
    cage_angle: np.ndarray
    net_torque: np.ndarray
    heat_rate: np.ndarray
    contact_heat_rate: np.ndarray
    whirl_risk: np.ndarray
    sync_speed: np.ndarray
    thermal: np.ndarray                  # rows where the node also published the temperatures and the clearance
    temperatures_k: tuple                # journal, inner race, balls, outer race (K)
    internal_clearance: np.ndarray       # m
    whirl_detected: np.ndarray           # backward whirl measured (at the thermal rows)
    diagnostics: list = field(default_factory=list)
    touchdown_events: list = field(default_factory=list)     # (time ns published, TouchdownEvent)


def outputs_from_rows(rows: dict[str, np.ndarray], diagnostics: list | None = None) -> Outputs:
    """:class:`Outputs` from the monitor's output rows (column arrays named as ``loop.OUTPUT_ROW``)."""
    r = rows
    return Outputs(r['time_ns'], r['race_speed_rad_s'], r['cage_speed_rad_s'], r['race_angle_rad'],
                   r['cage_angle_rad'], r['net_torque_n_m'], r['heat_rate_w'], r['contact_heat_rate_w'],
                   r['whirl_risk'], r['sync_speed_rad_s'], r['thermal'], tuple(r[f'{key}_k'] for key in THERMAL_KEYS),
                   r['internal_clearance_m'], r['whirl_detected'], list(diagnostics or []))


@dataclass
class Summary:
    messages_replayed: int = 0
    inputs_rejected: int = 0
    duration: float = 0.0
    final_race_speed: float = 0.0
    final_sync_speed: float = 0.0
    reached_sync: bool = False
    time_to_sync: float | None = None
    stall_predicted: bool = False
    stall_speed: float | None = None
    whirl_risk_seconds: float = 0.0
    contact_seconds: float = 0.0
    peak_heat_rate: float = 0.0
    peak_contact_heat_rate: float = 0.0
    heat_energy: float = 0.0
    contact_heat_energy: float = 0.0
    touchdowns: list = field(default_factory=list)            # TouchdownEvent of each touchdown, in order
    peak_temperatures_k: dict = field(default_factory=dict)    # temperature_<body>: K
    min_internal_clearance: float | None = None                # m
    outside_validity_seconds: float = 0.0                      # model time outside the model's validity, s
    first_invalid_reason: str | None = None                    # the first validity other than 'valid', None: none
    first_invalid_time: float | None = None                    # s after the start, when it began
    final_validity: str = 'valid'
    wall_time_s: float = 0.0
    realtime_factor: float = 0.0


class Resimulator:
    """Re-simulates recorded inputs for one bearing map and node settings (module docstring)."""

    def __init__(self, amap, settings: NodeSettings, life: LifeSettings | None = None, recording: str = '',
                 namespace: str = ''):
        """``life``: the damage rule's parameters (default :data:`~bearing_ros.monitor.damage.LIFE_PARAMETERS`);
        ``recording``: the path the touchdowns are recorded in, ``namespace`` the bearing's namespace there (their
        ``recording`` and ``namespace`` fields)."""
        self.amap = amap
        self.params = amap.params
        self.settings = settings
        self.life = life or LifeSettings()
        self.recording = recording
        self.namespace = namespace

    def load_compiled(self) -> str:
        """Load the compiled loop into this process before a run is timed (:meth:`Monitor.load_compiled`); where it
        came from ('cache', 'compiled' or 'interpreted')."""
        return Monitor(self.amap, self.settings).load_compiled()

    def run(self, inputs: Inputs, start_ns: int | None = None, progress=None,
            on_outputs: Callable[[Outputs], None] | None = None) -> tuple[Outputs, Summary]:
        """Feed ``inputs``; the model clock starts at ``start_ns`` (default: the first input), the race at rest.
        ``progress(done, total)`` is called about a hundred times when given; ``on_outputs`` with the output rows of
        each slice of the replay as they are published (without diagnostics and touchdown events)."""
        wall0 = time.perf_counter()
        summary = Summary(messages_replayed=inputs.count)
        if inputs.count == 0:
            empty = np.zeros(0)
            return Outputs(np.zeros(0, np.int64), *([empty] * 7), np.zeros(0, bool), empty, np.zeros(0, bool),
                           (empty,) * 4, empty, np.zeros(0, bool)), summary
        monitor = Monitor(self.amap, self.settings)
        rows_callback = None if on_outputs is None else (lambda rows: on_outputs(outputs_from_rows(rows)))
        replay = monitor.replay(inputs.events(), start_ns, progress, rows_callback)
        outputs = outputs_from_rows(replay.rows, replay.diagnostics)
        state, model = replay.state, replay.model
        t0 = int(start_ns) if start_ns is not None else int(min(inputs.span_ns()))
        summary.inputs_rejected = int(state['inputs_rejected'])
        summary.duration = (inputs.span_ns()[1] - t0) * 1e-9
        summary.final_race_speed = model['race_speed_rad_s']
        summary.final_sync_speed = state['rotor_speed_rad_s'] * self.settings.rotor_radius / self.params.bore_radius_m
        summary.reached_sync = bool(state['reached_sync'])
        summary.time_to_sync = state['time_to_sync_ns'] * 1e-9 if state['reached_sync'] else None
        summary.stall_predicted = bool(state['stall_seen'])
        summary.stall_speed = state['stall_seen_speed_rad_s'] if state['stall_seen'] else None
        summary.whirl_risk_seconds = state['whirl_risk_ns'] * 1e-9
        summary.contact_seconds = state['contact_ns'] * 1e-9
        summary.peak_heat_rate = max(state['peak_heat_rate_w'], 0.0)
        summary.peak_contact_heat_rate = max(state['peak_contact_heat_rate_w'], 0.0)
        totals = Totals(1, 0, 0.0, 0.0, 1, None)           # a life of its own: the first touchdown is drop 1
        for touchdown in replay.touchdowns:
            partial = touchdown_fields(touchdown, self.params, self.recording, int(touchdown['touchdown_start_ns']),
                                       int(touchdown['touchdown_end_ns']), self.namespace)
            event = finish_event(partial, totals, self.life)
            totals = Totals(event.life, event.cumulative_drops, event.cumulative_heat_energy_j,
                            event.cumulative_damage, event.event_id + 1, event)
            summary.touchdowns.append(event)
            outputs.touchdown_events.append((int(touchdown['last_evaluation_ns']), event))
        summary.peak_temperatures_k = {key: float(state['peak_temperature_k'][i])
                                       for i, key in enumerate(THERMAL_KEYS)}
        summary.min_internal_clearance = float(state['min_internal_clearance_m'])
        summary.outside_validity_seconds = state['invalid_ns'] * 1e-9
        if state['first_invalid_known']:
            summary.first_invalid_reason = VALIDITY_NAMES[int(state['first_invalid_code'])]
            summary.first_invalid_time = (int(state['first_invalid_ns']) - t0) * 1e-9
        summary.final_validity = VALIDITY_NAMES[int(state['validity'])]
        summary.heat_energy = model['heat_energy_j']
        summary.contact_heat_energy = model['contact_heat_energy_j']
        summary.wall_time_s = time.perf_counter() - wall0
        summary.realtime_factor = summary.duration / summary.wall_time_s if summary.wall_time_s > 0 else 0.0
        self.final_model = model
        return outputs, summary
