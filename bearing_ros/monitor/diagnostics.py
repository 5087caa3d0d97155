"""The bearing's diagnostics status, built once for the node and the offline replay: message and key/values.

The level itself is decided in the loop (:func:`bearing_ros.monitor.loop.diagnostic_level`); here the status of the
last evaluation (a :data:`~bearing_ros.monitor.loop.MONITOR_STATE` record as a dict) and the race state (a
:data:`~bearing_ros.model.transient.TRANSIENT_STATE` record as a dict) become the strings of a
``diagnostic_msgs/DiagnosticStatus``. Values are never 'nan': non-finite numbers are shown as 0 or 'none'.
"""
from __future__ import annotations

import math
from typing import Any, Iterable

from .loop import (CLEARANCE_LOST, ERROR, FAULT_CODES, MATERIAL_LIMIT, OK, OUTSIDE_MAP, VALID, VALIDITY_NAMES,
                   WARN)

LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}
#: the bodies of the thermal network, in its order (the housing is not a limit)
THERMAL_NAMES = ('journal', 'inner race', 'balls', 'outer race', 'housing')
THERMAL_KEYS = ('temperature_journal', 'temperature_inner_race', 'temperature_balls', 'temperature_outer_race')
#: the values that are the model's and outside its validity while ``model_validity`` is not ``valid``
#: (``outside_validity``)
MODEL_VALUE_KEYS = ('race_acceleration', 'heat_rate', 'contact_heat_rate', 'heat_energy', 'contact_heat_energy',
                    'stall_speed', 'time_to_sync', *THERMAL_KEYS, 'temperature_housing', 'internal_clearance',
                    'rotor_clearance', 'time_to_zero_clearance', 'time_to_temperature_limit')
#: the task of the status, as diagnostic_updater names a status ``<node name>: <task>``
DIAGNOSTIC_TASK = 'auxiliary bearing'


def status_name(node_name: str) -> str:
    """The DiagnosticStatus name: ``<node name>: auxiliary bearing`` (the bearing is its ``hardware_id``)."""
    return f'{node_name}: {DIAGNOSTIC_TASK}'


def finite(value: Any, fallback: float = 0.0) -> float:
    """``value`` as a float if finite, else ``fallback`` (outputs are never non-finite)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return fallback
    return v if math.isfinite(v) else fallback


def fmt(value: Any, digits: int = 6) -> str:
    """A diagnostics value string: finite numbers with ``digits`` significant digits, None and non-finite numbers
    as 'none', bools lower case, ints exact, strings as they are."""
    if value is None:
        return 'none'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f'{value:.{digits}g}' if math.isfinite(value) else 'none'
    return str(value)


def fault_codes(mask: int) -> list[str]:
    """The fault codes of a fault mask, sorted."""
    return [code for bit, code in enumerate(FAULT_CODES) if int(mask) >> bit & 1]


def fault_text(faults: list[str]) -> str:
    """The ``input_fault`` string: 'none' or the comma-separated codes."""
    return ', '.join(faults) if faults else 'none'


def validity_text(model: dict[str, Any], state: dict[str, Any], accel_map) -> str:
    """The short reason of the model's validity at the last evaluation (``model_validity_reason``): for a state
    reason the value that crossed its limit, for a map reason the map cell's own reason
    (:attr:`~bearing_ros.model.accel_map.AccelerationMap.validity_reason`) and the cell."""
    code = int(state['validity'])
    temps = state['temperature_k']
    if code == MATERIAL_LIMIT:
        hottest = max(range(4), key=lambda i: temps[i])
        return (f"{THERMAL_NAMES[hottest]} at {temps[hottest]:.0f} K, above the material limit "
                f"{accel_map.params.material_limit_temperature_k:.0f} K: the steel's properties no longer hold")
    if code == CLEARANCE_LOST:
        return (f"internal clearance {state['internal_clearance_m'] * 1e6:.1f} um <= 0: the loads are no longer the "
                "model's")
    if code == OUTSIDE_MAP:
        return (f"W {finite(model['contact_force_n']):.0f} N, race speed {finite(model['race_speed_rad_s']):.0f} "
                f"rad/s beyond the map's {accel_map.forces[-1]:.0f} N, {accel_map.speeds[-1]:.0f} rad/s")
    if finite(model['contact_force_n']) <= 0.0:
        return 'no contact'
    row, col = int(state['validity_row']), max(int(state['validity_col']), 0)
    regime = 1 if model['locked'] else 0
    if not (0 <= row < len(accel_map.forces) and col < len(accel_map.speeds)):
        return VALIDITY_NAMES[code]
    return (f"{accel_map.validity_reason[regime, row, col]} ({'locked' if regime else 'sliding'}, map cell "
            f"{accel_map.forces[row]:.0f} N, {accel_map.speeds[col]:.0f} rad/s)")


def diagnostic_message(state: dict[str, Any], problems: Iterable[str] = (), validity: str = '') -> str:
    """The status message for the level :func:`~bearing_ros.monitor.loop.diagnostic_level` decided: what made it
    ERROR or WARN, else the contact state; then, while the model is outside its validity, ``outside the model's
    validity (<name>): <validity>`` (not a level of its own)."""
    parts = []
    stalled = state['sustained'] and state['stalled']
    predicted = state['sustained'] and state['stall_predicted'] and not stalled
    stall_error = stalled or predicted
    if stalled:
        parts.append(f"stalled at {state['stalled_speed_rad_s']:.0f} rad/s below sync under sustained contact")
    if predicted:
        parts.append(f"stall predicted at {state['stall_speed_rad_s']:.0f} rad/s below sync under sustained contact")
    if state['whirl_risk'] and not stall_error:
        parts.append('backward-whirl risk: slow spin-up under sustained contact')
    temps = state['temperature_k']
    hottest = max(range(4), key=lambda i: temps[i])
    if state['temperature_error'] or state['temperature_warning']:
        if state['internal_clearance_m'] <= 0.0:
            parts.append(f"no internal clearance left ({state['internal_clearance_m'] * 1e6:.1f} um): thermal "
                         'seizure')
        elif state['thermal_seizure_risk']:
            parts.append(f"thermal seizure risk: internal clearance "
                         f"{state['internal_clearance_m'] * 1e6:.1f} um, zero in "
                         f"{state['time_to_zero_clearance_s']:.2f} s")
        parts.append(f"hottest: {THERMAL_NAMES[hottest]} at {temps[hottest]:.0f} K")
    faults = fault_codes(state['faults'])
    if faults:
        parts.append('bad input: ' + fault_text(faults))
    parts.extend(problems)
    if not parts:
        if state['in_contact']:
            parts.append('contact, race synchronised' if state['synchronized'] else 'contact, race spinning up')
        else:
            parts.append('no contact')
    code = int(state['validity'])
    if code != VALID:
        parts.append(f"outside the model's validity ({VALIDITY_NAMES[code]})" + (f': {validity}' if validity else ''))
    return '; '.join(parts)


def diagnostic_values(model: dict[str, Any], state: dict[str, Any], rotor_radius_m: float,
                      bore_radius_m: float, bearing_name: str, validity: str = '') -> dict[str, str]:
    """The key/value pairs of the bearing's DiagnosticStatus (strings) from a race record and a monitor record;
    ``validity`` the reason of the model's validity (:func:`validity_text`). While ``model_validity`` is not
    ``valid``, ``outside_validity`` lists the keys of :data:`MODEL_VALUE_KEYS` (else 'none')."""
    sync = state['rotor_speed_rad_s'] * rotor_radius_m / bore_radius_m
    race = model['race_speed_rad_s']
    slip = (sync - race) / sync if sync > 0 else 0.0
    evaluated = state['evaluated']
    return {
        'race_speed': fmt(finite(race)),
        'race_acceleration': fmt(finite(model['race_acceleration_rad_s2'])),
        'sync_speed': fmt(finite(sync)),
        'rotor_speed': fmt(finite(state['rotor_speed_rad_s'])),
        'slip_ratio': fmt(finite(slip)),
        'contact_force': fmt(finite(state['contact_force_n'])),
        'heat_rate': fmt(finite(model['heat_rate_w'])),
        'contact_heat_rate': fmt(finite(model['contact_heat_rate_w'])),
        'heat_energy': fmt(finite(model['heat_energy_j'])),
        'contact_heat_energy': fmt(finite(model['contact_heat_energy_j'])),
        'stall_predicted': fmt(bool(state['stall_predicted'])),
        'stalled': fmt(bool(state['stalled'])),
        'stall_speed': fmt(finite(state['stall_speed_rad_s']) if evaluated and state['stall_known'] else None),
        'time_to_sync': fmt(finite(state['time_to_sync_s']) if evaluated and state['sync_time_known'] else None),
        'whirl_risk': fmt(bool(state['whirl_risk'])),
        'contact': fmt(bool(state['in_contact'])),
        'contact_time': fmt(finite(state['contact_time_s'])),
        'sustained_contact': fmt(bool(state['sustained'])),
        'synchronized': fmt(bool(state['synchronized'])),
        'locked': fmt(bool(model['locked'])),
        'solution_exists': fmt(bool(model['solution_exists'])),
        'separator_force': fmt(finite(model['separator_force_n'])),
        'input_fault': fault_text(fault_codes(state['faults'])),
        'inputs_received': fmt(int(state['inputs_received'])),
        'inputs_rejected': fmt(int(state['inputs_rejected'])),
        'catchups': fmt(int(state['catchups'])),
        'steps': fmt(int(state['steps'])),
        'model_resets': fmt(int(state['model_resets'])),
        'model_time': fmt(finite(state['clock_ns'] * 1e-9)),
        **{key: fmt(finite(state['temperature_k'][i])) for i, key in enumerate(THERMAL_KEYS)},
        'temperature_housing': fmt(finite(state['temperature_k'][4])),
        'internal_clearance': fmt(finite(state['internal_clearance_m'])),
        'rotor_clearance': fmt(finite(state['rotor_clearance_m'])),
        'time_to_zero_clearance': fmt(_time(state['time_to_zero_clearance_s'])),
        'time_to_temperature_limit': fmt(_time(state['time_to_temperature_limit_s'])),
        'thermal_seizure_risk': fmt(bool(state['thermal_seizure_risk'])),
        'whirl_direction': {1: 'forward', -1: 'backward'}.get(int(state['whirl_direction']), 'none'),
        'whirl_speed': fmt(finite(state['whirl_speed_rad_s'])),
        'whirl_detected': fmt(bool(state['whirl_detected'])),
        'touchdown': fmt(bool(state['touchdown_active'])),
        'model_validity': VALIDITY_NAMES[int(state['validity'])],
        'model_validity_reason': validity or VALIDITY_NAMES[int(state['validity'])],
        'model_validity_since_ns': fmt(int(state['validity_since_ns'])),
        'outside_validity': 'none' if int(state['validity']) == VALID else ', '.join(MODEL_VALUE_KEYS),
        'bearing': bearing_name,
    }


def _time(seconds: float) -> float | None:
    """A predicted time, s: None ('none') when it lies beyond the horizon (inf)."""
    return float(seconds) if math.isfinite(seconds) else None
