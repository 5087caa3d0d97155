"""Continuation of the quasi-static solution (paper eqs. 1-9) along a solution branch in race speed.

The quasi-static equations can have more than one solution at one (Omega, W) (bearing A's low- and high-speed
branches, Figs. 4 and 8), and none in between. A spin-up follows the branch it is on, so the acceleration map
(:mod:`.accel_map`), the figures and the direct-vs-quasi-static comparisons (:mod:`bearing_ros.validation`) all
march along a branch with :func:`speed_continuation` instead of solving each speed afresh.
"""
from __future__ import annotations

import numpy as np

from .quasi_static import QuasiStaticSolution, QuasiStaticSolver

#: A step that changes the followed quantity (nu, or the rotor friction over mu W when locked) by more than this
#: is taken for a jump to another branch.
MAX_JUMP = 0.1
#: Smallest speed step tried, as a fraction of the grid spacing, before the branch is declared ended.
MIN_FRACTION = 1.0 / 64

#: Speeds from which :func:`branch_solution` continues when a fresh solve fails: the low-speed end (marching up)
#: and the high-speed end (marching down) of the default acceleration map.
BRANCH_START_SPEEDS_RAD_S = (100.0, 4000.0)


def speed_continuation(solver: QuasiStaticSolver, speeds, force, indices, max_jump: float = MAX_JUMP,
                       min_fraction: float = MIN_FRACTION, locked: bool = False) -> dict[int, QuasiStaticSolution]:
    """March over the grid cells ``indices`` of ``speeds`` (rad/s; in that order) at rotor force ``force`` (N)
    along one solution branch.

    Between grid points the speed step adapts: a failed or jumping step (|d nu| > ``max_jump``, a switch to
    another branch) is halved down to ``min_fraction`` of the grid spacing; when it stalls there (Newton at a kink
    of the friction laws) the branch is followed through the regularisation homotopy
    (:meth:`QuasiStaticSolver.solve_along`), accepted only if it stays on the branch; otherwise the branch ends
    there (a fold, or the edge of the region with no quasi-static solution). The first cell gets fresh starts.
    Returns {index: solution} for the converged cells, contiguous from the first index.
    """
    out = {}
    indices = list(indices)
    if not indices:
        return out
    first = indices[0]
    prev = solver.solve(speeds[first], force, locked=locked)
    if not prev.converged:
        return out
    out[first] = prev
    key = "rotor_friction_n" if locked else "normalized_acceleration"
    scale = (solver.params.rotor_race_friction * force) if locked else 1.0
    for i in indices[1:]:
        target = float(speeds[i])
        here = prev.race_speed_rad_s
        spacing = abs(target - here)
        step = target - here
        while True:
            trial = here + step
            sol = solver.solve(trial, force, guess=prev, fresh_starts=False, locked=locked)
            if sol.converged and abs(getattr(sol, key) - getattr(prev, key)) <= max_jump * scale:
                prev, here = sol, trial
                if here == target:
                    break
                step = min(abs(2 * step), abs(target - here)) * (1 if target > here else -1)
            else:
                step /= 2
                if abs(step) < min_fraction * spacing:
                    # continuation stalled (Newton at a kink): follow the branch through the regularisation
                    # homotopy, accepted only if it stays on this branch
                    sol = solver.solve_along(target, force, prev, locked=locked)
                    if sol.converged and abs(getattr(sol, key) - getattr(prev, key)) <= max_jump * scale * max(
                            1.0, 2 * abs(target - here) / spacing):
                        prev, here = sol, target
                        break
                    return out
        out[i] = prev
    return out


def map_row(solver: QuasiStaticSolver, speeds, force) -> tuple[dict[int, QuasiStaticSolution], dict[int, int]]:
    """The branches of one acceleration-map row at force ``force`` (N): marching up in speed from the first cell
    (the branch a spin-up from rest follows, branch 1) and, where that branch ends, down from the last cell
    (branch 2). Returns ({index: solution}, {index: branch})."""
    n = len(speeds)
    up = speed_continuation(solver, speeds, force, range(n))
    chosen = dict(up)
    branch = {i: 1 for i in up}
    if len(up) < n:
        down = speed_continuation(solver, speeds, force, range(n - 1, max(up) if up else -1, -1))
        for i, sol in down.items():
            chosen[i] = sol
            branch[i] = 2
    return chosen, branch


def branch_solution(solver: QuasiStaticSolver, speed_rad_s: float, force_n: float,
                    points: int = 16) -> QuasiStaticSolution:
    """The quasi-static solution at (Omega, W): a fresh solve, else continuation along the branch from 100 rad/s
    upwards or from 4000 rad/s downwards (``points`` speeds, as the acceleration map is built); unconverged if
    neither gets there."""
    sol = solver.solve(speed_rad_s, force_n)
    if sol.converged:
        return sol
    low, high = BRANCH_START_SPEEDS_RAD_S
    for end in (low, high):
        if (end < speed_rad_s) if end == low else (end > speed_rad_s):
            speeds = np.linspace(end, speed_rad_s, points)
            found = speed_continuation(solver, speeds, force_n, range(len(speeds)))
            if len(speeds) - 1 in found:
                return found[len(speeds) - 1]
    return sol
