"""Core model behaviour: traction laws, solver bookkeeping, map cache, transient regimes (ROS-free)."""
import math
import subprocess
import sys

import numpy as np
import pytest

from bearing_ros.model import accel_map as accel_map_module
from bearing_ros.model.accel_map import build_map
from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import QuasiStaticSolver, SolverOptions
from bearing_ros.model.traction import DryTraction, EhlTraction
from bearing_ros.model.transient import BearingTransient, predict


def test_dry_law_is_linear_creep_capped_by_coulomb():
    law = DryTraction(coulomb=0.2, creep_coefficient=10.0, minimum_rolling_m_s=0.05)
    rolling = np.full(5, 10.0)
    slip = np.array([-5.0, -0.1, 0.0, 0.1, 5.0])
    assert law.coefficient(slip, rolling) == pytest.approx([-0.2, -0.1, 0.0, 0.1, 0.2])
    assert list(law.is_sliding(slip, rolling)) == [True, False, False, False, True]


def test_ehl_law_rises_to_its_limit_and_is_odd():
    law = EhlTraction(limiting=0.06, slip_speed_m_s=0.5)
    slip = np.linspace(-20, 20, 81)
    mu = law.coefficient(slip, np.ones_like(slip))
    assert np.all(np.abs(mu) <= 0.06) and mu[-1] == pytest.approx(0.06, rel=1e-6)
    assert mu == pytest.approx(-mu[::-1])
    assert np.all(np.diff(mu) >= 0)


@pytest.mark.parametrize("name", "ABCD")
@pytest.mark.parametrize("speed,force", [(100.0, 2000.0), (500.0, 2000.0), (1000.0, 10000.0), (300.0, 500.0)])
def test_energy_bookkeeping_holds_on_every_solution(name, speed, force):
    sol = QuasiStaticSolver(preset(name)).solve(speed, force)
    if not sol.converged:
        pytest.skip(f"no solution for {name} at {speed}, {force}")
    assert abs(sol.energy_residual_w) <= 1e-6 * sol.input_power_w
    assert min(sol.heat_inner_w, sol.heat_outer_w, sol.heat_element_w, sol.heat_transition_w) >= 0
    assert sol.residual_norm < QuasiStaticSolver.tolerance


@pytest.mark.parametrize("name", "AC")
def test_at_constant_speed_the_rolling_bearing_is_lossless(name):
    """Locked mode (Omega_dot = 0, rotor friction unknown) from a cold start: the all-rolling state, an exact
    solution at every speed: all balls roll, no friction is needed, no heat. (The map takes instead the locked
    branch of the sliding state the race arrives in: test_locked_race_cells_balance_their_energy.)"""
    sol = QuasiStaticSolver(preset(name)).solve(3000.0, 2000.0, locked=True)
    assert sol.converged and sol.race_acceleration_rad_s2 == 0.0
    assert abs(sol.rotor_friction_n) < 1e-6 * preset(name).rotor_race_friction * 2000.0
    assert sol.heat_rate_w < 1e-6 and sol.balls_sliding == 0


def test_solver_never_returns_an_unconverged_iterate():
    solver = QuasiStaticSolver(preset("A"))
    solver.max_iterations = 0          # no Newton step at all: nothing can converge
    sol = solver.solve(1500.0, 2000.0)
    assert not sol.converged
    assert "no quasi-static solution" in sol.reason
    assert math.isnan(sol.race_acceleration_rad_s2)


def test_solver_rejects_bad_operating_points():
    solver = QuasiStaticSolver(preset("A"))
    for speed, force in ((0.0, 100.0), (100.0, -1.0), (float("nan"), 100.0), (100.0, float("inf"))):
        with pytest.raises(ValueError):
            solver.solve(speed, force)


def test_map_is_cached_and_interpolates_solutions(tmp_path, monkeypatch):
    monkeypatch.setenv("BEARING_ROS_CACHE_DIR", str(tmp_path))
    params = preset("C")
    speeds, forces = np.linspace(100, 1000, 4), np.array([1000.0, 4000.0])
    cold = build_map(params, speeds, forces, workers=1)
    assert list(tmp_path.glob("map-*.npz"))
    calls = []
    monkeypatch.setattr(accel_map_module, "_solve_row", lambda *a: calls.append(a))
    warm = build_map(params, speeds, forces)
    assert not calls
    assert np.array_equal(cold.nu, warm.nu)
    direct = QuasiStaticSolver(params).solve(400.0, 1000.0)
    assert warm.lookup(400.0, 1000.0).normalized_acceleration == pytest.approx(direct.normalized_acceleration, abs=1e-9)
    middle = warm.lookup(550.0, 2500.0).normalized_acceleration
    assert min(cold.nu.min(), middle) == cold.nu.min() and middle <= cold.nu.max()


def test_map_cache_and_workers_follow_the_ring_closure(tmp_path, monkeypatch):
    """The closure is part of the cache key and reaches the worker processes (the frozen SolverOptions)."""
    monkeypatch.setenv("BEARING_ROS_CACHE_DIR", str(tmp_path))
    params = preset("B")
    speeds, forces = np.array([500.0, 1000.0]), np.array([2000.0, 2500.0])
    rigid = build_map(params, speeds, forces, workers=2, ring_closure="rigid")
    clearance = build_map(params, speeds, forces, workers=2, ring_closure="clearance")
    assert len(list(tmp_path.glob("map-*.npz"))) == 2
    for closure, amap in (("rigid", rigid), ("clearance", clearance)):
        point = QuasiStaticSolver(params, ring_closure=closure).solve(1000.0, 2000.0)
        assert amap.lookup(1000.0, 2000.0).normalized_acceleration == pytest.approx(
            point.normalized_acceleration, abs=1e-9)
    assert abs(clearance.nu[0, 1] - rigid.nu[0, 1]) > 0.01        # the two closures differ there (B, 1000 rad/s)
    assert np.array_equal(build_map(params, speeds, forces, options=SolverOptions(ring_closure="clearance")).nu,
                          clearance.nu, equal_nan=True)
    with pytest.raises(ValueError, match="ring_closure"):
        build_map(params, speeds, forces, ring_closure="flexible")


def test_map_marks_cells_without_solution(model_maps):
    amap = model_maps["A"]
    assert not amap.valid.all(), "bearing A has a speed range with no quasi-static solution"
    assert model_maps["C"].valid.all()


def test_transient_locks_at_sync_and_coasts_down(model_maps):
    amap = model_maps["C"]
    sim = BearingTransient(amap)
    for _ in range(100):
        state = sim.advance(0.005, 4000.0, 3000.0)
    assert state.locked and state.race_speed_rad_s == pytest.approx(3000.0)
    assert state.contact_heat_rate_w == 0.0
    energy = state.heat_energy_j
    for _ in range(10):
        state = sim.advance(0.1, 0.0, 3000.0)
    assert not state.locked and 0 < state.race_speed_rad_s < 3000.0 and state.race_acceleration_rad_s2 < 0
    assert state.heat_energy_j > energy


def test_transient_step_size_does_not_change_the_answer(model_maps):
    amap = model_maps["A"]
    coarse, fine = BearingTransient(amap), BearingTransient(amap)
    for _ in range(10):
        a = coarse.advance(0.02, 4000.0, 3000.0)
    for _ in range(200):
        b = fine.advance(0.001, 4000.0, 3000.0)
    assert a.race_speed_rad_s == pytest.approx(b.race_speed_rad_s, rel=1e-9)
    assert a.heat_energy_j == pytest.approx(b.heat_energy_j, rel=1e-3)


def test_prediction_warns_before_the_stall(model_maps):
    amap = model_maps["A"]
    early = predict(amap, 4000.0, 200.0, 3000.0)
    assert early.stall_speed_rad_s is not None and early.time_to_sync_s is None
    c = predict(model_maps["C"], 4000.0, 200.0, 3000.0)
    assert c.stall_speed_rad_s is None and 0 < c.time_to_sync_s < 0.5


def test_cli_bad_arguments_exit_2_with_one_line():
    for args in (["accel", "--bearing", "A", "--force", "-5", "--speed", "100"],
                 ["accel", "--bearing", "Z", "--force", "5", "--speed", "100"],
                 ["spinup", "--bearing", "/no/such.yaml", "--force", "5", "--sync-speed", "100"]):
        proc = subprocess.run([sys.executable, "-m", "bearing_ros.cli.bearing_model", *args], capture_output=True,
                              text=True)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1


def test_cli_json_outputs(model_maps):
    import json

    def run(*a):
        return json.loads(subprocess.run([sys.executable, "-m", "bearing_ros.cli.bearing_model", *a, "--json"],
                                         capture_output=True, text=True, check=True).stdout)

    accel = run("accel", "--bearing", "C", "--force", "2000", "--speed", "100", "--speed", "3000")["accel"]
    assert [row["speed"] for row in accel] == [100.0, 3000.0]
    assert set(accel[0]) >= {"speed", "force", "acceleration", "normalized_acceleration", "converged",
                             "balls_sliding", "heat_rate"}
    spin = run("spinup", "--bearing", "B", "--force", "4000", "--sync-speed", "3000", "--duration", "0.5")
    assert set(spin) >= {"reached_sync", "final_speed", "time_to_sync", "stall_speed", "peak_heat_rate",
                         "energy_dissipated"}
    loads = run("loads", "--bearing", "A", "--force", "2000")
    assert len(loads["theta"]) == len(loads["ball_load"]) == 40
    # the map's validity of each point and of each run of samples (issue 25)
    a = run("accel", "--bearing", "A", "--force", "2000", "--speed", "700", "--speed", "900", "--speed", "2800")
    assert [(r["validity"], bool(r["validity_reason"])) for r in a["accel"]] == [
        ("valid", True), ("no_solution", True), ("valid", True)]
    assert {r["validity"] for r in spin["validity"]} == {"valid"} and spin["outside_validity_time"] == 0.0
    stall = run("spinup", "--bearing", "A", "--force", "4000", "--sync-speed", "3000", "--duration", "0.5")
    runs = stall["validity"]
    assert [r["validity"] for r in runs] == ["valid", "near_fold", "no_solution"]
    assert runs[0]["start_time"] == 0.0 and runs[-1]["end_time"] == 0.5 and runs[1]["start_speed"] > 1300.0
    assert 0.4 < stall["outside_validity_time"] < 0.5
    assert loads["max_contact_pressure"] > loads["rigid_max_contact_pressure"] > 0


def test_simulate_follows_sampled_inputs(model_maps):
    from bearing_ros.model.transient import simulate
    amap = model_maps["C"]
    p = amap.params
    t = np.linspace(0.0, 1.0, 1001)
    force = np.where((t >= 0.1) & (t < 0.6), 4000.0, 0.0)
    rotor = np.full_like(t, 3000.0 * p.bore_radius_m / p.rotor_radius_m)     # Omega_sync = 3000 rad/s
    result = simulate(amap, t, force, rotor)
    assert result.sync_speed_rad_s[0] == pytest.approx(3000.0)
    assert np.all(result.race_speed_rad_s[t <= 0.1] == 0.0)
    assert result.locked[(t > 0.3) & (t < 0.6)].all()                # C syncs within ~60 ms of contact
    assert np.all(np.diff(result.race_speed_rad_s[t > 0.61]) < 0)      # coasting after lift-off
    assert np.all(np.diff(result.heat_energy_j) >= 0)
    with pytest.raises(ValueError):
        simulate(amap, t[::-1], force, rotor)


@pytest.mark.parametrize("name,force", [("A", 4000.0), ("B", 4000.0), ("C", 2000.0), ("A", 1500.0)])
def test_spinup_equals_stepping_the_transient(model_maps, name, force):
    """The vectorised closed-form spin-up and the step-by-step transient are the same solution."""
    from bearing_ros.model.transient import spinup
    amap = model_maps[name]
    result = spinup(amap, force, 3000.0, 0.5, samples=500)
    sim = BearingTransient(amap)
    speeds = [0.0]
    for _ in range(500):
        state = sim.advance(0.001, force, 3000.0)
        speeds.append(state.race_speed_rad_s)
    assert result.race_speed_rad_s == pytest.approx(np.array(speeds), rel=1e-9, abs=1e-6)
    assert result.energy_dissipated_j == pytest.approx(state.heat_energy_j, rel=2e-3)
    assert result.reached_sync == state.locked
    if not result.reached_sync:      # settling towards the stall speed predicted from the map row
        assert result.stall_speed_rad_s == pytest.approx(amap.stall_speed(force, 1.0, 3000.0), rel=1e-6)
        assert 0.99 * result.stall_speed_rad_s < state.race_speed_rad_s <= result.stall_speed_rad_s


def test_bearing_model_json_reports_the_ring_closure(capsys):
    """Every --json output of bearing-model names the ring closure at its top level; --ring-closure replaces it."""
    import json
    from bearing_ros.cli.bearing_model import main
    for argv, closure, used in ((["accel", "--bearing", "B", "--force", "2000", "--speed", "500"], "clearance",
                                 "clearance"),
                                (["accel", "--bearing", "B", "--force", "2000", "--speed", "500", "--ring-closure",
                                  "rigid"], "rigid", "rigid"),
                                (["loads", "--bearing", "C", "--force", "2000"], "clearance", "separator"),
                                (["spinup", "--bearing", "C", "--force", "4000", "--sync-speed", "1000",
                                  "--duration", "0.05"], "clearance", "separator"),
                                (["map", "--bearing", "C"], "clearance", "separator")):
        assert main(argv + ["--json"]) == 0
        doc = json.loads(capsys.readouterr().out)
        assert doc["ring_closure"] == closure and doc["closure"] == used, argv
    assert doc["valid_cells"] == 2000 and len(doc["rows"]) == 20 and doc["rows"][0]["no_solution"] == []


@pytest.mark.parametrize("ring_closure", ["clearance", "rigid"])
@pytest.mark.parametrize("name", "ABCD")
def test_every_map_force_spins_up_from_rest(name, ring_closure):
    """Issue 11: the map rows are seeded from their neighbouring force rows and from the first speed that converges,
    so a touchdown from rest spins the race up at every map force from 100 N to 20 kN, under both closures; and
    the row ranges with and without a solution are reported per row."""
    from bearing_ros.model.accel_map import DEFAULT_FORCES_N
    from bearing_ros.model.transient import spinup
    amap = build_map(preset(name), ring_closure=ring_closure)
    assert amap.params.ring_closure == ring_closure
    ranges = amap.row_ranges()
    assert [r["force"] for r in ranges] == pytest.approx(list(DEFAULT_FORCES_N))
    for force, row, valid in zip(DEFAULT_FORCES_N, ranges, amap.valid):
        assert row["valid_cells"] == int(valid.sum()) and valid[0], (name, ring_closure, force, row)
        assert row["solution"][0][0] == amap.speeds[0]
        result = spinup(amap, float(force), 3000.0, 0.5)
        assert result.reached_sync or result.final_speed_rad_s >= 100.0, (name, ring_closure, force, result)


def test_map_rows_have_more_solutions_than_before_continuation_in_force(model_maps):
    """Valid cells per force row of bearing A (default grid) before issue 11 (speed continuation from the first cell
    only; same parameters, A ball-race friction 0.3) against now: never fewer, and every row has some."""
    before = {"clearance": [88, 92, 86, 85, 77, 82, 80, 78, 75, 72, 68, 61, 57, 53, 52, 52, 57, 0, 0, 0],
              "rigid": [92, 95, 89, 90, 82, 86, 75, 81, 80, 77, 75, 71, 68, 64, 60, 53, 58, 63, 68, 95]}
    for closure, counts in before.items():
        now = build_map(preset("A"), ring_closure=closure).valid.sum(axis=1)
        assert np.all(now >= np.array(counts)) and np.all(now > 0), (closure, now.tolist())


def test_energy_identity_on_every_map_cell_with_a_solution():
    """The energy identity (1e-6 of the input power) on the solutions behind a map row's cells (A at 2 kN and at
    20 kN, the force reached by continuation in force, clearance closure)."""
    from bearing_ros.model.accel_map import DEFAULT_FORCES_N, DEFAULT_SPEEDS_RAD_S
    from bearing_ros.model.continuation import map_row, repair_rows
    solver = QuasiStaticSolver(preset("A"))
    speeds = np.asarray(DEFAULT_SPEEDS_RAD_S)
    forces = np.asarray(DEFAULT_FORCES_N)[-3:]
    rows, branches = zip(*(map_row(solver, speeds, float(f)) for f in forces))
    rows, branches = [dict(r) for r in rows], [dict(b) for b in branches]
    repair_rows(solver, speeds, forces, rows, branches)
    assert rows[-1]
    for row in rows:
        for sol in row.values():
            assert abs(sol.energy_residual_w) <= 1e-6 * abs(sol.input_power_w)


@pytest.mark.parametrize("name", "ABCD")
def test_locked_race_cells_balance_their_energy(model_maps, name):
    """Issue 11, heat after sync: on every map cell with a locked solution (the race at constant speed, the rotor-race
    friction f the unknown) the power put in, f (R - d) Omega, is the heat made inside the bearing (1e-6 of it, or of
    mu W (R - d) Omega where the locked state is the lossless all-rolling one); the split adds up; B's locked race
    at 3000 rad/s and 4 kN needs 0.5-1 mu W and makes > 20 kW with most balls sliding; the separator bearings roll
    (no heat)."""
    amap = model_maps[name]
    p = amap.params
    speeds, forces = np.meshgrid(amap.speeds, amap.forces)
    found = np.isfinite(amap.locked_friction)
    assert found.sum() > 0
    power = amap.locked_friction * p.bore_radius_m * speeds
    largest = p.rotor_race_friction * forces * p.bore_radius_m * speeds
    assert np.all(np.abs(power - amap.locked_heat)[found] <= 1e-6 * np.maximum(power, 1e-3 * largest)[found])
    assert np.all(amap.locked_ratio[found] >= -1e-9)
    split = found & np.isfinite(amap.locked_inner_fraction)
    assert np.all((amap.locked_inner_fraction >= 0)[split] & (amap.locked_balls_fraction >= 0)[split])
    assert np.all((amap.locked_inner_fraction + amap.locked_balls_fraction <= 1 + 1e-12)[split])
    filled = amap.locked_ratio_filled
    assert np.all(np.isfinite(filled)) and np.all(filled >= 0)
    assert np.all(filled[found] == np.maximum(amap.locked_ratio[found], 0.0))
    if name == "B":
        ratio, heat, _ = amap.locked_point(3000.0, 4000.0)
        assert 0.5 < ratio < 1.0 and heat > 20e3
        assert np.all(amap.locked_ratio_filled <= 1.0) and found.sum() >= 1800      # B can stay locked anywhere
    if p.has_separator:
        assert np.all(np.abs(amap.locked_ratio[found]) < 1e-6)


def test_locked_transient_heat_and_slip_back(model_maps):
    """While locked the transient's heat rate is the map's locked heat (friction needed x bore surface speed), with
    no contact heat, and it is counted in the heat energy; where the bearing needs more than mu W the race slips back
    out of sync and follows the map's (negative) acceleration."""
    from bearing_ros.model.accel_map import AccelerationMap
    from bearing_ros.model.transient import TRANSIENT_STATE
    amap = model_maps["B"]
    p = amap.params
    sim = BearingTransient(amap)
    for _ in range(150):
        state = sim.advance(0.001, 4000.0, 3000.0)
    assert state.locked and state.contact_heat_rate_w == 0.0
    ratio, heat, _ = amap.locked_point(3000.0, 4000.0)
    assert state.heat_rate_w == pytest.approx(ratio * p.rotor_race_friction * 4000.0 * p.bore_radius_m * 3000.0,
                                              rel=1e-12)
    energy, contact = state.heat_energy_j, state.contact_heat_energy_j
    state = sim.advance(0.05, 4000.0, 3000.0)
    assert state.locked and state.heat_energy_j - energy == pytest.approx(0.05 * state.heat_rate_w, rel=1e-12)
    assert state.contact_heat_energy_j == contact
    # a bearing that needs 1.5 mu W at sync and decelerates there: it cannot stay locked
    arrays = amap.arrays()
    arrays["locked_friction"] = np.where(amap.speeds > 2500.0, 1.5 * p.rotor_race_friction * amap.forces[:, None],
                                         amap.locked_friction)
    arrays["nu"] = np.where(amap.speeds > 2500.0, -0.1, amap.nu)
    heavy = AccelerationMap(p, amap.speeds, amap.forces, arrays)
    sim = BearingTransient(heavy, 3000.0)
    TRANSIENT_STATE.set(sim.record, "locked", True)
    state = sim.advance(0.001, 4000.0, 3000.0)
    assert not state.locked and state.race_speed_rad_s < 3000.0 and state.race_acceleration_rad_s2 < 0.0
    assert state.contact_heat_rate_w > 0.0


# --- validity of the map's cells (issue 25) ----------------------------------------------------------------------
def test_map_validity_at_a_gap_edges_and_inside(model_maps):
    """A at 2000 N: the cells at 900 and 2500 rad/s are not valid, nor is any point of the gap's edges where the
    direct race is not a steady pattern (850-962 and 2343-2700 rad/s, decision 0028), while the agreeing points 300,
    700, 2800 and 3000 rad/s are; C at 2000 N, 1500 rad/s is valid, sliding and locked."""
    from bearing_ros.model.transient import validity_at
    a, c = model_maps['A'], model_maps['C']
    assert validity_at(a, 900.0, 2000.0)[0] != 'valid' and validity_at(a, 2500.0, 2000.0)[0] != 'valid'
    edges = np.concatenate([np.arange(850.0, 962.1, 2.0), np.arange(2343.0, 2700.1, 2.0)])
    assert [w for w in edges if validity_at(a, w, 2000.0)[0] == 'valid'] == []
    assert [validity_at(a, w, 2000.0)[0] for w in (300.0, 700.0, 2800.0, 3000.0)] == ['valid'] * 4
    assert validity_at(c, 1500.0, 2000.0) == ('valid', 'quasi-static solution')
    assert validity_at(c, 1500.0, 2000.0, locked=True)[0] == 'valid'
    name, reason = validity_at(a, 2690.0, 2000.0)
    assert name == 'near_fold' and 'branch end at 2589.4 rad/s' in reason
    assert validity_at(a, 0.0, 0.0)[0] == 'valid'                      # no contact: no map value is used


def test_cell_validity_rule():
    """The one rule (accel_map.cell_validity): a solved cell within the margin of its row's branch end is near_fold,
    unsolved cells are no_solution; locked cells without a locked solution are filled (sliding solution) or
    no_solution; a change of branch between two solved cells is a branch end too."""
    from bearing_ros.model.accel_map import FILLED, NEAR_FOLD, NO_SOLUTION, VALID, branch_ends, cell_validity
    speeds = np.array([100.0, 200.0, 300.0, 400.0, 1000.0, 1040.0, 1100.0, 2000.0])
    solved = np.array([[True, True, True, True, False, True, True, True]])
    branch = np.array([[1, 1, 1, 1, 0, 2, 2, 2]])
    locked = np.array([[True, True, False, False, False, False, True, True]])
    assert branch_ends(speeds, solved[0], branch[0]) == [400.0, 1040.0]
    codes, reasons = cell_validity(speeds, solved, branch, locked, margin=0.1)
    assert codes[0, 0].tolist() == [VALID, VALID, VALID, NEAR_FOLD, NO_SOLUTION, NEAR_FOLD, NEAR_FOLD, VALID]
    assert codes[1, 0].tolist() == [VALID, VALID, FILLED, FILLED, NO_SOLUTION, FILLED, VALID, VALID]
    assert 'branch end at 1040.0 rad/s' in reasons[0, 0, 6] and reasons.shape == (2, 1, 8)
    codes, _ = cell_validity(speeds, solved, np.array([[1, 1, 1, 1, 0, 2, 3, 3]]), locked, margin=0.01)
    assert codes[0, 0, 5] == NEAR_FOLD and codes[0, 0, 6] == NEAR_FOLD and codes[0, 0, 7] == VALID


def test_map_validity_is_cached_with_the_map(model_maps, tmp_path):
    """The codes and reasons are in the map's cache file (MAP_VERSION 6) and read back as they were built; counts
    of A under the default (sliding 1350 valid, 79 near a fold, 571 without a solution; locked 309 valid, 1120
    filled)."""
    from bearing_ros.model.accel_map import MAP_VERSION
    built = build_map(preset('C'), directory=tmp_path, workers=1)
    (path,) = tmp_path.glob('map-*.npz')
    with np.load(path) as data:
        assert {'validity', 'validity_reason'} <= set(data.files)
        assert np.array_equal(data['validity'], built.validity) and data['validity_reason'].dtype.kind == 'U'
    again = build_map(preset('C'), directory=tmp_path)
    assert np.array_equal(again.validity_reason, built.validity_reason)
    assert MAP_VERSION == '6'
    counts = model_maps['A'].validity_counts()
    assert counts['sliding'] == {'valid': 1350, 'near_fold': 79, 'filled': 0, 'no_solution': 571}
    assert counts['locked']['valid'] == 309 and counts['locked']['filled'] == 1120
    for name in 'BCD':
        assert model_maps[name].validity_counts()['sliding']['valid'] == 2000


def test_cli_map_plot_shades_the_non_valid_cells(model_maps, tmp_path):
    """``bearing-model map --plot``: the map with its non-valid cells shaded, and the validity counts and near-fold
    ranges in the JSON document."""
    import json
    out = tmp_path / "map_a.png"
    doc = json.loads(subprocess.run([sys.executable, "-m", "bearing_ros.cli.bearing_model", "map", "--bearing", "A",
                                     "--plot", str(out), "--json"], capture_output=True, text=True,
                                    check=True).stdout)
    assert out.is_file() and out.stat().st_size > 20_000 and doc["plot"] == str(out)
    assert doc["validity"]["sliding"]["near_fold"] == 79
    row = next(r for r in doc["rows"] if round(r["force"]) == 2149)
    assert [[round(a), round(b)] for a, b in row["near_fold"]] == [[937, 977], [2589, 2710]]
