#!/usr/bin/env python3
"""The rotor drop's speed: ``drop.realtime_factor``, simulated seconds per wall second of a 2 s drop with two
bearings, against the reference workload timed in the same run; and why the stepper is compiled.

- ``realtime_factor`` (and ``_min``, ``_max``): :func:`bearing_ros.rotor.simulate_drop` of the example rotor on A
  (drive end) and C (non-drive end) from 3065.7 rad/s, mu 0.3 (a drop into backward whirl: the busiest), 2 s,
  ``--repeats`` runs after one that loads the compiled code; the median and the extremes of the runs;
- ``reference_ms``: the dense 82 x 82 LU solve repeated 1000 times (as the model section), before and after;
  ``realtime_factor_x_reference_ms`` the product, comparable across machines;
- ``scipy_rk45_realtime_factor``: the same equations (the compiled right-hand side, races held still) integrated by
  ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-6, atol 1e-9) over 20 ms of contact after the first touch: the
  per-step overhead of a Python integrator alone, the bench that shows the need for the compiled stepper.

Writes ``{'drop': {...}}`` (``python bench/drop_bench.py`` prints it; ``bench/run_all.py --only drop`` records it).
"""
from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

SYNC_3000 = 3065.7


def _drop(duration_s: float, friction: float = 0.3):
    from bearing_ros.model.parameters import preset
    from bearing_ros.rotor import RotorParameters, simulate_drop
    bearings = [preset('A').replace(rotor_race_friction=friction), preset('C').replace(rotor_race_friction=friction)]
    return simulate_drop(RotorParameters(), bearings, SYNC_3000, duration_s)


def scipy_realtime_factor(contact_s: float = 0.02) -> float:
    """solve_ivp (RK45) over the compiled right-hand side, from the first touch for ``contact_s``: simulated s per
    wall s."""
    import numpy as np
    from scipy.integrate import solve_ivp

    import bearing_ros.rotor.dynamics as D
    from bearing_ros.model.parameters import preset
    from bearing_ros.rotor import DropOptions, DropSimulator, RotorParameters

    bearings = [preset('A').replace(rotor_race_friction=0.3), preset('C').replace(rotor_race_friction=0.3)]
    sim = DropSimulator(RotorParameters().replace(amb_fail_time_s=0.0), bearings, SYNC_3000,
                        DropOptions(held_race_speeds=(0.0, 0.0)))
    sim.load_compiled()
    sim.run_until(0.0123)                               # just before the first touch at 12.37 ms
    cfg = sim.config[0]
    y0 = np.array(D.ROTOR_STATE.get(sim.state, 'y'))
    dy = np.empty(D.NY)

    def rhs(t, y):
        D.rates(cfg, sim.planes, sim.laws, t, y, dy)
        return dy.copy()

    rhs(0.0, y0)                                        # compile/load the entry with these argument types
    t0 = time.perf_counter()
    solution = solve_ivp(rhs, (0.0123, 0.0123 + contact_s), y0, method='RK45', rtol=1e-6, atol=1e-9)
    wall = time.perf_counter() - t0
    if not solution.success:
        raise RuntimeError(solution.message)
    return contact_s / wall


def run(repeats: int = 5, duration_s: float = 2.0) -> dict:
    from run_all import reference_ms

    before = reference_ms()
    _drop(0.01)                                         # loads the maps and the compiled stepper
    factors = []
    for _ in range(repeats):
        result = _drop(duration_s)
        factors.append(result.duration_s / result.wall_time_s)
    summary = result.summary()
    scipy_factor = scipy_realtime_factor()
    after = reference_ms()
    ref = statistics.median([before, after])
    median = statistics.median(factors)
    return {'drop': {
        'realtime_factor': median, 'realtime_factor_min': min(factors), 'realtime_factor_max': max(factors),
        'realtime_factor_runs': factors, 'repeats': repeats, 'simulated_s': duration_s,
        'reference_ms': [before, after], 'realtime_factor_x_reference_ms': median * ref,
        'scipy_rk45_realtime_factor': scipy_factor,
        'step_s': summary['step_s'], 'race_step_s': summary['race_step_s'],
        'energy_relative_residual': summary['energy']['relative_residual'],
        'case': 'example rotor, A (drive end) and C (non-drive end), mu 0.3, from 3065.7 rad/s, 2 s',
        'targets': {'realtime_factor': '>= 10'}}}


if __name__ == '__main__':
    print(json.dumps(run(), indent=2))
