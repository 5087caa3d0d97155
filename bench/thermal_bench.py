#!/usr/bin/env python3
"""What the thermal network costs in the monitor loop: its share of a re-simulation, measured in one run.

The 10 s, 1 kHz bench touchdown of bearing A (bearing_ros.recording.scenario.BENCH) is replayed through the
compiled monitor loop (``Monitor.replay``, which steps the race model and the thermal network on every 5 kHz
sub-step); then the network's own step (``thermal_step`` with ``heat_network_step``'s split, as the loop calls it)
is timed alone for the same number of sub-steps. ``thermal.share_of_loop`` is the second over the first, and
``network_core_fraction_at_5khz`` what the network costs the node at 5 kHz sub-steps (the issue's limit: 20 % of
``node.cpu_fraction``); each time is the median of ``--repeats`` runs, the min is reported beside
it. Writes ``{'thermal': {...}}``.
"""
from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from bearing_ros.model.jit import COMPILED, jit  # noqa: E402
from bearing_ros.model.thermal import step_factors  # noqa: E402
from bearing_ros.model.transient import heat_network_step  # noqa: E402


@jit
def _network_steps(temps, tables, thermal, n, dt_s, heat_j, contact_heat_j):
    """``n`` network steps as the loop takes them after each race sub-step (a stalled race's heat)."""
    factors = step_factors(thermal, dt_s)
    for _ in range(n):
        heat_network_step(temps, tables, thermal, factors, 4000.0, 3000.0, 1574.0, dt_s, heat_j, contact_heat_j)
    return temps[1]


def run(repeats: int = 5) -> dict:
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import preset
    from bearing_ros.model.thermal import initial_temperatures, thermal_constants
    from bearing_ros.model.transient import model_tables
    from bearing_ros.monitor import Monitor, NodeSettings
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.offline import recorded_inputs
    from bearing_ros.recording.scenario import BENCH
    from bearing_ros.recording.synthetic import make_recording

    amap = build_map(preset('A'))
    settings = NodeSettings().replace(rotor_radius=preset('A').rotor_radius_m)
    with tempfile.TemporaryDirectory() as tmp:
        path = make_recording(Path(tmp) / 'bench.mcap', 'A', BENCH, inputs_only=True)
        events = recorded_inputs(open_recording(path))[0].events()
    loop_s, network_s = [], []
    substeps = 0
    tables, thermal = model_tables(amap), thermal_constants(amap.params)
    for _ in range(repeats + 1):                                 # the first run loads the compiled code
        monitor = Monitor(amap, settings)
        t0 = time.perf_counter()
        monitor.replay(events)
        loop_s.append(time.perf_counter() - t0)
        substeps = monitor.get('steps')
        temps = initial_temperatures(thermal)
        t0 = time.perf_counter()
        _network_steps(temps, tables, thermal, substeps, 2e-4, 4.4, 4.0)
        network_s.append(time.perf_counter() - t0)
    loop_s, network_s = loop_s[1:], network_s[1:]
    return {'thermal': {
        'compiled': COMPILED, 'substeps': substeps, 'loop_median_s': statistics.median(loop_s),
        'loop_min_s': min(loop_s), 'network_median_s': statistics.median(network_s),
        'network_min_s': min(network_s),
        'share_of_loop': statistics.median(network_s) / statistics.median(loop_s),
        'network_ns_per_substep': statistics.median(network_s) / substeps * 1e9,
        # what the network costs the node at its default 5 kHz sub-steps, in cores (compare node.cpu_fraction)
        'network_core_fraction_at_5khz': statistics.median(network_s) / substeps * 5000.0}}


if __name__ == '__main__':
    import json
    print(json.dumps(run(), indent=2))
