"""Figure of the direct-integration reference (:mod:`bearing_ros.model.direct`; matplotlib, Agg backend).

- ``fig_gap(path)``: bearing A at 2000 N in its gap (no quasi-static solution under the default clearance closure
  between the end of the low-speed branch, about 950 rad/s, and the high-speed branch, about 2350 rad/s). The
  direct model, started with every ball rolling at 1200 rad/s: the spins of a few balls against time (they stop and
  start as the balls orbit through the load zone, and the pattern differs from one pass to the next), the race
  acceleration, instantaneous and averaged over each ball pass, and the race speed, which falls.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bearing_ros.model.direct import DirectModel
from bearing_ros.model.parameters import preset

from .common import plt, save_figure


def gap_run(force_n: float = 2000.0, speed_rad_s: float = 1200.0, passes: int = 100, samples: int = 5000):
    """Direct run of bearing A from all balls rolling at ``speed_rad_s`` for ``passes`` ball passes."""
    model = DirectModel(preset("A"), force_n)
    y0 = model.rolling_state(speed_rad_s)
    return model.run(y0, passes * model.pass_time(speed_rad_s), samples=samples)


def fig_gap(path, force_n: float = 2000.0, speed_rad_s: float = 1200.0, passes: int = 100, balls=(0, 13, 26)) -> Path:
    """Write the gap figure to ``path`` (PNG): ``passes`` ball passes of direct integration (two and a half orbits
    by default)."""
    run = gap_run(force_n, speed_rad_s, passes)
    model = run.model
    p = model.params
    t_ms = run.time_s * 1e3
    omega = run.race_speed_rad_s
    rolling = omega * model.R / (2 * model.r)
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 8.2), sharex=True)
    ax = axes[0]
    for j in balls:
        ax.plot(t_ms, run.states[3 * j + 2] / rolling, lw=0.9, label=f"ball {j}")
    ax.axhline(1.0, color="0.6", lw=0.6, ls=":")
    ax.set_ylabel("spin / rolling spin")
    ax.set_title(f"Bearing A, W = {force_n:g} N, from all balls rolling at {speed_rad_s:g} rad/s: "
                 "no quasi-static solution here", fontsize=9)
    ax.legend(fontsize=8, loc="lower right", ncol=len(balls))
    ax = axes[1]
    accel = np.array([model.rhs(0.0, y)[model.i_omega] for y in run.states.T])
    amax = p.max_acceleration(force_n)
    ax.plot(t_ms, accel / amax, color="0.7", lw=0.6, label="instantaneous")
    per_pass, _ = run.pass_accelerations()
    edges = run.pass_times_s * 1e3
    if len(per_pass):
        ax.stairs(per_pass / amax, edges, color="C3", lw=1.4, label="mean over each ball pass")
        settled = per_pass[len(per_pass) // 3:]
        ax.axhline(float(np.mean(settled)) / amax, color="C3", ls="--", lw=0.8,
                   label=f"mean of the last {len(settled)} passes")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_ylabel(r"$\dot\Omega / \dot\Omega_{max}$")
    ax.set_ylim(-1.5, 1.5)
    ax.legend(fontsize=8, loc="lower right")
    ax = axes[2]
    ax.plot(t_ms, omega, color="C0")
    ax.set_ylabel(r"race speed $\Omega$, rad/s")
    ax.set_xlabel("time, ms")
    return save_figure(fig, path)
