"""Acceleration map: the quasi-static solution over a (race speed, rotor force) grid, built once per bearing.

The map stores, per grid cell, normalised quantities that vary smoothly with the rotor force W:

- ``nu = Omega_dot / Omega_dot_max`` (Omega_dot_max = mu W (R - d) / I_eff),
- ``eta = heat rate inside the bearing / (mu W (R - d) Omega)`` (the fraction of the rotor's frictional power
  dissipated inside; 1 - nu * I_eff / I_eff_exact at an exact solution),
- the separator (or peak ball-ball) force, N, and the number of sliding balls;
- where that heat is made (for the thermal network, :mod:`.thermal`): ``heat_inner_fraction`` and
  ``heat_balls_fraction`` of the heat inside the bearing go to the inner race and to the balls, the rest
  (``1 -`` both) to the outer race. Each ball-race contact's traction x slip is split half to each body (the
  equal-material Blok partition at equal surface speeds); ball-ball and ball-pocket friction and the transition
  heat (the balls' spin energy lost between positions, ``QuasiStaticSolution.heat_transition_w``) go to the balls;
- the locked race (turning with the rotor at constant speed, Omega_dot = 0): the rotor-race friction force f
  needed to hold it there, N (``locked_friction``), its heat rate, W (``locked_heat``: f (R - d) Omega, all of the
  power the rotor puts in), and where that heat is made (``locked_inner_fraction``, ``locked_balls_fraction``),
  from :func:`.continuation.locked_row` (the branch of the sliding state the race arrives in; at the cells a
  spin-up from rest can reach and lock at) and :func:`.continuation.repair_locked_rows` (from the neighbouring
  force rows); :func:`locked_filled` gives every cell a value. The race can stay locked only where f <= mu W
  (``locked_valid``); beyond it, it slips back out of sync.

Cells where no quasi-static solution exists are marked unsolved (``valid`` False); for integration the race takes
``nu = 0`` and ``eta = 1`` there (it cannot accelerate into a state with no solution; energy balance then puts all
of the rotor's frictional power into heat). The map is built by
continuation: marching up in speed from rest (the branch a spin-up follows) and, where that branch ends,
down from the top speed (:func:`.continuation.map_row`). It is cached on disk keyed by
:meth:`BearingParameters.mechanical_digest` (the thermal parameters do not change it), the grid,
:data:`MAP_VERSION`, the model's source (:func:`model_source_digest`)
and the solver's :class:`.quasi_static.SolverOptions`.

Where the map can be trusted (:func:`cell_validity`, docs/model.md "Validity"): every cell gets a validity code per
regime, the sliding race (``validity[0]``) and the locked race (``validity[1]``): :data:`VALID`, :data:`NEAR_FOLD`
(a solution within :data:`NEAR_FOLD_SPEED_MARGIN` in speed of the end of its branch in that force row),
:data:`FILLED` (no solution found; the fill rule's value) or :data:`NO_SOLUTION`, with its reason
(``validity_reason``). It is computed when the map is built and cached with it.
"""
from __future__ import annotations

import bisect
import dataclasses
import hashlib
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .continuation import (LOCKED_MAX_ITERATIONS, locked_guess, locked_row, map_row, reachable_cells,
                           repair_locked_rows, repair_rows)
from .load_distribution import default_cache_dir
from .parameters import BearingParameters
from .quasi_static import QuasiStaticSolution, QuasiStaticSolver, SolverOptions

MAP_VERSION = "6"

#: Cell validity codes (:func:`cell_validity`), in rising order of doubt; their names are :data:`CELL_VALIDITY_NAMES`.
VALID, NEAR_FOLD, FILLED, NO_SOLUTION = range(4)
CELL_VALIDITY_NAMES = ("valid", "near_fold", "filled", "no_solution")
#: A solved cell is ``near_fold`` within this fraction of the speed of its branch's end in its force row (the last
#: solved cell before an unsolved one, or before a cell of another branch). Set from bearing A at 2000 N (decision
#: 0029, docs/model.md "Validity"): the direct race at the real inertia is not a steady pattern from about 850 to
#: about 2700 rad/s (decision 0028); between the 1626 and 2149 N rows the map has cells without a solution from
#: 816 to 2589 rad/s, so the band is covered from 4.3 % on (2700 / 2589.4), while the agreeing points 700 and 2800
#: rad/s stay valid below 7.8 % (2790 / 2589.4 in the 2149 N row).
NEAR_FOLD_SPEED_MARGIN = 0.05

#: Default grid: 100 speeds from 10 to 4000 rad/s and 20 forces from 100 N to 20 kN (geometric).
DEFAULT_SPEEDS_RAD_S = tuple(np.linspace(10.0, 4000.0, 100).round(6))
DEFAULT_FORCES_N = tuple(np.geomspace(100.0, 20000.0, 20).round(6))


cache_dir = default_cache_dir


@dataclass(frozen=True)
class MapPoint:
    """Interpolated map values at one (Omega, W)."""

    normalized_acceleration: float
    acceleration_rad_s2: float
    heat_rate_w: float
    separator_force_n: float
    balls_sliding: float
    valid: bool
    in_range: bool


class AccelerationMap:
    """Gridded quasi-static solutions with bilinear interpolation in (speed, force)."""

    def __init__(self, params: BearingParameters, speeds, forces, arrays: dict[str, np.ndarray],
                 source: str = "built"):
        self.params = params
        #: where the map came from: 'cache' (read from the disk cache by :func:`build_map`) or 'built' (solved)
        self.source = source
        self.speeds = np.asarray(speeds, float)
        self.forces = np.asarray(forces, float)
        self.nu = arrays["nu"]
        self.eta = arrays["eta"]
        self.separator_force = arrays["separator_force"]
        self.balls_sliding = arrays["balls_sliding"]
        self.valid = arrays["valid"].astype(bool)
        self.branch = arrays["branch"]
        nan = np.full(self.nu.shape, np.nan)
        #: Fractions of the heat inside the bearing made at the inner race and in the balls, per cell (NaN where
        #: the cell is invalid or no heat is made); the outer race takes 1 - both (module docstring).
        self.heat_inner_fraction = arrays.get("heat_inner_fraction", nan)
        self.heat_balls_fraction = arrays.get("heat_balls_fraction", nan)
        # Where no quasi-static solution exists the race cannot accelerate into it: nu = 0 there, and by energy
        # balance all the rotor's frictional power is dissipated inside (eta = 1) -- the paper's bearing A stops
        # accelerating at the end of its steady solution (Fig. 8).
        self.nu_filled = np.where(self.valid, self.nu, 0.0)
        self.eta_filled = np.where(self.valid, self.eta, 1.0)
        self.sep_filled = np.vstack([_bridge(self.speeds, row, ok)
                                     for row, ok in zip(self.separator_force, self.valid)])
        # The split where a cell has none (invalid, or no heat made): linear between the nearest cells of the same
        # force row that have one, held beyond the row's ends (a convex combination of valid splits, so the
        # fractions stay in [0, 1] and sum to at most 1); a row without any: 1/3 to each body.
        has_split = self.valid & np.isfinite(self.heat_inner_fraction) & np.isfinite(self.heat_balls_fraction)
        self.heat_inner_fraction_filled = np.vstack([_bridge(self.speeds, row, ok, 1.0 / 3.0) for row, ok in
                                                     zip(np.nan_to_num(self.heat_inner_fraction), has_split)])
        self.heat_balls_fraction_filled = np.vstack([_bridge(self.speeds, row, ok, 1.0 / 3.0) for row, ok in
                                                     zip(np.nan_to_num(self.heat_balls_fraction), has_split)])
        #: The locked race per cell (module docstring): friction needed, N, and its heat rate, W, with the fractions
        #: of that heat made at the inner race and in the balls (NaN where no locked solution was found).
        self.locked_friction = arrays.get("locked_friction", nan)
        self.locked_heat = arrays.get("locked_heat", nan)
        self.locked_inner_fraction = arrays.get("locked_inner_fraction", nan)
        self.locked_balls_fraction = arrays.get("locked_balls_fraction", nan)
        #: Friction needed over the largest the rotor can give, f / (mu W), per cell (NaN where not found); the race
        #: can stay locked where it is at most 1 (``locked_valid``).
        self.locked_ratio = self.locked_friction / (params.rotor_race_friction * self.forces[:, None])
        self.locked_valid = np.isfinite(self.locked_ratio) & (self.locked_ratio <= 1.0)
        #: ``locked_ratio`` where every cell has one (:func:`locked_filled`), and the split of the locked heat where
        #: every cell has one (the locked solution's, else the sliding ``_filled`` split).
        self.locked_ratio_filled = np.vstack([locked_filled(self.speeds, row, ok)
                                              for row, ok in zip(self.locked_ratio, self.valid)])
        has_locked_split = np.isfinite(self.locked_inner_fraction) & np.isfinite(self.locked_balls_fraction)
        self.locked_inner_fraction_filled = np.where(has_locked_split, self.locked_inner_fraction,
                                                     self.heat_inner_fraction_filled)
        self.locked_balls_fraction_filled = np.where(has_locked_split, self.locked_balls_fraction,
                                                     self.heat_balls_fraction_filled)
        #: Validity codes per regime and cell, shape (2, forces, speeds): [0] the sliding race, [1] the locked race
        #: (:func:`cell_validity`); ``validity_reason`` the reason of each, text.
        if "validity" in arrays and "validity_reason" in arrays:
            self.validity = np.asarray(arrays["validity"], np.int64)
            self.validity_reason = np.asarray(arrays["validity_reason"], str)
        else:
            self.validity, self.validity_reason = cell_validity(self.speeds, self.valid, self.branch,
                                                                np.isfinite(self.locked_friction))
        self._speed_list = self.speeds.tolist()
        self._force_list = self.forces.tolist()
        self._max_accel_per_newton = params.rotor_race_friction * params.bore_radius_m / params.effective_inertia_kg_m2

    # --- interpolation -----------------------------------------------------------------------------------
    def _force_weights(self, force):
        forces = self._force_list
        if force <= forces[0]:
            return 0, 0.0, True
        if force >= forces[-1]:
            return len(forces) - 2, 1.0, force <= forces[-1] * 1.000001
        k = bisect.bisect_right(forces, force) - 1
        return k, (force - forces[k]) / (forces[k + 1] - forces[k]), True

    def _speed_weights(self, speed):
        speeds = self._speed_list
        if speed <= speeds[0]:
            return 0, 0.0, True
        if speed >= speeds[-1]:
            return len(speeds) - 2, 1.0, speed <= speeds[-1] * 1.000001
        i = bisect.bisect_right(speeds, speed) - 1
        return i, (speed - speeds[i]) / (speeds[i + 1] - speeds[i]), True

    @staticmethod
    def _bilinear(table, k, fw, i, fs):
        a = table[k, i] + fs * (table[k, i + 1] - table[k, i])
        b = table[k + 1, i] + fs * (table[k + 1, i + 1] - table[k + 1, i])
        return float(a + fw * (b - a))

    def lookup(self, speed_rad_s: float, force_n: float) -> MapPoint:
        """Interpolated quasi-static state at race speed (rad/s) and rotor force (N > 0).

        Below the lowest grid force the normalised values of the lowest row are used (they tend to a constant
        as W -> 0); outside the grid the values are clamped and ``in_range`` is False.
        """
        k, fw, in_f = self._force_weights(force_n)
        i, fs, in_s = self._speed_weights(speed_rad_s)
        nu = self._bilinear(self.nu_filled, k, fw, i, fs)
        eta = self._bilinear(self.eta_filled, k, fw, i, fs)
        valid = bool(self.valid[k, i] and self.valid[k, i + 1] and self.valid[k + 1, i] and self.valid[k + 1, i + 1])
        accel = nu * self._max_accel_per_newton * force_n
        input_power = self.params.rotor_race_friction * force_n * self.params.bore_radius_m * speed_rad_s
        return MapPoint(nu, accel, max(eta, 0.0) * input_power, self._bilinear(self.sep_filled, k, fw, i, fs),
                        self._bilinear(self.balls_sliding, k, fw, i, fs), valid, in_f and in_s)

    def heat_fractions(self, speed_rad_s: float, force_n: float) -> tuple[float, float, float]:
        """(inner race, balls, outer race) fractions of the heat inside the bearing at race speed (rad/s) and rotor
        force (N): bilinear in the ``_filled`` tables, clamped at the grid's edges like :meth:`lookup`."""
        k, fw, _ = self._force_weights(force_n)
        i, fs, _ = self._speed_weights(speed_rad_s)
        inner = self._bilinear(self.heat_inner_fraction_filled, k, fw, i, fs)
        balls = self._bilinear(self.heat_balls_fraction_filled, k, fw, i, fs)
        return inner, balls, 1.0 - inner - balls

    def locked_point(self, speed_rad_s: float, force_n: float) -> tuple[float, float, tuple[float, float, float]]:
        """The race locked to the rotor at race speed (rad/s) and rotor force (N > 0): (friction needed over mu W,
        heat rate W = that ratio x mu W (R - d) Omega, (inner race, balls, outer race) fractions of the heat),
        bilinear in the ``_filled`` tables, clamped at the grid's edges like :meth:`lookup`. The ratio above 1 means
        the race cannot stay locked there."""
        k, fw, _ = self._force_weights(force_n)
        i, fs, _ = self._speed_weights(speed_rad_s)
        ratio = self._bilinear(self.locked_ratio_filled, k, fw, i, fs)
        inner = self._bilinear(self.locked_inner_fraction_filled, k, fw, i, fs)
        balls = self._bilinear(self.locked_balls_fraction_filled, k, fw, i, fs)
        heat = min(ratio, 1.0) * self.params.rotor_race_friction * force_n * self.params.bore_radius_m * speed_rad_s
        return ratio, heat, (inner, balls, 1.0 - inner - balls)

    def row(self, force_n: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(speeds, nu, eta) interpolated to force ``force_n``, gaps bridged (for integration in speed)."""
        k, fw, _ = self._force_weights(force_n)
        nu = self.nu_filled[k] + fw * (self.nu_filled[k + 1] - self.nu_filled[k])
        eta = self.eta_filled[k] + fw * (self.eta_filled[k + 1] - self.eta_filled[k])
        return self.speeds, nu, eta

    def stall_speed(self, force_n: float, from_speed_rad_s: float, sync_speed_rad_s: float) -> float | None:
        """First speed above ``from_speed`` and below ``sync_speed`` where Omega_dot falls to zero, rad/s."""
        speeds, nu, _ = self.row(force_n)
        start = max(from_speed_rad_s, float(speeds[0]))
        i0 = int(np.searchsorted(speeds, start))
        for i in range(max(i0, 1), len(speeds)):
            if speeds[i - 1] >= sync_speed_rad_s:
                return None
            if nu[i] <= 0.0:
                a, b = nu[i - 1], nu[i]
                s = speeds[i - 1] + (speeds[i] - speeds[i - 1]) * (a / (a - b) if a != b else 0.0)
                if s < start:
                    return start
                return float(s) if s < sync_speed_rad_s else None
        return None

    def row_ranges(self) -> list[dict]:
        """Per force row: ``force`` (N), ``valid_cells``, and the speed ranges (rad/s, grid speeds [first, last])
        with a quasi-static solution (``solution``) and without one (``no_solution``)."""
        out = []
        for force, ok in zip(self.forces, self.valid):
            runs = {True: [], False: []}
            start = 0
            for i in range(1, len(ok) + 1):
                if i == len(ok) or ok[i] != ok[start]:
                    runs[bool(ok[start])].append((float(self.speeds[start]), float(self.speeds[i - 1])))
                    start = i
            out.append({"force": float(force), "valid_cells": int(ok.sum()), "solution": runs[True],
                        "no_solution": runs[False]})
        return out

    # --- persistence -------------------------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        return dict(nu=self.nu, eta=self.eta, separator_force=self.separator_force, balls_sliding=self.balls_sliding,
                    valid=self.valid, branch=self.branch, heat_inner_fraction=self.heat_inner_fraction,
                    heat_balls_fraction=self.heat_balls_fraction, locked_friction=self.locked_friction,
                    locked_heat=self.locked_heat, locked_inner_fraction=self.locked_inner_fraction,
                    locked_balls_fraction=self.locked_balls_fraction, validity=self.validity,
                    validity_reason=self.validity_reason)

    def validity_counts(self) -> dict[str, dict[str, int]]:
        """{regime ("sliding", "locked"): {validity name: cells}}."""
        return {regime: {name: int(np.count_nonzero(self.validity[r] == code))
                         for code, name in enumerate(CELL_VALIDITY_NAMES)}
                for r, regime in enumerate(("sliding", "locked"))}


def branch_ends(speeds, solved, branch) -> list[float]:
    """The speeds (rad/s) of one map row's branch ends: every solved cell next to an unsolved cell or to a cell of
    another branch (``branch`` labels), where the continuation in speed and in force lost its branch (a fold, a kink
    of the friction laws or the end of every solution lies between the two cells). The grid's own ends are none."""
    ends = []
    n = len(speeds)
    for i in range(n):
        if not solved[i]:
            continue
        for j in (i - 1, i + 1):
            if 0 <= j < n and (not solved[j] or branch[j] != branch[i]):
                ends.append(float(speeds[i]))
                break
    return ends


def cell_validity(speeds, solved, branch, locked_found,
                  margin: float = NEAR_FOLD_SPEED_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """The validity of every map cell and its reason: ``(codes, reasons)``, each of shape (2, forces, speeds), [0]
    for the race sliding on the rotor, [1] for the race locked to it (the one rule, docs/model.md "Validity").

    Sliding: a cell with a quasi-static solution (``solved``) is :data:`NEAR_FOLD` when its speed lies within
    ``margin`` x the speed of one of its row's :func:`branch_ends` (towards the end from the solved side: a cell at
    Omega is near the end at Omega_e when |Omega - Omega_e| <= margin Omega_e), else :data:`VALID`; a cell without
    one is :data:`NO_SOLUTION` (the map takes nu = 0, eta = 1 there). Locked: a cell with a locked solution
    (``locked_found``) is :data:`VALID`; one with a sliding solution but no locked one is :data:`FILLED`
    (:func:`locked_filled` interpolates its friction ratio); one with neither is :data:`NO_SOLUTION` (ratio 1)."""
    speeds = np.asarray(speeds, float)
    solved = np.asarray(solved, bool)
    branch = np.asarray(branch)
    locked_found = np.asarray(locked_found, bool)
    codes = np.zeros((2,) + solved.shape, np.int64)
    reasons = np.empty((2,) + solved.shape, dtype=object)
    reasons[0] = "quasi-static solution"
    reasons[1] = "locked quasi-static solution"
    for k in range(solved.shape[0]):
        ends = np.asarray(branch_ends(speeds, solved[k], branch[k]))
        if not len(ends):
            continue
        distance = np.abs(speeds[:, None] - ends[None, :])              # (speeds, ends)
        near = solved[k] & np.any(distance <= margin * ends[None, :], axis=1)
        codes[0, k, near] = NEAR_FOLD
        for i in np.flatnonzero(near):
            end = float(ends[np.argmin(distance[i])])
            reasons[0, k, i] = (f"within {margin:.0%} of the branch end at {end:.1f} rad/s in this force row "
                                f"(fold, kink or end of the solutions)")
    codes[0][~solved] = NO_SOLUTION
    reasons[0][~solved] = "no quasi-static solution: the map's convention nu = 0, eta = 1"
    filled = solved & ~locked_found
    codes[1][filled] = FILLED
    reasons[1][filled] = "no locked solution found: the friction ratio interpolated (locked_filled)"
    neither = ~solved & ~locked_found
    codes[1][neither] = NO_SOLUTION
    reasons[1][neither] = "no sliding or locked solution: friction ratio 1 (locked_filled)"
    return codes, reasons.astype(str)


def _bridge(speeds, values, ok, default=0.0):
    """Values with invalid cells replaced by linear interpolation between the nearest valid cells."""
    if np.all(ok):
        return values.astype(float)
    if not np.any(ok):
        return np.full(len(values), default, float)
    return np.interp(speeds, speeds[ok], values[ok])


def locked_filled(speeds, ratio, valid) -> np.ndarray:
    """One map row of the locked friction ratio f / (mu W) with every cell given a value: the cells where a locked
    solution was found keep it (floored at 0); a cell without a sliding solution (``valid`` False) takes 1, the
    map's convention there (all of the rotor's frictional power becomes heat, eta = 1); the other cells (a sliding
    solution but no locked one found) are interpolated linearly in speed between those cells and 0 at rest, held
    beyond the last of them."""
    ratio = np.asarray(ratio, float)
    found = np.isfinite(ratio)
    anchor_speed = np.concatenate([[0.0], speeds[found | ~valid]])
    anchor_value = np.concatenate([[0.0], np.where(found, np.maximum(np.nan_to_num(ratio), 0.0), 1.0)[found | ~valid]])
    return np.where(found, np.maximum(np.nan_to_num(ratio), 0.0),
                    np.where(valid, np.interp(speeds, anchor_speed, anchor_value), 1.0))


def heat_split(solution: QuasiStaticSolution) -> tuple[float, float]:
    """(inner race, balls) fractions of the heat inside the bearing of a converged solution (module docstring):
    inner race 1/2 heat_inner; balls 1/2 (heat_inner + heat_outer) + heat_element + heat_transition; outer race
    1/2 heat_outer. (NaN, NaN) when no heat is made. Each part is floored at 0 (traction x slip is never negative
    on a solution; the floor only guards the fractions' range)."""
    inner = max(solution.heat_inner_w, 0.0)
    outer = max(solution.heat_outer_w, 0.0)
    balls = max(solution.heat_element_w, 0.0) + max(solution.heat_transition_w, 0.0)
    total = inner + outer + balls
    if not (total > 0.0 and math.isfinite(total)):
        return math.nan, math.nan
    return 0.5 * inner / total, (0.5 * (inner + outer) + balls) / total


def _cell(solution: QuasiStaticSolution, params: BearingParameters):
    if not solution.converged:
        return math.nan, math.nan, math.nan, math.nan, math.nan, math.nan
    return (solution.normalized_acceleration, solution.heat_rate_w / solution.input_power_w,
            solution.separator_force_n if params.has_separator else float(np.max(solution.element_force_n)),
            float(solution.balls_sliding)) + heat_split(solution)


def _locked_cell(solution: QuasiStaticSolution):
    """(friction N, heat W, inner race and balls fractions of the heat) of a converged locked solution."""
    return (solution.rotor_friction_n, solution.heat_rate_w) + heat_split(solution)


def _locked_solver(params, options):
    """The solver of the locked solves: at most :data:`.continuation.LOCKED_MAX_ITERATIONS` Newton iterations."""
    return QuasiStaticSolver(params, options=dataclasses.replace(options, max_iterations=LOCKED_MAX_ITERATIONS))


def _locked_row(args):
    """Worker: the locked solutions of one map row (:func:`.continuation.locked_row`, from ``guesses``): (per-cell
    arrays friction N, heat W, inner race fraction, balls fraction, NaN where no solution; {index: state
    vector})."""
    params, speeds, force, options, guesses = args
    found = locked_row(_locked_solver(params, options), speeds, force, guesses)
    out = np.full((4, len(speeds)), np.nan)
    for i, sol in found.items():
        out[:, i] = _locked_cell(sol)
    return out, {i: sol.state_vector for i, sol in found.items()}


def _solve_row(args):
    """Worker: one map row by continuation in speed (:func:`.continuation.map_row`): ({index: solution},
    {index: branch})."""
    params, speeds, force, options = args
    return map_row(QuasiStaticSolver(params, options=options), speeds, force)


def _row_arrays(params, n, chosen, branch):
    nu = np.full(n, np.nan)
    eta = np.full(n, np.nan)
    sep = np.full(n, np.nan)
    sliding = np.full(n, np.nan)
    f_inner = np.full(n, np.nan)
    f_balls = np.full(n, np.nan)
    br = np.zeros(n, int)
    for i, sol in chosen.items():
        nu[i], eta[i], sep[i], sliding[i], f_inner[i], f_balls[i] = _cell(sol, params)
        br[i] = branch[i]
    return nu, eta, sep, sliding, br, f_inner, f_balls


def model_source_digest() -> str:
    """SHA-256 of the model's source files: a map cached by other model code is never reused."""
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in ("quasi_static.py", "closures.py", "solution.py", "continuation.py", "traction.py",
                 "load_distribution.py", "contact.py", "accel_map.py", "parameters.py"):
        digest.update((here / name).read_bytes())
    return digest.hexdigest()


def resolved(params: BearingParameters, options: SolverOptions | None = None,
             ring_closure: str | None = None) -> tuple[BearingParameters, SolverOptions]:
    """(params, options) with the ring closure moved into the parameters: ``ring_closure`` (or
    ``options.ring_closure``), when given, replaces ``params.ring_closure``, and the options' closure is None. One
    map, one key, whichever way the closure was given (``ValueError`` naming ``ring_closure`` for an unknown one)."""
    options = resolved_options(options, ring_closure)
    if options.ring_closure is not None:
        if options.ring_closure != params.ring_closure:
            params = params.replace(ring_closure=options.ring_closure)
        options = dataclasses.replace(options, ring_closure=None)
    return params, options


def _cache_path(params: BearingParameters, speeds, forces, directory: Path, options: SolverOptions) -> Path:
    key = hashlib.sha256(json.dumps([params.mechanical_digest(), list(map(float, speeds)), list(map(float, forces)),
                                     MAP_VERSION, model_source_digest(),
                                     options.cache_key()]).encode()).hexdigest()[:24]
    return directory / f"map-{key}.npz"


def resolved_options(options: SolverOptions | None = None, ring_closure: str | None = None) -> SolverOptions:
    """``options`` (default :class:`SolverOptions`) with ``ring_closure``, when given, in place of its closure
    (``ValueError`` naming ``ring_closure`` for an unknown one)."""
    options = options if options is not None else SolverOptions()
    if ring_closure is not None:
        options = dataclasses.replace(options, ring_closure=ring_closure)
    return options


def is_cached(params: BearingParameters, speeds=DEFAULT_SPEEDS_RAD_S, forces=DEFAULT_FORCES_N,
              directory: Path | None = None, ring_closure: str | None = None,
              options: SolverOptions | None = None) -> bool:
    """True when :func:`build_map` with the same arguments would load the map from the disk cache."""
    params, options = resolved(params, options, ring_closure)
    return _cache_path(params, np.asarray(speeds, float), np.asarray(forces, float), directory or cache_dir(),
                       options).is_file()


def build_map(params: BearingParameters, speeds=DEFAULT_SPEEDS_RAD_S, forces=DEFAULT_FORCES_N,
              use_cache: bool = True, workers: int | None = None, directory: Path | None = None,
              ring_closure: str | None = None, options: SolverOptions | None = None) -> AccelerationMap:
    """The acceleration map of ``params`` over ``speeds`` (rad/s) x ``forces`` (N), from cache when present.

    ``options``: the :class:`SolverOptions` of the quasi-static solves (default ``SolverOptions()``: the bearing's
    own ring closure, ``params.ring_closure``); ``ring_closure``, when given, replaces it (:func:`resolved`; the
    map's :attr:`AccelerationMap.params` then carry that closure). The parameters (closure included) and options
    are part of the cache key and are handed to the worker processes."""
    speeds = np.asarray(speeds, float)
    forces = np.asarray(forces, float)
    params, options = resolved(params, options, ring_closure)
    path = _cache_path(params, speeds, forces, directory or cache_dir(), options)
    if use_cache and path.is_file():
        with np.load(path) as data:
            return AccelerationMap(params, speeds, forces, {k: data[k] for k in data.files}, source="cache")
    workers = workers if workers is not None else min(len(forces), os.cpu_count() or 1)
    jobs = [(params, speeds, float(f), options) for f in forces]
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    try:
        solved = list(pool.map(_solve_row, jobs)) if pool else [_solve_row(job) for job in jobs]
        chosen = [dict(row) for row, _ in solved]
        branches = [dict(branch) for _, branch in solved]
        # continuation in force: the cells a row's own continuation in speed missed, from the neighbouring rows
        repair_rows(QuasiStaticSolver(params, options=options), speeds, forces, chosen, branches)
        # the race locked to the rotor, from the sliding solutions at the cells a spin-up can lock at
        reachable = [reachable_cells(c) for c in chosen]
        locked_jobs = [(params, speeds, float(f), options, {i: locked_guess(c[i]) for i in cells})
                       for f, c, cells in zip(forces, chosen, reachable)]
        found = list(pool.map(_locked_row, locked_jobs)) if pool else [_locked_row(job) for job in locked_jobs]
    finally:
        if pool:
            pool.shutdown()
    # continuation in force for the locked cells the rows' own marches missed
    locked = [arrays for arrays, _ in found]
    vectors = [dict(row) for _, row in found]
    repair_locked_rows(_locked_solver(params, options), speeds, forces, vectors, reachable)
    for arrays, row in zip(locked, vectors):
        for i, sol in row.items():
            if isinstance(sol, QuasiStaticSolution):
                arrays[:, i] = _locked_cell(sol)
    rows = [_row_arrays(params, len(speeds), c, b) for c, b in zip(chosen, branches)]
    names = ("nu", "eta", "separator_force", "balls_sliding", "branch", "heat_inner_fraction",
             "heat_balls_fraction")
    arrays = {name: np.vstack([row[k] for row in rows]) for k, name in enumerate(names)}
    arrays["valid"] = np.isfinite(arrays["nu"])
    for k, name in enumerate(("locked_friction", "locked_heat", "locked_inner_fraction", "locked_balls_fraction")):
        arrays[name] = np.vstack([row[k] for row in locked])
    arrays["validity"], arrays["validity_reason"] = cell_validity(speeds, arrays["valid"], arrays["branch"],
                                                                  np.isfinite(arrays["locked_friction"]))
    result = AccelerationMap(params, speeds, forces, arrays)
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, **result.arrays())
        os.replace(tmp, path)
    return result
