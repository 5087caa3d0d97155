"""The direct-integration reference against the quasi-static model.

Each direct run takes a few seconds; results are shared between tests through ``_measured``.
"""
import functools
import json
import math

import numpy as np
import pytest

from bearing_ros.cli.bearing_model import main
from bearing_ros.model.contact import ball_ball_stiffness, reduced_modulus_pa
from bearing_ros.model.direct import DirectModel, DirectOptions, pocket_stiffness
from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import QuasiStaticSolver, SolverOptions
from bearing_ros.validation import direct_acceleration, quasi_static_window_acceleration


def rigid_preset(name):
    """The preset under the paper's rigid ring closure with the calibration it had as the default (A's ball-race
    friction 0.25): the parameters the rigid-ring statements below were measured at (issue 11 made the clearance
    closure and 0.3 the default)."""
    params = preset(name).replace(ring_closure="rigid")
    return params.replace(ball_race_friction=0.25) if name == "A" else params


@functools.lru_cache(maxsize=None)
def _measured(name, speed, force, rigid=False):
    """(direct measurement, quasi-static mean acceleration over the same speed window); ``rigid``: at
    :func:`rigid_preset`."""
    params = rigid_preset(name) if rigid else preset(name)
    direct = direct_acceleration(params, speed, force)
    return direct, quasi_static_window_acceleration(params, direct.window_speeds_rad_s, force)


def _perturbed_state(model, solution, seed=0):
    rng = np.random.default_rng(seed)
    y = model.state_from_quasi_static(solution)
    n = model.n
    y[0:3 * n:3] += rng.normal(0.0, 2e-6, n)             # ball positions (contacts open, close, shift)
    y[1:3 * n:3] *= 1.0 + rng.normal(0.0, 1e-3, n)       # orbit speeds (contact damping active)
    return y


def test_ball_ball_stiffness_is_hertz_for_equal_spheres():
    p = preset("A")
    r = p.ball_radius_m
    closed_form = 4.0 / 3.0 * reduced_modulus_pa(p) * math.sqrt(r / 2.0)   # sphere on sphere, R_eff = r/2
    assert ball_ball_stiffness(p) == pytest.approx(closed_form, rel=1e-9)
    assert 1e9 < pocket_stiffness(preset("C")) < ball_ball_stiffness(p)         # polymer pocket is softer


@pytest.mark.parametrize("name, speed, force", [("A", 300.0, 2000.0), ("D", 500.0, 4000.0)])
def test_analytic_jacobian_matches_central_differences(name, speed, force):
    # A at the state this was written for (rigid_preset: with the default friction 0.3 and the clearance closure
    # there is no cold quasi-static start at 300 rad/s, and the branch's state sits at a kink of the direct model)
    p = rigid_preset(name)
    model = DirectModel(p, force, sync_speed_rad_s=speed + 0.3)       # the sync band's slope is active too
    y = _perturbed_state(model, QuasiStaticSolver(p).solve(speed, force))
    J = model.jacobian(0.0, y).toarray()
    scale = model.scales(y)
    Jc = np.zeros_like(J)
    for k in range(model.n_dyn):
        h = 1e-6 * scale[k]
        yp, ym = y.copy(), y.copy()
        yp[k] += h
        ym[k] -= h
        Jc[:, k] = (model.rhs(0.0, yp) - model.rhs(0.0, ym)) / (2 * h)
    Jc[model.i_quad:] = 0.0
    # compare in scaled columns, relative to the largest entry of each row; the reference angle's column
    # (Theta) crosses a kink of the piecewise-linear g(theta) at ball 0 and is checked loosely
    rows = np.abs(Jc * scale).max(axis=1, keepdims=True) + 1e-300
    error = np.abs((J - Jc) * scale) / rows
    error[:, model.i_theta] /= 100.0
    assert error.max() < 1e-4


def test_energy_balance_of_a_run():
    p = preset("B")
    model = DirectModel(p, 2000.0)
    y0 = model.state_from_quasi_static(QuasiStaticSolver(p).solve(500.0, 2000.0))
    run = model.run(y0, 4 * model.pass_time(500.0), samples=4)
    work = run.states[model.i_quad, -1]
    assert run.success and work > 0
    assert abs(run.energy_residual_j()) < 1e-5 * work
    assert len(run.pass_times_s) >= 4


# C and D at the points, A and B where the quasi-static low-speed branch exists. Bearing A disagrees
# (see test_bearing_a_entry_balls_separate): a strict xfail, so that a change of either model shows up.
AGREEMENT = [("C", 1000.0, 2000.0), ("C", 500.0, 4000.0), ("D", 1000.0, 2000.0), ("D", 500.0, 4000.0),
             ("B", 300.0, 2000.0), ("B", 500.0, 2000.0),
             pytest.param("A", 300.0, 2000.0, marks=pytest.mark.xfail(
                 strict=True, reason="A at the default (clearance, ball-race friction 0.3): no cold quasi-static "
                                     "solution at 300 rad/s, window 7.8 % below direct; A's agreement is measured "
                                     "over whole orbits instead (test_orbits.py, validation.md)"))]


@pytest.mark.parametrize("name, speed, force", AGREEMENT)
def test_direct_and_quasi_static_agree_on_acceleration(name, speed, force):
    direct, qs_window = _measured(name, speed, force)
    qs_point = QuasiStaticSolver(preset(name)).solve(speed, force)
    assert qs_point.converged and qs_window is not None
    lo, hi = direct.window_speeds_rad_s
    assert lo <= speed <= hi                                    # the window of whole passes straddles the point
    assert direct.acceleration_rad_s2 == pytest.approx(qs_window, rel=0.05)
    assert direct.acceleration_rad_s2 == pytest.approx(qs_point.race_acceleration_rad_s2, rel=0.05)
    assert direct.pass_spread < 0.05                            # a steady pattern: passes alike
    assert abs(direct.run.energy_residual_j()) < 1e-4 * direct.run.states[direct.run.model.i_quad, -1]


def test_bearing_a_entry_balls_separate():
    """Why A disagrees: in the direct model the balls on the entry half of the load zone roll apart (no contact
    force), and the chain of unloaded balls is pushed only by the balls leaving the zone; the quasi-static ring
    (one cage speed, one open contact) presses them together, and the co-rotating balls rub at about Omega R."""
    p = rigid_preset("A")
    direct, qs_window = _measured("A", 300.0, 2000.0, rigid=True)
    model = direct.run.model
    entry = np.zeros(3)
    for y in direct.run.pass_states[:, -7:].T:
        theta = np.mod(model.ball_angles(y), 2 * math.pi)
        slot = np.mod(np.rint(theta / model.alpha).astype(int), model.n)
        H = np.zeros(model.n)
        H[slot] = model.evaluate(y)["contact"]["H"]
        entry += H[[-3, -2, -1]] / 7
    mid = 0.5 * sum(direct.window_speeds_rad_s)
    qs = QuasiStaticSolver(p).solve(mid, 2000.0)
    pressed = qs.element_force_n[[-3, -2, -1]]
    assert np.all(pressed[1:] > 5.0)                             # N: pressed together in the quasi-static ring,
    assert np.all(entry < 2.0) and entry.sum() < 0.1 * pressed.sum()   # apart in the direct model
    assert direct.power_w["heat_element"] < 0.7 * qs.heat_element_w
    assert direct.acceleration_rad_s2 > 1.05 * qs_window


def test_bearing_a_in_its_gap_has_no_steady_state():
    """A at 2000 N between its branches: the quasi-static solver finds nothing; the direct model keeps running,
    but its ball spins and the race acceleration swing from pass to pass, with no steady pattern."""
    p = rigid_preset("A")      # under the clearance closure with 0.3 a cold solve at 1200 rad/s finds an off-branch
    assert not QuasiStaticSolver(p).solve(1200.0, 2000.0).converged      # solution (validation.md)
    direct = direct_acceleration(p, 1200.0, 2000.0, settle_passes=24)
    steady, _ = _measured("B", 500.0, 2000.0)
    assert direct.start.startswith("rolling")
    assert direct.pass_spread > 0.15 > 10 * steady.pass_spread    # per-pass accelerations swing by > 0.15 max
    patterns = direct.run.spin_patterns()
    change = np.sqrt(np.nanmean(np.diff(patterns[-8:], axis=0) ** 2, axis=1))
    steady_patterns = steady.run.spin_patterns()
    steady_change = np.sqrt(np.nanmean(np.diff(steady_patterns[-8:], axis=0) ** 2, axis=1))
    assert np.mean(change) > 0.05 > 2 * np.mean(steady_change)    # the spin pattern does not repeat
    assert abs(direct.acceleration_rad_s2) < 0.3 * p.max_acceleration(2000.0)   # and the race hardly gains speed


def test_cli_compare_json(capsys):
    assert main(["compare", "--bearing", "D", "--force", "4000", "--speed", "500", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("quasi_static_acceleration", "direct_acceleration", "relative_difference", "quasi_static_seconds",
                "direct_seconds", "speedup"):
        assert key in doc
    assert abs(doc["relative_difference"]) < 0.05
    assert doc["speedup"] == pytest.approx(doc["direct_seconds"] / doc["quasi_static_seconds"])


def test_cli_compare_spinup_json(capsys):
    # a short spin-up to a low sync speed: the race gets there and is held by the regularised rotor friction
    assert main(["compare", "--spinup", "--bearing", "D", "--force", "4000", "--sync-speed", "300",
                 "--duration", "0.012", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["max_relative_difference"] < 0.05
    assert doc["direct_time_to_sync"] == pytest.approx(doc["quasi_static_time_to_sync"], rel=0.05)
    assert doc["direct_final_speed"] == pytest.approx(300.0, abs=2 * DirectOptions().sync_band_rad_s)
    # the wall times are reported, not bounded (how fast each model runs is the benches' business, bench/)
    assert doc["speedup"] == pytest.approx(doc["direct_seconds"] / doc["quasi_static_seconds"])


@pytest.mark.parametrize("argv", [
    ["compare", "--bearing", "B", "--force", "2000"],
    ["compare", "--spinup", "--bearing", "B", "--force", "2000"],
    ["compare", "--bearing", "B", "--force", "-1", "--speed", "500"],
    ["compare", "--bearing", "B", "--force", "2000", "--speed", "500", "--passes", "0"],
    ["compare", "--bearing", "Q", "--force", "2000", "--speed", "500"],
])
def test_cli_compare_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        code = main(argv)
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err


# The quasi-static "clearance" ring closure (opt-in; SolverOptions.ring_closure): the ring's real clearance,
# per-ball orbit speeds of the steady pattern and Hertz ball-ball forces. The balls the tractions pin near the
# rolling orbit speed run ahead of the braked chain across the clearance, as in the direct model; with it A and B
# agree where the rigid ring (one cage speed, one open contact) does not. B at 1500 rad/s is still 7 % off.
@functools.lru_cache(maxsize=None)
def _measured_clearance(name, speed, force):
    options = SolverOptions(ring_closure="clearance")
    # A at 0.25, the friction this agreement was measured at; with the default 0.3 the clearance closure has no
    # cold solution at 300 rad/s and its window is 7.8 % below direct (validation.md)
    params = preset(name).replace(ball_race_friction=0.25) if name == "A" else preset(name)
    direct = direct_acceleration(params, speed, force, solver_options=options)
    window = quasi_static_window_acceleration(params, direct.window_speeds_rad_s, force, solver_options=options)
    point = QuasiStaticSolver(params, options=options).solve(speed, force)
    return direct, window, point


@pytest.mark.parametrize("name, speed, force", [("B", 300.0, 2000.0), ("B", 1000.0, 2000.0), ("A", 300.0, 2000.0),
                                                pytest.param("B", 1500.0, 2000.0, marks=pytest.mark.xfail(
                                                    strict=True, reason="clearance closure still 7-9 % below direct"))])
def test_clearance_closure_agrees_with_direct(name, speed, force):
    direct, qs_window, qs_point = _measured_clearance(name, speed, force)
    assert qs_point.converged and qs_point.ring_closure == "clearance" and qs_window is not None
    assert abs(qs_point.energy_residual_w) <= 1e-6 * qs_point.input_power_w
    assert np.count_nonzero(qs_point.contact_gap_rad > 0) >= 2          # several open contacts, not one
    assert direct.acceleration_rad_s2 == pytest.approx(qs_window, rel=0.05)
    assert direct.acceleration_rad_s2 == pytest.approx(qs_point.race_acceleration_rad_s2, rel=0.05)


@pytest.mark.validation
def test_locked_race_loss_agrees_with_direct(bearing_maps):
    """Issue 11, heat after sync: bearing B at 4 kN held at sync, 3000 rad/s. The quasi-static locked solution (the
    branch of the sliding state the race arrives in: every ball sliding) needs 0.72 mu W and makes 30.3 kW; the
    direct model started from it and held by the regularised rotor-race friction dissipates 29.6 kW over three
    orbits, as it does after its own spin-up from rest (validation.md): within 5 %, the agreement asked of B's
    sliding states (measured -2.2 %). The map's locked heat at the point is the locked solution's (0.1 %)."""
    from bearing_ros.validation import compare_locked
    comparison = compare_locked(preset("B"), 3000.0, 4000.0)
    sol = comparison.quasi_static
    assert sol.converged and sol.locked and sol.race_acceleration_rad_s2 == 0.0 and sol.balls_sliding >= 30
    assert abs(sol.energy_residual_w) <= 1e-6 * sol.input_power_w
    assert comparison.direct_heat_rate_w == pytest.approx(sol.heat_rate_w, rel=0.05)
    assert comparison.direct_heat_rate_w == pytest.approx(comparison.direct_input_power_w, rel=1e-3)   # steady
    assert abs(comparison.direct_mean_speed_rad_s - 3000.0) < 2 * DirectOptions().sync_band_rad_s
    assert comparison.pass_spread < 0.01
    run = comparison.run
    assert abs(run.energy_residual_j()) < 1e-4 * (run.states[run.model.i_quad, -1] - run.states[run.model.i_quad, 0])
    ratio, heat, _ = bearing_maps["B"].locked_point(3000.0, 4000.0)
    assert heat == pytest.approx(sol.heat_rate_w, rel=1e-3)
    assert ratio == pytest.approx(sol.rotor_friction_n / (preset("B").rotor_race_friction * 4000.0), rel=1e-3)


def test_stall_comparison_needs_a_race_that_stalls(bearing_maps):
    """validation.compare_stall (the stall difference ``make bench`` records for bearing A): a bearing whose race
    reaches sync has no stall to compare, and says so before any direct integration starts."""
    from bearing_ros.validation import compare_stall
    with pytest.raises(ValueError, match="does not stall"):
        compare_stall(preset("B"), 4000.0, 3000.0, amap=bearing_maps["B"])


# --- the agreement as issue 25 restates it (make validate) --------------------------------------------------------
@pytest.mark.validation
def test_b_spinup_agrees_inside_validity():
    """B at 4 kN towards 3000 rad/s: every sample of the quasi-static spin-up is valid in the map (sliding, then
    locked), and Omega(t) agrees with the direct model within 5 % (3.3 % measured, docs/validation.md)."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.transient import spinup_validity
    from bearing_ros.validation import compare_spinup
    amap = build_map(preset("B"))
    comparison = compare_spinup(preset("B"), 4000.0, 3000.0, 0.2, amap=amap)
    validity = spinup_validity(amap, 4000.0, comparison.quasi_static)
    assert {run["validity"] for run in validity["validity"]} == {"valid"} and validity["outside_validity_time"] == 0
    assert comparison.max_relative_difference < 0.05


@pytest.mark.validation
def test_a_stall_at_4_kn_lies_at_the_end_of_its_branch():
    """A at 4 kN: the direct stall agrees with the map's within 3 % (-1.5 % measured), but the map's stall lies
    where the race has run off the end of the 3753 N row's branch (no_solution from 1461 rad/s, the map's fill rule
    nu = 0 between the rows), so the state there is not valid: reported as measured, outside validity
    (docs/validation.md, the restated agreement)."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.transient import validity_at
    from bearing_ros.validation import compare_stall
    amap = build_map(preset("A"))
    stall = compare_stall(preset("A"), 4000.0, 3000.0, amap=amap)
    assert abs(stall.relative_difference) < 0.03
    assert validity_at(amap, stall.quasi_static_stall_rad_s, 4000.0)[0] == "no_solution"
    assert validity_at(amap, 1300.0, 4000.0)[0] == "valid"
