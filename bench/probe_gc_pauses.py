#!/usr/bin/env python3
"""Where the node's long callbacks come from: garbage-collection pauses, host steal or the neighbour's CPU.

For each configuration, a fresh bearing_node (through bench/node_probe.py, which times every callback and every
collection with ``gc.callbacks``) runs one step run of bench/node_bench.py: 5 kHz sub-steps, 1 kHz input, 1 kHz
output, ``--duration`` s, with a neighbour process keeping one core busy (``--quiet``: without it). Per
configuration: overruns, late ticks, steal (/proc/stat, over the run), callback wall and CPU time p99 / max,
callbacks longer than one tick period (1 ms) and how many of those had a collection start inside them, and
collections and their longest pause by generation.

Configurations (``--configs``, comma-separated names):

- ``main``: the node's own ``main`` as it is (``gc.collect(); gc.freeze()`` after start-up, default thresholds);
- ``nofreeze``: the same without ``gc.freeze()``;
- ``nofreeze-thr``, ``main-thr``: with ``gc.set_threshold(50_000, 50, 1000)`` (without / with the freeze);
- ``disable``: freeze, then ``gc.disable()`` (no automatic collection at all);
- a ``+rec`` suffix runs it with the node's MCAP recording on (parameter ``record``).

    python bench/probe_gc_pauses.py [--duration 20] [--configs main,nofreeze,...] [--quiet] [--json out.json]

It measures; it asserts and changes nothing.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import node_bench as nb  # noqa: E402

CONFIGS = {'main': '', 'nofreeze': 'nofreeze', 'nofreeze-thr': 'nofreeze,threshold=50000/50/1000',
           'main-thr': 'threshold=50000/50/1000', 'disable': 'disable'}


def probe_one(bench, env, name: str, duration_s: float, neighbour: bool, tmp: Path) -> dict:
    base, _, suffix = name.partition('+')
    record = suffix == 'rec'
    out = tmp / f'{name}.npz'
    env = dict(env, BEARING_ROS_LOG_DIR=str(tmp / 'runs'))     # recordings (+rec) into the temporary directory
    proc = nb.start_node(env, 'A', record, out, CONFIGS[base])
    try:
        n0 = bench.diag_count
        bench.spin_until(lambda: bench.pub_node.get_subscription_count() and bench.diag_count > n0, 60.0,
                         'the node')
        bench.diag_log.clear()
        bench.pub_speed.publish(bench.Float64(data=nb.ROTOR_FOR_SYNC))
        bench.spin_for(1.0)
        if neighbour:
            with nb.Neighbour(limit_s=duration_s + 60.0):
                bench.spin_for(0.5)
                r = bench.step_run(proc.pid, 5000, duration_s)
        else:
            r = bench.step_run(proc.pid, 5000, duration_s)
    finally:
        nb.stop([proc])
    window = r.pop('window_monotonic_s')
    recorded = nb.load_probe(out)
    r.update(nb.callback_stats(recorded, window, 0.001))
    if recorded is not None:     # the whole process, start-up included (main's own gc.collect() is one)
        r['gc_collections_whole_process'] = [int((recorded['gc_gen'] == g).sum()) for g in range(3)]
        r['gc_pause_max_ms_whole_process'] = round(float(recorded['gc_pause'].max(initial=0.0)) * 1e3, 3)
    r['gc_config'] = json.loads(str(recorded['config'])) if recorded is not None else None
    r.update({'config': name, 'neighbour': neighbour, 'record': record})
    # the node's diagnostics identify the process by name: forget the previous one's
    bench.diag = {}
    return r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=20.0)
    ap.add_argument('--configs', default='main,nofreeze,main-thr,nofreeze-thr,disable,main+rec,nofreeze+rec')
    ap.add_argument('--quiet', action='store_true', help='no neighbour process')
    ap.add_argument('--json', help='append one JSON line per configuration to this file')
    a = ap.parse_args(argv)
    domain, env = nb.bench_env()
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import preset
    build_map(preset('A'))
    bench = nb.Bench(domain)
    results = []
    try:
        with tempfile.TemporaryDirectory(prefix='probe_gc_') as tmp:
            for name in a.configs.split(','):
                r = probe_one(bench, env, name, a.duration, not a.quiet, Path(tmp))
                r['measured_at'] = time.strftime('%Y-%m-%dT%H:%M:%S%z')
                results.append(r)
                print(f"{name:>14}: overruns {r['overruns']} (without steal {r['overruns_without_steal']}), late ticks "
                      f"{r['late_ticks']}, steal {100 * r['steal_fraction']:.2f} %, cpu {r['cpu_fraction']:.2f}; "
                      f"callbacks {r.get('callbacks')}: wall p99 {r.get('callback_p99_ms')} max "
                      f"{r.get('callback_max_ms')} ms, cpu p99 {r.get('callback_cpu_p99_ms')} max "
                      f"{r.get('callback_cpu_max_ms')} ms, {r.get('callbacks_over_period')} over 1 ms "
                      f"({r.get('callbacks_over_period_with_gc')} with GC); collections {r.get('gc_collections')}, "
                      f"longest pause {r.get('gc_pause_max_ms')} ms "
                      f"(whole process: {r.get('gc_collections_whole_process')}, "
                      f"{r.get('gc_pause_max_ms_whole_process')} ms)", flush=True)
                if a.json:
                    with open(a.json, 'a') as f:
                        f.write(json.dumps(r) + '\n')
    finally:
        bench.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
