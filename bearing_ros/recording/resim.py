"""Offline re-simulation of recorded inputs (no DDS, no rclpy): what the node would have published, as fast as the
model allows.

The recorded inputs are fed in log-time order (their receive times are the times at which the live node took
them) through the node's own ROS-free pieces (:mod:`bearing_ros.nodes.monitor`): the ``InputGate`` (validation,
hold-last-good, faults), the ``WhirlMonitor`` with the ``Predictor`` cache (on a list-based copy of
``transient.predict`` that is checked against it), ``diagnostic_level``. The model is ``BearingTransient``
stepped the way the node's ``ModelRunner`` steps it: an input takes effect at the last boundary of the node's
1/step_rate sub-step grid before its arrival, and an accepted input is followed by one sub-step with it before
the node answers (the "ahead" step). It is stepped by the node's own ``ModelRunner`` (one model call per
sub-step) on the node's grid: whole multiples of the sub-step in the recorded time (system time, or ROS time under
use_sim_time), and the node records each input with the time it took it at, so the re-simulation repeats the
node's arithmetic and gives its numbers. This matters: near a stall the race speed is neutrally stable, and a
timing difference of a fraction of a sub-step, or merging the sub-steps between two inputs into one exact call
(the same integral, other rounding), shows as several rad/s later on: about 1 % of the peak at the stall.
``grid=False`` steps exactly from input to input instead (what a direct call of the model does).
Outputs are published as the node publishes them: after an input (``publish_on_input``, in the publish slots of
``max_output_rate``), which restarts the ``publish_rate`` timer, at that timer's ticks when no input published for
a period, and /diagnostics every ``diagnostic_period`` (their own timer) and on a level change.
"""
from __future__ import annotations

import functools
import importlib.util
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from bearing_ros.model.transient import BearingTransient, predict
from bearing_ros.nodes.monitor import (InputGate, ModelRunner, NodeSettings, Predictor, WhirlMonitor, diagnostic_level,
                                       fault_text, fmt, LEVEL_NAMES)

TWO_PI = 2.0 * math.pi


@dataclass
class Inputs:
    """Recorded inputs: contact force samples (receive time ns, header stamp ns, fx, fy) and rotor speed samples
    (receive time ns, rad/s)."""

    force_t: np.ndarray
    force_stamp: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    speed_t: np.ndarray
    speed: np.ndarray

    @property
    def count(self) -> int:
        return len(self.force_t) + len(self.speed_t)

    def span_ns(self) -> tuple[int, int] | None:
        ts = [a for a in (self.force_t, self.speed_t) if len(a)]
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
        a, b = sel(self.force_t), sel(self.speed_t)
        return Inputs(self.force_t[a], self.force_stamp[a], self.fx[a], self.fy[a], self.speed_t[b], self.speed[b])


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
    diagnostics: list = field(default_factory=list)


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
    wall_time_s: float = 0.0
    realtime_factor: float = 0.0


class _ExactRunner:
    """``ModelRunner``'s interface without a grid: one exact model call from event to event (``grid=False``)."""

    def __init__(self, sim, t0_ns: int):
        self.sim = sim
        self.time_ns = t0_ns
        self.step_ns = 1
        self.race_angle = self.cage_angle = 0.0
        self._cage_ratio = sim.params.rolling_cage_ratio

    def advance_to(self, t_ns: int, force_n: float, sync_rad_s: float, max_steps: int = 0) -> int:
        if t_ns <= self.time_ns:
            return 0
        dt = (t_ns - self.time_ns) * 1e-9
        w0 = self.sim.state.race_speed_rad_s
        state = self.sim.advance(dt, force_n, sync_rad_s)
        turn = 0.5 * (w0 + state.race_speed_rad_s) * dt
        if turn == turn:
            self.race_angle = (self.race_angle + turn) % TWO_PI
            self.cage_angle = (self.cage_angle + turn * self._cage_ratio) % TWO_PI
        self.time_ns = t_ns
        return 1


class _Context:
    """Mutable state of one run shared by the rarely called helpers."""

    def __init__(self, t0: int):
        self.status = None
        self.faults: list[str] = []
        self.level = 0
        self.level_key = None
        self.message = ''
        self.last_eval = t0
        self.first_contact = None
        self.risk_ns = 0
        self.contact_ns = 0


class Resimulator:
    """Re-simulates recorded inputs for one bearing map and node settings (module docstring)."""

    def __init__(self, amap, settings: NodeSettings, rotor_radius_m: float | None = None, grid: bool = True,
                 kernel: bool | None = None):
        self.grid = grid
        # the compiled event loop (resim_kernel.py: numba, grid=True only; bit-identical to the loop below, about 20x
        # faster). Default: on where numba is installed; BEARING_ROS_RESIM_KERNEL=0 or 1 overrides.
        if kernel is None:
            env = os.environ.get('BEARING_ROS_RESIM_KERNEL')
            kernel = env != '0' if env is not None else importlib.util.find_spec('numba') is not None
        self.kernel = kernel
        self.amap = amap
        self.params = amap.params
        self.settings = settings
        self.rotor_radius = settings.rotor_radius if rotor_radius_m is None else rotor_radius_m
        self.sync_per_rotor = self.rotor_radius / self.params.bore_radius_m
        self.predict = functools.partial(predict, amap)

    def run(self, inputs: Inputs, start_ns: int | None = None, progress=None) -> tuple[Outputs, Summary]:
        """Feed ``inputs``; the model clock starts at ``start_ns`` (default: the first input), the race at rest.
        ``progress(done, total)`` is called about a hundred times (the kernel runs in slices of about 1 % of
        the events, or of ``resim_kernel.PROGRESS_SLICE_EVENTS`` if more)."""
        if self.kernel and self.grid and inputs.count:
            from . import resim_kernel
            return resim_kernel.run(self, inputs, start_ns, progress)
        wall0 = time.perf_counter()
        s = self.settings
        sim = BearingTransient(self.amap)
        state = sim.state
        gate = InputGate(s, 0.0)
        whirl = WhirlMonitor(s)
        predictor = Predictor(self.predict)
        k_sync = self.sync_per_rotor
        whirl_update = whirl.update
        offer_force, offer_speed = gate.offer_force, gate.offer_speed

        nf, nsp = len(inputs.force_t), len(inputs.speed_t)
        times = np.concatenate([inputs.force_t, inputs.speed_t]).astype(np.int64)
        kinds = np.concatenate([np.zeros(nf, np.int8), np.ones(nsp, np.int8)])
        order = np.lexsort((kinds, times))
        times_l = times[order].tolist()
        src = order.tolist()                       # < nf: a force sample, else a speed sample (index + nf)
        fx_l, fy_l = inputs.fx.tolist(), inputs.fy.tolist()
        stamp_l = inputs.force_stamp.tolist()
        speed_l = inputs.speed.tolist()
        n_events = len(times_l)
        summary = Summary(messages_replayed=n_events)
        self.final_state = state
        if n_events == 0:
            return self._outputs([], []), summary

        t0 = int(start_ns) if start_ns is not None else times_l[0]
        gate.reset_time(t0 * 1e-9)
        tick_ns = max(int(round(1e9 / s.publish_rate)), 1)
        slot_ns = 1e9 / s.max_output_rate
        next_slot = -10 ** 18
        diag_ns = int(s.diagnostic_period * 1e9)
        publish_on_input = s.publish_on_input
        input_timeout_s = s.input_timeout

        rows: list[tuple] = []        # (t, race, cage, race_angle, cage_angle, torque, heat, contact_heat, risk, sync)
        diags: list[tuple] = []
        append = rows.append
        ctx = _Context(t0)
        if self.grid:
            # the node's own stepping (ModelRunner: one model call per sub-step, so the floating-point path is the
            # node's; near a stall a merged call drifts by a few rad/s) on its grid: whole multiples of the sub-step
            # in the recorded (system or ROS) time
            runner = ModelRunner(sim, s.step_rate)
            runner.anchor(t0 - t0 % runner.step_ns)
        else:
            runner = _ExactRunner(sim, t0)
        step_to = runner.advance_to
        max_steps = max(int(s.step_rate * max(0.1, 2.0 / s.publish_rate)), 1)     # the node's catch-up bound
        force_n = 0.0
        sync = 0.0
        next_tick = t0
        next_diag = t0                    # the node's diagnostics timer (first at start, like its first tick)
        peak_heat = peak_contact = 0.0
        report_every = max(n_events // 100, 1)
        next_report = report_every

        def evaluate(t, faults_due):
            """The node's _evaluate: faults, whirl rule, diagnostics level (published when it changes)."""
            now_s = t * 1e-9
            if faults_due:
                ctx.faults = gate.faults(now_s)
            prev = ctx.status
            st = whirl_update(now_s, force_n, state.race_speed_rad_s, sync, state.locked, predictor)
            ctx.status = st
            if prev is not None:
                dt = t - ctx.last_eval
                if prev.risk:
                    ctx.risk_ns += dt
                if prev.in_contact:
                    ctx.contact_ns += dt
            ctx.last_eval = t
            if st.in_contact:
                if ctx.first_contact is None:
                    ctx.first_contact = t
                if st.synchronized and not summary.reached_sync:
                    summary.reached_sync = True
                    summary.time_to_sync = (t - ctx.first_contact) * 1e-9
                if st.sustained and st.stall_predicted:
                    summary.stall_predicted = True
                    summary.stall_speed = st.stall_speed_rad_s
            key = (st.risk, st.sustained and st.stall_predicted, st.in_contact, st.synchronized, len(ctx.faults)
                   and tuple(ctx.faults))
            if key != ctx.level_key:
                ctx.level_key = key
                level, ctx.message = diagnostic_level(st, ctx.faults)
                if level != ctx.level:
                    ctx.level = level
                    diagnostics(t)

        def diagnostics(t):
            diags.append((t, ctx.level, ctx.message or LEVEL_NAMES[ctx.level],
                          self._diag_values(state, ctx.status, gate, ctx.faults, sync, t - t0)))

        def row(t):
            st = ctx.status
            append((t, state.race_speed_rad_s, state.cage_speed_rad_s, runner.race_angle, runner.cage_angle,
                    state.net_torque_n_m,
                    state.heat_rate_w, state.contact_heat_rate_w, st is not None and st.risk, sync))

        ahead = self.grid
        i = 0
        while i < n_events:
            t = times_l[i]
            while next_diag <= t:                      # the diagnostics timer (state as of its time)
                diagnostics(next_diag)
                next_diag += diag_ns
            while next_tick <= t:                      # output ticks before this input (no input published)
                tt = next_tick
                step_to(tt, force_n, sync, max_steps)  # whole sub-steps up to the tick, inputs held
                evaluate(tt, True)
                row(tt)
                next_tick += tick_ns
            step_to(t, force_n, sync, max_steps)       # the previous inputs up to this one's arrival
            j = src[i]
            i += 1
            rejected = gate.rejected
            now_s = t * 1e-9
            if j < nf:
                accepted = offer_force(fx_l[j], fy_l[j], stamp_l[j], now_s)
            else:
                accepted = offer_speed(speed_l[j - nf], now_s)
            force_n = gate.force_n
            sync = gate.rotor_speed_rad_s * k_sync
            if accepted and ahead and runner.time_ns <= t:   # one sub-step with the new input (in the node's answer)
                step_to(runner.time_ns + runner.step_ns, force_n, sync, 1)
            publish = publish_on_input and t >= next_slot - 0.5 * slot_ns
            # the node evaluates the whirl rule when it publishes (input or tick)
            if publish:
                next_slot = max(next_slot, t - slot_ns) + slot_ns
                evaluate(t, gate.rejected != rejected or ctx.faults
                         or now_s - min(gate.last_force_s, gate.last_speed_s) > input_timeout_s)
            if state.heat_rate_w > peak_heat:
                peak_heat = state.heat_rate_w
            if state.contact_heat_rate_w > peak_contact:
                peak_contact = state.contact_heat_rate_w
            if publish:
                row(t)
                next_tick = t + tick_ns                # the node restarts its output timer
            if progress is not None and i >= next_report:
                progress(i, n_events)
                next_report += report_every
        end = times_l[-1]
        evaluate(end, True)
        if not rows or rows[-1][0] != end:
            row(end)
        diagnostics(end)
        if progress is not None:
            progress(n_events, n_events)

        summary.inputs_rejected = gate.rejected
        summary.duration = (end - t0) * 1e-9
        summary.final_race_speed = state.race_speed_rad_s
        summary.final_sync_speed = sync
        summary.whirl_risk_seconds = ctx.risk_ns * 1e-9
        summary.contact_seconds = ctx.contact_ns * 1e-9
        summary.peak_heat_rate = max(peak_heat, 0.0)
        summary.peak_contact_heat_rate = max(peak_contact, 0.0)
        summary.heat_energy = state.heat_energy_j
        summary.contact_heat_energy = state.contact_heat_energy_j
        summary.wall_time_s = time.perf_counter() - wall0
        summary.realtime_factor = summary.duration / summary.wall_time_s if summary.wall_time_s > 0 else 0.0
        return self._outputs(rows, diags), summary

    @staticmethod
    def _outputs(rows, diags) -> Outputs:
        if rows:
            cols = list(zip(*rows))
        else:
            cols = [[] for _ in range(10)]
        return Outputs(np.array(cols[0], np.int64), np.array(cols[1], float), np.array(cols[2], float),
                       np.array(cols[3], float), np.array(cols[4], float), np.array(cols[5], float),
                       np.array(cols[6], float), np.array(cols[7], float), np.array(cols[8], bool),
                       np.array(cols[9], float), diags)

    def _diag_values(self, st, w, gate, faults, sync, model_ns) -> dict[str, str]:
        slip = (sync - st.race_speed_rad_s) / sync if sync > 0 else 0.0
        return {
            'race_speed': fmt(st.race_speed_rad_s), 'race_acceleration': fmt(st.race_acceleration_rad_s2),
            'sync_speed': fmt(sync), 'rotor_speed': fmt(gate.rotor_speed_rad_s), 'slip_ratio': fmt(slip),
            'contact_force': fmt(gate.force_n), 'heat_rate': fmt(st.heat_rate_w),
            'contact_heat_rate': fmt(st.contact_heat_rate_w), 'heat_energy': fmt(st.heat_energy_j),
            'contact_heat_energy': fmt(st.contact_heat_energy_j),
            'stall_predicted': fmt(bool(w and w.stall_predicted)),
            'stall_speed': fmt(w.stall_speed_rad_s if w else None),
            'time_to_sync': fmt(w.time_to_sync_s if w else None), 'whirl_risk': fmt(bool(w and w.risk)),
            'contact': fmt(bool(w and w.in_contact)), 'contact_time': fmt(w.contact_time_s if w else 0.0),
            'sustained_contact': fmt(bool(w and w.sustained)), 'synchronized': fmt(bool(w and w.synchronized)),
            'locked': fmt(bool(st.locked)), 'solution_exists': fmt(bool(st.solution_exists)),
            'separator_force': fmt(st.separator_force_n), 'input_fault': fault_text(faults),
            'inputs_received': fmt(gate.received), 'inputs_rejected': fmt(gate.rejected),
            'model_time': fmt(model_ns * 1e-9), 'bearing': self.params.name, 'source': 'offline re-simulation',
        }
