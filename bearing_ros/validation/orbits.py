"""Race acceleration over whole ball orbits: the direct model against the quasi-static model where a single window
of ball passes is not a measurement of a point (bearing A; issue 11's restated agreement).

:func:`direct_acceleration` averages a few ball passes of a free spin-up. For the full-complement dry bearing A that
is not enough: its direct pattern is not steady from pass to pass, the unloaded balls' spins drift from orbit to
orbit, and a window shorter than one orbit depends on the start. A point acceleration "over whole orbits" needs the
race to stay near the point for several orbits, but the real race gains

    g = Omega_dot * T_orbit / Omega,   T_orbit = 2 pi / (kappa Omega)

of its speed per orbit of the balls (:func:`speed_gain_per_orbit`; kappa the ratio of orbit speed to race speed).
So both models take the inner-race inertia times ``inertia_scale`` k (``inner_race_inertia_kg_m2``; the load table
does not depend on it): the race then gains about g / k per orbit. k is not neutral for A (its internal loss
depends on Omega_dot itself: the chain of balls is accelerated through ball-ball contacts that slide at about
Omega R), so a k > 1 point compares the two models at the same changed parameter.

:func:`compare_orbits`: the direct model from a quasi-static state placed so that ``orbits`` whole orbits after
``settle_orbits`` are centred on the point; per orbit, direct over quasi-static (the quasi-static mean over that
orbit's speed window, :func:`quasi_static_window_acceleration`) minus 1, whose half range is the orbit-to-orbit
spread; the agreement asked is the whole window's difference within the spread or ``AGREEMENT_FLOOR``, whichever is
larger. :func:`quasi_static_scaled_point`: the quasi-static solution at k, continued in k (and, where that breaks
off, in k at a neighbouring ball-race friction and then in friction), since fresh starts fail at large k.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bearing_ros.model.continuation import branch_solution
from bearing_ros.model.direct import DirectModel, DirectRun
from bearing_ros.model.load_distribution import load_table
from bearing_ros.model.parameters import BearingParameters
from bearing_ros.model.quasi_static import QuasiStaticSolution, QuasiStaticSolver

from .direct_comparison import quasi_static_window_acceleration

#: Orbits the direct run settles from its quasi-static start before the window (measured for A at 700 rad/s,
#: k 30: the first two orbits after the start are a transient; see docs/validation.md).
SETTLE_ORBITS = 3.0
#: Whole orbits averaged (and compared one by one for the spread).
WINDOW_ORBITS = 6
#: Relative difference accepted where the orbit-to-orbit spread is smaller (issue 11: 15 %).
AGREEMENT_FLOOR = 0.15
#: Geometric steps of the continuation in k from k = 1.
INERTIA_STEPS = 24
#: Ball-race frictions tried as a detour when the continuation in k breaks off at the bearing's own friction (the
#: rigid-closure calibration of A, where the clearance closure's branch continues to large k at 300 rad/s).
DETOUR_FRICTIONS = (0.25,)
#: Steps of the continuation in friction from a detour back to the bearing's friction.
FRICTION_STEPS = 40


def with_inertia_scale(params: BearingParameters, inertia_scale: float) -> BearingParameters:
    """The bearing with its inner-race inertia times ``inertia_scale``."""
    return params.replace(inner_race_inertia_kg_m2=inertia_scale * params.inner_race_inertia_kg_m2)


def speed_gain_per_orbit(params: BearingParameters, speed_rad_s: float, acceleration_rad_s2: float,
                         force_n: float) -> float:
    """Fraction of its speed the race gains in one orbit of the balls at constant acceleration,
    Omega_dot 2 pi / (kappa Omega^2), with kappa the direct model's orbit-to-race speed ratio."""
    kappa = DirectModel(params, force_n).kappa
    return float(acceleration_rad_s2 * 2.0 * math.pi / (kappa * speed_rad_s ** 2))


def _continue_in_inertia(params, table, closure, speed, force, inertia_scale, solution):
    for k in np.geomspace(1.0, inertia_scale, INERTIA_STEPS)[1:] if inertia_scale != 1.0 else ():
        if not solution.converged:
            break
        solver = QuasiStaticSolver(with_inertia_scale(params, k), load_table=table, ring_closure=closure)
        solution = solver.solve(speed, force, guess=solution)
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
    quasi_static: QuasiStaticSolution = field(repr=False)
    quasi_static_window_rad_s2: float | None            # over the whole window
    quasi_static_per_orbit_rad_s2: np.ndarray | None    # over each orbit's speed window
    direct_sliding_last_orbit: tuple                    # balls sliding at the pass events: min, mean, max
    energy_residual_j: float
    passes: int
    run: DirectRun = field(repr=False)

    @property
    def relative_difference(self) -> float | None:
        """Direct over quasi-static acceleration over the whole window, minus 1."""
        qs = self.quasi_static_window_rad_s2
        return float(self.direct_acceleration_rad_s2 / qs - 1.0) if qs else None

    @property
    def per_orbit_relative_differences(self) -> np.ndarray | None:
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
        spread = self.orbit_spread
        return max(spread, AGREEMENT_FLOOR) if spread is not None else None

    @property
    def agrees(self) -> bool:
        """The restated agreement: |relative difference| within the spread or ``AGREEMENT_FLOOR``, the larger."""
        rel = self.relative_difference
        return rel is not None and abs(rel) <= self.tolerance

    def as_dict(self) -> dict:
        qs = self.quasi_static
        per_orbit_qs = self.quasi_static_per_orbit_rad_s2
        return {
            "bearing": self.params.name, "ring_closure": self.params.ring_closure,
            "ball_race_friction": self.params.ball_race_friction,
            "speed": self.speed_rad_s, "force": self.force_n, "inertia_scale": self.inertia_scale,
            "start": self.start, "window_speeds": list(self.window_speeds_rad_s), "passes": self.passes,
            "direct_acceleration": self.direct_acceleration_rad_s2,
            "direct_per_orbit": self.direct_per_orbit_rad_s2.tolist(),
            "direct_settling_orbits": self.direct_settling_rad_s2.tolist(),
            "quasi_static_point": float(qs.race_acceleration_rad_s2) if qs.converged else None,
            "quasi_static_window": self.quasi_static_window_rad_s2,
            "quasi_static_per_orbit": per_orbit_qs.tolist() if per_orbit_qs is not None else None,
            "quasi_static_sliding": int(qs.balls_sliding) if qs.converged else None,
            "relative_difference": self.relative_difference,
            "per_orbit_relative_differences": (self.per_orbit_relative_differences.tolist()
                                               if per_orbit_qs is not None else None),
            "orbit_spread": self.orbit_spread, "tolerance": self.tolerance, "agrees": self.agrees,
            "speed_gain_per_orbit": (speed_gain_per_orbit(self.params, self.speed_rad_s,
                                                          self.direct_acceleration_rad_s2, self.force_n)),
            "direct_sliding_last_orbit": list(self.direct_sliding_last_orbit),
            "energy_residual": self.energy_residual_j,
        }


def compare_orbits(params: BearingParameters, speed_rad_s: float, force_n: float, inertia_scale: float = 1.0,
                   settle_orbits: float = SETTLE_ORBITS, orbits: int = WINDOW_ORBITS) -> OrbitComparison:
    """Direct and quasi-static race acceleration at (Omega, W) over ``orbits`` whole orbits with the race inertia
    times ``inertia_scale`` (both models; the closure is the bearing's ``ring_closure``).

    The direct run starts from the quasi-static state ``settle_orbits + orbits / 2`` orbits of quasi-static
    acceleration below the point (all balls rolling at that speed where the quasi-static model has no solution
    there), runs ``settle_orbits`` orbits, then ``orbits`` orbits of N ball passes each (N balls)."""
    scaled = with_inertia_scale(params, inertia_scale)
    table = load_table(params)
    point = quasi_static_scaled_point(params, speed_rad_s, force_n, inertia_scale)
    solver = QuasiStaticSolver(scaled, load_table=table)
    model = DirectModel(scaled, force_n, load_table=table)
    n = model.n
    estimate = point.race_acceleration_rad_s2 if point.converged else 0.0
    orbit_time = 2.0 * math.pi / (model.kappa * speed_rad_s)
    omega0 = speed_rad_s - estimate * orbit_time * (settle_orbits + 0.5 * orbits)
    start = solver.solve(omega0, force_n, guess=point) if point.converged else branch_solution(solver, omega0,
                                                                                               force_n)
    if start.converged:
        y0, origin = model.state_from_quasi_static(start), f"quasi-static at {omega0:.1f} rad/s"
    else:
        y0, origin = model.rolling_state(omega0), f"rolling at {omega0:.1f} rad/s"
    total = int(round((settle_orbits + orbits) * n)) + 1
    run = model.run_passes(y0, lambda r: len(r.pass_times_s) > total, chunk_passes=10, max_passes=total + 20,
                           speed_scale=max(speed_rad_s, 100.0))
    t = run.pass_times_s
    om = run.pass_states[model.i_omega]
    first = len(t) - 1 - orbits * n
    edges = [first + i * n for i in range(orbits + 1)]
    per_orbit = np.array([(om[b] - om[a]) / (t[b] - t[a]) for a, b in zip(edges[:-1], edges[1:])])
    settling = np.array([(om[b] - om[a]) / (t[b] - t[a])
                         for a, b in zip(range(0, first - n + 1, n), range(n, first + 1, n))])
    mean = float((om[edges[-1]] - om[edges[0]]) / (t[edges[-1]] - t[edges[0]]))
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
        direct_settling_rad_s2=settling, quasi_static=point, quasi_static_window_rad_s2=qs_window,
        quasi_static_per_orbit_rad_s2=qs_orbits,
        direct_sliding_last_orbit=(int(min(sliding)), float(np.mean(sliding)), int(max(sliding))),
        energy_residual_j=float(run.energy_residual_j()), passes=int(len(t)), run=run)
