r"""A fleet run on Dask: every pair of a recorded bearing and a design re-simulated as one task (ROS-free).

The engine is Dask's ``distributed``: an embedded :class:`distributed.LocalCluster` of worker processes by
default, or any running scheduler (``scheduler='tcp://HOST:PORT'``, workers started there with
``dask worker ADDRESS``). The client (this process):

0. lists the bearings of each recording (:func:`recorded_bearings`: its namespaces with bearing inputs), so a
   recording of a machine's two bearings makes two pairs per design, each a row with its ``namespace``;
1. builds each bearing's acceleration map once (:func:`bearing_ros.model.accel_map.build_map`, disk cache) and
   ``scatter``\ s it to every worker (``broadcast=True``); the tasks get the map's future, so no task builds or
   ships a map;
2. submits :func:`.tasks.run_pair` per pair (``retries=2, pure=False``): the scheduler reruns the tasks of a
   worker that dies on the other workers (and a task that raised, up to twice); a pair the scheduler cancels
   instead (the dying worker took an input with it) is submitted again, its map scattered again if it was lost,
   up to :data:`LOST_PAIR_RESUBMITS` times;
3. takes the results ``as_completed`` and appends each to the journal ``DIR/results.jsonl`` (flushed and synced
   per pair), with a progress bar (tqdm: pairs done / total, rate, time left);
4. at the end, and on Ctrl-C (KeyboardInterrupt: the rest is cancelled), rewrites ``results.csv``,
   ``results.parquet``, ``summary.json`` and ``fleet.png`` from the journal, deduplicated by pair key.

``resume=True`` keeps the journal and submits only the pairs that have no successful record in it (failed pairs
are tried again).
"""
from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import sys
from pathlib import Path
from typing import Any, Callable

from bearing_ros.recording.topics import namespace_dir

from .discover import FleetArgumentError, bearing_label, normalize_bearing
from .results import (JOURNAL, Journal, columns, error_row, pair_key, read_journal, record_failed, table_rows,
                      write_csv, write_parquet)
from .summary import fleet_summary, plot_fleet, write_summary
from .tasks import run_pair, sigint_plugin, warm_up

#: how often the scheduler retries a task that raised (a worker that dies is handled by the scheduler anyway)
RETRIES = 2
#: how often a pair the scheduler cancelled (a worker died with its input) is submitted again
LOST_PAIR_RESUBMITS = 2


@dataclasses.dataclass
class FleetRun:
    out_dir: Path
    pairs: int                 # pairs of this fleet (recorded bearings x designs)
    submitted: int             # pairs run now (the others were in the journal already, --resume)
    completed: int             # of those, finished (with a result or an error row)
    failed: int                # pairs of the whole table with an error
    interrupted: bool
    summary: dict[str, Any]


def pair_dirs(pairs: list[tuple[str, str, str]], several: set[str]) -> dict[tuple[str, str, str], str]:
    """``<recording-stem>__<bearing>`` per pair, ``<recording-stem>_<namespace>__<bearing>`` for the recordings in
    ``several`` (those that hold several bearings); a stem shared by two recordings gets a hash of its path."""
    def stem_of(r):
        return Path(r).stem if Path(r).suffix in ('.mcap', '.db3') else Path(r).name
    recordings = list(dict.fromkeys(r for r, _, _ in pairs))
    stems: dict[str, int] = {}
    for r in recordings:
        stems[stem_of(r)] = stems.get(stem_of(r), 0) + 1
    out = {}
    for r, ns, b in pairs:
        stem = stem_of(r)
        if stems[stem] > 1:
            stem += '-' + hashlib.sha1(r.encode()).hexdigest()[:8]
        if r in several and ns:
            stem += '_' + namespace_dir(ns).replace('/', '_')
        out[(r, ns, b)] = f'{stem}__{bearing_label(b)}'
    return out


def recorded_bearings(recording: str) -> list[str]:
    """The namespaces of the bearings of ``recording`` (:meth:`~bearing_ros.recording.mcap_reader.Recording.bearings`;
    its topic list only: no message is read where the file has indexes); [''] when it cannot be read or holds
    none, so that its one pair's task reports why."""
    from bearing_ros.recording.mcap_reader import RecordingError, open_recording
    try:
        found = [b.namespace for b in open_recording(recording, topics=()).bearings()]
    except (RecordingError, OSError, ValueError):
        return ['']
    return found or ['']


def build_maps(bearings: list[str]) -> dict[str, Any]:
    """Bearing spec -> AccelerationMap (FleetArgumentError for a params file that does not load)."""
    from bearing_ros.model.accel_map import build_map
    from bearing_ros.model.parameters import resolve_bearing

    maps = {}
    for spec in bearings:
        try:
            params = resolve_bearing(spec)
        except Exception as exc:  # noqa: BLE001 - ParameterError, YAML errors, OSError
            raise FleetArgumentError(f'--bearing {spec}: {exc}') from None
        maps[spec] = build_map(params)
    return maps


def write_results(out_dir: Path, bearings: list[str],
                  order: list[tuple[str, str, str]] | None = None) -> dict[str, Any]:
    """results.csv, results.parquet, summary.json, fleet.png from the journal; returns the summary."""
    out_dir = Path(out_dir)
    records = read_journal(out_dir / JOURNAL)
    if order:
        rank = {k: i for i, k in enumerate(order)}
        records = dict(sorted(records.items(), key=lambda kv: rank.get(kv[0], len(rank))))
    rows = table_rows(records)
    cols = columns(rows)
    write_csv(out_dir / 'results.csv', rows, cols)
    write_parquet(out_dir / 'results.parquet', rows, cols)
    summary = fleet_summary(records, bearings)
    write_summary(out_dir / 'summary.json', summary)
    plot_fleet(out_dir / 'fleet.png', summary)
    return summary


def _progress_bar(total: int, progress: str, initial: int = 0):
    from tqdm import tqdm
    show = progress == 'always' or (progress == 'auto' and sys.stderr.isatty())
    return tqdm(total=total, initial=initial, unit='pair', desc='bearing-fleet', disable=not show,
                file=sys.stderr, dynamic_ncols=True, smoothing=0.1)


#: Dask settings of the workers of the embedded cluster. Dask's statistical profiler samples every worker thread
#: each 10 ms and keeps an hour of its profiles: over 1000 re-simulations in one worker it grew the worker by 43 MB
#: (docs/performance.md, ``soak``); nothing here reads those profiles. One malloc arena (set before the worker
#: process starts, where glibc reads it): each re-simulation's writer runs in a thread of its own, whose arena would
#: keep what it freed (decision 0036). Dask's developer logs of each worker (its state machine's transitions and
#: stimuli, the transfer logs: ``distributed.admin.low-level-log-length`` entries each, 1000 by default) fill over
#: the first thousand re-simulations and then stay full, a growth of their own that a soak of that length measures
#: as a slope: kept at LOW_LEVEL_LOG_LENGTH entries. Its system monitor keeps an hour of samples (every 0.5 s) of
#: some twenty quantities for the dashboard, which nothing here opens: SYSTEM_MONITOR_LOG_LENGTH samples.
LOW_LEVEL_LOG_LENGTH = 50
SYSTEM_MONITOR_LOG_LENGTH = 120


def worker_config() -> dict:
    """The Dask settings of the embedded cluster's workers (above), over Dask's own pre-spawn environment."""
    import dask
    environ = dict(dask.config.get('distributed.nanny.pre-spawn-environ', {}) or {})
    environ['MALLOC_ARENA_MAX'] = 1
    return {'distributed.worker.profile.enabled': False, 'distributed.nanny.pre-spawn-environ': environ,
            'distributed.admin.low-level-log-length': LOW_LEVEL_LOG_LENGTH,
            'distributed.admin.system-monitor.log-length': SYSTEM_MONITOR_LOG_LENGTH}


def fleet_span():
    """The Dask span of one fleet run (``distributed.span('bearing-fleet')``, a context manager): the tasks
    submitted inside it share it, so the workers' and the scheduler's per-span metrics stay one entry however many
    pairs run (outside a span, each batch of tasks that starts after the last one finished opens a new default
    span, and the workers keep metrics for each)."""
    from distributed import span
    return span('bearing-fleet')


def open_client(workers: int | None = None, scheduler: str | None = None):
    """(client, cluster or None): a client of ``scheduler``, or of a new LocalCluster of ``workers`` processes
    (default: one per core) with one thread each, on 127.0.0.1, with :func:`worker_config`."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout='20s'), None
        except (OSError, TimeoutError) as exc:
            raise FleetArgumentError(f'--scheduler {scheduler}: cannot connect ({exc})') from None
    n = workers or os.cpu_count() or 1
    with dask.config.set(worker_config()):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host='127.0.0.1',
                               dashboard_address='127.0.0.1:0', silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_fleet(recordings: list[str | os.PathLike], bearings: list[str], out_dir: str | os.PathLike,
              workers: int | None = None, scheduler: str | None = None, resume: bool = False,
              keep_pairs: bool = False, progress: str = 'auto', client=None,
              log: Callable[[str], None] | None = None) -> FleetRun:
    """Re-simulate every recording under every bearing (module docstring). ``recordings``: paths (see
    :func:`.discover.find_recordings` for what a CLI argument may be); ``bearings``: preset letters or params
    files. ``client``: an open ``distributed.Client`` to use (left open); else one is opened (``workers`` /
    ``scheduler``) and closed at the end. FleetArgumentError for a bad bearing or scheduler."""
    log = log or (lambda line: print(line, file=sys.stderr))
    out_dir = Path(out_dir).absolute()
    recs = [os.path.abspath(r) for r in recordings]
    specs = list(dict.fromkeys(normalize_bearing(b) for b in bearings))
    if not recs or not specs:
        raise FleetArgumentError('no recording or no bearing given')
    held = {r: recorded_bearings(r) for r in recs}
    order = [pair_key(r, ns, b) for r in recs for ns in held[r] for b in specs]
    out_dir.mkdir(parents=True, exist_ok=True)
    journal_path = out_dir / JOURNAL
    done = {k for k, rec in read_journal(journal_path).items() if not record_failed(rec)} if resume else set()
    if not resume and journal_path.exists():
        log(f'bearing-fleet: {journal_path} exists; starting it anew (use --resume to keep it)')
    todo = [k for k in order if k not in done]
    needed = list(dict.fromkeys(b for _, _, b in todo))
    maps = build_maps(needed)
    dirs = pair_dirs(order, {r for r, names in held.items() if len(names) > 1}) if keep_pairs else {}

    own = client is None
    cluster = None
    completed = 0
    interrupted = False
    futures = []
    journal = Journal(journal_path, fresh=not resume)
    try:
        if todo:
            if own:
                client, cluster = open_client(workers, scheduler)
                if cluster is not None:     # our own workers leave Ctrl-C to this process
                    client.register_plugin(sigint_plugin())
            from distributed import as_completed

            client.run(warm_up)
            with fleet_span():         # one span for the run's tasks, resubmitted ones too
                shared = {b: client.scatter(maps[b], broadcast=True, hash=False) for b in needed}

                def submit(rec, ns, spec, attempt: int = 0):
                    keep = str(out_dir / 'pairs' / dirs[(rec, ns, spec)]) if keep_pairs else None
                    key = (f'pair-{Path(rec).name}-{bearing_label(spec)}-'
                           f'{hashlib.sha1(repr((rec, ns, spec)).encode()).hexdigest()[:10]}'
                           + (f'-{attempt}' if attempt else ''))
                    fut = client.submit(run_pair, rec, spec, shared[spec], keep, ns or None, retries=RETRIES,
                                        pure=False, key=key)
                    futures.append((fut, rec, spec))
                    meta[fut.key] = (rec, ns, spec, attempt)
                    return fut

                meta: dict[str, tuple] = {}
                for rec, ns, spec in todo:
                    submit(rec, ns, spec)
                bar = _progress_bar(len(todo), progress)
                try:
                    pending = as_completed([f for f, _, _ in futures])
                    for fut in pending:
                        rec, ns, spec, attempt = meta[fut.key]
                        try:
                            record = fut.result()
                        except Exception as exc:  # noqa: BLE001 - the task was lost (KilledWorker, ...) or raised
                            if fut.status == 'cancelled' and attempt < LOST_PAIR_RESUBMITS:
                                # cancelled by the scheduler, not by us: a dying worker took the scattered map (or the
                                # task) with it; scatter the map again if it is gone, and run the pair again
                                if shared[spec].status != 'finished':
                                    shared[spec] = client.scatter(maps[spec], broadcast=True, hash=False)
                                pending.add(submit(rec, ns, spec, attempt + 1))
                                continue
                            record = {'recording': rec, 'namespace': ns, 'bearing': spec,
                                      'rows': [error_row(rec, spec, f'{type(exc).__name__}: {exc}', ns)], 'notices': []}
                        journal.append(record)
                        completed += 1
                        for line in record.get('notices', []):
                            bar.write(line, file=sys.stderr)
                        bar.update(1)
                finally:
                    bar.close()
    except KeyboardInterrupt:
        interrupted = True
        log(f'bearing-fleet: interrupted after {completed} of {len(todo)} pairs; writing what is done')
        if futures and client is not None:
            try:
                client.cancel([f for f, _, _ in futures])
            except Exception:  # noqa: BLE001
                pass
    finally:
        journal.close()
        if own and client is not None:
            try:
                client.close()
            finally:
                if cluster is not None:
                    cluster.close()
    summary = write_results(out_dir, specs, order)
    return FleetRun(out_dir=out_dir, pairs=len(order), submitted=len(todo), completed=completed,
                    failed=summary['failed_pairs'], interrupted=interrupted, summary=summary)
