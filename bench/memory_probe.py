#!/usr/bin/env python3
"""Where bearing_node's memory goes over a soak: tracemalloc snapshots and object counts, beside the RSS.

Two halves, one command:

- ``python bench/memory_probe.py --duration 600 [--out probe.json]`` starts the node through this file (below) on a
  private domain and drives it with bench/soak.py's 1 kHz feed (touchdowns, bad samples, recording with a disk
  budget), then stops it and prints the report: the RSS and the Python heap traced by tracemalloc over time, the
  allocation sites whose traced size grew most between the snapshot after ``--warm`` s and the end, and the
  object types whose count grew;
- ``python bench/memory_probe.py --node ...ros args...`` (started by the first half) runs
  ``bearing_ros.nodes.bearing_node.main`` unchanged, with ``tracemalloc`` started before the node (1 frame a
  trace unless ``BENCH_MEMORY_FRAMES``) and a daemon thread that every ``BENCH_MEMORY_PERIOD`` s (default 30)
  appends one sample (time, RSS, traced bytes, object counts by type) and keeps the snapshots at ``--warm`` and
  at the end; the report goes to ``BENCH_MEMORY_OUT`` (JSON) when main returns (SIGTERM ends it cleanly).

RSS that grows while the traced heap stays flat is memory outside Python's allocator (C extensions, the DDS
middleware, fragmentation). The probe slows Python's allocations (tracemalloc), so its CPU figures mean nothing.
It measures; it asserts nothing.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import subprocess
import sys
import threading
import time
import tracemalloc
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BENCH = Path(__file__).resolve().parent
for _p in (str(REPO), str(BENCH)):
    if _p not in sys.path:
        sys.path.insert(0, _p)


def _rss_mb() -> float:
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE') / 1e6


def _mallinfo() -> dict:
    """The C heap as glibc reports it (mallinfo2, MB): ``heap_mb`` obtained from the system by malloc's arenas
    (not mmapped), ``in_use_mb`` handed out by malloc (arenas + mmapped), ``free_mb`` held free in the arenas,
    ``mmap_mb``."""
    import ctypes

    class MallInfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in ('arena', 'ordblks', 'smblks', 'hblks', 'hblkhd', 'usmblks',
                                                         'fsmblks', 'uordblks', 'fordblks', 'keepcost')]
    try:
        libc = ctypes.CDLL(None)
        libc.mallinfo2.restype = MallInfo2
        info = libc.mallinfo2()
    except (OSError, AttributeError):
        return {}
    return {'heap_mb': round(info.arena / 1e6, 3), 'in_use_mb': round((info.uordblks + info.hblkhd) / 1e6, 3),
            'free_mb': round(info.fordblks / 1e6, 3), 'mmap_mb': round(info.hblkhd / 1e6, 3)}


def _threads() -> int:
    return threading.active_count()


def _type_counts() -> Counter:
    return Counter(type(o).__name__ for o in gc.get_objects())


def _top_growth(first, last, limit: int = 25) -> list[dict]:
    stats = last.compare_to(first, 'traceback' if int(os.environ.get('BENCH_MEMORY_FRAMES', '1')) > 1 else 'lineno')
    out = []
    for s in stats[:limit]:
        frames = [f'{f.filename.replace(str(REPO) + "/", "")}:{f.lineno}' for f in s.traceback]
        out.append({'site': frames, 'size_diff_kb': round(s.size_diff / 1e3, 1), 'size_kb': round(s.size / 1e3, 1),
                    'count_diff': s.count_diff})
    return out


def node_main(argv: list[str]) -> int:
    """The node half (module docstring)."""
    frames = int(os.environ.get('BENCH_MEMORY_FRAMES', '1'))
    period = float(os.environ.get('BENCH_MEMORY_PERIOD', '30'))
    warm = float(os.environ.get('BENCH_MEMORY_WARM', '120'))
    out = os.environ.get('BENCH_MEMORY_OUT')
    trace = os.environ.get('BENCH_MEMORY_TRACE', '1') != '0'
    if trace:
        tracemalloc.start(frames)
    from bearing_ros.nodes import bearing_node

    t0 = time.monotonic()
    samples: list[dict] = []
    snapshots: dict[str, object] = {}
    counts: dict[str, Counter] = {}
    stop = threading.Event()

    def sample() -> None:
        gc_counts = _type_counts()
        samples.append({'t_s': round(time.monotonic() - t0, 1), 'rss_mb': round(_rss_mb(), 3),
                        'traced_mb': round(tracemalloc.get_traced_memory()[0] / 1e6, 3),
                        'objects': sum(gc_counts.values()), 'threads': _threads(), **_mallinfo()})
        return gc_counts

    def watch() -> None:
        while not stop.wait(period):
            c = sample()
            if 'warm' not in snapshots and time.monotonic() - t0 >= warm:
                snapshots['warm'] = tracemalloc.take_snapshot() if trace else None
                counts['warm'] = c
            counts['last'] = c

    threading.Thread(target=watch, name='memory-probe', daemon=True).start()
    try:
        return bearing_node.main(argv)
    finally:
        stop.set()
        if out:
            c = sample()
            first = snapshots.get('warm')
            report = {'samples': samples, 'frames': frames, 'warm_s': warm, 'traced': trace}
            if first is not None:
                report['top_growth'] = _top_growth(first, tracemalloc.take_snapshot())
            if 'warm' in counts:
                grown = c - counts['warm']
                report['object_growth'] = dict(grown.most_common(25))
            Path(out).write_text(json.dumps(report, indent=1))


def drive(duration_s: float, warm_s: float, period_s: float, out: str | None, frames: int, trace: bool = True,
          node_args: tuple[str, ...] = ()) -> dict:
    """The driver half (module docstring)."""
    import tempfile

    from node_bench import bench_env
    from soak import Driver

    _, env = bench_env()
    log_dir = Path(tempfile.mkdtemp(prefix='bearing_memprobe_'))
    report_path = log_dir / 'memory.json'
    env.update(BENCH_MEMORY_OUT=str(report_path), BENCH_MEMORY_PERIOD=str(period_s),
               BENCH_MEMORY_WARM=str(warm_s), BENCH_MEMORY_FRAMES=str(frames), BENCH_MEMORY_TRACE='1' if trace else '0')
    driver = Driver(3.0)
    cmd = [sys.executable, str(Path(__file__).resolve()), '--node', '--ros-args', '-p', 'bearing:=A',
           '-p', f'log_dir:={log_dir}', '-p', 'max_log_bytes:=20000000', '-p', 'max_file_duration:=60.0',
           *[a for arg in node_args for a in ('-p', arg)], '--log-level', 'warn']
    node = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120.0
        while not driver.diagnostics and time.monotonic() < deadline:
            driver.spin(0.1)
        t0 = time.monotonic()
        next_t = 0.0
        while (t := time.monotonic() - t0) < duration_s:
            if t >= next_t:
                driver.publish(t)
                next_t += 0.001
                if next_t < t - 0.05:
                    next_t = t
            driver.executor.spin_once(timeout_sec=0.0)
        node.send_signal(signal.SIGTERM)
        node.wait(timeout=60)
    finally:
        if node.poll() is None:
            node.kill()
        driver.close()
    report = json.loads(report_path.read_text())
    if out:
        Path(out).write_text(json.dumps(report, indent=1))
    return report


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['--node']:
        return node_main([sys.argv[0]] + argv[1:])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=600.0, help='s of input (default 600)')
    parser.add_argument('--warm', type=float, default=120.0, help='s before the first snapshot (default 120)')
    parser.add_argument('--period', type=float, default=30.0, help='s between samples (default 30)')
    parser.add_argument('--frames', type=int, default=1, help='frames kept per allocation (default 1)')
    parser.add_argument('--no-trace', action='store_true', help='no tracemalloc (RSS, malloc and objects only)')
    parser.add_argument('-p', dest='params', action='append', default=[], help='a node parameter NAME:=VALUE')
    parser.add_argument('--out', help='write the report (JSON) here too')
    args = parser.parse_args(argv)
    report = drive(args.duration, args.warm, args.period, args.out, args.frames, not args.no_trace,
                   tuple(args.params))
    for s in report['samples']:
        print(f"{s['t_s']:8.1f} s  rss {s['rss_mb']:8.2f} MB  traced {s['traced_mb']:8.3f} MB  "
              f"objects {s['objects']}  threads {s['threads']}  malloc heap {s.get('heap_mb', 0):8.2f} in use "
              f"{s.get('in_use_mb', 0):8.2f} free {s.get('free_mb', 0):8.2f} MB")
    for g in report.get('top_growth', []):
        print(f"{g['size_diff_kb']:+10.1f} kB {g['count_diff']:+8d}  {' <- '.join(g['site'])}")
    print(json.dumps(report.get('object_growth', {})))
    return 0


if __name__ == '__main__':
    sys.exit(main())
