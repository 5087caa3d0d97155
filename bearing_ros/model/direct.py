"""Direct time integration of the ball dynamics: the reference the quasi-static model (paper eqs. 1-9) replaces.

Every ball's orbit angle phi_j, orbital speed o_j = dphi_j/dt and spin w_j, the race speed Omega and (C, D) the
separator angle and speed are integrated in time, with the traction laws (:func:`.traction.race_traction`,
:func:`.traction.element_friction`), the load function g(theta) (:func:`.load_distribution.load_table`) and the
parameters of the quasi-static model (:mod:`.quasi_static`, same sign conventions). Nothing assumes a steady
pattern: there is no eq. 7. The balls move through the load zone as they orbit, P_I_j(t) = g(theta_j(t)) W.

State (SI). Per ball j (interleaved, index 3 j + 0, 1, 2): psi_j, o_j, w_j with phi_j = j alpha + psi_j + Theta;
then Omega, Theta; separator: psi_c, w_s (separator angle phi_c = psi_c + Theta, its speed w_s); then four
quadratures (work put into the race by the rotor, heat at the ball-race contacts, heat at the ball-ball or
ball-pocket contacts, heat of contact damping), J. Theta is a reference angle turning at the rolling cage speed
(dTheta/dt = kappa Omega, kappa = 1 / (2 (1 + s))): it carries the growth of the orbit angles, so psi_j stays small
and the solver's error control acts on the balls' positions relative to one another (the contacts), not on an
angle that grows by hundreds of radians.

Equations (tangential quantities positive in the direction of rotation; the quasi-static model's docstring):

- kinematics:   dv_I = Omega R - Rp o_j - r w_j,  dv_O = r w_j - Rp o_j,
                u_I = ((Omega - o_j) R + r (w_j + o_j)) / 2,  u_O = ((R + 2 r) o_j + r (w_j + o_j)) / 2
- race tractions (eq. 8): T_I = P_I mu(dv_I, u_I), T_O = P_O mu(dv_O, u_O), P_I = g(theta_j) W, theta_j = phi_j mod 2 pi
  (g interpolated periodically between the table's ball positions k alpha, linearly by default)
- full complement, contact j between ball j and ball j + 1 (ahead): centre angle beta_j = phi_(j+1) - phi_j,
  compression delta_j = 2 r - 2 Rp sin(beta_j / 2) (compression only: the ring's small total gap opens wherever
  the balls separate), normal force H_j = K_bb delta^1.5 (1 + lambda d delta/dt) >= 0 (Hertz with Hunt-Crossley
  damping), sliding speed v_j = r (w_j + w_(j+1)) + Rp sin(beta_j / 2) (o_j + o_(j+1)) (the quasi-static
  2 sin(alpha/2) Rp w_c when the orbit speeds are equal), friction F_j = H_j f(v_j) (eq. 9). With c = cos(beta/2),
  s = sin(beta/2) of each contact:
      orbit  m_b Rp do_j/dt = T_I + T_O + c_(j-1) H_(j-1) - c_j H_j - s_(j-1) F_(j-1) - s_j F_j
      spin   I_b dw_j/dt   = r (T_I - T_O) - r (F_(j-1) + F_j)
      radial P_O = max(P_I + m_b Rp o_j^2 + s_(j-1) H_(j-1) + s_j H_j + c_(j-1) F_(j-1) - c_j F_j, 0)
- separator: ball j in pocket j centred at phi_c + j alpha; displacement x_j = Rp (phi_j - phi_c - j alpha);
  contact beyond half the diametral pocket clearance, delta_j = |x_j| - c_p / 2, pocket force on the ball
  H_j = -sign(x_j) K_p delta^1.5 (1 + lambda d delta/dt), sliding speed r (w_j + w_s), F_j = |H_j| f:
      orbit  m_b Rp do_j/dt = T_I + T_O + H_j;  spin  I_b dw_j/dt = r (T_I - T_O) - r F_j
      radial P_O = max(P_I + m_b Rp o_j^2 + sign(H_j) F_j, 0);  separator  I_c dw_s/dt = -Rp sum H_j - r sum F_j
- race (eq. 5): I_I dOmega/dt = (R - d) D - R sum T_I, D = mu W (sliding rotor), or with a sync speed
  D = mu W clip((Omega_sync - Omega) / band, -1, 1): regularised Coulomb friction at the rotor-race contact (band
  1 rad/s), which holds the race less than one band below Omega_sync once it gets there, as long as the bearing needs
  less than mu W to keep turning.

Contacts. Ball-ball: two steel balls of radius r, equal curvatures 2/r in both directions, Hertz
(:func:`.contact.ball_ball_stiffness`): K_bb = 6.89e9 N/m^1.5 for Table 1. Ball-pocket (C, D): a
cylindrical pocket of radius r + c_p/2 in a glass-fibre polyamide 66 separator (E = 8 GPa, nu = 0.35; a 5 g
separator of this size is a polymer one), diametral clearance c_p = 0.15 mm: K_p = 2.3e9 N/m^1.5. Damping:
Hunt-Crossley, lambda = 1 s/m at both, so that impacts (balls crossing the ring's gap, balls rattling in their
pockets) are dissipative and contact chatter dies out: coefficient of restitution 0.94 / 0.83 / 0.59 / 0.31 at
impact speeds 0.1 / 0.3 / 1 / 3 m/s (contact time 20-50 us ball on ball). Its heat is booked (``heat_damping``; at
most a few per cent of the contact heat). Sensitivity (bearing A at 300 rad/s, 2000 N, the most sensitive case):
lambda 0.3 or 3 s/m and K x 0.1 change the mean acceleration by < 0.5 %, K x 10 by -7 %; B (500 rad/s, 2000 N), C
and D (500 rad/s, 4000 N): all of these, PCHIP loads and a 0.3 mm pocket clearance < 0.5 %.

Load function. g is known at the ball positions k alpha of the load table; between them it is interpolated
linearly (default: then sum_j g(theta_j) is the same at every phase of the ball set, as on the table's grid) or by
a periodic PCHIP (``load_interpolation="pchip"``, smooth; A at 300 rad/s: -5 % against linear).

Energy. work_in = Delta(kinetic energy) + Delta(elastic energy of the contacts) + heat (race contacts + element
contacts + damping) holds to the integration error: :attr:`DirectRun.energy_residual_j`.

What it shows (README "Direct-integration reference"; the comparisons are in :mod:`bearing_ros.validation`): C and D
agree with the quasi-static model within about 1 %; B within 2-5 % up to 2000 rad/s at 2000 N (the direct model
is faster: eq. 7's backward difference books the under-resolved spin transitions at the edges of the load zone as
heat, ``heat_transition_w``, and the balls entering the load zone part from one another); A does not agree (+20 %
at 300 rad/s, 2000 N): its balls entering the load zone roll apart (dry creep pins every loaded ball to the
rolling orbit speed while the unloaded ones are braked), which the quasi-static model's single cage speed and
single open ring contact exclude, and its spin pattern changes from pass to pass. In A's gap (no quasi-static
solution) the race hovers with the per-pass acceleration swinging by about 0.4 Omega_dot_max.

Numerics: scipy's ``solve_ivp`` with ``method='BDF'`` (or ``'Radau'``) and an analytic sparse Jacobian
(:meth:`DirectModel.jacobian`: cyclic-banded in the balls, plus the race, reference angle and separator rows and
columns; the quadratures' rows are left out, they feed nothing back). At the kinks of the laws the Jacobian is
the derivative of the branch active at the point, as in the quasi-static solver.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp
from scipy.interpolate import PchipInterpolator

from .contact import ball_ball_stiffness, elliptic_contact  # noqa: F401 (ball_ball_stiffness: re-exported)
from . import load_distribution
from .parameters import BearingParameters
from .solution import gross_sliding, slip_ratio
from .traction import element_friction, race_traction


@dataclass(frozen=True)
class DirectOptions:
    """Choices of the direct model that the quasi-static model does not need (SI units)."""

    pocket_clearance_m: float = 0.15e-3      # diametral ball-pocket clearance (C, D)
    separator_modulus_pa: float = 8.0e9      # glass-fibre polyamide 66
    separator_poisson: float = 0.35
    contact_damping_s_m: float = 1.0         # Hunt-Crossley lambda at ball-ball and ball-pocket contacts
    sync_band_rad_s: float = 1.0             # regularisation of the rotor-race stick at Omega_sync
    load_interpolation: str = "linear"       # g(theta) between ball positions: "linear" or "pchip"
    method: str = "BDF"                      # solve_ivp method: "BDF" or "Radau"
    rtol: float = 1e-5
    position_tolerance_m: float = 1e-8       # absolute tolerance on ball positions (x rtol / 1e-5)
    contact_stiffness_scale: float = 1.0     # multiplies the Hertz constants (sensitivity checks only)


def pocket_stiffness(params: BearingParameters, options: DirectOptions = DirectOptions()) -> float:
    """Hertz constant K (N/m^1.5) of a ball in a cylindrical pocket of radius r + c_p/2 of the separator material."""
    r = params.ball_radius_m
    nu_b = params.poisson_ratio
    e_star = 1.0 / ((1 - nu_b ** 2) / params.youngs_modulus_pa
                    + (1 - options.separator_poisson ** 2) / options.separator_modulus_pa)
    rp = r + 0.5 * options.pocket_clearance_m
    return elliptic_contact(1.0 / r - 1.0 / rp, 1.0 / r, e_star)[-1]


class DirectModel:
    """Equations of motion of all balls, the race and the separator at a constant rotor force ``force_n`` (N).

    ``sync_speed_rad_s`` None: the rotor slides on the race throughout (drive mu W (R - d)); otherwise the drive
    is the regularised Coulomb friction towards Omega_sync (see the module docstring).
    """

    def __init__(self, params: BearingParameters, force_n: float, sync_speed_rad_s: float | None = None,
                 options: DirectOptions = DirectOptions(), load_table=None):
        self.params = p = params
        self.options = options
        self.force = float(force_n)
        self.sync = None if sync_speed_rad_s is None else float(sync_speed_rad_s)
        self.n = n = p.ball_count
        self.alpha = p.ball_spacing_rad
        self.R, self.r, self.Rp, self.Rb = p.inner_race_radius_m, p.ball_radius_m, p.pitch_radius_m, p.bore_radius_m
        self.mb, self.Ib, self.II, self.Ic = p.ball_mass_kg, p.ball_inertia_kg_m2, p.inner_race_inertia_kg_m2, \
            p.separator_inertia_kg_m2
        self.kappa = p.rolling_cage_ratio
        self.mu = p.rotor_race_friction
        self.sep = p.has_separator
        self.traction = race_traction(p)
        self.friction = element_friction(p)
        self.lam = options.contact_damping_s_m
        self.k_bb = ball_ball_stiffness(p) * options.contact_stiffness_scale
        self.k_p = pocket_stiffness(p, options) * options.contact_stiffness_scale if self.sep else 0.0
        self.half_clearance = 0.5 * options.pocket_clearance_m
        self.offsets = self.alpha * np.arange(n)
        self._ahead = np.roll(np.arange(n), -1)     # index of ball j + 1
        self._behind = np.roll(np.arange(n), 1)     # index of ball j - 1
        # load function g(theta) at this force, periodic
        table = load_table if load_table is not None else load_distribution.load_table(p)
        self.g_nodes = table.g(self.force)
        self._setup_load(options.load_interpolation)
        # layout
        self.i_omega = 3 * n
        self.i_theta = 3 * n + 1
        self.i_psic = 3 * n + 2
        self.i_ws = 3 * n + 3
        self.n_dyn = 3 * n + (4 if self.sep else 2)
        self.i_quad = self.n_dyn
        self.size = self.n_dyn + 4
        self._jac_layout()
        self.rhs_calls = 0
        self.jac_calls = 0

    # --- load function -----------------------------------------------------------------------------------------
    def _setup_load(self, kind):
        n, a = self.n, self.alpha
        g = np.asarray(self.g_nodes, float)
        if kind == "linear":
            self._g_grid = a
            self._g_values = np.append(g, g[0])
        elif kind == "pchip":
            per = 32
            ext = np.concatenate([g[-3:], g, g[:4]])
            x = a * np.arange(-3, n + 4)
            fine = np.arange(n * per + 1) * (a / per)
            self._g_grid = a / per
            self._g_values = np.maximum(PchipInterpolator(x, ext)(fine), 0.0)
        else:
            raise ValueError(f"load_interpolation must be 'linear' or 'pchip', not {kind!r}")
        self._g_count = len(self._g_values) - 1
        self._g_slopes = np.diff(self._g_values) / self._g_grid

    def inner_load(self, theta):
        """(P_I, dP_I/dtheta) at orbit angles ``theta`` (any real values; g is 2 pi periodic), N and N/rad."""
        x = np.mod(theta, 2 * math.pi) / self._g_grid
        i = np.minimum(x.astype(np.intp), self._g_count - 1)
        t = x - i
        s = self._g_slopes[i]
        return self.force * (self._g_values[i] + t * s * self._g_grid), self.force * s

    # --- evaluation ----------------------------------------------------------------------------------------------
    def drive(self, omega):
        """(rotor friction force on the race D, N; dD/dOmega)."""
        full = self.mu * self.force
        if self.sync is None:
            return full, 0.0
        band = self.options.sync_band_rad_s
        x = (self.sync - omega) / band
        if x >= 1.0:
            return full, 0.0
        if x <= -1.0:
            return -full, 0.0
        return full * x, -full / band

    def _contacts_full(self, psi, o, w):
        Rp, r = self.Rp, self.r
        ahead = self._ahead
        psi_n = psi[ahead]
        o_n = o[ahead]
        w_n = w[ahead]
        half = 0.5 * (self.alpha + psi_n - psi)
        ch, sh = np.cos(half), np.sin(half)
        delta = 2 * r - 2 * Rp * sh
        ddot = -Rp * ch * (o_n - o)
        pos = np.maximum(delta, 0.0)
        root = np.sqrt(pos)
        el = self.k_bb * pos * root
        fac = 1.0 + self.lam * ddot
        active = (delta > 0) & (fac > 0)
        H = np.where(active, el * fac, 0.0)
        v = r * (w + w_n) + Rp * sh * (o + o_n)
        return dict(psi_n=psi_n, o_n=o_n, ch=ch, sh=sh, delta=delta, ddot=ddot, root=root, el=el, fac=fac,
                    active=active, H=H, v=v)

    def _contacts_sep(self, psi, o, w, psic, ws):
        Rp, r = self.Rp, self.r
        x = Rp * (psi - psic)
        sig = np.sign(x)
        delta = np.abs(x) - self.half_clearance
        ddot = sig * Rp * (o - ws)
        pos = np.maximum(delta, 0.0)
        root = np.sqrt(pos)
        el = self.k_p * pos * root
        fac = 1.0 + self.lam * ddot
        active = (delta > 0) & (fac > 0)
        Hm = np.where(active, el * fac, 0.0)
        v = r * (w + ws)
        return dict(sig=sig, delta=delta, ddot=ddot, root=root, el=el, fac=fac, active=active, Hm=Hm, H=-sig * Hm,
                    v=v)

    def evaluate(self, y, derivatives=False):
        """All contact quantities at state ``y`` (dict of per-ball arrays and globals)."""
        n, R, r, Rp = self.n, self.R, self.r, self.Rp
        psi = y[0:3 * n:3]
        o = y[1:3 * n:3]
        w = y[2:3 * n:3]
        omega = y[self.i_omega]
        theta_ref = y[self.i_theta]
        theta = self.offsets + psi + theta_ref
        P_I, dP = self.inner_load(theta)
        q = dict(psi=psi, o=o, w=w, omega=omega, theta=theta, P_I=P_I, dP=dP)
        if self.sep:
            psic, ws = y[self.i_psic], y[self.i_ws]
            c = self._contacts_sep(psi, o, w, psic, ws)
            if derivatives:
                f, fp = self.friction.derivatives(c["v"])
                c["fp"] = fp
            else:
                f = self.friction.coefficient(c["v"])
            F = c["Hm"] * f
            radial = -c["sig"] * F
            tang = c["H"]
            torque = -r * F
            q.update(psic=psic, ws=ws)
        else:
            c = self._contacts_full(psi, o, w)
            if derivatives:
                f, fp = self.friction.derivatives(c["v"])
                c["fp"] = fp
            else:
                f = self.friction.coefficient(c["v"])
            H, ch, sh = c["H"], c["ch"], c["sh"]
            F = H * f
            behind = self._behind
            Hb, Fb = H[behind], F[behind]
            chb, shb = ch[behind], sh[behind]
            radial = shb * Hb + chb * Fb + sh * H - ch * F
            tang = chb * Hb - shb * Fb - ch * H - sh * F
            torque = -r * (Fb + F)
        c["f"], c["F"] = f, F
        q["contact"] = c
        P_O_raw = P_I + self.mb * Rp * o * o + radial
        P_O = np.maximum(P_O_raw, 0.0)
        slip = np.empty((2, n))
        slip[0] = omega * R - Rp * o - r * w
        slip[1] = r * w - Rp * o
        rolling = np.empty((2, n))
        rolling[0] = 0.5 * ((omega - o) * R + r * (w + o))
        rolling[1] = 0.5 * ((R + 2 * r) * o + r * (w + o))
        if derivatives:
            mu, d_slip, d_rolling = self.traction.derivatives(slip, rolling)
            q.update(d_slip=d_slip, d_rolling=d_rolling)
        else:
            mu = self.traction.coefficient(slip, rolling)
        T_I = P_I * mu[0]
        T_O = P_O * mu[1]
        q.update(P_O_raw=P_O_raw, P_O=P_O, slip=slip, rolling=rolling, mu=mu, T_I=T_I, T_O=T_O, radial=radial,
                 tang=tang, torque=torque)
        D, dD = self.drive(omega)
        q.update(D=D, dD=dD)
        return q

    def rhs(self, t, y):
        self.rhs_calls += 1
        q = self.evaluate(y)
        n = self.n
        dy = np.empty(self.size)
        T_I, T_O = q["T_I"], q["T_O"]
        dy[0:3 * n:3] = q["o"] - self.kappa * q["omega"]
        dy[1:3 * n:3] = (T_I + T_O + q["tang"]) / (self.mb * self.Rp)
        dy[2:3 * n:3] = (self.r * (T_I - T_O) + q["torque"]) / self.Ib
        dy[self.i_omega] = (self.Rb * q["D"] - self.R * float(T_I.sum())) / self.II
        dy[self.i_theta] = self.kappa * q["omega"]
        c = q["contact"]
        if self.sep:
            dy[self.i_psic] = q["ws"] - self.kappa * q["omega"]
            dy[self.i_ws] = (-self.Rp * float(np.sum(c["H"])) - self.r * float(np.sum(c["F"]))) / self.Ic
        dy[self.i_quad:] = self.power_terms(q)
        return dy

    def power_terms(self, q):
        """[power into the race from the rotor, heat rate at ball-race contacts, at element contacts, damping], W."""
        c = q["contact"]
        heat_race = float(q["T_I"] @ q["slip"][0] + q["T_O"] @ q["slip"][1])
        heat_el = float(c["F"] @ c["v"])
        H = c["Hm"] if self.sep else c["H"]
        heat_damp = float((H - c["el"]) @ c["ddot"])
        return (self.Rb * q["D"] * q["omega"], heat_race, heat_el, heat_damp)

    def mechanical_energy(self, y):
        """Kinetic energy of race, balls and separator plus elastic energy of the element contacts, J."""
        n = self.n
        o = y[1:3 * n:3]
        w = y[2:3 * n:3]
        ke = 0.5 * self.II * y[self.i_omega] ** 2 + 0.5 * self.mb * self.Rp ** 2 * float(o @ o) + \
            0.5 * self.Ib * float(w @ w)
        q = self.evaluate(y)
        c = q["contact"]
        k = self.k_p if self.sep else self.k_bb
        pe = 0.4 * k * float(np.sum(np.maximum(c["delta"], 0.0) ** 2.5))
        if self.sep:
            ke += 0.5 * self.Ic * y[self.i_ws] ** 2
        return ke + pe

    # --- Jacobian --------------------------------------------------------------------------------------------------
    def _jac_layout(self):
        """Row and column indices of every Jacobian entry, in the order :meth:`jacobian` fills them."""
        n = self.n
        j = np.arange(n)
        rows, cols = [], []
        io, iw, ip = 3 * j + 1, 3 * j + 2, 3 * j
        # psi_j' = o_j - kappa Omega
        rows += [ip, ip]
        cols += [io, np.full(n, self.i_omega)]
        # o_j', w_j' rows: columns of balls j-1, j, j+1 (psi, o, w), Omega, Theta (+ psi_c, w_s)
        blocks = [(j - 1) % n, j, (j + 1) % n]
        extra = [self.i_omega, self.i_theta] + ([self.i_psic, self.i_ws] if self.sep else [])
        for row in (io, iw):
            for b in blocks:
                for v in range(3):
                    rows.append(row)
                    cols.append(3 * b + v)
            for e in extra:
                rows.append(row)
                cols.append(np.full(n, e))
        # Omega' row
        for v in range(3):
            rows.append(np.full(n, self.i_omega))
            cols.append(3 * j + v)
        rows.append(np.array([self.i_omega, self.i_omega, self.i_theta]))
        cols.append(np.array([self.i_omega, self.i_theta, self.i_omega]))
        if self.sep:
            rows.append(np.array([self.i_psic, self.i_psic]))
            cols.append(np.array([self.i_ws, self.i_omega]))
            for v in range(3):
                rows.append(np.full(n, self.i_ws))
                cols.append(3 * j + v)
            rows.append(np.array([self.i_ws, self.i_ws]))
            cols.append(np.array([self.i_psic, self.i_ws]))
        self._jrows = np.concatenate([np.atleast_1d(x) for x in rows])
        self._jcols = np.concatenate([np.atleast_1d(x) for x in cols])

    def jacobian(self, t, y):
        """Analytic Jacobian d(dy/dt)/dy as a CSC matrix (quadrature rows left out: they feed nothing back)."""
        self.jac_calls += 1
        n, R, r, Rp, mb, Ib = self.n, self.R, self.r, self.Rp, self.mb, self.Ib
        q = self.evaluate(y, derivatives=True)
        c = q["contact"]
        o, P_I, dP, P_O = q["o"], q["P_I"], q["dP"], q["P_O"]
        mu, ds, du = q["mu"], q["d_slip"], q["d_rolling"]
        if isinstance(du, float):
            du = np.zeros((2, n))
        # inner traction derivatives
        dTI_psi = mu[0] * dP
        dTI_o = P_I * (-Rp * ds[0] + 0.5 * (r - R) * du[0])
        dTI_w = P_I * (-r * ds[0] + 0.5 * r * du[0])
        dTI_om = P_I * (R * ds[0] + 0.5 * R * du[0])
        # outer traction: kinematic part and the slope on P_O (active branch of max(P_O_raw, 0))
        a = mu[1] * (q["P_O_raw"] > 0)
        dTO_o_kin = P_O * (-Rp * ds[1] + 0.5 * (R + 3 * r) * du[1])
        dTO_w_kin = P_O * (r * ds[1] + 0.5 * r * du[1])
        # element terms: d(radial), d(tang), d(torque) w.r.t. (block, var) for blocks j-1, j, j+1 -> arrays (3, 3, n)
        dRad = np.zeros((3, 3, n))
        dTan = np.zeros((3, 3, n))
        dTor = np.zeros((3, 3, n))
        extra_cols = {}
        if self.sep:
            sig, fac, root, f, fp, Hm = c["sig"], c["fac"], c["root"], c["f"], c["fp"], c["Hm"]
            act = c["active"]
            Hd = np.where(act, 1.5 * self.k_p * root * fac, 0.0)        # dHm/d delta
            Hdd = np.where(act, c["el"] * self.lam, 0.0)                 # dHm/d ddot
            dHm_psi = Hd * sig * Rp
            dHm_o = Hdd * sig * Rp
            dF_psi = f * dHm_psi
            dF_o = f * dHm_o
            dF_w = Hm * fp * r
            # own block (index 1): radial = -sig F, tang = H = -sig Hm, torque = -r F
            dRad[1, 0], dRad[1, 1], dRad[1, 2] = -sig * dF_psi, -sig * dF_o, -sig * dF_w
            dTan[1, 0], dTan[1, 1] = -sig * dHm_psi, -sig * dHm_o
            dTor[1, 0], dTor[1, 1], dTor[1, 2] = -r * dF_psi, -r * dF_o, -r * dF_w
            # separator columns: psi_c (= -psi), w_s (d ddot/d w_s = -d ddot/d o; dv/dw_s = r)
            dF_wsv = -f * dHm_o + Hm * fp * r
            extra_cols["psic"] = (sig * dF_psi, sig * dHm_psi, r * dF_psi)           # (radial, tang, torque)
            extra_cols["ws"] = (-sig * dF_wsv, sig * dHm_o, -r * dF_wsv)
            sep_terms = (dHm_psi, dHm_o, dF_psi, dF_o, dF_w, dF_wsv, sig)
        else:
            ch, sh, fac, root, f, fp, H = c["ch"], c["sh"], c["fac"], c["root"], c["f"], c["fp"], c["H"]
            F = c["F"]
            act = c["active"]
            Hd = np.where(act, 1.5 * self.k_bb * root * fac, 0.0)
            Hdd = np.where(act, c["el"] * self.lam, 0.0)
            od = c["o_n"] - o
            osum = c["o_n"] + o
            # derivatives of contact outputs w.r.t. beta and the local speeds (a = ball j, b = ball j+1)
            dH_beta = Hd * (-Rp * ch) + Hdd * (0.5 * Rp * sh * od)
            dH_ob = Hdd * (-Rp * ch)
            dv_beta = 0.5 * Rp * ch * osum
            dF_beta = f * dH_beta + H * fp * dv_beta
            dF_ob = f * dH_ob + H * fp * Rp * sh
            dF_oa = -f * dH_ob + H * fp * Rp * sh
            dF_w = H * fp * r
            dch_beta = -0.5 * sh
            dsh_beta = 0.5 * ch
            # contact outputs per local var: (psi_a, o_a, w_a, psi_b, o_b, w_b); psi: dbeta/dpsi_a = -1, _b = +1
            dH = np.array([-dH_beta, -dH_ob, 0 * H, dH_beta, dH_ob, 0 * H])
            dF = np.array([-dF_beta, dF_oa, dF_w, dF_beta, dF_ob, dF_w])
            dch = np.array([-dch_beta, 0 * H, 0 * H, dch_beta, 0 * H, 0 * H])
            dsh = np.array([-dsh_beta, 0 * H, 0 * H, dsh_beta, 0 * H, 0 * H])
            # front contact (index j, ball j is a): radial += sh H - ch F; tang += -ch H - sh F; torque += -r F
            fR = sh * dH + H * dsh - ch * dF - F * dch
            fT = -ch * dH - H * dch - sh * dF - F * dsh
            fQ = -r * dF
            # rear contact (index j-1, ball j is b): radial += sh H + ch F; tang += ch H - sh F; torque += -r F
            behind = self._behind
            rR = (sh * dH + H * dsh + ch * dF + F * dch)[:, behind]
            rT = (ch * dH + H * dch - sh * dF - F * dsh)[:, behind]
            rQ = (-r * dF)[:, behind]
            for v in range(3):
                dRad[1, v] = fR[v] + rR[3 + v]
                dTan[1, v] = fT[v] + rT[3 + v]
                dTor[1, v] = fQ[v] + rQ[3 + v]
                dRad[2, v], dTan[2, v], dTor[2, v] = fR[3 + v], fT[3 + v], fQ[3 + v]
                dRad[0, v], dTan[0, v], dTor[0, v] = rR[v], rT[v], rQ[v]
        # d P_O_raw: element radial + own load (psi) + centrifugal (o)
        dPO = dRad.copy()
        dPO[1, 0] += dP
        dPO[1, 1] += 2 * mb * Rp * o
        dTO = a * dPO
        dTO[1, 1] += dTO_o_kin
        dTO[1, 2] += dTO_w_kin
        dTI = np.zeros((3, 3, n))
        dTI[1, 0], dTI[1, 1], dTI[1, 2] = dTI_psi, dTI_o, dTI_w
        inv_m = 1.0 / (mb * Rp)
        d_orbit = (dTI + dTO + dTan) * inv_m            # (3 blocks, 3 vars, n)
        d_spin = (r * (dTI - dTO) + dTor) / Ib
        # global columns: Omega (via T_I), Theta (via P_I like psi_j)
        dTO_theta = a * dP
        orbit_extra = [dTI_om * inv_m, (dTI_psi + dTO_theta) * inv_m]
        spin_extra = [r * dTI_om / Ib, r * (dTI_psi - dTO_theta) / Ib]
        if self.sep:
            for key in ("psic", "ws"):
                rad_e, tan_e, tor_e = extra_cols[key]
                dTO_e = a * rad_e
                orbit_extra.append((dTO_e + tan_e) * inv_m)
                spin_extra.append((-r * dTO_e + tor_e) / Ib)
        data = [np.ones(n), np.full(n, -self.kappa)]
        for d_row, extra in ((d_orbit, orbit_extra), (d_spin, spin_extra)):
            for b in range(3):
                for v in range(3):
                    data.append(d_row[b, v])
            data.extend(extra)
        # Omega' = (Rb D - R sum T_I) / I_I
        data += [-R * dTI_psi / self.II, -R * dTI_o / self.II, -R * dTI_w / self.II]
        data.append(np.array([(self.Rb * q["dD"] - R * float(np.sum(dTI_om))) / self.II,
                              -R * float(np.sum(dTI_psi)) / self.II, self.kappa]))
        if self.sep:
            dHm_psi, dHm_o, dF_psi, dF_o, dF_w, dF_wsv, sig = sep_terms
            Ic = self.Ic
            data.append(np.array([1.0, -self.kappa]))
            # w_s' = (-Rp sum H - r sum F) / I_c, H = -sig Hm
            data += [(Rp * sig * dHm_psi - r * dF_psi) / Ic, (Rp * sig * dHm_o - r * dF_o) / Ic, -r * dF_w / Ic]
            data.append(np.array([float(np.sum(-Rp * sig * dHm_psi + r * dF_psi)) / Ic,
                                  float(np.sum(-Rp * sig * dHm_o - r * dF_wsv)) / Ic]))
        values = np.concatenate([np.atleast_1d(x) for x in data])
        return sp.csc_matrix((values, (self._jrows, self._jcols)), shape=(self.size, self.size))

    def jacobian_fd(self, y, h=1e-7):
        """Dense forward-difference Jacobian of the dynamic rows (reference for :meth:`jacobian`)."""
        f0 = self.rhs(0.0, y)
        J = np.zeros((self.size, self.size))
        scale = self.scales(y)
        for k in range(self.n_dyn):
            yp = y.copy()
            step = h * scale[k]
            yp[k] += step
            J[:, k] = (self.rhs(0.0, yp) - f0) / step
        J[self.i_quad:] = 0.0
        return J

    # --- states -----------------------------------------------------------------------------------------------------
    def scales(self, y=None, speed=None):
        """Typical magnitude of every state component (for tolerances and finite differences)."""
        n = self.n
        if speed is None:
            speed = max(abs(y[self.i_omega]) if y is not None else 0.0, self.sync or 0.0, 100.0)
        s = np.empty(self.size)
        s[0:3 * n:3] = 1e-3 / self.Rp
        s[1:3 * n:3] = self.kappa * speed
        s[2:3 * n:3] = speed * self.R / (2 * self.r)
        s[self.i_omega] = speed
        s[self.i_theta] = 1.0
        if self.sep:
            s[self.i_psic] = 1e-3 / self.Rp
            s[self.i_ws] = self.kappa * speed
        s[self.i_quad:] = 1.0
        return s

    def tolerances(self, speed):
        """Absolute tolerances for solve_ivp: relative ``rtol`` of the scales; positions to ``position_tolerance_m``
        (times rtol / 1e-5); the quadratures do not take part in the error control."""
        o = self.options
        atol = o.rtol * self.scales(speed=speed)
        pos = o.position_tolerance_m * (o.rtol / 1e-5) / self.Rp
        atol[0:3 * self.n:3] = pos
        atol[self.i_theta] = 1e-3
        if self.sep:
            atol[self.i_psic] = pos
        atol[self.i_quad:] = 1e12
        return atol

    def _empty_state(self):
        return np.zeros(self.size)

    def rolling_state(self, speed_rad_s):
        """All balls rolling at race speed ``speed_rad_s``, evenly spaced (full complement: the gap shared equally;
        separator: balls centred in their pockets)."""
        y = self._empty_state()
        n = self.n
        y[1:3 * n:3] = self.kappa * speed_rad_s
        y[2:3 * n:3] = speed_rad_s * self.R / (2 * self.r)
        y[self.i_omega] = speed_rad_s
        if self.sep:
            y[self.i_ws] = self.kappa * speed_rad_s
        return y

    def rest_state(self):
        """Everything at rest, balls evenly spaced (no contact forces)."""
        return self.rolling_state(0.0)

    def state_from_quasi_static(self, solution):
        """The quasi-static solution as an initial state: ball 0 under the rotor contact, every ball at its spin,
        all orbiting at the cage speed, contact compressions (or pocket positions) giving the quasi-static H_j."""
        n, r, Rp = self.n, self.r, self.Rp
        y = self._empty_state()
        y[1:3 * n:3] = solution.cage_speed_rad_s
        y[2:3 * n:3] = solution.ball_spin_rad_s
        y[self.i_omega] = solution.race_speed_rad_s
        H = np.asarray(solution.element_force_n, float)
        if self.sep:
            delta = (np.abs(H) / self.k_p) ** (2.0 / 3.0)
            x = -np.sign(H) * (self.half_clearance + delta)
            y[0:3 * n:3] = x / Rp
            y[self.i_ws] = solution.cage_speed_rad_s
        else:
            delta = (np.maximum(H, 0.0) / self.k_bb) ** (2.0 / 3.0)
            beta = 2 * np.arcsin((2 * r - delta) / (2 * Rp))
            open_contact = solution.open_contact if solution.open_contact >= 0 else int(np.argmin(H))
            beta[open_contact] = 2 * math.pi - (float(np.sum(beta)) - beta[open_contact])
            phi = np.concatenate([[0.0], np.cumsum(beta[:-1])])
            y[0:3 * n:3] = phi - self.offsets
        return y

    # --- diagnostics ----------------------------------------------------------------------------------------------
    def pass_phase(self, y):
        """Mean orbit angle of the balls relative to their nominal positions, rad (one ball pass = alpha)."""
        return y[self.i_theta] + float(np.mean(y[0:3 * self.n:3]))

    def ball_angles(self, y):
        return self.offsets + y[0:3 * self.n:3] + y[self.i_theta]

    def balls_sliding(self, y) -> int:
        """Balls sliding at state ``y`` by the quasi-static model's test of gross sliding
        (:func:`.solution.gross_sliding`)."""
        q = self.evaluate(y)
        ratio = slip_ratio(q["slip"], q["rolling"], self.params.minimum_rolling_speed_m_s)
        return int(np.count_nonzero(gross_sliding(ratio[0], q["P_I"], ratio[1], q["P_O"])))

    # --- integration ----------------------------------------------------------------------------------------------
    def pass_time(self, speed_rad_s):
        """Duration of one ball pass (the pattern advancing by one ball spacing) at race speed ``speed_rad_s``, s."""
        return self.alpha / (self.kappa * max(speed_rad_s, 1.0))

    def orbit_time(self, speed_rad_s):
        """Duration of one orbit of the balls (N passes), 2 pi / (kappa Omega), s."""
        return self.n * self.pass_time(speed_rad_s)

    def integrate(self, y0, t_span, t_eval=None, speed_scale=None, first_step=None):
        """solve_ivp of the equations from ``y0`` over ``t_span``; ball passes are recorded as events (the mean
        ball angle relative to the nominal positions, :meth:`pass_phase`, crossing a multiple of alpha)."""
        o = self.options
        speed = speed_scale if speed_scale is not None else max(abs(y0[self.i_omega]), self.sync or 0.0, 100.0)
        atol = self.tolerances(speed)
        n = self.n
        i_theta = self.i_theta

        def passes(t, y):
            return math.sin(n * (y[i_theta] + float(np.mean(y[0:3 * n:3]))))
        passes.direction = 1.0
        return solve_ivp(self.rhs, t_span, y0, method=o.method, jac=self.jacobian, t_eval=t_eval,
                         events=passes, rtol=o.rtol, atol=atol, first_step=first_step)

    def run(self, y0, duration_s, samples=200, t0=0.0, speed_scale=None) -> "DirectRun":
        """Integrate from ``y0`` for ``duration_s`` s; states sampled at ``samples + 1`` equally spaced times."""
        calls = (self.rhs_calls, self.jac_calls)
        t_eval = np.linspace(t0, t0 + duration_s, samples + 1)
        sol = self.integrate(y0, (t0, t0 + duration_s), t_eval=t_eval, speed_scale=speed_scale)
        return DirectRun(model=self, time_s=sol.t, states=sol.y, pass_times_s=sol.t_events[0],
                         pass_states=sol.y_events[0].T.reshape(self.size, -1),
                         lu_decompositions=int(sol.nlu), rhs_calls=self.rhs_calls - calls[0],
                         jac_calls=self.jac_calls - calls[1],
                         success=bool(sol.success), message=str(sol.message))

    def run_passes(self, y0, until, chunk_passes=8, max_passes=2000, t0=0.0, speed_scale=None,
                   speed_floor=1.0) -> "DirectRun":
        """Integrate from ``y0`` in chunks of about ``chunk_passes`` ball passes until ``until(run)`` is true
        (``run``: the :class:`DirectRun` so far) or ``max_passes`` passes are done. Samples: the chunk ends.
        ``speed_floor``: the race speed used to size a chunk when the race is slower (a start from rest)."""
        calls = (self.rhs_calls, self.jac_calls)
        times, states, pass_t, pass_y = [t0], [y0[:, None]], [], []
        y, t = y0, t0
        lus = 0
        success, message = True, ""
        while True:
            duration = chunk_passes * self.pass_time(max(abs(y[self.i_omega]), speed_floor))
            sol = self.integrate(y, (t, t + duration), t_eval=np.array([t + duration]), speed_scale=speed_scale)
            lus += int(sol.nlu)
            if not sol.success:
                success, message = False, str(sol.message)
                break
            if len(sol.t_events[0]):
                keep = sol.t_events[0] > (pass_t[-1][-1] + 1e-12 if pass_t else -np.inf)
                if np.any(keep):
                    pass_t.append(sol.t_events[0][keep])
                    pass_y.append(sol.y_events[0][keep].T)
            t, y = float(sol.t[-1]), sol.y[:, -1].copy()
            times.append(t)
            states.append(y[:, None])
            run = DirectRun(model=self, time_s=np.array(times), states=np.hstack(states),
                            pass_times_s=np.concatenate(pass_t) if pass_t else np.zeros(0),
                            pass_states=np.hstack(pass_y) if pass_y else np.zeros((self.size, 0)),
                            lu_decompositions=lus,
                            rhs_calls=self.rhs_calls - calls[0], jac_calls=self.jac_calls - calls[1],
                            success=True, message="")
            if until(run) or len(run.pass_times_s) >= max_passes:
                return run
        return DirectRun(model=self, time_s=np.array(times), states=np.hstack(states),
                         pass_times_s=np.concatenate(pass_t) if pass_t else np.zeros(0),
                         pass_states=np.hstack(pass_y) if pass_y else np.zeros((self.size, 0)),
                         lu_decompositions=lus,
                         rhs_calls=self.rhs_calls - calls[0],
                         jac_calls=self.jac_calls - calls[1], success=success, message=message)


@dataclass
class DirectRun:
    """One direct integration: samples and ball-pass events (SI)."""

    model: DirectModel = field(repr=False)
    time_s: np.ndarray
    states: np.ndarray = field(repr=False)            # (size, samples)
    pass_times_s: np.ndarray
    pass_states: np.ndarray = field(repr=False)       # (size, passes)
    lu_decompositions: int
    rhs_calls: int
    jac_calls: int
    success: bool
    message: str

    @property
    def race_speed_rad_s(self):
        return self.states[self.model.i_omega]

    def energy_residual_j(self):
        """Work in - Delta(mechanical energy) - heat over the run, J (zero up to integration error)."""
        m = self.model
        y0, y1 = self.states[:, 0], self.states[:, -1]
        q = y1[m.i_quad:] - y0[m.i_quad:]
        return float(q[0] - (m.mechanical_energy(y1) - m.mechanical_energy(y0)) - q[1] - q[2] - q[3])

    def pass_accelerations(self):
        """Mean dOmega/dt over each ball pass (between consecutive pass events), rad/s^2, and the passes' mean
        speeds, rad/s."""
        t = self.pass_times_s
        om = self.pass_states[self.model.i_omega]
        if len(t) < 2:
            return np.zeros(0), np.zeros(0)
        return np.diff(om) / np.diff(t), 0.5 * (om[1:] + om[:-1])

    def window(self, start, passes):
        """(mean dOmega/dt, speeds at the ends, times at the ends, per-pass accelerations, mean power terms) over the
        ``passes`` whole passes from pass event ``start``."""
        i = self.model.i_omega
        t = self.pass_times_s[start:start + passes + 1]
        y = self.pass_states[:, start:start + passes + 1]
        om = y[i]
        per_pass = np.diff(om) / np.diff(t)
        power = (y[self.model.i_quad:, -1] - y[self.model.i_quad:, 0]) / (t[-1] - t[0])
        return (om[-1] - om[0]) / (t[-1] - t[0]), (om[0], om[-1]), (t[0], t[-1]), per_pass, power

    def spin_patterns(self):
        """Spin over the rolling spin of the ball in each load-zone slot (slot i at theta = i alpha, ball nearest to
        it) at every pass event: array (passes, N). A steady pattern repeats from pass to pass."""
        m = self.model
        out = []
        for y in self.pass_states.T:
            theta = np.mod(m.ball_angles(y), 2 * math.pi)
            slot = np.mod(np.rint(theta / m.alpha).astype(int), m.n)
            ratio = y[2:3 * m.n:3] / max(y[m.i_omega] * m.R / (2 * m.r), 1e-9)
            row = np.full(m.n, np.nan)
            row[slot] = ratio
            out.append(row)
        return np.array(out)

    def open_contacts(self):
        """Number of open ball-ball contacts at each pass event (full complement; the quasi-static ring has one)."""
        m = self.model
        if m.sep:
            return np.zeros(len(self.pass_times_s), int)
        return np.array([int(np.count_nonzero(m.evaluate(y)["contact"]["H"] <= 0.0)) for y in self.pass_states.T])


@dataclass
class DirectSpinup:
    """Direct spin-up from rest under constant W towards Omega_sync (SI)."""

    time_s: np.ndarray
    race_speed_rad_s: np.ndarray
    time_to_sync_s: float | None
    energy_dissipated_j: float                 # inside the bearing (race + element contacts + damping)
    run: DirectRun = field(repr=False)


def direct_spinup(params: BearingParameters, force_n: float, sync_speed_rad_s: float, duration_s: float,
                  samples: int = 400, options: DirectOptions = DirectOptions(), t_eval=None) -> DirectSpinup:
    """Spin the race up from rest with every ball, the race and the separator integrated (see :class:`DirectModel`)."""
    model = DirectModel(params, force_n, sync_speed_rad_s=sync_speed_rad_s, options=options)
    y0 = model.rest_state()
    if t_eval is None:
        run = model.run(y0, duration_s, samples=samples, speed_scale=sync_speed_rad_s)
    else:
        t_eval = np.asarray(t_eval, float)
        calls = (model.rhs_calls, model.jac_calls)
        sol = model.integrate(y0, (0.0, float(t_eval[-1])), t_eval=t_eval, speed_scale=sync_speed_rad_s)
        run = DirectRun(model=model, time_s=sol.t, states=sol.y, pass_times_s=sol.t_events[0],
                        pass_states=sol.y_events[0].T.reshape(model.size, -1),
                        lu_decompositions=int(sol.nlu),
                        rhs_calls=model.rhs_calls - calls[0], jac_calls=model.jac_calls - calls[1],
                        success=bool(sol.success), message=str(sol.message))
    if not run.success:
        raise RuntimeError(f"direct spin-up failed: {run.message}")
    omega = run.race_speed_rad_s
    reach = sync_speed_rad_s - 2 * options.sync_band_rad_s
    hit = np.flatnonzero(omega >= reach)
    tts = None
    if hit.size:
        k = int(hit[0])
        tts = float(run.time_s[k]) if k == 0 else float(np.interp(reach, omega[k - 1:k + 1], run.time_s[k - 1:k + 1]))
    q = run.states[model.i_quad:, -1]
    return DirectSpinup(time_s=run.time_s, race_speed_rad_s=omega, time_to_sync_s=tts,
                        energy_dissipated_j=float(q[1] + q[2] + q[3]), run=run)
