"""The direct model (:mod:`bearing_ros.model.direct`) against the quasi-static model: measurements and comparisons.

- :func:`direct_acceleration`: the direct model's mean race acceleration over whole ball passes around an operating
  point (:class:`DirectAcceleration`), and :func:`quasi_static_window_acceleration`, the quasi-static mean over the
  same speed window;
- :func:`compare_point`: both at one (Omega, W) (:class:`PointComparison`);
- :func:`compare_spinup`: both spin-ups from rest (:class:`SpinupComparison`; the quasi-static one is the
  acceleration map and :func:`bearing_ros.model.transient.spinup`).

Results are dataclasses with ``as_dict()`` for JSON. Nothing here measures wall-clock time: the ``bearing-model
compare`` command (:mod:`bearing_ros.cli.bearing_model`) and the benchmarks time the steps themselves, which is why
:func:`compare_point` and :func:`compare_spinup` accept the results of steps already run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bearing_ros.model.accel_map import AccelerationMap, build_map
from bearing_ros.model.continuation import branch_solution
from bearing_ros.model.direct import DirectModel, DirectOptions, DirectRun, DirectSpinup, direct_spinup
from bearing_ros.model.parameters import BearingParameters
from bearing_ros.model.quasi_static import QuasiStaticSolution, QuasiStaticSolver, SolverOptions
from bearing_ros.model.transient import SpinupResult, spinup

#: Whole ball passes averaged for the direct acceleration at an operating point.
WINDOW_PASSES = 6
#: Passes allowed to settle after a start from a quasi-static state (the start from rest needs none: see
#: :func:`direct_acceleration`).
SETTLE_PASSES = 30
#: Operating points reached from rest within this many passes are measured on a spin-up from rest.
MAX_PASSES_FROM_REST = 120


@dataclass
class DirectAcceleration:
    """Mean race acceleration of the direct model over whole ball passes around an operating point (SI)."""

    speed_rad_s: float
    force_n: float
    acceleration_rad_s2: float                  # mean dOmega/dt over the window
    window_speeds_rad_s: tuple
    window_times_s: tuple
    pass_accelerations_rad_s2: np.ndarray       # per pass in the window
    power_w: dict                               # mean over the window: input, heat at race / element contacts, damping
    start: str                                  # "rest", "quasi-static at X rad/s" or "rolling at X rad/s"
    passes: int                                 # passes integrated
    run: DirectRun = field(repr=False)

    @property
    def pass_spread(self) -> float:
        """Standard deviation of the per-pass accelerations in the window over Omega_dot_max (0 for a steady
        pattern; of order 1 when there is none)."""
        p = self.run.model.params
        return float(np.std(self.pass_accelerations_rad_s2)) / p.max_acceleration(self.force_n)


def quasi_static_point(params: BearingParameters, speed_rad_s: float, force_n: float,
                       solver_options: SolverOptions | None = None) -> QuasiStaticSolution:
    """The quasi-static solution at (Omega, W): a fresh solve, else continuation along a branch
    (:func:`bearing_ros.model.continuation.branch_solution`); unconverged if there is none."""
    return branch_solution(QuasiStaticSolver(params, options=solver_options), speed_rad_s, force_n)


def _back_march(model, speed, accel, passes):
    """Race speed ``passes`` ball passes before reaching ``speed`` at a constant acceleration ``accel``."""
    omega = speed
    for _ in range(passes):
        omega -= accel * model.pass_time(omega)
        if omega <= 0.0:
            return 0.0
    return omega


def direct_acceleration(params: BearingParameters, speed_rad_s: float, force_n: float,
                        window_passes: int = WINDOW_PASSES, settle_passes: int = SETTLE_PASSES,
                        options: DirectOptions = DirectOptions(), max_passes_from_rest: int = MAX_PASSES_FROM_REST,
                        max_passes: int = 400, solver_options: SolverOptions | None = None) -> DirectAcceleration:
    """Mean dOmega/dt of the direct model over ``window_passes`` whole ball passes centred on ``speed_rad_s``.

    The race is integrated freely (it cannot be held at the operating point: the balls' inertia is part of what
    the quasi-static model predicts, and at low speed the race gains several per cent of its speed per pass).
    Start: from rest when the quasi-static acceleration brings the race to the operating point within
    ``max_passes_from_rest`` passes (a spin-up from rest has no start transient: its per-pass accelerations vary
    smoothly from the first passes on), else from the quasi-static state ``settle_passes`` + ``window_passes``/2
    passes earlier (estimated at the quasi-static acceleration), so that the transient from that state (about one
    orbit for the full complement) has died away before the window; where the quasi-static model has no solution,
    from all balls rolling at the operating speed, measuring the last ``window_passes`` of ``settle_passes`` +
    ``window_passes``. The window is the run of whole passes (between pass events) whose mean speed is nearest
    the operating speed; when a start from a quasi-static state misses it (the direct acceleration differs from the
    quasi-static one that placed the start), the run is repeated from a start placed with the direct acceleration
    measured. The quasi-static solution comes from :func:`bearing_ros.model.continuation.branch_solution` (a fresh
    solve, else continuation along a branch) with ``solver_options``.
    """
    model = DirectModel(params, force_n, options=options)
    solver = QuasiStaticSolver(params, load_table=None, options=solver_options)
    sol0 = branch_solution(solver, speed_rad_s, force_n)
    accel = sol0.race_acceleration_rad_s2 if sol0.converged else 0.0
    estimate = accel
    for attempt in range(2):
        run, best, start, first_window = _measure_run(model, solver, sol0, speed_rad_s, force_n, estimate,
                                                      window_passes, settle_passes, max_passes_from_rest, max_passes)
        if not sol0.converged or start == "rest" or attempt == 1:
            break
        # the window missed the operating point (the direct acceleration differs from the quasi-static estimate
        # used to pick the start speed): start again, estimated with the direct acceleration measured
        om = run.pass_states[model.i_omega]
        lo, hi = sorted((om[best], om[best + window_passes]))
        if lo <= speed_rad_s <= hi:
            break
        t = run.pass_times_s
        measured = (om[-1] - om[first_window]) / (t[-1] - t[first_window])
        if not measured > 0:
            break
        estimate = measured
    mean, speeds, times, per_pass, power = run.window(best, window_passes)
    return DirectAcceleration(
        speed_rad_s=float(speed_rad_s), force_n=float(force_n), acceleration_rad_s2=float(mean),
        window_speeds_rad_s=(float(speeds[0]), float(speeds[1])), window_times_s=(float(times[0]), float(times[1])),
        pass_accelerations_rad_s2=per_pass,
        power_w=dict(input=float(power[0]), heat_race=float(power[1]), heat_element=float(power[2]),
                     heat_damping=float(power[3])),
        start=start, passes=len(run.pass_times_s), run=run)


def _measure_run(model, solver, sol0, speed_rad_s, force_n, accel, window_passes, settle_passes,
                 max_passes_from_rest, max_passes):
    """One direct run for :func:`direct_acceleration`: (run, first pass of the window, start, first usable pass)."""
    half = window_passes // 2 + 1
    floor = 1.0
    if sol0.converged and accel > 0 and model.kappa * speed_rad_s ** 2 / (2 * model.alpha * accel) + half \
            <= max_passes_from_rest:
        y0 = model.rest_state()
        start = "rest"
        floor = math.sqrt(2 * model.alpha * accel * 4 / model.kappa)    # sizes the first chunk (4 passes)
        first_window = 2
    elif sol0.converged:
        omega0 = _back_march(model, speed_rad_s, accel, settle_passes + half)
        sol = solver.solve(max(omega0, 1.0), force_n, guess=sol0) if omega0 > 1.0 else None
        if sol is not None and not sol.converged:
            sol = solver.solve(omega0, force_n)
        if sol is not None and sol.converged:
            y0 = model.state_from_quasi_static(sol)
            start = f"quasi-static at {omega0:.1f} rad/s"
        else:
            y0 = model.rolling_state(max(omega0, 1.0))
            start = f"rolling at {omega0:.1f} rad/s"
        first_window = settle_passes
    else:
        y0 = model.rolling_state(speed_rad_s)
        start = f"rolling at {speed_rad_s:.1f} rad/s"
        first_window = settle_passes
    rising = accel >= 0
    target = speed_rad_s

    def done(run):
        k = len(run.pass_times_s)
        if k < first_window + window_passes + 1:
            return False
        if not sol0.converged:
            return True
        om = run.pass_states[model.i_omega]
        beyond = om > target if rising else om < target
        return int(np.count_nonzero(beyond[first_window:])) >= half

    run = model.run_passes(y0, done, max_passes=max_passes, speed_scale=max(speed_rad_s, 100.0), speed_floor=floor)
    k = len(run.pass_times_s)
    if k < window_passes + 1:
        raise RuntimeError(f"direct integration gave only {k} ball passes ({run.message})")
    om = run.pass_states[model.i_omega]
    first_window = min(first_window, k - window_passes - 1)
    if sol0.converged:
        candidates = range(first_window, k - window_passes)
        best = min(candidates, key=lambda i: abs(0.5 * (om[i] + om[i + window_passes]) - target))
    else:
        best = k - window_passes - 1
    return run, best, start, first_window


def quasi_static_window_acceleration(params: BearingParameters, speeds_rad_s: tuple, force_n: float,
                                     points: int = 5, guess=None,
                                     solver_options: SolverOptions | None = None) -> float | None:
    """Mean quasi-static acceleration over a speed window, (Omega_b - Omega_a) / integral dOmega / Omega_dot (the
    mean over the time the quasi-static race takes to cross the window; Simpson's rule on ``points`` speeds, the
    trapezoidal rule below 3); None if a point has no solution. ``guess``: a quasi-static solution near the window
    to continue from."""
    solver = QuasiStaticSolver(params, options=solver_options)
    lo, hi = speeds_rad_s
    nodes = np.linspace(lo, hi, points)
    values = []
    previous = guess if guess is not None and guess.converged else None
    for speed in nodes:
        sol = solver.solve(float(speed), force_n, guess=previous) if previous is not None else None
        if sol is None or not sol.converged:
            sol = solver.solve(float(speed), force_n)
        if not sol.converged or sol.race_acceleration_rad_s2 == 0:
            return None
        values.append(1.0 / sol.race_acceleration_rad_s2)
        previous = sol
    if hi == lo:
        return 1.0 / values[0]
    inverse = np.trapezoid(values, nodes) / (hi - lo) if points < 3 else \
        _simpson(np.array(values), nodes) / (hi - lo)
    return float(1.0 / inverse)


def _simpson(values, nodes):
    from scipy.integrate import simpson
    return float(simpson(values, x=nodes))


@dataclass
class PointComparison:
    """Both models at one operating point (Omega, W) (SI)."""

    params: BearingParameters = field(repr=False)
    speed_rad_s: float
    force_n: float
    quasi_static: QuasiStaticSolution = field(repr=False)
    direct: DirectAcceleration = field(repr=False)
    quasi_static_window_acceleration_rad_s2: float | None   # over the direct measurement's speed window
    window_passes: int

    @property
    def quasi_static_acceleration_rad_s2(self) -> float | None:
        return self.quasi_static.race_acceleration_rad_s2 if self.quasi_static.converged else None

    @property
    def relative_difference(self) -> float | None:
        """Direct over quasi-static acceleration at the point, minus 1 (None without a quasi-static solution)."""
        qs = self.quasi_static_acceleration_rad_s2
        return (self.direct.acceleration_rad_s2 / qs - 1.0) if qs else None

    @property
    def relative_difference_window(self) -> float | None:
        """Direct over the quasi-static mean acceleration over the same speed window, minus 1."""
        qs = self.quasi_static_window_acceleration_rad_s2
        return (self.direct.acceleration_rad_s2 / qs - 1.0) if qs else None

    def as_dict(self) -> dict:
        """JSON document (the keys of ``bearing-model compare --json`` less its wall times)."""
        sol, direct, params = self.quasi_static, self.direct, self.params
        qs_acc = self.quasi_static_acceleration_rad_s2
        return {
            "bearing": params.name, "speed": float(self.speed_rad_s), "force": float(self.force_n),
            "quasi_static_converged": bool(sol.converged),
            "quasi_static_acceleration": qs_acc,
            "quasi_static_window_acceleration": self.quasi_static_window_acceleration_rad_s2,
            "direct_acceleration": direct.acceleration_rad_s2,
            "relative_difference": self.relative_difference,
            "relative_difference_window": self.relative_difference_window,
            "difference_normalized": ((direct.acceleration_rad_s2 - qs_acc) / params.max_acceleration(self.force_n)
                                      if qs_acc is not None else None),
            "window_speeds": list(direct.window_speeds_rad_s), "window_passes": self.window_passes,
            "pass_accelerations": direct.pass_accelerations_rad_s2.tolist(),
            "pass_spread_normalized": direct.pass_spread,
            "direct_start": direct.start, "direct_passes": direct.passes,
            "direct_power": direct.power_w,
            "quasi_static_heat": ({"heat_race": sol.heat_inner_w + sol.heat_outer_w,
                                   "heat_element": sol.heat_element_w, "heat_transition": sol.heat_transition_w,
                                   "input": sol.input_power_w} if sol.converged else None),
            "energy_residual": direct.run.energy_residual_j(),
        }


def compare_point(params: BearingParameters, speed_rad_s: float, force_n: float,
                  options: DirectOptions = DirectOptions(), window_passes: int = WINDOW_PASSES,
                  solver_options: SolverOptions | None = None, quasi_static: QuasiStaticSolution | None = None,
                  direct: DirectAcceleration | None = None) -> PointComparison:
    """Both models at (Omega, W): the quasi-static solution (:func:`quasi_static_point`), the direct measurement
    (:func:`direct_acceleration` over ``window_passes`` passes) and the quasi-static mean over the direct window.
    ``quasi_static`` / ``direct``: those results when already computed (the CLI times them)."""
    sol = quasi_static if quasi_static is not None else quasi_static_point(params, speed_rad_s, force_n,
                                                                           solver_options)
    if direct is None:
        direct = direct_acceleration(params, speed_rad_s, force_n, window_passes=window_passes, options=options,
                                     solver_options=solver_options)
    qs_window = quasi_static_window_acceleration(params, direct.window_speeds_rad_s, force_n, guess=sol,
                                                 solver_options=solver_options) if sol.converged else None
    return PointComparison(params=params, speed_rad_s=float(speed_rad_s), force_n=float(force_n), quasi_static=sol,
                           direct=direct, quasi_static_window_acceleration_rad_s2=qs_window,
                           window_passes=window_passes)


@dataclass
class SpinupComparison:
    """Both spin-ups from rest under constant W towards Omega_sync, sampled at the same times (SI)."""

    params: BearingParameters = field(repr=False)
    force_n: float
    sync_speed_rad_s: float
    duration_s: float
    samples: int
    quasi_static: SpinupResult = field(repr=False)
    direct: DirectSpinup = field(repr=False)

    @property
    def max_relative_difference(self) -> float:
        """max_t |Omega_qs(t) - Omega_direct(t)| / max_t Omega_direct(t) (normalised by the peak direct speed, so
        that the start from rest does not divide by zero)."""
        return float(self._difference()[0])

    def _difference(self):
        om_d, om_q = self.direct.race_speed_rad_s, self.quasi_static.race_speed_rad_s
        peak = float(np.max(om_d))
        diff = np.abs(om_q - om_d)
        k = int(np.argmax(diff))
        above = om_d >= 0.1 * peak
        per_sample = float(np.max(diff[above] / om_d[above])) if np.any(above) else None
        return diff[k] / peak, k, per_sample

    def as_dict(self) -> dict:
        """JSON document (the keys of ``bearing-model compare --spinup --json`` less its wall times); the per-sample
        relative difference over the samples above 10 % of the peak direct speed is reported beside the maximum."""
        qs, direct = self.quasi_static, self.direct
        om_d, om_q = direct.race_speed_rad_s, qs.race_speed_rad_s
        worst, k, per_sample = self._difference()
        samples = self.samples
        return {
            "bearing": self.params.name, "force": float(self.force_n), "sync_speed": float(self.sync_speed_rad_s),
            "duration": float(self.duration_s), "samples": int(samples),
            "max_relative_difference": float(worst),
            "max_relative_difference_definition": "max_t |Omega_qs - Omega_direct| / max_t Omega_direct",
            "max_relative_difference_at": float(qs.time_s[k]),
            "max_per_sample_relative_difference": per_sample,
            "quasi_static_time_to_sync": qs.time_to_sync_s, "direct_time_to_sync": direct.time_to_sync_s,
            "quasi_static_final_speed": float(om_q[-1]), "direct_final_speed": float(om_d[-1]),
            "quasi_static_energy_dissipated": qs.energy_dissipated_j,
            "direct_energy_dissipated": direct.energy_dissipated_j,
            "direct_passes": int(len(direct.run.pass_times_s)), "direct_rhs_calls": direct.run.rhs_calls,
            "energy_residual": direct.run.energy_residual_j(),
            "time": qs.time_s.tolist() if samples <= 2000 else None,
            "quasi_static_speed": om_q.tolist() if samples <= 2000 else None,
            "direct_speed": om_d.tolist() if samples <= 2000 else None,
        }


def compare_spinup(params: BearingParameters, force_n: float, sync_speed_rad_s: float, duration_s: float,
                   samples: int = 1000, options: DirectOptions = DirectOptions(),
                   amap: AccelerationMap | None = None, quasi_static: SpinupResult | None = None,
                   direct: DirectSpinup | None = None) -> SpinupComparison:
    """Both spin-ups from rest: quasi-static (the acceleration map ``amap``, default :func:`build_map`, and
    :func:`bearing_ros.model.transient.spinup` with ``samples`` samples) and direct
    (:func:`bearing_ros.model.direct.direct_spinup` at the quasi-static sample times). ``quasi_static`` /
    ``direct``: those results when already computed (the CLI times them)."""
    if quasi_static is None:
        quasi_static = spinup(amap if amap is not None else build_map(params), force_n, sync_speed_rad_s,
                              duration_s, samples=samples)
    if direct is None:
        direct = direct_spinup(params, force_n, sync_speed_rad_s, duration_s, options=options,
                               t_eval=quasi_static.time_s)
    return SpinupComparison(params=params, force_n=float(force_n), sync_speed_rad_s=float(sync_speed_rad_s),
                            duration_s=float(duration_s), samples=int(samples), quasi_static=quasi_static,
                            direct=direct)
