"""The ring closures of the quasi-static solver: one strategy class per way of closing the ring of balls.

The solver (:class:`.quasi_static.QuasiStaticSolver`) owns the physics shared by every closure (kinematics, race
tractions, the Newton iteration, the regularisation homotopy); a closure supplies what differs between them, behind
one interface (:class:`RingClosure`), the way ``scipy.integrate.solve_ivp`` picks an ``OdeSolver`` subclass from its
``METHODS`` table and calls its ``_step_impl``:

- :class:`SeparatorClosure` (bearings with a separator, C and D): H_j is the pocket force on ball j (either sign),
  closed by the separator's equation of motion (paper eq. 4: I_c w_c_dot = -(R + r) sum H_j - r sum F_j);
- :class:`RigidRing` (``"rigid"``, the paper's closure): a full complement with one cage speed and one open ball-ball
  contact, min_j H_j = 0 (the ring closure of the paper's description), a complementarity condition treated by an
  active set;
- :class:`ClearanceRing` (``"clearance"``, the default of the presets): the ring's real circumferential clearance,
  per-ball orbit speeds of the steady pattern and Hertz ball-ball contacts (:func:`.contact.ball_ball_stiffness`).

:data:`RING_CLOSURES` maps the full-complement closure names of :class:`.quasi_static.SolverOptions` to their
classes.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .contact import ball_ball_stiffness
from .solution import QuasiStaticSolution, cyclic_coloring, gross_sliding, slip_ratio

#: Clearance homotopy for cold starts of the clearance closure: fractions of the ring's clearance solved in turn
#: from the rigid-ring solution.
CLEARANCE_STEPS = (0.02, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


class RingClosure:
    """Interface of a ring closure; the default implementation is that of the closures whose unknowns x[N:2N] are
    the ball-ball (or pocket) forces H_j over mu W, evaluated by the solver's kernel
    (:meth:`.QuasiStaticSolver.kernel`).

    A closure instance belongs to one solver (``self.solver``). Methods (scaled state ``x``, race speed ``speed``,
    inner loads ``P_I``, scales ``sc``, open contact index ``open_contact``; see the solver):

    - :meth:`residual`, :meth:`evaluate` (residual and the evaluation the Jacobian is built from),
      :meth:`jacobian_at`, :meth:`jacobian`, :meth:`jacobian_fd`, :meth:`newton_jacobian`;
    - :attr:`band` and :meth:`band_index` (layout of the banded linear solve);
    - :meth:`rescale_elements` (start vector from a neighbouring solution) and :meth:`solve` (one solve at (Omega, W)).
    """

    #: Name in :data:`RING_CLOSURES` (and in :class:`.quasi_static.SolverOptions`).
    name = ""
    #: :attr:`.QuasiStaticSolution.ring_closure` of the solutions it returns.
    label = ""
    #: (lower, upper) bandwidth of the interior block of the Jacobian (see :meth:`.QuasiStaticSolver.solve_linear`).
    band = (3, 2)

    def __init__(self, solver):
        self.solver = solver

    # --- residual and Jacobian ------------------------------------------------------------------------------
    def residual(self, x, speed, P_I, sc, open_contact):
        s = self.solver
        k = s.kernel(x, speed, P_I, sc)
        return s.residual_from(k, s.traction_of(k), speed, sc, open_contact)

    def evaluate(self, x, speed, P_I, sc, open_contact):
        """(scaled residual, evaluation state): the state lets :meth:`jacobian_at` build J without re-evaluating."""
        s = self.solver
        k = s.kernel(x, speed, P_I, sc)
        return s.residual_from(k, s.traction_of(k), speed, sc, open_contact), k

    def jacobian_at(self, state, speed, sc, open_contact):
        s = self.solver
        mu, d_slip, d_rolling = s.traction.derivatives(state[12], state[13])
        return s.jacobian_from(state, mu, d_slip, d_rolling, speed, sc, open_contact)

    def jacobian(self, x, speed, P_I, sc, open_contact):
        return self.jacobian_at(self.solver.kernel(x, speed, P_I, sc), speed, sc, open_contact)

    def jacobian_fd(self, x, speed, force, P_I, sc, open_contact, base=None):
        return self.solver.kernel_jacobian_fd(x, speed, force, P_I, sc, open_contact, base)

    def newton_jacobian(self, state, x, res, speed, force, P_I, sc, open_contact):
        """The Jacobian Newton uses at ``x``: analytic, or the colored finite differences when the solver's
        ``analytic_jacobian`` is False."""
        s = self.solver
        if s.analytic_jacobian:
            return self.jacobian_at(state, speed, sc, open_contact)
        return s.jacobian_fd(x, speed, force, P_I, sc, open_contact, base=res)

    def band_index(self):
        """Flat indices of the per-ball entries of J (the layout the banded solve must hold)."""
        return self.solver.jacobian_tables()[3]

    # --- solve ----------------------------------------------------------------------------------------------
    def rescale_elements(self, solution: QuasiStaticSolution, sc) -> np.ndarray:
        """x[N:2N] of a start vector from a neighbouring solution."""
        return solution.element_force_n / sc["f"]

    def accepts(self, guess: QuasiStaticSolution) -> bool:
        """True when ``guess`` (a converged solution) can start Newton in this closure's unknowns."""
        return guess.ring_closure != "clearance"

    def solve_from(self, x, speed, force, P_I, sc, open_contact):
        """Newton from ``x``; (x, residual max-norm, iterations, open contact)."""
        raise NotImplementedError

    def valid(self, x, sc) -> bool:
        """True when the converged state ``x`` satisfies the closure's inequalities."""
        return True

    def solve(self, speed, force, guess, P_I, sc, locked, fresh_starts, inner_loads_n) -> QuasiStaticSolution:
        """Eqs. 1-9 at (speed, force): from ``guess`` and (``fresh_starts``) the solver's initial guesses, then (cold
        starts only) through the regularisation homotopy. Unconverged, with the reason, when nothing converged."""
        s = self.solver
        starts = []
        if isinstance(guess, QuasiStaticSolution) and guess.converged and guess.state_vector is not None \
                and self.accepts(guess):
            starts.append((s.rescale(guess, sc), guess.open_contact))
        elif isinstance(guess, np.ndarray):
            starts.append((guess.copy(), -1))
        if fresh_starts or not starts:
            starts += [(g, -1) for g in s.initial_guesses(speed, force, P_I, sc)]
        best = None
        total_iterations = 0
        for x0, open_contact in starts:
            x, norm, its, open_contact = self.solve_from(x0, speed, force, P_I, sc, open_contact)
            total_iterations += its
            if norm < s.tolerance and self.valid(x, sc):
                return s.package(x, speed, force, P_I, sc, open_contact, norm, total_iterations)
            if best is None or norm < best:
                best = norm
        if fresh_starts and s.homotopy_factors and not isinstance(guess, QuasiStaticSolution):
            for x0 in s.initial_guesses(speed, force, P_I, sc)[:2]:
                found = s.homotopy(x0, speed, force, inner_loads_n, locked)
                if found is not None:
                    found.iterations += total_iterations
                    return found
        return QuasiStaticSolution(
            race_speed_rad_s=speed, contact_force_n=force, converged=False, iterations=total_iterations,
            residual_norm=best if best is not None else math.nan,
            reason="no quasi-static solution: Newton from every start ended with scaled residual "
                   f"{best:.2e} > {s.tolerance:.0e} or with a negative ball-ball force")


class SeparatorClosure(RingClosure):
    """Separator (C, D): the pocket forces H_j (either sign) and the separator's equation (eq. 4) close the ring."""

    name = "separator"
    label = ""

    def solve_from(self, x, speed, force, P_I, sc, open_contact):
        x, norm, its = self.solver.newton(x, speed, force, P_I, sc, 0)
        return x, norm, its, -1


class RigidRing(RingClosure):
    """Full complement, rigid ring: one cage speed, H_j >= 0 with min_j H_j = 0 at the open contact (active set)."""

    name = "rigid"
    label = "rigid"

    def solve_from(self, x, speed, force, P_I, sc, open_contact):
        """Newton, then move the open contact to the most negative H and repeat."""
        s = self.solver
        n = s.n
        total = 0
        if open_contact < 0:
            open_contact = int(np.argmin(x[n:2 * n])) if np.any(x[n:2 * n] != 0) else n // 2
        tried = set()
        for _ in range(n):
            tried.add(open_contact)
            H = x[n:2 * n].copy()
            x = x.copy()
            x[n:2 * n] = H - H[open_contact]       # shift the ring constant so the open contact starts at zero
            x, norm, its = s.newton(x, speed, force, P_I, sc, open_contact)
            total += its
            if norm >= s.tolerance:
                return x, norm, total, open_contact
            H = x[n:2 * n]
            worst = int(np.argmin(H))
            if H[worst] >= -1e-9:
                return x, norm, total, open_contact
            if worst in tried:
                return x, math.inf, total, open_contact
            open_contact = worst
        return x, math.inf, total, open_contact

    def valid(self, x, sc) -> bool:
        n = self.solver.n
        return bool(np.min(x[n:2 * n]) >= -1e-9)


class ClearanceRing(RingClosure):
    """Full complement with the ring's clearance: per-ball gaps gamma_j are the unknowns x[N:2N], Hertz ball-ball
    forces, per-ball orbit speeds; the gaps add up to the ring's clearance (see the comment below)."""

    name = "clearance"
    label = "clearance"
    band = (3, 3)

    def __init__(self, solver):
        super().__init__(solver)
        n, r, Rp = solver.n, solver.r, solver.Rp
        self.beta0 = 2 * math.asin(r / Rp)                   # centre angle of two touching balls
        self.ring_gap = 2 * math.pi - n * self.beta0          # total circumferential clearance, rad
        if not self.ring_gap > 0:
            raise ValueError(f"{n} balls of radius {r} m do not fit on the pitch circle")
        self.k_bb = ball_ball_stiffness(solver.params)
        self.gap_scale = 1e-6 / Rp                            # scaled gap unknowns: 1 um at the pitch circle
        self.gap_groups = cyclic_coloring(n, 2)               # ball j's rows touch unknowns of balls j-1..j+1
        self.ring_gap_fraction = 1.0                          # < 1 only inside the cold-start homotopy
        self.rigid_solver = None

    # --- the interface ----------------------------------------------------------------------------------------
    def residual(self, x, speed, P_I, sc, open_contact):
        return self.gap_residual(x, speed, P_I, sc)

    def evaluate(self, x, speed, P_I, sc, open_contact):
        res, q = self.gap_residual(x, speed, P_I, sc, with_fields=True)
        return res, (x, P_I, q)

    def jacobian_at(self, state, speed, sc, open_contact):
        if self.solver.analytic_jacobian:
            return self.jacobian_from(state[2], speed, sc)
        return self.fd_jacobian(state[0], speed, state[1], sc)

    def jacobian(self, x, speed, P_I, sc, open_contact):
        return self.jacobian_from(self.fields(x, speed, P_I, sc), speed, sc)

    def jacobian_fd(self, x, speed, force, P_I, sc, open_contact, base=None):
        return self.fd_jacobian(x, speed, P_I, sc)

    def newton_jacobian(self, state, x, res, speed, force, P_I, sc, open_contact):
        return self.jacobian_at(state, speed, sc, open_contact)   # (FD when the solver's Jacobian is not analytic)

    def rescale_elements(self, solution, sc):
        return solution.contact_gap_rad / self.gap_scale

    def accepts(self, guess):
        return guess.ring_closure == "clearance"

    # --- full complement with the ring's clearance ("clearance" closure) ----------------------------------------
    # State x: [w_j / w_roll (N), gamma_j / gap_scale (N), Omega_dot / a_max (or drive / (mu W) when locked),
    # w_p / (kappa Omega)]. gamma_j = beta_j - beta0 is the gap (> 0) or, negative, the compression of contact j
    # (between ball j and ball j + 1) as the angle between their centres beyond beta0 = 2 asin(r / Rp); the gaps add
    # up to the ring's clearance 2 pi - N beta0 (0.41 mm at the pitch circle for A and B). Steady pattern relative
    # to the load: one ball pass later, ball j is where ball j + 1 is now, so its orbit speed over the pass is
    # o_j = w_p beta_j / alpha (w_p, the pattern speed, is the mean orbit speed), and the pair (j, j + 1) reaches the
    # state of contact j + 1: its Hertz force over the pass is taken at that end, H_j = K_bb delta(gamma_(j+1))^1.5
    # (a contact that opens during the pass pushes no more). Orbit accelerations follow the pattern like the spins
    # (eq. 7): o_j_dot = Omega_dot o_j / Omega + w_p (o_j - o_(j-1)) / alpha. Balls the tractions pin near the
    # rolling orbit speed then run ahead of the braked chain and open gaps; in the rigid closure they are pressed
    # into it and rub at the ball-ball contacts.
    def fields(self, x, speed, P_I, sc):
        """Contact quantities (dict of per-ball arrays and globals) of the scaled clearance-closure state ``x``."""
        s = self.solver
        n, r, Rp, R = s.n, s.r, s.Rp, s.R
        w = x[:n] * sc["w_roll"]
        gam = x[n:2 * n] * self.gap_scale
        acc, drive = s.race_unknowns(x, sc)
        wp = float(x[2 * n + 1]) * sc["wc"]
        beta = gam + self.beta0
        half = 0.5 * beta
        ch, sh = np.cos(half), np.sin(half)
        delta = sh * (-2 * Rp)
        delta += 2 * r
        H = np.maximum(delta, 0.0)
        H *= np.sqrt(H)
        H *= self.k_bb
        H = H[s.ahead]
        o = beta * (wp / s.alpha)
        o_next = o[s.ahead]
        v = r * (w + w[s.ahead]) + Rp * sh * (o + o_next)
        F = H * s.friction.coefficient(v)
        b = s.behind
        sH, cF, cH, sF = sh * H, ch * F, ch * H, sh * F
        radial = (sH + cF)[b] + (sH - cF)
        tang = (cH - sF)[b] - (cH + sF)
        P_O_raw = P_I + (s.mb * Rp) * (o * o) + radial
        P_O = np.maximum(P_O_raw, 0.0)
        slip = np.empty((2, n))
        rw, Rpo = r * w, Rp * o
        np.subtract(speed * R - Rpo, rw, out=slip[0])
        np.subtract(rw, Rpo, out=slip[1])
        rolling = np.empty((2, n))
        rwo = rw + r * o
        np.add((speed - o) * R, rwo, out=rolling[0])
        np.add((R + 2 * r) * o, rwo, out=rolling[1])
        rolling *= 0.5
        mu = s.traction.coefficient(slip, rolling)
        T_I, T_O = P_I * mu[0], P_O * mu[1]
        w_dot = acc * w / speed + wp * (w - w[b]) / s.alpha
        o_dot = acc * o / speed + wp * (o - o[b]) / s.alpha
        return dict(w=w, gam=gam, acc=acc, drive=drive, wp=wp, ch=ch, sh=sh, beta=beta, delta=delta, H=H, o=o,
                    o_next=o_next, v_el=v, F=F, tang=tang, P_O=P_O, P_O_raw=P_O_raw,
                    slip=slip, rolling=rolling, dv_I=slip[0], dv_O=slip[1], u_I=rolling[0], u_O=rolling[1], T_I=T_I,
                    T_O=T_O, P_I=P_I, w_dot=w_dot, o_dot=o_dot)

    def gap_residual(self, x, speed, P_I, sc, with_traction=False, with_fields=False):
        """Scaled residual [spin (eq. 1), orbit (eq. 2), race (eq. 5), sum of the gaps = the ring's clearance]."""
        s = self.solver
        n = s.n
        q = self.fields(x, speed, P_I, sc)
        inv_f = 1.0 / sc["f"]
        r = s.r
        F = q["F"]
        res = np.empty(2 * n + 2)
        res[:n] = (s.Ib / r * q["w_dot"] - (q["T_I"] - q["T_O"]) + (F[s.behind] + F)) * inv_f
        res[n:2 * n] = (s.mb * s.Rp * q["o_dot"] - (q["T_I"] + q["T_O"] + q["tang"])) * inv_f
        res[2 * n] = (s.II * q["acc"] - s.Rb * q["drive"] + s.R * float(np.sum(q["T_I"]))) / (s.R * sc["f"])
        res[2 * n + 1] = (float(np.sum(q["gam"])) - self.ring_gap_fraction * self.ring_gap) / self.gap_scale / n
        if with_fields:
            return res, q
        return (res, q["T_I"]) if with_traction else res

    def fd_jacobian(self, x, speed, P_I, sc):
        """Colored forward-difference Jacobian of :meth:`gap_residual` (ball j's rows depend on the unknowns of
        balls j-1..j+1 and on the two globals)."""
        s = self.solver
        n = s.n
        m = 2 * n + 2
        r0, T0 = self.gap_residual(x, speed, P_I, sc, with_traction=True)
        J = np.zeros((m, m))
        h = 1e-7
        race_scale = 1.0 / (h * sc["f"])        # race row: R sum T_I / (R f); T_I of ball k depends on ball k only
        for block in (0, 1):
            for group in self.gap_groups:
                xp = x.copy()
                xp[block * n + group] += h
                rp, Tp = self.gap_residual(xp, speed, P_I, sc, with_traction=True)
                d = (rp - r0) / h
                for shift in (-1, 0, 1):
                    rows = (group + shift) % n
                    J[rows, block * n + group] = d[rows]
                    J[n + rows, block * n + group] = d[n + rows]
                J[2 * n, block * n + group] = (Tp[group] - T0[group]) * race_scale
        J[2 * n + 1, n:2 * n] = 1.0 / n
        for col in (2 * n, 2 * n + 1):
            xp = x.copy()
            xp[col] += h
            J[:, col] = (self.gap_residual(xp, speed, P_I, sc) - r0) / h
        return J

    def band_index(self):
        """Flat indices of J for :meth:`jacobian_from`: for ball j, the spin (row j) and orbit (row N + j) rows
        against the columns w_(j-1), w_j, w_(j+1), gamma_(j-1), gamma_j, gamma_(j+1), x[2N], x[2N+1]; then the race
        row against w_j and gamma_j."""
        s = self.solver
        tables = getattr(s, "_gap_table_cache", None)
        if tables is None:
            n = s.n
            m = 2 * n + 2
            j = np.arange(n)
            cols = [(j - 1) % n, j, (j + 1) % n, n + (j - 1) % n, n + j, n + (j + 1) % n,
                    np.full(n, 2 * n), np.full(n, 2 * n + 1)]
            index = [row * m + c for row in (j, n + j) for c in cols]
            index += [2 * n * m + j, 2 * n * m + n + j]
            index = np.concatenate(index)
            if len(np.unique(index)) != index.size:
                raise ValueError("ball count too small for the banded Jacobian layout")
            tables = s._gap_table_cache = index
        return tables

    def jacobian_from(self, q, speed, sc):
        """Analytic Jacobian of :meth:`gap_residual` from one :meth:`fields` evaluation.

        Ball j's rows depend on its own unknowns, on those of the contacts j - 1 (balls j - 1, j) and j (balls j,
        j + 1) and on the two globals. At the kinks of the laws the derivative of the branch active at the point
        (as in :meth:`.QuasiStaticSolver.jacobian_from`); ``max(delta, 0)^1.5`` and its slope are continuous at
        delta = 0.

        A contact's quantities are differentiated in its five unknowns (w_c, w_(c+1), gamma_c, gamma_(c+1), w_p);
        ball j collects those of its rear contact j - 1 and front contact j into its seven columns (w_(j-1), w_j,
        w_(j+1), gamma_(j-1), gamma_j, gamma_(j+1), w_p).
        """
        s = self.solver
        n = s.n
        m = 2 * n + 2
        r, Rp, R, alpha = s.r, s.Rp, s.R, s.alpha
        b = s.behind
        w, o, wp, acc = q["w"], q["o"], q["wp"], q["acc"]
        ch, sh, beta, H, F = q["ch"], q["sh"], q["beta"], q["H"], q["F"]
        locked = sc["locked"]
        og = wp / alpha                                                               # d o_j / d gamma_j
        op = beta / alpha                                                             # d o_j / d w_p
        # contact j (balls j, j + 1): H_j = K delta(gamma_(j+1))^1.5, v_j, F_j = H_j f(v_j)
        hp = (-1.5 * self.k_bb * Rp) * np.sqrt(np.maximum(q["delta"], 0.0)) * ch     # d Hraw_j / d gamma_j
        Hg1 = hp[s.ahead]                                                          # d H_j / d gamma_(j+1)
        fc, fcp = s.friction.derivatives(q["v_el"])
        Rsh = Rp * sh
        dF = np.empty((5, n))
        dF[0] = r
        dF[1] = r
        np.multiply(0.5 * Rp * ch, o + q["o_next"], out=dF[2])
        dF[2] += Rsh * og
        dF[3] = Rsh * og
        np.multiply(Rsh, op + op[s.ahead], out=dF[4])
        dF *= H * fcp
        dF[3] += fc * Hg1
        # ball j: radial (P_O) and tangential force of its contacts, rear (index b) and front parts
        half_h, half_f = 0.5 * H, 0.5 * F
        rad_f = -ch * dF
        rad_f[2] += half_h * ch + half_f * sh
        rad_f[3] += sh * Hg1
        tan_f = -sh * dF
        tan_f[2] += half_h * sh - half_f * ch
        tan_f[3] -= ch * Hg1
        rear = np.empty((3, 5, n))             # radial, tangential, friction sum of ball j from contact j - 1
        dF_b = dF[:, b]
        np.multiply(ch[b], dF_b, out=rear[0])
        rear[0, 2] += (half_h * ch - half_f * sh)[b]
        rear[0, 3] += (sh * Hg1)[b]
        np.multiply(-sh[b], dF_b, out=rear[1])
        rear[1, 2] -= (half_h * sh + half_f * ch)[b]
        rear[1, 3] += (ch * Hg1)[b]
        rear[2] = dF_b
        # race tractions: own ball's w_j and o_j, and T_O through P_O (active branch of max(P_O, 0))
        mu, d_slip, d_rolling = s.traction.derivatives(q["slip"], q["rolling"])
        load = np.stack((q["P_I"], q["P_O"]))
        Tw = load * (s.slip_sign_r() * d_slip + (0.5 * r) * d_rolling)
        To = load * (s.rolling_wc() * d_rolling - Rp * d_slip)
        amu = mu[1] * (q["P_O_raw"] > 0.0)
        # (spin, orbit) x 7 columns; spin = Ib/r w_dot - T_I + T_O + F_(j-1) + F_j, orbit = m Rp o_dot - T_I - T_O -
        # tang, with T_O = local + amu d radial
        D = np.zeros((2, 7, n))
        back = (0, 1, 3, 4, 6)
        front = (1, 2, 4, 5, 6)
        D[0, back] = rear[2] + amu * rear[0]
        D[0, front] += dF + amu * rad_f
        D[1, back] = -(rear[1] + amu * rear[0])
        D[1, front] -= tan_f + amu * rad_f
        ib_r, mr = s.Ib / r, s.mb * Rp
        a_s = acc / speed
        wpa = wp / alpha
        to_local = To[1] + amu * (2 * s.mb * Rp) * o                               # d T_O / d o_j
        # spin
        D[0, 0] -= ib_r * wpa
        D[0, 1] += (ib_r * (a_s + wpa)) - Tw[0] + Tw[1]
        D[0, 4] += (to_local - To[0]) * og
        D[0, 6] += ib_r * (w - w[b]) / alpha + (to_local - To[0]) * op
        # orbit
        D[1, 1] -= Tw[0] + Tw[1]
        D[1, 3] -= mr * wpa * og
        D[1, 4] += mr * (a_s + wpa) * og - (To[0] + to_local) * og
        D[1, 6] += mr * (a_s * op + (o - o[b]) / alpha + wpa * (op - op[b])) - (To[0] + to_local) * op
        inv_f = 1.0 / sc["f"]
        sw, sg, spc = sc["w_roll"] * inv_f, self.gap_scale * inv_f, sc["wc"] * inv_f
        D[:, :3] *= sw
        D[:, 3:6] *= sg
        D[:, 6] *= spc
        V = np.empty((18, n))
        V[0:6] = D[0, :6]
        V[7] = D[0, 6]
        V[8:14] = D[1, :6]
        V[15] = D[1, 6]
        if locked:
            V[6] = 0.0
            V[14] = 0.0
        else:
            sa = sc["a_max"] * inv_f / speed
            np.multiply(w, ib_r * sa, out=V[6])
            np.multiply(o, mr * sa, out=V[14])
        np.multiply(Tw[0], sw, out=V[16])
        np.multiply(To[0], og * sg, out=V[17])
        J = np.zeros(m * m)
        J[self.band_index()] = V.ravel()
        J = J.reshape(m, m)
        J[2 * n, 2 * n] = -s.Rb / R if locked else s.II / (R * sc["f"]) * sc["a_max"]
        J[2 * n, 2 * n + 1] = float(np.dot(To[0], op)) * spc
        J[2 * n + 1, n:2 * n] = 1.0 / n
        return J

    def from_rigid(self, solution: QuasiStaticSolution, sc, fraction: float) -> np.ndarray:
        """Clearance-closure start from a rigid-ring solution: its spins, Hertz compressions from its forces and the
        given fraction of the clearance (the rest stays closed) at its open contact."""
        s = self.solver
        n = s.n
        x = np.empty(2 * n + 2)
        x[:n] = solution.ball_spin_rad_s / sc["w_roll"]
        H = np.maximum(solution.element_force_n, 0.0)
        delta = (H / self.k_bb) ** (2.0 / 3.0)
        gam = 2 * np.arcsin((2 * s.r - delta) / (2 * s.Rp)) - self.beta0
        gam = gam[s.behind]                  # H_j is taken at the end of the pass: compression of contact j + 1
        k = (solution.open_contact if solution.open_contact >= 0 else int(np.argmin(H)))
        k = (k + 1) % n
        gam[k] += fraction * self.ring_gap - float(np.sum(gam))
        x[n:2 * n] = gam / self.gap_scale
        x[2 * n] = (solution.rotor_friction_n / sc["f"]) if sc["locked"] else (
            solution.race_acceleration_rad_s2 / sc["a_max"])
        x[2 * n + 1] = solution.cage_speed_rad_s / sc["wc"]
        return x

    def solve(self, speed, force, guess, P_I, sc, locked, fresh_starts, inner_loads_n):
        s = self.solver
        total = 0
        best = math.inf
        start = None
        if isinstance(guess, QuasiStaticSolution) and guess.converged and guess.state_vector is not None \
                and guess.ring_closure == "clearance":
            start = s.rescale(guess, sc)
        elif isinstance(guess, np.ndarray):
            start = guess.copy()
        if start is not None:
            x, norm, its = s.newton(start, speed, force, P_I, sc, -1)
            total += its
            if norm < s.tolerance:
                return self.package(x, speed, force, P_I, sc, norm, total)
            best = norm
            if not fresh_starts:
                return self.failed(speed, force, total, best)
        # cold start: the rigid ring's solution, then the clearance opened in steps
        if self.rigid_solver is None:
            self.rigid_solver = type(s)(s.params, load_table=s.load_table,
                                        options=dataclasses.replace(s.options, ring_closure="rigid"))
            self.rigid_solver.homotopy_factors = s.homotopy_factors
            self.rigid_solver.analytic_jacobian = s.analytic_jacobian
        rigid = self.rigid_solver.solve(speed, force, inner_loads_n=inner_loads_n, locked=locked)
        total += rigid.iterations
        if not rigid.converged:
            return self.failed(speed, force, total, min(best, rigid.residual_norm))
        x, norm, its = self.open_clearance(s, self.from_rigid(rigid, sc, CLEARANCE_STEPS[0]), speed, force,
                                           P_I, sc)
        total += its
        if norm < s.tolerance:
            return self.package(x, speed, force, P_I, sc, norm, total)
        if s.homotopy_factors:
            # stiff dry creep: open the clearance with the regularisation widened, then narrow it back
            smooth = s.smoothed(self.smoothing)
            x, norm, its = self.open_clearance(smooth, self.from_rigid(rigid, sc, CLEARANCE_STEPS[0]), speed,
                                               force, P_I, sc)
            total += its
            if norm < smooth.tolerance:
                found = s.homotopy(x, speed, force, inner_loads_n, locked, start=self.smoothing)
                if found is not None:
                    found.iterations += total
                    return found
        return self.failed(speed, force, total, min(best, norm))

    #: Regularisation factor (see :meth:`.QuasiStaticSolver.smoothed`) under which a cold start that fails opens
    #: the clearance.
    smoothing = 10.0

    @staticmethod
    def open_clearance(solver, x, speed, force, P_I, sc):
        """Newton along CLEARANCE_STEPS (fractions of the ring's clearance) with ``solver``; (x, norm, iterations)."""
        total = 0
        norm = math.inf
        try:
            for fraction in CLEARANCE_STEPS:
                solver.closure.ring_gap_fraction = fraction
                x, norm, its = solver.newton(x, speed, force, P_I, sc, -1)
                total += its
                if norm >= solver.tolerance:
                    break
        finally:
            solver.closure.ring_gap_fraction = 1.0
        return x, norm, total

    def failed(self, speed, force, iterations, best):
        s = self.solver
        return QuasiStaticSolution(
            race_speed_rad_s=speed, contact_force_n=force, converged=False, iterations=iterations,
            residual_norm=best, ring_closure=s.ring_closure if not s.sep else "",
            reason="no quasi-static solution: Newton from every start ended with scaled residual "
                   f"{best:.2e} > {s.tolerance:.0e} or with a negative ball-ball force")

    def package(self, x, speed, force, P_I, sc, norm, iterations) -> QuasiStaticSolution:
        s = self.solver
        last = s.last_evaluation
        if last is not None and last[0] is x and last[1][1] is P_I:
            q = last[1][2]      # the fields of Newton's last (converged) evaluation
        else:
            q = self.fields(x, speed, P_I, sc)
        s.last_evaluation = None
        p = s.params
        w, o = q["w"], q["o"]
        heat_inner = float(np.sum(q["T_I"] * q["dv_I"]))
        heat_outer = float(np.sum(q["T_O"] * q["dv_O"]))
        heat_el = float(np.sum(q["F"] * q["v_el"]))
        input_power = q["drive"] * s.Rb * speed
        kinetic = (s.II * speed * q["acc"] + (s.Ib * float(w @ w) + s.mb * s.Rp ** 2 * float(o @ o))
                   * q["acc"] / speed)
        # the pattern's backward differences take 1/2 I w_p/alpha sum (jump)^2 out of the spins and orbits (spin-ups,
        # stops and the balls' catching up with the chain, too abrupt for the ball spacing), and the contact forces,
        # taken at the end of each pass, do sum_j H_j cos(beta_j/2) Rp (o_j - o_(j+1)) on the ring: both booked as heat
        jw = w - w[s.behind]
        jo = o - o[s.behind]
        transition = 0.5 * q["wp"] / s.alpha * (s.Ib * float(jw @ jw) + s.mb * s.Rp ** 2 * float(jo @ jo))
        transition += s.Rp * float(np.sum(q["H"] * q["ch"] * (o - q["o_next"])))
        ratio_inner = slip_ratio(q["dv_I"], q["u_I"], p.minimum_rolling_speed_m_s)
        ratio_outer = slip_ratio(q["dv_O"], q["u_O"], p.minimum_rolling_speed_m_s)
        sliding = gross_sliding(ratio_inner, P_I, ratio_outer, q["P_O"])
        gaps = q["gam"]
        solution = QuasiStaticSolution(
            race_speed_rad_s=speed, contact_force_n=force, converged=True, reason="converged",
            race_acceleration_rad_s2=q["acc"], normalized_acceleration=q["acc"] / p.max_acceleration(force),
            cage_speed_rad_s=q["wp"], theta_rad=s.theta.copy(), ball_spin_rad_s=w,
            element_force_n=q["H"], inner_load_n=P_I.copy(), outer_load_n=q["P_O"], inner_traction_n=q["T_I"],
            outer_traction_n=q["T_O"], element_friction_n=q["F"], inner_slip_m_s=q["dv_I"],
            outer_slip_m_s=q["dv_O"], element_sliding_m_s=q["v_el"], inner_slip_ratio=ratio_inner,
            outer_slip_ratio=ratio_outer, ball_sliding=sliding, heat_inner_w=heat_inner,
            heat_outer_w=heat_outer, heat_element_w=heat_el, heat_transition_w=transition,
            input_power_w=input_power, kinetic_power_w=kinetic, separator_force_n=0.0, rotor_friction_n=q["drive"],
            locked=sc["locked"], residual_norm=norm, iterations=iterations,
            open_contact=int(np.argmax(gaps[s.ahead])), state_vector=x.copy(), ring_closure="clearance",
            contact_gap_rad=gaps.copy(), orbit_speed_rad_s=o.copy())
        solution._rolling_spin = sc["w_roll"]
        return solution


#: Full-complement ring closures by name (:attr:`.quasi_static.SolverOptions.ring_closure`).
RING_CLOSURES = {"clearance": ClearanceRing, "rigid": RigidRing}


def closure_class(has_separator: bool, ring_closure: str) -> type[RingClosure]:
    """The closure of a bearing: :class:`SeparatorClosure` with a separator, else ``RING_CLOSURES[ring_closure]``."""
    if has_separator:
        return SeparatorClosure
    return RING_CLOSURES[ring_closure]
