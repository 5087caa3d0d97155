"""Equations of motion of the rotor drop and their stepping, in the numba subset (:mod:`bearing_ros.model.jit`).

Coordinates (docs/drop.md "Equations of motion"): the centre of mass at (x, y) in the bearing planes, the tilts
alpha (about x) and beta (about y), the spin angle psi; a point of the axis at axial position z is at
(x + z beta, y - z alpha). With the unbalance U = m_u e at axial position z_u and angle psi (the limit of a point mass
m_u -> 0 at radius e with U fixed), Lagrange's equations are

    d_k q_k'' + b_k psi'' = Q_k - b_k' psi'^2        k = x, y, alpha, beta;  d = (M, M, I_t, I_t)
    I_p psi'' + sum_k b_k q_k'' = Q_psi

with b = (-U sin psi, U cos psi, -z_u U cos psi, -z_u U sin psi), b' = db/dpsi; the arrow-shaped mass matrix is
solved in closed form (in :func:`rates`). The generalised forces Q hold gravity and a static side load F_s
(M g + F_s; on the unbalance U g . (-sin psi, cos psi) on psi), the gyroscopic moments
(Q_alpha -= I_p psi' beta', Q_beta += I_p psi' alpha': the linear rigid rotor's, which do no work), the AMBs (a PD
force per AMB plane plus the weight share, until the failure, then the residual fraction), the drive torque, and at
each bearing plane the rotor-race contact: the force W(delta_b) of the line contact and the bearing
(:func:`bearing_ros.model.rotor_contact.bearing_force_n`) inwards along n = (r - u) / |r - u| and the friction along
t = (-n_y, n_x), with the moment r_j F_t on the spin. The kinetic energy is
T = sum_k d_k q_k'^2 / 2 + psi' sum_k b_k q_k' + I_p psi'^2 / 2.

Each bearing sits in a housing of mass m_h (``housing_mass_kg``) at u from its place, on the support's spring k_s and
dashpot c_s to the frame: m_h u'' = W n - F_t t - k_s u - c_s u'. The bearing's deflection is
delta_b = |r - u| - c, c the rotor clearance after thermal growth.

Friction at bearing plane p: the slip velocity of the journal surface over the bore is
v_slip = (w r_j + (v - u') . t) - Omega R_b. The race model (:func:`bearing_ros.model.transient.advance`) takes the
race step's mean W and W-weighted sync speed and drives the race with Coulomb friction mu W while it is below sync,
brakes it with mu W above, and holds it locked at sync with the traction the bearing needs. The rotor feels the
opposite of that same friction, over each race step (:func:`race_step`): +-mu W while the race slides; while it is
locked, the energy the race took over the last race step (its heat and kinetic energy) plus what the rotor's
friction still owes it, shared over the next step in proportion to W and never above mu W. Where the race model
does not step the race (a race held at a fixed speed; a race at rest under a journal surface running backwards) the
friction is Coulomb against the instantaneous slip, regularised below ``regularisation_speed_m_s``
(:func:`.rotor_contact.rotor_race_traction`).

Stepping: classical Runge-Kutta 4 at a fixed step h for the rotor's 10 states and the integrals the energy balance and
the races need (impulse, W-weighted contact surface speed, damper work, contact heat, work into each race, AMB and
drive work); every ``race_substeps`` steps the races advance by the same functions as bearing_node's loop:
:func:`.transient.advance` with the macro step's mean W and W-weighted sync speed, then
:func:`.transient.heat_network_step` with the heat the race made and the contact heat of the step, and the rotor
clearance after thermal growth :func:`.thermal.rotor_clearance_m`. Within a macro step the race speed is taken as
Omega_0 + Omega_0' t. The contact law is C^1 at first touch (W ~ delta^1.5), so the fixed step needs no restart
there; contact and lift-off times are located in the step by cubic Hermite interpolation of delta_b for the
record. The step's error is measured (docs/drop.md "Integrator").
"""
from __future__ import annotations

import math

import numpy as np

from bearing_ros.model.jit import RecordType, jit
from bearing_ros.model.rotor_contact import bearing_energy_j, bearing_force_n, rotor_race_traction
from bearing_ros.model.thermal import NODE_COUNT, internal_clearance_m, rotor_clearance_m
from bearing_ros.model.transient import advance, heat_network_step

PLANE_COUNT = 2
# --- the integrated vector y ---------------------------------------------------------------------------------
X, Y, ALPHA, BETA, PSI = range(5)
VEL = 5                                     # y[VEL + k]: the rate of coordinate k
HOUSING = 10                                # y[HOUSING + 4 p ...]: u_x, u_y, u_x', u_y' of the housing at plane p
IMPULSE = 18                                # y[IMPULSE + p]: integral of W at plane p, N s
SURFACE_W = 20                              # integral of W (w r_j + (v - u') . t), N m
DAMPING = 22                                # work of the support dampers, J
CONTACT_HEAT = 24                           # heat at the rotor-race contact, J
RACE_WORK = 26                              # work of the friction on the race (rotor side), J
AMB_WORK = 28                               # work of the AMBs on the rotor, J
DRIVE_WORK = 29                             # work of the drive torque, J
NY = 30

#: event kinds
CONTACT, LIFT_OFF = 1, 0

DROP_CONFIG = RecordType('DropConfig', [
    ('mass_kg', np.float64), ('transverse_inertia_kg_m2', np.float64), ('polar_inertia_kg_m2', np.float64),
    ('plane_z_m', np.float64, PLANE_COUNT), ('journal_radius_m', np.float64, PLANE_COUNT),
    ('bore_radius_m', np.float64, PLANE_COUNT), ('friction', np.float64, PLANE_COUNT),
    ('race_inertia_kg_m2', np.float64, PLANE_COUNT),
    ('amb_z_m', np.float64, PLANE_COUNT), ('amb_stiffness_n_m', np.float64), ('amb_damping_n_s_m', np.float64),
    ('amb_bias_x_n', np.float64, PLANE_COUNT), ('amb_bias_y_n', np.float64, PLANE_COUNT),
    ('fail_time_s', np.float64), ('residual_fraction', np.float64),
    ('gravity_x_m_s2', np.float64), ('gravity_y_m_s2', np.float64), ('load_x_n', np.float64), ('load_y_n', np.float64),
    ('unbalance_kg_m', np.float64), ('unbalance_z_m', np.float64), ('drive_torque_n_m', np.float64),
    ('regularisation_speed_m_s', np.float64), ('step_s', np.float64), ('race_substeps', np.int64),
    ('sample_every', np.int64)])

#: one bearing plane: the race's inputs over the macro step, its lock traction, thermal state and contact status
PLANE_STATE = RecordType('DropPlane', [
    ('race_held', np.bool_), ('held_speed_rad_s', np.float64),
    ('macro_start_s', np.float64), ('race_speed0_rad_s', np.float64), ('race_accel0_rad_s2', np.float64),
    ('locked', np.bool_), ('stepped', np.bool_), ('traction_ratio', np.float64), ('race_energy_j', np.float64),
    ('impulse0_n_s', np.float64), ('surface_w0', np.float64), ('contact_heat0_j', np.float64),
    ('temperature_k', np.float64, NODE_COUNT), ('thermal_step_factors', np.float64, 10),
    ('clearance_m', np.float64), ('internal_clearance_m', np.float64), ('min_internal_clearance_m', np.float64),
    ('penetration_m', np.float64), ('penetration_rate_m_s', np.float64), ('in_contact', np.bool_),
    ('contact_force_n', np.float64), ('sync_speed_rad_s', np.float64), ('contact_heat_rate_w', np.float64)])

ROTOR_STATE = RecordType('DropRotor', [
    ('time_s', np.float64), ('steps', np.int64), ('y', np.float64, NY), ('k1', np.float64, NY),
    ('k2', np.float64, NY), ('k3', np.float64, NY), ('k4', np.float64, NY), ('stage', np.float64, NY)])

#: one output sample: the rotor, then per plane (index p of every length-2 field)
DROP_SAMPLE = RecordType('DropSample', [
    ('time_s', np.float64), ('spin_speed_rad_s', np.float64), ('spin_angle_rad', np.float64),
    ('position_x_m', np.float64, PLANE_COUNT), ('position_y_m', np.float64, PLANE_COUNT),
    ('velocity_x_m_s', np.float64, PLANE_COUNT), ('velocity_y_m_s', np.float64, PLANE_COUNT),
    ('housing_x_m', np.float64, PLANE_COUNT), ('housing_y_m', np.float64, PLANE_COUNT),
    ('penetration_m', np.float64, PLANE_COUNT), ('contact_force_n', np.float64, PLANE_COUNT),
    ('friction_force_n', np.float64, PLANE_COUNT), ('slip_speed_m_s', np.float64, PLANE_COUNT),
    ('whirl_speed_rad_s', np.float64, PLANE_COUNT), ('race_speed_rad_s', np.float64, PLANE_COUNT),
    ('sync_speed_rad_s', np.float64, PLANE_COUNT), ('race_locked', np.uint8, PLANE_COUNT),
    ('heat_rate_w', np.float64, PLANE_COUNT), ('contact_heat_rate_w', np.float64, PLANE_COUNT),
    ('temperature_k', np.float64, PLANE_COUNT * NODE_COUNT),
    ('internal_clearance_m', np.float64, PLANE_COUNT), ('rotor_clearance_m', np.float64, PLANE_COUNT),
    ('mechanical_energy_j', np.float64), ('damping_j', np.float64, PLANE_COUNT),
    ('contact_heat_j', np.float64, PLANE_COUNT), ('race_work_j', np.float64, PLANE_COUNT),
    ('bearing_heat_j', np.float64, PLANE_COUNT),
    ('race_kinetic_j', np.float64, PLANE_COUNT), ('amb_work_j', np.float64), ('drive_work_j', np.float64)])

DROP_EVENT = RecordType('DropEvent', [('time_s', np.float64), ('plane', np.int64), ('kind', np.int64),
                                      ('normal_speed_m_s', np.float64)])


@jit(inline=True)
def plane_kinematics(cfg, y, p):
    """Position and velocity of the axis at bearing plane ``p``: (x, y, vx, vy), m and m/s."""
    z = cfg.plane_z_m[p]
    return (y[X] + z * y[BETA], y[Y] - z * y[ALPHA], y[VEL + X] + z * y[VEL + BETA],
            y[VEL + Y] - z * y[VEL + ALPHA])


@jit(inline=True)
def unbalance_terms(cfg, psi):
    """The unbalance's mass-matrix column b_k (x, y, alpha, beta) and its derivative db_k/dpsi."""
    u = cfg.unbalance_kg_m
    zu = cfg.unbalance_z_m
    s = math.sin(psi)
    c = math.cos(psi)
    return (-u * s, u * c, -zu * u * c, -zu * u * s), (-u * c, -u * s, zu * u * s, -zu * u * c)


@jit(inline=True)
def race_speed_at(plane, t_s):
    """The race speed at ``t_s`` within the macro step (held, or Omega_0 + Omega_0' (t - t_0)), rad/s."""
    if plane.race_held:
        return plane.held_speed_rad_s
    return plane.race_speed0_rad_s + plane.race_accel0_rad_s2 * (t_s - plane.macro_start_s)


@jit(inline=True)
def contact_traction(cfg, plane, p, w, slip):
    """The friction on the race along t at plane ``p`` (the rotor feels its opposite), N: while the race model steps
    the race, ``traction_ratio`` mu W (the race model's Coulomb drive, +-1, or the locked race's need, never above
    1: :func:`race_step`); else (a held race, or a race at rest under a journal surface running backwards)
    Coulomb against the instantaneous slip, regularised (:func:`.rotor_contact.rotor_race_traction`)."""
    if plane.stepped:
        return plane.traction_ratio * cfg.friction[p] * w
    return rotor_race_traction(w, cfg.friction[p], slip, cfg.regularisation_speed_m_s)


@jit
def rates(cfg, planes, laws, t_s, y, dy):
    """dy/dt of the drop at time ``t_s`` into ``dy`` (module docstring)."""
    psi = y[PSI]
    spin = y[VEL + PSI]
    mass = cfg.mass_kg
    it = cfg.transverse_inertia_kg_m2
    ip = cfg.polar_inertia_kg_m2
    qx = mass * cfg.gravity_x_m_s2 + cfg.load_x_n
    qy = mass * cfg.gravity_y_m_s2 + cfg.load_y_n
    qa = -ip * spin * y[VEL + BETA]
    qb = ip * spin * y[VEL + ALPHA]
    qpsi = cfg.drive_torque_n_m + cfg.unbalance_kg_m * (-cfg.gravity_x_m_s2 * math.sin(psi)
                                                        + cfg.gravity_y_m_s2 * math.cos(psi))
    # AMBs
    amb_power = 0.0
    scale = 1.0 if t_s < cfg.fail_time_s else cfg.residual_fraction
    if scale != 0.0:
        for a in range(PLANE_COUNT):
            z = cfg.amb_z_m[a]
            ax = y[X] + z * y[BETA]
            ay = y[Y] - z * y[ALPHA]
            avx = y[VEL + X] + z * y[VEL + BETA]
            avy = y[VEL + Y] - z * y[VEL + ALPHA]
            fx = scale * (cfg.amb_bias_x_n[a] - cfg.amb_stiffness_n_m * ax - cfg.amb_damping_n_s_m * avx)
            fy = scale * (cfg.amb_bias_y_n[a] - cfg.amb_stiffness_n_m * ay - cfg.amb_damping_n_s_m * avy)
            qx += fx
            qy += fy
            qa -= z * fy
            qb += z * fx
            amb_power += fx * avx + fy * avy
    # rotor-race contacts and the housings
    for p in range(PLANE_COUNT):
        plane = planes[p]
        law = laws[p]
        h = HOUSING + 4 * p
        px, py, vx, vy = plane_kinematics(cfg, y, p)
        rx = px - y[h]
        ry = py - y[h + 1]
        dist = math.sqrt(rx * rx + ry * ry)
        delta = dist - plane.clearance_m
        w = 0.0
        surface = 0.0
        traction = 0.0
        slip = 0.0
        omega = 0.0
        fx = 0.0
        fy = 0.0
        if delta > 0.0:
            nx = rx / dist
            ny = ry / dist
            v_t = -(vx - y[h + 2]) * ny + (vy - y[h + 3]) * nx
            w, _stiffness = bearing_force_n(law, delta)
            surface = spin * cfg.journal_radius_m[p] + v_t
            omega = race_speed_at(plane, t_s)
            slip = surface - omega * cfg.bore_radius_m[p]
            traction = contact_traction(cfg, plane, p, w, slip)
            fx = -w * nx + traction * ny           # on the rotor: -W n - F t, t = (-n_y, n_x)
            fy = -w * ny - traction * nx
            z = cfg.plane_z_m[p]
            qx += fx
            qy += fy
            qa -= z * fy
            qb += z * fx
            qpsi -= cfg.journal_radius_m[p] * traction
        ks = law.support_stiffness_n_m
        cs = law.support_damping_n_s_m
        mh = law.housing_mass_kg
        dy[h] = y[h + 2]
        dy[h + 1] = y[h + 3]
        dy[h + 2] = (-fx - ks * y[h] - cs * y[h + 2]) / mh
        dy[h + 3] = (-fy - ks * y[h + 1] - cs * y[h + 3]) / mh
        dy[IMPULSE + p] = w
        dy[SURFACE_W + p] = w * surface
        dy[DAMPING + p] = cs * (y[h + 2] * y[h + 2] + y[h + 3] * y[h + 3])
        dy[CONTACT_HEAT + p] = traction * slip
        dy[RACE_WORK + p] = traction * omega * cfg.bore_radius_m[p]
    dy[AMB_WORK] = amb_power
    dy[DRIVE_WORK] = cfg.drive_torque_n_m * spin
    # the arrow-shaped mass matrix, solved in closed form
    b, db = unbalance_terms(cfg, psi)
    r0 = qx - db[0] * spin * spin
    r1 = qy - db[1] * spin * spin
    r2 = qa - db[2] * spin * spin
    r3 = qb - db[3] * spin * spin
    schur = ip - (b[0] * b[0] + b[1] * b[1]) / mass - (b[2] * b[2] + b[3] * b[3]) / it
    psi_acc = (qpsi - (b[0] * r0 + b[1] * r1) / mass - (b[2] * r2 + b[3] * r3) / it) / schur
    for k in range(5):
        dy[k] = y[VEL + k]
    dy[VEL + X] = (r0 - b[0] * psi_acc) / mass
    dy[VEL + Y] = (r1 - b[1] * psi_acc) / mass
    dy[VEL + ALPHA] = (r2 - b[2] * psi_acc) / it
    dy[VEL + BETA] = (r3 - b[3] * psi_acc) / it
    dy[VEL + PSI] = psi_acc


@jit(inline=True)
def bearing_deflection_m(cfg, planes, y, p):
    """delta_b = |r - u| - c at plane ``p`` (m) and the rate of |r - u| (m/s)."""
    px, py, vx, vy = plane_kinematics(cfg, y, p)
    h = HOUSING + 4 * p
    rx = px - y[h]
    ry = py - y[h + 1]
    dist = math.sqrt(rx * rx + ry * ry)
    rate = (rx * (vx - y[h + 2]) + ry * (vy - y[h + 3])) / dist if dist > 0.0 else 0.0
    return dist - planes[p].clearance_m, rate


@jit
def mechanical_energy_j(cfg, planes, laws, y):
    """The rotor's kinetic energy and potential energy in gravity (from the centre), the energy stored in the
    contacts and supports, and the housings' kinetic energy, J."""
    b, _ = unbalance_terms(cfg, y[PSI])
    spin = y[VEL + PSI]
    kinetic = 0.5 * (cfg.mass_kg * (y[VEL + X] ** 2 + y[VEL + Y] ** 2)
                     + cfg.transverse_inertia_kg_m2 * (y[VEL + ALPHA] ** 2 + y[VEL + BETA] ** 2)
                     + cfg.polar_inertia_kg_m2 * spin * spin)
    kinetic += spin * (b[0] * y[VEL + X] + b[1] * y[VEL + Y] + b[2] * y[VEL + ALPHA] + b[3] * y[VEL + BETA])
    gx = cfg.gravity_x_m_s2
    gy = cfg.gravity_y_m_s2
    potential = (-cfg.mass_kg * (gx * y[X] + gy * y[Y]) - cfg.load_x_n * y[X] - cfg.load_y_n * y[Y]
                 - cfg.unbalance_kg_m * (gx * math.cos(y[PSI]) + gy * math.sin(y[PSI])))
    stored = 0.0
    for p in range(PLANE_COUNT):
        law = laws[p]
        h = HOUSING + 4 * p
        delta, _rate = bearing_deflection_m(cfg, planes, y, p)
        stored += bearing_energy_j(law, delta)
        stored += 0.5 * law.support_stiffness_n_m * (y[h] * y[h] + y[h + 1] * y[h + 1])
        stored += 0.5 * law.housing_mass_kg * (y[h + 2] * y[h + 2] + y[h + 3] * y[h + 3])
    return kinetic + potential + stored


@jit
def rk4_step(cfg, planes, laws, st):
    """One classical Runge-Kutta step of length ``cfg.step_s`` of ``st.y``."""
    h = cfg.step_s
    t = st.time_s
    y = st.y
    s = st.stage
    rates(cfg, planes, laws, t, y, st.k1)
    for i in range(NY):
        s[i] = y[i] + 0.5 * h * st.k1[i]
    rates(cfg, planes, laws, t + 0.5 * h, s, st.k2)
    for i in range(NY):
        s[i] = y[i] + 0.5 * h * st.k2[i]
    rates(cfg, planes, laws, t + 0.5 * h, s, st.k3)
    for i in range(NY):
        s[i] = y[i] + h * st.k3[i]
    rates(cfg, planes, laws, t + h, s, st.k4)
    for i in range(NY):
        y[i] += h / 6.0 * (st.k1[i] + 2.0 * st.k2[i] + 2.0 * st.k3[i] + st.k4[i])
    st.time_s = t + h
    st.steps += 1


@jit(inline=True)
def hermite_root(f0, d0, f1, d1, h):
    """The time in [0, h] where the cubic Hermite interpolant of f (values f0, f1, slopes d0, d1) crosses 0
    (bisection on the cubic, f0 and f1 of opposite signs)."""
    lo = 0.0
    hi = 1.0
    for _ in range(40):
        s = 0.5 * (lo + hi)
        s2 = s * s
        s3 = s2 * s
        f = ((2 * s3 - 3 * s2 + 1) * f0 + (s3 - 2 * s2 + s) * h * d0 + (-2 * s3 + 3 * s2) * f1
             + (s3 - s2) * h * d1)
        if (f > 0.0) == (f0 > 0.0):
            lo = s
        else:
            hi = s
    return 0.5 * (lo + hi) * h


@jit
def race_step(cfg, plane, race, tables, constants, thermal, y, p, t_s, macro_s):
    """The race and thermal network of plane ``p`` over the macro step just integrated (``macro_s`` long, ending at
    ``t_s``): :func:`.transient.advance` with the step's mean W and W-weighted sync speed, then
    :func:`.transient.heat_network_step` with the heat it made and the rotor-side contact heat; the friction for the
    next step as a fraction of mu W: +1 below sync, -1 above, and for a locked race the energy it took over this
    step (heat and kinetic energy) and what the rotor's friction still owes it (the race's energy less the work done
    on it), over mu R_b Omega times the step's impulse (at most 1), so the work the rotor does on a locked race
    follows the race's own energy to within a step."""
    impulse = y[IMPULSE + p] - plane.impulse0_n_s
    surface_w = y[SURFACE_W + p] - plane.surface_w0
    contact_heat = y[CONTACT_HEAT + p] - plane.contact_heat0_j
    force = impulse / macro_s
    bore = cfg.bore_radius_m[p]
    sync = surface_w / impulse / bore if impulse > 0.0 else 0.0
    if sync < 0.0:
        sync = 0.0                                   # the journal surface runs backwards: the race cannot follow
    plane.contact_force_n = force
    plane.sync_speed_rad_s = sync
    plane.contact_heat_rate_w = contact_heat / macro_s
    if not plane.race_held:
        heat0 = race.heat_energy_j
        advance(race, tables, constants, macro_s, force, sync)
        heat_network_step(plane.temperature_k, tables, thermal, plane.thermal_step_factors, force, sync,
                          race.race_speed_rad_s, macro_s, race.heat_energy_j - heat0, contact_heat)
        plane.clearance_m = rotor_clearance_m(plane.temperature_k, thermal)
        plane.internal_clearance_m = internal_clearance_m(plane.temperature_k, thermal)
        if plane.internal_clearance_m < plane.min_internal_clearance_m:
            plane.min_internal_clearance_m = plane.internal_clearance_m
        omega = race.race_speed_rad_s
        # the energy the race took (its heat and kinetic energy) against the work the rotor's friction did on it
        energy = race.heat_energy_j + 0.5 * cfg.race_inertia_kg_m2[p] * omega * omega
        taken = energy - plane.race_energy_j
        plane.race_energy_j = energy
        deficit = energy - y[RACE_WORK + p]
        plane.locked = race.locked and force > 0.0 and omega > 1.0
        plane.stepped = omega > 1.0
        plane.traction_ratio = 0.0
        if plane.locked:
            # the traction the race needs is what it took over the last step, plus what the rotor still owes it,
            # shared over the next step in proportion to W
            ratio = (taken + deficit) / (cfg.friction[p] * omega * bore * impulse)
            plane.traction_ratio = 1.0 if ratio > 1.0 else (-1.0 if ratio < -1.0 else ratio)
        elif plane.stepped:
            plane.traction_ratio = 1.0 if omega < sync else -1.0      # the race model's drive, or its braking
        plane.race_speed0_rad_s = omega
        plane.race_accel0_rad_s2 = race.race_acceleration_rad_s2
    plane.macro_start_s = t_s
    plane.impulse0_n_s = y[IMPULSE + p]
    plane.surface_w0 = y[SURFACE_W + p]
    plane.contact_heat0_j = y[CONTACT_HEAT + p]


@jit
def write_sample(cfg, planes, races, laws, st, row):
    """The output sample at the present step."""
    y = st.y
    row.time_s = st.time_s
    row.spin_speed_rad_s = y[VEL + PSI]
    row.spin_angle_rad = y[PSI]
    rates(cfg, planes, laws, st.time_s, y, st.k1)         # the forces now (k1 is scratch between steps)
    for p in range(PLANE_COUNT):
        plane = planes[p]
        race = races[p]
        px, py, vx, vy = plane_kinematics(cfg, y, p)
        dist = math.sqrt(px * px + py * py)
        row.position_x_m[p] = px
        row.position_y_m[p] = py
        row.velocity_x_m_s[p] = vx
        row.velocity_y_m_s[p] = vy
        row.housing_x_m[p] = y[HOUSING + 4 * p]
        row.housing_y_m[p] = y[HOUSING + 4 * p + 1]
        delta, _rate = bearing_deflection_m(cfg, planes, y, p)
        row.penetration_m[p] = delta
        w = st.k1[IMPULSE + p]
        row.contact_force_n[p] = w
        omega = race_speed_at(plane, st.time_s)
        row.whirl_speed_rad_s[p] = (px * vy - py * vx) / (dist * dist) if dist > 0.0 else 0.0
        slip = st.k1[SURFACE_W + p] / w - omega * cfg.bore_radius_m[p] if w > 0.0 else 0.0
        row.slip_speed_m_s[p] = slip
        row.friction_force_n[p] = contact_traction(cfg, plane, p, w, slip) if w > 0.0 else 0.0
        row.race_speed_rad_s[p] = omega
        row.sync_speed_rad_s[p] = (slip + omega * cfg.bore_radius_m[p]) / cfg.bore_radius_m[p] if w > 0.0 else (
            y[VEL + PSI] * cfg.journal_radius_m[p] / cfg.bore_radius_m[p])
        row.race_locked[p] = plane.locked
        row.heat_rate_w[p] = race.heat_rate_w
        row.contact_heat_rate_w[p] = st.k1[CONTACT_HEAT + p]
        for i in range(NODE_COUNT):
            row.temperature_k[p * NODE_COUNT + i] = plane.temperature_k[i]
        row.internal_clearance_m[p] = plane.internal_clearance_m
        row.rotor_clearance_m[p] = plane.clearance_m
        row.damping_j[p] = y[DAMPING + p]
        row.contact_heat_j[p] = y[CONTACT_HEAT + p]
        row.race_work_j[p] = y[RACE_WORK + p]
        row.bearing_heat_j[p] = race.heat_energy_j
        row.race_kinetic_j[p] = 0.5 * cfg.race_inertia_kg_m2[p] * race.race_speed_rad_s ** 2
    row.mechanical_energy_j = mechanical_energy_j(cfg, planes, laws, y)
    row.amb_work_j = y[AMB_WORK]
    row.drive_work_j = y[DRIVE_WORK]


@jit
def run_steps(cfg_h, st_h, planes, races, thermals, laws, tables, constants, steps, rows, events, counters):
    """``steps`` rotor steps: every ``race_substeps`` the races (:func:`race_step`), every ``sample_every`` a sample
    into ``rows``, every contact or lift-off an event into ``events``; ``counters`` = [samples, events] (the
    buffers' lengths bound them: samples and events beyond are dropped and counted in counters[2])."""
    cfg = cfg_h[0]
    st = st_h[0]
    y = st.y
    h = cfg.step_s
    macro = h * cfg.race_substeps
    for _ in range(steps):
        rk4_step(cfg, planes, laws, st)
        for p in range(PLANE_COUNT):
            plane = planes[p]
            delta, rate = bearing_deflection_m(cfg, planes, y, p)
            touching = delta > 0.0
            if touching != plane.in_contact:
                when = st.time_s - h + hermite_root(plane.penetration_m, plane.penetration_rate_m_s, delta, rate, h)
                n = counters[1]
                if n < len(events):
                    events[n].time_s = when
                    events[n].plane = p
                    events[n].kind = CONTACT if touching else LIFT_OFF
                    events[n].normal_speed_m_s = rate
                    counters[1] = n + 1
                else:
                    counters[2] += 1
                plane.in_contact = touching
            plane.penetration_m = delta
            plane.penetration_rate_m_s = rate
        if st.steps % cfg.race_substeps == 0:
            for p in range(PLANE_COUNT):
                race_step(cfg, planes[p], races[p], tables[p], constants[p], thermals[p], y, p, st.time_s, macro)
        if st.steps % cfg.sample_every == 0:
            n = counters[0]
            if n < len(rows):
                write_sample(cfg, planes, races, laws, st, rows[n])
                counters[0] = n + 1
            else:
                counters[2] += 1


@jit
def sample_entry(cfg_h, st_h, planes, races, laws, rows, counters):
    """One sample of the present state into ``rows[counters[0]]`` (the first sample of a drop)."""
    n = counters[0]
    if n < len(rows):
        write_sample(cfg_h[0], planes, races, laws, st_h[0], rows[n])
        counters[0] = n + 1
