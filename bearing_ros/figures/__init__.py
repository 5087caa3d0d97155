"""Figures rebuilt from the model (ROS-free; matplotlib with the Agg backend): :func:`write_all` writes them all.

- :mod:`.paper`: the paper's figures from the quasi-static model:

  - ``fig3_traction.png``: traction curves of the dry and EHL laws at Omega = 1000 rad/s (paper Fig. 3);
  - ``fig4_accel_ab.png`` / ``fig6_accel_cd.png``: normalised acceleration against speed at W = 2000 N (Figs. 4, 6);
  - ``fig5_balls_a.png``: ball-ball forces H and ball-race slip against ball position for A (Fig. 5);
  - ``fig8_9_spinup.png``: spin-up of A and B at W = 4000 N towards 3000 rad/s (Figs. 8, 9);
  - ``load_distribution.png``: ball loads, flexible against rigid race;

- :mod:`.direct`: ``fig_gap_a_direct.png``, bearing A in its gap, integrated directly;
- :mod:`.validity`: the acceleration map with its non-valid cells shaded (``bearing-model map --plot``);
- :mod:`.common`: :func:`save_figure`, the one save helper.
"""
from __future__ import annotations

from pathlib import Path

from .common import save_figure  # noqa: F401
from .direct import fig_gap, gap_run  # noqa: F401
from .paper import (CURVE_SPEEDS_RAD_S, acceleration_curve, fig_accel, fig_balls, fig_loads,  # noqa: F401
                    fig_spinup, fig_traction)
from .validity import fig_map_validity  # noqa: F401


def write_all(out_dir) -> list[Path]:
    """Write every figure into ``out_dir`` and return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        fig_traction(out / "fig3_traction.png"),
        fig_accel(out / "fig4_accel_ab.png", ("A", "B"), title="Bearings A and B (full complement), W = 2000 N"),
        fig_balls(out / "fig5_balls_a.png"),
        fig_accel(out / "fig6_accel_cd.png", ("C", "D"), title="Bearings C and D (separator), W = 2000 N"),
        fig_spinup(out / "fig8_9_spinup.png"),
        fig_loads(out / "load_distribution.png"),
        fig_gap(out / "fig_gap_a_direct.png"),
    ]
