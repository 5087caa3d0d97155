"""Traction laws at the contacts of the bearing (paper eqs. 8 and 9, Fig. 3).

Two kinds of contact:

- ball-race contacts, eq. 8: ``T = P * mu(slip, rolling)``, where ``slip`` is the sliding speed of the race
  surface over the ball surface (m/s, signed) and ``rolling`` the entrainment (mean surface) speed (m/s);
- ball-ball or ball-pocket contacts, eq. 9: ``F = H * mu(sliding)`` for pure sliding (m/s, signed).

Each law returns the traction coefficient and, through ``derivatives``, the coefficient together with its
partial derivatives (slip and rolling speed for a race law, sliding speed for an element law), so that the
quasi-static solver can build its Jacobian analytically. At a kink (the Coulomb cap, the floor on the rolling
speed) the derivative is the one of the branch that is active there: a generalized derivative. A new law is
a new class with the same methods.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from .parameters import BearingParameters


class RaceTraction(Protocol):
    """Traction coefficient T/P at a ball-race contact as a function of slip and rolling speed (m/s)."""

    def coefficient(self, slip_m_s: np.ndarray, rolling_m_s: np.ndarray) -> np.ndarray: ...

    def is_sliding(self, slip_m_s: np.ndarray, rolling_m_s: np.ndarray) -> np.ndarray: ...

    def derivatives(self, slip_m_s: np.ndarray, rolling_m_s: np.ndarray):
        """``(mu, d mu / d slip, d mu / d rolling)`` (s/m); the last may be the float 0.0 (no dependence)."""
        ...

    limiting_coefficient: float


class SlidingFriction(Protocol):
    """Friction coefficient F/H at a sliding ball-ball or ball-pocket contact, sliding speed in m/s."""

    def coefficient(self, sliding_m_s: np.ndarray) -> np.ndarray: ...

    def derivatives(self, sliding_m_s: np.ndarray):
        """``(mu, d mu / d sliding)`` (s/m)."""
        ...


@dataclass(frozen=True)
class VelocityWeakening:
    """Coulomb coefficient of dry steel falling with sliding speed (flash heating of the asperities):

    ``mu_c(v) = mu_inf + (mu_0 - mu_inf) / (1 + |v| / v_w)``, with ``mu_inf = fraction * mu_0``. ``fraction = 1``
    is plain Coulomb friction.
    """

    coulomb: float                 # mu_0, at low sliding speed
    fraction: float = 1.0          # mu_inf / mu_0
    speed_m_s: float = 10.0        # v_w

    def value_and_slope(self, speed_abs):
        """``(mu_c(|v|), d mu_c / d|v|)``."""
        if self.fraction == 1.0:
            return self.coulomb, 0.0
        drop = self.coulomb * (1.0 - self.fraction)
        q = 1.0 / (1.0 + speed_abs / self.speed_m_s)
        return self.coulomb * self.fraction + drop * q, -drop * q * q / self.speed_m_s


def _cap_margin(creep, cap):
    """``|creep| - cap``: the dry law's creep value k xi against its Coulomb cap mu_c (> 0 on the cap)."""
    return np.abs(creep) - cap


@dataclass(frozen=True)
class DryTraction:
    """Dry contact (paper Fig. 3a): linear creep capped by Coulomb friction.

    ``mu = sign(xi) * min(k |xi|, mu_c(|slip|))`` with creep ratio ``xi = slip / max(|rolling|, u_min)``,
    creep coefficient ``k`` and the (velocity-weakening) Coulomb coefficient ``mu_c`` of :class:`VelocityWeakening`.
    """

    coulomb: float
    creep_coefficient: float
    minimum_rolling_m_s: float
    weakening_fraction: float = 1.0
    weakening_speed_m_s: float = 10.0

    @cached_property
    def _cap(self) -> VelocityWeakening:
        return VelocityWeakening(self.coulomb, self.weakening_fraction, self.weakening_speed_m_s)

    @property
    def limiting_coefficient(self) -> float:
        return self.coulomb

    def creep_ratio(self, slip_m_s, rolling_m_s):
        return slip_m_s / np.maximum(np.abs(rolling_m_s), self.minimum_rolling_m_s)

    def coefficient(self, slip_m_s, rolling_m_s):
        c, _ = self._cap.value_and_slope(np.abs(slip_m_s))
        return np.minimum(np.maximum(self.creep_coefficient * self.creep_ratio(slip_m_s, rolling_m_s), -c), c)

    def sliding_margin(self, slip_m_s, rolling_m_s):
        """``k |xi| - mu_c(|slip|)``: positive on the Coulomb cap (gross sliding), negative in creep; its zero is the
        law's kink."""
        c, _ = self._cap.value_and_slope(np.abs(slip_m_s))
        return _cap_margin(self.creep_coefficient * self.creep_ratio(slip_m_s, rolling_m_s), c)

    def is_sliding(self, slip_m_s, rolling_m_s):
        """Gross sliding: the creep law has reached the Coulomb cap (:meth:`sliding_margin` >= 0)."""
        return self.sliding_margin(slip_m_s, rolling_m_s) >= 0

    def derivatives(self, slip_m_s, rolling_m_s):
        """``(mu, d mu/d slip, d mu/d rolling)``; zero slopes on the Coulomb cap (``is_sliding``) and in
        rolling below the floor ``u_min`` (the active branches at those kinks)."""
        c, c_slope = self._cap.value_and_slope(np.abs(slip_m_s))
        k = self.creep_coefficient
        rolling_abs = np.abs(rolling_m_s)
        denominator = np.maximum(rolling_abs, self.minimum_rolling_m_s)
        creep = k * (slip_m_s / denominator)
        mu = np.minimum(np.maximum(creep, -c), c)
        linear = _cap_margin(creep, c) < 0
        # on the cap mu = sign(s) mu_c(|s|), so d mu / d s = mu_c'(|s|)
        d_slip = np.where(linear, k / denominator, c_slope)
        # d(k s / |u|)/du = -(k s / |u|) / |u| * sign(u), where the floor is not active
        floor_free = linear & (rolling_abs > self.minimum_rolling_m_s)
        d_rolling = (creep / denominator) * np.where(floor_free, -np.sign(rolling_m_s), 0.0)
        return mu, d_slip, d_rolling


@dataclass(frozen=True)
class EhlTraction:
    """Lubricated (EHL) contact (paper Fig. 3b): traction rising with sliding speed to a limiting value.

    ``mu = mu_L * tanh(slip / v_e)``: the linear (Newtonian) region at small slip, the plateau of the
    limiting shear stress of the lubricant at large slip (a Johnson-Tevaarwerk-type curve at fixed film).
    A contact counts as sliding once the traction exceeds 90 % of its limit.
    """

    limiting: float
    slip_speed_m_s: float

    @property
    def limiting_coefficient(self) -> float:
        return self.limiting

    def coefficient(self, slip_m_s, rolling_m_s):
        return self.limiting * np.tanh(slip_m_s / self.slip_speed_m_s)

    def is_sliding(self, slip_m_s, rolling_m_s):
        return np.abs(slip_m_s) >= self.slip_speed_m_s * np.arctanh(0.9)

    def derivatives(self, slip_m_s, rolling_m_s):
        """``(mu, d mu/d slip, 0.0)``: no dependence on the rolling speed."""
        t = np.tanh(slip_m_s / self.slip_speed_m_s)
        return self.limiting * t, (self.limiting / self.slip_speed_m_s) * (1.0 - t * t), 0.0


@dataclass(frozen=True)
class CoulombSliding:
    """Sliding friction at a ball-ball or ball-pocket contact: ``mu = mu_c(|v|) * clip(v / v_ref, -1, 1)``.

    Linear micro-slip below ``v_ref`` (the contact sticks elastically), Coulomb above, with the coefficient
    ``mu_c`` of :class:`VelocityWeakening` (plain Coulomb when its fraction is 1, as for lubricated bearings).
    """

    coulomb: float
    reference_speed_m_s: float
    weakening_fraction: float = 1.0
    weakening_speed_m_s: float = 10.0

    @cached_property
    def _cap(self) -> VelocityWeakening:
        return VelocityWeakening(self.coulomb, self.weakening_fraction, self.weakening_speed_m_s)

    def coefficient(self, sliding_m_s):
        c, _ = self._cap.value_and_slope(np.abs(sliding_m_s))
        return c * np.minimum(np.maximum(sliding_m_s / self.reference_speed_m_s, -1.0), 1.0)

    def derivatives(self, sliding_m_s):
        """``(mu, d mu/d sliding)``: ``mu_c / v_ref + mu_c' |v| / v_ref`` inside the micro-slip band, ``mu_c'(|v|)``
        on the Coulomb branch."""
        speed = np.abs(sliding_m_s)
        c, c_slope = self._cap.value_and_slope(speed)
        ratio = sliding_m_s / self.reference_speed_m_s
        clipped = np.minimum(np.maximum(ratio, -1.0), 1.0)
        inside = np.abs(ratio) < 1.0
        slope = np.where(inside, c / self.reference_speed_m_s + c_slope * speed / self.reference_speed_m_s, c_slope)
        return c * clipped, slope


def race_traction(params: BearingParameters) -> RaceTraction:
    """The ball-race traction law named by ``params.traction_model``."""
    if params.traction_model == "dry":
        return DryTraction(params.ball_race_friction, params.creep_coefficient, params.minimum_rolling_speed_m_s,
                           params.high_speed_friction_fraction, params.friction_weakening_speed_m_s)
    return EhlTraction(params.ehl_limiting_traction, params.ehl_slip_speed_m_s)


def element_friction(params: BearingParameters) -> SlidingFriction:
    """Friction at ball-ball contacts (full complement) or ball-pocket contacts (separator)."""
    mu = params.ball_separator_friction if params.has_separator else params.ball_ball_friction
    fraction = params.high_speed_friction_fraction if params.traction_model == "dry" else 1.0
    return CoulombSliding(mu, params.sliding_reference_speed_m_s, fraction, params.friction_weakening_speed_m_s)
