#!/usr/bin/env python3
"""bearing_node with bench-side instruments: callback durations and garbage-collection pauses, written to a file.

Runs ``bearing_ros.nodes.bearing_node.main`` unchanged (same arguments, same start-up, its own ``gc.freeze()``),
after wrapping the node's per-callback accounting (``BearingNode._account(t0)``, called at the end of every tick and
input callback, which returns the callback's wall and CPU time as the node measured them) so that they are kept,
and after adding a ``gc.callbacks`` hook that times every collection. Nothing of the node's own behaviour changes;
the cost is three array appends per callback (no clock read of its own). When the node has no ``_account`` (it is being
rewritten) the callback record stays empty and only the GC record is written.

Environment:

- ``BENCH_PROBE_OUT``: path of the .npz written when ``main`` returns (SIGTERM / SIGINT end it cleanly):
  ``cb_end`` (time.monotonic at the callback's end, s; the same clock as the bench's), ``cb_wall`` and ``cb_cpu`` (s),
  ``gc_start`` (monotonic, s), ``gc_pause`` (s), ``gc_gen``, ``gc_collected``, ``hk_end`` / ``hk_wall`` (the
  diagnostics timer's ``_on_housekeeping``, which ``_account`` does not see); plus ``config`` (JSON text);
- ``BENCH_PROBE_GC`` (for the GC study, bench/probe_gc_pauses.py), comma-separated, default: leave the node alone:
  ``nofreeze`` (the node's ``gc.freeze()`` at start-up becomes a no-op), ``threshold=A/B/C`` (``gc.set_threshold``
  before the node starts), ``disable`` (``gc.disable()`` once the node has started: no automatic collections).

    BENCH_PROBE_OUT=/tmp/p.npz python bench/node_probe.py --ros-args -p bearing:=A
"""
from __future__ import annotations

import gc
import json
import os
import sys
import time
import types
from array import array
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


def main(argv=None) -> int:
    from bearing_ros.nodes import bearing_node

    out = os.environ.get('BENCH_PROBE_OUT')
    options = [o.strip() for o in os.environ.get('BENCH_PROBE_GC', '').split(',') if o.strip()]
    cb_end, cb_wall, cb_cpu = array('d'), array('d'), array('d')
    gc_start, gc_pause, gc_gen, gc_collected = array('d'), array('d'), array('i'), array('i')

    node_cls = getattr(bearing_node, 'BearingNode', None)
    original = getattr(node_cls, '_account', None)
    if original is not None:
        monotonic = time.monotonic

        def _account(self, t0, _original=original):
            wall, cpu = _original(self, t0)          # the node's own figures: no clock read of the probe's
            cb_end.append(monotonic())
            cb_wall.append(wall)
            cb_cpu.append(cpu)
            return wall, cpu

        node_cls._account = _account

    hk_end, hk_wall = array('d'), array('d')
    housekeeping = getattr(node_cls, '_on_housekeeping', None)
    if housekeeping is not None:     # the diagnostics timer: not in _account, but it holds up the ticks
        def _on_housekeeping(self, _original=housekeeping):
            t = time.perf_counter()
            try:
                return _original(self)
            finally:
                hk_wall.append(time.perf_counter() - t)
                hk_end.append(time.monotonic())

        node_cls._on_housekeeping = _on_housekeeping

    started = [0.0]

    def on_gc(phase, info):
        if phase == 'start':
            started[0] = time.perf_counter()
        else:
            gc_pause.append(time.perf_counter() - started[0])
            gc_start.append(time.monotonic() - gc_pause[-1])
            gc_gen.append(info.get('generation', -1))
            gc_collected.append(info.get('collected', 0))

    for option in options:
        if option == 'nofreeze':
            shim = types.SimpleNamespace(**{name: getattr(gc, name) for name in dir(gc) if not name.startswith('__')})
            shim.freeze = lambda: None
            bearing_node.gc = shim
        elif option.startswith('threshold='):
            gc.set_threshold(*(int(v) for v in option.split('=', 1)[1].split('/')))
        elif option == 'disable':
            # after the node's own start-up collection: wrap its freeze (or the no-op) to disable collections too
            inner = bearing_node.gc.freeze
            shim = types.SimpleNamespace(**{name: getattr(gc, name) for name in dir(gc) if not name.startswith('__')})
            shim.freeze = lambda: (inner(), gc.disable())
            bearing_node.gc = shim
        else:
            raise SystemExit(f'node_probe: unknown BENCH_PROBE_GC option {option!r}')
    gc.callbacks.append(on_gc)
    config = {'options': options, 'threshold': gc.get_threshold(), 'account_wrapped': original is not None,
              'python': sys.version.split()[0]}
    try:
        return bearing_node.main(argv)
    finally:
        gc.callbacks.remove(on_gc)
        config['frozen_objects_at_exit'] = gc.get_freeze_count()
        config['threshold_at_exit'] = gc.get_threshold()
        if out:
            import numpy as np
            tmp = out + '.tmp.npz'
            np.savez(tmp, cb_end=np.frombuffer(cb_end, dtype=float), cb_wall=np.frombuffer(cb_wall, dtype=float),
                     cb_cpu=np.frombuffer(cb_cpu, dtype=float), gc_start=np.frombuffer(gc_start, dtype=float),
                     gc_pause=np.frombuffer(gc_pause, dtype=float), gc_gen=np.frombuffer(gc_gen, dtype=np.int32),
                     gc_collected=np.frombuffer(gc_collected, dtype=np.int32),
                     hk_end=np.frombuffer(hk_end, dtype=float),
                     hk_wall=np.frombuffer(hk_wall, dtype=float), config=json.dumps(config))
            os.replace(tmp, out)


if __name__ == '__main__':
    sys.exit(main(sys.argv))
