"""The figure of a rotor drop (matplotlib, Agg backend): ``fig_drop(result, path)``.

Panels: each bearing plane's orbit (the journal centre) inside its clearance circle; the contact force of each
plane; the rotor's speed as the sync speed it asks of each race, with each race's speed; each plane's whirl speed;
the journal and inner race temperatures. ``result`` is a :class:`bearing_ros.rotor.DropResult` (read by its fields:
``samples``, ``bearings``, ``summary()``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import plt, save_figure

PLANE_LABELS = ('drive end', 'non-drive end')
PLANE_COLOURS = ('tab:blue', 'tab:orange')


def fig_drop(result, path, live=None) -> Path:
    """Write the drop figure of ``result`` to ``path`` (PNG). ``live``: per plane index, what a bearing_node said
    during the drop, ``{'race_speed': [(t s, rad/s)], 'whirl_risk': [(t s, bool)]}`` on the drop's clock: its race
    speed is drawn beside the simulator's and its whirl risk shaded."""
    s = result.samples
    t_ms = s['time_s'] * 1e3
    summary = result.summary()
    fig = plt.figure(figsize=(11.0, 11.0))
    grid = fig.add_gridspec(5, 2, height_ratios=(1.6, 1, 1, 1, 1))
    for p, (label, colour) in enumerate(zip(PLANE_LABELS, PLANE_COLOURS)):
        ax = fig.add_subplot(grid[0, p])
        c_mm = result.bearings[p].rotor_race_clearance_m * 1e3
        theta = np.linspace(0.0, 2.0 * np.pi, 361)
        ax.plot(c_mm * np.cos(theta), c_mm * np.sin(theta), 'k-', lw=1.0, label='clearance')
        ax.plot(s['position_x_m'][:, p] * 1e3, s['position_y_m'][:, p] * 1e3, color=colour, lw=0.5, label='journal')
        ax.set_aspect('equal')
        limit = max(1.15 * c_mm, 1.05 * float(np.max(np.hypot(s['position_x_m'][:, p], s['position_y_m'][:, p])))
                    * 1e3)
        ax.set_xlim(-limit, limit)
        ax.set_ylim(-limit, limit)
        ax.set_xlabel('x, mm')
        ax.set_ylabel('y, mm')
        plane = summary['planes'][('drive_end', 'non_drive_end')[p]]
        whirl = (f"backward whirl from {plane['backward_whirl_onset_s'] * 1e3:.0f} ms"
                 if plane['backward_whirl'] else 'no sustained backward whirl')
        ax.set_title(f"{label}: bearing {plane['bearing']}, {plane['bounces']} bounces, {whirl}", fontsize=9)
    panels = [fig.add_subplot(grid[k, :]) for k in range(1, 5)]
    ax = panels[0]
    for p, (label, colour) in enumerate(zip(PLANE_LABELS, PLANE_COLOURS)):
        ax.plot(t_ms, s['contact_force_n'][:, p] / 1e3, color=colour, lw=0.6, label=label)
    ax.set_ylabel('contact force W, kN')
    ax.legend(loc='upper right', fontsize=8)
    ax = panels[1]
    for p, (label, colour) in enumerate(zip(PLANE_LABELS, PLANE_COLOURS)):
        b = result.bearings[p]
        ax.plot(t_ms, s['spin_speed_rad_s'] * b.rotor_radius_m / b.bore_radius_m, color=colour, lw=0.8, ls='--',
                label=f'rotor, as sync speed ({label})')
        ax.plot(t_ms, s['race_speed_rad_s'][:, p], color=colour, lw=1.2, label=f'race ({label})')
    for p, series in (live or {}).items():
        if series.get('race_speed'):
            t_node, speed_node = zip(*series['race_speed'])
            ax.plot(np.asarray(t_node) * 1e3, speed_node, color=PLANE_COLOURS[p], lw=0.8, ls=':',
                    label=f'race, bearing_node ({PLANE_LABELS[p]})')
        for start, stop in _spans(series.get('whirl_risk', []), t_ms[-1] / 1e3):
            for other in panels[1:3]:
                other.axvspan(start * 1e3, stop * 1e3, color=PLANE_COLOURS[p], alpha=0.12, lw=0)
    ax.set_ylabel('speed, rad/s')
    ax.legend(loc='lower right', fontsize=8)
    ax = panels[2]
    for p, (label, colour) in enumerate(zip(PLANE_LABELS, PLANE_COLOURS)):
        touching = s['contact_force_n'][:, p] > 0.0
        ax.plot(t_ms, np.where(touching, s['whirl_speed_rad_s'][:, p], np.nan), color=colour, lw=0.5, label=label)
    ax.axhline(0.0, color='k', lw=0.5)
    ax.set_ylabel('whirl speed in contact, rad/s')
    ax.legend(loc='upper right', fontsize=8)
    ax = panels[3]
    for p, (label, colour) in enumerate(zip(PLANE_LABELS, PLANE_COLOURS)):
        ax.plot(t_ms, s['temperature_k'][:, p, 1] - 273.15, color=colour, lw=1.2, label=f'inner race ({label})')
        ax.plot(t_ms, s['temperature_k'][:, p, 0] - 273.15, color=colour, lw=0.8, ls=':', label=f'journal ({label})')
    ax.set_ylabel('temperature, deg C')
    ax.set_xlabel('time, ms')
    ax.legend(loc='upper left', fontsize=8)
    for ax in panels[:-1]:
        ax.tick_params(labelbottom=False)
    for ax in panels:
        ax.set_xlim(t_ms[0], t_ms[-1])
        if result.rotor.amb_fail_time_s <= t_ms[-1] / 1e3:
            ax.axvline(result.rotor.amb_fail_time_s * 1e3, color='grey', lw=0.6, ls='--')
    fig.suptitle(f"Rotor drop from {result.spin_speed_rad_s:.0f} rad/s, AMBs off at "
                 f"{result.rotor.amb_fail_time_s * 1e3:.0f} ms (rotor {result.rotor.name})", fontsize=11)
    if live:
        fig.text(0.01, 0.005, 'shaded: the bearing_node\'s whirl risk (colour of its plane)', fontsize=8)
    return save_figure(fig, Path(path))


def _spans(series, end_s: float) -> list[tuple[float, float]]:
    """The (start, stop) times, s, where a boolean series [(t, value)] is true."""
    spans, start = [], None
    for t, value in series:
        if value and start is None:
            start = t
        elif not value and start is not None:
            spans.append((start, t))
            start = None
    if start is not None:
        spans.append((start, end_s))
    return spans
