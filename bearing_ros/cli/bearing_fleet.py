"""``bearing-fleet``: re-simulate the recorded touchdowns of a fleet of machines under candidate bearing designs.

    bearing-fleet RECORDINGS... --bearing A --bearing C [--bearing path/to/params.yaml]
                  [--workers N | --scheduler tcp://HOST:PORT] --out DIR [--resume] [--keep-pairs]

RECORDINGS: .mcap or .db3 files, rosbag2 bag directories, directories (searched recursively) or globs. A recording
may hold several bearings (one per namespace): every (recording, namespace, bearing design) is one pair, one Dask task
doing what ``bearing_replay --offline REC --namespace NS --bearing X`` does (the same numbers). Writes
DIR/results.csv, DIR/results.parquet (one row per pair, with its ``namespace``), DIR/summary.json (per design),
DIR/fleet.png and the journal DIR/results.jsonl. Without --scheduler a local cluster of --workers processes
(default: one per core) runs the tasks; with it, the workers of that scheduler (``dask scheduler``, then
``dask worker ADDRESS`` on each machine; the recordings must be at the same paths there). See docs/fleet.md.

Exit status: 0 all pairs worked, 3 some pair failed (its row has the error), 2 bad arguments, 130 Ctrl-C (the
results finished so far are written; --resume goes on from them).
"""
from __future__ import annotations

import argparse
import sys

EXIT_OK, EXIT_BAD_ARGS, EXIT_PAIR_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='bearing-fleet', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split('\n\n', 1)[1])
    p.add_argument('recordings', nargs='+', metavar='RECORDING',
                   help='.mcap file, rosbag2 bag directory, directory to search, or glob')
    p.add_argument('--bearing', action='append', required=True, metavar='SPEC',
                   help='a bearing design: preset A-D or a params file (repeat for each design)')
    where = p.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, help='local cluster: this many worker processes (default: cores)')
    where.add_argument('--scheduler', metavar='ADDRESS', help='a running Dask scheduler, e.g. tcp://HOST:8786')
    p.add_argument('--out', required=True, metavar='DIR', help='output directory')
    p.add_argument('--resume', action='store_true', help='skip the pairs already done in DIR (from its journal)')
    p.add_argument('--keep-pairs', action='store_true',
                   help='keep each re-simulated recording in DIR/pairs/<recording>__<bearing>/ (default: not kept)')
    p.add_argument('--progress', choices=('auto', 'always', 'never'), default='auto',
                   help='progress bar on stderr (auto: on a terminal)')
    return p


def main(argv=None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:   # argparse: --help (0) or a bad argument (2)
        return int(exc.code or 0)
    from bearing_ros.fleet import FleetArgumentError, find_recordings, run_fleet

    if args.workers is not None and args.workers < 1:
        print('bearing-fleet: --workers must be >= 1', file=sys.stderr)
        return EXIT_BAD_ARGS
    try:
        recordings = find_recordings(args.recordings)
        run = run_fleet(recordings, args.bearing, args.out, workers=args.workers, scheduler=args.scheduler,
                        resume=args.resume, keep_pairs=args.keep_pairs, progress=args.progress)
    except FleetArgumentError as exc:
        print(f'bearing-fleet: {exc}', file=sys.stderr)
        return EXIT_BAD_ARGS
    except KeyboardInterrupt:   # during the setup or the final write-out
        print('bearing-fleet: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
    for d in run.summary['designs'].values():
        frac = d['reached_sync_fraction']
        stall = d['worst_stall']
        energy = d['total_heat_energy']
        print(f"bearing {d['label']}: {d['touchdowns']} touchdowns, "
              f"{'n/a' if frac is None else f'{100 * frac:.0f}%'} reached sync, "
              f"worst stall {'none' if not stall else '%.0f rad/s' % stall['stall_speed']}, "
              f"heat {'n/a' if energy is None else '%.0f J' % energy}"
              + (f", {d['failed_pairs']} failed" if d['failed_pairs'] else ''))
    print(f'{run.completed} of {run.submitted} pairs run now ({run.pairs - run.submitted} already done), '
          f'{run.failed} failed; wrote {run.out_dir}/results.csv, results.parquet, summary.json, fleet.png')
    if run.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_PAIR_FAILED if run.failed else EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
