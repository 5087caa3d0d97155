"""The rotor-race contact of a touchdown: the normal force W(delta, delta_dot) of the journal pressed into the bore of
the inner race, and the friction at that contact (docs/drop.md "Contact law").

The rotor's journal (radius r_j) sits in the bore of the inner race (radius R - d = r_j + c). With its centre at r
from the bearing centre the penetration is delta = |r| - c. Between the journal and the fixed frame three bodies
deflect in series under the same force W:

- the journal-bore line contact, Palmgren's approach of a line contact of length L between steel bodies,
  delta_line = 3.84e-5 W^0.9 / L^0.8 (mm, N, mm; Palmgren 1959, as given in Harris & Kotzalas, *Rolling Bearing
  Analysis*, line contact deflection), L the race width (the journal sleeve is wider);
- the bearing itself: the bore under the rotor moves by the compression of the ball under the load,
  u_0 = (Q_0(W) / K)^(2/3) + P_d / 2, with Q_0 the load of that ball from the load distribution
  (:func:`.load_distribution.load_table`, which includes the ring's bending between the balls: at 4 kN on
  bearing A u_0 is 25 um while the race's rigid translation e is 4.4 um) and K the ball's Hertz constant;
- the support (housing and mount): W / k_s, with ``support_stiffness_n_m``.

So delta(W) = delta_line(W) + u_0(W) + W / k_s, tabled once per bearing (:func:`contact_law`) on a log grid of W and
inverted by linear interpolation: W_el(delta), the elastic force, with the chain's stiffness k(delta) = dW_el/ddelta
(the slope of the segment) and the elastic energy stored, E(delta) = integral of W_el (exact for the piecewise linear
W_el). Below 1 N, the load table's lowest force, u_0 is continued as the Hertz power W^(2/3).

Damping: the support's dashpot c_s (``support_damping_n_s_m``) sits beside k_s. In the series chain the support
deflects at k(delta) / k_s of the total rate, so the dashpot dissipates c_s (k / k_s)^2 delta_dot^2 (first order in
c_s w / k_s, the chain's impedance k_chain + i w c_s (k_chain / k_s)^2): W = W_el(delta) + c_s (k / k_s)^2 delta_dot,
clamped at 0 (a contact does not pull). As the chain's stiffness vanishes with W (Hertz), the force starts from zero
at first touch without a jump.

Friction (:func:`rotor_race_traction`): Coulomb mu W against the slip velocity at the contact, regularised linearly
below a small slip speed.
"""
from __future__ import annotations

import math

import numpy as np

from .contact import ball_stiffness
from .jit import COMPILED, RecordType, bisect_right, jit
from .load_distribution import load_table
from .parameters import BearingParameters

#: points of the contact law table (W from :data:`LAW_MIN_FORCE_N` to :data:`LAW_MAX_FORCE_N`, log spaced, and W = 0)
LAW_POINTS = 241
LAW_MIN_FORCE_N = 1e-6
LAW_MAX_FORCE_N = 2e5
#: the load table's lowest force: below it u_0 follows the Hertz power W^(2/3)
HERTZ_CONTINUATION_FORCE_N = 1.0
#: Palmgren's line-contact approach in mm for W in N and L in mm: 3.84e-5 W^0.9 / L^0.8
PALMGREN_COEFFICIENT = 3.84e-5

CONTACT_LAW = RecordType('ContactLaw', [
    ('delta_m', np.float64, LAW_POINTS),          # penetration at the table's forces, increasing, delta_m[0] = 0
    ('force_n', np.float64, LAW_POINTS),          # W_el at those penetrations, force_n[0] = 0
    ('slope_n_m', np.float64, LAW_POINTS),        # dW_el/ddelta of the segment starting at each point
    ('energy_j', np.float64, LAW_POINTS),         # elastic energy stored at each point
    ('support_stiffness_n_m', np.float64), ('support_damping_n_s_m', np.float64)])


def palmgren_line_deflection_m(force_n, length_m):
    """Approach of a steel line contact of length ``length_m`` under ``force_n``, m (Palmgren)."""
    force = np.maximum(np.asarray(force_n, dtype=float), 0.0)
    return PALMGREN_COEFFICIENT * force ** 0.9 / (length_m * 1e3) ** 0.8 * 1e-3


def bearing_deflection_m(params: BearingParameters, force_n) -> np.ndarray:
    """u_0(W): the bore's displacement under the rotor, the compression of the loaded ball (Q_0 / K)^(2/3) plus half
    the internal clearance, m; below 1 N continued as the Hertz power of W."""
    table = load_table(params)
    stiffness = ball_stiffness(params)
    forces = np.atleast_1d(np.asarray(force_n, dtype=float))
    out = np.empty_like(forces)
    floor = HERTZ_CONTINUATION_FORCE_N
    u_floor = (table.ball_loads(floor)[0] / stiffness) ** (2.0 / 3.0)
    for i, w in enumerate(forces):
        if w >= floor:
            out[i] = (table.ball_loads(float(w))[0] / stiffness) ** (2.0 / 3.0)
        else:
            out[i] = u_floor * (max(w, 0.0) / floor) ** (2.0 / 3.0)
    return out + 0.5 * params.internal_clearance_m


def contact_length_m(params: BearingParameters) -> float:
    """Length of the journal-bore line contact: the narrower of the race and the journal sleeve, m."""
    return min(params.inner_race_width_m, params.journal_width_m)


def penetration_table(params: BearingParameters) -> tuple[np.ndarray, np.ndarray]:
    """(W, delta(W)) of the series chain line contact + bearing + support, N and m, W = 0 first."""
    forces = np.concatenate([[0.0], np.geomspace(LAW_MIN_FORCE_N, LAW_MAX_FORCE_N, LAW_POINTS - 1)])
    delta = (palmgren_line_deflection_m(forces, contact_length_m(params)) + bearing_deflection_m(params, forces)
             + forces / params.support_stiffness_n_m)
    delta[0] = 0.0
    return forces, delta


def contact_law(params: BearingParameters):
    """The :data:`CONTACT_LAW` record of ``params`` (a holder of one record, :class:`.jit.RecordType`)."""
    forces, delta = penetration_table(params)
    if not np.all(np.diff(delta) > 0.0):
        raise ValueError("the contact law's penetration must grow with the force")
    slope = np.empty_like(forces)
    slope[:-1] = np.diff(forces) / np.diff(delta)
    slope[-1] = slope[-2]                             # beyond the table (2e5 N): the last segment's stiffness
    energy = np.concatenate([[0.0], np.cumsum(0.5 * (forces[1:] + forces[:-1]) * np.diff(delta))])
    holder = CONTACT_LAW.new()
    for name, value in (('delta_m', delta), ('force_n', forces), ('slope_n_m', slope), ('energy_j', energy)):
        CONTACT_LAW.set(holder, name, value if COMPILED else value.tolist())
    CONTACT_LAW.set(holder, 'support_stiffness_n_m', float(params.support_stiffness_n_m))
    CONTACT_LAW.set(holder, 'support_damping_n_s_m', float(params.support_damping_n_s_m))
    return holder


@jit(inline=True)
def _segment(law, delta_m):
    """Index of the table segment holding ``delta_m`` (> 0); the last point for beyond the table."""
    return bisect_right(law.delta_m, delta_m) - 1


@jit(inline=True)
def elastic_force_n(law, delta_m):
    """W_el(delta), N (0 for delta <= 0), and the chain's stiffness there, N/m."""
    if not delta_m > 0.0:
        return 0.0, 0.0
    i = _segment(law, delta_m)
    slope = law.slope_n_m[i]
    return law.force_n[i] + slope * (delta_m - law.delta_m[i]), slope


@jit(inline=True)
def contact_force_n(law, delta_m, delta_rate_m_s):
    """The normal force of the contact law (module docstring) at penetration ``delta_m`` (m) and its rate (m/s):
    (W, W_el), N: W = max(W_el(delta) + c_s (k(delta) / k_s)^2 delta_dot, 0), both 0 out of contact."""
    w_el, stiffness = elastic_force_n(law, delta_m)
    if w_el <= 0.0:
        return 0.0, 0.0
    share = stiffness / law.support_stiffness_n_m
    w = w_el + law.support_damping_n_s_m * share * share * delta_rate_m_s
    return (w if w > 0.0 else 0.0), w_el


@jit(inline=True)
def elastic_energy_j(law, delta_m):
    """Energy stored in the chain at penetration ``delta_m``, J: the integral of W_el from 0 (exact)."""
    if not delta_m > 0.0:
        return 0.0
    i = _segment(law, delta_m)
    x = delta_m - law.delta_m[i]
    return law.energy_j[i] + law.force_n[i] * x + 0.5 * law.slope_n_m[i] * x * x


@jit(inline=True)
def rotor_race_traction(normal_force_n, friction, slip_speed_m_s, regularisation_speed_m_s):
    """Friction force along the slip at the rotor-race contact, N: Coulomb mu W in the direction of the slip velocity
    (the force the race feels; the rotor feels its opposite), linear in the slip below ``regularisation_speed_m_s``:
    mu W clamp(v_slip / v_reg, -1, 1)."""
    ratio = slip_speed_m_s / regularisation_speed_m_s
    if ratio > 1.0:
        ratio = 1.0
    elif ratio < -1.0:
        ratio = -1.0
    return friction * normal_force_n * ratio


def law_stiffness_n_m(law_holder, force_n: float) -> float:
    """The chain's stiffness dW/ddelta at the force ``force_n`` (N), N/m (for the docs and tests)."""
    law = CONTACT_LAW.record(law_holder)
    forces = np.asarray(CONTACT_LAW.get(law_holder, 'force_n'))
    i = int(np.clip(np.searchsorted(forces, force_n, side='right') - 1, 0, len(forces) - 1))
    return float(law.slope_n_m[i])


def penetration_m(params: BearingParameters, force_n: float) -> float:
    """delta(W) of the chain at one force, m (the table's own formula, for the docs and tests)."""
    w = float(force_n)
    if not math.isfinite(w) or w < 0.0:
        raise ValueError(f"force_n must be a finite force >= 0 N, not {force_n!r}")
    return float(palmgren_line_deflection_m(w, contact_length_m(params)) + bearing_deflection_m(params, w)[0]
                 + w / params.support_stiffness_n_m)
