"""Transient response of the inner race to a rotor contact force W(t) and rotor speed w_rotor(t).

The race obeys I_eff dOmega/dt = I_eff * nu(Omega, W) * Omega_dot_max(W) while the rotor slides on it, where nu
comes from the acceleration map (the quasi-static solution of eqs. 1-9) and Omega_dot_max = mu W (R - d) / I_eff.
Inputs are held constant over each step. Within one speed cell of the map nu is linear in Omega, so
dOmega/dt = a + b Omega is integrated exactly (Omega(t) = Omega_0 + (a + b Omega_0) expm1(b t) / b), cell by cell:
the step size never limits accuracy, only the map's resolution does.

Regimes:

- sliding (W > 0, Omega < Omega_sync): the map above; heat inside the bearing eta(Omega, W) mu W (R - d) Omega, heat
  at the rotor-race contact mu W (R - d)(Omega_sync - Omega) (MODEL_NOTES "Energy and heat");
- locked (the race reached Omega_sync = w_rotor r_rotor / (R - d)): the race turns with the rotor, and follows changes
  of the rotor speed no faster than the map's acceleration (or the braking mu W (R - d) / I_eff) allows; at constant
  speed the quasi-static equations have the lossless all-rolling solution (no rolling resistance is modelled), so
  the contact rolls and neither contact heat nor bearing heat is generated;
- race faster than the rotor surface (Omega > Omega_sync with contact): friction brakes the race at mu W (R - d) / I_eff
  until it locks;
- no contact (W = 0): coast-down under the idle drag torque T_0 + c Omega of seals and lubricant.

A stall is the race settling where nu(Omega, W) = 0 below Omega_sync; :func:`predict` finds it, and the time to
sync, from the map row before it happens.
"""
from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field

import numpy as np

from .accel_map import AccelerationMap

#: nu below which a race under contact and below sync counts as stalled.
STALL_NU = 0.02


@dataclass
class Prediction:
    """Where the race is heading under constant W from its present speed."""

    stall_speed_rad_s: float | None      # rad/s, None when the race reaches sync
    time_to_sync_s: float | None          # s, None when it stalls first


@dataclass
class TransientState:
    """State of the bearing after a step; SI units."""

    time_s: float = 0.0
    race_speed_rad_s: float = 0.0
    race_acceleration_rad_s2: float = 0.0
    sync_speed_rad_s: float = 0.0
    contact_force_n: float = 0.0
    heat_rate_w: float = 0.0              # generated inside the bearing
    contact_heat_rate_w: float = 0.0      # generated at the rotor-race contact
    heat_energy_j: float = 0.0            # inside the bearing, since start
    contact_heat_energy_j: float = 0.0
    separator_force_n: float = 0.0
    locked: bool = False
    solution_exists: bool = True
    stalled: bool = False
    net_torque_n_m: float = 0.0
    cage_speed_rad_s: float = 0.0


def _force_weights(forces, force):
    """(row k, weight of row k + 1) for linear interpolation between the map's force rows; clamped at the ends."""
    if force <= forces[0]:
        return 0, 0.0
    if force >= forces[-1]:
        return len(forces) - 2, 1.0
    k = bisect_right(forces, force) - 1
    return k, (force - forces[k]) / (forces[k + 1] - forces[k])


def predict(accel_map: AccelerationMap, force_n: float, speed_rad_s: float, sync_speed_rad_s: float) -> Prediction:
    """Integrate dt = dOmega / Omega_dot along the map row at ``force_n`` from ``speed`` to ``sync`` (both rad/s).

    Returns the stall speed (the first speed where Omega_dot falls to 0, as :meth:`AccelerationMap.stall_speed`) or
    the time to sync, s.
    """
    predictor = getattr(accel_map, "_row_predictor", None)
    if predictor is None:
        predictor = accel_map._row_predictor = _RowPredictor(accel_map)
    return predictor(force_n, speed_rad_s, sync_speed_rad_s)


class _RowPredictor:
    """:func:`predict` for one map, on Python lists: the map row is interpolated lazily, only where the integration
    looks (built once per map)."""

    def __init__(self, amap):
        self.speeds = amap.speeds.tolist()
        self.forces = amap.forces.tolist()
        self.nu = amap.nu_filled.tolist()
        self.params = amap.params

    def _weights(self, force):
        return _force_weights(self.forces, force)

    def __call__(self, force_n, speed_rad_s, sync_speed_rad_s):
        if force_n <= 0.0 or speed_rad_s >= sync_speed_rad_s:
            return Prediction(None, 0.0 if speed_rad_s >= sync_speed_rad_s and force_n > 0 else None)
        k, fw = self._weights(force_n)
        lo_row, hi_row = self.nu[k], self.nu[k + 1]
        speeds = self.speeds
        n = len(speeds)

        def nu(i):
            a = lo_row[i]
            return a + fw * (hi_row[i] - a)

        # accel_map.stall_speed
        start = max(speed_rad_s, speeds[0])
        i0 = bisect_left(speeds, start)
        sync = sync_speed_rad_s
        for i in range(max(i0, 1), n):
            if speeds[i - 1] >= sync:
                break
            b = nu(i)
            if b <= 0.0:
                a = nu(i - 1)
                s = speeds[i - 1] + (speeds[i] - speeds[i - 1]) * (a / (a - b) if a != b else 0.0)
                if s < start:
                    return Prediction(start, None)
                if s < sync:
                    return Prediction(float(s), None)
                break
        # the time-to-sync integration of transient.predict, grid [0, speeds..., max(sync, top) + 1]
        scale = self.params.max_acceleration(force_n)
        top = max(sync, speeds[-1]) + 1.0

        def grid(j):
            return 0.0 if j == 0 else (speeds[j - 1] if j <= n else top)

        def value(j):
            return nu(0) if j == 0 else (nu(j - 1) if j <= n else nu(n - 1))

        total = 0.0
        omega = speed_rad_s
        if omega < 0.0:
            i = 0
        else:
            i = max(bisect_right(speeds, omega), 0)     # searchsorted(grid, omega, 'right') - 1
        while omega < sync and i < n + 1:
            g0, g1 = grid(i), grid(i + 1)
            v0, v1 = value(i), value(i + 1)
            upper = min(g1, sync)
            slope = (v1 - v0) / (g1 - g0)
            a = scale * (v0 - slope * g0)
            b = scale * slope
            dt = _time_to(omega, upper, a, b)
            if not math.isfinite(dt):
                return Prediction(omega, None)
            total += dt
            omega = upper
            i += 1
        return Prediction(None, total)


def _time_to(start, target, a, b):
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


def _advance_linear(start, a, b, dt):
    """Omega(dt) and the integral of Omega over dt for dOmega/dt = a + b Omega."""
    rate0 = a + b * start
    if abs(b * dt) < 1e-8:
        end = start + rate0 * dt
        return end, start * dt + 0.5 * rate0 * dt * dt
    growth = math.expm1(b * dt) / b
    end = start + rate0 * growth
    return end, (end - start - a * dt) / b


def _list_tables(accel_map: AccelerationMap) -> dict:
    """The map's tables as Python lists with a leading speed 0 (values held below the first grid speed), built once
    per map: list indexing is what keeps a transient step at a few microseconds."""
    cached = getattr(accel_map, "_transient_tables", None)
    if cached is None:
        def extend(table):
            return [[row[0]] + row for row in np.asarray(table, float).tolist()]
        cached = {"grid": [0.0] + accel_map.speeds.tolist(), "forces": accel_map.forces.tolist(),
                  "nu": extend(accel_map.nu_filled), "eta": extend(accel_map.eta_filled),
                  "sep": extend(accel_map.sep_filled),
                  "valid": [[bool(row[0])] + [bool(v) for v in row] for row in accel_map.valid]}
        accel_map._transient_tables = cached
    return cached


class BearingTransient:
    """Steps the race speed, heat and state of one bearing through time (see module docstring).

    :meth:`advance` updates :attr:`state` in place and returns it (copy it with ``dataclasses.replace`` to keep a
    history); the hot path works on Python lists so that one step costs a few microseconds.
    """

    def __init__(self, accel_map: AccelerationMap, initial_speed_rad_s: float = 0.0):
        self.map = accel_map
        p = accel_map.params
        self.params = p
        self.inertia = p.effective_inertia_kg_m2
        self.drive_per_newton = p.rotor_race_friction * p.bore_radius_m   # N m per N of contact force
        self.accel_per_newton = self.drive_per_newton / self.inertia       # Omega_dot_max / W
        self.idle_a = -p.idle_drag_torque_n_m / self.inertia
        self.idle_b = -p.idle_viscous_drag_n_m_s / self.inertia
        self.cage_ratio = p.rolling_cage_ratio
        tables = _list_tables(accel_map)
        self._grid, self._forces = tables["grid"], tables["forces"]
        self._nu, self._eta, self._sep, self._valid = tables["nu"], tables["eta"], tables["sep"], tables["valid"]
        self.state = TransientState(race_speed_rad_s=float(initial_speed_rad_s))

    def reset(self, speed_rad_s: float = 0.0) -> None:
        self.state = TransientState(race_speed_rad_s=float(speed_rad_s))

    # --- map access on lists ---------------------------------------------------------------------------------
    def _force_index(self, force):
        return _force_weights(self._forces, force)

    def _speed_index(self, omega):
        grid = self._grid
        i = bisect_right(grid, omega) - 1
        if i < 0:
            return 0
        if i > len(grid) - 2:
            return len(grid) - 2
        return i

    @staticmethod
    def _blend(table, k, fw, i):
        lo = table[k][i] + fw * (table[k + 1][i] - table[k][i])
        hi = table[k][i + 1] + fw * (table[k + 1][i + 1] - table[k][i + 1])
        return lo, hi

    def _value(self, table, k, fw, omega):
        i = self._speed_index(omega)
        lo, hi = self._blend(table, k, fw, i)
        grid = self._grid
        f = (omega - grid[i]) / (grid[i + 1] - grid[i])
        if f > 1.0:
            f = 1.0
        return lo + f * (hi - lo)

    @staticmethod
    def _locked_values(k, fw, omega):
        """(friction needed / mu W, heat W) with the race turning with the rotor at constant speed: the quasi-static
        equations then have the lossless all-rolling solution (the model has no rolling resistance)."""
        return 0.0, 0.0

    # --- stepping --------------------------------------------------------------------------------------------
    def advance(self, dt_s: float, force_n: float, sync_speed_rad_s: float) -> TransientState:
        """Advance by ``dt_s`` (s) with the rotor force (N) and sync speed (rad/s) held constant."""
        s = self.state
        force = force_n if force_n > 0.0 else 0.0
        sync = sync_speed_rad_s if sync_speed_rad_s > 0.0 else 0.0
        omega = s.race_speed_rad_s
        remaining = dt_s
        heat_j = 0.0
        contact_j = 0.0
        accel = 0.0
        locked = s.locked and force > 0.0
        cell = None
        grid = self._grid
        top = grid[-1]
        if force > 0.0:
            k, fw = self._force_index(force)
            scale = self.accel_per_newton * force
            drive = self.drive_per_newton * force
        if locked:
            # keep turning with the rotor while the friction can supply what the bearing needs
            needed = (sync - omega) / remaining if remaining > 0 else 0.0
            ratio, heat_locked = self._locked_values(k, fw, sync)
            available = scale * max(self._value(self._nu, k, fw, omega), 0.0)
            if ratio <= 1.0 and -scale <= needed <= available:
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
                a, b = self.idle_a, self.idle_b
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
                    heat_j += self._locked_values(k, fw, sync)[1] * remaining
                    accel = 0.0
                    remaining = 0.0
                continue
            i = self._speed_index(omega)
            lo, hi = grid[i], grid[i + 1]
            nu_lo, nu_hi = self._blend(self._nu, k, fw, i)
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
                    target = grid[i + 2] if i + 2 < len(grid) and grid[i + 2] < sync else sync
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
            eta_lo, eta_hi = self._blend(self._eta, k, fw, i)
            cell = (lo, hi, i, nu_lo, nu_hi, eta_lo, eta_hi)
            span = hi - lo
            e0 = eta_lo + (eta_hi - eta_lo) * min((start - lo) / span, 1.0)
            e1 = eta_lo + (eta_hi - eta_lo) * min(max((omega - lo) / span, 0.0), 1.0)
            heat_j += drive * 0.5 * (e0 * start + e1 * omega) * step
            contact_j += drive * (sync * step - integral)
            remaining -= step
            if omega <= 0.0 and rate <= 0.0:
                omega = 0.0
                break
            if step >= t_cross and target == sync and rate > 0.0:
                locked = True
                heat_j += self._locked_values(k, fw, sync)[1] * remaining
                accel = 0.0
                remaining = 0.0
        # --- outputs
        s.time_s += dt_s
        s.race_speed_rad_s = omega
        s.race_acceleration_rad_s2 = accel
        s.sync_speed_rad_s = sync
        s.contact_force_n = force
        s.locked = locked
        s.net_torque_n_m = self.inertia * accel
        s.cage_speed_rad_s = omega * self.cage_ratio
        if force > 0.0:
            if cell is None or not (cell[0] <= omega <= cell[1]):
                i = self._speed_index(omega)
                nu_lo, nu_hi = self._blend(self._nu, k, fw, i)
                eta_lo, eta_hi = self._blend(self._eta, k, fw, i)
                cell = (grid[i], grid[i + 1], i, nu_lo, nu_hi, eta_lo, eta_hi)
            lo, hi, i, nu_lo, nu_hi, eta_lo, eta_hi = cell
            f = (omega - lo) / (hi - lo)
            if f > 1.0:
                f = 1.0
            sep_lo, sep_hi = self._blend(self._sep, k, fw, i)
            s.separator_force_n = sep_lo + f * (sep_hi - sep_lo)
            valid = self._valid
            s.solution_exists = valid[k][i] and valid[k][i + 1] and valid[k + 1][i] and valid[k + 1][i + 1]
            if locked:
                s.heat_rate_w = 0.0          # locked at constant speed: the lossless all-rolling state
                s.contact_heat_rate_w = 0.0
                s.stalled = False
            else:
                eta = eta_lo + f * (eta_hi - eta_lo)
                s.heat_rate_w = (eta if eta > 0.0 else 0.0) * drive * omega
                s.contact_heat_rate_w = drive * abs(sync - omega)
                s.stalled = omega < sync and nu_lo + f * (nu_hi - nu_lo) <= STALL_NU
        else:
            s.separator_force_n = 0.0
            s.solution_exists = True
            s.heat_rate_w = -self.inertia * accel * omega if omega > 0 else 0.0   # idle drag dissipates
            s.contact_heat_rate_w = 0.0
            s.stalled = False
            heat_j = s.heat_rate_w * dt_s
        s.heat_energy_j += heat_j
        s.contact_heat_energy_j += contact_j
        return s


def _bisect(grid, value):
    lo, hi = 0, len(grid)
    while lo < hi:
        mid = (lo + hi) // 2
        if grid[mid] <= value:
            lo = mid + 1
        else:
            hi = mid
    return lo - 1


def _interp(grid, values, x):
    i = max(min(_bisect(grid, x), len(grid) - 2), 0)
    f = (x - grid[i]) / (grid[i + 1] - grid[i])
    return values[i] + f * (values[i + 1] - values[i])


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
    speed cells (dOmega/dt = a + b Omega in each), up to sync (then locked) or to the cell where dOmega/dt reaches
    zero (the stall). The ``samples + 1`` outputs are then evaluated in closed form, vectorised; the result equals
    stepping :class:`BearingTransient` (tested). ``energy_dissipated_j`` is the heat generated inside the bearing over
    ``duration_s`` (trapezoidal over a fine grid of the exact solution); the stall speed is reported when the race
    settles below sync.
    """
    if not (force_n > 0 and sync_speed_rad_s > 0 and duration_s > 0 and samples >= 1):
        raise ValueError("spinup needs force_n > 0, sync_speed_rad_s > 0, duration_s > 0, samples >= 1")
    params = accel_map.params
    tables = _list_tables(accel_map)
    k, fw = _force_weights(tables["forces"], force_n)
    grid = np.asarray(tables["grid"])
    nu = np.asarray(tables["nu"][k]) + fw * (np.asarray(tables["nu"][k + 1]) - np.asarray(tables["nu"][k]))
    eta = np.asarray(tables["eta"][k]) + fw * (np.asarray(tables["eta"][k + 1]) - np.asarray(tables["eta"][k]))
    scale = params.max_acceleration(force_n)
    drive = params.rotor_race_friction * params.bore_radius_m * force_n
    sync = float(sync_speed_rad_s)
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
        i = min(max(bisect_right(grid_l, omega) - 1, 0), len(grid_l) - 2)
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
                dt = _time_to(omega, target, a, b)
                if not math.isfinite(dt):
                    stall = omega
                    break
                t, omega = t + dt, target
                continue
            break
        target = sync if omega >= grid_l[-1] else min(hi if hi > omega else grid_l[min(i + 2, len(grid_l) - 1)], sync)
        dt = _time_to(omega, target, a, b)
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
        heat = np.where(locked, 0.0, np.maximum(np.interp(w, grid, eta), 0.0) * drive * w)
        contact = np.where(locked, 0.0, drive * np.abs(sync - w))
        return w, acc, heat, contact
    times = np.linspace(0.0, duration_s, samples + 1)
    w, acc, heat, contact = state_at(times)
    energy = _segment_heat_energy(t_start, w_start, seg_a, seg_b, seg_locked, grid_l, eta.tolist(), drive, duration_s)
    reached = bool(time_to_sync is not None and time_to_sync <= duration_s)
    if reached:
        stall = None
    return SpinupResult(reached_sync=reached, final_speed_rad_s=float(w[-1]),
                        time_to_sync_s=time_to_sync if reached else None,
                        stall_speed_rad_s=None if stall is None else float(stall),
                        peak_heat_rate_w=float(np.max(heat)), energy_dissipated_j=energy, time_s=times,
                        race_speed_rad_s=w, heat_rate_w=heat, contact_heat_rate_w=contact, acceleration_rad_s2=acc)


def _segment_heat_energy(t_start, w_start, seg_a, seg_b, seg_locked, grid, eta, drive, duration_s) -> float:
    """Exact integral of the heat rate drive * eta(Omega) * Omega over [0, duration] along the segments of the solution.

    In each segment Omega(tau) = c + d exp(b tau) (or Omega0 + rate0 tau when b = 0) stays in one map cell, where eta
    is linear in Omega (eta = e0 + e1 Omega), so the integrand is e0 Omega + e1 Omega^2: closed form.
    """
    total = 0.0
    ends = list(t_start[1:]) + [math.inf]
    for start, end, w0, a, b, locked in zip(t_start, ends, w_start, seg_a, seg_b, seg_locked):
        if start >= duration_s:
            break
        span = min(end, duration_s) - start
        if locked or span <= 0.0:
            continue
        rate0 = a + b * w0
        w1 = w0 + rate0 * (span if abs(b * span) < 1e-8 else math.expm1(b * span) / b)
        mid = 0.5 * (w0 + w1)
        i = min(max(bisect_right(grid, mid) - 1, 0), len(grid) - 2)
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


def simulate(accel_map: AccelerationMap, time_s, contact_force_n, rotor_speed_rad_s, rotor_radius_m: float | None = None,
             initial_speed_rad_s: float = 0.0) -> TransientResult:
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
