"""The rotor-race contact of a touchdown: the force between the journal and the bore of the inner race, the bearing's
support, and the friction at the contact (docs/drop.md "Contact law").

The rotor's journal (radius r_j) sits in the bore of the inner race (radius R - d = r_j + c). Three bodies deflect in
series under the contact force W between the journal and the fixed frame:

- the journal-bore line contact, Palmgren's approach of a line contact of length L between steel bodies,
  delta_line = 3.84e-5 W^0.9 / L^0.8 (mm, N, mm; Palmgren 1959, as given in Harris & Kotzalas, *Rolling Bearing
  Analysis*, line contact deflection), L the race width (the journal sleeve is wider);
- the bearing itself: the bore under the rotor moves by the compression of the ball under the load,
  u_0 = (Q_0(W) / K)^(2/3) + P_d / 2, with Q_0 the load of that ball from the load distribution
  (:func:`.load_distribution.load_table`, which includes the ring's bending between the balls: at 4 kN on
  bearing A u_0 is 25 um while the race's rigid translation e is 4.4 um) and K the ball's Hertz constant;
- the support (housing and mount): a spring k_s (``support_stiffness_n_m``) beside a dashpot c_s
  (``support_damping_n_s_m``) between the housing and the frame.

The first two make the bearing's load-deflection delta_b(W) = delta_line(W) + u_0(W), tabled once per bearing
(:func:`contact_law`) on a log grid of W and inverted by linear interpolation: W(delta_b), with the stored energy
E(delta_b) (exact for the piecewise linear W). With the journal centre at r and the housing (the bearing centre)
displaced by u, both from the frame's bearing centre, delta_b = |r - u| - c (:func:`bearing_force_n`). The rotor
drop integrates the housing's motion (:mod:`bearing_ros.rotor.dynamics`). Seen from the frame without the housing
(the node's position input: the AMB's sensors measure r, not u), the static chain is
delta(W) = delta_b(W) + W / k_s with delta = |r| - c (:func:`static_contact_force_n`; the monitor's form,
:func:`estimated_contact_force_n`). Below 1 N, the load table's
lowest force, u_0 is continued as the Hertz power W^(2/3).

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

#: points of the contact law's tables (W = 0, then :data:`LAW_MIN_FORCE_N` to :data:`LAW_MAX_FORCE_N` log spaced)
LAW_POINTS = 241
LAW_MIN_FORCE_N = 1e-6
LAW_MAX_FORCE_N = 2e5
#: the load table's lowest force: below it u_0 follows the Hertz power W^(2/3)
HERTZ_CONTINUATION_FORCE_N = 1.0
#: Palmgren's line-contact approach in mm for W in N and L in mm: 3.84e-5 W^0.9 / L^0.8
PALMGREN_COEFFICIENT = 3.84e-5

CONTACT_LAW = RecordType('ContactLaw', [
    ('force_n', np.float64, LAW_POINTS),            # the table's forces, increasing, force_n[0] = 0
    ('bearing_delta_m', np.float64, LAW_POINTS),    # delta_b(W): line contact + bearing
    ('bearing_slope_n_m', np.float64, LAW_POINTS),  # dW/ddelta_b of the segment starting at each point
    ('bearing_energy_j', np.float64, LAW_POINTS),   # energy stored in line contact and bearing at each point
    ('static_delta_m', np.float64, LAW_POINTS),     # delta_b(W) + W / k_s
    ('static_slope_n_m', np.float64, LAW_POINTS),
    ('support_stiffness_n_m', np.float64), ('support_damping_n_s_m', np.float64), ('housing_mass_kg', np.float64)])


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


def bearing_deflection_table(params: BearingParameters) -> tuple[np.ndarray, np.ndarray]:
    """(W, delta_b(W)) of the line contact and the bearing in series, N and m, W = 0 first."""
    forces = np.concatenate([[0.0], np.geomspace(LAW_MIN_FORCE_N, LAW_MAX_FORCE_N, LAW_POINTS - 1)])
    delta = palmgren_line_deflection_m(forces, contact_length_m(params)) + bearing_deflection_m(params, forces)
    delta[0] = 0.0
    return forces, delta


def _slopes(forces: np.ndarray, delta: np.ndarray) -> np.ndarray:
    if not np.all(np.diff(delta) > 0.0):
        raise ValueError("the contact law's deflection must grow with the force")
    slope = np.empty_like(forces)
    slope[:-1] = np.diff(forces) / np.diff(delta)
    slope[-1] = slope[-2]                             # beyond the table (2e5 N): the last segment's stiffness
    return slope


def contact_law(params: BearingParameters):
    """The :data:`CONTACT_LAW` record of ``params`` (a holder of one record, :class:`.jit.RecordType`)."""
    forces, delta_b = bearing_deflection_table(params)
    delta_s = delta_b + forces / params.support_stiffness_n_m
    energy = np.concatenate([[0.0], np.cumsum(0.5 * (forces[1:] + forces[:-1]) * np.diff(delta_b))])
    holder = CONTACT_LAW.new()
    for name, value in (('force_n', forces), ('bearing_delta_m', delta_b),
                        ('bearing_slope_n_m', _slopes(forces, delta_b)), ('bearing_energy_j', energy),
                        ('static_delta_m', delta_s),
                        ('static_slope_n_m', _slopes(forces, delta_s))):
        CONTACT_LAW.set(holder, name, value if COMPILED else value.tolist())
    for name in ('support_stiffness_n_m', 'support_damping_n_s_m', 'housing_mass_kg'):
        CONTACT_LAW.set(holder, name, float(getattr(params, name)))
    return holder


@jit(inline=True)
def _interpolate(deltas, slopes, forces, delta_m):
    """(W, dW/ddelta) of the piecewise linear law (``deltas``, ``forces``, ``slopes``) at ``delta_m`` (0 at or
    below 0)."""
    if not delta_m > 0.0:
        return 0.0, 0.0
    i = bisect_right(deltas, delta_m) - 1
    return forces[i] + slopes[i] * (delta_m - deltas[i]), slopes[i]


@jit(inline=True)
def bearing_force_n(law, delta_m):
    """W(delta_b) of the line contact and the bearing at their deflection ``delta_m`` = |r - u| - c (m), N, and the
    stiffness there, N/m; 0 out of contact."""
    return _interpolate(law.bearing_delta_m, law.bearing_slope_n_m, law.force_n, delta_m)


@jit(inline=True)
def bearing_energy_j(law, delta_m):
    """Energy stored in the line contact and the bearing at deflection ``delta_m``, J (the exact integral of W)."""
    if not delta_m > 0.0:
        return 0.0
    i = bisect_right(law.bearing_delta_m, delta_m) - 1
    x = delta_m - law.bearing_delta_m[i]
    return law.bearing_energy_j[i] + law.force_n[i] * x + 0.5 * law.bearing_slope_n_m[i] * x * x


@jit(inline=True)
def static_contact_force_n(law, delta_m):
    """W of the whole chain at rest (line contact, bearing and support spring in series) at the journal's
    penetration ``delta_m`` = |r| - c from the frame's bearing centre (m), N, and the chain's stiffness, N/m."""
    return _interpolate(law.static_delta_m, law.static_slope_n_m, law.force_n, delta_m)


@jit(inline=True)
def estimated_contact_force_n(static_delta_m, static_slope_n_m, force_n, delta_m):
    """The contact force seen from the frame (the node's position input: r from the AMB's sensors, not the
    housing's u), N: the static chain of the law (its ``static_delta_m``, ``static_slope_n_m`` and ``force_n``
    tables: line contact, bearing and support spring in series) at the penetration ``delta_m`` = |r| - c; 0 out of
    contact. The tables are passed as arrays so that the monitor can hold them in its configuration record. The
    support's dashpot is left out: in a drop's impacts (about a millisecond) the housing's mass, not its dashpot,
    carries the difference from the static chain, and the series reduction c_s (k / k_s)^2 delta' made the estimate
    worse (docs/drop.md "Position input")."""
    return _interpolate(static_delta_m, static_slope_n_m, force_n, delta_m)[0]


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


def penetration_m(params: BearingParameters, force_n: float) -> float:
    """delta(W) of the static chain at one force, m: line contact + bearing + W / k_s (for the docs and tests)."""
    w = float(force_n)
    if not math.isfinite(w) or w < 0.0:
        raise ValueError(f"force_n must be a finite force >= 0 N, not {force_n!r}")
    return float(palmgren_line_deflection_m(w, contact_length_m(params)) + bearing_deflection_m(params, w)[0]
                 + w / params.support_stiffness_n_m)
