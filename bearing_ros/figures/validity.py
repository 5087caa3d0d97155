"""The acceleration map and where it can be trusted (``bearing-model map --plot``; ROS-free, matplotlib Agg).

:func:`fig_map_validity`: nu = Omega_dot / Omega_dot_max over (race speed, rotor force), one panel for the race
sliding and one for it locked (the friction it needs over mu W), each with the cells that are not ``valid``
(:attr:`bearing_ros.model.accel_map.AccelerationMap.validity`) shaded by their validity: ``near_fold`` orange,
``filled`` light grey, ``no_solution`` dark grey.
"""
from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from bearing_ros.model.accel_map import CELL_VALIDITY_NAMES, FILLED, NEAR_FOLD, NO_SOLUTION

from .common import plt, save_figure

#: shade of each non-valid cell validity (RGBA)
SHADES = {NEAR_FOLD: (1.0, 0.55, 0.0, 0.55), FILLED: (0.6, 0.6, 0.6, 0.65), NO_SOLUTION: (0.25, 0.25, 0.25, 0.85)}


def _edges(values, log=False):
    """Cell edges between grid values (geometric means when ``log``), the outer ones extrapolated."""
    v = np.log(values) if log else np.asarray(values, float)
    mid = 0.5 * (v[1:] + v[:-1])
    edges = np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])
    return np.exp(edges) if log else edges


def fig_map_validity(path, accel_map):
    """Write the map of ``accel_map`` with its non-valid cells shaded (module docstring) to ``path``; return it."""
    speeds, forces = accel_map.speeds, accel_map.forces
    xs, ys = _edges(speeds), _edges(forces, log=True)
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.4), sharey=True)
    panels = (("sliding: nu = Omega_dot / Omega_dot_max", np.where(accel_map.valid, accel_map.nu, np.nan), "RdBu"),
              ("locked: friction needed / mu W", np.where(np.isfinite(accel_map.locked_ratio),
                                                          accel_map.locked_ratio, np.nan), "viridis"))
    for regime, (ax, (title, values, cmap)) in enumerate(zip(axes, panels)):
        mesh = ax.pcolormesh(xs, ys, values, cmap=cmap, shading="flat",
                             vmin=-1.0 if regime == 0 else 0.0, vmax=1.0 if regime == 0 else 1.5)
        fig.colorbar(mesh, ax=ax, fraction=0.05)
        codes = accel_map.validity[regime]
        for code, shade in SHADES.items():
            mask = np.where(codes == code, 1.0, np.nan)
            if np.any(codes == code):
                ax.pcolormesh(xs, ys, mask, cmap=ListedColormap([shade]), shading="flat")
        ax.set_yscale("log")
        ax.set_xlabel("race speed Omega, rad/s")
        ax.set_title(f"bearing {accel_map.params.name}, {title}", fontsize=9)
    axes[0].set_ylabel("rotor force W, N")
    handles = [Patch(facecolor=shade, label=CELL_VALIDITY_NAMES[code]) for code, shade in SHADES.items()]
    axes[1].legend(handles=handles, fontsize=8, loc="lower right")
    return save_figure(fig, path)
