"""Ball-load distribution g(theta): Hertz contacts, rigid (Stribeck) and flexible (ring) races, the load table.

The flexible-race numbers come from the ring model of bearing_ros.model.load_distribution (see its docstring).
For the Table 1 race the honest model gives a peak contact-pressure ratio of 1.37-1.44 (flexible over rigid,
same W), not the paper's "around twice": that would need ball 0 to carry ~0.87 W by itself. The ratio of peak
ball *loads* is 2.5-3.0. The tests assert what the model gives and why; see the module docstring.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bearing_ros.model import load_distribution as ld
from bearing_ros.model.parameters import preset


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    """Every test gets its own disk cache and an empty memory cache."""
    monkeypatch.setenv(ld.CACHE_ENV_VAR, str(tmp_path / "cache"))
    ld.clear_memory_cache()
    yield
    ld.clear_memory_cache()


def table1(name: str = "A", **changes):
    p = preset(name)
    return p.replace(**changes) if changes else p


# ------------------------------------------------------------------------------------------------------
# Hertz contact
# ------------------------------------------------------------------------------------------------------
def test_inner_contact_stiffness_is_of_the_expected_order():
    p = table1()
    inner = ld.hertz_contact(p, "inner")
    outer = ld.hertz_contact(p, "outer")
    # docs/model.md "Load distribution": "of order 1.8e10 N/m^1.5 at the inner contact for a groove conformity of 0.52"
    assert 0.5 * 1.8e10 < inner.stiffness_n_m1_5 < 2.0 * 1.8e10
    assert inner.stiffness_n_m1_5 == pytest.approx(2.647e10, rel=2e-3)
    assert outer.stiffness_n_m1_5 == pytest.approx(2.706e10, rel=2e-3)
    # the concave outer race conforms more in the rolling direction: slightly stiffer
    assert outer.stiffness_n_m1_5 > inner.stiffness_n_m1_5
    series = ld.ball_stiffness(p)
    assert series == pytest.approx((inner.stiffness_n_m1_5 ** (-2 / 3) + outer.stiffness_n_m1_5 ** (-2 / 3)) ** -1.5)
    # in series: deflections add under the same load
    q = 750.0
    delta = inner.deflection_m(q) + outer.deflection_m(q)
    assert series * delta ** 1.5 == pytest.approx(q, rel=1e-12)


def test_exact_hertz_agrees_with_brewe_hamrock_and_is_self_consistent():
    p = table1()
    for race in ("inner", "outer"):
        exact = ld.hertz_contact(p, race, "exact")
        approx = ld.hertz_contact(p, race, "brewe-hamrock")
        assert approx.stiffness_n_m1_5 == pytest.approx(exact.stiffness_n_m1_5, rel=0.02)
        assert approx.max_pressure_pa(1000.0) == pytest.approx(exact.max_pressure_pa(1000.0), rel=0.03)
        assert approx.ellipticity == pytest.approx(exact.ellipticity, rel=0.05)
        q = 1234.0
        a, b = exact.semi_axes_m(q)
        assert a > b  # major axis across the groove
        assert exact.max_pressure_pa(q) == pytest.approx(3 * q / (2 * math.pi * a * b), rel=1e-12)
        assert exact.load_n(exact.deflection_m(q)) == pytest.approx(q, rel=1e-12)
        # a, b, p_max grow as Q^(1/3)
        assert exact.max_pressure_pa(8 * q) == pytest.approx(2 * exact.max_pressure_pa(q), rel=1e-12)
    inner = ld.hertz_contact(p, "inner")
    assert inner.ellipticity == pytest.approx(8.55, rel=0.01)   # a/b of a 0.52 groove
    assert inner.max_pressure_pa(1000.0) == pytest.approx(2.84e9, rel=0.01)


def test_elliptic_contact_reduces_to_sphere_on_flat():
    radius, e_star, q = 0.005, 1.2e11, 100.0
    m, a1, b1, p1, k = ld.elliptic_contact(1 / radius, 1 / radius, e_star)
    a_hertz = (3 * q * radius / (4 * e_star)) ** (1 / 3)
    assert m == 0.0
    assert a1 * q ** (1 / 3) == pytest.approx(a_hertz, rel=1e-12)
    assert b1 == pytest.approx(a1)
    assert k * (a_hertz ** 2 / radius) ** 1.5 == pytest.approx(q, rel=1e-12)   # delta = a^2 / R
    # nearly circular: continuous with the circular limit
    m2, a2, _, _, k2 = ld.elliptic_contact(1 / radius, 1 / radius * (1 + 1e-6), e_star)
    assert a2 == pytest.approx(a1, rel=1e-5) and k2 == pytest.approx(k, rel=1e-5)


# ------------------------------------------------------------------------------------------------------
# Rigid race (Stribeck)
# ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["A", "C"])
def test_rigid_race_reproduces_stribeck(name):
    p = table1(name)
    n = p.ball_count
    for w in (10.0, 2000.0, 1e4):
        sol = ld.solve_load_distribution(p, w, "rigid")
        assert sol.mounting == "rigid"
        assert 4.2 < sol.load_factor < 4.5
        assert sol.load_factor == pytest.approx(4.37, abs=0.01)
        assert float(np.dot(sol.ball_load_n, np.cos(sol.theta_rad))) == pytest.approx(w, rel=1e-12)
        q = sol.ball_load_n
        assert np.array_equal(q[1:], q[1:][::-1]) or np.allclose(q[1:], q[1:][::-1], rtol=1e-13, atol=0)
        assert np.all(q >= 0)
        half = np.abs(np.cos(sol.theta_rad)) < 1e-9
        far = np.cos(sol.theta_rad) < -1e-9
        assert np.all(q[far | half] == 0.0)          # the unloaded half carries nothing, exactly
        assert sol.loaded_ball_count() == 2 * ((n - 1) // 4) + 1
        # Stribeck exactly: Q_max = W / sum cos^2.5 over the loaded half
        c = np.cos(sol.theta_rad)
        assert sol.peak_ball_load_n == pytest.approx(w / np.sum(c[c > 0] ** 2.5), rel=1e-12)


def test_rigid_race_with_clearance_loads_fewer_balls_harder():
    p = table1()
    plain = ld.solve_load_distribution(p, 2000.0, "rigid")
    loose = ld.solve_load_distribution(p.replace(internal_clearance_m=20e-6), 2000.0, "rigid")
    assert loose.load_factor > plain.load_factor
    assert loose.loaded_ball_count() < plain.loaded_ball_count()
    assert float(np.dot(loose.ball_load_n, np.cos(loose.theta_rad))) == pytest.approx(2000.0, rel=1e-12)
    # every loaded ball is compressed by e cos(theta) - P_d/2 > 0, every unloaded one has a gap
    d = loose.race_displacement_m * np.cos(loose.theta_rad) - 10e-6
    assert np.all((loose.ball_load_n > 0) == (d > 0))


# ------------------------------------------------------------------------------------------------------
# Flexible race
# ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["A", "C"])
def test_flexible_race_solution_satisfies_its_equations(name):
    p = table1(name)
    model = ld._model(p, "flexible")
    for w in (2000.0, 4000.0, 1e4):
        sol = ld.solve_load_distribution(p, w)
        assert sol.mounting == "flexible"                        # the preset's race_mounting
        q, u = sol.ball_load_n, sol.ring_displacement_m
        assert sol.residual < 1e-10
        assert abs(sol.equilibrium_error_n) < 1e-10 * w
        # the equations, re-evaluated independently: ring displacement, Hertz, compression only
        u_check = sol.race_displacement_m * np.cos(sol.theta_rad) + w * model.g_load - model.c_matrix @ q
        delta_ref = (w / model.k) ** (2 / 3)
        assert np.max(np.abs(u_check - u)) < 1e-9 * delta_ref
        assert np.allclose(q, model.k * np.clip(u, 0, None) ** 1.5, rtol=1e-12, atol=0)
        assert np.all(q >= 0)
        assert np.allclose(q[1:], q[1:][::-1], rtol=1e-9, atol=1e-12 * w)   # symmetric about the load
        assert int(np.argmax(q)) == 0                                       # peak under the rotor


def test_flexible_race_concentrates_the_load():
    """Table 1 race: the peak ball load is 2.5-3 times Stribeck's; ball 0 takes about 30% of W."""
    p = table1()
    expected = {2000.0: 11.11, 4000.0: 11.85, 1e4: 12.92}   # W/N, this model (see module docstring)
    for w, factor in expected.items():
        flex = ld.solve_load_distribution(p, w, "flexible")
        rigid = ld.solve_load_distribution(p, w, "rigid")
        assert flex.load_factor == pytest.approx(factor, rel=0.01)
        assert 2.2 < flex.peak_ball_load_n / rigid.peak_ball_load_n < 3.2
        assert 0.25 < flex.g[0] < 0.35
        # fewer balls than the rigid race's 19 carry load near the rotor
        n = p.ball_count
        j = np.minimum(np.arange(n), n - np.arange(n))
        near = (flex.ball_load_n > 0) & (j < n / 4)
        assert near.sum() < rigid.loaded_ball_count()


def test_flexible_race_contact_pressure_ratio_table1():
    """Peak inner-contact pressure, flexible over rigid, same W (paper: "around twice").

    This model: 1.37 / 1.39 / 1.44 at 2 / 4 / 10 kN. The paper's factor 2 is not reached: p_max ~ Q^(1/3), so
    it would need a peak ball load 8 times Stribeck's (0.87 W on ball 0); this ring gets there only if it is
    about 1 mm thick (checked below). The brief's range 1.5-2.6 was therefore not used.
    """
    p = table1()
    ratios = [ld.contact_pressure_ratio(p, w) for w in (2000.0, 4000.0, 1e4)]
    assert ratios == pytest.approx([1.365, 1.395, 1.435], abs=0.01)
    assert all(1.3 < r < 1.6 for r in ratios)
    assert ratios[0] < ratios[1] < ratios[2]        # the balls stiffen with load (Q^(1/3)), the ring does not
    for w, r in zip((2000.0, 4000.0, 1e4), ratios):
        flex = ld.solve_load_distribution(p, w, "flexible")
        rigid = ld.solve_load_distribution(p, w, "rigid")
        assert r == pytest.approx((flex.peak_ball_load_n / rigid.peak_ball_load_n) ** (1 / 3), rel=1e-12)
    # a pressure ratio of about 2 needs a ~1 mm ring
    thin = p.replace(race_bending_thickness_m=0.001)
    assert 1.85 < ld.contact_pressure_ratio(thin, 2000.0) < 2.09   # 2.09 = all of W on ball 0


def test_thicker_race_lowers_the_contact_pressure_ratio():
    """Race thicknesses d = 5, 10, 15 mm with R fixed (the bore shrinks)."""
    by_thickness = {}
    for d in (0.005, 0.010, 0.015):
        p = table1(inner_race_thickness_m=d)
        by_thickness[d] = [ld.contact_pressure_ratio(p, w) for w in (2000.0, 4000.0, 1e4)]
    for k in range(3):
        r5, r10, r15 = (by_thickness[d][k] for d in (0.005, 0.010, 0.015))
        assert r5 > r10 > r15 > 1.0
    assert by_thickness[0.010] == pytest.approx([1.145, 1.167, 1.198], abs=0.01)
    assert by_thickness[0.015] == pytest.approx([1.066, 1.079, 1.099], abs=0.01)


def test_compression_only_and_the_unloaded_side():
    p = table1()
    for clearance in (0.0, 20e-6):
        q_p = p.replace(internal_clearance_m=clearance)
        for w in (2000.0, 1e4):
            sol = ld.solve_load_distribution(q_p, w)
            q, delta = sol.ball_load_n, sol.ball_compression_m
            assert np.all(q >= 0)
            assert np.all(q[delta <= 0] == 0.0)                # a ball with a gap carries nothing, exactly
            assert np.all(delta[q > 0] > 0)
            side = np.abs(np.cos(sol.theta_rad)) < math.cos(math.radians(50))   # 50-130 degrees from the load
            assert np.all(q[side] == 0.0)
            # zero clearance: the ovalised ring touches the balls opposite the rotor, lightly
            opposite = np.cos(sol.theta_rad) < -math.cos(math.radians(50))
            assert np.all(q[opposite] < 0.02 * w)
            if clearance > 0 and w == 2000.0:
                assert np.all(q[opposite] == 0.0)


def test_ring_green_function_matches_ring_formulas():
    """Free ring pulled apart by two opposite radial loads P: change of the loaded diameter (Roark)."""
    p = table1()
    e = p.youngs_modulus_pa
    g_mod = e / (2 * (1 + p.poisson_ratio))
    eb = ld.RaceRing(p, 2000, shear=False, extension=False)
    a, sec = eb.mean_radius_m, eb.section
    unit = a ** 3 / (e * sec.second_moment_m4)
    g = eb.green(np.array([0.0, math.pi]))
    assert 2 * (g[0] + g[1]) / unit == pytest.approx(math.pi / 4 - 2 / math.pi, rel=1e-8)
    # with shear (Roark's beta = F E I / (G A a^2), F = 6/5): + beta pi / 4
    full = ld.RaceRing(p, 400, shear=True, extension=False)
    beta = e * sec.second_moment_m4 / (ld.SHEAR_COEFFICIENT * g_mod * sec.area_m2 * a ** 2)
    g = full.green(np.array([0.0, math.pi]))
    assert 2 * (g[0] + g[1]) / unit == pytest.approx(math.pi / 4 - 2 / math.pi + beta * math.pi / 4, rel=1e-9)
    # the closed-form shear tail equals brute-force summation
    brute = ld.RaceRing(p, 200000, tail=False)
    theta = np.linspace(0.0, math.pi, 7)
    assert np.allclose(ld.RaceRing(p, 400).green(theta), brute.green(theta), rtol=2e-5, atol=0)


def test_ring_model_converges_with_harmonics():
    p = table1()
    peaks = {h: ld.solve_load_distribution(p, 4000.0, harmonics=h).peak_ball_load_n
             for h in (10, 25, 50, 100, 400, 1600, 6400)}
    errors = {h: abs(peaks[h] / peaks[6400] - 1) for h in peaks}
    assert errors[10] > errors[25] > errors[50] > errors[100]       # the O(1/n^6) remainder: error ~ M^-5
    assert errors[25] < 1e-5
    assert errors[100] < 1e-8
    assert errors[400] < 1e-10                                      # the default
    # without the closed-form asymptote, plain truncation converges as 1/M to the same answer
    plain = {m: ld._Model(p, "flexible", ring=ld.RaceRing(p, m, tail=False)).flexible(4000.0).peak_ball_load_n
             for m in (200, 2000, 20000)}
    plain_errors = [abs(plain[m] / peaks[6400] - 1) for m in (200, 2000, 20000)]
    assert plain_errors[2] < 2e-5
    assert plain_errors[0] / plain_errors[1] == pytest.approx(10, rel=0.1)
    assert plain_errors[1] / plain_errors[2] == pytest.approx(10, rel=0.1)


def test_groove_and_section():
    p = table1()
    sec = ld.race_section(p)
    assert sec.groove_depth_m == pytest.approx(0.2 * 2 * p.ball_radius_m)
    assert 0.0036 < sec.bending_thickness_m < 0.005          # between the groove bottom and the full ring
    assert sec.bending_thickness_m == pytest.approx(0.00482, abs=2e-5)
    assert p.bore_radius_m < sec.centroid_radius_m < p.bore_radius_m + p.inner_race_thickness_m / 2
    plain = ld.race_section(p.replace(race_bending_thickness_m=0.004))
    assert plain.bending_thickness_m == pytest.approx(0.004)
    assert plain.centroid_radius_m == pytest.approx(p.bore_radius_m + 0.002)


# ------------------------------------------------------------------------------------------------------
# API details
# ------------------------------------------------------------------------------------------------------
def test_zero_force_and_bad_input():
    p = table1()
    for mounting in ld.MOUNTINGS:
        sol = ld.solve_load_distribution(p, 0.0, mounting)
        assert np.all(sol.ball_load_n == 0) and sol.max_contact_pressure_pa == 0.0
    with pytest.raises(ValueError):
        ld.solve_load_distribution(p, -1.0)
    with pytest.raises(ValueError):
        ld.solve_load_distribution(p, float("nan"))
    with pytest.raises(ValueError):
        ld.solve_load_distribution(p, 100.0, "floating")
    with pytest.raises(ValueError):
        ld.contact_pressure_ratio(p, 0.0)
    rigid_default = ld.solve_load_distribution(p.replace(race_mounting="rigid"), 500.0)
    assert rigid_default.mounting == "rigid"


def test_max_contact_pressure_is_hertz_at_the_peak_ball():
    p = table1()
    sol = ld.solve_load_distribution(p, 2000.0)
    inner = ld.hertz_contact(p, "inner")
    assert sol.max_contact_pressure_pa == pytest.approx(float(inner.max_pressure_pa(sol.peak_ball_load_n)))
    assert sol.max_contact_pressure_pa == pytest.approx(2.34e9, rel=0.01)


# ------------------------------------------------------------------------------------------------------
# Load table
# ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name,mounting", [("A", "flexible"), ("C", "flexible"), ("A", "rigid")])
def test_table_interpolation_matches_direct_solves(name, mounting):
    p = table1(name, internal_clearance_m=5e-6) if mounting == "flexible" and name == "C" else table1(name)
    table = ld.load_table(p, mounting)
    grid = table.force_grid_n
    off_grid = np.sqrt(grid[:-1] * grid[1:])[::3]          # geometric midpoints: worst case for interpolation
    for w in list(off_grid) + [2000.0, 4000.0, 1e4]:
        q_tab = table.ball_loads(w)
        q_dir = ld.solve_load_distribution(p, w, mounting).ball_load_n
        assert q_tab.max() == pytest.approx(q_dir.max(), rel=1e-3)
        assert np.max(np.abs(q_tab - q_dir)) < 2e-3 * q_dir.max()
        assert float(np.dot(q_tab, np.cos(table.theta_rad))) == pytest.approx(w, rel=1e-12)
        assert np.all(q_tab >= 0)
        assert np.allclose(table.g(w), q_tab / w, rtol=1e-14)


def test_table_edges():
    p = table1()
    table = ld.load_table(p)
    assert table.mounting == "flexible"
    assert np.all(table.ball_loads(0.0) == 0.0) and np.all(table.g(0.0) == 0.0)
    with pytest.raises(ValueError):
        table.ball_loads(-5.0)
    with pytest.raises(ValueError):
        table.ball_loads(float("inf"))
    for w in (0.01, ld.TABLE_MIN_FORCE_N, ld.TABLE_MAX_FORCE_N, 3e5):   # beyond the grid: solved directly
        q = table.ball_loads(w)
        assert q == pytest.approx(ld.solve_load_distribution(p, w).ball_load_n, rel=1e-6, abs=1e-9 * w)
        assert float(np.dot(q, np.cos(table.theta_rad))) == pytest.approx(w, rel=1e-12)
    q1 = table.ball_loads(2000.0)
    q1[:] = -1.0                                                  # callers own the returned array
    assert np.all(table.ball_loads(2000.0) >= 0)
    assert table.max_contact_pressure_pa(2000.0) == pytest.approx(
        ld.solve_load_distribution(p, 2000.0).max_contact_pressure_pa, rel=1e-3)


def test_table_is_cached_by_load_relevant_fields_only():
    p = table1()
    first = ld.load_table(p)
    assert ld.load_table(p.replace(ball_race_friction=0.3, rotor_race_friction=0.2, ball_mass_kg=0.002)) is first
    assert ld.load_table(p.replace(name="other")) is first
    assert ld.load_table(p.replace(inner_race_thickness_m=0.006)) is not first
    assert ld.load_table(p.replace(internal_clearance_m=1e-6)) is not first
    assert ld.load_table(p, "rigid") is not first
    # the rigid table does not depend on the race section
    assert ld.load_table(p.replace(inner_race_thickness_m=0.006), "rigid") is ld.load_table(p, "rigid")
    assert ld.table_key(p) != ld.table_key(p, "rigid")


def test_disk_cache_round_trip(tmp_path, monkeypatch):
    cache = tmp_path / "disk"
    monkeypatch.setenv(ld.CACHE_ENV_VAR, str(cache))
    assert ld.default_cache_dir() == cache
    p = table1("C")
    built = ld.load_table(p)
    files = list(cache.glob("load_table_*.npz"))
    assert len(files) == 1 and ld.table_key(p)[:24] in files[0].name
    ld.clear_memory_cache()

    def no_build(*args, **kwargs):
        raise AssertionError("the table should have come from disk")

    monkeypatch.setattr(ld.LoadTable, "build", classmethod(no_build))
    loaded = ld.load_table(p)
    assert loaded is not built
    assert loaded.key == built.key and loaded.mounting == built.mounting
    assert np.array_equal(loaded.g_table, built.g_table)
    assert np.array_equal(loaded.force_grid_n, built.force_grid_n)
    for w in (3.0, 2000.0, 12345.0):
        assert np.array_equal(loaded.ball_loads(w), built.ball_loads(w))
    assert loaded.max_contact_pressure_pa(2000.0) == built.max_contact_pressure_pa(2000.0)
    monkeypatch.undo()

    # a corrupt file is rebuilt and rewritten
    monkeypatch.setenv(ld.CACHE_ENV_VAR, str(cache))
    files[0].write_bytes(b"not an npz file")
    ld.clear_memory_cache()
    rebuilt = ld.load_table(p)
    assert np.array_equal(rebuilt.g_table, built.g_table)
    assert ld.LoadTable.load(files[0], expected_key=built.key).key == built.key
    with pytest.raises(ValueError):
        ld.LoadTable.load(files[0], expected_key="0" * 64)


def test_unwritable_cache_directory_is_ignored(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache directory should be")
    monkeypatch.setenv(ld.CACHE_ENV_VAR, str(blocker / "sub"))
    table = ld.load_table(table1())
    assert table.ball_loads(2000.0).sum() > 0
