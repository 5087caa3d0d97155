"""ROS-free core of ``bearing_node``: node settings, input gate, model runner, whirl-risk rule, diagnostics level.

Nothing here imports rclpy; ``bearing_node.py`` is a thin adapter that feeds ROS messages and clocks into these
classes and publishes what they return. Times are seconds of the *model clock* (the steady clock, or ROS time
under ``use_sim_time``) unless a name says ``_ns``.

Backward-whirl risk rule
------------------------
Friction at the rotor-race contact drives the rotor into backward whirl; the drive vanishes once the race turns at
the synchronous speed Omega_sync = rotor speed * rotor_radius / (R - d) (MODEL_NOTES "Backward whirl"). A bearing that
reaches Omega_sync quickly removes the drive; one that stalls below it under sustained contact keeps it. The node
therefore raises ``whirl_risk`` when **all** of these hold:

1. the rotor is in *sustained contact*: a contact session is open (W > ``whirl_contact_force``) and began at least
   ``whirl_min_contact_time`` ago. A session stays open through gaps shorter than ``whirl_clear_time`` (a bouncing,
   rubbing rotor is one session);
2. the race is not synchronised: Omega < (1 - ``sync_tolerance``) Omega_sync and the race is not locked to the rotor;
3. the acceleration map, integrated forward from the present race speed under the present W, predicts either a
   stall below Omega_sync, or a remaining time to sync longer than ``whirl_time_to_sync_threshold``.

The prediction comes from the map row at the present W (``transient.predict``), so the warning is raised as soon
as the contact has lasted ``whirl_min_contact_time``, long before the race actually stalls.
Hysteresis: once raised, the risk stays latched while the contact session lasts and the race is not synchronised
(a falling time-to-sync while the race spins up does not clear it). It clears when the race synchronises, or when
the contact ends, i.e. W has stayed at or below ``whirl_contact_force`` for ``whirl_clear_time``.

Diagnostics level: ERROR while a stall below Omega_sync is predicted under sustained contact; WARN on whirl risk,
on any input fault (held for ``fault_hold_time`` after the last bad sample) or a failed map rebuild; else OK.

Bad-input policy
----------------
Every input sample is checked before it reaches the model; a bad sample is **rejected and the last good value is
held** (the model keeps running on it), and ``input_fault`` names the fault for ``fault_hold_time`` s:

- ``contact_force:nonfinite`` - force.x or force.y NaN or infinite (force.z and the torque are not used);
- ``contact_force:absurd`` - W = hypot(force.x, force.y) above ``max_contact_force``;
- ``contact_force:stamp_order`` - header.stamp older than the newest accepted stamp (a zero stamp means
  "unstamped" and is not ordered). If only out-of-order samples arrive for longer than ``input_timeout`` (a
  publisher restarted with an earlier clock), the new sequence is accepted;
- ``rotor_speed:nonfinite``, ``rotor_speed:negative``, ``rotor_speed:absurd`` (above ``max_rotor_speed``);
- ``contact_force:malformed`` / ``rotor_speed:malformed`` - serialised bytes that do not decode as the topic's type
  (the node subscribes raw and decodes the CDR itself);
- ``contact_force:timeout`` / ``rotor_speed:timeout`` - no good sample for ``input_timeout`` s (counted from start
  before the first one): the last good value (0 before the first) is held and the fault stays until samples resume.

W is a magnitude: negative force components are a direction in the bearing frame, not a fault, so a "negative
force" cannot be expressed by a WrenchStamped and is not a separate case.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

from bearing_ros.model.parameters import FieldSpec, ParameterError

# --- levels (diagnostic_msgs/DiagnosticStatus values) ------------------------------------------------------------
OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}


# --- node settings ---------------------------------------------------------------------------------------------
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
}


@dataclass(frozen=True)
class NodeSettings:
    """Validated node parameters (SI units)."""

    rotor_radius: float = 0.03425
    step_rate: float = 5000.0
    publish_rate: float = 100.0
    publish_on_input: bool = True
    max_output_rate: float = 1000.0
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


# --- input gate --------------------------------------------------------------------------------------------------
class InputGate:
    """Validates input samples, holds the last good values, tracks timeouts and reports faults (see module doc)."""

    def __init__(self, settings: NodeSettings, start_s: float = 0.0):
        self.settings = settings
        self.force_n = 0.0
        self.rotor_speed_rad_s = 0.0
        self.last_force_s = start_s
        self.last_speed_s = start_s
        self.newest_stamp_ns = 0
        self._first_out_of_order_s: float | None = None
        self._faults: dict[str, float] = {}     # fault code -> model time of its last occurrence
        self.received = 0
        self.rejected = 0

    def _fault(self, code: str, now_s: float) -> bool:
        self._faults[code] = now_s
        self.rejected += 1
        return False

    def reject(self, code: str, now_s: float) -> bool:
        """A sample that could not be read at all (``code`` e.g. 'contact_force:malformed'). Returns False."""
        self.received += 1
        return self._fault(code, now_s)

    def offer_force(self, fx: float, fy: float, stamp_ns: int, now_s: float) -> bool:
        """One contact_force sample (force components, N; header stamp, ns; 0 = unstamped). True if accepted."""
        self.received += 1
        if not (math.isfinite(fx) and math.isfinite(fy)):
            return self._fault('contact_force:nonfinite', now_s)
        w = math.hypot(fx, fy)
        if not math.isfinite(w) or w > self.settings.max_contact_force:
            return self._fault('contact_force:absurd', now_s)
        if stamp_ns > 0:
            if stamp_ns < self.newest_stamp_ns:
                if self._first_out_of_order_s is None:
                    self._first_out_of_order_s = now_s
                if now_s - self._first_out_of_order_s <= self.settings.input_timeout:
                    return self._fault('contact_force:stamp_order', now_s)
                # only out-of-order samples for longer than input_timeout: a restarted publisher; accept its sequence
                self._faults['contact_force:stamp_order'] = now_s
            self.newest_stamp_ns = stamp_ns
        self._first_out_of_order_s = None
        self.force_n = w
        self.last_force_s = now_s
        return True

    def offer_speed(self, speed: float, now_s: float) -> bool:
        """One rotor_speed sample, rad/s. True if accepted."""
        self.received += 1
        if not math.isfinite(speed):
            return self._fault('rotor_speed:nonfinite', now_s)
        if speed < 0.0:
            return self._fault('rotor_speed:negative', now_s)
        if speed > self.settings.max_rotor_speed:
            return self._fault('rotor_speed:absurd', now_s)
        self.rotor_speed_rad_s = float(speed)
        self.last_speed_s = now_s
        return True

    def reset_time(self, now_s: float) -> None:
        """The model clock jumped (backwards, or a new clock source): restart timeouts and stamp ordering."""
        self.last_force_s = self.last_speed_s = now_s
        self.newest_stamp_ns = 0
        self._first_out_of_order_s = None
        self._faults = {k: now_s for k in self._faults}

    def faults(self, now_s: float) -> list[str]:
        """Active fault codes, sorted: timeouts (while they last) and bad samples within ``fault_hold_time``."""
        s = self.settings
        active = set()
        if now_s - self.last_force_s > s.input_timeout:
            active.add('contact_force:timeout')
        if now_s - self.last_speed_s > s.input_timeout:
            active.add('rotor_speed:timeout')
        for code, when in list(self._faults.items()):
            if now_s - when <= s.fault_hold_time:
                active.add(code)
            else:
                del self._faults[code]
        return sorted(active)


def fault_text(faults: list[str]) -> str:
    """The ``input_fault`` string: 'none' or the comma-separated codes."""
    return ', '.join(faults) if faults else 'none'


# --- prediction cache --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PredictionResult:
    stall_speed_rad_s: float | None
    time_to_sync_s: float | None


class Predictor:
    """Caches ``transient.predict`` (about 0.1 ms a call): recomputed when W changes by more than
    ``force_tolerance`` (relative), the sync speed by more than ``sync_tolerance`` (relative), or after ``period_s``.
    """

    def __init__(self, predict_fn, period_s: float = 0.005, force_tolerance: float = 0.01,
                 sync_tolerance: float = 0.002):
        self._predict = predict_fn
        self.period_s = period_s
        self.force_tolerance = force_tolerance
        self.sync_tolerance = sync_tolerance
        self._key = None
        self._result = PredictionResult(None, None)

    def invalidate(self) -> None:
        self._key = None

    def __call__(self, now_s: float, force_n: float, speed_rad_s: float, sync_rad_s: float) -> PredictionResult:
        if self._key is not None:
            t0, f0, s0 = self._key
            if (0.0 <= now_s - t0 < self.period_s and abs(force_n - f0) <= self.force_tolerance * max(f0, 1.0)
                    and abs(sync_rad_s - s0) <= self.sync_tolerance * max(s0, 1.0)):
                return self._result
        p = self._predict(force_n, speed_rad_s, sync_rad_s)
        stall = None if p.stall_speed_rad_s is None else float(p.stall_speed_rad_s)
        tts = None if p.time_to_sync_s is None else float(p.time_to_sync_s)
        if stall is not None and not math.isfinite(stall):
            stall = None
        if tts is not None and not math.isfinite(tts):
            tts = None
        self._result = PredictionResult(stall, tts)
        self._key = (now_s, force_n, sync_rad_s)
        return self._result


# --- whirl-risk rule ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WhirlStatus:
    risk: bool
    touching: bool              # W > whirl_contact_force now
    in_contact: bool            # a contact session is open (W above the threshold, gaps < whirl_clear_time)
    sustained: bool             # ... for at least whirl_min_contact_time
    contact_time_s: float       # age of the contact session, 0 without one
    synchronized: bool
    stall_predicted: bool       # touching, not synchronised, map predicts a stall below Omega_sync
    stall_speed_rad_s: float | None
    time_to_sync_s: float | None


class WhirlMonitor:
    """The backward-whirl risk rule of the module docstring, with its hysteresis."""

    def __init__(self, settings: NodeSettings):
        self.settings = settings
        self.contact_since: float | None = None
        self.last_touch: float | None = None
        self.risk = False

    def reset(self) -> None:
        self.contact_since = self.last_touch = None
        self.risk = False

    def update(self, now_s: float, force_n: float, race_speed_rad_s: float, sync_speed_rad_s: float,
               locked: bool, predictor=None) -> WhirlStatus:
        """Advance the rule to ``now_s``. ``predictor(now, W, speed, sync) -> PredictionResult`` is called only when
        the rotor touches a race that is not synchronised."""
        s = self.settings
        touching = force_n > s.whirl_contact_force
        if touching:
            self.last_touch = now_s
            if self.contact_since is None:
                self.contact_since = now_s
        elif self.contact_since is not None and now_s - self.last_touch >= s.whirl_clear_time:
            self.contact_since = None
        in_contact = self.contact_since is not None
        contact_time = max(now_s - self.contact_since, 0.0) if in_contact else 0.0
        sustained = in_contact and contact_time >= s.whirl_min_contact_time
        synchronized = locked or race_speed_rad_s >= (1.0 - s.sync_tolerance) * sync_speed_rad_s
        stall = tts = None
        if touching and synchronized:
            tts = 0.0
        elif touching and predictor is not None:
            prediction = predictor(now_s, force_n, race_speed_rad_s, sync_speed_rad_s)
            stall, tts = prediction.stall_speed_rad_s, prediction.time_to_sync_s
        stall_predicted = touching and not synchronized and stall is not None
        slow = touching and not synchronized and tts is not None and tts > s.whirl_time_to_sync_threshold
        if not in_contact or synchronized:
            self.risk = False
        elif sustained and (stall_predicted or slow):
            self.risk = True
        return WhirlStatus(self.risk, touching, in_contact, sustained, contact_time, synchronized, stall_predicted,
                           stall, tts)


def diagnostic_level(whirl: WhirlStatus, faults: list[str], problems: list[str] | None = None) -> tuple[int, str]:
    """(level, message) of the bearing's DiagnosticStatus (rule in the module docstring)."""
    parts = []
    level = OK
    if whirl.sustained and whirl.stall_predicted:
        level = ERROR
        parts.append(f'stall predicted at {whirl.stall_speed_rad_s:.0f} rad/s below sync under sustained contact')
    if whirl.risk:
        level = max(level, WARN)
        if not (whirl.sustained and whirl.stall_predicted):
            parts.append('backward-whirl risk: slow spin-up under sustained contact')
    if faults:
        level = max(level, WARN)
        parts.append('bad input: ' + fault_text(faults))
    for problem in problems or ():
        level = max(level, WARN)
        parts.append(problem)
    if not parts:
        if whirl.in_contact:
            parts.append('contact, race synchronised' if whirl.synchronized else 'contact, race spinning up')
        else:
            parts.append('no contact')
    return level, '; '.join(parts)


# --- model runner ------------------------------------------------------------------------------------------------
class ModelRunner:
    """Advances a ``BearingTransient`` on a fixed sub-step grid of 1/step_rate, in integer nanoseconds.

    ``advance_to(t_ns, W, sync)`` takes whole sub-steps up to ``t_ns`` with the inputs held (the fraction of a
    sub-step left over waits for the next call, so inputs take effect on the sub-step grid). When more than
    ``max_steps`` sub-steps are due (the process was stopped, or a sim clock jumped ahead) the excess is
    integrated in one exact step first (``BearingTransient.advance`` is exact for any dt) and ``catchups`` counts it.
    It also integrates the race and cage angles (trapezoidal per sub-step, wrapped to [0, 2 pi)).
    """

    def __init__(self, sim, step_rate_hz: float):
        self.sim = sim
        self.set_step_rate(step_rate_hz)
        self.time_ns: int | None = None
        self.steps = 0
        self.catchups = 0
        self.race_angle = 0.0
        self.cage_angle = 0.0

    def set_step_rate(self, step_rate_hz: float) -> None:
        self.step_ns = max(int(round(1e9 / step_rate_hz)), 1)
        self.step_s = self.step_ns * 1e-9

    def anchor(self, t_ns: int) -> None:
        self.time_ns = int(t_ns)

    def replace_sim(self, sim) -> None:
        """Swap in a transient on a new map, carrying the present state over."""
        sim.state = self.sim.state
        self.sim = sim

    @property
    def state(self):
        return self.sim.state

    def advance_to(self, t_ns: int, force_n: float, sync_rad_s: float, max_steps: int = 1000) -> int:
        """Sub-steps taken (the catch-up step counts as one)."""
        if self.time_ns is None:
            self.time_ns = int(t_ns)
            return 0
        n = (int(t_ns) - self.time_ns) // self.step_ns
        if n <= 0:
            return 0
        sim = self.sim
        two_pi = 2.0 * math.pi
        cage_ratio = sim.params.rolling_cage_ratio
        taken = 0
        if n > max_steps:
            extra = n - max_steps
            omega0 = sim.state.race_speed_rad_s
            state = sim.advance(extra * self.step_s, force_n, sync_rad_s)
            self._turn(0.5 * (omega0 + state.race_speed_rad_s) * extra * self.step_s, cage_ratio, two_pi)
            self.catchups += 1
            self.time_ns += extra * self.step_ns
            taken += 1
            n = max_steps
        h = self.step_s
        omega = sim.state.race_speed_rad_s
        angle = 0.0
        advance = sim.advance
        for _ in range(n):
            state = advance(h, force_n, sync_rad_s)
            angle += 0.5 * (omega + state.race_speed_rad_s) * h
            omega = state.race_speed_rad_s
        self._turn(angle, cage_ratio, two_pi)
        self.time_ns += n * self.step_ns
        taken += n
        self.steps += taken
        return taken

    def _turn(self, race_angle: float, cage_ratio: float, two_pi: float) -> None:
        if math.isfinite(race_angle):
            self.race_angle = (self.race_angle + race_angle) % two_pi
            self.cage_angle = (self.cage_angle + race_angle * cage_ratio) % two_pi


def finite(value: float, fallback: float = 0.0) -> float:
    """``value`` as a float if finite, else ``fallback`` (outputs are never non-finite)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return fallback
    return v if math.isfinite(v) else fallback


def fmt(value: Any) -> str:
    """A diagnostics value string: finite numbers with 6 significant digits, None as 'none', bools lower case."""
    if value is None:
        return 'none'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else 'none'
    return str(value)


def bearing_overrides(values: Mapping[str, Any]) -> dict[str, Any]:
    """Coerce ints given for float bearing fields (YAML ``0`` for ``0.0``) to float; other values unchanged."""
    from bearing_ros.model.parameters import BearingParameters
    specs = BearingParameters.field_specs()
    out = {}
    for key, value in values.items():
        spec = specs.get(key) or (NODE_PARAMETERS[key][1] if key in NODE_PARAMETERS else None)
        if (spec is not None and spec.unit not in ('count', 'bool') and spec.choices is None
                and isinstance(value, int) and not isinstance(value, bool)):
            value = float(value)
        out[key] = value
    return out
