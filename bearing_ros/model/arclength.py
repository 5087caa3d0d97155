"""Pseudo-arclength continuation of a quasi-static solution branch (paper eqs. 1-9) in race speed, through its folds.

:func:`.continuation.speed_continuation` marches a branch with the race speed as the parameter, so it stops where
the branch turns back in speed (a fold) and cannot tell a fold from the end of every solution. Here the speed is
one more unknown, z = (x, Omega / ARC_SPEED_SCALE_RAD_S), and each step solves

    F(x, Omega) = 0,    t . (z - z_0 - ds t) = 0

(Keller's pseudo-arclength condition, t the unit tangent at z_0: the null vector of [dF/dx  dF/dOmega]), so a
smooth fold is passed like any other point and shows as a change of sign of the tangent's speed component.

The dry race traction is piecewise smooth (creep capped by Coulomb friction, :class:`.traction.DryTraction`), so a
branch can also end at a kink: a race contact reaches the cap, and on the far side of it the branch goes on in
another direction, in speed possibly backwards (a nonsmooth fold). When the corrector fails at a kink, the kink
point is solved for (F = 0 and the contact's sliding margin = 0, :meth:`.traction.DryTraction.sliding_margin`),
and the continuation goes on along the other piece, the tangent there taken from the other side's Jacobian.

Every point returned is polished and packaged by the solver's own Newton (:meth:`.QuasiStaticSolver.solve` from
the point, its tolerance and checks), so a branch holds only solutions a solve accepts. The clearance ring
closure only (the default for full-complement bearings; the rigid closure's active set is discrete).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .quasi_static import QuasiStaticSolution, QuasiStaticSolver

#: Race speed unit of the arc's speed unknown, rad/s (the other unknowns are O(1) to O(100): spins over the rolling
#: spin, gaps in um at the pitch circle).
ARC_SPEED_SCALE_RAD_S = 100.0
#: First, largest and smallest arc-length step (in the scaled unknowns).
FIRST_STEP = 0.05
MAX_STEP = 4.0
MIN_STEP = 1e-5
#: Corrector: max-norm of the augmented residual accepted, and its Newton iterations at most. A step that converged
#: in fewer than GROW_BELOW iterations lets the next one grow by GROWTH.
CORRECTOR_TOLERANCE = 1e-9
CORRECTOR_ITERATIONS = 30
GROW_BELOW = 4
GROWTH = 1.5
#: A smooth fold is located to this arc length (scaled unknowns).
FOLD_ARC_TOLERANCE = 1e-4
#: A corrector failure is taken for a kink when a race contact's sliding margin is within this of zero.
KINK_MARGIN = 0.05
#: After crossing a kink, the points accepted are held on the far side of it until the contact's margin has moved
#: this far from zero (the corrector could otherwise slide back onto the piece it came from).
KINK_CLEARANCE = 1e-3


@dataclass
class Fold:
    """A turning point of a branch in race speed: ``kind`` "smooth" (the tangent's speed component changes sign)
    or "kink" (the branch turns at a kink of the race traction, ``contact`` its (race row 0 inner / 1 outer,
    ball))."""

    speed_rad_s: float
    race_acceleration_rad_s2: float
    kind: str
    contact: tuple | None = None


@dataclass
class Branch:
    """The solutions along a branch, in the order met, its folds and why the continuation ended."""

    solutions: list[QuasiStaticSolution] = field(default_factory=list)
    folds: list[Fold] = field(default_factory=list)
    kinks_crossed: list[tuple] = field(default_factory=list)     # (speed rad/s, contact) of each kink crossed
    end: str = ""

    @property
    def speeds_rad_s(self) -> np.ndarray:
        return np.array([s.race_speed_rad_s for s in self.solutions])

    @property
    def accelerations_rad_s2(self) -> np.ndarray:
        return np.array([s.race_acceleration_rad_s2 for s in self.solutions])


class _Arc:
    """The augmented system of one (solver, force) and its derivatives."""

    def __init__(self, solver: QuasiStaticSolver, force_n: float):
        self.solver = solver
        self.force = float(force_n)
        self.closure = solver.closure
        self.inner_loads = solver.inner_loads(self.force)
        self.margin_of = getattr(solver.traction, "sliding_margin", None)

    def split(self, z):
        return z[:-1], float(z[-1]) * ARC_SPEED_SCALE_RAD_S

    def residual(self, z):
        x, speed = self.split(z)
        return self.closure.residual(x, speed, self.inner_loads, self.solver.scales(speed, self.force), -1)

    def jacobian(self, z):
        """[dF/dx  dF/d(Omega / ARC_SPEED_SCALE)]: the closure's analytic Jacobian and a central difference in
        speed (the scales change with the speed)."""
        x, speed = self.split(z)
        jx = self.closure.jacobian(x, speed, self.inner_loads, self.solver.scales(speed, self.force), -1)
        h = 1e-6 * ARC_SPEED_SCALE_RAD_S
        up, down = z.copy(), z.copy()
        up[-1] += h / ARC_SPEED_SCALE_RAD_S
        down[-1] -= h / ARC_SPEED_SCALE_RAD_S
        return np.column_stack([jx, (self.residual(up) - self.residual(down)) / (2 * h) * ARC_SPEED_SCALE_RAD_S])

    def margins(self, z) -> np.ndarray:
        """Sliding margins of the race contacts, (2, N) (inner, outer): > 0 on the Coulomb cap."""
        x, speed = self.split(z)
        q = self.closure.fields(x, speed, self.inner_loads, self.solver.scales(speed, self.force))
        return self.margin_of(q["slip"], q["rolling"])

    def margin_gradient(self, z, contact):
        h = 1e-8
        base = self.margins(z)[contact]
        return np.array([(self.margins(z + h * e)[contact] - base) / h for e in np.eye(len(z))])

    def tangent(self, z, previous):
        """Unit tangent at ``z`` oriented along ``previous`` (bordered solve [J; previous] t = e_last)."""
        rhs = np.zeros(len(z))
        rhs[-1] = 1.0
        t = np.linalg.solve(np.vstack([self.jacobian(z), previous]), rhs)
        return t / np.linalg.norm(t)

    def correct(self, predicted, t):
        """Newton on [F; t . (z - predicted)] = 0 with a backtracking line search; (z, residual norm, iterations)."""
        z = predicted.copy()
        norm = math.inf
        for it in range(CORRECTOR_ITERATIONS):
            r = np.append(self.residual(z), t @ (z - predicted))
            norm = float(np.abs(r).max())
            if not math.isfinite(norm):
                return z, norm, it
            if norm < CORRECTOR_TOLERANCE:
                return z, norm, it
            try:
                dz = np.linalg.solve(np.vstack([self.jacobian(z), t]), -r)
            except np.linalg.LinAlgError:
                return z, math.inf, it
            step = 1.0
            for _ in range(12):
                trial = z + step * dz
                rt = np.append(self.residual(trial), t @ (trial - predicted))
                if np.isfinite(rt).all() and np.abs(rt).max() < (1 - 1e-4 * step) * norm:
                    break
                step *= 0.5
            z = trial
        return z, norm, CORRECTOR_ITERATIONS

    def acceleration(self, z) -> float:
        x, speed = self.split(z)
        return float(x[-2]) * self.solver.scales(speed, self.force)["a_max"]

    def locate_fold(self, z, t, ds) -> Fold:
        """The smooth fold between ``z`` and the point ``ds`` further along ``t``, by bisection in arc length on
        the sign of the tangent's speed component (to FOLD_ARC_TOLERANCE)."""
        low, high = 0.0, ds
        found = z
        while high - low > FOLD_ARC_TOLERANCE:
            middle = 0.5 * (low + high)
            point, norm, _ = self.correct(z + middle * t, t)
            if norm >= CORRECTOR_TOLERANCE:
                break
            if self.tangent(point, t)[-1] * t[-1] > 0:
                low, found = middle, point
            else:
                high = middle
        return Fold(float(found[-1]) * ARC_SPEED_SCALE_RAD_S, self.acceleration(found), "smooth")

    def cross_kink(self, z, t):
        """At a corrector failure near a kink: (kink point, tangent into the far piece, contact, side) or None."""
        if self.margin_of is None:
            return None
        margins = self.margins(z)
        contact = np.unravel_index(int(np.argmin(np.abs(margins))), margins.shape)
        if abs(margins[contact]) > KINK_MARGIN:
            return None
        side = -1.0 if margins[contact] > 0 else 1.0       # the far piece: the cap if in creep, creep if capped
        kink = z.copy()
        for _ in range(CORRECTOR_ITERATIONS):
            r = np.append(self.residual(kink), self.margins(kink)[contact])
            if np.abs(r).max() < CORRECTOR_TOLERANCE:
                break
            kink = kink - np.linalg.solve(np.vstack([self.jacobian(kink), self.margin_gradient(kink, contact)]), r)
        else:
            return None
        g = self.margin_gradient(kink, contact)
        beyond = kink + side * 1e-7 * g / (g @ g)
        far = np.linalg.svd(self.jacobian(beyond))[2][-1]
        far = far if side * (g @ far) > 0 else -far
        return kink, far, tuple(int(i) for i in contact), side


def arclength_branch(solver: QuasiStaticSolver, start: QuasiStaticSolution, direction: int,
                     speed_range_rad_s: tuple[float, float], max_points: int = 400) -> Branch:
    """The quasi-static branch through ``start`` (a converged solution of ``solver``, sliding race) followed from
    its speed upwards (``direction`` +1) or downwards (-1) by pseudo-arclength continuation, through smooth folds
    and through kinks of the dry race traction, until the speed leaves ``speed_range_rad_s`` (rad/s), the
    continuation finds no next point, or ``max_points`` points are on the branch."""
    if solver.closure.name != "clearance":
        raise ValueError(f"ring_closure {solver.closure.label!r}: arclength_branch continues the clearance closure "
                         "only (allowed: 'clearance', full complement)")
    if direction not in (1, -1):
        raise ValueError(f"direction {direction!r}: allowed +1 (speed upwards) or -1 (downwards)")
    if not (start.converged and start.state_vector is not None and not start.locked
            and start.ring_closure == "clearance"):
        raise ValueError("start: a converged sliding solution of the clearance closure is needed")
    low, high = (float(v) for v in speed_range_rad_s)
    if not low < start.race_speed_rad_s < high:
        raise ValueError(f"speed_range_rad_s {speed_range_rad_s!r}: must contain the start's speed "
                         f"{start.race_speed_rad_s:g} rad/s")
    arc = _Arc(solver, start.contact_force_n)
    z = np.append(start.state_vector, start.race_speed_rad_s / ARC_SPEED_SCALE_RAD_S)
    along = np.zeros(len(z))
    along[-1] = float(direction)
    t = arc.tangent(z, along)
    branch = Branch(solutions=[start])
    ds = FIRST_STEP
    hold = None                     # (contact, side) while the points must stay beyond a crossed kink
    while len(branch.solutions) < max_points:
        candidate, norm, iterations = arc.correct(z + ds * t, t)
        solution = None
        if norm < CORRECTOR_TOLERANCE:
            if hold is not None and hold[1] * arc.margins(candidate)[hold[0]] <= 0:
                norm = math.inf
            else:
                x, speed = arc.split(candidate)
                solution = solver.solve(speed, arc.force, guess=x, fresh_starts=False)
        if solution is None or not solution.converged:
            ds /= 2
            if ds >= MIN_STEP:
                continue
            crossing = arc.cross_kink(z, t)
            if crossing is None:
                branch.end = f"no next point after {z[-1] * ARC_SPEED_SCALE_RAD_S:.2f} rad/s (corrector failed)"
                break
            kink, far, contact, side = crossing
            kink_speed = float(kink[-1]) * ARC_SPEED_SCALE_RAD_S
            branch.kinks_crossed.append((kink_speed, contact))
            if far[-1] * t[-1] < 0:
                branch.folds.append(Fold(kink_speed, arc.acceleration(kink), "kink", contact))
            z, t, ds, hold = kink, far, MIN_STEP * 10, (contact, side)
            continue
        if hold is not None and abs(arc.margins(candidate)[hold[0]]) > KINK_CLEARANCE:
            hold = None
        new_t = arc.tangent(candidate, t)
        if new_t[-1] * t[-1] < 0:
            branch.folds.append(arc.locate_fold(z, t, ds))
        z, t = np.append(solution.state_vector, candidate[-1]), new_t
        branch.solutions.append(solution)
        if not low <= solution.race_speed_rad_s <= high:
            branch.end = f"left the speed range at {solution.race_speed_rad_s:.2f} rad/s"
            break
        if iterations < GROW_BELOW:
            ds = min(ds * GROWTH, MAX_STEP)
    else:
        branch.end = f"stopped at max_points = {max_points}"
    return branch
