"""Bearing A's race acceleration over whole orbits of the balls (issue 11's agreement for A as issue 25 restates it:
inside the model's validity within the direct spread or 15 %, and at the gap's edges, where the direct race is not a
steady pattern, the map's cells not valid; docs/validation.md, "Bearing A over whole orbits").

The points at scaled inertia need minutes of direct integration each: they are marked ``validation`` and run by
``make validate`` (not by ``make test``); 3000 rad/s at the real inertia runs in ``make test``.
"""
import numpy as np
import pytest

from bearing_ros.model.continuation import branch_solution
from bearing_ros.model.direct import DirectModel
from bearing_ros.model.load_distribution import load_table
from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import QuasiStaticSolver
from bearing_ros.validation import (AGREEMENT_FLOOR, WINDOW_ORBITS, compare_orbits, quasi_static_scaled_point,
                                    speed_gain_per_orbit, with_inertia_scale)
from bearing_ros.validation.orbits import orbit_accelerations, settled_orbit

FORCE_N = 2000.0


@pytest.mark.parametrize("speed, low, high", [(300.0, 2.0, np.inf), (500.0, 0.5, 1.5), (700.0, 0.15, 0.4),
                                              (3000.0, 0.0, 0.01)])
def test_real_race_leaves_the_point_within_an_orbit_below_900_rad_s(speed, low, high):
    """Why the inertia is scaled: at the real inertia the race gains more than its speed (300 rad/s), about 80 %
    (500) or 25 % (700) of it in one orbit of the balls, so "over whole orbits" is not a point there; at 3000 rad/s
    it gains less than 1 %."""
    params = preset("A")
    sol = branch_solution(QuasiStaticSolver(params), speed, FORCE_N)
    assert sol.converged
    gain = speed_gain_per_orbit(DirectModel(params, FORCE_N), speed, sol.race_acceleration_rad_s2)
    assert low < gain < high


def test_inertia_scale_is_not_neutral_for_bearing_a():
    """The quasi-static k Omega_dot at 700 rad/s rises with k (the chain is accelerated through sliding
    ball-ball contacts), and at k 30 the race gains under 2 % of its speed per orbit."""
    params = preset("A")
    real = branch_solution(QuasiStaticSolver(params), 700.0, FORCE_N)
    scaled = quasi_static_scaled_point(params, 700.0, FORCE_N, 30.0)
    assert real.converged and scaled.converged
    assert 30.0 * scaled.race_acceleration_rad_s2 > 1.2 * real.race_acceleration_rad_s2
    model = DirectModel(with_inertia_scale(params, 30.0), FORCE_N)
    assert speed_gain_per_orbit(model, 700.0, scaled.race_acceleration_rad_s2) < 0.02


def test_settled_orbit_waits_for_three_steady_orbits():
    # A at 700 rad/s, k 30: a start transient of seven orbits, then a steady pattern
    assert settled_orbit(np.array([178, 96, 109, 127, 178, 326, 421, 368, 361, 353, 350])) == 7
    assert settled_orbit(np.array([100.0, 101, 102, 103])) == 1                 # never the start orbit itself
    assert settled_orbit(np.array([6317.0, 4533, 1261, 266, 209, 163, 142, 111, 68, 82])) is None   # a stall
    t = np.arange(9) * 0.25
    assert np.allclose(orbit_accelerations(t, 3.0 * t ** 2, 4), [3.0, 9.0])   # (Omega_b - Omega_a) / (t_b - t_a)


def test_scaled_point_at_300_rad_s_needs_the_friction_detour():
    """Continued in k at the preset's friction the clearance closure's branch at 300 rad/s, 2000 N ends before
    k = 3; continued in k at the detour friction and then in friction it reaches k = 200, a solution of the same
    equations (energy identity to 1e-6)."""
    params = preset("A")
    table = load_table(params)
    sol = branch_solution(QuasiStaticSolver(params, load_table=table), 300.0, FORCE_N)
    for k in np.geomspace(1.0, 3.0, 12)[1:]:
        sol = QuasiStaticSolver(with_inertia_scale(params, k), load_table=table).solve(300.0, FORCE_N, guess=sol)
        if not sol.converged:
            break
    assert not sol.converged
    point = quasi_static_scaled_point(params, 300.0, FORCE_N, 200.0)
    assert point.converged and point.ring_closure == "clearance"
    assert abs(point.energy_residual_w) <= 1e-6 * point.input_power_w
    real = branch_solution(QuasiStaticSolver(params, load_table=table), 300.0, FORCE_N)
    assert 200.0 * point.race_acceleration_rad_s2 > real.race_acceleration_rad_s2    # k is not neutral here either


def _inside_validity(speed):
    """The restated target is asked inside the model's validity: the map's cell at the point (2000 N) is valid."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.transient import validity_at
    assert validity_at(build_map(preset("A")), speed, FORCE_N)[0] == "valid", speed


def _check_agreement(comparison, speed):
    _inside_validity(speed)
    doc = comparison.as_dict()
    assert comparison.agrees, doc
    assert comparison.settled, doc                       # a spread of a steady pattern, not of a transient
    assert comparison.quasi_static.converged and comparison.run.success
    lo, hi = comparison.window_speeds_rad_s
    assert lo < speed * 1.02 and hi > speed * 0.98       # the window lies at the point
    assert len(comparison.direct_per_orbit_rad_s2) == WINDOW_ORBITS
    assert comparison.orbit_spread < AGREEMENT_FLOOR      # agreement by the floor at these points
    work_in = comparison.run.states[comparison.run.model.i_quad]
    assert abs(comparison.energy_residual_j) < 1e-4 * (work_in[-1] - work_in[0])


@pytest.mark.slow
def test_bearing_a_over_whole_orbits_at_3000_rad_s():
    comparison = compare_orbits(preset("A"), 3000.0, FORCE_N, inertia_scale=1.0)
    _check_agreement(comparison, 3000.0)


@pytest.mark.validation
@pytest.mark.parametrize("speed, inertia_scale", [(300.0, 200.0), (500.0, 100.0), (700.0, 30.0), (700.0, 100.0),
                                                  (2800.0, 1.0)])
def test_bearing_a_over_whole_orbits_scaled_inertia(speed, inertia_scale):
    comparison = compare_orbits(preset("A"), speed, FORCE_N, inertia_scale=inertia_scale)
    _check_agreement(comparison, speed)


@pytest.mark.validation
def test_at_the_gap_edges_the_map_says_it_is_not_valid_where_the_models_disagree():
    """Issue 25's restatement of the blocked target (decision 0028): at 900 rad/s, real inertia, the direct race
    stalls (-99 % against the quasi-static race, outside 15 %) and the map's cell there is not valid; nor is any
    point of the edges of A's gap at 2000 N (850-962 and 2343-2700 rad/s)."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.transient import validity_at
    amap = build_map(preset("A"))
    edges = np.concatenate([np.arange(850.0, 962.1, 1.0), np.arange(2343.0, 2700.1, 1.0)])
    assert [w for w in edges if validity_at(amap, w, FORCE_N)[0] == "valid"] == []
    comparison = compare_orbits(preset("A"), 900.0, FORCE_N, inertia_scale=1.0)
    assert not comparison.agrees and abs(comparison.relative_difference) > 0.5, comparison.as_dict()
