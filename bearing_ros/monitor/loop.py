"""The monitor loop: every decision the node takes, written once, events in and actions out (no ROS).

The live node and the offline re-simulation both drive this loop; neither keeps an event policy of its own:

- ``on_input(t, sample)``: the model advances to the sample's arrival with the previous inputs held, the input gate
  validates the sample (bad samples are rejected and the last good value is held), an accepted sample is followed
  by one sub-step with it, and in the publish slots of ``max_output_rate`` the state is evaluated (faults, whirl
  rule, thermal status, touchdown record, level) and the output row is returned for publishing (which restarts the
  ``publish_rate`` output timer);
- ``on_tick(t)``: the output timer fired (no input published for one period): advance, evaluate, publish;
- the diagnostics timer (every ``diagnostic_period``) and a change of level publish /diagnostics.

Both return actions: PUBLISH (the row in ``out``), THERMAL (the temperatures, clearance and measured whirl too, at
most every tick), DIAGNOSTICS (the level, or the reason for ERROR, or the model's validity changed), TOUCHDOWN (a
touchdown ended; its record is in the ``touchdown_*`` fields), VALIDITY (the model's validity changed).

Model validity (:func:`model_validity`, docs/model.md "Validity"), decided at every evaluation: ``material_limit``
once the journal, a race or the balls is hotter than the bearing's ``material_limit_temperature_k``;
``clearance_lost`` while the internal clearance is at or below zero (followed after every sub-step, so the change is
dated to the sub-step the clearance went in, the same model time live and offline); ``outside_map`` with W or the
race speed beyond the map's grid; else the map's cell validity where the race is (``valid``, ``near_fold``,
``filled``, ``no_solution``; :func:`bearing_ros.model.transient.point_validity`, a table look-up). Not a level: the
time spent outside validity and the first reason are kept for the run and for each touchdown.

The hot functions are written in the subset of Python that numba compiles (:mod:`bearing_ros.model.jit`) and work
on named-field records: :data:`MONITOR_STATE` (model runner, input gate, whirl rule, prediction cache, publish
slots, diagnostics level, run totals, thermal network, measured whirl, the touchdown in progress),
:data:`MONITOR_CONFIG` (the settings in the units the loop uses) and :data:`OUTPUT_ROW` (what is published).
:func:`replay_events` is the offline loop over recorded events: it calls the same :func:`on_input` and :func:`on_tick`
as the node, so the two agree by construction.

Stepping: the model advances on a fixed grid of sub-steps of 1/step_rate in integer nanoseconds (whole multiples of
the sub-step in the recorded time); inputs take effect on that grid. The integration over each sub-step is exact
(:func:`bearing_ros.model.transient.advance`), and the heat it made steps the thermal network exactly over the same
sub-step (:func:`bearing_ros.model.transient.heat_network_step`); when more than ``max_steps`` sub-steps are due
(the process was held up, or a sim clock leapt) the excess is integrated in one exact step first and counted as a
catch-up. The race and cage angles are integrated trapezoidally per sub-step and wrapped to [0, 2 pi).

The model clock (:func:`take_clock`, before each of the node's events): the first reading, or one from another
source (steady clock, ROS time), restarts the clock on the grid (CLOCK_RESTARTED after the first); a reading more
than one sub-step behind the clock (a looped replay on /clock) starts a new run (:func:`start_new_run`, NEW_RUN: as
:func:`reset_run`, with a touchdown in progress ended with the old run and every timer restarted on the new clock);
a reading ahead by any amount is stepped, the excess as one catch-up.

Backward-whirl risk rule (docs/model.md "Backward whirl", decision 0035): raised under (1) sustained contact: a
contact session is open (W > ``whirl_contact_force``; gaps shorter than ``whirl_clear_time`` belong to the same
session) and began at least ``whirl_min_contact_time`` ago, when either (2) the race is not synchronised
(Omega < (1 - ``sync_tolerance``) Omega_sync and not locked) and the map row at the present W predicts a stall below
Omega_sync or a remaining time to sync above ``whirl_time_to_sync_threshold``, or (3) a backward whirl is measured
(``whirl_detected``). Once raised it stays latched while the session lasts, unless the race is synchronised and no
backward whirl is measured. Levels (:func:`diagnostic_level`): ERROR while a stall is predicted or the race is
stalled under sustained contact, above ``temperature_error`` or with no internal clearance; WARN on whirl risk, on
any input fault, above ``temperature_warn`` or on a predicted loss of clearance; at least the adapter's level for
its own problems; else OK.

Touchdown: it starts when the contact session opens and ends when it closes (the whirl rule's contact rule); the
record (start, last touch, impulse, peaks, energies, sync, stall, whirl times: at risk, in backward whirl, in forward
whirl; with the position input the orbit's peak penetration) is kept in the ``touchdown_*`` fields.
Measured whirl (:func:`measure_whirl`): the rate of the contact force's direction, filtered; backward (against the
rotor's spin) for longer than ``whirl_detect_time`` is ``whirl_detected``.

Input gate: force components non-finite -> ``contact_force:nonfinite``; W = sqrt(fx^2 + fy^2) above
``max_contact_force`` -> ``contact_force:absurd``; a header stamp older than the newest accepted one ->
``contact_force:stamp_order`` (a zero stamp is unstamped; only out-of-order samples for longer than
``input_timeout`` mean a restarted publisher, whose sequence is then accepted); rotor speed non-finite, negative or
above ``max_rotor_speed``; bytes that do not decode (``*:malformed``); no good sample for ``input_timeout``
(``*:timeout``). A fault is reported for ``fault_hold_time`` after its last occurrence.

Position input (``contact_source = position``): a rotor_position sample (the journal centre from the bearing
centre, m) is gated like a force (``rotor_position:nonfinite``; |r| above ``max_position_ratio`` rotor clearances
-> ``rotor_position:absurd``; ``:stamp_order``, ``:malformed``, ``:timeout``); an accepted one gives the penetration
delta = |r| - c (c after thermal growth, :func:`bearing_ros.model.thermal.rotor_clearance_m`, as the drop model's),
its filtered rate and W by the drop model's contact law (:func:`estimate_contact`); W along r / |r| then goes
through the same whirl measurement (the orbit angle) and contact record as a force sample.
"""
from __future__ import annotations

import math

import numpy as np

from bearing_ros.model.accel_map import CELL_VALIDITY_NAMES, VALID
from bearing_ros.model.jit import COMPILED, RecordType, fmax, jit
from bearing_ros.model.rotor_contact import LAW_POINTS, estimated_contact_force_n
from bearing_ros.model.thermal import (NODE_COUNT, internal_clearance_m, rotor_clearance_m, step_factors,
                                       thermal_step, time_to_zero_clearance_s)
from bearing_ros.model.transient import advance, heat_network_step, point_validity, predict_row, reset_state

from .settings import NodeSettings

# --- event kinds (what on_input is given; a POSITION event carries x, y in the fx, fy arguments) ----------------------
FORCE, SPEED, FORCE_MALFORMED, SPEED_MALFORMED, POSITION, POSITION_MALFORMED = 0, 1, 2, 3, 4, 5

# --- actions (bits of what on_input / on_tick return) ------------------------------------------------------------
PUBLISH = 1          # publish the output row
DIAGNOSTICS = 2      # the diagnostics level changed: publish /diagnostics now
THERMAL = 4          # publish the temperatures, the internal clearance and whirl_detected too (thermal_rate)
TOUCHDOWN = 8        # a touchdown ended: its record is in the monitor record (touchdown_*)
VALIDITY = 16        # the model's validity changed (``validity``, ``validity_since_ns``)
CLOCK_RESTARTED = 32  # the model clock restarted on another source (steady <-> ROS time)
NEW_RUN = 64         # the model clock went backwards (a looped replay): a new run began, as reset_run starts one

# --- model clock sources (the clock the adapter reads "now" from; take_clock) --------------------------------------
NO_CLOCK_CHECK, STEADY_CLOCK, ROS_CLOCK = -1, 0, 1

# --- model validity: the map's cell codes (model.accel_map: VALID, NEAR_FOLD, FILLED, NO_SOLUTION), then the state's
OUTSIDE_MAP, CLEARANCE_LOST, MATERIAL_LIMIT = 4, 5, 6
VALIDITY_NAMES = CELL_VALIDITY_NAMES + ('outside_map', 'clearance_lost', 'material_limit')

# --- input faults: bit numbers in the sorted order of their codes (a mask lists them sorted) -----------------------
FAULT_CODES = ('contact_force:absurd', 'contact_force:malformed', 'contact_force:nonfinite',
               'contact_force:stamp_order', 'contact_force:timeout', 'rotor_position:absurd',
               'rotor_position:malformed', 'rotor_position:nonfinite', 'rotor_position:stamp_order',
               'rotor_position:timeout', 'rotor_speed:absurd', 'rotor_speed:malformed', 'rotor_speed:negative',
               'rotor_speed:nonfinite', 'rotor_speed:timeout')
(FORCE_ABSURD, FORCE_MALFORMED_FAULT, FORCE_NONFINITE, FORCE_STAMP_ORDER, FORCE_TIMEOUT, POSITION_ABSURD,
 POSITION_MALFORMED_FAULT, POSITION_NONFINITE, POSITION_STAMP_ORDER, POSITION_TIMEOUT, SPEED_ABSURD,
 SPEED_MALFORMED_FAULT, SPEED_NEGATIVE, SPEED_NONFINITE, SPEED_TIMEOUT) = range(len(FAULT_CODES))
N_FAULTS = len(FAULT_CODES)

# --- diagnostics levels (diagnostic_msgs/DiagnosticStatus) -----------------------------------------------------------
OK, WARN, ERROR = 0, 1, 2

#: "never": the publish slot before the first input, a fault that has not occurred
NEVER_NS = -(1 << 62)
TWO_PI = 2.0 * math.pi

MONITOR_CONFIG = RecordType('MonitorConfig', [
    ('step_ns', np.int64), ('tick_ns', np.int64), ('slot_ns', np.int64), ('diagnostics_ns', np.int64),
    ('thermal_ns', np.int64),
    ('max_steps', np.int64),
    ('publish_on_input', np.bool_), ('rotor_radius_m', np.float64), ('input_timeout_s', np.float64),
    ('fault_hold_time_s', np.float64), ('max_contact_force_n', np.float64), ('max_rotor_speed_rad_s', np.float64),
    ('whirl_contact_force_n', np.float64), ('whirl_min_contact_time_s', np.float64),
    ('whirl_time_to_sync_threshold_s', np.float64), ('whirl_clear_time_s', np.float64),
    ('sync_tolerance', np.float64), ('predictor_period_s', np.float64), ('predictor_force_tolerance', np.float64),
    ('predictor_sync_tolerance', np.float64), ('temperature_warn_k', np.float64),
    ('temperature_error_k', np.float64), ('thermal_horizon_s', np.float64),
    ('thermal_prediction_period_s', np.float64), ('thermal_step_factors', np.float64, 10),
    ('whirl_detect_speed_rad_s', np.float64),
    ('whirl_detect_time_s', np.float64), ('whirl_filter_time_s', np.float64),
    # the position input: the contact source, the gate's bound on |r| over the clearance, the penetration-rate
    # filter, and the bearing's contact law seen from the frame (model.rotor_contact, set with the map)
    ('contact_source_position', np.bool_), ('max_position_ratio', np.float64), ('position_filter_time_s', np.float64),
    ('contact_law_force_n', np.float64, LAW_POINTS), ('contact_law_delta_m', np.float64, LAW_POINTS),
    ('contact_law_slope_n_m', np.float64, LAW_POINTS),
    # the model's validity: the bearing's material limit, K (set with the map)
    ('material_limit_k', np.float64)])

MONITOR_STATE = RecordType('MonitorState', [
    # model runner: the sub-step grid in ns of the model clock
    ('clock_ns', np.int64), ('anchored', np.bool_), ('clock_source', np.int64), ('steps', np.int64),
    ('catchups', np.int64),
    ('model_resets', np.int64), ('race_angle_rad', np.float64), ('cage_angle_rad', np.float64),
    # input gate: the last good values (held), the newest stamp, faults (model time of the last occurrence, s)
    ('contact_force_n', np.float64), ('rotor_speed_rad_s', np.float64), ('last_force_s', np.float64),
    ('last_speed_s', np.float64), ('newest_stamp_ns', np.int64), ('out_of_order', np.bool_),
    ('out_of_order_since_s', np.float64), ('inputs_received', np.int64), ('inputs_rejected', np.int64),
    ('fault_time_s', np.float64, N_FAULTS),
    # position input: the last accepted sample, the penetration and its filtered rate, the force estimated from them
    ('last_position_s', np.float64), ('position_known', np.bool_), ('position_ns', np.int64),
    ('position_x_m', np.float64), ('position_y_m', np.float64), ('penetration_m', np.float64),
    ('penetration_rate_m_s', np.float64),
    # whirl rule: the contact session and the latched risk
    ('contact_open', np.bool_), ('contact_since_s', np.float64), ('last_touch_s', np.float64),
    ('whirl_risk', np.bool_),
    # the status of the last evaluation
    ('evaluated', np.bool_), ('touching', np.bool_), ('in_contact', np.bool_), ('sustained', np.bool_),
    ('contact_time_s', np.float64), ('synchronized', np.bool_), ('stall_predicted', np.bool_),
    ('stall_known', np.bool_), ('stall_speed_rad_s', np.float64), ('stalled', np.bool_),
    ('stalled_speed_rad_s', np.float64), ('sync_time_known', np.bool_),
    ('time_to_sync_s', np.float64), ('faults', np.int64), ('level', np.int64), ('external_level', np.int64),
    # prediction cache (the map-row integration costs about 0.1 ms)
    ('cache_valid', np.bool_), ('cache_time_s', np.float64), ('cache_force_n', np.float64),
    ('cache_sync_rad_s', np.float64), ('cache_stall_known', np.bool_), ('cache_stall_speed_rad_s', np.float64),
    ('cache_sync_time_known', np.bool_), ('cache_time_to_sync_s', np.float64),
    # timers: the next publish slot on input, the next output tick and diagnostics (offline replay)
    ('next_slot_ns', np.int64), ('next_tick_ns', np.int64), ('next_diagnostics_ns', np.int64),
    # run totals
    ('last_evaluation_ns', np.int64), ('first_contact_known', np.bool_), ('first_contact_ns', np.int64),
    ('reached_sync', np.bool_), ('time_to_sync_ns', np.int64), ('stall_seen', np.bool_),
    ('stall_seen_speed_rad_s', np.float64), ('whirl_risk_ns', np.int64), ('contact_ns', np.int64),
    ('peak_heat_rate_w', np.float64), ('peak_contact_heat_rate_w', np.float64),
    # thermal network (K; journal, inner race, balls, outer race, housing) and what it predicts
    ('temperature_k', np.float64, NODE_COUNT), ('peak_temperature_k', np.float64, NODE_COUNT),
    ('scratch_k', np.float64, NODE_COUNT), ('heat_journal_w', np.float64), ('heat_inner_w', np.float64),
    ('heat_balls_w', np.float64), ('heat_outer_w', np.float64), ('heat_into_network_j', np.float64),
    ('heat_to_ambient_j', np.float64), ('internal_clearance_m', np.float64),
    ('min_internal_clearance_m', np.float64), ('rotor_clearance_m', np.float64),
    ('time_to_zero_clearance_s', np.float64), ('time_to_temperature_limit_s', np.float64),
    ('thermal_prediction_s', np.float64), ('thermal_seizure_risk', np.bool_), ('temperature_warning', np.bool_),
    ('temperature_error', np.bool_), ('next_thermal_ns', np.int64),
    # measured whirl: the direction of the contact force and its filtered rate (the whirl speed of the contact)
    ('force_angle_known', np.bool_), ('force_angle_rad', np.float64), ('force_angle_ns', np.int64),
    ('whirl_speed_rad_s', np.float64), ('whirl_direction', np.int64), ('whirl_direction_since_ns', np.int64),
    ('whirl_detected', np.bool_),
    # model validity (model_validity): the present code, the map cell that decided it (force row, speed column, -1
    # below the first grid speed), since when, how often it changed; time outside validity and the first reason
    ('validity', np.int64), ('validity_row', np.int64), ('validity_col', np.int64), ('validity_since_ns', np.int64),
    # the internal clearance at or below zero after the last sub-step, and since the end of which sub-step (model ns)
    ('no_clearance', np.bool_), ('no_clearance_since_ns', np.int64),
    ('validity_changes', np.int64), ('invalid_ns', np.int64), ('first_invalid_known', np.bool_),
    ('first_invalid_code', np.int64), ('first_invalid_ns', np.int64),
    # the touchdown in progress (the contact session of the whirl rule) and the last one that ended
    ('impulse_n_s', np.float64), ('force_above', np.bool_), ('force_above_since_ns', np.int64),
    ('force_last_above_ns', np.int64), ('force_above_peak_n', np.float64),
    ('touchdown_active', np.bool_), ('touchdowns', np.int64),
    ('touchdown_start_ns', np.int64), ('touchdown_end_ns', np.int64),
    ('touchdown_impulse0_n_s', np.float64), ('touchdown_impulse_n_s', np.float64),
    ('touchdown_heat0_j', np.float64), ('touchdown_contact_heat0_j', np.float64),
    ('touchdown_heat_j', np.float64), ('touchdown_contact_heat_j', np.float64),
    ('touchdown_peak_force_n', np.float64), ('touchdown_max_race_speed_rad_s', np.float64),
    ('touchdown_reached_sync', np.bool_), ('touchdown_time_to_sync_ns', np.int64), ('touchdown_stall_known', np.bool_),
    ('touchdown_stall_speed_rad_s', np.float64), ('touchdown_whirl_risk_ns', np.int64),
    ('touchdown_backward_whirl_ns', np.int64), ('touchdown_forward_whirl_ns', np.int64),
    ('touchdown_peak_penetration_m', np.float64), ('touchdown_peak_heat_rate_w', np.float64),
    ('touchdown_peak_temperature_k', np.float64, NODE_COUNT), ('touchdown_min_clearance_m', np.float64),
    ('touchdown_invalid_ns', np.int64), ('touchdown_first_invalid_code', np.int64)])

OUTPUT_ROW = RecordType('OutputRow', [
    ('time_ns', np.int64), ('race_speed_rad_s', np.float64), ('cage_speed_rad_s', np.float64),
    ('race_angle_rad', np.float64), ('cage_angle_rad', np.float64), ('net_torque_n_m', np.float64),
    ('heat_rate_w', np.float64), ('contact_heat_rate_w', np.float64), ('whirl_risk', np.bool_),
    ('sync_speed_rad_s', np.float64), ('thermal', np.bool_), ('temperature_journal_k', np.float64),
    ('temperature_inner_race_k', np.float64), ('temperature_balls_k', np.float64),
    ('temperature_outer_race_k', np.float64), ('internal_clearance_m', np.float64), ('whirl_detected', np.bool_),
    # the contact force the loop works with (the gated W, or the one estimated from the position) and the measured
    # whirl speed: in the rows for the offline re-simulation and the scoring, not published as topics of their own
    ('contact_force_n', np.float64), ('whirl_speed_rad_s', np.float64)])


def config_from_settings(settings: NodeSettings):
    """A :data:`MONITOR_CONFIG` holder for ``settings`` (sub-step, tick and publish-slot lengths in whole ns; the
    catch-up bound: more than 0.1 s or two ticks of sub-steps are integrated in one exact step)."""
    holder = MONITOR_CONFIG.new()
    s = settings
    values = {
        'step_ns': max(int(round(1e9 / s.step_rate)), 1), 'tick_ns': max(int(round(1e9 / s.publish_rate)), 1),
        'slot_ns': max(int(round(1e9 / s.max_output_rate)), 1), 'diagnostics_ns': int(s.diagnostic_period * 1e9),
        'thermal_ns': max(int(round(1e9 / min(s.thermal_rate, s.publish_rate))), 1),
        'max_steps': max(int(s.step_rate * max(0.1, 2.0 / s.publish_rate)), 1),
        'publish_on_input': bool(s.publish_on_input), 'rotor_radius_m': float(s.rotor_radius),
        'input_timeout_s': float(s.input_timeout), 'fault_hold_time_s': float(s.fault_hold_time),
        'max_contact_force_n': float(s.max_contact_force), 'max_rotor_speed_rad_s': float(s.max_rotor_speed),
        'whirl_contact_force_n': float(s.whirl_contact_force),
        'whirl_min_contact_time_s': float(s.whirl_min_contact_time),
        'whirl_time_to_sync_threshold_s': float(s.whirl_time_to_sync_threshold),
        'whirl_clear_time_s': float(s.whirl_clear_time), 'sync_tolerance': float(s.sync_tolerance),
        # the prediction is recomputed after 5 ms, or when W moves by 1 % or the sync speed by 0.2 %
        'predictor_period_s': 0.005, 'predictor_force_tolerance': 0.01, 'predictor_sync_tolerance': 0.002,
        'temperature_warn_k': float(s.temperature_warn), 'temperature_error_k': float(s.temperature_error),
        'thermal_horizon_s': float(s.thermal_horizon),
        # the thermal predictions (time to zero clearance, to the temperature limit) are redone every 10 ms
        'thermal_prediction_period_s': 0.01,
        'whirl_detect_speed_rad_s': float(s.whirl_detect_speed), 'whirl_detect_time_s': float(s.whirl_detect_time),
        'whirl_filter_time_s': float(s.whirl_filter_time),
        'contact_source_position': s.contact_source == 'position', 'max_position_ratio': float(s.max_position_ratio),
        'position_filter_time_s': float(s.position_filter_time),
        # the bearing's (Monitor.use_map sets it from the map's parameters)
        'material_limit_k': math.inf}
    for name, value in values.items():
        MONITOR_CONFIG.set(holder, name, value)
    return holder


def new_monitor_state(ambient_temperature_k: float):
    """A :data:`MONITOR_STATE` holder before the first event: no fault has occurred, no publish slot is taken,
    every body of the thermal network at ``ambient_temperature_k``."""
    holder = MONITOR_STATE.new()
    start = {'fault_time_s': [-math.inf] * N_FAULTS, 'next_slot_ns': NEVER_NS,
             'temperature_k': [ambient_temperature_k] * NODE_COUNT,
             'peak_temperature_k': [ambient_temperature_k] * NODE_COUNT,
             'scratch_k': [ambient_temperature_k] * NODE_COUNT, 'min_internal_clearance_m': math.inf,
             'internal_clearance_m': math.nan, 'rotor_clearance_m': math.nan, 'time_to_zero_clearance_s': math.inf,
             'time_to_temperature_limit_s': math.inf, 'thermal_prediction_s': -math.inf, 'next_thermal_ns': NEVER_NS,
             'touchdown_first_invalid_code': -1,
             'clock_source': NO_CLOCK_CHECK}
    for name, value in start.items():
        if COMPILED:
            holder[0][name] = value
        else:
            setattr(holder[0], name, list(value) if isinstance(value, list) else value)
    return holder


# --- input gate ------------------------------------------------------------------------------------------------
@jit(inline=True)
def _fault(m, code, now_s):
    m.fault_time_s[code] = now_s
    m.inputs_rejected += 1
    return False


@jit(inline=True)
def gate_reject(m, code, now_s):
    """A sample that could not be read at all (fault ``code``). Returns False."""
    m.inputs_received += 1
    return _fault(m, code, now_s)


@jit(inline=True)
def gate_offer_force(m, cfg, fx, fy, stamp_ns, now_s):
    """One contact_force sample (force components N, header stamp ns, 0 = unstamped). True if accepted."""
    m.inputs_received += 1
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return _fault(m, FORCE_NONFINITE, now_s)
    w = math.sqrt(fx * fx + fy * fy)
    if not math.isfinite(w) or w > cfg.max_contact_force_n:
        return _fault(m, FORCE_ABSURD, now_s)
    if stamp_ns > 0:
        if stamp_ns < m.newest_stamp_ns:
            if not m.out_of_order:
                m.out_of_order = True
                m.out_of_order_since_s = now_s
            if now_s - m.out_of_order_since_s <= cfg.input_timeout_s:
                return _fault(m, FORCE_STAMP_ORDER, now_s)
            # only out-of-order samples for longer than input_timeout: a restarted publisher; accept its sequence
            m.fault_time_s[FORCE_STAMP_ORDER] = now_s
        m.newest_stamp_ns = stamp_ns
    m.out_of_order = False
    m.contact_force_n = w
    m.last_force_s = now_s
    return True


@jit(inline=True)
def gate_offer_position(m, cfg, x, y, stamp_ns, now_s, clearance_m):
    """One rotor_position sample (the journal centre from the bearing centre, m; header stamp ns, 0 = unstamped), the
    rotor clearance ``clearance_m`` now. True if accepted: finite, |r| at most ``max_position_ratio`` clearances,
    stamps in order (as the force gate's)."""
    m.inputs_received += 1
    if not (math.isfinite(x) and math.isfinite(y)):
        return _fault(m, POSITION_NONFINITE, now_s)
    if math.sqrt(x * x + y * y) > cfg.max_position_ratio * clearance_m:
        return _fault(m, POSITION_ABSURD, now_s)
    if stamp_ns > 0:
        if stamp_ns < m.newest_stamp_ns:
            if not m.out_of_order:
                m.out_of_order = True
                m.out_of_order_since_s = now_s
            if now_s - m.out_of_order_since_s <= cfg.input_timeout_s:
                return _fault(m, POSITION_STAMP_ORDER, now_s)
            m.fault_time_s[POSITION_STAMP_ORDER] = now_s
        m.newest_stamp_ns = stamp_ns
    m.out_of_order = False
    m.last_position_s = now_s
    return True


@jit(inline=True)
def estimate_contact(m, cfg, t_ns, x, y, clearance_m):
    """The contact force from an accepted position sample at ``t_ns``: the penetration delta = |r| - c, its rate
    (the difference quotient between samples, filtered first-order over ``position_filter_time``; reported) and W
    from the bearing's contact law seen from the frame
    (:func:`bearing_ros.model.rotor_contact.estimated_contact_force_n`, the drop model's chain at rest). Stores them
    (``contact_force_n`` is then the W of the contact record and the whirl rule)."""
    delta = math.sqrt(x * x + y * y) - clearance_m
    if m.position_known and t_ns > m.position_ns:
        dt = (t_ns - m.position_ns) * 1e-9
        gain = dt / (cfg.position_filter_time_s + dt)
        m.penetration_rate_m_s += gain * ((delta - m.penetration_m) / dt - m.penetration_rate_m_s)
    m.position_known = True
    m.position_ns = t_ns
    m.position_x_m = x
    m.position_y_m = y
    m.penetration_m = delta
    m.contact_force_n = estimated_contact_force_n(cfg.contact_law_delta_m, cfg.contact_law_slope_n_m,
                                                  cfg.contact_law_force_n, delta)
    m.last_force_s = m.last_position_s


@jit(inline=True)
def gate_offer_speed(m, cfg, speed, now_s):
    """One rotor_speed sample, rad/s. True if accepted."""
    m.inputs_received += 1
    if not math.isfinite(speed):
        return _fault(m, SPEED_NONFINITE, now_s)
    if speed < 0.0:
        return _fault(m, SPEED_NEGATIVE, now_s)
    if speed > cfg.max_rotor_speed_rad_s:
        return _fault(m, SPEED_ABSURD, now_s)
    m.rotor_speed_rad_s = speed
    m.last_speed_s = now_s
    return True


@jit(inline=True)
def measure_whirl(m, cfg, t_ns, fx, fy):
    """The whirl of the contact point from an accepted force sample at ``t_ns`` (:func:`measure_whirl_angle`, the
    direction atan2(fy, fx) while W is above ``whirl_contact_force``)."""
    measure_whirl_angle(m, cfg, t_ns, math.sqrt(fx * fx + fy * fy) > cfg.whirl_contact_force_n, math.atan2(fy, fx))


@jit(inline=True)
def measure_whirl_angle(m, cfg, t_ns, on_wall, angle):
    """The whirl at ``t_ns`` from the angle (rad) of the contact, of the force's direction or of the orbit, while the
    journal is at the bearing's wall (``on_wall``): its rate between such samples (wrapped to (-pi, pi], so
    measurable up to pi times the sample rate), filtered first-order over ``whirl_filter_time``; off the wall the
    measurement restarts. Forward (+1) or backward (-1, against the rotor's spin, which is counter-clockwise
    positive about z as REP-103 and the non-negative rotor/speed say) beyond ``whirl_detect_speed``; backward whirl
    is detected once it lasted ``whirl_detect_time``."""
    if on_wall:
        if m.force_angle_known and t_ns > m.force_angle_ns:
            dt = (t_ns - m.force_angle_ns) * 1e-9
            turn = angle - m.force_angle_rad
            if turn > math.pi:
                turn -= TWO_PI
            elif turn <= -math.pi:
                turn += TWO_PI
            gain = dt / (cfg.whirl_filter_time_s + dt)
            m.whirl_speed_rad_s += gain * (turn / dt - m.whirl_speed_rad_s)
        m.force_angle_known = True
        m.force_angle_rad = angle
        m.force_angle_ns = t_ns
    else:
        m.force_angle_known = False
        m.whirl_speed_rad_s = 0.0
    direction = 0
    if m.whirl_speed_rad_s > cfg.whirl_detect_speed_rad_s:
        direction = 1
    elif m.whirl_speed_rad_s < -cfg.whirl_detect_speed_rad_s:
        direction = -1
    if direction != m.whirl_direction:
        m.whirl_direction = direction
        m.whirl_direction_since_ns = t_ns
    m.whirl_detected = direction < 0 and (t_ns - m.whirl_direction_since_ns) * 1e-9 >= cfg.whirl_detect_time_s


@jit(inline=True)
def _note_force(m, cfg, t_ns):
    """The times of the accepted force samples above ``whirl_contact_force``: since when W is above it, the last one
    above it, and the highest W since (kept through the gaps of a touchdown in progress): a touchdown's start, end
    and peak are those input times and values, the same live and offline whatever the timer did."""
    w = m.contact_force_n
    if w > cfg.whirl_contact_force_n:
        if not m.force_above:
            m.force_above = True
            m.force_above_since_ns = t_ns
            if not m.touchdown_active:
                m.force_above_peak_n = w
        m.force_last_above_ns = t_ns
        if w > m.force_above_peak_n:
            m.force_above_peak_n = w
    else:
        m.force_above = False


@jit(inline=True)
def gate_faults(m, cfg, now_s):
    """The active faults as a mask: timeouts while they last, bad samples within ``fault_hold_time``."""
    mask = 0
    if cfg.contact_source_position:
        if now_s - m.last_position_s > cfg.input_timeout_s:
            mask |= 1 << POSITION_TIMEOUT
    elif now_s - m.last_force_s > cfg.input_timeout_s:
        mask |= 1 << FORCE_TIMEOUT
    if now_s - m.last_speed_s > cfg.input_timeout_s:
        mask |= 1 << SPEED_TIMEOUT
    for code in range(N_FAULTS):
        when = m.fault_time_s[code]
        if when > -math.inf:
            if now_s - when <= cfg.fault_hold_time_s:
                mask |= 1 << code
            else:
                m.fault_time_s[code] = -math.inf
    return mask


# --- prediction and whirl rule ---------------------------------------------------------------------------------
@jit(inline=True)
def _predict_cached(m, tables, constants, cfg, now_s, force_n, speed_rad_s, sync_rad_s):
    """Refresh the prediction cache unless it is younger than the period and W and the sync speed are within their
    tolerances of the cached ones."""
    if m.cache_valid:
        age = now_s - m.cache_time_s
        f0 = m.cache_force_n
        s0 = m.cache_sync_rad_s
        if (0.0 <= age and age < cfg.predictor_period_s
                and abs(force_n - f0) <= cfg.predictor_force_tolerance * fmax(f0, 1.0)
                and abs(sync_rad_s - s0) <= cfg.predictor_sync_tolerance * fmax(s0, 1.0)):
            return
    stall_known, stall, tts_known, tts = predict_row(tables, constants, force_n, speed_rad_s, sync_rad_s)
    m.cache_stall_known = stall_known and math.isfinite(stall)
    m.cache_stall_speed_rad_s = stall
    m.cache_sync_time_known = tts_known and math.isfinite(tts)
    m.cache_time_to_sync_s = tts
    m.cache_valid = True
    m.cache_time_s = now_s
    m.cache_force_n = force_n
    m.cache_sync_rad_s = sync_rad_s


@jit(inline=True)
def _whirl_update(m, tables, constants, cfg, now_s, force_n, race_speed_rad_s, sync_rad_s, locked):
    """Advance the whirl rule (module docstring) to ``now_s`` and store its status; the map prediction is asked
    only when the rotor touches a race that is not synchronised."""
    touching = force_n > cfg.whirl_contact_force_n
    if touching:
        m.last_touch_s = now_s
        if not m.contact_open:
            m.contact_open = True
            m.contact_since_s = now_s
    elif m.contact_open and now_s - m.last_touch_s >= cfg.whirl_clear_time_s:
        m.contact_open = False
    in_contact = m.contact_open
    contact_time = fmax(now_s - m.contact_since_s, 0.0) if in_contact else 0.0
    sustained = in_contact and contact_time >= cfg.whirl_min_contact_time_s
    synchronized = locked or race_speed_rad_s >= (1.0 - cfg.sync_tolerance) * sync_rad_s
    stall_known = False
    stall = 0.0
    tts_known = False
    tts = 0.0
    if touching and synchronized:
        tts_known = True
    elif touching:
        _predict_cached(m, tables, constants, cfg, now_s, force_n, race_speed_rad_s, sync_rad_s)
        stall_known = m.cache_stall_known
        stall = m.cache_stall_speed_rad_s
        tts_known = m.cache_sync_time_known
        tts = m.cache_time_to_sync_s
    stall_predicted = touching and not synchronized and stall_known
    slow = touching and not synchronized and tts_known and tts > cfg.whirl_time_to_sync_threshold_s
    # a backward whirl already measured (the contact direction turning against the spin) keeps the risk up, even on
    # a synchronised race: the rotor can roll backwards round a race at sync (docs/decisions/0035)
    backward = m.whirl_detected
    if not in_contact or (synchronized and not backward):
        m.whirl_risk = False
    elif sustained and (stall_predicted or slow or backward):
        m.whirl_risk = True
    m.evaluated = True
    m.touching = touching
    m.in_contact = in_contact
    m.sustained = sustained
    m.contact_time_s = contact_time
    m.synchronized = synchronized
    m.stall_predicted = stall_predicted
    m.stall_known = stall_known
    m.stall_speed_rad_s = stall
    m.sync_time_known = tts_known
    m.time_to_sync_s = tts


@jit(inline=True)
def _touchdown(ms, m, t_ns, dt, was_at_risk, was_valid):
    """The touchdown record: it starts when the contact session opens (W above ``whirl_contact_force``) and ends
    when the session closes (W stayed at or below it for ``whirl_clear_time``), the same contact rule as the whirl
    risk; its start, end and peak force are those of the force samples (:func:`_note_force`); the time outside the
    model's validity and the first reason (``touchdown_invalid_ns``, ``touchdown_first_invalid_code``, -1 none).
    True when a touchdown ended at this evaluation."""
    if m.in_contact and not m.touchdown_active:
        m.touchdown_active = True
        m.touchdown_start_ns = m.force_above_since_ns
        m.touchdown_impulse0_n_s = m.impulse_n_s
        m.touchdown_heat0_j = ms.heat_energy_j
        m.touchdown_contact_heat0_j = ms.contact_heat_energy_j
        m.touchdown_peak_force_n = m.force_above_peak_n
        m.touchdown_max_race_speed_rad_s = ms.race_speed_rad_s
        m.touchdown_reached_sync = False
        m.touchdown_stall_known = False
        m.touchdown_whirl_risk_ns = 0
        m.touchdown_backward_whirl_ns = 0
        m.touchdown_forward_whirl_ns = 0
        m.touchdown_peak_penetration_m = m.penetration_m if m.position_known else -math.inf
        m.touchdown_peak_heat_rate_w = 0.0
        for i in range(NODE_COUNT):
            m.touchdown_peak_temperature_k[i] = m.temperature_k[i]
        m.touchdown_min_clearance_m = m.internal_clearance_m
        m.touchdown_invalid_ns = 0
        m.touchdown_first_invalid_code = -1
        dt = 0
    if not m.touchdown_active:
        return False
    if was_at_risk:
        m.touchdown_whirl_risk_ns += dt           # dt: since the last evaluation, ns
    if not was_valid:
        m.touchdown_invalid_ns += dt
    if m.validity != VALID and m.touchdown_first_invalid_code < 0:
        m.touchdown_first_invalid_code = m.validity
    if m.whirl_detected:
        m.touchdown_backward_whirl_ns += dt
    elif m.whirl_direction > 0:
        m.touchdown_forward_whirl_ns += dt
    if m.position_known and m.penetration_m > m.touchdown_peak_penetration_m:
        m.touchdown_peak_penetration_m = m.penetration_m
    if m.force_above_peak_n > m.touchdown_peak_force_n:
        m.touchdown_peak_force_n = m.force_above_peak_n
    if ms.race_speed_rad_s > m.touchdown_max_race_speed_rad_s:
        m.touchdown_max_race_speed_rad_s = ms.race_speed_rad_s
    if ms.heat_rate_w > m.touchdown_peak_heat_rate_w:
        m.touchdown_peak_heat_rate_w = ms.heat_rate_w
    for i in range(NODE_COUNT):
        if m.temperature_k[i] > m.touchdown_peak_temperature_k[i]:
            m.touchdown_peak_temperature_k[i] = m.temperature_k[i]
    if m.internal_clearance_m < m.touchdown_min_clearance_m:
        m.touchdown_min_clearance_m = m.internal_clearance_m
    if m.in_contact and m.synchronized and not m.touchdown_reached_sync:
        m.touchdown_reached_sync = True
        m.touchdown_time_to_sync_ns = t_ns - m.touchdown_start_ns
    if m.sustained and m.stall_predicted:
        m.touchdown_stall_known = True
        m.touchdown_stall_speed_rad_s = m.stall_speed_rad_s
    elif m.sustained and m.stalled:
        m.touchdown_stall_known = True
        m.touchdown_stall_speed_rad_s = m.stalled_speed_rad_s
    if m.in_contact:
        return False
    _end_touchdown(ms, m)
    return True


@jit(inline=True)
def _end_touchdown(ms, m):
    """The touchdown in progress ends at its last touch (the last force sample above ``whirl_contact_force``): its
    impulse and heats are those since it began; its record is in the ``touchdown_*`` fields."""
    m.touchdown_active = False
    m.touchdown_end_ns = m.force_last_above_ns
    m.touchdown_impulse_n_s = m.impulse_n_s - m.touchdown_impulse0_n_s
    m.touchdown_heat_j = ms.heat_energy_j - m.touchdown_heat0_j
    m.touchdown_contact_heat_j = ms.contact_heat_energy_j - m.touchdown_contact_heat0_j
    m.touchdowns += 1


@jit(inline=True)
def diagnostic_level(m):
    """ERROR while a stall is predicted under sustained contact or the race is stalled under it, above
    ``temperature_error`` or with no internal clearance; WARN on whirl risk, an input fault, an external problem,
    above ``temperature_warn`` or on a predicted loss of clearance; else OK (the status of the last evaluation); at
    least the adapter's ``external_level`` (its own problems: a failed map rebuild or recording, the bearing's life)."""
    level = OK
    if (m.sustained and (m.stall_predicted or m.stalled)) or m.temperature_error:
        level = ERROR
    if (m.whirl_risk or m.faults != 0 or m.temperature_warning) and level < WARN:
        level = WARN
    if m.external_level > level:
        level = m.external_level
    return level


@jit(inline=True)
def _heat_network(ms, m, tables, thermal, factors, force_n, sync_rad_s, dt_s, heat0_j, contact0_j):
    """The heat the race step of ``dt_s`` made into the thermal network (:func:`.transient.heat_network_step`), with
    the inputs and the energy balance kept."""
    q_journal, q_inner, q_balls, q_outer, loss = heat_network_step(
        m.temperature_k, tables, thermal, factors, force_n, sync_rad_s, ms.race_speed_rad_s, dt_s,
        ms.heat_energy_j - heat0_j, ms.contact_heat_energy_j - contact0_j)
    m.heat_journal_w = q_journal
    m.heat_inner_w = q_inner
    m.heat_balls_w = q_balls
    m.heat_outer_w = q_outer
    m.heat_into_network_j += (q_journal + q_inner + q_balls + q_outer) * dt_s
    m.heat_to_ambient_j += loss


@jit(inline=True)
def _hottest_k(temps):
    """The highest temperature of the bearing's bodies and the journal (the housing excluded), K."""
    hottest = temps[0]
    for i in range(1, 4):
        if temps[i] > hottest:
            hottest = temps[i]
    return hottest


@jit
def _time_to_temperature(m, thermal, limit_k, horizon_s):
    """Time until the hottest body reaches ``limit_k`` with the present heat inputs held (exact network solution,
    sampled at horizon (j/32)^2 and bisected), s; 0 when it is there, inf beyond ``horizon_s``."""
    temps = m.scratch_k
    if _hottest_k(m.temperature_k) >= limit_k:
        return 0.0
    lo = 0.0
    hi = -1.0
    for j in range(1, 33):
        t = horizon_s * (j / 32.0) * (j / 32.0)
        for i in range(NODE_COUNT):
            temps[i] = m.temperature_k[i]
        thermal_step(temps, thermal, t, m.heat_journal_w, m.heat_inner_w, m.heat_balls_w, m.heat_outer_w)
        if _hottest_k(temps) >= limit_k:
            hi = t
            break
        lo = t
    if hi < 0.0:
        return math.inf
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        for i in range(NODE_COUNT):
            temps[i] = m.temperature_k[i]
        thermal_step(temps, thermal, mid, m.heat_journal_w, m.heat_inner_w, m.heat_balls_w, m.heat_outer_w)
        if _hottest_k(temps) >= limit_k:
            hi = mid
        else:
            lo = mid
    return hi


@jit(inline=True)
def _thermal_status(m, thermal, cfg, now_s):
    """Clearances, peaks and the thermal predictions at ``now_s``: the seizure risk is a predicted loss of the
    internal clearance within ``thermal_horizon``; warning above ``temperature_warn`` or on that risk; error above
    ``temperature_error`` or with no internal clearance left."""
    temps = m.temperature_k
    for i in range(NODE_COUNT):
        if temps[i] > m.peak_temperature_k[i]:
            m.peak_temperature_k[i] = temps[i]
    clearance = internal_clearance_m(temps, thermal)
    m.internal_clearance_m = clearance
    if clearance < m.min_internal_clearance_m:
        m.min_internal_clearance_m = clearance
    m.rotor_clearance_m = rotor_clearance_m(temps, thermal)
    age = now_s - m.thermal_prediction_s
    if not (0.0 <= age and age < cfg.thermal_prediction_period_s):
        m.thermal_prediction_s = now_s
        m.time_to_zero_clearance_s = time_to_zero_clearance_s(temps, thermal, m.heat_journal_w, m.heat_inner_w,
                                                              m.heat_balls_w, m.heat_outer_w, cfg.thermal_horizon_s)
        hottest = _hottest_k(temps)
        limit = cfg.temperature_warn_k if hottest < cfg.temperature_warn_k else cfg.temperature_error_k
        m.time_to_temperature_limit_s = _time_to_temperature(m, thermal, limit, cfg.thermal_horizon_s)
    hottest = _hottest_k(temps)
    m.thermal_seizure_risk = clearance <= 0.0 or m.time_to_zero_clearance_s <= cfg.thermal_horizon_s
    m.temperature_error = hottest >= cfg.temperature_error_k or clearance <= 0.0
    m.temperature_warning = hottest >= cfg.temperature_warn_k or m.thermal_seizure_risk


@jit(inline=True)
def sync_speed(m, cfg, constants):
    """Omega_sync = rotor speed * rotor radius / (R - d), rad/s, from the held rotor speed."""
    return m.rotor_speed_rad_s * cfg.rotor_radius_m / constants[7]


@jit(inline=True)
def model_validity(ms, m, tables, cfg):
    """The model's validity at the present state (module docstring; docs/model.md "Validity"): (code, map force row,
    map speed column) with the code in :data:`VALIDITY_NAMES` order. In order: MATERIAL_LIMIT when the hottest of
    the journal, races and balls is above ``material_limit_k``; CLEARANCE_LOST when the internal clearance is at or
    below zero (after the last sub-step, :func:`_note_clearance`); OUTSIDE_MAP when the rotor force (N) is above
    the map's top force or the race speed above its top speed; else the map's cell validity where the race is
    (:func:`.transient.point_validity`, sliding or locked). Reads the thermal status of this evaluation
    (:func:`_thermal_status` first)."""
    if _hottest_k(m.temperature_k) > cfg.material_limit_k:
        return MATERIAL_LIMIT, 0, 0
    if m.no_clearance:
        return CLEARANCE_LOST, 0, 0
    force = ms.contact_force_n
    if force > 0.0:
        forces = tables[1]
        grid = tables[0]
        if force > forces[len(forces) - 1] or ms.race_speed_rad_s > grid[len(grid) - 1]:
            return OUTSIDE_MAP, 0, 0
    return point_validity(tables, force, ms.race_speed_rad_s, ms.locked)


@jit
def evaluate(ms, m, tables, constants, thermal, cfg, t_ns):
    """Faults, the whirl rule, the thermal status, the model's validity, the touchdown record, the run totals and
    the level at model time ``t_ns``. Returns (changed: the level changed, or a sustained contact's race stalled or
    got out of its stall, a new reason for ERROR, or the validity changed; ended: a touchdown ended; validity
    changed)."""
    now_s = t_ns * 1e-9
    _thermal_status(m, thermal, cfg, now_s)
    m.faults = gate_faults(m, cfg, now_s)
    was_evaluated = m.evaluated
    was_at_risk = m.whirl_risk
    was_in_contact = m.in_contact
    _whirl_update(m, tables, constants, cfg, now_s, m.contact_force_n, ms.race_speed_rad_s,
                  sync_speed(m, cfg, constants), ms.locked)
    # the race sits where the map's acceleration vanished, below sync, with the rotor on it
    was_stalled = m.stalled
    m.stalled = m.touching and not m.synchronized and ms.stalled
    m.stalled_speed_rad_s = ms.race_speed_rad_s
    dt = t_ns - m.last_evaluation_ns if was_evaluated else 0
    was_valid = m.validity == VALID
    validity, row, col = model_validity(ms, m, tables, cfg)
    m.validity_row = row
    m.validity_col = col
    validity_changed = validity != m.validity
    if validity_changed:
        m.validity = validity
        # since the evaluation that saw it; the loss of clearance since the sub-step it happened in (the same model
        # time live and offline, whenever the evaluations fall)
        m.validity_since_ns = m.no_clearance_since_ns if validity == CLEARANCE_LOST else t_ns
        m.validity_changes += 1
    if not was_valid:
        m.invalid_ns += dt
    if validity != VALID and not m.first_invalid_known:
        m.first_invalid_known = True
        m.first_invalid_code = validity
        m.first_invalid_ns = t_ns
    if was_at_risk:
        m.whirl_risk_ns += dt
    if was_in_contact:
        m.contact_ns += dt
    m.last_evaluation_ns = t_ns
    if m.in_contact:
        if not m.first_contact_known:
            m.first_contact_known = True
            m.first_contact_ns = t_ns
        if m.synchronized and not m.reached_sync:
            m.reached_sync = True
            m.time_to_sync_ns = t_ns - m.first_contact_ns
        if m.sustained and m.stall_predicted:
            m.stall_seen = True
            m.stall_seen_speed_rad_s = m.stall_speed_rad_s
        elif m.sustained and m.stalled and not m.stall_seen:
            m.stall_seen = True
            m.stall_seen_speed_rad_s = m.stalled_speed_rad_s
    ended = _touchdown(ms, m, t_ns, dt, was_at_risk, was_valid)
    level = diagnostic_level(m)
    changed = level != m.level or (m.sustained and m.stalled != was_stalled)   # also: predicted -> stalled
    m.level = level
    return changed or validity_changed, ended, validity_changed


# --- model runner ----------------------------------------------------------------------------------------------
@jit(inline=True)
def _note_clearance(m, thermal, end_ns):
    """After the sub-step that ended at ``end_ns`` (model ns): whether the internal clearance is at or below zero
    and, when it just got there, since when (``no_clearance``, ``no_clearance_since_ns``)."""
    if internal_clearance_m(m.temperature_k, thermal) <= 0.0:
        if not m.no_clearance:
            m.no_clearance = True
            m.no_clearance_since_ns = end_ns
    else:
        m.no_clearance = False


@jit(inline=True)
def _turn(m, race_angle, cage_ratio):
    if math.isfinite(race_angle):
        m.race_angle_rad = (m.race_angle_rad + race_angle) % TWO_PI
        m.cage_angle_rad = (m.cage_angle_rad + race_angle * cage_ratio) % TWO_PI


@jit
def advance_to(ms, m, tables, constants, thermal, cfg, t_ns, max_steps):
    """Whole sub-steps up to ``t_ns`` with the held inputs (the leftover fraction of a sub-step waits for the next
    call); more than ``max_steps`` due: the excess in one exact step first (a catch-up). Sub-steps taken."""
    if not m.anchored:
        m.clock_ns = t_ns
        m.anchored = True
        return 0
    step_ns = cfg.step_ns
    n = (t_ns - m.clock_ns) // step_ns
    if n <= 0:
        return 0
    force_n = m.contact_force_n
    sync_rad_s = sync_speed(m, cfg, constants)
    cage_ratio = constants[5]
    step_s = step_ns * 1e-9
    taken = 0
    if n > max_steps:
        extra = n - max_steps
        omega0 = ms.race_speed_rad_s
        heat0 = ms.heat_energy_j
        contact0 = ms.contact_heat_energy_j
        advance(ms, tables, constants, extra * step_s, force_n, sync_rad_s)
        _heat_network(ms, m, tables, thermal, step_factors(thermal, extra * step_s), force_n, sync_rad_s,
                      extra * step_s, heat0, contact0)
        _note_clearance(m, thermal, m.clock_ns + extra * step_ns)
        m.impulse_n_s += force_n * (extra * step_s)
        _turn(m, 0.5 * (omega0 + ms.race_speed_rad_s) * extra * step_s, cage_ratio)
        m.catchups += 1
        m.clock_ns += extra * step_ns
        taken += 1
        n = max_steps
    omega = ms.race_speed_rad_s
    angle = 0.0
    factors = cfg.thermal_step_factors              # the sub-step's exponentials, computed once (Monitor.configure)
    for j in range(n):
        heat0 = ms.heat_energy_j
        contact0 = ms.contact_heat_energy_j
        advance(ms, tables, constants, step_s, force_n, sync_rad_s)
        _heat_network(ms, m, tables, thermal, factors, force_n, sync_rad_s, step_s, heat0, contact0)
        _note_clearance(m, thermal, m.clock_ns + (j + 1) * step_ns)
        angle += 0.5 * (omega + ms.race_speed_rad_s) * step_s
        omega = ms.race_speed_rad_s
    _turn(m, angle, cage_ratio)
    m.impulse_n_s += force_n * (n * step_s)
    m.clock_ns += n * step_ns
    taken += n
    m.steps += taken
    if not (math.isfinite(ms.race_speed_rad_s) and math.isfinite(ms.heat_energy_j)):
        reset_state(ms, 0.0)             # never publish a non-finite state: the race restarts from rest
        m.model_resets += 1
    return taken


# --- events ----------------------------------------------------------------------------------------------------
@jit(inline=True)
def _finite(value):
    return value if math.isfinite(value) else 0.0


@jit(inline=True)
def write_output(ms, m, cfg, constants, t_ns, out):
    """The output row at ``t_ns`` (non-finite values as 0); the thermal values are due every 1/thermal_rate."""
    out.time_ns = t_ns
    out.race_speed_rad_s = _finite(ms.race_speed_rad_s)
    out.cage_speed_rad_s = _finite(ms.cage_speed_rad_s)
    out.race_angle_rad = _finite(m.race_angle_rad)
    out.cage_angle_rad = _finite(m.cage_angle_rad)
    out.net_torque_n_m = _finite(ms.net_torque_n_m)
    out.heat_rate_w = _finite(ms.heat_rate_w)
    out.contact_heat_rate_w = _finite(ms.contact_heat_rate_w)
    out.whirl_risk = m.whirl_risk
    out.sync_speed_rad_s = _finite(sync_speed(m, cfg, constants))
    out.thermal = t_ns >= m.next_thermal_ns
    if out.thermal:
        m.next_thermal_ns = t_ns + cfg.thermal_ns
    out.temperature_journal_k = _finite(m.temperature_k[0])
    out.temperature_inner_race_k = _finite(m.temperature_k[1])
    out.temperature_balls_k = _finite(m.temperature_k[2])
    out.temperature_outer_race_k = _finite(m.temperature_k[3])
    out.internal_clearance_m = _finite(m.internal_clearance_m)
    out.whirl_detected = m.whirl_detected
    out.contact_force_n = _finite(m.contact_force_n)
    out.whirl_speed_rad_s = _finite(m.whirl_speed_rad_s)


@jit
def _evaluate_and_publish(ms, m, tables, constants, thermal, cfg, t_ns, out):
    """Evaluate at ``t_ns``, write the output row and restart the output timer (an input's publish slot or a
    tick). Returns the actions: PUBLISH, and DIAGNOSTICS, TOUCHDOWN, THERMAL, VALIDITY when due."""
    actions = PUBLISH
    changed, ended, validity_changed = evaluate(ms, m, tables, constants, thermal, cfg, t_ns)
    if changed:
        actions |= DIAGNOSTICS
    if ended:
        actions |= TOUCHDOWN
    if validity_changed:
        actions |= VALIDITY
    write_output(ms, m, cfg, constants, t_ns, out)
    if out.thermal:
        actions |= THERMAL
    m.next_tick_ns = t_ns + cfg.tick_ns           # the output timer (re)starts
    return actions


@jit
def on_input(ms, m, tables, constants, thermal, cfg, t_ns, clock_running, kind, fx, fy, stamp_ns, speed, out):
    """One input sample at model time ``t_ns`` (``kind`` FORCE with ``fx``, ``fy``, ``stamp_ns``; SPEED with
    ``speed``; or a malformed one). Returns the actions (PUBLISH, DIAGNOSTICS); the row to publish is in ``out``.
    Without a running clock (sim time before the first /clock) the sample is only validated."""
    if clock_running:
        advance_to(ms, m, tables, constants, thermal, cfg, t_ns, cfg.max_steps)   # previous inputs up to this arrival
        now_s = t_ns * 1e-9
    else:
        now_s = m.clock_ns * 1e-9
    if kind == FORCE:
        accepted = gate_offer_force(m, cfg, fx, fy, stamp_ns, now_s)
        if accepted and clock_running:
            measure_whirl(m, cfg, t_ns, fx, fy)
            _note_force(m, cfg, t_ns)
    elif kind == POSITION:
        clearance = rotor_clearance_m(m.temperature_k, thermal)
        accepted = gate_offer_position(m, cfg, fx, fy, stamp_ns, now_s, clearance)
        if accepted and clock_running:
            estimate_contact(m, cfg, t_ns, fx, fy, clearance)
            # the orbit angle, measured while the journal is within half a clearance of the wall (in contact or
            # between the bounces of a whirl)
            measure_whirl_angle(m, cfg, t_ns, m.penetration_m > -0.5 * clearance, math.atan2(fy, fx))
            _note_force(m, cfg, t_ns)
    elif kind == SPEED:
        accepted = gate_offer_speed(m, cfg, speed, now_s)
    elif kind == FORCE_MALFORMED:
        accepted = gate_reject(m, FORCE_MALFORMED_FAULT, now_s)
    elif kind == POSITION_MALFORMED:
        accepted = gate_reject(m, POSITION_MALFORMED_FAULT, now_s)
    else:
        accepted = gate_reject(m, SPEED_MALFORMED_FAULT, now_s)
    if not clock_running:
        return 0
    if accepted and m.clock_ns <= t_ns:
        # one sub-step with the new input, so the state published in answer already reflects it
        advance_to(ms, m, tables, constants, thermal, cfg, m.clock_ns + cfg.step_ns, 1)
    actions = 0
    # publish slots every 1/max_output_rate on a grid that follows the inputs: a sample may take its slot up to half
    # an interval early (input jitter), never two slots at once
    if cfg.publish_on_input and t_ns >= m.next_slot_ns - cfg.slot_ns // 2:
        slot = m.next_slot_ns if m.next_slot_ns > t_ns - cfg.slot_ns else t_ns - cfg.slot_ns
        m.next_slot_ns = slot + cfg.slot_ns
        actions = _evaluate_and_publish(ms, m, tables, constants, thermal, cfg, t_ns, out)
    if ms.heat_rate_w > m.peak_heat_rate_w:
        m.peak_heat_rate_w = ms.heat_rate_w
    if ms.contact_heat_rate_w > m.peak_contact_heat_rate_w:
        m.peak_contact_heat_rate_w = ms.contact_heat_rate_w
    return actions


@jit
def on_tick(ms, m, tables, constants, thermal, cfg, t_ns, out):
    """The output timer at model time ``t_ns``: advance, evaluate, publish. Returns the actions."""
    advance_to(ms, m, tables, constants, thermal, cfg, t_ns, cfg.max_steps)
    return _evaluate_and_publish(ms, m, tables, constants, thermal, cfg, t_ns, out)


@jit
def restart_clock(m, now_ns, origin_ns):
    """The model clock starts (or jumped back, or changed source) at ``now_ns``: the sub-step grid restarts at
    ``origin_ns`` (a sub-step boundary at or before it), timeouts and stamp order restart, the whirl session and
    the publish slots are cleared; the offline timers start at ``now_ns``."""
    m.clock_ns = origin_ns
    m.anchored = True
    m.next_slot_ns = NEVER_NS
    now_s = now_ns * 1e-9
    m.last_force_s = now_s
    m.last_position_s = now_s
    m.last_speed_s = now_s
    m.newest_stamp_ns = 0
    m.out_of_order = False
    for code in range(N_FAULTS):
        if m.fault_time_s[code] > -math.inf:
            m.fault_time_s[code] = now_s
    m.contact_open = False
    m.whirl_risk = False
    m.next_tick_ns = now_ns
    m.next_diagnostics_ns = now_ns


@jit
def reset_run(ms, m):
    """Start a new run without restarting: the heat energies, the whirl latch and contact session, the faults,
    the counters and the run totals go back to zero; the race keeps its speed and the clock its grid, and a
    touchdown in progress keeps the heat it has made so far."""
    m.touchdown_heat0_j -= ms.heat_energy_j
    m.touchdown_contact_heat0_j -= ms.contact_heat_energy_j
    ms.heat_energy_j = 0.0
    ms.contact_heat_energy_j = 0.0
    m.whirl_risk = False
    m.contact_open = False
    m.out_of_order = False
    for code in range(N_FAULTS):
        m.fault_time_s[code] = -math.inf
    m.inputs_received = 0
    m.inputs_rejected = 0
    m.steps = 0
    m.catchups = 0
    m.model_resets = 0
    m.cache_valid = False
    m.evaluated = False
    m.first_contact_known = False
    m.reached_sync = False
    m.time_to_sync_ns = 0
    m.stall_seen = False
    m.stall_seen_speed_rad_s = 0.0
    m.whirl_risk_ns = 0
    m.contact_ns = 0
    m.peak_heat_rate_w = 0.0
    m.peak_contact_heat_rate_w = 0.0
    m.invalid_ns = 0
    m.first_invalid_known = False
    m.validity_changes = 0
    for i in range(NODE_COUNT):
        m.peak_temperature_k[i] = m.temperature_k[i]
    m.min_internal_clearance_m = math.inf


@jit(inline=True)
def grid_origin(now_ns, grid_offset_ns, step_ns):
    """The last sub-step boundary at or before ``now_ns`` on the grid of whole sub-steps of ``now_ns +
    grid_offset_ns`` (the recordings' clock: 0 for ROS time, system minus steady time for the steady clock)."""
    return now_ns - (now_ns + grid_offset_ns) % step_ns


@jit
def start_new_run(ms, m, now_ns, origin_ns):
    """The model clock went backwards to ``now_ns`` (a looped replay on /clock, a restarted simulator): a new run
    as :func:`reset_run` starts one, on the clock restarted at ``now_ns`` (:func:`restart_clock`), with nothing of
    the old run's times left to be compared with the new ones: a touchdown in progress ends at its last touch (True:
    its record is in ``touchdown_*``), the measured whirl, the force session, the thermal and the prediction timers
    start again. The race keeps its speed and the thermal network its temperatures, as with ``~/reset``."""
    ended = m.touchdown_active
    if ended:
        _end_touchdown(ms, m)
    reset_run(ms, m)
    restart_clock(m, now_ns, origin_ns)
    m.force_above = False
    m.force_above_peak_n = 0.0
    m.force_angle_known = False
    m.whirl_speed_rad_s = 0.0
    m.whirl_direction = 0
    m.whirl_direction_since_ns = now_ns
    m.whirl_detected = False
    m.next_thermal_ns = NEVER_NS
    m.thermal_prediction_s = -math.inf
    m.last_evaluation_ns = now_ns
    return ended


@jit
def take_clock(ms, m, cfg, source, now_ns, grid_offset_ns):
    """The adapter's clock reads ``now_ns`` (``source``: STEADY_CLOCK or ROS_CLOCK; NO_CLOCK_CHECK: the caller keeps
    the clock itself, as the offline replay does) before an event. Another source than the last one (or the first
    reading) restarts the model clock on the sub-step grid of the recordings' clock (:func:`grid_origin`;
    CLOCK_RESTARTED unless it is the first); a reading more than one sub-step behind the model clock starts a new
    run (:func:`start_new_run`; NEW_RUN, and TOUCHDOWN when one in progress ended with the old run). A reading
    ahead, by any amount, is stepped by :func:`advance_to` (more than ``max_steps`` sub-steps: one exact catch-up
    step). Returns those actions (0: nothing to tell)."""
    if source < 0:
        return 0
    if source != m.clock_source:
        first = m.clock_source < 0
        m.clock_source = source
        restart_clock(m, now_ns, grid_origin(now_ns, grid_offset_ns, cfg.step_ns))
        return 0 if first else CLOCK_RESTARTED
    if now_ns < m.clock_ns - cfg.step_ns:
        if start_new_run(ms, m, now_ns, grid_origin(now_ns, grid_offset_ns, cfg.step_ns)):
            return NEW_RUN | TOUCHDOWN
        return NEW_RUN
    return 0


# --- entry points from Python (holders in, actions out) ----------------------------------------------------------
@jit
def input_entry(model, state, tables, constants, thermal, config, source, t_ns, grid_offset_ns, clock_running, kind,
                fx, fy, stamp_ns, speed, out):
    """:func:`on_input` after :func:`take_clock` (every record as a one-element holder, ``thermal`` too). When the
    clock's new run ended a touchdown, this sample is only validated (its value held), so that the old run's record
    is handed over before the next one can begin."""
    actions = 0
    if clock_running:
        actions = take_clock(model[0], state[0], config[0], source, t_ns, grid_offset_ns)
    running = clock_running and not actions & TOUCHDOWN
    return actions | on_input(model[0], state[0], tables, constants, thermal[0], config[0], t_ns, running, kind, fx,
                              fy, stamp_ns, speed, out[0])


@jit
def tick_entry(model, state, tables, constants, thermal, config, source, t_ns, grid_offset_ns, out):
    """:func:`on_tick` after :func:`take_clock` (not when the clock's new run ended a touchdown: the next call)."""
    actions = take_clock(model[0], state[0], config[0], source, t_ns, grid_offset_ns)
    if actions & TOUCHDOWN:
        return actions
    return actions | on_tick(model[0], state[0], tables, constants, thermal[0], config[0], t_ns, out[0])


@jit
def reset_entry(model, state):
    reset_run(model[0], state[0])


@jit
def end_input_entry(model, state):
    """The input ended (the end of a recording, the node shutting down): a touchdown still in progress ends at its
    last touch, as a new run ends one (True: its record is in the ``touchdown_*`` fields)."""
    if not state[0].touchdown_active:
        return False
    _end_touchdown(model[0], state[0])
    return True


@jit
def restart_entry(state, now_ns, origin_ns):
    restart_clock(state[0], now_ns, origin_ns)


@jit
def replay_events(model, state, tables, constants, thermal, config, times, kinds, fx, fy, stamps, speeds, stop, out,
                  rows, diag_times, diag_models, diag_states, touchdown_states, counters):
    """The offline loop over recorded events ``counters[0]`` up to ``stop`` (exclusive), with the node's timers: the
    diagnostics timer and the output ticks due before each event, then the event (:func:`on_input`). Published rows
    go to ``rows``, /diagnostics snapshots (time, model record, monitor record) to ``diag_*``, the monitor record
    at the end of each touchdown to ``touchdown_states``; ``counters`` = [next event, rows, snapshots, finished,
    touchdowns]. The slice that reaches the last event also evaluates the end."""
    ms = model[0]
    m = state[0]
    cfg = config[0]
    row = out[0]
    n_events = len(times)
    i = counters[0]
    n_rows = counters[1]
    n_diag = counters[2]
    n_touchdowns = counters[4]
    while i < stop and i < n_events:
        t = times[i]
        while m.next_diagnostics_ns <= t:                          # the diagnostics timer
            diag_times[n_diag] = m.next_diagnostics_ns
            diag_models[n_diag] = ms
            diag_states[n_diag] = m
            n_diag += 1
            m.next_diagnostics_ns += cfg.diagnostics_ns
        while m.next_tick_ns <= t:                                 # output ticks before this event
            actions = on_tick(ms, m, tables, constants, thermal, cfg, m.next_tick_ns, row)
            rows[n_rows] = row
            n_rows += 1
            if actions & TOUCHDOWN:
                touchdown_states[n_touchdowns] = m
                n_touchdowns += 1
            if actions & DIAGNOSTICS:
                diag_times[n_diag] = row.time_ns
                diag_models[n_diag] = ms
                diag_states[n_diag] = m
                n_diag += 1
        actions = on_input(ms, m, tables, constants, thermal, cfg, t, True, kinds[i], fx[i], fy[i], stamps[i],
                           speeds[i], row)
        if actions & TOUCHDOWN:
            touchdown_states[n_touchdowns] = m
            n_touchdowns += 1
        if actions & DIAGNOSTICS:
            diag_times[n_diag] = t
            diag_models[n_diag] = ms
            diag_states[n_diag] = m
            n_diag += 1
        if actions & PUBLISH:
            rows[n_rows] = row
            n_rows += 1
        i += 1
    if i >= n_events and counters[3] == 0 and n_events > 0:
        end = times[n_events - 1]
        changed, ended, _ = evaluate(ms, m, tables, constants, thermal, cfg, end)
        if ended:
            touchdown_states[n_touchdowns] = m
            n_touchdowns += 1
        if changed:
            diag_times[n_diag] = end
            diag_models[n_diag] = ms
            diag_states[n_diag] = m
            n_diag += 1
        if n_rows == 0 or rows[n_rows - 1].time_ns != end:
            write_output(ms, m, cfg, constants, end, row)
            rows[n_rows] = row
            n_rows += 1
        diag_times[n_diag] = end
        diag_models[n_diag] = ms
        diag_states[n_diag] = m
        n_diag += 1
        counters[3] = 1
    counters[0] = i
    counters[1] = n_rows
    counters[2] = n_diag
    counters[4] = n_touchdowns
