"""The result of one quasi-static solve (paper eqs. 1-9), shared by the solver (:mod:`.quasi_static`) and its ring
closures (:mod:`.closures`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: A ball slides (rather than rolls) when a loaded race contact slips by more than this fraction of its rolling
#: speed (creep within the linear range of a dry contact stays far below it).
GROSS_SLIP_RATIO = 0.01


def slip_ratio(slip_m_s, rolling_speed_m_s, minimum_rolling_speed_m_s: float):
    """Slip of a contact over its rolling speed, the rolling speed floored at ``minimum_rolling_speed_m_s``."""
    return slip_m_s / np.maximum(np.abs(rolling_speed_m_s), minimum_rolling_speed_m_s)


def gross_sliding(inner_slip_ratio, inner_load_n, outer_slip_ratio, outer_load_n):
    """Per ball: True where a loaded race contact (inner or outer) slips by more than GROSS_SLIP_RATIO of its
    rolling speed (:func:`slip_ratio`): the ball slides rather than rolls."""
    return (((np.abs(inner_slip_ratio) > GROSS_SLIP_RATIO) & (inner_load_n > 0)) |
            ((np.abs(outer_slip_ratio) > GROSS_SLIP_RATIO) & (outer_load_n > 0)))


@dataclass
class QuasiStaticSolution:
    """The state of the bearing at one (Omega, W); arrays are per ball (ball 0 under the rotor contact)."""

    race_speed_rad_s: float
    contact_force_n: float
    converged: bool
    reason: str
    race_acceleration_rad_s2: float = math.nan
    normalized_acceleration: float = math.nan
    cage_speed_rad_s: float = math.nan
    theta_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ball_spin_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    element_force_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    inner_load_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    outer_load_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    inner_traction_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    outer_traction_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    element_friction_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    inner_slip_m_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    outer_slip_m_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    element_sliding_m_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    inner_slip_ratio: np.ndarray = field(default_factory=lambda: np.zeros(0))
    outer_slip_ratio: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ball_sliding: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    heat_inner_w: float = math.nan
    heat_outer_w: float = math.nan
    heat_element_w: float = math.nan
    heat_transition_w: float = math.nan
    input_power_w: float = math.nan
    kinetic_power_w: float = math.nan
    separator_force_n: float = math.nan
    rotor_friction_n: float = math.nan
    locked: bool = False
    residual_norm: float = math.nan
    iterations: int = 0
    open_contact: int = -1
    state_vector: np.ndarray | None = None
    ring_closure: str = ""
    contact_gap_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    orbit_speed_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def heat_rate_w(self) -> float:
        """Heat generated inside the bearing, W: traction x slip summed over all contacts, plus the spin energy lost
        in transitions between ball positions (``heat_transition_w``, see
        :meth:`.quasi_static.QuasiStaticSolver.package`)."""
        return self.heat_inner_w + self.heat_outer_w + self.heat_element_w + self.heat_transition_w

    @property
    def balls_sliding(self) -> int:
        return int(np.count_nonzero(self.ball_sliding))

    @property
    def ball_spin_rolling_ratio(self) -> np.ndarray:
        """w_bj over the rolling spin Omega R / (2 r)."""
        return self.ball_spin_rad_s / self._rolling_spin

    @property
    def energy_residual_w(self) -> float:
        """Power in - d/dt(kinetic energy) - dissipation, W (zero on an exact solution)."""
        return self.input_power_w - self.kinetic_power_w - self.heat_rate_w

    _rolling_spin: float = 1.0


class NoSolution(RuntimeError):
    """Raised by :meth:`QuasiStaticSolver.solve_or_raise` when no quasi-static solution exists."""


def cyclic_coloring(count: int, reach: int) -> list[np.ndarray]:
    """Groups of ball indices whose members are more than ``reach`` apart around the ring."""
    colors = np.full(count, -1)
    for j in range(count):
        used = {colors[(j + d) % count] for d in range(-reach, reach + 1) if d}
        c = 0
        while c in used:
            c += 1
        colors[j] = c
    return [np.flatnonzero(colors == c) for c in range(colors.max() + 1)]
