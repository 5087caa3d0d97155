#!/usr/bin/env python3
"""Soak run of bearing_node: hours of input squeezed into ``--duration`` s, with a disk budget, bad samples and a kill.

On a private ROS domain with localhost-only discovery, ``bearing_node`` (bearing A, recording on, ``max_log_bytes``
set, its life log in the soak's log_dir) gets 1 kHz contact force and rotor speed with a touchdown every
``--period`` s (4 kN for 0.3 s) and about 1 % bad samples: NaN, inf, +-1e12 forces, negative and NaN speeds and
malformed bytes. Half way through, the node is SIGKILLed and restarted with the same log_dir. At the end it is
stopped with SIGTERM and the results are read back: the touchdown events from the life log (plain sqlite3), the
outputs (race speed, heat rates) from the node's recordings (every one finite), the disk used by the recordings.

Memory: the node's resident size is sampled every ``--rss-period`` s (``rss_samples``: [s since the inputs
started, MB, process 0 before the kill / 1 after]); ``rss_slope_mb_per_h`` is the least-squares slope over both
processes (one intercept each, one slope), each without its first 2 minutes (``RSS_WARM_S``: start-up, the map,
the first recorded parts). Then the offline fleet worker: one Dask worker process (``fleet.runner.open_client(1)``,
the cluster bearing-fleet makes) re-simulates pairs (a 10 s recording of bearing A, with A and C in turn) for
``RSS_WARM_S`` of its time and then ``--fleet-pairs`` more, its RSS read every 20 pairs from this process by its
pid (a function run in the worker would be part of what is measured): ``fleet_rss_*``, ``fleet_rss_slope_mb_per_h``
(over the worker's time) and ``fleet_rss_mb_per_1000_pairs``, least-squares slopes without the first
``RSS_WARM_S``, the node's rule (a worker's first minutes fill caches and Dask's bounded logs, a curve that
flattens, which a short run's slope reports as growth).

Writes ``soak.*`` into bench/results.json (``--json``) or prints them: samples_sent, samples_bad_sent,
inputs_rejected, touchdowns_sent, events_recorded (equal to touchdowns_sent: none lost across the kill),
nonfinite_outputs (0), rss_start_mb / rss_end_mb / rss_samples / rss_slope_mb_per_h, cpu_fraction,
disk_used_bytes against max_log_bytes, and the fleet worker's. It measures, it asserts nothing.

    python bench/soak.py [--duration 600] [--period 3] [--max-log-bytes 20000000] [--fleet-pairs 1000]
                         [--json bench/results.json]
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from node_bench import bench_env, cpu_seconds  # noqa: E402  (bench/ is on sys.path when run as a script)

ROTOR_FOR_SYNC = 3000.0 * 0.035 / 0.03425
#: the start of each node process left out of the RSS slope, s
RSS_WARM_S = 120.0
BAD_FORCES = ((math.nan, 0.0), (math.inf, 0.0), (1e12, 0.0), (-1e12, 0.0))
BAD_SPEEDS = (-10.0, math.nan, math.inf)


def rss_mb(pid: int) -> float:
    try:
        import psutil
        return psutil.Process(pid).memory_info().rss / 1e6
    except Exception:  # noqa: BLE001 - the process is gone
        return math.nan


def rss_slope_mb_per_h(samples: list[tuple[float, float, int]], warm_s: float = RSS_WARM_S) -> float:
    """Least-squares slope (MB/h) of RSS over time with one intercept per process: the samples (s, MB, process) of
    each process from ``warm_s`` after its first sample on; nan with fewer than 3 such samples."""
    groups: dict[int, list[tuple[float, float]]] = {}
    first: dict[int, float] = {}
    for t, mb, proc in samples:
        first.setdefault(proc, t)
        if t - first[proc] >= warm_s and math.isfinite(mb):
            groups.setdefault(proc, []).append((t, mb))
    sxy = sxx = 0.0
    count = 0
    for points in groups.values():
        tm = sum(t for t, _ in points) / len(points)
        mm = sum(m for _, m in points) / len(points)
        sxy += sum((t - tm) * (m - mm) for t, m in points)
        sxx += sum((t - tm) ** 2 for t, _ in points)
        count += len(points)
    return sxy / sxx * 3600.0 if count >= 3 and sxx > 0 else math.nan


def start_node(env: dict, log_dir: Path, max_log_bytes: int) -> subprocess.Popen:
    cmd = [sys.executable, '-m', 'bearing_ros.nodes.bearing_node', '--ros-args', '-p', 'bearing:=A',
           '-p', f'log_dir:={log_dir}', '-p', f'max_log_bytes:={max_log_bytes}', '-p', 'max_file_duration:=60.0',
           '--log-level', 'warn']
    return subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL)


class Driver:
    """Publishes the soak's inputs at 1 kHz from this process."""

    def __init__(self, period_s: float, seed: int = 7):
        import random

        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64

        rclpy.init()
        self.node = rclpy.create_node('soak_driver')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.pub_force = self.node.create_publisher(WrenchStamped, '/rotor/contact_force', 100)
        self.pub_speed = self.node.create_publisher(Float64, '/rotor/speed', 100)
        self.WrenchStamped, self.Float64 = WrenchStamped, Float64
        self.random = random.Random(seed)
        self.period_s = period_s
        self.sent = self.bad = 0
        self.diagnostics: list[tuple[float, dict]] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: self.diagnostics.append(
            (time.monotonic(), {kv.key: kv.value for s in m.status for kv in s.values})), 10)

    def publish(self, t: float) -> None:
        fx = 4000.0 if t % self.period_s < 0.3 else 0.0
        msg = self.WrenchStamped()
        msg.wrench.force.x, msg.wrench.force.y = fx, 0.0
        speed = self.Float64(data=ROTOR_FOR_SYNC)
        draw = self.random.random()
        if draw < 0.004:
            msg.wrench.force.x, msg.wrench.force.y = self.random.choice(BAD_FORCES)
            self.bad += 1
        elif draw < 0.008:
            speed = self.Float64(data=self.random.choice(BAD_SPEEDS))
            self.bad += 1
        if draw >= 0.008 and draw < 0.01:
            self.pub_force.publish(b'\x00\x01\x00\x00\x05')        # malformed bytes
            self.bad += 1
        else:
            self.pub_force.publish(msg)
        self.pub_speed.publish(speed)
        self.sent += 2

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        import rclpy
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


def run(duration_s: float, period_s: float, max_log_bytes: int, rss_period_s: float = 10.0) -> dict:
    _, env = bench_env()
    log_dir = Path(tempfile.mkdtemp(prefix='bearing_soak_'))
    driver = Driver(period_s)
    node = start_node(env, log_dir, max_log_bytes)
    cpu = 0.0
    try:
        deadline = time.monotonic() + 120.0
        while not driver.diagnostics and time.monotonic() < deadline:
            driver.spin(0.1)
        rss_start = rss_mb(node.pid)
        t0 = time.monotonic()
        next_t = 0.0
        next_rss = 0.0
        samples: list[tuple[float, float, int]] = []
        killed = False
        while True:
            t = time.monotonic() - t0
            if t >= duration_s:
                break
            if t >= next_rss:
                samples.append((round(t, 1), round(rss_mb(node.pid), 3), int(killed)))
                next_rss += rss_period_s
            if not killed and t >= duration_s / 2 and (t % period_s) > 0.6:   # between touchdowns
                cpu += cpu_seconds(node.pid)
                node.send_signal(signal.SIGKILL)
                node.wait(timeout=10)
                node = start_node(env, log_dir, max_log_bytes)
                n = len(driver.diagnostics)
                while len(driver.diagnostics) == n:
                    driver.spin(0.05)                  # inputs pause while the node restarts, as on a real machine
                t0 += time.monotonic() - t0 - t         # the scenario's clock stood still meanwhile
                killed = True
                next_rss = t
                continue
            if t >= next_t:
                driver.publish(t)
                next_t += 0.001
                if next_t < t - 0.05:
                    next_t = t
            driver.executor.spin_once(timeout_sec=0.0)
        rss_end = rss_mb(node.pid)
        samples.append((round(time.monotonic() - t0, 1), round(rss_end, 3), int(killed)))
        cpu += cpu_seconds(node.pid)
        node.send_signal(signal.SIGTERM)
        node.wait(timeout=30)
    finally:
        if node.poll() is None:
            node.kill()
        driver.close()
    wall = duration_s
    with sqlite3.connect(log_dir / 'bearing_events.sqlite') as con:
        events = con.execute('SELECT COUNT(*) FROM events').fetchone()[0]
    rejected = max(int(v.get('inputs_rejected', 0)) for _t, v in driver.diagnostics) if driver.diagnostics else 0
    nonfinite = 0
    from bearing_ros.recording.mcap_reader import open_recording
    for bag in sorted(p for p in log_dir.iterdir() if p.is_dir()):
        rec = open_recording(bag)
        for topic in ('/bearing/race_speed', '/bearing/heat_rate', '/bearing/contact_heat_rate'):
            if topic in rec.topics:
                values = rec.messages(topic).float64()
                nonfinite += int(sum(1 for v in values.tolist() if not math.isfinite(v)))
    disk = sum(f.stat().st_size for f in log_dir.rglob('*.mcap'))
    return {'soak': {
        'duration_s': duration_s, 'touchdown_period_s': period_s, 'samples_sent': driver.sent,
        'samples_bad_sent': driver.bad, 'inputs_rejected_last_run': rejected,
        # every touchdown that ended (0.3 s of contact + 0.1 s to clear) before the end
        'touchdowns_sent': int((duration_s - 0.5) // period_s) + 1, 'events_recorded': events,
        'nonfinite_outputs': nonfinite,
        'rss_start_mb': rss_start, 'rss_end_mb': rss_end, 'rss_slope_mb_per_h': rss_slope_mb_per_h(samples),
        'rss_slope_warm_s': RSS_WARM_S, 'rss_samples': [list(s) for s in samples], 'cpu_fraction': cpu / wall,
        'disk_used_bytes': disk, 'max_log_bytes': max_log_bytes, 'log_dir': str(log_dir)}}


def fleet_run(pairs: int, sample_every: int = 20, warm_s: float = RSS_WARM_S) -> dict:
    """The fleet worker's memory in one Dask worker process: re-simulations for ``warm_s`` of its time, then
    ``pairs`` more (module docstring)."""
    import os
    import shutil

    from bearing_ros.fleet.results import record_failed
    from bearing_ros.fleet.runner import fleet_span, open_client
    from bearing_ros.fleet.tasks import run_pair
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import preset
    from bearing_ros.recording.scenario import BENCH
    from bearing_ros.recording.synthetic import make_recording

    scratch = Path(tempfile.mkdtemp(prefix='bearing_fleet_soak_'))
    recording = str(make_recording(scratch / 'machine.mcap', 'A', BENCH))
    maps = {b: build_map(preset(b)) for b in ('A', 'C')}

    samples: list[tuple[int, float, float]] = []
    client, cluster = open_client(workers=1)          # the cluster bearing-fleet makes
    with cluster, client:
        client.wait_for_workers(1, timeout=120)
        handles = {b: client.scatter(m, broadcast=True) for b, m in maps.items()}
        # read from here, not by a function run in the worker: the measurement leaves the worker alone
        worker_pid = next(iter(client.run(os.getpid).values()))
        t0 = time.monotonic()
        failed = 0
        k = 0
        warm_pairs = None
        with fleet_span():                  # as bearing-fleet runs its pairs: in one span
            while warm_pairs is None or k < warm_pairs + pairs:
                bearing = 'AC'[k % 2]
                record = client.submit(run_pair, recording, bearing, handles[bearing], pure=False).result()
                failed += record_failed(record)
                k += 1
                if k % sample_every == 1 or (warm_pairs is not None and k == warm_pairs + pairs):
                    rss = rss_mb(worker_pid)
                    samples.append((k, round(time.monotonic() - t0, 1), round(rss, 3)))
                if warm_pairs is None and time.monotonic() - t0 >= warm_s:
                    warm_pairs = k
    shutil.rmtree(scratch, ignore_errors=True)
    warm = [(t, mb, 0) for done, t, mb in samples if done >= warm_pairs]
    slope_h = rss_slope_mb_per_h(warm, warm_s=0.0)
    per_pair = [(float(done), mb, 0) for done, t, mb in samples if done >= warm_pairs]
    slope_pairs = rss_slope_mb_per_h(per_pair, warm_s=0.0) / 3600.0 * 1000.0
    return {'fleet_pairs': k, 'fleet_pairs_after_warm_up': k - warm_pairs, 'fleet_rss_warm_s': warm_s,
            'fleet_failed_pairs': failed, 'fleet_wall_s': samples[-1][1],
            'fleet_rss_start_mb': samples[0][2], 'fleet_rss_warm_start_mb': warm[0][1],
            'fleet_rss_end_mb': samples[-1][2],
            'fleet_rss_slope_mb_per_h': slope_h, 'fleet_rss_mb_per_1000_pairs': slope_pairs,
            'fleet_rss_warm_pairs': warm_pairs, 'fleet_rss_samples': [list(s) for s in samples]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=600.0, help='s of input (default 600)')
    parser.add_argument('--period', type=float, default=3.0, help='s between touchdowns (default 3)')
    parser.add_argument('--max-log-bytes', type=int, default=20_000_000,
                        help='the disk budget (default 20 MB)')
    parser.add_argument('--rss-period', type=float, default=10.0, help='s between RSS samples (default 10)')
    parser.add_argument('--fleet-pairs', type=int, default=1000,
                        help='re-simulations of the fleet worker after its first 2 minutes (default 1000; 0: none)')
    parser.add_argument('--json', help='merge soak.* into this results file')
    args = parser.parse_args(argv)
    result = run(args.duration, args.period, args.max_log_bytes, args.rss_period)
    if args.fleet_pairs:
        result['soak'].update(fleet_run(args.fleet_pairs))
    print(json.dumps(result, indent=2))
    if args.json:
        path = Path(args.json)
        results = json.loads(path.read_text()) if path.is_file() else {}
        result['soak']['measured_at'] = time.strftime('%Y-%m-%dT%H:%M:%S%z')
        results.update(result)
        path.write_text(json.dumps(results, indent=2, sort_keys=True) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
