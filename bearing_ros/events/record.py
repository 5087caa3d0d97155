"""The touchdown event record: one row of the life log, one ``diagnostic_msgs/DiagnosticStatus`` on ROS.

SI units throughout (s, N, N s, rad/s, J, W, Pa, K, m); times are integer nanoseconds (the node's clock, ROS time).
Field names carry their unit. Optional fields (None): ``time_to_sync_s`` (the race never synchronised),
``stall_speed_rad_s`` (no stall), the four peak temperatures and ``min_internal_clearance_m`` (until the thermal
model exists), ``recording_start_ns`` / ``recording_end_ns`` (no recording; then ``recording`` is '').

``heat_energy_j`` is the heat generated inside the bearing during the event, ``contact_heat_energy_j`` the heat at
the rotor-race contact; ``cumulative_heat_energy_j`` sums both over the events of this life (the energy the damage
rule counts, :mod:`bearing_ros.monitor.damage`).
"""
from __future__ import annotations

import dataclasses
import math
import operator
from dataclasses import dataclass
from typing import Any, Iterable, Mapping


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
    damage: float                      # fraction of a life this event consumed
    cumulative_drops: int              # events of this life, this one included
    cumulative_heat_energy_j: float    # heat_energy_j + contact_heat_energy_j summed over this life
    cumulative_damage: float           # damage summed over this life
    recording: str                     # path of the recording that holds the event, or ''
    recording_start_ns: int | None
    recording_end_ns: int | None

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
    """A diagnostics value: None 'none', bools 'true'/'false', ints exact, floats with 9 significant digits
    (NaN 'none', infinities 'inf' / '-inf'), strings as they are."""
    if value is None:
        return 'none'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return 'none'
        return f'{value:.9g}'
    return str(value)
