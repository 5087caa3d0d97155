"""The paper's findings (issue 2, section 4), asserted on the model; neighbouring points must behave alike."""
import numpy as np
import pytest

from bearing_ros.model.continuation import speed_continuation
from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import QuasiStaticSolver
from bearing_ros.model.transient import spinup

SPEEDS = np.arange(100.0, 3001.0, 50.0)


def branch(name, force, down=False, ring_closure=None):
    """The normalised acceleration nu along the continuation branch from 100 rad/s (or from 3000 rad/s with
    down=True); NaN = none. ``ring_closure``: None = the preset's (clearance), else "rigid" or "clearance"."""
    solver = QuasiStaticSolver(preset(name), ring_closure=ring_closure)
    order = range(len(SPEEDS) - 1, -1, -1) if down else range(len(SPEEDS))
    found = speed_continuation(solver, SPEEDS, force, order)
    nu = np.full(len(SPEEDS), np.nan)
    for i, sol in found.items():
        nu[i] = sol.normalized_acceleration
    return nu, found


@pytest.fixture(scope="module")
def maps(model_maps):
    return model_maps


def test_1_bearing_c_at_10kN_accelerates_at_about_1_2e5():
    sol = QuasiStaticSolver(preset("C")).solve(1000.0, 10000.0)
    assert sol.converged
    assert 1.0e5 <= sol.race_acceleration_rad_s2 <= 1.4e5


@pytest.mark.parametrize("force", [1800.0, 2000.0, 2200.0])
def test_2_bearing_a_acceleration_collapses_below_1000_rad_s(force):
    nu, _ = branch("A", force)
    assert nu[0] >= 0.5
    window = (SPEEDS >= 300) & (SPEEDS <= 1000)
    collapsed = (nu[window] < 0.1) | ~np.isfinite(nu[window])
    assert collapsed.any(), nu[window]


@pytest.mark.parametrize("force", [1800.0, 2000.0, 2200.0])
def test_3_bearing_a_at_3000_rad_s_high_speed_solution_with_higher_losses(force):
    """Finding 3 as amended (issue 11): at 3000 rad/s a high-speed solution exists; its largest ball-ball force is
    higher than at 100 rad/s, its internal heat rate at least 20 times the 100 rad/s value and nu below its 100
    rad/s value (the clearance closure, the presets' default; balls slide there, as in the direct model)."""
    nu_up, low = branch("A", force)
    nu_down, found = branch("A", force, down=True)
    top, bottom = found[len(SPEEDS) - 1], low[0]
    assert top.converged and top.ring_closure == "clearance"
    assert np.max(top.element_force_n) > np.max(bottom.element_force_n)
    assert top.heat_rate_w >= 20 * bottom.heat_rate_w
    assert top.normalized_acceleration < nu_up[0]


@pytest.mark.parametrize("force", [1800.0, 2000.0, 2200.0])
def test_3_rigid_closure_at_3000_rad_s_all_balls_roll(force):
    """The paper's "all balls roll at 3000 rad/s" belongs to its rigid closure (issue 11): a test of that closure
    only."""
    nu_up, _ = branch("A", force, ring_closure="rigid")
    nu_down, found = branch("A", force, down=True, ring_closure="rigid")
    top = found[len(SPEEDS) - 1]
    assert top.ring_closure == "rigid" and top.balls_sliding == 0
    assert top.normalized_acceleration < nu_up[0]


def test_4_bearing_a_low_speed_unloaded_balls_stop():
    sol = QuasiStaticSolver(preset("A")).solve(100.0, 2000.0)
    assert sol.converged
    ratio = np.abs(sol.ball_spin_rolling_ratio[10:31])
    assert np.count_nonzero(ratio < 0.2) > len(ratio) / 2


def test_5_bearing_b_drops_less_than_a():
    def lowest(name):
        up, _ = branch(name, 2000.0)
        down, _ = branch(name, 2000.0, down=True)
        return np.nanmin(np.concatenate([up, down]))
    assert lowest("B") > lowest("A")


@pytest.mark.parametrize("name", ["C", "D"])
@pytest.mark.parametrize("force", [1500.0, 2000.0, 2500.0])
def test_6_separator_bearings_nearly_flat(name, force):
    nu, _ = branch(name, force)
    assert np.all(np.isfinite(nu))
    assert np.ptp(nu) <= 0.15


@pytest.mark.parametrize("force", [3800.0, 4000.0, 4200.0])
def test_7_spinup_a_stalls_b_reaches_sync(maps, force):
    a = spinup(maps["A"], force, 3000.0, 1.0)
    assert not a.reached_sync
    assert a.stall_speed_rad_s is not None and 1500.0 <= a.stall_speed_rad_s <= 2100.0
    assert 1500.0 <= a.final_speed_rad_s <= 2100.0
    b = spinup(maps["B"], force, 3000.0, 1.0)
    assert b.reached_sync


def test_8_heat_at_a_stall_equals_rotor_work(maps):
    p = preset("A")
    a = spinup(maps["A"], 4000.0, 3000.0, 2.0)
    rotor_power = p.rotor_race_friction * 4000.0 * p.bore_radius_m * a.final_speed_rad_s
    assert a.heat_rate_w[-1] == pytest.approx(rotor_power, rel=0.05)


@pytest.mark.parametrize("force", [2000.0, 3000.0, 4000.0, 7000.0, 10000.0, 12000.0])
def test_9_flexible_race_peak_ball_load_two_to_three_times_rigid(force):
    """Finding 9 as amended (issue 11): under the same W the peak ball load with the flexible race is 2.0-3.2 times
    the rigid (shaft-mounted) race's at d = 5 mm (the asked forces 2, 4, 10 kN and neighbours), the peak contact
    pressure ratio is at least 1.3, and both fall as the race gets thicker (10 and 15 mm)."""
    from bearing_ros.model import load_distribution as ld
    load_ratio, pressure_ratio = [], []
    for d in (0.005, 0.010, 0.015):
        p = preset("A").replace(inner_race_thickness_m=d)
        flex = ld.solve_load_distribution(p, force, "flexible")
        rigid = ld.solve_load_distribution(p, force, "rigid")
        load_ratio.append(flex.peak_ball_load_n / rigid.peak_ball_load_n)
        pressure_ratio.append(flex.max_contact_pressure_pa / rigid.max_contact_pressure_pa)
    assert 2.0 <= load_ratio[0] <= 3.2
    assert pressure_ratio[0] >= 1.3
    assert load_ratio[0] > load_ratio[1] > load_ratio[2]
    assert pressure_ratio[0] > pressure_ratio[1] > pressure_ratio[2]


def test_10_separator_force_of_the_order_of_paper():
    p = preset("C")
    sol = QuasiStaticSolver(p).solve(1000.0, 10000.0)
    estimate = 15 * p.ball_mass_kg * sol.race_acceleration_rad_s2 * p.inner_race_radius_m / 2
    assert estimate / 3 <= sol.separator_force_n <= 3 * estimate   # "of the order of"
