"""Transient response of the inner race to a rotor contact force W(t) and rotor speed w_rotor(t).

The race obeys I_eff dOmega/dt = I_eff * nu(Omega, W) * Omega_dot_max(W) while the rotor slides on it, where nu
comes from the acceleration map (the quasi-static solution of eqs. 1-9) and Omega_dot_max = mu W (R - d) / I_eff.
Inputs are held constant over each step. Within one speed cell of the map nu is linear in Omega, so
dOmega/dt = a + b Omega is integrated exactly (Omega(t) = Omega_0 + (a + b Omega_0) expm1(b t) / b), cell by cell:
the step size never limits accuracy, only the map's resolution does.

Regimes:

- sliding (W > 0, Omega < Omega_sync): the map above; heat inside the bearing eta(Omega, W) mu W (R - d) Omega, heat
  at the rotor-race contact mu W (R - d)(Omega_sync - Omega) (MODEL_NOTES "Energy and heat");
- locked (the race reached Omega_sync = w_rotor r_rotor / (R - d)): the race turns with the rotor while the friction
  needed to hold it, from the map's locked layer, is at most mu W; the contact then rolls (no contact heat);
- race faster than the rotor surface (Omega > Omega_sync with contact): friction brakes the race at mu W (R - d) / I_eff
  until it locks;
- no contact (W = 0): coast-down under the idle drag torque T_0 + c Omega of seals and lubricant.

A stall is the race settling where nu(Omega, W) = 0 below Omega_sync; :func:`predict` finds it, and the time to
sync, from the map row before it happens.
"""
from __future__ import annotations

import math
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


def predict(accel_map: AccelerationMap, force_n: float, speed_rad_s: float, sync_speed_rad_s: float) -> Prediction:
    """Integrate dt = dOmega / Omega_dot along the map row at ``force_n`` from ``speed`` to ``sync`` (both rad/s).

    Returns the stall speed (where Omega_dot falls to 0 first) or the time to sync, s.
    """
    if force_n <= 0.0 or speed_rad_s >= sync_speed_rad_s:
        return Prediction(None, 0.0 if speed_rad_s >= sync_speed_rad_s and force_n > 0 else None)
    stall = accel_map.stall_speed(force_n, speed_rad_s, sync_speed_rad_s)
    if stall is not None:
        return Prediction(stall, None)
    speeds, nu, _ = accel_map.row(force_n)
    scale = accel_map.params.max_acceleration(force_n)
    grid = np.concatenate([[0.0], speeds, [max(sync_speed_rad_s, speeds[-1]) + 1.0]])
    values = np.concatenate([[nu[0]], nu, [nu[-1]]])
    total = 0.0
    omega = speed_rad_s
    i = max(int(np.searchsorted(grid, omega, side="right")) - 1, 0)
    while omega < sync_speed_rad_s and i < len(grid) - 1:
        upper = min(grid[i + 1], sync_speed_rad_s)
        slope = (values[i + 1] - values[i]) / (grid[i + 1] - grid[i])
        a = scale * (values[i] - slope * grid[i])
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


class BearingTransient:
    """Steps the race speed, heat and state of one bearing through time (see module docstring)."""

    def __init__(self, accel_map: AccelerationMap, initial_speed_rad_s: float = 0.0):
        self.map = accel_map
        p = accel_map.params
        self.params = p
        self.inertia = p.effective_inertia_kg_m2
        self.drive_per_newton = p.rotor_race_friction * p.bore_radius_m   # N m per N of contact force
        self.state = TransientState(race_speed_rad_s=float(initial_speed_rad_s))
        self._grid = [0.0] + accel_map.speeds.tolist()
        self._row_force = None
        self._row = None

    def reset(self, speed_rad_s: float = 0.0) -> None:
        self.state = TransientState(race_speed_rad_s=float(speed_rad_s))

    def _row_for(self, force):
        if force != self._row_force:
            speeds, nu, eta = self.map.row(force)
            self._row = ([nu[0]] + nu.tolist(), [eta[0]] + eta.tolist())
            self._row_force = force
        return self._row

    def advance(self, dt_s: float, force_n: float, sync_speed_rad_s: float) -> TransientState:
        """Advance by ``dt_s`` (s) with the rotor force (N) and sync speed (rad/s) held constant."""
        s = self.state
        force = max(float(force_n), 0.0)
        sync = max(float(sync_speed_rad_s), 0.0)
        omega = s.race_speed_rad_s
        remaining = float(dt_s)
        heat_j = 0.0
        contact_j = 0.0
        locked = s.locked and force > 0.0
        scale = self.params.max_acceleration(force) if force > 0 else 0.0
        drive = self.drive_per_newton * force
        accel = 0.0
        if locked:
            # Keep turning with the rotor while the friction can supply what the bearing needs.
            needed = (sync - omega) / max(remaining, 1e-12)
            ratio, heat_locked = self.map.locked(sync, force)
            available_up = scale * max(self.map.lookup(max(omega, 1.0), force).normalized_acceleration, 0.0)
            if ratio <= 1.0 and -scale <= needed <= available_up:
                accel = needed
                heat_j = heat_locked * remaining
                omega = sync
                remaining = 0.0
            else:
                locked = False
        guard = 0
        while remaining > 0.0 and guard < 10000:
            guard += 1
            if force <= 0.0:
                p = self.params
                a = -p.idle_drag_torque_n_m / self.inertia
                b = -p.idle_viscous_drag_n_m_s / self.inertia
                if omega <= 0.0:
                    omega = 0.0
                    break
                t_stop = _time_to(omega, 0.0, a, b)
                step = min(remaining, t_stop)
                omega, _ = _advance_linear(omega, a, b, step)
                accel = a + b * omega
                if step >= t_stop:
                    omega = 0.0
                remaining -= step
                continue
            if omega >= sync:
                # race faster than the rotor surface: braked by sliding friction until it locks
                a = -scale
                t_lock = (sync - omega) / a if a < 0 else math.inf
                step = min(remaining, t_lock)
                omega_end = omega + a * step
                contact_j += drive * 0.5 * ((omega - sync) + (omega_end - sync)) * step
                omega = omega_end
                accel = a
                remaining -= step
                if step >= t_lock:
                    omega = sync
                    locked = True
                    ratio, heat_locked = self.map.locked(sync, force)
                    heat_j += heat_locked * remaining
                    accel = 0.0
                    remaining = 0.0
                continue
            nu_row, eta_row = self._row_for(force)
            grid = self._grid
            i = max(min(_bisect(grid, omega), len(grid) - 2), 0)
            lo, hi = grid[i], grid[i + 1]
            slope = (nu_row[i + 1] - nu_row[i]) / (hi - lo)
            a = scale * (nu_row[i] - slope * lo)
            b = scale * slope
            rate = a + b * omega
            if omega >= grid[-1] and rate > 0:
                a, b = scale * nu_row[-1], 0.0
                rate = a
                target = sync
            elif rate > 0:
                target = min(hi, sync) if hi > omega else min(grid[min(i + 2, len(grid) - 1)], sync)
            else:
                target = lo if lo < omega else (grid[i - 1] if i > 0 else 0.0)
            t_cross = _time_to(omega, target, a, b)
            step = min(remaining, t_cross)
            start = omega
            omega, integral = _advance_linear(omega, a, b, step)
            if step >= t_cross:
                omega = target
            accel = a + b * omega
            eta0 = _interp(grid, eta_row, start)
            eta1 = _interp(grid, eta_row, omega)
            heat_j += drive * 0.5 * (eta0 * start + eta1 * omega) * step
            contact_j += drive * (sync * step - integral)
            remaining -= step
            if omega <= 0.0 and rate <= 0:
                omega = 0.0
                break
            if step >= t_cross and target == sync:
                locked = True
                ratio, heat_locked = self.map.locked(sync, force)
                heat_j += heat_locked * remaining
                accel = 0.0
                remaining = 0.0
        return self._finish(dt_s, omega, accel, force, sync, locked, heat_j, contact_j)

    def _finish(self, dt_s, omega, accel, force, sync, locked, heat_j, contact_j):
        s = self.state
        point = self.map.lookup(max(omega, 1.0), force) if force > 0 else None
        if locked:
            heat_rate = self.map.locked(sync, force)[1]
            contact_rate = 0.0
        elif force > 0:
            heat_rate = point.heat_rate_w
            contact_rate = self.drive_per_newton * force * abs(sync - omega)
        else:
            heat_rate = self.params.idle_drag_torque_n_m * omega + self.params.idle_viscous_drag_n_m_s * omega ** 2
            contact_rate = 0.0
            heat_j = heat_rate * dt_s  # idle drag dissipates the kinetic energy lost
        stalled = bool(force > 0 and not locked and omega < sync and point is not None
                       and point.normalized_acceleration <= STALL_NU)
        self.state = TransientState(
            time_s=s.time_s + dt_s, race_speed_rad_s=omega, race_acceleration_rad_s2=accel, sync_speed_rad_s=sync,
            contact_force_n=force, heat_rate_w=heat_rate, contact_heat_rate_w=contact_rate,
            heat_energy_j=s.heat_energy_j + heat_j, contact_heat_energy_j=s.contact_heat_energy_j + contact_j,
            separator_force_n=point.separator_force_n if point is not None else 0.0, locked=locked,
            solution_exists=point.valid if point is not None else True, stalled=stalled,
            net_torque_n_m=self.inertia * accel, cage_speed_rad_s=omega * self.params.rolling_cage_ratio)
        return self.state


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

    ``energy_dissipated_j`` is the heat generated inside the bearing over ``duration_s``; the stall speed is
    reported when the race settles below sync (nu <= STALL_NU) or is predicted to.
    """
    sim = BearingTransient(accel_map, initial_speed_rad_s)
    dt = duration_s / samples
    t = np.zeros(samples + 1)
    w = np.zeros(samples + 1)
    q = np.zeros(samples + 1)
    qc = np.zeros(samples + 1)
    acc = np.zeros(samples + 1)
    w[0] = initial_speed_rad_s
    first = accel_map.lookup(max(initial_speed_rad_s, 1.0), force_n)
    q[0] = first.heat_rate_w
    qc[0] = sim.drive_per_newton * force_n * sync_speed_rad_s
    acc[0] = first.acceleration_rad_s2
    time_to_sync = None
    for k in range(1, samples + 1):
        st = sim.advance(dt, force_n, sync_speed_rad_s)
        t[k], w[k], q[k], qc[k], acc[k] = st.time_s, st.race_speed_rad_s, st.heat_rate_w, st.contact_heat_rate_w, \
            st.race_acceleration_rad_s2
        if st.locked and time_to_sync is None:
            prediction = predict(accel_map, force_n, w[k - 1], sync_speed_rad_s)
            time_to_sync = t[k - 1] + (prediction.time_to_sync_s or 0.0)
    final = sim.state
    stall = None
    if not final.locked:
        stall = accel_map.stall_speed(force_n, max(initial_speed_rad_s, 1.0), sync_speed_rad_s)
    return SpinupResult(reached_sync=final.locked, final_speed_rad_s=final.race_speed_rad_s,
                        time_to_sync_s=time_to_sync, stall_speed_rad_s=stall, peak_heat_rate_w=float(np.max(q)),
                        energy_dissipated_j=final.heat_energy_j, time_s=t, race_speed_rad_s=w, heat_rate_w=q,
                        contact_heat_rate_w=qc, acceleration_rad_s2=acc)
