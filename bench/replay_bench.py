#!/usr/bin/env python3
"""Benchmark of recording and replay on this machine.

1. offline re-simulation: a 10 s touchdown recorded at 1 kHz input (contact force and rotor speed, 1000 samples a
   second each, with the node's outputs and /diagnostics, as the node records it; made without DDS by
   ``bearing_ros.recording.synthetic``), re-simulated by ``bearing_replay --offline`` (``replay_offline``):
   recorded seconds per wall second from opening the recording to the closed output MCAP (reading, then the
   re-simulation in a thread while the recorded inputs are written out, then the outputs; ``offline_pipeline_s``,
   ``offline_realtime_factor``; target >= 200), of the re-simulation alone, and the PNG's time on its own (the
   map comes from the cache, built before the timing). It runs in a child process of its own, as
   ``bearing_replay --offline`` does: one untimed run loads the compiled loop, then ``--repeats`` timed runs (the
   median is kept, min and max reported), then the PNG (drawing it first left matplotlib's objects to the garbage
   collector of the timed runs: 6 ms more a run, measured);
2. the recorder's cost on the node's latency: two bearing_node processes in the same run, one recording
   (``record:=true``) and one not (``record:=false``), pinged alternately in blocks (one WrenchStamped on
   ``rotor/contact_force``, to the first ``bearing/state`` it causes, as bench/node_bench.py does) so both see the
   same machine load: p50/p99 of each and ``recording_latency_ratio_p99`` = p99 recording / p99 not (target <= 1.2).
   The recording node must have written its bag (:func:`recorded_bag`: a bag directory with metadata.yaml and more
   than zero messages), else the bench fails: a ratio "with recording" of a node that recorded nothing means
   nothing. The bag's parts, bytes and messages go into the results.

Prints the result dict ``{'replay': {...}}`` (the keys of bench/results.json are ``replay.<key>``); ``--json PATH``
also writes it. Nothing here asserts a speed: it measures (and checks that what it measures happened).

    python bench/replay_bench.py [--samples 2000] [--repeats 7] [--json out.json] [--offline-only]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
for p in (str(REPO), str(HERE)):
    if p not in sys.path:
        sys.path.insert(0, p)

from node_bench import Spinner, cpu_seconds, percentile  # noqa: E402


def bench_offline(tmp: Path, repeats: int = 7) -> dict:
    """The offline re-simulation bench (module docstring, 1), in this process."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import preset
    from bearing_ros.recording.offline import replay_offline
    from bearing_ros.recording.scenario import BENCH
    from bearing_ros.recording.synthetic import make_recording

    amap = build_map(preset('A'))
    path = make_recording(tmp / 'touchdown_10s_1khz.mcap', 'A', BENCH, rate_hz=1000.0)
    replay_offline(path, tmp / 'offline_warm', plot_png=False, amap=amap)     # untimed: loads the compiled loop
    runs = []
    for k in range(repeats):
        result = replay_offline(path, tmp / f'offline{k}', plot_png=False, amap=amap)
        runs.append((result['pipeline_wall_time_s'], result))
    plotted = replay_offline(path, tmp / 'offline_plot', plot_png=True, amap=amap)   # the PNG, timed on its own
    runs.sort(key=lambda r: r[0])
    wall, result = runs[len(runs) // 2]        # the median run
    factors = sorted(r['realtime_factor'] for _, r in runs)
    return {
        'offline_realtime_factor': result['realtime_factor'],
        'offline_realtime_factor_min': factors[0],
        'offline_realtime_factor_max': factors[-1],
        'offline_repeats': repeats,
        'offline_pipeline_s': result['pipeline_wall_time_s'],
        'offline_simulation_realtime_factor': result['duration'] / result['simulation_wall_time_s'],
        'offline_recorded_s': result['duration'],
        'offline_inputs': result['messages_replayed'],
        'offline_output_messages': result['output_messages'],
        'offline_read_s': result['read_wall_time_s'],
        'offline_simulation_s': result['simulation_wall_time_s'],
        'offline_write_s': result['write_wall_time_s'],
        'offline_plot_s': plotted.get('plot_wall_time_s'),
        'offline_file_bytes': path.stat().st_size,
    }


class BenchError(RuntimeError):
    """What the bench measured did not happen (no recording by the recording node)."""


def recorded_bag(log_dir: Path) -> dict:
    """The bag the recording node wrote in ``log_dir``: {'recording_bag', 'recording_parts', 'recording_bytes',
    'recording_messages', 'recording_complete'} from its metadata.yaml and its parts (each read back). BenchError,
    naming what is missing, unless there is exactly one bag directory ``bearing_*`` with a metadata.yaml that counts
    more than zero messages."""
    import yaml
    from bearing_ros.recording.bag_layout import FILE_PREFIX
    from bearing_ros.recording.mcap_reader import bag_files, open_recording

    bags = sorted(p for p in Path(log_dir).glob(f'{FILE_PREFIX}*') if p.is_dir())
    if len(bags) != 1:
        raise BenchError(f'the recording node wrote {len(bags)} bag directories in {log_dir} (expected 1): '
                         f'{[b.name for b in bags] or "none"}')
    bag = bags[0]
    meta = bag / 'metadata.yaml'
    if not meta.is_file():
        raise BenchError(f'{bag} has no metadata.yaml: the recording node did not close its bag')
    info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
    count = int(info.get('message_count') or 0)
    if count <= 0:
        raise BenchError(f'{meta} counts {count} messages: the recording node recorded nothing')
    parts = bag_files(bag)
    rec = open_recording(bag)
    return {'recording_bag': bag.name, 'recording_parts': len(parts),
            'recording_bytes': sum(p.stat().st_size for p in parts), 'recording_messages': count,
            'recording_complete': not rec.truncated and rec.total_messages == count}


class Pinger(Spinner):
    def __init__(self, domain: int, namespaces: list[str]):
        import rclpy
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        rclpy.init(domain_id=domain)
        self.rclpy = rclpy
        self.node = rclpy.create_node('replay_bench')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.msg = WrenchStamped()
        self.pubs = {ns: self.node.create_publisher(WrenchStamped, f'{ns}/rotor/contact_force', 10)
                     for ns in namespaces}
        self.speed = {ns: self.node.create_publisher(Float64, f'{ns}/rotor/speed', 10) for ns in namespaces}
        self.got = {ns: 0 for ns in namespaces}
        self.t_recv = None
        for ns in namespaces:
            self.node.create_subscription(JointState, f'{ns}/bearing/state', self._recv(ns), 10)
        self.Float64 = Float64

    def _recv(self, ns):
        def on_state(msg):
            self.got[ns] += 1
            self.t_recv = time.perf_counter()
        return on_state

    def ping(self, ns, force):
        before = self.got[ns]
        m = self.msg
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.wrench.force.x = force
        t0 = time.perf_counter()
        self.pubs[ns].publish(m)
        deadline = t0 + 1.0
        while self.got[ns] == before:
            if time.perf_counter() > deadline:
                return None
            self.executor.spin_once(timeout_sec=0.001)
        return (self.t_recv - t0) * 1e3

    def latency(self, samples: int, block: int = 50, warm: int = 100):
        out = {ns: [] for ns in self.pubs}
        k = 0
        while any(len(v) < samples + warm for v in out.values()):
            for ns in self.pubs:
                for _ in range(block):
                    self.spin_for(0.0015)          # more than 1/max_output_rate apart: every ping is answered
                    v = self.ping(ns, 3000.0 + (k % 7) * 100.0)
                    k += 1
                    if v is not None:
                        out[ns].append(v)
        return {ns: v[warm:] for ns, v in out.items()}

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def bench_recording_latency(tmp: Path, samples: int = 2000) -> dict:
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import preset

    build_map(preset('A'))
    domain = int(os.environ.get('BENCH_ROS_DOMAIN_ID', 20 + os.getpid() % 40))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    for name in ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER'):
        env.pop(name, None)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH', '')) if p)
    log_dir = tmp / 'runs'
    procs = {}
    for ns, record in (('/bench_rec', True), ('/bench_norec', False)):
        procs[ns] = subprocess.Popen(
            [sys.executable, '-m', 'bearing_ros.nodes.bearing_node', '--ros-args', '-r', f'__ns:={ns}',
             '-p', 'bearing:=A', '-p', 'input_timeout:=3600.0', '-p', f'record:={"true" if record else "false"}',
             '-p', f'log_dir:={log_dir}', '--log-level', 'warn'], env=env, stdin=subprocess.DEVNULL)
    pinger = None
    try:
        pinger = Pinger(domain, list(procs))
        pinger.spin_until(lambda: all(p.get_subscription_count() for p in pinger.pubs.values())
                          and all(pinger.node.count_publishers(f'{ns}/bearing/state') for ns in procs), 60.0,
                          'the two nodes')
        for ns in procs:
            pinger.speed[ns].publish(pinger.Float64(data=3065.7))
        pinger.spin_for(0.2)
        cpu0 = {ns: cpu_seconds(p.pid) for ns, p in procs.items()}
        wall0 = time.monotonic()
        lat = pinger.latency(samples)
        wall = time.monotonic() - wall0
        cpu = {ns: (cpu_seconds(p.pid) - cpu0[ns]) / wall for ns, p in procs.items()}
    finally:
        if pinger is not None:
            pinger.close()
        for p in procs.values():
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()
    bag = recorded_bag(log_dir)            # raises BenchError if the recording node wrote no bag
    rec, norec = lat['/bench_rec'], lat['/bench_norec']
    return {
        'recording_latency_p50_ms': percentile(rec, 50), 'recording_latency_p99_ms': percentile(rec, 99),
        'no_recording_latency_p50_ms': percentile(norec, 50), 'no_recording_latency_p99_ms': percentile(norec, 99),
        'recording_latency_ratio_p99': percentile(rec, 99) / percentile(norec, 99),
        'recording_latency_ratio_p50': percentile(rec, 50) / percentile(norec, 50),
        'recording_node_cpu_fraction': round(cpu['/bench_rec'], 3),
        'no_recording_node_cpu_fraction': round(cpu['/bench_norec'], 3),
        **bag,
        'latency_samples': len(rec),
    }


def bench_offline_in_child(repeats: int = 7) -> dict:
    """:func:`bench_offline` in a fresh Python process, as ``bearing_replay --offline`` runs (not in this process's
    heap: the node bench's and the harness's objects would be traversed by every garbage collection)."""
    with tempfile.TemporaryDirectory(prefix='replay_bench_offline_') as tmp:
        out = Path(tmp) / 'offline.json'
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH', '')) if p)
        subprocess.run([sys.executable, str(Path(__file__).resolve()), '--offline-only', '--repeats', str(repeats),
                        '--json', str(out)], check=True, env=env, stdout=subprocess.DEVNULL)
        return json.loads(out.read_text())['replay']


def run(samples: int = 2000, repeats: int = 7) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix='replay_bench_'))
    try:
        result = bench_offline_in_child(repeats)
        result.update(bench_recording_latency(tmp, samples))
        result['targets'] = {'offline_realtime_factor': '>= 200', 'recording_latency_ratio_p99': '<= 1.2'}
        return {'replay': result}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--samples', type=int, default=2000, help='latency pings per node (default 2000)')
    parser.add_argument('--repeats', type=int, default=7, help='offline re-simulation runs (the median is kept)')
    parser.add_argument('--json', help='also write the result dict to this file')
    parser.add_argument('--offline-only', action='store_true', help='only the offline re-simulation, here')
    args = parser.parse_args(argv)
    if args.offline_only:
        with tempfile.TemporaryDirectory(prefix='replay_bench_') as tmp:
            result = {'replay': bench_offline(Path(tmp), args.repeats)}
    else:
        result = run(args.samples, args.repeats)
    flat = {f'replay.{k}': v for k, v in result['replay'].items() if not isinstance(v, dict)}
    width = max(map(len, flat))
    for k, v in flat.items():
        print(f'{k:<{width}}  {v:.4g}' if isinstance(v, float) else f'{k:<{width}}  {v}')
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
