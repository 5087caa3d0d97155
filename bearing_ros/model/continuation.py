"""Continuation of the quasi-static solution (paper eqs. 1-9) along a solution branch in race speed.

The quasi-static equations can have more than one solution at one (Omega, W) (bearing A's low- and high-speed
branches, Figs. 4 and 8), and none in between. A spin-up follows the branch it is on, so the acceleration map
(:mod:`.accel_map`), the figures and the direct-vs-quasi-static comparisons (:mod:`bearing_ros.validation`) all
march along a branch with :func:`speed_continuation` instead of solving each speed afresh.
"""
from __future__ import annotations

import math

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
                       min_fraction: float = MIN_FRACTION, locked: bool = False,
                       start: QuasiStaticSolution | None = None) -> dict[int, QuasiStaticSolution]:
    """March over the grid cells ``indices`` of ``speeds`` (rad/s; in that order) at rotor force ``force`` (N)
    along one solution branch.

    Between grid points the speed step adapts: a failed or jumping step (|d nu| > ``max_jump``, a switch to
    another branch) is halved down to ``min_fraction`` of the grid spacing; when it stalls there (Newton at a kink
    of the friction laws) the branch is followed through the regularisation homotopy
    (:meth:`QuasiStaticSolver.solve_along`), accepted only if it stays on the branch; otherwise the branch ends
    there (a fold, or the edge of the region with no quasi-static solution). The first cell gets fresh starts.
    Returns {index: solution} for the converged cells, contiguous from the first index. ``start``: the solution at
    the first cell, when already known (a cell seeded by continuation in force), instead of the fresh solve.
    """
    out = {}
    indices = list(indices)
    if not indices:
        return out
    first = indices[0]
    prev = start if start is not None else solver.solve(speeds[first], force, locked=locked)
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


#: Number of speeds of a map row at which a cold start is tried when the row's first cell has none (the row then
#: starts at the first of them that converges).
ROW_START_PROBES = 8
#: Continuation in force: smallest step (fraction of the step between the rows) and whether a stalled continuation
#: tries the regularisation homotopy.
FORCE_MIN_FRACTION = 1.0 / 4
FORCE_HOMOTOPY = False


def force_continuation(solver: QuasiStaticSolver, speed, neighbour: QuasiStaticSolution, force,
                       max_jump: float = MAX_JUMP, min_fraction: float | None = None,
                       locked: bool = False, homotopy: bool | None = None) -> QuasiStaticSolution:
    """Continue the solution ``neighbour`` (at the same race speed ``speed``, rad/s, another force) to rotor force
    ``force`` (N) along its branch: adaptive steps in log(force), halved on a failed step or a jump of nu by more
    than ``max_jump`` down to ``min_fraction`` of the whole step, then through the regularisation homotopy
    (:meth:`QuasiStaticSolver.solve_along`) when ``homotopy``. Unconverged if no route gets there. Defaults:
    :data:`FORCE_MIN_FRACTION`, :data:`FORCE_HOMOTOPY`."""
    min_fraction = FORCE_MIN_FRACTION if min_fraction is None else min_fraction
    homotopy = FORCE_HOMOTOPY if homotopy is None else homotopy
    key = "rotor_friction_n" if locked else "normalized_acceleration"
    target = math.log(float(force))
    here = math.log(float(neighbour.contact_force_n))
    span = abs(target - here)
    step = target - here
    prev = neighbour

    def value(sol):
        return getattr(sol, key) / (solver.params.rotor_race_friction * sol.contact_force_n if locked else 1.0)

    while span > 0:
        trial = here + step
        sol = solver.solve(speed, math.exp(trial), guess=prev, fresh_starts=False, locked=locked)
        if sol.converged and abs(value(sol) - value(prev)) <= max_jump:
            prev, here = sol, trial
            if here == target:
                return sol
            step = min(abs(2 * step), abs(target - here)) * (1 if target > here else -1)
            continue
        step /= 2
        if abs(step) < min_fraction * span:
            if not homotopy:
                break
            sol = solver.solve_along(speed, math.exp(target), prev, locked=locked)
            if sol.converged and abs(value(sol) - value(prev)) <= max_jump * max(
                    1.0, 2 * abs(target - here) / span):
                return sol
            break
    if span == 0:
        return neighbour
    return QuasiStaticSolution(float(speed), float(force), False, "no quasi-static solution found by continuation "
                               "in force")


def map_row(solver: QuasiStaticSolver, speeds, force,
            probes: int = ROW_START_PROBES) -> tuple[dict[int, QuasiStaticSolution], dict[int, int]]:
    """The branches of one acceleration-map row at force ``force`` (N): marching up in speed from the first cell
    that converges (the branch a spin-up from rest follows, branch 1; from the first cell, else the first of
    ``probes`` speeds spread over the row that converges, marching down from there too) and, where that branch
    ends, down from the last cell (branch 2). Returns ({index: solution}, {index: branch}). Cells still missing are
    then tried by continuation in force from the neighbouring rows (:func:`repair_rows`)."""
    n = len(speeds)
    up = speed_continuation(solver, speeds, force, range(n))
    if not up:
        for i0 in np.unique(np.linspace(1, n - 1, probes).round().astype(int)):
            first = solver.solve(speeds[i0], force)
            if first.converged:
                up = speed_continuation(solver, speeds, force, range(i0, n), start=first)
                up.update(speed_continuation(solver, speeds, force, range(i0, -1, -1), start=first))
                break
    chosen = dict(up)
    branch = {i: 1 for i in up}
    if len(up) < n:
        top = max(up) if up else -1
        down = speed_continuation(solver, speeds, force, range(n - 1, top, -1))
        for i, sol in down.items():
            chosen[i] = sol
            branch[i] = 2
    return chosen, branch


def fill_from(solver: QuasiStaticSolver, speeds, force, row: dict, branch: dict, index: int,
              seed: QuasiStaticSolution, label: int) -> int:
    """Put the solution ``seed`` at cell ``index`` of the row ``row`` ({index: solution}, with ``branch``
    {index: branch label}) and march from it up and down in speed over the row's missing cells, labelled
    ``label``. Returns the number of cells added."""
    n = len(speeds)
    added = 0
    for direction in (1, -1):
        stop = index
        while 0 <= stop + direction < n and (stop + direction) not in row:
            stop += direction
        cells = list(range(index, stop + direction, direction))
        found = speed_continuation(solver, speeds, force, cells, start=seed)
        for i, sol in found.items():
            if i not in row:
                row[i] = sol
                branch[i] = label
                added += 1
    return added


def repair_rows(solver: QuasiStaticSolver, speeds, forces, rows: list[dict], branches: list[dict],
                max_sweeps: int = 4) -> int:
    """Continuation in force: every missing cell of a row whose neighbouring force row has a solution at the same
    speed is continued from it (:func:`force_continuation`), and the row is marched in speed from each cell so
    found (:func:`fill_from`); sweeps up and down in force until a sweep adds nothing (at most ``max_sweeps``
    pairs), with steps down to a quarter of the row spacing and no homotopy; the cells below a row's first
    solution (where a spin-up from rest starts) then also get steps down to 1/32 and the regularisation homotopy.
    A cell is left without a solution only when these routes failed. ``rows``/``branches`` are updated in place;
    returns the number of cells added."""
    n = len(speeds)
    total = 0
    failed = set()      # (row, cell, source row): a route that failed once fails again (the source never changes)
    for _ in range(max_sweeps):
        added = 0
        for order, offset in ((range(1, len(forces)), -1), (range(len(forces) - 2, -1, -1), 1)):
            for k in order:
                source = rows[k + offset]
                for i in range(n):
                    if i in rows[k] or i not in source or (k, i, k + offset) in failed:
                        continue
                    sol = force_continuation(solver, float(speeds[i]), source[i], float(forces[k]))
                    if not sol.converged:
                        failed.add((k, i, k + offset))
                    else:
                        added += fill_from(solver, speeds, float(forces[k]), rows[k], branches[k], i, sol,
                                           branches[k + offset].get(i, 1))
        total += added
        if not added:
            break
    # the start of a spin-up from rest: cells below a row's first solution get the costly route too (small steps
    # in force and the regularisation homotopy), from both neighbouring rows
    for k in range(len(forces)):
        if not rows[k]:
            continue
        for i in range(min(rows[k]) - 1, -1, -1):
            if i in rows[k]:
                continue
            for src in (k - 1, k + 1):
                if 0 <= src < len(forces) and i in rows[src]:
                    sol = force_continuation(solver, float(speeds[i]), rows[src][i], float(forces[k]),
                                             min_fraction=1.0 / 32, homotopy=True)
                    if sol.converged:
                        total += fill_from(solver, speeds, float(forces[k]), rows[k], branches[k], i, sol,
                                           branches[src].get(i, 1))
                        break
    return total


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


#: Newton iterations allowed to a locked solve of :func:`locked_row` from a cell's own sliding solution, and from
#: its solved neighbours (a failed start costs at most this many; converged ones take 2-4 from the neighbours and
#: up to about 15 from the sliding solution).
LOCKED_MAX_ITERATIONS = 20
LOCKED_NEIGHBOUR_ITERATIONS = 8
#: :func:`locked_row` stops marching down a row after this many cells in a row without a locked solution.
LOCKED_MAX_FAILURES = 10


def locked_guess(sliding: QuasiStaticSolution) -> np.ndarray:
    """Start vector of a locked solve (Omega_dot = 0, the rotor-race friction the unknown) from the sliding
    solution at the same (Omega, W): its ball state, and the friction over mu W set to its heat fraction
    eta = heat / (mu W (R - d) Omega) (the heat a locked race must be driven against is close to the heat the sliding
    race makes where it accelerates little)."""
    x = sliding.state_vector.copy()
    x[-2] = sliding.heat_rate_w / sliding.input_power_w
    return x


def reachable_cells(sliding: dict[int, QuasiStaticSolution]) -> list[int]:
    """The cells of a map row ({index: sliding solution}) at which a race spun up from rest can reach sync and lock:
    the run of cells from the first one with a solution and nu > 0, and the first cell after it (the race stalls
    between the two when that one has nu <= 0 or no solution). Ascending."""
    cells = []
    i = 0
    while i in sliding and sliding[i].normalized_acceleration > 0.0:
        cells.append(i)
        i += 1
    if i in sliding:
        cells.append(i)
    return cells


def locked_row(solver: QuasiStaticSolver, speeds, force, guesses: dict[int, np.ndarray],
               max_failures: int = LOCKED_MAX_FAILURES) -> dict[int, QuasiStaticSolution]:
    """The locked solutions of one map row at rotor force ``force`` (N): at the cells of ``guesses`` ({index: start
    vector from the cell's sliding solution, :func:`locked_guess`}; the map passes its :func:`reachable_cells`), the
    quasi-static solution at constant race speed (Omega_dot = 0) with the rotor-race friction as the unknown
    (:meth:`QuasiStaticSolver.solve` with ``locked``), on the branch of the sliding state the race arrives in when
    it reaches sync there.

    Marched down in speed from the highest cell: a cell next to a solved one starts from it (secant predictor over
    two solved cells, else the neighbour); a cell without a solved neighbour, or whose start from it fails, from its
    own guess. Newton gets at most :data:`LOCKED_NEIGHBOUR_ITERATIONS` from the neighbours and the solver's
    ``max_iterations`` (:data:`LOCKED_MAX_ITERATIONS` in the map) from the guess, and no fresh starts (a cold locked
    solve finds the lossless all-rolling state, an exact solution at every speed). The march stops after
    ``max_failures`` cells in a row without a solution (the cells below are left to the map's fill,
    :func:`.accel_map.locked_filled`). Returns {index: solution} for the cells that converged; the friction needed
    may exceed mu W there (the race cannot stay locked)."""
    max_iterations = solver.max_iterations
    out: dict[int, QuasiStaticSolution] = {}
    failures = 0
    for i in sorted(guesses, reverse=True):
        starts = []
        prev = out.get(i + 1)
        if prev is not None:
            prev2 = out.get(i + 2)
            if prev2 is not None:
                starts.append(prev.state_vector + (prev.state_vector - prev2.state_vector) * (
                    (speeds[i] - speeds[i + 1]) / (speeds[i + 1] - speeds[i + 2])))
            else:
                starts.append(prev)
        starts.append(guesses[i])
        budgets = (LOCKED_NEIGHBOUR_ITERATIONS, max_iterations) if len(starts) == 2 else (max_iterations,)
        for start, budget in zip(starts, budgets):
            solver.max_iterations = budget
            try:
                sol = solver.solve(speeds[i], force, guess=start, fresh_starts=False, locked=True)
            finally:
                solver.max_iterations = max_iterations
            if sol.converged:
                out[i] = sol
                break
        failures = 0 if i in out else failures + 1
        if failures >= max_failures:
            break
    return out


def repair_locked_rows(solver: QuasiStaticSolver, speeds, forces, rows: list[dict], cells: list[list[int]],
                       sweeps: int = 2) -> int:
    """Continuation in force for the locked solutions (:func:`locked_row`): every cell of ``cells[k]`` (the cells
    wanted in row k) without a solution in ``rows[k]`` ({index: locked solution, or its state vector}; the solutions
    found are added in place) whose neighbouring force row has one at the same speed gets one Newton solve from it
    (no steps in force, at most the solver's ``max_iterations``); ``sweeps`` sweeps up and down in force. Returns
    the number of cells added."""
    added = 0
    failed = set()      # (row, cell, source row): a start that failed once fails again (the source never changes)
    for _ in range(sweeps):
        for order, offset in ((range(1, len(forces)), -1), (range(len(forces) - 2, -1, -1), 1)):
            for k in order:
                source = rows[k + offset]
                for i in cells[k]:
                    if i in rows[k] or i not in source or (k, i, k + offset) in failed:
                        continue
                    sol = solver.solve(speeds[i], float(forces[k]), guess=source[i], fresh_starts=False, locked=True)
                    if sol.converged:
                        rows[k][i] = sol
                        added += 1
                    else:
                        failed.add((k, i, k + offset))
    return added
