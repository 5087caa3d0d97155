"""Race acceleration over whole ball orbits: the direct model against the quasi-static model where a single window
of ball passes is not a measurement of a point (bearing A; issue 11's restated agreement).

:func:`direct_acceleration` averages a few ball passes of a free spin-up. For the full-complement dry bearing A that
is not enough: its direct pattern is not steady from pass to pass, the unloaded balls' spins drift from orbit to
orbit, and a window shorter than one orbit depends on the start. A point acceleration "over whole orbits" needs the
race to stay near the point for several orbits, but the real race gains

    g = Omega_dot * T_orbit / Omega,   T_orbit = 2 pi / (kappa Omega)

of its speed per orbit of the balls (:func:`speed_gain_per_orbit`; kappa the ratio of orbit speed to race speed,
:meth:`DirectModel.orbit_time`). So both models take the inner-race inertia times ``inertia_scale`` k
(``inner_race_inertia_kg_m2``; the load table does not depend on it): the race then gains about g / k per orbit. k
is not neutral for A (its internal loss depends on Omega_dot itself: the chain of balls is accelerated through
ball-ball contacts that slide at about Omega R), so a k > 1 point compares the two models at the same changed
parameter.

:func:`compare_orbits`: the direct model from a quasi-static state placed before the point, run orbit by orbit
until it has settled (:func:`settled_orbit`), then ``orbits`` whole orbits; per orbit, direct over quasi-static (the
quasi-static mean over that orbit's speed window, :func:`quasi_static_window_acceleration`) minus 1, whose half
range is the orbit-to-orbit spread; the agreement asked is the whole window's difference within the spread or
``AGREEMENT_FLOOR``, whichever is larger. :func:`quasi_static_scaled_point`: the quasi-static solution at k,
continued in k (and, where that breaks off, in k at a neighbouring ball-race friction and then in friction), since
fresh starts fail at large k.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bearing_ros.model.continuation import branch_solution
from bearing_ros.model.direct import DirectModel, DirectRun
from bearing_ros.model.load_distribution import load_table
from bearing_ros.model.parameters import BearingParameters
from bearing_ros.model.quasi_static import QuasiStaticSolution, QuasiStaticSolver

from .direct_comparison import quasi_static_window_acceleration, rest_start_speed_floor, speed_passes_before

#: Orbits of settling the start is placed for (the window is centred on the point when the direct run settles in
#: this many orbits).
SETTLE_ORBITS = 3
#: The direct run has settled when three consecutive orbits' mean accelerations differ by at most this fraction
#: from one orbit to the next; the window starts at the first of the three.
SETTLE_TOLERANCE = 0.1
#: Orbits before the window at least (the first orbit after a quasi-static start is a transient) and at most (a
#: run not settled by then is measured over its last orbits and reported as not settled).
MIN_SETTLE_ORBITS = 1
MAX_SETTLE_ORBITS = 12
#: Whole orbits averaged (and compared one by one for the spread).
WINDOW_ORBITS = 6
#: Relative difference accepted where the orbit-to-orbit spread is smaller (issue 11: 15 %).
AGREEMENT_FLOOR = 0.15
#: Geometric steps of the continuation in k from k = 1.
INERTIA_STEPS = 24
#: Ball-race frictions tried as a detour when the continuation in k breaks off at the bearing's own friction (0.25:
#: A's calibration under the rigid closure).
DETOUR_FRICTIONS = (0.25,)
#: Steps of the continuation in friction from a detour back to the bearing's friction.
FRICTION_STEPS = 40


def with_inertia_scale(params: BearingParameters, inertia_scale: float) -> BearingParameters:
    """The bearing with its inner-race inertia times ``inertia_scale``."""
    return params.replace(inner_race_inertia_kg_m2=inertia_scale * params.inner_race_inertia_kg_m2)


def speed_gain_per_orbit(model: DirectModel, speed_rad_s: float, acceleration_rad_s2: float) -> float:
    """Fraction of its speed the race gains in one orbit of the balls at a constant ``acceleration_rad_s2``:
    Omega_dot T_orbit / Omega (:meth:`DirectModel.orbit_time`)."""
    return float(acceleration_rad_s2 * model.orbit_time(speed_rad_s) / speed_rad_s)


def _continue_in_inertia(params, table, closure, speed_rad_s, force_n, inertia_scale, solution):
    """``solution`` (at k = 1) continued to the race inertia times ``inertia_scale`` in INERTIA_STEPS geometric
    steps; unconverged where a step fails."""
    for k in np.geomspace(1.0, inertia_scale, INERTIA_STEPS)[1:] if inertia_scale != 1.0 else ():
        if not solution.converged:
            break
        solver = QuasiStaticSolver(with_inertia_scale(params, k), load_table=table, ring_closure=closure)
        solution = solver.solve(speed_rad_s, force_n, guess=solution)
    return solution


def quasi_static_scaled_point(params: BearingParameters, speed_rad_s: float, force_n: float, inertia_scale: float,
                              ring_closure: str | None = None) -> QuasiStaticSolution:
    """The quasi-static solution at (Omega, W) with the race inertia times ``inertia_scale``: solved at k = 1
    (:func:`branch_solution`), continued in k in ``INERTIA_STEPS`` geometric steps; if that breaks off, the same at
    each of ``DETOUR_FRICTIONS`` and then continued in ball-race friction to the bearing's value. Unconverged if
    every route breaks off. The route does not change the solution's equations: its residual is checked as any."""
    table = load_table(params)
    closure = ring_closure or params.ring_closure
    solver = QuasiStaticSolver(params, load_table=table, ring_closure=closure)
    solution = _continue_in_inertia(params, table, closure, speed_rad_s, force_n, inertia_scale,
                                    branch_solution(solver, speed_rad_s, force_n))
    if solution.converged:
        return solution
    target = with_inertia_scale(params, inertia_scale)
    for friction in DETOUR_FRICTIONS:
        if friction == params.ball_race_friction:
            continue
        detour = params.replace(ball_race_friction=friction)
        start = branch_solution(QuasiStaticSolver(detour, load_table=table, ring_closure=closure),
                                speed_rad_s, force_n)
        route = _continue_in_inertia(detour, table, closure, speed_rad_s, force_n, inertia_scale, start)
        for mu in np.linspace(friction, params.ball_race_friction, FRICTION_STEPS + 1)[1:]:
            if not route.converged:
                break
            solver = QuasiStaticSolver(target.replace(ball_race_friction=float(mu)), load_table=table,
                                       ring_closure=closure)
            route = solver.solve(speed_rad_s, force_n, guess=route)
        if route.converged:
            return route
    return solution


@dataclass
class OrbitComparison:
    """The direct model over whole orbits of the balls against the quasi-static model at one (Omega, W, k) (SI)."""

    params: BearingParameters = field(repr=False)       # with the scaled inertia
    speed_rad_s: float
    force_n: float
    inertia_scale: float
    start: str
    window_speeds_rad_s: tuple
    direct_acceleration_rad_s2: float                   # over the whole window
    direct_per_orbit_rad_s2: np.ndarray
    direct_settling_rad_s2: np.ndarray                  # per orbit before the window
    settled: bool                                       # the settling criterion met (SETTLE_TOLERANCE)
    speed_gain_per_orbit: float                         # of the direct race over the window
    quasi_static: QuasiStaticSolution = field(repr=False)
    quasi_static_window_rad_s2: float | None            # over the whole window
    quasi_static_per_orbit_rad_s2: np.ndarray | None    # over each orbit's speed window
    direct_sliding_last_orbit: tuple                    # balls sliding at the pass events: min, mean, max
    energy_residual_j: float
    passes: int
    run: DirectRun = field(repr=False)

    @property
    def relative_difference(self) -> float | None:
        """Direct over quasi-static acceleration over the whole window, minus 1 (None without a quasi-static
        mean)."""
        qs = self.quasi_static_window_rad_s2
        return float(self.direct_acceleration_rad_s2 / qs - 1.0) if qs else None

    @property
    def per_orbit_relative_differences(self) -> np.ndarray | None:
        """Per orbit of the window: direct over the quasi-static mean over that orbit's speeds, minus 1."""
        qs = self.quasi_static_per_orbit_rad_s2
        return self.direct_per_orbit_rad_s2 / qs - 1.0 if qs is not None else None

    @property
    def orbit_spread(self) -> float | None:
        """Half the range of the per-orbit relative differences: the direct model's orbit-to-orbit spread with
        the speed dependence of the acceleration across the window taken out."""
        rel = self.per_orbit_relative_differences
        return float(0.5 * (rel.max() - rel.min())) if rel is not None else None

    @property
    def tolerance(self) -> float | None:
        """The relative difference accepted: the orbit spread or AGREEMENT_FLOOR, the larger."""
        spread = self.orbit_spread
        return max(spread, AGREEMENT_FLOOR) if spread is not None else None

    @property
    def agrees(self) -> bool:
        """The restated agreement: |relative difference| within :attr:`tolerance`. A spread is only a spread of a
        steady pattern when the run has :attr:`settled`."""
        rel, tol = self.relative_difference, self.tolerance
        return rel is not None and tol is not None and abs(rel) <= tol

    def as_dict(self) -> dict:
        qs = self.quasi_static
        per_orbit_qs = self.quasi_static_per_orbit_rad_s2
        per_orbit_rel = self.per_orbit_relative_differences
        return {
            "bearing": self.params.name, "ring_closure": self.params.ring_closure,
            "ball_race_friction": self.params.ball_race_friction,
            "speed": self.speed_rad_s, "force": self.force_n, "inertia_scale": self.inertia_scale,
            "start": self.start, "window_speeds": list(self.window_speeds_rad_s), "passes": self.passes,
            "direct_acceleration": self.direct_acceleration_rad_s2,
            "direct_per_orbit": self.direct_per_orbit_rad_s2.tolist(),
            "direct_settling_orbits": self.direct_settling_rad_s2.tolist(), "settled": self.settled,
            "speed_gain_per_orbit": self.speed_gain_per_orbit,
            "quasi_static_point": float(qs.race_acceleration_rad_s2) if qs.converged else None,
            "quasi_static_window": self.quasi_static_window_rad_s2,
            "quasi_static_per_orbit": per_orbit_qs.tolist() if per_orbit_qs is not None else None,
            "quasi_static_sliding": int(qs.balls_sliding) if qs.converged else None,
            "relative_difference": self.relative_difference,
            "per_orbit_relative_differences": per_orbit_rel.tolist() if per_orbit_rel is not None else None,
            "orbit_spread": self.orbit_spread, "tolerance": self.tolerance, "agrees": self.agrees,
            "direct_sliding_last_orbit": list(self.direct_sliding_last_orbit),
            "energy_residual": self.energy_residual_j,
        }


def orbit_accelerations(pass_times_s: np.ndarray, race_speeds_rad_s: np.ndarray, passes_per_orbit: int,
                        first_pass: int = 0) -> np.ndarray:
    """Mean race acceleration over each whole orbit (``passes_per_orbit`` passes) from pass ``first_pass`` on,
    (Omega_b - Omega_a) / (t_b - t_a) between pass events, rad/s^2."""
    edges = np.arange(first_pass, len(pass_times_s), passes_per_orbit)
    a, b = edges[:-1], edges[1:]
    return (race_speeds_rad_s[b] - race_speeds_rad_s[a]) / (pass_times_s[b] - pass_times_s[a])


def settled_orbit(per_orbit_rad_s2: np.ndarray) -> int | None:
    """The first orbit j >= MIN_SETTLE_ORBITS from which three consecutive orbit accelerations change by at most
    SETTLE_TOLERANCE of the later one from orbit to orbit; None if there is none."""
    for j in range(MIN_SETTLE_ORBITS, len(per_orbit_rad_s2) - 2):
        a = per_orbit_rad_s2[j:j + 3]
        if np.all(np.abs(np.diff(a)) <= SETTLE_TOLERANCE * np.abs(a[1:])):
            return j
    return None


def compare_orbits(params: BearingParameters, speed_rad_s: float, force_n: float, inertia_scale: float = 1.0,
                   orbits: int = WINDOW_ORBITS) -> OrbitComparison:
    """Direct and quasi-static race acceleration at (Omega, W) over ``orbits`` whole orbits with the race inertia
    times ``inertia_scale`` (both models; the closure is the bearing's ``ring_closure``).

    The direct run starts from the quasi-static state ``SETTLE_ORBITS + orbits / 2`` orbits (N passes each, N balls)
    before the point, marched back at the quasi-static acceleration (:func:`speed_passes_before`): the solution
    continued in speed from the point, else a fresh one (:func:`branch_solution`), else all balls rolling at that
    speed; from rest when the march reaches rest. It runs orbit by orbit until it has settled
    (:func:`settled_orbit`) and ``orbits`` orbits from the settled one are done; the window is those orbits (the
    last ``orbits`` of ``MAX_SETTLE_ORBITS + orbits`` when it does not settle). RuntimeError if the integration
    fails before the window ends."""
    scaled = with_inertia_scale(params, inertia_scale)
    table = load_table(params)
    point = quasi_static_scaled_point(params, speed_rad_s, force_n, inertia_scale)
    solver = QuasiStaticSolver(scaled, load_table=table)
    model = DirectModel(scaled, force_n, load_table=table)
    n = model.n
    estimate = point.race_acceleration_rad_s2 if point.converged else 0.0
    omega0 = speed_passes_before(model, speed_rad_s, estimate, SETTLE_ORBITS * n + orbits * n // 2)
    floor = 1.0
    if omega0 <= 0.0:
        y0, origin, floor = model.rest_state(), "rest", rest_start_speed_floor(model, estimate)
    else:
        start = solver.solve(omega0, force_n, guess=point) if point.converged else None
        if start is None or not start.converged:
            start = branch_solution(solver, omega0, force_n)
        if start.converged:
            y0, origin = model.state_from_quasi_static(start), f"quasi-static at {omega0:.1f} rad/s"
        else:
            y0, origin = model.rolling_state(omega0), f"rolling at {omega0:.1f} rad/s"
    limit = (MAX_SETTLE_ORBITS + orbits) * n

    def settled_window(run):
        """First pass of the settled window when its ``orbits`` orbits are complete, else None."""
        t = run.pass_times_s
        j = settled_orbit(orbit_accelerations(t, run.pass_states[model.i_omega], n))
        return j * n if j is not None and len(t) > (j + orbits) * n else None

    run = model.run_passes(y0, lambda r: settled_window(r) is not None, chunk_passes=10, max_passes=limit + 1,
                           speed_scale=max(speed_rad_s, 100.0), speed_floor=floor)
    t = run.pass_times_s
    om = run.pass_states[model.i_omega]
    first = settled_window(run)
    settled = first is not None
    if not settled:
        first = len(t) - 1 - orbits * n
    if not run.success or first < 0:
        raise RuntimeError(f"direct run of bearing {params.name} at {speed_rad_s:g} rad/s, k {inertia_scale:g} "
                           f"ended after {len(t)} passes: {run.message or 'too few passes'}")
    edges = [first + i * n for i in range(orbits + 1)]
    per_orbit = orbit_accelerations(t[:edges[-1] + 1], om[:edges[-1] + 1], n, first)
    settling = orbit_accelerations(t[:first + 1], om[:first + 1], n)
    mean = float(orbit_accelerations(t[:edges[-1] + 1], om[:edges[-1] + 1], orbits * n, first)[0])
    window = (float(om[edges[0]]), float(om[edges[-1]]))
    qs_window, qs_orbits = None, None
    if point.converged:
        qs_window = quasi_static_window_acceleration(scaled, window, force_n, guess=point)
        values = [quasi_static_window_acceleration(scaled, (float(om[a]), float(om[b])), force_n, guess=point)
                  for a, b in zip(edges[:-1], edges[1:])]
        qs_orbits = np.array(values) if all(v is not None for v in values) else None
    sliding = [model.balls_sliding(run.pass_states[:, i]) for i in range(edges[-2], edges[-1] + 1)]
    return OrbitComparison(
        params=scaled, speed_rad_s=float(speed_rad_s), force_n=float(force_n), inertia_scale=float(inertia_scale),
        start=origin, window_speeds_rad_s=window, direct_acceleration_rad_s2=mean, direct_per_orbit_rad_s2=per_orbit,
        direct_settling_rad_s2=settling, settled=settled,
        speed_gain_per_orbit=speed_gain_per_orbit(model, 0.5 * (window[0] + window[1]), mean),
        quasi_static=point, quasi_static_window_rad_s2=qs_window, quasi_static_per_orbit_rad_s2=qs_orbits,
        direct_sliding_last_orbit=(int(min(sliding)), float(np.mean(sliding)), int(max(sliding))),
        energy_residual_j=float(run.energy_residual_j()), passes=int(len(t)), run=run)
