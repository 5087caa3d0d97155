"""Issue 4: cost of BearingTransient.advance in CPython against the numba kernel (bearing_ros/model/transient_kernel.py).

Measures, for bearings A and C at the node's sub-step h = 0.2 ms (step_rate 5 kHz):
- Python: ``BearingTransient.advance`` per call, inside ModelRunner.advance_to's loop (n sub-steps per call);
- kernel: ``advance_n`` per sub-step for n = 5, 50, 50_000 (one call from Python each, dispatch included);
- in a fresh subprocess each: import of bearing_ros.model.transient (without numba), then ``import numba``, then
  import of the kernel module, and the first call (compile when
  the on-disk cache is empty: run with ``--cold``, which clears bearing_ros/model/__pycache__/transient_kernel*.nbi/nbc
  first; load from the cache otherwise).

Usage (one heavy process; nice it):  nice -n 19 python bench/issue4_kernel.py [--cold] [--json]
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import subprocess
import sys
import time

H = 2e-4

_STARTUP = r"""
import time, json
ta = time.perf_counter()
from bearing_ros.model import transient
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
from bearing_ros.model import transient_kernel as tk
t2 = time.perf_counter()
from bearing_ros.model.accel_map import build_map
from bearing_ros.model.parameters import preset
from bearing_ros.model.transient import BearingTransient
amap = build_map(preset("A"))
sim = BearingTransient(amap)
T, P, s = tk.kernel_tables(amap), tk.kernel_params(sim), tk.state_to_array(sim.state)
t3 = time.perf_counter()
tk.advance_n(s, T, P, 5, 2e-4, 6000.0, 3000.0)
t4 = time.perf_counter()
tk.advance(s, T, P, 2e-4, 6000.0, 3000.0)
t5 = time.perf_counter()
print(json.dumps({"import_transient_s": t0 - ta, "import_numba_s": t1 - t0, "import_kernel_s": t2 - t1, "first_advance_n_s": t4 - t3,
                  "first_advance_s": t5 - t4}))
"""


def startup(cold: bool) -> dict:
    here = os.path.dirname(os.path.abspath(__file__))
    cache = os.path.join(here, "..", "bearing_ros", "model", "__pycache__")
    if cold:
        for path in glob.glob(os.path.join(cache, "transient_kernel*.nb[ic]")):
            os.remove(path)
    out = subprocess.run([sys.executable, "-c", _STARTUP], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _best(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def per_step(name: str, force: float, sync: float, omega0: float = 0.0) -> dict:
    from bearing_ros.model import transient_kernel as tk
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import preset
    from bearing_ros.model.transient import BearingTransient
    from bearing_ros.nodes.monitor import ModelRunner

    amap = build_map(preset(name))
    out = {"bearing": name, "force_n": force, "sync_rad_s": sync, "initial_speed_rad_s": omega0}
    # Python: the node's loop, 5 sub-steps per advance_to call (a 1 kHz input at 5 kHz)
    sim = BearingTransient(amap, omega0)
    runner = ModelRunner(sim, 1.0 / H)
    runner.anchor(0)
    step_ns = runner.step_ns
    calls = 2000
    t_ns = [0]

    def python_run():
        for _ in range(calls):
            t_ns[0] += 5 * step_ns
            runner.advance_to(t_ns[0], force, sync)

    out["python_us_per_substep"] = _best(python_run, 3) / (5 * calls) * 1e6
    out["python_final_locked"] = bool(sim.state.locked)
    sim2 = BearingTransient(amap, omega0)
    T, P = tk.kernel_tables(amap), tk.kernel_params(sim2)
    s = tk.state_to_array(sim2.state)
    tk.advance_n(s, T, P, 5, H, force, sync)      # compile / load
    for n, reps in ((5, 4000), (50, 400), (50_000, 1)):
        def kernel_run():
            for _ in range(reps):
                tk.advance_n(s, T, P, n, H, force, sync)
        out[f"kernel_us_per_substep_n{n}"] = _best(kernel_run, 3) / (n * reps) * 1e6
    # the dispatch cost alone: one call of advance with a zero step
    def dispatch():
        for _ in range(4000):
            tk.advance(s, T, P, 0.0, force, sync)
    out["kernel_us_per_call_dt0"] = _best(dispatch, 3) / 4000 * 1e6
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--cold", action="store_true", help="clear the kernel's numba cache first (measures compile)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    results = {"startup_cold" if args.cold else "startup_cached": startup(args.cold)}
    if args.cold:
        results["startup_cached"] = startup(False)
    # A at 6 kN: sliding, settles at its stall below sync; C at 6 kN: reaches sync and stays locked; C at W = 0
    # from 3000 rad/s: coast-down
    results["steps"] = [per_step("A", 6000.0, 3000.0), per_step("C", 6000.0, 3000.0),
                        per_step("C", 0.0, 3000.0, 3000.0)]
    if args.json:
        print(json.dumps(results))
    else:
        for key, value in results.items():
            print(key, json.dumps(value, indent=1))


if __name__ == "__main__":
    main()
