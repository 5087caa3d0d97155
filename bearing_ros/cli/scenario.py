"""``make run``: a rotor drop onto its two auxiliary bearings, each watched by a bearing_node, over real ROS 2 topics.

``--mode drop`` (the default): the rotor drop simulator (:mod:`bearing_ros.rotor`) runs in real time and publishes
each bearing plane's inputs (``rotor/position``, ``rotor/contact_force``, ``rotor/speed``) into a bearing_node in
its namespace, ``/drive_end`` and ``/non_drive_end``. The rotor levitates for ``--levitated`` s, the AMBs fail, the
rotor falls, bounces, rubs and may whirl backwards for ``--drop-duration`` s. A live status line shows both
bearings; then a summary puts what each node said (race speed, whirl risk, heat, temperatures, levels) beside what
the simulator knows (sync, backward whirl onset, energies); a PNG of the drop (orbits, forces, speeds with the
nodes' race speeds and whirl risk, whirl speeds, temperatures), a CSV and the drop recording are written beside it.

    python -m bearing_ros.cli.scenario [--rotor config/rotor_example.yaml] [--bearing A] [--nde-bearing C]
        [--speed 3065.7] [--friction 0.1] [--drop-duration 1.0] [--out runs/drop.png]

``--mode step``: the scripted touchdown of one bearing_node in ``--namespace`` (default ``/touchdown``): the force
of the contact is typed in, not simulated:

    0 .. free           rotor spinning at the speed for Omega_sync, not touching (W = 0)
    free .. +impact     the drop: an impact spike (half sine, peak --impact N, --impact-duration s)
    .. + contact        sustained contact at --force N
    then --after s      lift-off (W = 0): the race coasts down

    python -m bearing_ros.cli.scenario --mode step [--bearing A|B|C|D | --params-file config/bearing_c.yaml]
        [--force 4000] [--sync-speed 3000] [--out runs/touchdown.png]

The nodes run on a private domain with localhost-only discovery unless ROS_DOMAIN_ID is set. Exit status 0 when the
run completed (whatever the bearings did), 1 when a node failed or an output was not finite.
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
TEMPERATURE_KEYS = ('journal', 'inner_race', 'balls', 'outer_race')


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog='bearing_scenario', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split('\n\n', 1)[1])
    p.add_argument('--mode', choices=('drop', 'step'), default='drop',
                   help='drop: the rotor drop simulator into two nodes (default); step: the scripted touchdown')
    p.add_argument('--bearing', default='A', help='preset A-D (default A): the drive-end bearing of the drop, the '
                   'bearing of the step; ignored with --params-file')
    p.add_argument('--rate', type=float, default=1000.0, help='input publish rate, Hz (default 1000)')
    p.add_argument('--out', default=None, help='PNG of the run (default runs/drop.png, runs/touchdown.png for step)')
    p.add_argument('--csv', default=None, help='CSV of the run (default: the PNG path with .csv)')
    p.add_argument('--no-plot', action='store_true', help='skip the PNG')
    p.add_argument('--node-arg', action='append', default=[], metavar='ARG',
                   help='extra --ros-args argument for the nodes, e.g. --node-arg=-p --node-arg=step_rate:=10000.0')
    d = p.add_argument_group('drop (--mode drop)')
    d.add_argument('--rotor', default=None, help='a rotor file (default: the example rotor, config/rotor_example.yaml)')
    d.add_argument('--nde-bearing', default='C', help='preset A-D of the non-drive end (default C)')
    d.add_argument('--speed', type=float, default=3065.7, help='rotor speed when the AMBs fail, rad/s (default '
                   '3065.7: Omega_sync 3000 rad/s)')
    d.add_argument('--friction', type=float, default=None, help='rotor-race friction of both bearings (default: '
                   "each bearing's own, 0.1)")
    d.add_argument('--levitated', type=float, default=0.3, help='time the AMBs hold the rotor before they fail, s '
                   '(default 0.3)')
    d.add_argument('--drop-duration', type=float, default=1.0, help='simulated time after the failure, s (default 1)')
    t = p.add_argument_group('step (--mode step)')
    t.add_argument('--params-file', help='a bearing_node params file, e.g. config/bearing_c.yaml')
    t.add_argument('--force', type=float, default=4000.0, help='sustained contact force W, N (default 4000)')
    t.add_argument('--sync-speed', type=float, default=3000.0,
                   help='Omega_sync, rad/s (default 3000): the rotor spins at sync * (R - d) / rotor_radius')
    t.add_argument('--free', type=float, default=0.2, help='time before the impact, s (default 0.2)')
    t.add_argument('--impact', type=float, default=12000.0, help='impact peak force, N (default 12000)')
    t.add_argument('--impact-duration', type=float, default=0.005, help='impact duration, s (default 0.005)')
    t.add_argument('--contact', type=float, default=0.6, help='sustained contact after the impact, s (default 0.6)')
    t.add_argument('--after', type=float, default=0.5, help='time after lift-off, s (default 0.5)')
    t.add_argument('--namespace', default='/touchdown', help='namespace of the node (default /touchdown)')
    a = p.parse_args(argv)
    if a.out is None:
        a.out = 'runs/drop.png' if a.mode == 'drop' else 'runs/touchdown.png'
    for name in ('rate', 'speed', 'levitated', 'drop_duration'):
        value = getattr(a, name)
        if not (math.isfinite(value) and value >= 0.0 and (value > 0.0 or name in ('speed', 'levitated'))):
            p.error(f"--{name.replace('_', '-')} {value:g}: allowed a finite number > 0")
    if a.friction is not None and not 0.0 < a.friction <= 1.0:
        p.error(f'--friction {a.friction:g}: allowed (0, 1]')
    return a


class Scenario:
    """W(t) of the touchdown, N."""

    def __init__(self, a: argparse.Namespace):
        self.free, self.impact, self.impact_s = a.free, a.impact, a.impact_duration
        self.contact_start = a.free
        self.lift_off = a.free + a.impact_duration + a.contact
        self.end = self.lift_off + a.after
        self.force = a.force

    def force_at(self, t: float) -> float:
        if t < self.free or t >= self.lift_off:
            return 0.0
        if t < self.free + self.impact_s:
            x = (t - self.free) / self.impact_s
            return max(self.force, self.impact * math.sin(math.pi * x))
        return self.force

    def phase(self, t: float) -> str:
        if t < self.free:
            return 'free'
        if t < self.free + self.impact_s:
            return 'impact'
        if t < self.lift_off:
            return 'contact'
        return 'lift-off'


def _ros_env() -> dict[str, str]:
    """os.environ for the demo: a private domain (unless ROS_DOMAIN_ID is set), localhost-only discovery."""
    env = dict(os.environ)
    if 'ROS_DOMAIN_ID' not in env:
        env['ROS_DOMAIN_ID'] = str(1 + (os.getpid() * 37) % 101)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    repo = str(Path(__file__).resolve().parents[2])
    env['PYTHONPATH'] = os.pathsep.join(p for p in (repo, env.get('PYTHONPATH', '')) if p)
    return env


def run(a: argparse.Namespace) -> int:
    if a.mode == 'drop':
        from bearing_ros.model.parameters import preset
        from .drop_scenario import run_drop
        code = run_drop(a, _ros_env())
        cache_offline_loop(preset(a.bearing))
        return code
    env = _ros_env()
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import load_params_file, preset

    params = load_params_file(a.params_file) if a.params_file else preset(a.bearing)
    t_build = time.monotonic()
    print(f'bearing {params.name}: loading the acceleration map (the first run builds it, 10-60 s) ...', flush=True)
    build_map(params)
    print(f'  map ready in {time.monotonic() - t_build:.1f} s', flush=True)
    rotor_speed = a.sync_speed * params.bore_radius_m / params.rotor_radius_m
    scenario = Scenario(a)

    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    log_path = out.with_name(out.stem + '_node.log')
    ns = '/' + a.namespace.strip('/')
    cmd = [sys.executable, '-m', 'bearing_ros.nodes.bearing_node', '--ros-args', '-r', f'__ns:={ns}']
    cmd += ['--params-file', a.params_file] if a.params_file else ['-p', f'bearing:={a.bearing}']
    cmd += a.node_arg
    print(f'starting bearing_node in {ns} on ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]} (log {log_path})', flush=True)
    log = open(log_path, 'w')
    node_proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        code = _drive(a, params, scenario, rotor_speed, ns, node_proc, log_path, out)
    finally:
        if node_proc.poll() is None:
            node_proc.kill()
            node_proc.wait(timeout=10)
        log.close()
    cache_offline_loop(params)
    return code


def cache_offline_loop(params) -> None:
    """After the run: the offline replay's compiled loop into the disk cache too (the node compiled its own), so
    that the first ``bearing_replay --offline`` compiles nothing. Not before the run: loading it in a process
    beside the starting node left the node's first outputs of a touchdown 0.3 s late (3 runs in 4)."""
    from bearing_ros.monitor.monitor import cache_compiled_loops
    t0 = time.monotonic()
    print('caching the compiled loop of bearing_replay --offline (the first run compiles it) ...', flush=True)
    cache_compiled_loops(params)
    print(f'  done in {time.monotonic() - t0:.1f} s', flush=True)


def _drive(a, params, scenario, rotor_speed, ns, node_proc, log_path, out) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import Bool, Float64

    import threading

    rclpy.init()
    node = rclpy.create_node('touchdown_driver')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    rec: dict[str, list] = {k: [] for k in ('race_speed', 'heat_rate', 'contact_heat_rate', 'whirl_risk',
                                            'internal_clearance', *TEMPERATURE_KEYS)}
    diag: dict = {'values': {}, 'level': None, 'levels': [], 'message': ''}
    clock = {'t0': None}

    def now():
        return time.monotonic() - clock['t0'] if clock['t0'] is not None else -1.0

    def recorder(key):
        return lambda m: rec[key].append((now(), m.data))

    for key, msg_type in (('race_speed', Float64), ('heat_rate', Float64), ('contact_heat_rate', Float64),
                          ('whirl_risk', Bool), ('internal_clearance', Float64)):
        node.create_subscription(msg_type, f'{ns}/bearing/{key}', recorder(key), 1000)
    for key in TEMPERATURE_KEYS:          # degrees Celsius, as sensor_msgs/Temperature defines
        node.create_subscription(Temperature, f'{ns}/bearing/temperature/{key}',
                                 lambda m, key=key: rec[key].append((now(), m.temperature)), 1000)
    from bearing_ros.monitor import status_name
    name = status_name('bearing_node')

    def on_diag(msg):
        for s in msg.status:
            if s.name == name:
                diag['values'] = {kv.key: kv.value for kv in s.values}
                diag['level'] = s.level[0] if isinstance(s.level, bytes) else int(s.level)
                diag['message'] = s.message
                diag['levels'].append((now(), diag['level'], s.message))

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    pub_force = node.create_publisher(WrenchStamped, f'{ns}/rotor/contact_force', 10)
    pub_speed = node.create_publisher(Float64, f'{ns}/rotor/speed', 10)
    force_msg = WrenchStamped()
    speed_msg = Float64(data=rotor_speed)
    # the subscriptions are served by their own thread, so that the status line and the summary show the node's
    # latest state whatever the publishing loop is doing
    spinner = threading.Thread(target=executor.spin, name='touchdown_driver', daemon=True)
    spinner.start()

    def publish(w):
        force_msg.header.stamp = node.get_clock().now().to_msg()
        force_msg.wrench.force.x = w
        pub_force.publish(force_msg)
        pub_speed.publish(speed_msg)

    def wait_until(pred, timeout, what):
        deadline = time.monotonic() + timeout
        while not pred():
            if node_proc.poll() is not None:
                raise RuntimeError(f'bearing_node exited with {node_proc.returncode} (see {log_path})')
            if time.monotonic() > deadline:
                raise RuntimeError(f'timed out after {timeout:g} s waiting for {what} (see {log_path})')
            publish(0.0)
            time.sleep(0.01)

    code = 0
    sent: list[tuple[float, float]] = []
    try:
        wait_until(lambda: pub_force.get_subscription_count() and pub_speed.get_subscription_count()
                   and diag['level'] is not None, 120.0, 'bearing_node to come up')
        # and its per-input outputs to reach us: each topic matches on its own, and /diagnostics matching first
        # left the race speed of the first 0.3 s of a run unseen (1 run in 6 on a busy machine)
        wait_until(lambda: diag['values'].get('input_fault') == 'none'
                   and int(diag['values'].get('inputs_received', 0)) > 0 and rec['race_speed'] and rec['heat_rate'],
                   10.0, 'the inputs to reach the node and its outputs to reach us')
        tty = sys.stdout.isatty()
        print(f'touchdown of bearing {params.name}: W = {a.force:g} N after a {a.impact:g} N impact at '
              f't = {scenario.free:g} s, lift-off at {scenario.lift_off:g} s; Omega_sync = {a.sync_speed:g} rad/s '
              f'(rotor {rotor_speed:.1f} rad/s)', flush=True)
        period = 1.0 / a.rate
        clock['t0'] = time.monotonic()
        next_pub = 0.0
        next_print = 0.0
        while True:
            t = now()
            if t >= scenario.end:
                break
            if t >= next_pub:
                w = scenario.force_at(t)
                publish(w)
                sent.append((t, w))
                next_pub += period
                if next_pub < t - 0.05:
                    next_pub = t
            if t >= next_print:
                next_print += 0.05 if tty else 0.1
                line = _status_line(t, scenario, sent, rec, diag)
                print(('\r' + line + '  ') if tty else line, end='' if tty else '\n', flush=True)
            time.sleep(max(min(next_pub - now(), 0.002), 0.0))
        # the node's state at the end: its next /diagnostics (at most diagnostic_period away) after the last input
        n_diag = len(diag['levels'])
        deadline = time.monotonic() + 2.5
        while len(diag['levels']) == n_diag and time.monotonic() < deadline:
            time.sleep(0.005)
        node_state = dict(diag['values'], time_s=now())
        if tty:
            print()
        node_proc.send_signal(signal.SIGINT)
        try:
            node_code = node_proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            node_proc.kill()
            node_code = node_proc.wait()
        summary, finite_ok = _summary(params, scenario, sent, rec, diag, node_state, a, node_code)
        print(summary, flush=True)
        csv_path = Path(a.csv) if a.csv else out.with_suffix('.csv')
        _write_csv(csv_path, sent, rec, diag)
        print(f'  data: {csv_path}')
        if not a.no_plot:
            _plot(out, params, scenario, sent, rec, diag, a)
            print(f'  figure: {out}')
        if node_code != 0 or not finite_ok:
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


def _last(series, default=math.nan):
    return series[-1][1] if series else default


def _status_line(t, scenario, sent, rec, diag) -> str:
    v = diag['values']
    risk = _last(rec['whirl_risk'], False)
    level = LEVELS.get(diag['level'], '?')
    return (f't={t:6.3f} s  {scenario.phase(t):<8}  W={_last(sent, 0.0):7.0f} N  race={_last(rec["race_speed"]):7.1f} '
            f'rad/s  sync={float(v.get("sync_speed", "nan")):6.1f} rad/s  heat={_last(rec["heat_rate"]) / 1e3:6.2f} kW'
            f'  inner race={_last(rec["inner_race"]):5.0f} C  balls={_last(rec["balls"]):5.0f} C'
            f'  risk={"YES" if risk else "no ":<3}  [{level}]')


def _summary(params, scenario, sent, rec, diag, node_state, a, node_code) -> tuple[str, bool]:
    """The summary: the race and whirl risk from the output topics, the energies and counters from the node's
    last /diagnostics (``node_state``, received after the end of the scenario at ``node_state['time_s']``)."""
    speeds = rec['race_speed']
    sync = a.sync_speed
    finite_ok = all(math.isfinite(x) for k in ('race_speed', 'heat_rate', 'contact_heat_rate') for _, x in rec[k])
    during = [(t, w) for t, w in speeds if scenario.contact_start <= t <= scenario.lift_off]
    reached = next((t for t, w in during if w >= 0.98 * sync), None)
    at_lift = max((x for x in speeds if x[0] <= scenario.lift_off), default=(math.nan, math.nan), key=lambda x: x[0])
    final = _last([x for x in speeds if x[0] <= scenario.end])
    onset = next((t for t, r in rec['whirl_risk'] if r and t >= scenario.contact_start), None)
    cleared = next((t for t, r in rec['whirl_risk'] if not r and onset is not None and t > onset), None)
    peak_heat = max((x for _, x in rec['heat_rate']), default=math.nan)
    peak_contact = max((x for _, x in rec['contact_heat_rate']), default=math.nan)
    v = node_state
    worst = max((lv for t, lv, _m in diag['levels'] if t >= 0), default=0)
    # the reasons at the worst level, each once (its last wording: the numbers in it change as the run goes on)
    reasons: dict[str, str] = {}
    for t, lv, message in diag['levels']:
        if t >= 0 and lv == worst:
            for part in message.split('; '):
                reasons[re.sub(r'[-\d.]+', '#', part)] = part
    messages = list(reasons.values())
    lines = ['', f'summary: touchdown of bearing {params.name} ({params.ball_count} balls, '
                 f'{"separator" if params.has_separator else "full complement"}, {params.traction_model})',
             f'  contact          {a.force:g} N from t = {scenario.contact_start:g} s to {scenario.lift_off:g} s '
             f'(impact {a.impact:g} N), Omega_sync {sync:g} rad/s']
    if reached is not None:
        lines.append(f'  race             reached sync (within 2 %) {reached - scenario.contact_start:.3f} s after '
                     f'contact')
    else:
        lines.append(f'  race             did not reach sync: {at_lift[1]:.0f} rad/s at lift-off '
                     f'({at_lift[1] / sync:.0%} of sync)')
    lines.append(f'  after lift-off   coasting, {final:.0f} rad/s at t = {scenario.end:g} s')
    if onset is not None:
        lines.append(f'  whirl risk       raised {onset - scenario.contact_start:.3f} s after contact'
                     + (f', cleared at t = {cleared:.3f} s' if cleared else ', still raised at the end'))
    else:
        lines.append('  whirl risk       never raised')
    lines.append(f'  heat             peak {peak_heat / 1e3:.2f} kW inside the bearing, {peak_contact / 1e3:.2f} kW at '
                 f'the rotor-race contact; energy {float(v.get("heat_energy", "nan")) / 1e3:.3f} kJ inside, '
                 f'{float(v.get("contact_heat_energy", "nan")) / 1e3:.3f} kJ at the contact '
                 f'(node, t = {v["time_s"]:.2f} s)')
    peaks = {key: max((x for _, x in rec[key]), default=math.nan) for key in TEMPERATURE_KEYS}
    clearance = min((x for _, x in rec['internal_clearance']), default=math.nan)
    lines.append('  temperatures     peak ' + ', '.join(f'{key.replace("_", " ")} {peaks[key]:.0f} C'
                                                        for key in TEMPERATURE_KEYS)
                 + f'; internal clearance down to {clearance * 1e6:.1f} um')
    lines.append(f'  diagnostics      worst level {LEVELS.get(worst, worst)}: {"; ".join(messages) or "-"}')
    lines.append(f'  last level       {LEVELS.get(diag["level"], diag["level"])}: {diag["message"]}')
    lines.append(f'  node             overruns {v.get("overruns")}, late ticks {v.get("late_ticks")}, '
                 f'inputs {v.get("inputs_received")} ({v.get("inputs_rejected")} rejected), exit code {node_code}'
                 + ('' if finite_ok else ', NON-FINITE OUTPUT'))
    return '\n'.join(lines), finite_ok


def _write_csv(path: Path, sent, rec, diag) -> None:
    """One row per received sample: topic, time since the start of the scenario (s), value; the diagnostics level
    as topic ``diagnostics/level``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['topic', 'time_s', 'value'])
        for t, x in sent:
            w.writerow(['rotor/contact_force', f'{t:.6f}', f'{x:.6g}'])
        for key, series in rec.items():
            for t, x in series:
                w.writerow([f'bearing/{key}', f'{t:.6f}', f'{float(x):.9g}'])
        for t, level, _message in diag['levels']:
            w.writerow(['diagnostics/level', f'{t:.6f}', str(level)])


def _plot(path: Path, params, scenario, sent, rec, diag, a) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
    ax_w, ax_s, ax_q, ax_t = axes
    ts = [t for t, _ in sent]
    ax_w.plot(ts, [w / 1e3 for _, w in sent], color='k', lw=1.2)
    ax_w.set_ylabel('contact force W, kN')
    ax_w.set_title(f'Touchdown of bearing {params.name} through bearing_node '
                   f'(W = {a.force:g} N, $\\Omega_{{sync}}$ = {a.sync_speed:g} rad/s)')
    sp = rec['race_speed']
    ax_s.plot([t for t, _ in sp], [x for _, x in sp], color='tab:blue', lw=1.5, label='race speed')
    ax_s.axhline(a.sync_speed, color='tab:green', ls='--', lw=1, label=r'$\Omega_{sync}$')
    # whirl risk as shaded spans
    spans, start = [], None
    for t, r in rec['whirl_risk']:
        if r and start is None:
            start = t
        elif not r and start is not None:
            spans.append((start, t))
            start = None
    if start is not None:
        spans.append((start, scenario.end))
    for i, (t0, t1) in enumerate(spans):
        for ax in axes:
            ax.axvspan(t0, t1, color='tab:red', alpha=0.12, lw=0, label='whirl risk' if (ax is ax_s and i == 0)
                       else None)
    ax_s.set_ylabel('speed, rad/s')
    ax_s.legend(loc='lower right')
    for key, color, label in (('heat_rate', 'tab:orange', 'inside the bearing'),
                              ('contact_heat_rate', 'tab:purple', 'rotor-race contact')):
        series = rec[key]
        ax_q.plot([t for t, _ in series], [x / 1e3 for _, x in series], color=color, lw=1.3, label=label)
    ax_q.set_ylabel('heat rate, kW')
    ax_q.legend(loc='upper right')
    for key in TEMPERATURE_KEYS:
        series = rec[key]
        ax_t.plot([t for t, _ in series], [x for _, x in series], lw=1.3, label=key.replace('_', ' '))
    ax_t.set_ylabel('temperature, °C')
    ax_t.set_xlabel('time, s')
    ax_t.legend(loc='upper left')
    for ax in axes:
        ax.axvline(scenario.contact_start, color='grey', lw=0.8, ls=':')
        ax.axvline(scenario.lift_off, color='grey', lw=0.8, ls=':')
        ax.grid(alpha=0.3)
    ax_t.set_xlim(0.0, scenario.end)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    return run(parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
