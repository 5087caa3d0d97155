"""The drop mode of ``make run`` (:mod:`bearing_ros.cli.scenario`): the rotor drop simulator, stepped in real time,
publishing into two bearing_nodes over DDS; the status line, the summary, the CSV, the figure and the recording.

The simulator (:class:`bearing_ros.rotor.DropSimulator`) is stepped a few milliseconds ahead of the wall clock and
its samples are published at their time (at ``--rate``): per plane, ``rotor/position`` (PointStamped, m),
``rotor/contact_force`` (WrenchStamped, the force on the race) and ``rotor/speed`` (Float64). Each node is a
``bearing_node`` process in its plane's namespace with that plane's bearing.
"""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
#: the outputs the driver subscribes to per node (the rest it reads from /diagnostics): two nodes publishing a dozen
#: topics each at up to max_output_rate would take the driver's Python thread from its publishing
OUTPUTS = ('race_speed', 'heat_rate', 'contact_heat_rate', 'whirl_risk', 'whirl_detected')
TEMPERATURE_KEYS = ('inner_race',)
#: the nodes' max_output_rate in the demo, Hz (the default 1000 doubles the CPU of two nodes and the driver)
DEMO_OUTPUT_RATE_HZ = 250.0
#: the simulator is stepped this far ahead of the wall clock, s
LOOKAHEAD_S = 0.01


class Plane:
    """One bearing plane of the run: its namespace, bearing, node process, publishers and what its node said."""

    def __init__(self, index, namespace, bearing, log_path):
        self.index = index
        self.namespace = namespace
        self.bearing = bearing
        self.log_path = log_path
        self.proc = None
        self.log = None
        self.rec = {k: [] for k in OUTPUTS + TEMPERATURE_KEYS}
        self.diag = {'values': {}, 'level': None, 'levels': [], 'message': ''}
        self.publishers = None


def _node_command(plane: Plane, a) -> list[str]:
    cmd = [sys.executable, '-m', 'bearing_ros.nodes.bearing_node', '--ros-args', '-r', f'__ns:={plane.namespace}',
           '-p', f'bearing:={plane.bearing.name}', '-p', f'name:={plane.bearing.name}',
           '-p', f'max_output_rate:={DEMO_OUTPUT_RATE_HZ!r}']
    if a.friction is not None:
        cmd += ['-p', f'rotor_race_friction:={float(a.friction)!r}']
    return cmd + list(a.node_arg)


def run_drop(a, env) -> int:
    import os
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    from bearing_ros.model.accel_map import build_map, is_cached
    from bearing_ros.model.parameters import preset
    from bearing_ros.rotor import PLANE_NAMESPACES, PLANES, DropSimulator, RotorParameters, load_rotor_file

    rotor = load_rotor_file(a.rotor) if a.rotor else RotorParameters()
    rotor = rotor.replace(amb_fail_time_s=a.levitated)
    bearings = [preset(a.bearing), preset(a.nde_bearing)]
    if a.friction is not None:
        bearings = [b.replace(rotor_race_friction=a.friction) for b in bearings]
    maps = []
    for b in bearings:
        t0 = time.monotonic()
        if not is_cached(b):
            print(f'bearing {b.name}: building its acceleration map (once; 10-60 s) ...', flush=True)
        maps.append(build_map(b))
        if time.monotonic() - t0 > 1.0:
            print(f'  map of bearing {b.name} ready in {time.monotonic() - t0:.1f} s', flush=True)
    print('loading the compiled drop model (the first run after a change compiles it, about a minute) ...',
          flush=True)
    t0 = time.monotonic()
    sim = DropSimulator(rotor, bearings, a.speed, maps=maps)
    sim.load_compiled()
    print(f'  ready in {time.monotonic() - t0:.1f} s', flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    planes = [Plane(i, ns, b, out.with_name(f'{out.stem}_node{ns.replace("/", "_")}.log'))
              for i, (ns, b) in enumerate(zip(PLANE_NAMESPACES, sim.bearings))]
    for plane in planes:
        print(f'starting bearing_node in {plane.namespace} (bearing {plane.bearing.name}) on ROS_DOMAIN_ID '
              f'{env["ROS_DOMAIN_ID"]} (log {plane.log_path})', flush=True)
        plane.log = open(plane.log_path, 'w')
        plane.proc = subprocess.Popen(_node_command(plane, a), env=env, stdout=plane.log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL)
    try:
        return _drive(a, sim, planes, out, PLANES)
    finally:
        for plane in planes:
            if plane.proc.poll() is None:
                plane.proc.kill()
                plane.proc.wait(timeout=10)
            plane.log.close()


def _drive(a, sim, planes, out, plane_names) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import Bool, Float64

    from bearing_ros.monitor import status_name
    from bearing_ros.rotor.recording import write_drop_bag

    rclpy.init()
    node = rclpy.create_node('drop_simulator')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    clock = {'t0': None}

    def now():
        return time.monotonic() - clock['t0'] if clock['t0'] is not None else -1.0

    name = status_name('bearing_node')
    by_hardware = {plane.bearing.name: plane for plane in planes}

    def on_diag(msg):
        for s in msg.status:
            plane = by_hardware.get(s.hardware_id)
            if s.name == name and plane is not None:
                plane.diag['values'] = {kv.key: kv.value for kv in s.values}
                plane.diag['level'] = s.level[0] if isinstance(s.level, bytes) else int(s.level)
                plane.diag['message'] = s.message
                plane.diag['levels'].append((now(), plane.diag['level'], s.message))

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    for plane in planes:
        ns = plane.namespace
        for key in OUTPUTS:
            msg_type = Bool if key in ('whirl_risk', 'whirl_detected') else Float64
            node.create_subscription(msg_type, f'{ns}/bearing/{key}',
                                     lambda m, rec=plane.rec[key]: rec.append((now(), m.data)), 1000)
        for key in TEMPERATURE_KEYS:          # degrees Celsius, as sensor_msgs/Temperature defines
            node.create_subscription(Temperature, f'{ns}/bearing/temperature/{key}',
                                     lambda m, rec=plane.rec[key]: rec.append((now(), m.temperature)), 1000)
        plane.publishers = (node.create_publisher(PointStamped, f'{ns}/rotor/position', 10),
                            node.create_publisher(WrenchStamped, f'{ns}/rotor/contact_force', 10),
                            node.create_publisher(Float64, f'{ns}/rotor/speed', 10))
    spinner = threading.Thread(target=executor.spin, name='drop_simulator', daemon=True)
    spinner.start()
    messages = [(PointStamped(), WrenchStamped(), Float64()) for _ in planes]
    for plane, (position, force, _speed) in zip(planes, messages):
        position.header.frame_id = force.header.frame_id = f'{plane_names[plane.index]}_bearing'

    def publish(x, y, fx, fy, speed):
        stamp = node.get_clock().now().to_msg()
        for plane, (position, force, spin) in zip(planes, messages):
            p = plane.index
            position.header.stamp = force.header.stamp = stamp
            position.point.x, position.point.y = float(x[p]), float(y[p])
            force.wrench.force.x, force.wrench.force.y = float(fx[p]), float(fy[p])
            spin.data = float(speed)
            for publisher, msg in zip(plane.publishers, (position, force, spin)):
                publisher.publish(msg)

    def wait_until(pred, timeout, what):
        deadline = time.monotonic() + timeout
        while not pred():
            for plane in planes:
                if plane.proc.poll() is not None:
                    raise RuntimeError(f'bearing_node in {plane.namespace} exited with {plane.proc.returncode} '
                                       f'(see {plane.log_path})')
            if time.monotonic() > deadline:
                raise RuntimeError(f'timed out after {timeout:g} s waiting for {what}')
            publish((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), sim.spin_speed_rad_s)
            time.sleep(0.01)

    code = 0
    try:
        wait_until(lambda: all(pub.get_subscription_count() for plane in planes for pub in plane.publishers[1:])
                   and all(plane.diag['level'] is not None for plane in planes), 120.0, 'both nodes to come up')
        wait_until(lambda: all(plane.diag['values'].get('input_fault') == 'none'
                               and int(plane.diag['values'].get('inputs_received', 0)) > 0 for plane in planes),
                   10.0, 'the inputs to reach the nodes')
        end = sim.rotor.amb_fail_time_s + a.drop_duration
        print(f'rotor drop: {sim.rotor.name} rotor from {sim.spin_speed_rad_s:g} rad/s, AMBs fail at '
              f't = {sim.rotor.amb_fail_time_s:g} s; ' + ', '.join(
                  f'{p.namespace} bearing {p.bearing.name} (mu {p.bearing.rotor_race_friction:g})' for p in planes),
              flush=True)
        tty = sys.stdout.isatty()
        period = 1.0 / a.rate
        pending = None
        last = {'w': (0.0, 0.0), 'published': 0}
        next_pub = 0.0
        next_print = 0.0
        clock['t0'] = time.monotonic()
        while True:
            t = now()
            if t >= end:
                break
            if sim.time_s < min(t + LOOKAHEAD_S, end):
                chunk = sim.run_until(min(t + LOOKAHEAD_S, end))
                pending = chunk if pending is None else {k: _concat(pending[k], chunk[k]) for k in chunk}
            if pending is not None and t >= next_pub:
                i = int(_searchsorted(pending['time_s'], t))
                i = max(min(i, len(pending['time_s']) - 1), 0)
                sample = {k: v[i] for k, v in pending.items()}
                fx, fy = _force_xy(sample)
                last['w'] = sample['contact_force_n']
                publish(sample['position_x_m'], sample['position_y_m'], fx, fy, sample['spin_speed_rad_s'])
                last['published'] += 1
                pending = {k: v[i:] for k, v in pending.items()}
                next_pub += period
                if next_pub < t - 0.05:
                    next_pub = t
            if t >= next_print:
                next_print += 0.05 if tty else 0.1
                line = _status_line(t, last['w'], planes)
                print(('\r' + line + '  ') if tty else line, end='' if tty else '\n', flush=True)
            time.sleep(max(min(next_pub - now(), 0.002), 0.0))
        # each node's state at the end: its next /diagnostics (at most diagnostic_period away) after the last input
        counts = [len(p.diag['levels']) for p in planes]
        deadline = time.monotonic() + 2.5
        while any(len(p.diag['levels']) == n for p, n in zip(planes, counts)) and time.monotonic() < deadline:
            time.sleep(0.005)
        states = [dict(p.diag['values'], time_s=now()) for p in planes]
        if tty:
            print()
        for plane in planes:
            plane.proc.send_signal(signal.SIGINT)
        node_codes = []
        for plane in planes:
            try:
                node_codes.append(plane.proc.wait(timeout=15))
            except subprocess.TimeoutExpired:
                plane.proc.kill()
                node_codes.append(plane.proc.wait())
        result = sim.result()
        text, finite_ok = _summary(result, planes, states, node_codes)
        print(text, flush=True)
        print(f'  published        {last["published"]} samples to each node in {end:.2f} s ({a.rate:g} Hz asked: '
              f'{last["published"] / (end * a.rate):.0%})', flush=True)
        csv_path = Path(a.csv) if a.csv else out.with_suffix('.csv')
        _write_csv(csv_path, planes)
        bag = write_drop_bag(result, out.with_name(out.stem + '_recording'), a.rate)
        (out.with_name(out.stem + '_summary.json')).write_text(json.dumps(result.summary(), indent=2) + '\n')
        print(f'  data: {csv_path}; the simulator\'s recording: {bag}/ (bearing_replay --offline {bag} '
              f'--namespace {planes[0].namespace})')
        if not a.no_plot:
            from bearing_ros.figures.drop import fig_drop
            fig_drop(result, out, live={p.index: {'race_speed': p.rec['race_speed'], 'whirl_risk': p.rec['whirl_risk']}
                                        for p in planes})
            print(f'  figure: {out}')
        if any(c != 0 for c in node_codes) or not finite_ok:
            code = 1
    except RuntimeError as exc:
        print(f'\nbearing_scenario: error: {exc}', file=sys.stderr)
        code = 1
    finally:
        executor.shutdown(timeout_sec=1.0)
        spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def _concat(a, b):
    import numpy as np
    return np.concatenate([a, b])


def _searchsorted(times, t):
    import numpy as np
    return np.searchsorted(times, t, side='right') - 1


def _force_xy(sample):
    """The force of the journal on each race in one sample: W along the contact normal (r - u) / |r - u|."""
    import numpy as np
    rx = sample['position_x_m'] - sample['housing_x_m']
    ry = sample['position_y_m'] - sample['housing_y_m']
    dist = np.hypot(rx, ry)
    w = sample['contact_force_n']
    safe = np.where(dist > 0.0, dist, 1.0)
    return w * rx / safe, w * ry / safe


def _last(series, default=math.nan):
    return series[-1][1] if series else default


def _status_line(t, forces, planes) -> str:
    parts = [f't={t:6.3f} s']
    for plane in planes:
        risk = _last(plane.rec['whirl_risk'], False)
        parts.append(f'{plane.namespace} {plane.bearing.name}: W={float(forces[plane.index]):6.0f} N '
                     f'race={_last(plane.rec["race_speed"]):6.0f} rad/s '
                     f'inner={_last(plane.rec["inner_race"]):4.0f} C risk={"YES" if risk else "no ":<3} '
                     f'[{LEVELS.get(plane.diag["level"], "?")}]')
    return '  '.join(parts)


def _summary(result, planes, states, node_codes) -> tuple[str, bool]:
    """What each node said beside what the simulator knows."""
    summary = result.summary()
    fail = result.rotor.amb_fail_time_s
    finite_ok = all(math.isfinite(x) for p in planes for k in ('race_speed', 'heat_rate', 'contact_heat_rate')
                    for _, x in p.rec[k])
    finite_ok = finite_ok and all(p.rec['race_speed'] for p in planes)
    e = summary['energy']
    lines = ['', f'summary: drop of the {result.rotor.name} rotor from {result.spin_speed_rad_s:g} rad/s, AMBs off at '
                 f't = {fail:g} s; first contact {1e3 * (summary["first_contact_s"] - fail):.1f} ms later'
             if summary['first_contact_s'] is not None else 'summary: no contact']
    for plane, state, node_code in zip(planes, states, node_codes):
        truth = summary['planes'][('drive_end', 'non_drive_end')[plane.index]]
        risk_on = next((t for t, r in plane.rec['whirl_risk'] if r), None)
        speeds = plane.rec['race_speed']
        sync_truth = (f'reached sync {truth["first_sync_s"] - fail:.3f} s after the failure'
                      if truth['reached_sync'] else 'no sync')
        whirl = (f'backward whirl from {truth["backward_whirl_onset_s"] - fail:.3f} s at '
                 f'{truth["backward_whirl_speed_rad_s"]:.0f} rad/s' if truth['backward_whirl']
                 else 'no sustained backward whirl')
        warned = 'never raised' if risk_on is None else f'raised {risk_on - fail:.3f} s after the failure'
        if risk_on is not None and truth['backward_whirl']:
            warned += f' ({truth["backward_whirl_onset_s"] - risk_on:+.3f} s before the whirl)'
        worst = max((lv for t, lv, _m in plane.diag['levels'] if t >= 0), default=0)
        peaks = {key: max((x for _, x in plane.rec[key]), default=math.nan) for key in TEMPERATURE_KEYS}
        lines += [f'  {plane.namespace} (bearing {plane.bearing.name}, {truth["bounces"]} bounces, peak '
                  f'{truth["peak_contact_force_n"] / 1e3:.1f} kN)',
                  f'    simulator      {sync_truth}; {whirl}; race {truth["final_race_speed_rad_s"]:.0f} rad/s at '
                  f'the end; inner race up to {truth["peak_temperature_k"]["inner_race"] - 273.15:.0f} C',
                  f'    bearing_node   race {_last(speeds):.0f} rad/s at the end; whirl risk {warned}; heat '
                  f'{float(state.get("heat_energy", "nan")) / 1e3:.2f} kJ inside, '
                  f'{float(state.get("contact_heat_energy", "nan")) / 1e3:.2f} kJ at the contact; inner race up to '
                  f'{peaks["inner_race"]:.0f} C',
                  f'    diagnostics    worst {LEVELS.get(worst, worst)}; last {LEVELS.get(plane.diag["level"])}: '
                  f'{plane.diag["message"]}; overruns {state.get("overruns")}, inputs {state.get("inputs_received")} '
                  f'({state.get("inputs_rejected")} rejected), exit code {node_code}'
                  + ('' if finite_ok else ', NON-FINITE OUTPUT')]
    lines.append(f'  energy           rotor lost {e["rotor_loss_j"] / 1e3:.2f} kJ: bearings '
                 f'{e["bearing_heat_j"] / 1e3:.2f} kJ, contacts {e["contact_heat_j"] / 1e3:.2f} kJ, races '
                 f'{e["race_kinetic_j"] / 1e3:.2f} kJ, '
                 f'dampers {e["damping_j"]:.1f} J (balance {100 * e["relative_residual"]:+.3f} %)')
    return '\n'.join(lines), finite_ok


def _write_csv(path: Path, planes) -> None:
    """One row per received sample: topic (resolved), time since the start of the drop (s), value."""
    import csv
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['topic', 'time_s', 'value'])
        for plane in planes:
            for key, series in plane.rec.items():
                topic = f'{plane.namespace}/bearing/' + (f'temperature/{key}' if key in TEMPERATURE_KEYS else key)
                for t, x in series:
                    w.writerow([topic, f'{t:.6f}', f'{float(x):.9g}'])
            for t, level, _message in plane.diag['levels']:
                w.writerow([f'{plane.namespace}/diagnostics/level', f'{t:.6f}', str(level)])
