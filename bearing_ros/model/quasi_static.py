"""Quasi-static solution of the ball equations (paper eqs. 1-9) at a given race speed and rotor force.

Unknowns at (Omega, W): every ball's spin w_bj (rad/s), the ball-ball or ball-pocket forces H_j (N), the
race acceleration Omega_dot (rad/s^2) and the cage (ball-orbit) speed w_c (rad/s). Balls sit at
theta_j = j alpha from the rotor contact and orbit towards increasing theta.

Sign conventions (all tangential quantities positive in the direction of rotation):

- ball spin w_b > 0 is the rolling sense; pure rolling on both races gives w_b = Omega R / (2 r),
  w_c = Omega / (2 (1 + s));
- slip at the inner race ``dv_I = Omega R - (R + r) w_c - r w_b`` and at the outer race
  ``dv_O = r w_b - (R + r) w_c`` (race surface minus ball surface, m/s); the race tractions on the ball,
  ``T_I = P_I mu(dv_I, u_I)`` and ``T_O = P_O mu(dv_O, u_O)``, drive each ball towards rolling (eq. 8);
- full complement: H_j >= 0 presses ball j on ball j + 1; their surfaces slide at
  ``v_j = r (w_bj + w_b(j+1)) + 2 sin(alpha/2) (R + r) w_c`` and rub with F_j = H_j f(v_j) (eq. 9);
- separator: H_j is the pocket force on ball j (either sign); the ball slides on its pocket at
  ``v_j = r (w_bj + w_c)`` with F_j = |H_j| f(v_j).

Newton-Euler equations solved (derived for this geometry; the paper's eqs. 2 and 4 lost symbols):

- spin (eq. 1):   I_b w_bj_dot = r (T_I - T_O) - r (F_(j-1) + F_j)              [separator: - r F_j]
- orbit (eq. 2):  m_b (R + r) w_c_dot = T_I + T_O + cos(a/2)(H_(j-1) - H_j) - sin(a/2)(F_(j-1) + F_j)
                                                                                 [separator: + H_j]
- radial (eq. 3): P_O = P_I + m_b (R + r) w_c^2 + sin(a/2)(H_(j-1) + H_j) + cos(a/2)(F_(j-1) - F_j)
                                                                                 [separator: + sgn(H_j) F_j]
- separator (eq. 4): I_c w_c_dot = -(R + r) sum H_j - r sum F_j;  full complement: min_j H_j = 0 (the ring's
  gap is open at one contact), a complementarity condition treated by an active set
- race (eq. 5):   I_I Omega_dot = (R - d) mu W - R sum T_I
- loads (eq. 6):  P_I = g(theta_j) W from :mod:`.load_distribution`
- pattern (eq. 7): w_bj_dot = Omega_dot w_bj / Omega + w_c (w_bj - w_b(j-1)) / alpha, and likewise the steady
  pattern scales the cage: w_c_dot = Omega_dot w_c / Omega.

With these, power in = d/dt(kinetic energy) + sum of (traction x slip) holds exactly on every solution:
:attr:`QuasiStaticSolution.energy_residual_w` reports the difference.

Numerics: Newton on the scaled residual with an analytic Jacobian (:meth:`QuasiStaticSolver.jacobian`; cyclic
banded in the balls plus the two global columns and rows), built from the same single evaluation as the
residual. At the kinks of the laws (Coulomb caps, the rolling-speed floor, ``max(P_O, 0)``, ``|H|``) it is the
derivative of the branch active at the point. :meth:`QuasiStaticSolver.jacobian_fd` is the colored
finite-difference reference (``analytic_jacobian = False`` makes Newton use it).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgbsv as _dgbsv, dgesv as _dgesv

from . import load_distribution
from .closures import CLEARANCE_STEPS, RING_CLOSURES, RingClosure, closure_class  # noqa: F401 (re-exported)
from .parameters import BearingParameters
from .solution import (GROSS_SLIP_RATIO, NoSolution, QuasiStaticSolution, cyclic_coloring,  # noqa: F401 (re-exported)
                       gross_sliding, slip_ratio)
from .traction import element_friction, race_traction

#: Smallest race speed the solver accepts, rad/s (eq. 7 divides by Omega).
MINIMUM_SPEED_RAD_S = 1.0


@dataclass(frozen=True)
class SolverOptions:
    """Choices of the quasi-static solver that change its results; frozen, and part of the acceleration map's cache
    key (:func:`.accel_map.build_map`).

    ``ring_closure``: None (default) takes the bearing's own closure, :attr:`.BearingParameters.ring_closure`
    (``"clearance"`` for the presets: the ring's real circumferential clearance, per-ball orbit speeds, Hertz
    ball-ball contacts, :class:`.closures.ClearanceRing`); a key of :data:`.closures.RING_CLOSURES` (``"clearance"``
    or ``"rigid"``: one cage speed, one open contact, the ring closure min H = 0 of the paper) overrides it. Bearings
    with a separator ignore it (:class:`.closures.SeparatorClosure`).
    ``tolerance``: on the max-norm of the scaled residual (forces over mu W, torques over r mu W);
    ``max_iterations``: Newton iterations per start; ``analytic_jacobian`` False: Newton uses the colored
    finite-difference Jacobian (:meth:`QuasiStaticSolver.jacobian_fd`) instead of the analytic one.
    """

    ring_closure: str | None = None
    tolerance: float = 1e-10
    max_iterations: int = 60
    analytic_jacobian: bool = True

    def __post_init__(self):
        if self.ring_closure is not None and self.ring_closure not in RING_CLOSURES:
            raise ValueError(f"ring_closure = {self.ring_closure!r}: allowed {', '.join(RING_CLOSURES)}")

    def cache_key(self) -> list:
        """JSON-serialisable values of every field (for cache keys)."""
        return [[f.name, getattr(self, f.name)] for f in dataclasses.fields(self)]


class QuasiStaticSolver:
    """Newton solver for eqs. 1-9 with an active set for the full-complement ring closure.

    ``solve(speed, force)`` returns a :class:`QuasiStaticSolution`; ``converged`` is False (with the reason)
    when no solution satisfying every equation and ``H >= 0`` was found: an unconverged iterate is never
    returned as a result.
    """

    #: Default tolerance on the scaled residual (:attr:`SolverOptions.tolerance`; an instance reads its options).
    tolerance = SolverOptions.tolerance

    def __init__(self, params: BearingParameters, load_table=None, ring_closure: str | None = None,
                 options: SolverOptions | None = None):
        """``options`` (default :class:`SolverOptions`); ``ring_closure``, when given, replaces its ring closure.
        The closure used is ``options.ring_closure`` when set, else the bearing's ``params.ring_closure``;
        :attr:`params` holds it (a copy of ``params`` with that closure). ``tolerance``, ``max_iterations`` and
        ``analytic_jacobian`` are copied from the options into instance attributes (tests tune them on an
        instance)."""
        options = options if options is not None else SolverOptions()
        if ring_closure is not None:
            options = dataclasses.replace(options, ring_closure=ring_closure)
        if options.ring_closure is not None and options.ring_closure != params.ring_closure:
            params = params.replace(ring_closure=options.ring_closure)
        self.options = options
        self.ring_closure = params.ring_closure
        self.tolerance = options.tolerance
        self.max_iterations = options.max_iterations
        self.analytic_jacobian = options.analytic_jacobian
        self.params = p = params
        if load_table is None:
            load_table = load_distribution.load_table(params)
        self.load_table = load_table
        self.n = n = p.ball_count
        self.alpha = p.ball_spacing_rad
        self.theta = self.alpha * np.arange(n)
        self.R = p.inner_race_radius_m
        self.r = p.ball_radius_m
        self.Rp = p.pitch_radius_m
        self.Rb = p.bore_radius_m
        self.Ib = p.ball_inertia_kg_m2
        self.mb = p.ball_mass_kg
        self.Ic = p.separator_inertia_kg_m2
        self.II = p.inner_race_inertia_kg_m2
        self.mu = p.rotor_race_friction
        self.kappa = p.rolling_cage_ratio
        self.sep = p.has_separator
        self.cos_h = math.cos(self.alpha / 2)
        self.sin_h = math.sin(self.alpha / 2)
        self.chord_speed_factor = 2 * self.sin_h * self.Rp  # (m) sliding from the orbit at a ball-ball contact
        self.traction = race_traction(p)
        self.friction = element_friction(p)
        reach_w = 1 if self.sep else 2   # rows touched by a ball's spin: j-1..j+1 (full) or j..j+1 (separator)
        self.omega_groups = cyclic_coloring(n, reach_w)
        self.force_groups = cyclic_coloring(n, 1)
        self.behind = np.roll(np.arange(n), 1)   # index of ball j - 1 (cyclic)
        self.ahead = np.roll(np.arange(n), -1)   # index of ball j + 1 (cyclic)
        self.last_evaluation = None     # (x, state) of Newton's last converged evaluation (see ``newton``)
        #: The ring closure strategy (:mod:`.closures`).
        self.closure: RingClosure = closure_class(self.sep, self.ring_closure)(self)
        self.clearance = self.closure.name == "clearance"

    # ---------------------------------------------------------------------------------------------------
    def inner_loads(self, force_n: float) -> np.ndarray:
        return self.load_table.ball_loads(force_n)

    def scales(self, speed, force, locked=False):
        """Scales of the state vector's unknowns at (Omega, W): rolling spin, mu W, the largest acceleration, the
        rolling cage speed (and whether the race is locked to the rotor)."""
        p = self.params
        force_scale = max(self.mu * force, 1e-6)
        return dict(w_roll=speed * self.R / (2 * self.r), f=force_scale,
                    a_max=max(p.max_acceleration(force), 1e-9), wc=self.kappa * speed, locked=locked)

    # --- residual and Jacobian ---------------------------------------------------------------------------
    def race_unknowns(self, x, sc) -> tuple[float, float]:
        """(race acceleration Omega_dot, rad/s^2; rotor friction drive mu W, N) from the unknown x[2N]: Omega_dot
        while the race slides on the rotor, the drive when it is locked to the rotor (Omega_dot = 0)."""
        v = float(x[2 * self.n])
        if sc["locked"]:
            return 0.0, v * sc["f"]
        return v * sc["a_max"], sc["f"]

    def kernel(self, x, speed, P_I, sc):
        """One evaluation of the contact quantities for scaled state ``x`` (the physics of eqs. 1-9).

        Returns a tuple of arrays and floats used by :meth:`_physics`, :meth:`_residual_from` and
        :meth:`_jacobian_from`. The ball-race contacts are stacked as (2, N) arrays: row 0 the inner race,
        row 1 the outer race.
        """
        n = self.n
        r, Rp = self.r, self.Rp
        w = x[:n] * sc["w_roll"]
        H = x[n:2 * n] * sc["f"]
        acc, drive = self.race_unknowns(x, sc)
        wc = float(x[2 * n + 1]) * sc["wc"]
        rw = r * w
        r_wwc = r * (w + wc)
        if self.sep:
            v_el = r_wwc
            f = self.friction.coefficient(v_el)
            F = np.abs(H) * f
            H_back = F_back = None
            radial_extra = H * f          # == sign(H) |H| f exactly
        else:
            v_el = r * (w + w[self.ahead]) + self.chord_speed_factor * wc
            f = self.friction.coefficient(v_el)
            F = H * f
            F_back = F[self.behind]
            H_back = H[self.behind]
            radial_extra = self.sin_h * (H_back + H) + self.cos_h * (F_back - F)
        P_O_raw = (P_I + self.mb * Rp * wc ** 2) + radial_extra
        slip = np.empty((2, n))
        np.subtract(speed * self.R - Rp * wc, rw, out=slip[0])         # dv_I
        np.subtract(rw, Rp * wc, out=slip[1])                          # dv_O
        rolling = np.empty((2, n))
        np.add((speed - wc) * self.R, r_wwc, out=rolling[0])           # 2 u_I
        np.add((self.R + 2 * r) * wc, r_wwc, out=rolling[1])           # 2 u_O
        rolling *= 0.5
        load = np.empty((2, n))
        load[0] = P_I
        np.maximum(P_O_raw, 0.0, out=load[1])
        w_back = w[self.behind]
        return (w, H, acc, drive, wc, v_el, f, F, F_back, H_back, P_O_raw, load, slip, rolling, w_back)

    def traction_of(self, k):
        """Race tractions (2, N) from the kernel tuple."""
        mu = self.traction.coefficient(k[12], k[13])
        return k[11] * mu

    def _physics(self, x, speed, force, P_I, sc):
        """All contact quantities for scaled state ``x``; returns a dict of per-ball arrays and globals."""
        k = self.kernel(x, speed, P_I, sc)
        w, H, acc, drive, wc, v_el, f, F, F_back, H_back, P_O_raw, load, slip, rolling, w_back = k
        T = self.traction_of(k)
        w_dot = acc * w / speed + wc * (w - w_back) / self.alpha
        return dict(w=w, H=H, acc=acc, drive=drive, wc=wc, wc_dot=acc * wc / speed, v_el=v_el, F=F, P_O=load[1],
                    dv_I=slip[0], u_I=rolling[0], dv_O=slip[1], u_O=rolling[1], T_I=T[0], T_O=T[1], w_dot=w_dot)

    def residual_from(self, k, T, speed, sc, open_contact):
        """Scaled residual [spin (N), orbit (N), race, closure] from the kernel tuple and the tractions."""
        n = self.n
        w, H, acc, drive, wc, v_el, f, F, F_back, H_back, P_O_raw, load, slip, rolling, w_back = k
        inv_f = 1.0 / sc["f"]
        r = self.r
        T_I, T_O = T[0], T[1]
        res = np.empty(2 * n + 2)
        # Ib w_dot / r = (Ib / r) (acc / speed) w + (Ib / r) (wc / alpha) (w - w_(j-1))
        ib_r = self.Ib / r
        spin = (ib_r * acc / speed) * w + (ib_r * wc / self.alpha) * (w - w_back) - (T_I - T_O)
        wc_dot = acc * wc / speed
        if self.sep:
            spin += F
            np.multiply(spin, inv_f, out=res[:n])
            orbit = (T_I + T_O) + H
        else:
            FF = F_back + F
            spin += FF
            np.multiply(spin, inv_f, out=res[:n])
            orbit = (T_I + T_O) + (self.cos_h * (H_back - H) - self.sin_h * FF)
        np.multiply(orbit, -inv_f, out=res[n:2 * n])
        res[n:2 * n] += self.mb * self.Rp * wc_dot * inv_f
        res[2 * n] = (self.II * acc - self.Rb * drive + self.R * float(np.add.reduce(T_I))) / (self.R * sc["f"])
        if self.sep:
            res[2 * n + 1] = (self.Ic * wc_dot + self.Rp * float(np.add.reduce(H)) + r * float(np.add.reduce(F))) / (
                self.Rp * sc["f"])
        else:
            res[2 * n + 1] = H[open_contact] * inv_f
        return res

    def _local_residuals(self, q, sc):
        """Spin (eq. 1) and orbit (eq. 2) residuals per ball, scaled (from a :meth:`_physics` dict)."""
        r = self.r
        if self.sep:
            spin = self.Ib * q["w_dot"] - r * (q["T_I"] - q["T_O"]) + r * q["F"]
            orbit = self.mb * self.Rp * q["wc_dot"] - (q["T_I"] + q["T_O"] + q["H"])
        else:
            F_back = q["F"][self.behind]
            spin = self.Ib * q["w_dot"] - r * (q["T_I"] - q["T_O"]) + r * (F_back + q["F"])
            orbit = self.mb * self.Rp * q["wc_dot"] - (
                q["T_I"] + q["T_O"] + self.cos_h * (q["H"][self.behind] - q["H"]) - self.sin_h * (F_back + q["F"]))
        return spin / (r * sc["f"]), orbit / sc["f"]

    def _global_residuals(self, q, force, sc, open_contact):
        race = (self.II * q["acc"] - self.Rb * q["drive"] + self.R * np.sum(q["T_I"])) / (self.R * sc["f"])
        if self.sep:
            closure = (self.Ic * q["wc_dot"] + self.Rp * np.sum(q["H"]) + self.r * np.sum(q["F"])) / (self.Rp * sc["f"])
        else:
            closure = q["H"][open_contact] / sc["f"]
        return race, closure

    def residual(self, x, speed, force, P_I, sc, open_contact):
        """Scaled residual of eqs. 1-9 and the ring closure's equation at scaled state ``x``."""
        return self.closure.residual(x, speed, P_I, sc, open_contact)

    def _gap_residual(self, x, speed, P_I, sc, with_traction=False, with_fields=False):
        """The clearance closure's residual (:meth:`.closures.ClearanceRing.gap_residual`)."""
        return self.closure.gap_residual(x, speed, P_I, sc, with_traction=with_traction, with_fields=with_fields)

    def jacobian(self, x, speed, force, P_I, sc, open_contact, base=None):
        """Analytic Jacobian d residual / d x of the scaled residual (``base`` is accepted and ignored).

        At the kinks of the laws (Coulomb caps, the rolling-speed floor, ``max(P_O, 0)``, ``|H|``) it is the
        derivative of the active branch; at ``H_j = 0`` exactly (separator) the right derivative. (Clearance
        closure: :meth:`.closures.ClearanceRing.jacobian_from`, same conventions.)
        """
        return self.closure.jacobian(x, speed, P_I, sc, open_contact)

    # --- analytic Jacobian ---------------------------------------------------------------------------------
    # Ball j's spin and orbit rows depend on balls j-1, j, j+1 (cyclic) and on the two global unknowns; the race
    # row on every spin (and w_c, x[2N]); the separator's closure row on every spin and force. Every per-ball
    # derivative is a linear combination of a few per-ball "features" (arrays over the balls: loads times
    # traction slopes, H f'(v), f, ...) with coefficients that are constants of the bearing times one of the
    # scalars of ``_DYNAMIC``. So V = Coef @ Feat with V[k, j] = J[row_k(j), col_k(j)] (row k of the table), and
    # one scatter J.flat[index] = V.ravel() builds J.
    #
    # Table rows: (row block, column block, column shift, terms); row blocks 0 spin, 1 orbit, 2 race, 3 closure
    # (row j for blocks 0, 1); column blocks 0 spins, 1 forces (column j + shift), 2 x[2N], 3 cage. A term is
    # (feature, constant[, dynamic scalar]). The spin rows are the torque balance divided by r.
    _DYNAMIC = ("acc/speed", "wc/alpha", "1/speed", "wc", "wc/speed")   # "1/speed", "wc/speed": 0 when locked

    def jacobian_tables(self):
        tables = getattr(self, "_jac_tables", None)
        if tables is not None:
            return tables
        r, Rp, ch, sh, cf = self.r, self.Rp, self.cos_h, self.sin_h, self.chord_speed_factor
        ib_r, ia = self.Ib / r, self.Ib / r / self.alpha
        mr = self.mb * Rp
        if self.sep:
            # F = |H| f(v), v = r (w + w_c); radial eq. has H f(v); am = mu_O [P_O > 0]
            features = ("one", "w", "w_back", "dTI_w", "eTO_w", "dTI_c", "eTO_c", "habs_fp", "hfp", "f", "dF_dH",
                        "am", "am_hfp", "am_f")
            rows = (
                (0, 0, -1, [("one", -ib_r, "wc/alpha")]),
                (0, 0, 0, [("one", ib_r, "acc/speed"), ("one", ib_r, "wc/alpha"), ("dTI_w", -1.0), ("am_hfp", r),
                           ("eTO_w", 1.0), ("habs_fp", r)]),
                (0, 1, 0, [("am_f", 1.0), ("dF_dH", 1.0)]),
                (0, 2, 0, [("w", ib_r, "1/speed")]),
                (0, 3, 0, [("w", ia), ("w_back", -ia), ("dTI_c", -1.0), ("am", 2 * mr, "wc"), ("am_hfp", r),
                           ("eTO_c", 1.0), ("habs_fp", r)]),
                (1, 0, 0, [("dTI_w", -1.0), ("am_hfp", -r), ("eTO_w", -1.0)]),
                (1, 1, 0, [("am_f", -1.0), ("one", -1.0)]),
                (1, 2, 0, [("one", mr, "wc/speed")]),
                (1, 3, 0, [("one", mr, "acc/speed"), ("dTI_c", -1.0), ("am", -2 * mr, "wc"), ("am_hfp", -r),
                           ("eTO_c", -1.0)]),
                (2, 0, 0, [("dTI_w", 1.0)]),
                (3, 0, 0, [("habs_fp", r * r)]),
                (3, 1, 0, [("one", Rp), ("dF_dH", r)]),
            )
        else:
            # F_j = H_j f(v_j), v_j = r (w_j + w_(j+1)) + cf w_c; hf = H f'(v) (dF/dw = r hf, dF/dw_c = cf hf)
            features = ("one", "w", "w_back", "dTI_w", "eTO_w", "dTI_c", "eTO_c", "hf", "hf_back", "f", "f_back",
                        "am", "am_hf", "am_hf_back", "am_f", "am_f_back")
            rows = (
                (0, 0, -1, [("one", -ib_r, "wc/alpha"), ("am_hf_back", ch * r), ("hf_back", r)]),
                (0, 0, 0, [("one", ib_r, "acc/speed"), ("one", ib_r, "wc/alpha"), ("dTI_w", -1.0),
                           ("am_hf_back", ch * r), ("am_hf", -ch * r), ("eTO_w", 1.0), ("hf_back", r), ("hf", r)]),
                (0, 0, 1, [("hf", r), ("am_hf", -ch * r)]),
                (0, 1, -1, [("am", sh), ("am_f_back", ch), ("f_back", 1.0)]),
                (0, 1, 0, [("am", sh), ("am_f", -ch), ("f", 1.0)]),
                (0, 2, 0, [("w", ib_r, "1/speed")]),
                (0, 3, 0, [("w", ia), ("w_back", -ia), ("dTI_c", -1.0), ("am", 2 * mr, "wc"),
                           ("am_hf_back", ch * cf), ("am_hf", -ch * cf), ("eTO_c", 1.0), ("hf_back", cf),
                           ("hf", cf)]),
                (1, 0, -1, [("am_hf_back", -ch * r), ("hf_back", sh * r)]),
                (1, 0, 0, [("dTI_w", -1.0), ("am_hf_back", -ch * r), ("am_hf", ch * r), ("eTO_w", -1.0),
                           ("hf_back", sh * r), ("hf", sh * r)]),
                (1, 0, 1, [("am_hf", ch * r), ("hf", sh * r)]),
                (1, 1, -1, [("am", -sh), ("am_f_back", -ch), ("one", -ch), ("f_back", sh)]),
                (1, 1, 0, [("am", -sh), ("am_f", ch), ("one", ch), ("f", sh)]),
                (1, 2, 0, [("one", mr, "wc/speed")]),
                (1, 3, 0, [("one", mr, "acc/speed"), ("dTI_c", -1.0), ("am", -2 * mr, "wc"),
                           ("am_hf_back", -ch * cf), ("am_hf", ch * cf), ("eTO_c", -1.0), ("hf_back", sh * cf),
                           ("hf", sh * cf)]),
                (2, 0, 0, [("dTI_w", 1.0)]),
            )
        n = self.n
        m = 2 * n + 2
        j = np.arange(n)
        K, Q = len(rows), len(features)
        coefficients = np.zeros((1 + len(self._DYNAMIC), K, Q))
        index = np.empty((K, n), dtype=np.intp)
        for kk, (rb, cb, shift, terms) in enumerate(rows):
            row = j + rb * n if rb < 2 else np.full(n, 2 * n + rb - 2)
            col = (j + shift) % n + cb * n if cb < 2 else np.full(n, 2 * n + cb - 2)
            index[kk] = row * m + col
            for term in terms:
                dyn = 0 if len(term) == 2 else 1 + self._DYNAMIC.index(term[2])
                coefficients[dyn, kk, features.index(term[0])] += term[1]
        if len(np.unique(index)) != index.size:    # N >= 3 always: the band entries are distinct
            raise ValueError("ball count too small for the banded Jacobian layout")
        blocks = [(rb, cb) for rb, cb, _, _ in rows]
        tables = self._jac_tables = (K, Q, coefficients, index.ravel(), blocks)
        return tables

    def _scaled_coefficients(self, sc):
        """Table coefficients times (row scale) x (column scale) of the scaled residual and state: (D, K Q)."""
        key = (sc["w_roll"], sc["f"], sc["a_max"], sc["wc"], sc["locked"])
        cache = getattr(self, "_coef_cache", None)
        if cache is not None and cache[0] == key:
            return cache[1]
        K, Q, coefficients, _, blocks = self.jacobian_tables()
        f = sc["f"]
        row_scale = (1.0 / f, 1.0 / f, 1.0 / f, 1.0 / (self.Rp * f))
        col_scale = (sc["w_roll"], f, f if sc["locked"] else sc["a_max"], sc["wc"])
        scales = np.array([row_scale[rb] * col_scale[cb] for rb, cb in blocks])
        scaled = (coefficients * scales[None, :, None]).reshape(len(coefficients), K * Q)
        self._coef_cache = (key, scaled)
        return scaled

    def jacobian_from(self, k, mu, d_slip, d_rolling, speed, sc, open_contact):
        """Analytic Jacobian of the scaled residual from one kernel evaluation (see the module docstring).

        Generalized derivative at kinks: the branch active at the point (``max(P_O, 0)``: the slope where
        P_O > 0; ``|H|`` at H = 0 (separator): the right derivative, as a forward difference sees it).
        """
        n = self.n
        m = 2 * n + 2
        w, H, acc, drive, wc, v_el, f, F, F_back, H_back, P_O_raw, load, slip, rolling, w_back = k
        K, Q, _, index, _ = self.jacobian_tables()
        Rp = self.Rp
        locked = sc["locked"]
        feat = np.empty((Q, n))
        feat[0] = 1.0
        feat[1] = w
        feat[2] = w_back
        # race tractions at fixed normal load: d T / d w_j (rows 3, 4) and d T / d w_c (rows 5, 6), inner/outer
        # d dv_I/dw = -r, d dv_O/dw = r, d u/dw = r/2;  d dv/dw_c = -Rp, d u_I/dw_c = (r - R)/2, d u_O/dw_c = (R + 3r)/2
        if isinstance(d_rolling, float) and d_rolling == 0.0:
            np.multiply(load, self.slip_sign_r() * d_slip, out=feat[3:5])
            np.multiply(load, -Rp * d_slip, out=feat[5:7])
        else:
            np.multiply(load, self.slip_sign_r() * d_slip + (0.5 * self.r) * d_rolling, out=feat[3:5])
            np.multiply(load, self.rolling_wc() * d_rolling - Rp * d_slip, out=feat[5:7])
        _, f_slope = self.friction.derivatives(v_el)
        am = feat[11]
        np.multiply(mu[1], P_O_raw > 0.0, out=am)      # d T_O / d P_O on the active branch of max(P_O, 0)
        if self.sep:
            np.multiply(np.abs(H), f_slope, out=feat[7])
            np.multiply(H, f_slope, out=feat[8])
            feat[9] = f
            feat[10] = np.where(H >= 0.0, f, -f)       # d|H|/dH f: right derivative at H = 0
            np.multiply(feat[8:10], am, out=feat[12:14])
        else:
            np.multiply(H, f_slope, out=feat[7])
            np.take(feat[7], self.behind, out=feat[8], mode="wrap")
            feat[9] = f
            np.take(f, self.behind, out=feat[10], mode="wrap")
            np.multiply(feat[7:11], am, out=feat[12:16])
        normal = 0.0 if locked else 1.0
        dyn = np.array((1.0, acc / speed, wc / self.alpha, normal / speed, wc, normal * wc / speed))
        V = (dyn @ self._scaled_coefficients(sc)).reshape(K, Q) @ feat
        J = np.zeros(m * m)
        J[index] = V.ravel()
        J = J.reshape(m, m)
        f_scale = sc["f"]
        R = self.R
        if locked:
            J[2 * n, 2 * n] = -self.Rb / R
        else:
            J[2 * n, 2 * n] = self.II / (R * f_scale) * sc["a_max"]
        J[2 * n, 2 * n + 1] = float(np.add.reduce(feat[5])) / f_scale * sc["wc"]
        if self.sep:
            J[2 * n + 1, 2 * n + 1] = (self.Ic * acc / speed + self.r ** 2 * float(np.add.reduce(feat[7]))) / (
                Rp * f_scale) * sc["wc"]
            if not locked:
                J[2 * n + 1, 2 * n] = self.Ic * wc / speed / (Rp * f_scale) * sc["a_max"]
        else:
            J[2 * n + 1, n + open_contact] = 1.0
        return J

    def _bordered_tables(self):
        """Index maps of J for :meth:`_solve_linear`: balls 0..N-2 (interleaved w_j, H_j or gamma_j; rows spin_j,
        orbit_j) form a banded block (lower 3, upper 2 diagonals; clearance closure: 3 and 3); ball N-1 and the two
        global unknowns are the border."""
        tables = getattr(self, "_bordered_cache", None)
        if tables is None:
            n = self.n
            m = 2 * n + 2
            kl, ku = self.closure.band
            index = self.closure.band_index()
            interior = np.array([j + t * n for j in range(n - 1) for t in (0, 1)])
            border = np.array([n - 1, 2 * n - 1, 2 * n, 2 * n + 1])
            size = interior.size
            band_src = np.zeros((size, 2 * kl + ku + 1), dtype=np.intp)   # transposed LAPACK band storage
            band_mask = np.zeros((size, 2 * kl + ku + 1))
            for i in range(size):
                for jj in range(max(0, i - kl), min(size, i + ku + 1)):
                    band_src[jj, kl + ku + i - jj] = interior[i] * m + interior[jj]
                    band_mask[jj, kl + ku + i - jj] = 1.0
            # the band must hold every interior entry of the layout (checked once)
            rows, cols = np.divmod(index, m)
            pos = np.full(m, -1)
            pos[interior] = np.arange(size)
            both = (pos[rows] >= 0) & (pos[cols] >= 0)
            offset = pos[rows][both] - pos[cols][both]
            if offset.size and (offset.max() > kl or offset.min() < -ku):
                raise ValueError("Jacobian layout does not fit the band")
            tables = self._bordered_cache = (
                kl, ku, interior, border, band_src, band_mask,
                border[:, None] + interior[None, :] * m,            # B^T: J[interior, border]
                border[:, None] * m + interior[None, :],            # C:   J[border, interior]
                border[:, None] * m + border[None, :])              # D:   J[border, border]
        return tables

    #: From this ball count on, :meth:`_solve_linear` uses the banded solver (measured: dense LU costs ~25 us at
    #: N = 30 and ~45 us at N = 40, the banded one ~25 us at both).
    banded_min_balls = 36

    def _solve_linear(self, J, rhs):
        """Solve J dx = rhs exploiting the cyclic-banded-bordered structure (banded LU + 4x4 Schur complement);
        falls back to dense LU when the banded block is singular or the solution does not satisfy J dx = rhs."""
        if self.n < self.banded_min_balls:
            return np.linalg.solve(J, rhs)
        kl, ku, interior, border, band_src, band_mask, bt_src, c_src, d_src = self._bordered_tables()
        flat = J.reshape(-1)
        band = flat[band_src]
        band *= band_mask
        stacked = np.empty((5, interior.size))
        stacked[:4] = flat[bt_src]
        stacked[4] = rhs[interior]
        _, _, x, info = _dgbsv(kl, ku, band.T, stacked.T, overwrite_ab=1, overwrite_b=1)
        if info == 0:
            Z = x[:, :4]
            C = flat[c_src]
            schur = flat[d_src] - C @ Z
            _, _, y2, info = _dgesv(schur, rhs[border] - C @ x[:, 4], overwrite_a=1, overwrite_b=1)
            if info == 0:
                dx = np.empty(J.shape[0])
                dx[interior] = x[:, 4] - Z @ y2
                dx[border] = y2
                defect = J @ dx
                defect -= rhs
                if float(np.abs(defect).max()) <= 1e-9 * float(np.abs(rhs).max()):
                    return dx
        return np.linalg.solve(J, rhs)

    def slip_sign_r(self):
        """(2, 1): d slip / d w_j for the inner (-r) and outer (+r) contacts."""
        c = getattr(self, "_slip_sign_cache", None)
        if c is None:
            c = self._slip_sign_cache = np.array([[-self.r], [self.r]])
        return c

    def rolling_wc(self):
        """(2, 1): d rolling / d w_c for the inner and outer contacts."""
        c = getattr(self, "_rolling_wc_cache", None)
        if c is None:
            c = self._rolling_wc_cache = np.array([[0.5 * (self.r - self.R)], [0.5 * (self.R + 3 * self.r)]])
        return c

    def jacobian_fd(self, x, speed, force, P_I, sc, open_contact, base=None):
        """Finite-difference Jacobian using the cyclic-banded structure (column groups evaluated together): the
        reference for :meth:`jacobian` (forward differences, step 1e-7 on the scaled state)."""
        return self.closure.jacobian_fd(x, speed, force, P_I, sc, open_contact, base)

    def kernel_jacobian_fd(self, x, speed, force, P_I, sc, open_contact, base=None):
        """:meth:`jacobian_fd` of the rigid-ring and separator closures; its band rows come from the dict-based
        :meth:`_local_residuals`, an independent spelling of the residual."""
        n = self.n
        m = 2 * n + 2
        J = np.zeros((m, m))
        q0 = self._physics(x, speed, force, P_I, sc)
        s0, o0 = self._local_residuals(q0, sc)
        T0 = q0["T_I"]
        H0, F0 = q0["H"], q0["F"]
        h = 1e-7
        reach_rows = (0, 1) if self.sep else (-1, 0, 1)
        for group in self.omega_groups:
            xp = x.copy()
            xp[group] += h
            q = self._physics(xp, speed, force, P_I, sc)
            s, o = self._local_residuals(q, sc)
            ds, do = (s - s0) / h, (o - o0) / h
            for d in reach_rows:
                rows = (group + d) % n
                J[rows, group] = ds[rows]
                J[n + rows, group] = do[rows]
            J[2 * n, group] = self.R * (q["T_I"][group] - T0[group]) / h / (self.R * sc["f"])
            if self.sep:
                J[2 * n + 1, group] = self.r * (q["F"][group] - F0[group]) / h / (self.Rp * sc["f"])
        for group in self.force_groups:
            xp = x.copy()
            xp[n + group] += h
            q = self._physics(xp, speed, force, P_I, sc)
            s, o = self._local_residuals(q, sc)
            ds, do = (s - s0) / h, (o - o0) / h
            for d in (0, 1):
                rows = (group + d) % n
                J[rows, n + group] = ds[rows]
                J[n + rows, n + group] = do[rows]
            J[2 * n, n + group] = self.R * (q["T_I"][group] - T0[group]) / h / (self.R * sc["f"])
            if self.sep:
                J[2 * n + 1, n + group] = (self.Rp * (q["H"][group] - H0[group]) + self.r * (
                    q["F"][group] - F0[group])) / h / (self.Rp * sc["f"])
        if not self.sep:
            J[2 * n + 1, n + open_contact] = 1.0
        r0 = base if base is not None else self.residual(x, speed, force, P_I, sc, open_contact)
        for col in (2 * n, 2 * n + 1):
            xp = x.copy()
            xp[col] += h
            J[:, col] = (self.residual(xp, speed, force, P_I, sc, open_contact) - r0) / h
        return J

    def newton(self, x, speed, force, P_I, sc, open_contact):
        """Damped Newton; returns (x, residual max-norm, iterations)."""
        evaluate = self.closure.evaluate
        res, state = evaluate(x, speed, P_I, sc, open_contact)
        norm = float(np.abs(res).max())
        it = 0
        for it in range(1, self.max_iterations + 1):
            if norm < self.tolerance:
                self.last_evaluation = (x, state)
                return x, norm, it - 1
            J = self.closure.newton_jacobian(state, x, res, speed, force, P_I, sc, open_contact)
            try:
                dx = self._solve_linear(J, -res)
            except np.linalg.LinAlgError:
                dx = np.linalg.lstsq(J, -res, rcond=None)[0]
            if not np.isfinite(dx).all():
                break
            t = 1.0
            merit = float(res @ res)
            accepted = False
            for _ in range(12):
                xt = x + t * dx
                rt, st = evaluate(xt, speed, P_I, sc, open_contact)
                mt = float(rt @ rt)
                if math.isfinite(mt) and mt <= (1 - 1e-4 * t) * merit:
                    accepted = True
                    break
                t *= 0.5
            if not accepted:
                # accept a tiny step anyway to leave a kink; stop if nothing improves
                if not math.isfinite(mt) or mt >= merit:
                    break
            x, res, state = xt, rt, st
            norm = float(np.abs(res).max())
        return x, norm, it

    # ---------------------------------------------------------------------------------------------------
    def initial_guesses(self, speed, force, P_I, sc):
        """Rolling pattern, and the pattern with the unloaded balls at rest (the paper's low-speed branch)."""
        n = self.n
        loaded = P_I > 1e-9 * max(force, 1e-9)
        guesses = []
        for accel in (0.9, 0.5, 0.1):
            x = np.zeros(2 * n + 2)
            x[:n] = 1.0
            x[2 * n] = accel
            x[2 * n + 1] = 1.0
            guesses.append(x)
            y = x.copy()
            y[:n] = np.where(loaded, 1.0, 0.0)
            guesses.append(y)
        return guesses

    def solve(self, speed_rad_s: float, force_n: float, guess: QuasiStaticSolution | np.ndarray | None = None,
              inner_loads_n: np.ndarray | None = None, locked: bool = False,
              fresh_starts: bool = True) -> QuasiStaticSolution:
        """Solve eqs. 1-9 at race speed ``speed_rad_s`` (rad/s) and rotor contact force ``force_n`` (N).

        ``guess``: a neighbouring solution (continuation in speed or force) to start from; ``fresh_starts``
        False tries only that guess. ``locked``: the race turns with the rotor (Omega_dot = 0) and the rotor-race
        friction force is the unknown instead (eq. 5 with (R - d) f in place of (R - d) mu W); the solution's
        ``rotor_friction_n`` then says whether sync can be held (f <= mu W). Returns a solution with
        ``converged`` False and the reason when none exists or none was found.
        """
        speed = float(speed_rad_s)
        force = float(force_n)
        if not (math.isfinite(speed) and speed >= MINIMUM_SPEED_RAD_S):
            raise ValueError(f"race speed {speed!r} rad/s: allowed >= {MINIMUM_SPEED_RAD_S} rad/s")
        if not (math.isfinite(force) and force > 0):
            raise ValueError(f"contact force {force!r} N: allowed > 0 N")
        P_I = self.inner_loads(force) if inner_loads_n is None else np.asarray(inner_loads_n, float)
        sc = self.scales(speed, force, locked)
        return self.closure.solve(speed, force, guess, P_I, sc, locked, fresh_starts, inner_loads_n)

    #: Regularisation homotopy for cold starts: the micro-slip band of ball-ball / pocket friction and the linear
    #: region of the ball-race traction are widened by a factor (up to ``homotopy_start``), solved there, and the
    #: factor is brought back to 1 (the real parameters) in adaptive steps of log10(factor). Only a solution of the
    #: real parameters is ever returned.
    homotopy_start = 1000.0
    homotopy_factors = True

    def smoothed(self, factor: float) -> "QuasiStaticSolver":
        p = self.params
        changes = {"sliding_reference_speed_m_s": min(p.sliding_reference_speed_m_s * factor, 100.0)}
        if p.traction_model == "dry":
            changes["creep_coefficient"] = p.creep_coefficient / factor
        else:
            changes["ehl_slip_speed_m_s"] = min(p.ehl_slip_speed_m_s * factor, 100.0)
        solver = QuasiStaticSolver(p.replace(**changes), load_table=self.load_table, options=self.options)
        solver.homotopy_factors = False
        return solver

    def homotopy(self, x0, speed, force, inner_loads_n, locked, start: float | None = None):
        """Solve with the regularisation widened by ``start`` (default ``homotopy_start``) from ``x0`` (a state
        vector or a neighbouring solution), then narrow it back to the real parameters; None if that fails."""
        level = math.log10(start or self.homotopy_start)
        current = self.smoothed(10 ** level).solve(speed, force, guess=x0, inner_loads_n=inner_loads_n,
                                                   locked=locked, fresh_starts=False)
        if not current.converged:
            return None
        step = 0.5
        while level > 0.0:
            trial_level = max(level - step, 0.0)
            solver = self if trial_level == 0.0 else self.smoothed(10 ** trial_level)
            trial = solver.solve(speed, force, guess=current, inner_loads_n=inner_loads_n, locked=locked,
                                 fresh_starts=False)
            if trial.converged:
                current, level = trial, trial_level
                step = min(step * 1.5, 1.0)
            else:
                step /= 2
                if step < 1.0 / 64:
                    return None
        return current

    def solve_along(self, speed_rad_s: float, force_n: float, neighbour: QuasiStaticSolution,
                    locked: bool = False) -> QuasiStaticSolution:
        """Continue the branch of ``neighbour`` to (speed, force) through the regularisation homotopy (for
        continuation stalled at a kink of the friction laws). Returns an unconverged solution if that fails."""
        for start in (3.0, 10.0, 100.0):
            found = self.homotopy(neighbour, float(speed_rad_s), float(force_n), None, locked, start=start)
            if found is not None:
                return found
        return QuasiStaticSolution(float(speed_rad_s), float(force_n), False,
                                   "no quasi-static solution found along the branch")

    def rescale(self, solution: QuasiStaticSolution, sc) -> np.ndarray:
        """Start vector from a neighbouring solution: its scaled state (spins over the rolling spin, forces over
        mu W, ...) is nearly speed- and force-invariant, so it is reused as it is."""
        if solution.locked == sc["locked"]:
            return solution.state_vector.copy()
        n = self.n
        x = np.empty(2 * n + 2)
        x[:n] = solution.ball_spin_rad_s / sc["w_roll"]
        x[n:2 * n] = self.closure.rescale_elements(solution, sc)
        x[2 * n] = (solution.rotor_friction_n / sc["f"]) if sc["locked"] else (
            solution.race_acceleration_rad_s2 / sc["a_max"])
        x[2 * n + 1] = solution.cage_speed_rad_s / sc["wc"]
        return x

    def package(self, x, speed, force, P_I, sc, open_contact, norm, iterations) -> QuasiStaticSolution:
        q = self._physics(x, speed, force, P_I, sc)
        p = self.params
        heat_inner = float(np.sum(q["T_I"] * q["dv_I"]))
        heat_outer = float(np.sum(q["T_O"] * q["dv_O"]))
        heat_el = float(np.sum(q["F"] * q["v_el"]))
        input_power = q["drive"] * self.Rb * speed
        # d/dt of the kinetic energy of the steady pattern: it only scales with Omega (eq. 7's first term) ...
        w = q["w"]
        kinetic = (self.II * speed * q["acc"] + self.Ib * float(np.sum(w * w)) * q["acc"] / speed
                   + (self.n * self.mb * self.Rp ** 2 + self.Ic) * q["wc"] * q["wc_dot"])
        # ... while eq. 7's backward difference takes I_b w_c/alpha sum w_j (w_j - w_(j-1)) = 1/2 I_b w_c/alpha
        # sum (w_j - w_(j-1))^2 >= 0 from the balls: the spin a ball gains or loses between two positions, i.e. the
        # heat of spin-ups and stops too abrupt for the ball spacing to resolve. It is booked as heat.
        jump = w - w[self.behind]
        heat_transition = 0.5 * self.Ib * q["wc"] / self.alpha * float(np.sum(jump * jump))
        ratio_inner = slip_ratio(q["dv_I"], q["u_I"], p.minimum_rolling_speed_m_s)
        ratio_outer = slip_ratio(q["dv_O"], q["u_O"], p.minimum_rolling_speed_m_s)
        sliding = gross_sliding(ratio_inner, P_I, ratio_outer, q["P_O"])
        if self.sep:
            separator_force = float(np.sum(np.abs(q["H"])) / 2)
        else:
            separator_force = 0.0
        solution = QuasiStaticSolution(
            race_speed_rad_s=speed, contact_force_n=force, converged=True, reason="converged",
            race_acceleration_rad_s2=q["acc"], normalized_acceleration=q["acc"] / p.max_acceleration(force),
            cage_speed_rad_s=q["wc"], theta_rad=self.theta.copy(), ball_spin_rad_s=q["w"],
            element_force_n=q["H"], inner_load_n=P_I.copy(), outer_load_n=q["P_O"], inner_traction_n=q["T_I"],
            outer_traction_n=q["T_O"], element_friction_n=q["F"], inner_slip_m_s=q["dv_I"],
            outer_slip_m_s=q["dv_O"], element_sliding_m_s=q["v_el"], inner_slip_ratio=ratio_inner,
            outer_slip_ratio=ratio_outer, ball_sliding=sliding, heat_inner_w=heat_inner,
            heat_outer_w=heat_outer, heat_element_w=heat_el, heat_transition_w=heat_transition,
            input_power_w=input_power, kinetic_power_w=kinetic,
            separator_force_n=separator_force, rotor_friction_n=q["drive"], locked=sc["locked"], residual_norm=norm,
            iterations=iterations,
            open_contact=open_contact, state_vector=x.copy(), ring_closure=self.closure.label)
        solution._rolling_spin = sc["w_roll"]
        return solution
