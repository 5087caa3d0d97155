"""The quasi-static model against its direct-integration reference on one spin-up, both timed in the same run.

``run_reference()`` returns ``{'reference': {...}}`` for bench/results.json: ``direct_speedup`` (direct wall time over
quasi-static wall time; the quasi-static side is the acceleration map, loaded from its disk cache, plus
:func:`bearing_ros.model.transient.spinup`), ``max_relative_difference`` (max_t |Omega_qs - Omega_direct| /
max_t Omega_direct), the two wall times, and the details of :func:`bearing_ros.validation.compare_spinup` (timed by
:func:`bearing_ros.cli.bearing_model.timed_compare_spinup`).
Targets: quasi-static >= 1000 x faster, Omega(t) within 5 %. The direct spin-up of bearing B at 4000 N to
3000 rad/s over 0.2 s integrates about 1200 ball passes and takes about 2 minutes on one core. Then bearing A's
stall at 4000 N (``stall_a``, :func:`stall_a`): the speed the direct model settles at against the quasi-static stall,
``stall_a_relative_difference`` (target within 3 %).

    python bench/reference_bench.py [--bearing B] [--force 4000] [--sync-speed 3000] [--duration 0.2]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:
    sys.path.insert(0, str(HERE.parent))

from bearing_ros.cli.bearing_model import timed_compare_spinup  # noqa: E402
from bearing_ros.model.parameters import preset  # noqa: E402


def run_reference(bearing: str = "B", force_n: float = 4000.0, sync_speed_rad_s: float = 3000.0,
                  duration_s: float = 0.2) -> dict:
    """One spin-up from rest with both models, timed in this run; ``{'reference': {...}}``."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.transient import spinup
    t = time.perf_counter()
    amap = build_map(preset(bearing))   # a map is built once per design: the timed spin-up loads it from the cache
    map_prepare_s = time.perf_counter() - t
    spinup(amap, force_n, sync_speed_rad_s, duration_s, samples=10)   # untimed: loads the compiled look-ups
    doc = timed_compare_spinup(preset(bearing), force_n, sync_speed_rad_s, duration_s)
    keep = ("max_relative_difference_at", "max_per_sample_relative_difference", "quasi_static_time_to_sync",
            "direct_time_to_sync", "quasi_static_final_speed", "direct_final_speed",
            "quasi_static_energy_dissipated", "direct_energy_dissipated", "quasi_static_map_seconds",
            "quasi_static_spinup_seconds", "direct_passes", "direct_rhs_calls", "energy_residual")
    result = {
        "direct_speedup": doc["speedup"],
        "max_relative_difference": doc["max_relative_difference"],
        "quasi_static_seconds": doc["quasi_static_seconds"],
        "direct_seconds": doc["direct_seconds"],
        "spinup": {"bearing": bearing, "force_n": force_n, "sync_speed_rad_s": sync_speed_rad_s,
                   "duration_s": duration_s},
        "definition": doc["max_relative_difference_definition"],
        "map_prepare_seconds": map_prepare_s,     # untimed, before the run: a cold build or a cache load
        "targets": {"direct_speedup": ">= 1000", "max_relative_difference": "<= 0.05"},
    }
    result.update({key: doc[key] for key in keep})
    stall = stall_a()
    result["stall_a"] = stall
    result["stall_a_relative_difference"] = stall["relative_difference"]
    result["targets"]["stall_a_relative_difference"] = "within +-0.03"
    return {"reference": result}


def stall_a(force_n: float = 4000.0, sync_speed_rad_s: float = 3000.0) -> dict:
    """Bearing A's stall under the default closure, both models (``validation.compare_stall``: the direct model
    from the quasi-static state at 95 % of the quasi-static stall, 0.3 s, mean over the last 0.1 s), with its wall
    time; issue 11 asks for the stall speed within 3 %."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.validation import compare_stall
    params = preset("A")
    amap = build_map(params)
    t = time.perf_counter()
    doc = compare_stall(params, force_n, sync_speed_rad_s, amap=amap).as_dict()
    doc["wall_seconds"] = time.perf_counter() - t
    return doc


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bearing", default="B")
    parser.add_argument("--force", type=float, default=4000.0)
    parser.add_argument("--sync-speed", type=float, default=3000.0)
    parser.add_argument("--duration", type=float, default=0.2)
    parser.add_argument("--json", help="also write the result to this file")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    result = run_reference(args.bearing, args.force, args.sync_speed, args.duration)
    result["reference"]["measured_at"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    print(json.dumps(result, indent=2))
    print(f"(bench wall time {time.perf_counter() - start:.0f} s)", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
