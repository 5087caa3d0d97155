"""The monitor's settings: the node parameters that are not bearing parameters, validated where they enter.

Each parameter has a default and a :class:`FieldSpec` (unit, allowed range, description); :class:`NodeSettings` is
the validated, frozen set the monitor loop runs on. Times are seconds, rates Hz, forces N, speeds rad/s.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

from bearing_ros.model.parameters import BearingParameters, FieldSpec, ParameterError


#: Node parameters that are not bearing parameters: name -> (default, spec). ``rotor_radius`` has no fixed
#: default: it is R - d - c of the starting bearing.
NODE_PARAMETERS: dict[str, tuple[Any, FieldSpec]] = {
    'rotor_radius': (None, FieldSpec(
        'm', 0.0, 1.0, low_inclusive=False,
        description='rotor journal radius; Omega_sync = rotor speed * rotor_radius / (R - d). Default R - d - c '
        'of the starting bearing; must be less than the bore radius R - d')),
    'step_rate': (5000.0, FieldSpec(
        'Hz', 100.0, 100000.0, description='internal model rate: the model advances in sub-steps of 1/step_rate '
        '(exact integration over each), and inputs take effect on that grid, within 1/step_rate of arrival')),
    'publish_rate': (100.0, FieldSpec(
        'Hz', 1.0, 2000.0, description='rate of the steady-clock tick that advances the model to "now" and '
        'publishes the outputs; every publish on input restarts it, so it fires when no input has made the node '
        'publish for one period')),
    'publish_on_input': (True, FieldSpec(
        'bool', description='also publish the outputs as soon as an input sample arrives (low latency), at most '
        'max_output_rate times a second')),
    'max_output_rate': (1000.0, FieldSpec(
        'Hz', 1.0, 20000.0, description='upper bound on input-triggered output publishing (on average: one '
        'publish slot per 1/max_output_rate, which a sample may take up to half an interval early)')),
    'thermal_rate': (50.0, FieldSpec(
        'Hz', 1.0, 2000.0, description='rate of bearing/temperature/*, bearing/internal_clearance and '
        'bearing/whirl_detected (at most publish_rate; the network itself is stepped on every sub-step)')),
    'diagnostic_period': (1.0, FieldSpec(
        's', 0.01, 1.0, description='period of /diagnostics (also published at once on every change of level)')),
    'input_timeout': (0.5, FieldSpec(
        's', 0.001, 3600.0, description='an input with no good sample for this long is reported as timed out '
        '(its last good value is held)')),
    'fault_hold_time': (1.0, FieldSpec(
        's', 0.0, 3600.0, description='an input fault stays reported this long after the last bad sample')),
    'max_contact_force': (50000.0, FieldSpec(
        'N', 0.0, 1e7, low_inclusive=False, description='contact forces W above this are rejected as absurd')),
    'max_rotor_speed': (10000.0, FieldSpec(
        'rad/s', 0.0, 1e6, low_inclusive=False, description='rotor speeds above this are rejected as absurd')),
    'whirl_contact_force': (100.0, FieldSpec(
        'N', 0.0, 1e6, description='W above this counts as rotor-race contact (whirl rule)')),
    'whirl_min_contact_time': (0.05, FieldSpec(
        's', 0.0, 60.0, description='contact must have lasted this long to count as sustained (whirl rule)')),
    'whirl_time_to_sync_threshold': (0.15, FieldSpec(
        's', 0.0, 3600.0, low_inclusive=False, description='whirl risk when the predicted remaining time for the '
        'race to reach Omega_sync exceeds this under sustained contact')),
    'whirl_clear_time': (0.1, FieldSpec(
        's', 0.0, 60.0, description='contact has ended once W stayed at or below whirl_contact_force this long; '
        'the whirl risk then clears')),
    'sync_tolerance': (0.02, FieldSpec(
        '', 0.0, 0.5, description='the race counts as synchronised at Omega >= (1 - sync_tolerance) Omega_sync')),
    'temperature_warn': (393.15, FieldSpec(
        'K', 200.0, 1500.0, low_inclusive=False,
        description='WARN when the journal, a race or the balls are hotter: the grease limit of standard shielded '
        'and sealed deep-groove bearings, +110 to +120 C (NSK deep groove ball bearing catalogue, table 1)')),
    'temperature_error': (448.15, FieldSpec(
        'K', 200.0, 1500.0, low_inclusive=False,
        description='ERROR when the journal, a race or the balls are hotter: 52100 bearing steel is tempered at '
        'about 160-180 C and softens for good above about 175-200 C (THERMAL_AND_LIFE_NOTES "Limits")')),
    'whirl_detect_speed': (30.0, FieldSpec(
        'rad/s', 0.0, 1e5, description='measured whirl: the contact force direction turning faster than this is '
        'forward or backward whirl (slower: none)')),
    'whirl_detect_time': (0.02, FieldSpec(
        's', 0.0, 60.0, description='measured whirl: backward whirl lasting this long is published as '
        'bearing/whirl_detected')),
    'whirl_filter_time': (0.01, FieldSpec(
        's', 0.0, 10.0, description='measured whirl: time constant of the first-order filter on the rate of the '
        'force direction')),
    'thermal_horizon': (10.0, FieldSpec(
        's', 0.01, 3600.0, description='thermal seizure risk when the internal clearance is predicted to reach '
        'zero within this time under the present heat input (also the horizon of time_to_temperature_limit)')),
    'contact_source': ('force', FieldSpec(
        '', choices=('force', 'position'), description='where the contact comes from: force = rotor/contact_force '
        '(geometry_msgs/WrenchStamped, N); position = rotor/position (geometry_msgs/PointStamped, m: the journal '
        'centre in the bearing plane from the bearing centre), W estimated by the contact law of the bearing and its '
        'support (docs/node.md "Position input")')),
    'max_position_ratio': (10.0, FieldSpec(
        '', 1.0, 1000.0, description='position input: |r| above this many rotor clearances is rejected as absurd '
        '(rotor_position:absurd)')),
    'position_filter_time': (0.002, FieldSpec(
        's', 0.0, 1.0, description='position input: time constant of the first-order filter on the penetration '
        'rate (the difference quotient between samples)')),
}


@dataclass(frozen=True)
class NodeSettings:
    """Validated node parameters (SI units)."""

    rotor_radius: float = 0.03425
    step_rate: float = 5000.0
    publish_rate: float = 100.0
    publish_on_input: bool = True
    max_output_rate: float = 1000.0
    thermal_rate: float = 50.0
    diagnostic_period: float = 1.0
    input_timeout: float = 0.5
    fault_hold_time: float = 1.0
    max_contact_force: float = 50000.0
    max_rotor_speed: float = 10000.0
    whirl_contact_force: float = 100.0
    whirl_min_contact_time: float = 0.05
    whirl_time_to_sync_threshold: float = 0.15
    whirl_clear_time: float = 0.1
    sync_tolerance: float = 0.02
    temperature_warn: float = 393.15
    temperature_error: float = 448.15
    whirl_detect_speed: float = 30.0
    whirl_detect_time: float = 0.02
    whirl_filter_time: float = 0.01
    thermal_horizon: float = 10.0
    contact_source: str = 'force'
    max_position_ratio: float = 10.0
    position_filter_time: float = 0.002

    @staticmethod
    def spec(name: str) -> FieldSpec:
        return NODE_PARAMETERS[name][1]

    def replace(self, bore_radius_m: float | None = None, **changes: Any) -> 'NodeSettings':
        """A validated copy; raises ParameterError naming the field, the value and the allowed range."""
        checked = {}
        for key, value in changes.items():
            if key not in NODE_PARAMETERS:
                raise ParameterError(key, value, 'a node parameter (' + ', '.join(NODE_PARAMETERS) + ')')
            checked[key] = NODE_PARAMETERS[key][1].check(key, value)
        new = dataclasses.replace(self, **checked)
        if bore_radius_m is not None:
            new.check_consistency(bore_radius_m)
        return new

    def check_consistency(self, bore_radius_m: float) -> None:
        if self.rotor_radius >= bore_radius_m:
            raise ParameterError('rotor_radius', self.rotor_radius,
                                 f'(0, {bore_radius_m:g}) m: less than the bore radius R - d')
        if self.temperature_error <= self.temperature_warn:
            raise ParameterError('temperature_error', self.temperature_error,
                                 f'({self.temperature_warn:g}, 1500] K: above temperature_warn')


def bearing_overrides(values: Mapping[str, Any]) -> dict[str, Any]:
    """Coerce ints given for float bearing fields (YAML ``0`` for ``0.0``) to float; other values unchanged."""
    specs = BearingParameters.field_specs()
    out = {}
    for key, value in values.items():
        spec = specs.get(key) or (NODE_PARAMETERS[key][1] if key in NODE_PARAMETERS else None)
        if (spec is not None and spec.unit not in ('count', 'bool') and spec.choices is None
                and isinstance(value, int) and not isinstance(value, bool)):
            value = float(value)
        out[key] = value
    return out
