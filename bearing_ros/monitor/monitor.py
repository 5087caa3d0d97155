"""One bearing's monitor: the loop of :mod:`bearing_ros.monitor.loop` with its records, called by the node event by
event and by the offline replay over a whole recording (no ROS)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterable

import numpy as np

from bearing_ros.model.jit import COMPILED, array, compile_source
from bearing_ros.model.rotor_contact import CONTACT_LAW, contact_law
from bearing_ros.model.thermal import THERMAL_CONSTANTS, step_factors, thermal_constants
from bearing_ros.model.transient import TRANSIENT_STATE, model_constants, model_tables, new_state

from .diagnostics import LEVEL_NAMES, diagnostic_message, diagnostic_values, validity_text
from .loop import (FORCE, FORCE_MALFORMED, MONITOR_CONFIG, MONITOR_STATE, NO_CLOCK_CHECK, OUTPUT_ROW, POSITION,
                   POSITION_MALFORMED, SPEED, SPEED_MALFORMED, VALIDITY_NAMES, config_from_settings, end_input_entry,
                   input_entry, new_monitor_state, replay_events, reset_entry, restart_entry, tick_entry)
from .settings import NodeSettings

#: the smallest slice of events between two progress reports of :meth:`Monitor.replay`
PROGRESS_SLICE_EVENTS = 10_000
#: the slice of events between two hand-overs of output rows (``on_rows``) of :meth:`Monitor.replay`: a consumer
#: (the offline writer) works on one slice while the loop runs the next
ROWS_SLICE_EVENTS = 5_000


@dataclass
class Events:
    """Input events in the order the monitor takes them: time (ns of the model clock), kind (``loop.FORCE``,
    ``loop.SPEED``, ``loop.POSITION``), and per event the force components (N; for a position event the journal
    centre x, y in m), header stamp (ns) and rotor speed (rad/s)."""

    time_ns: np.ndarray
    kind: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    stamp_ns: np.ndarray
    speed: np.ndarray

    @classmethod
    def merge(cls, force_t, force_stamp, fx, fy, speed_t, speed, position_t=(), position_stamp=(), px=(),
              py=()) -> 'Events':
        """Force, speed and position samples merged by time; at equal times the contact (force, position) before the
        speed, so that an output row published at that time answers the contact sample of that time."""
        nf, ns, npos = len(force_t), len(speed_t), len(position_t)
        times = np.concatenate([np.asarray(force_t, np.int64), np.asarray(speed_t, np.int64),
                                np.asarray(position_t, np.int64)])
        kinds = np.concatenate([np.full(nf, FORCE, np.int64), np.full(ns, SPEED, np.int64),
                                np.full(npos, POSITION, np.int64)])
        priority = np.concatenate([np.zeros(nf, np.int64), np.full(ns, 2, np.int64), np.ones(npos, np.int64)])
        order = np.lexsort((priority, times))

        def column(force_values, speed_values, position_values, dtype):
            return np.concatenate([np.asarray(force_values, dtype), np.asarray(speed_values, dtype),
                                   np.asarray(position_values, dtype)])[order]
        return cls(times[order], kinds[order], column(fx, np.zeros(ns), px, np.float64),
                   column(fy, np.zeros(ns), py, np.float64),
                   column(force_stamp, np.zeros(ns), position_stamp, np.int64),
                   column(np.zeros(nf), speed, np.zeros(npos), np.float64))

    def __len__(self) -> int:
        return len(self.time_ns)

    def contact_onsets(self, contact_force_n: float, contact_distance_m: float = 0.0) -> int:
        """At most the number of touchdowns: how many times W = |(fx, fy)| of the force events rises above
        ``contact_force_n``, plus how many times |r| of the position events rises above ``contact_distance_m``
        (a distance below the least clearance the thermal growth leaves)."""
        onsets = 0
        for kind, threshold in ((FORCE, contact_force_n), (POSITION, contact_distance_m)):
            chosen = self.kind == kind
            x, y = self.fx[chosen], self.fy[chosen]
            touching = np.sqrt(x * x + y * y) > threshold          # W (|r|) as the input gate computes it
            first = int(touching[:1].sum()) if len(touching) else 0
            onsets += int(np.count_nonzero(touching[1:] & ~touching[:-1])) + first
        return onsets


@dataclass
class Replay:
    """What the node would have published over a recording: the output rows (column arrays named as
    :data:`~bearing_ros.monitor.loop.OUTPUT_ROW`) and /diagnostics as (time ns, level, message, {key: value})."""

    rows: dict[str, np.ndarray]
    diagnostics: list[tuple[int, int, str, dict[str, str]]]
    model: dict[str, Any]            # the final race record
    state: dict[str, Any]            # the final monitor record
    touchdowns: list[dict[str, Any]]  # the monitor record at the end of each touchdown, in order


class Monitor:
    """The monitor of one bearing on one acceleration map and node settings (module docstring)."""

    def __init__(self, accel_map, settings: NodeSettings):
        self.model = new_state()
        self.state = new_monitor_state(accel_map.params.ambient_temperature_k)
        self.out = OUTPUT_ROW.new()
        self.configure(settings)
        self.use_map(accel_map)

    def warm_up(self) -> None:
        """Load the compiled loop now (numba loads each function from its disk cache on the first call, which can
        take a tenth of a second): one of each event through a throwaway copy of this monitor."""
        scratch = Monitor(self.accel_map, self.settings)
        scratch.restart_clock(0, 0)
        scratch.on_force(1_000_000, 100.0, 0.0, 0)
        scratch.on_speed(2_000_000, 100.0)
        scratch.on_malformed(3_000_000, True)
        scratch.on_tick(4_000_000)
        scratch.reset_run()
        scratch.end_input()
        scratch.diagnostics()

    # --- configuration -------------------------------------------------------------------------------------
    def configure(self, settings: NodeSettings) -> None:
        """New node settings (validated); the state carries over."""
        self.settings = settings
        self.config = config_from_settings(settings)
        self.step_ns = MONITOR_CONFIG.get(self.config, 'step_ns')
        self._refresh_step_factors()
        self.invalidate_prediction()

    def use_map(self, accel_map) -> None:
        """Run on another map (a rebuilt bearing); the race state carries over."""
        self.accel_map = accel_map
        self.params = accel_map.params
        self.tables = model_tables(accel_map)
        self.constants = model_constants(accel_map.params)
        self.thermal = thermal_constants(accel_map.params)
        # the entry points take it as a one-element holder: a numpy.record argument costs a compiled call some
        # microseconds of typing in Python, an array none
        self._thermal_holder = THERMAL_CONSTANTS.holder_of(self.thermal)
        self.contact_law = contact_law(accel_map.params)
        self._refresh_step_factors()
        self.invalidate_prediction()

    def _refresh_step_factors(self) -> None:
        """What the configuration record holds of the bearing: the thermal network's exact-step factors for the
        sub-step (``thermal_step_factors``), the material limit (``material_limit_k``) and the contact law seen from
        the frame (the position input's)."""
        thermal = getattr(self, 'thermal', None)
        if thermal is not None:
            MONITOR_CONFIG.set(self.config, 'thermal_step_factors', list(step_factors(thermal, self.step_ns * 1e-9)))
            MONITOR_CONFIG.set(self.config, 'material_limit_k', float(self.params.material_limit_temperature_k))
        law = getattr(self, 'contact_law', None)
        if law is not None:
            for name, field in (('contact_law_force_n', 'force_n'), ('contact_law_delta_m', 'static_delta_m'),
                                ('contact_law_slope_n_m', 'static_slope_n_m')):
                value = CONTACT_LAW.get(law, field)
                MONITOR_CONFIG.set(self.config, name, np.asarray(value) if COMPILED and isinstance(value, list)
                                   else value)

    def invalidate_prediction(self) -> None:
        MONITOR_STATE.set(self.state, 'cache_valid', False)

    def set_external_level(self, level: int) -> None:
        """The level of the adapter's own problems (a failed map rebuild or recording: WARN; a used-up bearing life:
        ERROR), below which the diagnostics level does not go."""
        MONITOR_STATE.set(self.state, 'external_level', int(level))

    # --- events --------------------------------------------------------------------------------------------
    def restart_clock(self, now_ns: int, origin_ns: int) -> None:
        restart_entry(self.state, int(now_ns), int(origin_ns))

    def reset_run(self) -> None:
        """Clear the heat energies, the whirl latch, the faults, the counters and the run totals (``~/reset``)."""
        reset_entry(self.model, self.state)

    def end_input(self) -> bool:
        """The input ended (the end of a recording, the node shutting down): a touchdown still in progress ends at
        its last touch (``loop.end_input_entry``). True: it did, and its record is in the state's ``touchdown_*``
        fields, to be finished as any other."""
        return bool(end_input_entry(self.model, self.state))

    def on_force(self, t_ns: int, fx: float, fy: float, stamp_ns: int, clock_running: bool = True,
                 source: int = NO_CLOCK_CHECK, grid_offset_ns: int = 0) -> int:
        """A contact force sample at model time ``t_ns`` (N, header stamp ns). ``source`` (STEADY_CLOCK, ROS_CLOCK)
        and ``grid_offset_ns``: the clock ``t_ns`` was read from, for :func:`.loop.take_clock` (which restarts the
        clock, or starts a new run when it went backwards); NO_CLOCK_CHECK: the caller restarts it. The actions."""
        return input_entry(self.model, self.state, self.tables, self.constants, self._thermal_holder, self.config,
                           source, t_ns, grid_offset_ns, clock_running, FORCE, fx, fy, stamp_ns, 0.0, self.out)

    def on_speed(self, t_ns: int, speed: float, clock_running: bool = True, source: int = NO_CLOCK_CHECK,
                 grid_offset_ns: int = 0) -> int:
        """A rotor speed sample (rad/s), as :meth:`on_force`."""
        return input_entry(self.model, self.state, self.tables, self.constants, self._thermal_holder, self.config,
                           source, t_ns, grid_offset_ns, clock_running, SPEED, 0.0, 0.0, 0, speed, self.out)

    def on_position(self, t_ns: int, x: float, y: float, stamp_ns: int, clock_running: bool = True,
                    source: int = NO_CLOCK_CHECK, grid_offset_ns: int = 0) -> int:
        """A rotor/position sample: the journal centre (x, y) in m from the bearing centre (the clock as
        :meth:`on_force`)."""
        return input_entry(self.model, self.state, self.tables, self.constants, self._thermal_holder, self.config,
                           source, t_ns, grid_offset_ns, clock_running, POSITION, x, y, stamp_ns, 0.0, self.out)

    def on_malformed_position(self, t_ns: int, clock_running: bool = True, source: int = NO_CLOCK_CHECK,
                              grid_offset_ns: int = 0) -> int:
        """A rotor/position sample whose bytes do not decode."""
        return input_entry(self.model, self.state, self.tables, self.constants, self._thermal_holder, self.config,
                           source, t_ns, grid_offset_ns, clock_running, POSITION_MALFORMED, 0.0, 0.0, 0, 0.0, self.out)

    def on_malformed(self, t_ns: int, force: bool, clock_running: bool = True, source: int = NO_CLOCK_CHECK,
                     grid_offset_ns: int = 0) -> int:
        """A sample whose bytes do not decode (``force``: on contact_force, else on rotor/speed)."""
        kind = FORCE_MALFORMED if force else SPEED_MALFORMED
        return input_entry(self.model, self.state, self.tables, self.constants, self._thermal_holder, self.config,
                           source, t_ns, grid_offset_ns, clock_running, kind, 0.0, 0.0, 0, 0.0, self.out)

    def on_tick(self, t_ns: int, source: int = NO_CLOCK_CHECK, grid_offset_ns: int = 0) -> int:
        """The output timer at model time ``t_ns`` (the clock as :meth:`on_force`)."""
        return tick_entry(self.model, self.state, self.tables, self.constants, self._thermal_holder, self.config,
                          source, t_ns, grid_offset_ns, self.out)

    # --- what to publish -------------------------------------------------------------------------------------
    def output(self) -> tuple:
        """The last output row as a tuple in :data:`OUTPUT_ROW` field order."""
        return OUTPUT_ROW.values(self.out)

    def get(self, name: str):
        """One field of the monitor record."""
        return MONITOR_STATE.get(self.state, name)

    def reader(self, name: str) -> Callable[[], Any]:
        """A function that returns one scalar field of the monitor record as it is now: for a hot path (a view of
        the field bound once; :meth:`get` looks the field up on every call, some microseconds)."""
        if COMPILED:
            return self.state[name].item
        record = self.state[0]
        return lambda: getattr(record, name)

    def model_value(self, name: str):
        """One field of the race record."""
        return TRANSIENT_STATE.get(self.model, name)

    @property
    def level(self) -> int:
        return int(self.get('level'))

    def diagnostics(self, problems: Iterable[str] = ()) -> tuple[int, str, dict[str, str]]:
        """(level, message, values) of the bearing's DiagnosticStatus now."""
        return self.status(TRANSIENT_STATE.as_dict(self.model), MONITOR_STATE.as_dict(self.state), problems)

    def status(self, model: dict[str, Any], state: dict[str, Any], problems: Iterable[str] = ()):
        level = int(state['level'])
        validity = validity_text(model, state, self.accel_map)
        message = diagnostic_message(state, problems, validity) or LEVEL_NAMES[level]
        values = diagnostic_values(model, state, self.settings.rotor_radius, self.params.bore_radius_m,
                                   self.params.name, validity)
        return level, message, values

    def validity(self) -> tuple[str, str]:
        """(name, reason) of the model's validity at the last evaluation (:func:`.loop.model_validity`)."""
        state = MONITOR_STATE.as_dict(self.state)
        reason = validity_text(TRANSIENT_STATE.as_dict(self.model), state, self.accel_map)
        return VALIDITY_NAMES[int(state['validity'])], reason

    # --- offline ---------------------------------------------------------------------------------------------
    def load_compiled(self) -> str:
        """Load the compiled offline loop (numba reads a compiled function from its disk cache, or compiles it, at
        its first call in a process): ``loop.replay_events`` on no events, which changes no state. Called before
        a replay is timed, as the map is built before it. Returns where the loop came from
        (:func:`~bearing_ros.model.jit.compile_source`: 'cache', 'compiled' or 'interpreted')."""
        columns, buffers = _loop_arguments(NO_EVENTS, 1, 1, 1)
        self._replay_events(columns, 0, buffers)
        return compile_source(replay_events)

    def load_compiled_loops(self) -> str:
        """Load (or compile, into the disk cache) both compiled loops, the node's (:meth:`warm_up`) and the offline
        one (:meth:`load_compiled`): after it, a node and a ``bearing_replay --offline`` in other processes load
        them from the cache. Returns where the offline loop came from."""
        self.warm_up()
        return self.load_compiled()

    def _replay_events(self, columns, stop: int, buffers) -> None:
        """``loop.replay_events`` on this monitor's records up to event ``stop`` (:func:`_loop_arguments`)."""
        replay_events(self.model, self.state, self.tables, self.constants, self.thermal, self.config, *columns, stop,
                      self.out, *buffers)

    def replay(self, events: Events, start_ns: int | None = None,
               progress: Callable[[int, int], None] | None = None,
               on_rows: Callable[[dict[str, np.ndarray]], None] | None = None) -> Replay:
        """Feed recorded ``events`` through the loop with the node's timers (``loop.replay_events``); the model
        clock starts at ``start_ns`` (default: the first event) on the sub-step grid, the race at rest.
        ``progress(done, total)`` is called about a hundred times when given; ``on_rows(columns)`` with the output
        rows of each slice of events as they are published (the rows of the whole replay are in the result too)."""
        n = len(events)
        if n == 0:
            raise ValueError('a replay needs at least one event')
        t0 = int(start_ns) if start_ns is not None else int(events.time_ns[0])
        self.restart_clock(t0, t0 - t0 % self.step_ns)
        end = int(events.time_ns[-1])
        tick_ns = MONITOR_CONFIG.get(self.config, 'tick_ns')
        diag_ns = max(MONITOR_CONFIG.get(self.config, 'diagnostics_ns'), 1)
        rows_cap = n + max(end - t0, 0) // tick_ns + 3
        diag_cap = max(end - t0, 0) // diag_ns + rows_cap + 3
        # a position event touches once |r| passes the clearance; half of it bounds that from below under heat
        columns, buffers = _loop_arguments(events, rows_cap, diag_cap,
                                           events.contact_onsets(self.settings.whirl_contact_force,
                                                                 0.5 * self.params.rotor_race_clearance_m) + 2)
        rows, diag_times, diag_models, diag_states, touchdown_states, counters = buffers
        piece = n if progress is None else max(PROGRESS_SLICE_EVENTS, -(-n // 100))
        if on_rows is not None:
            piece = min(piece, ROWS_SLICE_EVENTS)
        handed = 0
        while counters[3] == 0:
            self._replay_events(columns, int(counters[0]) + piece, buffers)
            if on_rows is not None and counters[1] > handed:
                on_rows(_columns(rows, handed, int(counters[1])))
                handed = int(counters[1])
            if progress is not None:
                progress(int(counters[0]), n)
        n_rows, n_diag = int(counters[1]), int(counters[2])
        diagnostics = []
        for k in range(n_diag):
            level, message, values = self.status(TRANSIENT_STATE.as_dict(diag_models, k),
                                                 MONITOR_STATE.as_dict(diag_states, k))
            diagnostics.append((int(diag_times[k]), level, message, values))
        touchdowns = [MONITOR_STATE.as_dict(touchdown_states, k) for k in range(int(counters[4]))]
        if self.end_input():               # the recording ends in a touchdown: it ends there, as the node's does
            touchdowns.append(MONITOR_STATE.as_dict(self.state))
        return Replay(_columns(rows, 0, n_rows), diagnostics, TRANSIENT_STATE.as_dict(self.model),
                      MONITOR_STATE.as_dict(self.state), touchdowns)


#: no input events (:meth:`Monitor.load_compiled`)
NO_EVENTS = Events(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, np.int64),
                   np.zeros(0))


def _loop_arguments(events: Events, rows_cap: int, diag_cap: int, touchdown_cap: int):
    """The event columns and the output buffers ``loop.replay_events`` takes, in its order: ([time, kind, fx, fy,
    stamp, speed], (rows, diagnostics times, models, states, touchdown states, counters))."""
    columns = [array(events.time_ns, np.int64), array(events.kind, np.int64), array(events.fx), array(events.fy),
               array(events.stamp_ns, np.int64), array(events.speed)]
    return columns, (OUTPUT_ROW.new_list(rows_cap), array(np.zeros(diag_cap, np.int64), np.int64),
                     TRANSIENT_STATE.new_list(diag_cap), MONITOR_STATE.new_list(diag_cap),
                     MONITOR_STATE.new_list(touchdown_cap), array(np.zeros(5, np.int64), np.int64))


def _columns(rows, start: int, stop: int) -> dict[str, np.ndarray]:
    """Output rows ``start`` to ``stop`` (exclusive) as column arrays (compiled: views into ``rows``, which the
    loop never writes again below its row counter)."""
    if COMPILED:
        return {name: rows[name][start:stop] for name in OUTPUT_ROW.names}
    return {name: np.array([getattr(rows[i], name) for i in range(start, stop)],
                           dtype=OUTPUT_ROW.dtype[name]) for name in OUTPUT_ROW.names}


def cache_compiled_loops(params, in_child: bool = True) -> str:
    """Fill the disk cache with both compiled loops for ``params`` (its map from the cache, or built): what a node
    and ``bearing_replay --offline`` load at their start. ``in_child``: in a spawned process of its own, so that the
    caller holds none of it (``make run`` drives the topics of its nodes: with the loops loaded in its own process,
    its subscriptions missed the first half second of outputs). Returns where the offline loop came from."""
    if in_child:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn')) as pool:
            return pool.submit(cache_compiled_loops, params, False).result()
    from bearing_ros.model.accel_map import build_map

    from .settings import NodeSettings
    return Monitor(build_map(params), NodeSettings().replace(rotor_radius=params.rotor_radius_m)).load_compiled_loops()
