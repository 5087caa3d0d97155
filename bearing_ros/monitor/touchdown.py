"""The touchdown event: its record (one row of the life log, one ``diagnostic_msgs/DiagnosticStatus`` on ROS) and
the one function that finishes it with the damage rule and the bearing's life totals (ROS-free; the node and the
offline replay both call :func:`finish_event`).

SI units throughout (s, N, N s, rad/s, J, W, Pa, K, m); times are integer nanoseconds on the recordings' clock
(system time, or ROS time under use_sim_time). Field names carry their unit. Optional fields (None):
``time_to_sync_s`` (the race never synchronised), ``stall_speed_rad_s`` (no stall), the four peak temperatures and
``min_internal_clearance_m`` (a record made without the thermal model), ``outside_validity_time_s`` and
``first_invalid_reason`` (a record made before the model's validity: events of an older life log read None; '' is
"never outside"), ``recording_start_ns`` / ``recording_end_ns`` (no recording; then ``recording`` is ''),
``namespace`` (the node's namespace, under which the recording holds the bearing's topics; None in a record made
before it), ``forward_whirl_time_s`` and ``whirl_direction`` (None in a record made before them) and
``peak_penetration_m`` (None: the node took the contact force, not the rotor's position).

The whirl direction of an event is ``backward`` when the measured whirl (the force direction's or the orbit's
angular speed) ran backward for at least ``whirl_detect_time`` at some point of it (``backward_whirl_time_s`` > 0),
else ``forward`` when it ran forward for some time, else ``none``: a backward whirl, however short against the
forward rolling around it, is the one that names the event.

``heat_energy_j`` is the heat generated inside the bearing during the event, ``contact_heat_energy_j`` the heat at
the rotor-race contact; ``cumulative_heat_energy_j`` sums both over the events of this life (the energy the damage
rule counts, :mod:`bearing_ros.monitor.damage`).
"""
from __future__ import annotations

import dataclasses
import math
import operator
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, NamedTuple

from .damage import LifeSettings, event_damage, life_settings, pressure_limit_exceeded
from .loop import VALIDITY_NAMES


@dataclass(frozen=True)
class TouchdownEvent:
    """One finished touchdown of one bearing, with the life totals after it (SI units, times in ns)."""

    event_id: int                      # 1, 2, ... per bearing, over all its lives
    bearing: str                       # hardware_id of the bearing
    life: int                          # which life of the bearing: 1 until the first replacement
    start_time_ns: int
    end_time_ns: int
    duration_s: float
    peak_contact_force_n: float
    mean_contact_force_n: float
    impulse_n_s: float
    max_race_speed_rad_s: float
    reached_sync: bool
    time_to_sync_s: float | None
    stall_speed_rad_s: float | None
    whirl_risk_time_s: float
    backward_whirl_time_s: float
    heat_energy_j: float
    contact_heat_energy_j: float
    peak_heat_rate_w: float
    peak_ball_load_n: float
    peak_contact_pressure_pa: float
    pressure_limit_exceeded: bool
    peak_temperature_journal_k: float | None
    peak_temperature_inner_race_k: float | None
    peak_temperature_balls_k: float | None
    peak_temperature_outer_race_k: float | None
    min_internal_clearance_m: float | None
    outside_validity_time_s: float | None    # time outside the model's validity during the event; None: not known
    first_invalid_reason: str | None         # the first validity other than 'valid' ('' none; None: not known)
    damage: float                      # fraction of a life this event consumed
    cumulative_drops: int              # events of this life, this one included
    cumulative_heat_energy_j: float    # heat_energy_j + contact_heat_energy_j summed over this life
    cumulative_damage: float           # damage summed over this life
    recording: str                     # path of the recording that holds the event, or ''
    recording_start_ns: int | None
    recording_end_ns: int | None
    namespace: str | None              # the node's namespace ('/drive_end'); None in a record made before it
    forward_whirl_time_s: float | None       # time the measured whirl ran forward (None: a record made before it)
    whirl_direction: str | None              # 'backward' (a sustained backward whirl), 'forward' or 'none'
    peak_penetration_m: float | None         # the orbit's deepest |r| - c (position input; None: force input)

    def __post_init__(self):
        # normalise numpy scalars and check kinds once, here: the database and the diagnostics see plain Python
        for f in dataclasses.fields(self):
            kind, optional = _KINDS[f.name]
            value = getattr(self, f.name)
            if value is None:
                if optional:
                    continue
                raise TypeError(f'TouchdownEvent.{f.name} must not be None')
            object.__setattr__(self, f.name, _coerce(f.name, kind, value))

    # --- ROS diagnostics --------------------------------------------------------------------------------------
    def as_key_values(self) -> list[tuple[str, str]]:
        """(key, value) strings for a ``diagnostic_msgs/DiagnosticStatus``, in field order: keys are the field
        names (SI units in the name), floats with 9 significant digits, None as 'none', bools 'true'/'false'."""
        return [(name, format_value(getattr(self, name))) for name in FIELD_NAMES]

    # --- database -------------------------------------------------------------------------------------------
    def as_row(self) -> tuple:
        """The values in :data:`FIELD_NAMES` order, as SQLite stores them (bools as 0/1)."""
        return tuple(int(v) if isinstance(v, bool) else v for v in (getattr(self, n) for n in FIELD_NAMES))

    @classmethod
    def from_row(cls, row: Mapping[str, Any] | Iterable[Any]) -> 'TouchdownEvent':
        """The event from a database row: a mapping by column name (``sqlite3.Row``, dict) or a sequence in
        :data:`FIELD_NAMES` order. SQLite stores NaN as NULL: NULL in a field that is not optional reads as NaN."""
        if hasattr(row, 'keys'):
            values = {name: row[name] for name in FIELD_NAMES}
        else:
            seq = list(row)
            if len(seq) != len(FIELD_NAMES):
                raise ValueError(f'a TouchdownEvent row has {len(FIELD_NAMES)} values, got {len(seq)}')
            values = dict(zip(FIELD_NAMES, seq))
        for name, value in values.items():
            kind, optional = _KINDS[name]
            if value is None and not optional and kind is float:
                values[name] = math.nan
            elif kind is bool and value is not None:
                values[name] = bool(value)
        return cls(**values)

    def as_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in FIELD_NAMES}


FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(TouchdownEvent))


def _kind(annotation: str) -> tuple[type, bool]:
    optional = annotation.endswith('| None')
    base = annotation.split('|')[0].strip()
    return {'int': int, 'float': float, 'bool': bool, 'str': str}[base], optional


_KINDS: dict[str, tuple[type, bool]] = {f.name: _kind(str(f.type)) for f in dataclasses.fields(TouchdownEvent)}

#: SQLite column type of each field.
SQL_TYPES: dict[str, str] = {name: {int: 'INTEGER', bool: 'INTEGER', float: 'REAL', str: 'TEXT'}[kind]
                             for name, (kind, _) in _KINDS.items()}
#: Fields that may be None (NULL).
OPTIONAL_FIELDS: frozenset[str] = frozenset(name for name, (_, optional) in _KINDS.items() if optional)


def _coerce(name: str, kind: type, value: Any) -> Any:
    if kind is bool:
        if isinstance(value, bool) or type(value).__name__ == 'bool_':
            return bool(value)
        raise TypeError(f'TouchdownEvent.{name} must be a bool, got {value!r}')
    if kind is int:
        if isinstance(value, bool):
            raise TypeError(f'TouchdownEvent.{name} must be an int, got {value!r}')
        try:
            return operator.index(value)
        except TypeError:
            raise TypeError(f'TouchdownEvent.{name} must be an int, got {value!r}') from None
    if kind is float:
        if isinstance(value, (bool, str)):
            raise TypeError(f'TouchdownEvent.{name} must be a number, got {value!r}')
        try:
            return float(value)
        except (TypeError, ValueError):
            raise TypeError(f'TouchdownEvent.{name} must be a number, got {value!r}') from None
    if not isinstance(value, str):
        raise TypeError(f'TouchdownEvent.{name} must be a str, got {value!r}')
    return value


def format_value(value: Any) -> str:
    """An event field as a diagnostics value (:func:`~bearing_ros.monitor.diagnostics.fmt` with 9 significant
    digits)."""
    from .diagnostics import fmt
    return fmt(value, 9)


class Totals(NamedTuple):
    """The current life of a bearing after its last event (what a restarted node continues from)."""

    life: int                          # current life, 1 until the first replacement
    cumulative_drops: int              # events in this life
    cumulative_heat_energy_j: float    # heat (inside the bearing + rotor-race contact) over this life, J
    cumulative_damage: float           # damage over this life
    next_event_id: int                 # event_id of the next event of this bearing (over all its lives)
    last_event: TouchdownEvent | None  # last event of this life, None if none


#: Fields :func:`finish_event` derives; a partial event must not give them.
DERIVED_FIELDS = frozenset({'event_id', 'life', 'damage', 'pressure_limit_exceeded', 'cumulative_drops',
                            'cumulative_heat_energy_j', 'cumulative_damage'})
#: Fields a partial event may leave out, with their default (``duration_s`` defaults to end - start).
PARTIAL_DEFAULTS: dict[str, Any] = {
    'time_to_sync_s': None, 'stall_speed_rad_s': None,
    'peak_temperature_journal_k': None, 'peak_temperature_inner_race_k': None, 'peak_temperature_balls_k': None,
    'peak_temperature_outer_race_k': None, 'min_internal_clearance_m': None,
    'outside_validity_time_s': None, 'first_invalid_reason': None, 'recording': '', 'recording_start_ns': None,
    'recording_end_ns': None, 'namespace': None, 'forward_whirl_time_s': None, 'whirl_direction': None,
    'peak_penetration_m': None,
}


def finish_event(partial_fields: Mapping[str, Any], totals: Totals,
                 life_params: LifeSettings | Mapping[str, Any] | None = None) -> TouchdownEvent:
    """The finished event from what the detector measured, the bearing's :class:`Totals` before it and the life
    parameters: applies the damage rule (:func:`~bearing_ros.monitor.damage.event_damage`) and the totals.

    ``event_id = totals.next_event_id``, ``life = totals.life``, ``cumulative_drops = previous + 1``,
    ``cumulative_heat_energy_j = previous + heat_energy_j + contact_heat_energy_j``, ``cumulative_damage = previous +
    damage``, ``pressure_limit_exceeded = peak_contact_pressure_pa > pressure_limit_pa``. ``partial_fields`` holds
    every other :class:`TouchdownEvent` field (those of :data:`PARTIAL_DEFAULTS` and ``duration_s`` may be left
    out); a derived or unknown field raises ``ValueError``. The node and the offline replay both call this.
    """
    life = life_settings(life_params)
    given = dict(partial_fields)
    derived = sorted(DERIVED_FIELDS & set(given))
    if derived:
        raise ValueError(f'finish_event derives {", ".join(derived)}: do not pass them')
    unknown = sorted(set(given) - set(FIELD_NAMES))
    if unknown:
        raise ValueError(f'unknown event field(s): {", ".join(unknown)}')
    fields = {**PARTIAL_DEFAULTS, **given}
    if 'duration_s' not in fields and 'start_time_ns' in fields and 'end_time_ns' in fields:
        fields['duration_s'] = (int(fields['end_time_ns']) - int(fields['start_time_ns'])) * 1e-9
    missing = sorted(set(FIELD_NAMES) - DERIVED_FIELDS - set(fields))
    if missing:
        raise ValueError(f'missing event field(s): {", ".join(missing)}')
    heat = float(fields['heat_energy_j'])
    contact_heat = float(fields['contact_heat_energy_j'])
    pressure = fields['peak_contact_pressure_pa']
    pressure = None if pressure is None or (isinstance(pressure, float) and math.isnan(pressure)) else pressure
    damage = event_damage(heat, contact_heat, pressure, float(fields['duration_s']), life)
    fields.update(
        event_id=totals.next_event_id,
        life=totals.life,
        damage=damage,
        pressure_limit_exceeded=pressure_limit_exceeded(pressure, life),
        cumulative_drops=totals.cumulative_drops + 1,
        cumulative_heat_energy_j=totals.cumulative_heat_energy_j + heat + contact_heat,
        cumulative_damage=totals.cumulative_damage + damage,
    )
    return TouchdownEvent(**fields)


def prepare_touchdown_record(params) -> None:
    """Build now what :func:`touchdown_fields` needs of the bearing (its load distribution model, solved once at
    1 kN, and the Hertz contacts of both races), so that the record of the first touchdown costs only its own solve:
    a node builds it at start, not in the event thread while its callbacks wait for the GIL."""
    from bearing_ros.model.contact import hertz_contact
    from bearing_ros.model.load_distribution import solve_load_distribution

    solve_load_distribution(params, 1000.0)
    for race in ('inner', 'outer'):
        hertz_contact(params, race)


def touchdown_fields(state: Mapping[str, Any], params, recording: str = '', recording_start_ns: int | None = None,
                     recording_end_ns: int | None = None, namespace: str | None = None) -> dict[str, Any]:
    """What the monitor measured of the touchdown that just ended (a monitor record as a dict, its ``touchdown_*``
    fields), as the partial fields of :func:`finish_event`. The peak ball load is the largest inner-race ball load
    of the load distribution (flexible ring) at the peak contact force, and the peak contact pressure its Hertz
    pressure p_max = 3 Q / (2 pi a b) (:mod:`bearing_ros.model.contact`), at the inner or outer race, whichever is
    higher."""
    from bearing_ros.model.contact import hertz_contact
    from bearing_ros.model.load_distribution import solve_load_distribution

    start, end = int(state['touchdown_start_ns']), int(state['touchdown_end_ns'])
    duration = max(end - start, 0) * 1e-9
    peak_force = float(state['touchdown_peak_force_n'])
    ball_load = float(max(solve_load_distribution(params, peak_force).ball_load_n)) if peak_force > 0 else 0.0
    pressure = float(max(hertz_contact(params, race).max_pressure_pa(ball_load) for race in ('inner', 'outer')))
    impulse = float(state['touchdown_impulse_n_s'])
    temps = state['touchdown_peak_temperature_k']
    clearance = float(state['touchdown_min_clearance_m'])
    backward, forward = state['touchdown_backward_whirl_ns'] * 1e-9, state['touchdown_forward_whirl_ns'] * 1e-9
    penetration = float(state['touchdown_peak_penetration_m'])
    return {
        'bearing': params.name, 'start_time_ns': start, 'end_time_ns': end, 'duration_s': duration,
        'peak_contact_force_n': peak_force, 'mean_contact_force_n': impulse / duration if duration > 0 else peak_force,
        'impulse_n_s': impulse, 'max_race_speed_rad_s': float(state['touchdown_max_race_speed_rad_s']),
        'reached_sync': bool(state['touchdown_reached_sync']),
        'time_to_sync_s': state['touchdown_time_to_sync_ns'] * 1e-9 if state['touchdown_reached_sync'] else None,
        'stall_speed_rad_s': (float(state['touchdown_stall_speed_rad_s']) if state['touchdown_stall_known']
                              and not state['touchdown_reached_sync'] else None),
        'whirl_risk_time_s': state['touchdown_whirl_risk_ns'] * 1e-9,
        'backward_whirl_time_s': backward,
        'heat_energy_j': max(float(state['touchdown_heat_j']), 0.0),
        'contact_heat_energy_j': max(float(state['touchdown_contact_heat_j']), 0.0),
        'peak_heat_rate_w': float(state['touchdown_peak_heat_rate_w']), 'peak_ball_load_n': ball_load,
        'peak_contact_pressure_pa': pressure,
        'peak_temperature_journal_k': float(temps[0]), 'peak_temperature_inner_race_k': float(temps[1]),
        'peak_temperature_balls_k': float(temps[2]), 'peak_temperature_outer_race_k': float(temps[3]),
        'min_internal_clearance_m': clearance if math.isfinite(clearance) else None,
        'outside_validity_time_s': state['touchdown_invalid_ns'] * 1e-9,
        'first_invalid_reason': (VALIDITY_NAMES[int(state['touchdown_first_invalid_code'])]
                                 if state['touchdown_first_invalid_code'] >= 0 else ''),
        'recording': recording, 'recording_start_ns': recording_start_ns, 'recording_end_ns': recording_end_ns,
        'namespace': namespace, 'forward_whirl_time_s': forward,
        'whirl_direction': whirl_direction(backward, forward),
        'peak_penetration_m': penetration if math.isfinite(penetration) else None,
    }


def whirl_direction(backward_whirl_time_s: float, forward_whirl_time_s: float) -> str:
    """The event's whirl direction (module docstring): 'backward', 'forward' or 'none'."""
    if backward_whirl_time_s > 0.0:
        return 'backward'
    return 'forward' if forward_whirl_time_s > 0.0 else 'none'


def event_status(event: TouchdownEvent, life: LifeSettings | Mapping[str, Any] | None = None) -> tuple:
    """The event as a diagnostic_msgs/DiagnosticStatus, for bearing/touchdown_events: (level, name ``touchdown
    <event_id>``, message, hardware_id (the bearing), [(key, value), ...] one per field). WARN when it exceeded the
    contact pressure limit or left the life at or above ``damage_warn``, ERROR when the life is used up."""
    from .damage import damage_level
    life_level = damage_level(event.cumulative_damage, life)
    level = 2 if life_level == 'error' else (1 if event.pressure_limit_exceeded or life_level == 'warn' else 0)
    message = (f'{event.duration_s:.3f} s, peak {event.peak_contact_force_n:.0f} N, '
               f'{"reached sync" if event.reached_sync else "did not reach sync"}, '
               f'damage {event.damage:.4g} (life total {event.cumulative_damage:.4g})')
    if event.outside_validity_time_s:
        message += (f", outside the model's validity for {event.outside_validity_time_s:.3f} s (first: "
                    f'{event.first_invalid_reason})')
    return level, f'touchdown {event.event_id}', message, event.bearing, event.as_key_values()
