"""Orbit study (bearing A): direct vs quasi-static race acceleration over several whole orbits, with an enlarged
race inertia: a validation study of the quasi-static model (bearing A; B and C as reference points).

The direct measurement of :func:`bearing_ros.validation.direct_acceleration` averages a few ball passes of a
spin-up shorter than one orbit (40 passes per orbit in A/B); the unloaded balls' spins drift from orbit to orbit,
so for bearing A the result depends on the start. Both models take the race inertia I_I as a parameter, so here
I_I is multiplied by ``k`` in both: the race then gains little speed per orbit (about ``dOmega/Omega`` per orbit =
Omega_dot 2 pi / (kappa Omega^2)), the direct model can settle into its steady pattern at the operating point and
the quasi-static steady-pattern assumption (eq. 7) holds better too. The load table does not depend on I_I.

Per point: the direct model starts from a quasi-static state (rigid or clearance closure) a little below the
operating speed, settles for ``--settle`` orbits and is then averaged over ``--orbits`` whole orbits (N passes each);
the per-orbit accelerations give the spread. The quasi-static Omega_dot (rigid and clearance closures) is the
mean over the same speed window (:func:`quasi_static_window_acceleration`). Balls sliding: a loaded race contact
slipping by more than GROSS_SLIP_RATIO of its rolling speed (the quasi-static test), counted at every pass event of
the last orbit.

Usage (one heavy process; nice it):  nice -n 19 .venv/bin/python bench/orbit_study_bearing_a.py A 700 --k 30 [--json]

The study's runs so far are kept one JSON line per point (``--json`` output) in bench/orbit_study_bearing_a.jsonl:

    nice -n 19 .venv/bin/python bench/orbit_study_bearing_a.py A 700 --k 30 --json >> bench/orbit_study_bearing_a.jsonl
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from bearing_ros.model.continuation import branch_solution
from bearing_ros.model.direct import DirectModel
from bearing_ros.model.load_distribution import load_table
from bearing_ros.model.parameters import preset
from bearing_ros.model.quasi_static import GROSS_SLIP_RATIO, QuasiStaticSolver, SolverOptions
from bearing_ros.validation import quasi_static_window_acceleration


def _window_qs(params, closure, speeds, force, guess):
    return quasi_static_window_acceleration(params, speeds, force, guess=guess,
                                            solver_options=SolverOptions(ring_closure=closure))


def sliding_count(model, y):
    """Balls with a loaded race contact slipping by more than GROSS_SLIP_RATIO (the quasi-static test)."""
    q = model.evaluate(y)
    p = model.params
    rolling = np.maximum(np.abs(q["rolling"]), p.minimum_rolling_speed_m_s)
    ratio = np.abs(q["slip"]) / rolling
    sliding = ((ratio[0] > GROSS_SLIP_RATIO) & (q["P_I"] > 0)) | ((ratio[1] > GROSS_SLIP_RATIO) & (q["P_O"] > 0))
    return int(np.count_nonzero(sliding))


def solve_scaled(base, table, closure, speed, force, k, steps=24):
    """Quasi-static solution at race inertia k I_I: solved at k = 1, then continued in k (geometric steps), since
    fresh starts of the clearance closure fail at large k. Unconverged if the continuation breaks off."""
    sol = branch_solution(QuasiStaticSolver(base, load_table=table, ring_closure=closure), speed, force)
    for kk in np.geomspace(1.0, k, steps)[1:] if k != 1.0 else ():
        if not sol.converged:
            break
        p = base.replace(inner_race_inertia_kg_m2=kk * base.inner_race_inertia_kg_m2)
        sol = QuasiStaticSolver(p, load_table=table, ring_closure=closure).solve(speed, force, guess=sol)
    return sol


def measure(name, speed, force, k=30.0, start_closure="clearance", settle_orbits=1.5, orbits=3,
            start_offset=None, overrides=None):
    base = preset(name).replace(**(overrides or {}))
    params = base.replace(inner_race_inertia_kg_m2=k * base.inner_race_inertia_kg_m2)
    table = load_table(base)
    solvers = {c: QuasiStaticSolver(params, load_table=table, ring_closure=c) for c in ("rigid", "clearance")}
    point = {c: solve_scaled(base, table, c, speed, force, k) for c in solvers}
    model = DirectModel(params, force, load_table=table)
    n = model.n
    # start below the operating point so that the window of ``orbits`` orbits is centred on it
    est = point[start_closure].race_acceleration_rad_s2 if point[start_closure].converged else 0.0
    if start_offset is None:
        orbit_time = 2 * math.pi / (model.kappa * speed)
        start_offset = est * orbit_time * (settle_orbits + 0.5 * orbits)
    omega0 = speed - start_offset
    s0 = solvers[start_closure]
    sol0 = s0.solve(omega0, force, guess=point[start_closure]) if point[start_closure].converged else None
    if sol0 is None or not sol0.converged:
        sol0 = branch_solution(s0, omega0, force)
    y0 = model.state_from_quasi_static(sol0) if sol0.converged else model.rolling_state(omega0)
    total = int(round((settle_orbits + orbits) * n)) + 1
    clock = time.perf_counter()
    run = model.run_passes(y0, lambda r: len(r.pass_times_s) > total, chunk_passes=10,
                           max_passes=total + 20, speed_scale=max(speed, 100.0))
    wall = time.perf_counter() - clock
    t = run.pass_times_s
    om = run.pass_states[model.i_omega]
    first = len(t) - 1 - orbits * n
    edges = [first + i * n for i in range(orbits + 1)]
    per_orbit = [(om[b] - om[a]) / (t[b] - t[a]) for a, b in zip(edges[:-1], edges[1:])]
    mean = (om[edges[-1]] - om[edges[0]]) / (t[edges[-1]] - t[edges[0]])
    settle = [(om[b] - om[a]) / (t[b] - t[a]) for a, b in zip(range(0, first - n + 1, n), range(n, first + 1, n))]
    window = (float(om[edges[0]]), float(om[edges[-1]]))
    qs_window = {c: _window_qs(params, c, window, force, point[c]) if point[c].converged else None
                 for c in solvers}
    slide = [sliding_count(model, run.pass_states[:, i]) for i in range(edges[-2], edges[-1] + 1)]
    orbit_speed = []
    y = run.pass_states[:, edges[-1]]
    orbit_speed = y[1:3 * n:3] / (model.kappa * y[model.i_omega])
    doc = dict(
        bearing=name, overrides=dict(overrides or {}), speed=speed, force=force, k=k,
        start=f"{start_closure} QS at {omega0:.1f} rad/s",
        passes=int(len(t)), wall_seconds=round(wall, 1), success=run.success, window_speeds=window,
        direct_acceleration=float(mean), direct_per_orbit=[float(v) for v in per_orbit],
        direct_settling_orbits=[float(v) for v in settle],
        direct_orbit_spread=float(max(per_orbit) - min(per_orbit)),
        direct_sliding_last_orbit=(int(min(slide)), float(np.mean(slide)), int(max(slide))),
        direct_orbit_speed_ratio_range=(float(orbit_speed.min()), float(orbit_speed.max())),
        energy_residual_j=float(run.energy_residual_j()),
    )
    for c in solvers:
        sol = point[c]
        doc[f"qs_{c}_point"] = float(sol.race_acceleration_rad_s2) if sol.converged else None
        doc[f"qs_{c}_window"] = qs_window[c]
        doc[f"qs_{c}_sliding"] = sol.balls_sliding if sol.converged else None
        ref = qs_window[c]
        doc[f"rel_{c}"] = float(mean / ref - 1.0) if ref else None
    return doc


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bearing")
    ap.add_argument("speed", type=float)
    ap.add_argument("--force", type=float, default=2000.0)
    ap.add_argument("--k", type=float, default=30.0)
    ap.add_argument("--start", default="clearance", choices=("rigid", "clearance"))
    ap.add_argument("--settle", type=float, default=1.5)
    ap.add_argument("--orbits", type=int, default=3)
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a bearing parameter changed in both models (e.g. ball_race_friction=0.3)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    overrides = {f: float(v) for f, v in (item.split("=", 1) for item in a.set)}
    doc = measure(a.bearing, a.speed, a.force, a.k, a.start, a.settle, a.orbits, overrides=overrides)
    if a.json:
        print(json.dumps(doc))
    else:
        for key, value in doc.items():
            print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
