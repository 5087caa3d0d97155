"""Recordings made without DDS: the touchdown scenario's inputs, the node's outputs from the re-simulation, all
written by the recorder's writer with the node's topics (ROS-free). For the tests and the benchmark (the shipped
example, examples/touchdown_a.mcap, is a real recording of ``make run``; see examples/README.md)::

    python -m bearing_ros.recording.synthetic OUT.mcap [--bearing A] [--rate 1000] [--duration 4] [--inputs-only]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from . import cdr, qos, topics as T
from .mcap_writer import McapWriter
from .scenario import EXAMPLE, Touchdown

#: receive latency added to the publish times of the synthetic inputs (what DDS on localhost takes), ns
LATENCY_NS = (150_000, 170_000)


def write_inputs(path: Path, scenario: Touchdown, rate_hz: float = 1000.0, namespace: str = '/touchdown',
                 start_ns: int = 1_797_000_000_000_000_000, metadata: dict | None = None) -> int:
    """An MCAP of the scenario's inputs only (contact force and rotor speed at ``rate_hz``)."""
    t = np.arange(0.0, scenario.duration, 1.0 / rate_hz)
    fx, fy = scenario.force_xy(t)
    rotor = scenario.rotor(t)
    stamps = start_ns + np.round(t * 1e9).astype(np.int64)
    w = McapWriter(path, exclusive=False, background=False, metadata={'bearing_ros': metadata or {}})
    offered = [qos.profile(reliability='reliable')]
    tf = w.add_topic(T.resolve(namespace, T.CONTACT_FORCE), T.WRENCH_STAMPED, offered)
    ts = w.add_topic(T.resolve(namespace, T.ROTOR_SPEED), T.FLOAT64, offered)
    force = np.frombuffer(b''.join(cdr.wrench_stamped(int(s), float(x), float(y))
                                   for s, x, y in zip(stamps, fx, fy)), np.uint8).reshape(len(t), -1)
    speed = np.frombuffer(b''.join(cdr.float64(float(v)) for v in rotor), np.uint8).reshape(len(t), -1)
    w.write_batch(tf, stamps + LATENCY_NS[0], stamps, force)
    w.write_batch(ts, stamps + LATENCY_NS[1], None, speed)
    error = w.close()
    if error:
        raise OSError(error)
    return 2 * len(t)


def make_recording(out: Path, bearing: str = 'A', scenario: Touchdown = EXAMPLE, rate_hz: float = 1000.0,
                   namespace: str = '/touchdown', inputs_only: bool = False) -> Path:
    """A recording like the node's of ``scenario`` for ``bearing``: inputs, outputs, /diagnostics."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import resolve_bearing
    from bearing_ros.monitor import NodeSettings
    from .mcap_reader import open_recording
    from .offline import recorded_inputs, write_outputs
    from .resim import Resimulator

    params = resolve_bearing(bearing)
    settings = NodeSettings().replace(rotor_radius=params.rotor_radius_m)
    meta = {'format': 'bearing_ros recording 1', 'node': T.resolve(namespace, 'bearing_node'),
            'namespace': namespace, 'bearing': json.dumps(params.to_mapping(), sort_keys=True),
            'settings': json.dumps(dataclasses.asdict(settings), sort_keys=True),
            'source': 'synthetic: bearing_ros.recording.synthetic (scenario inputs + offline re-simulation, no DDS)',
            'scenario': json.dumps(dataclasses.asdict(scenario))}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if inputs_only:
        write_inputs(out, scenario, rate_hz, namespace, metadata=meta)
        return out
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / 'inputs.mcap'
        write_inputs(raw, scenario, rate_hz, namespace, metadata=meta)
        rec = open_recording(raw)
        inputs, ns = recorded_inputs(rec)
        outputs, _ = Resimulator(build_map(params), settings).run(inputs)
        write_outputs(out, rec, ns, outputs, params, settings, {k: meta[k] for k in ('node', 'source', 'scenario')})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='python -m bearing_ros.recording.synthetic', description=__doc__.split('\n\n')[0])
    p.add_argument('out')
    p.add_argument('--bearing', default='A')
    p.add_argument('--rate', type=float, default=1000.0)
    p.add_argument('--duration', type=float, default=EXAMPLE.duration)
    p.add_argument('--inputs-only', action='store_true')
    a = p.parse_args(argv)
    scenario = dataclasses.replace(EXAMPLE, duration=a.duration)
    path = make_recording(Path(a.out), a.bearing, scenario, a.rate, inputs_only=a.inputs_only)
    print(f'wrote {path} ({path.stat().st_size / 1024:.0f} KiB)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
