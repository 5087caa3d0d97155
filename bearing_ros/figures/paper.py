"""The paper's figures, rebuilt from the quasi-static model (ROS-free; matplotlib with the Agg backend).

- ``fig3_traction.png``: traction curves of the dry and EHL laws at Omega = 1000 rad/s (paper Fig. 3);
- ``fig4_accel_ab.png`` / ``fig6_accel_cd.png``: normalised acceleration against speed at W = 2000 N (Figs. 4, 6);
- ``fig5_balls_a.png``: ball-ball forces H and ball-race slip against ball position for A (Fig. 5);
- ``fig8_9_spinup.png``: spin-up of A and B at W = 4000 N towards 3000 rad/s (Figs. 8, 9);
- ``load_distribution.png``: ball loads, flexible against rigid race.
"""
from __future__ import annotations

import numpy as np

from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import QuasiStaticSolver
from bearing_ros.model.traction import race_traction

from .common import plt, save_figure

CURVE_SPEEDS_RAD_S = np.linspace(50.0, 3000.0, 60)


def acceleration_curve(params, force_n, speeds=CURVE_SPEEDS_RAD_S):
    """Normalised acceleration along both continuation branches: (speeds, nu_up, nu_down); NaN = no solution."""
    solver = QuasiStaticSolver(params)
    up = np.full(len(speeds), np.nan)
    down = np.full(len(speeds), np.nan)
    for values, order in ((up, range(len(speeds))), (down, range(len(speeds) - 1, -1, -1))):
        previous = None
        for i in order:
            sol = solver.solve(speeds[i], force_n, guess=previous, fresh_starts=previous is None)
            if not sol.converged and previous is not None:
                sol = solver.solve(speeds[i], force_n)
            if sol.converged and previous is not None and abs(
                    sol.normalized_acceleration - previous.normalized_acceleration) > 0.25:
                sol.converged = False
            if not sol.converged:
                break
            values[i] = sol.normalized_acceleration
            previous = sol
    return speeds, up, down


def _plot_accel(ax, params, force_n, color):
    speeds, up, down = acceleration_curve(params, force_n)
    ax.plot(speeds, up, "-", color=color, label=f"bearing {params.name}")
    same = np.isfinite(up) & np.isfinite(down) & (np.abs(up - down) < 1e-6)
    high = np.where(same, np.nan, down)
    if np.any(np.isfinite(high)):
        ax.plot(speeds, high, "--", color=color, label=f"bearing {params.name} (branch from 3000 rad/s down)")
    gap = ~np.isfinite(up) & ~np.isfinite(down)
    if np.any(gap):
        ax.fill_between(speeds, -1.0, 1.2, where=gap, color=color, alpha=0.08, step="mid",
                        label=f"{params.name}: no quasi-static solution")


def fig_accel(path, names, force_n=2000.0, title=""):
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, color in zip(names, ("tab:red", "tab:blue")):
        _plot_accel(ax, preset(name), force_n, color)
    ax.set_xlabel("race speed Omega, rad/s")
    ax.set_ylabel("Omega_dot / Omega_dot_max")
    ax.set_ylim(-0.4, 1.1)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_title(title or f"Normalised acceleration, W = {force_n:g} N")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def fig_traction(path, speed_rad_s=1000.0):
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    rolling = speed_rad_s * preset("A").inner_race_radius_m / 2
    slip_ratio = np.linspace(-0.2, 0.2, 801)
    for name, style in (("A", "-"), ("B", "--")):
        law = race_traction(preset(name))
        ax.plot(slip_ratio, law.coefficient(slip_ratio * rolling, np.full_like(slip_ratio, rolling)), style,
                label=f"{'dry (A, C)' if name == 'A' else 'EHL (B, D)'}")
    ax.set_xlabel("slip speed / rolling speed")
    ax.set_ylabel("traction coefficient T / P")
    ax.set_title(f"Ball-race traction at Omega = {speed_rad_s:g} rad/s (rolling speed {rolling:.0f} m/s)")
    ax.grid(alpha=0.3)
    ax.legend()
    return save_figure(fig, path)


def fig_balls(path, force_n=2000.0, speeds=(100.0, 3000.0)):
    params = preset("A")
    solver = QuasiStaticSolver(params)
    fig, axes = plt.subplots(2, len(speeds), figsize=(10, 5.6), sharex=True)
    for col, speed in enumerate(speeds):
        sol = solver.solve(speed, force_n)
        pos = np.arange(params.ball_count)
        ax = axes[0, col]
        ax.set_title(f"bearing A, W = {force_n:g} N, Omega = {speed:g} rad/s")
        if not sol.converged:
            ax.text(0.5, 0.5, "no quasi-static solution", transform=ax.transAxes, ha="center")
            continue
        ax.bar(pos, sol.element_force_n, color="tab:gray")
        ax.set_ylabel("ball-ball force H, N")
        ax = axes[1, col]
        inner = np.where(sol.inner_load_n > 0, sol.inner_slip_ratio, np.nan)   # no contact, no slip
        outer = np.where(sol.outer_load_n > 0, sol.outer_slip_ratio, np.nan)
        ax.plot(pos, inner, "o-", ms=3, label="inner race slip / rolling (loaded balls)")
        ax.plot(pos, outer, "s-", ms=3, label="outer race slip / rolling")
        ax.plot(pos, sol.ball_spin_rolling_ratio, "^-", ms=3, label="spin / rolling spin")
        ax.set_xlabel("ball position (0 = under the rotor contact)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return save_figure(fig, path)


def fig_spinup(path, force_n=4000.0, sync_rad_s=3000.0, duration_s=0.5):
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.transient import spinup
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    for name, color in (("A", "tab:red"), ("B", "tab:blue")):
        params = preset(name)
        result = spinup(build_map(params), force_n, sync_rad_s, duration_s)
        ax1.plot(result.time_s, result.race_speed_rad_s, color=color, label=f"bearing {name}")
        ax2.plot(result.time_s, result.heat_rate_w / 1e3, color=color, label=f"{name}: inside the bearing")
        ax2.plot(result.time_s, result.contact_heat_rate_w / 1e3, ":", color=color, label=f"{name}: rotor-race contact")
        if name == "A" and result.stall_speed_rad_s:
            input_kw = params.rotor_race_friction * force_n * params.bore_radius_m * result.stall_speed_rad_s / 1e3
            ax2.axhline(input_kw, color="k", lw=0.6, ls="--", label=f"mu W (R-d) Omega at A's stall: {input_kw:.1f} kW")
    ax1.axhline(sync_rad_s, color="k", lw=0.6, ls="--")
    ax1.set_ylabel("race speed, rad/s")
    ax1.set_title(f"Spin-up under W = {force_n:g} N, Omega_sync = {sync_rad_s:g} rad/s")
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.set_xlabel("time, s")
    ax2.set_ylabel("heat rate, kW")
    ax2.legend(fontsize=7)
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def fig_loads(path, force_n=2000.0):
    from bearing_ros.model.load_distribution import solve_load_distribution
    params = preset("A")
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for thickness, style in ((0.005, "o-"), (0.010, "s-"), (0.015, "^-")):
        p = params.replace(inner_race_thickness_m=thickness)
        flex = solve_load_distribution(p, force_n, mounting="flexible")
        ax.plot(np.degrees(flex.theta_rad), flex.ball_load_n, style, ms=3,
                label=f"flexible race d = {thickness * 1e3:g} mm")
    rigid = solve_load_distribution(params, force_n, mounting="rigid")
    ax.plot(np.degrees(rigid.theta_rad), rigid.ball_load_n, "k--", label="rigid (shaft-mounted) race")
    ax.set_xlim(-5, 90)
    ax.set_xlabel("ball angle from the rotor contact, deg")
    ax.set_ylabel("inner-race ball load P_I, N")
    ax.set_title(f"Load distribution, bearing A, W = {force_n:g} N")
    ax.grid(alpha=0.3)
    ax.legend()
    return save_figure(fig, path)
