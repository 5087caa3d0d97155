"""Thermal network of the bearing (bearing_ros.model.thermal, issue 12): exact stepping, energy balance, closed
forms, steady state, thermal growth, seizure prediction, compiled == interpreted, the map's heat split, and the
A/C touchdown numbers (docs/validation.md "Temperatures in a touchdown")."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bearing_ros.model import thermal as th
from bearing_ros.model.accel_map import heat_split
from bearing_ros.model.parameters import ParameterError, preset
from bearing_ros.model.solution import QuasiStaticSolution

ROOT = Path(__file__).resolve().parents[1]
AMB = 293.15


def _stored_j(network, temps, t0):
    return float(np.dot(network.capacity_j_k, np.asarray(temps, float) - np.asarray(t0, float)))


def _custom_constants(params, capacity, links, ambient):
    """Constants of a network with the given capacities (5,), links {(i, j): W/K} and ambient conductances (5,)."""
    net = th.ThermalNetwork(params)
    g = np.diag(np.asarray(ambient, float))
    for (i, j), value in links.items():
        g[i, i] += value
        g[j, j] += value
        g[i, j] -= value
        g[j, i] -= value
    net.capacity_j_k = np.asarray(capacity, float)
    net.conductance_w_k = g
    net.ambient_conductance_w_k = np.asarray(ambient, float)
    return net, net.constants()


def test_network_values_of_bearing_a():
    net = th.ThermalNetwork(preset("A"))
    # inner race annulus 35-40 mm x 20 mm of 7840 kg/m^3: 0.1847 kg, its polar inertia within 1.5 % of Table 1's I_I
    inner = net.mass_kg[th.INNER_RACE]
    assert inner == pytest.approx(7840 * math.pi * (0.040 ** 2 - 0.035 ** 2) * 0.020)
    assert inner * (0.040 ** 2 + 0.035 ** 2) / 2 == pytest.approx(2.58e-4, rel=0.015)
    assert net.capacity_j_k[th.BALLS] == pytest.approx(40 * 0.0013 * 461)
    # Schaeffler at 1000 rad/s, 40 balls of 6.8 mm, bore 70 mm
    g = 40 * 590 * 0.0068 ** 2 * math.sqrt(math.log(1000 * 0.0768 / 2000) - math.log(0.0068) + 7)
    assert net.bearing_conductance_w_k == pytest.approx(g, rel=1e-12)
    assert net.links[(th.INNER_RACE, th.BALLS)] == pytest.approx(2 * g)
    c = th.ThermalNetwork(preset("C"))
    assert c.capacity_j_k[th.BALLS] == pytest.approx(30 * 0.0013 * 461 + 0.005 * 380)
    vac = th.ThermalNetwork(preset("A").replace(machine_in_vacuum=True))
    assert vac.ambient_conductance_w_k[th.HOUSING] == pytest.approx(2.0 + 4 * 0.3 * 5.670374419e-8 * 0.03 * AMB ** 3)
    assert net.ambient_conductance_w_k[th.HOUSING] == pytest.approx(vac.ambient_conductance_w_k[th.HOUSING] + 0.3)


def test_thermal_parameters_validated_and_out_of_the_map_key():
    a = preset("A")
    assert a.mechanical_digest() == a.replace(housing_mass_kg=5.0, cold_internal_clearance_m=3e-5).mechanical_digest()
    assert a.digest() != a.replace(housing_mass_kg=5.0).digest()
    assert a.mechanical_digest() != a.replace(ball_ball_friction=0.2).mechanical_digest()
    with pytest.raises(ParameterError, match="rotor_race_heat_partition"):
        a.replace(rotor_race_heat_partition="even")
    with pytest.raises(ParameterError, match="journal_thickness_m"):
        a.replace(journal_thickness_m=0.04)


def test_energy_balance_over_a_touchdown_like_history():
    """Heat in = stored + lost to ambient, to 1e-6 of the input, over 60 s with sub-steps and long catch-up steps."""
    params = preset("A")
    net = th.ThermalNetwork(params)
    k = net.constants()
    temps = th.initial_temperatures(k)
    rng = np.random.default_rng(12)
    heat_in = lost = 0.0
    t = 0.0
    while t < 60.0:
        dt = float(rng.choice([1e-3, 2e-3, 0.05, 1.7]))
        contact = t < 1.0 or 20.0 < t < 20.5
        q = (rng.uniform(0, 8e3), rng.uniform(0, 8e3), rng.uniform(0, 2e4), rng.uniform(0, 2e3)) if contact else (
            0.0, 5.0, 0.0, 5.0)
        lost += th.thermal_step(temps, k, dt, *q)
        heat_in += sum(q) * dt
        t += dt
    stored = _stored_j(net, temps, [AMB] * 5)
    assert lost > 0.01 * heat_in
    assert abs(heat_in - stored - lost) <= 1e-6 * heat_in


def test_step_is_exact_for_any_step_length():
    k = th.thermal_constants(preset("A"))
    one = th.initial_temperatures(k)
    many = th.initial_temperatures(k)
    q = (3e3, 5e3, 1e4, 1e3)
    lost_one = th.thermal_step(one, k, 2.0, *q)
    lost_many = sum(th.thermal_step(many, k, 1e-3, *q) for _ in range(2000))
    assert np.allclose(list(one), list(many), rtol=0, atol=1e-9 * 2000)
    assert lost_many == pytest.approx(lost_one, rel=1e-9)
    assert th.thermal_step(one, k, 0.0, *q) == 0.0


def test_one_node_step_response_closed_form():
    """The journal is one node on ambient: T = T_amb + q/G (1 - exp(-G t / C))."""
    net = th.ThermalNetwork(preset("A"))
    k = net.constants()
    g, c = net.ambient_conductance_w_k[th.JOURNAL], net.capacity_j_k[th.JOURNAL]
    temps = th.initial_temperatures(k)
    q, t = 4000.0, 0.0
    for dt in (1e-3, 0.5, 3.0, 20.0, 100.0):
        th.thermal_step(temps, k, dt, q, 0.0, 0.0, 0.0)
        t += dt
        assert temps[th.JOURNAL] == pytest.approx(AMB + q / g * (1 - math.exp(-g * t / c)), rel=1e-12)


def test_two_node_closed_form():
    """Outer race (C1) linked to the housing (C2) by g12, housing to ambient by g2; heat q into the outer race
    from ambient. theta = theta_inf + sum over the two roots s of C^-1 G of a_s e^-st, written out by hand."""
    c1, c2, g12, g2, q = 112.0, 920.0, 32.5, 2.35, 500.0
    net, k = _custom_constants(preset("A"), [100.0, 80.0, 25.0, c1, c2], {(3, 4): g12}, [10.0, 1.0, 1.0, 0.0, g2])
    # C^-1 G = [[g12/c1, -g12/c1], [-g12/c2, (g12+g2)/c2]]
    a, b, c, d = g12 / c1, -g12 / c1, -g12 / c2, (g12 + g2) / c2
    tr, det = a + d, a * d - b * c
    s1 = 0.5 * (tr - math.sqrt(tr * tr - 4 * det))
    s2 = 0.5 * (tr + math.sqrt(tr * tr - 4 * det))
    inf1, inf2 = q * (1 / g12 + 1 / g2), q / g2                 # series resistances
    # eigenvectors (1, (a - s)/(-b)) of C^-1 G; theta(0) = 0 fixes the amplitudes
    e1, e2 = (a - s1) / -b, (a - s2) / -b
    # A1 + A2 = -inf1; A1 e1 + A2 e2 = -inf2
    amp2 = (-inf2 + inf1 * e1) / (e2 - e1)
    amp1 = -inf1 - amp2
    temps = th.initial_temperatures(k)
    t = 0.0
    for dt in (0.01, 0.3, 2.0, 10.0, 60.0, 600.0):
        th.thermal_step(temps, k, dt, 0.0, 0.0, 0.0, q)
        t += dt
        theta1 = inf1 + amp1 * math.exp(-s1 * t) + amp2 * math.exp(-s2 * t)
        theta2 = inf2 + amp1 * e1 * math.exp(-s1 * t) + amp2 * e2 * math.exp(-s2 * t)
        assert temps[3] - AMB == pytest.approx(theta1, rel=1e-9, abs=1e-10)
        assert temps[4] - AMB == pytest.approx(theta2, rel=1e-9, abs=1e-10)
        assert temps[0] == AMB and temps[1] == AMB and temps[2] == AMB


@pytest.mark.parametrize("letter,vacuum", [("A", False), ("C", True)])
def test_steady_state_against_the_conductance_network(letter, vacuum):
    params = preset(letter).replace(machine_in_vacuum=vacuum)
    net = th.ThermalNetwork(params)
    k = net.constants()
    q = np.array([300.0, 200.0, 150.0, 50.0, 0.0])
    # the network written out again from its links, solved directly
    g = np.diag(net.ambient_conductance_w_k)
    for (i, j), value in net.links.items():
        g[[i, j], [i, j]] += value
        g[i, j] -= value
        g[j, i] -= value
    direct = AMB + np.linalg.solve(g, q)
    assert np.allclose(net.steady_state(q), direct, rtol=1e-12)
    temps = th.initial_temperatures(k)
    th.thermal_step(temps, k, 1e6, *q[:4])
    assert np.allclose(list(temps), direct, rtol=1e-9)


def test_thermal_growth_against_a_hand_calculation():
    params = preset("A")
    k = th.thermal_constants(params)
    temps = th.initial_temperatures(k)
    assert th.internal_clearance_m(temps, k) == pytest.approx(20e-6, rel=1e-12)
    assert th.rotor_clearance_m(temps, k) == pytest.approx(0.75e-3, rel=1e-12)
    d_journal, d_inner, d_balls, d_outer = 60.0, 50.0, 80.0, 10.0
    for i, d in enumerate((d_journal, d_inner, d_balls, d_outer, 3.0)):
        temps[i] = AMB + d
    # D_o = 93.6 mm, D_i = 80 mm, D_w = 6.8 mm:
    # 20 um + 11.5e-6 (93.6e-3 * 10 - 80e-3 * 50 - 2 * 6.8e-3 * 80) = 20 - 47.748 um
    assert th.internal_clearance_m(temps, k) == pytest.approx(20e-6 - 47.748e-6, rel=1e-9)
    # rotor-race: 0.75 mm + 11.5e-6 (35 mm * 50 - 34.25 mm * 60) = 0.75 mm - 3.5075 um
    assert th.rotor_clearance_m(temps, k) == pytest.approx(0.75e-3 - 3.5075e-6, rel=1e-9)


def test_seizure_risk_raised_before_the_clearance_reaches_zero():
    """Constant heat into the inner race and balls: the time to zero clearance is finite well before, decreases, and
    adds up with the time already passed to the step at which the clearance reaches zero."""
    k = th.thermal_constants(preset("C"))
    temps = th.initial_temperatures(k)
    q = (500.0, 1500.0, 300.0, 100.0)
    dt = 1e-3
    predictions = []
    t = 0.0
    while th.internal_clearance_m(temps, k) > 0.0:
        predictions.append((t, th.time_to_zero_clearance_s(temps, k, *q, 10.0)))
        th.thermal_step(temps, k, dt, *q)
        t += dt
        assert t < 10.0
    t_zero = t
    assert t_zero > 0.05
    ts, ttz = np.array(predictions).T
    assert np.all(np.isfinite(ttz))
    assert np.all(np.diff(ttz) < 0)
    assert np.all(np.abs(ts + ttz - t_zero) <= dt + 1e-9)
    assert th.time_to_zero_clearance_s(temps, k, *q, 10.0) == 0.0
    # no heat: never; a short horizon: not within it
    cold = th.initial_temperatures(k)
    assert th.time_to_zero_clearance_s(cold, k, 0.0, 0.0, 0.0, 0.0, 100.0) == math.inf
    assert th.time_to_zero_clearance_s(cold, k, *q, 0.5 * t_zero) == math.inf


def test_journal_heat_fraction():
    k = th.thermal_constants(preset("A"))
    # equal surface speeds (race at sync): half each; race at rest: nearly all into the journal
    assert th.journal_heat_fraction(k, 3000.0, 3000.0, 4000.0, 0.0) == pytest.approx(0.5)
    assert th.journal_heat_fraction(k, 0.0, 3000.0, 4000.0, 0.0) > 0.98
    # high Peclet: the sqrt(V) rule, sqrt(105) / (sqrt(105) + sqrt(63)) at the A stall-like 1800 of 3000 rad/s
    assert th.journal_heat_fraction(k, 1800.0, 3000.0, 4000.0, 0.0) == pytest.approx(
        math.sqrt(3000) / (math.sqrt(3000) + math.sqrt(1800)), abs=2e-3)
    fixed = th.thermal_constants(preset("A").replace(rotor_race_heat_partition="fixed", journal_heat_fraction=0.3))
    assert th.journal_heat_fraction(fixed, 0.0, 3000.0, 4000.0, 0.0) == 0.3
    q = th.heat_inputs(1000.0, 500.0, 0.1, 0.7, 0.4)
    assert q == pytest.approx((200.0, 400.0, 700.0, 200.0)) and sum(q) == pytest.approx(1500.0)


_COMPARE_SCRIPT = r"""
import json, math, sys
from bearing_ros.model import jit, thermal as th
from bearing_ros.model.parameters import preset
out = {"compiled": jit.COMPILED}
for letter in "AC":
    k = th.thermal_constants(preset(letter))
    temps = th.initial_temperatures(k)
    rows = []
    for n in range(400):
        dt = 1e-3 if n % 50 else 0.37
        q = (1e3 * (n % 7), 2e3 * (n % 5), 3e3 * (n % 3), 50.0 * n) if n < 300 else (0.0, 0.0, 0.0, 0.0)
        lost = th.thermal_step(temps, k, dt, *q)
        rows.append([repr(float(v)) for v in list(temps)] + [repr(float(lost)),
                    repr(float(th.internal_clearance_m(temps, k))), repr(float(th.rotor_clearance_m(temps, k))),
                    repr(float(th.time_to_zero_clearance_s(temps, k, *q, 5.0))),
                    repr(float(th.journal_heat_fraction(k, 7.0 * n, 3000.0, 40.0 * n, 0.1 * n - 20)))])
    out[letter] = rows
print(json.dumps(out))
"""


def _run_compare(jit_flag):
    env = dict(os.environ, BEARING_ROS_JIT=jit_flag, PYTHONPATH=str(ROOT))
    env.pop("NUMBA_DISABLE_JIT", None)
    done = subprocess.run([sys.executable, "-c", _COMPARE_SCRIPT], env=env, capture_output=True, text=True,
                          timeout=600, check=True)
    return json.loads(done.stdout)


def test_compiled_and_interpreted_give_equal_numbers():
    pytest.importorskip("numba")
    compiled = _run_compare("1")
    interpreted = _run_compare("0")
    assert compiled.pop("compiled") is True and interpreted.pop("compiled") is False
    assert compiled == interpreted


def test_heat_split_formula():
    sol = QuasiStaticSolution(1000.0, 2000.0, True, "converged", heat_inner_w=400.0, heat_outer_w=200.0,
                              heat_element_w=300.0, heat_transition_w=100.0)
    inner, balls = heat_split(sol)
    assert inner == pytest.approx(0.2) and balls == pytest.approx(0.3 + 0.3 + 0.1)
    assert all(math.isnan(v) for v in heat_split(QuasiStaticSolution(1.0, 1.0, True, "", heat_inner_w=0.0,
                                                                     heat_outer_w=0.0, heat_element_w=0.0,
                                                                     heat_transition_w=0.0)))


@pytest.mark.parametrize("letter", "AC")
def test_map_heat_fractions(bearing_maps, letter):
    amap = bearing_maps[letter]
    valid = amap.valid
    fi, fb = amap.heat_inner_fraction, amap.heat_balls_fraction
    assert np.all(np.isfinite(fi[valid])) and np.all(np.isfinite(fb[valid]))
    assert np.all(np.isnan(fi[~valid])) and np.all(np.isnan(fb[~valid]))
    for inner, balls in ((fi[valid], fb[valid]), (amap.heat_inner_fraction_filled, amap.heat_balls_fraction_filled)):
        outer = 1.0 - inner - balls
        assert np.all((inner >= 0) & (inner <= 1) & (balls >= 0) & (balls <= 1) & (outer >= -1e-12) & (outer <= 1))
    assert np.array_equal(amap.heat_inner_fraction_filled[valid], fi[valid])
    i, b, o = amap.heat_fractions(1500.0, 4000.0)
    assert i + b + o == pytest.approx(1.0) and min(i, b, o) >= -1e-12


def touchdown(amap, force_n=4000.0, sync_rad_s=3000.0, contact_s=1.0, after_s=2.0):
    """The product's own path: the monitor loop (as bearing_node and the offline replay run it) fed 1 kHz samples,
    ``force_n`` held for ``contact_s`` then lifted off, the rotor at the speed that makes ``sync_rad_s``. Returns
    (rows: time s, race speed, 5 temperatures, internal clearance, time to zero clearance, the heat inputs of the
    last sub-step to journal, inner race, balls, outer race (W) and the heat rates inside / at the contact (W);
    the heat the race model made, J; the heat lost to ambient, J; the network)."""
    from bearing_ros.monitor import Monitor, NodeSettings
    params = amap.params
    monitor = Monitor(amap, NodeSettings().replace(rotor_radius=params.rotor_radius_m))
    monitor.restart_clock(0, 0)
    rotor = sync_rad_s * params.bore_radius_m / params.rotor_radius_m
    rows = []
    n_contact = int(round(contact_s * 1000))
    for n in range(1, n_contact + int(round(after_s * 1000)) + 1):
        t = n * 1_000_000
        monitor.on_force(t, force_n if n <= n_contact else 0.0, 0.0, 0)
        monitor.on_speed(t + 1000, rotor)
        get = monitor.get
        rows.append([t * 1e-9, monitor.model_value('race_speed_rad_s'), *get('temperature_k'),
                     get('internal_clearance_m'), get('time_to_zero_clearance_s'), get('heat_journal_w'),
                     get('heat_inner_w'), get('heat_balls_w'), get('heat_outer_w'), monitor.model_value('heat_rate_w'),
                     monitor.model_value('contact_heat_rate_w')])
    made = monitor.model_value('heat_energy_j') + monitor.model_value('contact_heat_energy_j')
    return np.array(rows), made, monitor.get('heat_to_ambient_j'), th.ThermalNetwork(params)


def _held_inputs_solution(net, temps0, q, seconds):
    """The closed form of C dT/dt = -G (T - T_amb) + q with q held: T = T_ss + expm(-C^-1 G t) (T0 - T_ss), T_ss the
    steady state (scipy's matrix exponential of the network's own matrices, not the product's modal stepping)."""
    from scipy.linalg import expm
    q5 = np.append(np.asarray(q, float), 0.0)
    steady = net.steady_state(q5)
    a = net.conductance_w_k / net.capacity_j_k[:, None]
    return steady + expm(-a * seconds) @ (np.asarray(temps0, float) - steady)


def test_touchdown_temperatures_of_a_and_c(bearing_maps):
    """A and C at 4 kN for 1 s through the monitor loop, then 2 s off. Every joule the race model made is stored in
    the network or lost to ambient (1e-6); once the race runs steady (A stalled, C synchronised and locked) the heat
    inside splits as the map's fractions at the race's speed say (balls, outer race: 1e-6), and the temperatures at
    1 s are the closed-form solution of the network with those inputs held from 0.5 s (0.5 % of each rise): A's
    inner race rises tens of K (the closed form gives the value), C's far less. After lift-off the hot bodies (balls,
    journal) and the stored heat fall (docs/validation.md)."""
    results = {}
    for letter in "AC":
        amap = bearing_maps[letter]
        rows, made, lost, net = touchdown(amap)
        temps = rows[:, 2:7]
        stored = np.asarray(temps - AMB) @ net.capacity_j_k
        assert made > 100.0 and abs(made - stored[-1] - lost) <= 1e-6 * made
        half, at_1s = 499, 999
        speeds = rows[half:at_1s + 1, 1]
        assert np.ptp(speeds) < 1e-3 * speeds.mean()                      # steady: stalled or locked
        q = rows[half + 1:at_1s + 1, 9:13]
        assert np.all(np.ptp(q, axis=0) <= 1e-3 * np.abs(q).sum(axis=1).max())   # inputs held, as the closed form
        internal = rows[at_1s, 13]
        speed = rows[at_1s, 1]
        locked = speed >= 3000.0 * (1 - 1e-9)
        fractions = amap.locked_point(speed, 4000.0)[2] if locked else amap.heat_fractions(speed, 4000.0)
        if internal > 1.0:
            assert rows[at_1s, 11] == pytest.approx(fractions[1] * internal, rel=1e-6)          # balls
            assert rows[at_1s, 12] == pytest.approx(fractions[2] * internal, rel=1e-6, abs=1e-9)   # outer race
        assert rows[at_1s, 9:13].sum() == pytest.approx(internal + rows[at_1s, 14], rel=1e-9)
        expected = _held_inputs_solution(net, temps[half], q.mean(axis=0), rows[at_1s, 0] - rows[half, 0])
        rise = temps[at_1s] - temps[half]
        assert np.all(np.abs(temps[at_1s] - expected) <= 5e-3 * np.abs(rise) + 1e-6), (temps[at_1s], expected)
        results[letter] = (rows, temps, stored)
    rows_a, temps_a, stored_a = results["A"]
    rows_c, temps_c, stored_c = results["C"]
    at_1s = 999
    rise_a = temps_a[at_1s, th.INNER_RACE] - AMB
    rise_c = temps_c[at_1s, th.INNER_RACE] - AMB
    assert rise_a > 3.0 * rise_c > 0.0
    for temps, stored in ((temps_a, stored_a), (temps_c, stored_c)):
        after = slice(at_1s + 1, None)
        assert np.all(np.diff(stored[after]) < 0)                            # heat leaves (only idle drag comes in)
        hottest = int(np.argmax(temps[at_1s]))
        assert hottest in (th.JOURNAL, th.BALLS)
        assert np.all(np.diff(temps[after, hottest]) < 0)
        assert np.all(np.diff(temps[after, th.JOURNAL]) < 0)
    # A: clearance gone within the touchdown, predicted before it went
    clearance, ttz = rows_a[:, 7], rows_a[:, 8]
    zero = int(np.flatnonzero(clearance <= 0)[0])
    assert rows_a[zero, 0] < 0.5
    assert np.all(np.isfinite(ttz[10:zero]))             # from the first prediction (every 10 ms) on
    # once the race has stalled (heat nearly constant) the predicted time of zero clearance is the actual one
    late = slice(int(np.flatnonzero(rows_a[:, 0] >= 0.1)[0]), zero)
    assert np.all(np.abs(rows_a[late, 0] + ttz[late] - rows_a[zero, 0]) < 0.02)    # predicted every 10 ms
    # C keeps a clearance
    assert np.all(rows_c[:, 7] > 0)
