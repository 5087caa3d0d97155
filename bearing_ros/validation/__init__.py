"""Validation of the quasi-static model against its references (imports :mod:`bearing_ros.model`, never the other
way round): :mod:`.direct_comparison`, the direct time integration of every ball against the quasi-static model;
:mod:`.orbits`, the same over whole orbits of the balls with the race inertia scaled (bearing A).
"""
from .direct_comparison import (AFTER_SYNC_S, MAX_PASSES_FROM_REST, SETTLE_PASSES, STALL_START_FRACTION,  # noqa: F401
                                WINDOW_PASSES, DirectAcceleration, LockedComparison, PointComparison,
                                SpinupComparison, StallComparison, compare_locked, compare_point, compare_spinup,
                                compare_stall, direct_acceleration,
                                quasi_static_locked_point, quasi_static_point, quasi_static_window_acceleration,
                                rest_start_speed_floor, speed_passes_before)
from .orbits import (AGREEMENT_FLOOR, SETTLE_ORBITS, WINDOW_ORBITS, OrbitComparison, compare_orbits,  # noqa: F401
                     quasi_static_scaled_point, speed_gain_per_orbit, with_inertia_scale)
