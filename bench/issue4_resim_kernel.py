#!/usr/bin/env python3
"""Issue 4: ``bench_offline`` of bench/replay_bench.py (10 s touchdown, 1 kHz inputs, bearing A) with the Python
event loop of Resimulator.run and with the compiled one (resim_kernel.py), each in its own process.

    python bench/issue4_resim_kernel.py [--repeats 5]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(repeats: int) -> dict:
    sys.path.insert(0, str(HERE))
    sys.path.insert(0, str(HERE.parent))
    from replay_bench import bench_offline
    warm = None
    if os.environ.get('BEARING_ROS_RESIM_KERNEL') == '1':
        t = time.perf_counter()
        from bearing_ros.recording import resim_kernel  # noqa: F401  (numba import + cached kernel load)
        warm = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        result = bench_offline(Path(tmp), repeats)
    result['kernel_import_s'] = warm
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument('--repeats', type=int, default=5)
    p.add_argument('--child', action='store_true')
    a = p.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.repeats)))
        return 0
    out = {}
    for name, flag in (('python', '0'), ('kernel', '1')):
        env = dict(os.environ, BEARING_ROS_RESIM_KERNEL=flag)
        proc = subprocess.run([sys.executable, __file__, '--child', '--repeats', str(a.repeats)], env=env,
                              capture_output=True, text=True, check=True)
        out[name] = json.loads(proc.stdout.strip().splitlines()[-1])
    keys = ('offline_read_s', 'offline_simulation_s', 'offline_write_s', 'offline_simulation_realtime_factor',
            'offline_realtime_factor', 'offline_output_messages')
    for k in keys:
        print(f'{k:40s} {out["python"][k]:>12.4g} {out["kernel"][k]:>12.4g}')
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
