"""Transient response of the inner race to a rotor contact force W(t) and rotor speed w_rotor(t).

The race obeys I_eff dOmega/dt = I_eff * nu(Omega, W) * Omega_dot_max(W) while the rotor slides on it, where nu
comes from the acceleration map (the quasi-static solution of eqs. 1-9) and Omega_dot_max = mu W (R - d) / I_eff.
Inputs are held constant over each step. Within one speed cell of the map nu is linear in Omega, so
dOmega/dt = a + b Omega is integrated exactly (Omega(t) = Omega_0 + (a + b Omega_0) expm1(b t) / b), cell by cell:
the step size never limits accuracy, only the map's resolution does.

Regimes:

- sliding (W > 0, Omega < Omega_sync): the map above; heat inside the bearing eta(Omega, W) mu W (R - d) Omega, heat
  at the rotor-race contact mu W (R - d)(Omega_sync - Omega) (docs/model.md "Energy and heat");
- locked (the race reached Omega_sync = w_rotor r_rotor / (R - d)): the race turns with the rotor, and follows changes
  of the rotor speed no faster than the map's acceleration (or the braking mu W (R - d) / I_eff) allows. The rotor
  rolls on the bore (no contact heat) and drives the race with the friction f the bearing needs at constant speed
  (the map's locked solution, :attr:`AccelerationMap.locked_ratio_filled` = f / (mu W)), so the heat inside the
  bearing is all the power put in, f (R - d) Omega_sync. Where the bearing needs more than mu W the race cannot
  stay locked: it slips back out of sync and follows the map's (then negative) acceleration;
- race faster than the rotor surface (Omega > Omega_sync with contact): friction brakes the race at mu W (R - d) / I_eff
  until it locks;
- no contact (W = 0): coast-down under the idle drag torque T_0 + c Omega of seals and lubricant.

A stall is the race settling where nu(Omega, W) = 0 below Omega_sync; :func:`predict` finds it, and the time to
sync, from the map row before it happens.
"""
from __future__ import annotations

import math
from bisect import bisect_right as _bisect_list
from dataclasses import dataclass, field

import numpy as np

from .accel_map import CELL_VALIDITY_NAMES, VALID, AccelerationMap
from .jit import RecordType, array, bisect_left, bisect_right, fmax, fmin, jit
from .thermal import (IDLE_HEAT_SPLIT, heat_inputs, initial_temperatures, internal_clearance_m, journal_heat_fraction,
                      step_factors, thermal_constants, thermal_step_factored)

#: nu below which a race under contact and below sync counts as stalled.
STALL_NU = 0.02


@dataclass
class Prediction:
    """Where the race is heading under constant W from its present speed."""

    stall_speed_rad_s: float | None      # rad/s, None when the race reaches sync
    time_to_sync_s: float | None          # s, None when it stalls first


#: The race state stepped by :func:`advance` (SI units; the fields of :class:`TransientState`).
TRANSIENT_STATE = RecordType('TransientRecord', [
    ('time_s', np.float64), ('race_speed_rad_s', np.float64), ('race_acceleration_rad_s2', np.float64),
    ('sync_speed_rad_s', np.float64), ('contact_force_n', np.float64),
    ('heat_rate_w', np.float64),            # generated inside the bearing
    ('contact_heat_rate_w', np.float64),    # generated at the rotor-race contact
    ('heat_energy_j', np.float64),          # inside the bearing, since start
    ('contact_heat_energy_j', np.float64), ('separator_force_n', np.float64), ('locked', np.bool_),
    ('solution_exists', np.bool_), ('stalled', np.bool_), ('net_torque_n_m', np.float64),
    ('cage_speed_rad_s', np.float64)])


@dataclass
class TransientState:
    """State of the bearing after a step; SI units (a Python copy of a :data:`TRANSIENT_STATE` record)."""

    time_s: float = 0.0
    race_speed_rad_s: float = 0.0
    race_acceleration_rad_s2: float = 0.0
    sync_speed_rad_s: float = 0.0
    contact_force_n: float = 0.0
    heat_rate_w: float = 0.0
    contact_heat_rate_w: float = 0.0
    heat_energy_j: float = 0.0
    contact_heat_energy_j: float = 0.0
    separator_force_n: float = 0.0
    locked: bool = False
    solution_exists: bool = True
    stalled: bool = False
    net_torque_n_m: float = 0.0
    cage_speed_rad_s: float = 0.0


def new_state(initial_speed_rad_s: float = 0.0):
    """A holder of one :data:`TRANSIENT_STATE` record: the race at ``initial_speed_rad_s``, no contact."""
    holder = TRANSIENT_STATE.new()
    TRANSIENT_STATE.set(holder, 'race_speed_rad_s', float(initial_speed_rad_s))
    TRANSIENT_STATE.set(holder, 'solution_exists', True)
    return holder


@jit
def reset_state(s, speed_rad_s):
    """Put record ``s`` back to the race at ``speed_rad_s`` with no contact and no energy."""
    s.time_s = 0.0
    s.race_speed_rad_s = speed_rad_s
    s.race_acceleration_rad_s2 = 0.0
    s.sync_speed_rad_s = 0.0
    s.contact_force_n = 0.0
    s.heat_rate_w = 0.0
    s.contact_heat_rate_w = 0.0
    s.heat_energy_j = 0.0
    s.contact_heat_energy_j = 0.0
    s.separator_force_n = 0.0
    s.locked = False
    s.solution_exists = True
    s.stalled = False
    s.net_torque_n_m = 0.0
    s.cage_speed_rad_s = 0.0


#: rows of the ``maps`` table of :func:`model_tables`, each a flat force x speed table laid out like ``nu``
NU, ETA, SEP, HEAT_INNER, HEAT_BALLS, LOCKED_RATIO, LOCKED_INNER, LOCKED_BALLS = range(8)


def model_tables(accel_map: AccelerationMap) -> tuple:
    """The map as the hot functions read it, built once per map: ``(grid, forces, speeds, nu_row, valid, maps,
    validity)``.

    ``grid`` is the map's speeds with a leading 0; ``speeds`` and ``nu_row`` the map's own speeds and ``nu_filled``
    (for :func:`predict_row`); ``valid`` (bool) and each row of ``maps`` are flat force x speed tables, row-major
    (force row k, speed column i at ``k * len(grid) + i``) with a leading column (values held below the first grid
    speed). The rows of ``maps`` (:data:`NU` ... :data:`LOCKED_BALLS`): ``nu``, ``eta``, ``sep``; the fractions of
    the heat inside the bearing that go to the inner race and the balls (:mod:`.thermal`); the locked race's
    friction over mu W and the split of its heat (:attr:`AccelerationMap.locked_ratio_filled` and the
    ``locked_*_fraction_filled`` tables). One 2-D array instead of eight keeps a compiled call's arguments short.
    ``validity``: the map's cell validity codes (:attr:`AccelerationMap.validity`), two flat tables laid out the same
    way, [0] sliding, [1] locked (:func:`point_validity`). Arrays when compiled, lists otherwise (:func:`jit.array`)."""
    cached = getattr(accel_map, "transient_tables", None)
    if cached is None:
        def extend(table):
            table = np.asarray(table)
            return np.hstack([table[:, :1], table]).ravel()
        maps = np.vstack([extend(accel_map.nu_filled), extend(accel_map.eta_filled), extend(accel_map.sep_filled),
                          extend(accel_map.heat_inner_fraction_filled), extend(accel_map.heat_balls_fraction_filled),
                          extend(accel_map.locked_ratio_filled), extend(accel_map.locked_inner_fraction_filled),
                          extend(accel_map.locked_balls_fraction_filled)])
        cached = (array(np.concatenate([[0.0], accel_map.speeds])), array(accel_map.forces),
                  array(accel_map.speeds), array(np.asarray(accel_map.nu_filled).ravel()),
                  array(extend(accel_map.valid), np.bool_), array(maps),
                  array(np.vstack([extend(accel_map.validity[0]), extend(accel_map.validity[1])]), np.int64))
        accel_map.transient_tables = cached
    return cached


def model_constants(params) -> tuple:
    """The bearing constants of :func:`advance` and :func:`predict_row`, floats: (I_eff kg m^2, mu (R - d) m,
    mu (R - d) / I_eff per kg m, -T_0 / I_eff rad/s^2, -c / I_eff 1/s, cage speed / race speed, mu, R - d m)."""
    inertia = params.effective_inertia_kg_m2
    drive_per_newton = params.rotor_race_friction * params.bore_radius_m
    return (float(inertia), float(drive_per_newton), float(drive_per_newton / inertia),
            float(-params.idle_drag_torque_n_m / inertia), float(-params.idle_viscous_drag_n_m_s / inertia),
            float(params.rolling_cage_ratio), float(params.rotor_race_friction), float(params.bore_radius_m))


@jit(inline=True)
def force_weights(forces, force):
    """(row k, weight of row k + 1) for linear interpolation between the map's force rows; clamped at the ends."""
    n = len(forces)
    if force <= forces[0]:
        return 0, 0.0
    if force >= forces[n - 1]:
        return n - 2, 1.0
    k = bisect_right(forces, force) - 1
    return k, (force - forces[k]) / (forces[k + 1] - forces[k])


@jit(inline=True)
def _speed_index(grid, omega):
    i = bisect_right(grid, omega) - 1
    if i < 0:
        return 0
    if i > len(grid) - 2:
        return len(grid) - 2
    return i


@jit(inline=True)
def _blend(table, ng, k, fw, i):
    """The values of columns i and i + 1 interpolated between force rows k and k + 1 (weight fw)."""
    a = k * ng + i
    b = a + ng
    lo = table[a] + fw * (table[b] - table[a])
    hi = table[a + 1] + fw * (table[b + 1] - table[a + 1])
    return lo, hi


@jit(inline=True)
def _value_in(grid, table, k, fw, i, omega):
    """``table`` at speed ``omega`` in speed cell ``i`` (= :func:`_speed_index` of omega), between force rows k and
    k + 1 (weight fw)."""
    lo, hi = _blend(table, len(grid), k, fw, i)
    f = (omega - grid[i]) / (grid[i + 1] - grid[i])
    if f > 1.0:
        f = 1.0
    return lo + f * (hi - lo)


@jit(inline=True)
def _value(grid, table, k, fw, omega):
    return _value_in(grid, table, k, fw, _speed_index(grid, omega), omega)


@jit(inline=True)
def _locked_values(tables, k, fw, i, omega, drive):
    """(friction needed / mu W, heat W) with the race turning with the rotor at constant speed ``omega`` (rad/s, in
    speed cell ``i``): the map's locked ratio f / (mu W) interpolated like nu (force row k, weight fw), and the heat
    rate, all the power the rotor puts in, ratio mu W (R - d) Omega (``drive`` = mu W (R - d), N m), with the ratio
    taken in [0, 1]."""
    ratio = _value_in(tables[0], tables[5][LOCKED_RATIO], k, fw, i, omega)
    return ratio, fmin(fmax(ratio, 0.0), 1.0) * drive * omega


@jit
def point_validity(tables, force_n, omega, locked):
    """The map's validity at race speed ``omega`` (rad/s) and rotor force ``force_n`` (N) for the race sliding or
    ``locked``: the least valid (highest code) of the cells the interpolation there takes with a weight above zero
    (two force rows, two speeds; one of each at a grid line or beyond the grid's ends). Returns (code, force row,
    speed column of that cell in the map, -1 below the first grid speed). No contact (W <= 0): VALID (the race
    coasts on its idle drag, no map value is used)."""
    if force_n <= 0.0:
        return VALID, 0, 0
    grid, forces, validity = tables[0], tables[1], tables[6][1 if locked else 0]
    ng = len(grid)
    k, fw = force_weights(forces, force_n)
    i = _speed_index(grid, omega)
    f = (omega - grid[i]) / (grid[i + 1] - grid[i])
    code = -1
    row = k
    col = i
    for dk in range(2):
        wk = fw if dk == 1 else 1.0 - fw
        if wk <= 0.0:
            continue
        for di in range(2):
            wi = f if di == 1 else 1.0 - f
            if wi <= 0.0:
                continue
            c = validity[(k + dk) * ng + i + di]
            if c > code:
                code = c
                row = k + dk
                col = i + di
    return code, row, col - 1


def validity_at(accel_map: AccelerationMap, speed_rad_s: float, force_n: float, locked: bool = False) -> tuple:
    """:func:`point_validity` on a map: (name, reason) of the map's validity at race speed (rad/s) and rotor force
    (N), sliding or ``locked`` (the reason of the cell that decides it)."""
    code, row, col = point_validity(model_tables(accel_map), float(force_n), float(speed_rad_s), bool(locked))
    if force_n <= 0.0:
        return CELL_VALIDITY_NAMES[VALID], "no contact: the race coasts on its idle drag"
    return CELL_VALIDITY_NAMES[code], str(accel_map.validity_reason[1 if locked else 0, row, max(col, 0)])


@jit(inline=True)
def time_to(start, target, a, b):
    """Time for dOmega/dt = a + b Omega to go from start to target (inf if it never gets there)."""
    rate0 = a + b * start
    rate1 = a + b * target
    if target == start:
        return 0.0
    if (target - start) * rate0 <= 0 or (target - start) * rate1 <= 0:
        return math.inf
    if abs(b) * abs(target - start) < 1e-9 * abs(rate0):
        return (target - start) / rate0
    return math.log(rate1 / rate0) / b


@jit(inline=True)
def advance_linear(start, a, b, dt):
    """Omega(dt) and the integral of Omega over dt for dOmega/dt = a + b Omega (exact)."""
    rate0 = a + b * start
    if abs(b * dt) < 1e-8:
        end = start + rate0 * dt
        return end, start * dt + 0.5 * rate0 * dt * dt
    growth = math.expm1(b * dt) / b
    end = start + rate0 * growth
    return end, (end - start - a * dt) / b


@jit
def advance(s, tables, constants, dt_s, force_n, sync_speed_rad_s):
    """Advance the race record ``s`` by ``dt_s`` (s) with the rotor force (N) and sync speed (rad/s) held constant.

    Exact within each speed cell of the map (dOmega/dt = a + b Omega, module docstring), cell by cell; the heat
    inside the bearing is the trapezoid of eta mu W (R - d) Omega over each cell's piece, the contact heat the
    exact integral of mu W (R - d) (Omega_sync - Omega).
    """
    grid, forces, valid, maps = tables[0], tables[1], tables[4], tables[5]
    nu_t, eta_t, sep_t = maps[NU], maps[ETA], maps[SEP]
    inertia, drive_per_newton, accel_per_newton, idle_a, idle_b, cage_ratio, _mu, _bore = constants
    ng = len(grid)
    force = force_n if force_n > 0.0 else 0.0
    sync = sync_speed_rad_s if sync_speed_rad_s > 0.0 else 0.0
    omega = s.race_speed_rad_s
    remaining = dt_s
    heat_j = 0.0
    contact_j = 0.0
    accel = 0.0
    locked = s.locked and force > 0.0
    slipped = False
    have_cell = False
    c_lo = c_hi = c_nu_lo = c_nu_hi = c_eta_lo = c_eta_hi = 0.0
    c_i = 0
    top = grid[ng - 1]
    k = 0
    fw = 0.0
    scale = 0.0
    drive = 0.0
    if force > 0.0:
        k, fw = force_weights(forces, force)
        scale = accel_per_newton * force
        drive = drive_per_newton * force
    if locked:
        # keep turning with the rotor while the friction can supply what the bearing needs
        needed = (sync - omega) / remaining if remaining > 0 else 0.0
        i_sync = _speed_index(grid, sync)
        ratio, heat_locked = _locked_values(tables, k, fw, i_sync, sync, drive)
        i_omega = i_sync if omega == sync else _speed_index(grid, omega)
        available = scale * fmax(_value_in(grid, nu_t, k, fw, i_omega, omega), 0.0)
        if ratio <= 1.0 and -scale <= needed and needed <= available:
            accel = needed
            heat_j = heat_locked * remaining
            omega = sync
            remaining = 0.0
        else:
            locked = False
            slipped = ratio > 1.0        # the friction cannot hold it: it slides back from sync on the map
    guard = 0
    while remaining > 0.0 and guard < 1000:
        guard += 1
        if force <= 0.0:                                  # coast-down under idle drag
            if omega <= 0.0:
                omega = 0.0
                break
            a = idle_a
            b = idle_b
            t_stop = time_to(omega, 0.0, a, b)
            step = remaining if remaining < t_stop else t_stop
            omega, _ = advance_linear(omega, a, b, step)
            accel = a + b * omega
            if step >= t_stop:
                omega = 0.0
            remaining -= step
            continue
        if omega > sync or (omega == sync and not slipped):   # braked by the rotor until it locks
            a = -scale
            t_lock = (sync - omega) / a
            step = remaining if remaining < t_lock else t_lock
            end = omega + a * step
            contact_j += drive * 0.5 * ((omega - sync) + (end - sync)) * step
            omega = end
            accel = a
            remaining -= step
            if step >= t_lock:
                omega = sync
                locked = True
                heat_j += _locked_values(tables, k, fw, _speed_index(grid, sync), sync, drive)[1] * remaining
                accel = 0.0
                remaining = 0.0
            continue
        i = _speed_index(grid, omega)
        lo = grid[i]
        hi = grid[i + 1]
        nu_lo, nu_hi = _blend(nu_t, ng, k, fw, i)
        if omega >= top:
            a = scale * nu_hi
            b = 0.0
        else:
            slope = (nu_hi - nu_lo) / (hi - lo)
            a = scale * (nu_lo - slope * lo)
            b = scale * slope
        rate = a + b * omega
        if rate > 0.0:
            target = sync if omega >= top else (hi if hi < sync else sync)
            if target <= omega:                           # on a cell boundary: the next cell
                target = grid[i + 2] if i + 2 < ng and grid[i + 2] < sync else sync
        elif rate < 0.0:
            target = lo if lo < omega else (grid[i - 1] if i > 0 else 0.0)
        else:
            target = omega
        t_cross = time_to(omega, target, a, b) if rate != 0.0 else math.inf
        step = remaining if remaining < t_cross else t_cross
        start = omega
        omega, integral = advance_linear(omega, a, b, step)
        if step >= t_cross:
            omega = target
        accel = a + b * omega
        eta_lo, eta_hi = _blend(eta_t, ng, k, fw, i)
        have_cell = True
        c_lo, c_hi, c_i, c_nu_lo, c_nu_hi, c_eta_lo, c_eta_hi = lo, hi, i, nu_lo, nu_hi, eta_lo, eta_hi
        span = hi - lo
        e0 = eta_lo + (eta_hi - eta_lo) * fmin((start - lo) / span, 1.0)
        e1 = eta_lo + (eta_hi - eta_lo) * fmin(fmax((omega - lo) / span, 0.0), 1.0)
        heat_j += drive * 0.5 * (e0 * start + e1 * omega) * step
        contact_j += drive * (sync * step - integral)
        remaining -= step
        if omega <= 0.0 and rate <= 0.0:
            omega = 0.0
            break
        if step >= t_cross and target == sync and rate > 0.0:
            locked = True
            heat_j += _locked_values(tables, k, fw, _speed_index(grid, sync), sync, drive)[1] * remaining
            accel = 0.0
            remaining = 0.0
    # --- outputs
    s.time_s += dt_s
    s.race_speed_rad_s = omega
    s.race_acceleration_rad_s2 = accel
    s.sync_speed_rad_s = sync
    s.contact_force_n = force
    s.locked = locked
    s.net_torque_n_m = inertia * accel
    s.cage_speed_rad_s = omega * cage_ratio
    if force > 0.0:
        i_end = -1                      # _speed_index(grid, omega) where it is known
        if not have_cell or not (c_lo <= omega and omega <= c_hi):
            i = _speed_index(grid, omega)
            i_end = i
            nu_lo, nu_hi = _blend(nu_t, ng, k, fw, i)
            eta_lo, eta_hi = _blend(eta_t, ng, k, fw, i)
            c_lo, c_hi, c_i, c_nu_lo, c_nu_hi, c_eta_lo, c_eta_hi = (grid[i], grid[i + 1], i, nu_lo, nu_hi, eta_lo,
                                                                     eta_hi)
        i = c_i
        f = (omega - c_lo) / (c_hi - c_lo)
        if f > 1.0:
            f = 1.0
        sep_lo, sep_hi = _blend(sep_t, ng, k, fw, i)
        s.separator_force_n = sep_lo + f * (sep_hi - sep_lo)
        j = k * ng + i
        s.solution_exists = bool(valid[j] and valid[j + 1] and valid[j + ng] and valid[j + ng + 1])
        if locked:
            if i_end < 0:
                i_end = _speed_index(grid, omega)
            s.heat_rate_w = _locked_values(tables, k, fw, i_end, omega, drive)[1]   # all the power put in
            s.contact_heat_rate_w = 0.0  # the rotor rolls on the bore
            s.stalled = False
        else:
            eta = c_eta_lo + f * (c_eta_hi - c_eta_lo)
            s.heat_rate_w = (eta if eta > 0.0 else 0.0) * drive * omega
            s.contact_heat_rate_w = drive * abs(sync - omega)
            s.stalled = omega < sync and c_nu_lo + f * (c_nu_hi - c_nu_lo) <= STALL_NU
    else:
        s.separator_force_n = 0.0
        s.solution_exists = True
        s.heat_rate_w = -inertia * accel * omega if omega > 0 else 0.0   # idle drag dissipates
        s.contact_heat_rate_w = 0.0
        s.stalled = False
        heat_j = s.heat_rate_w * dt_s
    s.heat_energy_j += heat_j
    s.contact_heat_energy_j += contact_j


@jit(inline=True)
def heat_split(tables, force_n, omega):
    """(inner race, balls) fractions of the heat inside the bearing at race speed ``omega`` (rad/s) and W (N), from
    the map; with no contact the idle drag's heat goes half to each race (:data:`.thermal.IDLE_HEAT_SPLIT`)."""
    if force_n <= 0.0:
        return IDLE_HEAT_SPLIT[0], IDLE_HEAT_SPLIT[1]
    k, fw = force_weights(tables[1], force_n)
    i = _speed_index(tables[0], omega)
    return (_value_in(tables[0], tables[5][HEAT_INNER], k, fw, i, omega),
            _value_in(tables[0], tables[5][HEAT_BALLS], k, fw, i, omega))


@jit(inline=True)
def locked_heat_split(tables, force_n, omega):
    """(inner race, balls) fractions of the heat inside the bearing with the race locked to the rotor at ``omega``
    (rad/s) under W (N > 0): the map's locked split (:attr:`AccelerationMap.locked_inner_fraction_filled`,
    ``locked_balls_fraction_filled``), interpolated like nu."""
    k, fw = force_weights(tables[1], force_n)
    i = _speed_index(tables[0], omega)
    return (_value_in(tables[0], tables[5][LOCKED_INNER], k, fw, i, omega),
            _value_in(tables[0], tables[5][LOCKED_BALLS], k, fw, i, omega))


@jit(inline=True)
def heat_network_step(temps, tables, thermal, factors, force_n, sync_rad_s, race_speed_rad_s, dt_s, heat_j,
                      contact_heat_j):
    """The thermal network ``temps`` (K, in place) over a race step of ``dt_s`` that made ``heat_j`` inside the
    bearing and ``contact_heat_j`` at the rotor-race contact (J): the heat split where it is made (the map's
    fractions at the step's end: :func:`locked_heat_split` when the race ends the step at or above sync under
    contact, i.e. locked, :func:`heat_split` otherwise; the journal's share by
    :func:`.thermal.journal_heat_fraction`), held constant over the step, stepped exactly (``factors``:
    :func:`.thermal.step_factors` of ``dt_s``). Returns (journal, inner race, balls, outer race heat inputs W, heat
    lost to ambient J)."""
    if force_n > 0.0 and race_speed_rad_s >= sync_rad_s:
        inner_fraction, balls_fraction = locked_heat_split(tables, force_n, race_speed_rad_s)
    else:
        inner_fraction, balls_fraction = heat_split(tables, force_n, race_speed_rad_s)
    journal_fraction = journal_heat_fraction(thermal, race_speed_rad_s, sync_rad_s, force_n, 0.0)
    q_journal, q_inner, q_balls, q_outer = heat_inputs(heat_j / dt_s, contact_heat_j / dt_s, inner_fraction,
                                                       balls_fraction, journal_fraction)
    loss = thermal_step_factored(temps, thermal, factors, q_journal, q_inner, q_balls, q_outer)
    return q_journal, q_inner, q_balls, q_outer, loss


@jit
def advance_holder(holder, tables, constants, dt_s, force_n, sync_speed_rad_s):
    """:func:`advance` on the record of a holder (the entry point from Python)."""
    advance(holder[0], tables, constants, dt_s, force_n, sync_speed_rad_s)


@jit
def _row_nu(nu_row, n, k, fw, i):
    a = nu_row[k * n + i]
    return a + fw * (nu_row[(k + 1) * n + i] - a)


@jit
def predict_row(tables, constants, force_n, speed_rad_s, sync_speed_rad_s):
    """Where the race is heading under constant W (N) from ``speed_rad_s`` towards ``sync_speed_rad_s``:
    ``(stall found, stall speed rad/s, time found, time to sync s)``.

    The stall is the first speed where Omega_dot falls to 0 along the map row at W (as
    :meth:`AccelerationMap.stall_speed`); otherwise dt = dOmega / Omega_dot is integrated exactly along the row,
    piecewise linear in Omega on the grid [0, speeds..., max(sync, top) + 1].
    """
    speeds = tables[2]
    nu_row = tables[3]
    forces = tables[1]
    mu = constants[6]
    bore = constants[7]
    inertia = constants[0]
    if force_n <= 0.0 or speed_rad_s >= sync_speed_rad_s:
        if speed_rad_s >= sync_speed_rad_s and force_n > 0:
            return False, 0.0, True, 0.0
        return False, 0.0, False, 0.0
    k, fw = force_weights(forces, force_n)
    n = len(speeds)
    start = fmax(speed_rad_s, speeds[0])
    i0 = bisect_left(speeds, start)
    sync = sync_speed_rad_s
    for i in range(max(i0, 1), n):
        if speeds[i - 1] >= sync:
            break
        b = _row_nu(nu_row, n, k, fw, i)
        if b <= 0.0:
            a = _row_nu(nu_row, n, k, fw, i - 1)
            s = speeds[i - 1] + (speeds[i] - speeds[i - 1]) * (a / (a - b) if a != b else 0.0)
            if s < start:
                return True, start, False, 0.0
            if s < sync:
                return True, s, False, 0.0
            break
    scale = mu * force_n * bore / inertia           # BearingParameters.max_acceleration
    top = fmax(sync, speeds[n - 1]) + 1.0
    total = 0.0
    omega = speed_rad_s
    if omega < 0.0:
        i = 0
    else:
        i = bisect_right(speeds, omega)
    while omega < sync and i < n + 1:
        g0 = 0.0 if i == 0 else (speeds[i - 1] if i <= n else top)
        g1 = speeds[i] if i + 1 <= n else top
        v0 = _row_nu(nu_row, n, k, fw, 0 if i == 0 else (i - 1 if i <= n else n - 1))
        v1 = _row_nu(nu_row, n, k, fw, i if i + 1 <= n else n - 1)
        upper = fmin(g1, sync)
        slope = (v1 - v0) / (g1 - g0)
        a = scale * (v0 - slope * g0)
        b = scale * slope
        dt = time_to(omega, upper, a, b)
        if not math.isfinite(dt):
            return True, omega, False, 0.0
        total += dt
        omega = upper
        i += 1
    return False, 0.0, True, total


def predict(accel_map: AccelerationMap, force_n: float, speed_rad_s: float, sync_speed_rad_s: float) -> Prediction:
    """:func:`predict_row` on a map: the stall speed (rad/s) or the time to sync (s), None where not reached."""
    stall_has, stall, tts_has, tts = predict_row(model_tables(accel_map), model_constants(accel_map.params),
                                                 float(force_n), float(speed_rad_s), float(sync_speed_rad_s))
    return Prediction(float(stall) if stall_has else None, float(tts) if tts_has else None)


class BearingTransient:
    """Steps the race speed, heat and state of one bearing through time (module docstring): a Python handle on a
    :data:`TRANSIENT_STATE` record stepped by :func:`advance`."""

    def __init__(self, accel_map: AccelerationMap, initial_speed_rad_s: float = 0.0):
        self.map = accel_map
        self.params = accel_map.params
        self.tables = model_tables(accel_map)
        self.constants = model_constants(accel_map.params)
        self.record = new_state(initial_speed_rad_s)

    @property
    def state(self) -> TransientState:
        """A copy of the present state."""
        return TransientState(**TRANSIENT_STATE.as_dict(self.record))

    def reset(self, speed_rad_s: float = 0.0) -> None:
        self.record = new_state(speed_rad_s)

    def advance(self, dt_s: float, force_n: float, sync_speed_rad_s: float) -> TransientState:
        """Advance by ``dt_s`` (s) with the rotor force (N) and sync speed (rad/s) held constant; the new state."""
        advance_holder(self.record, self.tables, self.constants, float(dt_s), float(force_n),
                       float(sync_speed_rad_s))
        return self.state


@dataclass
class SpinupResult:
    """Spin-up under constant W and sync speed; SI units. Arrays sampled at ``time_s``."""

    reached_sync: bool
    final_speed_rad_s: float
    time_to_sync_s: float | None
    stall_speed_rad_s: float | None
    peak_heat_rate_w: float
    energy_dissipated_j: float
    time_s: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    race_speed_rad_s: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    heat_rate_w: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    contact_heat_rate_w: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    acceleration_rad_s2: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))


def spinup(accel_map: AccelerationMap, force_n: float, sync_speed_rad_s: float, duration_s: float,
           samples: int = 1000, initial_speed_rad_s: float = 0.0) -> SpinupResult:
    """Spin the race up from ``initial_speed`` under constant ``force_n`` (N) towards ``sync_speed`` (rad/s).

    With constant inputs the piecewise-exact solution is found once: the times at which the race crosses the map's
    speed cells (dOmega/dt = a + b Omega in each), up to sync (then locked, making the map's locked heat) or to the
    cell where dOmega/dt reaches zero (the stall). The ``samples + 1`` outputs are then evaluated in closed form,
    vectorised; the result equals stepping :class:`BearingTransient` (tested). ``energy_dissipated_j`` is the heat
    generated inside the bearing over ``duration_s`` (trapezoidal over a fine grid of the exact solution); the stall
    speed is reported when the race settles below sync.
    """
    if not (force_n > 0 and sync_speed_rad_s > 0 and duration_s > 0 and samples >= 1):
        raise ValueError("spinup needs force_n > 0, sync_speed_rad_s > 0, duration_s > 0, samples >= 1")
    params = accel_map.params
    tables = model_tables(accel_map)
    grid_t, forces_t, nu_t, eta_t = tables[0], tables[1], tables[5][NU], tables[5][ETA]
    k, fw = force_weights(forces_t, float(force_n))
    grid = np.asarray(grid_t)
    ng = len(grid)
    nu_t = np.asarray(nu_t).reshape(-1, ng)
    eta_t = np.asarray(eta_t).reshape(-1, ng)
    nu = nu_t[k] + fw * (nu_t[k + 1] - nu_t[k])
    eta = eta_t[k] + fw * (eta_t[k + 1] - eta_t[k])
    scale = params.max_acceleration(force_n)
    drive = params.rotor_race_friction * params.bore_radius_m * force_n
    sync = float(sync_speed_rad_s)
    locked_heat = _locked_values(tables, k, fw, _speed_index(grid, sync), sync, float(drive))[1]   # W, locked
    # --- segments of the exact solution: (start time, start speed, a, b) ---------------------------------------
    t_start, w_start, seg_a, seg_b, seg_locked = [], [], [], [], []
    t, omega = 0.0, float(initial_speed_rad_s)
    time_to_sync = None
    stall = None
    grid_l, nu_l = grid.tolist(), nu.tolist()
    for _ in range(4 * len(grid) + 4):
        if omega >= sync:
            t_start.append(t), w_start.append(sync), seg_a.append(0.0), seg_b.append(0.0), seg_locked.append(True)
            time_to_sync = t
            break
        i = min(max(_bisect_list(grid_l, omega) - 1, 0), len(grid_l) - 2)
        lo, hi = grid_l[i], grid_l[i + 1]
        slope = (nu_l[i + 1] - nu_l[i]) / (hi - lo)
        a, b = scale * (nu_l[i] - slope * lo), scale * slope
        if omega >= grid_l[-1]:
            a, b = scale * nu_l[-1], 0.0
        rate = a + b * omega
        t_start.append(t), w_start.append(omega), seg_a.append(a), seg_b.append(b), seg_locked.append(False)
        if rate <= 0.0:
            stall = omega if b == 0.0 or rate == 0.0 else None
            if stall is None:      # decelerating: the zero of a + b Omega below, or the cell below
                target = lo if lo < omega else (grid_l[i - 1] if i > 0 else 0.0)
                zero = -a / b if b != 0.0 else -math.inf
                if zero >= target:
                    stall = zero
                    break
                dt = time_to(omega, target, a, b)
                if not math.isfinite(dt):
                    stall = omega
                    break
                t, omega = t + dt, target
                continue
            break
        target = sync if omega >= grid_l[-1] else min(hi if hi > omega else grid_l[min(i + 2, len(grid_l) - 1)], sync)
        dt = time_to(omega, target, a, b)
        if not math.isfinite(dt):       # the zero of a + b Omega lies in this cell: the stall
            stall = -a / b
            break
        t, omega = t + dt, target
    t_start = np.asarray(t_start)

    # --- evaluate at the output times and on a fine grid for the energy ------------------------------------------
    def state_at(times):
        seg = np.clip(np.searchsorted(t_start, times, side="right") - 1, 0, len(t_start) - 1)
        tau = times - t_start[seg]
        w0, a, b = np.asarray(w_start)[seg], np.asarray(seg_a)[seg], np.asarray(seg_b)[seg]
        locked = np.asarray(seg_locked)[seg]
        rate0 = a + b * w0
        with np.errstate(divide="ignore", invalid="ignore"):
            growth = np.where(np.abs(b * tau) < 1e-8, tau, np.expm1(b * tau) / np.where(b == 0.0, 1.0, b))
        w = w0 + rate0 * growth
        acc = a + b * w
        heat = np.where(locked, locked_heat, np.maximum(np.interp(w, grid, eta), 0.0) * drive * w)
        contact = np.where(locked, 0.0, drive * np.abs(sync - w))
        return w, acc, heat, contact
    times = np.linspace(0.0, duration_s, samples + 1)
    w, acc, heat, contact = state_at(times)
    energy = _segment_heat_energy(t_start, w_start, seg_a, seg_b, seg_locked, grid_l, eta.tolist(), drive, duration_s,
                                  locked_heat)
    reached = bool(time_to_sync is not None and time_to_sync <= duration_s)
    if reached:
        stall = None
    return SpinupResult(reached_sync=reached, final_speed_rad_s=float(w[-1]),
                        time_to_sync_s=time_to_sync if reached else None,
                        stall_speed_rad_s=None if stall is None else float(stall),
                        peak_heat_rate_w=float(np.max(heat)), energy_dissipated_j=energy, time_s=times,
                        race_speed_rad_s=w, heat_rate_w=heat, contact_heat_rate_w=contact, acceleration_rad_s2=acc)


def spinup_validity(amap: AccelerationMap, force_n: float, result: SpinupResult) -> dict:
    """The map's validity at each sample of a spin-up (:func:`validity_at`, locked from sync on), as
    runs of samples: {"validity": [{start_time, end_time (s), start_speed, end_speed (rad/s), validity, reason}],
    "outside_validity_time": s (the samples' spacing times the samples not valid)}."""
    runs = []
    times, speeds = result.time_s, result.race_speed_rad_s
    sync_at = result.time_to_sync_s if result.reached_sync else float("inf")
    outside = 0.0
    for k, (t, w) in enumerate(zip(times.tolist(), speeds.tolist())):
        name, reason = validity_at(amap, w, force_n, locked=t >= sync_at)
        if k:
            outside += (t - times[k - 1]) * (runs[-1]["validity"] != "valid")
        if runs and runs[-1]["validity"] == name and runs[-1]["reason"] == reason:
            runs[-1].update(end_time=t, end_speed=w)
        else:
            runs.append({"start_time": t, "end_time": t, "start_speed": w, "end_speed": w, "validity": name,
                         "reason": reason})
    return {"validity": runs, "outside_validity_time": float(outside)}


def _segment_heat_energy(t_start, w_start, seg_a, seg_b, seg_locked, grid, eta, drive, duration_s,
                         locked_heat_w=0.0) -> float:
    """Exact integral of the heat rate over [0, duration] along the segments of the solution: drive * eta(Omega) *
    Omega while sliding, ``locked_heat_w`` (W) while locked.

    In each sliding segment Omega(tau) = c + d exp(b tau) (or Omega0 + rate0 tau when b = 0) stays in one map cell,
    where eta is linear in Omega (eta = e0 + e1 Omega), so the integrand is e0 Omega + e1 Omega^2: closed form.
    """
    total = 0.0
    ends = list(t_start[1:]) + [math.inf]
    for start, end, w0, a, b, locked in zip(t_start, ends, w_start, seg_a, seg_b, seg_locked):
        if start >= duration_s:
            break
        span = min(end, duration_s) - start
        if span <= 0.0:
            continue
        if locked:
            total += locked_heat_w * span
            continue
        rate0 = a + b * w0
        w1 = w0 + rate0 * (span if abs(b * span) < 1e-8 else math.expm1(b * span) / b)
        mid = 0.5 * (w0 + w1)
        i = min(max(_bisect_list(grid, mid) - 1, 0), len(grid) - 2)
        e1 = (eta[i + 1] - eta[i]) / (grid[i + 1] - grid[i])
        e0 = eta[i] - e1 * grid[i]
        if abs(b * span) < 1e-8:
            int_w = w0 * span + 0.5 * rate0 * span ** 2
            int_w2 = w0 ** 2 * span + w0 * rate0 * span ** 2 + rate0 ** 2 * span ** 3 / 3.0
        else:
            d = rate0 / b
            c = w0 - d
            g1 = math.expm1(b * span) / b
            g2 = math.expm1(2.0 * b * span) / (2.0 * b)
            int_w = c * span + d * g1
            int_w2 = c * c * span + 2.0 * c * d * g1 + d * d * g2
        total += drive * max(e0 * int_w + e1 * int_w2, 0.0)
    return total


@dataclass
class SpinupTemperatures:
    """Temperatures of a spin-up under constant W: peak and final per body (K, journal, inner race, balls, outer
    race, housing) and the smallest internal clearance (m)."""

    peak_k: dict
    final_k: dict
    min_internal_clearance_m: float


def spinup_temperatures(accel_map: AccelerationMap, force_n: float, sync_speed_rad_s: float, duration_s: float,
                        step_s: float = 1e-3, initial_speed_rad_s: float = 0.0) -> SpinupTemperatures:
    """The thermal network through a spin-up from ``initial_speed`` under constant ``force_n`` (N) towards
    ``sync_speed`` (rad/s) for ``duration_s``: :class:`BearingTransient` in steps of ``step_s`` (exact each), the
    heat of each step into the network by :func:`heat_network_step`, as the monitor loop does."""
    from .thermal import NODES
    sim = BearingTransient(accel_map, initial_speed_rad_s)
    thermal = thermal_constants(accel_map.params)
    temps = initial_temperatures(thermal)
    peak = list(temps)
    lowest = internal_clearance_m(temps, thermal)
    steps = max(int(round(duration_s / step_s)), 1)
    dt = duration_s / steps
    factors = step_factors(thermal, dt)
    for _ in range(steps):
        before = sim.state
        after = sim.advance(dt, force_n, sync_speed_rad_s)
        heat_network_step(temps, sim.tables, thermal, factors, float(force_n), float(sync_speed_rad_s),
                          after.race_speed_rad_s, dt, after.heat_energy_j - before.heat_energy_j,
                          after.contact_heat_energy_j - before.contact_heat_energy_j)
        peak = [max(p, float(t)) for p, t in zip(peak, temps)]
        lowest = min(lowest, internal_clearance_m(temps, thermal))
    return SpinupTemperatures(dict(zip(NODES, peak)), dict(zip(NODES, (float(t) for t in temps))), float(lowest))


@dataclass
class TransientResult:
    """The transient along sampled inputs; arrays at the input times, SI units."""

    time_s: np.ndarray
    race_speed_rad_s: np.ndarray
    race_acceleration_rad_s2: np.ndarray
    sync_speed_rad_s: np.ndarray
    heat_rate_w: np.ndarray
    contact_heat_rate_w: np.ndarray
    heat_energy_j: np.ndarray
    contact_heat_energy_j: np.ndarray
    locked: np.ndarray
    stalled: np.ndarray
    stall_speed_rad_s: float | None


def simulate(accel_map: AccelerationMap, time_s, contact_force_n, rotor_speed_rad_s,
             rotor_radius_m: float | None = None, initial_speed_rad_s: float = 0.0) -> TransientResult:
    """Race response to sampled inputs W(t) (N) and rotor speed(t) (rad/s), each held until the next sample.

    Omega_sync(t) = rotor speed x rotor radius / (R - d) (default rotor radius R - d - c). Returns the state after
    each sample interval (the first row is the initial state); ``stall_speed_rad_s`` is the speed of the last stall
    detected (None if the race never stalled).
    """
    t = np.asarray(time_s, float)
    force = np.asarray(contact_force_n, float)
    rotor = np.asarray(rotor_speed_rad_s, float)
    if not (t.shape == force.shape == rotor.shape and t.ndim == 1 and t.size >= 2):
        raise ValueError("time_s, contact_force_n and rotor_speed_rad_s must be 1-D arrays of one length >= 2")
    if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise ValueError("time_s must be finite and strictly increasing")
    params = accel_map.params
    sync = params.sync_speed(1.0, rotor_radius_m) * rotor
    sim = BearingTransient(accel_map, initial_speed_rad_s)
    rows = [(initial_speed_rad_s, 0.0, sync[0], 0.0, 0.0, 0.0, 0.0, False, False)]
    stall = None
    for k in range(1, t.size):
        st = sim.advance(t[k] - t[k - 1], force[k - 1], sync[k - 1])
        rows.append((st.race_speed_rad_s, st.race_acceleration_rad_s2, st.sync_speed_rad_s, st.heat_rate_w,
                     st.contact_heat_rate_w, st.heat_energy_j, st.contact_heat_energy_j, st.locked, st.stalled))
        if st.stalled:
            stall = st.race_speed_rad_s
    columns = [np.array(c) for c in zip(*rows)]
    return TransientResult(t, *columns[:7], columns[7].astype(bool), columns[8].astype(bool), stall)
