#!/usr/bin/env python3
"""Benchmark of bearing_node on this machine, beside a bare rclpy echo node as the reference.

In one run, on a private ROS domain with localhost-only discovery:

1. latency: ping-pong, one WrenchStamped on ``rotor/contact_force`` at a time, to the first ``bearing/state`` the
   node publishes in response (``publish_on_input``), and the same to a bare rclpy echo node (subscribe, publish
   the message back). Pings to the two alternate in blocks, so both see the same machine load. p50 / p99, ms;
2. input rate: the highest rate of ``rotor/contact_force`` (ladder ``--rates``, ``--rate-duration`` s each) that the
   node takes without loss (its ``inputs_received`` diagnostics counter against the number sent);
3. step rate: the node with ``publish_rate`` 1000 Hz and ``step_rate`` from ``--step-rates`` (stopping at the first
   with overruns), fed at 1 kHz with a repeating touchdown (0.5 s at 4000 N, 0.5 s free) for ``--duration`` s
   each: sub-steps per second of model time, overruns, and the node's CPU share over the run (psutil, else
   /proc). ``step_rate_hz`` is the highest measured rate with zero overruns;
4. under load: the latency pings and the first step run (5 kHz) again while a neighbour process keeps one core busy
   (a plain Python busy loop, nice 0, as a controller sharing the machine would; it stops by itself and is killed
   after the run): ``*_with_neighbour``;
5. the I/O floor: the node stopped, a reference process with the node's subscriptions and output row and nothing
   else (``io_floor_main``: the same executor, QoS and CDR bytes, no model; its bearing/state read by this bench,
   as the node's is in the step run) under the step run's feed for up to 30 s: ``io_floor_cpu_fraction``, and
   ``cpu_ratio_to_io_floor`` (the node's step-run CPU over it).

The node runs through bench/node_probe.py (its own ``main``, with each callback's wall and CPU time and every
garbage collection recorded; ``--no-probe``: plain), which gives ``callback_p99_ms`` / ``callback_max_ms`` per step
run, the callbacks longer than one tick period and the collections in the run. Without the probe the node's
diagnostics are used: ``callback_p99_ms`` where the node has one, and ``max_callback_ms`` (the longest since start).

Prints a table and the result dict ``{'node': {...}}``; ``--json PATH`` also writes it (the keys of
bench/results.json are ``node.<key>``, listed in bench/README.md). Targets: latency_ratio_p99 <= 1.5, step_rate_hz
>= 5000 with 0 overruns, cpu_fraction < 0.5, also with the neighbour. Nothing here asserts: it measures.

    python bench/node_bench.py [--duration 60] [--step-rates 5000,10000,20000] [--no-neighbour] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bearing_ros.monitor import status_name  # noqa: E402  (the repository root is on sys.path above)

SYNC = 3000.0
ROTOR_FOR_SYNC = SYNC * 0.035 / 0.03425


# --- the reference: a bare rclpy echo node (run as a subprocess of this script) ----------------------------------
def echo_main() -> int:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, QoSReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node('echo', namespace='/bench_echo')
    pub = node.create_publisher(WrenchStamped, 'echo/contact_force', 10)
    node.create_subscription(WrenchStamped, 'rotor/contact_force', pub.publish,
                             QoSProfile(depth=10, reliability=QoSReliabilityPolicy.BEST_EFFORT))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 - shut down mid-publish
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def io_floor_main() -> int:
    """The reference for the node's CPU: the node's middleware traffic and nothing else. The same subscriptions (raw,
    the node's QoS) and, for each contact force sample, the node's output row as CDR bytes (bearing/state and four
    Float64/Bool) on the same QoS, through the same executor; no model, no diagnostics, no recording. The bench
    reads its bearing/state as it reads the node's (``Bench.floor_run``)."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64

    from bearing_ros.nodes.bearing_node import INPUT_QOS, OUTPUT_QOS, make_executor, spin
    from bearing_ros.recording import cdr

    rclpy.init()
    node = rclpy.create_node('io_floor', namespace='/bench_floor')
    state = node.create_publisher(JointState, 'bearing/state', OUTPUT_QOS)
    floats = [node.create_publisher(Float64, name, OUTPUT_QOS)
              for name in ('bearing/race_speed', 'bearing/heat_rate', 'bearing/contact_heat_rate')]
    whirl = node.create_publisher(Bool, 'bearing/whirl_risk', OUTPUT_QOS)

    def on_force(data: bytes) -> None:
        stamp_ns, fx, fy = cdr.read_wrench_stamped(data)
        state.publish(cdr.STATE_TEMPLATE.pack(node.get_clock().now().nanoseconds, (fx, fy), (fx, fy), (0.0, 0.0)))
        for pub in floats:
            pub.publish(cdr.float64(fx))
        whirl.publish(cdr.bool_(fx > 0.0))

    node.create_subscription(WrenchStamped, 'rotor/contact_force', on_force, INPUT_QOS, raw=True)
    node.create_subscription(Float64, 'rotor/speed', lambda data: cdr.read_float64(data), INPUT_QOS, raw=True)
    try:
        spin(node, make_executor('events'))           # the node's own spin loop
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# --- helpers -----------------------------------------------------------------------------------------------------
def cpu_seconds(pid: int) -> float:
    try:
        import psutil
        t = psutil.Process(pid).cpu_times()
        return t.user + t.system
    except ImportError:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def steal_seconds() -> float:
    """CPU time the hypervisor took from this machine's virtual CPUs so far, s (the 'steal' column of /proc/stat;
    0 where there is none). Steal comes in bursts; while a vCPU is stolen the thread on it is charged CPU time, so a
    burst inside a callback shows as an overrun of that callback. /proc/stat counts in 1/USER_HZ (10 ms) of the
    cumulative steal, so an interval 'without steal' can still hold a few ms of it."""
    try:
        fields = Path('/proc/stat').read_text().split('\n', 1)[0].split()
        return int(fields[8]) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return 0.0


def percentile(values, q):
    if not values:
        return math.nan
    s = sorted(values)
    k = min(max(int(math.ceil(q / 100.0 * len(s))) - 1, 0), len(s) - 1)
    return s[k]


NEIGHBOUR_CODE = ('import os, sys, time\n'
                  'os.nice(0)\n'
                  'end = time.monotonic() + float(sys.argv[1])\n'
                  'while time.monotonic() < end:\n'
                  '    pass\n')


class Neighbour:
    """Another process keeping one core busy (a plain Python busy loop at the default nice level), as a controller on
    the node's machine would. It stops by itself after ``limit_s``; ``stop()`` (or leaving the ``with``) kills it."""

    def __init__(self, limit_s: float):
        self.limit_s = limit_s
        self.proc = None

    def __enter__(self):
        self.proc = subprocess.Popen([sys.executable, '-c', NEIGHBOUR_CODE, str(self.limit_s)],
                                     stdin=subprocess.DEVNULL)
        return self

    def stop(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)

    def __exit__(self, *exc):
        self.stop()
        return False


def callback_stats(probe: dict | None, window: tuple[float, float], period_s: float = 0.001) -> dict:
    """Callback wall times (tick and input callbacks, from bench/node_probe.py) and GC pauses in ``window``
    (monotonic s): count, p99 / max ms, callbacks longer than one tick period, collections by generation."""
    if probe is None or not len(probe['cb_end']):
        return {}
    import numpy as np
    lo, hi = window
    sel = (probe['cb_end'] >= lo) & (probe['cb_end'] <= hi)
    wall, cpu, end = probe['cb_wall'][sel], probe['cb_cpu'][sel], probe['cb_end'][sel]
    gsel = (probe['gc_start'] >= lo) & (probe['gc_start'] <= hi)
    gstart, gpause, ggen = probe['gc_start'][gsel], probe['gc_pause'][gsel], probe['gc_gen'][gsel]
    out = {'callbacks': int(len(wall))}
    if len(wall):
        long_ = wall > period_s
        # a long callback "with a collection" had a GC pause start inside it
        starts = end - wall
        with_gc = 0
        for s0, e0 in zip(starts[long_], end[long_]):
            with_gc += bool(np.any((gstart >= s0) & (gstart <= e0)))
        out.update({'callback_p99_ms': round(float(np.percentile(wall, 99)) * 1e3, 4),
                    'callback_p999_ms': round(float(np.percentile(wall, 99.9)) * 1e3, 4),
                    'callback_max_ms': round(float(wall.max()) * 1e3, 4),
                    'callback_cpu_p99_ms': round(float(np.percentile(cpu, 99)) * 1e3, 4),
                    'callback_cpu_max_ms': round(float(cpu.max()) * 1e3, 4),
                    'callbacks_over_period': int(long_.sum()),
                    'callbacks_over_period_with_gc': int(with_gc)})
    if 'hk_end' in probe:
        hk = probe['hk_wall'][(probe['hk_end'] >= lo) & (probe['hk_end'] <= hi)]
        if len(hk):
            out['housekeeping_max_ms'] = round(float(hk.max()) * 1e3, 4)
            out['housekeeping_p99_ms'] = round(float(np.percentile(hk, 99)) * 1e3, 4)
    out['gc_collections'] = [int(np.sum(ggen == g)) for g in range(3)]
    out['gc_pause_max_ms'] = [round(float(gpause[ggen == g].max()) * 1e3, 4) if np.any(ggen == g) else 0.0
                              for g in range(3)]
    return out


def load_probe(path: Path):
    try:
        import numpy as np
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError):
        return None


class Spinner:
    """Spins ``self.executor`` until a condition holds (with a deadline) or for a while; shared by the benches."""

    executor = None

    def spin_until(self, predicate, timeout_s, what):
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise RuntimeError(f'timed out after {timeout_s} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.005)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=max(min(end - time.monotonic(), 0.01), 0.0))


class Bench(Spinner):
    def __init__(self, context_domain: int):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        rclpy.init(domain_id=context_domain)
        self.rclpy = rclpy
        self.WrenchStamped, self.Float64 = WrenchStamped, Float64
        self.node = rclpy.create_node('node_bench')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.pub_node = self.node.create_publisher(WrenchStamped, '/bench_node/rotor/contact_force', 10)
        self.pub_speed = self.node.create_publisher(Float64, '/bench_node/rotor/speed', 10)
        self.pub_echo = self.node.create_publisher(WrenchStamped, '/bench_echo/rotor/contact_force', 10)
        self.got_node = 0
        self.got_echo = 0
        self.diag: dict[str, str] = {}
        self.diag_count = 0
        self.diag_log: list[tuple[float, int, float]] = []   # (monotonic s, overruns, steal s) per diagnostics
        self.node.create_subscription(JointState, '/bench_node/bearing/state', self._on_node, 10)
        self.node.create_subscription(WrenchStamped, '/bench_echo/echo/contact_force', self._on_echo, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.msg = WrenchStamped()
        self._t_recv = None

    def _on_node(self, msg):
        self.got_node += 1
        self._t_recv = time.perf_counter()

    def _on_echo(self, msg):
        self.got_echo += 1
        self._t_recv = time.perf_counter()

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name == status_name('bearing_node'):
                self.diag = {kv.key: kv.value for kv in status.values}
                self.diag_count += 1
                self.diag_log.append((time.monotonic(), int(self.diag.get('overruns', 0)), steal_seconds()))

    def publish_force(self, pub, force):
        m = self.msg
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.wrench.force.x = force
        pub.publish(m)

    def fresh_diag(self, timeout_s=5.0):
        n = self.diag_count
        self.spin_until(lambda: self.diag_count > n, timeout_s, 'node diagnostics')
        return dict(self.diag)

    def set_node_parameters(self, **values):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        client = getattr(self, '_client', None)
        if client is None:
            client = self._client = self.node.create_client(SetParameters, '/bench_node/bearing_node/set_parameters')
        self.spin_until(client.service_is_ready, 10.0, 'set_parameters service')
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]))
        self.spin_until(future.done, 10.0, 'set_parameters response')
        for r in future.result().results:
            if not r.successful:
                raise RuntimeError(f'set_parameters {values}: {r.reason}')

    # --- phases ----------------------------------------------------------------------------------------------------
    def ping(self, pub, counter_name, force):
        before = getattr(self, counter_name)
        self._t_recv = None
        t0 = time.perf_counter()
        self.publish_force(pub, force)
        deadline = t0 + 1.0
        while getattr(self, counter_name) == before:
            if time.perf_counter() > deadline:
                return None
            self.executor.spin_once(timeout_sec=0.001)
        return (self._t_recv - t0) * 1e3

    def latency(self, samples: int, block: int = 50):
        node_ms, echo_ms = [], []
        warm = 100
        k = 0
        while len(node_ms) < samples + warm or len(echo_ms) < samples + warm:
            for pub, name, out in ((self.pub_node, 'got_node', node_ms), (self.pub_echo, 'got_echo', echo_ms)):
                for _ in range(block):
                    # more than 1/max_output_rate (1 ms) apart, so the node answers every ping at once
                    self.spin_for(0.0015)
                    v = self.ping(pub, name, 3000.0 + (k % 7) * 100.0)
                    k += 1
                    if v is not None:
                        out.append(v)
        return node_ms[warm:], echo_ms[warm:]

    def input_rate(self, rates, duration_s):
        best = 0.0
        details = []
        for rate in rates:
            self.spin_for(0.3)
            before = int(self.fresh_diag()['inputs_received'])
            period = 1.0 / rate
            sent = 0
            t0 = time.perf_counter()
            next_t = t0
            end = t0 + duration_s
            while True:
                now = time.perf_counter()
                if now >= end:
                    break
                if now >= next_t:
                    self.publish_force(self.pub_node, 4000.0 if (sent // 1000) % 2 else 0.0)
                    sent += 1
                    next_t += period
                    if next_t < now - 0.01:       # cannot keep up: do not build a burst
                        next_t = now
                else:
                    self.executor.spin_once(timeout_sec=0.0)
            achieved = sent / (time.perf_counter() - t0)
            self.spin_for(0.3)
            after = int(self.fresh_diag()['inputs_received'])
            received = after - before
            lost = sent - received
            details.append({'rate_hz': rate, 'achieved_hz': round(achieved, 1), 'sent': sent, 'received': received,
                            'lost': lost})
            print(f'  input {rate:>6} Hz (achieved {achieved:8.1f}): sent {sent}, received {received}, lost {lost}')
            if lost <= 0 and achieved >= 0.95 * rate:
                best = max(best, achieved)
            elif lost > 0:
                break
        return best, details

    def step_run(self, node_pid, step_rate, duration_s):
        self.set_node_parameters(step_rate=float(step_rate), publish_rate=1000.0)
        self.spin_for(0.5)
        d0 = self.fresh_diag()
        log_start = len(self.diag_log) - 1
        cpu0, wall0, steal0 = cpu_seconds(node_pid), time.monotonic(), steal_seconds()
        period = 0.001
        t0 = time.perf_counter()
        next_t = t0
        sent = 0
        while True:
            now = time.perf_counter()
            if now - t0 >= duration_s:
                break
            if now >= next_t:
                phase = (now - t0) % 1.0
                self.publish_force(self.pub_node, 4000.0 if phase < 0.5 else 0.0)
                self.pub_speed.publish(self.Float64(data=ROTOR_FOR_SYNC))
                sent += 1
                next_t += period
            else:
                self.executor.spin_once(timeout_sec=min(max(next_t - now, 0.0), 0.0005))
        cpu1, wall1, steal1 = cpu_seconds(node_pid), time.monotonic(), steal_seconds()
        d1 = self.fresh_diag()
        # overruns per interval between diagnostics (about 1 s), split by whether the host stole CPU in it
        log = self.diag_log[log_start:]
        pairs = [(b[1] - a[1], b[2] - a[2]) for a, b in zip(log, log[1:])]
        overruns_without_steal = sum(o for o, st in pairs if st <= 0.0)
        seconds_without_steal = sum(1 for o, st in pairs if st <= 0.0)
        steps = int(d1['steps']) - int(d0['steps'])
        model_s = float(d1['model_time']) - float(d0['model_time'])
        result = {'step_rate_set_hz': step_rate, 'step_rate_measured_hz': round(steps / model_s, 1) if model_s else 0.0,
                  'overruns': int(d1['overruns']) - int(d0['overruns']),
                  'late_ticks': int(d1['late_ticks']) - int(d0['late_ticks']),
                  'catchups': int(d1['catchups']) - int(d0['catchups']),
                  'max_callback_ms': float(d1['max_callback_ms']),
                  'cpu_fraction': round((cpu1 - cpu0) / (wall1 - wall0), 3), 'duration_s': round(wall1 - wall0, 1),
                  'inputs_sent_hz': round(sent / (wall1 - wall0), 1),
                  'steal_fraction': round((steal1 - steal0) / ((wall1 - wall0) * (os.cpu_count() or 1)), 4),
                  'overruns_without_steal': overruns_without_steal,
                  'intervals_without_steal': seconds_without_steal, 'intervals': len(pairs),
                  'window_monotonic_s': (wall0, wall1)}
        if 'callback_p99_ms' in d1:     # the node's own, where it has one (see bench/README.md)
            result['node_callback_p99_ms'] = float(d1['callback_p99_ms'])
        print(f"  step_rate {step_rate:>6} Hz: measured {result['step_rate_measured_hz']:.0f} Hz, "
              f"overruns {result['overruns']}, late ticks {result['late_ticks']}, catch-ups {result['catchups']}, "
              f"longest callback {result['max_callback_ms']:.1f} ms, node CPU {result['cpu_fraction']:.2f} core "
              f"over {result['duration_s']} s; host steal {100 * result['steal_fraction']:.2f} % of the CPUs, "
              f"overruns in the {seconds_without_steal} of {len(pairs)} diagnostics intervals without steal: "
              f"{overruns_without_steal}")
        return result

    def floor_run(self, floor_pid, duration_s):
        """The step run's feed (1 kHz force with the same touchdown pattern, 1 kHz speed) to the I/O floor node
        (:func:`io_floor_main`): its CPU share over the run. Its bearing/state has a reader here, as the node's has
        in the step run (``_on_node``): a writer with a matched reader delivers each sample (shared memory, the
        reliable protocol's heartbeats and acknowledgements), one without drops it at once."""
        from sensor_msgs.msg import JointState
        pub_force = self.node.create_publisher(self.WrenchStamped, '/bench_floor/rotor/contact_force', 10)
        pub_speed = self.node.create_publisher(self.Float64, '/bench_floor/rotor/speed', 10)
        state = self.node.create_subscription(JointState, '/bench_floor/bearing/state', self._on_node, 10)
        self.spin_until(lambda: pub_force.get_subscription_count() and pub_speed.get_subscription_count()
                        and state.get_publisher_count(), 60.0, 'the I/O floor node')
        self.spin_for(1.0)
        cpu0, wall0 = cpu_seconds(floor_pid), time.monotonic()
        t0 = time.perf_counter()
        next_t = t0
        while True:
            now = time.perf_counter()
            if now - t0 >= duration_s:
                break
            if now >= next_t:
                self.publish_force(pub_force, 4000.0 if (now - t0) % 1.0 < 0.5 else 0.0)
                pub_speed.publish(self.Float64(data=ROTOR_FOR_SYNC))
                next_t += 0.001
            else:
                self.executor.spin_once(timeout_sec=min(max(next_t - now, 0.0), 0.0005))
        cpu_fraction = (cpu_seconds(floor_pid) - cpu0) / (time.monotonic() - wall0)
        self.node.destroy_subscription(state)
        print(f'  I/O floor (the subscriptions and output row of the node, no model): CPU {cpu_fraction:.2f} core')
        return round(cpu_fraction, 3)

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def start_node(env: dict, bearing: str, record: bool, probe_out: Path | None = None,
               gc_options: str = '', node_params: tuple[str, ...] = ()) -> subprocess.Popen:
    """bearing_node on the bench namespace; through bench/node_probe.py (callback and GC record in ``probe_out``)
    when ``probe_out`` is given, else plain ``python -m bearing_ros.nodes.bearing_node``; ``node_params``: more
    ``NAME:=VALUE`` parameters, after the bench's own (an A/B of a setting)."""
    env = dict(env)
    if probe_out is not None:
        cmd = [sys.executable, str(Path(__file__).resolve().parent / 'node_probe.py')]
        env['BENCH_PROBE_OUT'] = str(probe_out)
        env['BENCH_PROBE_GC'] = gc_options
    else:
        cmd = [sys.executable, '-m', 'bearing_ros.nodes.bearing_node']
    return subprocess.Popen(cmd + ['--ros-args', '-r', '__ns:=/bench_node', '-p', f'bearing:={bearing}',
                                   '-p', 'input_timeout:=3600.0', '-p', f'record:={str(record).lower()}',
                                   *(arg for param in node_params for arg in ('-p', param)),
                                   '--log-level', 'warn'], env=env, stdin=subprocess.DEVNULL)


def bench_env() -> tuple[int, dict]:
    """A private ROS domain with localhost-only discovery (also set in os.environ, for this process's rclpy)."""
    domain = int(os.environ.get('BENCH_ROS_DOMAIN_ID', 60 + os.getpid() % 40))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    for name in ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER'):
        env.pop(name, None)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH', '')) if p)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    return domain, env


def stop(procs) -> None:
    for proc in procs:
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)


def run(duration_s: float = 60.0, step_rates=(5000, 10000, 20000), latency_samples: int = 2000,
        rates=(500, 1000, 2000, 5000, 10000), rate_duration_s: float = 2.0, bearing: str = 'A',
        record: bool = False, neighbour: bool = True, probe: bool = True, node_params: tuple[str, ...] = ()) -> dict:
    """Run the benchmark; returns ``{'node': {...}}``."""
    import tempfile
    domain, env = bench_env()

    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import preset
    build_map(preset(bearing))   # cold build here, not inside the measured node

    tmp = tempfile.TemporaryDirectory(prefix='node_bench_')
    probe_out = Path(tmp.name) / 'probe.npz' if probe else None
    node_proc = start_node(env, bearing, record, probe_out, node_params=node_params)
    echo_proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), '--echo-node'], env=env,
                                 stdin=subprocess.DEVNULL)
    bench = None
    try:
        bench = Bench(domain)
        bench.spin_until(lambda: bench.pub_node.get_subscription_count() and bench.pub_echo.get_subscription_count()
                         and bench.diag_count, 60.0, 'the node and the echo node')
        print(f'node_bench: domain {domain}, bearing {bearing}, python {sys.version.split()[0]}, '
              f'{os.cpu_count()} CPUs')
        bench.pub_speed.publish(bench.Float64(data=ROTOR_FOR_SYNC))
        bench.spin_for(0.1)
        node_ms, echo_ms = bench.latency(latency_samples)
        p50, p99 = percentile(node_ms, 50), percentile(node_ms, 99)
        e50, e99 = percentile(echo_ms, 50), percentile(echo_ms, 99)
        print(f'  latency node p50 {p50:.3f} ms p99 {p99:.3f} ms | echo p50 {e50:.3f} ms p99 {e99:.3f} ms | '
              f'ratio p99 {p99 / e99:.2f} ({len(node_ms)} / {len(echo_ms)} samples)')
        max_rate, rate_details = bench.input_rate(rates, rate_duration_s)
        runs = []
        for rate in step_rates:
            r = bench.step_run(node_proc.pid, rate, duration_s)
            runs.append(r)
            if r['overruns'] > 0:
                break
        loaded = None
        if neighbour:
            # the same as the first step run, while another process keeps one core busy; the latency pings too
            print('  with a neighbour process keeping one core busy:')
            with Neighbour(limit_s=duration_s + 180.0):
                bench.spin_for(1.0)
                n_ms, ne_ms = bench.latency(latency_samples)
                n99, ne99 = percentile(n_ms, 99), percentile(ne_ms, 99)
                print(f'  latency node p99 {n99:.3f} ms | echo p99 {ne99:.3f} ms | ratio p99 {n99 / ne99:.2f}')
                loaded = bench.step_run(node_proc.pid, step_rates[0], duration_s)
                loaded.update({'latency_p99_ms': round(n99, 4), 'echo_latency_p99_ms': round(ne99, 4),
                               'latency_ratio_p99': round(n99 / ne99, 3), 'neighbour': 'busy loop, 1 process'})
        stop((node_proc,))
        floor_proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), '--io-floor-node'], env=env,
                                      stdin=subprocess.DEVNULL)
        try:
            floor_cpu = bench.floor_run(floor_proc.pid, min(duration_s, 30.0))
        finally:
            stop((floor_proc,))
    finally:
        if bench is not None:
            bench.close()
        stop((node_proc, echo_proc))
    recorded = load_probe(probe_out) if probe_out is not None else None
    tmp.cleanup()
    for r in runs + ([loaded] if loaded else []):
        r.update(callback_stats(recorded, r.pop('window_monotonic_s'), 1.0 / 1000.0))
        if 'callback_p99_ms' in r:
            print(f"  step_rate {r['step_rate_set_hz']} Hz{' (neighbour)' if r is loaded else ''}: callbacks "
                  f"{r['callbacks']}, p99 {r['callback_p99_ms']:.3f} ms, max {r['callback_max_ms']:.3f} ms, "
                  f"{r['callbacks_over_period']} over 1 ms ({r['callbacks_over_period_with_gc']} with a GC pause); "
                  f"collections by generation {r['gc_collections']}, longest pause {r['gc_pause_max_ms']} ms")
    clean = [r for r in runs if r['overruns'] == 0 and r['catchups'] == 0]
    target = runs[0]

    def callback(r, key):
        # bench/node_probe.py's record, else the node's own diagnostics value where it has one
        if key in r:
            return r[key]
        return r.get('node_' + key) if key == 'callback_p99_ms' else r.get('max_callback_ms')

    result = {
        'latency_p50_ms': round(p50, 4), 'latency_p99_ms': round(p99, 4),
        'echo_latency_p50_ms': round(e50, 4), 'echo_latency_p99_ms': round(e99, 4),
        'latency_ratio_p99': round(p99 / e99, 3),
        'max_input_rate_hz': round(max_rate, 1),
        'step_rate_hz': max((r['step_rate_measured_hz'] for r in clean), default=0.0),
        'overruns': target['overruns'],
        'cpu_fraction': target['cpu_fraction'],
        'late_ticks': target['late_ticks'],
        'steal_fraction': target['steal_fraction'],
        'overruns_without_steal': target['overruns_without_steal'],
        'callback_p99_ms': callback(target, 'callback_p99_ms'),
        'callback_max_ms': callback(target, 'callback_max_ms'),
        'io_floor_cpu_fraction': floor_cpu,
        'cpu_ratio_to_io_floor': round(target['cpu_fraction'] / floor_cpu, 3) if floor_cpu > 0 else None,
        'step_runs': runs, 'input_rates': rate_details,
        'config': {'duration_s': duration_s, 'publish_rate_hz': 1000.0, 'input_rate_hz': 1000.0,
                   'bearing': bearing, 'latency_samples': latency_samples, 'record': record,
                   'callback_times': 'bench/node_probe.py' if probe else 'node diagnostics'},
    }
    if loaded is not None:
        result.update({
            'overruns_with_neighbour': loaded['overruns'],
            'steal_fraction_with_neighbour': loaded['steal_fraction'],
            'overruns_without_steal_with_neighbour': loaded['overruns_without_steal'],
            'cpu_fraction_with_neighbour': loaded['cpu_fraction'],
            'late_ticks_with_neighbour': loaded['late_ticks'],
            'latency_ratio_p99_with_neighbour': loaded['latency_ratio_p99'],
            'callback_p99_ms_with_neighbour': callback(loaded, 'callback_p99_ms'),
            'callback_max_ms_with_neighbour': callback(loaded, 'callback_max_ms'),
            'step_run_with_neighbour': loaded,
        })
    return {'node': result}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=60.0, help='seconds per step-rate run (default 60)')
    parser.add_argument('--step-rates', default='5000,10000,20000',
                        help='step rates to try, Hz, in order; stops at the first with overruns')
    parser.add_argument('--latency-samples', type=int, default=2000)
    parser.add_argument('--rates', default='500,1000,2000,5000,10000', help='input-rate ladder, Hz')
    parser.add_argument('--rate-duration', type=float, default=2.0, help='seconds per input rate')
    parser.add_argument('--bearing', default='A')
    parser.add_argument('--record', action='store_true',
                        help="leave the node's MCAP recording on (parameter record; off by default here: the "
                             'targets are for the monitor itself)')
    parser.add_argument('--no-neighbour', action='store_true',
                        help='skip the run with a neighbour process keeping one core busy')
    parser.add_argument('--no-probe', action='store_true',
                        help='run the node plain (python -m bearing_ros.nodes.bearing_node), without the callback '
                             'and GC record of bench/node_probe.py')
    parser.add_argument('--node-param', action='append', default=[], metavar='NAME:=VALUE',
                        help="another parameter of the node (repeatable), e.g. 'publish_on_input:=false' for an A/B")
    parser.add_argument('--json', help='also write the result dict to this file')
    parser.add_argument('--echo-node', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--io-floor-node', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.echo_node:
        return echo_main()
    if args.io_floor_node:
        return io_floor_main()
    result = run(args.duration, [int(x) for x in args.step_rates.split(',') if x],
                 args.latency_samples, [int(x) for x in args.rates.split(',') if x], args.rate_duration, args.bearing,
                 args.record, neighbour=not args.no_neighbour, probe=not args.no_probe,
                 node_params=tuple(args.node_param))
    flat = {f'node.{k}': v for k, v in result['node'].items() if not isinstance(v, (list, dict))}
    width = max(map(len, flat))
    for k, v in flat.items():
        print(f'{k:<{width}}  {v}')
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
