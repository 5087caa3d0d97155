"""The rotor drop: a rotor held by its AMBs until they fail, falling onto its two auxiliary bearings (no ROS).

:class:`DropSimulator` sets up the compiled stepper of :mod:`.dynamics` for a rotor (:class:`.RotorParameters`) and
the bearing of each plane (drive end, non-drive end: their acceleration maps, contact laws, thermal networks) and
runs it, resumably (:meth:`DropSimulator.run_until`: the ``make run`` scenario publishes a drop as it is computed);
:func:`simulate_drop` runs a whole drop into a :class:`DropResult`: the samples, the contact and lift-off events and
the summary (:meth:`DropResult.summary`: first contact, bounces, peak force, backward whirl, sync, peak
temperatures, energies and their balance).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from bearing_ros.model.accel_map import AccelerationMap, build_map
from bearing_ros.model.jit import COMPILED, array
from bearing_ros.model.parameters import BearingParameters, ParameterError
from bearing_ros.model.rotor_contact import CONTACT_LAW, contact_law
from bearing_ros.model.thermal import (NODE_COUNT, NODES, THERMAL_CONSTANTS, internal_clearance_m, rotor_clearance_m,
                                       step_factors, thermal_constants)
from bearing_ros.model.transient import TRANSIENT_STATE, model_constants, model_tables, new_state

import bearing_ros.rotor.dynamics as D
from .parameters import PLANES, RotorParameters
from .whirl import WhirlCriterion, backward_whirl

#: the initial-state keys :class:`DropSimulator` takes (the rest start at rest, centred)
INITIAL_KEYS = {'x_m': D.X, 'y_m': D.Y, 'alpha_rad': D.ALPHA, 'beta_rad': D.BETA, 'vx_m_s': D.VEL + D.X,
                'vy_m_s': D.VEL + D.Y, 'alpha_rate_rad_s': D.VEL + D.ALPHA, 'beta_rate_rad_s': D.VEL + D.BETA}


@dataclass(frozen=True)
class DropOptions:
    """Integration and output settings (docs/drop.md "Integrator")."""

    step_s: float = 2e-5                 # rotor step h (RK4)
    race_substeps: int = 4               # the races and thermal networks advance every race_substeps steps
    sample_period_s: float = 2e-4        # output samples
    #: per plane, a race speed held fixed (rad/s; None: the race model steps it) — for kinematic checks
    held_race_speeds: tuple[float | None, float | None] = (None, None)

    def __post_init__(self):
        for name, value, low, high in (('step_s', self.step_s, 1e-7, 1e-3),
                                       ('sample_period_s', self.sample_period_s, self.step_s, 1.0)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and low <= value <= high):
                raise ParameterError(name, value, f"[{low:g}, {high:g}] s")
        if not (isinstance(self.race_substeps, int) and 1 <= self.race_substeps <= 1000):
            raise ParameterError('race_substeps', self.race_substeps, 'a whole number in [1, 1000]')

    @property
    def sample_every(self) -> int:
        return max(int(round(self.sample_period_s / self.step_s)), 1)


def _records(record_type, records: Sequence[Any]):
    """A holder of ``records`` (one per plane) of ``record_type``: a structured array when compiled, else a list."""
    if not COMPILED:
        return list(records)
    holder = np.empty(len(records), record_type.dtype)
    for i, rec in enumerate(records):
        holder[i] = rec
    return holder


@dataclass
class DropResult:
    """A whole drop: the samples (column arrays named as :data:`.dynamics.DROP_SAMPLE`; per-plane fields are
    (n, 2), temperatures (n, 2, 5)), the contact and lift-off events (time s, plane, kind, normal speed m/s) and the
    inputs."""

    rotor: RotorParameters
    bearings: tuple[BearingParameters, BearingParameters]
    spin_speed_rad_s: float
    options: DropOptions
    samples: dict[str, np.ndarray]
    events: list[tuple[float, int, int, float]]
    wall_time_s: float = math.nan
    whirl_criterion: WhirlCriterion = field(default_factory=WhirlCriterion)

    @property
    def duration_s(self) -> float:
        t = self.samples['time_s']
        return float(t[-1]) if len(t) else 0.0

    def plane_events(self, plane: int, kind: int | None = None) -> list[tuple[float, int, int, float]]:
        return [e for e in self.events if e[1] == plane and (kind is None or e[2] == kind)]

    def bounces(self, plane: int) -> int:
        """Returns to contact after a lift-off at this plane (the first contact is not a bounce)."""
        return max(len(self.plane_events(plane, D.CONTACT)) - 1, 0)

    def energy_balance(self) -> dict[str, float]:
        """The energy balance over the whole drop, J: the loss of mechanical energy (the rotor's kinetic and potential
        energy, the energy stored in contacts and supports, the housings' kinetic energy; plus the AMB and drive work
        put in) against the bearings' internal heat, the contact heat, the races' kinetic
        energy and the support dampers' work; ``residual`` = loss - sinks, ``relative_residual`` over the loss."""
        s = self.samples
        loss = float(s['mechanical_energy_j'][0] - s['mechanical_energy_j'][-1]
                     + s['amb_work_j'][-1] - s['amb_work_j'][0] + s['drive_work_j'][-1] - s['drive_work_j'][0])
        terms = {name: float(np.sum(s[key][-1] - s[key][0])) for name, key in (
            ('bearing_heat_j', 'bearing_heat_j'), ('contact_heat_j', 'contact_heat_j'),
            ('race_kinetic_j', 'race_kinetic_j'), ('damping_j', 'damping_j'))}
        sinks = sum(terms.values())
        return {'rotor_loss_j': loss, **terms, 'sinks_j': sinks, 'residual_j': loss - sinks,
                'relative_residual': (loss - sinks) / loss if loss != 0.0 else math.nan,
                'amb_work_j': float(s['amb_work_j'][-1] - s['amb_work_j'][0]),
                'drive_work_j': float(s['drive_work_j'][-1] - s['drive_work_j'][0])}

    def whirl(self, plane: int):
        """The backward whirl at this plane by :func:`.whirl.backward_whirl` (truth from the orbit)."""
        s = self.samples
        b = self.bearings[plane]
        return backward_whirl(s['time_s'], s['whirl_speed_rad_s'][:, plane], s['contact_force_n'][:, plane],
                              s['spin_speed_rad_s'], b.rotor_radius_m, b.rotor_race_clearance_m,
                              self.support_frequency_rad_s(plane), self.whirl_criterion)

    def support_frequency_rad_s(self, plane: int) -> float:
        """sqrt(k_s / m_plane): the rotor on its support at this plane, m_plane the rotor's mass share of the plane
        (its static load share between the bearing planes), rad/s."""
        z = self.rotor.plane_positions_m
        share = abs(z[1 - plane]) / (abs(z[0]) + abs(z[1]))
        return math.sqrt(self.bearings[plane].support_stiffness_n_m / (self.rotor.mass_kg * share))

    def summary(self) -> dict[str, Any]:
        """The drop in numbers (SI; temperatures K): per plane first contact, bounces, peak force, backward whirl
        onset and whirl speed, race sync, peak temperatures, minimum internal clearance; the energies and their
        balance."""
        s = self.samples
        t = s['time_s']
        planes = {}
        for p, name in enumerate(PLANES):
            contacts = self.plane_events(p, D.CONTACT)
            locked = s['race_locked'][:, p]
            sync_at = float(t[np.argmax(locked)]) if locked.any() else None
            whirl = self.whirl(p)
            planes[name] = {
                'bearing': self.bearings[p].name,
                'first_contact_s': contacts[0][0] if contacts else None,
                'first_impact_speed_m_s': contacts[0][3] if contacts else None,
                'contacts': len(contacts), 'bounces': self.bounces(p),
                'peak_contact_force_n': float(s['contact_force_n'][:, p].max()),
                'backward_whirl': whirl.occurred, 'backward_whirl_onset_s': whirl.onset_s,
                'backward_whirl_speed_rad_s': whirl.speed_rad_s, 'backward_whirl_time_s': whirl.duration_s,
                'reached_sync': sync_at is not None, 'first_sync_s': sync_at,
                'locked_at_end': bool(locked[-1]),
                'final_race_speed_rad_s': float(s['race_speed_rad_s'][-1, p]),
                'final_sync_speed_rad_s': float(s['sync_speed_rad_s'][-1, p]),
                'max_race_speed_rad_s': float(s['race_speed_rad_s'][:, p].max()),
                'peak_temperature_k': {node: float(s['temperature_k'][:, p, i].max())
                                       for i, node in enumerate(NODES)},
                'min_internal_clearance_m': float(s['internal_clearance_m'][:, p].min()),
                'bearing_heat_j': float(s['bearing_heat_j'][-1, p]),
                'contact_heat_j': float(s['contact_heat_j'][-1, p]),
                'damping_j': float(s['damping_j'][-1, p]),
                'peak_heat_rate_w': float((s['heat_rate_w'][:, p] + s['contact_heat_rate_w'][:, p]).max())}
        return {'rotor': self.rotor.name, 'spin_speed_rad_s': self.spin_speed_rad_s,
                'fail_time_s': self.rotor.amb_fail_time_s, 'duration_s': self.duration_s,
                'final_spin_speed_rad_s': float(s['spin_speed_rad_s'][-1]),
                'first_contact_s': min((p['first_contact_s'] for p in planes.values()
                                        if p['first_contact_s'] is not None), default=None),
                'planes': planes, 'energy': self.energy_balance(),
                'step_s': self.options.step_s, 'race_step_s': self.options.step_s * self.options.race_substeps,
                'wall_time_s': self.wall_time_s,
                'realtime_factor': self.duration_s / self.wall_time_s if self.wall_time_s > 0 else None}


class DropSimulator:
    """The drop of ``rotor`` onto ``bearings`` (drive end, non-drive end) from spin ``spin_speed_rad_s``, stepped on
    demand. ``maps``: the bearings' acceleration maps (built or loaded from the cache when not given);
    ``initial``: start values of :data:`INITIAL_KEYS` (default: centred, at rest)."""

    def __init__(self, rotor: RotorParameters, bearings: Sequence[BearingParameters], spin_speed_rad_s: float,
                 options: DropOptions | None = None, maps: Sequence[AccelerationMap] | None = None,
                 initial: Mapping[str, float] | None = None, sample_capacity: int = 1 << 16):
        if not (isinstance(spin_speed_rad_s, (int, float)) and math.isfinite(spin_speed_rad_s)
                and 0.0 <= spin_speed_rad_s <= 1e5):
            raise ParameterError('speed', spin_speed_rad_s, '[0, 1e5] rad/s')
        if len(bearings) != 2:
            raise ValueError('a drop needs the bearings of both planes (drive end, non-drive end)')
        self.rotor = rotor
        self.options = options or DropOptions()
        self.bearings = tuple(rotor.plane_bearing(p, b) for p, b in enumerate(bearings))
        self.spin_speed_rad_s = float(spin_speed_rad_s)
        if maps is None or any(m.params.mechanical_digest() != b.mechanical_digest()
                               for m, b in zip(maps, self.bearings)):
            maps = [build_map(b) for b in self.bearings]
        self.maps = tuple(maps)
        o = self.options
        macro_s = o.step_s * o.race_substeps
        self.config = D.DROP_CONFIG.new()
        self._configure(macro_s)
        self.state = D.ROTOR_STATE.new()
        y = [0.0] * D.NY
        y[D.PSI] = rotor.unbalance_phase_rad
        y[D.VEL + D.PSI] = self.spin_speed_rad_s
        for key, value in (initial or {}).items():
            if key not in INITIAL_KEYS:
                raise ParameterError(key, value, 'one of ' + ', '.join(INITIAL_KEYS))
            y[INITIAL_KEYS[key]] = float(value)
        D.ROTOR_STATE.set(self.state, 'y', np.asarray(y) if COMPILED else y)
        for name in ('k1', 'k2', 'k3', 'k4', 'stage'):
            D.ROTOR_STATE.set(self.state, name, np.zeros(D.NY) if COMPILED else [0.0] * D.NY)
        self.tables = tuple(model_tables(m) for m in self.maps)
        self.constants = tuple(model_constants(b) for b in self.bearings)
        self.thermals = _records(THERMAL_CONSTANTS, [thermal_constants(b) for b in self.bearings])
        self.laws = _records(CONTACT_LAW, [contact_law(b)[0] for b in self.bearings])
        self.races = _records(TRANSIENT_STATE, [new_state(0.0)[0] for _ in self.bearings])
        planes = []
        for p, b in enumerate(self.bearings):
            holder = D.PLANE_STATE.new()
            thermal = self.thermals[p]
            temps = array([b.ambient_temperature_k] * NODE_COUNT)
            held = o.held_race_speeds[p]
            values = {'race_held': held is not None, 'held_speed_rad_s': float(held or 0.0),
                      'temperature_k': list(temps), 'thermal_step_factors': list(step_factors(thermal, macro_s)),
                      'clearance_m': rotor_clearance_m(temps, thermal),
                      'internal_clearance_m': internal_clearance_m(temps, thermal),
                      'min_internal_clearance_m': internal_clearance_m(temps, thermal),
                      'penetration_m': -math.inf}
            for name, value in values.items():
                D.PLANE_STATE.set(holder, name, np.asarray(value) if COMPILED and isinstance(value, list) else value)
            planes.append(holder[0])
        self.planes = _records(D.PLANE_STATE, planes)
        self.rows = D.DROP_SAMPLE.new_list(sample_capacity)
        self.events = D.DROP_EVENT.new_list(1 << 14)
        self.counters = array([0, 0, 0], np.int64)
        self._samples: list[dict[str, np.ndarray]] = []
        self._events: list[tuple[float, int, int, float]] = []
        self._first_sample()

    def _configure(self, macro_s: float) -> None:
        r = self.rotor
        o = self.options
        b = self.bearings
        gx, gy = r.lateral_gravity_m_s2
        lx, ly = r.static_load_xy_n
        z1, z2 = r.amb_drive_end_position_m, r.amb_non_drive_end_position_m
        # the AMBs carry the weight and the side load at equilibrium: F1 + F2 = -(M g + F_s), F1 z1 + F2 z2 = 0
        share = (-z2 / (z1 - z2), z1 / (z1 - z2))
        values = {
            'mass_kg': r.mass_kg, 'transverse_inertia_kg_m2': r.transverse_inertia_kg_m2,
            'polar_inertia_kg_m2': r.polar_inertia_kg_m2, 'plane_z_m': list(r.plane_positions_m),
            'journal_radius_m': [x.rotor_radius_m for x in b], 'bore_radius_m': [x.bore_radius_m for x in b],
            'friction': [x.rotor_race_friction for x in b],
            'race_inertia_kg_m2': [x.effective_inertia_kg_m2 for x in b],
            'amb_z_m': [z1, z2], 'amb_stiffness_n_m': r.amb_stiffness_n_m, 'amb_damping_n_s_m': r.amb_damping_n_s_m,
            'amb_bias_x_n': [-(r.mass_kg * gx + lx) * s for s in share],
            'amb_bias_y_n': [-(r.mass_kg * gy + ly) * s for s in share],
            'fail_time_s': round(r.amb_fail_time_s / o.step_s) * o.step_s,
            'residual_fraction': r.amb_residual_fraction, 'gravity_x_m_s2': gx, 'gravity_y_m_s2': gy,
            'load_x_n': lx, 'load_y_n': ly, 'unbalance_kg_m': r.unbalance_kg_m, 'unbalance_z_m': r.unbalance_position_m,
            'drive_torque_n_m': r.drive_torque_n_m, 'regularisation_speed_m_s': r.friction_regularisation_speed_m_s,
            'step_s': o.step_s, 'race_substeps': o.race_substeps, 'sample_every': o.sample_every}
        for name, value in values.items():
            D.DROP_CONFIG.set(self.config, name, np.asarray(value) if COMPILED and isinstance(value, list) else value)

    def load_compiled(self) -> None:
        """Load the compiled stepper now (numba loads it from its disk cache on the first call, a fraction of a
        second): a call of no steps."""
        D.run_steps(self.config, self.state, self.planes, self.races, self.thermals, self.laws, self.tables,
                    self.constants, 0, self.rows, self.events, self.counters)

    @property
    def time_s(self) -> float:
        return D.ROTOR_STATE.get(self.state, 'time_s')

    def _first_sample(self) -> None:
        D.sample_entry(self.config, self.state, self.planes, self.races, self.laws, self.rows, self.counters)
        self._collect()

    def run_until(self, end_s: float) -> dict[str, np.ndarray]:
        """Step to ``end_s`` (s, whole steps); the samples taken on the way (column arrays)."""
        steps = int(round((end_s - self.time_s) / self.options.step_s))
        capacity = len(self.rows) * self.options.sample_every
        while steps > 0:
            chunk = min(steps, capacity - self.options.sample_every)
            D.run_steps(self.config, self.state, self.planes, self.races, self.thermals, self.laws, self.tables,
                        self.constants, chunk, self.rows, self.events, self.counters)
            steps -= chunk
            self._collect()
        return self._samples[-1] if self._samples else {}

    def _collect(self) -> None:
        n, n_events = int(self.counters[0]), int(self.counters[1])
        if n:
            self._samples.append(sample_columns(self.rows, n))
        for i in range(n_events):
            e = D.DROP_EVENT.as_dict(self.events, i)
            self._events.append((float(e['time_s']), int(e['plane']), int(e['kind']), float(e['normal_speed_m_s'])))
        self.counters[0] = 0
        self.counters[1] = 0

    def result(self, wall_time_s: float = math.nan) -> DropResult:
        """Everything stepped so far."""
        samples = {k: np.concatenate([s[k] for s in self._samples]) for k in self._samples[0]}
        return DropResult(self.rotor, self.bearings, self.spin_speed_rad_s, self.options, samples,
                          list(self._events), wall_time_s)


def sample_columns(rows, n: int) -> dict[str, np.ndarray]:
    """The first ``n`` samples of ``rows`` as column arrays (per-plane fields (n, 2), temperatures (n, 2, 5))."""
    if COMPILED:
        block = rows[:n]
        columns = {name: np.array(block[name]) for name in D.DROP_SAMPLE.names}
    else:
        columns = {name: np.array([getattr(rows[i], name) for i in range(n)]) for name in D.DROP_SAMPLE.names}
    columns['temperature_k'] = columns['temperature_k'].reshape(n, D.PLANE_COUNT, NODE_COUNT)
    columns['race_locked'] = columns['race_locked'].astype(bool)
    return columns


def simulate_drop(rotor: RotorParameters, bearings: Sequence[BearingParameters], spin_speed_rad_s: float,
                  duration_s: float, options: DropOptions | None = None, maps: Sequence[AccelerationMap] | None = None,
                  initial: Mapping[str, float] | None = None) -> DropResult:
    """A whole drop of ``duration_s`` (s) into a :class:`DropResult` (its wall time measured around the stepping)."""
    import time
    if not (isinstance(duration_s, (int, float)) and 0.0 < duration_s <= 3600.0):
        raise ParameterError('duration', duration_s, '(0, 3600] s')
    sim = DropSimulator(rotor, bearings, spin_speed_rad_s, options, maps, initial)
    sim.load_compiled()
    start = time.perf_counter()
    sim.run_until(duration_s)
    return sim.result(time.perf_counter() - start)


def with_friction(bearing: BearingParameters, friction: float) -> BearingParameters:
    """``bearing`` with another rotor-race friction coefficient (a matrix of drops varies it)."""
    return bearing.replace(rotor_race_friction=float(friction))
