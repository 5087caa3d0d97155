"""``make bench``: speed of the model (and, when present, node, replay, reference) into bench/results.json.

Every timing is reported raw and as a ratio to a reference workload timed in the same run on the same machine
(``reference_ms``: a dense 82 x 82 LU solve repeated 1000 times, the size of one Newton step for 40 balls), so
results from different machines or loads can be compared. Nothing here is typed in by hand; each run rewrites
the sections it measures and keeps the others.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from bearing_ros.model.accel_map import build_map  # noqa: E402
from bearing_ros.model.parameters import preset  # noqa: E402
from bearing_ros.model.quasi_static import QuasiStaticSolver  # noqa: E402
from bearing_ros.model.transient import BearingTransient  # noqa: E402

RESULTS = HERE / "results.json"


def reference_ms() -> float:
    """Median wall time of 1000 dense 82 x 82 solves, ms: the yardstick for the ratios."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((82, 82)) + 82 * np.eye(82)
    b = rng.standard_normal(82)
    samples = []
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(1000):
            np.linalg.solve(a, b)
        samples.append((time.perf_counter() - t) * 1e3)
    return statistics.median(samples)


def bench_solve(repeats: int = 200) -> float:
    """Median ms of one warm-started quasi-static solve, N = 40 (bearing A, 2000 N, speeds 400-600 rad/s)."""
    solver = QuasiStaticSolver(preset("A"))
    previous = solver.solve(400.0, 2000.0)
    times = []
    for k in range(repeats):
        speed = 400.0 + 200.0 * ((k % 100) / 100.0)
        t = time.perf_counter()
        solution = solver.solve(speed, 2000.0, guess=previous, fresh_starts=False)
        times.append((time.perf_counter() - t) * 1e3)
        if solution.converged:
            previous = solution
        else:
            previous = solver.solve(speed, 2000.0)
    return statistics.median(times)


def bench_maps() -> tuple[float, float, dict]:
    """Seconds to build the maps of A-D cold (empty cache) and then from the cache."""
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        maps = {name: build_map(preset(name), directory=Path(tmp)) for name in "ABCD"}
        cold = time.perf_counter() - t
        t = time.perf_counter()
        for name in "ABCD":
            build_map(preset(name), directory=Path(tmp))
        cached = time.perf_counter() - t
    grid = {"speeds": len(maps["A"].speeds), "forces": len(maps["A"].forces)}
    return cold, cached, grid


def bench_transient(simulated_s: float = 20.0, step_s: float = 0.001) -> float:
    """Simulated seconds per wall second: touchdowns (4 kN contact 0.5 s, lift-off 0.5 s) stepped at 1 kHz."""
    amap = build_map(preset("A"))
    sim = BearingTransient(amap)
    steps = int(simulated_s / step_s)
    t = time.perf_counter()
    for k in range(steps):
        phase = (k * step_s) % 1.0
        sim.advance(step_s, 4000.0 if phase < 0.5 else 0.0, 3000.0)
    wall = time.perf_counter() - t
    return simulated_s / wall


def run_model() -> dict:
    ref = reference_ms()
    solve = bench_solve()
    cold, cached, grid = bench_maps()
    factor = bench_transient()
    ref_after = reference_ms()
    reference = statistics.median([ref, ref_after])
    return {
        "reference_ms": reference,
        "solve_ms_median": solve,
        "solve_ratio_to_reference": solve / reference,
        "maps_cold_s": cold,
        "maps_cold_ratio_to_reference": cold * 1e3 / reference,
        "maps_cached_s": cached,
        "map_grid": grid,
        "transient_realtime_factor": factor,
        "transient_step_s": 0.001,
        "targets": {"solve_ms_median": "<= 2", "maps_cold_s": "<= 30", "maps_cached_s": "<= 1",
                    "transient_realtime_factor": ">= 1000"},
    }


SECTIONS = {"model": run_model}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections to run")
    args = parser.parse_args(argv)
    results = json.loads(RESULTS.read_text()) if RESULTS.is_file() else {}
    for name in args.only.split(","):
        print(f"bench: {name} ...", flush=True)
        results[name] = SECTIONS[name]()
        results[name]["measured_at"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        results[name]["cpu_count"] = os.cpu_count()
        print(json.dumps({name: results[name]}, indent=2), flush=True)
    RESULTS.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
