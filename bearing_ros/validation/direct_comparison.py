"""The direct model (:mod:`bearing_ros.model.direct`) against the quasi-static model: measurements and comparisons.

- :func:`direct_acceleration`: the direct model's mean race acceleration over whole ball passes around an operating
  point (:class:`DirectAcceleration`), and :func:`quasi_static_window_acceleration`, the quasi-static mean over the
  same speed window;
- :func:`compare_point`: both at one (Omega, W) (:class:`PointComparison`);
- :func:`compare_spinup`: both spin-ups from rest (:class:`SpinupComparison`; the quasi-static one is the
  acceleration map and :func:`bearing_ros.model.transient.spinup`), with the energy over each spin-up plus a time
  after sync and the heat rate after sync;
- :func:`compare_locked`: the race held at sync by the rotor-race friction (:class:`LockedComparison`): the
  quasi-static locked solution's heat against the direct model's mean dissipation over whole ball passes.

Results are dataclasses with ``as_dict()`` for JSON. Nothing here measures wall-clock time: the ``bearing-model
compare`` command (:mod:`bearing_ros.cli.bearing_model`) and the benchmarks time the steps themselves, which is why
:func:`compare_point` and :func:`compare_spinup` accept the results of steps already run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bearing_ros.model.accel_map import AccelerationMap, build_map
from bearing_ros.model.continuation import branch_solution, locked_guess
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
#: The time after sync over which a spin-up's energy is compared (issue 11: the spin-up plus 0.1 s after sync), s.
AFTER_SYNC_S = 0.1
#: Time after the direct race reaches sync before its heat rate counts as the locked state's, s (about two orbits
#: of the balls at 3000 rad/s).
SYNC_SETTLE_S = 0.01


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


def speed_passes_before(model: DirectModel, speed_rad_s: float, acceleration_rad_s2: float, passes: int) -> float:
    """Race speed ``passes`` ball passes before reaching ``speed_rad_s`` at a constant ``acceleration_rad_s2``,
    marched back pass by pass (:meth:`DirectModel.pass_time`); 0 if the race would have been at rest."""
    omega = speed_rad_s
    for _ in range(passes):
        omega -= acceleration_rad_s2 * model.pass_time(omega)
        if omega <= 0.0:
            return 0.0
    return omega


def rest_start_speed_floor(model: DirectModel, acceleration_rad_s2: float) -> float:
    """The race speed that sizes the first chunk of a run from rest (:meth:`DirectModel.run_passes`'s
    ``speed_floor``): the speed reached after about 4 ball passes at ``acceleration_rad_s2``, rad/s."""
    return math.sqrt(2 * model.alpha * acceleration_rad_s2 * 4 / model.kappa)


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
        floor = rest_start_speed_floor(model, accel)
        first_window = 2
    elif sol0.converged:
        omega0 = speed_passes_before(model, speed_rad_s, accel, settle_passes + half)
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

    def quasi_static_energy_at(self, time_s: float) -> float:
        """Heat dissipated inside the bearing by the quasi-static spin-up from rest to ``time_s``, J (at most the
        run's duration; after sync the heat rate is the constant locked one, so the energy is exact there)."""
        qs = self.quasi_static
        if qs.reached_sync and time_s >= qs.time_to_sync_s:
            return float(qs.energy_dissipated_j - qs.heat_rate_w[-1] * (self.duration_s - time_s))
        return float(np.interp(time_s, qs.time_s, _cumulative(qs.time_s, qs.heat_rate_w)))

    def direct_energy_at(self, time_s: float) -> float:
        """Heat dissipated inside the bearing by the direct spin-up from rest to ``time_s``, J (race contacts,
        element contacts and damping; linear between the samples)."""
        run = self.direct.run
        q = run.states[run.model.i_quad + 1:run.model.i_quad + 4].sum(axis=0)
        return float(np.interp(time_s, run.time_s, q))

    def energy_after_sync(self, after_s: float = AFTER_SYNC_S) -> tuple[float | None, float | None]:
        """(quasi-static, direct) heat dissipated inside the bearing, J, from rest to each model's own time to sync
        plus ``after_s``; None for a model that does not get there within the run."""
        out = []
        for tts, energy in ((self.quasi_static.time_to_sync_s, self.quasi_static_energy_at),
                            (self.direct.time_to_sync_s, self.direct_energy_at)):
            out.append(energy(tts + after_s) if tts is not None and tts + after_s <= self.duration_s else None)
        return out[0], out[1]

    def heat_rate_after_sync(self, settle_s: float = SYNC_SETTLE_S) -> tuple[float | None, float | None]:
        """(quasi-static, direct) heat rate inside the bearing after sync, W: the quasi-static locked heat rate, and
        the direct model's mean from ``settle_s`` after its sync to the end of the run; None where a model did not
        reach sync (or the direct run ends within ``settle_s`` of it)."""
        qs = self.quasi_static
        q_rate = float(qs.heat_rate_w[-1]) if qs.reached_sync else None
        tts = self.direct.time_to_sync_s
        if tts is None or tts + settle_s >= self.duration_s:
            return q_rate, None
        start = tts + settle_s
        return q_rate, (self.direct_energy_at(self.duration_s) - self.direct_energy_at(start)) / (
            self.duration_s - start)

    def as_dict(self) -> dict:
        """JSON document (the keys of ``bearing-model compare --spinup --json`` less its wall times); the per-sample
        relative difference over the samples above 10 % of the peak direct speed is reported beside the maximum;
        the energies over each spin-up plus :data:`AFTER_SYNC_S` after its sync and the heat rates after sync."""
        qs, direct = self.quasi_static, self.direct
        om_d, om_q = direct.race_speed_rad_s, qs.race_speed_rad_s
        worst, k, per_sample = self._difference()
        samples = self.samples
        energy_q, energy_d = self.energy_after_sync()
        rate_q, rate_d = self.heat_rate_after_sync()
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
            "after_sync": AFTER_SYNC_S,
            "quasi_static_energy_after_sync": energy_q, "direct_energy_after_sync": energy_d,
            "quasi_static_heat_rate_after_sync": rate_q, "direct_heat_rate_after_sync": rate_d,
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


def _cumulative(times, rates):
    """Trapezoidal running integral of ``rates`` over ``times`` (starting at 0)."""
    out = np.zeros(len(times))
    out[1:] = np.cumsum(0.5 * (rates[1:] + rates[:-1]) * np.diff(times))
    return out


def quasi_static_locked_point(params: BearingParameters, speed_rad_s: float, force_n: float,
                              solver_options: SolverOptions | None = None) -> QuasiStaticSolution:
    """The quasi-static solution with the race locked to the rotor at ``speed_rad_s`` (Omega_dot = 0, the rotor-race
    friction the unknown) under ``force_n`` (N), on the branch of the sliding state there (as the map takes it,
    :func:`bearing_ros.model.continuation.locked_row`): Newton from the sliding solution
    (:func:`quasi_static_point`) with its heat fraction as the friction guess; unconverged if either fails."""
    sliding = quasi_static_point(params, speed_rad_s, force_n, solver_options)
    if not sliding.converged:
        return sliding
    solver = QuasiStaticSolver(params, options=solver_options)
    return solver.solve(speed_rad_s, force_n, guess=locked_guess(sliding), fresh_starts=False, locked=True)


@dataclass
class LockedComparison:
    """The race held at sync (Omega_sync, W): the quasi-static locked solution against the direct model started from
    it and driven by the regularised rotor-race friction (SI)."""

    params: BearingParameters = field(repr=False)
    speed_rad_s: float
    force_n: float
    quasi_static: QuasiStaticSolution = field(repr=False)
    direct_heat_rate_w: float            # mean over the window: race contacts + element contacts + damping
    direct_input_power_w: float          # mean over the window: the work the rotor put in
    direct_mean_speed_rad_s: float
    pass_heat_rates_w: np.ndarray        # per ball pass in the window
    window_passes: int
    settle_passes: int
    run: DirectRun = field(repr=False)

    @property
    def relative_difference(self) -> float | None:
        """Direct over quasi-static heat rate, minus 1 (None without a quasi-static locked solution)."""
        qs = self.quasi_static.heat_rate_w if self.quasi_static.converged else None
        return self.direct_heat_rate_w / qs - 1.0 if qs else None

    @property
    def pass_spread(self) -> float:
        """Standard deviation of the per-pass heat rates over their mean (0 for a steady pattern)."""
        return float(np.std(self.pass_heat_rates_w) / np.mean(self.pass_heat_rates_w))

    def as_dict(self) -> dict:
        """JSON document: both heat rates (W), the friction needed over mu W, the per-pass spread."""
        sol, p = self.quasi_static, self.params
        return {"bearing": p.name, "speed": self.speed_rad_s, "force": self.force_n,
                "quasi_static_converged": bool(sol.converged),
                "quasi_static_heat_rate": sol.heat_rate_w if sol.converged else None,
                "quasi_static_friction_ratio": (sol.rotor_friction_n / (p.rotor_race_friction * self.force_n)
                                                if sol.converged else None),
                "quasi_static_balls_sliding": sol.balls_sliding if sol.converged else None,
                "direct_heat_rate": self.direct_heat_rate_w, "direct_input_power": self.direct_input_power_w,
                "direct_friction_ratio": self.direct_input_power_w / (
                    p.rotor_race_friction * self.force_n * p.bore_radius_m * self.direct_mean_speed_rad_s),
                "direct_mean_speed": self.direct_mean_speed_rad_s, "relative_difference": self.relative_difference,
                "pass_spread": self.pass_spread, "window_passes": self.window_passes,
                "settle_passes": self.settle_passes, "energy_residual": self.run.energy_residual_j()}


def compare_locked(params: BearingParameters, speed_rad_s: float, force_n: float, window_passes: int = 120,
                   settle_passes: int = 80, options: DirectOptions = DirectOptions(),
                   solver_options: SolverOptions | None = None,
                   quasi_static: QuasiStaticSolution | None = None) -> LockedComparison:
    """The race locked to the rotor at ``speed_rad_s`` (= Omega_sync, rad/s) under ``force_n`` (N): the quasi-static
    locked solution (:func:`quasi_static_locked_point`, or ``quasi_static``) and the direct model started from that
    state with the sync speed ``speed_rad_s`` (the regularised stick holds the race within a band of it), integrated
    for ``settle_passes`` ball passes and then ``window_passes`` more (defaults: 2 and 3 orbits of a 40-ball bearing),
    whose mean heat rate is compared. ``RuntimeError`` without a quasi-static locked solution."""
    sol = quasi_static if quasi_static is not None else quasi_static_locked_point(params, speed_rad_s, force_n,
                                                                                  solver_options)
    if not sol.converged:
        raise RuntimeError(f"no quasi-static locked solution at {speed_rad_s} rad/s, {force_n} N: {sol.reason}")
    model = DirectModel(params, force_n, sync_speed_rad_s=speed_rad_s, options=options)
    y0 = model.state_from_quasi_static(sol)
    # the regularised stick gives f = mu W (Omega_sync - Omega) / band: start where it gives the friction needed
    y0[model.i_omega] = speed_rad_s - options.sync_band_rad_s * sol.rotor_friction_n / (
        params.rotor_race_friction * force_n)
    total = settle_passes + window_passes

    def done(run):
        return len(run.pass_times_s) >= total + 1

    run = model.run_passes(y0, done, max_passes=total + 1, speed_scale=speed_rad_s)
    if len(run.pass_times_s) < total + 1:
        raise RuntimeError(f"direct integration gave only {len(run.pass_times_s)} ball passes ({run.message})")
    i = model.i_quad
    t = run.pass_times_s[settle_passes:total + 1]
    q = run.pass_states[:, settle_passes:total + 1]
    heat = q[i + 1] + q[i + 2] + q[i + 3]
    span = t[-1] - t[0]
    return LockedComparison(params=params, speed_rad_s=float(speed_rad_s), force_n=float(force_n), quasi_static=sol,
                            direct_heat_rate_w=float((heat[-1] - heat[0]) / span),
                            direct_input_power_w=float((q[i, -1] - q[i, 0]) / span),
                            direct_mean_speed_rad_s=float(np.trapezoid(q[model.i_omega], t) / span),
                            pass_heat_rates_w=np.diff(heat) / np.diff(t), window_passes=window_passes,
                            settle_passes=settle_passes, run=run)


#: Where the stall comparison starts the direct model: this fraction of the quasi-static stall speed, on the
#: quasi-static branch below it (the stall itself ends the branch, so no solution sits exactly there).
STALL_START_FRACTION = 0.95


@dataclass
class StallComparison:
    """A race that stalls below sync under constant W: the quasi-static stall speed (the map's spin-up) against
    the speed the direct model settles at, started from the quasi-static state at ``start_speed_rad_s`` and
    averaged over the last ``window_s`` of ``duration_s`` (SI units)."""

    params: BearingParameters
    force_n: float
    sync_speed_rad_s: float
    start_speed_rad_s: float
    duration_s: float
    window_s: float
    quasi_static_stall_rad_s: float
    direct_mean_rad_s: float
    direct_min_rad_s: float
    direct_max_rad_s: float
    direct_passes: int

    @property
    def relative_difference(self) -> float:
        """(direct mean - quasi-static stall) / quasi-static stall."""
        return (self.direct_mean_rad_s - self.quasi_static_stall_rad_s) / self.quasi_static_stall_rad_s

    def as_dict(self) -> dict:
        return {"bearing": self.params.name, "ring_closure": self.params.ring_closure, "force_n": self.force_n,
                "sync_speed_rad_s": self.sync_speed_rad_s, "start_speed_rad_s": self.start_speed_rad_s,
                "duration_s": self.duration_s, "window_s": self.window_s,
                "quasi_static_stall_rad_s": self.quasi_static_stall_rad_s,
                "direct_mean_rad_s": self.direct_mean_rad_s, "direct_min_rad_s": self.direct_min_rad_s,
                "direct_max_rad_s": self.direct_max_rad_s, "direct_passes": self.direct_passes,
                "relative_difference": self.relative_difference}


def compare_stall(params: BearingParameters, force_n: float, sync_speed_rad_s: float, duration_s: float = 0.3,
                  window_s: float = 0.1, amap: AccelerationMap | None = None,
                  options: DirectOptions = DirectOptions()) -> StallComparison:
    """The stall speed of both models (:class:`StallComparison`): quasi-static from the map's spin-up over 2 s;
    direct from the quasi-static state at :data:`STALL_START_FRACTION` of that speed (a spin-up from rest to the
    stall would integrate about four times as long), ``duration_s`` with the rotor's friction driving the race.
    ValueError when the quasi-static race does not stall."""
    qs = spinup(amap if amap is not None else build_map(params), force_n, sync_speed_rad_s, 2.0, samples=200)
    if qs.reached_sync or qs.stall_speed_rad_s is None:
        raise ValueError(f"bearing {params.name} at {force_n:g} N does not stall below {sync_speed_rad_s:g} rad/s")
    stall = float(qs.stall_speed_rad_s)
    start = STALL_START_FRACTION * stall
    sol = quasi_static_point(params, start, force_n)
    if not sol.converged:
        raise ValueError(f"no quasi-static solution of bearing {params.name} at {start:.0f} rad/s, {force_n:g} N")
    model = DirectModel(params, force_n, sync_speed_rad_s=sync_speed_rad_s, options=options)
    run = model.run(model.state_from_quasi_static(sol), duration_s, samples=max(int(duration_s * 2000), 10),
                    speed_scale=sync_speed_rad_s)
    if not run.success:
        raise RuntimeError(f"direct run failed: {run.message}")
    last = run.time_s >= run.time_s[-1] - window_s
    omega = run.race_speed_rad_s[last]
    return StallComparison(params=params, force_n=float(force_n), sync_speed_rad_s=float(sync_speed_rad_s),
                           start_speed_rad_s=float(start), duration_s=float(duration_s), window_s=float(window_s),
                           quasi_static_stall_rad_s=stall, direct_mean_rad_s=float(np.mean(omega)),
                           direct_min_rad_s=float(np.min(omega)), direct_max_rad_s=float(np.max(omega)),
                           direct_passes=int(len(run.pass_times_s)))
