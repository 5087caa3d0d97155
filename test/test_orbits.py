"""Bearing A's race acceleration over whole orbits of the balls (issue 11's restated agreement for A).

The points need minutes of direct integration each: the ones at scaled inertia are marked ``validation`` and run by
``make validate`` (not by ``make test``); 3000 rad/s at the real inertia runs in ``make test``.
"""
import numpy as np
import pytest

from bearing_ros.model.continuation import branch_solution
from bearing_ros.model.load_distribution import load_table
from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import QuasiStaticSolver
from bearing_ros.validation import (AGREEMENT_FLOOR, compare_orbits, quasi_static_scaled_point, speed_gain_per_orbit,
                                    with_inertia_scale)

FORCE_N = 2000.0


@pytest.mark.parametrize("speed, low, high", [(300.0, 2.0, np.inf), (500.0, 0.5, 1.5), (700.0, 0.15, 0.4),
                                              (3000.0, 0.0, 0.01)])
def test_real_race_leaves_the_point_within_an_orbit_below_900_rad_s(speed, low, high):
    """Why the inertia is scaled: at the real inertia the race gains 269 / 79 / 23 % of its speed in one orbit of
    the balls at 300 / 500 / 700 rad/s (0.3 % at 3000), so "over whole orbits" is not a point there."""
    params = preset("A")
    sol = branch_solution(QuasiStaticSolver(params), speed, FORCE_N)
    assert sol.converged
    gain = speed_gain_per_orbit(params, speed, sol.race_acceleration_rad_s2, FORCE_N)
    assert low < gain < high
    # with the inertia scaled by k the race gains about gain / k (slightly more: k Omega_dot rises with k for A)
    assert speed_gain_per_orbit(with_inertia_scale(params, 200.0), speed, sol.race_acceleration_rad_s2 / 200.0,
                                FORCE_N) == pytest.approx(gain / 200.0)


def test_scaled_point_at_300_rad_s_needs_the_friction_detour():
    """The clearance closure's branch at 300 rad/s, 2000 N ends at k of about 2.4 when continued in k at the
    preset's friction 0.3; continued in k at 0.25 and then in friction it reaches k = 200 (a solution of the same
    equations: energy identity to 1e-6)."""
    params = preset("A")
    table = load_table(params)
    sol = branch_solution(QuasiStaticSolver(params, load_table=table), 300.0, FORCE_N)
    for k in np.geomspace(1.0, 3.0, 12)[1:]:
        sol = QuasiStaticSolver(with_inertia_scale(params, k), load_table=table).solve(300.0, FORCE_N, guess=sol)
        if not sol.converged:
            break
    assert not sol.converged and k < 3.0
    point = quasi_static_scaled_point(params, 300.0, FORCE_N, 200.0)
    assert point.converged and point.ring_closure == "clearance"
    assert abs(point.energy_residual_w) <= 1e-6 * point.input_power_w
    assert 90.0 < point.race_acceleration_rad_s2 < 140.0        # k Omega_dot 18-28e3 rad/s^2 (k = 1: 17.8e3)


def _check_agreement(comparison, speed):
    doc = comparison.as_dict()
    assert comparison.quasi_static.converged and comparison.run.success
    lo, hi = comparison.window_speeds_rad_s
    assert lo < speed * 1.02 and hi > speed * 0.95              # the window lies at the point
    assert len(comparison.direct_per_orbit_rad_s2) == 6 and doc["orbit_spread"] is not None
    assert doc["tolerance"] == max(doc["orbit_spread"], AGREEMENT_FLOOR)
    work_in = comparison.run.states[comparison.run.model.i_quad]
    work = work_in[-1] - work_in[0]
    assert abs(comparison.energy_residual_j) < 1e-4 * work
    assert comparison.agrees, doc
    # by the 15 % floor, not by a spread a transient in the window inflated (A 900 rad/s at k 30: one decelerating
    # orbit, then the quasi-static branch, spread 78 %)
    assert doc["orbit_spread"] < AGREEMENT_FLOOR, doc


def test_bearing_a_over_whole_orbits_at_3000_rad_s():
    comparison = compare_orbits(preset("A"), 3000.0, FORCE_N, inertia_scale=1.0)
    _check_agreement(comparison, 3000.0)


@pytest.mark.validation
@pytest.mark.parametrize("speed, inertia_scale", [(300.0, 200.0), (500.0, 100.0), (700.0, 30.0), (700.0, 100.0)])
def test_bearing_a_over_whole_orbits_scaled_inertia(speed, inertia_scale):
    comparison = compare_orbits(preset("A"), speed, FORCE_N, inertia_scale=inertia_scale)
    _check_agreement(comparison, speed)


@pytest.mark.validation
@pytest.mark.xfail(strict=True, reason="the direct race stalls at about 840 rad/s at 2000 N; the quasi-static "
                                       "branch runs on to 950 rad/s (docs/validation.md)")
def test_bearing_a_over_whole_orbits_at_900_rad_s():
    comparison = compare_orbits(preset("A"), 900.0, FORCE_N, inertia_scale=1.0)
    _check_agreement(comparison, 900.0)
