"""Pseudo-arclength continuation of the quasi-static branches through their folds (:mod:`bearing_ros.model.arclength`;
docs/validation.md, "The quasi-static solution set at the gap's edges")."""
import json

import numpy as np
import pytest

from bearing_ros.cli.bearing_model import main
from bearing_ros.model.arclength import arclength_branch, race_sliding_margins
from bearing_ros.model.continuation import branch_solution
from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import QuasiStaticSolution, QuasiStaticSolver

FORCE_N = 2000.0


@pytest.fixture(scope="module")
def solver():
    return QuasiStaticSolver(preset("A"))


def assert_solutions(branch):
    for sol in branch.solutions:
        assert sol.converged and sol.residual_norm < 1e-10
        assert abs(sol.energy_residual_w) <= 1e-6 * sol.input_power_w


def test_low_speed_branch_ends_in_a_kink_fold_and_a_second_branch_returns(solver):
    """A at 2000 N: the branch the point solve follows up from 100 rad/s ends at about 961.6 rad/s, where ball 3's
    outer race contact leaves the Coulomb cap; beyond that kink the solutions run back to lower speeds: a second,
    faster branch, distinct from the point solve's at the same speed."""
    start = branch_solution(solver, 940.0, FORCE_N)
    branch = arclength_branch(solver, start, 1, (880.0, 1200.0))
    assert_solutions(branch)
    assert [f.kind for f in branch.folds] == ["kink"] and len(branch.kinks_crossed) == 1
    fold = branch.folds[0]
    assert 955.0 < fold.speed_rad_s < 968.0 and fold.contact == (1, 3)
    assert branch.speeds_rad_s.max() < fold.speed_rad_s + 0.01
    assert branch.end.startswith("left the speed range") and branch.speeds_rad_s[-1] < 880.0
    after = branch.solutions[int(np.argmax(branch.speeds_rad_s)) + 1:]
    second = min(after, key=lambda s: abs(s.race_speed_rad_s - 900.0))
    first = solver.solve(second.race_speed_rad_s, FORCE_N, guess=start)
    assert first.converged
    assert second.race_acceleration_rad_s2 > 1.02 * first.race_acceleration_rad_s2 > 0
    assert not np.allclose(second.state_vector, first.state_vector, rtol=1e-4, atol=1e-4)
    ball_3 = [race_sliding_margins(solver, sol.state_vector, sol.race_speed_rad_s, FORCE_N)[1, 3]
              for sol in (first, second)]
    assert ball_3[0] > 0 > ball_3[1]          # capped (sliding) on the first branch, in creep on the second


def test_high_speed_branch_folds_smoothly_into_a_decelerating_branch(solver):
    """A at 2000 N: followed down from 2400 rad/s the high-speed branch turns near 2343 rad/s (a ball-ball contact
    is about to open there); the
    branch it turns into decelerates from about 2570 rad/s on, while the point solve there accelerates."""
    branch = arclength_branch(solver, branch_solution(solver, 2400.0, FORCE_N), -1, (2300.0, 2650.0))
    assert_solutions(branch)
    assert len(branch.folds) == 1 and branch.folds[0].kind in ("smooth", "corner") and not branch.kinks_crossed
    assert 2335.0 < branch.folds[0].speed_rad_s < 2350.0
    assert branch.speeds_rad_s.min() > 2300.0 and branch.speeds_rad_s[-1] > 2650.0
    assert branch.accelerations_rad_s2[-1] < -1000.0
    point = branch_solution(solver, branch.speeds_rad_s[-1], FORCE_N)
    assert point.converged and point.race_acceleration_rad_s2 > 0


def test_bad_inputs_are_refused_with_the_field_named(solver):
    start = branch_solution(solver, 940.0, FORCE_N)
    with pytest.raises(ValueError, match="direction 0"):
        arclength_branch(solver, start, 0, (880.0, 1200.0))
    with pytest.raises(ValueError, match="direction True"):
        arclength_branch(solver, start, True, (880.0, 1200.0))
    with pytest.raises(ValueError, match="max_points 1"):
        arclength_branch(solver, start, 1, (880.0, 1200.0), max_points=1)
    with pytest.raises(ValueError, match="speed_range_rad_s"):
        arclength_branch(solver, start, 1, (1000.0, 1200.0))
    with pytest.raises(ValueError, match="start: converged=False"):
        arclength_branch(solver, QuasiStaticSolution(940.0, FORCE_N, False, "none"), 1, (880.0, 1200.0))
    rigid = QuasiStaticSolver(preset("A"), ring_closure="rigid")
    with pytest.raises(ValueError, match="ring_closure 'rigid'"):
        arclength_branch(rigid, rigid.solve(940.0, FORCE_N), 1, (880.0, 1200.0))


def test_branch_stops_at_max_points(solver):
    branch = arclength_branch(solver, branch_solution(solver, 940.0, FORCE_N), 1, (880.0, 1200.0), max_points=5)
    assert len(branch.solutions) == 5 and branch.end == "stopped at max_points = 5"


def test_a_kink_with_nothing_beyond_it_ends_the_branch_once(monkeypatch):
    """When no point is accepted past a crossed kink (here: every solve on the creep side of ball 3's outer contact
    is made to fail), the branch ends there with its reason instead of crossing the same kink again."""
    solver = QuasiStaticSolver(preset("A"))
    real_solve = solver.solve

    def solve(speed, force, guess=None, **options):
        if isinstance(guess, np.ndarray) and race_sliding_margins(solver, guess, speed, force)[1, 3] < 0:
            return QuasiStaticSolution(speed, force, False, "refused by the test")
        return real_solve(speed, force, guess=guess, **options)
    monkeypatch.setattr(solver, "solve", solve)
    branch = arclength_branch(solver, branch_solution(solver, 940.0, FORCE_N), 1, (880.0, 1200.0))
    assert len(branch.kinks_crossed) == 1
    assert branch.end.startswith("no point beyond the kink at 961.5")
    assert branch.speeds_rad_s.min() >= 940.0


def test_bearing_model_branch_cli(capsys):
    """``bearing-model branch`` prints the branch, its folds and the ring closure; a separator bearing or a start
    outside the speed limits exits 2 with one line."""
    argv = ["branch", "--bearing", "A", "--force", "2000", "--speed", "940", "--min-speed", "880", "--max-speed",
            "1200", "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["ring_closure"] == "clearance" and doc["converged"]
    assert [f["kind"] for f in doc["folds"]] == ["kink"] and doc["points"][0]["speed"] == 940.0
    for bad, says in ((["branch", "--bearing", "C", "--force", "2000", "--speed", "940"], "separator closure"),
                      (["branch", "--bearing", "A", "--force", "2000", "--speed", "50"], "--speed 50 rad/s")):
        with pytest.raises(SystemExit) as stop:
            main(bad)
        assert stop.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err
