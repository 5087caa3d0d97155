#!/usr/bin/env python3
"""Benchmark of bearing-fleet (issue 15): pairs re-simulated per second on a Dask LocalCluster of 1 and 2 worker
processes (1 thread each), and the scaling from 1 to 2.

The fleet: 20 recordings of 10 s (``bearing_ros.recording.synthetic.make_recording`` with the ``BENCH`` scenario,
recorded with bearing A and with C, 10 copies of each under different names) x bearings A and C = 40 pairs. Per
cluster size: the cluster is started and warmed up (one untimed fleet of one pair per worker: imports and the
compiled loop loaded in every worker process), then the 40 pairs are run 3 times, each into a fresh output
directory; one run's time is that of ``run_fleet`` from the call to its return (maps from the disk cache and
scattered, tasks, journal, results.csv/.parquet, summary.json, fleet.png), cluster start-up excluded.

Keys (``fleet.<key>`` in bench/results.json): ``pairs_per_second_1_worker`` / ``_2_workers`` (median of the 3
runs) and ``..._min``; ``scaling_2_workers`` = median 2 workers / median 1 worker (target >= 1.6 on 2 cores),
``scaling_2_workers_min`` = min / min; ``task_wall_s_median``: one pair's time inside its task.

    python bench/fleet_bench.py [--repeats 3] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

PAIRS = 40
BEARINGS = ['A', 'C']


def make_fleet(directory: Path, recordings: int = PAIRS // len(BEARINGS)) -> list[Path]:
    """``recordings`` 10 s recordings (BENCH scenario), half recorded with bearing A, half with C."""
    from bearing_ros.recording.scenario import BENCH
    from bearing_ros.recording.synthetic import make_recording

    masters = [make_recording(directory / f'master_{b}.mcap', b, BENCH) for b in BEARINGS]
    out = []
    for i in range(recordings):
        path = directory / 'fleet' / f'machine{i:02d}.mcap'
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(masters[i % len(masters)], path)
        out.append(path)
    return out


def time_cluster(workers: int, recordings: list[Path], scratch: Path, repeats: int) -> dict:
    from distributed import Client, LocalCluster
    from bearing_ros.fleet import read_journal, run_fleet

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address='127.0.0.1:0') as cluster, Client(cluster) as client:
        client.wait_for_workers(workers, timeout=120)
        run_fleet(recordings[:workers], BEARINGS[:1], scratch / f'warm_{workers}', client=client, progress='never')
        rates, task_s = [], []
        for k in range(repeats):
            out = scratch / f'run_{workers}_{k}'
            t = time.perf_counter()
            run = run_fleet(recordings, BEARINGS, out, client=client, progress='never')
            wall = time.perf_counter() - t
            assert run.completed == len(recordings) * len(BEARINGS) and run.failed == 0, run
            rates.append(run.completed / wall)
            task_s += [r['wall_time_s'] for r in read_journal(out / 'results.jsonl').values()]
    return {'rates': rates, 'median': statistics.median(rates), 'min': min(rates),
            'task_wall_s_median': statistics.median(task_s)}


def run(repeats: int = 3) -> dict:
    scratch = Path(tempfile.mkdtemp(prefix='fleet_bench_'))
    try:
        recordings = make_fleet(scratch)
        load_before = os.getloadavg()[0]
        one = time_cluster(1, recordings, scratch, repeats)
        two = time_cluster(2, recordings, scratch, repeats)
        load_after = os.getloadavg()[0]
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {'fleet': {
        'pairs': len(recordings) * len(BEARINGS),
        'recording_duration_s': 10.0,
        'repeats': repeats,
        'pairs_per_second_1_worker': one['median'],
        'pairs_per_second_1_worker_min': one['min'],
        'pairs_per_second_1_worker_runs': one['rates'],
        'pairs_per_second_2_workers': two['median'],
        'pairs_per_second_2_workers_min': two['min'],
        'pairs_per_second_2_workers_runs': two['rates'],
        'scaling_2_workers': two['median'] / one['median'],
        'scaling_2_workers_min': two['min'] / one['min'],
        'task_wall_s_median_1_worker': one['task_wall_s_median'],
        'task_wall_s_median_2_workers': two['task_wall_s_median'],
        'load_average_1min_before_after': [load_before, load_after],
        'targets': {'scaling_2_workers': '>= 1.6 on 2 cores'},
        'note': 'LocalCluster of N worker processes x 1 thread; run_fleet wall time per 40 pairs (10 s recordings, '
                'bearings A and C), cluster start-up and one warm-up pair per worker excluded; median and min of '
                'the repeats',
    }}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--json', help='also write the result dict here')
    args = p.parse_args(argv)
    result = run(args.repeats)
    text = json.dumps(result, indent=2, sort_keys=True)
    print(text)
    if args.json:
        Path(args.json).write_text(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
