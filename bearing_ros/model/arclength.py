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
and the continuation goes on along the other piece, the tangent there taken from the other side's Jacobian. (A law
without a ``sliding_margin``, the smooth EHL one, has no kinks to cross.)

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
#: A smooth fold is located to this arc length (scaled unknowns); a step of the search whose tangent turns by more
#: than acos(FOLD_TANGENT_COSINE) has gone over to another piece of the solution set.
FOLD_ARC_TOLERANCE = 1e-4
FOLD_TANGENT_COSINE = 0.9
#: A corrector failure is taken for a kink when a race contact's sliding margin (a friction coefficient,
#: :func:`race_sliding_margins`) is within this of zero.
KINK_MARGIN = 0.05
#: After crossing a kink, the points accepted are held on the far side of it until the contact's margin (friction
#: coefficient) has moved this far from zero (the corrector could otherwise slide back onto the piece it came from).
KINK_CLEARANCE = 1e-3


@dataclass
class Fold:
    """A turning point of a branch in race speed. ``kind``: "smooth" (the tangent's speed component changes sign
    and the turning point is located to FOLD_ARC_TOLERANCE), "corner" (it changes sign but the curve cannot be
    followed to the turning point in short steps: a non-smooth point other than the race traction's cap, such as a
    ball-ball contact opening; ``speed_rad_s`` is then the last point reached), or "kink" (the branch turns at a
    kink of the race traction, ``contact`` its (race row 0 inner / 1 outer, ball))."""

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


def race_sliding_margins(solver: QuasiStaticSolver, state_vector: np.ndarray, speed_rad_s: float,
                         force_n: float) -> np.ndarray:
    """Sliding margins (:meth:`.traction.DryTraction.sliding_margin`, a friction coefficient: > 0 on the Coulomb cap,
    < 0 in creep) of the race contacts of the clearance-closure state ``state_vector`` at (Omega, W), shape (2, N):
    row 0 the inner race, row 1 the outer race."""
    margin = getattr(solver.traction, "sliding_margin", None)
    if margin is None:
        raise ValueError(f"traction_model {solver.params.traction_model!r}: a smooth law has no sliding margin")
    q = solver.closure.fields(state_vector, speed_rad_s, solver.inner_loads(force_n),
                              solver.scales(speed_rad_s, force_n))
    return margin(q["slip"], q["rolling"])


class _Arc:
    """The augmented system of one (solver, force) and its derivatives."""

    def __init__(self, solver: QuasiStaticSolver, force_n: float):
        self.solver = solver
        self.force = float(force_n)
        self.closure = solver.closure
        self.inner_loads = solver.inner_loads(self.force)
        self.has_kinks = hasattr(solver.traction, "sliding_margin")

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
        h = 1e-6                       # in the scaled speed unknown
        up, down = z.copy(), z.copy()
        up[-1] += h
        down[-1] -= h
        return np.column_stack([jx, (self.residual(up) - self.residual(down)) / (2 * h)])

    def margins(self, z) -> np.ndarray:
        x, speed = self.split(z)
        return race_sliding_margins(self.solver, x, speed, self.force)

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

    def bordered_newton(self, z, extra, extra_gradient):
        """Newton on [F(z); extra(z)] = 0 (``extra_gradient(z)`` the gradient of the scalar ``extra``) from ``z``
        with a backtracking line search; (z, residual max-norm, iterations), the norm inf on a singular step."""
        norm = math.inf
        for it in range(CORRECTOR_ITERATIONS):
            r = np.append(self.residual(z), extra(z))
            norm = float(np.abs(r).max())
            if not math.isfinite(norm) or norm < CORRECTOR_TOLERANCE:
                return z, norm, it
            try:
                dz = np.linalg.solve(np.vstack([self.jacobian(z), extra_gradient(z)]), -r)
            except np.linalg.LinAlgError:
                return z, math.inf, it
            step = 1.0
            for _ in range(12):
                trial = z + step * dz
                rt = np.append(self.residual(trial), extra(trial))
                if np.isfinite(rt).all() and np.abs(rt).max() < (1 - 1e-4 * step) * norm:
                    break
                step *= 0.5
            z = trial
        return z, norm, CORRECTOR_ITERATIONS

    def correct(self, predicted, t):
        """The corrector: :meth:`bordered_newton` with Keller's condition t . (z - predicted) = 0."""
        return self.bordered_newton(predicted.copy(), lambda z: t @ (z - predicted), lambda z: t)

    def acceleration(self, z) -> float:
        x, speed = self.split(z)
        return self.solver.race_unknowns(x, self.solver.scales(speed, self.force))[0]

    def locate_fold(self, z, t, ds) -> Fold:
        """The smooth fold between ``z`` and the point ``ds`` further along ``t``: continued from ``z`` in steps of
        ds / 4, the tangent renewed at every point, until its speed component changes sign or a step fails; then
        from the last point before that in steps four times shorter, down to FOLD_ARC_TOLERANCE. A "corner" when
        the shortest steps still fail."""
        point, tangent, step = z, t, ds
        located = True
        while step > FOLD_ARC_TOLERANCE:
            step /= 4
            for _ in range(8):
                ahead = self.tangent_ahead(point + step * tangent, tangent)
                located = ahead is not None
                if ahead is None or not ahead[0]:
                    break
                _, point, tangent = ahead
        return Fold(float(point[-1]) * ARC_SPEED_SCALE_RAD_S, self.acceleration(point),
                    "smooth" if located else "corner")

    def tangent_ahead(self, predicted, t):
        """(whether the tangent's speed component has the sign of ``t``'s, the point, its tangent) at the point
        corrected from ``predicted``; None if the corrector or the tangent fails or the tangent has turned away from
        ``t``."""
        point, norm, _ = self.correct(predicted, t)
        if norm >= CORRECTOR_TOLERANCE:
            return None
        try:
            new = self.tangent(point, t)
        except np.linalg.LinAlgError:
            return None
        if new @ t < FOLD_TANGENT_COSINE:
            return None                 # the corrector went over to another piece of the solution set
        return new[-1] * t[-1] > 0, point, new

    def cross_kink(self, z):
        """At a corrector failure near a kink: (kink point, tangent into the far piece, contact, side: +1 the creep
        side, -1 the cap side) for the race contact nearest its kink from ``z``, or None."""
        if not self.has_kinks:
            return None
        margins = self.margins(z)
        contact = np.unravel_index(int(np.argmin(np.abs(margins))), margins.shape)
        if abs(margins[contact]) > KINK_MARGIN:
            return None
        side = -1.0 if margins[contact] > 0 else 1.0       # the far piece: the cap if in creep, creep if capped
        kink, norm, _ = self.bordered_newton(z.copy(), lambda y: self.margins(y)[contact],
                                             lambda y: self.margin_gradient(y, contact))
        if norm >= CORRECTOR_TOLERANCE:
            return None
        try:
            g = self.margin_gradient(kink, contact)
            if not g @ g > 0:
                return None
            beyond = kink + side * 1e-7 * g / (g @ g)
            far = np.linalg.svd(self.jacobian(beyond))[2][-1]
        except np.linalg.LinAlgError:
            return None
        far = far if side * (g @ far) > 0 else -far
        return kink, far, tuple(int(i) for i in contact), side


def arclength_branch(solver: QuasiStaticSolver, start: QuasiStaticSolution, direction: int,
                     speed_range_rad_s: tuple[float, float], max_points: int = 400) -> Branch:
    """The quasi-static branch through ``start`` (a converged solution of ``solver``, sliding race) followed from
    its speed upwards (``direction`` +1) or downwards (-1) by pseudo-arclength continuation, through smooth folds
    and through kinks of the dry race traction. It ends with the first point outside ``speed_range_rad_s`` (rad/s;
    that point is the last one returned), when the continuation finds no next point, or at ``max_points`` points.
    ValueError naming the argument for a closure other than the clearance one or a bad argument."""
    if solver.closure.name != "clearance":
        raise ValueError(f"ring_closure {solver.closure.label!r}: arclength_branch continues the clearance closure "
                         "only (allowed: 'clearance', full complement)")
    if isinstance(direction, bool) or direction not in (1, -1):
        raise ValueError(f"direction {direction!r}: allowed +1 (speed upwards) or -1 (downwards)")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 2:
        raise ValueError(f"max_points {max_points!r}: allowed an integer >= 2")
    for name, bad in (("converged", not start.converged), ("locked", start.locked),
                      ("ring_closure", start.ring_closure != "clearance"),
                      ("state_vector", start.state_vector is None)):
        if bad:
            raise ValueError(f"start: {name}={getattr(start, name)!r}; allowed: a converged sliding solution of the "
                             "clearance closure with its state_vector")
    low, high = (float(v) for v in speed_range_rad_s)
    if not low < start.race_speed_rad_s < high:
        raise ValueError(f"speed_range_rad_s {speed_range_rad_s!r}: must contain the start's speed "
                         f"{start.race_speed_rad_s:g} rad/s")
    arc = _Arc(solver, start.contact_force_n)
    z = np.append(start.state_vector, start.race_speed_rad_s / ARC_SPEED_SCALE_RAD_S)
    along = np.zeros(len(z))
    along[-1] = float(direction)
    branch = Branch(solutions=[start])
    try:
        t = arc.tangent(z, along)
    except np.linalg.LinAlgError:
        branch.end = f"no tangent at the start ({start.race_speed_rad_s:.2f} rad/s: a singular point)"
        return branch
    ds = FIRST_STEP
    hold = None                     # (contact, side) while the points must stay beyond a crossed kink
    just_crossed = False            # a kink crossed and no point accepted since
    while len(branch.solutions) < max_points:
        candidate, norm, iterations = arc.correct(z + ds * t, t)
        solution = None
        if norm < CORRECTOR_TOLERANCE and (hold is None or hold[1] * arc.margins(candidate)[hold[0]] > 0):
            x, speed = arc.split(candidate)
            solution = solver.solve(speed, arc.force, guess=x, fresh_starts=False)
        if solution is None or not solution.converged:
            ds /= 2
            if ds >= MIN_STEP:
                continue
            here = f"{z[-1] * ARC_SPEED_SCALE_RAD_S:.2f} rad/s"
            if just_crossed:
                # no point accepted since the kink was crossed: crossing it again would give the same start
                branch.end = f"no point beyond the kink at {here}"
                break
            crossing = arc.cross_kink(z)
            if crossing is None:
                branch.end = f"no next point after {here} (corrector failed)"
                break
            kink, far, contact, side = crossing
            kink_speed = float(kink[-1]) * ARC_SPEED_SCALE_RAD_S
            branch.kinks_crossed.append((kink_speed, contact))
            if far[-1] * t[-1] < 0:
                branch.folds.append(Fold(kink_speed, arc.acceleration(kink), "kink", contact))
            z, t, ds, hold, just_crossed = kink, far, MIN_STEP * 10, (contact, side), True
            continue
        just_crossed = False
        if hold is not None and abs(arc.margins(candidate)[hold[0]]) > KINK_CLEARANCE:
            hold = None
        try:
            new_t = arc.tangent(candidate, t)
        except np.linalg.LinAlgError:
            branch.solutions.append(solution)
            branch.end = f"no tangent at {solution.race_speed_rad_s:.2f} rad/s (a singular point)"
            break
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
