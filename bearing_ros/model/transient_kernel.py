"""Compiled (numba) twin of :meth:`BearingTransient.advance` and of ``ModelRunner.advance_to``'s sub-step loop.

Feasibility piece of issue 4 (offline re-simulation at >= 200x real time): the node and the re-simulation must step
with the same floating-point operations so that offline results stay bit-identical to the live node. This module
therefore transcribes :meth:`bearing_ros.model.transient.BearingTransient.advance` line by line - same operations,
same order, same branches, no ``fastmath`` - onto numpy copies of the map tables of ``transient._list_tables``.
``test/test_transient_kernel.py`` runs both on randomized input sequences and asserts equality with ``==``.
Any change to ``BearingTransient.advance`` (or ``_locked_values``, ``_time_to``, ``_advance_linear``,
``_force_weights``) must be made here too; the test catches a mismatch.

Layout
------
- ``tables``: ``(grid, forces, nu, eta, sep, valid)``, see :func:`kernel_tables` (grid with the leading speed 0,
  tables with the leading column, ``valid`` as uint8).
- ``params``: float64 ``[inertia, drive_per_newton, accel_per_newton, idle_a, idle_b, cage_ratio]`` taken from a
  ``BearingTransient`` (:func:`kernel_params`), so the derived constants are the Python ones.
- ``state``: float64 array of length :data:`N_STATE`, fields as in ``TransientState`` (index constants below;
  the booleans as 0.0 / 1.0). :func:`state_to_array` / :func:`array_to_state` convert.

numba is optional: importing this module without numba raises ImportError (callers fall back to the Python model).
"""
from __future__ import annotations

import math
import os

import numpy as np

from .load_distribution import default_cache_dir

# numba's on-disk cache of the compiled functions: beside the model caches (an installed package tree may be
# read-only), unless NUMBA_CACHE_DIR is set. Must be set before numba is imported.
os.environ.setdefault('NUMBA_CACHE_DIR', str(default_cache_dir() / 'numba'))

from numba import njit  # noqa: E402

from .transient import STALL_NU, BearingTransient, TransientState, _list_tables

# --- state layout ------------------------------------------------------------------------------------------------
TIME, OMEGA, ACCEL, SYNC, FORCE, HEAT_RATE, CONTACT_HEAT_RATE, HEAT_J, CONTACT_HEAT_J, SEP, LOCKED, SOLUTION, \
    STALLED, TORQUE, CAGE = range(15)
N_STATE = 15
STATE_FIELDS = ("time_s", "race_speed_rad_s", "race_acceleration_rad_s2", "sync_speed_rad_s", "contact_force_n",
                "heat_rate_w", "contact_heat_rate_w", "heat_energy_j", "contact_heat_energy_j", "separator_force_n",
                "locked", "solution_exists", "stalled", "net_torque_n_m", "cage_speed_rad_s")
_BOOL_FIELDS = {"locked", "solution_exists", "stalled"}
# --- params layout
P_INERTIA, P_DRIVE, P_ACCEL, P_IDLE_A, P_IDLE_B, P_CAGE = range(6)


def kernel_tables(accel_map):
    """The map tables of ``transient._list_tables`` as numpy arrays (the same float64 values)."""
    t = _list_tables(accel_map)
    return (np.array(t["grid"], dtype=np.float64), np.array(t["forces"], dtype=np.float64),
            np.array(t["nu"], dtype=np.float64), np.array(t["eta"], dtype=np.float64),
            np.array(t["sep"], dtype=np.float64), np.array(t["valid"], dtype=np.uint8))


def kernel_params(sim: BearingTransient) -> np.ndarray:
    return np.array([sim.inertia, sim.drive_per_newton, sim.accel_per_newton, sim.idle_a, sim.idle_b,
                     sim.cage_ratio], dtype=np.float64)


def state_to_array(state: TransientState) -> np.ndarray:
    return np.array([float(getattr(state, name)) for name in STATE_FIELDS], dtype=np.float64)


def array_to_state(arr, state: TransientState | None = None) -> TransientState:
    """Write the array into ``state`` (a new TransientState if None) and return it."""
    state = TransientState() if state is None else state
    for j, name in enumerate(STATE_FIELDS):
        value = float(arr[j])
        setattr(state, name, value != 0.0 if name in _BOOL_FIELDS else value)
    return state


# --- helpers with CPython's exact semantics ------------------------------------------------------------------------
@njit(cache=True)
def _pmin(a, b):
    """Python's min(a, b) for two floats: a unless b < a."""
    return b if b < a else a


@njit(cache=True)
def _pmax(a, b):
    """Python's max(a, b) for two floats: a unless b > a."""
    return b if b > a else a


@njit(cache=True)
def _bisect_right(arr, x):
    """bisect.bisect_right(arr, x) on a sorted array."""
    return np.searchsorted(arr, x, side='right')


@njit(cache=True)
def _force_weights(forces, force):
    if force <= forces[0]:
        return 0, 0.0
    if force >= forces[forces.shape[0] - 1]:
        return forces.shape[0] - 2, 1.0
    k = _bisect_right(forces, force) - 1
    return k, (force - forces[k]) / (forces[k + 1] - forces[k])


@njit(cache=True)
def _speed_index(grid, omega):
    i = _bisect_right(grid, omega) - 1
    if i < 0:
        return 0
    if i > grid.shape[0] - 2:
        return grid.shape[0] - 2
    return i


@njit(cache=True)
def _blend(table, k, fw, i):
    lo = table[k, i] + fw * (table[k + 1, i] - table[k, i])
    hi = table[k, i + 1] + fw * (table[k + 1, i + 1] - table[k, i + 1])
    return lo, hi


@njit(cache=True)
def _value(grid, table, k, fw, omega):
    i = _speed_index(grid, omega)
    lo, hi = _blend(table, k, fw, i)
    f = (omega - grid[i]) / (grid[i + 1] - grid[i])
    if f > 1.0:
        f = 1.0
    return lo + f * (hi - lo)


@njit(cache=True)
def _locked_heat():
    """``BearingTransient._locked_values``: (friction ratio, heat W) = (0, 0), the lossless all-rolling state."""
    return 0.0, 0.0


@njit(cache=True)
def _time_to(start, target, a, b):
    rate0 = a + b * start
    rate1 = a + b * target
    if target == start:
        return 0.0
    if (target - start) * rate0 <= 0 or (target - start) * rate1 <= 0:
        return math.inf
    if abs(b) * abs(target - start) < 1e-9 * abs(rate0):
        return (target - start) / rate0
    return math.log(rate1 / rate0) / b


@njit(cache=True)
def _advance_linear(start, a, b, dt):
    rate0 = a + b * start
    if abs(b * dt) < 1e-8:
        end = start + rate0 * dt
        return end, start * dt + 0.5 * rate0 * dt * dt
    growth = math.expm1(b * dt) / b
    end = start + rate0 * growth
    return end, (end - start - a * dt) / b


# --- the step ------------------------------------------------------------------------------------------------------
@njit(cache=True)
def advance(state, tables, params, dt_s, force_n, sync_speed_rad_s):
    """:meth:`BearingTransient.advance` on ``state`` (updated in place)."""
    grid, forces, nu_t, eta_t, sep_t, valid = tables
    inertia = params[P_INERTIA]
    drive_per_newton = params[P_DRIVE]
    accel_per_newton = params[P_ACCEL]
    idle_a = params[P_IDLE_A]
    idle_b = params[P_IDLE_B]
    cage_ratio = params[P_CAGE]
    ng = grid.shape[0]

    force = force_n if force_n > 0.0 else 0.0
    sync = sync_speed_rad_s if sync_speed_rad_s > 0.0 else 0.0
    omega = state[OMEGA]
    remaining = dt_s
    heat_j = 0.0
    contact_j = 0.0
    accel = 0.0
    locked = state[LOCKED] != 0.0 and force > 0.0
    have_cell = False
    c_lo = c_hi = c_nu_lo = c_nu_hi = c_eta_lo = c_eta_hi = 0.0
    c_i = 0
    top = grid[ng - 1]
    k = 0
    fw = 0.0
    scale = 0.0
    drive = 0.0
    if force > 0.0:
        k, fw = _force_weights(forces, force)
        scale = accel_per_newton * force
        drive = drive_per_newton * force
    if locked:
        needed = (sync - omega) / remaining if remaining > 0 else 0.0
        ratio, heat_locked = _locked_heat()
        available = scale * _pmax(_value(grid, nu_t, k, fw, omega), 0.0)
        if ratio <= 1.0 and -scale <= needed and needed <= available:
            accel = needed
            heat_j = heat_locked * remaining
            omega = sync
            remaining = 0.0
        else:
            locked = False
    guard = 0
    while remaining > 0.0 and guard < 1000:
        guard += 1
        if force <= 0.0:                                  # coast-down under idle drag
            if omega <= 0.0:
                omega = 0.0
                break
            a, b = idle_a, idle_b
            t_stop = _time_to(omega, 0.0, a, b)
            step = remaining if remaining < t_stop else t_stop
            omega, _ = _advance_linear(omega, a, b, step)
            accel = a + b * omega
            if step >= t_stop:
                omega = 0.0
            remaining -= step
            continue
        if omega >= sync:                                 # braked by the rotor until it locks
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
                heat_j += _locked_heat()[1] * remaining
                accel = 0.0
                remaining = 0.0
            continue
        i = _speed_index(grid, omega)
        lo, hi = grid[i], grid[i + 1]
        nu_lo, nu_hi = _blend(nu_t, k, fw, i)
        if omega >= top:
            a, b = scale * nu_hi, 0.0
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
        t_cross = _time_to(omega, target, a, b) if rate != 0.0 else math.inf
        step = remaining if remaining < t_cross else t_cross
        start = omega
        omega, integral = _advance_linear(omega, a, b, step)
        if step >= t_cross:
            omega = target
        accel = a + b * omega
        eta_lo, eta_hi = _blend(eta_t, k, fw, i)
        have_cell = True
        c_lo, c_hi, c_i, c_nu_lo, c_nu_hi, c_eta_lo, c_eta_hi = lo, hi, i, nu_lo, nu_hi, eta_lo, eta_hi
        span = hi - lo
        e0 = eta_lo + (eta_hi - eta_lo) * _pmin((start - lo) / span, 1.0)
        e1 = eta_lo + (eta_hi - eta_lo) * _pmin(_pmax((omega - lo) / span, 0.0), 1.0)
        heat_j += drive * 0.5 * (e0 * start + e1 * omega) * step
        contact_j += drive * (sync * step - integral)
        remaining -= step
        if omega <= 0.0 and rate <= 0.0:
            omega = 0.0
            break
        if step >= t_cross and target == sync and rate > 0.0:
            locked = True
            heat_j += _locked_heat()[1] * remaining
            accel = 0.0
            remaining = 0.0
    # --- outputs
    state[TIME] += dt_s
    state[OMEGA] = omega
    state[ACCEL] = accel
    state[SYNC] = sync
    state[FORCE] = force
    state[LOCKED] = 1.0 if locked else 0.0
    state[TORQUE] = inertia * accel
    state[CAGE] = omega * cage_ratio
    if force > 0.0:
        if not have_cell or not (c_lo <= omega and omega <= c_hi):
            i = _speed_index(grid, omega)
            nu_lo, nu_hi = _blend(nu_t, k, fw, i)
            eta_lo, eta_hi = _blend(eta_t, k, fw, i)
            c_lo, c_hi, c_i, c_nu_lo, c_nu_hi, c_eta_lo, c_eta_hi = grid[i], grid[i + 1], i, nu_lo, nu_hi, eta_lo, eta_hi
        i = c_i
        f = (omega - c_lo) / (c_hi - c_lo)
        if f > 1.0:
            f = 1.0
        sep_lo, sep_hi = _blend(sep_t, k, fw, i)
        state[SEP] = sep_lo + f * (sep_hi - sep_lo)
        ok = valid[k, i] != 0 and valid[k, i + 1] != 0 and valid[k + 1, i] != 0 and valid[k + 1, i + 1] != 0
        state[SOLUTION] = 1.0 if ok else 0.0
        if locked:
            state[HEAT_RATE] = 0.0
            state[CONTACT_HEAT_RATE] = 0.0
            state[STALLED] = 0.0
        else:
            eta = c_eta_lo + f * (c_eta_hi - c_eta_lo)
            state[HEAT_RATE] = (eta if eta > 0.0 else 0.0) * drive * omega
            state[CONTACT_HEAT_RATE] = drive * abs(sync - omega)
            stalled = omega < sync and c_nu_lo + f * (c_nu_hi - c_nu_lo) <= STALL_NU
            state[STALLED] = 1.0 if stalled else 0.0
    else:
        state[SEP] = 0.0
        state[SOLUTION] = 1.0
        state[HEAT_RATE] = -inertia * accel * omega if omega > 0 else 0.0
        state[CONTACT_HEAT_RATE] = 0.0
        state[STALLED] = 0.0
        heat_j = state[HEAT_RATE] * dt_s
    state[HEAT_J] += heat_j
    state[CONTACT_HEAT_J] += contact_j


@njit(cache=True)
def advance_n(state, tables, params, n, h, force_n, sync_rad_s):
    """``n`` sub-steps of ``h`` s with the inputs held, as ``ModelRunner.advance_to``'s loop: returns the race angle
    turned (trapezoidal sum over the sub-steps, not wrapped)."""
    omega = state[OMEGA]
    angle = 0.0
    for _ in range(n):
        advance(state, tables, params, h, force_n, sync_rad_s)
        angle += 0.5 * (omega + state[OMEGA]) * h
        omega = state[OMEGA]
    return angle


@njit(cache=True)
def _turn(angles, race_angle, cage_ratio, two_pi):
    if math.isfinite(race_angle):
        angles[0] = (angles[0] + race_angle) % two_pi
        angles[1] = (angles[1] + race_angle * cage_ratio) % two_pi


@njit(cache=True)
def runner_advance(state, tables, params, angles, n, max_steps, step_s, force_n, sync_rad_s):
    """The body of ``ModelRunner.advance_to`` after ``n`` (whole sub-steps due, > 0) is known, with the catch-up
    step: updates ``state`` and ``angles`` = [race_angle, cage_angle] in place, returns (taken, catchups added)."""
    two_pi = 2.0 * math.pi
    cage_ratio = params[P_CAGE]
    taken = 0
    catchups = 0
    if n > max_steps:
        extra = n - max_steps
        omega0 = state[OMEGA]
        advance(state, tables, params, extra * step_s, force_n, sync_rad_s)
        _turn(angles, 0.5 * (omega0 + state[OMEGA]) * extra * step_s, cage_ratio, two_pi)
        catchups += 1
        taken += 1
        n = max_steps
    angle = advance_n(state, tables, params, n, step_s, force_n, sync_rad_s)
    _turn(angles, angle, cage_ratio, two_pi)
    taken += n
    return taken, catchups
