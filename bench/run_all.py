"""``make bench``: speed of the model (and, when present, node, replay, reference, fleet) into bench/results.json.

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
sys.path.insert(0, str(HERE))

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


def bench_load_table() -> tuple[float, float]:
    """Cold build of bearing A's load table (s) and one interpolated lookup (microseconds)."""
    from bearing_ros.model import load_distribution as ld
    ld.clear_memory_cache()
    t = time.perf_counter()
    table = ld.load_table(preset("A"), use_disk=False)
    build = time.perf_counter() - t
    forces = np.geomspace(2.0, 1.5e5, 1000)
    t = time.perf_counter()
    for force in forces:
        table.ball_loads(force)
    return build, (time.perf_counter() - t) / len(forces) * 1e6


def bench_transient(simulated_s: float = 20.0, step_s: float = 0.001) -> float:
    """Simulated seconds per wall second: touchdowns (4 kN contact 0.5 s, lift-off 0.5 s) stepped at 1 kHz."""
    amap = build_map(preset("A"))
    sim = BearingTransient(amap)
    sim.advance(step_s, 4000.0, 3000.0)                  # the compiled step loaded (or compiled) first, untimed
    sim.reset()
    steps = int(simulated_s / step_s)
    t = time.perf_counter()
    for k in range(steps):
        phase = (k * step_s) % 1.0
        sim.advance(step_s, 4000.0 if phase < 0.5 else 0.0, 3000.0)
    wall = time.perf_counter() - t
    return simulated_s / wall


def bench_spinup(repeats: int = 20) -> float:
    """Simulated seconds per wall second of bearing_ros.model.transient.spinup (A, 4 kN, 0.5 s, 100 samples)."""
    from bearing_ros.model.transient import spinup
    amap = build_map(preset("A"))
    spinup(amap, 4000.0, 3000.0, 0.5, samples=100)     # the compiled look-ups loaded (or compiled) first, untimed
    t = time.perf_counter()
    for _ in range(repeats):
        spinup(amap, 4000.0, 3000.0, 0.5, samples=100)
    return repeats * 0.5 / (time.perf_counter() - t)


def run_model() -> dict:
    ref = reference_ms()
    solve = bench_solve()
    cold, cached, grid = bench_maps()
    factor = bench_transient()
    factor_spinup = bench_spinup()
    table_build, table_lookup = bench_load_table()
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
        "transient_realtime_factor": factor_spinup,
        "transient_realtime_factor_note": "transient.spinup: A at 4 kN for 0.5 s, 100 outputs, closed-form "
                                          "per map cell (equal to stepping the transient, tested)",
        "transient_realtime_factor_1khz_steps": factor,
        "load_table_build_s": table_build,
        "load_table_lookup_us": table_lookup,
        "targets": {"solve_ms_median": "<= 2", "maps_cold_s": "<= 30", "maps_cached_s": "<= 1",
                    "transient_realtime_factor": ">= 1000"},
    }


def run_reference_section() -> dict:
    from reference_bench import run_reference
    return run_reference()["reference"]


def run_node_section() -> dict:
    from node_bench import run as run_node
    return run_node()["node"]


def run_replay_section() -> dict:
    """The replay bench, with the reference workload timed just before and after it (the machine's speed drifts:
    ``offline_realtime_factor`` is absolute, ``reference_ms`` tells at which speed it was measured)."""
    from replay_bench import run as run_replay
    before = reference_ms()
    result = run_replay()["replay"]
    result["reference_ms"] = [before, reference_ms()]
    return result


def run_thermal_section() -> dict:
    from thermal_bench import run as run_thermal
    return run_thermal()["thermal"]


def run_drop_section() -> dict:
    from drop_bench import run as run_drop
    return run_drop()["drop"]


def run_whirl_section() -> dict:
    from whirl_bench import run as run_whirl
    return run_whirl()["whirl"]


def run_fleet_section() -> dict:
    from fleet_bench import run as run_fleet
    return run_fleet()["fleet"]


SECTIONS = {"model": run_model, "node": run_node_section, "replay": run_replay_section,
            "reference": run_reference_section, "thermal": run_thermal_section, "fleet": run_fleet_section,
            "drop": run_drop_section, "whirl": run_whirl_section}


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
