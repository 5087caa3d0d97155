"""The touchdown used for the shipped example recording and the replay benchmark (ROS-free, vectorised).

Phases (times in s from the start): levitated rotor (W = 0) at ``rotor_speed`` rad/s; rotor drop at
``drop_at``; impact (a 20 ms half-sine to ``impact_force``); bouncing (decaying rebounds over 0.2 s); sustained
contact at ``contact_force`` with a ripple of ``ripple`` N at ``ripple_hz`` while the contact point whirls
backwards at 15 Hz; lift-off (a 50 ms ramp to 0) after ``contact_s``; the rotor free again until ``duration``.
The rotor loses speed to the friction while it touches (``rotor_decel_per_newton`` rad/s^2 per N).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Touchdown:
    duration: float = 4.0
    drop_at: float = 0.5
    contact_s: float = 2.0
    rotor_speed: float = 3000.0
    impact_force: float = 6000.0
    contact_force: float = 4000.0
    ripple: float = 300.0
    ripple_hz: float = 30.0
    rotor_decel_per_newton: float = 0.01

    def force(self, t: np.ndarray) -> np.ndarray:
        """Contact force magnitude W(t), N."""
        t = np.asarray(t, float)
        w = np.zeros_like(t)
        x = t - self.drop_at
        impact = (x >= 0) & (x < 0.02)
        w[impact] = self.impact_force * np.sin(np.pi * x[impact] / 0.02)
        bounce = (x >= 0.02) & (x < 0.22)
        xb = x[bounce] - 0.02
        w[bounce] = self.contact_force * (1.0 - np.exp(-xb / 0.05) * np.abs(np.cos(2 * np.pi * 12.5 * xb)))
        steady = (x >= 0.22) & (x < self.contact_s)
        w[steady] = self.contact_force + self.ripple * np.sin(2 * np.pi * self.ripple_hz * x[steady])
        lift = (x >= self.contact_s) & (x < self.contact_s + 0.05)
        w[lift] = (self.contact_force + self.ripple * np.sin(2 * np.pi * self.ripple_hz * self.contact_s)) * (
            1.0 - (x[lift] - self.contact_s) / 0.05)
        return np.maximum(w, 0.0)

    def force_xy(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The force as (x, y) components, the contact point whirling backwards at 15 Hz."""
        w = self.force(t)
        phi = -2 * np.pi * 15.0 * np.asarray(t, float)
        return w * np.cos(phi), w * np.sin(phi)

    def rotor(self, t: np.ndarray) -> np.ndarray:
        """Rotor speed, rad/s."""
        t = np.asarray(t, float)
        w = self.force(t)
        dt = np.diff(t, prepend=t[:1])
        return self.rotor_speed - self.rotor_decel_per_newton * np.cumsum(w * dt)


EXAMPLE = Touchdown()
BENCH = Touchdown(duration=10.0, drop_at=1.0, contact_s=6.0)
