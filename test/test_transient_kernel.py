"""The numba kernel (bearing_ros/model/transient_kernel.py) against BearingTransient.advance and
ModelRunner.advance_to: the same floating-point path, so every state value must be equal (``==``), not close."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is not installed: the compiled transient kernel (issue 4) is optional")

from bearing_ros.model import transient_kernel as tk          # noqa: E402
from bearing_ros.model.transient import BearingTransient      # noqa: E402
from bearing_ros.nodes.monitor import ModelRunner             # noqa: E402


def _random_inputs(rng, steps, omega_hint=3000.0):
    """(dt, W, sync) rows: held segments of random length with jumps; W 0-20 kN incl. 0, the table ends and above;
    sync 0-4500 rad/s (past the map's top speed) incl. 0; dt log-uniform 1e-5..0.1 s."""
    rows = []
    while len(rows) < steps:
        u = rng.random()
        if u < 0.25:
            force = 0.0
        elif u < 0.3:
            force = float(rng.choice([100.0, 20000.0, 25000.0, 50.0, 1e-3]))
        else:
            force = float(rng.uniform(0.0, 20000.0))
        v = rng.random()
        if v < 0.05:
            sync = 0.0
        elif v < 0.15:
            sync = float(rng.uniform(4000.0, 4500.0))
        else:
            sync = float(rng.uniform(0.0, omega_hint))
        held_dt = rng.random() < 0.5
        dt0 = float(10.0 ** rng.uniform(-5.0, -1.0))
        for _ in range(int(rng.integers(1, 40))):
            dt = dt0 if held_dt else float(10.0 ** rng.uniform(-5.0, -1.0))
            rows.append((dt, force, sync))
    return rows[:steps]


def _compare(py_state, arr, where):
    ref = tk.state_to_array(py_state)
    if not np.array_equal(ref, arr):
        bad = [(tk.STATE_FIELDS[j], ref[j], arr[j]) for j in range(tk.N_STATE) if not ref[j] == arr[j]]
        pytest.fail(f"{where}: kernel differs from BearingTransient.advance: {bad}")


@pytest.mark.parametrize("name", ["A", "C"])
@pytest.mark.parametrize("seed", range(6))
def test_kernel_advance_equals_python_bit_for_bit(model_maps, name, seed):
    amap = model_maps[name]
    rng = np.random.default_rng(1000 * seed + ord(name))
    omega0 = float(rng.choice([0.0, rng.uniform(0.0, 4200.0)]))
    sim = BearingTransient(amap, omega0)
    tables, params = tk.kernel_tables(amap), tk.kernel_params(sim)
    state = tk.state_to_array(sim.state)
    seen = {"locked": 0, "coast": 0, "braked": 0, "stalled": 0, "top": 0}
    for step, (dt, force, sync) in enumerate(_random_inputs(rng, 3000)):
        before = sim.state.race_speed_rad_s
        py = sim.advance(dt, force, sync)
        tk.advance(state, tables, params, dt, force, sync)
        _compare(py, state, f"{name} seed {seed} step {step} (dt={dt!r}, W={force!r}, sync={sync!r})")
        seen["locked"] += py.locked
        seen["coast"] += force == 0.0 and before > 0.0
        seen["braked"] += force > 0.0 and before > sync
        seen["stalled"] += py.stalled
        seen["top"] += before >= 4000.0 and force > 0.0
    # the branches the sequences are meant to exercise were taken
    assert seen["locked"] and seen["coast"] and seen["braked"], seen


@pytest.mark.parametrize("name", ["A", "C"])
def test_kernel_locked_then_rotor_speed_changes(model_maps, name):
    """Spin up to lock, ride small and large sync changes while locked (the locked branch: follow, or unlock),
    brake from above sync, then coast down to rest."""
    amap = model_maps[name]
    sim = BearingTransient(amap)
    tables, params = tk.kernel_tables(amap), tk.kernel_params(sim)
    state = tk.state_to_array(sim.state)
    w = 15000.0 if name == "A" else 4000.0        # A stalls below sync at 4 and 8 kN
    seq = ([(0.005, w, 3000.0)] * 100 + [(2e-4, w, 3000.0 + 0.5 * j) for j in range(200)]
           + [(2e-4, w, 3100.0 - 3.0 * j) for j in range(200)] + [(1e-3, 8000.0, 1500.0)] * 50
           + [(1e-3, 8000.0, 3900.0)] * 5 + [(0.1, 0.0, 3000.0)] * 300 + [(1e-5, 20000.0, 10.0)] * 20)
    locked = 0
    for step, (dt, force, sync) in enumerate(seq):
        py = sim.advance(dt, force, sync)
        tk.advance(state, tables, params, dt, force, sync)
        _compare(py, state, f"{name} step {step}")
        locked += py.locked
    assert locked > 100 and sim.state.race_speed_rad_s > 0.0


@pytest.mark.parametrize("name", ["A", "C"])
def test_kernel_runner_equals_model_runner(model_maps, name):
    """advance_n / runner_advance against ModelRunner.advance_to (5 kHz sub-steps, race and cage angles, and the
    catch-up step when more than max_steps are due) on a 1 kHz touchdown-like input stream."""
    amap = model_maps[name]
    rng = np.random.default_rng(7 + ord(name))
    sim = BearingTransient(amap)
    runner = ModelRunner(sim, 5000.0)
    runner.anchor(0)
    tables, params = tk.kernel_tables(amap), tk.kernel_params(sim)
    state = tk.state_to_array(sim.state)
    angles = np.zeros(2)
    t_ns = 0
    done_ns = 0
    for j in range(3000):
        t_ns += int(rng.choice([1_000_000, 999_990, 1_000_010, 20_000, 250_000_000 if j % 500 == 499 else 1_000_000]))
        force = 0.0 if (j // 300) % 3 == 2 else float(abs(rng.normal(6000.0, 4000.0)))
        sync = float(2500.0 + 500.0 * math.sin(j / 200.0))
        n = (t_ns - done_ns) // runner.step_ns
        taken = runner.advance_to(t_ns, force, sync, max_steps=1000)
        if n > 0:
            k_taken, _ = tk.runner_advance(state, tables, params, angles, n, 1000, runner.step_s, force, sync)
            done_ns += n * runner.step_ns
            assert k_taken == taken
        _compare(runner.state, state, f"{name} input {j}")
        assert angles[0] == runner.race_angle and angles[1] == runner.cage_angle
    assert runner.catchups > 0


def test_kernel_advance_n_angle_equals_runner_loop(model_maps):
    amap = model_maps["A"]
    sim = BearingTransient(amap)
    tables, params = tk.kernel_tables(amap), tk.kernel_params(sim)
    state = tk.state_to_array(sim.state)
    h = 2e-4
    omega, angle = sim.state.race_speed_rad_s, 0.0
    for _ in range(5000):
        st = sim.advance(h, 5000.0, 3000.0)
        angle += 0.5 * (omega + st.race_speed_rad_s) * h
        omega = st.race_speed_rad_s
    k_angle = tk.advance_n(state, tables, params, 5000, h, 5000.0, 3000.0)
    _compare(sim.state, state, "advance_n")
    assert k_angle == angle


def test_state_round_trip(model_maps):
    sim = BearingTransient(model_maps["C"])
    sim.advance(0.01, 4000.0, 3000.0)
    back = tk.array_to_state(tk.state_to_array(sim.state))
    assert dataclasses.asdict(back) == dataclasses.asdict(sim.state)
