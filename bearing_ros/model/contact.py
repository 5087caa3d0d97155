"""Contact mechanics of the bearing: Hertz point contacts, the ball-race and ball-ball stiffnesses.

Hertz contact (:func:`hertz_contact`): the ball of radius r in a groove of radius f D (f = groove conformity,
D = 2 r) on a race of radius R (inner, convex) or R + 2r (outer, concave), classical Hertz theory for an
elliptical point contact (Harris, *Rolling Bearing Analysis*, ch. 6; Johnson, *Contact Mechanics*, sec. 4.2)
with the exact complete elliptic integrals; the Brewe-Hamrock approximations are available for comparison.
Q = K delta^1.5 at each contact; the ball's two contacts in series give
K = (K_I^(-2/3) + K_O^(-2/3))^(-3/2) (:func:`ball_stiffness`). For Table 1 (r = 3.4 mm, R = 40 mm, f = 0.52 at
both races, E = 228 GPa, nu = 0.3): K_I = 2.65e10, K_O = 2.71e10, K = 9.46e9 N/m^1.5.

Ball on ball (:func:`ball_ball_stiffness`): two steel balls of radius r, equal curvatures 2/r in both directions:
K_bb = 6.89e9 N/m^1.5 for Table 1. Used by the direct model (:mod:`.direct`) and by the quasi-static clearance
ring closure (:mod:`.closures`).

This module depends on :mod:`.parameters` only; :mod:`.load_distribution` (g(theta), paper eq. 6), the ring
closures and the direct model build on it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from .parameters import BearingParameters


# ======================================================================================================
@dataclass(frozen=True)
class HertzContact:
    """Hertz elliptical point contact of a ball in a race groove (SI units).

    Curvature sums: rolling direction 1/R_x = 1/r + 1/R_race (R_race < 0 for the concave outer race),
    transverse 1/R_y = 1/r - 1/(f D). The contact ellipse has semi-axes a (transverse, major) and b (rolling);
    with eccentricity e (m = e^2 = 1 - (b/a)^2) and the complete elliptic integrals K(m), E(m) (Johnson eq. 4.7):

        B/A = (E/(1 - m) - K) / (K - E),    A = 1/(2 R_y), B = 1/(2 R_x)
        a^3 = 3 Q (K - E) / (2 pi m E* A),   b = a sqrt(1 - m)
        p_max = 3 Q / (2 pi a b),            delta = p_max b K(m) / E*,   1/E* = 2 (1 - nu^2) / E

    so that Q = K_contact delta^1.5 and a, b, p_max grow as Q^(1/3).
    """

    race: str                      # "inner" or "outer"
    ball_radius_m: float
    race_radius_m: float           # signed: > 0 convex (inner race), < 0 concave (outer race)
    groove_radius_m: float
    rx_m: float                    # effective radius in the rolling direction
    ry_m: float                    # effective radius in the transverse direction
    eccentricity_sq: float         # m = 1 - (b/a)^2
    stiffness_n_m1_5: float        # K in Q = K delta^1.5, N/m^1.5
    semi_major_per_cbrt_n_m: float  # a / Q^(1/3), m N^(-1/3)
    semi_minor_per_cbrt_n_m: float  # b / Q^(1/3)
    pressure_per_cbrt_n_pa: float  # p_max / Q^(1/3), Pa N^(-1/3)
    method: str = "exact"

    @property
    def ellipticity(self) -> float:
        """The ellipticity k = a / b."""
        return self.semi_major_per_cbrt_n_m / self.semi_minor_per_cbrt_n_m

    def deflection_m(self, load_n):
        """Contact approach delta = (Q / K)^(2/3), m."""
        return (np.maximum(load_n, 0.0) / self.stiffness_n_m1_5) ** (2.0 / 3.0)

    def load_n(self, deflection_m):
        """Q = K [delta]_+^1.5, N."""
        return self.stiffness_n_m1_5 * np.maximum(deflection_m, 0.0) ** 1.5

    def semi_axes_m(self, load_n):
        """(a, b) semi-axes of the contact ellipse (transverse, rolling), m."""
        c = np.cbrt(np.maximum(load_n, 0.0))
        return self.semi_major_per_cbrt_n_m * c, self.semi_minor_per_cbrt_n_m * c

    def max_pressure_pa(self, load_n):
        """p_max = 3 Q / (2 pi a b), Pa (Hertz peak pressure at the centre of the ellipse)."""
        return self.pressure_per_cbrt_n_pa * np.cbrt(np.maximum(load_n, 0.0))


def reduced_modulus_pa(params: BearingParameters) -> float:
    """E* with 1/E* = (1 - nu^2)/E + (1 - nu^2)/E (ball and race of the same steel), Pa."""
    return params.youngs_modulus_pa / (2.0 * (1.0 - params.poisson_ratio ** 2))


def elliptic_contact(inv_rx_per_m: float, inv_ry_per_m: float, reduced_modulus_pa: float,
                     method: str = "exact") -> tuple[float, float, float, float, float]:
    """Hertz elliptical contact for curvature sums 1/R_x, 1/R_y (1/m) and E* (Pa), per unit load.

    Returns (m, a_1, b_1, p_1, K): m = 1 - (b/a)^2, the semi-axes a_1 >= b_1 (m) and the peak pressure p_1 (Pa)
    at Q = 1 N (they scale as Q^(1/3)), and K (N/m^1.5) in Q = K delta^1.5. Equations in :class:`HertzContact`
    (``"exact"``) or the Brewe-Hamrock approximations (``"brewe-hamrock"``).
    """
    inv_rx, inv_ry, e_star = inv_rx_per_m, inv_ry_per_m, reduced_modulus_pa
    if method == "exact":
        a_coef = 0.5 * min(inv_rx, inv_ry)
        b_coef = 0.5 * max(inv_rx, inv_ry)
        ratio = b_coef / a_coef
        if ratio - 1.0 < 1e-12:
            m = 0.0
            big_k = big_e = math.pi / 2
            kme_over_m = math.pi / 4          # (K - E)/m as m -> 0
        else:
            def curvature_ratio(m_):
                k_, e_ = ellipk(m_), ellipe(m_)
                return (e_ / (1.0 - m_) - k_) / (k_ - e_) - ratio
            # B/A = 1 + 3m/4 + O(m^2) for small m: bracket below the root without evaluating K - E at m ~ 0
            m_low = min(0.5 * (ratio - 1.0), 0.5)
            m = brentq(curvature_ratio, m_low, 1.0 - 1e-15, xtol=1e-17, rtol=1e-15, maxiter=500)
            big_k, big_e = float(ellipk(m)), float(ellipe(m))
            kme_over_m = (big_k - big_e) / m
        a1 = (3.0 * kme_over_m / (2.0 * math.pi * e_star * a_coef)) ** (1.0 / 3.0)   # a at Q = 1 N
        b1 = a1 * math.sqrt(1.0 - m)
        p1 = 3.0 / (2.0 * math.pi * a1 * b1)
        delta1 = p1 * b1 * big_k / e_star
        stiffness = delta1 ** -1.5
    elif method == "brewe-hamrock":
        rx, ry = 1.0 / inv_rx, 1.0 / inv_ry
        alpha_r = ry / rx
        k = alpha_r ** (2.0 / math.pi)
        q = math.pi / 2 - 1.0
        e_int = 1.0 + q / alpha_r
        f_int = math.pi / 2 + q * math.log(alpha_r)
        r_eff = 1.0 / (inv_rx + inv_ry)
        e_prime = 2.0 * e_star
        a1 = (6.0 * k * k * e_int * r_eff / (math.pi * e_prime)) ** (1.0 / 3.0)
        b1 = (6.0 * e_int * r_eff / (math.pi * k * e_prime)) ** (1.0 / 3.0)
        if a1 < b1:
            a1, b1 = b1, a1
        m = 1.0 - (b1 / a1) ** 2
        p1 = 3.0 / (2.0 * math.pi * a1 * b1)
        delta1 = f_int * (9.0 / (2.0 * e_int * r_eff) * (1.0 / (math.pi * k * e_prime)) ** 2) ** (1.0 / 3.0)
        stiffness = delta1 ** -1.5
    else:
        raise ValueError(f"method must be 'exact' or 'brewe-hamrock', not {method!r}")
    return m, a1, b1, p1, stiffness


def hertz_contact(params: BearingParameters, race: str = "inner", method: str = "exact") -> HertzContact:
    """Hertz point contact of one ball with the inner or outer race (see :class:`HertzContact`).

    Inner race: convex radius R (``inner_race_radius_m``) and groove radius f_I D; outer race: concave radius
    R + 2 r and groove radius f_O D. ``method="exact"`` uses the complete elliptic integrals;
    ``method="brewe-hamrock"`` the Brewe-Hamrock (1977) approximations k = (R_y/R_x)^(2/pi),
    E = 1 + (pi/2 - 1) R_x/R_y, K = pi/2 + (pi/2 - 1) ln(R_y/R_x), accurate to a few per cent.
    """
    r = params.ball_radius_m
    if race == "inner":
        race_radius = params.inner_race_radius_m
        conformity = params.inner_groove_conformity
    elif race == "outer":
        race_radius = -(params.inner_race_radius_m + 2.0 * r)
        conformity = params.outer_groove_conformity
    else:
        raise ValueError(f"race must be 'inner' or 'outer', not {race!r}")
    groove = conformity * 2.0 * r
    inv_rx = 1.0 / r + 1.0 / race_radius
    inv_ry = 1.0 / r - 1.0 / groove
    if inv_rx <= 0 or inv_ry <= 0:
        raise ValueError("non-positive curvature sum: the groove or race conforms more closely than the ball")
    m, a1, b1, p1, stiffness = elliptic_contact(inv_rx, inv_ry, reduced_modulus_pa(params), method)
    return HertzContact(race=race, ball_radius_m=r, race_radius_m=race_radius, groove_radius_m=groove,
                        rx_m=1.0 / inv_rx, ry_m=1.0 / inv_ry, eccentricity_sq=m, stiffness_n_m1_5=stiffness,
                        semi_major_per_cbrt_n_m=a1, semi_minor_per_cbrt_n_m=b1, pressure_per_cbrt_n_pa=p1,
                        method=method)


def series_stiffness(k_inner_n_m1_5: float, k_outer_n_m1_5: float) -> float:
    """K of two Hertz contacts in series (same load Q, deflections add): (K_I^(-2/3) + K_O^(-2/3))^(-3/2)."""
    return (k_inner_n_m1_5 ** (-2.0 / 3.0) + k_outer_n_m1_5 ** (-2.0 / 3.0)) ** -1.5


def ball_stiffness(params: BearingParameters) -> float:
    """Load-deflection constant of one ball between the races, Q = K delta^1.5, N/m^1.5."""
    return series_stiffness(hertz_contact(params, "inner").stiffness_n_m1_5,
                            hertz_contact(params, "outer").stiffness_n_m1_5)


def ball_ball_stiffness(params: BearingParameters) -> float:
    """Hertz constant K (N/m^1.5) of two balls of radius r in contact: equal curvatures 2/r in both directions."""
    r = params.ball_radius_m
    return elliptic_contact(2.0 / r, 2.0 / r, reduced_modulus_pa(params))[-1]
