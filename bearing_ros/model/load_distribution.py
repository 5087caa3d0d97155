"""Ball loads of the auxiliary bearing: the load function g(theta) of paper eq. 6, P_I(theta_j) = g(theta_j) W.

The rotor presses on the bore of the inner race with a radial force W (N) at theta = 0. The race rests on N
balls at theta_j = j alpha (alpha = 2 pi / N, ball 0 under the load); every ball is a compression-only Hertz
spring (inner contact in series with outer contact); the outer race is rigid and fixed in the housing.

Two race models (``mounting``):

- ``"rigid"`` (shaft-mounted bearing, the comparison case): the race only translates by e towards the load,
  ball compression delta_j = e cos(theta_j) - P_d / 2, Q_j = K [delta_j]_+^1.5 and sum_j Q_j cos(theta_j) = W.
  With P_d = 0 this is Stribeck's problem: Q_max = W / sum_j cos^2.5(theta_j) = 4.37 W / N.
- ``"flexible"`` (auxiliary bearing, the paper's case): the race is an elastic ring (curved Timoshenko beam with
  extension) loaded by W at theta = 0 and by the ball reactions -Q_k at theta_k. Its radial displacement at
  ball j is u_j = e cos(theta_j) + W G(theta_j) - sum_k G(theta_j - theta_k) Q_k, where G is the ring's radial
  Green's function without its n = 1 (rigid-body) harmonic and e the race's rigid translation (unknown);
  delta_j = u_j - P_d / 2, Q_j = K [delta_j]_+^1.5, and sum_j Q_j cos(theta_j) = W closes the system. The
  n = 1 harmonic can be dropped because the loads on the ring are in equilibrium (that last equation).

Hertz contact: :mod:`.contact` (:func:`.contact.hertz_contact`, :func:`.contact.ball_stiffness`; re-exported
here). For Table 1 the ball's two contacts in series give K = 9.46e9 N/m^1.5 (docs/model.md "Load distribution"
quotes "of order 1.8e10" for K_I).

Race cross-section (:func:`race_section`). Geometry convention: the race is the ring R - d <= rho <= R of
width w (Table 1: 35-40 mm x 20 mm). Table 1's race inertia, 2.58e-4 kg m^2, is that of this plain ring
(2.6e-4 kg m^2 in steel); lands rising above R would make it about 3.2e-4. So the ball groove, radius f_I D, is
cut :data:`GROOVE_DEPTH_FRACTION` D = 0.2 D deep into the outer face (deep-groove bearings: 0.18-0.25 D), and
the thinnest section, under the groove bottom, is d - 0.2 D = 3.64 mm. The ball contact stays at the paper's
kinematic radius R (the groove bottom is really 1.36 mm lower; that changes the inner curvature sum by 0.3%).
The ring's area, centroid radius (used as its mean radius a) and second moment I are those of the grooved
section (rectangle minus the circular segment of the groove), because the lands beside the groove (72% of the
width) bend with the rest of the ring. ``race_bending_thickness_m > 0`` instead gives a plain rectangle of that
thickness, measured outwards from the bore. Table 1: groove 1.36 mm deep, 5.57 mm wide; I = 1.865e-10 m^4
(equivalent rectangular thickness 4.82 mm); a = 37.39 mm.

Ring compliance (:class:`RaceRing`): for a unit outward radial point load at phi on a free ring of mean radius
a, the radial displacement is u(theta) = sum_n c_n cos(n (theta - phi)), where (curved beam with Love's
kinematics plus Timoshenko shear, strain energy minimised exactly for each harmonic)

    c_0 = a / (2 pi E A)                                                        (uniform expansion)
    c_n = [a^3 / (E I) + a / (E A) + n^2 a / (kappa G A)] / (pi (n^2 - 1)^2),  n >= 2
    n = 1: rigid-body translation, carried by the unknown e.

At d/a ~ 0.13 the extension term is 0.1% of the bending term, which is negligible. The shear term is not
negligible: it is n^2 h^2 E / (12 kappa G a^2) ~ 0.5% n^2 of the bending term, as large as bending at n ~ 15,
the wavelength of the ball spacing. Including it raises the peak ball load by 5.5% at 2 kN and 7% at 10 kN.
It also makes the series converge only as 1/n^2. So the asymptote of c_n to O(1/n^4) is summed in closed form
(sum_{n>=1} cos(n t)/n^2 and /n^4 are Bernoulli polynomials in t), and only the O(1/n^6) remainder is
truncated at :data:`DEFAULT_HARMONICS`; the convergence test checks this. The curved-beam (Winkler)
correction to I is of order (h/a)^2 / 12 ~ 0.1% and is left out. The rotor load is a point load: spreading it
over the Hertz line contact with the rotor (half-width 1.3 mm at 2 kN, 2.9 mm at 10 kN for c = 0.75 mm) would
lower the peak ball load by 0.8% / 3.4% (contact pressure 0.3% / 1.1%). The axial (across-width) plate
bending of the 20 mm wide race between the rotor line load and the central ball contact is not modelled; it
would add compliance in series with each ball and spread the load slightly more.

What the model gives for Table 1 (bearing A, 40 balls, zero clearance). The rigid race peaks at 4.37 W/N
(Stribeck). The flexible race peaks at 11.1 / 11.9 / 12.9 W/N at W = 2 / 4 / 10 kN: 2.5-3.0 times the rigid
peak load, and ball 0 alone carries 28-32% of W. That is a peak contact pressure 1.37 / 1.39 / 1.44 times the
rigid one (p_max ~ Q^(1/3)). It falls to 1.15-1.20 for d = 10 mm and 1.07-1.10 for d = 15 mm. Bearing C
(30 balls): 1.34 / 1.37 / 1.41. The paper says "around twice" for the contact stress. A pressure ratio of 2
would need ball 0 to carry 0.87 W by itself, 8 times the rigid peak, and this ring model gets there only with
a race about 1 mm thick. The ratio of peak ball *loads*, 2.5-3.0, is "around twice". With zero clearance the
ring's ovalisation also lightly loads the balls opposite the rotor (about 0.1 W/N each, about 1% of W).

Speed (:class:`LoadTable`): the quasi-static solver calls :meth:`LoadTable.ball_loads` for every solve. A table
of g(theta_j; W) = Q_j / W on a log-spaced W grid is built once per geometry (memory and disk cache, see
:func:`load_table`) and interpolated linearly in log W, then renormalised so that sum_j Q_j cos(theta_j) = W.
"""
from __future__ import annotations

import bisect
import hashlib
import json
import math
import os
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from .contact import (HertzContact, ball_stiffness, elliptic_contact, hertz_contact,  # noqa: F401 (re-exported)
                      reduced_modulus_pa, series_stiffness)
from .parameters import BearingParameters

#: Bump when anything that changes the computed loads changes: it is part of the cache key.
MODEL_VERSION = "load-distribution-2 (Hertz exact; Timoshenko ring, grooved section; refined table)"

#: Depth of the inner-race ball groove below the race's outer face, as a fraction of the ball diameter D.
#: Deep-groove ball bearings have groove (shoulder) depths of about 0.18-0.25 D; 0.2 D is taken.
GROOVE_DEPTH_FRACTION = 0.2

#: Timoshenko shear coefficient of the (near-rectangular) race section.
SHEAR_COEFFICIENT = 5.0 / 6.0

#: Harmonics of the ring Green's function summed explicitly (its asymptote to O(1/n^4) is summed in closed form).
DEFAULT_HARMONICS = 400

#: Log-spaced contact-force grid of :class:`LoadTable`, N.
TABLE_MIN_FORCE_N = 1.0
TABLE_MAX_FORCE_N = 2.0e5
TABLE_POINTS = 81
#: Refinement of the table: an interval is halved while linear interpolation at its midpoint is off by more than
#: this fraction of the peak ball load (at most TABLE_REFINE_DEPTH halvings).
TABLE_REFINE_TOLERANCE = 1e-4
TABLE_REFINE_DEPTH = 8

#: Environment variable naming the on-disk cache directory of load tables.
CACHE_ENV_VAR = "BEARING_ROS_CACHE_DIR"

MOUNTINGS = ("flexible", "rigid")

#: Fields of :class:`BearingParameters` that affect the ball loads (the cache key is built from these only).
HERTZ_FIELDS = ("inner_race_radius_m", "ball_radius_m", "ball_count", "youngs_modulus_pa", "poisson_ratio",
                "inner_groove_conformity", "outer_groove_conformity", "internal_clearance_m")
RING_FIELDS = ("inner_race_thickness_m", "inner_race_width_m", "race_bending_thickness_m")


class LoadDistributionError(RuntimeError):
    """The ball-load equations could not be solved to tolerance (never returned as a result)."""


# ======================================================================================================
# Race ring
# ======================================================================================================
@dataclass(frozen=True)
class RaceSection:
    """Cross-section of the inner race used for the ring (SI units; see the module docstring)."""

    area_m2: float
    second_moment_m4: float        # about the centroid, for in-plane bending
    centroid_radius_m: float       # the ring's mean radius a
    width_m: float
    groove_depth_m: float          # 0 for an explicit rectangular section
    groove_width_m: float

    @property
    def bending_thickness_m(self) -> float:
        """Thickness of the rectangle of the race's width with the same second moment, (12 I / w)^(1/3), m."""
        return (12.0 * self.second_moment_m4 / self.width_m) ** (1.0 / 3.0)


def race_section(params: BearingParameters) -> RaceSection:
    """Area, centroid radius and second moment of the inner race's cross-section.

    ``race_bending_thickness_m > 0``: a rectangle of width w and that thickness from the bore (R - d) outwards.
    ``race_bending_thickness_m == 0`` (automatic): the rectangle R - d <= rho <= R, |z| <= w/2, minus the
    groove, a circle of radius f_I D centred at rho = R - h_g + f_I D (h_g = GROOVE_DEPTH_FRACTION D),
    integrated numerically (Gauss-Legendre in rho over the groove band).
    """
    w = params.inner_race_width_m
    bore = params.bore_radius_m
    if params.race_bending_thickness_m > 0:
        t = params.race_bending_thickness_m
        return RaceSection(area_m2=w * t, second_moment_m4=w * t ** 3 / 12.0, centroid_radius_m=bore + t / 2.0,
                           width_m=w, groove_depth_m=0.0, groove_width_m=0.0)
    outer = params.inner_race_radius_m
    d = params.inner_race_thickness_m
    rho_g = params.inner_groove_conformity * 2.0 * params.ball_radius_m
    h_g = min(GROOVE_DEPTH_FRACTION * 2.0 * params.ball_radius_m, 0.9 * d)
    centre = outer - h_g + rho_g
    # band without groove: bore .. outer - h_g, full width; groove band: chord of the groove circle removed
    lo, hi = outer - d, outer - h_g
    area = w * (hi - lo)
    first = w * (hi ** 2 - lo ** 2) / 2.0
    second = w * (hi ** 3 - lo ** 3) / 3.0
    # substitution rho = hi + h_g s^2 removes the square-root singularity of the chord at the groove bottom
    s, wts = np.polynomial.legendre.leggauss(64)
    s = 0.5 * (s + 1.0)
    wts = 0.5 * wts
    rho = hi + h_g * s ** 2
    jac = 2.0 * h_g * s
    chord = 2.0 * np.sqrt(np.maximum(rho_g ** 2 - (rho - centre) ** 2, 0.0))
    width = np.maximum(w - chord, 0.0)
    area += float(np.sum(wts * jac * width))
    first += float(np.sum(wts * jac * width * rho))
    second += float(np.sum(wts * jac * width * rho ** 2))
    centroid = first / area
    inertia = second - area * centroid ** 2
    groove_width = 2.0 * math.sqrt(max(rho_g ** 2 - (rho_g - h_g) ** 2, 0.0))
    return RaceSection(area_m2=area, second_moment_m4=inertia, centroid_radius_m=centroid, width_m=w,
                       groove_depth_m=h_g, groove_width_m=groove_width)


def _sum_cos_over_n2(t: np.ndarray) -> np.ndarray:
    """sum_{n>=1} cos(n t) / n^2 = pi^2/6 - pi t/2 + t^2/4 for t in [0, 2 pi] (t reduced mod 2 pi)."""
    t = np.mod(t, 2.0 * math.pi)
    return math.pi ** 2 / 6.0 - math.pi * t / 2.0 + t * t / 4.0


def _sum_cos_over_n4(t: np.ndarray) -> np.ndarray:
    """sum_{n>=1} cos(n t) / n^4 = pi^4/90 - pi^2 t^2/12 + pi t^3/12 - t^4/48 for t in [0, 2 pi]."""
    t = np.mod(t, 2.0 * math.pi)
    return math.pi ** 4 / 90.0 - math.pi ** 2 * t * t / 12.0 + math.pi * t ** 3 / 12.0 - t ** 4 / 48.0


class RaceRing:
    """Radial Green's function of the free inner-race ring (curved beam with bending, extension and shear).

    ``green(theta)`` is the outward radial displacement (m) at angle theta from a unit outward radial point load
    (1 N) at 0, without the n = 1 (rigid-body) harmonic (valid for self-equilibrated load sets):

        G(theta) = c_0 + sum_{n>=2} c_n cos(n theta)   (c_n in the module docstring).

    ``shear`` / ``extension`` switch those terms (for checks against Euler-Bernoulli ring formulas).
    ``tail``: the asymptote of c_n, s/n^2 + (b + 2 s)/n^4 (s shear, b bending + extension coefficient), is
    summed in closed form for all n >= 2 and only the O(1/n^6) remainder is truncated at ``harmonics``
    (off: plain truncation of the series at ``harmonics``).
    """

    def __init__(self, params: BearingParameters, harmonics: int = DEFAULT_HARMONICS, *, shear: bool = True,
                 extension: bool = True, tail: bool = True, section: RaceSection | None = None):
        if harmonics < 2:
            raise ValueError("harmonics must be at least 2")
        self.section = sec = section or race_section(params)
        self.harmonics = int(harmonics)
        e = params.youngs_modulus_pa
        g_mod = e / (2.0 * (1.0 + params.poisson_ratio))
        a = sec.centroid_radius_m
        self.mean_radius_m = a
        self.bending = a ** 3 / (e * sec.second_moment_m4) / math.pi
        self.membrane = a / (e * sec.area_m2) / math.pi if extension else 0.0
        self.shear = a / (SHEAR_COEFFICIENT * g_mod * sec.area_m2) / math.pi if shear else 0.0
        # n = 0 (uniform expansion): u = q0 a^2 / (E A) with q0 = 1 / (2 pi a) (0 for an inextensible ring)
        self.c0 = a / (2.0 * math.pi * e * sec.area_m2) if extension else 0.0
        self.tail = tail
        n = np.arange(2, self.harmonics + 1, dtype=float)
        m = (n * n - 1.0) ** 2
        flexural = self.bending + self.membrane
        coef = flexural / m + self.shear * n * n / m
        self._tail2 = self.shear
        self._tail4 = flexural + 2.0 * self.shear
        if self.tail:
            coef = coef - self._tail2 / n ** 2 - self._tail4 / n ** 4
        self._n = n
        self._coef = coef

    def green(self, theta_rad) -> np.ndarray:
        """G(theta), m/N (see the class docstring)."""
        theta = np.atleast_1d(np.asarray(theta_rad, dtype=float))
        g = self.c0 + np.cos(np.outer(theta, self._n)) @ self._coef
        if self.tail:   # closed-form sums over n >= 2 (the n = 1 terms taken out)
            g = g + self._tail2 * (_sum_cos_over_n2(theta) - np.cos(theta))
            g = g + self._tail4 * (_sum_cos_over_n4(theta) - np.cos(theta))
        return g

    def compliance_matrix(self, ball_count: int) -> tuple[np.ndarray, np.ndarray]:
        """(C, g_load): C[j, k] = G(theta_j - theta_k) and g_load[j] = G(theta_j) for theta_j = 2 pi j / N."""
        theta = 2.0 * math.pi * np.arange(ball_count) / ball_count
        g = self.green(theta)
        idx = (np.arange(ball_count)[:, None] - np.arange(ball_count)[None, :]) % ball_count
        return g[idx], g.copy()


# ======================================================================================================
# Solvers
# ======================================================================================================
@dataclass
class LoadDistribution:
    """Ball loads under a rotor force W on the inner race (SI; arrays per ball, ball 0 under the load)."""

    theta_rad: np.ndarray                 # (N,) ball angles from the rotor contact
    ball_load_n: np.ndarray               # (N,) inner-race ball loads P_I = Q_j >= 0
    contact_force_n: float                # W
    max_contact_pressure_pa: float        # peak Hertz pressure over the balls at the inner contact
    mounting: str                         # "flexible" or "rigid"
    race_displacement_m: float            # rigid-body translation e of the race towards the load
    ring_displacement_m: np.ndarray       # (N,) outward radial displacement of the race at each ball (e cos + flex)
    ball_compression_m: np.ndarray        # (N,) delta_j = ring displacement - P_d/2 (< 0: gap, ball unloaded)
    contact_pressure_pa: np.ndarray       # (N,) Hertz peak pressure of each ball at the inner contact
    residual: float = 0.0                 # max scaled residual of the equations solved (see the solvers)
    iterations: int = 0

    @property
    def ball_count(self) -> int:
        return int(self.ball_load_n.size)

    @property
    def peak_ball_load_n(self) -> float:
        return float(self.ball_load_n.max()) if self.ball_load_n.size else 0.0

    @property
    def load_factor(self) -> float:
        """Peak ball load in units of W / N (Stribeck's 4.37 for a rigid race without clearance)."""
        if self.contact_force_n <= 0:
            return 0.0
        return self.peak_ball_load_n * self.ball_count / self.contact_force_n

    @property
    def g(self) -> np.ndarray:
        """The ball load shares g_j = Q_j / W at theta_j (paper eq. 6: g of theta_j)."""
        if self.contact_force_n <= 0:
            return np.zeros_like(self.ball_load_n)
        return self.ball_load_n / self.contact_force_n

    def loaded_ball_count(self, fraction: float = 1e-6) -> int:
        """Number of balls carrying more than ``fraction`` W / N."""
        if self.contact_force_n <= 0:
            return 0
        return int(np.count_nonzero(self.ball_load_n > fraction * self.contact_force_n / self.ball_count))

    @property
    def equilibrium_error_n(self) -> float:
        """sum_j Q_j cos(theta_j) - W, N."""
        return float(np.dot(self.ball_load_n, np.cos(self.theta_rad)) - self.contact_force_n)


def _check_mounting(mounting: str) -> str:
    if mounting not in MOUNTINGS:
        raise ValueError(f"mounting must be one of {MOUNTINGS}, not {mounting!r}")
    return mounting


def _check_force(contact_force_n: float) -> float:
    w = float(contact_force_n)
    if not math.isfinite(w) or w < 0:
        raise ValueError(f"contact_force_n must be a finite force >= 0 N, not {contact_force_n!r}")
    return w


class _Model:
    """Everything per geometry that the solvers need (Hertz constants, ring compliance)."""

    def __init__(self, params: BearingParameters, mounting: str, harmonics: int = DEFAULT_HARMONICS,
                 ring: RaceRing | None = None):
        self.params = params
        self.mounting = _check_mounting(mounting)
        self.n = n = params.ball_count
        self.theta = 2.0 * math.pi * np.arange(n) / n
        self.cos = np.cos(self.theta)
        self.cos[np.abs(self.cos) < 1e-12] = 0.0      # balls at exactly +-90 degrees: cos = 0, not 6e-17
        self.inner = hertz_contact(params, "inner")
        self.outer = hertz_contact(params, "outer")
        self.k = series_stiffness(self.inner.stiffness_n_m1_5, self.outer.stiffness_n_m1_5)
        self.gap = 0.5 * params.internal_clearance_m        # per-ball gap with the race centred, P_d / 2
        self.ring = None
        if mounting == "flexible":
            self.ring = ring or RaceRing(params, harmonics)
            self.c_matrix, self.g_load = self.ring.compliance_matrix(n)

    # --- rigid race ------------------------------------------------------------------------------
    def rigid(self, w: float) -> LoadDistribution:
        """Rigid race: solve sum_j K [e cos(theta_j) - P_d/2]_+^1.5 cos(theta_j) = W for e (monotone in e)."""
        k, gap, cos = self.k, self.gap, self.cos
        if w == 0.0:
            return self._result(np.zeros(self.n), w, 0.0, np.zeros(self.n), 0.0, 0)
        pos = np.clip(cos, 0.0, None)
        if gap == 0.0:
            e = (w / (k * float(np.sum(pos ** 2.5)))) ** (2.0 / 3.0)     # closed form (Stribeck)
            iterations = 0
        else:
            def f(e_):
                return float(np.dot(k * np.clip(e_ * cos - gap, 0.0, None) ** 1.5, cos)) - w
            hi = gap + 1.01 * (w / k) ** (2.0 / 3.0)                        # ball 0 alone carries > W here
            e = brentq(f, gap, hi, xtol=1e-18, rtol=1e-15, maxiter=300)
            iterations = 1
        u = e * cos
        q = k * np.clip(u - gap, 0.0, None) ** 1.5
        residual = abs(float(np.dot(q, cos)) - w) / w
        return self._result(q, w, e, u, residual, iterations)

    # --- flexible race ---------------------------------------------------------------------------
    def _ring_stiffness(self) -> np.ndarray:
        """Kr: stiffness of the ring at the ball nodes, the pseudo-inverse of C without the rigid modes.

        C is circulant, C = F diag(c_m) F^-1 with c_m the DFT of G(theta_j); Kr has eigenvalues 1 / c_m except
        0 for m = 1, N - 1 (the rigid translations, whose content cos(theta_j), sin(theta_j) is exactly m = +-1).
        """
        if getattr(self, "_kr", None) is None:
            c_m = np.real(np.fft.fft(self.g_load))
            c_m[1] = c_m[-1] = np.inf
            if np.any(c_m <= 0):
                raise LoadDistributionError("ring compliance is not positive definite (check the race section)")
            column = np.real(np.fft.ifft(1.0 / c_m))
            idx = (np.arange(self.n)[:, None] - np.arange(self.n)[None, :]) % self.n
            self._kr = column[idx]
            sin = np.sin(self.theta)
            self._rigid = (2.0 / self.n) * (np.outer(self.cos, self.cos) + np.outer(sin, sin))
        return self._kr

    def flexible(self, w: float, start: np.ndarray | None = None, tol: float = 1e-12,
                 max_iterations: int = 100) -> LoadDistribution:
        """Flexible ring: solve, for the ring displacements u_j at the balls and the race translation e,

            R_u = u - e cos(theta) - W g_load + C Q(u) = 0,   Q(u) = K [u - P_d/2]_+^1.5
            R_e = sum_j Q_j cos(theta_j) - W = 0

        (ball compression from ring displacement, compression-only Hertz, equilibrium), with C[j, k] =
        G(theta_j - theta_k) and g_load[j] = G(theta_j).

        Phase 1 minimises the total potential energy, which is convex in u:
        Pi(u) = 1/2 u^T Kr u + sum_j (2/5) K [u_j - P_d/2]_+^2.5 - W u_0 (Kr: :meth:`_ring_stiffness`), by
        Newton's method with an Armijo line search (globally convergent; its stationary point is the solution
        of the equations above) down to an energy gradient of 1e-9 W. Phase 2 polishes with Newton steps on
        the better-conditioned compliance form, Jacobian [[I + C diag(k_j), -cos], [(k cos)^T, 0]],
        k_j = 1.5 K [delta_j]_+^0.5. Converged when
        max(|R_u| / delta_ref, |R_e| / W) < tol, delta_ref = (W / K)^(2/3) (floored at the rounding level of
        u). Unloaded balls have Q = 0 exactly and a gap delta_j <= 0. ``start``: (u, e) to start from
        (default: the rigid-race solution).
        """
        n, k, gap, cos = self.n, self.k, self.gap, self.cos
        if w == 0.0:
            return self._result(np.zeros(n), w, 0.0, np.zeros(n), 0.0, 0)
        c_mat, g_load = self.c_matrix, self.g_load
        kr = self._ring_stiffness()
        rigid_proj = self._rigid
        delta_ref = (w / k) ** (2.0 / 3.0)
        if start is None:
            u = self.rigid(w).ring_displacement_m.copy()
        else:
            u = np.array(start, dtype=float)[:n].copy()
        load = np.zeros(n)
        load[0] = w

        def energy(u_):
            d_ = np.clip(u_ - gap, 0.0, None)
            uf = u_ - rigid_proj @ u_
            return 0.5 * float(uf @ (kr @ uf)) + 0.4 * k * float(np.sum(d_ ** 2.5)) - w * float(u_[0])

        def gradient(u_):
            d_ = np.clip(u_ - gap, 0.0, None)
            uf = u_ - rigid_proj @ u_
            return kr @ uf + k * d_ ** 1.5 - load, d_

        iterations = 0
        mu = 1e-9 * float(np.max(np.diag(kr)))
        pi0 = energy(u)
        grad, d = gradient(u)
        while float(np.max(np.abs(grad))) > 1e-9 * w and iterations < max_iterations:
            iterations += 1
            hess = kr + np.diag(1.5 * k * np.sqrt(d)) + mu * rigid_proj
            step = np.linalg.solve(hess, -grad)
            slope = float(grad @ step)
            if slope >= 0:
                break
            t = 1.0
            roundoff = 1e-14 * (abs(pi0) + w * float(np.max(np.abs(u))))
            accepted = False
            while t >= 1e-10:
                u_new = u + t * step
                pi_new = energy(u_new)
                if pi_new <= pi0 + 1e-4 * t * slope:
                    accepted = True
                    break
                if abs(pi_new - pi0) <= roundoff:       # energy flat to rounding: judge by the gradient
                    grad_new, _ = gradient(u_new)
                    accepted = float(np.max(np.abs(grad_new))) < float(np.max(np.abs(grad)))
                    break
                t *= 0.5
            if not accepted:
                break                                   # at rounding level: phase 2 decides
            u, pi0 = u_new, pi_new
            grad, d = gradient(u)

        # phase 2: compliance form
        def residual(u_, e_):
            q_ = k * np.clip(u_ - gap, 0.0, None) ** 1.5
            r_ = np.empty(n + 1)
            r_[:n] = (u_ - e_ * cos - w * g_load + c_mat @ q_) / delta_ref
            r_[n] = (float(np.dot(q_, cos)) - w) / w
            return r_, q_

        q = k * np.clip(u - gap, 0.0, None) ** 1.5
        e = (2.0 / n) * float(cos @ (u - w * g_load + c_mat @ q))
        r, q = residual(u, e)
        norm = float(np.max(np.abs(r)))
        floor = max(tol, 64.0 * np.finfo(float).eps * (float(np.max(np.abs(u))) + gap) / delta_ref)
        jac = np.zeros((n + 1, n + 1))
        for _ in range(12):
            if norm <= floor:
                break
            stiff = 1.5 * k * np.sqrt(np.clip(u - gap, 0.0, None))
            jac[:n, :n] = (np.eye(n) + c_mat * stiff[None, :]) / delta_ref
            jac[:n, n] = -cos / delta_ref
            jac[n, :n] = stiff * cos / w
            try:
                step = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                break
            u_new, e_new = u + step[:n], e + step[n]
            r_new, q_new = residual(u_new, e_new)
            norm_new = float(np.max(np.abs(r_new)))
            iterations += 1
            if not norm_new < norm:
                break
            u, e, r, q, norm = u_new, e_new, r_new, q_new, norm_new
        if norm > max(floor, 1e3 * tol):
            raise LoadDistributionError(
                f"flexible-race ball loads did not converge at W = {w:g} N: residual {norm:.3g} after "
                f"{iterations} Newton iterations")
        return self._result(q, w, e, u, norm, iterations)

    def solve(self, w: float, start: np.ndarray | None = None) -> LoadDistribution:
        return self.rigid(w) if self.mounting == "rigid" else self.flexible(w, start)

    def _result(self, q, w, e, u, residual, iterations) -> LoadDistribution:
        pressure = self.inner.max_pressure_pa(q)
        return LoadDistribution(
            theta_rad=self.theta.copy(), ball_load_n=q, contact_force_n=w,
            max_contact_pressure_pa=float(pressure.max()) if q.size else 0.0, mounting=self.mounting,
            race_displacement_m=float(e), ring_displacement_m=np.asarray(u, dtype=float).copy(),
            ball_compression_m=np.asarray(u, dtype=float) - self.gap, contact_pressure_pa=pressure,
            residual=float(residual), iterations=int(iterations))


_MODELS: dict[tuple, _Model] = {}
_MODELS_LOCK = threading.Lock()


def _model(params: BearingParameters, mounting: str, harmonics: int = DEFAULT_HARMONICS) -> _Model:
    key = (_relevant_values_json(params, mounting), harmonics)
    with _MODELS_LOCK:
        model = _MODELS.get(key)
    if model is None:
        model = _Model(params, mounting, harmonics)
        with _MODELS_LOCK:
            if len(_MODELS) > 64:
                _MODELS.clear()
            _MODELS[key] = model
    return model


def solve_load_distribution(params: BearingParameters, contact_force_n: float, mounting: str | None = None,
                            *, harmonics: int = DEFAULT_HARMONICS) -> LoadDistribution:
    """Ball loads Q_j (N) under the rotor force W = ``contact_force_n`` (N) on the inner race, by direct solution.

    ``mounting`` (default ``params.race_mounting``): ``"flexible"`` (elastic ring, auxiliary bearing) or
    ``"rigid"`` (shaft-mounted race); equations in the module docstring and in ``_Model.rigid`` /
    ``_Model.flexible``. Takes about 0.1-1 ms; in loops use :func:`load_table`. Raises
    :class:`LoadDistributionError` if the equations are not solved to tolerance.
    """
    w = _check_force(contact_force_n)
    mounting = _check_mounting(mounting or params.race_mounting)
    return _model(params, mounting, harmonics).solve(w)


def contact_pressure_ratio(params: BearingParameters, contact_force_n: float) -> float:
    """Peak inner-contact Hertz pressure of the flexible race over that of the rigid race under the same W.

    Both use the same ball contact, so the ratio is (Q_max,flexible / Q_max,rigid)^(1/3).
    """
    w = _check_force(contact_force_n)
    if w == 0:
        raise ValueError("contact_pressure_ratio needs a contact force > 0 N")
    flexible = solve_load_distribution(params, w, "flexible")
    rigid = solve_load_distribution(params, w, "rigid")
    return flexible.max_contact_pressure_pa / rigid.max_contact_pressure_pa


# ======================================================================================================
# Table
# ======================================================================================================
class LoadTable:
    """g(theta_j; W) = Q_j / W tabulated on a log-spaced W grid, for fast look-ups (about 5 microseconds).

    The grid (:meth:`build`): 81 log-spaced forces from 1 N to 2e5 N, refined where a ball comes into contact,
    so that linear interpolation is within 1e-4 of the peak ball load of a direct solve (checked at every
    interval's midpoint). Between grid points g is interpolated linearly in ln W. Every stored row satisfies
    sum_j g_j cos(theta_j) = 1, which linear interpolation preserves; the result is still rescaled so that
    sum_j Q_j cos(theta_j) = W to rounding. Outside the grid:

    - W = 0: zeros; W < 0 or not finite: ValueError;
    - 0 < W < W_min (1 N) or W > W_max (2e5 N, far beyond the elastic range of these contacts): solved
      directly (:func:`solve_load_distribution`, about 0.6 ms), so the answer is right but slow there. (The shape
      does change below 1 N: as W -> 0 the balls soften relative to the ring, Q^(1/3) stiffening, and g drifts
      slowly towards the rigid-race shape; for Table 1 the peak is 5.97 W/N at 1 N, 11.1 W/N at 2 kN.)
    """

    def __init__(self, key: str, mounting: str, theta_rad: np.ndarray, force_grid_n: np.ndarray,
                 g_table: np.ndarray, pressure_per_cbrt_n_pa: float, params: BearingParameters | None = None,
                 build_time_s: float = math.nan):
        self.key = key
        self.mounting = mounting
        self.theta_rad = np.asarray(theta_rad, dtype=float)
        self.force_grid_n = np.asarray(force_grid_n, dtype=float)
        self.g_table = np.asarray(g_table, dtype=float)
        self.pressure_per_cbrt_n_pa = float(pressure_per_cbrt_n_pa)
        self.params = params
        self.build_time_s = build_time_s
        self.ball_count = self.theta_rad.size
        self._cos = np.cos(self.theta_rad)
        self._cos[np.abs(self._cos) < 1e-12] = 0.0
        log_w = np.log(self.force_grid_n)
        if log_w.size < 2 or not np.all(np.diff(log_w) > 0):
            raise ValueError("the force grid must be increasing with at least 2 points")
        self._logw = [float(x) for x in log_w]
        self._w0 = float(self.force_grid_n[0])
        self._w1 = float(self.force_grid_n[-1])
        self._last = len(log_w) - 1
        self._inv_dx = [1.0 / (self._logw[i + 1] - self._logw[i]) for i in range(self._last)]
        self._rows = [np.ascontiguousarray(row) for row in self.g_table]
        self._diffs = [self._rows[i + 1] - self._rows[i] for i in range(self._last)]

    # --- look-ups --------------------------------------------------------------------------------
    def g(self, contact_force_n: float) -> np.ndarray:
        """The ball load shares g_j = Q_j / W at theta_j and contact force W, shape (N,) (zeros at W = 0)."""
        w = float(contact_force_n)
        if w == 0.0:
            return np.zeros(self.ball_count)
        return self.ball_loads(w) / w

    def ball_loads(self, contact_force_n: float) -> np.ndarray:
        """Inner-race ball loads P_I(theta_j) = g(theta_j; W) W, N, shape (N,), with sum_j P_I cos(theta_j) = W."""
        w = float(contact_force_n)
        if not w > 0.0:
            if w == 0.0:
                return np.zeros(self.ball_count)
            raise ValueError(f"contact_force_n must be a finite force >= 0 N, not {contact_force_n!r}")
        if w <= self._w0:
            if w < self._w0:
                return self._direct(w)
            g = self._rows[0]
        elif w >= self._w1:
            if w > self._w1:
                return self._direct(w)
            g = self._rows[-1]
        else:
            x = math.log(w)
            i = bisect.bisect_right(self._logw, x) - 1
            if i >= self._last:
                i = self._last - 1
            g = self._rows[i] + ((x - self._logw[i]) * self._inv_dx[i]) * self._diffs[i]
        # rows satisfy cos . g = 1, kept by the interpolation; dividing by it removes the rounding
        return g * (w / float(self._cos @ g))

    def max_contact_pressure_pa(self, contact_force_n: float) -> float:
        """Peak Hertz pressure at the inner contact over the balls, Pa."""
        q = self.ball_loads(contact_force_n)
        return self.pressure_per_cbrt_n_pa * float(np.cbrt(q.max())) if q.size else 0.0

    def _direct(self, w: float) -> np.ndarray:
        if not math.isfinite(w):
            raise ValueError(f"contact_force_n must be a finite force >= 0 N, not {w!r}")
        if self.params is None:
            raise ValueError(f"W = {w:g} N is outside the table ({self._w0:g}-{self._w1:g} N) and the table has "
                             "no parameters to solve it directly")
        return solve_load_distribution(self.params, w, self.mounting).ball_load_n

    # --- persistence -----------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the table to ``path`` (np.savez format), atomically (temporary file then rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as handle:
                np.savez(handle, key=np.array(self.key), model_version=np.array(MODEL_VERSION),
                         mounting=np.array(self.mounting), theta_rad=self.theta_rad,
                         force_grid_n=self.force_grid_n, g_table=self.g_table,
                         pressure_per_cbrt_n_pa=np.array(self.pressure_per_cbrt_n_pa))
            os.chmod(tmp, 0o644)                        # mkstemp makes it 0600; a cache is shared
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise

    @classmethod
    def load(cls, path: str | Path, expected_key: str | None = None,
             params: BearingParameters | None = None) -> "LoadTable":
        """Read a table written by :meth:`save`; ValueError if it is for another key or model version."""
        with np.load(Path(path), allow_pickle=False) as data:
            key = str(data["key"])
            if str(data["model_version"]) != MODEL_VERSION:
                raise ValueError(f"{path}: load table of another model version")
            if expected_key is not None and key != expected_key:
                raise ValueError(f"{path}: load table for another geometry")
            table = cls(key=key, mounting=str(data["mounting"]), theta_rad=data["theta_rad"],
                        force_grid_n=data["force_grid_n"], g_table=data["g_table"],
                        pressure_per_cbrt_n_pa=float(data["pressure_per_cbrt_n_pa"]), params=params)
        if (table.g_table.shape != (table.force_grid_n.size, table.theta_rad.size)
                or not np.all(np.isfinite(table.g_table))):
            raise ValueError(f"{path}: malformed load table")
        return table

    @classmethod
    def build(cls, params: BearingParameters, mounting: str | None = None, *,
              min_force_n: float = TABLE_MIN_FORCE_N, max_force_n: float = TABLE_MAX_FORCE_N,
              points: int = TABLE_POINTS, harmonics: int = DEFAULT_HARMONICS) -> "LoadTable":
        """Tabulate g = Q_j / W on ``points`` log-spaced forces, refined where linear interpolation is poor.

        The flexible race is solved by continuation in W (each solve starts from the previous one, scaled by
        W^(2/3)). Then every interval is checked at its geometric midpoint (where linear interpolation in ln W
        is worst) against a direct solve and halved while the error exceeds :data:`TABLE_REFINE_TOLERANCE` of
        the peak load, at most :data:`TABLE_REFINE_DEPTH` times. Refinement happens where a ball comes into
        contact (g_j ~ (W - W_on)^1.5, a kink that a uniform grid resolves poorly), i.e. with clearance.
        """
        t0 = time.perf_counter()
        mounting = _check_mounting(mounting or params.race_mounting)
        model = _model(params, mounting, harmonics)
        rows: dict[float, np.ndarray] = {}
        states: dict[float, np.ndarray] = {}

        def solve(w_, near=None):
            if mounting == "flexible":
                guess = None
                if near is not None:
                    # continuation: a neighbouring solution scaled to the new load (u ~ W^(2/3) for Hertz)
                    guess = states[near] * (w_ / near) ** (2.0 / 3.0)
                try:
                    sol_ = model.flexible(w_, guess)
                except LoadDistributionError:
                    sol_ = model.flexible(w_, None)
                states[w_] = sol_.ring_displacement_m
            else:
                sol_ = model.rigid(w_)
            g_ = sol_.ball_load_n / w_
            return g_ / float(np.dot(g_, model.cos))

        coarse = [float(w) for w in np.geomspace(min_force_n, max_force_n, points)]
        previous = None
        for w in coarse:
            rows[w] = solve(w, previous)
            previous = w
        pending = [(coarse[i], coarse[i + 1], 0) for i in range(len(coarse) - 1)]
        while pending:
            lo, hi, depth = pending.pop()
            if depth >= TABLE_REFINE_DEPTH:
                continue
            mid = math.sqrt(lo * hi)
            g_mid = solve(mid, lo)
            error = float(np.max(np.abs(0.5 * (rows[lo] + rows[hi]) - g_mid))) / float(np.max(g_mid))
            if error > TABLE_REFINE_TOLERANCE:
                rows[mid] = g_mid
                pending.append((lo, mid, depth + 1))
                pending.append((mid, hi, depth + 1))
        grid = np.array(sorted(rows))
        table = np.array([rows[w] for w in grid])
        key = table_key(params, mounting, min_force_n=min_force_n, max_force_n=max_force_n, points=points,
                        harmonics=harmonics)
        return cls(key=key, mounting=mounting, theta_rad=model.theta, force_grid_n=grid, g_table=table,
                   pressure_per_cbrt_n_pa=model.inner.pressure_per_cbrt_n_pa, params=params,
                   build_time_s=time.perf_counter() - t0)


def _relevant_values_json(params: BearingParameters, mounting: str) -> str:
    fields = HERTZ_FIELDS + (RING_FIELDS if mounting == "flexible" else ())
    values = {name: getattr(params, name) for name in fields}
    values["mounting"] = mounting
    return json.dumps(values, sort_keys=True)


def table_key(params: BearingParameters, mounting: str | None = None, *, min_force_n: float = TABLE_MIN_FORCE_N,
              max_force_n: float = TABLE_MAX_FORCE_N, points: int = TABLE_POINTS,
              harmonics: int = DEFAULT_HARMONICS) -> str:
    """SHA-256 of the fields that affect the ball loads, the mounting, the grid and :data:`MODEL_VERSION`.

    Friction, traction, masses, speeds and the rotor clearance are not part of it (they do not change g).
    """
    mounting = _check_mounting(mounting or params.race_mounting)
    payload = json.dumps({"fields": json.loads(_relevant_values_json(params, mounting)),
                          "model": MODEL_VERSION,
                          "grid": [min_force_n, max_force_n, points, TABLE_REFINE_TOLERANCE, TABLE_REFINE_DEPTH],
                          "harmonics": harmonics, "groove_depth_fraction": GROOVE_DEPTH_FRACTION,
                          "shear_coefficient": SHEAR_COEFFICIENT}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def default_cache_dir() -> Path:
    """Directory of the model's disk caches (load tables, acceleration maps): ``$BEARING_ROS_CACHE_DIR`` if set,
    else ``$XDG_CACHE_HOME/bearing_ros`` (default ``~/.cache/bearing_ros``): one cache for ``make``, the tests and
    the console scripts."""
    env = os.environ.get(CACHE_ENV_VAR)
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")            # the XDG base directory spec: unset, empty or relative: ignored
    base = Path(xdg).expanduser() if xdg and Path(xdg).expanduser().is_absolute() else Path.home() / ".cache"
    return base / "bearing_ros"


_TABLES: dict[str, LoadTable] = {}
_TABLES_LOCK = threading.Lock()


def clear_memory_cache() -> None:
    """Forget the load tables (and ring models) held in memory; the disk cache is untouched."""
    with _TABLES_LOCK:
        _TABLES.clear()
    with _MODELS_LOCK:
        _MODELS.clear()


def load_table(params: BearingParameters, mounting: str | None = None, *, cache_dir: str | Path | None = None,
               use_disk: bool = True) -> LoadTable:
    """The :class:`LoadTable` of this geometry (mounting default ``params.race_mounting``), built at most once.

    Looked up in memory by :func:`table_key` (only the load-relevant fields, so changing friction does not
    rebuild), then on disk as ``<cache_dir>/load_table_<key[:24]>.npz`` (cache_dir default
    :func:`default_cache_dir`), else built (about 0.1 s) and written there. An unreadable or stale file is
    rebuilt; a cache directory that cannot be written is ignored.
    """
    mounting = _check_mounting(mounting or params.race_mounting)
    key = table_key(params, mounting)
    with _TABLES_LOCK:
        table = _TABLES.get(key)
    if table is not None:
        return table
    path = None
    if use_disk:
        directory = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        path = directory / f"load_table_{key[:24]}.npz"
        if path.is_file():
            try:
                table = LoadTable.load(path, expected_key=key, params=params)
            except Exception:           # unreadable, truncated, stale or foreign: rebuild it
                table = None
    if table is None:
        table = LoadTable.build(params, mounting)
        if path is not None:
            try:
                table.save(path)
            except OSError:
                pass
    with _TABLES_LOCK:
        _TABLES[key] = table
    return table
