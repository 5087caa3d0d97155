"""Analytic Jacobian of the quasi-static solver against finite differences, and solve() with either (ROS-free).

The loads come from a rigid-race cos^1.5 table injected into the solver, so these tests do not depend on
:mod:`bearing_ros.model.load_distribution`.
"""
import numpy as np
import pytest

from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import QuasiStaticSolver
from bearing_ros.model.traction import CoulombSliding, DryTraction, EhlTraction

POINTS = [(100.0, 2000.0), (700.0, 2000.0), (3000.0, 2000.0), (1000.0, 10000.0)]
KINK_MARGIN = 1e-5     # relative distance to the nearest kink required of a state used for the comparison


class RigidCosineLoads:
    """Rigid-race load law: P_j proportional to cos(theta_j)^1.5 on the loaded half, sum P_j cos(theta_j) = W."""

    def __init__(self, ball_count):
        theta = 2 * np.pi / ball_count * np.arange(ball_count)
        theta = (theta + np.pi) % (2 * np.pi) - np.pi
        g = np.where(np.abs(theta) < np.pi / 2, np.abs(np.cos(theta)) ** 1.5, 0.0)
        self.shape = g / np.sum(g * np.cos(theta))

    def ball_loads(self, force_n):
        return self.shape * force_n


def make_solver(name, analytic=True, ring_closure="rigid"):
    """The rigid ring closure for A and B unless told (the tests below spell its equations; the clearance closure
    has its own tests at the end)."""
    params = preset(name)
    solver = QuasiStaticSolver(params, load_table=RigidCosineLoads(params.ball_count), ring_closure=ring_closure)
    solver.analytic_jacobian = analytic
    return solver


def kink_distance(solver, x, speed, force, P_I, sc):
    """Smallest relative distance of any contact of state ``x`` to a kink of its law (inf when none matters)."""
    q = solver._physics(x, speed, force, P_I, sc)
    law, friction = solver.traction, solver.friction
    gaps = [np.inf]
    for slip, rolling, load in ((q["dv_I"], q["u_I"], P_I), (q["dv_O"], q["u_O"], q["P_O"])):
        loaded = load > 0
        if isinstance(law, DryTraction):
            creep = law.creep_coefficient * law.creep_ratio(slip, rolling)
            gaps += list(np.abs(np.abs(creep[loaded]) - law.coulomb) / law.coulomb)
            gaps += list(np.abs(np.abs(rolling[loaded]) - law.minimum_rolling_m_s) / law.minimum_rolling_m_s)
    carrying = q["H"] != 0
    gaps += list(np.abs(np.abs(q["v_el"][carrying]) - friction.reference_speed_m_s) / friction.reference_speed_m_s)
    raw = P_I + solver.mb * solver.Rp * q["wc"] ** 2   # P_O before the clamp at 0, less the element terms
    if solver.sep:
        raw = raw + q["H"] * friction.coefficient(q["v_el"])
        gaps += list(np.abs(q["H"]) / sc["f"])
    else:
        F = q["F"]
        raw = raw + solver.sin_h * (q["H"][solver.behind] + q["H"]) + solver.cos_h * (F[solver.behind] - F)
    gaps += list(np.abs(raw) / sc["f"])
    return min(gaps)


def states(solver, speed, force, locked, seed):
    """The solution (when ``solve`` finds one) and two perturbed states, with their open contact."""
    P_I = solver.inner_loads(force)
    sc = solver.scales(speed, force, locked)
    sol = solver.solve(speed, force, locked=locked)
    base = sol.state_vector if sol.converged else solver.initial_guesses(speed, force, P_I, sc)[0]
    open_contact = sol.open_contact if sol.open_contact >= 0 else solver.n // 2
    rng = np.random.default_rng(seed)
    out = [base] + [base + 0.01 * rng.standard_normal(base.size) for _ in range(2)]
    return out, P_I, sc, open_contact


def central_jacobian(solver, x, args, h=1e-6):
    J = np.empty((x.size, x.size))
    for i in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        J[:, i] = (solver.residual(xp, *args) - solver.residual(xm, *args)) / (2 * h)
    return J


def rel_frobenius(A, B):
    return np.linalg.norm(A - B) / np.linalg.norm(B)


@pytest.mark.parametrize("locked", [False, True], ids=["normal", "locked"])
@pytest.mark.parametrize("speed,force", POINTS)
@pytest.mark.parametrize("name", "ABCD")
def test_analytic_jacobian_matches_finite_differences(name, speed, force, locked):
    solver = make_solver(name)
    xs, P_I, sc, open_contact = states(solver, speed, force, locked, seed=int(speed + force) + locked)
    args = (speed, force, P_I, sc, open_contact)
    compared = 0
    for x in xs:
        if kink_distance(solver, x, speed, force, P_I, sc) < KINK_MARGIN:
            continue      # e.g. the locked separator solution: every H_j = 0 exactly, the kink of |H|
        J = solver.jacobian(x, *args)
        assert J.shape == (2 * solver.n + 2,) * 2
        assert rel_frobenius(J, solver.jacobian_fd(x, *args)) < 1e-5
        assert rel_frobenius(J, central_jacobian(solver, x, args)) < 1e-6
        compared += 1
    assert compared >= 2


def test_jacobian_at_zero_pocket_force_is_the_right_derivative():
    """At H_j = 0 (locked separator bearing: pure rolling) |H| has a kink; the analytic Jacobian takes the
    right derivative, which is what the forward-difference Jacobian sees."""
    solver = make_solver("C")
    sol = solver.solve(1000.0, 2000.0, locked=True)
    assert sol.converged and np.all(sol.element_force_n == 0.0)
    P_I = solver.inner_loads(2000.0)
    sc = solver.scales(1000.0, 2000.0, True)
    args = (1000.0, 2000.0, P_I, sc, sol.open_contact)
    x = sol.state_vector
    assert rel_frobenius(solver.jacobian(x, *args), solver.jacobian_fd(x, *args)) < 1e-5


@pytest.mark.parametrize("locked", [False, True], ids=["normal", "locked"])
@pytest.mark.parametrize("name", "ABCD")
def test_fast_residual_equals_the_dict_based_equations(name, locked):
    """residual() (the vectorized kernel) and _physics + _local/_global_residuals spell the same equations."""
    solver = make_solver(name)
    xs, P_I, sc, open_contact = states(solver, 700.0, 2000.0, locked, seed=11)
    for x in xs:
        q = solver._physics(x, 700.0, 2000.0, P_I, sc)
        spin, orbit = solver._local_residuals(q, sc)
        race, closure = solver._global_residuals(q, 2000.0, sc, open_contact)
        np.testing.assert_allclose(solver.residual(x, 700.0, 2000.0, P_I, sc, open_contact),
                                   np.concatenate([spin, orbit, [race, closure]]), rtol=0, atol=1e-13)


@pytest.mark.parametrize("locked", [False, True], ids=["normal", "locked"])
@pytest.mark.parametrize("name", "ABCD")
def test_solve_with_analytic_jacobian_equals_finite_difference_solve(name, locked):
    analytic, fd = make_solver(name, True), make_solver(name, False)
    for speed, force in POINTS:
        a = analytic.solve(speed, force, locked=locked)
        b = fd.solve(speed, force, locked=locked)
        assert a.converged == b.converged, (speed, force)
        if not a.converged:
            continue
        assert a.residual_norm < analytic.tolerance
        if locked:
            # Omega_dot = 0; the unknown is the rotor friction, of scale mu W (~0 here: pure rolling)
            assert a.race_acceleration_rad_s2 == b.race_acceleration_rad_s2 == 0.0
            assert abs(a.rotor_friction_n - b.rotor_friction_n) <= 1e-8 * analytic.mu * force
        else:
            assert a.race_acceleration_rad_s2 == pytest.approx(b.race_acceleration_rad_s2, rel=1e-8)
        assert a.open_contact == b.open_contact
        np.testing.assert_allclose(a.state_vector, b.state_vector, rtol=0, atol=1e-7)


@pytest.mark.parametrize("name", "AB")
def test_continuation_with_analytic_jacobian_equals_finite_difference_continuation(name):
    """Warm-started solves (fresh_starts=False) from the previous speed give the same accelerations."""
    analytic, fd = make_solver(name, True), make_solver(name, False)
    a = analytic.solve(300.0, 2000.0)
    b = fd.solve(300.0, 2000.0)
    assert a.converged and b.converged
    for k in range(1, 11):
        speed = 300.0 * (1 + 0.005 * k)
        a = analytic.solve(speed, 2000.0, guess=a, fresh_starts=False)
        b = fd.solve(speed, 2000.0, guess=b, fresh_starts=False)
        assert a.converged and b.converged
        assert a.race_acceleration_rad_s2 == pytest.approx(b.race_acceleration_rad_s2, rel=1e-8)


@pytest.mark.parametrize("name", "AC")
def test_structured_linear_solve_matches_dense(name):
    solver = make_solver(name)
    solver.banded_min_balls = 3            # force the banded + Schur path also for the 30-ball bearing
    xs, P_I, sc, open_contact = states(solver, 500.0, 2000.0, False, seed=3)
    for x in xs:
        J = solver.jacobian(x, 500.0, 2000.0, P_I, sc, open_contact)
        rhs = -solver.residual(x, 500.0, 2000.0, P_I, sc, open_contact) + 1e-3
        dense = np.linalg.solve(J, rhs)
        np.testing.assert_allclose(solver._solve_linear(J, rhs), dense, rtol=0, atol=1e-9 * np.abs(dense).max())


def test_law_derivatives_match_finite_differences():
    rng = np.random.default_rng(7)
    h = 1e-7
    dry = DryTraction(coulomb=0.15, creep_coefficient=10.0, minimum_rolling_m_s=0.05)
    slip = np.concatenate([rng.uniform(-0.2, 0.2, 50), rng.uniform(-3, 3, 50)])
    rolling = np.concatenate([rng.uniform(-20, 20, 80), rng.uniform(-0.04, 0.04, 20)])   # some on the floor
    mu, d_slip, d_rolling = dry.derivatives(slip, rolling)
    assert np.array_equal(mu, dry.coefficient(slip, rolling))
    by_slip = (dry.coefficient(slip + h, rolling) - dry.coefficient(slip - h, rolling)) / (2 * h)
    by_rolling = (dry.coefficient(slip, rolling + h) - dry.coefficient(slip, rolling - h)) / (2 * h)
    np.testing.assert_allclose(d_slip, by_slip, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(d_rolling, by_rolling, rtol=1e-6, atol=1e-8)
    assert np.any(d_slip == 0) and np.any(d_slip > 0) and np.any(d_rolling != 0)   # both branches exercised

    ehl = EhlTraction(limiting=0.06, slip_speed_m_s=0.5)
    mu, d_slip, d_rolling = ehl.derivatives(slip, rolling)
    assert np.array_equal(mu, ehl.coefficient(slip, rolling)) and d_rolling == 0.0
    by_slip = (ehl.coefficient(slip + h, rolling) - ehl.coefficient(slip - h, rolling)) / (2 * h)
    np.testing.assert_allclose(d_slip, by_slip, rtol=1e-6, atol=1e-9)

    coulomb = CoulombSliding(coulomb=0.15, reference_speed_m_s=0.05)
    v = np.concatenate([rng.uniform(-0.04, 0.04, 50), rng.uniform(-5, 5, 50)])
    f, slope = coulomb.derivatives(v)
    assert np.array_equal(f, coulomb.coefficient(v))
    np.testing.assert_allclose(slope, (coulomb.coefficient(v + h) - coulomb.coefficient(v - h)) / (2 * h),
                               rtol=1e-6, atol=1e-8)


# --- clearance ring closure (full complement: real ring clearance, per-ball orbit speeds, Hertz ball-ball forces) ---
CLEARANCE_POINTS = [("A", 300.0, 2000.0), ("A", 3000.0, 2000.0), ("A", 500.0, 4000.0), ("B", 300.0, 2000.0),
                    ("B", 1500.0, 2000.0), ("B", 3000.0, 2000.0), ("B", 500.0, 4000.0)]


def clearance_states(solver, speed, force, locked, seed):
    P_I = solver.inner_loads(force)
    sc = solver.scales(speed, force, locked)
    sol = solver.solve(speed, force, locked=locked)
    if not sol.converged and not locked:
        # A at 300 rad/s, 2000 N with its default ball-race friction 0.3: no cold start, reached along the branch
        from bearing_ros.model.continuation import branch_solution
        sol = branch_solution(solver, speed, force)
    assert sol.converged and sol.ring_closure == "clearance"
    rng = np.random.default_rng(seed)
    base = sol.state_vector
    return [base] + [base + 0.01 * rng.standard_normal(base.size) for _ in range(2)], P_I, sc


def central_gap_jacobian(solver, x, speed, P_I, sc, h=1e-6):
    J = np.empty((x.size, x.size))
    for i in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        J[:, i] = (solver._gap_residual(xp, speed, P_I, sc) - solver._gap_residual(xm, speed, P_I, sc)) / (2 * h)
    return J


@pytest.mark.parametrize("locked", [False, True], ids=["normal", "locked"])
@pytest.mark.parametrize("name,speed,force", CLEARANCE_POINTS)
def test_clearance_analytic_jacobian_matches_finite_differences(name, speed, force, locked):
    solver = make_solver(name, ring_closure="clearance")
    xs, P_I, sc = clearance_states(solver, speed, force, locked, seed=int(speed + force) + locked)
    args = (speed, force, P_I, sc, -1)
    for x in xs:
        J = solver.jacobian(x, *args)
        assert J.shape == (2 * solver.n + 2,) * 2
        assert rel_frobenius(J, solver.jacobian_fd(x, *args)) < 1e-5
        assert rel_frobenius(J, central_gap_jacobian(solver, x, speed, P_I, sc)) < 1e-6
        # only the band (balls j-1..j+1), the race row and the two global columns are filled
        n = solver.n
        band = np.zeros_like(J, dtype=bool)
        for d in (-1, 0, 1):
            for rb in (0, 1):
                for cb in (0, 1):
                    j = np.arange(n)
                    band[rb * n + j, cb * n + (j + d) % n] = True
        band[2 * n:, :] = True
        band[:, 2 * n:] = True
        assert not np.any(J[~band])


@pytest.mark.parametrize("name", "AB")
def test_clearance_solve_with_analytic_jacobian_equals_finite_difference_solve(name):
    analytic = make_solver(name, True, ring_closure="clearance")
    fd = make_solver(name, False, ring_closure="clearance")
    speed, force = 300.0, 2000.0
    if name == "A":   # the friction this was written for: with the default 0.3 A has no cold start there
        for solver in (analytic, fd):
            solver.__init__(preset("A").replace(ball_race_friction=0.25), load_table=solver.load_table,
                            ring_closure="clearance")
        fd.analytic_jacobian = False
    a = analytic.solve(speed, force)
    b = fd.solve(speed, force)
    assert a.converged and b.converged
    assert a.race_acceleration_rad_s2 == pytest.approx(b.race_acceleration_rad_s2, rel=1e-8)
    start = speed
    for k in range(1, 6):
        speed = start * (1 + 0.01 * k)
        a = analytic.solve(speed, force, guess=a, fresh_starts=False)
        b = fd.solve(speed, force, guess=b, fresh_starts=False)
        assert a.converged and b.converged and a.residual_norm < analytic.tolerance
        assert a.race_acceleration_rad_s2 == pytest.approx(b.race_acceleration_rad_s2, rel=1e-8)
        np.testing.assert_allclose(a.state_vector, b.state_vector, rtol=0, atol=1e-6)


def test_clearance_structured_linear_solve_matches_dense():
    solver = make_solver("A", ring_closure="clearance")
    xs, P_I, sc = clearance_states(solver, 500.0, 2000.0, False, seed=3)
    for x in xs:
        J = solver.jacobian(x, 500.0, 2000.0, P_I, sc, -1)
        rhs = -solver._gap_residual(x, 500.0, P_I, sc) + 1e-3
        dense = np.linalg.solve(J, rhs)
        np.testing.assert_allclose(solver._solve_linear(J, rhs), dense, rtol=0, atol=1e-9 * np.abs(dense).max())
