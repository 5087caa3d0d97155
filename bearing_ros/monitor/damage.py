"""The damage rule of one touchdown: numbers in, a fraction of the auxiliary bearing's life out.

A touchdown (drop) consumes a fraction ``d`` of the bearing's life; the life is used up at a cumulative damage of 1
(linear accumulation, Palmgren-Miner). One event consumes

    d = max(1 / rated_drops, E / rated_energy_j) * f_p,        E = heat_energy_j + contact_heat_energy_j,
    f_p = max(1, p_max / pressure_limit_pa) ** pressure_exponent,

- ``1 / rated_drops``: every drop costs at least one rated drop. Vendors and API 617 (magnetic bearing annex) rate
  auxiliary bearings in a stated number of drops / coast-downs before inspection; ISO 14839-5 gives no number. A
  drop count alone misses that a stall or backward whirl dissipates kW for seconds;
- ``E / rated_energy_j``: the energy the touchdown dissipated, inside the bearing (ball-race slip) and at the
  rotor-race contact. With Archard's law V = K W s / H and the friction work E = mu W s the worn volume is
  V = K E / (mu H), so a wear allowance V_allow is a rated energy ``V_allow mu H / K`` (the estimate of the default:
  docs/validation.md, "Touchdown events and life"). Per-drop energy and severity indices track backup-bearing
  degradation over repeated drops (Janse van Rensburg et al., Measurement 2017/2018);
- ``f_p``: a drop whose peak Hertz pressure exceeds the static-rating pressure of ISO 76 (4200 MPa for ball
  bearings) costs more. Rolling-contact life goes as load^-3 for ball bearings (ISO 281) and the Hertz point-contact
  pressure as load^(1/3), so life ~ p_max^-9 (the stress-life exponent used with Miner's rule by Sun & Palazzolo,
  J. Vib. Acoust. 2006); 1 at or below the limit, so it never credits a drop for a low pressure.

Summing ``max(...)`` over events is never below the larger of drops / rated_drops and total energy /
rated_energy_j: the rule is conservative against both ratings. ``d`` is monotone non-decreasing in each of
``heat_energy_j``, ``contact_heat_energy_j`` and ``peak_contact_pressure_pa``, and non-increasing in
``rated_drops``, ``rated_energy_j`` and ``pressure_limit_pa``; ``duration_s`` is checked but does not enter
(a long stall enters through its energy).

Pure Python: numbers in, numbers out; the defaults and ranges are :data:`LIFE_PARAMETERS`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

from bearing_ros.model.parameters import FieldSpec, ParameterError

__all__ = ['LIFE_PARAMETERS', 'LifeSettings', 'ParameterError', 'damage_level', 'event_damage', 'life_settings',
           'pressure_factor', 'pressure_limit_exceeded']

VALIDATION_PAGE = 'docs/validation.md, "Touchdown events and life"'

#: Life parameters: name -> (default, spec). Node parameters of the bearing node (and of the offline replay).
LIFE_PARAMETERS: dict[str, tuple[Any, FieldSpec]] = {
    'rated_drops': (100, FieldSpec(
        'count', 1, 10_000_000,
        description='drops the auxiliary bearing is rated for: every touchdown costs at least 1 / rated_drops of '
        'its life',
        source='set from the vendor rating or the acceptance test; API 617 magnetic bearing annex asks a stated '
        'number of coast-downs before inspection (number not verified), ISO 14839-5 gives none; 100 is a '
        'placeholder chosen for low-energy drops')),
    'rated_energy_j': (1.0e6, FieldSpec(
        'J', 0.0, 1e15, low_inclusive=False,
        description='energy dissipated by touchdowns (inside the bearing plus at the rotor-race contact) that uses '
        'up one life: a touchdown costs at least E / rated_energy_j',
        source='Archard estimate V_allow mu H / K for bearing A, 0.25-2.5 MJ for K = 1e-3 .. 1e-4 (' + VALIDATION_PAGE
        + '); 1 MJ chosen')),
    'pressure_limit_pa': (4200e6, FieldSpec(
        'Pa', 0.0, 1e11, low_inclusive=False,
        description='peak Hertz contact pressure above which a touchdown is flagged and costs more',
        source='ISO 76: the static load rating of ball bearings corresponds to 4200 MPa (recalled)')),
    'pressure_exponent': (9.0, FieldSpec(
        '', 0.0, 30.0,
        description='damage of a touchdown above the pressure limit is multiplied by (p_max / pressure_limit_pa) '
        '** pressure_exponent; 0 disables the overload term',
        source='ISO 281 ball bearing life ~ load^-3 and Hertz point contact p_max ~ load^(1/3): life ~ p_max^-9 '
        '(Harris & Kotzalas; Sun & Palazzolo 2006 use a stress-life curve with Miner\'s rule)')),
    'damage_warn': (0.8, FieldSpec(
        '', 0.0, 1.0, low_inclusive=False,
        description='cumulative damage at which the bearing is reported for inspection (WARN); at 1 the life is '
        'used up (ERROR)',
        source='chosen: leaves a fifth of the rated life to plan the replacement')),
}


@dataclass(frozen=True)
class LifeSettings:
    """Validated life parameters (SI units); the defaults are those of :data:`LIFE_PARAMETERS`."""

    rated_drops: int = 100
    rated_energy_j: float = 1.0e6
    pressure_limit_pa: float = 4200e6
    pressure_exponent: float = 9.0
    damage_warn: float = 0.8

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None = None) -> 'LifeSettings':
        """Validated settings from a mapping of (some of) :data:`LIFE_PARAMETERS`; the rest take their default.

        Raises :class:`ParameterError` (one line naming the parameter, value and allowed range) for a bad value
        and ``ValueError`` for an unknown name.
        """
        values = dict(values or {})
        unknown = sorted(set(values) - set(LIFE_PARAMETERS))
        if unknown:
            raise ValueError(f"unknown life parameter(s): {', '.join(unknown)}; known: "
                             + ', '.join(LIFE_PARAMETERS))
        checked = {}
        for name, (default, spec) in LIFE_PARAMETERS.items():
            checked[name] = spec.check(name, values.get(name, default))
        return cls(**checked)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def life_settings(life: 'LifeSettings | Mapping[str, Any] | None') -> LifeSettings:
    """``life`` as :class:`LifeSettings`: a LifeSettings as is, a mapping validated, None the defaults."""
    if isinstance(life, LifeSettings):
        return life
    return LifeSettings.from_mapping(life)


def _non_negative(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number >= 0, got {value!r}') from None
    if math.isnan(v) or v < 0.0:
        raise ValueError(f'{name} must be a number >= 0, got {value!r}')
    return v


def pressure_factor(peak_contact_pressure_pa: float | None, life: 'LifeSettings | Mapping[str, Any] | None' = None
                    ) -> float:
    """``max(1, p_max / pressure_limit_pa) ** pressure_exponent``; 1 when the pressure is not known (None)."""
    s = life_settings(life)
    if peak_contact_pressure_pa is None:
        return 1.0
    p = _non_negative('peak_contact_pressure_pa', peak_contact_pressure_pa)
    ratio = p / s.pressure_limit_pa
    if ratio <= 1.0 or s.pressure_exponent == 0.0:
        return 1.0
    try:
        return ratio ** s.pressure_exponent
    except OverflowError:
        return math.inf


def pressure_limit_exceeded(peak_contact_pressure_pa: float | None,
                            life: 'LifeSettings | Mapping[str, Any] | None' = None) -> bool:
    """True when the peak Hertz pressure is above ``pressure_limit_pa`` (None: not known, False)."""
    if peak_contact_pressure_pa is None:
        return False
    p = _non_negative('peak_contact_pressure_pa', peak_contact_pressure_pa)
    return p > life_settings(life).pressure_limit_pa


def event_damage(heat_energy_j: float, contact_heat_energy_j: float, peak_contact_pressure_pa: float | None,
                 duration_s: float, life: 'LifeSettings | Mapping[str, Any] | None' = None) -> float:
    """Fraction of the bearing's life one touchdown consumes (module docstring):

    ``max(1 / rated_drops, (heat_energy_j + contact_heat_energy_j) / rated_energy_j) * pressure_factor``.

    Energies in J (the heat generated inside the bearing and at the rotor-race contact during the event), the
    peak Hertz contact pressure in Pa (None: not known, no overload term), the duration in s (checked, not used).
    Negative or NaN inputs raise ``ValueError``; the result is > 0 and may be > 1 (a single drop that uses up
    more than one life).
    """
    s = life_settings(life)
    e = _non_negative('heat_energy_j', heat_energy_j) + _non_negative('contact_heat_energy_j', contact_heat_energy_j)
    _non_negative('duration_s', duration_s)
    base = max(1.0 / s.rated_drops, e / s.rated_energy_j)
    return base * pressure_factor(peak_contact_pressure_pa, s)


def damage_level(cumulative_damage: float, life: 'LifeSettings | Mapping[str, Any] | None' = None) -> str:
    """'ok' below ``damage_warn``, 'warn' from ``damage_warn``, 'error' from 1 (the life is used up)."""
    s = life_settings(life)
    if cumulative_damage >= 1.0:
        return 'error'
    if cumulative_damage >= s.damage_warn:
        return 'warn'
    return 'ok'
