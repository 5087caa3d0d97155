"""Replays a fixed set of recordings through the monitor and pickles everything it produced (run as a script in
a child process, so that the compiled and the interpreted path each get a process of their own):

    python test/monitor_cases.py OUT_DIR OUT_FILE

The cases: the example and the bench touchdowns for bearings A and C; the example for bearing B (it reaches sync
and stays locked, heating: the locked branch of the race step); the example with bad inputs of every kind
(NaN, infinite and absurd forces and speeds, negative speeds, late stamps, a restarted publisher, unstamped samples,
gaps longer than input_timeout), cut into slices of 997 events; and three sets of other node settings (slow ticks
and fast diagnostics, no publish on input, a short input timeout) from 1.5 s before the first
input.
"""
from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np


def bad_inputs(inputs, seed: int = 4):
    from bearing_ros.recording.resim import Inputs
    rng = np.random.default_rng(seed)
    fx, fy, stamp = inputs.fx.copy(), inputs.fy.copy(), inputs.force_stamp.copy()
    speed = inputs.speed.copy()
    nf, ns = len(fx), len(speed)
    for k in rng.choice(nf, 40, replace=False):
        fx[k] = rng.choice([np.nan, np.inf, -np.inf, 1e6, 60000.0])
    for k in rng.choice(nf, 30, replace=False):
        stamp[k] -= int(rng.integers(1, 50)) * 1_000_000          # single late samples
    stamp[rng.choice(nf, 20, replace=False)] = 0                   # unstamped
    a = nf // 2
    stamp[a:a + 800] -= 10_000_000_000                             # a restarted publisher (0.8 s of old stamps)
    for k in rng.choice(ns, 40, replace=False):
        speed[k] = rng.choice([np.nan, np.inf, -1.0, -1e-9, 2e4])
    ft, st = inputs.force_t.copy(), inputs.speed_t.copy()
    keep_f = np.ones(nf, bool)
    keep_s = np.ones(ns, bool)
    keep_f[int(nf * 0.35):int(nf * 0.35) + 1200] = False          # force gap 1.2 s > input_timeout
    keep_s[int(ns * 0.7):int(ns * 0.7) + 1200] = False            # speed gap 1.2 s
    keep_f[int(nf * 0.85):int(nf * 0.85) + 600] = False           # both gone 0.6 s
    keep_s[int(ns * 0.85):int(ns * 0.85) + 600] = False
    return Inputs(ft[keep_f], stamp[keep_f], fx[keep_f], fy[keep_f], st[keep_s], speed[keep_s])


def main(out_dir: Path, out_file: Path) -> None:
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.jit import COMPILED
    from bearing_ros.model.parameters import preset
    from bearing_ros.monitor import Monitor, NodeSettings
    from bearing_ros.monitor import monitor as monitor_module
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.offline import recorded_inputs
    from bearing_ros.recording.scenario import BENCH, EXAMPLE
    from bearing_ros.recording.synthetic import make_recording

    maps = {name: build_map(preset(name)) for name in 'ABC'}
    results = {'compiled': COMPILED}

    def inputs_of(bearing, scenario, name):
        path = out_dir / f'{name}_{bearing}.mcap'
        if not path.exists():
            make_recording(path, bearing, scenario, rate_hz=1000.0, inputs_only=True)
        return recorded_inputs(open_recording(path))[0]

    def replay(key, bearing, settings, inputs, start_ns=None, slice_events=None):
        reports = []
        if slice_events is not None:
            monitor_module.PROGRESS_SLICE_EVENTS = slice_events
        r = Monitor(maps[bearing], settings).replay(inputs.events(), start_ns,
                                                    progress=(lambda done, total: reports.append((done, total)))
                                                    if slice_events is not None else None)
        results[key] = (r.rows, r.diagnostics, r.model, r.state, reports)

    for bearing in 'AC':
        settings = NodeSettings().replace(rotor_radius=preset(bearing).rotor_radius_m)
        for name, scenario in (('example', EXAMPLE), ('bench', BENCH)):
            replay(f'{name} {bearing}', bearing, settings, inputs_of(bearing, scenario, name))
        replay(f'bad inputs {bearing}', bearing, settings, bad_inputs(inputs_of(bearing, EXAMPLE, 'example')),
               slice_events=997)
    replay('example B', 'B', NodeSettings().replace(rotor_radius=preset('B').rotor_radius_m),
           inputs_of('B', EXAMPLE, 'example'))
    base = NodeSettings().replace(rotor_radius=preset('A').rotor_radius_m)
    inputs = bad_inputs(inputs_of('A', EXAMPLE, 'example'), seed=7)
    for k, changes in enumerate(({'publish_rate': 3.0, 'diagnostic_period': 0.05, 'step_rate': 2000.0},
                                 {'publish_on_input': False, 'fault_hold_time': 0.0},
                                 {'max_output_rate': 300.0, 'input_timeout': 0.05,
                                  'whirl_time_to_sync_threshold': 0.01})):
        replay(f'settings {k}', 'A', base.replace(**changes), inputs, start_ns=int(inputs.force_t[0]) - 1_523_456_789,
               slice_events=1)
    out_file.write_bytes(pickle.dumps(results))


if __name__ == '__main__':
    main(Path(sys.argv[1]), Path(sys.argv[2]))
